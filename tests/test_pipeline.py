"""trackkit.pipeline on sessions without videos: Tracker exports as measured paths, hand-measured
release parameters, caching, subsets, failures that stay in their row, atomic outputs."""

from __future__ import annotations

import json
import math
import shutil

import numpy as np
import pandas as pd
import pytest

from simcore import ReleaseParameters, Wind, load_disc, simulate
from trackkit.columns import COMPARISON_COLUMNS, MEASURED_PATH_COLUMNS, RELEASE_COLUMNS, SIMULATED_PATH_COLUMNS
from trackkit.pipeline import ProcessSettings, combine_estimates, process_session
from trackkit.tracker_io import read_tracker, write_tracker

FAST = dict(monte_carlo_samples=60, recording=False, progress=False)

RELEASES = {
    "01": dict(speed=22.0, spin=115.0, pitch=11.0, roll=12.0, nose=1.0, yaw=-6.0),
    "02": dict(speed=18.0, spin=95.0, pitch=9.0, roll=6.0, nose=0.0, yaw=5.0),
}
WIND = (2.5, 20.0)


def _release_table(values: dict) -> str:
    names = {"speed": "speed_mps", "spin": "spin_radps", "pitch": "pitch_deg", "roll": "roll_deg", "nose": "nose_deg",
             "yaw": "yaw_deg"}
    return "{" + ", ".join(f"{names[k]} = {v}" for k, v in values.items()) + "}"


def make_tracker_session(folder, rng, *, throws=RELEASES, noise=0.03, offset=0.35):
    """A session whose throws are Tracker exports of simulated flights (30 fps, noisy, own clock)."""
    disc = load_disc("dd2")
    lines = ["[session]", 'name = "tracker session"', "[disc]", 'name = "dd2"', "[wind]",
             f"speed = {WIND[0]}", f"direction_deg = {WIND[1]}"]
    truths = {}
    for throw, values in throws.items():
        release = ReleaseParameters.from_degrees(**values)
        traj = simulate(disc, release, Wind.from_degrees(*WIND))
        t = np.arange(4, int(traj.flight_time * 30)) / 30.0
        xy = traj.sample(t).position[:, :2] + rng.normal(0, noise, (len(t), 2))
        (folder / "throws" / throw).mkdir(parents=True)
        write_tracker(folder / "throws" / throw / "tracker.txt", t + offset, xy[:, 0], xy[:, 1])
        lines += ["[[throws]]", f'id = "{throw}"', f"release = {_release_table(values)}"]
        truths[throw] = traj
    (folder / "session.toml").write_text("\n".join(lines) + "\n")
    return truths


@pytest.fixture()
def tracker_session(tmp_path):
    truths = make_tracker_session(tmp_path / "session", np.random.default_rng(5))
    return tmp_path / "session", truths


def test_combine_estimates_inverse_variance():
    value, sigma, text = combine_estimates([(10.0, 1.0, "a"), (12.0, 1.0, "b")])
    assert value == pytest.approx(11.0) and sigma == pytest.approx(1 / math.sqrt(2))
    assert "a: 10.00" in text and "weight 0.50" in text
    value, sigma, _ = combine_estimates([(10.0, 1.0, "a"), (20.0, 3.0, "b")])
    assert value == pytest.approx((10 + 20 / 9) / (1 + 1 / 9))
    assert combine_estimates([(float("nan"), 1.0, "a"), (4.0, 0.5, "b")])[:2] == (4.0, 0.5)
    assert math.isnan(combine_estimates([(float("nan"), 1.0, "a")])[0])


def test_tracker_session_end_to_end(tracker_session, tmp_path):
    session, truths = tracker_session
    out = tmp_path / "out"
    result = process_session(session, out, settings=ProcessSettings(**FAST))
    assert result.all_ok, result.describe()
    release = pd.read_csv(out / "release.csv", dtype={"throw": str})
    assert tuple(release.columns) == RELEASE_COLUMNS
    assert list(release["throw"]) == ["01", "02"]
    # yaw: the hand-measured value combined with the Tracker path's heading (close to the truth)
    for throw, values in RELEASES.items():
        row = release.set_index("throw").loc[throw]
        assert row["speed_mps"] == values["speed"]
        assert row["yaw_deg"] == pytest.approx(values["yaw"], abs=1.0)
    comparison = pd.read_csv(out / "comparison.csv", dtype={"throw": str}).set_index("throw")
    assert tuple(comparison.reset_index().columns[:len(COMPARISON_COLUMNS)]) == COMPARISON_COLUMNS
    for throw, traj in truths.items():
        row = comparison.loc[throw]
        # the simulation of the true release reproduces the "measured" path: only the noise, the
        # release-time estimate and the yaw (combined with the noisy path's heading) separate them
        assert row["path_rms_m"] < 0.4
        assert abs(row["length_error_m"]) < 1.0
        assert row["simulated_length_m"] == pytest.approx(np.hypot(*traj.landing_point), rel=0.01)
        assert row["landing_area_m2"] > 1.0
        assert row["release_time_drone_s"] == pytest.approx(0.35, abs=0.01)
    measured = pd.read_csv(out / "paths" / "01_measured.csv")
    assert tuple(measured.columns) == MEASURED_PATH_COLUMNS
    assert measured["t"].iloc[0] == pytest.approx(4 / 30, abs=0.01)
    simulated = pd.read_csv(out / "paths" / "01_simulated.csv")
    assert tuple(simulated.columns) == SIMULATED_PATH_COLUMNS
    exported = read_tracker(out / "paths" / "01_measured_tracker.txt")
    np.testing.assert_allclose(exported.x, measured["x"], atol=1e-6)
    assert (out / "summary.png").stat().st_size > 10_000
    manifest = json.loads((out / "manifest.json").read_text())
    entry = manifest["throws"][0]
    assert set(entry["inputs"]) == {"throws/01/tracker.txt"}
    assert len(entry["inputs"]["throws/01/tracker.txt"]) == 64 and manifest["versions"]["trackkit"]
    assert "yaw_deg" in entry["provenance"] and "Tracker" in entry["provenance"]["yaw_deg"]
    assert not list(out.rglob("*.tmp")) and not [p for p in out.rglob("*") if ".tmp" in p.name]


def test_results_are_reused_only_for_unchanged_inputs(tracker_session, tmp_path):
    session, _ = tracker_session
    out = tmp_path / "out"
    settings = ProcessSettings(**FAST)
    first = process_session(session, out, settings=settings)
    assert not any(t.cached for t in first.throws)
    again = process_session(session, out, settings=settings)
    assert all(t.cached for t in again.throws)
    # the reused results are the first run's
    pd.testing.assert_frame_equal(pd.DataFrame([t.comparison_row for t in again.throws]),
                                  pd.DataFrame([t.comparison_row for t in first.throws]))
    # a changed input file (same folder, same name) changes the key of that throw only
    tracker = session / "throws" / "02" / "tracker.txt"
    tracker.write_text(tracker.read_text().replace("mass_A", "mass_B"))
    third = process_session(session, out, settings=settings)
    assert [t.cached for t in third.throws] == [True, False]
    # a changed setting changes every key; force recomputes
    assert not any(t.cached for t in process_session(session, out, settings=ProcessSettings(**{**FAST, "seed": 3})).throws)
    assert not any(t.cached for t in process_session(session, out, settings=ProcessSettings(**{**FAST, "seed": 3},
                                                                                               force=True)).throws)


def test_subset_and_a_bad_throw_does_not_stop_the_session(tracker_session, tmp_path):
    session, _ = tracker_session
    (session / "throws" / "02" / "tracker.txt").write_text("mass_A\nt\tx\ty\n0.1\tabc\t0\n")
    out = tmp_path / "out"
    result = process_session(session, out, throws=["2", "1"], settings=ProcessSettings(**FAST))
    by_id = {t.throw: t for t in result.throws}
    assert list(by_id) == ["02", "01"]
    assert by_id["01"].ok
    assert by_id["02"].status in ("partial", "failed") and "tracker.txt" in by_id["02"].message
    comparison = pd.read_csv(out / "comparison.csv", dtype={"throw": str}).set_index("throw")
    assert comparison.loc["02", "status"] != "ok" and "tracker.txt" in comparison.loc["02", "message"]
    assert not result.all_ok
    only = process_session(session, tmp_path / "one", throws=["01"], settings=ProcessSettings(**FAST))
    assert [t.throw for t in only.throws] == ["01"] and only.all_ok
    with pytest.raises(ValueError, match="no throw '9'"):
        process_session(session, out, throws=["9"], settings=ProcessSettings(**FAST))


def test_missing_release_parameters_are_reported_not_raised(tmp_path):
    folder = tmp_path / "session"
    make_tracker_session(folder, np.random.default_rng(1), throws={"01": RELEASES["01"]})
    text = (folder / "session.toml").read_text()
    (folder / "session.toml").write_text("\n".join(l for l in text.splitlines() if not l.startswith("release")))
    result = process_session(folder, tmp_path / "out", settings=ProcessSettings(**FAST))
    (throw,) = result.throws
    assert throw.status in ("partial", "failed")
    assert "not simulated" in throw.comparison_row["message"]
    row = pd.read_csv(tmp_path / "out" / "release.csv").iloc[0]
    assert row["status"] == "partial" and "speed_mps" in row["message"]
    # the yaw still comes from the measured path's heading
    assert row["yaw_deg"] == pytest.approx(RELEASES["01"]["yaw"], abs=0.5)
    assert "Tracker path initial heading only" in throw.provenance["yaw_deg"]
    assert (tmp_path / "out" / "paths" / "01_measured.csv").is_file()


def test_reference_throws_parse_and_compare(reference, tmp_path):
    """The study's drone-tracked paths (Tracker exports) with its hand-measured Table 1 values."""
    table = pd.read_csv(reference / "throws" / "release_parameters.csv")
    folder = tmp_path / "study"
    lines = ["[disc]", 'name = "dd2"', "[wind]", "speed = 4.8", "direction_deg = 0.0"]
    for _, row in table.iterrows():
        throw = f"{int(row['throw']):02d}"
        (folder / "throws" / throw).mkdir(parents=True)
        shutil.copy(reference / "throws" / row["path_file"], folder / "throws" / throw / "tracker.txt")
        values = {k: row[f"{k}_deg" if k in ("pitch", "roll", "nose", "yaw") else ("speed_mps" if k == "speed" else "spin_radps")]
                  for k in ("speed", "spin", "pitch", "roll", "nose", "yaw")}
        lines += ["[[throws]]", f'id = "{throw}"', f"release = {_release_table(values)}"]
    (folder / "session.toml").write_text("\n".join(lines) + "\n")
    result = process_session(folder, tmp_path / "out", settings=ProcessSettings(**FAST))
    assert result.all_ok, result.describe()
    comparison = pd.read_csv(tmp_path / "out" / "comparison.csv")
    # measured length close to the study's (which it measured to where the disc came to rest,
    # within the last few tracked points of these exports)
    np.testing.assert_allclose(comparison["measured_length_m"], table["measured_length_m"], atol=3.0)
    assert comparison["path_rms_m"].notna().all() and (comparison["path_points"] > 100).all()
    # the Tracker path's initial heading agrees with the hand-measured yaw within the study's 2 deg interval
    assert (abs(comparison["drone_yaw_deg"] - table["yaw_deg"]) < 2.5).all()


def test_jobs_process_throws_in_worker_processes_with_the_same_results(tracker_session, tmp_path):
    import os

    session, _ = tracker_session
    serial = process_session(session, tmp_path / "serial", settings=ProcessSettings(**FAST))
    parallel = process_session(session, tmp_path / "parallel", settings=ProcessSettings(**{**FAST, "jobs": 2}))
    assert [t.throw for t in parallel.throws] == ["01", "02"] and parallel.all_ok
    for name in ("release.csv", "comparison.csv"):
        pd.testing.assert_frame_equal(pd.read_csv(tmp_path / "parallel" / name), pd.read_csv(tmp_path / "serial" / name))
    # each throw ran in a spawned worker, not in this process
    workers = {t.timings.get("pid") for t in parallel.throws}
    assert os.getpid() not in workers and None not in workers
    assert {t.timings.get("pid") for t in serial.throws} == {os.getpid()}


def test_shape_release_fills_a_missing_spin_and_nuisances_follow_the_release():
    # a release measured but for its spin still shapes the drone heading fit (nominal spin);
    # without the nose there is no shape. The nuisance columns are the simulated path's change
    # per 1 sigma of nose, roll and the two wind components
    from types import SimpleNamespace

    from dataclasses import replace

    from trackkit.pipeline import _NOMINAL_SPIN_PER_SPEED, _STUDY_INTERVALS, _Parameter, _shape_nuisance, _shape_release

    measured = {"speed_mps": 22.0, "pitch_deg": 11.0, "roll_deg": 12.0, "nose_deg": 1.0, "yaw_deg": float("nan"),
                "spin_radps": float("nan")}
    params = {name: _Parameter(value, 1.5) for name, value in measured.items()}
    throw = SimpleNamespace(release_height=1.5, wind_unc=(1.0, math.radians(2.0)))
    session = SimpleNamespace(handedness="right", style="backhand")
    release, note = _shape_release(params, throw, session, np.zeros(2), -6.0)
    assert release.spin == pytest.approx(_NOMINAL_SPIN_PER_SPEED * 22.0)
    assert math.degrees(release.yaw) == pytest.approx(-6.0) and math.degrees(release.nose) == pytest.approx(1.0)
    assert "nominal spin" in note
    params_no_nose = dict(params, nose_deg=_Parameter())
    none, why = _shape_release(params_no_nose, throw, session, np.zeros(2), -6.0)
    assert none is None and "nose_deg" in why

    disc, wind = load_disc("dd2"), Wind.from_degrees(*WIND)
    flight = simulate(disc, release, wind)
    nuisance = _shape_nuisance(disc, release, wind, flight, params, throw)
    assert nuisance.names == ("nose", "roll", "wind_x", "wind_y")
    assert nuisance.xy.shape == (len(flight.t), 2, 4) and nuisance.z.shape == (len(flight.t), 4)
    early = flight.t <= 0.8
    # each input moves the early path (cm to dm at 0.8 s), none is degenerate
    moved = np.linalg.norm(nuisance.xy[early][-1], axis=0)
    assert np.all(moved > 0.005) and np.all(moved < 2.0)
    assert np.allclose(nuisance.xy[0], 0.0, atol=1e-9)
    # the heading fit's time scale is the speed ratio: its prior is the horizontal speed's
    # relative sigma (speed 1.5 of 22 m/s, pitch 1.5 deg at 11 deg), the study's interval when missing
    assert nuisance.time_scale_sigma == pytest.approx(math.hypot(1.5 / 22.0, math.tan(math.radians(11.0))
                                                                 * math.radians(1.5)))
    unmeasured = dict(params, speed_mps=_Parameter(22.0, float("nan")), pitch_deg=_Parameter(0.0, 1.5))
    flat = replace(release, pitch=0.0)
    assert _shape_nuisance(disc, flat, wind, simulate(disc, flat, wind), unmeasured, throw).time_scale_sigma \
        == pytest.approx(_STUDY_INTERVALS["speed_mps"] / 22.0)


def test_drone_heading_uncertainty_covers_the_landing_time_stretch():
    # the parallax heights follow the drone's landing time (stretched 4 s -> 3 s here); the
    # heading is also fitted on the simulated time axis and the turn between the two goes into
    # its uncertainty, so a wrong landing cannot turn the heading unseen
    from dataclasses import replace
    from types import SimpleNamespace

    from trackkit.drone_path import DronePath
    from trackkit.pipeline import _shaped_path

    t = np.linspace(0.0, 4.0, 41)
    trajectory = SimpleNamespace(t=t, position=np.column_stack([20.0 * t, 0.0 * t, 1.5 + t * (4.0 - t)]),
                                 release=SimpleNamespace(yaw=0.0))

    class Path:
        def __init__(self, landed):
            self.landed, self.t = landed, np.array([0.0, 3.0])

        def __len__(self):
            return len(self.t)

        def with_height(self, ground_map, heights, **kwargs):
            # the stand-in fit: the heading turns by 0.03 rad with the stretched heights
            stretched = heights[0][-1] < t[-1] - 1e-9
            return replace(DronePath.failed("ok", ""), heading=0.03 if stretched else 0.0, heading_unc=0.005)

    landed = _shaped_path(Path(True), None, trajectory, settings=None, release_height=1.5, nuisance=None)
    assert landed.heading == pytest.approx(0.03)
    assert landed.heading_unc == pytest.approx(math.hypot(0.005, 0.03))
    unlanded = _shaped_path(Path(False), None, trajectory, settings=None, release_height=1.5, nuisance=None)
    assert unlanded.heading == 0.0 and unlanded.heading_unc == pytest.approx(0.005)


def test_score_against_truth_scores_no_landing_for_a_path_that_did_not_land(tmp_path):
    # throw 01's drone path landed; throw 02's ended in flight (lost, left the image): the run
    # reports no measured landing for it (comparison.csv's measured_landing_x empty), and its
    # last point, where the track ended, is not scored as a landing
    from trackkit.columns import RELEASE_PARAMETERS
    from trackkit.pipeline import score_against_truth

    session, out = tmp_path / "session", tmp_path / "out"
    session.mkdir()
    out.mkdir()
    values = {name: 1.0 for name in RELEASE_PARAMETERS}
    release = pd.DataFrame([{"throw": "01", **values}, {"throw": "02", **values}])
    release.to_csv(session / "truth.csv", index=False)
    release.assign(speed_mps_unc=0.3).to_csv(out / "release.csv", index=False)
    t = np.linspace(0.0, 2.0, 21)
    (out / "paths").mkdir()
    for throw in ("01", "02"):
        (session / "throws" / throw / "truth").mkdir(parents=True)
        pd.DataFrame({"t": t, "x": 10.0 * t, "y": 0.0 * t}).to_csv(session / "throws" / throw / "truth" / "path.csv",
                                                                   index=False)
        end = 21 if throw == "01" else 11  # 02: tracked for the first second only
        pd.DataFrame({"t": t[:end], "x": 10.0 * t[:end] + 0.1, "y": 0.0 * t[:end]}).to_csv(
            out / "paths" / f"{throw}_measured.csv", index=False)
    pd.DataFrame({"throw": ["01", "02"], "measured_landing_x": [20.1, np.nan], "measured_landing_y": [0.0, np.nan],
                  "drone_yaw_deg": [1.0, 1.0], "release_time_drone_s": [0.5, 0.5]}).to_csv(out / "comparison.csv",
                                                                                           index=False)
    scores = score_against_truth(session, out)
    assert scores["01"]["landing_error_m"] == pytest.approx(0.1)
    assert math.isnan(scores["02"]["landing_error_m"])
    # the tracked stretch is still scored
    assert scores["02"]["path_rms_m"] == pytest.approx(0.1)
    # the run's uncertainty comes along (coverage: the error within it); NaN where not given
    assert scores["01"]["speed_mps_uncertainty"] == pytest.approx(0.3)
    assert math.isnan(scores["01"]["roll_deg_uncertainty"])


def test_summary_draws_a_path_whose_landing_was_not_seen_with_a_hollow_end(tmp_path, monkeypatch):
    import types

    import pandas as pd
    from matplotlib.figure import Figure

    from trackkit.summary import write_summary

    figures = []
    monkeypatch.setattr(Figure, "savefig", lambda self, *args, **kwargs: figures.append(self))
    t = np.linspace(0.0, 2.0, 21)
    path = pd.DataFrame({"t": t, "x": 20.0 * t, "y": -t})

    def result(throw, landing_x):
        return types.SimpleNamespace(throw=throw, measured=path, simulated=None, landing=None, landing_area=None,
                                     comparison_row={"measured_landing_x": landing_x}, status="ok", message="")

    write_summary(tmp_path / "summary.png", [result("01", 40.0), result("02", float("nan"))])
    (axes,) = figures[0].axes
    labels = [text.get_text() for text in axes.get_legend().get_texts()]
    assert "throw 01 measured" in labels and "throw 02 measured (landing not seen)" in labels
    ends = [line for line in axes.get_lines() if line.get_marker() == "o"]
    faces = [line.get_markerfacecolor() for line in ends]
    assert len(ends) == 2 and faces[0] != "white" and faces[1] == "white"


def test_parallax_heights_follow_the_whole_drone_path_when_the_nose_is_wrong():
    # the near cameras measured the nose 3 deg low and the roll 2 deg high (1.5 and 1 sigma):
    # the simulated heights are ~1 m off late in the flight and the drone path mapped with
    # them is off by their parallax. _height_flight fits nose, roll and wind to the whole path
    # and re-simulates: its heights map the path close to the truth; the release is untouched
    from dataclasses import replace
    from types import SimpleNamespace

    from trackkit.drone_path import DronePath
    from trackkit.pipeline import _Parameter, _height_flight, _parallax_heights

    class HoveringDrone:
        """A drone 100 m over (30, 5) looking straight down, 5 cm per pixel on the ground."""

        centre = np.array([30.0, 5.0, 100.0])

        def pixel_to_field(self, frame_index, pixels, height=0.0):
            ground = np.asarray(pixels, dtype=float).reshape(-1, 2) * 0.05
            return self.centre[:2] + (ground - self.centre[:2]) * ((self.centre[2] - height) / self.centre[2])

        def field_to_pixel(self, point):
            ground = self.centre[:2] + (point[:2] - self.centre[:2]) * self.centre[2] / (self.centre[2] - point[2])
            return ground / 0.05

    disc, wind = load_disc("dd2"), Wind.from_degrees(*WIND)
    true_release = ReleaseParameters.from_degrees(speed=22.0, spin=120.0, pitch=11.0, roll=14.0, nose=3.0, yaw=2.0,
                                                  release_height=1.5)
    truth = simulate(disc, true_release, wind)
    measured = replace(true_release, nose=0.0, roll=math.radians(16.0))
    flight = simulate(disc, measured, wind)
    params = {"nose_deg": _Parameter(0.0, 2.0), "roll_deg": _Parameter(16.0, 2.0)}
    throw = SimpleNamespace(id="01", wind_unc=(0.5, math.radians(2.0)))
    drone = HoveringDrone()
    # 30 fps, the last frame at the landing (the parallax heights are stretched to it)
    tau = truth.flight_time - np.arange(int((truth.flight_time - 0.1) * 30.0))[::-1] / 30.0
    position = truth.sample(tau).position
    n = len(tau)
    path = DronePath(t=tau, xy=np.zeros((n, 2)), pixels=np.array([drone.field_to_pixel(p) for p in position]),
                     frames=np.arange(n), pts=tau, found=np.ones(n, bool), release_time=0.0, status="ok",
                     heights=np.zeros(n), heading=true_release.yaw, heading_unc=0.005, landed=True)
    before = path.remapped(drone, _parallax_heights(flight, path))

    fitted, theta = _height_flight(disc, measured, wind, flight, before, drone, params, throw)
    after = path.remapped(drone, _parallax_heights(fitted, path))

    def rms(p):
        return float(np.sqrt(np.mean(np.sum((p.xy_raw - position[:, :2]) ** 2, axis=1))))

    assert np.abs(before.heights - position[:, 2]).max() > 0.8
    assert np.abs(after.heights - position[:, 2]).max() < 0.1 * np.abs(before.heights - position[:, 2]).max()
    assert rms(before) > 0.1 and rms(after) < 0.1 * rms(before)
    # the nose and roll errors in sigma (the wind is right)
    np.testing.assert_allclose(theta, [1.5, -1.0, 0.0, 0.0], atol=0.3)
    assert math.degrees(measured.nose) == 0.0 and flight.release == measured


def test_release_measurement_gets_the_throws_disc_and_wind(tmp_path, monkeypatch):
    """The near cameras are measured with the throw's own disc (outline size, flight model) and wind."""
    import trackkit.release
    from trackkit import pipeline
    from trackkit.session import load_session

    folder = tmp_path / "session"
    make_tracker_session(folder, np.random.default_rng(2), throws={"01": RELEASES["01"]})
    text = (folder / "session.toml").read_text().replace('name = "dd2"', 'name = "cd5"')
    (folder / "session.toml").write_text(text)
    session = load_session(folder)
    (throw,) = session.throws
    seen = {}

    def recorder(folder, cameras, **kwargs):
        seen.update(kwargs)
        raise RuntimeError("recorded")

    monkeypatch.setattr(trackkit.release, "measure_release", recorder)
    params, _, measurement = pipeline._measure_release(session, throw, throw.load_disc(), {"side": object()}, "",
                                                       ProcessSettings(**FAST))
    cd5 = load_disc("cd5")
    # (the default is dd2's flight model in calm air)
    assert seen["disc"].name == cd5.name != load_disc("dd2").name
    assert seen["diameter"] == pytest.approx(cd5.diameter)
    assert seen["wind"].speed == pytest.approx(WIND[0])
    assert seen["wind"].direction == pytest.approx(math.radians(WIND[1]))
    # and the failure is a reason per parameter, not an exception
    assert measurement is None and "recorded" in params["speed_mps"].reason
    # and the pipeline hands that function the throw's disc, the one it also simulates with
    real, handed = pipeline._measure_release, []

    def spy(session, throw, disc, *args, **kwargs):
        handed.append(disc)
        return real(session, throw, disc, *args, **kwargs)

    monkeypatch.setattr(pipeline, "_measure_release", spy)
    process_session(folder, tmp_path / "out", settings=ProcessSettings(**FAST))
    assert [d.name for d in handed] == [cd5.name]
