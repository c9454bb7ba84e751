"""Reading calibration footage: videos (PyAV) or images (a folder, a glob, a list, arrays)."""

from __future__ import annotations

import glob
import logging
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterator, Sequence

import cv2
import numpy as np

logger = logging.getLogger(__name__)

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff")


class FootageError(ValueError):
    """The footage cannot be read (missing, corrupt, not a video)."""


@dataclass(frozen=True)
class FootageInfo:
    """What a video or image set holds: frame count (estimate for videos), fps (0 for images), (width, height)."""

    frame_count: int
    fps: float
    size: tuple[int, int]
    label: str


def footage_label(source: Any) -> str:
    """A short human-readable name of a footage source for messages."""
    if isinstance(source, (str, Path)):
        return str(source)
    if isinstance(source, np.ndarray):
        return f"array of {source.shape[0]} frames"
    return f"{len(source)} frames" if hasattr(source, "__len__") else "frames"


def _image_paths(source: str | Path | Sequence[Any]) -> list[Path] | None:
    if isinstance(source, (str, Path)):
        path = Path(source)
        if path.is_dir():
            return sorted(p for p in path.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES)
        if path.suffix.lower() in IMAGE_SUFFIXES:
            return [path]
        if any(ch in str(source) for ch in "*?["):
            return sorted(Path(p) for p in glob.glob(str(source)) if Path(p).suffix.lower() in IMAGE_SUFFIXES)
        return None
    if len(source) and all(isinstance(s, (str, Path)) for s in source):
        return [Path(s) for s in source]
    return None


def footage_info(source: Any) -> FootageInfo:
    """Frame count, fps and size of a video path, image folder/list, or array of frames.

    Raises
    ------
    FootageError
        If the file is missing, corrupt or holds no video stream.
    """
    label = footage_label(source)
    if isinstance(source, np.ndarray) or (isinstance(source, (list, tuple)) and source and isinstance(source[0], np.ndarray)):
        first = np.asarray(source[0])
        return FootageInfo(len(source), 0.0, (first.shape[1], first.shape[0]), label)
    images = _image_paths(source)
    if images is not None:
        if not images:
            raise FootageError(f"{label}: no images ({', '.join(IMAGE_SUFFIXES)}) found")
        first = cv2.imread(str(images[0]), cv2.IMREAD_GRAYSCALE)
        if first is None:
            raise FootageError(f"{images[0]}: cannot read the image")
        return FootageInfo(len(images), 0.0, (first.shape[1], first.shape[0]), label)
    import av

    path = Path(source)
    if not path.is_file():
        raise FootageError(f"{path}: file not found")
    try:
        with av.open(str(path)) as container:
            if not container.streams.video:
                raise FootageError(f"{path}: holds no video stream")
            stream = container.streams.video[0]
            fps = float(stream.average_rate) if stream.average_rate else 0.0
            count = int(stream.frames or 0)
            if count == 0 and stream.duration and stream.time_base:
                count = int(round(float(stream.duration * stream.time_base) * fps))
            size = (int(stream.codec_context.width), int(stream.codec_context.height))
    except FootageError:
        raise
    except Exception as exc:  # PyAV raises many error types for broken files
        raise FootageError(f"{path}: cannot open the video ({type(exc).__name__}: {exc})") from exc
    if size[0] <= 0 or size[1] <= 0:
        raise FootageError(f"{path}: the video stream has no frame size (corrupt file?)")
    return FootageInfo(count, fps, size, label)


def iter_frames(source: Any, *, step: int = 1, gray: bool = True, max_frames: int | None = None) -> Iterator[tuple[int, np.ndarray]]:
    """Yield ``(frame_index, image)`` for every ``step``-th frame.

    Parameters
    ----------
    source : path to a video, image folder, glob, list of image paths, or sequence of arrays
    gray : bool
        Grey (H, W) uint8 images if True, else BGR (H, W, 3).

    Raises
    ------
    FootageError
        If the footage cannot be opened or decoding fails before any frame.
    """
    step = max(1, int(step))
    yielded = 0
    if isinstance(source, np.ndarray) or (isinstance(source, (list, tuple)) and source and isinstance(source[0], np.ndarray)):
        for index in range(0, len(source), step):
            yield index, _convert(np.asarray(source[index]), gray)
            yielded += 1
            if max_frames is not None and yielded >= max_frames:
                return
        return
    images = _image_paths(source)
    if images is not None:
        for index in range(0, len(images), step):
            image = cv2.imread(str(images[index]), cv2.IMREAD_GRAYSCALE if gray else cv2.IMREAD_COLOR)
            if image is None:
                raise FootageError(f"{images[index]}: cannot read the image")
            yield index, image
            yielded += 1
            if max_frames is not None and yielded >= max_frames:
                return
        return
    import av

    path = Path(source)
    footage_info(path)
    try:
        container = av.open(str(path))
    except Exception as exc:
        raise FootageError(f"{path}: cannot open the video ({type(exc).__name__}: {exc})") from exc
    index = -1
    try:
        stream = container.streams.video[0]
        stream.thread_type = "AUTO"
        for frame in container.decode(stream):
            index += 1
            if index % step:
                continue
            image = frame.to_ndarray(format="gray" if gray else "bgr24")
            yield index, image
            yielded += 1
            if max_frames is not None and yielded >= max_frames:
                return
    except Exception as exc:
        if index < 0:
            raise FootageError(f"{path}: cannot decode any frame ({type(exc).__name__}: {exc})") from exc
        logger.warning("%s: decoding stopped after frame %d (%s: %s)", path, index, type(exc).__name__, exc)
    finally:
        container.close()
    if index < 0:
        raise FootageError(f"{path}: the video holds no decodable frame")


def _convert(image: np.ndarray, gray: bool) -> np.ndarray:
    if gray and image.ndim == 3:
        return cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
    if not gray and image.ndim == 2:
        return cv2.cvtColor(image, cv2.COLOR_GRAY2BGR)
    return image
