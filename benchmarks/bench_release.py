"""Benchmark of the automatic release-parameter estimators against rendered ground truth.

Renders synthetic sessions (cached under ``--cache``), measures every throw with
:func:`trackkit.release.measure_release` using the true cameras, and prints JSON: per group of
throws and per parameter the median and 95th-percentile absolute error, the coverage of the
reported uncertainty (fraction of throws with |error| <= unc), how many values were missing
(with reasons); and the speed: wall time to measure a throw's near cameras against the time
to just decode them (PyAV, every frame, threaded, no pixel conversion: the floor, as in
bench_process) and the ratio.

Groups: ``sample`` (the sample preset, right-handed backhand), ``full`` (the real cameras'
2704x1520 size), ``other`` (seeds, left-handed and forehand throws, other discs and colours
the tests never use). Spin errors are relative (%).

    .venv/bin/python benchmarks/bench_release.py [--sample 20] [--full 10] [--other 6] [--full-session PATH]

``--calibrate 69`` instead measures the training sessions (never benchmarked) and prints the
floors and factors for ``trackkit/release.py`` (``constants``): the narrowest that cover every
training session, which covers a new session whole with probability >= S / (S + 1)
(:func:`_session_rule`). ``--measured DIR`` keeps each session's
measurement (errors and fitted sigmas) while the measurement code is unchanged, so that a rerun
with other constants, or the benchmark after a recalibration, measures nothing:

    .venv/bin/python benchmarks/bench_release.py --no-render --calibrate 69 --measured /tmp/cov/measured
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd

import simcore

from calibration.files import load_cameras
from trackkit.columns import RELEASE_PARAMETERS, uncertainty_column
from trackkit.release import NEAR_ROLES, measure_release

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_process import decode_seconds  # noqa: E402  (the one decode floor of the benchmarks)

TARGETS = {"speed_mps": (0.2, 0.6), "pitch_deg": (0.7, 2.0), "nose_deg": (0.7, 2.0), "roll_deg": (1.5, 5.0),
           "yaw_deg": (0.7, 2.0), "spin_radps": (1.0, 2.0)}


def _session(cache: Path, name: str, render: bool = True, **kwargs) -> Path | None:
    from trackkit.synthetic.session import write_session
    folder = cache / name
    if not (folder / "truth.csv").is_file():
        if not render:
            logging.warning("session %s not rendered yet: skipped (--no-render)", folder)
            return None
        folder.mkdir(parents=True, exist_ok=True)
        write_session(folder, overwrite=True, **kwargs)
    return folder


def _decode_seconds(throw_dir: Path) -> float:
    """The floor: PyAV decoding every frame of the near videos (threaded, no conversion)."""
    return sum(decode_seconds(throw_dir / f"{role}.mp4")[0] for role in NEAR_ROLES
               if (throw_dir / f"{role}.mp4").exists())


def _fitted_sigma(name: str, uncertainty: float) -> float:
    """The fit's own 1-sigma (CSV units): `uncertainty` without the factor and floor it was reported with.

    ``unc = factor * hypot(sigma, floor)`` (:func:`trackkit.release.reported_uncertainty`), inverted with the
    constants in effect when the throw was measured, so that a cached measurement can be reported
    again with other constants (:func:`_reported`).
    """
    from trackkit.release import COVERAGE_FACTORS, MODEL_ERROR_FLOORS
    total = uncertainty / COVERAGE_FACTORS[name]
    return math.sqrt(max(total ** 2 - MODEL_ERROR_FLOORS.get(name, 0.0) ** 2, 0.0)) if math.isfinite(total) else math.nan


def _reported(row: dict) -> dict:
    """`row` with its ``*_unc`` columns recomputed from its fitted sigmas and the current constants.

    The errors do not depend on :data:`~trackkit.release.COVERAGE_FACTORS` and
    :data:`~trackkit.release.MODEL_ERROR_FLOORS`, only the reported uncertainties do; this is what
    :func:`trackkit.release.reported_uncertainty` gives now. Spin in % of the true rate, as the errors.
    """
    from trackkit.release import reported_uncertainty
    out = dict(row)
    for name in RELEASE_PARAMETERS:
        unc = reported_uncertainty(name, row["sigma_" + name])
        out[uncertainty_column(name)] = 100 * unc / row["truth_" + name] if name == "spin_radps" else unc
    return out


#: Modules a measurement starts from: what :func:`_measure_session` imports.
MEASUREMENT_ROOTS = ("trackkit.release", "calibration.files", "simcore")


def _measurement_modules(root: Path) -> list[Path]:
    """Source files of the modules a measurement can run: the import closure of :data:`MEASUREMENT_ROOTS`.

    Imports anywhere in a module count (a function's lazy import too), and a package counts with
    its ``__init__``; only ``trackkit``, ``calibration`` and ``simcore`` modules are followed.
    So a change to the drone path or the recording, which no measurement imports, keeps the
    cache.
    """
    import ast

    def source(name: str) -> Path | None:
        base = root.joinpath(*name.split("."))
        for path in (base.with_suffix(".py"), base / "__init__.py"):
            if path.is_file():
                return path
        return None

    seen: dict[str, Path] = {}
    todo = list(MEASUREMENT_ROOTS)
    while todo:
        name = todo.pop()
        path = source(name)
        if name in seen or path is None:
            continue
        seen[name] = path
        package = name if path.name == "__init__.py" else name.rpartition(".")[0]
        # a module's parent packages run their __init__ first
        todo += [".".join(name.split(".")[:k]) for k in range(1, name.count(".") + 1)]
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                todo += [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:
                    parts = package.split(".")
                    base = ".".join(parts[:len(parts) - node.level + 1] + ([base] if base else []))
                todo += [base] + [f"{base}.{alias.name}" for alias in node.names]
    return sorted(path for name, path in seen.items() if name.split(".")[0] in ("trackkit", "calibration", "simcore"))


def _code_key() -> str:
    """Hash of the measurement code: what a cached measurement is valid for.

    The abstract syntax trees (comments and formatting do not count) of every module a
    measurement can run (:func:`_measurement_modules`), with the two constants the calibration
    sets (``COVERAGE_FACTORS``, ``MODEL_ERROR_FLOORS``) left out: changing them changes only the
    reported uncertainties, which :func:`_reported` recomputes; any other change remeasures. And
    this file's :func:`_measure_session` and :func:`_fitted_sigma` (what a row holds).
    """
    import ast
    import hashlib
    import importlib.util
    # the packages this process imports (a worktree on PYTHONPATH), not the ones beside this script
    root = Path(importlib.util.find_spec("trackkit").origin).resolve().parents[1]
    digest = hashlib.sha256()
    for path in _measurement_modules(root):
        tree = ast.parse(path.read_text())
        tree.body = [node for node in tree.body if not (
            isinstance(node, (ast.Assign, ast.AnnAssign)) and any(
                isinstance(t, ast.Name) and t.id in ("COVERAGE_FACTORS", "MODEL_ERROR_FLOORS")
                for t in (node.targets if isinstance(node, ast.Assign) else [node.target])))]
        digest.update(str(path.relative_to(root)).encode() + ast.dump(tree).encode())
    # and what this file does with a measurement (not the calibration rule: changing it remeasures nothing)
    here = ast.parse(Path(__file__).read_text())
    digest.update("".join(ast.dump(node) for node in here.body if isinstance(node, ast.FunctionDef)
                          and node.name in ("_measure_session", "_fitted_sigma")).encode())
    return digest.hexdigest()[:16]


def _measure_cached(measured: Path | None, folder: Path, handedness: str, style: str, timing: bool) -> list[dict]:
    """:func:`_measure_session`, kept in ``measured/<session>.json`` while the code (:func:`_code_key`) is unchanged.

    A cached session is measured again when the code changed, or when `timing` asks for decode
    times it was measured without. The uncertainties are always recomputed with the current
    constants (:func:`_reported`). ``measured=None``: always measure, cache nothing.
    """
    if measured is None:
        return [_reported(r) for r in _measure_session(folder, handedness, style, timing)]
    key = _code_key()
    path = measured / f"{folder.name}.json"
    if path.is_file():
        cached = json.loads(path.read_text())
        if cached.get("code") == key and cached.get("session") == str(folder) and (cached.get("timing") or not timing):
            return [_reported(r) for r in cached["rows"]]
        logging.info("%s: cache %s is for other code or without timing: measuring again", folder.name, path)
    rows = _measure_session(folder, handedness, style, timing)
    measured.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps({"code": key, "session": str(folder), "timing": timing, "rows": rows}))
    return [_reported(r) for r in rows]


def _measure_session(folder: Path, handedness: str, style: str, timing: bool) -> list[dict]:
    import tomllib
    cameras = load_cameras(folder / "truth" / "cameras.toml")
    truth = pd.read_csv(folder / "truth.csv", dtype={"throw": str})
    session_wind = tomllib.loads((folder / "session.toml").read_text()).get("wind", {})
    wind = simcore.Wind(float(session_wind.get("speed", 0.0)), math.radians(float(session_wind.get("direction_deg", 0.0))),
                        session_wind.get("profile", "log"), float(session_wind.get("reference_height", 1.5)))
    rows = []
    for _, t in truth.iterrows():
        throw_dir = folder / "throws" / t["throw"]
        meta = tomllib.loads((throw_dir / "truth" / "throw.toml").read_text())
        disc = simcore.load_disc(meta["disc"])
        height = 1.5  # nominal: the measured height is an output
        decode = _decode_seconds(throw_dir) if timing else math.nan
        start = time.perf_counter()
        # the session's measured mean wind (what the pipeline has), not the throw's true wind
        m = measure_release(throw_dir, cameras, release_height=height, handedness=handedness, style=style,
                            diameter=float(disc.diameter), disc=disc, wind=wind)
        elapsed = time.perf_counter() - start
        row = {"session": folder.name, "throw": t["throw"], "measure_s": elapsed, "decode_s": decode}
        for name in RELEASE_PARAMETERS:
            p = m.parameters[name]
            err = p.value - float(t[name])
            if name == "spin_radps":
                err = 100 * err / float(t[name])
                unc = 100 * p.uncertainty / float(t[name])
            else:
                unc = p.uncertainty
            row[name] = err
            row[uncertainty_column(name)] = unc
            row["sigma_" + name] = _fitted_sigma(name, p.uncertainty)
            row["truth_" + name] = float(t[name])
            row[name + "_reason"] = p.reason
        rows.append(row)
        logging.info("%s/%s: %s", folder.name, t["throw"], {k: round(v, 3) for k, v in row.items()
                                                            if isinstance(v, float) and not k.startswith(("sigma_", "truth_"))})
    return rows


def _summary(rows: list[dict]) -> dict:
    out = {"throws": len(rows)}
    for name in RELEASE_PARAMETERS:
        err = np.array([r[name] for r in rows], float)
        unc = np.array([r[uncertainty_column(name)] for r in rows], float)
        ok = np.isfinite(err)
        entry = {"measured": int(ok.sum()), "missing": int((~ok).sum())}
        if ok.any():
            a = np.abs(err[ok])
            entry.update(median=round(float(np.median(a)), 4), p95=round(float(np.percentile(a, 95)), 4),
                         max=round(float(a.max()), 4), bias=round(float(np.median(err[ok])), 4),
                         coverage=round(float(np.mean(a <= unc[ok])), 3),
                         median_unc=round(float(np.median(unc[ok])), 4))
            if name in TARGETS:
                entry["target_median"], entry["target_p95"] = TARGETS[name]
                entry["meets_target"] = bool(entry["median"] <= TARGETS[name][0] and entry["p95"] <= TARGETS[name][1])
        reasons = sorted({r[name + "_reason"] for r in rows if r[name + "_reason"]})
        if reasons:
            entry["reasons"] = reasons[:5]
        out[name if name != "spin_radps" else "spin_pct"] = entry
    measure = np.array([r["measure_s"] for r in rows])
    decode = np.array([r["decode_s"] for r in rows])
    if np.isfinite(decode).any():
        ok = np.isfinite(decode)
        out["speed"] = {"measure_s_per_throw": round(float(np.mean(measure[ok])), 3),
                        "decode_s_per_throw": round(float(np.mean(decode[ok])), 3),
                        "ratio": round(float(np.sum(measure[ok]) / np.sum(decode[ok])), 3)}
    return out


#: Training sessions (4 throws each, seeds never benchmarked), as /tmp/bench_sessions/render.py
#: renders them: right-handed backhand unless stated; disc and colour drawn from the seed.
TRAINING = [dict(seed=501), dict(seed=502), dict(seed=503, handedness="left", style="forehand"),
            dict(seed=504, handedness="right", style="forehand"), dict(seed=505),
            dict(seed=506, handedness="left", style="backhand"), dict(seed=507),
            dict(seed=508, handedness="right", style="forehand"),
            dict(seed=509), dict(seed=510), dict(seed=511, handedness="left", style="forehand"),
            dict(seed=512, handedness="right", style="forehand"), dict(seed=513),
            dict(seed=514, handedness="left", style="backhand"), dict(seed=515),
            dict(seed=516, handedness="right", style="forehand"),
            # at the real cameras' size: the fits are tighter there, the model errors are not
            dict(seed=601, preset="full", throws=2), dict(seed=602, preset="full", throws=3)]


def _session_offset_rms(err: np.ndarray, sessions: np.ndarray) -> float:
    """RMS over training sessions of each session's own systematic error (method of moments).

    A session has one disc, one colour, one scene and one set of cameras, and its throws' errors
    share an offset (the side camera's centroid bias depends on the disc's colour, for one): the
    mean square of the per-session mean errors, less the part their throws' scatter explains
    (``var / n``). Sessions of one throw add no information and are left out. A diagnostic of
    the calibration's output, not an input of its rule.

    Parameters
    ----------
    err : ndarray, shape (N,)
        Signed errors (finite).
    sessions : ndarray, shape (N,)
        Each error's session name.

    Returns
    -------
    float
        Same units as `err`; 0 when the scatter explains the session means.
    """
    means, noise = [], []
    for name in np.unique(sessions):
        e = err[sessions == name]
        if len(e) >= 2:
            means.append(float(np.mean(e)))
            noise.append(float(np.var(e, ddof=1)) / len(e))
    if not means:
        return 0.0
    return float(np.sqrt(max(0.0, float(np.mean(np.square(means))) - float(np.mean(noise)))))


#: The smallest coverage factor the rule gives (the Gaussian 90 % two-sided quantile): a
#: factor below it would promise less than a normal error of the fitted sigma needs.
LEAST_FACTOR = 1.645


def _cover_every_throw(abs_err: np.ndarray, sigma: np.ndarray, *, floors: bool = True) -> tuple[float, float]:
    """The narrowest (floor, factor) whose ``factor * hypot(sigma, floor)`` covers every throw given.

    Floors from 0 to the 95th percentile of |error| (81 steps; 0 only with ``floors=False``);
    for each, the factor is the largest ratio |error| / hypot(sigma, floor), never below
    :data:`LEAST_FACTOR`; the pair with the smallest median reported uncertainty wins.

    Parameters
    ----------
    abs_err, sigma : ndarray, shape (N,)
        Absolute errors and the fits' own 1-sigma (same units, finite, sigma > 0).
    floors : bool
        False: factor only (floor 0), as for the relative spin errors.

    Returns
    -------
    floor, factor : float
        Rounded up (4 and 3 decimals), so that the rounding loses no throw.
    """
    best = None
    for floor in np.linspace(0.0, float(np.percentile(abs_err, 95)), 81) if floors else [0.0]:
        total = np.hypot(sigma, floor)
        factor = max(LEAST_FACTOR, float(np.max(abs_err / total)))
        price = float(np.median(factor * total))
        if best is None or price < best[0] - 1e-12:
            best = (price, float(floor), factor)
    return math.ceil(best[1] * 1e4) / 1e4, math.ceil(best[2] * 1e3) / 1e3


def _session_rule(err: np.ndarray, sigma: np.ndarray, groups: np.ndarray, sessions: np.ndarray, *,
                  floors: bool = True) -> dict:
    """Floor and factor that cover every throw of every training session, and how that holds out of session.

    Throws of one session share one disc, colour, scene and set of cameras, and so an offset: the
    unit a new measurement resembles is a session, not a throw. The rule takes the narrowest
    (floor, factor) covering every training throw (:func:`_cover_every_throw`). Its guarantee is
    the split-conformal one at the session level: if a new session is exchangeable with the S
    training sessions, its largest |error| / hypot(sigma, floor) exceeds the largest of the S
    training sessions' with probability at most 1 / (S + 1), so *all* of a new session's throws
    are covered with probability >= S / (S + 1) (19 sessions: 0.95), and each throw at least as
    often: the 90 % the uncertainties promise, with a margin, without assuming the errors'
    distribution. (The floor is chosen on the same throws, which weakens the bound a little.)
    Earlier rules (a 95th percentile of the training throws' ratios; then that, widened to cover
    95 % of leave-one-session-out throws) covered 0.6-0.85 of some benchmark groups' pitch, yaw
    and spin: a quantile of ~35 ratios is itself too uncertain to promise 90 % elsewhere.

    Parameters
    ----------
    err : ndarray, shape (N,)
        Signed errors (finite), same units as `sigma`.
    sigma : ndarray, shape (N,)
        The fits' own 1-sigma uncertainties (no floor, no factor), positive.
    groups : ndarray, shape (N,)
        Footage size of each throw (the render preset), for the diagnostics.
    sessions : ndarray, shape (N,)
        Session of each throw.
    floors : bool
        False: factor only (floor 0), as for the relative spin errors.

    Returns
    -------
    dict
        ``floor``, ``factor`` (the constants); ``sessions`` (S) and ``session_bound``
        (S / (S + 1)); ``largest_ratios`` (the 3 largest |error| / hypot(sigma, floor), which set
        the factor); and leave-one-session-out diagnostics of the same rule: ``held_out_coverage``
        per footage size (each session's throws given the rule fitted on the others) and
        ``held_out_sessions_covered`` (the fraction of held-out sessions with every throw covered).
    """
    abs_err = np.abs(err)
    floor, factor = _cover_every_throw(abs_err, sigma, floors=floors)
    held_unc = np.empty(len(err))
    whole = []
    for name in np.unique(sessions):
        held = sessions == name
        fl, fa = _cover_every_throw(abs_err[~held], sigma[~held], floors=floors)
        held_unc[held] = fa * np.hypot(sigma[held], fl)
        whole.append(bool(np.all(abs_err[held] <= held_unc[held])))
    ratios = np.sort(abs_err / np.hypot(sigma, floor))[::-1]
    count = len(np.unique(sessions))
    return {"floor": floor, "factor": factor, "sessions": count, "session_bound": round(count / (count + 1), 3),
            "largest_ratios": [round(float(r), 2) for r in ratios[:3]],
            "held_out_coverage": {str(g): round(float(np.mean(abs_err[groups == g] <= held_unc[groups == g])), 3)
                                  for g in np.unique(groups)},
            "held_out_sessions_covered": round(float(np.mean(whole)), 3)}


def _calibrate(cache: Path, count: int, render: bool, measured: Path | None = None) -> dict:
    """Floors and factors from the training renders that cover every training session.

    `TRAINING` (seeds 501..516, 4 sample-size throws each; 601 and 602, 2 and 3 at full size), the first `count` throws, measured once per code version into `measured`
    (:func:`_measure_cached`). Per parameter: the ratios |error| / fitted sigma, the coverage and
    median uncertainty with the current constants, the session offsets, and the rule
    (:func:`_session_rule`) with the median uncertainty it gives and its leave-one-session-out
    diagnostics; ``constants``: the values for ``trackkit/release.py``.
    """
    from trackkit.release import COVERAGE_FACTORS, MODEL_ERROR_FLOORS
    rows = []
    for spec in TRAINING:
        if len(rows) >= count:
            break
        spec = dict(spec)
        hand, style = spec.pop("handedness", "right"), spec.pop("style", "backhand")
        preset, throws = spec.pop("preset", "sample"), spec.pop("throws", 4)
        folder = _session(cache, f"train_{spec['seed']}", render, throws=throws, preset=preset,
                          handedness=hand, style=style, **spec)
        if folder is not None:
            rows += [dict(row, group=preset) for row in _measure_cached(measured, folder, hand, style, timing=False)]
    out = {"throws": len(rows), "sessions": sorted({r["session"] for r in rows}),
           "code": _code_key()}
    constants = {"COVERAGE_FACTORS": {}, "MODEL_ERROR_FLOORS": {}}
    groups = np.array([r["group"] for r in rows])
    sessions = np.array([r["session"] for r in rows])
    for name in RELEASE_PARAMETERS:
        err = np.array([r[name] for r in rows], float)
        unc_now = np.array([r[uncertainty_column(name)] for r in rows], float)
        sigma = np.array([r["sigma_" + name] for r in rows], float)
        if name == "spin_radps":
            # errors in % of the true rate; release.py has no relative floor: factor only
            sigma = 100 * sigma / np.array([r["truth_" + name] for r in rows], float)
        ok = np.isfinite(err) & np.isfinite(sigma) & (sigma > 0)
        entry = {"measured": int(ok.sum())}
        if ok.any():
            z = np.abs(err[ok]) / sigma[ok]
            rule = _session_rule(err[ok], sigma[ok], groups[ok], sessions[ok], floors=not name.startswith("spin"))
            new_unc = rule["factor"] * np.hypot(sigma[ok], rule["floor"])
            entry.update({
                "factor_p90": round(float(np.percentile(z, 90)), 3),
                "factor_p95": round(float(np.percentile(z, 95)), 3),
                "coverage_now": round(float(np.mean(np.abs(err[ok]) <= unc_now[ok])), 3),
                "median_unc_now": round(float(np.median(unc_now[ok])), 4),
                "session_offset_rms": round(_session_offset_rms(err[ok], sessions[ok]), 4),
                "rule": rule,
                "median_unc_new": {str(g): round(float(np.median(new_unc[groups[ok] == g])), 4)
                                   for g in np.unique(groups[ok])},
                "z": [round(float(v), 2) for v in np.sort(z)]})
            constants["COVERAGE_FACTORS"][name] = rule["factor"]
            if rule["floor"] > 0:
                constants["MODEL_ERROR_FLOORS"][name] = rule["floor"]
        else:
            constants["COVERAGE_FACTORS"][name] = COVERAGE_FACTORS[name]
            if MODEL_ERROR_FLOORS.get(name):
                constants["MODEL_ERROR_FLOORS"][name] = MODEL_ERROR_FLOORS[name]
        out[name] = entry
    out["constants"] = constants
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sample", type=int, default=20, help="throws of the sample preset")
    parser.add_argument("--full", type=int, default=10, help="throws at 2704x1520 (sessions of 5, seeds 201..)")
    parser.add_argument("--full-session", type=Path, default=None,
                        help="an existing full-size synthetic session to measure instead of rendering one")
    parser.add_argument("--other", type=int, default=6, help="left-handed/forehand/other-disc throws")
    parser.add_argument("--cache", type=Path, default=Path("/tmp/bench_sessions"))
    parser.add_argument("--no-render", action="store_true", help="use only sessions already rendered")
    parser.add_argument("--calibrate", type=int, default=0,
                        help="instead: measure this many training throws (TRAINING: seeds 501..516, 601, 602, "
                             "never benchmarked; 69 is all) and print the floor and factor with which each "
                             "parameter's uncertainty covers every training session ('constants')")
    parser.add_argument("--measured", type=Path, default=None,
                        help="folder caching each session's measurement (errors and fitted sigmas) while the "
                             "measurement code is unchanged: reruns with other constants measure nothing")
    parser.add_argument("--no-timing", action="store_true", help="skip the decode floor (no speed figures)")
    parser.add_argument("-v", "--verbose", action="store_true")
    args = parser.parse_args()
    logging.basicConfig(level=logging.INFO if args.verbose else logging.WARNING)
    args.cache.mkdir(parents=True, exist_ok=True)
    render = not args.no_render
    if args.calibrate:
        print(json.dumps(_calibrate(args.cache, args.calibrate, render, args.measured), indent=1))
        return
    report = {}
    groups = {}
    # sample preset: sessions of 4 throws, seeds 101.. (tests use other seeds)
    rows = []
    for k in range(math.ceil(args.sample / 4)):
        n = min(4, args.sample - 4 * k)
        folder = _session(args.cache, f"sample_{101 + k}", render, seed=101 + k, throws=n, preset="sample")
        if folder is not None:
            rows += _measure_cached(args.measured, folder, "right", "backhand", timing=not args.no_timing)
    groups["sample"] = rows
    rows = []
    if args.full and args.full_session is not None:
        rows += _measure_cached(args.measured, args.full_session, "right", "backhand",
                                timing=not args.no_timing)[:args.full]
    elif args.full:
        # sessions of 5 throws, seeds 201.. (each one's 4K drone calibration footage is rendered once)
        for k in range(math.ceil(args.full / 5)):
            n = min(5, args.full - 5 * k)
            folder = _session(args.cache, f"full_{201 + k}", render, seed=201 + k, throws=n, preset="full")
            if folder is not None:
                rows += _measure_cached(args.measured, folder, "right", "backhand",
                                        timing=not args.no_timing)[:n]
    groups["full"] = rows
    rows = []
    variants = [("left", "backhand", "cd1", "blue"), ("right", "forehand", "fd2", "pink"),
                ("left", "forehand", "cd5", "white"), ("right", "backhand", "dd2", "red"),
                ("right", "forehand", "cd1", "green"), ("left", "backhand", "fd2", "purple")]
    for k in range(args.other):
        hand, style, disc, colour = variants[k % len(variants)]
        folder = _session(args.cache, f"other_{301 + k}", render, seed=301 + k, throws=1, preset="sample",
                          handedness=hand, style=style, disc=disc, color=colour)
        if folder is not None:
            rows += _measure_cached(args.measured, folder, hand, style, timing=False)
    groups["other"] = rows
    for name, rows in groups.items():
        if rows:
            report[name] = _summary(rows)
    print(json.dumps(report, indent=1))


if __name__ == "__main__":
    main()
