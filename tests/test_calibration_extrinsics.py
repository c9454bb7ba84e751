"""Near-camera poses from a board on the ground and from surveyed scene points."""

import numpy as np

from calibration import Camera
from calibration.board import Board
from calibration.extrinsics import extrinsics_from_board, extrinsics_from_points, orientation_error_deg
from calibration import synthetic as syn

K = np.array([[800.0, 0.0, 482.0], [0.0, 803.0, 268.0], [0.0, 0.0, 1.0]])
DIST = [-0.25, 0.08, 0.001, -0.0005, -0.01]
BOARD = Board("charuco", 9, 6, 0.1, 0.075, "5X5_100")


def test_board_on_the_ground_gives_the_pose(tmp_path):
    rng = np.random.default_rng(21)
    truth = Camera.look_at("side", "side", (960, 540), K, DIST, False, position=(0.6, -2.0, 1.5), target=(0.45, 0.3, 0.0))
    # board turned by 90 deg about z and moved: exercises the board -> field transform
    origin, rotation = (0.6, -0.2, 0.0), (0.0, 0.0, 90.0)
    pose = syn.board_pose_in_field(truth, origin, rotation)
    path = tmp_path / "side_extrinsics.mp4"
    syn.render_board_video(truth, BOARD, [pose] * 8, path, rng=rng, crf=18)
    intrinsics = truth.with_pose(np.zeros(3), np.zeros(3))
    result = extrinsics_from_board(intrinsics, path, BOARD, origin, rotation)
    assert result.ok, result.reason
    assert np.linalg.norm(np.array(result.position) - truth.center) < 0.01
    assert orientation_error_deg(result.camera, truth) < 0.2
    assert result.rms_px < 0.5 and result.frames_used == 8
    # the wrong board pose puts the camera elsewhere (the test can fail)
    wrong = extrinsics_from_board(intrinsics, path, BOARD, origin, (0.0, 0.0, 0.0))
    assert np.linalg.norm(np.array(wrong.position) - truth.center) > 0.5


def test_board_missing_is_a_failure_value():
    truth = Camera.look_at("side", "side", (960, 540), K, DIST, False, position=(0.6, -2.0, 1.5), target=(0.45, 0.3, 0.0))
    frames = [np.full((540, 960), 100, np.uint8)] * 3
    result = extrinsics_from_board(truth, frames, BOARD, (0, 0, 0))
    assert not result.ok and "board never found" in result.reason


def test_scene_points():
    rng = np.random.default_rng(2)
    truth = Camera.look_at("back", "back", (960, 540), K, DIST, False, position=(-4.0, 0.3, 1.7), target=(3.0, 0.0, 1.0))
    field = np.array([[2.0, -2.0, 0.0], [2.0, 2.0, 0.0], [6.0, 1.5, 0.0], [5.0, -1.0, 2.0], [3.0, 0.0, 1.2], [8.0, -3.0, 0.5]])
    pixels = truth.project(field) + rng.normal(0, 0.3, (6, 2))
    result = extrinsics_from_points(truth.with_pose(np.zeros(3), np.zeros(3)), field, pixels)
    assert result.ok and result.points_used == 6
    assert np.linalg.norm(np.array(result.position) - truth.center) < 0.05
    assert result.rms_px < 1.0
    too_few = extrinsics_from_points(truth, field[:2], pixels[:2])
    assert not too_few.ok and "at least 3" in too_few.reason
