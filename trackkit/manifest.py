"""The run manifest (what ran, versions, input hashes) and the per-throw cache keys.

A throw's results are reused when its **cache key** matches: the SHA-256 of a canonical JSON of
the throw's input file hashes (videos, Tracker export), the calibration file's hash, the session
file's hash, the settings that change results, and the toolkit version. Folder existence or
timestamps never decide; a changed video, calibration, setting or version gives a new key.
"""

from __future__ import annotations

import datetime as _dt
import hashlib
import json
import logging
import math
import platform
import sys
from dataclasses import asdict, is_dataclass
from functools import lru_cache
from importlib import metadata
from pathlib import Path
from typing import Any, Iterable, Mapping

from trackkit.io import atomic_write_text, file_sha256

logger = logging.getLogger(__name__)

__all__ = ["toolkit_version", "versions", "hash_files", "cache_key", "jsonable", "write_manifest", "MANIFEST_FILE"]

MANIFEST_FILE = "manifest.json"
#: Bumped when the pipeline's results change for the same inputs and settings.
PIPELINE_REVISION = 19


def toolkit_version() -> str:
    """The installed trackkit version plus the pipeline revision (``0.1.0+p1``)."""
    try:
        version = metadata.version("trackkit")
    except metadata.PackageNotFoundError:
        version = "0+unknown"
    return f"{version}+p{PIPELINE_REVISION}"


def versions() -> dict[str, str]:
    """Versions of Python, the toolkit and the libraries whose behaviour shapes the results."""
    out = {"python": sys.version.split()[0], "platform": platform.platform(), "trackkit": toolkit_version()}
    for package in ("numpy", "scipy", "pandas", "numba", "opencv-python-headless", "av", "shapely", "matplotlib",
                    "rerun-sdk"):
        try:
            out[package] = metadata.version(package)
        except metadata.PackageNotFoundError:
            out[package] = "not installed"
    return out


@lru_cache(maxsize=512)
def _cached_hash(path: str, size: int, mtime_ns: int) -> str:
    return file_sha256(path)


def hash_files(paths: Iterable[Path], root: Path | None = None) -> dict[str, str]:
    """SHA-256 of each file, keyed by its path relative to ``root`` (absolute if not below it).

    Hashes are memoised per (path, size, mtime) within the process, so a session's videos are
    read once per run even when several throws or the manifest ask.
    """
    out = {}
    for path in paths:
        path = Path(path)
        try:
            key = str(path.resolve().relative_to(root.resolve())) if root is not None else str(path)
        except ValueError:
            key = str(path.resolve())
        if path.is_file():
            stat = path.stat()
            out[key] = _cached_hash(str(path.resolve()), stat.st_size, stat.st_mtime_ns)
        else:
            out[key] = "missing"
    return out


def jsonable(value: Any) -> Any:
    """Plain JSON types of dataclasses, paths, numpy scalars/arrays; NaN/inf become None."""
    import numpy as np

    if is_dataclass(value) and not isinstance(value, type):
        return jsonable(asdict(value))
    if isinstance(value, Mapping):
        return {str(k): jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return jsonable(value.tolist())
    if isinstance(value, np.generic):
        return jsonable(value.item())
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, Path):
        return str(value)
    if value is None or isinstance(value, (bool, int, str)):
        return value
    return str(value)


def cache_key(parts: Mapping[str, Any]) -> str:
    """SHA-256 hex digest of the canonical JSON of ``parts``."""
    text = json.dumps(jsonable(parts), sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def write_manifest(out_dir: Path, content: Mapping[str, Any]) -> Path:
    """Write ``OUT/manifest.json`` atomically (content + creation time + versions)."""
    document = {
        "created": _dt.datetime.now(_dt.timezone.utc).replace(microsecond=0).isoformat(),
        "versions": versions(),
        **content,
    }
    path = Path(out_dir) / MANIFEST_FILE
    atomic_write_text(path, json.dumps(jsonable(document), indent=2, sort_keys=False) + "\n")
    return path
