"""Calibration files.

``cameras.toml`` follows Anipose's ``calibration.toml`` layout so that ``aniposelib``'s
``CameraGroup.load`` reads it unchanged: one top-level table per camera (the table is named after
the camera) with ``name``, ``size``, ``matrix``, ``distortions``, ``rotation`` (Rodrigues, rad),
``translation`` (m), ``fisheye``; our own keys live in the same table (``role``, ``lens``,
``model``, ``rms_px``, ``views_used``, ``extrinsics_rms_px``, ``position``, ``date``,
``intrinsics_source``, ``extrinsics_source``, ...); ``[metadata]`` holds file-level facts. Every
other top-level table would be read by aniposelib as a camera, so there are none.

Floats are written with Python's shortest round-trip repr, so save -> load is exact.
"""

from __future__ import annotations

import datetime as _dt
import logging
import math
import os
import tempfile
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

import numpy as np
import json

from calibration.camera import Camera, ROLES

logger = logging.getLogger(__name__)

ANIPOSE_KEYS = ("name", "size", "matrix", "distortions", "rotation", "translation", "fisheye")
FIELD_FRAME = "x along the throw direction, z up, y = z cross x, origin on the ground below the release point; metres"


@dataclass(frozen=True)
class CameraRecord:
    """A camera as stored in cameras.toml: the Camera and its other keys (errors, sources, date...)."""

    camera: Camera
    extras: Mapping[str, Any] = field(default_factory=dict)


def _clean(value: Any) -> Any:
    """TOML-ready value: numpy -> Python, NaN/None dropped by the caller."""
    if isinstance(value, np.ndarray):
        return _clean(value.tolist())
    if isinstance(value, (list, tuple)):
        return [_clean(v) for v in value]
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, Mapping):
        return {str(k): _clean(v) for k, v in value.items() if _keep(v)}
    if isinstance(value, Path):
        return str(value)
    return value


def _keep(value: Any) -> bool:
    if value is None:
        return False
    if isinstance(value, float) and not math.isfinite(value):
        return False
    return True


def _format_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if not math.isfinite(value):
            raise ValueError(f"cameras.toml: cannot write the non-finite number {value}")
        return repr(value)
    if isinstance(value, str):
        return json.dumps(value, ensure_ascii=False)
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_format_value(v) for v in value) + "]"
    if isinstance(value, Mapping):
        return "{ " + ", ".join(f"{_format_key(k)} = {_format_value(v)}" for k, v in value.items()) + " }"
    if isinstance(value, (_dt.datetime, _dt.date)):
        return value.isoformat()
    raise TypeError(f"cameras.toml: cannot write a value of type {type(value).__name__}")


def _format_key(key: str) -> str:
    return key if key and all(c.isalnum() or c in "-_" for c in key) and key.isascii() else json.dumps(key)


def dumps_compact(document: Mapping[str, Mapping[str, Any]]) -> str:
    """TOML text of ``{table: {key: value}}`` with one line per key (arrays on one line).

    Floats use the shortest repr that round-trips exactly.
    """
    lines: list[str] = []
    for table, content in document.items():
        if lines:
            lines.append("")
        lines.append(f"[{_format_key(table)}]")
        for key, value in content.items():
            lines.append(f"{_format_key(key)} = {_format_value(value)}")
    return "\n".join(lines) + "\n"


def camera_table(camera: Camera, extras: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """The cameras.toml table of one camera."""
    table: dict[str, Any] = {
        "name": camera.name,
        "size": [int(camera.size[0]), int(camera.size[1])],
        "matrix": camera.K.tolist(),
        "distortions": camera.dist.tolist(),
        "rotation": camera.rvec.tolist(),
        "translation": camera.tvec.tolist(),
        "fisheye": bool(camera.fisheye),
        "role": camera.role,
        "lens": camera.lens,
        "model": camera.model,
        "position": camera.center.tolist(),
    }
    for key, value in (extras or {}).items():
        if key in table and key != "position":
            raise ValueError(f"camera {camera.name!r} extras: key {key!r} is reserved")
        if _keep(value):
            table[key] = _clean(value)
    return table


def save_cameras(
    path: str | Path,
    cameras: Mapping[str, Camera | CameraRecord] | list[Camera | CameraRecord],
    metadata: Mapping[str, Any] | None = None,
) -> Path:
    """Write cameras.toml atomically (temp file + ``os.replace``).

    Parameters
    ----------
    cameras : Cameras or CameraRecords (a list, or a mapping by name)
    metadata : extra ``[metadata]`` keys (session name, tool versions...)
    """
    path = Path(path)
    items = list(cameras.values()) if isinstance(cameras, Mapping) else list(cameras)
    document: dict[str, Any] = {}
    for item in items:
        record = item if isinstance(item, CameraRecord) else CameraRecord(item)
        name = record.camera.name
        if name == "metadata":
            raise ValueError("cameras: a camera may not be named 'metadata' (reserved table of cameras.toml)")
        if name in document:
            raise ValueError(f"cameras: camera name {name!r} appears twice")
        document[name] = camera_table(record.camera, record.extras)
    meta = {
        "format": "anipose calibration.toml layout + trackkit keys",
        "field_frame": FIELD_FRAME,
        "pose_convention": "X_cam = R(rotation) @ X_field + translation (OpenCV)",
        "created": _dt.datetime.now(_dt.timezone.utc).replace(microsecond=0).isoformat(),
    }
    meta.update(_clean(dict(metadata or {})))
    document["metadata"] = meta
    text = dumps_compact(document)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=path.name + ".", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as handle:
            handle.write(text)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    logger.info("wrote %s (%d cameras)", path, len(items))
    return path


def _camera_from_table(key: str, table: Mapping[str, Any], path: Path) -> CameraRecord:
    where = f"{path} [{key}]"
    if not isinstance(table, Mapping):
        raise ValueError(f"{where}: expected a table of camera keys")
    for required in ("size", "matrix", "distortions", "rotation", "translation"):
        if required not in table:
            raise ValueError(f"{where}: missing key {required!r}")
    name = str(table.get("name", key))
    role = table.get("role")
    if role is None:
        role = name if name in ROLES else "side"
        logger.warning("%s: no 'role' key, assuming %r", where, role)
    try:
        camera = Camera(
            name=name, role=role, size=tuple(table["size"]), K=np.array(table["matrix"], dtype=np.float64),
            dist=np.array(table["distortions"], dtype=np.float64), fisheye=bool(table.get("fisheye", False)),
            rvec=np.array(table["rotation"], dtype=np.float64), tvec=np.array(table["translation"], dtype=np.float64),
            model=str(table.get("model", "")),
        )
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{where}: {exc}") from exc
    reserved = set(ANIPOSE_KEYS) | {"role", "lens", "model", "position"}
    extras = {k: v for k, v in table.items() if k not in reserved}
    return CameraRecord(camera, extras)


def load_camera_records(path: str | Path) -> tuple[dict[str, CameraRecord], dict[str, Any]]:
    """Read cameras.toml: ``({name: CameraRecord}, metadata)``.

    Raises
    ------
    ValueError
        Naming the file and table for a missing or malformed key.
    """
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"{path}: calibration file not found")
    try:
        document = tomllib.loads(path.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"{path}: not valid TOML ({exc})") from exc
    records: dict[str, CameraRecord] = {}
    for key in sorted(document):
        if key == "metadata":
            continue
        record = _camera_from_table(key, document[key], path)
        records[record.camera.name] = record
    return records, dict(document.get("metadata", {}))


def load_cameras(path: str | Path) -> dict[str, Camera]:
    """Read cameras.toml: ``{name: Camera}``."""
    records, _ = load_camera_records(path)
    return {name: record.camera for name, record in records.items()}


def load_opencv_yaml(
    path: str | Path, *, name: str | None = None, role: str = "side", fisheye: bool | None = None
) -> Camera:
    """Import intrinsics (and a pose when present) from an OpenCV FileStorage YAML/XML/JSON file.

    Recognised keys: ``camera_matrix``/``cameraMatrix``/``K``; ``distortion_coefficients``/
    ``dist_coeffs``/``distCoeffs``/``D``; ``image_width`` + ``image_height`` or ``image_size``/
    ``imageSize``; optional ``rvec``/``tvec`` and ``fisheye``/``model`` (``"fisheye"``).
    """
    import cv2

    path = Path(path)
    if not path.is_file():
        raise ValueError(f"{path}: OpenCV calibration file not found")
    storage = cv2.FileStorage(str(path), cv2.FILE_STORAGE_READ)
    if not storage.isOpened():
        raise ValueError(f"{path}: OpenCV FileStorage cannot open the file")
    try:
        def node(*keys: str) -> Any:
            for key in keys:
                n = storage.getNode(key)
                if not n.empty():
                    return n
            return None

        def matrix(*keys: str) -> np.ndarray | None:
            n = node(*keys)
            if n is None:
                return None
            m = n.mat()
            if m is None:
                if n.isSeq():
                    return np.array([n.at(i).real() for i in range(n.size())], dtype=np.float64)
                return None
            return np.asarray(m, dtype=np.float64)

        K = matrix("camera_matrix", "cameraMatrix", "K", "intrinsic_matrix")
        if K is None:
            raise ValueError(f"{path}: no camera matrix (keys camera_matrix, cameraMatrix or K)")
        dist = matrix("distortion_coefficients", "dist_coeffs", "distCoeffs", "D", "distortion")
        dist = np.zeros(5) if dist is None else dist.ravel()
        width_node, height_node = node("image_width"), node("image_height")
        if width_node is not None and height_node is not None:
            size = (int(width_node.real()), int(height_node.real()))
        else:
            size_array = matrix("image_size", "imageSize", "size")
            if size_array is None or size_array.size != 2:
                raise ValueError(f"{path}: no image size (keys image_width + image_height, or image_size)")
            size = tuple(int(v) for v in size_array.ravel())
        if fisheye is None:
            fisheye_node = node("fisheye")
            model_node = node("model", "distortion_model")
            fisheye = bool(fisheye_node.real()) if fisheye_node is not None and fisheye_node.isInt() else False
            if model_node is not None and model_node.isString():
                fisheye = fisheye or model_node.string().lower() in ("fisheye", "equidistant", "kannala_brandt")
        rvec = matrix("rvec", "rotation")
        tvec = matrix("tvec", "translation")
    finally:
        storage.release()
    if rvec is not None and rvec.size == 9:
        import cv2 as _cv2

        rvec = _cv2.Rodrigues(rvec.reshape(3, 3))[0]
    return Camera(
        name=name or path.stem, role=role, size=size, K=K.reshape(3, 3), dist=dist, fisheye=fisheye,
        rvec=np.zeros(3) if rvec is None else rvec.ravel(), tvec=np.zeros(3) if tvec is None else tvec.ravel(),
    )
