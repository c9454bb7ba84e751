"""Speed of the flight model: one trajectory, a 1000-throw Monte Carlo, against scipy RK45.

Prints one JSON object. Targets (issue: simcore): one trajectory <= 2 ms; 1000-throw Monte
Carlo <= 1 s with landing points within 0.1 m of single runs. The reference is a plain
per-throw loop of ``scipy.integrate.solve_ivp(method="RK45")`` over the same right-hand side,
measured in the same run (the study's simulator: about 19 ms a throw).
"""

from __future__ import annotations

import json
import math
import os
import platform
import time

import numpy as np
from scipy.integrate import solve_ivp

from simcore import ReleaseParameters, Wind, load_disc, simulate
from simcore import model
from simcore.montecarlo import monte_carlo
from simcore.release import initial_state_heading
from simcore.simulate import Integration, parameter_vector


def best_of(fn, repeats):
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times), float(np.median(times))


def scipy_landing(disc, release, wind, integration):
    p = parameter_vector(disc, release, wind, integration)

    def ground(t, y, *args):
        return y[2]

    ground.terminal, ground.direction = True, -1
    sol = solve_ivp(model.rhs_scipy, (0, 30), initial_state_heading(release), method="RK45",
                    args=(p, *disc.table), events=ground, rtol=1e-6, atol=1e-8)
    xh, yh = sol.y_events[0][0][:2]
    c, s = math.cos(release.yaw), math.sin(release.yaw)
    return np.array([c * xh - s * yh, s * xh + c * yh])


def main() -> None:
    disc = load_disc("dd2")
    release = ReleaseParameters.from_degrees(speed=24.7, spin=138, pitch=15.5, roll=21.8, nose=0.0, yaw=-31.6)
    wind = Wind.from_degrees(4.8, 0.0)
    simulate(disc, release, wind)                       # compile / load the cache
    monte_carlo(disc, release, wind, samples=10)

    single_best, single_median = best_of(lambda: simulate(disc, release, wind), 200)
    mc_best, mc_median = best_of(lambda: monte_carlo(disc, release, wind, samples=1000, rng=0), 5)

    result = monte_carlo(disc, release, wind, samples=1000, rng=0)
    check = np.random.default_rng(1).choice(1000, size=50, replace=False)
    worst = 0.0
    for k in check:
        speed, spin, pitch, roll, nose, yaw, ws, wd = result.inputs[k]
        single = simulate(disc, ReleaseParameters(speed, spin, pitch, roll, nose, yaw), Wind(ws, wd),
                          output_dt=None).landing_point
        worst = max(worst, float(np.linalg.norm(single - result.landing[k])))

    integration = Integration()
    n_scipy = 50
    t0 = time.perf_counter()
    scipy_points = []
    for k in range(n_scipy):
        speed, spin, pitch, roll, nose, yaw, ws, wd = result.inputs[k]
        scipy_points.append(scipy_landing(disc, ReleaseParameters(speed, spin, pitch, roll, nose, yaw),
                                          Wind(ws, wd), integration))
    scipy_per_throw = (time.perf_counter() - t0) / n_scipy
    scipy_vs_batch = float(np.max(np.linalg.norm(np.array(scipy_points) - result.landing[:n_scipy], axis=1)))

    print(json.dumps({
        "benchmark": "simcore",
        "machine": {"cpus": os.cpu_count(), "python": platform.python_version()},
        "single_trajectory_ms": {"best": round(single_best * 1e3, 3), "median": round(single_median * 1e3, 3),
                                 "target": 2.0},
        "monte_carlo_1000_s": {"best": round(mc_best, 4), "median": round(mc_median, 4), "target": 1.0},
        "monte_carlo_vs_single_max_landing_diff_m": worst,
        "scipy_rk45_loop": {"ms_per_throw": round(scipy_per_throw * 1e3, 3),
                            "extrapolated_1000_s": round(scipy_per_throw * 1000, 2),
                            "ratio_vs_monte_carlo": round(scipy_per_throw * 1000 / mc_median, 1),
                            "ratio_vs_single": round(scipy_per_throw / single_median, 1),
                            "max_landing_diff_vs_batch_m": round(scipy_vs_batch, 4)},
    }, indent=2))


if __name__ == "__main__":
    main()
