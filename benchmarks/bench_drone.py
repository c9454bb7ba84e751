"""Benchmark of the drone path tracker against rendered sessions' truth.

Usage::

    .venv/bin/python benchmarks/bench_drone.py SESSION [SESSION ...]     # synthetic sessions
    .venv/bin/python benchmarks/bench_drone.py --render 2                   # render small ones first

Per throw, the drone clip is mapped and tracked in the pipeline's single pass
(:func:`trackkit.drone_path.track_drone_clip`, the drone's calibrated intrinsics when
``calibration/cameras.toml`` has them; ``clip_s`` is its time) and the path mapped twice: with the
*true* heights for the parallax (the tracker and mapping alone) and with a *nominal* flight
matched to the measured flight time (no release parameters); both take the release time and
heading from the quadratic early-track fit. A third mode, ``release_shape``, is what the pipeline
does when the near cameras measured the release: true heights, and the release time and heading
from aligning a simulation of the release with the early track
(:func:`trackkit.drone_path.release_from_shape`). The release simulated there is the throw's
true release except the yaw (the drone's own quadratic heading) under the session's *measured*
wind (not the throw's true wind), so the shape carries the wind error but not the near cameras'
errors, and it is fitted without the nuisance parameters the pipeline gives it (the measured
release's nose and roll, the wind, the track offset: ``trackkit.pipeline._shape_nuisance``); their
effect is measured through the whole pipeline (``bench_process.py``, docs/process.md). Errors: path RMS against the true path
at the same time since release (each on its own release-time estimate), landing point, initial
heading (yaw, with its 1-sigma ``yaw_unc_deg``) and release time. A throw whose landing the tracker
did not see (``landed`` False: lost or left the image) has ``landing_m`` null and counts in
``landing_not_seen``, not in the landing mean. Prints one JSON object.
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import sys
import tempfile
import time
import tomllib
from dataclasses import replace
from pathlib import Path

import numpy as np
import pandas as pd

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from trackkit.drone_path import track_drone_clip  # noqa: E402

TARGETS = {"path_rms_m": 0.3, "landing_m": 0.5, "yaw_deg": 0.7}


def _errors(path, truth: pd.DataFrame, true_yaw: float, true_release: float) -> dict:
    if not path.ok or not len(path):
        return {"status": path.status, "message": path.message}
    valid = np.isfinite(path.xy[:, 0]) & np.isfinite(path.t)
    tau = np.clip(path.t[valid], 0.0, float(truth["t"].iloc[-1]))
    tx, ty = np.interp(tau, truth["t"], truth["x"]), np.interp(tau, truth["t"], truth["y"])
    distance = np.hypot(path.xy[valid, 0] - tx, path.xy[valid, 1] - ty)
    landing = truth[["x", "y"]].to_numpy()[-1]
    # no landing error where the tracker says it did not see the landing (landing_point is NaN)
    landing_m = float(np.hypot(*(path.landing_point - landing))) if path.landed else None
    return {
        "path_rms_m": float(np.sqrt(np.mean(distance**2))),
        "path_max_m": float(distance.max()),
        "landing_m": landing_m,
        "yaw_deg": float((math.degrees(path.heading) - true_yaw + 180) % 360 - 180),
        "yaw_unc_deg": float(math.degrees(path.heading_unc)),
        "release_time_ms": 1000.0 * (path.release_time - true_release),
        "found_fraction": float(path.found.mean()),
        "landed": bool(path.landed),
        "status": path.status,
        "message": path.message,
    }


def bench_session(folder: Path, work_width: int = 1280) -> dict:
    from calibration.files import load_cameras
    from calibration.session import load_calibration_config
    from simcore import ReleaseParameters, simulate
    from trackkit.pipeline import _nominal_heights
    from trackkit.session import load_session

    session = load_session(folder)
    gcps = load_calibration_config(folder).ground_control
    cameras_toml = folder / "calibration" / "cameras.toml"
    drone_camera = None
    if cameras_toml.is_file():
        drone_camera = next((c for c in load_cameras(cameras_toml).values() if c.role == "drone"), None)
    entry = session.camera_for_role("drone")
    results = {}
    for throw in session.throws:
        video = throw.videos.get("drone")
        if video is None or throw.truth is None:
            continue
        truth = pd.read_csv(throw.truth / "path.csv")
        release = tomllib.loads((throw.truth / "throw.toml").read_text())["release"]
        true_release = tomllib.loads((throw.truth / "release_times.toml").read_text())["drone"]["release_time"]
        started = time.perf_counter()
        clip = track_drone_clip(video, gcps, camera=drone_camera, height=entry.height if entry else 100.0,
                                release_height=throw.release_height, min_inliers=15, work_width=work_width)
        clip_seconds = time.perf_counter() - started
        ground, path = clip.ground, clip.path
        key = f"{folder.name}/{throw.id}"
        disc = throw.load_disc()
        if not ground.ok:
            results[key] = {"status": "no ground map", "message": ground.reason}
            continue
        if path is None or not path.ok:
            results[key] = {"status": "no path", "message": "" if path is None else path.message}
            continue
        true_heights = path.with_height(ground.ground_map, (truth["t"].to_numpy(), truth["z"].to_numpy()))
        nominal = path
        for _ in range(2):
            heights = _nominal_heights(nominal, throw, session, disc, throw.wind)
            if heights is None:
                break
            nominal = nominal.with_height(ground.ground_map, heights)
        shaped = true_heights
        try:
            simulated = simulate(disc, ReleaseParameters.from_degrees(
                speed=release["speed_mps"], spin=release["spin_radps"], pitch=release["pitch_deg"],
                roll=release["roll_deg"], nose=release["nose_deg"], yaw=math.degrees(true_heights.heading),
                release_height=throw.release_height, spin_direction=int(release.get("spin_direction", 1)),
                release_position=tuple(map(float, true_heights.release_point))), throw.wind)
            shaped = true_heights.with_height(ground.ground_map, (truth["t"].to_numpy(), truth["z"].to_numpy()),
                                              shape=(simulated.t, simulated.position[:, :2], simulated.release.yaw))
        except ValueError as exc:
            logging.getLogger(__name__).warning("%s/%s: no release_shape mode: %s", folder.name, throw.id, exc)
        results[key] = {
            "clip_s": clip_seconds, "frames_decoded": clip.frames_decoded,
            "true_heights": _errors(true_heights, truth, release["yaw_deg"], true_release),
            "nominal_heights": _errors(nominal, truth, release["yaw_deg"], true_release),
            "release_shape": _errors(shaped, truth, release["yaw_deg"], true_release),
        }
    return results


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("sessions", nargs="*", help="synthetic session folders")
    parser.add_argument("--render", type=int, default=0, help="render this many 1-throw sessions first")
    parser.add_argument("--work-width", type=int, default=1280,
                        help="px: drone frames wider than this are registered on a copy this wide")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.WARNING)
    folders = [Path(s) for s in args.sessions]
    if args.render:
        from trackkit.synthetic import write_session
        from trackkit.synthetic.presets import get_preset

        preset = replace(get_preset("tiny"), name="drone-bench", drone=get_preset("sample").drone)
        work = Path(tempfile.mkdtemp(prefix="bench_drone_"))
        for seed in range(args.render):
            folder = work / f"seed{seed}"
            write_session(folder, seed=100 + seed, throws=1, preset=preset)
            folders.append(folder)
    throws = {}
    for folder in folders:
        throws.update(bench_session(folder, args.work_width))
    summary = {}
    for mode in ("true_heights", "nominal_heights", "release_shape"):
        rows = [v[mode] for v in throws.values() if mode in v and "path_rms_m" in v[mode]]
        if rows:
            summary[mode] = {
                "throws": len(rows),
                "path_rms_m_mean": float(np.mean([r["path_rms_m"] for r in rows])),
                "landing_m_mean": (float(np.mean(seen)) if (seen := [r["landing_m"] for r in rows
                                                                       if r["landing_m"] is not None]) else None),
                "landing_not_seen": int(sum(r["landing_m"] is None for r in rows)),
                "yaw_deg_abs_mean": float(np.mean([abs(r["yaw_deg"]) for r in rows])),
                "within_targets": {k: int(sum(r[k] is not None and abs(r[k]) <= v for r in rows))
                                   for k, v in TARGETS.items()},
                # share of throws whose yaw error is within 1 and 2 sigma of the reported uncertainty
                "yaw_coverage_1sigma": float(np.mean([abs(r["yaw_deg"]) <= r["yaw_unc_deg"] for r in rows])),
                "yaw_coverage_2sigma": float(np.mean([abs(r["yaw_deg"]) <= 2 * r["yaw_unc_deg"] for r in rows])),
            }
    print(json.dumps({"benchmark": "drone path", "work_width": args.work_width, "targets": TARGETS, "summary": summary,
                      "throws": throws},
                     indent=1, default=lambda x: round(x, 4) if isinstance(x, float) else str(x)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
