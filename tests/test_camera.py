"""Camera model: projection, undistortion, rays and planes against synthetic ground truth."""

import numpy as np
import pytest

from calibration import Camera

K = np.array([[800.0, 0.0, 330.0], [0.0, 805.0, 235.0], [0.0, 0.0, 1.0]])


def make_camera(fisheye: bool) -> Camera:
    dist = np.array([0.05, -0.02, 0.003, -0.001]) if fisheye else np.array([-0.28, 0.09, 0.001, -0.0005, -0.012])
    return Camera.look_at("side", "side", (640, 480), K, dist, fisheye, position=(1.0, -8.0, 1.4), target=(2.0, 0.0, 1.2))


@pytest.mark.parametrize("fisheye", [False, True])
def test_project_then_rays_hit_the_points(fisheye):
    rng = np.random.default_rng(1)
    cam = make_camera(fisheye)
    pixels = rng.uniform([5, 5], [635, 475], size=(200, 2))
    # the vertical plane y = 1 faces the camera at y = -8, so every pixel meets it
    wall = cam.intersect_plane(pixels, (0, 1.0, 0), (0, 1, 0))
    assert np.all(np.isfinite(wall))
    np.testing.assert_allclose(wall[:, 1], 1.0, atol=1e-9)
    np.testing.assert_allclose(cam.project(wall), pixels, atol=1e-6)
    origin, directions = cam.rays(pixels)
    np.testing.assert_allclose(origin, (1.0, -8.0, 1.4), atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(directions, axis=1), 1.0)


@pytest.mark.parametrize("fisheye", [False, True])
def test_undistort_pixels_matches_pinhole(fisheye):
    rng = np.random.default_rng(2)
    cam = make_camera(fisheye)
    points = cam.intersect_plane(rng.uniform([0, 0], [640, 480], size=(100, 2)), (0, 1.0, 0), (0, 1, 0))
    ideal = cam.projection_matrix @ np.hstack([points, np.ones((100, 1))]).T
    ideal = (ideal[:2] / ideal[2]).T
    np.testing.assert_allclose(cam.undistort_pixels(cam.project(points)), ideal, atol=1e-6)


def test_look_at_centre_and_axes():
    cam = make_camera(False)
    np.testing.assert_allclose(cam.center, (1.0, -8.0, 1.4), atol=1e-12)
    # the target projects to the principal point of the ideal pinhole
    centre = cam.undistort_pixels(cam.project([[2.0, 0.0, 1.2]]))
    np.testing.assert_allclose(centre[0], K[:2, 2], atol=1e-6)
    # a point higher than the target is above it in the image (smaller v)
    assert cam.project([[2.0, 0.0, 2.2]])[0, 1] < cam.project([[2.0, 0.0, 1.2]])[0, 1]
    np.testing.assert_allclose(cam.R @ cam.R.T, np.eye(3), atol=1e-12)


def test_points_behind_camera_are_nan_and_plane_behind_is_nan():
    cam = make_camera(False)
    assert np.all(np.isnan(cam.project([[1.0, -20.0, 1.4]])))
    # the top row looks above the horizon: it meets the ground plane only behind the camera
    sky = cam.intersect_plane([[320.0, 5.0]], (0, 0, 0), (0, 0, 1))
    assert np.all(np.isnan(sky))
    ground = cam.intersect_plane([[320.0, 475.0]], (0, 0, 0), (0, 0, 1))
    assert np.all(np.isfinite(ground))


def test_validation_messages():
    with pytest.raises(ValueError, match="role"):
        Camera("a", "top", (10, 10), K)
    with pytest.raises(ValueError, match="fisheye"):
        Camera("a", "side", (10, 10), K, dist=np.zeros(5), fisheye=True)
    with pytest.raises(ValueError, match=r"shape \(N, 3\)"):
        make_camera(False).project(np.zeros((4, 2)))
    with pytest.raises(ValueError, match="parallel"):
        Camera.look_at("d", "drone", (10, 10), K, np.zeros(5), False, (0, 0, 100), (0, 0, 0))


from hypothesis import given, settings, strategies as st  # noqa: E402


@settings(max_examples=40, deadline=None)
@given(
    position=st.tuples(st.floats(-10, 10), st.floats(-10, -2), st.floats(0.2, 5)),
    k1=st.floats(-0.3, 0.1),
    fisheye=st.booleans(),
    u=st.floats(10, 630),
    v=st.floats(10, 470),
)
def test_pixel_ray_plane_project_round_trip(position, k1, fisheye, u, v):
    dist = [k1 / 3, 0.0, 0.0, 0.0] if fisheye else [k1, 0.0, 0.0, 0.0, 0.0]
    cam = Camera.look_at("c", "side", (640, 480), K, dist, fisheye, position=position, target=(0.0, 0.0, 1.0))
    wall = cam.intersect_plane([[u, v]], (0, 1.0, 0), (0, 1, 0))
    if np.all(np.isfinite(wall)):
        np.testing.assert_allclose(cam.project(wall), [[u, v]], atol=1e-5)
