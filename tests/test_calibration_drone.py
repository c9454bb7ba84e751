"""Drone: cone detection, GCP homography, registration of a drifting clip, parallax."""

import numpy as np
import pytest

from calibration import Camera
from calibration.drone import DroneGroundMap, GroundControlPoint, detect_cones, drone_ground_map, ground_homography
from calibration import synthetic as syn

W, H, FX, ALT = 960, 540, 800.0, 40.0
K = np.array([[FX, 0.0, W / 2 + 3], [0.0, FX, H / 2 - 2], [0.0, 0.0, 1.0]])


def scene(rng):
    camera = Camera.look_at("drone", "drone", (W, H), K, [-0.05, 0.01, 0.0, 0.0, 0.0], False, (30, 0, ALT), (30, 0, 0), up=(1, 0, 0))
    half_x, half_y = H / FX * ALT / 2, W / FX * ALT / 2  # image up is field +x
    spots = [(x, y) for x in (30 - 0.8 * half_x, 30, 30 + 0.8 * half_x) for y in (-0.8 * half_y, 0.8 * half_y)]
    spots.append((30 + 0.4 * half_x, 0.3 * half_y))  # breaks the layout's symmetry
    cones = [syn.Cone(f"c{i}", x, y, radius=0.3) for i, (x, y) in enumerate(spots)]
    ground = syn.make_ground_scene(cones, (30 - 2 * half_y, -2 * half_y, 4 * half_y), rng, meters_per_px=0.04)
    return camera, cones, ground


def test_cone_detector_finds_cones_subpixel():
    rng = np.random.default_rng(1)
    camera, cones, ground = scene(rng)
    image = syn.render_ground_frame(camera, ground, rng=rng)
    found = detect_cones(image)
    truth = camera.project(np.array([[c.x, c.y, 0.0] for c in cones]))
    assert len(found) == len(cones)
    distance = np.linalg.norm(found[:, None] - truth[None], axis=2).min(axis=0)
    assert distance.max() < 0.3


def test_homography_needs_four_points():
    with pytest.raises(ValueError, match="at least 4"):
        ground_homography(np.zeros((3, 2)), np.zeros((3, 2)))


@pytest.mark.slow
def test_drifting_drone_maps_every_frame_to_the_ground(tmp_path):
    rng = np.random.default_rng(7)
    camera, cones, ground = scene(rng)
    poses = syn.drifting_drone_cameras(camera, 60, 30.0, rng, drift_mps=1.0, yaw_dps=3.0)
    path = tmp_path / "drone.mp4"
    syn.write_video(syn.render_drone_frames(poses, ground, rng=rng), path, fps=30.0, crf=20)
    gcps = [GroundControlPoint(c.name, c.x, c.y) for c in cones]
    result = drone_ground_map(path, gcps, camera=camera.with_pose(np.zeros(3), np.zeros(3)), height=ALT)
    assert result.ok, result.reason
    assert result.ground_map.frame_count == 60 and result.registration.registered.all()
    pixels = np.stack(np.meshgrid(np.linspace(10, W - 10, 7), np.linspace(10, H - 10, 5)), -1).reshape(-1, 2)
    for k in (0, 29, 59):
        for h in (0.0, 1.5):
            truth = poses[k].intersect_plane(pixels, (0, 0, h), (0, 0, 1))[:, :2]
            error = np.linalg.norm(result.ground_map.pixel_to_field(k, pixels, height=h) - truth, axis=1)
            assert error.max() < 0.05, (k, h, error.max())  # 5 cm at 5 cm/px ground sampling
        back = result.ground_map.field_to_pixel(k, np.column_stack([truth, np.full(len(truth), 1.5)]))
        np.testing.assert_allclose(back, pixels, atol=1.0)
    assert np.linalg.norm(result.camera.center - camera.center) < 0.2
    # without a height (or camera) there is no parallax model
    with pytest.raises(ValueError, match="height"):
        DroneGroundMap.from_registration(result.ground_h, result.registration)


def test_toml_pixels_are_the_fallback_and_too_few_fail():
    rng = np.random.default_rng(3)
    camera, cones, ground = scene(rng)
    frame = syn.render_ground_frame(camera, ground, rng=rng)
    pixels = camera.project(np.array([[c.x, c.y, 0.0] for c in cones]))
    gcps = [GroundControlPoint(c.name, c.x, c.y, tuple(p)) for c, p in zip(cones, pixels)]
    result = drone_ground_map([frame], gcps, camera=camera.with_pose(np.zeros(3), np.zeros(3)), detect=False, register=False)
    assert result.ok and result.gcp_rms_m < 1e-6
    result = drone_ground_map([frame], gcps[:3], camera=camera, register=False)
    assert not result.ok and "at least 4" in result.reason
