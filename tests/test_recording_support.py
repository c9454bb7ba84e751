"""A small synthetic throw for the recording tests and benchmark (no tests in this module).

:func:`synthetic_review` simulates a throw with simcore, places four calibrated cameras (back,
side, ground near the release point, a drone 100 m up), renders each camera's footage (the disc
as a filled ellipse projected through the camera, on a grass-green background) with the real
release at a known time of each video's own clock, and fills a :class:`ThrowReview` with
detections and overlays derived from the truth (seeded noise), as the pipeline would.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

import simcore
from calibration import Camera
from trackkit.review import CameraReview, Parameter, ThrowReview
from trackkit.video import VideoWriter

#: Release time of each camera on its own video clock, s (cameras are not synchronised).
RELEASE_TIMES = {"back": 0.62, "side": 0.55, "ground": 0.71, "drone": 0.8}

_BACKGROUND = (60, 120, 50)   # BGR grass


@dataclass(frozen=True)
class Synthetic:
    """The review plus the truth it was built from."""

    review: ThrowReview
    trajectory: simcore.Trajectory
    cameras: dict


def make_cameras(near_size=(320, 240), drone_size=(480, 270)) -> dict[str, Camera]:
    """Four cameras looking at the release (near) and the field (drone), field frame."""
    def K(size, fov_deg):
        f = 0.5 * size[0] / math.tan(math.radians(fov_deg) / 2.0)
        return np.array([[f, 0.0, size[0] / 2.0], [0.0, f, size[1] / 2.0], [0.0, 0.0, 1.0]])

    return {
        "back": Camera.look_at("back", "back", near_size, K(near_size, 60), np.zeros(5), False,
                               position=(-4.0, 0.3, 1.6), target=(3.0, -0.5, 1.8)),
        "side": Camera.look_at("side", "side", near_size, K(near_size, 70), np.zeros(5), False,
                               position=(1.5, 6.0, 1.5), target=(1.5, 0.0, 1.7)),
        "ground": Camera.look_at("ground", "ground", near_size, K(near_size, 80), np.zeros(5), False,
                                 position=(0.6, -0.3, 0.05), target=(0.7, -0.3, 3.0), up=(1.0, 0.0, 0.0)),
        "drone": Camera.look_at("drone", "drone", drone_size, K(drone_size, 70), np.zeros(5), False,
                                position=(45.0, -10.0, 100.0), target=(45.0, -10.0, 0.0), up=(1.0, 0.0, 0.0)),
    }


def _rim(position: np.ndarray, axes: np.ndarray, radius: float, points: int = 24) -> np.ndarray:
    """(T, P, 3) rim points of the disc at each sample."""
    s = np.linspace(0.0, 2.0 * np.pi, points, endpoint=False)
    ring = np.cos(s)[:, None] * radius, np.sin(s)[:, None] * radius
    return position[:, None, :] + ring[0][None] * axes[:, None, 0, :] + ring[1][None] * axes[:, None, 1, :]


def _state_at(trajectory: simcore.Trajectory, t: np.ndarray):
    """Disc centre and body axes at times since release; before release the disc moves back
    along the release velocity (the throwing motion, roughly)."""
    t = np.asarray(t, dtype=float)
    inside = np.clip(t, 0.0, trajectory.flight_time)
    position = np.column_stack([np.interp(inside, trajectory.t, trajectory.position[:, k]) for k in range(3)])
    before = t < 0
    position[before] = trajectory.position[0] + trajectory.velocity[0] * t[before, None] * 0.5
    index = np.clip(np.searchsorted(trajectory.t, inside), 0, len(trajectory.t) - 1)
    axes = trajectory.body_axes[index]
    return position, axes


def _render(camera: Camera, trajectory, video_times: np.ndarray, release: float, path: Path,
            fps: float, radius: float, codec: str, diameter_scale: float = 1.0):
    """Render the footage; returns the detections (centre, axes, angle, found)."""
    t = video_times - release
    position, axes = _state_at(trajectory, t)
    rim = _rim(position, axes, radius * diameter_scale)
    width, height = camera.size
    n = len(t)
    centre = np.full((n, 2), np.nan)
    semi = np.full((n, 2), np.nan)
    angle = np.full(n, np.nan)
    found = np.zeros(n, bool)
    with VideoWriter(path, fps, codec=codec, crf=23, gop=int(fps // 4) or 1) as writer:
        for i in range(n):
            image = np.empty((height, width, 3), np.uint8)
            image[:] = _BACKGROUND
            image[::40, :] = (70, 135, 60)
            pixels = camera.project(rim[i])
            if np.all(np.isfinite(pixels)):
                inside = np.all((pixels > -width) & (pixels < 2 * width), axis=1)
                if inside.all():
                    cv2.fillPoly(image, [np.round(pixels).astype(np.int32)], (235, 235, 240), lineType=cv2.LINE_AA)
                if len(pixels) >= 5 and np.all((pixels >= 0) & (pixels < [width, height])):
                    (cx, cy), (d1, d2), deg = cv2.fitEllipse(pixels.astype(np.float32))
                    major, minor, theta = (d1 / 2, d2 / 2, math.radians(deg))
                    if d2 > d1:
                        major, minor, theta = d2 / 2, d1 / 2, math.radians(deg) + math.pi / 2
                    centre[i] = (cx, cy)
                    semi[i] = (major, minor)
                    angle[i] = theta
                    found[i] = True
            writer.write(image, pts=float(video_times[i]))
    return centre, semi, angle, found, position, axes


def synthetic_review(folder: Path, *, throw: str = "01", missing: tuple[str, ...] = (),
                     near_size=(320, 240), drone_size=(480, 270), near_fps: float = 120.0,
                     drone_fps: float = 30.0, near_duration: float = 1.6, codec: str = "h264",
                     monte_carlo_samples: int = 60, seed: int = 0) -> Synthetic:
    """Simulate, render and fill a ThrowReview for one throw.

    Parameters
    ----------
    folder : Path
        Where the videos go (``<role>.mp4``).
    missing : tuple of str
        Roles rendered as missing (no video, a reason instead).
    near_size, drone_size : (int, int)
        Source video sizes, px.
    near_fps, drone_fps : float
        Frame rates.
    near_duration : float
        Length of the near videos, s.
    codec : str
        Source codec (the recording makes its own AV1 review copies).
    monte_carlo_samples : int
    seed : int
    """
    rng = np.random.default_rng(seed)
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    disc = simcore.load_disc("dd2")
    release = simcore.ReleaseParameters.from_degrees(speed=24.0, spin=130.0, pitch=12.0, roll=15.0,
                                                     nose=0.0, yaw=-8.0, release_height=1.5)
    wind = simcore.Wind.from_degrees(3.0, 20.0)
    trajectory = simcore.simulate(disc, release, wind)
    mc = simcore.monte_carlo(disc, release, wind, samples=monte_carlo_samples, rng=seed)
    cameras = make_cameras(near_size, drone_size)
    diameter = 0.211
    reviews = []
    measured_t = measured_xy = None
    for role, camera in cameras.items():
        if role in missing:
            reviews.append(CameraReview(role=role, camera=camera, missing=f"no {role}.mp4 in throws/{throw}"))
            continue
        fps = drone_fps if role == "drone" else near_fps
        duration = trajectory.flight_time + 1.8 if role == "drone" else near_duration
        times = np.arange(int(round(duration * fps))) / fps
        release_time = RELEASE_TIMES[role]
        video = folder / f"{role}.mp4"
        # The drone sees a 0.2 m disc as a few pixels; draw it larger so it shows.
        centre, semi, angle, found, position, axes = _render(
            camera, trajectory, times, release_time, video, fps, diameter / 2, codec,
            diameter_scale=6.0 if role == "drone" else 1.0)
        centre = centre + rng.normal(0.0, 0.3, centre.shape)
        release_frame = int(np.argmin(np.abs(times - release_time)))
        fields = {}
        if role == "side":
            ends = np.array([trajectory.position[0], trajectory.position[0] + trajectory.velocity[0] * 0.12])
            fields["velocity_line"] = camera.project(ends)
        elif role == "back":
            p0, y_axis = trajectory.position[0], trajectory.body_axes[0, 1]
            fields["roll_line"] = camera.project(np.array([p0 - 0.4 * y_axis, p0 + 0.4 * y_axis]))
        elif role == "ground":
            # The plate line: the image direction of the disc's body x axis.
            a = camera.project(position)
            b = camera.project(position + axes[:, 0] * 0.05)
            fields["plate_angle"] = np.arctan2(b[:, 1] - a[:, 1], b[:, 0] - a[:, 0])
        else:
            after = (times >= release_time) & (times - release_time <= trajectory.flight_time)
            fields["path_pixels"] = centre[after]
            fields["path_pts"] = times[after]
            gcp = np.array([[0.0, 0.0], [30.0, 10.0], [60.0, -10.0], [80.0, 15.0], [40.0, -30.0]])
            fields["control_points"] = camera.project(np.column_stack([gcp, np.zeros(len(gcp))]))
            fields["control_point_labels"] = [f"GCP{i}" for i in range(len(gcp))]
            ok = after & found
            measured_t = times[ok] - release_time
            measured_xy = position[ok, :2] + rng.normal(0.0, 0.2, (int(ok.sum()), 2))
        reviews.append(CameraReview(
            role=role, camera=camera, video=video, release_time=release_time, release_frame=release_frame,
            frames=np.arange(len(times)), pts=times, centre=centre, axes=semi, angle=angle, found=found,
            **fields))
    parameters = {
        "speed_mps": Parameter(24.0, 0.4, "side: frames 60-75, line fit", ""),
        "spin_radps": Parameter(130.0, 4.0, "ground: plate line, 3 revolutions", ""),
        "pitch_deg": Parameter(12.0, 1.0, "side: velocity line", ""),
        "nose_deg": Parameter(float("nan"), float("nan"), "", "disc edge not resolved in side view"),
        "roll_deg": Parameter(15.0, 1.5, "back: roll line at release frame", ""),
        "yaw_deg": Parameter(-8.0, 1.0, "drone: initial heading", ""),
    }
    review = ThrowReview(
        throw=throw, cameras=reviews, parameters=parameters, simulated=trajectory,
        measured_t=measured_t, measured_xy=measured_xy, landing=mc.landing[mc.landed], landing_area=mc.area,
        wind_speed=wind.speed, wind_direction=wind.direction, disc_diameter=diameter, disc_name="dd2",
        control_points_field=np.array([[0.0, 0.0], [30.0, 10.0], [60.0, -10.0], [80.0, 15.0], [40.0, -30.0]]),
    )
    return Synthetic(review=review, trajectory=trajectory, cameras=cameras)
