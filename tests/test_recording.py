"""Throw and session recordings, read back headlessly with rerun's chunk API.

A small synthetic throw (simcore flight, four calibrated cameras, rendered footage with the
release at a known time of each video's own clock, detections from the truth) is written with
:func:`trackkit.recording.write_throw_recording`; the tests open the ``.rrd`` with
``rerun.chunk.RrdReader`` and check that the logged entities hold what the review held.
"""

from __future__ import annotations

import dataclasses
import math
from collections import defaultdict
from pathlib import Path

import numpy as np
import pytest
import rerun.chunk as rrc
from hypothesis import given, settings
from hypothesis import strategies as st

from test_recording_support import RELEASE_TIMES, synthetic_review
from trackkit import recording
from trackkit.review import CameraReview, Parameter, SimulatedPath, ThrowReview
from trackkit.video import probe, read_timestamps

SMALL = dict(near_size=(160, 120), drone_size=(320, 180), near_fps=60.0, drone_fps=15.0,
             near_duration=1.4, monte_carlo_samples=40)


class Recording:
    """Every chunk of an .rrd's recording store, by entity path, as pyarrow tables."""

    def __init__(self, path: Path) -> None:
        reader = rrc.RrdReader(path)
        self.stores = reader.recordings()
        self.blueprints = reader.blueprints()
        self.chunks = defaultdict(list)
        for chunk in reader.stream():
            self.chunks[chunk.entity_path].append(chunk.to_record_batch())

    @property
    def entities(self) -> set[str]:
        return set(self.chunks)

    def column(self, entity: str, component: str, *, static: bool | None = None):
        """(times in s or None, values) of every row of ``entity`` that has ``component``."""
        times, values = [], []
        for batch in self.chunks.get(entity, []):
            names = batch.schema.names
            if component not in names:
                continue
            has_time = recording.TIMELINE in names
            if static is not None and has_time == static:
                continue
            data = batch.column(component).to_pylist()
            if has_time:
                stamps = batch.column(recording.TIMELINE).cast("int64").to_numpy() * 1e-9
            else:
                stamps = [None] * len(data)
            for stamp, value in zip(stamps, data):
                if value is not None:
                    times.append(stamp)
                    values.append(value)
        if not values:
            raise KeyError(f"{entity} has no {component}; it has "
                           f"{[b.schema.names for b in self.chunks.get(entity, [])]}")
        return times, values

    def text(self, entity: str) -> str:
        return self.column(entity, "TextDocument:text")[1][0][0]


@pytest.fixture(scope="module")
def throw(tmp_path_factory):
    folder = tmp_path_factory.mktemp("throw01")
    synthetic = synthetic_review(folder / "videos", **SMALL)
    # Review copies narrower than the source, so overlays must be scaled.
    settings = recording.RecordingSettings(near_max_width=96, drone_max_width=160)
    out = recording.write_throw_recording(synthetic.review, folder / "01.rrd",
                                          review_dir=folder / "review", settings=settings)
    return synthetic, out, Recording(out.path)


@pytest.fixture(scope="module")
def missing_back(tmp_path_factory):
    folder = tmp_path_factory.mktemp("throw02")
    synthetic = synthetic_review(folder / "videos", throw="02", missing=("back",), seed=1, **SMALL)
    out = recording.write_throw_recording(synthetic.review, folder / "02.rrd")
    return synthetic, out, Recording(out.path)


# ------------------------------------------------------------------------------ throw recording
def test_recording_is_one_store_with_a_blueprint(throw):
    _, out, rec = throw
    assert [s.application_id for s in rec.stores] == [recording.APPLICATION_ID]
    assert rec.stores[0].recording_id == "throw-01"
    assert len(rec.blueprints) == 1
    assert out.cameras == {role: "video" for role in ("back", "side", "ground", "drone")}
    assert out.path.stat().st_size > 0
    assert not list(out.path.parent.glob(".*.tmp.rrd"))      # written atomically, nothing left over


def test_simulated_path_and_disc_pose_are_the_trajectory(throw):
    synthetic, out, rec = throw
    traj = synthetic.trajectory
    _, strips = rec.column("/world/simulated/path", "LineStrips3D:strips")
    np.testing.assert_allclose(np.array(strips[0][0]), traj.position, atol=1e-4)
    times, translation = rec.column("/world/simulated/disc", "Transform3D:translation")
    # From the timeline's start (before the release) the disc waits at its release state.
    assert out.start < 0
    np.testing.assert_allclose(times, np.concatenate([[out.start], traj.t]), atol=1e-9)
    translation = np.array(translation).reshape(-1, 3)
    np.testing.assert_allclose(translation[1:], traj.position, atol=1e-4)
    np.testing.assert_allclose(translation[0], traj.position[0], atol=1e-4)
    times, rotation = rec.column("/world/simulated/disc/body", "Transform3D:mat3x3")
    assert times[0] == pytest.approx(out.start)
    # rerun stores 3x3 matrices column-major: the columns of body->field are the body axes.
    columns = np.array(rotation).reshape(-1, 3, 3)
    np.testing.assert_allclose(columns[1:, 2], traj.body_axes[:, 2], atol=1e-5)   # disc normal
    np.testing.assert_allclose(columns[0, 2], traj.body_axes[0, 2], atol=1e-5)
    _, mesh = rec.column("/world/simulated/disc/body", "Mesh3D:vertex_positions")
    vertices = np.array(mesh[0])
    assert vertices[:, :2].max() == pytest.approx(0.211 / 2, rel=0.02)


def test_time_series_hold_the_simulation(throw):
    synthetic, _, rec = throw
    traj = synthetic.trajectory
    checks = {
        "/plots/speed": np.linalg.norm(traj.velocity, axis=1),
        "/plots/height": traj.position[:, 2],
        "/plots/angles/angle_of_attack": np.degrees(traj.alpha),
        "/plots/angles/roll": np.degrees(traj.attitude_heading[:, 0]),
        "/plots/roll_rate": traj.roll_rate,
        "/plots/forces/lift": traj.lift,
        "/plots/forces/drag": traj.drag,
    }
    for entity, expected in checks.items():
        times, values = rec.column(entity, "Scalars:scalars")
        np.testing.assert_allclose(times, traj.t, atol=1e-9, err_msg=entity)
        np.testing.assert_allclose(np.array(values).ravel(), expected, rtol=1e-9, atol=1e-9, err_msg=entity)


def test_measured_path_and_monte_carlo(throw):
    synthetic, _, rec = throw
    review = synthetic.review
    _, strips = rec.column("/world/measured/path", "LineStrips3D:strips")
    np.testing.assert_allclose(np.array(strips[0][0])[:, :2], review.measured_xy, atol=1e-4)
    times, points = rec.column("/world/measured/disc", "Points3D:positions")
    np.testing.assert_allclose(times, review.measured_t, atol=1e-9)
    _, landing = rec.column("/world/monte_carlo/landing", "Points3D:positions")
    np.testing.assert_allclose(np.array(landing[0])[:, :2], review.landing, atol=1e-4)
    _, ring = rec.column("/world/monte_carlo/area", "LineStrips3D:strips")
    np.testing.assert_allclose(np.array(ring[0][0])[:, :2], review.landing_area, atol=1e-4)
    _, labels = rec.column("/world/wind", "Arrows3D:labels")
    assert "3.0 m/s toward 20°" in labels[0][0]


def _shown_at(times, t: float) -> int:
    """Index of the row on screen at time t (the last one at or before it)."""
    return int(np.searchsorted(np.asarray(times), t + 1e-12, side="right")) - 1


def test_video_frames_sit_at_video_time_minus_that_cameras_release(throw):
    synthetic, out, rec = throw
    window = recording.RecordingSettings().near_window
    # the timeline starts at the near window's start, or where the drone copy's first frame is
    assert window[0] <= out.start < window[0] + 1.0 / SMALL["drone_fps"]
    for role in ("back", "side", "ground", "drone"):
        camera = synthetic.review.camera(role)
        times, stamps = rec.column(f"/world/cameras/{role}/video", "VideoFrameReference:timestamp")
        times = np.array(times)
        copy = out.path.parent / "review" / f"01_{role}_review.mp4"
        info = probe(copy)
        assert info.codec == "av1"
        assert info.width == (160 if role == "drone" else 96)
        source_pts = read_timestamps(copy) + (info.start_time - probe(camera.video).start_time)
        # Each logged frame references the copy's frame by its own timestamp...
        copy_nanos = np.round((source_pts - source_pts[0]) * 1e9)
        logged = np.searchsorted(copy_nanos, np.array(stamps).ravel() - 1000)
        assert np.all(np.diff(logged) == 1), role
        # ...at its video time minus the camera's release (the release frame moved to 0, the
        # frame on screen at the timeline's start moved to the start).
        expected = source_pts[logged] - RELEASE_TIMES[role]
        release_row = int(np.flatnonzero(np.abs(source_pts[logged] - camera.pts[camera.release_frame]) < 1e-6)[0])
        expected[release_row] = min(expected[release_row], 0.0)
        expected[0] = max(expected[0], out.start)
        np.testing.assert_allclose(times, expected, atol=2e-6, err_msg=role)
        assert times[0] == pytest.approx(out.start)       # every camera has a frame where the viewer opens
        # The release frame of the source is the frame the viewer shows at time 0.
        assert _shown_at(times, 0.0) == release_row
        assert np.all(np.diff(times) > 0)
        if role != "drone":
            assert max(times) <= window[1] + 1e-9
        _, blob = rec.column(f"/world/cameras/{role}/video", "AssetVideo:blob")
        assert len(blob[0][0]) == copy.stat().st_size
        # Past its end the copy's last frame stays, marked as held.
        end_times, labels = rec.column(f"/world/cameras/{role}/overlays/footage_end", "Points2D:labels")
        assert end_times[0] > times[-1] and "last frame held" in labels[0][0]


def test_release_marker_is_at_time_zero_on_the_release_frame(throw):
    synthetic, _, rec = throw
    for role in ("back", "side", "ground", "drone"):
        camera = synthetic.review.camera(role)
        times, _ = rec.column(f"/world/cameras/{role}/overlays/release", "Boxes2D:half_sizes")
        # on the release frame, which the viewer shows from time 0 at the latest
        expected = min(camera.pts[camera.release_frame] - camera.release_time, 0.0)
        assert times == [pytest.approx(expected, abs=1e-9)]
        assert -0.5 / SMALL["near_fps"] - 1e-9 < times[0] <= 0.0
        _, labels = rec.column(f"/world/cameras/{role}/overlays/release/label", "Points2D:labels")
        assert f"frame {camera.release_frame}" in labels[0][0]
        clear_times, _ = rec.column(f"/world/cameras/{role}/overlays/release", "Clear:is_recursive")
        assert clear_times[0] > times[0]


def test_detections_are_scaled_to_the_review_copy(throw):
    synthetic, out, rec = throw
    camera = synthetic.review.camera("side")
    info = probe(out.path.parent / "review" / "01_side_review.mp4")
    scale = info.width / probe(camera.video).width
    assert scale == pytest.approx(0.6)
    times, centres = rec.column("/world/cameras/side/overlays/detection/centre", "Points2D:positions")
    # one row per detection frame from the timeline's start on (with the frame on screen at
    # the start), empty where not found
    video_times, _ = rec.column("/world/cameras/side/video", "VideoFrameReference:timestamp")
    first_shown = camera.pts[camera.pts - camera.release_time < video_times[0] + 1e-9][-1]
    kept = camera.pts >= first_shown - 1e-9
    assert times[0] == pytest.approx(out.start)
    assert len(times) == int(kept.sum())
    found = camera.found[kept]
    centre = camera.centre[kept]
    logged = [np.array(c) for c in centres]
    assert found.any() and (~found).any()
    for i in np.flatnonzero(found)[:20]:
        np.testing.assert_allclose(logged[i].reshape(-1, 2)[0], centre[i] * scale, atol=1e-3)
    assert all(len(logged[i]) == 0 for i in np.flatnonzero(~found))
    # the fitted ellipses, scaled, one per found frame
    _, ellipses = rec.column("/world/cameras/side/overlays/detection/ellipse", "LineStrips2D:strips")
    i = int(np.flatnonzero(found)[0])
    outline = np.array(ellipses[i][0])
    a, b = camera.axes[kept][i] * scale
    theta = camera.angle[kept][i]
    d = outline - centre[i] * scale
    u = d @ np.array([math.cos(theta), math.sin(theta)])
    v = d @ np.array([-math.sin(theta), math.cos(theta)])
    np.testing.assert_allclose((u / a) ** 2 + (v / b) ** 2, 1.0, atol=1e-4)
    # the release frame's detection is on screen at time 0 with the release frame
    release_row = int(np.flatnonzero(camera.frames[kept] == camera.release_frame)[0])
    assert _shown_at(times, 0.0) == release_row
    _, pinhole = rec.column("/world/cameras/side", "Pinhole:image_from_camera")
    K = np.array(pinhole[0]).reshape(3, 3).T               # column-major
    np.testing.assert_allclose(K[0, 0], camera.camera.K[0, 0] * scale, rtol=1e-6)
    _, resolution = rec.column("/world/cameras/side", "Pinhole:resolution")
    assert tuple(np.ravel(resolution[0])) == (info.width, info.height)
    # Named overlays of each view.
    _, velocity = rec.column("/world/cameras/side/overlays/velocity_line", "LineStrips2D:strips")
    np.testing.assert_allclose(np.array(velocity[0][0]), camera.velocity_line[0] * scale, atol=1e-3)
    back = synthetic.review.camera("back")
    _, roll = rec.column("/world/cameras/back/overlays/roll_line", "LineStrips2D:strips")
    np.testing.assert_allclose(np.array(roll[0][0]), back.roll_line[0] * scale, atol=1e-3)
    ground = synthetic.review.camera("ground")
    times, plate = rec.column("/world/cameras/ground/overlays/plate_line", "LineStrips2D:strips")
    ground_times, _ = rec.column("/world/cameras/ground/video", "VideoFrameReference:timestamp")
    kept = ground.pts >= ground.pts[ground.pts - ground.release_time < ground_times[0] + 1e-9][-1] - 1e-9
    angles = ground.plate_angle[kept]
    i = int(np.flatnonzero(np.isfinite(angles) & ground.found[kept])[0])
    segment = np.array(plate[i][0])
    direction = segment[1] - segment[0]
    assert math.atan2(direction[1], direction[0]) == pytest.approx(angles[i], abs=1e-3)
    drone = synthetic.review.camera("drone")
    _, gcp = rec.column("/world/cameras/drone/overlays/control_points", "Points2D:positions")
    assert np.array(gcp[0]).shape == drone.control_points.shape
    _, labels = rec.column("/world/cameras/drone/overlays/control_points", "Points2D:labels")
    assert labels[0] == list(drone.control_point_labels)
    _, path = rec.column("/world/cameras/drone/overlays/path", "LineStrips2D:strips")
    assert sum(len(s) for s in path[0]) == int(np.all(np.isfinite(drone.path_pixels), axis=1).sum())


def test_parameter_document_has_values_uncertainties_provenance_and_reasons(throw):
    synthetic, _, rec = throw
    text = rec.text("/info/parameters")
    assert "# Throw 01" in text
    assert "| speed (`speed_mps`) | 24.00 | 0.40 | m/s | side: frames 60-75, line fit |" in text
    assert "| roll (hyzer +) (`roll_deg`) | 15.00 | 1.50 | deg |" in text
    assert "disc edge not resolved in side view" in text      # the reason of a missing value
    assert f"flight time {synthetic.trajectory.flight_time:.2f} s" in text
    assert "Missing cameras" not in text
    status = rec.text("/world/cameras/side/status")
    assert "release: 0.5500 s video time" in status and "frame 33" in status


def test_camera_frustums_at_calibrated_poses(throw):
    synthetic, _, rec = throw
    for role, camera in synthetic.cameras.items():
        _, translation = rec.column(f"/world/cameras/{role}", "Transform3D:translation")
        np.testing.assert_allclose(np.ravel(translation[0]), camera.center, atol=1e-5)
        _, mat = rec.column(f"/world/cameras/{role}", "Transform3D:mat3x3")
        camera_to_field = np.array(mat[0]).reshape(3, 3).T
        np.testing.assert_allclose(camera_to_field, camera.R.T, atol=1e-6)


# ------------------------------------------------------------------------------ missing camera
def test_missing_camera_recording_opens_and_says_which(missing_back):
    synthetic, out, rec = missing_back
    assert out.cameras["back"] == "no back.mp4 in throws/02"
    assert "/world/cameras/back/video" not in rec.entities
    status = rec.text("/world/cameras/back/status")
    assert status.startswith("# back camera MISSING")
    assert "no back.mp4 in throws/02" in status
    cameras = rec.text("/info/cameras")
    assert "**back**: MISSING — no back.mp4 in throws/02" in cameras
    assert "**side**: video" in cameras
    assert "Missing cameras:** back (no back.mp4 in throws/02)" in rec.text("/info/parameters")
    _, logs = rec.column("/events", "TextLog:text")
    assert any("back camera missing" in entry[0] for entry in logs)
    # The other cameras are all there, and the back camera's calibrated frustum too.
    for role in ("side", "ground", "drone"):
        assert f"/world/cameras/{role}/video" in rec.entities
    assert rec.column("/world/cameras/back", "Pinhole:image_from_camera")
    # The blueprint shows the status text in the back camera's place.
    blueprint_text = _blueprint_strings(out.path)
    assert "back camera (missing)" in blueprint_text and "world/cameras/back/status" in blueprint_text


def _blueprint_strings(path: Path) -> str:
    reader = rrc.RrdReader(path)
    parts = []
    for chunk in reader.stream(store=reader.blueprints()[0]):
        for column in chunk.to_record_batch().columns:
            parts.append(str(column.to_pylist()))
    return "\n".join(parts)


def test_unreadable_video_is_reported_not_raised(tmp_path):
    synthetic = synthetic_review(tmp_path / "videos", throw="03", **SMALL)
    broken = tmp_path / "videos" / "ground_broken.mp4"
    broken.write_bytes(b"not a video at all" * 100)
    cameras = dict(synthetic.review.cameras)
    ground = cameras["ground"]
    cameras["ground"] = CameraReview(role="ground", camera=ground.camera, video=broken,
                                     release_time=ground.release_time, release_frame=ground.release_frame,
                                     frames=ground.frames, pts=ground.pts, centre=ground.centre,
                                     axes=ground.axes, angle=ground.angle, found=ground.found)
    review = ThrowReview(throw="03", cameras=cameras, parameters=synthetic.review.parameters,
                         simulated=synthetic.review.simulated)
    out = recording.write_throw_recording(review, tmp_path / "03.rrd")
    assert out.cameras["ground"].startswith("footage could not be read")
    rec = Recording(out.path)
    assert "footage could not be read" in rec.text("/world/cameras/ground/status")
    assert "/world/cameras/ground/video" not in rec.entities


def test_a_ready_review_copy_is_logged_as_it_is(throw, tmp_path):
    synthetic, out, _ = throw
    ready = out.path.parent / "review" / "01_side_review.mp4"
    side = synthetic.review.camera("side")
    camera = CameraReview(role="side", camera=side.camera, video=side.video, release_time=side.release_time,
                          release_frame=side.release_frame, frames=side.frames, pts=side.pts,
                          centre=side.centre, axes=side.axes, angle=side.angle, found=side.found,
                          review_video=ready)
    result = recording.write_throw_recording(ThrowReview(throw="06", cameras=[camera]), tmp_path / "06.rrd",
                                             review_dir=tmp_path / "copies")
    assert not list((tmp_path / "copies").glob("*.mp4"))          # nothing transcoded
    rec = Recording(result.path)
    _, blob = rec.column("/world/cameras/side/video", "AssetVideo:blob")
    assert bytes(blob[0][0]) == ready.read_bytes()
    times, _ = rec.column("/world/cameras/side/video", "VideoFrameReference:timestamp")
    assert min(times) == pytest.approx(recording.RecordingSettings().near_window[0], abs=1.0 / SMALL["near_fps"])


def test_unknown_release_time_shows_the_video_from_its_start(tmp_path):
    synthetic = synthetic_review(tmp_path / "videos", throw="04", **SMALL)
    side = synthetic.review.camera("side")
    unknown = CameraReview(role="side", camera=side.camera, video=side.video, status="release not detected")
    review = ThrowReview(throw="04", cameras=[unknown])
    out = recording.write_throw_recording(review, tmp_path / "04.rrd")
    rec = Recording(out.path)
    times, _ = rec.column("/world/cameras/side/video", "VideoFrameReference:timestamp")
    # shown from its first frame at the timeline's start, a near window's length of it
    window = recording.RecordingSettings().near_window
    assert out.start == pytest.approx(window[0])
    assert times[0] == pytest.approx(out.start)
    source = read_timestamps(side.video)
    assert len(times) == int(np.count_nonzero(source < window[1] - window[0]))
    np.testing.assert_allclose(times, source[:len(times)] - source[0] + out.start, atol=2e-6)
    status = rec.text("/world/cameras/side/status")
    assert "release: UNKNOWN" in status and "release not detected" in status
    assert "recording's start" in status
    assert set(out.cameras) == {"back", "side", "ground", "drone"}
    assert out.cameras["back"] == "no camera data was given for this throw"
    assert "no parameters were measured" in rec.text("/info/parameters")


def test_rejects_bad_arguments(tmp_path, throw):
    synthetic, _, _ = throw
    with pytest.raises(ValueError, match="path: expected a .rrd"):
        recording.write_throw_recording(synthetic.review, tmp_path / "x.mp4")
    with pytest.raises(TypeError, match="review: expected a ThrowReview"):
        recording.write_throw_recording({"throw": "01"}, tmp_path / "x.rrd")
    with pytest.raises(TypeError, match="connect"):
        recording.write_throw_recording(ThrowReview(throw="9"), tmp_path / "x.rrd", connect=5)
    with pytest.raises(ValueError, match="near_window"):
        recording.RecordingSettings(near_window=(1.0, -1.0))
    with pytest.raises(ValueError, match="start <= 0 < stop"):
        recording.RecordingSettings(near_window=(0.1, 0.3))


# ------------------------------------------------------------------------------ session
def test_session_recording_lays_throws_side_by_side(throw, missing_back, tmp_path):
    first, second = throw[0].review, missing_back[0].review
    out = recording.write_session_recording([first, second], tmp_path / "session.rrd")
    rec = Recording(out.path)
    assert [s.application_id for s in rec.stores] == [recording.SESSION_APPLICATION_ID]
    for review in (first, second):
        _, strips = rec.column(f"/world/throws/{review.throw}/simulated", "LineStrips3D:strips")
        np.testing.assert_allclose(np.array(strips[0][0]), review.simulated.position, atol=1e-4)
        times, _ = rec.column(f"/plots/speed/{review.throw}", "Scalars:scalars")
        np.testing.assert_allclose(times, review.simulated.t, atol=1e-9)
    table = rec.text("/info/session")
    assert "| 01 | 24.00 ± 0.40 |" in table
    assert "| 02 |" in table and "| back |" in table
    assert "throw 01" in _blueprint_strings(out.path) and "throw 02" in _blueprint_strings(out.path)
    with pytest.raises(ValueError, match="unique"):
        recording.write_session_recording([first, first], tmp_path / "dup.rrd")


# ------------------------------------------------------------------------------ review dataclasses
def test_review_validation_names_the_field():
    with pytest.raises(ValueError, match=r"CameraReview\[side\]\.centre: expected shape \(2, 2\)"):
        CameraReview(role="side", video="x.mp4", frames=[0, 1], pts=[0.0, 0.1], centre=[1.0, 2.0],
                     axes=np.ones((2, 2)), angle=[0, 0], found=[True, True])
    with pytest.raises(ValueError, match="role"):
        CameraReview(role="top")
    with pytest.raises(ValueError, match="pts: required"):
        CameraReview(role="side", frames=[0, 1])
    with pytest.raises(ValueError, match="strictly increase"):
        CameraReview(role="side", video="x.mp4", frames=[0, 1], pts=[0.1, 0.1], centre=np.ones((2, 2)),
                     axes=np.ones((2, 2)), angle=[0, 0], found=[True, True])
    with pytest.raises(ValueError, match="velocity_line"):
        CameraReview(role="side", velocity_line=np.ones((3, 2)))
    with pytest.raises(TypeError, match=r"parameters\['speed_mps'\]"):
        ThrowReview(throw="01", parameters={"speed_mps": 24.0})
    with pytest.raises(ValueError, match="measured_t and measured_xy together"):
        ThrowReview(throw="01", measured_xy=np.zeros((2, 2)))
    with pytest.raises(ValueError, match="given twice"):
        ThrowReview(throw="01", cameras=[CameraReview(role="side"), CameraReview(role="side")])


def test_review_accepts_measured_like_parameters_and_trajectories(throw):
    class Measured:
        value, uncertainty, provenance, reason = 24.0, 0.5, "side", ""

    synthetic, _, _ = throw
    review = ThrowReview(throw="05", parameters={"speed_mps": Measured(), "roll_deg": (15.0, 1.0)},
                         simulated=synthetic.trajectory)
    assert review.parameters["speed_mps"] == Parameter(24.0, 0.5, "side", "")
    assert review.parameters["roll_deg"] == Parameter(15.0, 1.0, "", "")
    assert isinstance(review.simulated, SimulatedPath)
    np.testing.assert_array_equal(review.simulated.roll, synthetic.trajectory.attitude_heading[:, 0])
    assert review.missing_cameras == {role: "no camera data was given for this throw"
                                      for role in ("back", "side", "ground", "drone")}
    side = synthetic.review.camera("side")
    again = dataclasses.replace(side, review_video="copy.mp4")     # validation is idempotent
    np.testing.assert_array_equal(again.velocity_line, side.velocity_line)
    with pytest.raises(ValueError, match="read-only"):
        review.simulated.position[0, 0] = 1.0


@settings(max_examples=50, deadline=None)
@given(st.lists(st.booleans(), min_size=0, max_size=40))
def test_split_finite_keeps_every_run_of_two_or_more(mask):
    points = np.arange(len(mask) * 2, dtype=float).reshape(-1, 2)
    points[~np.array(mask, dtype=bool)] = np.nan
    strips = recording._split_finite(points)
    kept = np.concatenate(strips) if strips else np.zeros((0, 2))
    runs, run = [], 0
    for good in [*mask, False]:
        if good:
            run += 1
        else:
            if run:
                runs.append(run)
            run = 0
    assert [len(s) for s in strips] == [r for r in runs if r >= 2]
    assert np.all(np.isfinite(kept))


@settings(max_examples=50, deadline=None)
@given(st.floats(1.0, 50.0), st.floats(0.2, 1.0), st.floats(-math.pi, math.pi))
def test_ellipse_outline_lies_on_the_ellipse(major, ratio, angle):
    centre, axes = np.array([10.0, -3.0]), np.array([major, major * ratio])
    outline = recording._ellipse(centre, axes, angle, 24)
    d = outline - centre
    u = d @ np.array([math.cos(angle), math.sin(angle)])
    v = d @ np.array([-math.sin(angle), math.cos(angle)])
    np.testing.assert_allclose((u / axes[0]) ** 2 + (v / axes[1]) ** 2, 1.0, atol=1e-9)
    np.testing.assert_allclose(outline[0], outline[-1])


def test_connect_follows_rerun_conventions():
    assert recording._sinks_for(None, False) == ([], None)
    assert recording._sinks_for(False, False) == ([], None)
    for default in (True, ""):
        sinks, url = recording._sinks_for(default, False)
        assert len(sinks) == 1 and url is None
    sinks, _ = recording._sinks_for("rerun+http://127.0.0.1:9877/proxy", False)
    assert len(sinks) == 1


def test_from_track_with_angles_not_per_frame_keeps_detections_and_says_so(throw, caplog):
    class Track:
        frames = np.arange(4)
        pts = np.arange(4) / 240.0
        centre = np.full((4, 2), 50.0)
        axes = np.full((4, 2), 5.0)
        angle = np.float64(0.3)                  # one angle, not one per frame
        found = np.ones(4, bool)
        release_time, release_frame, status = 1.0 / 240.0, 1, "ok"
        overlays = {"velocity_line": np.array([[0.0, 0.0], [1.0, 1.0]])}

    camera = CameraReview.from_track("ground", Track(), video="ground.mp4")
    assert "ellipse angles not given per frame" in camera.status
    assert np.isnan(camera.angle).all() and camera.angle.shape == (4,)
    np.testing.assert_array_equal(camera.centre, Track.centre)
    assert camera.release_frame == 1
    assert any("not one per frame" in r.getMessage() for r in caplog.records)


def test_unknown_release_is_said_on_the_view(tmp_path):
    synthetic = synthetic_review(tmp_path / "videos", throw="07", **SMALL)
    side = synthetic.review.camera("side")
    unknown = CameraReview(role="side", camera=side.camera, video=side.video,
                           status="inconsistent with the other cameras")
    out = recording.write_throw_recording(ThrowReview(throw="07", cameras=[unknown]), tmp_path / "07.rrd")
    _, labels = Recording(out.path).column("/world/cameras/side/overlays/note", "Points2D:labels")
    assert labels[0][0] == "release UNKNOWN: shown from the first frame — inconsistent with the other cameras"


def test_release_marker_on_the_frame_nearest_the_release_when_the_given_frame_is_not(throw, tmp_path):
    synthetic, out, _ = throw
    side = synthetic.review.camera("side")
    off = dataclasses.replace(side, release_frame=side.release_frame + 3,
                              review_video=out.path.parent / "review" / "01_side_review.mp4")
    result = recording.write_throw_recording(ThrowReview(throw="08", cameras=[off]), tmp_path / "08.rrd")
    rec = Recording(result.path)
    times, _ = rec.column("/world/cameras/side/overlays/release", "Boxes2D:half_sizes")
    assert -0.5 / SMALL["near_fps"] - 1e-9 < times[0] <= 0.0
    _, labels = rec.column("/world/cameras/side/overlays/release/label", "Points2D:labels")
    # the frame nearest the release time (the source's own index) gets the marker
    assert labels[0][0].startswith(f"RELEASE frame {side.release_frame} @ ")
    assert f"given frame {side.release_frame + 3} is +" in labels[0][0]
    assert "the given release frame is +" in rec.text("/world/cameras/side/status")


def test_a_throw_without_simulation_says_why_in_place_of_the_plots(throw, tmp_path):
    synthetic, out, _ = throw
    side = dataclasses.replace(synthetic.review.camera("side"),
                               review_video=out.path.parent / "review" / "01_side_review.mp4")
    review = ThrowReview(throw="09", cameras=[side], status="partial", message="spin not measured")
    result = recording.write_throw_recording(review, tmp_path / "09.rrd")
    rec = Recording(result.path)
    assert "Throw 09 (partial): spin not measured" in rec.text("/info/simulation")
    assert "/plots/speed" not in rec.entities and "/world/simulated/disc" not in rec.entities
    blueprint = _blueprint_strings(result.path)
    assert "not simulated" in blueprint and "disc close-up" not in blueprint


def test_each_view_names_the_colours_it_draws(throw):
    _, _, rec = throw
    expected = {"side": "velocity cyan", "back": "roll magenta", "ground": "plate orange",
                "drone": "tracked path red"}
    for role, item in expected.items():
        _, labels = rec.column(f"/world/cameras/{role}/overlays/legend", "Points2D:labels")
        legend = labels[0][0]
        assert item in legend and "disc green" in legend and "release yellow" in legend, role
        assert all(len(line.split(" · ")) <= 4 for line in legend.splitlines())
    _, shown = rec.column("/world/cameras/side/overlays/velocity_line", "LineStrips2D:show_labels")
    assert shown[0] == [False]
