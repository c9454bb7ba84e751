"""Benchmark of ``trackkit process``: time per throw against the time to decode its videos, with
and without the rerun recordings, and the accuracy against a synthetic session's truth.

Usage::

    .venv/bin/python benchmarks/bench_process.py                       # renders a 2-throw "sample" session
    .venv/bin/python benchmarks/bench_process.py --session PATH        # an existing synthetic session
    .venv/bin/python benchmarks/bench_process.py --preset full --throws 1

Prints one JSON object: per throw the processing time (without recording), the decode time of
its videos (PyAV, every frame, threaded, no pixel conversion) and their ratio, the extra time of
the recording (``recording_extra_s``: the recording step itself; ``recording_overhead_s``: the
throw's time with recording minus without, which also counts the review copies: their pictures
teed from the near cameras' search pass and the drone pass, encoded beside the other steps), and the errors against the truth
(``trackkit.pipeline.score_against_truth``), and per release parameter the share of throws
whose error is within the run's reported uncertainty (``coverage``). With ``--repeat N`` both configurations run N times,
alternating, and every time is the median over the runs (``process_s_runs`` lists them).
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import shutil
import sys
import tempfile
import time
from pathlib import Path

import av
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from trackkit.pipeline import ProcessSettings, process_session, score_against_truth  # noqa: E402
from trackkit.session import load_session  # noqa: E402

TARGETS = {"path_rms_m": 0.3, "landing_error_m": 0.5, "drone_yaw_error_deg": 0.7}


def decode_seconds(path: Path) -> tuple[float, int]:
    """Seconds to decode every frame of a video (threaded, no conversion) and the frame count."""
    started = time.perf_counter()
    count = 0
    with av.open(str(path)) as container:
        stream = container.streams.video[0]
        stream.thread_type = "AUTO"
        for _ in container.decode(stream):
            count += 1
    return time.perf_counter() - started, count


def _round(value, digits=4):
    if isinstance(value, float):
        return None if not math.isfinite(value) else round(value, digits)
    if isinstance(value, dict):
        return {k: _round(v, digits) for k, v in value.items()}
    return value


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--session", help="existing synthetic session (default: render one)")
    parser.add_argument("--preset", default="sample")
    parser.add_argument("--throws", type=int, default=2)
    parser.add_argument("--seed", type=int, default=11)
    parser.add_argument("--samples", type=int, default=500, help="Monte Carlo samples")
    parser.add_argument("--keep", help="keep the rendered session and outputs in this folder")
    parser.add_argument("--repeat", type=int, default=1,
                        help="run both configurations this many times, alternating; a throw's times are "
                             "the medians (a shared machine's noise is larger than the recording's cost)")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.WARNING)

    work = Path(args.keep) if args.keep else Path(tempfile.mkdtemp(prefix="bench_process_"))
    work.mkdir(parents=True, exist_ok=True)
    render_seconds = None
    if args.session:
        session_dir = Path(args.session)
    else:
        from trackkit.synthetic import write_session

        session_dir = work / "session"
        started = time.perf_counter()
        write_session(session_dir, seed=args.seed, throws=args.throws, preset=args.preset, overwrite=True)
        render_seconds = time.perf_counter() - started
    session = load_session(session_dir)

    # calibrate once (not part of a throw's time), then time the throws with a cold cache
    started = time.perf_counter()
    process_session(session_dir, work / "calibrate_only", throws=[session.throws[0].id],
                    settings=ProcessSettings(monte_carlo_samples=0, recording=False, progress=False))
    calibration_seconds = time.perf_counter() - started

    if args.repeat < 1:
        parser.error(f"--repeat must be >= 1, got {args.repeat}")
    runs: dict[str, list] = {"without_recording": [], "with_recording": []}
    for _ in range(args.repeat):
        for label, recording in (("without_recording", False), ("with_recording", True)):
            out = work / f"out_{label}"
            shutil.rmtree(out, ignore_errors=True)
            settings = ProcessSettings(monte_carlo_samples=args.samples, recording=recording, force=True,
                                       progress=False)
            started = time.perf_counter()
            result = process_session(session_dir, out, settings=settings)
            runs[label].append((result, time.perf_counter() - started, out))

    def medians(label):
        """Per throw: the median of each timing over the repeats (the last run's result)."""
        last = runs[label][-1][0]
        out = []
        for k, throw in enumerate(last.throws):
            keys = set().union(*(r.throws[k].timings for r, _, _ in runs[label]))
            timings = {key: float(np.median([r.throws[k].timings.get(key, np.nan) for r, _, _ in runs[label]]))
                       for key in keys if key != "pid"}
            out.append((throw, timings, [r.throws[k].timings.get("total_s", np.nan) for r, _, _ in runs[label]]))
        return out

    plain, with_rec = medians("without_recording"), medians("with_recording")
    total = float(np.median([t for _, t, _ in runs["without_recording"]]))
    total_rec = float(np.median([t for _, t, _ in runs["with_recording"]]))
    out = runs["without_recording"][-1][2]
    scores = score_against_truth(session_dir, out) if (session_dir / "truth.csv").is_file() else {}
    throws = {}
    for throw, (t_plain, plain_timings, plain_all), (_, rec_timings, rec_all) in zip(session.throws, plain, with_rec):
        decode = {}
        frames = {}
        for role, video in sorted(throw.videos.items()):
            seconds, count = decode_seconds(video)
            decode[role], frames[role] = seconds, count
        decode_total = sum(decode.values())
        process_time = plain_timings.get("total_s", float("nan"))
        process_time_rec = rec_timings.get("total_s", float("nan"))
        recording_time = rec_timings.get("recording_s", float("nan"))
        score = scores.get(throw.id, {})
        throws[throw.id] = {
            "status": t_plain.status,
            "process_s": process_time,
            "decode_s": decode_total,
            "ratio": process_time / decode_total if decode_total else None,
            "recording_extra_s": recording_time,
            # the whole cost of the recording: review copies teed/encoded during the other steps included
            "recording_overhead_s": process_time_rec - process_time,
            "recording_overhead_fraction": (process_time_rec - process_time) / process_time if process_time else None,
            "ratio_with_recording": process_time_rec / decode_total if decode_total else None,
            "process_s_runs": {"without_recording": plain_all, "with_recording": rec_all},
            "steps_s": {k: v for k, v in plain_timings.items() if k != "total_s" and k.endswith("_s")},
            "steps_with_recording_s": {k: v for k, v in rec_timings.items() if k != "total_s" and k.endswith("_s")},
            "decode_per_video_s": decode,
            "frames": frames,
            "errors": score,
            "within_drone_targets": {k: bool(abs(score.get(k, float("nan"))) <= v) for k, v in TARGETS.items()},
        }
    ratios = [v["ratio"] for v in throws.values() if v["ratio"] is not None]
    # the share of measured values within their reported uncertainty, per release parameter
    covered: dict[str, list[bool]] = {}
    for value in throws.values():
        for key, error in value["errors"].items():
            if not key.endswith("_error"):
                continue
            name = key.removesuffix("_error")
            uncertainty = value["errors"].get(f"{name}_uncertainty", float("nan"))
            if math.isfinite(error) and math.isfinite(uncertainty):
                covered.setdefault(name, []).append(abs(error) <= uncertainty)
    report = {
        "benchmark": "trackkit process",
        "session": str(session_dir),
        "preset": args.preset if not args.session else "given",
        "render_s": render_seconds,
        "calibration_s": calibration_seconds,
        "repeat": args.repeat,
        "session_s": {"without_recording": total, "with_recording": total_rec},
        "throws": throws,
        "mean_ratio": float(np.mean(ratios)) if ratios else None,
        "median_recording_overhead_fraction": float(np.median(
            [v["recording_overhead_fraction"] for v in throws.values() if v["recording_overhead_fraction"] is not None]))
        if throws else None,
        "coverage": {name: float(np.mean(flags)) for name, flags in covered.items()},
        "coverage_counts": {name: len(flags) for name, flags in covered.items()},
        "targets": {"ratio_max": 1.5, "recording_overhead_fraction_max": 0.2, "coverage_min": 0.9, **TARGETS},
    }
    print(json.dumps(_round(report), indent=1))
    if not args.keep:
        shutil.rmtree(work, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
