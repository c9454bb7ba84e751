"""Monte Carlo over release uncertainties and the comparison with the study's measured throws."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from simcore import ReleaseParameters, Wind, load_disc, simulate
from simcore.compare import compare_paths
from simcore.montecarlo import Uncertainty, monte_carlo
from trackkit.tracker_io import read_tracker

DD2 = load_disc("dd2")
THROW1 = ReleaseParameters.from_degrees(speed=24.7, spin=138, pitch=15.5, roll=21.8, nose=0.0, yaw=-31.6)
TAIL_WIND = Wind.from_degrees(4.8, 0.0)


def test_monte_carlo_landings_match_single_runs_and_area_is_sane():
    result = monte_carlo(DD2, THROW1, TAIL_WIND, samples=200, rng=np.random.default_rng(3))
    assert result.landed.all()
    for k in range(0, 200, 40):
        speed, spin, pitch, roll, nose, yaw, wind_speed, wind_dir = result.inputs[k]
        single = simulate(DD2, ReleaseParameters(speed, spin, pitch, roll, nose, yaw), Wind(wind_speed, wind_dir))
        assert np.linalg.norm(single.landing_point - result.landing[k]) < 1e-6
    assert result.area.contains(result.area.centroid) or result.area_m2 > 0
    # The hull holds (nearly) every landing point and is no larger than their convex hull.
    import shapely
    points = shapely.MultiPoint(result.landing)
    assert result.area_m2 <= points.convex_hull.area + 1e-9
    assert result.area.buffer(1e-6).contains(points)
    assert 10 < result.area_m2 < 1000
    assert set(result.sensitivity) == {"speed", "spin", "pitch", "roll", "nose", "yaw", "wind_speed", "wind_direction"}


def test_sensitivity_names_the_only_varied_input():
    only_roll = Uncertainty(speed=0, spin=0, pitch=0, roll=math.radians(5), nose=0, yaw=0,
                            wind_speed=0, wind_direction=0)
    result = monte_carlo(DD2, THROW1, TAIL_WIND, uncertainty=only_roll, samples=50, rng=1)
    assert result.most_influential == "roll"
    assert list(result.sensitivity) == ["roll"]


def test_monte_carlo_is_reproducible_and_validates():
    a = monte_carlo(DD2, THROW1, samples=20, rng=5)
    b = monte_carlo(DD2, THROW1, samples=20, rng=5)
    np.testing.assert_array_equal(a.landing, b.landing)
    with pytest.raises(ValueError, match="samples"):
        monte_carlo(DD2, THROW1, samples=2)
    with pytest.raises(ValueError, match="Uncertainty.roll"):
        Uncertainty(roll=-1.0)
    with pytest.raises(ValueError, match="unknown uncertainty"):
        Uncertainty.from_degrees(rol=3)


def test_model_against_the_study_measured_throws(reference):
    """The study found its model 13-19 m short of the measured throws; so is this one."""
    table = pd.read_csv(reference / "throws" / "release_parameters.csv")
    for row in table.itertuples():
        track = read_tracker(reference / "throws" / row.path_file)
        release = ReleaseParameters.from_degrees(row.speed_mps, row.spin_radps, row.pitch_deg,
                                                 row.roll_deg, row.nose_deg, row.yaw_deg)
        sim = simulate(load_disc(row.disc), release, Wind.from_degrees(row.wind_speed_mps, row.wind_direction_deg))
        t0 = float(np.nanmin(track.t))
        comparison = compare_paths(track.t, track.xy, sim.t, sim.position, release_time_measured=t0)
        assert comparison.measured_length == pytest.approx(row.measured_length_m, abs=3.5)
        assert -20 < comparison.length_error < -8
        # Early flight agrees to about a metre: the difference builds up late in the flight.
        assert comparison.path_rms < 1.5
