"""Tracker text exports: the study's drone tracks, the format's quirks, round trips."""

import tempfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from trackkit.tracker_io import TrackerTrack, read_tracker, write_tracker




@pytest.mark.parametrize(
    ("file", "rows", "first", "last"),
    [
        ("throw1.txt", 178, (0.400, -0.128, 0.09238, 0.0), (6.300, 90.76, -4.404, 3.582)),
        ("throw2.txt", 172, (0.233, 0.0, 0.0, 0.0), (5.933, 88.04, 18.07, 0.0)),
    ],
)
def test_reads_the_study_tracks(reference, file, rows, first, last):
    track = read_tracker(reference / "throws" / file)
    assert track.name == "mass_A"
    assert len(track) == rows and list(track.extra) == ["v"]
    assert (track.t[0], track.x[0], track.y[0], track.extra["v"][0]) == pytest.approx(first)
    assert (track.t[-1], track.x[-1], track.y[-1], track.extra["v"][-1]) == pytest.approx(last)
    assert not np.isnan(track.xy).any()
    assert np.diff(track.t) == pytest.approx(np.full(rows - 1, 1 / 30), abs=1.5e-3)  # 30 fps, 3 decimals
    frame = track.to_frame()
    assert list(frame.columns) == ["t", "x", "y", "v"] and len(frame) == rows


def test_byte_order_mark_mixed_separators_blanks_and_trailing_lines(tmp_path):
    path = tmp_path / "quirky.txt"
    text = (
        "mass_B\r\n"
        "t\tx  y\tv\r\n"
        "0.0\t1.5\t2.5 \t\r\n"  # undefined velocity: a blank last cell
        "0.1\t\t2.6\t3.0\r\n"  # blank x in the middle
        "0.2 1.7   2.7\t4.0\r\n"  # spaces instead of tabs
        "0.3\t1.8\t2.8\r\n"  # trailing cell left out
        "\r\n  \n\n"
    )
    path.write_bytes(b"\xef\xbb\xbf" + text.encode("utf-8"))
    track = read_tracker(path)
    assert track.name == "mass_B"
    np.testing.assert_array_equal(track.t, [0.0, 0.1, 0.2, 0.3])
    np.testing.assert_array_equal(track.x, [1.5, np.nan, 1.7, 1.8])
    np.testing.assert_array_equal(track.y, [2.5, 2.6, 2.7, 2.8])
    np.testing.assert_array_equal(track.extra["v"], [np.nan, 3.0, 4.0, np.nan])


def test_a_file_without_a_name_line_is_named_after_the_file(tmp_path):
    path = tmp_path / "disc_top.txt"
    path.write_text("t\tx\ty\n0\t1\t2\n")
    track = read_tracker(path)
    assert track.name == "disc_top" and track.extra == {}
    assert (track.t[0], track.x[0], track.y[0]) == (0.0, 1.0, 2.0)


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("mass_A\nt\tx\ty\n0.0\t1.0\t2.0\n0.1\tabc\t2.0\n", r"bad\.txt:4: column 'x'.*'abc'"),
        ("mass_A\nt\tx\ty\n0.0\t1.0\t2.0\t9.0\n", r"bad\.txt:3: 4 cells but 3 columns"),
        ("mass_A\nt\tx\tv\n0.0\t1.0\t2.0\n", r"bad\.txt:2: .*lack \['y'\]"),
        ("mass_A\nt\tx\tx\ty\n", r"bad\.txt:2: repeated column names \['x'\]"),
        ("mass_A\n\n", r"bad\.txt:1: a track name but no column names"),
        ("\n \n", r"bad\.txt: empty"),
    ],
)
def test_malformed_files_are_refused_with_file_and_line(tmp_path, text, match):
    path = tmp_path / "bad.txt"
    path.write_text(text)
    with pytest.raises(ValueError, match=match):
        read_tracker(path)


def test_missing_and_non_utf8_files_are_refused(tmp_path):
    with pytest.raises(ValueError, match="absent.txt"):
        read_tracker(tmp_path / "absent.txt")
    path = tmp_path / "latin1.txt"
    path.write_bytes("mass_A\nt\tx\ty\n0\t1\t\xb5\n".encode("latin-1"))
    with pytest.raises(ValueError, match="latin1.txt: not UTF-8"):
        read_tracker(path)


def test_written_file_is_the_tracker_layout(tmp_path):
    path = write_tracker(tmp_path / "out.txt", [0.0, 1 / 30], [1.0, np.nan], [-2.5, 3.0],
                         extra={"v": [np.nan, 21.5]})
    assert path == tmp_path / "out.txt"
    assert path.read_text().splitlines() == [
        "mass_A",
        "t\tx\ty\tv",
        "0.0\t1.0\t-2.5\t",
        f"{1 / 30!r}\t\t3.0\t21.5",
    ]
    assert [p.name for p in tmp_path.iterdir()] == ["out.txt"]  # no temporary file left behind


finite = st.floats(allow_nan=False, allow_infinity=False)
maybe_nan = st.one_of(finite, st.just(float("nan")))


@settings(max_examples=60, deadline=None)
@given(
    rows=st.lists(st.tuples(finite, maybe_nan, maybe_nan, maybe_nan), max_size=30),
    name=st.text(st.characters(codec="utf-8", exclude_categories=("Cc", "Cs", "Zl", "Zp")), min_size=1, max_size=12)
    .filter(lambda s: s.strip() == s and not {"t", "x", "y"} <= set(s.split())),
)
def test_write_then_read_round_trips(rows, name):
    values = np.array(rows, dtype=float).reshape(len(rows), 4)
    with tempfile.TemporaryDirectory() as folder:
        path = write_tracker(Path(folder) / "track.txt", values[:, 0], values[:, 1], values[:, 2],
                             name=name, extra={"v": values[:, 3]})
        track = read_tracker(path)
    assert track.name == name
    for column, got in zip(values.T, (track.t, track.x, track.y, track.extra["v"])):
        np.testing.assert_array_equal(got, column)  # NaN positions and every bit of the values


def test_overwrite_replaces_and_a_failed_write_leaves_the_old_file(tmp_path):
    path = tmp_path / "track.txt"
    write_tracker(path, [0.0], [1.0], [2.0])
    write_tracker(path, [0.0, 0.1], [1.0, 1.1], [2.0, 2.1], name="mass_B")
    assert read_tracker(path).name == "mass_B"
    before = path.read_bytes()
    with pytest.raises(ValueError, match="infinite"):
        write_tracker(path, [0.0], [np.inf], [2.0])
    assert path.read_bytes() == before


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"t": [0.0, 1.0], "x": [1.0], "y": [2.0, 3.0]}, "x: expected 2 values"),
        ({"t": [[0.0]], "x": [1.0], "y": [2.0]}, r"t: expected shape \(N,\)"),
        ({"t": [np.nan], "x": [1.0], "y": [2.0]}, "t: times must be defined"),
        ({"name": "two\nlines"}, "name"),
        ({"name": "two\u2028lines"}, "name"),
        ({"name": " padded"}, "name"),
        ({"name": "t x y"}, "header"),
        ({"extra": {"has space": [1.0]}}, "extra"),
        ({"extra": {"x": [1.0]}}, "clashes"),
        ({"extra": {"v": [1.0, 2.0]}}, r"extra\['v'\]"),
    ],
)
def test_bad_writes_are_refused(tmp_path, kwargs, match):
    arguments = {"t": [0.0], "x": [1.0], "y": [2.0], **kwargs}
    with pytest.raises(ValueError, match=match):
        write_tracker(tmp_path / "x.txt", arguments.pop("t"), arguments.pop("x"), arguments.pop("y"), **arguments)
    assert list(tmp_path.iterdir()) == []


def test_writing_into_a_missing_folder_is_refused(tmp_path):
    with pytest.raises(ValueError, match="does not exist"):
        write_tracker(tmp_path / "nowhere" / "x.txt", [0.0], [1.0], [2.0])


def test_track_is_a_frozen_record():
    track = TrackerTrack("mass_A", np.zeros(2), np.ones(2), np.arange(2.0))
    np.testing.assert_array_equal(track.xy, [[1.0, 0.0], [1.0, 1.0]])
    with pytest.raises(AttributeError):
        track.name = "other"  # type: ignore[misc]
