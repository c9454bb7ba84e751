"""The recording ``trackkit process`` writes, read back with rerun's SDK against the pipeline's
own outputs (``paths/*.csv``, ``release.csv``, ``comparison.csv``).

The session is the end-to-end one (tiny near cameras that cannot be calibrated, so the release
parameters are missing with a reason; a drone at the sample preset's 1280x720, so the drone path
is measured for real), rendered with another seed.
"""

from __future__ import annotations

import math
import re
from dataclasses import replace
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from test_recording import Recording
from trackkit import recording
from trackkit.pipeline import ProcessSettings, process_session
from trackkit.video import probe, read_timestamps


@pytest.fixture(scope="module")
def processed(tmp_path_factory):
    from trackkit.synthetic import write_session
    from trackkit.synthetic.presets import get_preset

    preset = replace(get_preset("tiny"), name="recording", drone=get_preset("sample").drone)
    folder = tmp_path_factory.mktemp("recording-e2e")
    write_session(folder / "session", seed=5, throws=1, preset=preset)
    out = folder / "out"
    result = process_session(folder / "session", out,
                             settings=ProcessSettings(monte_carlo_samples=40, recording=True, progress=False))
    throw = result.throws[0]
    return out, throw, Recording(out / f"{throw.throw}.rrd")


def _read(path):
    return pd.read_csv(path, dtype={"throw": str})


@pytest.mark.slow
def test_measured_path_is_the_pipelines(processed):
    out, throw, rec = processed
    measured = _read(out / "paths" / f"{throw.throw}_measured.csv")
    _, strips = rec.column("/world/measured/path", "LineStrips3D:strips")
    logged = np.concatenate([np.array(s) for s in strips[0]])
    xy = measured[["x", "y"]].to_numpy()
    # the runs of two or more finite points (a gap in the track breaks the line)
    np.testing.assert_allclose(logged[:, :2], np.concatenate(recording._split_finite(xy)), atol=1e-4)
    times, points = rec.column("/world/measured/disc", "Points3D:positions")
    ok = np.all(np.isfinite(xy), axis=1) & np.isfinite(measured["t"].to_numpy())
    np.testing.assert_allclose(times, measured["t"].to_numpy()[ok], atol=1e-6)
    np.testing.assert_allclose(np.array(points).reshape(-1, 3)[:, :2], xy[ok], atol=1e-4)


@pytest.mark.slow
def test_drone_view_holds_the_tracked_pixels_and_the_release(processed):
    out, throw, rec = processed
    track = _read(out / "paths" / f"{throw.throw}_drone_track.csv")
    copy = out / ".cache" / throw.throw / "review" / f"{throw.throw}_drone_review.mp4"
    source = next((out.parent / "session" / "throws" / throw.throw).glob("drone.*"))
    scale = probe(copy).width / probe(source).width
    _, strips = rec.column("/world/cameras/drone/overlays/path", "LineStrips2D:strips")
    logged = np.concatenate([np.array(s) for s in strips[0]])
    # every tracked pixel (runs of two or more finite ones), in review-copy pixels
    expected = np.concatenate(recording._split_finite(track[["u", "v"]].to_numpy() * scale))
    np.testing.assert_allclose(logged, expected, atol=1e-3)
    assert len(logged) >= int(track["found"].sum()) - 2
    # the drone's release time (comparison.csv) is time 0 of its view
    release = float(_read(out / "comparison.csv").loc[0, "release_time_drone_s"])
    status = rec.text("/world/cameras/drone/status")
    assert f"release: {release:.4f} s video time" in status
    times, _ = rec.column("/world/cameras/drone/overlays/release", "Boxes2D:half_sizes")
    assert -0.5 / 30.0 - 1e-9 < times[0] <= 0.0
    # the pipeline gives no drone release frame: the label names the source frame nearest it
    _, labels = rec.column("/world/cameras/drone/overlays/release/label", "Points2D:labels")
    nearest = int(np.argmin(np.abs(read_timestamps(source) - release)))
    assert labels[0][0].startswith(f"RELEASE frame {nearest} @ {release:.4f} s")
    video_times, _ = rec.column("/world/cameras/drone/video", "VideoFrameReference:timestamp")
    assert min(video_times) < 0.0 < max(video_times)


@pytest.mark.slow
def test_parameters_and_simulation_are_the_pipelines(processed):
    out, throw, rec = processed
    row = _read(out / "release.csv").iloc[0]
    text = rec.text("/info/parameters")
    for name in ("speed_mps", "pitch_deg", "nose_deg", "roll_deg", "yaw_deg", "spin_radps"):
        line = next(x for x in text.splitlines() if f"(`{name}`)" in x)
        cells = [c.strip() for c in line.strip("|").split("|")]
        if math.isnan(row[name]):
            assert cells[1] == "—" and name in row["message"]
        else:
            assert float(cells[1]) == pytest.approx(row[name], abs=0.006)
            assert float(cells[2]) == pytest.approx(row[f"{name}_unc"], abs=0.006)
    simulated = out / "paths" / f"{throw.throw}_simulated.csv"
    if simulated.is_file():
        sim = pd.read_csv(simulated)
        _, strips = rec.column("/world/simulated/path", "LineStrips3D:strips")
        np.testing.assert_allclose(np.array(strips[0][0]), sim[["x", "y", "z"]].to_numpy(), atol=1e-4)
    else:
        assert re.search(r"Not simulated", rec.text("/info/simulation"))


@pytest.mark.slow
def test_every_camera_has_a_frame_where_the_viewer_opens(processed):
    _, _, rec = processed
    starts = []
    for role in ("back", "side", "ground", "drone"):
        if f"/world/cameras/{role}/video" in rec.entities:
            times, _ = rec.column(f"/world/cameras/{role}/video", "VideoFrameReference:timestamp")
            starts.append(times[0])
        else:
            assert "MISSING" in rec.text(f"/world/cameras/{role}/status")
    assert starts
    # the first time point of the whole timeline is where every video has its first frame
    first = min(t for batch in rec.chunks.values() for b in batch
                if recording.TIMELINE in b.schema.names
                for t in b.column(recording.TIMELINE).cast("int64").to_numpy() * 1e-9)
    assert all(s == pytest.approx(first, abs=1e-9) for s in starts)


def _tagged_processes(tag: str) -> set[int]:
    """Processes of this user whose environment holds ``TRACKKIT_TEST_TAG=tag``."""
    import os
    from pathlib import Path

    found = set()
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            environ = (entry / "environ").read_bytes()
            state = (entry / "stat").read_text().rsplit(")", 1)[1].split()[0]
        except OSError:
            continue
        if f"TRACKKIT_TEST_TAG={tag}".encode() in environ.split(b"\0") and state != "Z":
            found.add(int(entry.name))
    return found


@pytest.mark.slow
def test_jobs_make_the_same_review_copies_and_leave_no_encoder_behind(tmp_path, monkeypatch):
    import os
    import sys
    import time
    import uuid

    from trackkit.synthetic import write_session
    from trackkit.synthetic.presets import get_preset

    if not sys.platform.startswith("linux"):
        pytest.skip("reads /proc")
    preset = replace(get_preset("tiny"), name="recording", drone=get_preset("sample").drone)
    write_session(tmp_path / "session", seed=6, throws=2, preset=preset)
    settings = dict(monte_carlo_samples=20, recording=True, progress=False)
    tag = uuid.uuid4().hex
    monkeypatch.setenv("TRACKKIT_TEST_TAG", tag)  # inherited by the workers and their encoders
    serial = process_session(tmp_path / "session", tmp_path / "serial", settings=ProcessSettings(**settings))
    parallel = process_session(tmp_path / "session", tmp_path / "parallel",
                               settings=ProcessSettings(**settings, jobs=2))
    assert {t.timings.get("pid") for t in parallel.throws} - {os.getpid()} == {
        t.timings.get("pid") for t in parallel.throws}
    copies = sorted(p.relative_to(tmp_path / "serial") for p in (tmp_path / "serial" / ".cache").rglob("*_review.mp4"))
    assert len(copies) >= 2 and {c.name.split("_")[1] for c in copies} >= {"drone"}
    for copy in copies:
        assert (tmp_path / "parallel" / copy).read_bytes() == (tmp_path / "serial" / copy).read_bytes(), copy
    for throw in parallel.throws:
        assert throw.recording.endswith(".rrd") and Path(throw.recording).is_file()
    # the workers have exited, and with them their encoder processes; what is left is this
    # process's own encoder (started by the serial run)
    from trackkit.review_encoder import shared_encoder

    own = {os.getpid(), shared_encoder()._process.pid if shared_encoder().running else -1}
    deadline = time.monotonic() + 10.0
    while _tagged_processes(tag) - own and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not _tagged_processes(tag) - own
