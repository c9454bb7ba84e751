"""Accuracy and cost of the CFD step (trackkit.aero) against the study's published tables.

Prints one JSON object. Targets (issue: the study's CFD step): the ``coarse`` preset within 10 %
of the published dd2 table on C_L and C_D over -10..30 degrees and within 0.01 on C_M; Table
1's throws flown with the CFD-made table land within 3 m of the same throws with the published
table; the ``smoke`` chain (case, mesh, solve, collect, simulate) in under 5 minutes.

Usage::

    .venv/bin/python benchmarks/bench_aero.py --sweep RUNS/dd2      # a finished (part) sweep
    .venv/bin/python benchmarks/bench_aero.py --smoke               # time the smoke chain

``--sweep`` compares every converged angle of a sweep with the reference table (default the
library's dd2) and flies Table 1's throws with the collected table (angles not simulated filled
from the reference, so with few CFD angles the landing figure measures only those angles'
effect). Needs the reference data (``shared/reference``) for the throws.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import os
import platform
import tempfile
import time
from pathlib import Path

import numpy as np

from simcore import ReleaseParameters, Wind, load_disc, simulate
from trackkit import aero


def _reference_dir() -> Path | None:
    for c in (os.environ.get("TRACKKIT_REFERENCE"), Path(__file__).resolve().parents[2] / "shared" / "reference"):
        if c and (Path(c) / "throws" / "release_parameters.csv").is_file():
            return Path(c)
    return None


def compare_table(results, reference) -> dict:
    rows = []
    for r in results:
        if r.status != "converged" and r.status != "unconverged":
            rows.append({"alpha": r.alpha, "status": r.status, "message": r.message})
            continue
        ref = dict(zip(("Cl", "Cd", "Cm"), (float(v[0]) for v in reference.coefficients(np.radians([r.alpha])))))
        row = {"alpha": r.alpha, "status": r.status, "iterations": r.iterations, "cells": r.cells,
               "wall_time_s": round(r.wall_time, 1), "y_plus_mean": round(r.y_plus, 1),
               "layers_added": round(r.layers_added, 2) if np.isfinite(r.layers_added) else None}
        for k in ("Cl", "Cd", "Cm"):
            row[k] = round(getattr(r, k), 5)
            row[f"{k}_published"] = round(ref[k], 5)
        row["Cl_rel_err"] = round(abs(r.Cl - ref["Cl"]) / max(abs(ref["Cl"]), 1e-9), 4)
        row["Cd_rel_err"] = round(abs(r.Cd - ref["Cd"]) / ref["Cd"], 4)
        row["Cm_abs_err"] = round(abs(r.Cm - ref["Cm"]), 5)
        row["within_target"] = bool(row["Cl_rel_err"] <= 0.10 and row["Cd_rel_err"] <= 0.10
                                    and row["Cm_abs_err"] <= 0.01)
        rows.append(row)
    return {"angles": rows}


def throws(disc, reference, ref_dir: Path) -> list[dict]:
    out = []
    with open(ref_dir / "throws" / "release_parameters.csv", newline="") as handle:
        for row in csv.DictReader(handle):
            release = ReleaseParameters.from_degrees(
                speed=float(row["speed_mps"]), spin=float(row["spin_radps"]), pitch=float(row["pitch_deg"]),
                roll=float(row["roll_deg"]), nose=float(row["nose_deg"]), yaw=float(row["yaw_deg"]))
            wind = Wind.from_degrees(float(row["wind_speed_mps"]), float(row["wind_direction_deg"]))
            a = simulate(disc, release, wind).landing_point
            b = simulate(reference.with_mass(disc.mass), release, wind).landing_point
            out.append({"throw": int(row["throw"]), "landing_cfd_m": [round(float(v), 2) for v in a],
                        "landing_published_m": [round(float(v), 2) for v in b],
                        "landing_distance_m": round(float(np.linalg.norm(a - b)), 2)})
    return out


def bench_sweep(path: Path, reference_name: str, include_unconverged: bool = False) -> dict:
    reference = load_disc(reference_name)
    results = aero.sweep_results(path)
    out = {"sweep": str(path), "preset": aero.load_sweep(path).preset.describe(),
           "reference": reference_name, **compare_table(results, reference)}
    ref_dir = _reference_dir()
    accept = {"converged", "unconverged"} if include_unconverged else {"converged"}
    usable = [r for r in results if r.status in accept]
    if usable and ref_dir is not None:
        with tempfile.TemporaryDirectory() as tmp:
            done = aero.collect(path, Path(tmp) / "cfd.yaml", fill=reference,
                                include_unconverged=include_unconverged)
            out["cfd_alpha"] = list(done.cfd_alpha)
            out["throws"] = throws(done.disc, reference, ref_dir)
            out["throws_note"] = ("angles outside cfd_alpha come from the reference table, so this "
                                  "measures only the simulated angles' effect on the landing")
    return out


def bench_smoke() -> dict:
    import trimesh

    reason = aero.openfoam_missing()
    if reason:
        return {"smoke": "not run", "reason": reason}
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        mesh = trimesh.creation.icosphere(subdivisions=4)
        mesh.apply_scale([0.1055, 0.1055, 0.012])
        mesh.export(tmp / "ellipsoid.stl")
        t0 = time.perf_counter()
        sweep = aero.write_case(tmp / "ellipsoid.stl", tmp / "sweep", preset="smoke", alphas=[0, 10])
        results = aero.run_sweeps(sweep, settings=aero.RunSettings(nice=19))[sweep.root]
        done = aero.collect(sweep, tmp / "e.yaml", fill="dd2")
        release = ReleaseParameters.from_degrees(speed=24.7, spin=138, pitch=15.5, roll=21.8, nose=0, yaw=-31.6)
        flight = simulate(done.disc, release, Wind.from_degrees(4.8, 0.0))
        elapsed = time.perf_counter() - t0
    return {"smoke_chain_s": round(elapsed, 1), "smoke_target_s": 300,
            "smoke_angles": [{"alpha": r.alpha, "status": r.status, "Cl": round(r.Cl, 4), "Cd": round(r.Cd, 4),
                        "Cm": round(r.Cm, 4), "cells": r.cells} for r in results],
            "landing_m": [round(float(v), 2) for v in flight.landing_point]}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sweep", type=Path, help="sweep folder to compare with the reference")
    parser.add_argument("--reference", default="dd2", help="published table (library disc or YAML)")
    parser.add_argument("--smoke", action="store_true", help="time the smoke chain")
    parser.add_argument("--include-unconverged", action="store_true",
                        help="fly the table with angles that ran but did not meet the convergence check")
    args = parser.parse_args()
    out = {"machine": {"cpus": os.cpu_count(), "python": platform.python_version()}}
    if args.sweep:
        out.update(bench_sweep(args.sweep, args.reference, args.include_unconverged))
    if args.smoke or not args.sweep:
        out.update(bench_smoke())
    print(json.dumps(out, indent=1, default=lambda v: None if isinstance(v, float) and math.isnan(v) else v))


if __name__ == "__main__":
    main()
