"""Pose of a calibrated camera in the field frame: from a board at a known field pose, or from
surveyed scene points.

Board pose convention (session.toml ``board_origin``, ``board_rotation_deg``): the board frame
(see :mod:`calibration.board`) maps to the field as ``X_field = R @ X_board + origin`` with
``R = Rz(c) @ Ry(b) @ Rx(a)`` for ``board_rotation_deg = [a, b, c]``.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from typing import Any, Sequence

import cv2
import numpy as np
from scipy.spatial.transform import Rotation

from calibration.board import Board, BoardDetection
from calibration.camera import Camera, rodrigues
from calibration.video import FootageError, footage_label, iter_frames

logger = logging.getLogger(__name__)


@dataclass(frozen=True)
class ExtrinsicsResult:
    """Outcome of an extrinsic calibration.

    Attributes
    ----------
    status : ``"ok"`` or ``"failed"``
    reason : why it failed
    camera : the input camera with its field pose, None when failed
    rms_px : RMS reprojection error of the points used, pixels
    points_used : corners (board) or scene points used
    frames_used : frames averaged (board)
    position : (3,) camera centre in the field frame, m
    warnings : e.g. only three scene points (pose ambiguity)
    """

    status: str
    reason: str = ""
    camera: Camera | None = None
    rms_px: float = float("nan")
    points_used: int = 0
    frames_used: int = 0
    position: tuple[float, float, float] | None = None
    warnings: tuple[str, ...] = field(default_factory=tuple)

    @property
    def ok(self) -> bool:
        return self.status == "ok"


def board_to_field(origin: Any, rotation_deg: Any) -> tuple[np.ndarray, np.ndarray]:
    """``(R, origin)`` with ``X_field = R @ X_board + origin``; rotation_deg = [a, b, c] -> Rz(c) Ry(b) Rx(a)."""
    origin = np.asarray(origin, dtype=np.float64).reshape(3)
    rotation = np.asarray(rotation_deg, dtype=np.float64).reshape(3)
    return Rotation.from_euler("xyz", rotation, degrees=True).as_matrix(), origin


def _solve_pose(camera: Camera, object_points: np.ndarray, pixels: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Camera pose from 3D points (N, 3) and distorted pixels (N, 2): SQPnP then Levenberg-Marquardt."""
    normalized = camera.normalized(pixels).reshape(-1, 1, 2)
    obj = np.asarray(object_points, np.float64).reshape(-1, 1, 3)
    eye, zero = np.eye(3), np.zeros(4)
    candidates = []
    if len(obj) >= 4 and np.ptp(obj[:, 0, 2]) < 1e-9:
        # planar points: IPPE gives both mirror solutions, keep the better one after refinement
        ok, rvecs, tvecs, _ = cv2.solvePnPGeneric(obj, normalized, eye, zero, flags=cv2.SOLVEPNP_IPPE)
        if ok:
            candidates += list(zip(rvecs, tvecs))
    ok, rvec, tvec = cv2.solvePnP(obj, normalized, eye, zero, flags=cv2.SOLVEPNP_SQPNP)
    if ok:
        candidates.append((rvec, tvec))
    if not candidates:
        raise cv2.error("solvePnP found no pose")
    best = None
    for rvec, tvec in candidates:
        rvec, tvec = cv2.solvePnPRefineLM(obj, normalized, eye, zero, rvec.copy(), tvec.copy(),
                                          criteria=(cv2.TERM_CRITERIA_COUNT + cv2.TERM_CRITERIA_EPS, 100, 1e-14))
        posed = camera.with_pose(rvec.ravel(), tvec.ravel())
        err = posed.reprojection_errors(object_points, pixels)
        if not np.all(np.isfinite(err)):
            continue
        rms = float(np.sqrt(np.mean(err**2)))
        if best is None or rms < best[0]:
            best = (rms, rvec.ravel(), tvec.ravel())
    if best is None:
        raise cv2.error("solvePnP: every pose puts points behind the camera")
    return best[1], best[2]


def extrinsics_from_points(camera: Camera, field_points: Any, pixels: Any) -> ExtrinsicsResult:
    """Camera pose from surveyed scene points.

    Parameters
    ----------
    camera : calibrated intrinsics (its pose is ignored)
    field_points : (N, 3) field m, N >= 3
    pixels : (N, 2) pixel positions of the points in the camera's image (distorted)
    """
    field_points = np.asarray(field_points, dtype=np.float64)
    pixels = np.asarray(pixels, dtype=np.float64)
    if field_points.ndim != 2 or field_points.shape[1] != 3:
        raise ValueError(f"field_points: expected shape (N, 3), got {field_points.shape}")
    if pixels.shape != (field_points.shape[0], 2):
        raise ValueError(f"pixels: expected shape ({field_points.shape[0]}, 2), got {pixels.shape}")
    n = field_points.shape[0]
    if n < 3:
        return ExtrinsicsResult("failed", reason=f"{n} scene points given, at least 3 are needed (4 or more recommended)")
    warnings = []
    if n == 3:
        warnings.append("only 3 scene points: the pose may be one of up to four P3P solutions; add a fourth point")
    try:
        rvec, tvec = _solve_pose(camera, field_points, pixels)
    except cv2.error as exc:
        return ExtrinsicsResult("failed", reason=f"no camera pose fits the scene points ({exc})", points_used=n)
    posed = camera.with_pose(rvec, tvec)
    err = posed.reprojection_errors(field_points, pixels)
    rms = float(np.sqrt(np.mean(err**2)))
    if rms > 3.0:
        warnings.append(f"high reprojection error {rms:.1f} px: check the surveyed coordinates and pixel positions")
    return ExtrinsicsResult("ok", camera=posed, rms_px=rms, points_used=n, frames_used=1,
                            position=tuple(float(v) for v in posed.center), warnings=tuple(warnings))


def extrinsics_from_board(
    camera: Camera,
    source: Any,
    board: Board,
    board_origin: Any,
    board_rotation_deg: Any = (0.0, 0.0, 0.0),
    *,
    max_frames: int = 60,
    min_corners: int = 8,
) -> ExtrinsicsResult:
    """Camera pose from footage (or images) of a board lying at a known field pose.

    The camera must be still; every frame with the board contributes its corners (averaging the
    image noise), and the pose is solved once from all of them.

    Parameters
    ----------
    camera : calibrated intrinsics (its pose is ignored)
    source : video path, image(s) or arrays
    board_origin : (3,) field m of the board frame's origin
    board_rotation_deg : (3,) degrees, see the module docstring
    """
    label = footage_label(source)
    R_fb, origin = board_to_field(board_origin, board_rotation_deg)
    detections: list[BoardDetection] = []
    try:
        for _, image in iter_frames(source, gray=True, max_frames=max_frames):
            if (image.shape[1], image.shape[0]) != camera.size:
                return ExtrinsicsResult("failed", reason=(
                    f"{label}: frame size {image.shape[1]}x{image.shape[0]} differs from the intrinsics' {camera.size[0]}x{camera.size[1]}"))
            detection = board.detect(image, min_corners=min_corners)
            if detection is not None:
                detections.append(detection)
    except FootageError as exc:
        return ExtrinsicsResult("failed", reason=f"cannot read the extrinsics footage: {exc}")
    if not detections:
        return ExtrinsicsResult("failed", reason=f"board never found in the extrinsics footage {label}")
    # average each corner over frames: the camera and the board do not move
    ids = np.unique(np.concatenate([d.ids for d in detections]))
    sums = np.zeros((board.corners.shape[0], 2))
    counts = np.zeros(board.corners.shape[0])
    for d in detections:
        sums[d.ids] += d.pixels
        counts[d.ids] += 1
    ids = ids[counts[ids] >= max(1, 0.5 * len(detections))]
    pixels = sums[ids] / counts[ids, None]
    field_points = board.corners[ids] @ R_fb.T + origin
    try:
        rvec, tvec = _solve_pose(camera, field_points, pixels)
        # corner refinement sometimes snaps to a marker corner next to a foreshortened chessboard
        # corner: drop those outliers and solve again
        for _ in range(2):
            err = camera.with_pose(rvec, tvec).reprojection_errors(field_points, pixels)
            keep = err <= max(0.5, 3.0 * float(np.median(err)))
            if keep.all() or keep.sum() < max(6, keep.size // 2):
                break
            field_points, pixels, ids = field_points[keep], pixels[keep], ids[keep]
            rvec, tvec = _solve_pose(camera, field_points, pixels)
    except cv2.error as exc:
        return ExtrinsicsResult("failed", reason=f"no camera pose fits the board corners ({exc})")
    posed = camera.with_pose(rvec, tvec)
    err = posed.reprojection_errors(field_points, pixels)
    rms = float(np.sqrt(np.mean(err**2)))
    warnings = []
    if rms > 1.0:
        warnings.append(f"high reprojection error {rms:.2f} px: did the camera or the board move?")
    return ExtrinsicsResult("ok", camera=posed, rms_px=rms, points_used=int(ids.size), frames_used=len(detections),
                            position=tuple(float(v) for v in posed.center), warnings=tuple(warnings))


def orientation_error_deg(camera: Camera, reference: Camera) -> float:
    """Angle of the rotation between two cameras' orientations, degrees."""
    delta = camera.R @ reference.R.T
    return float(np.rad2deg(np.linalg.norm(rodrigues(delta))))
