"""Rerun recordings of throws: footage with overlays, the 3D field, time series, parameters.

This is the only module of the project that imports rerun. It turns a
:class:`trackkit.review.ThrowReview` into ``OUT/<throw>.rrd`` (:func:`write_throw_recording`)
and a list of them into a session recording that lays the throws side by side
(:func:`write_session_recording`). Both embed a blueprint (:func:`throw_blueprint`,
:func:`session_blueprint`) so a recording opens ready to read, and can also stream to a live
viewer (``connect``) or serve one (``serve``), as rerun's own script helpers do.

Timeline
--------
One duration timeline, :data:`TIMELINE` (``"time"``): seconds relative to the release. Each
camera is aligned by its *own* release time (cameras are not synchronised): a frame at video
time ``pts`` sits at ``pts - camera.release_time`` (the release frame itself at 0). The
simulation and the measured path are already in seconds since release. The viewer opens a
recording at its timeline's first time point (rerun's blueprint cannot set the time cursor), so
the timeline starts where every review copy has a frame (:func:`_timeline_start`,
``RecordingOutput.start``) and nothing is logged before it.

Video
-----
Each camera's footage is logged as an AV1 review copy made by
:func:`trackkit.video.transcode_review_copy` (SVT-AV1, downscaled, only -0.1..+0.25 s around
the release for the near cameras and the whole flight for the drone), because the native viewer
decodes AV1 by itself while H.264 needs an FFmpeg on the user's PATH. The 2D space of a camera
entity is the review copy's pixel grid: overlays (given in source pixels) are scaled by the
downscale factor and the pinhole's intrinsics are scaled the same way.

Entity paths (see ``docs/recordings.md``)
-----------------------------------------
``world``                                   field frame, z up
``world/cameras/<role>``                    Transform3D (camera pose) + Pinhole (review-copy px)
``world/cameras/<role>/video``              AssetVideo (static) + VideoFrameReference per frame
``world/cameras/<role>/overlays/...``       detection/centre, detection/ellipse, track, release,
                                            velocity_line, roll_line, plate_line, path,
                                            path_position, control_points, simulated,
                                            simulated_disc
``world/cameras/<role>/status``             TextDocument: footage, release, detections, or why
                                            the camera is missing
``world/simulated/path``, ``world/simulated/disc`` (Transform3D per sample + Mesh3D),
``world/measured/path``, ``world/measured/disc``, ``world/monte_carlo/landing``,
``world/monte_carlo/area``, ``world/wind``, ``world/field/control_points``
``plots/speed``, ``plots/height``, ``plots/angles/{angle_of_attack,roll}``, ``plots/roll_rate``,
``plots/forces/{lift,drag}``
``info/parameters``, ``info/cameras``, ``info/throw`` (TextDocument), ``events`` (TextLog)
"""

from __future__ import annotations

import concurrent.futures
import contextlib
import dataclasses
import logging
import math
import os
import tempfile
import time
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from trackkit import video as tkvideo
from trackkit.io import atomic_path
from trackkit.review import ROLES, CameraReview, SimulatedPath, ThrowReview

__all__ = [
    "APPLICATION_ID",
    "SESSION_APPLICATION_ID",
    "TIMELINE",
    "RecordingOutput",
    "RecordingSettings",
    "camera_entity",
    "session_blueprint",
    "throw_blueprint",
    "write_session_recording",
    "write_throw_recording",
]

log = logging.getLogger(__name__)

#: Application id of throw recordings (the viewer keys blueprints by it).
APPLICATION_ID = "trackkit_throw"
#: Application id of session recordings.
SESSION_APPLICATION_ID = "trackkit_session"
#: The duration timeline: seconds relative to the release.
TIMELINE = "time"

_COLORS = {
    "detection": (60, 230, 90),
    "track": (60, 230, 90, 140),
    "release": (255, 215, 0),
    "velocity": (0, 210, 255),
    "roll": (255, 80, 210),
    "plate": (255, 150, 0),
    "path": (255, 70, 60),
    "control": (255, 255, 255),
    "simulated": (80, 140, 255),
    "measured": (255, 80, 60),
    "landing": (210, 210, 210),
    "area": (255, 160, 0),
    "wind": (120, 230, 255),
    "disc": (235, 90, 40),
    "missing": (255, 90, 90),
}

_PARAMETER_LABELS = {
    "speed_mps": ("speed", "m/s"),
    "spin_radps": ("spin", "rad/s"),
    "spin_frames_per_rev": ("spin period", "frames/rev"),
    "pitch_deg": ("pitch (launch angle)", "deg"),
    "nose_deg": ("nose angle", "deg"),
    "roll_deg": ("roll (hyzer +)", "deg"),
    "yaw_deg": ("yaw (heading)", "deg"),
}


@dataclass(frozen=True)
class RecordingSettings:
    """How a throw's recording is built.

    Parameters
    ----------
    near_window : (float, float), default (-0.1, 0.25)
        Stretch of the back, side and ground footage kept in the review copy, s relative to
        that camera's release (``start <= 0 < stop``). A near camera sees the disc for about
        0.15 s after the release; the copies are the main cost of a recording, so they hold
        only this stretch. ``near_window[0]`` is also where the recording's timeline starts
        (the viewer opens there, so every camera has a frame at that moment).
    drone_margin : (float, float), default (0.1, 0.5)
        The drone copy runs from ``margin[0]`` s before the release to ``margin[1]`` s after
        the landing (the simulated or measured flight time). Drone frames before the
        timeline's start are not logged, except the one on screen at the start.
    near_max_width, drone_max_width : int, default 480, 640
        Review-copy widths in px (the source is never upscaled).
    crf : int, default 38
        SVT-AV1 quality (1-63, higher = smaller).
    preset : str, default "13"
        SVT-AV1 speed preset (0-13, higher = faster).
    jobs : int, default half the cores, 1 to 4
        Review copies encoded at once (threads of ``trackkit process``'s review encoder process,
        :mod:`trackkit.review_encoder`, or of this process for a copy the recording transcodes
        itself). The copies are encoded while the throw's own
        work (the near cameras' fits and the drone pass, a thread each) goes on, so more
        encoders than spare cores only add thread switching: on 2 cores one encoder at a time
        made a sample session's recording 0.7 s (4 throws) cheaper than four.
    ellipse_points : int, default 36
        Vertices of a drawn detection ellipse.
    """

    near_window: tuple[float, float] = (-0.1, 0.25)
    drone_margin: tuple[float, float] = (0.1, 0.5)
    near_max_width: int = 480
    drone_max_width: int = 640
    crf: int = 38
    preset: str = "13"
    jobs: int = field(default_factory=lambda: max(1, min(4, (os.cpu_count() or 2) // 2)))
    ellipse_points: int = 36

    def __post_init__(self) -> None:
        lo, hi = self.near_window
        if not (lo <= 0.0 < hi):
            raise ValueError("RecordingSettings.near_window: expected (start, stop) s around the release with "
                             f"start <= 0 < stop, got {self.near_window}")
        if min(self.drone_margin) < 0:
            raise ValueError(f"RecordingSettings.drone_margin: expected margins >= 0 s, got {self.drone_margin}")
        for name in ("near_max_width", "drone_max_width", "jobs", "ellipse_points"):
            if getattr(self, name) < 1:
                raise ValueError(f"RecordingSettings.{name}: expected >= 1, got {getattr(self, name)}")

    def near_copy_window(self, release_time: float) -> tuple[float | None, float]:
        """Stretch of a near camera's video its review copy holds, on the video's clock, s.

        Parameters
        ----------
        release_time : float
            The camera's release time on its own clock, s; NaN when unknown.

        Returns
        -------
        (start, stop) : (float or None, float)
            ``release + near_window`` (start clipped at 0); with the release unknown, a near
            window's length from the first frame (start None), which the recording shows from
            its timeline's start. ``start, stop`` go to ``trackkit.video.transcode_review_copy``.
        """
        lo, hi = self.near_window
        if not math.isfinite(release_time):
            return None, hi - lo
        return max(0.0, release_time + lo), release_time + hi


@dataclass(frozen=True)
class RecordingOutput:
    """What :func:`write_throw_recording` / :func:`write_session_recording` produced.

    Attributes
    ----------
    path : pathlib.Path
        The ``.rrd`` written.
    seconds : float
        Wall time spent, s.
    url : str or None
        gRPC URL a viewer can connect to when ``serve=True``.
    cameras : dict
        Role -> ``"video"`` (footage logged) or the reason it is missing.
    start : float
        First time point of the timeline, s relative to the release (where the viewer opens);
        0 for a session recording.
    """

    path: Path
    seconds: float
    url: str | None = None
    cameras: dict = dataclasses.field(default_factory=dict)
    start: float = 0.0


def camera_entity(role: str) -> str:
    """Entity path of a camera, ``world/cameras/<role>``."""
    return f"world/cameras/{role}"


# ------------------------------------------------------------------------------ small helpers
def _time_column(seconds: np.ndarray) -> rr.TimeColumn:
    return rr.TimeColumn(TIMELINE, duration=np.asarray(seconds, dtype=np.float64))


def _fmt(value: float, digits: int = 2) -> str:
    return "—" if not math.isfinite(value) else f"{value:.{digits}f}"


def _ellipse(centre: np.ndarray, axes: np.ndarray, angle, points: int) -> np.ndarray:
    """Closed outlines of ellipses with semi-axes ``axes`` rotated by ``angle``, vectorised.

    ``centre, axes`` (..., 2) px and ``angle`` (...) rad give (..., points + 1, 2).
    """
    centre, axes = np.asarray(centre, dtype=float), np.asarray(axes, dtype=float)
    angle = np.asarray(angle, dtype=float)[..., None]
    s = np.linspace(0.0, 2.0 * np.pi, points + 1)
    c, n = np.cos(angle), np.sin(angle)
    x = axes[..., 0, None] * np.cos(s)
    y = axes[..., 1, None] * np.sin(s)
    return np.stack([centre[..., 0, None] + c * x - n * y, centre[..., 1, None] + n * x + c * y], axis=-1)


def _split_finite(points: np.ndarray) -> list[np.ndarray]:
    """Split a polyline at non-finite rows into strips of at least two points."""
    ok = np.all(np.isfinite(points), axis=1)
    strips, start = [], None
    for i, good in enumerate(np.append(ok, False)):
        if good and start is None:
            start = i
        elif not good and start is not None:
            if i - start >= 2:
                strips.append(points[start:i])
            start = None
    return strips


@dataclass(frozen=True)
class _Copy:
    """A review copy and how it maps onto the source."""

    path: Path
    scale: np.ndarray          # (2,) copy px per source px (x, y)
    size: tuple[int, int]      # copy (width, height)
    source_size: tuple[int, int]
    source_pts: np.ndarray     # (F,) source clock of each copied frame, s
    source_fps: float | None


def _window(camera: CameraReview, review: ThrowReview, settings: RecordingSettings) -> tuple[float | None, float | None]:
    """Stretch of the source clock to copy, s (None: from the start / to the end)."""
    release = camera.release_time
    if camera.role != "drone":
        return settings.near_copy_window(release)
    if not math.isfinite(release):
        return None, None  # no path: the whole clip shows why
    flight = 0.0
    if review.simulated is not None:
        flight = review.simulated.flight_time
    if review.measured_t is not None and len(review.measured_t):
        flight = max(flight, float(np.nanmax(review.measured_t)))
    start, stop = release - settings.drone_margin[0], release + flight + settings.drone_margin[1]
    return max(0.0, start), stop


def _make_copy(camera: CameraReview, review: ThrowReview, settings: RecordingSettings, folder: Path) -> _Copy:
    source = tkvideo.probe(camera.video)
    if camera.review_video is not None:
        dst = camera.review_video
        info = tkvideo.probe(dst)
        if info.codec != "av1":
            log.warning("%s camera: the given review copy %s is %s, not AV1; the native viewer needs "
                        "an FFmpeg on the PATH to play it", camera.role, dst, info.codec)
    else:
        start, stop = _window(camera, review, settings)
        width = settings.drone_max_width if camera.role == "drone" else settings.near_max_width
        dst = folder / f"{review.throw}_{camera.role}_review.mp4"
        info = tkvideo.transcode_review_copy(camera.video, dst, max_width=width, codec="av1",
                                             start=start, stop=stop, crf=settings.crf,
                                             preset=settings.preset, strict=False)
    copy_pts = tkvideo.read_timestamps(dst)
    # The copy keeps the source media time: copy.start_time + copy_pts == source.start_time + pts.
    source_pts = copy_pts + (info.start_time - source.start_time)
    scale = np.array([info.width / source.width, info.height / source.height])
    return _Copy(dst, scale, (info.width, info.height), (source.width, source.height), source_pts,
                 None if source.fps is None else float(source.fps))


def _origin(camera: CameraReview, copy: _Copy, start: float) -> float:
    """Video time shown at time 0: the camera's release, or (release unknown) the time that
    puts the copy's first frame at the timeline's ``start``."""
    if math.isfinite(camera.release_time):
        return camera.release_time
    return float(copy.source_pts[0]) - start


def _release_frame_pts(camera: CameraReview, copy: _Copy) -> float | None:
    """Video time of the camera's release frame in the copy, s; None if the release is unknown.

    The given release frame if the copy holds it and it is the frame nearest the release time
    (within half a frame period), else the copied frame nearest the release time.
    """
    if not math.isfinite(camera.release_time) or not len(copy.source_pts):
        return None
    nearest = float(copy.source_pts[int(np.argmin(np.abs(copy.source_pts - camera.release_time)))])
    given = _given_release_pts(camera)
    if given is not None and np.min(np.abs(copy.source_pts - given)) < 1e-6 and \
            abs(given - camera.release_time) <= abs(nearest - camera.release_time) + 1e-6:
        return given
    return nearest


def _source_index(camera: CameraReview, pts: float) -> int | str:
    """Index of the source frame at video time ``pts`` (from the source's timestamps), or "?"."""
    try:
        source = tkvideo.read_timestamps(camera.video, strict=False)
    except (tkvideo.VideoError, OSError, ValueError) as exc:
        log.debug("%s camera: frame index of %.4f s unknown: %s", camera.role, pts, exc)
        return "?"
    if not len(source):
        return "?"
    k = int(np.argmin(np.abs(source - pts)))
    return k if abs(source[k] - pts) < 1e-6 else "?"


def _given_release_pts(camera: CameraReview) -> float | None:
    """Video time of the producer's release frame (from the detections), or None."""
    at = np.flatnonzero(camera.frames == camera.release_frame) if camera.release_frame >= 0 else []
    return float(camera.pts[at[0]]) if len(at) else None


def _release_at_zero(times: np.ndarray, pts: np.ndarray, release_pts: float | None) -> np.ndarray:
    """``times`` with the release frame's row (video time ``release_pts``) at ``min(t, 0)``.

    A camera is aligned by its sub-frame release time, so its release frame sits up to half a
    frame after 0; moving it to 0 makes every camera show its release frame at time 0 (the
    frame before it then shows for less than a frame period). The row is not moved if that would
    put it at or before the previous row (a release frame that is not the one nearest 0).
    """
    times = np.array(times, dtype=float)
    if release_pts is None or not len(times):
        return times
    hit = np.flatnonzero(np.abs(np.asarray(pts, dtype=float) - release_pts) < 1e-6)
    if len(hit):
        i = int(hit[0])
        moved = min(times[i], 0.0)
        if i == 0 or times[i - 1] < moved:
            times[i] = moved
    return times


def _timeline_start(review: ThrowReview, copies: dict[str, _Copy], settings: RecordingSettings) -> float:
    """First time point of a throw's timeline, s (<= 0).

    The viewer opens a recording at its first time point and has no setting for another, so
    the timeline starts where every review copy with a known release has a frame:
    ``near_window[0]``, later when a copy starts later (never after the release).
    """
    start = settings.near_window[0]
    for role, copy in copies.items():
        release = review.camera(role).release_time
        if math.isfinite(release) and len(copy.source_pts):
            start = max(start, float(copy.source_pts[0]) - release)
    return min(start, 0.0)


# --------------------------------------------------------------------------- throw recording
class _ThrowLogger:
    """Logs one ThrowReview into a recording stream."""

    def __init__(self, rec: rr.RecordingStream, review: ThrowReview, settings: RecordingSettings,
                 prefix: str = "", start: float = 0.0) -> None:
        self.rec = rec
        self.review = review
        self.settings = settings
        self.prefix = prefix
        #: first time point of the timeline, s (nothing is logged before it)
        self.start = start

    def path(self, entity: str) -> str:
        return f"{self.prefix}{entity}"

    # -- field
    def log_field(self) -> None:
        rec, review = self.rec, self.review
        rec.log(self.path("world"), rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        rec.log(self.path("world/field/release_point"),
                rr.Points3D([[0.0, 0.0, 0.0]], radii=rr.Radius.ui_points(5.0),
                            colors=[_COLORS["release"]], labels=["release point"]), static=True)
        if review.control_points_field is not None and len(review.control_points_field):
            gcp = review.control_points_field
            labels = list(review.camera("drone").control_point_labels) or None
            if labels is not None and len(labels) != len(gcp):
                labels = None
            rec.log(self.path("world/field/control_points"),
                    rr.Points3D(np.column_stack([gcp, np.zeros(len(gcp))]),
                                radii=rr.Radius.ui_points(4.0), colors=[_COLORS["control"]],
                                labels=labels), static=True)
        if review.wind_speed > 0:
            direction = np.array([math.cos(review.wind_direction), math.sin(review.wind_direction), 0.0])
            length = 2.0 * max(review.wind_speed, 0.5)      # 2 m of arrow per m/s
            rec.log(self.path("world/wind"),
                    rr.Arrows3D(vectors=[direction * length], origins=[[-length, 0.0, 4.0]],
                                colors=[_COLORS["wind"]], radii=0.15,
                                labels=[f"wind {review.wind_speed:.1f} m/s toward "
                                        f"{math.degrees(review.wind_direction):.0f}°"]),
                    static=True)
        if review.landing is not None and len(review.landing):
            pts = np.column_stack([review.landing, np.full(len(review.landing), 0.02)])
            rec.log(self.path("world/monte_carlo/landing"),
                    rr.Points3D(pts, radii=rr.Radius.ui_points(1.5), colors=[_COLORS["landing"]]),
                    static=True)
        if review.landing_area is not None and len(review.landing_area) >= 2:
            ring = review.landing_area
            area = _shoelace(ring)
            rec.log(self.path("world/monte_carlo/area"),
                    rr.LineStrips3D([np.column_stack([ring, np.full(len(ring), 0.03)])],
                                    colors=[_COLORS["area"]], radii=rr.Radius.ui_points(2.0),
                                    labels=[f"landing area {area:.0f} m²"]), static=True)

    def log_simulated(self) -> None:
        rec, sim = self.rec, self.review.simulated
        if sim is None:
            return
        rec.log(self.path("world/simulated/path"),
                rr.LineStrips3D([sim.position], colors=[_COLORS["simulated"]],
                                radii=rr.Radius.ui_points(2.0), labels=["simulated"]), static=True)
        # Its shadow on the ground, to compare with the measured (ground) path.
        rec.log(self.path("world/simulated/ground_track"),
                rr.LineStrips3D([np.column_stack([sim.position[:, :2], np.full(len(sim.t), 0.04)])],
                                colors=[(*_COLORS["simulated"], 120)], radii=rr.Radius.ui_points(1.0)),
                static=True)
        rec.log(self.path("world/simulated/landing"),
                rr.Points3D([sim.position[-1]], colors=[_COLORS["simulated"]],
                            radii=rr.Radius.ui_points(5.0)), static=True)
        # The disc: a frame that follows the centre without turning (the close-up view's origin,
        # so its grid stays horizontal) and, under it, the body with the disc's attitude.
        disc = self.path("world/simulated/disc")
        body = f"{disc}/body"
        # From the timeline's start to the release the disc waits at its release state, so the
        # field and the close-up show it from the first moment the viewer opens at.
        held = [0] * (self.start < 0.0) + list(range(len(sim.t)))
        t_disc = np.concatenate([[self.start], sim.t]) if self.start < 0.0 else sim.t
        rec.send_columns(disc, indexes=[_time_column(t_disc)],
                         columns=rr.Transform3D.columns(translation=sim.position[held]))
        # white: it must stand out against the orange landing area at the landing
        rec.log(f"{disc}/marker", rr.Points3D([[0.0, 0.0, 0.0]], colors=[(250, 250, 250)],
                                              radii=rr.Radius.ui_points(8.0)), static=True)
        mesh = _disc_mesh(self.review.disc_diameter)
        if mesh is not None:
            vertices, faces, normals = mesh
            rec.log(body, rr.Mesh3D(vertex_positions=vertices, triangle_indices=faces,
                                    vertex_normals=normals, albedo_factor=_COLORS["disc"]), static=True)
        rec.log(f"{body}/normal", rr.Arrows3D(vectors=[[0.0, 0.0, 0.25]], colors=[(255, 255, 255)],
                                              radii=0.006, labels=["normal"]), static=True)
        rec.send_columns(body, indexes=[_time_column(t_disc)],
                         columns=rr.Transform3D.columns(mat3x3=np.transpose(sim.body_axes[held], (0, 2, 1))))
        # Velocity direction (0.2 m) and, where there is wind, the air flow: the angle between the
        # disc plane and the velocity is the angle of attack.
        direction = sim.velocity / np.maximum(np.linalg.norm(sim.velocity, axis=1, keepdims=True), 1e-9)
        rec.log(f"{disc}/velocity", rr.Arrows3D.from_fields(colors=[_COLORS["velocity"]], radii=0.006,
                                                            labels=["velocity"]), static=True)
        rec.send_columns(f"{disc}/velocity", indexes=[_time_column(t_disc)],
                         columns=rr.Arrows3D.columns(vectors=direction[held] * 0.2))

        def series(entity: str, values: np.ndarray, name: str, color) -> None:
            rec.log(self.path(entity), rr.SeriesLines(colors=[color], names=[name], widths=[2.0]), static=True)
            rec.send_columns(self.path(entity), indexes=[_time_column(sim.t)],
                             columns=rr.Scalars.columns(scalars=np.asarray(values, dtype=np.float64)))

        series("plots/speed", sim.speed, "speed (m/s)", _COLORS["simulated"])
        series("plots/height", sim.position[:, 2], "height (m)", _COLORS["simulated"])
        series("plots/angles/angle_of_attack", np.degrees(sim.alpha), "angle of attack (deg)", (255, 180, 0))
        series("plots/angles/roll", np.degrees(sim.roll), "roll (deg)", (255, 80, 210))
        series("plots/roll_rate", sim.roll_rate, "roll rate (rad/s)", (255, 80, 210))
        series("plots/forces/lift", sim.lift, "lift (N)", (80, 200, 120))
        series("plots/forces/drag", sim.drag, "drag (N)", (240, 90, 70))

    def log_measured(self) -> None:
        review = self.review
        if review.measured_xy is None or not len(review.measured_xy):
            return
        xy, t = review.measured_xy, review.measured_t
        xyz = np.column_stack([xy, np.full(len(xy), 0.05)])
        self.rec.log(self.path("world/measured/path"),
                     rr.LineStrips3D(_split_finite(xyz), colors=[_COLORS["measured"]],
                                     radii=rr.Radius.ui_points(2.0), labels=["measured"]), static=True)
        ok = np.all(np.isfinite(xy), axis=1) & np.isfinite(t)
        if ok.any():
            self.rec.log(self.path("world/measured/disc"),
                         rr.Points3D.from_fields(colors=[_COLORS["measured"]],
                                                 radii=rr.Radius.ui_points(7.0)), static=True)
            self.rec.send_columns(self.path("world/measured/disc"), indexes=[_time_column(t[ok])],
                                  columns=rr.Points3D.columns(positions=xyz[ok]))

    # -- cameras
    def log_camera(self, camera: CameraReview, copy: _Copy | None, copy_error: str) -> str:
        """Log one camera; returns "video" or the reason there is none."""
        rec, entity = self.rec, self.path(camera_entity(camera.role))
        scale = copy.scale if copy is not None else np.ones(2)
        size = copy.size if copy is not None else camera.size
        if camera.camera is not None and size is not None:
            cam = camera.camera
            if copy is not None and tuple(cam.size) != copy.source_size:
                log.warning("%s camera: calibrated size %s differs from the video's %s; the frustum "
                            "uses the video's size", camera.role, tuple(cam.size), copy.source_size)
                scale_k = np.array([copy.size[0] / cam.size[0], copy.size[1] / cam.size[1]])
            else:
                scale_k = np.array([size[0] / cam.size[0], size[1] / cam.size[1]])
            K = np.diag([scale_k[0], scale_k[1], 1.0]) @ np.asarray(cam.K, dtype=float)
            rec.log(entity, rr.Transform3D(translation=np.asarray(cam.center, dtype=float),
                                           mat3x3=np.asarray(cam.R, dtype=float).T), static=True)
            rec.log(entity, rr.Pinhole(image_from_camera=K, resolution=list(size),
                                       camera_xyz=rr.ViewCoordinates.RDF,
                                       image_plane_distance=8.0 if camera.role == "drone" else 1.0,
                                       color=_COLORS["missing"] if not camera.present else None),
                    static=True)
        reason = camera.missing or copy_error
        if copy is None:
            self._status(camera, None, reason or "no footage")
            return reason or "no footage"
        origin = _origin(camera, copy, self.start)
        video = f"{entity}/video"
        asset = rr.AssetVideo(path=copy.path)
        rec.log(video, asset, static=True)
        nanos = np.asarray(asset.read_frame_timestamps_nanos(), dtype=np.int64)
        if len(nanos) != len(copy.source_pts):
            # Should not happen (both list the copy's frames); fall back to the copy's own clock.
            log.warning("%s camera: rerun sees %d frames in the review copy, PyAV %d; using PyAV's "
                        "timestamps", camera.role, len(nanos), len(copy.source_pts))
            nanos = np.round((copy.source_pts - copy.source_pts[0]) * 1e9).astype(np.int64)
        release_pts = _release_frame_pts(camera, copy)
        frame_times = _release_at_zero(copy.source_pts - origin, copy.source_pts, release_pts)
        # Frames before the timeline's start are not logged, except the one on screen at the
        # start, which is logged at the start (so the viewer, opening there, shows a frame).
        first = max(0, int(np.searchsorted(frame_times, self.start + 1e-9, side="right")) - 1)
        frame_times = frame_times[first:].copy()
        nanos = nanos[first:]
        frame_times[0] = max(frame_times[0], self.start)
        start_pts = float(copy.source_pts[first])       # the frame on screen at the start
        rec.send_columns(video, indexes=[_time_column(frame_times)],
                         columns=rr.VideoFrameReference.columns_nanos(nanos))
        # Past the end of the review copy the last frame stays on screen, marked as such (a
        # black view would look broken at the landing, long after the near copies end).
        period = float(np.median(np.diff(frame_times))) if len(frame_times) > 1 else 1.0 / (copy.source_fps or 30.0)
        w, h = copy.size
        rec.set_time(TIMELINE, duration=float(frame_times[-1]) + period)
        rec.log(f"{entity}/overlays/footage_end",
                rr.Points2D([[0.5 * w, 0.94 * h]], colors=[(200, 200, 200)], radii=rr.Radius.ui_points(1.0),
                            labels=[f"end of footage ({frame_times[-1]:+.2f} s): last frame held"],
                            show_labels=True, draw_order=52.0))
        rec.reset_time()
        if not math.isfinite(camera.release_time) or camera.status:
            # said on the view itself, not only in the status tab
            note = "release UNKNOWN: shown from the first frame" if not math.isfinite(camera.release_time) else ""
            if camera.status:
                note = f"{note} — {camera.status}" if note else camera.status
            note = note if len(note) <= 90 else note[:87] + "..."
            rec.log(f"{entity}/overlays/note",
                    rr.Points2D([[0.5 * w, 0.16 * h]], colors=[_COLORS["missing"]], radii=rr.Radius.ui_points(1.0),
                                labels=[note], show_labels=True, draw_order=53.0), static=True)
        self._overlays(camera, entity, scale, origin, copy, frame_times, release_pts, start_pts)
        self._status(camera, copy, "")
        return "video"

    def _overlays(self, camera: CameraReview, entity: str, scale: np.ndarray, origin: float,
                  copy: _Copy, frame_times: np.ndarray, release_pts: float | None,
                  start_pts: float) -> None:
        rec = self.rec
        over = f"{entity}/overlays"
        t_all = _release_at_zero(camera.pts - origin, camera.pts, release_pts)
        # per-frame overlays only from the timeline's start (the static track shows them all);
        # those of the frame on screen at the start go with it to the start
        at_start = (np.abs(camera.pts - start_pts) < 1e-6) & (t_all < self.start)
        t_all[at_start] = self.start
        keep = t_all >= self.start - 1e-9
        t = t_all[keep]
        n = len(t)
        if len(camera.frames):
            found_all = camera.found & np.all(np.isfinite(camera.centre), axis=1)
            track = _split_finite(np.where(found_all[:, None], camera.centre * scale, np.nan))
            if track:
                rec.log(f"{over}/track", rr.LineStrips2D(track, colors=[_COLORS["track"]], radii=rr.Radius.ui_points(0.7),
                                                         draw_order=20.0), static=True)
        if n:
            found = found_all[keep]
            centre = camera.centre[keep] * scale
            axes = camera.axes[keep] * scale  # anisotropic scaling of a rotated ellipse is
            # approximated by scaling the semi-axes; review copies keep the aspect ratio.
            angle = camera.angle[keep]
            lengths = found.astype(np.int64)
            rec.log(f"{over}/detection/centre",
                    rr.Points2D.from_fields(colors=[_COLORS["detection"]], radii=rr.Radius.ui_points(2.5), draw_order=30.0),
                    static=True)
            rec.send_columns(f"{over}/detection/centre", indexes=[_time_column(t)],
                             columns=rr.Points2D.columns(positions=centre[found].reshape(-1, 2)).partition(lengths))
            drawable = found & np.all(np.isfinite(axes), axis=1) & np.isfinite(angle)
            strips = list(_ellipse(centre[drawable], axes[drawable], angle[drawable], self.settings.ellipse_points))
            ellipse_ok = drawable.astype(np.int64)
            rec.log(f"{over}/detection/ellipse",
                    rr.LineStrips2D.from_fields(colors=[_COLORS["detection"]], radii=rr.Radius.ui_points(1.0), draw_order=31.0),
                    static=True)
            if strips:
                rec.send_columns(f"{over}/detection/ellipse", indexes=[_time_column(t)],
                                 columns=rr.LineStrips2D.columns(strips=strips).partition(ellipse_ok))
        self._release_marker(camera, over, scale, copy, frame_times, release_pts)
        for name, lines, color in (("velocity_line", camera.velocity_line, _COLORS["velocity"]),
                                   ("roll_line", camera.roll_line, _COLORS["roll"]),
                                   ("plate_line", camera.plate_line, _COLORS["plate"])):
            if lines is None:
                continue
            scaled = lines * scale
            labels = {"velocity_line": "velocity", "roll_line": "roll", "plate_line": "plate"}[name]
            if len(scaled) == 1:
                # the label is kept for hovering but not drawn: it would cover the disc at the
                # release (the lines start there); the view's legend names the colours
                rec.log(f"{over}/{name}", rr.LineStrips2D([scaled[0]], colors=[color], radii=rr.Radius.ui_points(1.5),
                                                          labels=[labels], show_labels=False, draw_order=40.0),
                        static=True)
            elif n:
                scaled = scaled[keep]
                ok = np.all(np.isfinite(scaled.reshape(len(scaled), -1)), axis=1)
                rec.log(f"{over}/{name}", rr.LineStrips2D.from_fields(colors=[color], radii=rr.Radius.ui_points(1.5),
                                                                      draw_order=40.0), static=True)
                if ok.any():
                    rec.send_columns(f"{over}/{name}", indexes=[_time_column(t)],
                                     columns=rr.LineStrips2D.columns(strips=list(scaled[ok])).partition(ok.astype(np.int64)))
        if camera.plate_angle is not None and n:
            semi = camera.axes[keep, 0]
            half = np.where(np.isfinite(semi), semi * 1.3, 20.0)
            plate = camera.plate_angle[keep]
            direction = np.column_stack([np.cos(plate), np.sin(plate)])
            ends = np.stack([camera.centre[keep] - direction * half[:, None],
                             camera.centre[keep] + direction * half[:, None]], axis=1) * scale
            ok = np.all(np.isfinite(ends.reshape(n, -1)), axis=1)
            rec.log(f"{over}/plate_line", rr.LineStrips2D.from_fields(colors=[_COLORS["plate"]], radii=rr.Radius.ui_points(1.5),
                                                                      draw_order=40.0), static=True)
            if ok.any():
                rec.send_columns(f"{over}/plate_line", indexes=[_time_column(t)],
                                 columns=rr.LineStrips2D.columns(strips=list(ends[ok])).partition(ok.astype(np.int64)))
        if camera.path_pixels is not None and len(camera.path_pixels):
            path = camera.path_pixels * scale
            rec.log(f"{over}/path", rr.LineStrips2D(_split_finite(path), colors=[_COLORS["path"]],
                                                    radii=rr.Radius.ui_points(1.5), labels=["tracked path"], draw_order=35.0),
                    static=True)
            if camera.path_pts is not None:
                ok = np.all(np.isfinite(path), axis=1) & (camera.path_pts - origin >= self.start - 1e-9)
                rec.log(f"{over}/path_position", rr.Points2D.from_fields(colors=[_COLORS["path"]], radii=rr.Radius.ui_points(4.0),
                                                                         draw_order=36.0), static=True)
                if ok.any():
                    rec.send_columns(f"{over}/path_position", indexes=[_time_column(camera.path_pts[ok] - origin)],
                                     columns=rr.Points2D.columns(positions=path[ok]))
        if camera.control_points is not None and len(camera.control_points):
            rec.log(f"{over}/control_points",
                    rr.Points2D(camera.control_points * scale, colors=[_COLORS["control"]], radii=rr.Radius.ui_points(4.0),
                                labels=list(camera.control_point_labels) or None, draw_order=37.0),
                    static=True)
        simulated = self._simulated_in_camera(camera, over, scale)
        self._legend(camera, over, copy, n > 0, simulated)

    def _legend(self, camera: CameraReview, over: str, copy: _Copy, detections: bool, simulated: bool) -> None:
        """One static line at the bottom of the view naming the colours of what is drawn."""
        items = [("green", "disc") if detections else None,
                 ("yellow", "release") if math.isfinite(camera.release_time) else None,
                 ("cyan", "velocity") if camera.velocity_line is not None else None,
                 ("magenta", "roll") if camera.roll_line is not None else None,
                 ("orange", "plate") if camera.plate_line is not None or camera.plate_angle is not None else None,
                 ("red", "tracked path") if camera.path_pixels is not None and len(camera.path_pixels) else None,
                 ("white", "control points") if camera.control_points is not None and len(camera.control_points) else None,
                 ("blue", "simulated") if simulated else None]
        words = [f"{what} {color}" for color, what in (i for i in items if i is not None)]
        # two short lines: a review view is a quarter of the window
        text = "\n".join(" · ".join(words[k:k + 4]) for k in range(0, len(words), 4))
        if text:
            w, h = copy.size
            self.rec.log(f"{over}/legend", rr.Points2D([[0.5 * w, 0.79 * h]], colors=[(200, 200, 200)],
                                                       radii=rr.Radius.ui_points(1.0), labels=[text], show_labels=True,
                                                       draw_order=52.0), static=True)

    def _release_marker(self, camera: CameraReview, over: str, scale: np.ndarray, copy: _Copy,
                        frame_times: np.ndarray, release_pts: float | None) -> None:
        """Frame border + label while the release frame is on screen (from time 0), and a static
        mark of the release position."""
        if not math.isfinite(camera.release_time) or release_pts is None:
            return
        rec = self.rec
        at = np.flatnonzero(camera.frames == camera.release_frame) if camera.release_frame >= 0 else []
        t_release = max(min(float(release_pts - camera.release_time), 0.0), self.start)
        later = frame_times[frame_times > t_release + 1e-9]
        t_clear = float(later[0]) if len(later) else t_release + (1.0 / (copy.source_fps or 30.0))
        w, h = copy.size
        given = _given_release_pts(camera)
        if given is not None and abs(given - release_pts) > 1e-6:
            # the producer's release frame is not the one nearest its release time: say so
            label = (f"RELEASE frame {_source_index(camera, release_pts)} @ {camera.release_time:.4f} s "
                     f"(given frame {camera.release_frame} is {(given - camera.release_time) * 1000:+.0f} ms off)")
        else:
            index = camera.release_frame if given is not None else _source_index(camera, release_pts)
            label = f"RELEASE frame {index} @ {camera.release_time:.4f} s"
        rec.set_time(TIMELINE, duration=t_release)
        rec.log(f"{over}/release", rr.Boxes2D(mins=[[2.0, 2.0]], sizes=[[w - 4.0, h - 4.0]],
                                              colors=[_COLORS["release"]], radii=rr.Radius.ui_points(3.0),
                                              draw_order=50.0))
        rec.log(f"{over}/release/label", rr.Points2D([[0.5 * w, 0.07 * h]], colors=[_COLORS["release"]],
                                                     radii=rr.Radius.ui_points(4.0), labels=[label],
                                                     show_labels=True, draw_order=51.0))
        rec.set_time(TIMELINE, duration=t_clear)
        rec.log(f"{over}/release", rr.Clear(recursive=True))
        rec.reset_time()
        if len(at) and camera.found[at[0]] and np.all(np.isfinite(camera.centre[at[0]])):
            rec.log(f"{over}/release_position",
                    rr.Points2D([camera.centre[at[0]] * scale], colors=[_COLORS["release"]], radii=rr.Radius.ui_points(3.0),
                                draw_order=45.0), static=True)

    def _simulated_in_camera(self, camera: CameraReview, over: str, scale: np.ndarray) -> bool:
        """Draw the simulated path and disc projected through the camera; True if drawn."""
        sim, cam = self.review.simulated, camera.camera
        if sim is None or cam is None:
            return False
        try:
            pixels = np.asarray(cam.project(sim.position), dtype=float)
        except (ValueError, TypeError) as exc:
            log.warning("%s camera: could not project the simulated path: %s", camera.role, exc)
            return False
        w, h = cam.size
        outside = (pixels[:, 0] < -0.5 * w) | (pixels[:, 0] > 1.5 * w) | (pixels[:, 1] < -0.5 * h) | (pixels[:, 1] > 1.5 * h)
        pixels[outside] = np.nan
        pixels = pixels * scale
        strips = _split_finite(pixels)
        if not strips:
            return False
        self.rec.log(f"{over}/simulated", rr.LineStrips2D(strips, colors=[_COLORS["simulated"]], radii=rr.Radius.ui_points(1.0),
                                                          labels=None, draw_order=25.0), static=True)
        ok = np.all(np.isfinite(pixels), axis=1)
        self.rec.log(f"{over}/simulated_disc", rr.Points2D.from_fields(colors=[_COLORS["simulated"]], radii=rr.Radius.ui_points(3.0),
                                                                       draw_order=26.0), static=True)
        self._send_points(f"{over}/simulated_disc", sim.t, pixels, ok)
        return True

    def _send_points(self, entity: str, t: np.ndarray, points: np.ndarray, ok: np.ndarray) -> None:
        """One point per time where ``ok``, none elsewhere (so it disappears)."""
        self.rec.send_columns(entity, indexes=[_time_column(t)],
                              columns=rr.Points2D.columns(positions=points[ok].reshape(-1, 2)).partition(ok.astype(np.int64)))

    def _status(self, camera: CameraReview, copy: _Copy | None, reason: str) -> None:
        entity = self.path(f"{camera_entity(camera.role)}/status")
        self.rec.log(entity, rr.TextDocument(_camera_text(camera, copy, reason, self.start), media_type="text/markdown"),
                     static=True)

    # -- documents
    def log_documents(self, cameras: dict[str, str]) -> None:
        review = self.review
        self.rec.log(self.path("info/parameters"),
                     rr.TextDocument(parameters_markdown(review), media_type="text/markdown"), static=True)
        if review.simulated is None:
            # shown in place of the (empty) plots and disc close-up
            why = review.message or "no simulation was given"
            self.rec.log(self.path("info/simulation"), rr.TextDocument(
                f"# Not simulated\n\nThrow {review.throw} ({review.status}): {why}\n\nNo time series and no "
                "simulated disc; the field shows the measured path.", media_type="text/markdown"), static=True)
        lines = [f"# Cameras of throw {review.throw}", ""]
        for role in ROLES:
            state = cameras.get(role, "not logged")
            lines.append(f"- **{role}**: " + ("video" if state == "video" else f"MISSING — {state}"))
        self.rec.log(self.path("info/cameras"), rr.TextDocument("\n".join(lines), media_type="text/markdown"),
                     static=True)
        if review.simulated is not None:
            sim = review.simulated
            self.rec.set_time(TIMELINE, duration=0.0)
            self.rec.log(self.path("events"), rr.TextLog("release", level="INFO"))
            self.rec.set_time(TIMELINE, duration=sim.flight_time)
            self.rec.log(self.path("events"), rr.TextLog(
                f"simulated landing at ({sim.position[-1, 0]:.1f}, {sim.position[-1, 1]:.1f}) m", level="INFO"))
            self.rec.reset_time()
        self.rec.set_time(TIMELINE, duration=0.0)
        for role, state in cameras.items():
            if state != "video":
                self.rec.log(self.path("events"), rr.TextLog(f"{role} camera missing: {state}", level="WARN"))
        self.rec.reset_time()


def _shoelace(ring: np.ndarray) -> float:
    x, y = ring[:, 0], ring[:, 1]
    return float(abs(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))) / 2.0)


_MESHES: dict[float, tuple | None] = {}


def _disc_mesh(diameter: float):
    """(vertices, faces, normals) of the disc mesh, cached per diameter; None if it cannot be built."""
    key = round(float(diameter), 6)
    if key not in _MESHES:
        try:
            from simcore import disc_mesh
            mesh = disc_mesh(diameter, sections=48)
            _MESHES[key] = (np.asarray(mesh.vertices, dtype=np.float32), np.asarray(mesh.faces, dtype=np.uint32),
                            np.asarray(mesh.vertex_normals, dtype=np.float32))
        except Exception as exc:  # a missing or broken geometry must not cost the whole recording
            log.warning("disc mesh of diameter %.3f m could not be built (%s); drawing the normal only",
                        diameter, exc)
            _MESHES[key] = None
    return _MESHES[key]


def _camera_text(camera: CameraReview, copy: _Copy | None, reason: str, start: float = 0.0) -> str:
    role = camera.role
    if copy is None:
        lines = [f"# {role} camera MISSING", "", f"**{role}**: {reason or camera.missing or 'no footage'}"]
        if camera.camera is not None:
            lines += ["", "The camera is calibrated: its frustum is drawn in the 3D field (in red)."]
        return "\n".join(lines)
    lines = [f"# {role} camera", "",
             f"- video: `{camera.video.name}` ({copy.source_size[0]}x{copy.source_size[1]}"
             + (f", {copy.source_fps:g} fps" if copy.source_fps else "") + ")",
             f"- review copy: AV1 {copy.size[0]}x{copy.size[1]}, {len(copy.source_pts)} frames, "
             f"{copy.source_pts[0]:.3f}–{copy.source_pts[-1]:.3f} s of the video"]
    if math.isfinite(camera.release_time):
        frame = f"frame {camera.release_frame}" if camera.release_frame >= 0 else "frame unknown"
        lines.append(f"- release: {camera.release_time:.4f} s video time ({frame}) = time 0")
        given, shown = _given_release_pts(camera), _release_frame_pts(camera, copy)
        if given is not None and shown is not None and abs(given - shown) > 1e-6:
            lines.append(f"- the given release frame is {(given - camera.release_time) * 1000:+.1f} ms from the "
                         f"release time; the frame nearest the release time ({shown:.4f} s) is shown at time 0")
        late = float(copy.source_pts[0]) - camera.release_time - start
        if late > 1e-6:
            lines.append(f"- the footage starts {late:.3f} s after the recording's start (no frame before)")
    else:
        lines.append(f"- release: UNKNOWN — the video is shown from its first copied frame at the "
                     f"recording's start ({start:+.2f} s)")
    n = len(camera.frames)
    if n:
        lines.append(f"- disc found in {int(np.count_nonzero(camera.found))} of {n} frames")
    else:
        lines.append("- no detections")
    if camera.status and camera.status != "ok":
        lines.append(f"- tracker: {camera.status}")
    if camera.camera is None:
        lines.append("- not calibrated: no frustum in the 3D field")
    return "\n".join(lines)


def parameters_markdown(review: ThrowReview) -> str:
    """The release parameters and the simulation summary as a markdown document.

    Parameters
    ----------
    review : ThrowReview

    Returns
    -------
    str
        A table ``parameter | value | ± | provenance | note``, values in CSV units with two
        decimals (NaN shown as "—" with its reason), then the simulation, Monte Carlo and wind.
    """
    lines = [f"# Throw {review.throw}", ""]
    if review.status != "ok" or review.message:
        lines += [f"**status**: {review.status} — {review.message}", ""]
    missing = review.missing_cameras
    if missing:
        lines += ["**Missing cameras:** " + "; ".join(f"{role} ({why})" for role, why in missing.items()), ""]
    lines += ["## Release parameters", "", "| parameter | value | ± | unit | provenance | note |",
              "|---|---:|---:|---|---|---|"]
    if not review.parameters:
        lines.append("| — | — | — | | | no parameters were measured |")
    for name, p in review.parameters.items():
        label, unit = _PARAMETER_LABELS.get(name, (name, ""))
        lines.append(f"| {label} (`{name}`) | {_fmt(p.value)} | {_fmt(p.uncertainty)} | {unit} | "
                     f"{p.provenance.replace('|', '/')} | {p.reason.replace('|', '/')} |")
    lines.append("")
    sim = review.simulated
    if sim is not None:
        landing = sim.position[-1]
        lines += ["## Simulation", "",
                  f"- flight time {sim.flight_time:.2f} s, length "
                  f"{math.hypot(*(landing[:2] - sim.position[0, :2])):.1f} m, max height "
                  f"{float(np.max(sim.position[:, 2])):.1f} m",
                  f"- landing ({landing[0]:.1f}, {landing[1]:.1f}) m"]
        if review.disc_name:
            lines.append(f"- disc {review.disc_name}, diameter {review.disc_diameter * 1000:.0f} mm")
        lines.append("")
    if review.measured_xy is not None and len(review.measured_xy):
        ok = review.measured_xy[np.all(np.isfinite(review.measured_xy), axis=1)]
        if len(ok):
            lines += ["## Measured path (drone)", "",
                      f"- {len(ok)} points, last at ({ok[-1, 0]:.1f}, {ok[-1, 1]:.1f}) m, "
                      f"length {math.hypot(*(ok[-1] - ok[0])):.1f} m", ""]
    if review.landing is not None and len(review.landing):
        text = f"- {len(review.landing)} Monte Carlo landings"
        if review.landing_area is not None and len(review.landing_area) >= 3:
            text += f", landing area {_shoelace(review.landing_area):.1f} m²"
        lines += ["## Monte Carlo", "", text, ""]
    lines += ["## Wind", "", f"- {review.wind_speed:.1f} m/s toward {math.degrees(review.wind_direction):.0f}° "
              "(counter-clockwise from field +x)"]
    return "\n".join(lines) + "\n"


# ------------------------------------------------------------------------------- blueprints
def throw_blueprint(review: ThrowReview, cameras: dict[str, str] | None = None, *,
                    start: float | None = None) -> rrb.Blueprint:
    """The layout a throw's recording opens with.

    Parameters
    ----------
    review : ThrowReview
    cameras : dict, optional
        Role -> ``"video"`` or reason (from logging); by default from the review.
    start : float, optional
        First time point of the timeline, s; the time series show the flight from there to
        the landing (default: ``RecordingSettings().near_window[0]``).

    Returns
    -------
    rerun.blueprint.Blueprint
        Left: the four cameras (2x2; a missing camera shows its status text) over the time
        series. Right: the 3D field beside the disc close-up, over the parameter document
        (tabs: cameras and each camera's state).
    """
    if cameras is None:
        cameras = {role: "video" if review.camera(role).present else review.camera(role).missing
                   for role in ROLES}
    views = []
    for role in ROLES:
        entity = camera_entity(role)
        if cameras.get(role) == "video":
            views.append(rrb.Spatial2DView(origin=entity, name=f"{role} camera",
                                           contents=["$origin/**", f"- /{entity}/status"]))
        else:
            views.append(rrb.TextDocumentView(origin=f"{entity}/status", name=f"{role} camera (missing)"))
    exclude = []
    for role in ROLES:
        exclude += [f"- /{camera_entity(role)}/video", f"- /{camera_entity(role)}/overlays/**"]
    # the disc's normal and velocity arrows (25-35 cm) only clutter a 70 m field: close-up only
    field_contents = ["+ /world/**", *exclude, "- /world/simulated/disc/body/normal", "- /world/simulated/disc/velocity"]
    sim = review.simulated
    if sim is not None:
        end = sim.position[-1]
        target = [float(end[0]) * 0.42, float(end[1]) * 0.42, 0.0]
        reach = max(20.0, float(np.hypot(end[0], end[1])))
        # from behind and beside the thrower, far enough to see the cameras and the landing area
        eye = rrb.EyeControls3D(kind="Orbital", position=[-0.45 * reach, target[1] - 0.75 * reach, 0.4 * reach],
                                look_target=target, eye_up=[0.0, 0.0, 1.0])
    else:
        eye = rrb.EyeControls3D(kind="Orbital", position=[-30.0, -40.0, 30.0], look_target=[30.0, 0.0, 0.0],
                                eye_up=[0.0, 0.0, 1.0])
    field_view = rrb.Spatial3DView(origin="world", name="field", contents=field_contents, eye_controls=eye,
                                   line_grid=rrb.LineGrid3D(visible=True, spacing=10.0))
    disc_view = rrb.Spatial3DView(origin="world/simulated/disc", name="disc close-up",
                                  contents=["+ /world/simulated/disc/**"],
                                  eye_controls=rrb.EyeControls3D(kind="Orbital", position=[-0.6, -0.6, 0.35],
                                                                 look_target=[0.0, 0.0, 0.0],
                                                                 eye_up=[0.0, 0.0, 1.0]),
                                  line_grid=rrb.LineGrid3D(visible=True, spacing=0.1))
    # The plots show the whole flight whatever the time cursor, linked so they zoom together.
    first = RecordingSettings().near_window[0] if start is None else float(start)
    last = sim.flight_time if sim is not None else 5.0
    axis = rrb.TimeAxis(link="LinkToGlobal", view_range=rrb.TimeRange(
        start=rrb.TimeRangeBoundary.absolute(seconds=first), end=rrb.TimeRangeBoundary.absolute(seconds=last)))

    def plot(origin: str, name: str, legend: bool = False) -> rrb.TimeSeriesView:
        # a legend only where two series share a plot (a single one is named by the title)
        return rrb.TimeSeriesView(origin=origin, name=name, axis_x=axis,
                                  plot_legend=rrb.PlotLegend(corner="LeftBottom" if legend else None, visible=legend))

    plots = rrb.Grid(
        plot("plots/speed", "speed (m/s)"),
        plot("plots/height", "height (m)"),
        plot("plots/angles", "angle of attack, roll (deg)", legend=True),
        plot("plots/roll_rate", "roll rate (rad/s)"),
        plot("plots/forces", "lift, drag (N)", legend=True),
        grid_columns=5,
    )
    documents = rrb.Tabs(
        rrb.TextDocumentView(origin="info/parameters", name="release parameters"),
        rrb.TextDocumentView(origin="info/cameras", name="cameras"),
        *[rrb.TextDocumentView(origin=f"{camera_entity(role)}/status", name=f"{role}") for role in ROLES],
        active_tab=0,
    )
    if sim is None:
        # nothing to plot and no simulated disc: say why instead of empty views
        plots = rrb.TextDocumentView(origin="info/simulation", name="not simulated")
        top_right = field_view
    else:
        top_right = rrb.Horizontal(field_view, disc_view, column_shares=[2.4, 1.0])
    layout = rrb.Horizontal(
        rrb.Vertical(rrb.Grid(*views, grid_columns=2), plots, row_shares=[3.0, 1.2]),
        # the parameter table is wide (value, ±, unit, provenance, note): it gets the full width
        rrb.Vertical(top_right, documents, row_shares=[1.25, 1.0]),
        column_shares=[1.25, 1.0],
    )
    return rrb.Blueprint(layout, rrb.BlueprintPanel(state="collapsed"), rrb.SelectionPanel(state="collapsed"),
                         rrb.TimePanel(timeline=TIMELINE, state="collapsed", play_state="paused"),
                         auto_views=False)


# ------------------------------------------------------------------------------- writing
def _sinks_for(connect: str | bool | None, serve: bool) -> tuple[list, str | None]:
    if connect is not None and not isinstance(connect, (bool, str)):
        raise TypeError(f"connect: expected None, True or a rerun+http:// URL, got {type(connect).__name__}")
    sinks: list = []
    url = None
    if connect is not None and connect is not False:
        # True or "" mean rerun's default address (as `rerun --connect` without a URL).
        sinks.append(rr.GrpcSink(None if connect is True or connect == "" else connect))
    if serve:
        server = rr.GrpcServerSink()
        sinks.append(server)
        url = server.uri if isinstance(server.uri, str) else None
    return sinks, url


_LIVE: list[rr.RecordingStream] = []     # served streams stay alive until the process ends


def _live(path: Path, application_id: str, recording_id: str, blueprint: rrb.Blueprint,
          connect: str | bool | None, serve: bool) -> str | None:
    """Send the finished recording to a viewer (connect) or serve it (serve)."""
    sinks, url = _sinks_for(connect, serve)
    if not sinks:
        return None
    from rerun.chunk import RrdReader

    rec = rr.RecordingStream(application_id, recording_id=recording_id)
    rec.set_sinks(*sinks)
    rec.send_blueprint(blueprint, make_active=True, make_default=True)
    rr.send_chunks(RrdReader(path).stream(), recording=rec)
    rec.flush()
    if serve:
        _LIVE.append(rec)
        log.info("serving %s at %s", path.name, url)
    else:
        rec.disconnect()
    return url


def write_throw_recording(review: ThrowReview, path: str | os.PathLike[str], *,
                          connect: str | bool | None = None, serve: bool = False,
                          settings: RecordingSettings | None = None,
                          review_dir: str | os.PathLike[str] | None = None) -> RecordingOutput:
    """Write a throw's rerun recording (``.rrd``), atomically.

    Parameters
    ----------
    review : ThrowReview
        What to show.
    path : str or os.PathLike
        Output ``.rrd``; its folder must exist.
    connect : bool or str, optional
        Also send the recording to a running viewer: True or ``""`` for rerun's default URL, or
        a ``rerun+http://HOST:PORT/proxy`` URL (``rerun --connect``'s convention).
    serve : bool, default False
        Also serve it over gRPC from this process (``RecordingOutput.url``); the process must
        stay alive for a viewer to connect.
    settings : RecordingSettings, optional
    review_dir : str or os.PathLike, optional
        Keep the AV1 review copies in this folder (default: a temporary folder, removed; the
        copies are embedded in the recording either way).

    Returns
    -------
    RecordingOutput

    Raises
    ------
    TypeError, ValueError
        For arguments of the wrong kind. A camera whose footage cannot be read does not raise:
        the recording says why it is missing.
    """
    if not isinstance(review, ThrowReview):
        raise TypeError(f"review: expected a ThrowReview, got {type(review).__name__}")
    settings = settings or RecordingSettings()
    if not isinstance(settings, RecordingSettings):
        raise TypeError(f"settings: expected RecordingSettings, got {type(settings).__name__}")
    path = Path(path)
    if path.suffix != ".rrd":
        raise ValueError(f"path: expected a .rrd file name, got {path}")
    started = time.perf_counter()
    with contextlib.ExitStack() as stack:
        if review_dir is None:
            folder = Path(stack.enter_context(tempfile.TemporaryDirectory(prefix="trackkit-review-")))
        else:
            folder = Path(review_dir)
            folder.mkdir(parents=True, exist_ok=True)
        copies, errors = _review_copies(review, settings, folder)
        start = _timeline_start(review, copies, settings)
        tmp = stack.enter_context(atomic_path(path))
        rec = rr.RecordingStream(APPLICATION_ID, recording_id=f"throw-{review.throw}")
        rec.set_sinks(rr.FileSink(str(tmp)))
        logger = _ThrowLogger(rec, review, settings, start=start)
        logger.log_field()
        cameras = {}
        for role in ROLES:
            camera = review.camera(role)
            cameras[role] = logger.log_camera(camera, copies.get(role), errors.get(role, ""))
        logger.log_simulated()
        logger.log_measured()
        logger.log_documents(cameras)
        blueprint = throw_blueprint(review, cameras, start=start)
        rec.send_blueprint(blueprint, make_active=True, make_default=True)
        rec.flush()
        rec.disconnect()
    url = _live(path, APPLICATION_ID, f"throw-{review.throw}", blueprint, connect, serve)
    seconds = time.perf_counter() - started
    log.info("%s: throw %s recording written in %.2f s (cameras: %s)", path, review.throw, seconds,
             ", ".join(f"{r}={'ok' if s == 'video' else 'missing'}" for r, s in cameras.items()))
    return RecordingOutput(path=path, seconds=seconds, url=url, cameras=cameras, start=start)


def _review_copies(review: ThrowReview, settings: RecordingSettings, folder: Path) -> tuple[dict, dict]:
    """AV1 review copies of every camera with footage, in parallel; errors become reasons."""
    copies: dict[str, _Copy] = {}
    errors: dict[str, str] = {}
    todo = [review.camera(role) for role in ROLES if review.camera(role).present]
    if not todo:
        return copies, errors
    with concurrent.futures.ThreadPoolExecutor(max_workers=min(settings.jobs, len(todo))) as pool:
        futures = {pool.submit(_make_copy, camera, review, settings, folder): camera.role for camera in todo}
        for future in concurrent.futures.as_completed(futures):
            role = futures[future]
            try:
                copies[role] = future.result()
            except (tkvideo.VideoError, OSError, ValueError) as exc:
                errors[role] = f"footage could not be read: {exc}"
                log.warning("throw %s, %s camera: %s", review.throw, role, errors[role])
    return copies, errors


# ------------------------------------------------------------------------------- session
_THROW_COLORS = [(80, 140, 255), (255, 120, 60), (90, 210, 110), (230, 80, 200), (250, 210, 60),
                 (60, 210, 220), (180, 120, 255), (255, 90, 110), (150, 200, 60), (200, 160, 110)]


def session_blueprint(reviews: Sequence[ThrowReview]) -> rrb.Blueprint:
    """Layout of a session recording: all throws in one field, each throw in its own small
    field view, speed and height of every throw, and the parameter table."""
    throws = [r.throw for r in reviews]
    per_throw = [rrb.Spatial3DView(origin="world", name=f"throw {t}",
                                   contents=[f"+ /world/throws/{t}/**", "+ /world/field/**"])
                 for t in throws]
    reach = 80.0
    ends = [r.simulated.position[-1] for r in reviews if r.simulated is not None]
    if ends:
        reach = max(20.0, max(float(np.hypot(e[0], e[1])) for e in ends))
    all_view = rrb.Spatial3DView(
        origin="world", name="all throws",
        eye_controls=rrb.EyeControls3D(kind="Orbital", position=[-0.3 * reach, -0.6 * reach, 0.5 * reach],
                                       look_target=[0.5 * reach, 0.0, 0.0], eye_up=[0.0, 0.0, 1.0]),
        line_grid=rrb.LineGrid3D(visible=True, spacing=10.0))
    layout = rrb.Horizontal(
        rrb.Vertical(all_view, rrb.Grid(*per_throw) if per_throw else rrb.TextDocumentView(origin="info/session"),
                     row_shares=[1.4, 1.0]),
        rrb.Vertical(rrb.TimeSeriesView(origin="plots/speed", name="speed (m/s)"),
                     rrb.TimeSeriesView(origin="plots/height", name="height (m)"),
                     rrb.TextDocumentView(origin="info/session", name="release parameters"),
                     row_shares=[1.0, 1.0, 1.6]),
        column_shares=[1.6, 1.0],
    )
    return rrb.Blueprint(layout, rrb.BlueprintPanel(state="collapsed"), rrb.SelectionPanel(state="collapsed"),
                         rrb.TimePanel(timeline=TIMELINE, state="collapsed", play_state="paused"),
                         auto_views=False)


def session_markdown(reviews: Sequence[ThrowReview]) -> str:
    """One row per throw: every release parameter (value ± uncertainty) and the missing cameras."""
    names: list[str] = []
    for review in reviews:
        names += [n for n in review.parameters if n not in names]
    header = "| throw | " + " | ".join(_PARAMETER_LABELS.get(n, (n, ""))[0] + f" (`{n}`)" for n in names) + \
             " | length (sim) | missing cameras |"
    lines = ["# Session", "", header, "|" + "---|" * (len(names) + 3)]
    for review in reviews:
        cells = []
        for name in names:
            p = review.parameters.get(name)
            cells.append("—" if p is None or not math.isfinite(p.value)
                         else f"{_fmt(p.value)} ± {_fmt(p.uncertainty)}")
        sim = review.simulated
        length = "—" if sim is None else f"{math.hypot(*(sim.position[-1, :2] - sim.position[0, :2])):.1f} m"
        missing = ", ".join(review.missing_cameras) or "none"
        lines.append(f"| {review.throw} | " + " | ".join(cells) + f" | {length} | {missing} |")
    return "\n".join(lines) + "\n"


def write_session_recording(reviews: Iterable[ThrowReview], path: str | os.PathLike[str], *,
                            connect: str | bool | None = None, serve: bool = False) -> RecordingOutput:
    """Write a session recording that lays all throws side by side.

    Each throw's simulated and measured paths, disc, Monte Carlo landings and area go under
    ``world/throws/<throw>/``; speed and height under ``plots/{speed,height}/<throw>``; a table
    of every throw's parameters in ``info/session``. Footage is not included (it is in each
    throw's own recording).

    Parameters
    ----------
    reviews : iterable of ThrowReview
    path : str or os.PathLike
        Output ``.rrd``.
    connect, serve : see :func:`write_throw_recording`.

    Returns
    -------
    RecordingOutput
    """
    reviews = list(reviews)
    for i, review in enumerate(reviews):
        if not isinstance(review, ThrowReview):
            raise TypeError(f"reviews[{i}]: expected a ThrowReview, got {type(review).__name__}")
    ids = [r.throw for r in reviews]
    if len(set(ids)) != len(ids):
        raise ValueError(f"reviews: throw ids must be unique, got {ids}")
    path = Path(path)
    if path.suffix != ".rrd":
        raise ValueError(f"path: expected a .rrd file name, got {path}")
    started = time.perf_counter()
    blueprint = session_blueprint(reviews)
    recording_id = "session-" + "-".join(ids)[:80]
    with atomic_path(path) as tmp:
        rec = rr.RecordingStream(SESSION_APPLICATION_ID, recording_id=recording_id)
        rec.set_sinks(rr.FileSink(str(tmp)))
        rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        rec.log("world/field/release_point", rr.Points3D([[0.0, 0.0, 0.0]], radii=rr.Radius.ui_points(5.0),
                                                         colors=[_COLORS["release"]]), static=True)
        for i, review in enumerate(reviews):
            _log_session_throw(rec, review, _THROW_COLORS[i % len(_THROW_COLORS)])
        rec.log("info/session", rr.TextDocument(session_markdown(reviews), media_type="text/markdown"), static=True)
        rec.send_blueprint(blueprint, make_active=True, make_default=True)
        rec.flush()
        rec.disconnect()
    url = _live(path, SESSION_APPLICATION_ID, recording_id, blueprint, connect, serve)
    seconds = time.perf_counter() - started
    log.info("%s: session recording of %d throws written in %.2f s", path, len(reviews), seconds)
    return RecordingOutput(path=path, seconds=seconds, url=url,
                           cameras={r.throw: r.missing_cameras for r in reviews})


def _log_session_throw(rec: rr.RecordingStream, review: ThrowReview, color) -> None:
    base = f"world/throws/{review.throw}"
    sim = review.simulated
    if sim is not None:
        rec.log(f"{base}/simulated", rr.LineStrips3D([sim.position], colors=[color], radii=rr.Radius.ui_points(2.0),
                                                     labels=[f"{review.throw} simulated"]), static=True)
        rec.send_columns(f"{base}/disc", indexes=[_time_column(sim.t)],
                         columns=rr.Transform3D.columns(translation=sim.position))
        rec.log(f"{base}/disc/marker", rr.Points3D([[0.0, 0.0, 0.0]], colors=[color],
                                                   radii=rr.Radius.ui_points(6.0)), static=True)
        mesh = _disc_mesh(review.disc_diameter)
        if mesh is not None:
            rec.log(f"{base}/disc/body", rr.Mesh3D(vertex_positions=mesh[0], triangle_indices=mesh[1],
                                                   vertex_normals=mesh[2], albedo_factor=color), static=True)
        rec.log(f"{base}/disc/body/normal", rr.Arrows3D(vectors=[[0.0, 0.0, 1.0]], colors=[color], radii=0.03),
                static=True)
        rec.send_columns(f"{base}/disc/body", indexes=[_time_column(sim.t)],
                         columns=rr.Transform3D.columns(mat3x3=np.transpose(sim.body_axes, (0, 2, 1))))
        for quantity, values in (("speed", sim.speed), ("height", sim.position[:, 2])):
            entity = f"plots/{quantity}/{review.throw}"
            rec.log(entity, rr.SeriesLines(colors=[color], names=[f"throw {review.throw}"], widths=[2.0]), static=True)
            rec.send_columns(entity, indexes=[_time_column(sim.t)],
                             columns=rr.Scalars.columns(scalars=np.asarray(values, dtype=np.float64)))
    if review.measured_xy is not None and len(review.measured_xy):
        xyz = np.column_stack([review.measured_xy, np.full(len(review.measured_xy), 0.05)])
        strips = _split_finite(xyz)
        if strips:
            rec.log(f"{base}/measured", rr.LineStrips3D(strips, colors=[_COLORS["measured"]],
                                                        radii=rr.Radius.ui_points(1.5),
                                                        labels=[f"{review.throw} measured"]), static=True)
    if review.landing is not None and len(review.landing):
        rec.log(f"{base}/monte_carlo/landing",
                rr.Points3D(np.column_stack([review.landing, np.full(len(review.landing), 0.02)]),
                            radii=rr.Radius.ui_points(1.2), colors=[color]), static=True)
    if review.landing_area is not None and len(review.landing_area) >= 2:
        ring = review.landing_area
        rec.log(f"{base}/monte_carlo/area",
                rr.LineStrips3D([np.column_stack([ring, np.full(len(ring), 0.03)])], colors=[color],
                                radii=rr.Radius.ui_points(1.5)), static=True)
