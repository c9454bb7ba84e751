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


def test_held_out_widening_covers_new_sessions():
    # 10 training sessions of 4 throws with a session offset as large as the typical throw error:
    # the fit on the training throws alone undercovers new sessions in some draws, the held-out
    # rule must cover >= 90 % of new sessions' throws in every draw
    widened, plain = [], []
    for seed in range(1, 7):
        rng = np.random.default_rng(seed)
        err, sigma, sessions = _sessions(rng, 10, 4, 0.1, 1.5)
        rule = bench_release._held_out_widening(err, sigma, np.full(err.size, "sample"), sessions.astype(str))
        assert rule["held_out_coverage"]["sample"] >= bench_release.HELD_OUT_COVERAGE
        assert rule["k"] >= 1 and rule["factor"] >= 1.645 and rule["floor"] >= rule["fit_all"][0]
        new_err, new_sigma, _ = _sessions(rng, 2000, 4, 0.1, 1.5)
        widened.append(np.mean(np.abs(new_err) <= rule["factor"] * np.hypot(new_sigma, rule["floor"])))
        floor, factor = rule["fit_all"]
        plain.append(np.mean(np.abs(new_err) <= factor * np.hypot(new_sigma, floor)))
    assert min(widened) >= 0.90 > min(plain), (widened, plain)
    assert np.all(np.array(widened) >= np.array(plain))


def test_held_out_widening_per_footage_size():
    # the few real-size throws have larger errors for their sigmas: they, not the many
    # sample-size ones, must set the factor, and both sizes be covered when held out
    rng = np.random.default_rng(3)
    err, sigma, sessions = _sessions(rng, 8, 4, 0.02, 1.0)
    err_full, sigma_full, sessions_full = _sessions(rng, 2, 3, 0.02, 3.0)
    groups = np.array(["sample"] * err.size + ["full"] * err_full.size)
    rule = bench_release._held_out_widening(np.r_[err, err_full], np.r_[sigma, sigma_full], groups,
                                            np.r_[sessions, 100 + sessions_full].astype(str))
    assert min(rule["held_out_coverage"].values()) >= bench_release.HELD_OUT_COVERAGE
    ratio_full = np.abs(err_full) / np.hypot(sigma_full, rule["floor"])
    assert np.all(rule["factor"] >= ratio_full), (rule, ratio_full)


def test_relative_spin_has_no_floor():
    rng = np.random.default_rng(5)
    err, sigma, sessions = _sessions(rng, 6, 4, 0.05, 2.0)
    rule = bench_release._held_out_widening(err, sigma, np.full(err.size, "sample"), sessions.astype(str),
                                            floors=False)
    assert rule["floor"] == 0 and rule["a"] == 0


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
