"""The synthetic-session renderer: geometry of the rendered disc, the pull, the truth files, determinism."""

from __future__ import annotations

import dataclasses
import hashlib
import math
import tomllib

import numpy as np
import pandas as pd
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import simcore
from calibration.session import load_calibration_config
from trackkit.columns import RELEASE_COLUMNS, SIMULATED_PATH_COLUMNS
from trackkit.synthetic import write_session
from trackkit.synthetic.disc import DiscModel, DiscTrack, parse_colour, render_disc
from trackkit.synthetic.presets import PRESETS
from trackkit.synthetic.render import CameraEffects, NearView, render_near_clip
from trackkit.synthetic.rig import study_cameras
from trackkit.synthetic.scene import Scene
from trackkit.synthetic.session import DISC_PIXEL_COLUMNS
from trackkit.synthetic.thrower import ThrowerMotion
from trackkit.synthetic.throws import RANGES, sample_throw, spin_direction
from trackkit.video import read_timestamps

SUN = np.array([0.3, -0.2, 0.93]) / np.linalg.norm([0.3, -0.2, 0.93])


def _throw(speed=24.0, spin=130.0, pitch=10.0, roll=15.0, nose=1.0, yaw=-8.0, handedness="right", style="backhand"):
    direction = spin_direction(handedness, style)
    release = simcore.ReleaseParameters.from_degrees(speed=speed, spin=spin, pitch=pitch, roll=roll, nose=nose,
                                                     yaw=yaw, spin_direction=direction)
    trajectory = simcore.simulate(simcore.load_disc("dd2"), release, simcore.Wind.from_degrees(2.0, 30.0))
    axes = simcore.frames.body_axes(simcore.release_attitude(release))
    thrower = ThrowerMotion(np.array([0.0, 0.0, release.release_height]), simcore.release_velocity(release), axes,
                            0.1055, handedness=handedness, style=style)
    return DiscTrack(trajectory, thrower, spin0=0.4)


@pytest.fixture(scope="module")
def rig():
    rng = np.random.default_rng(11)
    cameras = study_cameras((480, 270), (640, 360), rng)
    return cameras


def _undistorted_centroid(camera, sprite):
    v, u = np.nonzero(sprite.alpha > 0)
    weights = sprite.alpha[v, u].astype(np.float64)
    ideal = camera.undistort_pixels(np.column_stack([u + sprite.x0, v + sprite.y0]).astype(float))
    return (ideal * weights[:, None]).sum(axis=0) / weights.sum()


@pytest.mark.parametrize("name", ["back", "side", "ground"])
@pytest.mark.parametrize("t", [-0.05, 0.0, 0.01, 0.03])
def test_rendered_disc_centroid_is_the_true_projection(rig, name, t):
    camera = rig[name]
    model = DiscModel.build(0.211, "yellow")
    track = _throw()
    centre, axes, _ = track.state([t])
    sprite = render_disc(camera, model, centre, axes, SUN, supersample=4)
    if sprite is None or sprite.coverage < 4:
        pytest.skip(f"disc not in the {name} view at t={t}")
    truth = camera.undistort_pixels(camera.project(centre))[0]
    assert np.linalg.norm(_undistorted_centroid(camera, sprite) - truth) < 1.0


@pytest.fixture(scope="module")
def side_view(rig):
    rng = np.random.default_rng(3)
    scene = Scene.random(rng, np.array([[30.0, 20.0], [30.0, -20.0]]))
    return NearView.build(rig["side"], scene)


@pytest.mark.parametrize("readout", [None, 0.004])
def test_clip_frames_match_their_truth_rows(rig, side_view, readout):
    """Whole-frame path: background, sub-frame poses over the exposure, compositing, rolling shutter,
    truth bookkeeping."""
    camera = rig["side"]
    view = side_view
    mode = dataclasses.replace(PRESETS["tiny"].near, readout=readout)
    track = _throw()
    model = DiscModel.build(0.211, "orange")
    start = -0.1
    frames = list(render_near_clip(view, track, model, start, 60, mode, CameraEffects.none(camera.size),
                                   supersample=3, motion_samples=4, draw_thrower=False))
    checked = 0
    for image, truth in frames:
        assert truth.pts == pytest.approx(truth.frame / mode.fps)
        row_delay = 0.0 if readout is None else (np.clip(truth.pixel[1], 0, 269) / 269 - 0.5) * readout
        assert truth.t == pytest.approx(start + truth.pts + row_delay, abs=2e-5)
        diff = np.abs(image.astype(np.int16) - view.background.astype(np.int16)).sum(axis=2)
        mask = diff > 12
        if not truth.in_image or mask.sum() < 6:
            continue
        v, u = np.nonzero(mask)
        weights = diff[v, u].astype(float)
        ideal = camera.undistort_pixels(np.column_stack([u, v]).astype(float))
        centroid = (ideal * weights[:, None]).sum(axis=0) / weights.sum()
        expected = camera.undistort_pixels(truth.pixel[None])[0]
        assert np.linalg.norm(centroid - expected) < 1.0, truth
        checked += 1
    assert checked > 20


def test_pull_ends_in_the_release_state_and_starts_at_rest():
    track = _throw(speed=22.0, pitch=8.0, yaw=12.0)
    thrower = track.thrower
    release = track.trajectory.release
    p1 = np.array([0.0, 0.0, release.release_height])
    np.testing.assert_allclose(thrower.disc_centre(0.0)[0], p1, atol=1e-9)
    np.testing.assert_allclose(thrower.disc_velocity([-1e-4])[0], simcore.release_velocity(release), rtol=2e-3)
    assert np.linalg.norm(thrower.disc_velocity([thrower.pull_start + 1e-4])[0]) < 0.05
    # the pull blends into the flight: positions just before and after release line up
    before = thrower.disc_centre(-1e-3)[0]
    after = track.state([1e-3])[0][0]
    np.testing.assert_allclose((after - before) / 2e-3, simcore.release_velocity(release), rtol=0.02)
    # the hand holds the rim: its grip point is one radius (less the fingers) from the centre
    for t in (-0.3, -0.1, -0.01):
        grip = thrower.hand(t) - thrower.disc_centre(t)[0]
        assert 0.08 < np.linalg.norm(grip) < 0.1055


def test_spin_turns_the_disc_clockwise_seen_from_above_for_a_right_backhand():
    track = _throw()
    _, axes, _ = track.state([0.1, 0.1 + 1e-3])
    normal = axes[0, 2]
    turn = math.atan2(np.cross(axes[0, 0], axes[1, 0]) @ normal, axes[0, 0] @ axes[1, 0])
    assert turn == pytest.approx(-track.trajectory.release.spin * 1e-3, rel=1e-3)
    lefty = _throw(handedness="left")
    _, axes, _ = lefty.state([0.1, 0.1 + 1e-3])
    turn = math.atan2(np.cross(axes[0, 0], axes[1, 0]) @ axes[0, 2], axes[0, 0] @ axes[1, 0])
    assert turn > 0


def test_cameras_see_release_from_the_study_positions(rig):
    track = _throw()
    centre, axes, _ = track.state([0.0])
    normal = axes[0, 2]
    assert rig["back"].center[0] < -4 and abs(rig["back"].center[2] - 1.5) < 0.3
    assert abs(rig["side"].center[1]) > 6
    # the ground camera is below the plate: it looks at the bottom (and the line on it)
    assert (centre[0] - rig["ground"].center) @ normal > 0
    assert rig["drone"].center[2] == pytest.approx(100.0)
    for name in ("back", "side", "ground"):
        assert rig[name].in_image(rig[name].project(centre))[0], name


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), handedness=st.sampled_from(["right", "left"]),
       style=st.sampled_from(["backhand", "forehand"]))
def test_sampled_throws_stay_in_the_study_ranges(seed, handedness, style):
    rng = np.random.default_rng(seed)
    spec = sample_throw(rng, disc="dd2", session_wind=simcore.Wind(3.0, 0.5), handedness=handedness, style=style)
    r = spec.release.degrees()
    assert RANGES["speed"][0] <= r["speed"] <= RANGES["speed"][1]
    assert RANGES["spin_per_speed"][0] <= r["spin"] / r["speed"] <= RANGES["spin_per_speed"][1]
    assert RANGES["pitch"][0] <= r["pitch"] <= RANGES["pitch"][1]
    assert RANGES["nose"][0] <= r["nose"] <= RANGES["nose"][1]
    assert RANGES["yaw"][0] <= r["yaw"] <= RANGES["yaw"][1]
    assert r["roll"] == pytest.approx(spec.release.spin_direction * spec.hyzer_deg)
    assert spec.release.spin_direction == (1 if (handedness == "right") == (style == "backhand") else -1)
    assert 0.0 <= spec.wind.speed <= RANGES["wind_speed"][1]
    assert spec.pull_time >= 0.3


# ---------------------------------------------------------------------------- written sessions
def _digest(folder):
    return {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*")) if p.is_file()}


@pytest.fixture(scope="module")
def tiny_session(tmp_path_factory):
    folder = tmp_path_factory.mktemp("synthetic") / "session"
    truth = write_session(folder, seed=7, throws=1, preset="tiny", color="pink")
    return folder, truth


def test_session_layout_and_keys(tiny_session):
    folder, truth = tiny_session
    throw = folder / "throws" / "01"
    for name in ("back.mp4", "side.mp4", "ground.mp4", "drone.mp4"):
        assert (throw / name).stat().st_size > 1000
    for name in ("path.csv", "disc_pixels.csv", "release_times.toml", "drone_cameras.csv", "throw.toml"):
        assert (throw / "truth" / name).is_file()
    assert (folder / "truth" / "cameras.toml").is_file()
    config = load_calibration_config(folder)
    assert set(config.cameras) == {"back", "side", "ground", "drone"} and len(config.ground_control) >= 8
    for cam in config.cameras.values():
        assert cam.intrinsics.is_file()
        assert cam.extrinsics.footage.is_file() if cam.role != "drone" else cam.ground_video.is_file()
    document = tomllib.loads((folder / "session.toml").read_text())
    assert document["session"]["generator"] == "trackkit sample"
    assert document["thrower"]["handedness"] == "right" and document["cameras"]["drone"]["height"] == 100.0
    table = pd.read_csv(folder / "truth.csv", dtype={"throw": str})
    assert tuple(table.columns) == RELEASE_COLUMNS and list(table["throw"]) == ["01"]
    row = table.iloc[0]
    release = truth.throws[0].release
    assert row["speed_mps"] == pytest.approx(release.speed)
    assert row["roll_deg"] == pytest.approx(math.degrees(release.roll))
    assert row["spin_frames_per_rev"] == pytest.approx(240 * 2 * math.pi / release.spin)
    path = pd.read_csv(throw / "truth" / "path.csv")
    assert tuple(path.columns) == SIMULATED_PATH_COLUMNS
    np.testing.assert_allclose(path[["x", "y"]].iloc[-1], truth.throws[0].trajectory.landing_point, atol=1e-6)


def test_truth_follows_each_video_clock(tiny_session):
    folder, truth = tiny_session
    throw = folder / "throws" / "01"
    pixels = pd.read_csv(throw / "truth" / "disc_pixels.csv")
    assert tuple(pixels.columns) == DISC_PIXEL_COLUMNS
    timing = tomllib.loads((throw / "truth" / "release_times.toml").read_text())
    starts = set()
    for name in ("back", "side", "ground", "drone"):
        rows = pixels[pixels["camera"] == name]
        pts = read_timestamps(throw / f"{name}.mp4")
        assert len(pts) == len(rows) == timing[name]["frames"]
        np.testing.assert_allclose(pts, rows["pts"], atol=1e-4)
        release_time = timing[name]["release_time"]
        np.testing.assert_allclose(rows["t"], rows["pts"] - release_time, atol=1e-6)
        assert truth.throws[0].release_times[name] == pytest.approx(release_time)
        held = rows[rows["phase"] == "held"]
        assert rows["phase"].iloc[0] == "held", f"{name}: release must not be the first frame"
        if name != "drone":
            # the pull is in view for at least 0.15 s before the release
            assert len(held[held["in_image"] == 1]) >= 0.15 * timing[name]["fps"], name
            assert (rows["phase"] == "flying").any()
        starts.add(round(release_time, 6))
    assert len(starts) == 4  # every camera starts at its own moment
    drone = pixels[pixels["camera"] == "drone"]
    assert (drone["phase"] == "landed").any() and drone["visible"].mean() > 0.5


def test_same_seed_same_files(tiny_session, tmp_path):
    folder, _ = tiny_session
    again = tmp_path / "session"
    write_session(again, seed=7, throws=1, preset="tiny", color="pink")
    assert _digest(again) == _digest(folder)


def test_bad_arguments_are_refused(tmp_path, tiny_session):
    folder, _ = tiny_session
    with pytest.raises(ValueError, match="throws"):
        write_session(tmp_path / "a", throws=0)
    with pytest.raises(ValueError, match="preset"):
        write_session(tmp_path / "b", preset="huge")
    with pytest.raises(ValueError, match="handedness"):
        write_session(tmp_path / "c", handedness="both")
    with pytest.raises(ValueError, match="colour"):
        write_session(tmp_path / "d", color="tartan")
    with pytest.raises(ValueError, match="unknown disc"):
        write_session(tmp_path / "e", disc="frisbee")
    with pytest.raises(ValueError, match="not empty"):
        write_session(folder, preset="tiny")
    assert not (tmp_path / "a").exists()


def test_colours_by_name_triple_or_text():
    assert parse_colour("Pink") == parse_colour((245, 95, 170)) == parse_colour("245,95,170")
    with pytest.raises(ValueError, match="colour"):
        parse_colour("300,0,0")
