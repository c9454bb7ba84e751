"""How much writing a throw's rerun recording adds to processing the throw.

Renders a synthetic throw at realistic footage sizes (three near cameras at 240 fps, a drone at
30 fps), then times

* ``decode``: decoding every frame of the four videos (PyAV, threaded, no pixel conversion, as
  ``benchmarks/bench_process.py`` measures it): the floor of any processing of the throw;
* ``processing``: what any processing of the throw must at least do: decode every frame of the
  four videos and touch its pixels, simulate the throw and run the Monte Carlo (500 samples,
  the pipeline's default). The real pipeline also detects the disc in each frame, so this is a
  lower bound and the ratios to it upper bounds;
* ``recording_cold``: :func:`trackkit.recording.write_throw_recording` from the source videos
  alone: it decodes the stretch around the release again and encodes the AV1 review copies,
  then logs overlays, the 3D field, series, documents and the blueprint;
* ``recording_pipeline``: what ``trackkit process`` pays: each camera's pictures teed into a
  :class:`trackkit.video.ReviewFrames` while a pass decodes the footage anyway (``*_tee_s``: the
  decode with the tap minus the decode without it, so the downscale of every passing frame) and
  the copy encoded from them (``*_encode_s``), and the recording step itself, which logs the
  ready copies (``recording_log``). ``near_transcode_s`` is what a copy transcoded from its
  source would cost instead (decoding the stretch again).

Prints one JSON object: ``ratio_*`` = cost / processing (target <= 0.20) and
``*_to_decode`` = cost / decode (the recording should stay well under 0.20 of it, as the
processing itself gets faster). Timings are the best of ``--repeat`` runs.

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

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
sys.path.insert(0, str(Path(__file__).resolve().parent))

import simcore  # noqa: E402
from bench_process import decode_seconds  # noqa: E402
from test_recording_support import synthetic_review  # noqa: E402
from trackkit import recording  # noqa: E402
from trackkit.video import ReviewFrames, probe, read_frames, transcode_review_copy  # noqa: E402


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


def near_transcode_seconds(review, folder: Path, settings: recording.RecordingSettings) -> dict[str, float]:
    """Per near camera: its review copy transcoded from the source, as the pipeline makes it."""
    seconds = {}
    for role, camera in review.cameras.items():
        if role == "drone" or camera.video is None:
            continue
        start, stop = settings.near_copy_window(camera.release_time)
        started = time.perf_counter()
        transcode_review_copy(camera.video, folder / f"{review.throw}_{role}_review.mp4",
                              max_width=settings.near_max_width, codec="av1", start=start, stop=stop,
                              crf=settings.crf, preset=settings.preset, strict=False)
        seconds[role] = time.perf_counter() - started
    return seconds


def _decode(video, start=None, stop=None, tap=None) -> float:
    started = time.perf_counter()
    with read_frames(video, start=start, stop=stop, raw=True, tap=tap) as frames:
        for _ in frames:
            pass
    return time.perf_counter() - started


def tee_seconds(review, folder: Path, settings: recording.RecordingSettings) -> dict[str, dict[str, float]]:
    """Per camera: the tap's cost on a decode of the footage the pipeline's pass decodes (the
    near cameras' whole video, the drone's stretch) and the copy's encoding from the kept frames."""
    out = {}
    for role, camera in review.cameras.items():
        if camera.video is None:
            continue
        if role == "drone":
            start = max(0.0, camera.release_time - settings.drone_margin[0])
            stop = camera.release_time + review.simulated.flight_time + settings.drone_margin[1]
            frames = ReviewFrames(camera.video, settings.drone_max_width, interpolation="AREA")
            decode_range, copy_range = (start, stop), (None, None)
        else:
            frames = ReviewFrames(camera.video, settings.near_max_width)
            decode_range, copy_range = (None, None), settings.near_copy_window(camera.release_time)
        plain = _decode(camera.video, *decode_range)
        teed = _decode(camera.video, *decode_range, tap=frames)
        started = time.perf_counter()
        frames.write(folder / f"{review.throw}_{role}_review.mp4", start=copy_range[0], stop=copy_range[1],
                     crf=settings.crf, preset=settings.preset)
        out[role] = {"tee_s": max(0.0, teed - plain), "encode_s": time.perf_counter() - started}
    return out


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
    settings = recording.RecordingSettings()
    with tempfile.TemporaryDirectory(prefix="bench-recording-") as tmp:
        folder = Path(tmp)
        started = time.perf_counter()
        synthetic = synthetic_review(folder / "videos", monte_carlo_samples=500, **sizes)
        render = time.perf_counter() - started
        review = synthetic.review
        videos = [c.video for c in review.cameras.values() if c.video is not None]
        decode = min(sum(decode_seconds(v)[0] for v in videos) for _ in range(args.repeat))
        processing = min(processing_seconds(review) for _ in range(args.repeat))
        cold = []
        for i in range(args.repeat):
            out = recording.write_throw_recording(review, folder / f"throw_{i}.rrd", review_dir=folder / "cold")
            cold.append(out.seconds)
            size = out.path.stat().st_size
        copies = folder / "copies"
        copies.mkdir()
        near_runs = [near_transcode_seconds(review, copies, settings) for _ in range(args.repeat)]
        near = min(near_runs, key=lambda runs: sum(runs.values()))
        tee_runs = [tee_seconds(review, copies, settings) for _ in range(args.repeat)]
        tee = {role: {k: min(run[role][k] for run in tee_runs) for k in ("tee_s", "encode_s")}
               for role in tee_runs[0]}
        ready = dataclasses.replace(review, cameras={
            role: dataclasses.replace(c, review_video=copies / f"{review.throw}_{role}_review.mp4")
            for role, c in review.cameras.items() if c.video is not None})
        logged = min(recording.write_throw_recording(ready, folder / f"ready_{i}.rrd").seconds
                     for i in range(args.repeat))
        pipeline = sum(v["tee_s"] + v["encode_s"] for v in tee.values()) + logged
        footage = {}
        for role, c in review.cameras.items():
            if c.video is not None:
                info = probe(c.video)
                footage[role] = f"{info.width}x{info.height}@{float(info.fps):g}fps,{info.frame_count}fr"
        print(json.dumps({
            "benchmark": "recording",
            "footage": footage,
            "settings": {"near_window_s": list(settings.near_window), "near_max_width": settings.near_max_width,
                         "drone_max_width": settings.drone_max_width, "drone_margin_s": list(settings.drone_margin),
                         "crf": settings.crf, "preset": settings.preset},
            "render_s": round(render, 2),
            "decode_s": round(decode, 3),
            "processing_s": round(processing, 3),
            "recording_cold_s": round(min(cold), 3),
            "recording_cold_runs_s": [round(v, 3) for v in cold],
            "near_transcode_s": {k: round(v, 3) for k, v in near.items()},
            "tee_and_encode_s": {role: {k: round(x, 3) for k, x in v.items()} for role, v in tee.items()},
            "recording_log_s": round(logged, 3),
            "recording_pipeline_s": round(pipeline, 3),
            "ratio_cold": round(min(cold) / processing, 3),
            "ratio_pipeline": round(pipeline / processing, 3),
            "cold_to_decode": round(min(cold) / decode, 3),
            "pipeline_to_decode": round(pipeline / decode, 3),
            "log_to_decode": round(logged / decode, 3),
            "target_ratio": 0.2,
            "rrd_mb": round(size / 1e6, 2),
        }))


if __name__ == "__main__":
    main()
