"""Intrinsics from rendered board footage (small frames; full size in benchmarks/bench_calibration.py)."""

import numpy as np
import pytest

from scipy.spatial.transform import Rotation

from calibration import Camera, rodrigues
from calibration.board import Board
from calibration.intrinsics import calibrate_intrinsics
from calibration import synthetic as syn

K = np.array([[560.0, 0.0, 322.0], [0.0, 563.0, 238.0], [0.0, 0.0, 1.0]])
BOARD = Board("charuco", 9, 6, 0.04, 0.03, "5X5_100")


def true_camera(fisheye: bool) -> Camera:
    dist = [0.08, -0.03, 0.01, -0.002] if fisheye else [-0.25, 0.08, 0.001, -0.0005, -0.01]
    return Camera("back", "back", (640, 480), K, dist, fisheye)


@pytest.mark.parametrize("fisheye", [False, True])
def test_intrinsics_from_h264_board_video(tmp_path, fisheye):
    rng = np.random.default_rng(11)
    camera = true_camera(fisheye)
    poses = syn.random_board_poses(camera, BOARD, 30, rng)
    path = tmp_path / "board.mp4"
    syn.render_board_video(camera, BOARD, syn.hold_poses(poses, 2), path, rng=rng, noise=2.0, blur=0.7, crf=20)
    result = calibrate_intrinsics(path, BOARD, name="back", role="back", lens="fisheye" if fisheye else "standard")
    assert result.ok, result.reason
    got = result.camera.K[[0, 1, 0, 1], [0, 1, 2, 2]]
    want = K[[0, 1, 0, 1], [0, 1, 2, 2]]
    np.testing.assert_array_less(np.abs(got / want - 1.0), 0.005)
    assert result.rms_px <= 0.3
    assert len(result.per_view_errors) == result.views_used >= 20
    # the lens shape over the whole image: projections agree up to the shift a principal-point
    # error trades against a tiny rotation of the camera
    pts = camera.intersect_plane(rng.uniform([60, 50], [580, 430], size=(200, 2)), (0, 0, 2.0), (0, 0, 1))
    difference = result.camera.project(pts) - camera.project(pts)
    assert np.max(np.linalg.norm(difference - difference.mean(axis=0), axis=1)) < 0.5


def test_no_board_fails_in_words(tmp_path):
    rng = np.random.default_rng(3)
    frames = [np.clip(rng.normal(110, 20, size=(240, 320)), 0, 255).astype(np.uint8) for _ in range(10)]
    path = tmp_path / "empty.mp4"
    syn.write_video(frames, path)
    result = calibrate_intrinsics(path, BOARD)
    assert not result.ok
    assert "board never found" in result.reason and "10 frames" in result.reason
    assert result.camera is None


def test_corrupt_file_fails_in_words(tmp_path):
    path = tmp_path / "broken.mp4"
    path.write_bytes(b"\x00\x00\x00\x18ftypmp42" + bytes(range(256)) * 8)
    result = calibrate_intrinsics(path, BOARD)
    assert not result.ok
    assert "cannot read the footage" in result.reason and "broken.mp4" in result.reason


def test_too_few_views_and_uncovered_corners(tmp_path):
    rng = np.random.default_rng(5)
    camera = true_camera(False)
    poses = syn.random_board_poses(camera, BOARD, 3, rng)
    frames = list(syn.render_board_frames(camera, BOARD, poses, rng=rng))
    result = calibrate_intrinsics(frames, BOARD, min_views=8)
    assert not result.ok and "too few views" in result.reason and "3" in result.reason
    # board only near the image centre: calibrates, but warns that corners are not covered
    centre = []
    for _ in range(10):
        tilt = Rotation.from_rotvec(np.append(rng.uniform(0.15, 0.45, 2) * rng.choice([-1, 1], 2), 0.0))
        R = (tilt * Rotation.from_matrix(np.diag([1.0, -1.0, -1.0]))).as_matrix()
        t = np.array([0.0, 0.0, 1.0]) - R @ [BOARD.width / 2, BOARD.height / 2, 0.0]
        centre.append(syn.BoardPose(rodrigues(R), t))
    frames = list(syn.render_board_frames(camera, BOARD, centre, rng=rng))
    result = calibrate_intrinsics(frames, BOARD, min_views=6)
    assert result.ok, result.reason
    assert any("do not cover the image corners" in w for w in result.warnings)


def test_blurred_video_is_reported():
    rng = np.random.default_rng(8)
    camera = true_camera(False)
    poses = syn.random_board_poses(camera, BOARD, 6, rng)
    frames = list(syn.render_board_frames(camera, BOARD, poses, rng=rng, blur=6.0, noise=1.0))
    result = calibrate_intrinsics(frames, BOARD)
    assert not result.ok
    assert "blurred" in result.reason
