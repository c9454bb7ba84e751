"""Synthetic calibration footage rendered through a known camera.

Pure functions produce frames (``uint8`` grey images) from a :class:`Camera`, a :class:`Board`
and board poses; :func:`write_video` encodes frames with PyAV/libx264. The drone helpers render a
textured ground with orange cones seen by a slowly drifting and yawing drone.

Rendering is inverse mapping: every output pixel is undistorted once per camera (cached), its
ray is intersected with the board (or ground) plane, and the texture is sampled with
``cv2.remap`` from a mip level matching the on-screen scale, so the lens model of the image is
exactly the camera's.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path
from typing import Any, Iterable, Iterator, Sequence

import cv2
import numpy as np
from scipy.spatial.transform import Rotation

from calibration.board import Board
from calibration.camera import Camera, rodrigues

logger = logging.getLogger(__name__)

BACKGROUND_GREY = 110


@dataclass(frozen=True)
class BoardPose:
    """Pose of a board in a camera frame: ``X_cam = R(rvec) @ X_board + tvec`` (our board frame)."""

    rvec: np.ndarray
    tvec: np.ndarray


@dataclass(frozen=True)
class Cone:
    """An orange cone standing on the ground.

    Attributes
    ----------
    name : str
    x, y : float, field m (centre of the cone's base)
    radius : float, m (base radius)
    """

    name: str
    x: float
    y: float
    radius: float = 0.15


# ---------------------------------------------------------------------- normalized grid cache
_GRID_CACHE: dict[tuple, np.ndarray] = {}


def normalized_grid(camera: Camera) -> np.ndarray:
    """Ideal normalized coordinates of every pixel centre, shape (H, W, 2), cached per lens."""
    key = (camera.size, camera.K.tobytes(), camera.dist.tobytes(), camera.fisheye)
    grid = _GRID_CACHE.get(key)
    if grid is None:
        w, h = camera.size
        u, v = np.meshgrid(np.arange(w, dtype=np.float64), np.arange(h, dtype=np.float64))
        pixels = np.stack([u.ravel(), v.ravel()], axis=1)
        grid = camera.normalized(pixels).reshape(h, w, 2).astype(np.float64)
        if len(_GRID_CACHE) > 8:
            _GRID_CACHE.clear()
        _GRID_CACHE[key] = grid
    return grid


def _grid32(camera: Camera) -> np.ndarray:
    key = ("float32", camera.size, camera.K.tobytes(), camera.dist.tobytes(), camera.fisheye)
    grid = _GRID_CACHE.get(key)
    if grid is None:
        grid = np.ascontiguousarray(normalized_grid(camera), dtype=np.float32)
        _GRID_CACHE[key] = grid
    return grid


def _mip_levels(texture: np.ndarray, count: int = 6) -> list[np.ndarray]:
    levels = [texture]
    for _ in range(count):
        if min(levels[-1].shape[:2]) < 16:
            break
        levels.append(cv2.pyrDown(levels[-1]))
    return levels


def _sample_plane(
    camera: Camera,
    plane_to_camera: np.ndarray,
    levels: list[np.ndarray],
    plane_to_texture: np.ndarray,
    border_value: float,
) -> np.ndarray:
    """Render a textured plane.

    plane_to_camera : (3, 3) H with ``x_cam ~ H @ [X, Y, 1]`` for plane coordinates (X, Y)
    plane_to_texture : (3, 3) affine map plane (X, Y) -> level-0 texture pixel coordinates
    """
    grid = _grid32(camera)
    inverse = np.linalg.inv(plane_to_camera)
    # x_cam = (xn, yn, 1) / W on the plane, so the ray meets it in front of the camera iff W > 0
    W = inverse[2, 0] * grid[..., 0] + inverse[2, 1] * grid[..., 1] + np.float32(inverse[2, 2])
    behind = ~(W > 0)
    maps = cv2.perspectiveTransform(grid, plane_to_texture @ inverse)
    level = _mip_level(maps[..., 0], maps[..., 1], behind, levels)
    # pyrDown centres pixel i of a level on pixel 2 i of the level below
    if level:
        maps *= np.float32(0.5**level)
    maps[behind | ~np.isfinite(maps).all(axis=2)] = -1e6
    return cv2.remap(levels[level], maps, None, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT, borderValue=border_value)


def _mip_level(tu: np.ndarray, tv: np.ndarray, behind: np.ndarray, levels: list[np.ndarray]) -> int:
    """Pyramid level whose texel size matches the on-screen footprint where the texture is visible."""
    step = 8
    su, sv, sb = tu[::step, ::step], tv[::step, ::step], behind[::step, ::step]
    th, tw = levels[0].shape[:2]
    with np.errstate(invalid="ignore"):
        visible = ~sb & (su >= 0) & (su < tw) & (sv >= 0) & (sv < th)
        du = np.hypot(np.diff(su, axis=1), np.diff(sv, axis=1))[:-1, :]
        dv = np.hypot(np.diff(su, axis=0), np.diff(sv, axis=0))[:, :-1]
        both = visible[:-1, :-1] & visible[1:, :-1] & visible[:-1, 1:]
        # the larger footprint decides (anisotropic minification of tilted planes aliases otherwise)
        footprints = np.maximum(du, dv)[both] / step
    footprints = footprints[np.isfinite(footprints)]
    if footprints.size == 0:
        return 0
    scale = float(np.median(footprints))
    return int(np.clip(np.floor(np.log2(max(scale, 1.0))), 0, len(levels) - 1))


def _degrade(image: np.ndarray, rng: np.random.Generator, noise: float, blur: float) -> np.ndarray:
    out = image.astype(np.float32)
    if blur > 0:
        out = cv2.GaussianBlur(out, (0, 0), blur)
    if noise > 0:
        # OpenCV's generator (seeded from rng, so runs repeat) is ~10x faster than numpy's here
        cv2.setRNGSeed(int(rng.integers(0, 2**31 - 1)))
        grain = np.empty_like(out)
        cv2.randn(grain, 0.0, float(noise))
        out += grain
    return np.clip(np.rint(out), 0, 255).astype(np.uint8)


# ---------------------------------------------------------------------- boards
def board_texture(board: Board, pixels_per_square: int = 80) -> tuple[list[np.ndarray], np.ndarray]:
    """Mip pyramid of the board image and the affine map board-frame (X, Y) m -> texture pixels."""
    image, margin = board.image(pixels_per_square=pixels_per_square)
    s = pixels_per_square / board.square_length
    # our board frame: y up from the bottom-left outer corner; texture v grows downwards
    to_texture = np.array([[s, 0.0, margin - 0.5], [0.0, -s, margin - 0.5 + board.height * s], [0.0, 0.0, 1.0]])
    return _mip_levels(image), to_texture


def render_board_frame(
    camera: Camera,
    board: Board,
    pose: BoardPose,
    *,
    rng: np.random.Generator | None = None,
    noise: float = 2.0,
    blur: float = 0.6,
    texture: tuple[list[np.ndarray], np.ndarray] | None = None,
) -> np.ndarray:
    """Render one grey frame (H, W) uint8 of the board at ``pose`` (board -> camera) through ``camera``.

    Parameters
    ----------
    noise : float
        Standard deviation of additive Gaussian noise, grey levels.
    blur : float
        Gaussian blur sigma, pixels (optics and motion).
    """
    rng = np.random.default_rng(0) if rng is None else rng
    levels, to_texture = board_texture(board) if texture is None else texture
    R, _ = cv2.Rodrigues(np.asarray(pose.rvec, dtype=np.float64).reshape(3, 1))
    plane_to_camera = np.column_stack([R[:, 0], R[:, 1], np.asarray(pose.tvec, dtype=np.float64)])
    image = _sample_plane(camera, plane_to_camera, levels, to_texture, BACKGROUND_GREY)
    return _degrade(image, rng, noise, blur)


def render_board_frames(
    camera: Camera,
    board: Board,
    poses: Sequence[BoardPose],
    *,
    rng: np.random.Generator | None = None,
    noise: float = 2.0,
    blur: float = 0.6,
) -> Iterator[np.ndarray]:
    """Frames (H, W) uint8 of the board at each pose (board -> camera frame)."""
    rng = np.random.default_rng(0) if rng is None else rng
    texture = board_texture(board)
    for pose in poses:
        yield render_board_frame(camera, board, pose, rng=rng, noise=noise, blur=blur, texture=texture)


def board_pose_in_field(
    camera: Camera, origin: Any, rotation_deg: Any = (0.0, 0.0, 0.0)
) -> BoardPose:
    """Board -> camera pose of a board lying at a known field pose.

    Parameters
    ----------
    origin : (3,) field m, the board frame's origin (bottom-left outer corner)
    rotation_deg : (3,) degrees, ``R_field_board = Rz(c) @ Ry(b) @ Rx(a)`` for ``[a, b, c]``
    """
    R_fb = Rotation.from_euler("xyz", np.asarray(rotation_deg, dtype=np.float64), degrees=True).as_matrix()
    R_cb = camera.R @ R_fb
    t_cb = camera.R @ np.asarray(origin, dtype=np.float64) + camera.tvec
    return BoardPose(rvec=rodrigues(R_cb), tvec=t_cb)


def random_board_poses(
    camera: Camera,
    board: Board,
    count: int,
    rng: np.random.Generator,
    *,
    fill: tuple[float, float] = (0.35, 0.6),
    max_tilt_deg: float = 45.0,
    require_full_view: bool = True,
) -> list[BoardPose]:
    """Board poses that spread the board over the whole image, corners included.

    The board centre is placed on the rays of a jittered grid of image positions (so the outer
    views reach the corners), at a distance where the board spans ``fill`` of the image width,
    tilted by up to ``max_tilt_deg`` about random axes. Poses whose board leaves the image (when
    ``require_full_view``) are redrawn.
    """
    if count < 1:
        raise ValueError(f"count: expected >= 1, got {count}")
    w, h = camera.size
    cols = int(np.ceil(np.sqrt(count * w / h)))
    rows = int(np.ceil(count / cols))
    cells = [(i, j) for j in range(rows) for i in range(cols)]
    rng.shuffle(cells)
    outline = np.array([[0, 0, 0], [board.width, 0, 0], [board.width, board.height, 0], [0, board.height, 0]], float)
    poses: list[BoardPose] = []
    fx = camera.K[0, 0]
    for index in range(count):
        i, j = cells[index % len(cells)]
        for attempt in range(200):
            span = rng.uniform(*fill) * w
            # cells map to board-centre positions that keep the board (roughly) inside the image,
            # so the outer cells push the board into the image corners
            half = 0.5 * span * np.array([1.0, board.height / board.width]) * (1.0 + 0.4 * attempt / 200)
            fraction = np.array([(i + rng.uniform(0.2, 0.8)) / cols, (j + rng.uniform(0.2, 0.8)) / rows])
            lo, hi = half + 0.02 * w, np.array([w, h]) - half - 0.02 * w
            target = lo + fraction * np.maximum(hi - lo, 0.0)
            distance = fx * max(board.width, board.height) / span
            ray = camera.normalized(target[None])[0]
            centre = np.array([ray[0], ray[1], 1.0]) * distance
            tilt = Rotation.from_rotvec(_random_unit_xy(rng) * np.deg2rad(rng.uniform(10, max_tilt_deg)))
            spin = Rotation.from_euler("z", rng.uniform(-25, 25), degrees=True)
            # facing the camera: board z (out of the face) points to -z_cam, board y up = -y_cam
            facing = Rotation.from_matrix(np.diag([1.0, -1.0, -1.0]))
            R = (tilt * facing * spin).as_matrix()
            t = centre - R @ np.array([board.width / 2, board.height / 2, 0.0])
            pts = outline @ R.T + t
            if np.any(pts[:, 2] <= 0.05):
                continue
            pose = BoardPose(rvec=rodrigues(R), tvec=t)
            pixels = camera.with_pose(np.zeros(3), np.zeros(3)).project(pts)
            margin = 0.01 * w
            inside = np.all(np.isfinite(pixels)) and np.all(
                (pixels[:, 0] > margin) & (pixels[:, 0] < w - margin) & (pixels[:, 1] > margin) & (pixels[:, 1] < h - margin)
            )
            if inside or not require_full_view:
                poses.append(pose)
                break
        else:
            raise ValueError(f"random_board_poses: could not place the board in cell {(i, j)}; lower fill={fill}")
    return poses


def _random_unit_xy(rng: np.random.Generator) -> np.ndarray:
    angle = rng.uniform(0, 2 * np.pi)
    return np.array([np.cos(angle), np.sin(angle), 0.0])


def hold_poses(poses: Sequence[BoardPose], frames_per_pose: int) -> list[BoardPose]:
    """Repeat each pose ``frames_per_pose`` times (a board held still, then moved)."""
    return [pose for pose in poses for _ in range(int(frames_per_pose))]


# ---------------------------------------------------------------------- video writing
def write_video(
    frames: Iterable[np.ndarray],
    path: str | Path,
    *,
    fps: float = 30.0,
    bitrate: int | None = None,
    crf: int | None = 18,
    preset: str = "veryfast",
) -> int:
    """Encode grey or BGR frames to H.264 (libx264, yuv420p) with PyAV; returns the frame count.

    Parameters
    ----------
    bitrate : int, optional
        Target bitrate, bit/s; when given it replaces the constant-quality ``crf``.
    """
    import av  # local: only the writers need PyAV

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.stem + ".partial" + path.suffix)
    count = 0
    with av.open(str(tmp), mode="w") as container:
        stream = None
        for frame in frames:
            frame = np.ascontiguousarray(frame)
            if stream is None:
                h, w = frame.shape[:2]
                if w % 2 or h % 2:
                    raise ValueError(f"write_video {path}: frame size {w}x{h} must be even for yuv420p")
                stream = container.add_stream("libx264", rate=Fraction(fps).limit_denominator(1001))
                stream.width, stream.height, stream.pix_fmt = w, h, "yuv420p"
                options = {"preset": preset}
                if bitrate is not None:
                    stream.bit_rate = int(bitrate)
                elif crf is not None:
                    options["crf"] = str(crf)
                stream.options = options
            fmt = "gray" if frame.ndim == 2 else "bgr24"
            for packet in stream.encode(av.VideoFrame.from_ndarray(frame, format=fmt)):
                container.mux(packet)
            count += 1
        if stream is None:
            raise ValueError(f"write_video {path}: no frames to write")
        for packet in stream.encode():
            container.mux(packet)
    tmp.replace(path)
    return count


def render_board_video(
    camera_true: Camera,
    board: Board,
    poses: Sequence[BoardPose],
    path: str | Path,
    *,
    fps: float = 30.0,
    rng: np.random.Generator | None = None,
    noise: float = 2.0,
    blur: float = 0.6,
    bitrate: int | None = None,
    crf: int | None = 18,
) -> int:
    """Render the board at ``poses`` through ``camera_true`` and write an H.264 video; returns frames."""
    frames = render_board_frames(camera_true, board, poses, rng=rng, noise=noise, blur=blur)
    return write_video(frames, path, fps=fps, bitrate=bitrate, crf=crf)


# ---------------------------------------------------------------------- drone ground scene
def grass_texture(size_px: int, rng: np.random.Generator) -> np.ndarray:
    """Square BGR grass texture with structure at several scales (so features can be matched)."""
    size_px = int(size_px)
    base = np.zeros((size_px, size_px), np.float32)
    for octave in range(1, 8):
        n = 2**octave + 1
        coarse = rng.normal(0, 1, size=(n, n)).astype(np.float32)
        base += cv2.resize(coarse, (size_px, size_px), interpolation=cv2.INTER_CUBIC) / octave**0.7
    base += rng.normal(0, 0.6, size=base.shape).astype(np.float32)
    base = (base - base.mean()) / (base.std() + 1e-9)
    image = np.empty((size_px, size_px, 3), np.float32)
    image[..., 0] = 40 + 14 * base
    image[..., 1] = 120 + 35 * base
    image[..., 2] = 60 + 18 * base
    return np.clip(image, 0, 255).astype(np.uint8)


@dataclass(frozen=True)
class GroundScene:
    """A textured ground square with cones.

    Attributes
    ----------
    texture : ndarray, (S, S, 3) uint8 BGR
    extent : (x_min, y_min, size) field m: the texture covers [x_min, x_min + size] x [y_min, y_min + size]
    cones : tuple of Cone
    """

    texture: np.ndarray
    extent: tuple[float, float, float]
    cones: tuple[Cone, ...]


def make_ground_scene(
    cones: Sequence[Cone], extent: tuple[float, float, float], rng: np.random.Generator, *, meters_per_px: float = 0.02
) -> GroundScene:
    """Grass texture over ``extent`` with orange discs (cones seen from above) painted in."""
    x_min, y_min, size = extent
    n = int(np.ceil(size / meters_per_px))
    texture = grass_texture(n, rng)
    mpp = size / n
    for cone in cones:
        # texture row 0 is the far (+y) edge: v = (y_max - y) / mpp
        u = (cone.x - x_min) / mpp - 0.5
        v = (y_min + size - cone.y) / mpp - 0.5
        shift = 4
        cv2.circle(texture, (int(round(u * 2**shift)), int(round(v * 2**shift))), int(round(cone.radius / mpp * 2**shift)),
                   (0, 110, 250), thickness=-1, lineType=cv2.LINE_AA, shift=shift)
    return GroundScene(texture=texture, extent=(float(x_min), float(y_min), float(size)), cones=tuple(cones))


def render_ground_frame(
    camera: Camera,
    scene: GroundScene,
    *,
    rng: np.random.Generator | None = None,
    noise: float = 2.0,
    blur: float = 0.5,
    _levels: list[np.ndarray] | None = None,
) -> np.ndarray:
    """Render the ground scene (z = 0) through ``camera``: (H, W, 3) uint8 BGR.

    Cones are painted flat on the ground (a cone's top is ~0.3 m high; seen from 100 m its
    parallax is a few cm, below the mapping target).
    """
    rng = np.random.default_rng(0) if rng is None else rng
    x_min, y_min, size = scene.extent
    n = scene.texture.shape[0]
    s = n / size
    to_texture = np.array([[s, 0.0, -x_min * s - 0.5], [0.0, -s, (y_min + size) * s - 0.5], [0.0, 0.0, 1.0]])
    plane_to_camera = np.column_stack([camera.R[:, 0], camera.R[:, 1], camera.tvec])
    levels = _mip_levels(scene.texture) if _levels is None else _levels
    image = _sample_plane(camera, plane_to_camera, levels, to_texture, 0)
    return _degrade(image, rng, noise, blur)


def drifting_drone_cameras(
    camera: Camera,
    frame_count: int,
    fps: float,
    rng: np.random.Generator,
    *,
    drift_mps: float = 0.4,
    yaw_dps: float = 1.0,
    tilt_deg: float = 0.5,
) -> list[Camera]:
    """Poses of a hovering drone that drifts and yaws slowly, starting at ``camera``'s pose.

    The drift is a smooth random walk with mean speed ``drift_mps`` (m/s) horizontally and a
    tenth of it vertically; yaw turns at ``yaw_dps`` (deg/s) about the vertical; the gimbal
    wobbles by up to ``tilt_deg`` degrees.
    """
    t = np.arange(frame_count) / fps
    duration = max(t[-1], 1e-9)
    phase = rng.uniform(0, 2 * np.pi, size=6)
    direction = _random_unit_xy(rng)[:2]
    offset_xy = direction[None, :] * (drift_mps * t)[:, None]
    offset_xy += 0.3 * drift_mps * duration / (2 * np.pi) * np.stack(
        [np.sin(2 * np.pi * t / duration + phase[0]), np.sin(2 * np.pi * t / duration + phase[1])], axis=1
    )
    offset_z = 0.1 * drift_mps * duration / (2 * np.pi) * np.sin(2 * np.pi * t / duration + phase[2])
    yaw = np.deg2rad(yaw_dps) * t
    wobble = np.deg2rad(tilt_deg) * np.stack(
        [np.sin(2 * np.pi * t / 3.1 + phase[3]), np.sin(2 * np.pi * t / 4.3 + phase[4])], axis=1
    )
    centre0 = camera.center
    cameras = []
    for k in range(frame_count):
        turn = Rotation.from_euler("z", yaw[k]) * Rotation.from_euler("xy", wobble[k])
        R_cam_field = camera.R @ turn.as_matrix().T  # the camera body rotates by `turn` in the field
        centre = centre0 + np.array([offset_xy[k, 0], offset_xy[k, 1], offset_z[k]])
        cameras.append(camera.with_pose(rodrigues(R_cam_field), -R_cam_field @ centre))
    return cameras


def render_drone_frames(
    cameras: Sequence[Camera],
    scene: GroundScene,
    *,
    rng: np.random.Generator | None = None,
    noise: float = 2.0,
    blur: float = 0.5,
) -> Iterator[np.ndarray]:
    """BGR frames of the ground scene seen by each camera pose in turn."""
    rng = np.random.default_rng(0) if rng is None else rng
    levels = _mip_levels(scene.texture)
    for camera in cameras:
        yield render_ground_frame(camera, scene, rng=rng, noise=noise, blur=blur, _levels=levels)
