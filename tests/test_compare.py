"""Measured against simulated paths: lengths, lateral error, RMS deviation, heading."""

import csv
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from simcore.compare import PathComparison, compare_paths, heading, path_length




def curved_path(t, scale=1.0):
    """A smooth fade-left flight, (N, 2) m, starting at the origin."""
    return scale * np.column_stack([22.0 * t - 0.8 * t**2, -3.0 * t + 0.9 * t**2])


def test_identical_paths_agree_exactly():
    t = np.linspace(0.0, 5.0, 151)
    xy = curved_path(t)
    result = compare_paths(t, xy, t, xy)
    assert isinstance(result, PathComparison)
    assert result.length_error == 0 and result.landing_distance == 0
    assert result.lateral_error == pytest.approx(0.0, abs=1e-12)
    assert result.path_rms == pytest.approx(0.0, abs=1e-12)
    assert result.n_points == 151
    assert result.measured_length == pytest.approx(np.hypot(*xy[-1]))


def test_landing_errors_of_a_known_miss():
    t = np.linspace(0.0, 4.0, 41)
    measured = np.column_stack([25.0 * t, np.zeros_like(t)])  # straight down +x, lands at (100, 0)
    simulated = np.column_stack([23.75 * t, 0.75 * t])  # lands at (95, 3): short and left
    result = compare_paths(t, measured, t, simulated)
    assert result.measured_length == pytest.approx(100.0)
    assert result.simulated_length == pytest.approx(np.hypot(95, 3))
    assert result.length_error == pytest.approx(np.hypot(95, 3) - 100.0)
    assert result.lateral_error == pytest.approx(3.0)
    assert result.landing_distance == pytest.approx(np.hypot(5, 3))
    assert result.path_rms == pytest.approx(np.sqrt(np.mean((t * np.hypot(1.25, 0.75)) ** 2)))
    right = compare_paths(t, measured, t, simulated * [1, -1])
    assert right.lateral_error == pytest.approx(-3.0)


def test_lengths_are_measured_from_the_release_point():
    t = np.linspace(0.0, 2.0, 21)
    simulated = np.column_stack([1.0 + 10 * t, 2.0 + 0 * t])  # release at (1, 2)
    measured = simulated + [0.5, 0.0]  # drone path offset; the release point stays the simulated one
    result = compare_paths(t, measured, t, simulated)
    assert result.measured_length == pytest.approx(20.5)
    assert result.simulated_length == pytest.approx(20.0)
    assert result.path_rms == pytest.approx(0.5)


def test_constant_offset_with_a_clock_shift_and_uneven_times():
    rng = np.random.default_rng(7)
    sim_t = np.linspace(0.0, 5.0, 501)
    measured_tau = np.sort(rng.uniform(0.0, 5.0, 80))
    release = 12.345  # the drone clock
    simulated = np.column_stack([20.0 * sim_t, -2.0 * sim_t])  # straight: interpolation is exact
    measured = np.column_stack([20.0 * measured_tau, -2.0 * measured_tau + 0.7])
    result = compare_paths(measured_tau + release, measured, sim_t, simulated, release_time_measured=release)
    assert result.path_rms == pytest.approx(0.7, rel=1e-9)
    assert result.n_points == 80


def test_only_the_overlap_enters_the_rms():
    sim_t = np.linspace(0.0, 3.0, 31)
    simulated = np.column_stack([10 * sim_t, 0 * sim_t])
    tau = np.linspace(-0.5, 4.0, 46)
    measured = np.column_stack([10 * tau, np.where(tau <= 3.0, 0.0, 5.0)])  # off the path after landing
    result = compare_paths(tau, measured, sim_t, simulated)
    assert result.n_points == int(np.sum((tau >= 0) & (tau <= 3.0)))
    assert result.path_rms == pytest.approx(0.0, abs=1e-12)
    apart = compare_paths(tau + 100.0, measured, sim_t, simulated)
    assert apart.n_points == 0 and np.isnan(apart.path_rms)


def test_nan_rows_are_ignored():
    t = np.linspace(0.0, 5.0, 151)
    simulated = curved_path(t)
    measured = curved_path(t, 1.02)
    clean = compare_paths(t, measured, t, simulated)
    holed_t, holed = t.copy(), measured.copy()
    holed[[3, 40, 41, 150]] = np.nan
    holed_t[77] = np.nan
    with_holes = compare_paths(holed_t, holed, t, simulated)
    keep = np.ones(len(t), bool)
    keep[[3, 40, 41, 150, 77]] = False
    dropped = compare_paths(t[keep], measured[keep], t, simulated)
    assert with_holes == dropped
    assert with_holes.measured_landing == tuple(measured[149])
    assert with_holes.n_points == len(t) - 5 and clean.n_points == len(t)


def test_three_column_positions_use_only_x_and_y():
    t = np.linspace(0.0, 5.0, 51)
    xy = curved_path(t)
    xyz = np.column_stack([xy, 1.5 + np.sin(t)])
    assert compare_paths(t, xy, t, xyz) == compare_paths(t, xy, t, xy)


@pytest.mark.parametrize(
    ("args", "match"),
    [
        ((np.zeros(3), np.zeros((4, 2)), np.arange(3.0), np.zeros((3, 2))), "measured_t and measured_xy"),
        ((np.arange(3.0), np.zeros((3, 2)), np.arange(3.0), np.zeros((2, 2))), "simulated_t and simulated_xy"),
        ((np.arange(3.0), np.zeros((3, 4)), np.arange(3.0), np.zeros((3, 2))), "measured_xy"),
        ((np.zeros((3, 1)), np.zeros((3, 2)), np.arange(3.0), np.zeros((3, 2))), "measured_t"),
        ((np.arange(3.0), np.zeros((3, 2)), np.array([0.0, 2.0, 1.0]), np.zeros((3, 2))), "simulated_t"),
        ((np.arange(3.0), np.full((3, 2), np.nan), np.arange(3.0), np.zeros((3, 2))), "no valid"),
        ((np.arange(3.0), np.zeros((3, 2)), np.arange(3.0), np.full((3, 2), np.nan)), "finite"),
        ((np.array([0.0, 1.0, 1.0]), np.zeros((3, 2)), np.arange(3.0), np.zeros((3, 2))), "increase"),
    ],
)
def test_bad_inputs_are_refused(args, match):
    with pytest.raises(ValueError, match=match):
        compare_paths(*args)


angles = st.floats(-np.pi, np.pi)
offsets = st.floats(-200.0, 200.0)


@settings(max_examples=60, deadline=None)
@given(angle=angles, dx=offsets, dy=offsets, scale=st.floats(0.5, 1.5), bend=st.floats(-2.0, 2.0))
def test_comparison_is_invariant_under_rigid_motions(angle, dx, dy, scale, bend):
    t = np.linspace(0.0, 4.0, 61)
    measured = curved_path(t)
    simulated = curved_path(t, scale) + np.column_stack([0 * t, bend * t**2])
    rotation = np.array([[np.cos(angle), -np.sin(angle)], [np.sin(angle), np.cos(angle)]])
    move = lambda xy: xy @ rotation.T + [dx, dy]  # noqa: E731
    a = compare_paths(t, measured, t, simulated)
    b = compare_paths(t, move(measured), t, move(simulated))
    for name in ("measured_length", "simulated_length", "lateral_error", "path_rms", "landing_distance"):
        assert getattr(b, name) == pytest.approx(getattr(a, name), rel=1e-9, abs=1e-9)
    mirrored = compare_paths(t, measured * [1, -1], t, simulated * [1, -1])
    assert mirrored.lateral_error == pytest.approx(-a.lateral_error, rel=1e-9, abs=1e-9)


def test_to_dict_uses_the_comparison_csv_columns():
    from trackkit.columns import COMPARISON_COLUMNS

    t = np.linspace(0.0, 1.0, 5)
    row = compare_paths(t, curved_path(t), t, curved_path(t)).to_dict()
    assert set(row) <= set(COMPARISON_COLUMNS)


# ------------------------------------------------------------------ path length and heading


def test_path_length_of_a_square_with_gaps():
    square = np.array([[0, 0], [1, 0], [np.nan, 5], [1, 1], [0, 1], [0, 0]], dtype=float)
    assert path_length(square) == pytest.approx(4.0)
    assert path_length(square[:1]) == 0.0
    with pytest.raises(ValueError, match="xy"):
        path_length(np.zeros(5))


@settings(max_examples=50, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), angle=angles)
def test_path_length_is_rotation_invariant_and_bounds_the_chord(seed, angle):
    xy = np.random.default_rng(seed).normal(size=(20, 2))
    rotation = np.array([[np.cos(angle), -np.sin(angle)], [np.sin(angle), np.cos(angle)]])
    length = path_length(xy)
    assert path_length(xy @ rotation.T) == pytest.approx(length, rel=1e-12)
    assert length >= np.linalg.norm(xy[-1] - xy[0]) - 1e-12


@settings(max_examples=60, deadline=None)
@given(angle=angles, speed=st.floats(1.0, 40.0))
def test_heading_of_a_straight_path(angle, speed):
    t = np.arange(0.0, 1.0, 1 / 30)
    xy = speed * t[:, None] * [np.cos(angle), np.sin(angle)] + [3.0, -1.0]
    difference = heading(xy, t, window=0.3) - angle
    assert np.angle(np.exp(1j * difference)) == pytest.approx(0.0, abs=1e-9)
    reverse = heading(xy[::-1], t, window=0.3) - (angle + np.pi)  # travel direction, not the line
    assert np.angle(np.exp(1j * reverse)) == pytest.approx(0.0, abs=1e-9)


def test_heading_uses_only_the_window_and_survives_noise():
    rng = np.random.default_rng(3)
    t = np.arange(0.0, 3.0, 1 / 30)
    xy = curved_path(t) + rng.normal(scale=0.02, size=(len(t), 2))
    xy[5] = np.nan
    # the line fit measures the mean velocity over the window, i.e. at its middle
    expected = np.arctan2(-3.0 + 1.8 * 0.125, 22.0 - 1.6 * 0.125)
    assert heading(xy, t, window=0.25) == pytest.approx(expected, abs=np.radians(1.0))
    assert abs(heading(xy, t, window=3.0) - expected) > np.radians(1.0)  # the fade bends it


def test_heading_refuses_degenerate_input():
    t = np.arange(5.0)
    with pytest.raises(ValueError, match="window"):
        heading(np.zeros((5, 2)), t, window=0.0)
    with pytest.raises(ValueError, match="fewer than two"):
        heading(np.ones((5, 2)), t, window=0.5)
    with pytest.raises(ValueError, match="does not move"):
        heading(np.ones((5, 2)), t, window=10.0)
    with pytest.raises(ValueError, match="lengths differ"):
        heading(np.ones((4, 2)), t)


def test_heading_of_the_study_throws_matches_the_hand_measured_yaw(reference):
    from trackkit.tracker_io import read_tracker

    with open(reference / "throws" / "release_parameters.csv", newline="") as handle:
        throws = list(csv.DictReader(handle))
    for throw in throws:
        track = read_tracker(reference / "throws" / throw["path_file"])
        measured_yaw = np.degrees(heading(track.xy, track.t, window=0.3))
        assert measured_yaw == pytest.approx(float(throw["yaw_deg"]), abs=2.0)
