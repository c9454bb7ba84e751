"""trackkit.session: session.toml beyond the calibration keys, throw discovery and selection."""

from __future__ import annotations

import math

import pytest

from trackkit.session import load_session, select_throws

SESSION = """
[session]
name = "field day"
[thrower]
handedness = "left"
style = "forehand"
release_height = 1.3
[disc]
name = "cd1"
mass = 0.170
color = [250, 120, 20]
[wind]
speed = 3.0
direction_deg = 90.0
speed_unc = 0.5
[cameras.back]
role = "back"
video = "back.mp4"
fps = 240.0
[cameras.top]
role = "drone"
video = "drone.mp4"
height = 95.0
[[throws]]
id = "01"
[[throws]]
id = "02"
disc = "dd2"
mass = 0.18
release_height = 1.6
wind = { speed = 5.0 }
"""


def _session(tmp_path, text=SESSION, throws=("01", "02")):
    (tmp_path / "session.toml").write_text(text)
    for t in throws:
        (tmp_path / "throws" / t).mkdir(parents=True, exist_ok=True)
    return tmp_path


def test_loads_keys_and_per_throw_overrides(tmp_path):
    folder = _session(tmp_path)
    (folder / "throws" / "01" / "back.mp4").write_bytes(b"x")
    (folder / "throws" / "02" / "tracker.txt").write_text("mass_A\nt\tx\ty\n0\t0\t0\n")
    session = load_session(folder)
    assert session.name == "field day" and session.handedness == "left" and session.style == "forehand"
    assert session.release_height == 1.3 and session.disc == "cd1" and session.mass == pytest.approx(0.170)
    assert session.disc_colour == (250, 120, 20)
    assert session.wind.speed == 3.0 and session.wind.direction == pytest.approx(math.pi / 2)
    assert session.camera_for_role("drone").height == 95.0 and session.camera_for_role("drone").name == "top"
    first, second = session.throws
    assert set(first.videos) == {"back"} and "drone" in first.missing and first.tracker is None
    assert first.wind_unc == (0.5, pytest.approx(math.radians(2.0)))
    assert second.disc == "dd2" and second.mass == 0.18 and second.release_height == 1.6
    assert second.wind.speed == 5.0 and second.wind.direction == pytest.approx(math.pi / 2)
    assert second.tracker is not None and second.input_files() == [second.tracker]
    assert second.load_disc().mass == 0.18


def test_throws_discovered_from_folders_when_not_listed(tmp_path):
    text = SESSION.split("[[throws]]")[0]
    folder = _session(tmp_path, text, throws=("03", "01", "10"))
    assert [t.id for t in load_session(folder).throws] == ["01", "03", "10"]


def test_select_throws_matches_numbers(tmp_path):
    session = load_session(_session(tmp_path))
    assert [t.id for t in select_throws(session, ["2"])] == ["02"]
    assert [t.id for t in select_throws(session, ["02", "1", "2"])] == ["02", "01"]
    assert len(select_throws(session, None)) == 2
    with pytest.raises(ValueError, match="no throw '7'.*01, 02"):
        select_throws(session, ["7"])


@pytest.mark.parametrize("replace, words", [
    (("handedness = \"left\"", "handedness = \"both\""), "thrower.handedness"),
    (("mass = 0.170", "mass = -1.0"), "disc.mass"),
    (("speed = 3.0", "speed = \"fast\""), "wind.speed"),
    (("direction_deg = 90.0", "direction = 90.0"), "wind.direction"),
    (("role = \"back\"", "role = \"top\""), "cameras.back.role"),
    (("name = \"cd1\"", "name = \"frisbee\""), "disc.name"),
    (("wind = { speed = 5.0 }", "wind = 5.0"), "throws\\[1\\].wind"),
    (("[disc]", "[disc\n"), "not valid TOML"),
])
def test_bad_keys_are_named(tmp_path, replace, words):
    folder = _session(tmp_path, SESSION.replace(*replace))
    with pytest.raises(ValueError, match=words) as caught:
        load_session(folder)
    assert "session.toml" in str(caught.value)


def test_missing_things_are_named(tmp_path):
    with pytest.raises(ValueError, match="session folder not found"):
        load_session(tmp_path / "nope")
    with pytest.raises(ValueError, match="session file not found"):
        load_session(tmp_path)
    (tmp_path / "session.toml").write_text(SESSION)
    with pytest.raises(ValueError, match="throw folder .*01 not found"):
        load_session(tmp_path)
    (tmp_path / "session.toml").write_text(SESSION.split("[[throws]]")[0])
    with pytest.raises(ValueError, match="no \\[\\[throws\\]\\] entries and no throws/ folder"):
        load_session(tmp_path)
