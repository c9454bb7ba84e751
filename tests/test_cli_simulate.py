"""``trackkit simulate`` and ``trackkit montecarlo`` from the command line."""

from __future__ import annotations

import json
import subprocess
import sys

import pandas as pd
import pytest

from trackkit.cli import main

THROW1 = ["--disc", "dd2", "--speed", "24.7", "--spin", "138", "--pitch", "15.5", "--roll", "21.8",
          "--nose", "0", "--yaw", "-31.6", "--wind-speed", "4.8", "--wind-direction", "0"]


def test_simulate_json(capsys):
    assert main(["simulate", *THROW1, "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["landing_x"] == pytest.approx(77.743, abs=0.1)
    assert out["landing_y"] == pytest.approx(-15.557, abs=0.1)
    assert {"flight_time", "max_height", "length"} <= set(out)


def test_simulate_csv(tmp_path, capsys):
    path = tmp_path / "traj.csv"
    assert main(["simulate", *THROW1, "--csv", str(path)]) == 0
    frame = pd.read_csv(path)
    assert frame["z"].iloc[-1] == pytest.approx(0, abs=1e-9)
    assert "written to" in capsys.readouterr().out


@pytest.mark.parametrize("bad, needle", [
    (["--speed", "-3"], "speed"), (["--disc", "frisbee"], "unknown disc"),
    (["--pitch", "nan"], "finite"),
])
def test_bad_values_exit_non_zero_with_one_line(bad, needle):
    args = [sys.executable, "-m", "trackkit.cli", "simulate", *THROW1, *bad]
    proc = subprocess.run(args, capture_output=True, text=True)
    assert proc.returncode != 0
    lines = [line for line in proc.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and needle in lines[0]


def test_montecarlo_json(capsys):
    assert main(["montecarlo", *THROW1, "--samples", "100", "--unc-roll", "3", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["landed"] == 100 and out["landing_area_m2"] > 0
    assert out["most_influential"] in out["sensitivity_m"]


@pytest.mark.parametrize("argv, level", [
    (["simulate", *THROW1, "--json"], 0),
    (["-v", "simulate", *THROW1, "--json"], 1),
    (["simulate", *THROW1, "--json", "-v"], 1),  # after the command's own arguments, too
    (["aero", "status", "DIR", "-vv"], 2),
])
def test_verbose_before_or_after_the_command(argv, level):
    from trackkit.cli import build_parser

    assert build_parser().parse_args(argv).verbose == level
