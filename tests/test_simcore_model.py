"""The flight model: faithfulness to the study's simulator, physics invariants, batch agreement."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp

from simcore import (FlightError, Integration, ReleaseParameters, Wind, load_disc, release_attitude,
                     simulate, simulate_batch)
from simcore import model
from simcore.discs import extend_table
from simcore.frames import body_axes
from simcore.release import initial_state_heading
from simcore.simulate import parameter_vector

DD2 = load_disc("dd2")
THROW1 = ReleaseParameters.from_degrees(speed=24.7, spin=138, pitch=15.5, roll=21.8, nose=0.0, yaw=-31.6)
TAIL_WIND = Wind.from_degrees(4.8, 0.0)


def _case_inputs(case):
    release = ReleaseParameters.from_degrees(case["speed"], case["spin"], case["pitch"], case["roll"],
                                             case["nose"], case["yaw"], case["release_height"])
    return load_disc(case["disc"]), release, Wind.from_degrees(case["wind_speed"], case["wind_dir_deg"])


def test_reference_cases_land_where_the_study_simulator_does(reference):
    cases = json.loads((reference / "model_cases.json").read_text())
    assert len(cases) == 8
    for case in cases:
        traj = simulate(*_case_inputs(case))
        x, y = traj.landing_point
        miss = math.hypot(x - case["landing_x"], y - case["landing_y"])
        assert miss < 0.1, (case, x, y)
        assert abs(traj.flight_time - case["flight_time"]) < 0.02, case
        assert abs(traj.max_height - case["max_height"]) < 0.05, case


def test_compiled_integrator_agrees_with_scipy_on_the_same_equations():
    p = parameter_vector(DD2, THROW1, TAIL_WIND, Integration())
    y0 = initial_state_heading(THROW1)

    def ground(t, y, *args):
        return y[2]

    ground.terminal, ground.direction = True, -1
    sol = solve_ivp(model.rhs_scipy, (0, 20), y0, args=(p, *DD2.table), method="DOP853",
                    rtol=1e-11, atol=1e-11, events=ground)
    landing_heading = sol.y_events[0][0][:2]
    c, s = math.cos(THROW1.yaw), math.sin(THROW1.yaw)
    expected = np.array([c * landing_heading[0] - s * landing_heading[1],
                         s * landing_heading[0] + c * landing_heading[1]])
    traj = simulate(DD2, THROW1, TAIL_WIND)
    np.testing.assert_allclose(traj.landing_point, expected, atol=5e-3)
    assert traj.flight_time == pytest.approx(sol.t_events[0][0], abs=1e-4)


def test_landing_converges_as_tolerance_tightens():
    landings = [simulate(DD2, THROW1, TAIL_WIND, output_dt=None,
                         integration=Integration(rtol=rtol, atol=rtol * 1e-2)).landing_point
                for rtol in (1e-4, 1e-6, 1e-8, 1e-10)]
    steps = [np.linalg.norm(b - a) for a, b in zip(landings, landings[1:])]
    assert steps[-1] < 1e-3
    assert steps[-1] <= steps[0]


def test_release_state_matches_the_release_parameters():
    traj = simulate(DD2, THROW1, TAIL_WIND)
    v0 = traj.velocity[0]
    assert np.linalg.norm(v0) == pytest.approx(THROW1.speed)
    assert math.atan2(v0[2], math.hypot(v0[0], v0[1])) == pytest.approx(THROW1.pitch)
    assert math.atan2(v0[1], v0[0]) == pytest.approx(THROW1.yaw)
    np.testing.assert_allclose(traj.position[0], [0, 0, 1.5])
    np.testing.assert_allclose(traj.attitude[0], release_attitude(THROW1), atol=1e-12)
    # The disc's top normal at release leans back from the velocity by the nose angle when roll = 0.
    flat = ReleaseParameters.from_degrees(speed=20, spin=100, pitch=10, roll=0, nose=3, yaw=40)
    normal = body_axes(release_attitude(flat))[2]
    v = np.array([math.cos(math.radians(10)) * math.cos(math.radians(40)),
                  math.cos(math.radians(10)) * math.sin(math.radians(40)), math.sin(math.radians(10))])
    assert math.degrees(math.asin(-normal @ v)) == pytest.approx(3.0, abs=1e-9)
    assert math.degrees(simulate(DD2, flat, output_dt=None).alpha[0]) == pytest.approx(3.0, abs=1e-9)


def test_hyzer_curves_a_right_handed_backhand_left_and_spin_direction_mirrors_roll_rate():
    base = ReleaseParameters.from_degrees(speed=22, spin=110, pitch=10, roll=15, nose=0)
    left = simulate(DD2, base).landing_point[1]
    assert left > 0
    clockwise = simulate(DD2, base)
    mirrored = simulate(DD2, base.replace(spin_direction=-1))
    assert mirrored.roll_rate[0] == pytest.approx(-clockwise.roll_rate[0])
    assert clockwise.roll_rate[0] != 0


@settings(max_examples=25, deadline=None)
@given(angle=st.floats(-math.pi, math.pi), yaw=st.floats(-0.5, 0.5), wind_dir=st.floats(-math.pi, math.pi),
       wind_speed=st.floats(0, 6), profile=st.sampled_from(["log", "uniform"]))
def test_turning_yaw_and_wind_together_turns_the_whole_path(angle, yaw, wind_dir, wind_speed, profile):
    release = THROW1.replace(yaw=yaw)
    wind = Wind(wind_speed, wind_dir, profile)
    tight = Integration(rtol=1e-11, atol=1e-12)
    a = simulate(DD2, release, wind, integration=tight)
    b = simulate(DD2, release.replace(yaw=yaw + angle), wind.rotated(angle), integration=tight)
    c, s = math.cos(angle), math.sin(angle)
    turned = a.position[:, :2] @ np.array([[c, s], [-s, c]])
    # Equal to the integration error: the wind's cos/sin differ in their last bits, which moves
    # the adaptive steps, so compare at a tight tolerance.
    np.testing.assert_allclose(b.position[:, :2], turned, atol=1e-6)
    np.testing.assert_allclose(b.position[:, 2], a.position[:, 2], atol=1e-6)
    assert b.flight_time == pytest.approx(a.flight_time, abs=1e-7)


@settings(max_examples=25, deadline=None)
@given(speed=st.floats(12, 30), spin_per_speed=st.floats(4, 6.5), pitch=st.floats(-5, 20),
       roll=st.floats(-30, 30), nose=st.floats(-5, 5), disc=st.sampled_from(["dd2", "cd1", "cd5", "fd2"]))
def test_energy_never_rises_in_still_air(speed, spin_per_speed, pitch, roll, nose, disc):
    d = load_disc(disc)
    release = ReleaseParameters.from_degrees(speed, speed * spin_per_speed, pitch, roll, nose)
    traj = simulate(d, release, output_dt=0.005)
    energy = 0.5 * np.sum(traj.velocity**2, axis=1) + 9.81 * traj.position[:, 2]
    assert np.all(np.diff(energy) <= 1e-6 * energy[0])


def test_batch_agrees_with_single_runs():
    rng = np.random.default_rng(7)
    releases = [THROW1.replace(speed=THROW1.speed + rng.uniform(-2, 2),
                               roll=THROW1.roll + rng.uniform(-0.2, 0.2),
                               yaw=rng.uniform(-0.5, 0.5)) for _ in range(16)]
    winds = [Wind(rng.uniform(0, 6), rng.uniform(-3, 3)) for _ in releases]
    batch = simulate_batch(DD2, releases, winds)
    assert batch.landed.all()
    single = np.array([simulate(DD2, r, w).landing_point for r, w in zip(releases, winds)])
    np.testing.assert_allclose(batch.landing, single, atol=1e-9)


def test_trajectory_record_and_frame():
    traj = simulate(DD2, THROW1, TAIL_WIND, output_dt=0.01)
    frame = traj.to_frame()
    assert list(frame.columns)[:4] == ["t", "x", "y", "z"]
    assert len(frame) == traj.t.size
    assert frame["z"].iloc[-1] == pytest.approx(0.0, abs=1e-9)
    assert np.all(np.diff(traj.t) > 0)
    assert traj.max_height == pytest.approx(traj.position[:, 2].max(), abs=0.01)
    assert traj.length == pytest.approx(np.hypot(*traj.landing_point))
    resampled = traj.sample([0.0, 1.0, 99.0])
    np.testing.assert_allclose(resampled.position[-1], traj.position[-1], atol=1e-9)
    np.testing.assert_allclose(resampled.position[1], traj.sample([1.0]).position[0])
    axes = traj.body_axes
    np.testing.assert_allclose(axes @ np.swapaxes(axes, 1, 2), np.broadcast_to(np.eye(3), axes.shape), atol=1e-12)


def test_extended_table_has_fore_aft_symmetry():
    a, cl, cd, cm = DD2.table
    assert a[0] == -180 and a[-1] >= 180 and np.all(np.diff(a) > 0)
    for angle in (-170.0, -135.0, -100.0):
        mirror = -180.0 - angle
        assert np.interp(angle, a, cl) == pytest.approx(-np.interp(mirror, a, cl))
        assert np.interp(angle, a, cd) == pytest.approx(np.interp(mirror, a, cd))
        assert np.interp(angle, a, cm) == pytest.approx(-np.interp(mirror, a, cm))
    for angle in (100.0, 135.0, 170.0):
        mirror = 180.0 - angle
        assert np.interp(angle, a, cl) == pytest.approx(-np.interp(mirror, a, cl))
    inside = (a >= -90) & (a <= 90)
    np.testing.assert_array_equal(a[inside], DD2.alpha)
    with pytest.raises(ValueError, match="alpha"):
        extend_table(np.array([10.0, 20.0, 30.0]), np.zeros(3), np.zeros(3), np.zeros(3))


@pytest.mark.parametrize("changes, match", [
    ({"speed": -1.0}, "speed"), ({"speed": float("nan")}, "speed"), ({"spin": 0.0}, "spin"),
    ({"pitch": 2.0}, "pitch"), ({"release_height": 0.0}, "release_height"),
    ({"spin_direction": 0}, "spin_direction"),
])
def test_bad_release_values_are_rejected_with_the_name(changes, match):
    kwargs = dict(speed=20.0, spin=100.0)
    kwargs.update(changes)
    with pytest.raises(ValueError, match=match):
        ReleaseParameters(**kwargs)


def test_bad_wind_is_rejected():
    with pytest.raises(ValueError, match="speed"):
        Wind(-1.0)
    with pytest.raises(ValueError, match="profile"):
        Wind(1.0, profile="power")


def test_flight_that_never_lands_is_an_error():
    with pytest.raises(FlightError, match="max_time"):
        simulate(DD2, THROW1, integration=Integration(max_time=0.5))


def test_log_wind_profile():
    wind = Wind(4.8)
    assert wind.speed_at(1.5) == pytest.approx(4.8)
    assert wind.speed_at(0.0) == pytest.approx(0.0)
    assert wind.speed_at(-3.0) == pytest.approx(0.0)
    assert wind.speed_at(10.0) == pytest.approx(4.8 * math.log(101) / math.log(16))
    assert Wind(4.8, profile="uniform").speed_at(10.0) == pytest.approx(4.8)
