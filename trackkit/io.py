"""Atomic file output and content hashing.

Every output of the toolkit (CSV, PNG, TOML, ``.rrd``, videos) is written through these helpers so
that a crash, an exception or Ctrl-C never leaves a half-written file under the final name: data
goes to a temporary file in the *same folder* (so the final ``os.replace`` is an atomic rename on
one file system) and is moved onto the target only when writing succeeded.

Examples
--------
>>> from trackkit.io import atomic_path, atomic_write_text
>>> atomic_write_text(out / "release.csv", "throw,speed_mps\\n")      # doctest: +SKIP
>>> with atomic_path(out / "summary.png") as tmp:                       # doctest: +SKIP
...     figure.savefig(tmp)
"""

from __future__ import annotations

import contextlib
import hashlib
import logging
import os
import stat
import tempfile
import threading
from collections.abc import Iterator
from pathlib import Path

__all__ = ["atomic_path", "atomic_write_bytes", "atomic_write_text", "file_sha256"]

log = logging.getLogger(__name__)

_umask_lock = threading.Lock()
_umask_cache: int | None = None


def _process_umask() -> int:
    """The process umask (read once; ``os.umask`` can only be read by setting it)."""
    global _umask_cache
    with _umask_lock:
        if _umask_cache is None:
            current = os.umask(0o022)
            os.umask(current)
            _umask_cache = current
        return _umask_cache


def _check_target(path: os.PathLike[str] | str) -> Path:
    if not isinstance(path, (str, os.PathLike)):
        raise TypeError(f"path must be a str or os.PathLike, got {type(path).__name__}")
    target = Path(path)
    if target.name in ("", ".", ".."):
        raise ValueError(f"path {str(path)!r} does not name a file")
    if not target.parent.is_dir():
        raise FileNotFoundError(
            f"cannot write {target}: folder {target.parent} does not exist"
        )
    if target.is_dir():
        raise IsADirectoryError(f"cannot write {target}: it is a folder")
    return target


def _fsync_dir(folder: Path) -> None:
    # Makes the rename itself durable; not every platform can open a folder.
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


@contextlib.contextmanager
def atomic_path(path: os.PathLike[str] | str, *, durable: bool = True) -> Iterator[Path]:
    """Yield a temporary path that replaces `path` only if the block succeeds.

    The temporary file lives in the target's folder and keeps the target's suffix
    (``.name.<random>.tmp.mp4``), so writers that choose a format from the extension (PyAV,
    OpenCV, matplotlib) work on it unchanged. It exists (empty) when yielded; the caller writes
    to it by name and must have closed it when the block ends.

    Parameters
    ----------
    path : str or os.PathLike
        Final file name. Its folder must exist.
    durable : bool, default True
        ``fsync`` the file and the folder before/after the rename so the result survives a
        power cut (costs a few milliseconds).

    Yields
    ------
    pathlib.Path
        The temporary file to write.

    Raises
    ------
    FileNotFoundError
        If the target's folder does not exist.
    IsADirectoryError
        If `path` is an existing folder.

    Notes
    -----
    On any exception, ``KeyboardInterrupt`` and ``SystemExit`` included, the temporary file is
    removed and the target is left exactly as it was. On success the new file gets the mode of
    the file it replaces, or ``0o666 & ~umask`` for a new file (not ``mkstemp``'s ``0o600``).
    """
    target = _check_target(path)
    fd, tmp_name = tempfile.mkstemp(
        dir=target.parent, prefix=f".{target.name}.", suffix=f".tmp{target.suffix}"
    )
    os.close(fd)
    tmp = Path(tmp_name)
    try:
        yield tmp
        if not tmp.exists():
            raise FileNotFoundError(
                f"writing {target} failed: temporary file {tmp} vanished before it was committed"
            )
        try:
            mode = stat.S_IMODE(target.stat().st_mode)
        except FileNotFoundError:
            mode = 0o666 & ~_process_umask()
        os.chmod(tmp, mode)
        if durable:
            with open(tmp, "rb") as handle:
                os.fsync(handle.fileno())
        os.replace(tmp, target)
        if durable:
            _fsync_dir(target.parent)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()
        raise


def atomic_write_bytes(
    path: os.PathLike[str] | str, data: bytes | bytearray | memoryview, *, durable: bool = True
) -> Path:
    """Write `data` to `path` atomically (temporary file + ``os.replace``).

    Parameters
    ----------
    path : str or os.PathLike
        Target file; its folder must exist.
    data : bytes-like
        The complete new content.
    durable : bool, default True
        See :func:`atomic_path`.

    Returns
    -------
    pathlib.Path
        The target path.
    """
    if not isinstance(data, (bytes, bytearray, memoryview)):
        raise TypeError(
            f"data for {path} must be bytes, bytearray or memoryview, got {type(data).__name__}"
        )
    target = _check_target(path)
    with atomic_path(target, durable=durable) as tmp:
        with open(tmp, "wb") as handle:
            handle.write(data)
    return target


def atomic_write_text(
    path: os.PathLike[str] | str, text: str, *, encoding: str = "utf-8", durable: bool = True
) -> Path:
    """Write `text` to `path` atomically.

    Line endings are written exactly as they are in `text` (no platform translation), so
    CSV/TOML output is byte-identical across platforms.

    Parameters
    ----------
    path : str or os.PathLike
        Target file; its folder must exist.
    text : str
        The complete new content.
    encoding : str, default "utf-8"
    durable : bool, default True
        See :func:`atomic_path`.

    Returns
    -------
    pathlib.Path
        The target path.
    """
    if not isinstance(text, str):
        raise TypeError(f"text for {path} must be str, got {type(text).__name__}")
    return atomic_write_bytes(path, text.encode(encoding), durable=durable)


def file_sha256(path: os.PathLike[str] | str, chunk: int = 1 << 20) -> str:
    """SHA-256 of a file's content, read in chunks (constant memory).

    Parameters
    ----------
    path : str or os.PathLike
        File to hash.
    chunk : int, default 1 MiB
        Read size in bytes; must be positive.

    Returns
    -------
    str
        64 lowercase hexadecimal digits.

    Raises
    ------
    FileNotFoundError
        If `path` does not exist (the message names it).
    IsADirectoryError
        If `path` is a folder.
    """
    if isinstance(chunk, bool) or not isinstance(chunk, int):
        raise TypeError(f"chunk must be an int (bytes), got {type(chunk).__name__}")
    if chunk <= 0:
        raise ValueError(f"chunk must be a positive number of bytes, got {chunk}")
    source = Path(path)
    if not source.exists():
        raise FileNotFoundError(f"cannot hash {source}: no such file")
    if source.is_dir():
        raise IsADirectoryError(f"cannot hash {source}: it is a folder")
    digest = hashlib.sha256()
    with open(source, "rb") as handle:
        while block := handle.read(chunk):
            digest.update(block)
    return digest.hexdigest()
