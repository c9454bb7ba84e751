"""How much writing a throw's rerun recording adds to processing the throw.

Renders a synthetic throw at realistic footage sizes (three near cameras at 240 fps, a drone at
30 fps), then times

* ``processing``: what any processing of the throw must at least do: decode every frame of the
  four videos (the estimators look at each one), simulate the throw and run the Monte Carlo
  (500 samples, the pipeline's default). The real pipeline also detects the disc in each frame,
  so this is a lower bound and the ratio below an upper bound;
* ``recording_cold``: :func:`trackkit.recording.write_throw_recording` from the source videos:
  it decodes the stretch around the release again and encodes the AV1 review copies, then logs
  overlays, the 3D field, series, documents and the blueprint;
* ``recording_teed``: the same when the pipeline hands over review copies it encoded while it
  decoded the footage anyway (``CameraReview.review_video``): the cost is the AV1 encoding of
  the already-decoded frames (``tee_encode``, timed here on frames held in memory) plus logging.

Prints one JSON object; ``ratio_*`` = recording / processing (target <= 0.20).

Usage: ``.venv/bin/python benchmarks/bench_recording.py [--small] [--repeat N]``
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import logging
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

import simcore  # noqa: E402
from test_recording_support import synthetic_review  # noqa: E402
from trackkit import recording  # noqa: E402
from trackkit.video import VideoWriter, probe, read_frames  # noqa: E402


def processing_seconds(review) -> float:
    """Decode every frame of every video, simulate, Monte Carlo (500)."""
    started = time.perf_counter()
    for camera in review.cameras.values():
        if camera.video is not None:
            with read_frames(camera.video) as frames:
                for frame in frames:
                    frame.image.mean()       # touch the pixels as a detector would
    disc = simcore.load_disc("dd2")
    release = simcore.ReleaseParameters.from_degrees(speed=24.0, spin=130.0, pitch=12.0, roll=15.0,
                                                     nose=0.0, yaw=-8.0, release_height=1.5)
    wind = simcore.Wind.from_degrees(3.0, 20.0)
    simcore.simulate(disc, release, wind)
    simcore.monte_carlo(disc, release, wind, samples=500, rng=0)
    return time.perf_counter() - started


def tee_encode_seconds(review, copies: Path, settings) -> float:
    """Time to encode the review copies from frames already decoded (as a teeing pipeline would)."""
    total = 0.0
    for role, camera in review.cameras.items():
        if camera.video is None:
            continue
        copy = probe(copies / f"{review.throw}_{role}_review.mp4")
        source = probe(camera.video)
        start = copy.start_time - source.start_time
        stop = start + copy.duration + 1e-6
        with read_frames(camera.video, start=start, stop=stop) as frames:
            held = [(frame.pts, frame.image) for frame in frames]
        width = settings.drone_max_width if role == "drone" else settings.near_max_width
        started = time.perf_counter()
        with VideoWriter(copies / f"tee_{role}.mp4", source.fps or 30, codec="av1", crf=settings.crf,
                         preset=settings.preset, max_width=width, time_base=source.time_base) as writer:
            for pts, image in held:
                writer.write(image, pts=pts)
        total += time.perf_counter() - started
    return total


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--small", action="store_true", help="small footage (quick check)")
    parser.add_argument("--repeat", type=int, default=3, help="timings per measurement (best kept)")
    args = parser.parse_args()
    logging.basicConfig(level=logging.WARNING)
    sizes = (dict(near_size=(320, 240), drone_size=(640, 360), near_fps=120.0, drone_fps=30.0, near_duration=2.0)
             if args.small else
             dict(near_size=(1280, 720), drone_size=(1920, 1080), near_fps=240.0, drone_fps=30.0,
                  near_duration=2.5))
    with tempfile.TemporaryDirectory(prefix="bench-recording-") as tmp:
        folder = Path(tmp)
        started = time.perf_counter()
        synthetic = synthetic_review(folder / "videos", monte_carlo_samples=500, **sizes)
        render = time.perf_counter() - started
        review = synthetic.review
        processing = min(processing_seconds(review) for _ in range(args.repeat))
        cold = []
        for i in range(args.repeat):
            out = recording.write_throw_recording(review, folder / f"throw_{i}.rrd",
                                                  review_dir=folder / "copies")
            cold.append(out.seconds)
            size = out.path.stat().st_size
        tee = tee_encode_seconds(review, folder / "copies", recording.RecordingSettings())
        teed_review = dataclasses.replace(review, cameras={
            role: dataclasses.replace(c, review_video=folder / "copies" / f"{review.throw}_{role}_review.mp4")
            for role, c in review.cameras.items() if c.video is not None})
        teed = min(recording.write_throw_recording(teed_review, folder / f"teed_{i}.rrd").seconds
                   for i in range(args.repeat))
        videos = {role: f"{probe(c.video).width}x{probe(c.video).height}@{float(probe(c.video).fps):g}fps,"
                        f"{probe(c.video).frame_count}fr"
                  for role, c in review.cameras.items() if c.video is not None}
        print(json.dumps({
            "benchmark": "recording",
            "footage": videos,
            "render_s": round(render, 2),
            "processing_s": round(processing, 3),
            "recording_cold_s": round(min(cold), 3),
            "recording_cold_runs_s": [round(v, 3) for v in cold],
            "tee_encode_s": round(tee, 3),
            "recording_teed_s": round(teed + tee, 3),
            "ratio_cold": round(min(cold) / processing, 3),
            "ratio_teed": round((teed + tee) / processing, 3),
            "target_ratio": 0.2,
            "rrd_mb": round(size / 1e6, 2),
        }))


if __name__ == "__main__":
    main()
