"""trackkit.release: quality gates (nothing silently wrong) and bad inputs (clear reasons naming the file).

The gate tests run on synthetic detections (no video); the bad-input tests on copies of the
committed sample session's throw 02 with one camera's video removed, emptied, overwritten with
garbage, cut short or given backwards timestamps, or its calibration left out.
"""

from __future__ import annotations

import math
import shutil
from pathlib import Path

import av
import numpy as np
import pytest

from calibration.files import load_cameras
from trackkit.estimators.motion import GRAVITY, CameraTrackData
from trackkit.recording import RecordingSettings
from trackkit.release import (COVERAGE_FACTORS, MAX_NORMALIZED_RMS, REVIEW_KEEP, _gated_motion, _implausible_motion,
                              measure_release)
from trackkit.video import ReviewFrames, probe, read_frames

from test_estimators import _rig, _silhouette_data, _synthetic_tracks

SESSION = Path(__file__).resolve().parents[1] / "sample_videos" / "session01"
THROW = SESSION / "throws" / "02"


def _truth_motion(rng):
    speed, pitch, yaw = 22.0, math.radians(8.0), math.radians(-10.0)
    v0 = speed * np.array([math.cos(pitch) * math.cos(yaw), math.cos(pitch) * math.sin(yaw), math.sin(pitch)])
    p0 = np.array([0.0, 0.05, 1.45])
    taus = {"back": 0.55, "side": 0.62, "ground": 0.48}
    return speed, p0, v0, taus


def test_a_camera_tracking_a_wrong_blob_is_left_out_with_a_reason():
    rng = np.random.default_rng(11)
    speed, p0, v0, taus = _truth_motion(rng)
    tracks = _synthetic_tracks(_rig(), p0, v0, GRAVITY + [-4.0, 0, 5.0], taus, rng)
    # the back camera followed something else: a slow blob drifting across the image
    back = tracks[0]
    n = len(back.pts)
    wrong = back.centre[0] + np.column_stack([np.linspace(0, 40, n), np.linspace(0, -15, n)])
    tracks[0] = CameraTrackData(back.camera, back.pts, wrong, back.sigma, back.major, back.tau0, back.tau_sigma)
    motion, dropped, readmitted = _gated_motion(tracks, 1.5, 0.211)
    assert motion.ok and not readmitted
    assert set(dropped) == {"back"} and "inconsistent" in dropped["back"]
    values, _ = motion.derived()
    assert abs(values[0] - speed) < 0.2
    assert all(motion.normalized_rms[n] < MAX_NORMALIZED_RMS for n in motion.used)



def test_a_joint_fit_broken_by_wrong_tracks_falls_back_to_the_consistent_camera():
    """Two cameras follow nearly still blobs (the fit of all three fails: speed ~0): the
    largest consistent, plausible subset (the side camera alone, depth from its apparent size)
    is kept and the other two are reported as wrong tracks."""
    from trackkit.estimators.motion import _major_scale
    rng = np.random.default_rng(14)
    speed, p0, v0, taus = _truth_motion(rng)
    a = GRAVITY + [-4.0, 0, 5.0]
    tracks = _synthetic_tracks(_rig(), p0, v0, a, taus, rng)
    side = tracks[1]
    t = side.pts - taus["side"]
    pos = p0 + v0 * t[:, None] + 0.5 * a * t[:, None] ** 2
    major = 0.211 / 2 * _major_scale(side.camera, pos)  # the size the single camera's depth needs
    tracks[1] = CameraTrackData(side.camera, side.pts, side.centre, side.sigma, major, side.tau0, side.tau_sigma)
    for k in (0, 2):
        tr = tracks[k]
        n = len(tr.pts)
        still = tr.centre[0] + rng.normal(0, 0.3, (n, 2)) + np.column_stack([np.linspace(0, 3, n), np.zeros(n)])
        tracks[k] = CameraTrackData(tr.camera, tr.pts, still, tr.sigma, tr.major, tr.tau0, tr.tau_sigma)
    motion, dropped, readmitted = _gated_motion(tracks, 1.5, 0.211)
    assert motion.ok and not readmitted and set(motion.used) == {"side"}
    assert set(dropped) == {"back", "ground"} and all("wrong track" in why for why in dropped.values())
    values, cov = motion.derived()
    assert abs(values[0] - speed) < 3 * math.sqrt(cov[0, 0])


def test_consistent_cameras_are_all_kept():
    rng = np.random.default_rng(12)
    _, p0, v0, taus = _truth_motion(rng)
    motion, dropped, readmitted = _gated_motion(_synthetic_tracks(_rig(), p0, v0, GRAVITY, taus, rng), 1.5, 0.211)
    assert motion.ok and not dropped and not readmitted and set(motion.used) == {"back", "side", "ground"}


def test_a_camera_whose_track_starts_late_is_readmitted_with_its_own_clock():
    rng = np.random.default_rng(13)
    _, p0, v0, taus = _truth_motion(rng)
    tracks = _synthetic_tracks(_rig(), p0, v0, GRAVITY, taus, rng)
    # the ground camera's prior says the release was 0.1 s later than it was (view hidden at first)
    g = tracks[2]
    tracks[2] = CameraTrackData(g.camera, g.pts, g.centre, g.sigma, g.major, g.tau0 + 0.1, g.tau_sigma)
    motion, dropped, readmitted = _gated_motion(tracks, 1.5, 0.211)
    assert motion.ok and not dropped and readmitted == ["ground"]
    assert set(motion.used) == {"back", "side"}  # its late stretch does not steer the motion
    assert abs(motion.tau["ground"] - taus["ground"]) < 1.0 / 240


@pytest.mark.parametrize("speed, height, expect", [(24.0, 1.4, ""), (55.0, 1.4, "speed_mps"),
                                                   (24.0, 4.0, "release point")])
def test_physically_implausible_motion_is_a_reason(speed, height, expect):
    class Fit:
        p0 = np.array([0.0, 0.1, height])
    values = np.array([speed, math.radians(10.0), 0.0])
    reason = _implausible_motion(Fit, values)
    assert (expect in reason) if expect else reason == ""


# ----------------------------------------------------------------------------- bad inputs
def _remux_with_backwards_timestamps(src: Path, dst: Path) -> None:
    with av.open(str(src)) as inp, av.open(str(dst), "w") as out:
        stream = inp.streams.video[0]
        out_stream = out.add_stream_from_template(stream)
        packets = [p for p in inp.demux(stream) if p.size]
        step = int(np.median(np.diff(np.sort([p.pts for p in packets]))))
        # one frame (its decode time allowing) shown with the timestamp of the frame two before
        victim = next(i for i in range(40, len(packets)) if packets[i].pts - 2 * step >= packets[i].dts)
        for i, packet in enumerate(packets):
            if i == victim:
                packet.pts -= 2 * step
            packet.stream = out_stream
            out.mux(packet)


@pytest.fixture(scope="module")
def broken_throws(tmp_path_factory):
    if not (THROW / "side.mp4").is_file():
        pytest.skip("sample session not present")
    root = tmp_path_factory.mktemp("broken")
    cameras = load_cameras(SESSION / "truth" / "cameras.toml")
    # A: back video missing, side video garbage, ground fine
    a = root / "a"
    a.mkdir()
    shutil.copy(THROW / "ground.mp4", a / "ground.mp4")
    rng = np.random.default_rng(0)
    (a / "side.mp4").write_bytes(rng.integers(0, 256, 50_000, dtype=np.uint8).tobytes())
    # B: side without calibration, back cut short, ground with a zero-byte file
    b = root / "b"
    b.mkdir()
    shutil.copy(THROW / "side.mp4", b / "side.mp4")
    data = (THROW / "back.mp4").read_bytes()
    (b / "back.mp4").write_bytes(data[: len(data) // 3])
    (b / "ground.mp4").write_bytes(b"")
    # C: backwards timestamps in the ground camera, the others fine
    c = root / "c"
    c.mkdir()
    shutil.copy(THROW / "side.mp4", c / "side.mp4")
    shutil.copy(THROW / "back.mp4", c / "back.mp4")
    _remux_with_backwards_timestamps(THROW / "ground.mp4", c / "ground.mp4")
    no_side = {k: v for k, v in cameras.items() if k != "side"}
    # C is measured with review collectors teed into the search pass (the pipeline's way)
    review = {role: ReviewFrames(c / f"{role}.mp4", max_width=240) for role in ("back", "side", "ground")}
    return {"a": measure_release(a, cameras), "b": measure_release(b, no_side),
            "c": measure_release(c, cameras, review=review), "c_review": review,
            "dirs": {"a": a, "b": b, "c": c}}


def test_missing_and_garbage_videos_name_the_file_and_spare_the_others(broken_throws):
    m = broken_throws["a"]
    a = broken_throws["dirs"]["a"]
    assert str(a / "back.mp4") in m.cameras["back"].status and "does not exist" in m.cameras["back"].status
    assert str(a / "side.mp4") in m.cameras["side"].status
    assert m.cameras["ground"].status == "ok"
    # the ground camera alone still measures the spin; nothing raises, every gap has a reason
    for p in m.parameters.values():
        assert p.ok or p.reason
    assert m.parameters["spin_radps"].ok


def test_uncalibrated_truncated_and_empty_videos(broken_throws):
    m = broken_throws["b"]
    b = broken_throws["dirs"]["b"]
    assert "no calibration" in m.cameras["side"].status and str(b / "side.mp4") in m.cameras["side"].status
    assert str(b / "ground.mp4") in m.cameras["ground"].status
    back = m.cameras["back"].status
    assert back == "ok" or str(b / "back.mp4") in back
    for p in m.parameters.values():
        assert p.ok or p.reason
    assert not m.parameters["spin_radps"].ok and "ground" in m.parameters["spin_radps"].reason


def test_backwards_timestamps_name_the_file(broken_throws):
    m = broken_throws["c"]
    c = broken_throws["dirs"]["c"]
    status = m.cameras["ground"].status
    assert str(c / "ground.mp4") in status and "timestamp" in status
    assert m.cameras["side"].status == "ok"
    speed = m.parameters["speed_mps"]
    # truth 17.664 m/s; one camera fewer: a wider but honest uncertainty, not an unbounded one. The
    # bound is on the 1-sigma before the coverage factor (1.2 m/s; about 1 m/s is measured), so
    # that a recalibrated factor does not move it
    assert speed.ok and abs(speed.value - 17.664) <= speed.uncertainty < 1.2 * COVERAGE_FACTORS["speed_mps"], (
        speed.value, speed.uncertainty)


def test_overlays_for_the_review(broken_throws):
    m = broken_throws["c"]
    side = m.cameras["side"]
    assert np.asarray(side.overlays["velocity_line"]).shape == (2, 2)
    back = m.cameras["back"]
    assert back.status == "ok" and m.parameters["roll_deg"].ok, (back.status, m.parameters["roll_deg"].reason)
    assert np.asarray(back.overlays["roll_line"]).shape == (2, 2)


def test_the_search_pass_tees_each_cameras_review_copy(broken_throws, tmp_path):
    m, review = broken_throws["c"], broken_throws["c_review"]
    c = broken_throws["dirs"]["c"]
    window = RecordingSettings().near_window
    for role in ("back", "side"):
        track, frames = m.cameras[role], review[role]
        assert track.status == "ok"
        # trimmed to REVIEW_KEEP around the track, and still holding the copy's stretch
        assert frames.pts[-1] - frames.pts[0] <= REVIEW_KEEP[1] - REVIEW_KEEP[0]
        start, stop = track.release_time + window[0], track.release_time + window[1]
        assert frames.covers(start, stop), (role, frames.pts[[0, -1]], start, stop)
        info = frames.write(tmp_path / f"{role}.mp4", start=start, stop=stop)
        source = probe(c / f"{role}.mp4")
        copied = [info.start_time + f.pts for f in read_frames(tmp_path / f"{role}.mp4")]
        expected = [source.start_time + f.pts for f in read_frames(c / f"{role}.mp4", start=start, stop=stop)]
        assert info.codec == "av1" and info.width == 240 and len(copied) == len(expected) > 50
        np.testing.assert_allclose(copied, expected, atol=1e-9)
    # the ground video's timestamps go backwards: no track, so nothing is kept for a copy
    assert m.cameras["ground"].status != "ok" and len(review["ground"]) == 0


def test_an_unresolved_two_fold_attitude_ambiguity_leaves_the_value_missing():
    """The back camera alone cannot tell a nose tilted toward it from one tilted away: the other
    minimum fits alike and the nose is missing with that reason; with all three cameras the
    other minimum is excluded and the values are kept."""
    from trackkit.estimators.attitude import fit_attitude
    from trackkit.release import AMBIGUITY_DELTA_CHI2, Measured, _ambiguity_reasons
    rng = np.random.default_rng(4)
    rig = _rig()
    roll, nose, pitch, yaw = np.radians([-6.0, 4.0, 10.0, -5.0])
    alone = fit_attitude(_silhouette_data([rig["back"]], roll, nose, pitch, yaw, rng), pitch, yaw)
    assert alone.alternative is not None and alone.alternative[2] < AMBIGUITY_DELTA_CHI2
    assert abs(math.degrees(alone.alternative[1] - alone.nose)) > 5.0
    params = {"roll_deg": Measured("roll_deg", math.degrees(alone.roll), 1.0),
              "nose_deg": Measured("nose_deg", math.degrees(alone.nose), 1.0)}
    reasons = _ambiguity_reasons(params, alone.alternative, alone.used)
    assert "nose_deg" in reasons and "ambiguity" in reasons["nose_deg"] and "back" in reasons["nose_deg"]
    joint = fit_attitude(_silhouette_data(list(rig.values()), roll, nose, pitch, yaw, rng), pitch, yaw)
    assert abs(math.degrees(joint.nose - nose)) < 1.0
    assert joint.alternative is None or joint.alternative[2] >= AMBIGUITY_DELTA_CHI2
    params = {"roll_deg": Measured("roll_deg", math.degrees(joint.roll), 1.0),
              "nose_deg": Measured("nose_deg", math.degrees(joint.nose), 1.0)}
    assert _ambiguity_reasons(params, joint.alternative, joint.used) == {}


def test_motion_fit_with_the_flight_models_curvature_recovers_the_launch_angle():
    """Lift and drag settle quickly after release (in a 6 m/s cross-wind especially): a constant
    acceleration over the fit window biases the pitch; adding the flight model's departure
    from it (``_flight_curvature``, as measure_release does from its first fit) removes that."""
    import simcore
    from trackkit.estimators.motion import fit_motion
    from trackkit.release import _flight_curvature

    disc = simcore.load_disc("cd5")
    release = simcore.ReleaseParameters.from_degrees(speed=19.6, spin=94.0, pitch=15.7, roll=-4.7, nose=3.7,
                                                     yaw=25.7, release_height=1.53, spin_direction=1)
    wind = simcore.Wind(6.0, math.radians(-122.5))
    state = simcore.simulate(disc, release, wind, output_dt=None).sample(np.arange(3, 36) / 240.0)
    rig = _rig()
    taus = {"back": 0.55, "side": 0.62, "ground": 0.48}
    tracks = []
    for role, cam in rig.items():
        px = cam.project(state.position)
        ok = np.all(np.isfinite(px), axis=1) & cam.in_image(px)
        tracks.append(CameraTrackData(cam, state.t[ok] + taus[role], px[ok], np.full(ok.sum(), 0.05),
                                      np.full(ok.sum(), np.nan), taus[role], 4 / 240))
    # the curvature from a release 1 deg off in pitch and roll (the first fit's, not the truth)
    guess = simcore.ReleaseParameters(release.speed, release.spin, release.pitch + 0.017, release.roll + 0.017,
                                      release.nose, release.yaw, release.release_height, 1)
    plain = fit_motion(tracks)
    curved = fit_motion(tracks, curvature=_flight_curvature(disc, guess, wind))
    assert plain.ok and curved.ok
    pitch_plain = math.degrees(plain.derived()[0][1] - release.pitch)
    pitch_curved = math.degrees(curved.derived()[0][1] - release.pitch)
    assert abs(pitch_plain) > 0.3
    assert abs(pitch_curved) < 0.1 * abs(pitch_plain)
    assert abs(curved.derived()[0][0] - release.speed) < 0.02
