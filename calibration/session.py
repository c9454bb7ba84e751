"""The calibration part of ``session.toml`` (keys documented in docs/calibration.md).

Only the keys below are read here; other packages own the rest of session.toml, and unknown keys
inside ``[cameras.<name>]`` are left to them.
"""

from __future__ import annotations

import logging
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from calibration.board import BOARD_TYPES, Board
from calibration.camera import ROLES
from calibration.drone import GroundControlPoint
from calibration.intrinsics import DISTORTIONS, LENSES

logger = logging.getLogger(__name__)

SESSION_FILE = "session.toml"


@dataclass(frozen=True)
class BoardExtrinsics:
    """A board lying at a known field pose, filmed by a still camera."""

    footage: Path
    origin: tuple[float, float, float]
    rotation_deg: tuple[float, float, float] = (0.0, 0.0, 0.0)


@dataclass(frozen=True)
class ScenePoint:
    """A surveyed point: field (x, y, z) m and its pixel (u, v) in the camera's image."""

    field: tuple[float, float, float]
    pixel: tuple[float, float]


@dataclass(frozen=True)
class CameraConfig:
    """``[cameras.<name>]``: what is needed to calibrate one camera."""

    name: str
    role: str
    lens: str = "standard"
    model: str = ""
    intrinsics: Path | None = None
    distortion: str = "auto"
    extrinsics: BoardExtrinsics | None = None
    scene_points: tuple[ScenePoint, ...] = ()
    height: float | None = None
    ground_video: Path | None = None
    reuse: Path | None = None
    reuse_camera: str | None = None


@dataclass(frozen=True)
class CalibrationConfig:
    """The calibration keys of a session."""

    session_dir: Path
    board: Board | None
    cameras: Mapping[str, CameraConfig]
    ground_control: tuple[GroundControlPoint, ...] = field(default_factory=tuple)


def key_error(path: Path, key: str, message: str) -> ValueError:
    """The error for a bad ``session.toml`` key: ``"<file>: <key>: <message>"``."""
    return ValueError(f"{path}: {key}: {message}")


def _number(path: Path, key: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not np.isfinite(value):
        raise key_error(path, key, f"expected a number, got {value!r}")
    return float(value)


def _vector(path: Path, key: str, value: Any, length: int) -> tuple[float, ...]:
    if not isinstance(value, (list, tuple)) or len(value) != length:
        raise key_error(path, key, f"expected a list of {length} numbers, got {value!r}")
    return tuple(_number(path, f"{key}[{i}]", v) for i, v in enumerate(value))


def _string(path: Path, key: str, value: Any) -> str:
    if not isinstance(value, str) or not value:
        raise key_error(path, key, f"expected a non-empty string, got {value!r}")
    return value


def _file(path: Path, session_dir: Path, key: str, value: Any) -> Path:
    relative = Path(_string(path, key, value))
    return relative if relative.is_absolute() else session_dir / relative


def parse_board(path: Path, table: Any) -> Board:
    """``[board]`` -> Board."""
    if not isinstance(table, Mapping):
        raise key_error(path, "board", "expected a table")
    kind = table.get("type", "charuco")
    if kind not in BOARD_TYPES:
        raise key_error(path, "board.type", f"expected one of {BOARD_TYPES}, got {kind!r}")
    known = {"type", "squares_x", "squares_y", "square_length", "marker_length", "dictionary", "legacy_pattern"}
    unknown = set(table) - known
    if unknown:
        raise key_error(path, "board", f"unknown keys {sorted(unknown)}; expected {sorted(known)}")
    for key in ("squares_x", "squares_y", "square_length"):
        if key not in table:
            raise key_error(path, f"board.{key}", "missing")
    for key in ("squares_x", "squares_y"):
        if not isinstance(table[key], int) or isinstance(table[key], bool):
            raise key_error(path, f"board.{key}", f"expected an integer, got {table[key]!r}")
    kwargs: dict[str, Any] = dict(
        type=kind, squares_x=table["squares_x"], squares_y=table["squares_y"],
        square_length=_number(path, "board.square_length", table["square_length"]),
    )
    if kind == "charuco":
        for key in ("marker_length", "dictionary"):
            if key not in table:
                raise key_error(path, f"board.{key}", "missing (needed for a charuco board)")
        kwargs["marker_length"] = _number(path, "board.marker_length", table["marker_length"])
        kwargs["dictionary"] = _string(path, "board.dictionary", table["dictionary"]).upper().removeprefix("DICT_")
        kwargs["legacy_pattern"] = bool(table.get("legacy_pattern", False))
    try:
        return Board(**kwargs)
    except ValueError as exc:
        raise ValueError(f"{path}: {exc}") from exc


def _parse_camera(path: Path, session_dir: Path, name: str, table: Any) -> CameraConfig:
    where = f"cameras.{name}"
    if not isinstance(table, Mapping):
        raise key_error(path, where, "expected a table")
    if name == "metadata":
        raise key_error(path, where, "'metadata' is reserved (cameras.toml table); rename the camera")
    role = table.get("role", name if name in ROLES else None)
    if role not in ROLES:
        raise key_error(path, f"{where}.role", f"expected one of {ROLES}, got {role!r}")
    lens = table.get("lens", "standard")
    if lens not in LENSES:
        raise key_error(path, f"{where}.lens", f"expected one of {LENSES}, got {lens!r}")
    distortion = table.get("distortion", "auto")
    if distortion not in DISTORTIONS:
        raise key_error(path, f"{where}.distortion", f"expected one of {DISTORTIONS}, got {distortion!r}")
    model = table.get("model", "")
    if not isinstance(model, str):
        raise key_error(path, f"{where}.model", f"expected a string, got {model!r}")
    intrinsics = _file(path, session_dir, f"{where}.intrinsics", table["intrinsics"]) if "intrinsics" in table else None
    extrinsics = None
    if "extrinsics" in table:
        ext = table["extrinsics"]
        if not isinstance(ext, Mapping):
            raise key_error(path, f"{where}.extrinsics", "expected a table {board = ..., board_origin = [x, y, z], board_rotation_deg = [a, b, c]}")
        for key in ("board", "board_origin"):
            if key not in ext:
                raise key_error(path, f"{where}.extrinsics.{key}", "missing")
        extrinsics = BoardExtrinsics(
            footage=_file(path, session_dir, f"{where}.extrinsics.board", ext["board"]),
            origin=_vector(path, f"{where}.extrinsics.board_origin", ext["board_origin"], 3),  # type: ignore[arg-type]
            rotation_deg=_vector(path, f"{where}.extrinsics.board_rotation_deg",  # type: ignore[arg-type]
                                 ext.get("board_rotation_deg", [0.0, 0.0, 0.0]), 3),
        )
    scene_points: list[ScenePoint] = []
    raw_points = table.get("scene_points", [])
    if not isinstance(raw_points, list):
        raise key_error(path, f"{where}.scene_points", "expected a list of {field = [x, y, z], pixel = [u, v]}")
    for i, point in enumerate(raw_points):
        key = f"{where}.scene_points[{i}]"
        if not isinstance(point, Mapping) or "field" not in point or "pixel" not in point:
            raise key_error(path, key, f"expected {{field = [x, y, z], pixel = [u, v]}}, got {point!r}")
        scene_points.append(ScenePoint(_vector(path, f"{key}.field", point["field"], 3),  # type: ignore[arg-type]
                                       _vector(path, f"{key}.pixel", point["pixel"], 2)))  # type: ignore[arg-type]
    if extrinsics is not None and scene_points:
        raise key_error(path, where, "give either extrinsics (board) or scene_points, not both")
    height = None
    if "height" in table:
        height = _number(path, f"{where}.height", table["height"])
        if height <= 0:
            raise key_error(path, f"{where}.height", f"expected > 0 m, got {height}")
    ground_video = _file(path, session_dir, f"{where}.ground_video", table["ground_video"]) if "ground_video" in table else None
    if role == "drone" and ground_video is None:
        default = session_dir / "calibration" / f"{name}_ground.mp4"
        ground_video = default
    reuse = _file(path, session_dir, f"{where}.reuse", table["reuse"]) if "reuse" in table else None
    reuse_camera = _string(path, f"{where}.reuse_camera", table["reuse_camera"]) if "reuse_camera" in table else None
    return CameraConfig(
        name=name, role=role, lens=lens, model=model, intrinsics=intrinsics, distortion=distortion, extrinsics=extrinsics,
        scene_points=tuple(scene_points), height=height, ground_video=ground_video, reuse=reuse, reuse_camera=reuse_camera,
    )


def parse_ground_control(path: Path, entries: Any) -> tuple[GroundControlPoint, ...]:
    """``[[ground_control]]`` entries -> GroundControlPoints."""
    if not isinstance(entries, list):
        raise key_error(path, "ground_control", "expected an array of tables [[ground_control]]")
    points = []
    names = set()
    for i, entry in enumerate(entries):
        key = f"ground_control[{i}]"
        if not isinstance(entry, Mapping):
            raise key_error(path, key, "expected a table with name, x, y and optional pixel")
        for required in ("x", "y"):
            if required not in entry:
                raise key_error(path, f"{key}.{required}", "missing")
        name = str(entry.get("name", f"gcp{i + 1}"))
        if name in names:
            raise key_error(path, f"{key}.name", f"duplicate name {name!r}")
        names.add(name)
        pixel = _vector(path, f"{key}.pixel", entry["pixel"], 2) if "pixel" in entry else None
        points.append(GroundControlPoint(name, _number(path, f"{key}.x", entry["x"]), _number(path, f"{key}.y", entry["y"]),
                                         pixel))  # type: ignore[arg-type]
    return tuple(points)


def read_session_document(path: str | Path) -> dict[str, Any]:
    """The parsed ``session.toml`` at ``path``; ``ValueError`` naming the file if missing or invalid."""
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"{path}: session file not found")
    try:
        return tomllib.loads(path.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"{path}: not valid TOML ({exc})") from exc


def load_calibration_config(session_dir: str | Path) -> CalibrationConfig:
    """Read the calibration keys of ``SESSION/session.toml``.

    Raises
    ------
    ValueError
        Missing file, invalid TOML, or a key with a wrong type/value (the message names it).
    """
    session_dir = Path(session_dir)
    path = session_dir / SESSION_FILE
    document = read_session_document(path)
    board = parse_board(path, document["board"]) if "board" in document else None
    cameras_table = document.get("cameras", {})
    if not isinstance(cameras_table, Mapping):
        raise key_error(path, "cameras", "expected tables [cameras.<name>]")
    cameras = {name: _parse_camera(path, session_dir, name, table) for name, table in cameras_table.items()}
    needs_board = [c.name for c in cameras.values() if c.intrinsics is not None or c.extrinsics is not None]
    if needs_board and board is None:
        raise key_error(path, "board", f"missing: cameras {needs_board} calibrate from board footage")
    ground_control = parse_ground_control(path, document.get("ground_control", []))
    return CalibrationConfig(session_dir=session_dir, board=board, cameras=cameras, ground_control=ground_control)
