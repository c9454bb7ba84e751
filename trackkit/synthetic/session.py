"""Write a complete synthetic session folder with its ground truth (``trackkit sample``).

The folder is in the session input contract (``docs/session.md``): ``session.toml`` with the
calibration keys of ``calibration.session`` plus the session keys of this project, the
calibration footage ``trackkit calibrate`` consumes, per throw the four videos, and the truth
(``truth.csv``, ``truth/cameras.toml``, ``throws/NN/truth/*``). Same seed, same files.
"""

from __future__ import annotations

import logging
import math
import shutil
import time
import tomllib
from dataclasses import dataclass, field
from fractions import Fraction
from pathlib import Path

import cv2
import numpy as np
import pandas as pd
import tomli_w
from scipy.spatial.transform import Rotation
from tqdm import tqdm

import simcore
from calibration import Camera, rodrigues
from calibration import synthetic as calsyn
from calibration.board import Board
from calibration.files import save_cameras
from trackkit.columns import (MESSAGE, RELEASE_COLUMNS, RELEASE_PARAMETERS, SIMULATED_PATH_COLUMNS, STATUS, THROW,
                              uncertainty_column)
from trackkit.io import atomic_write_text
from trackkit.synthetic.disc import DISC_COLOURS, DiscModel, DiscTrack, parse_colour
from trackkit.synthetic.presets import RenderPreset, get_preset
from trackkit.synthetic.render import (CameraEffects, DroneGround, FrameTruth, NearView, render_drone_clip,
                                      render_near_clip)
from trackkit.synthetic.rig import NEAR_ROLES, study_cameras
from trackkit.synthetic.scene import CONE_RADIUS, Scene
from trackkit.synthetic.thrower import HANDEDNESS, STYLES, ThrowerBody, ThrowerMotion
from trackkit.synthetic.throws import ThrowSpec, sample_throw, sample_wind
from trackkit.video import VideoWriter

logger = logging.getLogger(__name__)

__all__ = ["write_session", "SessionTruth", "ThrowTruth", "CAMERA_ROLES", "GENERATOR", "DISC_PIXEL_COLUMNS"]

#: Camera names (= roles) of a synthetic session, in the order they are rendered.
CAMERA_ROLES = ("back", "side", "ground", "drone")
#: ``[session].generator`` of a synthetic session.
GENERATOR = "trackkit sample"
#: Columns of ``throws/NN/truth/disc_pixels.csv``.
DISC_PIXEL_COLUMNS = ("camera", "frame", "pts", "t", "x", "y", "z", "u", "v", "in_image", "visible_fraction",
                      "visible", "phase")
#: Columns of ``throws/NN/truth/drone_cameras.csv``.
DRONE_CAMERA_COLUMNS = ("frame", "pts", "rx", "ry", "rz", "tx", "ty", "tz", "x", "y", "z")
#: The calibration board of synthetic sessions (the size a real session would use outdoors).
BOARD = Board("charuco", 9, 6, 0.1, 0.075, "5X5_100")
_PHASES = ("held", "flying", "landed")
_FLOAT = "%.9g"
_DRONE_HEIGHT = 100.0
_DRONE_CENTRE_X = 55.0
_CREATED = "2000-01-01T00:00:00+00:00"  # fixed: same seed, same files


@dataclass(frozen=True)
class ThrowTruth:
    """Truth of one synthetic throw.

    Attributes
    ----------
    throw : str
        Throw id (``"01"``), also its folder name under ``throws/``.
    release : simcore.ReleaseParameters
    wind : simcore.Wind
    disc : str
    trajectory : simcore.Trajectory
        The simulated flight, field frame.
    release_times : dict of str to float
        Video time of the release per camera, s (each video's own PTS clock).
    folder : pathlib.Path
    """

    throw: str
    release: simcore.ReleaseParameters
    wind: simcore.Wind
    disc: str
    trajectory: simcore.Trajectory
    release_times: dict[str, float]
    folder: Path


@dataclass(frozen=True)
class SessionTruth:
    """What :func:`write_session` wrote and the truth it rendered.

    Attributes
    ----------
    path : pathlib.Path
        The session folder.
    seed : int
    preset : str
    cameras : dict of str to calibration.Camera
        The true cameras (the drone at its calibration pose).
    throws : tuple of ThrowTruth
    truth : pandas.DataFrame
        ``truth.csv``: :data:`trackkit.columns.RELEASE_COLUMNS`, one row per throw.
    timings : dict
        Wall-clock seconds: ``setup`` (backgrounds, field texture, calibration footage) and
        ``throws`` (list, one per throw).
    """

    path: Path
    seed: int
    preset: str
    cameras: dict[str, Camera]
    throws: tuple[ThrowTruth, ...]
    truth: pd.DataFrame = field(repr=False)
    timings: dict = field(default_factory=dict, repr=False, compare=False)


# ------------------------------------------------------------------------------------ helpers
def _rng(seed: int, *key: int) -> np.random.Generator:
    """Independent generator for one purpose: adding throws does not change the earlier ones."""
    return np.random.default_rng(np.random.SeedSequence(seed, spawn_key=tuple(key)))


def _write_csv(path: Path, frame: pd.DataFrame) -> None:
    atomic_write_text(path, frame.to_csv(index=False, float_format=_FLOAT, lineterminator="\n"))


def _write_toml(path: Path, document: dict) -> None:
    atomic_write_text(path, tomli_w.dumps(document))


def _round(value: float, digits: int = 9) -> float:
    return float(f"{float(value):.{digits}g}")


def _ground_control(rng: np.random.Generator) -> list[tuple[str, float, float]]:
    """Surveyed cone positions (field m) spread over the drone's view of the field."""
    layout = [(-6.0, 18.0), (-6.0, -18.0), (30.0, 30.0), (30.0, -30.0), (65.0, 32.0), (65.0, -32.0),
              (100.0, 28.0), (100.0, -28.0), (118.0, 12.0), (118.0, -12.0)]
    return [(f"c{i + 1:02d}", _round(x + rng.uniform(-2, 2), 4), _round(y + rng.uniform(-2, 2), 4))
            for i, (x, y) in enumerate(layout)]


def _facing_board_pose(camera: Camera, distance: float) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """A "surveyed" field pose of the board standing ``distance`` m in front of ``camera``, facing it.

    Returns ``board_origin`` (m, rounded to mm) and ``board_rotation_deg`` (rounded to 0.1 deg) as
    written to session.toml: ``X_field = Rz(c) Ry(b) Rx(a) X_board + origin``.
    """
    right, down, forward = camera.R
    R_fb = np.column_stack([right, -down, -forward])
    angles = np.round(Rotation.from_matrix(R_fb).as_euler("xyz", degrees=True), 1)
    R_fb = Rotation.from_euler("xyz", angles, degrees=True).as_matrix()
    centre = camera.center + distance * forward
    origin = centre - R_fb @ np.array([BOARD.width / 2, BOARD.height / 2, 0.0])
    return tuple(float(v) for v in np.round(origin, 3)), tuple(float(v) for v in angles)


def _board_distance(camera: Camera, fraction: float) -> float:
    """Distance (m) at which the board spans ``fraction`` of the image width."""
    return float(camera.K[0, 0] * BOARD.width / (fraction * camera.size[0]))


# ------------------------------------------------------------------------------ calibration
#: x264 settings of every synthetic video. Without MB-tree (which camera hardware encoders do not
#: have either) libx264 gives the same bytes for the same frames; with it, it does not.
X264_PARAMS = "mbtree=0:rc-lookahead=10"


def _writer(path: Path, fps: float, *, bitrate: int | None = None, crf: int | None = None,
            preset: str = "veryfast") -> VideoWriter:
    """The project's VideoWriter with :data:`X264_PARAMS` set on its encoder."""
    return VideoWriter(path, fps=Fraction(fps).limit_denominator(1001), bitrate=bitrate, crf=crf,
                       preset=preset, encoder_options={"x264-params": X264_PARAMS})


def _write_frames(path: Path, frames, fps: float) -> None:
    """Calibration footage through the project's writer (H.264, constant quality, exact frame times)."""
    with _writer(path, fps, crf=21) as writer:
        for image in frames:
            # as three channels: the grey -> yuv420p path of the scaler leaves the chroma planes
            # to chance (different files from the same frames)
            writer.write(cv2.cvtColor(image, cv2.COLOR_GRAY2BGR) if image.ndim == 2 else image)


def _write_calibration(session: Path, cameras: dict[str, Camera], preset: RenderPreset, rng: np.random.Generator,
                       drone_frame: np.ndarray) -> dict[str, dict]:
    """Board footage for every camera and the drone's ground video; returns the camera tables.

    Intrinsics: the board moved around in front of the camera (``random_board_poses`` of the
    calibration package, spread to the image corners). Extrinsics of the near cameras: the
    board standing at a surveyed field pose in front of the camera (its pose goes to
    session.toml). Drone: a few frames of the field from the hover pose, where the cones of
    ``[[ground_control]]`` are found.
    """
    folder = session / "calibration"
    folder.mkdir(parents=True, exist_ok=True)
    tables: dict[str, dict] = {}
    for name in CAMERA_ROLES:
        camera = cameras[name]
        mode = preset.drone if name == "drone" else preset.near
        intrinsic = camera.with_pose(np.zeros(3), np.zeros(3))
        poses = calsyn.random_board_poses(intrinsic, BOARD, preset.calibration_poses, rng)
        _write_frames(folder / f"{name}_intrinsics.mp4",
                      calsyn.render_board_frames(intrinsic, BOARD, calsyn.hold_poses(poses, preset.calibration_hold),
                                                 rng=rng), mode.fps)
        table = {"role": camera.role, "lens": camera.lens, "model": camera.model,
                 "intrinsics": f"calibration/{name}_intrinsics.mp4"}
        if name == "drone":
            _write_frames(folder / "drone_ground.mp4", [drone_frame] * 3, mode.fps)
            table["height"] = _DRONE_HEIGHT
            table["ground_video"] = "calibration/drone_ground.mp4"
        else:
            origin, rotation = _facing_board_pose(camera, _board_distance(camera, 0.3))
            pose = calsyn.board_pose_in_field(camera, origin, rotation)
            _write_frames(folder / f"{name}_extrinsics.mp4", calsyn.render_board_frames(camera, BOARD, [pose] * 4, rng=rng),
                          mode.fps)
            table["extrinsics"] = {"board": f"calibration/{name}_extrinsics.mp4", "board_origin": list(origin),
                                   "board_rotation_deg": list(rotation)}
        tables[name] = table
    return tables


# ------------------------------------------------------------------------------ one throw
def _simulate(spec_rng: np.random.Generator, disc: simcore.Disc, disc_name: str, wind: simcore.Wind,
              handedness: str, style: str) -> tuple[ThrowSpec, simcore.Trajectory]:
    for _ in range(20):
        spec = sample_throw(spec_rng, disc=disc_name, session_wind=wind, handedness=handedness, style=style)
        try:
            trajectory = simcore.simulate(disc, spec.release, spec.wind)
        except simcore.FlightError as exc:
            logger.info("redrawing a throw that did not land: %s", exc)
            continue
        if trajectory.flight_time > 0.5:
            return spec, trajectory
    raise RuntimeError("could not draw a throw that lands; check the disc record")


def _release_row(throw: str, spec: ThrowSpec, fps: float) -> dict:
    r = spec.release
    values = {
        "speed_mps": r.speed, "pitch_deg": math.degrees(r.pitch), "nose_deg": math.degrees(r.nose),
        "roll_deg": math.degrees(r.roll), "yaw_deg": math.degrees(r.yaw), "spin_radps": r.spin,
        "spin_frames_per_rev": fps * 2 * math.pi / r.spin,
    }
    row: dict = {THROW: throw}
    for name in RELEASE_PARAMETERS:
        row[name] = values[name]
        row[uncertainty_column(name)] = 0.0
    row[STATUS] = "ok"
    row[MESSAGE] = "synthetic ground truth"
    return row


def _truth_rows(camera: str, truths: list[FrameTruth]) -> pd.DataFrame:
    return pd.DataFrame({
        "camera": camera,
        "frame": [f.frame for f in truths],
        "pts": [f.pts for f in truths],
        "t": [f.t for f in truths],
        "x": [f.position[0] for f in truths],
        "y": [f.position[1] for f in truths],
        "z": [f.position[2] for f in truths],
        "u": [f.pixel[0] for f in truths],
        "v": [f.pixel[1] for f in truths],
        "in_image": [int(f.in_image) for f in truths],
        "visible_fraction": [f.visible_fraction for f in truths],
        "visible": [int(f.visible) for f in truths],
        "phase": [_PHASES[f.phase] for f in truths],
    }, columns=list(DISC_PIXEL_COLUMNS))


def _encode(path: Path, frames, mode, preset: RenderPreset, label: str, total: int) -> list[FrameTruth]:
    truths: list[FrameTruth] = []
    with _writer(path, mode.fps, bitrate=int(mode.bitrate), preset=preset.x264_preset) as writer:
        for image, truth in tqdm(frames, total=total, desc=label, unit="frame", leave=False, disable=None):
            writer.write(image)
            truths.append(truth)
    return truths


def _render_throw(session: Path, index: int, spec: ThrowSpec, trajectory: simcore.Trajectory,
                  views: dict[str, NearView], cameras: dict[str, Camera], ground: calsyn.GroundScene, scene: Scene,
                  model: DiscModel, preset: RenderPreset, handedness: str, style: str, rng: np.random.Generator,
                  seed: int) -> ThrowTruth:
    throw = f"{index:02d}"
    folder = session / "throws" / throw
    (folder / "truth").mkdir(parents=True, exist_ok=True)
    release = spec.release
    axes = simcore.frames.body_axes(simcore.release_attitude(release))
    release_point = np.array([release.release_position[0], release.release_position[1], release.release_height])
    body = ThrowerBody.random(_rng(seed, 3))  # the same player throws every throw
    thrower = ThrowerMotion(release_point, simcore.release_velocity(release), axes, model.radius,
                            handedness=handedness, style=style, body=body, pull_time=spec.pull_time)
    track = DiscTrack(trajectory, thrower, spin0=float(rng.uniform(-math.pi, math.pi)))
    release_times: dict[str, float] = {}
    pixel_tables = []
    timing: dict[str, dict] = {}
    near = preset.near
    for name in NEAR_ROLES:
        lead = float(rng.uniform(*near.lead))
        tail = float(rng.uniform(*near.tail))
        count = int(round((lead + tail) * near.fps))
        effects = CameraEffects(near.size, near.noise, rng, count / near.fps)
        frames = render_near_clip(views[name], track, model, -lead, count, near, effects,
                                  supersample=preset.supersample, motion_samples=preset.motion_samples)
        truths = _encode(folder / f"{name}.mp4", frames, near, preset, f"throw {throw} {name}", count)
        release_times[name] = lead
        timing[name] = {"release_time": _round(lead), "release_frame": _round(lead * near.fps),
                        "start_field_time": _round(-lead), "fps": near.fps, "frames": count,
                        "exposure": near.exposure, "readout": near.readout if near.readout is not None else 0.0}
        pixel_tables.append(_truth_rows(name, truths))
    drone = preset.drone
    lead = float(rng.uniform(*drone.lead))
    end = trajectory.flight_time + float(rng.uniform(*drone.tail))
    count = int(math.ceil((lead + end) * drone.fps))
    # the drone has drifted since it was calibrated: start from a slightly different hover pose
    base = cameras["drone"]
    turn = Rotation.from_euler("z", rng.uniform(-2.0, 2.0), degrees=True).as_matrix()
    R0 = base.R @ turn.T
    centre0 = base.center + np.array([rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(-0.3, 0.3)])
    start_camera = base.with_pose(rodrigues(R0), -R0 @ centre0)
    drone_cameras = calsyn.drifting_drone_cameras(start_camera, count, drone.fps, rng, drift_mps=0.3, yaw_dps=0.8,
                                                  tilt_deg=0.3)
    renderer = DroneGround(ground, base)
    backgrounds = (renderer.render(camera) for camera in drone_cameras)
    effects = CameraEffects(drone.size, drone.noise, rng, count / drone.fps)
    frames = render_drone_clip(drone_cameras, backgrounds, track, model, -lead, drone, effects, scene.sun,
                               supersample=max(preset.supersample, 4))
    truths = _encode(folder / "drone.mp4", frames, drone, preset, f"throw {throw} drone", count)
    release_times["drone"] = lead
    timing["drone"] = {"release_time": _round(lead), "release_frame": _round(lead * drone.fps),
                       "start_field_time": _round(-lead), "fps": drone.fps, "frames": count,
                       "exposure": drone.exposure, "readout": drone.readout if drone.readout is not None else 0.0}
    pixel_tables.append(_truth_rows("drone", truths))
    # ---- truth files
    path = trajectory.to_frame()[list(SIMULATED_PATH_COLUMNS)]
    _write_csv(folder / "truth" / "path.csv", path)
    _write_csv(folder / "truth" / "disc_pixels.csv", pd.concat(pixel_tables, ignore_index=True))
    poses = np.array([np.r_[c.rvec, c.tvec, c.center] for c in drone_cameras])
    drone_table = pd.DataFrame(poses, columns=list(DRONE_CAMERA_COLUMNS[2:]))
    drone_table.insert(0, "pts", np.arange(count) / drone.fps)
    drone_table.insert(0, "frame", np.arange(count))
    _write_csv(folder / "truth" / "drone_cameras.csv", drone_table)
    _write_toml(folder / "truth" / "release_times.toml", timing)
    degrees = release.degrees()
    landing = trajectory.landing_point
    _write_toml(folder / "truth" / "throw.toml", {
        "throw": throw,
        "disc": spec.disc,
        "mass": _round(trajectory.disc.mass),
        "handedness": handedness,
        "style": style,
        "release": {
            "speed_mps": _round(degrees["speed"]), "spin_radps": _round(degrees["spin"]),
            "pitch_deg": _round(degrees["pitch"]), "roll_deg": _round(degrees["roll"]),
            "hyzer_deg": _round(spec.hyzer_deg), "nose_deg": _round(degrees["nose"]),
            "yaw_deg": _round(degrees["yaw"]), "release_height": _round(degrees["release_height"]),
            "spin_direction": int(release.spin_direction),
            "release_position": [float(v) for v in release.release_position],
            "line_angle_deg": _round(math.degrees(track.spin0)),
            "pull_time": _round(spec.pull_time),
        },
        "wind": {"speed_mps": _round(spec.wind.speed), "direction_deg": _round(math.degrees(spec.wind.direction)),
                 "profile": spec.wind.profile, "reference_height": spec.wind.reference_height},
        "flight": {"flight_time": _round(trajectory.flight_time), "landing_x": _round(landing[0]),
                   "landing_y": _round(landing[1]), "length": _round(trajectory.length),
                   "max_height": _round(trajectory.max_height)},
    })
    return ThrowTruth(throw=throw, release=release, wind=spec.wind, disc=spec.disc, trajectory=trajectory,
                      release_times=release_times, folder=folder)


# ------------------------------------------------------------------------------ the session
def _prepare_folder(out_dir: Path, overwrite: bool) -> None:
    if out_dir.exists():
        if not out_dir.is_dir():
            raise ValueError(f"out_dir {out_dir}: exists and is not a folder")
        if any(out_dir.iterdir()):
            toml = out_dir / "session.toml"
            synthetic = False
            if toml.is_file():
                try:
                    synthetic = tomllib.loads(toml.read_text(encoding="utf-8")).get("session", {}).get("generator") == GENERATOR
                except tomllib.TOMLDecodeError:
                    synthetic = False
            if not (overwrite and synthetic):
                raise ValueError(
                    f"out_dir {out_dir}: folder is not empty; give an empty or new folder"
                    + ("" if not synthetic else " (or overwrite=True to replace this synthetic session)"))
            for child in ("throws", "calibration", "truth"):
                shutil.rmtree(out_dir / child, ignore_errors=True)
            for child in ("session.toml", "truth.csv"):
                (out_dir / child).unlink(missing_ok=True)
    out_dir.mkdir(parents=True, exist_ok=True)


def write_session(out_dir, *, seed: int = 0, throws: int = 2, preset: str | RenderPreset = "sample",
                  handedness: str = "right", style: str = "backhand", disc: str | None = None,
                  color=None, overwrite: bool = False) -> SessionTruth:
    """Render a synthetic four-camera session of ``throws`` throws with its ground truth.

    Parameters
    ----------
    out_dir : str or os.PathLike
        Session folder to create (new or empty).
    seed : int
        Everything random (scene, cameras, throws, noise) follows from it: same seed, same files.
    throws : int
        Number of throws (1-99).
    preset : str or RenderPreset
        ``"sample"`` (960x540 near cameras, 1280x720 drone), ``"full"`` (2704x1520 at 240 fps,
        3840x2160 at 30 fps) or ``"tiny"`` (tests); see :mod:`trackkit.synthetic.presets`. A
        :class:`RenderPreset` can change anything, e.g. a rolling shutter:
        ``PRESETS["sample"].with_rolling_shutter(0.004)`` (readout s).
    handedness : {"right", "left"}
    style : {"backhand", "forehand"}
    disc : str, optional
        Library disc (``dd2``, ``cd1``, ``cd5``, ``fd2`` or an alias); drawn from the library
        (one for the session) when omitted.
    color : str or (r, g, b), optional
        Disc colour (a name of :data:`trackkit.synthetic.disc.DISC_COLOURS` or RGB 0-255);
        drawn at random when omitted.
    overwrite : bool
        Replace an existing synthetic session in ``out_dir`` (never any other folder content).

    Returns
    -------
    SessionTruth

    Raises
    ------
    ValueError
        Bad arguments, an unknown disc or preset, or a non-empty ``out_dir``.
    """
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"seed: expected an integer >= 0, got {seed!r}")
    if isinstance(throws, bool) or not isinstance(throws, (int, np.integer)) or not 1 <= throws <= 99:
        raise ValueError(f"throws: expected an integer 1-99, got {throws!r}")
    if handedness not in HANDEDNESS:
        raise ValueError(f"handedness: expected one of {HANDEDNESS}, got {handedness!r}")
    if style not in STYLES:
        raise ValueError(f"style: expected one of {STYLES}, got {style!r}")
    render_preset = get_preset(preset)
    seed = int(seed)
    session_rng = _rng(seed, 0)
    if disc is None:
        disc_name = str(session_rng.choice(sorted(simcore.LIBRARY)))
    else:
        disc_name = simcore.discs.resolve_disc_name(disc) if isinstance(disc, str) else None
        if disc_name is None:
            raise ValueError(f"disc: expected a library disc name, got {disc!r}")
    colour_value = parse_colour(color) if color is not None else DISC_COLOURS[str(session_rng.choice(sorted(DISC_COLOURS)))]
    disc_record = simcore.load_disc(disc_name)
    out_dir = Path(out_dir)
    _prepare_folder(out_dir, overwrite)
    clock = time.perf_counter()
    timings: dict = {"throws": []}
    logger.info("writing synthetic session %s (seed %d, %d throws, preset %s)", out_dir, seed, throws, render_preset.name)

    # ---- the field and the cameras (fixed for the session)
    gcps = _ground_control(_rng(seed, 1))
    scene = Scene.random(_rng(seed, 2), np.array([[x, y] for _, x, y in gcps]), field_centre=(_DRONE_CENTRE_X, 0.0))
    hand = 1.0 if handedness == "right" else -1.0
    body_side = -hand if style == "backhand" else hand
    cameras = study_cameras(render_preset.near.size, render_preset.drone.size, _rng(seed, 4), body_side=body_side,
                            drone_height=_DRONE_HEIGHT, drone_centre_x=_DRONE_CENTRE_X,
                            model_near=f"action camera {render_preset.near.size[0]}x{render_preset.near.size[1]} "
                                       f"{render_preset.near.fps:g} fps wide",
                            model_drone=f"drone camera {render_preset.drone.size[0]}x{render_preset.drone.size[1]} "
                                        f"{render_preset.drone.fps:g} fps")
    views = {name: NearView.build(cameras[name], scene) for name in tqdm(NEAR_ROLES, desc="backgrounds", leave=False,
                                                                          disable=None)}
    drone_cam = cameras["drone"]
    ground_px = _DRONE_HEIGHT / drone_cam.K[0, 0]  # metres per drone pixel on the ground
    size = 1.25 * _DRONE_HEIGHT * drone_cam.size[0] / drone_cam.K[0, 0] + 30.0
    extent = (_DRONE_CENTRE_X - size / 2, -size / 2, size)
    resolution = 0.7 * ground_px
    texture = scene.top_view((extent[0], extent[0] + size), (extent[1], extent[1] + size), resolution)
    ground = calsyn.GroundScene(texture=np.ascontiguousarray(texture[..., ::-1]), extent=extent,
                                cones=tuple(calsyn.Cone(n, x, y, radius=CONE_RADIUS) for n, x, y in gcps))
    drone_frame = next(iter(calsyn.render_drone_frames([drone_cam], ground, noise=1.5, blur=0.4,
                                                       rng=_rng(seed, 5))))
    camera_tables = _write_calibration(out_dir, cameras, render_preset, _rng(seed, 6), drone_frame)

    timings["setup"] = time.perf_counter() - clock
    logger.info("session setup (backgrounds, field texture, calibration footage): %.1f s", timings["setup"])

    # ---- the throws
    model = DiscModel.build(disc_record.diameter, colour_value)
    session_wind = sample_wind(_rng(seed, 7))
    results: list[ThrowTruth] = []
    rows = []
    for index in tqdm(range(1, throws + 1), desc="throws", leave=False, disable=None):
        clock = time.perf_counter()
        spec, trajectory = _simulate(_rng(seed, 100, index), disc_record, disc_name, session_wind, handedness, style)
        truth = _render_throw(out_dir, index, spec, trajectory, views, cameras, ground, scene, model, render_preset,
                              handedness, style, _rng(seed, 200, index), seed)
        results.append(truth)
        rows.append(_release_row(truth.throw, spec, render_preset.near.fps))
        timings["throws"].append(time.perf_counter() - clock)
        logger.info("throw %s: %.1f m/s, landed at (%.1f, %.1f) m after %.2f s; rendered in %.1f s", truth.throw,
                    spec.release.speed, *trajectory.landing_point, trajectory.flight_time, timings["throws"][-1])

    # ---- session files and truth
    truth_table = pd.DataFrame(rows, columns=list(RELEASE_COLUMNS))
    _write_csv(out_dir / "truth.csv", truth_table)
    (out_dir / "truth").mkdir(exist_ok=True)
    save_cameras(out_dir / "truth" / "cameras.toml", [cameras[name] for name in CAMERA_ROLES],
                 {"created": _CREATED, "session": out_dir.name, "source": "true cameras of the synthetic session"})
    document = _session_document(out_dir, seed, render_preset, handedness, style, disc_name, disc_record,
                                 colour_value, session_wind, camera_tables, gcps, results)
    _write_toml(out_dir / "session.toml", document)
    logger.info("wrote %s", out_dir)
    return SessionTruth(path=out_dir, seed=seed, preset=render_preset.name, cameras=dict(cameras),
                        throws=tuple(results), truth=truth_table, timings=timings)


def _session_document(out_dir: Path, seed: int, preset: RenderPreset, handedness: str, style: str, disc_name: str,
                      disc: simcore.Disc, colour, wind: simcore.Wind, camera_tables: dict[str, dict],
                      gcps, results: list[ThrowTruth]) -> dict:
    cameras = {}
    for name in CAMERA_ROLES:
        mode = preset.drone if name == "drone" else preset.near
        table = dict(camera_tables[name])
        table.update({"video": f"{name}.mp4", "fps": float(mode.fps), "size": list(mode.size)})
        cameras[name] = table
    return {
        "session": {"name": out_dir.name, "generator": GENERATOR, "seed": seed, "preset": preset.name,
                    "format": 1, "synthetic": True},
        "thrower": {"handedness": handedness, "style": style, "release_height": 1.5},
        "disc": {"name": disc_name, "mass": _round(disc.mass), "diameter": _round(disc.diameter),
                 "color": [int(round(c)) for c in colour]},
        "wind": {"speed": _round(wind.speed), "direction_deg": _round(math.degrees(wind.direction)),
                 "profile": wind.profile, "reference_height": wind.reference_height},
        "board": {"type": BOARD.type, "squares_x": BOARD.squares_x, "squares_y": BOARD.squares_y,
                  "square_length": BOARD.square_length, "marker_length": BOARD.marker_length,
                  "dictionary": BOARD.dictionary},
        "cameras": cameras,
        "ground_control": [{"name": n, "x": x, "y": y} for n, x, y in gcps],
        "throws": [{"id": r.throw, "folder": f"throws/{r.throw}", "disc": r.disc} for r in results],
        "truth": {"release": "truth.csv", "cameras": "truth/cameras.toml", "path": "throws/{id}/truth/path.csv",
                  "disc_pixels": "throws/{id}/truth/disc_pixels.csv",
                  "release_times": "throws/{id}/truth/release_times.toml",
                  "drone_cameras": "throws/{id}/truth/drone_cameras.csv", "throw": "throws/{id}/truth/throw.toml"},
    }
