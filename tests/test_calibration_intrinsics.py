"""Intrinsics from rendered board footage (small frames; full size in benchmarks/bench_calibration.py)."""

import numpy as np
import pytest

from scipy.spatial.transform import Rotation

from calibration import Camera, rodrigues
from calibration.board import Board
from calibration.intrinsics import DISTORTION_RMS_FACTOR, calibrate_intrinsics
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


def _views_from_poses(camera: Camera, board: Board, poses, rng, noise_px: float, region: float):
    """Board detections of ``poses``: projected corners plus noise, kept only where every corner
    lies in the central ``region`` fraction of the image (a board never filmed near the edges)."""
    from calibration.board import BoardDetection
    from calibration.intrinsics import ViewDetection

    w, h = camera.size
    lo = np.array([w, h]) * (1 - region) / 2
    hi = np.array([w, h]) - lo
    views = []
    for index, pose in enumerate(poses):
        posed = camera.with_pose(pose.rvec, pose.tvec)
        pixels = posed.project(BOARD.corners)
        if np.any(pixels < lo) or np.any(pixels > hi):
            continue
        pixels = pixels + rng.normal(0.0, noise_px, pixels.shape)
        ids = np.arange(len(BOARD.corners))
        views.append(ViewDetection(index, BoardDetection(ids, pixels, BOARD.corners.copy()), 100.0))
    return views


def _edge_error(calibrated: Camera, camera: Camera, rng) -> float:
    """Largest disagreement, pixels, over rays through the outer band of the image (beyond the
    views), after removing the constant shift a pose absorbs."""
    w, h = camera.size
    border = np.concatenate([rng.uniform([0, 0], [w, 0.1 * h], (100, 2)), rng.uniform([0, 0.9 * h], [w, h], (100, 2)),
                             rng.uniform([0, 0], [0.1 * w, h], (100, 2)), rng.uniform([0.9 * w, 0], [w, h], (100, 2))])
    points = camera.intersect_plane(border, (0, 0, 2.0), (0, 0, 1))
    difference = calibrated.project(points) - camera.project(points)
    return float(np.max(np.linalg.norm(difference - difference.mean(axis=0), axis=1)))


def test_fewest_distortion_terms_that_fit_extrapolate_to_the_image_edge():
    """Views only in the middle of a fisheye's image: the full four-term model fits them no
    better than two terms, and its free higher terms bend the lens beyond them."""
    from calibration.intrinsics import calibrate_views

    rng = np.random.default_rng(5)
    camera = Camera("ground", "ground", (960, 540), [[470.0, 0, 481.0], [0, 470.0, 268.0], [0, 0, 1]],
                    [0.048, -0.011, 0.004, -0.0008], True)
    poses = syn.random_board_poses(camera, BOARD, 400, rng, fill=(0.25, 0.4))
    views = _views_from_poses(camera, BOARD, poses, rng, noise_px=0.2, region=0.7)[:40]
    assert len(views) >= 20
    auto = calibrate_views(views, camera.size, lens="fisheye")
    full = calibrate_views(views, camera.size, lens="fisheye", distortion="full")
    assert auto.ok and full.ok
    assert auto.distortion_terms < 4 and full.distortion_terms == 4
    assert set(auto.distortion_rms_px) >= {auto.distortion_terms, 4}
    assert auto.rms_px <= DISTORTION_RMS_FACTOR * full.rms_px
    edge_auto, edge_full = _edge_error(auto.camera, camera, rng), _edge_error(full.camera, camera, rng)
    assert edge_auto < 1.0
    assert edge_auto < edge_full


def test_a_lens_that_needs_every_distortion_term_keeps_them():
    """A wide standard lens seen over the whole image: without k3 the fit misses the views."""
    from calibration.intrinsics import calibrate_views

    rng = np.random.default_rng(8)
    wide = np.array([[350.0, 0.0, 322.0], [0.0, 350.0, 238.0], [0.0, 0.0, 1.0]])
    camera = Camera("side", "side", (640, 480), wide, [-0.30, 0.12, 0.002, -0.0015, -0.05], False)
    poses = syn.random_board_poses(camera, BOARD, 40, rng)
    views = _views_from_poses(camera, BOARD, poses, rng, noise_px=0.2, region=1.0)
    result = calibrate_views(views, camera.size, lens="standard")
    assert result.ok
    assert result.distortion_terms == 5
    assert result.distortion_rms_px[4] > DISTORTION_RMS_FACTOR * result.distortion_rms_px[5]


def test_distortion_option_is_validated():
    from calibration.intrinsics import calibrate_views

    with pytest.raises(ValueError, match="distortion: expected one of"):
        calibrate_views([], (640, 480), distortion="some")
