"""Decode throughput of trackkit.video on near-camera footage (2704x1520, 240 fps, H.264).

Prints one JSON object: frames/s for full decode to BGR and to gray, for the PyAV decode alone
(no conversion to numpy: the floor any reader pays), for the timestamps-only reader, and the
wall time of a seek + decode of a 0.5 s stretch late in the clip.

Usage::

    .venv/bin/python benchmarks/bench_decode.py                  # generates a 3 s clip in a temp folder
    .venv/bin/python benchmarks/bench_decode.py --clip side.mp4  # an existing file (or where to cache one)
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import tempfile
import time
from pathlib import Path

import av
import cv2
import numpy as np

from trackkit import video
from trackkit.video import VideoWriter, probe, read_frames, read_timestamps

WIDTH, HEIGHT, FPS = 2704, 1520, 240


def make_clip(path: Path, seconds: float, seed: int = 0) -> None:
    """A textured field with a moving disc and a little camera shake; x264 veryfast, B-frames,
    keyframe every 0.5 s, ~60 Mbit/s (the order of an action camera at this mode)."""
    rng = np.random.default_rng(seed)
    noise = rng.integers(0, 255, (HEIGHT // 8 + 8, WIDTH // 8 + 8, 3), dtype=np.uint8)
    field = cv2.resize(noise, (WIDTH + 64, HEIGHT + 64), interpolation=cv2.INTER_CUBIC)
    field = cv2.GaussianBlur(field, (0, 0), 3)
    count = int(round(seconds * FPS))
    with VideoWriter(path, FPS, bitrate=60_000_000, gop=FPS // 2, preset="veryfast") as writer:
        for i in range(count):
            dx, dy = int(8 + 6 * np.sin(i / 9)), int(8 + 5 * np.cos(i / 13))
            image = np.ascontiguousarray(field[dy:dy + HEIGHT, dx:dx + WIDTH])
            cx = int(200 + (WIDTH - 400) * i / max(count - 1, 1))
            cy = int(HEIGHT * 0.6 - 500 * np.sin(np.pi * i / max(count - 1, 1)))
            cv2.ellipse(image, (cx, cy), (60, 22), 10, 0, 360, (30, 30, 220), -1)
            writer.write(image)


def timed(fn) -> tuple[float, int]:
    begin = time.perf_counter()
    n = fn()
    return time.perf_counter() - begin, n


def decode_only(path: Path) -> int:
    with av.open(str(path)) as container:
        stream = container.streams.video[0]
        stream.codec_context.thread_type = "AUTO"
        return sum(1 for _ in container.decode(stream))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--clip", type=Path, help="video to read; generated here if missing")
    parser.add_argument("--seconds", type=float, default=3.0, help="length of a generated clip")
    args = parser.parse_args()

    folder = None
    if args.clip is None:
        folder = tempfile.TemporaryDirectory(prefix="bench_decode_")
        args.clip = Path(folder.name) / "near_2704x1520_240.mp4"
    generated = None
    if not args.clip.exists():
        generated, _ = timed(lambda: make_clip(args.clip, args.seconds) or 0)
    info = probe(args.clip)
    total = info.frame_count or len(read_timestamps(args.clip))

    results: dict[str, object] = {
        "clip": {"width": info.width, "height": info.height, "fps": float(info.fps or 0),
                 "frames": total, "duration_s": info.duration, "codec": info.codec,
                 "bytes": args.clip.stat().st_size,
                 "generate_s": None if generated is None else round(generated, 2)},
        "machine": {"cpus": os.cpu_count(), "python": platform.python_version(),
                    "pyav": av.__version__, "opencv": cv2.__version__},
    }

    video._packet_table_cached.cache_clear()
    seconds, _ = timed(lambda: len(read_timestamps(args.clip)))
    results["timestamps_only_fps"] = round(total / seconds, 1)

    seconds, n = timed(lambda: decode_only(args.clip))
    results["pyav_decode_only_fps"] = round(n / seconds, 1)

    seconds, n = timed(lambda: sum(1 for _ in read_frames(args.clip)))
    results["read_frames_bgr_fps"] = round(n / seconds, 1)

    seconds, n = timed(lambda: sum(1 for _ in read_frames(args.clip, gray=True)))
    results["read_frames_gray_fps"] = round(n / seconds, 1)

    start = max(0.0, (info.duration or args.seconds) - 0.9)
    holder: dict[str, int] = {}

    def stretch() -> int:
        reader = read_frames(args.clip, start=start, stop=start + 0.5)
        count = sum(1 for _ in reader)
        holder["decoded"] = reader.frames_decoded
        return count

    seconds, n = timed(stretch)
    results["seek_stretch_0p5s"] = {
        "start_s": round(start, 4), "frames_yielded": n, "frames_decoded": holder["decoded"],
        "wall_s": round(seconds, 3), "yielded_fps": round(n / seconds, 1),
    }
    print(json.dumps(results, indent=2))
    if folder is not None:
        folder.cleanup()


if __name__ == "__main__":
    main()
