"""End to end: render a small synthetic session, run ``trackkit process`` on it, score it.

The session has tiny near cameras (their board footage is too small to calibrate: the release
parameters are then missing with a reason, which is the behaviour under test for them) and a
drone at the sample preset's 1280x720 (a 2 px disc), so the drone path is measured for real.
"""

from __future__ import annotations

import json
import math
from dataclasses import replace

import pandas as pd
import pytest

from trackkit.cli import main
from trackkit.pipeline import ProcessSettings, process_session, score_against_truth


@pytest.fixture(scope="module")
def rendered(tmp_path_factory):
    from trackkit.synthetic import write_session
    from trackkit.synthetic.presets import get_preset

    preset = replace(get_preset("tiny"), name="e2e", drone=get_preset("sample").drone)
    folder = tmp_path_factory.mktemp("e2e") / "session"
    write_session(folder, seed=3, throws=1, preset=preset)
    return folder


@pytest.mark.slow
def test_process_rendered_session(rendered, tmp_path, capsys):
    out = tmp_path / "out"
    code = main(["process", str(rendered), "--out", str(out), "--samples", "50", "--no-recording"])
    printed = capsys.readouterr().out
    assert str(out) in printed and "release.csv" in printed
    release = pd.read_csv(out / "release.csv", dtype={"throw": str})
    comparison = pd.read_csv(out / "comparison.csv", dtype={"throw": str})
    assert list(release["throw"]) == ["01"] and list(comparison["throw"]) == ["01"]
    # the tiny near cameras cannot be calibrated: the release is not measured, so the run says
    # that something could not be measured (exit 1), and the row says so
    assert code == 1 and release.loc[0, "status"] != "ok"
    # every missing value says why
    for column in ("speed_mps", "roll_deg", "spin_radps"):
        if math.isnan(release.loc[0, column]):
            assert column in release.loc[0, "message"]
    assert comparison.loc[0, "measured_source"] == "drone"
    scores = score_against_truth(rendered, out)["01"]
    # the drone path against the truth (the parallax heights come from whatever release the
    # near cameras gave: here none, so from a nominal flight; the drone target needs the real one)
    assert scores["release_time_error_s"] == pytest.approx(0.0, abs=0.02)
    assert scores["landing_error_m"] < 0.5
    assert scores["path_rms_m"] < 1.0
    assert abs(scores["drone_yaw_error_deg"]) < 3.0
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["calibration"]["status"].startswith("calibrated")
    assert {"throws/01/drone.mp4", "throws/01/back.mp4"} <= set(manifest["throws"][0]["inputs"])
    # the drone pass ran in its own thread beside the near cameras: its time is its own, and the
    # throw waited for it at most that long after the release measurement
    timings = manifest["throws"][0]["timings"]
    assert timings["drone_s"] > 0 and 0 <= timings["drone_wait_s"] <= timings["drone_s"] + 0.05
    # a second run reuses the throw (keyed on the inputs), a forced one does not
    again = process_session(rendered, out, settings=ProcessSettings(monte_carlo_samples=50, recording=False,
                                                                   progress=False))
    assert again.throws[0].cached and again.calibration == "reused"
    pd.testing.assert_frame_equal(pd.read_csv(out / "comparison.csv", dtype={"throw": str}), comparison)


@pytest.mark.slow
def test_a_drone_path_that_did_not_land_reports_no_landing(rendered, tmp_path, monkeypatch):
    import numpy as np

    import trackkit.pipeline as pipeline

    measured = pipeline._drone_path

    def lost(*args, **kwargs):
        # the same clip's path, as if the drone had lost the disc before it stopped
        path, ground, reason, copy = measured(*args, **kwargs)
        return replace(path, landed=False, message="disc lost after frame 40 (test)"), ground, reason, copy

    monkeypatch.setattr(pipeline, "_drone_path", lost)
    out = tmp_path / "out"
    process_session(rendered, out, settings=ProcessSettings(monte_carlo_samples=20, recording=False, progress=False))
    row = pd.read_csv(out / "comparison.csv", dtype={"throw": str}).iloc[0]
    for column in ("measured_length_m", "length_error_m", "lateral_error_m", "landing_distance_m",
                   "measured_landing_x", "measured_landing_y"):
        assert np.isnan(row[column]), column
    assert row["status"] == "partial" and "landing not measured: disc lost after frame 40 (test)" in row["message"]
    scores = score_against_truth(rendered, out)["01"]
    # the tracked stretch is still scored against the truth; its end is not taken for a landing
    assert np.isnan(scores["landing_error_m"]) and np.isfinite(scores["path_rms_m"])
