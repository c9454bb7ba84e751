"""The coverage calibration of ``benchmarks/bench_release.py`` (the rule behind COVERAGE_FACTORS / MODEL_ERROR_FLOORS)."""

import math
import sys

from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
import bench_release  # noqa: E402

from trackkit.columns import RELEASE_PARAMETERS, uncertainty_column  # noqa: E402
from trackkit.release import COVERAGE_FACTORS, MODEL_ERROR_FLOORS  # noqa: E402


def _sessions(rng, count, throws, offset, scale):
    """Errors of `count` simulated sessions: one shared offset each (N(0, offset)) plus each
    throw's own error, `scale` times its fitted sigma (the covariances miss model errors)."""
    sessions = np.repeat(np.arange(count), throws)
    sigma = rng.uniform(0.03, 0.12, sessions.size)
    err = rng.normal(0.0, offset, count)[sessions] + scale * sigma * rng.standard_normal(sessions.size)
    return err, sigma, sessions


def test_rule_covers_new_sessions():
    # 19 training sessions of 4 throws with a session offset as large as the typical throw error:
    # the rule covers every training throw, and >= 90 % of new sessions' throws in every draw,
    # and a whole new session as often as the session-level conformal bound S / (S + 1) says
    # (pooled over the draws, less 3 binomial sigmas)
    throw_cover, session_cover = [], []
    for seed in range(1, 9):
        rng = np.random.default_rng(seed)
        err, sigma, sessions = _sessions(rng, 19, 4, 0.1, 1.5)
        rule = bench_release._session_rule(err, sigma, np.full(err.size, "sample"), sessions.astype(str))
        assert np.all(np.abs(err) <= rule["factor"] * np.hypot(sigma, rule["floor"]))
        assert rule["factor"] >= bench_release.LEAST_FACTOR and rule["session_bound"] == round(19 / 20, 3)
        new_err, new_sigma, _ = _sessions(rng, 500, 4, 0.1, 1.5)
        covered = (np.abs(new_err) <= rule["factor"] * np.hypot(new_sigma, rule["floor"])).reshape(500, 4)
        throw_cover.append(covered.mean())
        session_cover.append(covered.all(axis=1).mean())
    assert min(throw_cover) >= 0.90, throw_cover
    bound = 19 / 20
    assert np.mean(session_cover) >= bound - 3 * math.sqrt(bound * (1 - bound) / len(session_cover)), session_cover


def test_rule_is_the_narrowest_covering_pair():
    # no floor on the rule's grid with a narrower median uncertainty covers every throw
    rng = np.random.default_rng(4)
    err, sigma, _ = _sessions(rng, 10, 4, 0.05, 2.0)
    floor, factor = bench_release._cover_every_throw(np.abs(err), sigma)
    price = np.median(factor * np.hypot(sigma, floor))
    for other in np.linspace(0.0, np.percentile(np.abs(err), 95), 81):
        need = max(bench_release.LEAST_FACTOR, np.max(np.abs(err) / np.hypot(sigma, other)))
        assert np.median(need * np.hypot(sigma, other)) >= price - 1e-3 * price


def test_held_out_diagnostics_per_footage_size():
    # the few real-size throws have larger errors for their sigmas: one of them, not the many
    # sample-size ones, sets the factor; the held-out diagnostics are given per footage size
    rng = np.random.default_rng(3)
    err, sigma, sessions = _sessions(rng, 8, 4, 0.02, 1.0)
    err_full, sigma_full, sessions_full = _sessions(rng, 2, 3, 0.02, 3.0)
    groups = np.array(["sample"] * err.size + ["full"] * err_full.size)
    rule = bench_release._session_rule(np.r_[err, err_full], np.r_[sigma, sigma_full], groups,
                                       np.r_[sessions, 100 + sessions_full].astype(str))
    ratio_full = np.abs(err_full) / np.hypot(sigma_full, rule["floor"])
    assert np.all(rule["factor"] >= ratio_full), (rule, ratio_full)
    # the held-out figures are those of the rule refitted without each session in turn
    all_err, all_sigma = np.abs(np.r_[err, err_full]), np.r_[sigma, sigma_full]
    names = np.r_[sessions, 100 + sessions_full]
    covered, whole = np.zeros(all_err.size, bool), []
    for name in np.unique(names):
        held = names == name
        floor, factor = bench_release._cover_every_throw(all_err[~held], all_sigma[~held])
        covered[held] = all_err[held] <= factor * np.hypot(all_sigma[held], floor)
        whole.append(covered[held].all())
    assert rule["held_out_coverage"] == {"full": round(float(covered[groups == "full"].mean()), 3),
                                         "sample": round(float(covered[groups == "sample"].mean()), 3)}
    assert rule["held_out_sessions_covered"] == round(float(np.mean(whole)), 3)


def test_relative_spin_has_no_floor():
    rng = np.random.default_rng(5)
    err, sigma, sessions = _sessions(rng, 6, 4, 0.05, 2.0)
    rule = bench_release._session_rule(err, sigma, np.full(err.size, "sample"), sessions.astype(str), floors=False)
    assert rule["floor"] == 0
    assert math.isclose(rule["factor"], max(bench_release.LEAST_FACTOR, np.max(np.abs(err) / sigma)), rel_tol=1e-3)


def test_cached_rows_report_the_current_constants():
    # a cached measurement keeps the fitted sigmas; its uncertainties are those release.py
    # reports with the constants in effect now (spin in % of the true rate, as its error)
    truth = {name: 10.0 + k for k, name in enumerate(RELEASE_PARAMETERS)}
    sigma = {name: 0.01 * (k + 1) for k, name in enumerate(RELEASE_PARAMETERS)}
    row = {f"sigma_{n}": sigma[n] for n in RELEASE_PARAMETERS} | {f"truth_{n}": truth[n] for n in RELEASE_PARAMETERS}
    out = bench_release._reported(row)
    for name in RELEASE_PARAMETERS:
        unc = COVERAGE_FACTORS[name] * math.hypot(sigma[name], MODEL_ERROR_FLOORS.get(name, 0.0))
        expected = 100 * unc / truth[name] if name == "spin_radps" else unc
        assert math.isclose(out[uncertainty_column(name)], expected), name
        # and the sigma recovered from a reported uncertainty is the fit's own
        assert math.isclose(bench_release._fitted_sigma(name, unc), sigma[name]), name


def test_cache_key_covers_the_measurement_code_only():
    # the measurement's import closure: the estimators and what they import, not the drone path,
    # the pipeline or the recording (a change there keeps the benchmark's cached measurements)
    root = Path(__file__).resolve().parents[1]
    names = {str(p.relative_to(root)) for p in bench_release._measurement_modules(root)}
    for needed in ("trackkit/release.py", "trackkit/estimators/attitude.py", "trackkit/estimators/tracking.py",
                   "trackkit/video.py", "calibration/camera.py", "simcore/simulate.py", "trackkit/__init__.py"):
        assert needed in names, needed
    for unrelated in ("trackkit/drone_path.py", "trackkit/pipeline.py", "trackkit/recording.py", "trackkit/cli.py"):
        assert unrelated not in names, unrelated
