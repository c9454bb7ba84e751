"""Video reading with the file's real per-frame timestamps, and H.264 / AV1 writing.

Everything downstream (release detection, spin from frame counts, speed from positions) works
on *time*, and the cameras are neither synchronised nor guaranteed to deliver every frame, so this
module never invents timestamps: a frame's time is the presentation timestamp stored in the file.

Reading
-------
:func:`probe` describes a file (:class:`VideoInfo`); :func:`read_frames` decodes a stretch and
yields :class:`Frame` ``(index, pts, image)``; :func:`read_timestamps` returns every frame's time
by demuxing packets only (no pixel decoding); :func:`find_gaps` lists dropped frames.

Time and index conventions (the contract other modules rely on):

``pts``
    Seconds since the start of the video stream:
    ``(frame.pts - stream.start_time) * stream.time_base``, exact to the stream's time base
    (``pts / info.time_base`` is an integer to within float rounding). The stream's own origin
    is ``info.start_time``; the media time the container stores is ``info.start_time + pts``.
``index``
    The true frame number in the stream, the same whether decoding started at the beginning or
    after a seek. With ``index="pts_order"`` (default) it is the frame's position in the sorted
    table of all packet timestamps of the stream (read once per file by demuxing packets, no
    decoding, and cached), so it equals the count you would get enumerating every frame from
    the start: exact for variable frame rate and for files with dropped frames (a dropped frame
    does *not* consume an index; it shows up as a larger ``pts`` step, see :func:`find_gaps`).
    With ``index="frame_rate"`` it is ``round(pts * fps)`` with the nominal frame rate: no table
    is needed, and a dropped frame *does* leave an unused index; only meaningful for constant
    frame rate footage.
``start`` / ``stop``
    Seconds on the same clock as ``pts``; the half-open range ``start <= pts < stop`` (with half
    a time-base tick of tolerance, so passing a frame's own ``pts`` as ``start`` includes it).
    The reader seeks to the keyframe at or before ``start`` and decodes from there only.

Failures
--------
Bad input raises :class:`VideoError` (a ``ValueError``) whose message starts with the file name.
A file that ends early (cut-off recording, corrupt packets) is *decoded as far as it goes*: the
reader yields every good frame and then, with ``strict=True`` (default), raises
:class:`VideoTruncatedError` naming the file and the last good frame; with ``strict=False`` it
logs a warning and records the problem on the reader (``reader.truncated``, ``reader.error``,
``reader.last_good``) so the pipeline can mark that camera's results. Timestamps that do not
increase in presentation order raise :class:`VideoTimestampError` (``on_backwards="raise"``) or
are dropped and listed in ``reader.dropped_pts`` (``on_backwards="drop"``).

Writing
-------
:class:`VideoWriter` writes H.264 (libx264) or AV1 (libsvtav1) in yuv420p, at constant frame
rate or with explicit per-frame timestamps, atomically (temporary file, renamed on success).
:func:`transcode_review_copy` makes a downscaled AV1 copy of a stretch that keeps the source
timestamps, for the rerun viewer; :class:`ReviewFrames` makes the same copy from frames decoded
for another purpose (a ``tap``), without a second decode.

Notes
-----
PyAV's bridge from FFmpeg's log to Python ``logging`` is kept off (``av.logging.set_level(None)``,
PyAV's default): with threaded decoding it causes lock contention and, in some versions,
deadlocks, and the FFmpeg messages that matter are turned into the exceptions above. SVT-AV1
prints its banner straight to stderr; :class:`VideoWriter` sets ``SVT_LOG=1`` (errors only)
unless the environment already sets it.
"""

from __future__ import annotations

import contextlib
import dataclasses
import functools
import logging
import math
import numbers
import os
import threading
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path
from typing import Literal, NamedTuple

import av
import av.error
import av.stream
import cv2
import numpy as np

from trackkit.io import atomic_path

__all__ = [
    "Frame",
    "FrameReader",
    "Gap",
    "VideoError",
    "VideoInfo",
    "VideoTimestampError",
    "VideoTruncatedError",
    "ReviewFrames",
    "VideoWriter",
    "find_gaps",
    "frame_array",
    "frame_planes",
    "full_range_luma",
    "probe",
    "read_frames",
    "read_timestamps",
    "encode_review_pictures",
    "review_copy_writer",
    "transcode_review_copy",
]

log = logging.getLogger(__name__)

av.logging.set_level(None)

PathLike = str | os.PathLike[str]

# Text "video" demuxers (ANSI art etc.) that would otherwise open a .txt file as a video.
_TEXT_VIDEO_CODECS = frozenset({"ansi", "bintext", "xbin", "idf", "text"})

_SVT_MAX_FPS = 240

# A decoder that fails this many packets in a row is not going to resynchronise.
_MAX_FAILURES_IN_A_ROW = 100

_ENCODERS = {"h264": "libx264", "libx264": "libx264", "av1": "libsvtav1", "libsvtav1": "libsvtav1"}


# --------------------------------------------------------------------------------------- errors
class VideoError(ValueError):
    """A video file cannot be read as asked.

    Parameters
    ----------
    path : str or os.PathLike
        The file concerned; the message starts with it.
    reason : str
        What is wrong, in words.
    frame_index : int, optional
        The frame concerned, when there is one.
    """

    def __init__(self, path: PathLike, reason: str, *, frame_index: int | None = None) -> None:
        self.path = Path(path)
        self.reason = reason
        self.frame_index = frame_index
        super().__init__(f"{self.path}: {reason}")


class VideoTruncatedError(VideoError):
    """The video ends before its container says it does, or has undecodable packets.

    Attributes
    ----------
    last_good : Frame or None
        The last frame that decoded (image dropped), or ``None`` if none did.
    """

    def __init__(self, path: PathLike, reason: str, *, last_good: Frame | None) -> None:
        self.last_good = last_good
        super().__init__(
            path, reason, frame_index=None if last_good is None else last_good.index
        )


class VideoTimestampError(VideoError):
    """Presentation timestamps that do not strictly increase."""


# ---------------------------------------------------------------------------------- data types
class Frame(NamedTuple):
    """One decoded frame.

    Attributes
    ----------
    index : int
        True frame number in the stream (see the module notes), 0-based.
    pts : float
        Presentation time in seconds since the stream start.
    image : ndarray, shape (H, W, 3) BGR or (H, W) gray, uint8
        Pixels, cropped to the ROI if one was given; a contiguous array the caller owns.
    """

    index: int
    pts: float
    image: np.ndarray


class Gap(NamedTuple):
    """A stretch where frames are missing (see :func:`find_gaps`).

    Attributes
    ----------
    index : int
        Index (into the timestamp array) of the frame before the gap.
    pts_before, pts_after : float
        Times in seconds of the frames either side of the gap.
    missing : int
        Estimated number of frames missing: ``round(step / period) - 1``.
    """

    index: int
    pts_before: float
    pts_after: float
    missing: int


@dataclass(frozen=True)
class VideoInfo:
    """What a video file says about its video stream (first video stream).

    Attributes
    ----------
    path : pathlib.Path
    width, height : int
        Coded picture size in pixels.
    codec : str
        Codec name (``"h264"``, ``"av1"``, ...), not the decoder's name.
    pix_fmt : str
        Decoded pixel format, e.g. ``"yuv420p"``.
    container : str
        Demuxer name, e.g. ``"mov,mp4,m4a,3gp,3g2,mj2"``.
    fps : Fraction or None
        Nominal frame rate in frames/s (the stream's declared/guessed rate, not an average).
    frame_count : int or None
        Frames listed by the container, if it says (MP4 does; Matroska and MPEG-TS do not).
    duration : float or None
        Stream duration in seconds, if known.
    time_base : Fraction
        Seconds per timestamp tick of the stream.
    start_time : float
        Media time of the stream origin in seconds (``pts`` values are relative to it).
    keyframe_times : tuple of float or None
        Presentation times (s, same clock as ``pts``) of the keyframes; only filled by
        ``probe(path, keyframes=True)``, which demuxes the packets (no decoding).
    truncated : bool
        True when the container's own index points past the end of the file (a cut-off MP4
        whose index was written first). False means "not known to be truncated".
    """

    path: Path
    width: int
    height: int
    codec: str
    pix_fmt: str
    container: str
    fps: Fraction | None
    frame_count: int | None
    duration: float | None
    time_base: Fraction
    start_time: float
    keyframe_times: tuple[float, ...] | None = None
    truncated: bool = False

    @property
    def frame_period(self) -> float | None:
        """Nominal seconds per frame, ``1 / fps``, or None if the rate is unknown."""
        return None if not self.fps else float(1 / self.fps)


# ------------------------------------------------------------------------------------ opening
def _check_file(path: PathLike) -> Path:
    if not isinstance(path, (str, os.PathLike)):
        raise TypeError(f"video path must be a str or os.PathLike, got {type(path).__name__}")
    file = Path(path)
    if not file.exists():
        raise VideoError(file, "no such file")
    if file.is_dir():
        raise VideoError(file, "is a folder, not a video file")
    if file.stat().st_size == 0:
        raise VideoError(file, "empty file (0 bytes)")
    return file


def _open(path: PathLike) -> tuple[Path, av.container.InputContainer, av.video.stream.VideoStream]:
    """Open `path` and return (path, container, first video stream); VideoError otherwise."""
    file = _check_file(path)
    try:
        container = av.open(str(file), mode="r")
    except av.error.FFmpegError as exc:
        hint = " (an MP4 cut off before its index was written?)" if file.suffix.lower() in (
            ".mp4", ".mov", ".m4v") else ""
        raise VideoError(
            file, f"not a readable video: corrupt or truncated header, or not a video file"
            f"{hint}; FFmpeg says: {exc.strerror or exc}"
        ) from exc
    try:
        if not container.streams.video:
            kinds = sorted({s.type for s in container.streams}) or ["none"]
            raise VideoError(
                file, f"no video stream (format {container.format.name!r}, "
                f"other streams: {', '.join(kinds)})"
            )
        stream = container.streams.video[0]
        codec = stream.codec_context.codec.canonical_name
        if codec in _TEXT_VIDEO_CODECS:
            raise VideoError(file, f"is a text file (FFmpeg reads it as {codec!r}), not a video")
        if not stream.width or not stream.height:
            raise VideoError(file, "video stream has no picture size (corrupt header)")
        if stream.time_base is None:
            raise VideoError(file, "video stream has no time base (corrupt header)")
    except BaseException:
        container.close()
        raise
    return file, container, stream


def _origin_ticks(stream: av.video.stream.VideoStream) -> int:
    return int(stream.start_time) if stream.start_time is not None else 0


def _index_end(stream: av.video.stream.VideoStream, file_size: int) -> tuple[int | None, bool]:
    """(largest indexed DTS, whether the index's last sample lies beyond the end of file)."""
    entries = stream.index_entries
    count = len(entries)
    if count == 0:
        return None, False
    last = entries[count - 1]
    beyond = last.pos >= 0 and last.size > 0 and last.pos + last.size > file_size
    return int(last.timestamp), bool(beyond)


def _nominal_rate(stream) -> Fraction | None:
    """The declared frame rate; the average when FFmpeg could only guess one per tick.

    For variable-rate MP4 FFmpeg's "real base frame rate" degenerates to ``1 / time_base``
    (e.g. 90000 fps); the average over the stream is then the honest nominal rate.
    """
    time_base = Fraction(stream.time_base)
    for rate in (stream.base_rate, stream.guessed_rate):
        if rate and Fraction(rate) * time_base < Fraction(1, 2):
            return Fraction(rate)
    return Fraction(stream.average_rate) if stream.average_rate else None


def _duration_end(container, stream) -> int | None:
    """Tick by which the last frame should have started, from the declared duration, or None.

    Uses the stream's own duration, or the container's when the video is its only stream (a
    container duration can be set by a longer audio track). Two nominal frame periods of slack
    cover the last frame's own duration and rounding.
    """
    time_base = Fraction(stream.time_base)
    rate = _nominal_rate(stream)
    if not rate:
        return None
    if stream.duration:
        ticks = int(stream.duration)
    elif container.duration and len(container.streams) == 1:
        ticks = int(Fraction(container.duration, av.time_base) / time_base)
    else:
        return None
    slack = 2 / (Fraction(rate) * time_base)
    return int(_origin_ticks(stream) + ticks - slack)


def _ended_early(max_ts: int | None, index_end: int | None, duration_end: int | None) -> bool:
    if max_ts is None:
        return index_end is not None or duration_end is not None
    return (index_end is not None and max_ts < index_end) or (
        duration_end is not None and max_ts < duration_end)


def _info_from(file: Path, container, stream) -> VideoInfo:
    time_base = Fraction(stream.time_base)
    fps = _nominal_rate(stream)
    if stream.duration:
        duration: float | None = float(stream.duration * time_base)
    elif container.duration:
        duration = container.duration / av.time_base
    else:
        duration = None
    _, beyond = _index_end(stream, file.stat().st_size)
    return VideoInfo(
        path=file,
        width=int(stream.width),
        height=int(stream.height),
        codec=stream.codec_context.codec.canonical_name,
        pix_fmt=str(stream.codec_context.pix_fmt),
        container=container.format.name,
        fps=fps,
        frame_count=int(stream.frames) if stream.frames else None,
        duration=duration,
        time_base=time_base,
        start_time=float(_origin_ticks(stream) * time_base),
        truncated=beyond,
    )


def probe(path: PathLike, *, keyframes: bool = False) -> VideoInfo:
    """Describe the first video stream of a file without decoding it.

    Parameters
    ----------
    path : str or os.PathLike
        Video file.
    keyframes : bool, default False
        Also list keyframe presentation times (demuxes every packet: fast, but reads the file).

    Returns
    -------
    VideoInfo

    Raises
    ------
    VideoError
        Missing file, empty file, not a video / corrupt header, no video stream.
    """
    file, container, stream = _open(path)
    try:
        info = _info_from(file, container, stream)
    finally:
        container.close()
    if keyframes:
        table = _packet_table(file)
        origin = table.origin
        times = tuple(float((k - origin) * info.time_base) for k in table.keyframe_pts)
        info = dataclasses.replace(info, keyframe_times=times)
    return info


# ----------------------------------------------------------------------------- packet table
@dataclass(frozen=True)
class _PacketTable:
    pts: np.ndarray  # (N,) int64 ticks, sorted = presentation order
    keyframe_pts: np.ndarray  # (K,) int64 ticks, sorted
    origin: int  # stream start, ticks
    problem: str | None  # why the demuxer stopped early, if it did


def _packet_table(file: Path) -> _PacketTable:
    stat = file.stat()
    return _packet_table_cached(str(file.resolve()), stat.st_size, stat.st_mtime_ns)


@functools.lru_cache(maxsize=64)
def _packet_table_cached(resolved: str, size: int, mtime_ns: int) -> _PacketTable:
    # size and mtime are part of the key so a rewritten file is read again.
    file, container, stream = _open(resolved)
    try:
        for other in container.streams:
            if other.index != stream.index:
                other.discard = av.stream.Discard.all
        origin = _origin_ticks(stream)
        index_end, beyond = _index_end(stream, size)
        pts: list[int] = []
        keys: list[int] = []
        problem = None
        max_ts = None
        demux = container.demux(stream)
        while True:
            try:
                packet = next(demux)
            except StopIteration:
                break
            except av.error.FFmpegError as exc:
                problem = f"reading packets failed after {len(pts)} packets: {exc.strerror or exc}"
                break
            if packet.size == 0:
                continue  # end-of-stream flush packet
            if packet.is_corrupt:
                problem = f"packet {len(pts)} is corrupt (file cut off or damaged)"
                break
            if packet.pts is None:
                raise VideoError(
                    file, f"packet {len(pts)} has no presentation timestamp; this file's frame "
                    "times can only be guessed, which this module refuses to do"
                )
            pts.append(int(packet.pts))
            if packet.is_keyframe:
                keys.append(int(packet.pts))
            # Index entries are DTS (MP4) or keyframe PTS (Matroska cues): compare with both.
            for stamp in (packet.pts, packet.dts):
                if stamp is not None:
                    max_ts = int(stamp) if max_ts is None else max(max_ts, int(stamp))
        if problem is None and _ended_early(max_ts, index_end, _duration_end(container, stream)):
            problem = ("packets end before the container's index or duration does "
                       "(file cut off)")
        if problem is None and beyond:
            problem = "the container index points past the end of the file (file cut off)"
    finally:
        container.close()
    table = np.sort(np.asarray(pts, dtype=np.int64))
    return _PacketTable(table, np.sort(np.asarray(keys, dtype=np.int64)), origin, problem)


def read_timestamps(path: PathLike, *, strict: bool = True) -> np.ndarray:
    """Every frame's presentation time, from the packets alone (no pixel decoding).

    Parameters
    ----------
    path : str or os.PathLike
        Video file.
    strict : bool, default True
        Raise :class:`VideoTruncatedError` if the file ends early (the times read so far are
        lost); with False, log a warning and return what was read.

    Returns
    -------
    ndarray, shape (N,), float64, seconds
        Times since the stream start in presentation order (strictly increasing); element ``i``
        is the ``pts`` of the frame :func:`read_frames` yields with ``index == i``.

    Raises
    ------
    VideoError
        Unreadable file, or a duplicated timestamp (naming the frame index).
    VideoTruncatedError
        ``strict`` and the file ends before its index says.
    """
    file = _check_file(path)
    table = _packet_table(file)
    info = probe(file)
    seconds = (table.pts - table.origin).astype(np.float64) * float(info.time_base)
    # Exact tick arithmetic first, then one float conversion: keeps pts / time_base integral.
    duplicate = np.flatnonzero(np.diff(table.pts) == 0)
    if duplicate.size:
        i = int(duplicate[0]) + 1
        raise VideoTimestampError(
            file, f"frame index {i} repeats the timestamp {seconds[i]:.6f} s of the frame "
            "before it", frame_index=i
        )
    if table.problem is not None:
        last = len(seconds) - 1
        reason = (
            f"video ends early: {table.problem}; last good frame index {last}"
            + (f" at {seconds[last]:.6f} s" if last >= 0 else "")
        )
        if strict:
            lg = Frame(last, float(seconds[last]), np.empty(0, np.uint8)) if last >= 0 else None
            raise VideoTruncatedError(file, reason, last_good=lg)
        log.warning("%s: %s", file, reason)
    return seconds


def find_gaps(pts: np.ndarray, fps: float | Fraction | None = None, *,
              tolerance: float = 0.5) -> list[Gap]:
    """Find dropped frames: steps between consecutive timestamps longer than one period.

    Parameters
    ----------
    pts : ndarray, shape (N,), seconds
        Increasing frame times (e.g. from :func:`read_timestamps`).
    fps : float or Fraction, optional
        Nominal frame rate (frames/s); default: from the median step.
    tolerance : float, default 0.5
        A step counts as a gap when it exceeds ``(1 + tolerance)`` periods.

    Returns
    -------
    list of Gap
    """
    times = np.asarray(pts, dtype=np.float64)
    if times.ndim != 1:
        raise ValueError(f"pts must be a 1-D array of seconds, got shape {times.shape}")
    if not tolerance > 0:
        raise ValueError(f"tolerance must be > 0 periods, got {tolerance}")
    if times.size < 2:
        return []
    steps = np.diff(times)
    if np.any(steps <= 0):
        i = int(np.flatnonzero(steps <= 0)[0])
        raise ValueError(f"pts must strictly increase; pts[{i + 1}] <= pts[{i}]")
    if fps is None:
        period = float(np.median(steps))
    else:
        if not float(fps) > 0:
            raise ValueError(f"fps must be > 0 frames/s, got {fps}")
        period = 1.0 / float(fps)
    gaps = []
    for i in np.flatnonzero(steps > (1.0 + tolerance) * period):
        gaps.append(Gap(int(i), float(times[i]), float(times[i + 1]),
                        max(int(round(steps[i] / period)) - 1, 1)))
    return gaps


# ------------------------------------------------------------------------------------ reading
def _check_seconds(name: str, value: float | None) -> float | None:
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise TypeError(f"{name} must be seconds (a number) or None, got {type(value).__name__}")
    if not math.isfinite(float(value)) or float(value) < 0:
        raise ValueError(f"{name} must be a finite number of seconds >= 0, got {value}")
    return float(value)


#: Planar 4:2:0 formats converted straight from their planes (value: full-range luma).
_PLANAR_420 = {"yuv420p": False, "yuvj420p": True}
#: Limited-range ("MPEG", 16-235) luma to the full range 0-255, the mapping FFmpeg's swscale
#: uses for yuv420p -> gray8 (identical for every value).
_LIMITED_TO_FULL = np.clip(np.round((np.arange(256) - 16) * 255 / 219), 0, 255).astype(np.uint8)


def _full_range(frame) -> bool:
    """Whether a planar 4:2:0 frame's luma is full range (JPEG) rather than limited (MPEG)."""
    return _PLANAR_420[frame.format.name] or frame.color_range == 2


def _plane(frame, k: int) -> np.ndarray:
    """Plane ``k`` of a decoded frame as a (height, width) view of the decoder's memory."""
    plane = frame.planes[k]
    rows = np.frombuffer(plane, np.uint8, count=plane.line_size * plane.height)
    return rows.reshape(plane.height, plane.line_size)[:, :plane.width]


def frame_planes(frame: av.VideoFrame) -> tuple[np.ndarray, np.ndarray, np.ndarray, bool]:
    """The Y, U, V planes of a yuv420p/yuvj420p frame as views, and whether it is full range.

    Returns
    -------
    y : ndarray, shape (H, W), uint8
    u, v : ndarray, shape (ceil(H / 2), ceil(W / 2)), uint8
        Views of the decoder's memory (they keep the frame alive; copy what must outlive it).
    full_range : bool
        Luma 0-255 (JPEG range) rather than 16-235.
    """
    if frame.format.name not in _PLANAR_420:
        raise ValueError(f"frame_planes needs a yuv420p/yuvj420p frame, got {frame.format.name}")
    return _plane(frame, 0), _plane(frame, 1), _plane(frame, 2), _full_range(frame)


def full_range_luma(luma: np.ndarray, full_range: bool) -> np.ndarray:
    """A new full-range (0-255) copy of a luma plane or crop (``frame_planes``), uint8.

    Limited-range luma is mapped with the table swscale uses for yuv420p -> gray8.
    """
    return np.ascontiguousarray(luma) if full_range else cv2.LUT(luma, _LIMITED_TO_FULL)


def _convert_planar_420(frame, *, gray: bool, roi: tuple[int, int, int, int] | None) -> np.ndarray:
    """Luma or BGR pixels of a yuv420p frame, converted only inside ``roi``.

    Converting the whole picture costs about as much as decoding it, so the crop is taken from
    the planes first. Luma is the Y plane mapped to full range exactly as swscale maps it; BGR
    is OpenCV's BT.601 limited-range conversion (each 2x2 block shares its chroma sample), so
    a crop is always the same pixels as the crop of the whole converted picture. Full-range
    colour (yuvj420p) and odd frame sizes go through swscale.
    """
    width, height = frame.width, frame.height
    x0, y0, x1, y1 = roi if roi is not None else (0, 0, width, height)
    full_range = _full_range(frame)
    if gray:
        # a new contiguous array: the decoder's buffer is not kept alive
        return full_range_luma(_plane(frame, 0)[y0:y1, x0:x1], full_range)
    if full_range or width % 2 or height % 2:
        image = frame.to_ndarray(format="bgr24")
        return image[y0:y1, x0:x1].copy() if roi is not None else image
    # the enclosing even-aligned block, so that chroma rows/columns line up with luma pairs
    ex0, ey0 = x0 - x0 % 2, y0 - y0 % 2
    ex1, ey1 = x1 + x1 % 2, y1 + y1 % 2
    planes = (_plane(frame, 0)[ey0:ey1, ex0:ex1],
              _plane(frame, 1)[ey0 // 2:ey1 // 2, ex0 // 2:ex1 // 2],
              _plane(frame, 2)[ey0 // 2:ey1 // 2, ex0 // 2:ex1 // 2])
    i420 = np.concatenate([p.ravel() for p in planes]).reshape(-1, ex1 - ex0)
    bgr = cv2.cvtColor(i420, cv2.COLOR_YUV2BGR_I420)
    if (ex0, ey0, ex1, ey1) != (x0, y0, x1, y1):
        bgr = np.ascontiguousarray(bgr[y0 - ey0:y1 - ey0, x0 - ex0:x1 - ex0])
    return bgr


def _planar_luma_shrunk(frame, roi, shrink: int) -> np.ndarray:
    """Block-averaged luma of a yuv420p frame's crop, mapped to full range after shrinking."""
    x0, y0, x1, y1 = roi if roi is not None else (0, 0, frame.width, frame.height)
    h, w = (y1 - y0) // shrink, (x1 - x0) // shrink
    luma = _plane(frame, 0)[y0:y0 + h * shrink, x0:x0 + w * shrink]
    # an exact integer factor: OpenCV's block-averaging path (the general one is ~10x slower)
    small = cv2.resize(luma, (w, h), interpolation=cv2.INTER_AREA)
    return full_range_luma(small, _full_range(frame))


def frame_array(frame: av.VideoFrame, *, gray: bool = False,
                roi: tuple[int, int, int, int] | None = None, shrink: int = 1) -> np.ndarray:
    """Pixels of a decoded frame (e.g. from ``read_frames(..., raw=True)``), only inside ``roi``.

    Parameters
    ----------
    frame : av.VideoFrame
    gray : bool, default False
        Luma, full range, shape (H, W), instead of BGR, shape (H, W, 3).
    roi : (x0, y0, x1, y1), optional
        Half-open crop in pixels, inside the frame (not checked here: :func:`read_frames`
        checks its own ``roi``).
    shrink : int, default 1
        Luma only: average blocks of ``shrink`` x ``shrink`` pixels (the crop's size rounded
        down to whole blocks), before the range mapping, so the mapping runs on the small image.

    Returns
    -------
    ndarray, uint8
        A new contiguous array (the decoder's buffer is not kept alive). For yuv420p only the
        crop is converted; the pixels are those of the crop of the whole converted picture.
    """
    if isinstance(shrink, bool) or not isinstance(shrink, int) or shrink < 1:
        raise ValueError(f"shrink must be an int >= 1, got {shrink!r}")
    if shrink > 1 and not gray:
        raise ValueError("shrink applies to luma only (gray=True)")
    if frame.format.name in _PLANAR_420:
        if shrink > 1:
            return _planar_luma_shrunk(frame, roi, shrink)
        return _convert_planar_420(frame, gray=gray, roi=roi)
    image = frame.to_ndarray(format="gray" if gray else "bgr24")
    if roi is not None:
        x0, y0, x1, y1 = roi
        image = image[y0:y1, x0:x1].copy()
    if shrink > 1:
        h, w = image.shape[0] // shrink, image.shape[1] // shrink
        image = cv2.resize(image[:h * shrink, :w * shrink], (w, h), interpolation=cv2.INTER_AREA)
    return image


class FrameReader(Iterator[Frame]):
    """Iterator over the frames of a stretch of video; returned by :func:`read_frames`.

    After iteration ends (or at any time) these attributes tell what happened:

    Attributes
    ----------
    info : VideoInfo
    truncated : bool
        The file ended early or had undecodable packets (only set without ``strict``; with
        ``strict`` the same is raised as :class:`VideoTruncatedError` after the last frame).
    error : VideoError or None
        The problem, as the exception that ``strict`` would have raised.
    last_good : Frame or None
        Index and pts of the last frame decoded in the range (image not kept: empty array).
    dropped_pts : list of float
        Seconds of frames dropped because their timestamp did not increase
        (``on_backwards="drop"``).
    frames_decoded : int
        Frames the decoder produced, lead-in after a seek included (the cost of the read).
    """

    def __init__(self, path: PathLike, *, start: float | None, stop: float | None, gray: bool,
                 roi: tuple[int, int, int, int] | None, every: int, strict: bool,
                 on_backwards: Literal["raise", "drop"],
                 index: Literal["pts_order", "frame_rate"],
                 tap: Callable[[av.VideoFrame, int, float], None] | None = None,
                 raw: bool = False) -> None:
        if tap is not None and not callable(tap):
            raise TypeError(f"tap must be a callable (frame, index, pts) or None, got {type(tap).__name__}")
        self.tap = tap
        self.raw = bool(raw)
        self.start = _check_seconds("start", start)
        self.stop = _check_seconds("stop", stop)
        if self.start is not None and self.stop is not None and self.stop <= self.start:
            raise ValueError(f"stop ({stop} s) must be greater than start ({start} s)")
        if isinstance(every, bool) or not isinstance(every, int) or every < 1:
            raise ValueError(f"every must be an int >= 1, got {every!r}")
        if on_backwards not in ("raise", "drop"):
            raise ValueError(f"on_backwards must be 'raise' or 'drop', got {on_backwards!r}")
        if index not in ("pts_order", "frame_rate"):
            raise ValueError(f"index must be 'pts_order' or 'frame_rate', got {index!r}")
        self.info = probe(path)
        self.path = self.info.path
        self.roi = self._check_roi(roi)
        if index == "frame_rate" and not self.info.fps:
            raise VideoError(self.path, "index='frame_rate' needs a frame rate; the file has none")
        self.gray = bool(gray)
        self.every = every
        self.strict = bool(strict)
        self.on_backwards = on_backwards
        self.index_mode = index
        self.truncated = False
        self.error: VideoError | None = None
        self.last_good: Frame | None = None
        self.dropped_pts: list[float] = []
        self.frames_decoded = 0
        self._table = _packet_table(self.path) if index == "pts_order" else None
        self._gen = self._run()

    def _check_roi(self, roi):
        if roi is None:
            return None
        try:
            x0, y0, x1, y1 = (int(v) for v in roi)
        except (TypeError, ValueError):
            raise TypeError(f"roi must be (x0, y0, x1, y1) integers in pixels, got {roi!r}") from None
        if tuple(roi) != (x0, y0, x1, y1):
            raise TypeError(f"roi must be integer pixels, got {roi!r}")
        w, h = self.info.width, self.info.height
        if not (0 <= x0 < x1 <= w and 0 <= y0 < y1 <= h):
            raise ValueError(
                f"roi {roi!r} must satisfy 0 <= x0 < x1 <= {w} and 0 <= y0 < y1 <= {h} "
                f"(frame size of {self.path})"
            )
        return x0, y0, x1, y1

    # iterator protocol -------------------------------------------------------------------
    def __iter__(self) -> FrameReader:
        return self

    def __next__(self) -> Frame:
        return next(self._gen)

    def close(self) -> None:
        """Stop decoding and close the file (also done at exhaustion and by ``with``)."""
        self._gen.close()

    def __enter__(self) -> FrameReader:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # decoding ----------------------------------------------------------------------------
    def _index_of(self, ticks: int, seconds: float) -> int:
        if self._table is None:
            return int(round(seconds * float(self.info.fps)))
        table = self._table.pts
        i = int(np.searchsorted(table, ticks))
        if i < table.size and table[i] == ticks:
            return i
        # A frame whose packet the demux pass never saw (e.g. decoded from a corrupt tail).
        log.warning("%s: frame at %.6f s is not in the packet table; index estimated",
                    self.path, seconds)
        return i

    def _note(self, problems: list[str], what: str) -> None:
        where = "" if self.last_good is None else f" (after frame index {self.last_good.index})"
        # Keep the first occurrence of each kind of problem, with where it first happened.
        if not any(p.startswith(what) for p in problems):
            problems.append(what + where)

    def _decoded(self, container, stream, problems: list[str]):
        """Decoded frames in presentation order; demux/decode failures go to `problems`."""
        demux = container.demux(stream)
        failures_in_a_row = 0
        while True:
            try:
                packet = next(demux)
            except StopIteration:
                return
            except av.error.FFmpegError as exc:
                self._note(problems, f"reading packets failed: {exc.strerror or exc}")
                return
            if packet.size:
                for stamp in (packet.pts, packet.dts):
                    if stamp is not None:
                        self._max_ts = max(self._max_ts, int(stamp))
                if packet.is_corrupt:
                    self._note(problems, "a packet is corrupt (file cut off or damaged)")
            try:
                frames = packet.decode()
            except av.error.FFmpegError as exc:
                self._note(problems, f"decoding failed: {exc.strerror or exc}")
                failures_in_a_row += 1
                if failures_in_a_row >= _MAX_FAILURES_IN_A_ROW:
                    self._note(problems, f"gave up after {failures_in_a_row} undecodable "
                                         "packets in a row")
                    return
                continue  # the decoder resynchronises at the next keyframe
            failures_in_a_row = 0
            self.frames_decoded += len(frames)
            yield from frames

    def _run(self) -> Iterator[Frame]:
        file, container, stream = _open(self.path)
        try:
            yield from self._frames(container, stream)
        finally:
            container.close()

    def _frames(self, container, stream) -> Iterator[Frame]:
        stream.codec_context.thread_type = "AUTO"
        stream.codec_context.thread_count = 0
        for other in container.streams:
            if other.index != stream.index:
                other.discard = av.stream.Discard.all
        time_base = Fraction(stream.time_base)
        tb = float(time_base)
        origin = _origin_ticks(stream)
        index_end, _ = _index_end(stream, self.path.stat().st_size)
        duration_end = _duration_end(container, stream)
        start = self.start or 0.0
        stop = math.inf if self.stop is None else self.stop
        half_tick = 0.5 * tb
        problems: list[str] = []
        self._max_ts = -(1 << 62)

        decoded = self._seek(container, stream, origin, time_base, problems)
        previous = None  # ticks of the last accepted frame
        in_range = 0
        reached_stop = False
        for frame in decoded:
            if frame.pts is None:
                last = None if self.last_good is None else self.last_good.index
                after = "" if last is None else f" after frame index {last}"
                raise VideoError(self.path, f"a decoded frame{after} has no timestamp",
                                 frame_index=None if last is None else last + 1)
            ticks = int(frame.pts)
            seconds = (ticks - origin) * tb
            if previous is None and seconds < start - half_tick:
                continue  # lead-in from the keyframe before `start`
            if seconds >= stop - half_tick:
                reached_stop = True
                break
            if previous is not None and ticks <= previous:
                self._backwards(seconds, (previous - origin) * tb)
                continue
            if seconds < start - half_tick:
                continue
            previous = ticks
            index = self._index_of(ticks, seconds)
            self.last_good = Frame(index, seconds, np.empty(0, np.uint8))
            if self.tap is not None:
                self.tap(frame, index, seconds)
            if in_range % self.every == 0:
                yield Frame(index, seconds, frame if self.raw else self._image(frame))
            in_range += 1

        max_ts = None if self._max_ts == -(1 << 62) else self._max_ts
        if not reached_stop and _ended_early(max_ts, index_end, duration_end):
            self._note(problems, "packets end before the container's index or duration "
                                 "does (file cut off)")
        if not reached_stop and self.info.truncated and not problems:
            self._note(problems, "the container index points past the end of the file")
        if problems:
            self._report(problems)

    def _seek(self, container, stream, origin: int, time_base: Fraction, problems: list[str]):
        """Position the demuxer so that decoding starts at or before `start`; frame iterator."""
        if not self.start:
            return self._decoded(container, stream, problems)
        target = origin + self.start / float(time_base)
        retreat = 0
        one_second = max(int(round(1 / time_base)), 1)
        while True:
            seek_to = max(int(math.floor(target)) - retreat, origin)
            container.seek(seek_to, stream=stream, backward=True, any_frame=False)
            log.debug("%s: seek to tick %d for start %.6f s", self.path, seek_to, self.start)
            problems.clear()
            decoded = self._decoded(container, stream, problems)
            first = next(decoded, None)
            if first is None:
                return iter(())
            # Landing after `start` (possible with B-frames or sparse indexes): back off further.
            landed_before = first.pts is None or first.pts <= target + 0.5
            if landed_before or seek_to <= origin or retreat > (1 << 40):
                return _chain(first, decoded)
            retreat = max(2 * retreat, one_second)

    def _backwards(self, seconds: float, previous: float) -> None:
        after = self.last_good.index if self.last_good is not None else None
        reason = (f"timestamps go backwards: the frame after index {after} "
                  f"(pts {previous:.6f} s) has pts {seconds:.6f} s")
        if self.on_backwards == "raise":
            raise VideoTimestampError(self.path, reason,
                                      frame_index=None if after is None else after + 1)
        log.warning("%s: %s; dropped", self.path, reason)
        self.dropped_pts.append(seconds)

    def _image(self, frame) -> np.ndarray:
        return frame_array(frame, gray=self.gray, roi=self.roi)

    def _report(self, problems: list[str]) -> None:
        unique = problems
        if self.last_good is None:
            where = "no frame in the requested range decoded"
        else:
            where = (f"last good frame index {self.last_good.index} "
                     f"at {self.last_good.pts:.6f} s")
        declared = []
        if self.info.frame_count:
            declared.append(f"{self.info.frame_count} frames")
        if self.info.duration:
            declared.append(f"{self.info.duration:.6f} s")
        expected = f"; the container declares {' over '.join(declared)}" if declared else ""
        reason = f"video truncated or corrupt: {'; '.join(unique)}; {where}{expected}"
        error = VideoTruncatedError(self.path, reason, last_good=self.last_good)
        if self.strict:
            raise error
        self.truncated = True
        self.error = error
        log.warning("%s", error)


def _chain(first, rest):
    yield first
    yield from rest


def read_frames(path: PathLike, *, start: float | None = None, stop: float | None = None,
                gray: bool = False, roi: tuple[int, int, int, int] | None = None,
                every: int = 1, strict: bool = True,
                on_backwards: Literal["raise", "drop"] = "raise",
                index: Literal["pts_order", "frame_rate"] = "pts_order",
                tap: Callable[[av.VideoFrame, int, float], None] | None = None,
                raw: bool = False) -> FrameReader:
    """Decode frames of a video with their real timestamps.

    Parameters
    ----------
    path : str or os.PathLike
        Video file.
    start, stop : float, optional
        Seconds on the ``pts`` clock; yields frames with ``start <= pts < stop``. With a
        ``start``, the file is sought to the keyframe at or before it and decoded from there,
        so a late stretch costs about one GOP of extra decoding, not the whole file.
    gray : bool, default False
        Images of shape (H, W) (luma, full range) instead of (H, W, 3) BGR.
    roi : (x0, y0, x1, y1), optional
        Crop in pixels, half-open (``image[y0:y1, x0:x1]``). Decoding the full picture is the
        floor of the cost, but for yuv420p video only the crop is converted (luma straight from
        the Y plane, colour from the planes' crop), which saves most of the conversion time; the
        pixels are the same as the crop of the whole converted picture.
    every : int, default 1
        Yield every n-th frame of the range, starting with the first (the others are decoded,
        which the codec needs, but not converted to arrays).
    strict : bool, default True
        If the file ends early or has undecodable packets: after the last good frame, raise
        :class:`VideoTruncatedError` (True), or log a warning and set ``reader.truncated``
        and ``reader.error`` (False).
    on_backwards : {"raise", "drop"}, default "raise"
        A frame whose timestamp is not greater than the previous one's raises
        :class:`VideoTimestampError`, or is dropped and listed in ``reader.dropped_pts``.
    index : {"pts_order", "frame_rate"}, default "pts_order"
        How ``Frame.index`` is derived (module notes): position among all packet timestamps
        (exact, VFR and dropped frames), or ``round(pts * fps)`` (CFR only, no table).
    tap : callable, optional
        ``tap(frame, index, pts)`` is called with the decoded ``av.VideoFrame`` of *every* frame
        of the range (also those `every` skips), before any conversion, in presentation order:
        a hook to tee the decoded pictures into something else (e.g. a :class:`VideoWriter`
        making a review copy) without decoding the file a second time. The frame belongs to
        the decoder: use it during the call (``frame.reformat(...)`` makes a copy).
    raw : bool, default False
        Yield the decoded ``av.VideoFrame`` itself as ``Frame.image`` (no conversion to an
        array; `gray` and `roi` do not apply), e.g. to pass it on to :meth:`VideoWriter.write`.

    Returns
    -------
    FrameReader
        An iterator of :class:`Frame`; usable as a context manager; carries ``truncated``,
        ``error``, ``last_good`` and ``dropped_pts`` once iteration ends.

    Raises
    ------
    VideoError
        When called: unreadable file. While iterating: :class:`VideoTimestampError`, and at the
        end :class:`VideoTruncatedError` (``strict``).

    Examples
    --------
    >>> for index, pts, image in read_frames("side.mp4", start=2.0, stop=2.5, gray=True):
    ...     ...                                                  # doctest: +SKIP
    """
    return FrameReader(path, start=start, stop=stop, gray=gray, roi=roi, every=every,
                       strict=strict, on_backwards=on_backwards, index=index, tap=tap, raw=raw)


# ------------------------------------------------------------------------------------ writing
def _as_fraction(name: str, value, *, positive: bool = True) -> Fraction:
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise TypeError(f"{name} must be a number or Fraction, got {type(value).__name__}")
    if isinstance(value, numbers.Integral):
        value = int(value)
    elif not isinstance(value, Fraction):
        value = float(value)
        if not math.isfinite(value):
            raise ValueError(f"{name} must be finite, got {value}")
        value = Fraction(value).limit_denominator(1_000_000)
    value = Fraction(value)
    if positive and value <= 0:
        raise ValueError(f"{name} must be > 0, got {value}")
    return value


def _even_size(width: int, height: int, max_width: int | None) -> tuple[int, int]:
    if max_width is None or width <= max_width:
        return width, height
    scale = max_width / width
    out_w = max(2, int(max_width) // 2 * 2)
    out_h = max(2, int(round(height * scale / 2)) * 2)
    return out_w, out_h


def _mov_track_timescale(time_base: Fraction) -> int:
    """The track timescale FFmpeg's MP4 muxer derives from a stream time base."""
    scale = time_base.denominator
    while scale < 10000:
        scale *= 2
    return scale


class VideoWriter:
    """Write frames to an H.264 or AV1 video, atomically.

    Parameters
    ----------
    path : str or os.PathLike
        Output file; the container follows the suffix (``.mp4``, ``.mkv``). Nothing appears
        under this name until :meth:`close` succeeds.
    fps : int, float or Fraction
        Nominal frame rate in frames/s (``Fraction(30000, 1001)`` for 29.97).
    codec : {"h264", "av1"}, default "h264"
        libx264 or libsvtav1, both 8-bit yuv420p.
    crf : int, optional
        Constant quality (x264: 0-51, default 18; SVT-AV1: 1-63, default 35). Exclusive with
        `bitrate`.
    bitrate : int, optional
        Target bits/s instead of `crf`.
    gop : int, optional
        Keyframe interval in frames; default one second (``round(fps)``). Shorter = faster
        seeking, bigger file.
    preset : str, optional
        Encoder speed preset; default ``"veryfast"`` (x264) / ``"10"`` (SVT-AV1).
    time_base : Fraction, optional
        Seconds per timestamp tick. Default ``1 / fps`` at constant rate and ``1/90000`` when
        explicit timestamps are written. Explicit timestamps are rounded to this tick.
    start_time : float, default 0.0
        Seconds added to every timestamp (the stream's ``start_time`` when read back).
    max_width : int, optional
        Downscale (area filter) so the width is at most this, keeping the aspect ratio, both
        sides rounded to even.
    container_options : dict, optional
        Muxer options, e.g. ``{"movflags": "+faststart"}``.
    encoder_options : dict, optional
        Extra encoder options, e.g. ``{"x264-params": "mbtree=0"}`` (they override the
        defaults above).

    Notes
    -----
    yuv420p needs even sizes: an odd-sized image raises ``ValueError`` unless `max_width`
    rescales it. Pass ``pts`` to :meth:`write` for every frame or for none: with none, frame
    ``i`` gets ``start_time + i / fps``. Use it as a context manager (or call :meth:`close` /
    :meth:`abort`): a writer dropped without either leaves its hidden ``.name.*.tmp.mp4``
    behind. In MP4 the start offset is stored exactly (the movie timescale is raised from
    FFmpeg's 1 ms default to the track's).

    Examples
    --------
    >>> with VideoWriter(out / "clip.mp4", fps=240, crf=20) as writer:   # doctest: +SKIP
    ...     for image in images:
    ...         writer.write(image)
    """

    def __init__(self, path: PathLike, fps: int | float | Fraction, *,
                 codec: Literal["h264", "av1"] = "h264", crf: int | None = None,
                 bitrate: int | None = None, gop: int | None = None, preset: str | None = None,
                 time_base: Fraction | None = None, start_time: float = 0.0,
                 max_width: int | None = None,
                 container_options: dict[str, str] | None = None,
                 encoder_options: dict[str, str] | None = None) -> None:
        if not isinstance(path, (str, os.PathLike)):
            raise TypeError(f"path must be a str or os.PathLike, got {type(path).__name__}")
        self.path = Path(path)
        self.fps = _as_fraction("fps", fps)
        if codec not in _ENCODERS:
            raise ValueError(f"codec must be one of {sorted(_ENCODERS)}, got {codec!r}")
        self._encoder = _ENCODERS[codec]
        if self._encoder == "libsvtav1" and self.fps > _SVT_MAX_FPS:
            raise ValueError(f"{self.path}: SVT-AV1 encodes at most {_SVT_MAX_FPS} fps, "
                             f"got fps={self.fps}")
        if crf is not None and bitrate is not None:
            raise ValueError("give crf or bitrate, not both")
        for name, value in (("crf", crf), ("bitrate", bitrate), ("gop", gop),
                            ("max_width", max_width)):
            lowest = 0 if name == "crf" else 1
            if value is not None and (isinstance(value, bool) or not isinstance(value, int)
                                      or value < lowest):
                raise ValueError(f"{name} must be an int >= {lowest} or None, got {value!r}")
        if max_width is not None and max_width < 2:
            raise ValueError(f"max_width must be >= 2 pixels, got {max_width}")
        self.crf = crf
        self.bitrate = bitrate
        self.gop = gop if gop is not None else max(1, int(round(self.fps)))
        self.preset = preset
        self._time_base = None if time_base is None else _as_fraction("time_base", time_base)
        self.start_time = _as_fraction("start_time", start_time, positive=False)
        if self.start_time < 0:
            raise ValueError(f"start_time must be >= 0 s, got {start_time}")
        self.max_width = max_width
        self._container_options = dict(container_options or {})
        self._encoder_options = {str(k): str(v) for k, v in (encoder_options or {}).items()}
        self._explicit: bool | None = None
        self._last_ticks: int | None = None
        self._count = 0
        self._in_size: tuple[int, int] | None = None
        self._out_size: tuple[int, int] | None = None
        self._container = None
        self._stream = None
        self._closed = False
        self._stack = contextlib.ExitStack()
        self._tmp = self._stack.enter_context(atomic_path(self.path))

    @property
    def frames_written(self) -> int:
        """Number of frames passed to :meth:`write` so far."""
        return self._count

    def __enter__(self) -> VideoWriter:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort()

    def _open(self, w: int, h: int) -> None:
        out_w, out_h = _even_size(w, h, self.max_width)
        if out_w % 2 or out_h % 2:
            raise ValueError(
                f"{self.path}: yuv420p needs an even width and height, got {w}x{h}; crop the "
                "images or pass max_width to rescale"
            )
        if self._encoder == "libsvtav1":
            # SVT-AV1 prints its configuration banner straight to stderr unless told not to.
            os.environ.setdefault("SVT_LOG", "1")
        if self._time_base is None:
            self._time_base = Fraction(1, 90000) if self._explicit else 1 / self.fps
        options = dict(self._container_options)
        if self.path.suffix.lower() in (".mp4", ".mov", ".m4v"):
            # The edit list that carries a start offset is written in the movie timescale
            # (FFmpeg default 1000 = 1 ms): a sub-millisecond offset would shift every frame.
            options.setdefault("movie_timescale", str(_mov_track_timescale(self._time_base)))
        container = av.open(str(self._tmp), mode="w", options=options)
        try:
            stream = container.add_stream(self._encoder, rate=self.fps)
            stream.width, stream.height = out_w, out_h
            stream.pix_fmt = "yuv420p"
            stream.time_base = self._time_base
            stream.codec_context.time_base = self._time_base
            stream.gop_size = self.gop
            options: dict[str, str] = {}
            if self._encoder == "libx264":
                options["preset"] = self.preset or "veryfast"
                if self.bitrate is None:
                    options["crf"] = str(18 if self.crf is None else self.crf)
            else:
                options["preset"] = self.preset or "10"
                if self.bitrate is None:
                    options["crf"] = str(35 if self.crf is None else self.crf)
            if self.bitrate is not None:
                stream.bit_rate = self.bitrate
            options.update(self._encoder_options)
            stream.options = options
        except BaseException:
            container.close()
            raise
        self._container, self._stream = container, stream
        self._in_size, self._out_size = (w, h), (out_w, out_h)

    def write(self, image: np.ndarray, pts: float | Fraction | None = None) -> None:
        """Encode one frame.

        Parameters
        ----------
        image : ndarray, shape (H, W, 3) BGR or (H, W) gray, uint8; or av.VideoFrame
            Same size for every frame. A decoded ``av.VideoFrame`` (e.g. from
            ``read_frames(..., raw=True)`` or a ``tap``) is scaled and converted to yuv420p
            straight from its own pixel format, without a round trip through a BGR array
            (the cheap way to make a downscaled copy of footage being decoded anyway). A frame
            already yuv420p at the output size is encoded as it is, without a copy: its
            ``pts``, ``time_base`` and ``pict_type`` are set to this writer's.
        pts : float or Fraction, optional
            Presentation time in seconds (before adding `start_time`); strictly increasing.
            Give it for every frame (VFR, dropped frames) or for none (constant rate).
        """
        if self._closed:
            raise ValueError(f"{self.path}: writer is closed")
        is_frame = isinstance(image, av.VideoFrame)
        if not is_frame and (not isinstance(image, np.ndarray) or image.dtype != np.uint8 or not (
                image.ndim == 2 or (image.ndim == 3 and image.shape[2] == 3))):
            got = (f"{image.dtype} array of shape {image.shape}" if isinstance(image, np.ndarray)
                   else type(image).__name__)
            raise ValueError(f"{self.path}: frame {self._count} must be a uint8 array of shape "
                             f"(H, W, 3) BGR or (H, W) gray, got {got}")
        explicit = pts is not None
        if self._explicit is None:
            self._explicit = explicit
        elif explicit != self._explicit:
            raise ValueError(f"{self.path}: frame {self._count}: give pts for every frame or "
                             "for none")
        w, h = (image.width, image.height) if is_frame else (image.shape[1], image.shape[0])
        if self._container is None:
            self._open(w, h)
        if (w, h) != self._in_size:
            raise ValueError(f"{self.path}: frame {self._count} is {w}x{h}, earlier frames were "
                             f"{self._in_size[0]}x{self._in_size[1]}")
        if explicit:
            seconds = _as_fraction("pts", pts, positive=False)
            ticks = round((self.start_time + seconds) / self._time_base)
        else:
            ticks = round(self.start_time / self._time_base) + round(
                self._count / (self.fps * self._time_base))
        if ticks < 0:
            raise ValueError(f"{self.path}: frame {self._count} has a negative time ({pts} s)")
        if self._last_ticks is not None and ticks <= self._last_ticks:
            raise ValueError(
                f"{self.path}: frame {self._count} at {pts} s does not come after the previous "
                f"frame (time base {self._time_base} s per tick)"
            )
        if is_frame:
            source = image
        else:
            source = av.VideoFrame.from_ndarray(np.ascontiguousarray(image),
                                                format="gray" if image.ndim == 2 else "bgr24")
        frame = source.reformat(width=self._out_size[0], height=self._out_size[1],
                                format="yuv420p", interpolation="AREA")
        # (same size and format: PyAV hands back the caller's frame itself, encoded without a
        # copy; its timing and picture type below are the encoder's input, its pixels untouched)
        # a decoded picture keeps its type (I/P/B), which encoders take as a forced frame type
        frame.pict_type = av.video.frame.PictureType.NONE
        frame.pts = ticks
        frame.time_base = self._time_base
        for packet in self._stream.encode(frame):
            self._container.mux(packet)
        self._last_ticks = ticks
        self._count += 1

    def close(self) -> None:
        """Flush the encoder, finish the file and move it onto `path`."""
        if self._closed:
            return
        if self._count == 0:
            self.abort()
            raise ValueError(f"{self.path}: no frames were written; nothing was saved")
        try:
            for packet in self._stream.encode(None):
                self._container.mux(packet)
            self._container.close()
        except BaseException as exc:
            self.abort(exc)
            raise
        self._closed = True
        self._stack.close()
        log.debug("%s: wrote %d frames", self.path, self._count)

    def abort(self, exc: BaseException | None = None) -> None:
        """Discard the output: close the encoder and remove the temporary file."""
        if self._closed:
            return
        self._closed = True
        if self._container is not None:
            with contextlib.suppress(Exception):
                self._container.close()
        error = exc if exc is not None else _Aborted()
        with contextlib.suppress(_Aborted):
            self._stack.__exit__(type(error), error, error.__traceback__)


class _Aborted(Exception):
    """Internal signal that makes the atomic context discard its temporary file."""


#: SVT-AV1 options of review copies. They are encoded beside other work (the drone pass, the
#: near cameras), where one encoder thread costs about a quarter less CPU per frame than the
#: encoder's own thread pool, and adaptive quantisation off another fifth, with no difference
#: to see at CRF 38 (measured on the sample preset's 480x270 and 640x360 copies, preset 13).
REVIEW_ENCODER_OPTIONS = {"svtav1-params": "lp=1:aq-mode=0"}
#: Keyframe interval of review copies, s (a viewer seeking decodes at most this much of a small
#: copy; longer than the default 1 s costs a 30 fps copy 15 % less CPU).
REVIEW_KEYFRAME_INTERVAL = 2.0


def _copy_origin(info: VideoInfo) -> Fraction:
    """The source's stream origin on its own tick grid, s: where a review copy's clock starts."""
    return round(Fraction(info.start_time) / info.time_base) * info.time_base


def review_copy_writer(info: VideoInfo, dst: PathLike, *, max_width: int, codec: Literal["av1", "h264"] = "av1",
                       crf: int | None = None, preset: str | None = None) -> tuple[VideoWriter, Fraction]:
    """(writer, origin) for a review copy of the video `info` describes.

    Parameters
    ----------
    info : VideoInfo
        The source (:func:`probe`).
    dst : str or os.PathLike
        Output (``.mp4``); the writer writes it atomically when closed.
    max_width : int
        px (aspect kept, sides even, never upscaled).
    codec, crf, preset
        As in :class:`VideoWriter`; AV1 copies use :data:`REVIEW_ENCODER_OPTIONS`, and every copy
        a keyframe each :data:`REVIEW_KEYFRAME_INTERVAL`.

    Returns
    -------
    writer : VideoWriter
        In the source's time base (frame rate capped at SVT-AV1's 240 for rate control only).
    origin : fractions.Fraction
        The source's start in exact ticks, s: write a frame at ``pts`` (s, :func:`read_frames`
        clock) at ``origin + round(pts / time_base) * time_base`` and it keeps its media time
        tick for tick.
    """
    fps = info.fps or Fraction(30)
    if codec == "av1" and fps > _SVT_MAX_FPS:
        # Only rate control sees the nominal rate; every frame keeps its own timestamp.
        log.info("%s: review copy declared at %d fps (source %s fps)", info.path, _SVT_MAX_FPS, fps)
        fps = Fraction(_SVT_MAX_FPS)
    dst_path = Path(dst)
    if dst_path.resolve() == info.path.resolve():
        raise ValueError(f"{dst_path}: the review copy would overwrite its source")
    origin = _copy_origin(info)
    writer = VideoWriter(dst_path, fps, codec=codec, crf=crf, preset=preset, time_base=info.time_base,
                         max_width=max_width, gop=max(1, round(REVIEW_KEYFRAME_INTERVAL * fps)),
                         encoder_options=REVIEW_ENCODER_OPTIONS if _ENCODERS[codec] == "libsvtav1" else None)
    return writer, origin


def transcode_review_copy(src: PathLike, dst: PathLike, *, max_width: int = 960,
                          codec: Literal["av1", "h264"] = "av1", start: float | None = None,
                          stop: float | None = None, crf: int | None = None,
                          preset: str | None = None, strict: bool = True) -> VideoInfo:
    """Re-encode a stretch of a video, downscaled, keeping the source timestamps.

    Parameters
    ----------
    src : str or os.PathLike
        Source video.
    dst : str or os.PathLike
        Output (``.mp4``), written atomically.
    max_width : int, default 960
        Maximum output width in pixels (aspect kept, sides even).
    codec : {"av1", "h264"}, default "av1"
        AV1 (SVT-AV1) decodes natively in the rerun viewer.
    start, stop : float, optional
        Stretch in seconds on the source ``pts`` clock, as in :func:`read_frames`.
    crf, preset : optional
        Encoder settings, see :class:`VideoWriter`.
    strict : bool, default True
        As in :func:`read_frames`; with False a truncated source yields a shorter copy.

    Returns
    -------
    VideoInfo
        Of the copy. Every copied frame keeps its source media time, in the source time
        base: ``copy.start_time + copy_pts == source.start_time + source_pts``.

    See Also
    --------
    ReviewFrames : the same copy from frames decoded for another purpose (no second decode).
    """
    info = probe(src)
    writer, origin = review_copy_writer(info, dst, max_width=max_width, codec=codec, crf=crf, preset=preset)
    with writer:
        # raw decoded pictures go straight to the scaler (no full-size BGR round trip)
        with read_frames(src, start=start, stop=stop, strict=strict, raw=True) as frames:
            for frame in frames:
                ticks = round(frame.pts / info.time_base)
                writer.write(frame.image, pts=origin + ticks * info.time_base)
    return probe(dst)


#: Bytes of free tee pictures a process keeps for the next review copies (:class:`_PicturePool`):
#: a sample throw's near tee holds up to 3 x 274 pictures of 194 kB (480x270 I420) before
#: they are trimmed, its drone tee up to 200 of 346 kB (640x360).
REVIEW_PICTURE_POOL_BYTES = 160 * 2**20


class _PicturePool:
    """Free I420 arrays of the 2 x 2 tee (:func:`_halve_yuv420p`), reused from frame to frame
    and from throw to throw.

    A fresh array per teed frame cost a sample throw 30 000-40 000 page faults (its ~900 pictures,
    160-190 MB, are freed when the copies are handed to the encoder, glibc returns the memory to
    the system, and the next throw's tee faults it in again): in a decode-and-tee loop over
    sample_102/01's three near videos, 0.06-0.08 s of the tee's 0.11-0.13 s of CPU. Arrays come
    back through :meth:`ReviewFrames.keep` (the frames it drops) and :meth:`ReviewFrames.release`.
    Thread-safe (the drone thread and the main thread tee at once).

    Parameters
    ----------
    capacity : int
        Bytes of free arrays kept; arrays given back beyond it are freed.
    """

    def __init__(self, capacity: int) -> None:
        self.capacity = int(capacity)
        self._free: dict[tuple[int, int], list[np.ndarray]] = {}
        self._bytes = 0
        self._lock = threading.Lock()

    def take(self, shape: tuple[int, int]) -> np.ndarray:
        """A (rows, width) uint8 array, reused if one is free (its contents are garbage)."""
        with self._lock:
            free = self._free.get(shape)
            if free:
                self._bytes -= free[-1].nbytes
                return free.pop()
        return np.empty(shape, np.uint8)

    def give(self, pictures) -> None:
        """Return tee arrays nothing else views any more (other pictures are ignored)."""
        with self._lock:
            for picture in pictures:
                if (isinstance(picture, np.ndarray) and picture.base is None and picture.flags.c_contiguous
                        and self._bytes + picture.nbytes <= self.capacity):
                    self._free.setdefault(picture.shape, []).append(picture)
                    self._bytes += picture.nbytes


_PICTURES = _PicturePool(REVIEW_PICTURE_POOL_BYTES)


class ReviewFrames:
    """Downscaled pictures of frames decoded for another purpose, kept for a review copy.

    A ``tap`` for :func:`read_frames` (or called the same way by a pass that has the decoded
    frames): each frame is scaled to the copy's size as it passes, and :meth:`write` later
    encodes any stretch of them as the same copy :func:`transcode_review_copy` would make,
    without decoding the file a second time.

    Parameters
    ----------
    source : str or os.PathLike
        The video being decoded (for its size, time base and origin).
    max_width : int, default 480
        Width of the copy, px (aspect kept, sides even; never upscaled).
    interpolation : str, default "FAST_BILINEAR"
        swscale filter of the downscale: fast bilinear costs about 0.2 ms a frame from 2704x1520
        on one core (decoding the frame costs 1-5 ms); ``"AREA"`` (0.6 ms from 2704x1520, 0.9 ms
        from 3840x2160) keeps a few-pixel object visible. A yuv420p frame exactly twice the
        copy's size (the sample preset's 960x540 near and 1280x720 drone footage) is averaged
        2 x 2 instead, whatever the filter (0.12-0.15 ms a frame against swscale's 0.22-0.30 ms).

    Notes
    -----
    A 480x270 yuv420p picture is 194 kB: a 1000-frame clip holds about 190 MB until
    :meth:`keep` trims it. The 2 x 2 tee's pictures are reused arrays (:class:`_PicturePool`):
    :meth:`keep` gives back those it drops, :meth:`release` all of them once encoded or copied. Holding the decoded pictures themselves and downscaling only the
    frames a copy needs costs as much CPU (page faults on the decoder's fresh buffers, measured
    with perf on the sample preset) and 4-30 times the memory.
    """

    def __init__(self, source: PathLike, max_width: int = 480, *, interpolation: str = "FAST_BILINEAR") -> None:
        if isinstance(max_width, bool) or not isinstance(max_width, numbers.Integral) or max_width < 2:
            raise ValueError(f"max_width must be an integer >= 2, got {max_width!r}")
        self.info = probe(source)
        self.size = _even_size(self.info.width, self.info.height, int(max_width))
        self.interpolation = str(interpolation)
        self._pts: list[float] = []
        self._pictures: list[av.VideoFrame] = []

    def __call__(self, frame: av.VideoFrame, index: int, pts: float) -> None:
        """The tap: keep a downscaled copy of ``frame`` (at ``pts`` s)."""
        if self._pts and pts <= self._pts[-1]:
            return  # a second pass over the same stretch adds nothing
        self._pts.append(float(pts))
        w, h = self.size
        if frame.format.name == "yuv420p" and (frame.width, frame.height) == (2 * w, 2 * h):
            self._pictures.append(_halve_yuv420p(frame, _PICTURES.take((h * 3 // 2, w))))
        else:
            self._pictures.append(frame.reformat(width=w, height=h, format="yuv420p",
                                                 interpolation=self.interpolation))

    def __len__(self) -> int:
        return len(self._pts)

    @property
    def pts(self) -> np.ndarray:
        """Times of the kept frames, s on the source's :func:`read_frames` clock."""
        return np.asarray(self._pts, dtype=float)

    def keep(self, start: float, stop: float) -> None:
        """Drop every kept frame outside ``start <= pts < stop`` (s); their pictures are reused."""
        inside = [start <= t < stop for t in self._pts]
        _PICTURES.give([p for p, k in zip(self._pictures, inside) if not k])
        self._pts = [t for t, k in zip(self._pts, inside) if k]
        self._pictures = [p for p, k in zip(self._pictures, inside) if k]

    def release(self) -> None:
        """Drop every kept frame, their pictures to be reused by the next tee.

        Call it once the pictures have been encoded or copied (:meth:`write`,
        :meth:`trackkit.review_encoder.ReviewEncoder.write`) and nothing else holds them: a
        later tee overwrites them.
        """
        _PICTURES.give(self._pictures)
        self._pts, self._pictures = [], []

    def covers(self, start: float, stop: float) -> bool:
        """Whether the kept frames span ``[start, stop)`` (s), to within a frame period."""
        if not self._pts:
            return False
        period = float(1 / self.info.fps) if self.info.fps else 1 / 30
        return self._pts[0] <= max(start, 0.0) + 0.5 * period and self._pts[-1] >= min(
            stop, self.info.duration or math.inf) - 1.5 * period

    def write(self, dst: PathLike, *, start: float | None = None, stop: float | None = None,
              codec: Literal["av1", "h264"] = "av1", crf: int | None = None,
              preset: str | None = None) -> VideoInfo:
        """Encode the kept frames with ``start <= pts < stop`` as a review copy.

        Parameters
        ----------
        dst : str or os.PathLike
            Output (``.mp4``), written atomically.
        start, stop : float, optional
            Stretch, s on the source's clock (default: every kept frame).
        codec, crf, preset
            As in :func:`transcode_review_copy`.

        Returns
        -------
        VideoInfo
            Of the copy; its frames keep their source media times exactly, as with
            :func:`transcode_review_copy`.

        Raises
        ------
        ValueError
            No kept frame lies in the stretch (naming `dst` and the source).
        """
        pts, pictures = self.select(dst, start=start, stop=stop)
        return encode_review_pictures(self.info, dst, pictures, pts, max_width=self.size[0], codec=codec, crf=crf,
                                      preset=preset)

    def select(self, dst: PathLike, *, start: float | None = None,
               stop: float | None = None) -> tuple[list[Fraction], list]:
        """The kept frames with ``start <= pts < stop`` and their copy's timestamps.

        Parameters
        ----------
        dst : str or os.PathLike
            The copy they are for (named in the error).
        start, stop : float, optional
            Stretch, s on the source's clock (default: every kept frame).

        Returns
        -------
        pts : list of fractions.Fraction
            Each frame's time in the copy, s: its source media time, tick for tick.
        pictures : list of ndarray (3 * H / 2, W) uint8 I420 or av.VideoFrame yuv420p
            At the copy's size (:attr:`size`).

        Raises
        ------
        ValueError
            No kept frame lies in the stretch (naming `dst` and the source).
        """
        lo = -math.inf if start is None else float(start)
        hi = math.inf if stop is None else float(stop)
        half_tick = 0.5 * float(self.info.time_base)
        chosen = [(t, p) for t, p in zip(self._pts, self._pictures) if lo - half_tick <= t < hi - half_tick]
        if not chosen:
            raise ValueError(f"{dst}: no kept frame of {self.info.path} lies in {lo:.4f}..{hi:.4f} s")
        origin, tb = _copy_origin(self.info), self.info.time_base
        return [origin + round(t / tb) * tb for t, _ in chosen], [p for _, p in chosen]


def encode_review_pictures(info: VideoInfo, dst: PathLike, pictures, pts, *, max_width: int,
                           codec: Literal["av1", "h264"] = "av1", crf: int | None = None,
                           preset: str | None = None) -> VideoInfo:
    """Encode downscaled pictures of the video `info` describes as its review copy.

    What :meth:`ReviewFrames.write` does with its kept frames, given them as they are (the
    review-copy encoder process, :mod:`trackkit.review_encoder`, gets them as arrays in shared
    memory): the same writer, the same timestamps, so the same file.

    Parameters
    ----------
    info : VideoInfo
        The source.
    dst : str or os.PathLike
        Output (``.mp4``), written atomically.
    pictures : sequence of ndarray (3 * H / 2, W) uint8 I420 or av.VideoFrame yuv420p
        At the copy's size (:meth:`ReviewFrames.select`).
    pts : sequence of fractions.Fraction
        Each picture's time in the copy, s, strictly increasing.
    max_width : int
        The copy's width, px.
    codec, crf, preset
        As in :func:`transcode_review_copy`.

    Returns
    -------
    VideoInfo
        Of the copy.
    """
    writer, _ = review_copy_writer(info, dst, max_width=max_width, codec=codec, crf=crf, preset=preset)
    with writer:
        for t, picture in zip(pts, pictures):
            if isinstance(picture, np.ndarray):
                picture = av.VideoFrame.from_ndarray(picture, format="yuv420p")
            writer.write(picture, pts=t)
    return probe(dst)


def _halve_yuv420p(frame: av.VideoFrame, out: np.ndarray | None = None) -> np.ndarray:
    """A yuv420p frame at half its size, as one I420 array.

    Parameters
    ----------
    frame : av.VideoFrame
        yuv420p, with even width and height and both halves even.
    out : ndarray, shape (3 * H / 4, W / 2), uint8, optional
        Written in full and returned (a reused array: :class:`_PicturePool`); a new one if not given.

    Returns
    -------
    ndarray, shape (3 * H / 4, W / 2), uint8
        The luma plane at (H/2, W/2), then the two chroma planes at (H/4, W/4) each, stacked as
        ``av.VideoFrame.from_ndarray(..., format="yuv420p")`` takes them.

    Notes
    -----
    Each output sample is the mean of its 2 x 2 source samples (OpenCV's area filter, whose
    exact 2x path is a few SIMD instructions per pixel): the filter an area or bilinear downscale
    by two amounts to, at a third of the cost of PyAV's ``reformat`` at 960x540, where the
    review copy's tee was a visible part of a small throw's recording time.
    """
    w, h = frame.width // 2, frame.height // 2
    if out is None:
        out = np.empty((h * 3 // 2, w), dtype=np.uint8)
    elif out.shape != (h * 3 // 2, w) or out.dtype != np.uint8 or not out.flags.c_contiguous:
        raise ValueError(f"out must be a C-contiguous uint8 array of shape {(h * 3 // 2, w)}, got "
                         f"{out.dtype} {out.shape}")
    chroma = out[h:].reshape(2, h // 2, w // 2)  # I420: U then V, each (h/2, w/2) packed
    for k, target in enumerate((out[:h], chroma[0], chroma[1])):
        cv2.resize(_plane(frame, k), (target.shape[1], target.shape[0]), dst=target, interpolation=cv2.INTER_AREA)
    return out
