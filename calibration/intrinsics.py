"""Intrinsics from footage of a board moved in front of the camera.

Pipeline: scan up to ``max_candidates`` frames evenly through the footage, detect the board,
drop blurred frames (variance of the Laplacian over the board, relative to the footage's own
median), pick up to ``max_views`` well-spread views (farthest-point sampling over board position,
size and tilt in the image), calibrate (OpenCV standard or fisheye model), drop outlier corners
and views, calibrate again. Problems come back in words in the result, never as exceptions.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from typing import Any, Sequence

import cv2
import numpy as np

from calibration.board import Board, BoardDetection
from calibration.camera import Camera
from calibration.video import FootageError, footage_info, footage_label, iter_frames

logger = logging.getLogger(__name__)

LENSES = ("standard", "fisheye")
#: ``distortion`` settings: choose the fewest terms that fit (``auto``) or fit them all (``full``)
DISTORTIONS = ("auto", "full")

#: Distortion models tried per lens, fewest terms first: (terms, OpenCV flags fixing the others).
#: Standard: k1 k2 p1 p2 | k1 k2 p1 p2 k3 (the tangential terms stay: without them the principal
#: point moves to absorb a lens's decentring, 1.6 px in the test). Fisheye: k1 k2 | k1 k2 k3 |
#: k1 k2 k3 k4.
DISTORTION_MODELS = {
    "standard": ((4, cv2.CALIB_FIX_K3), (5, 0)),
    "fisheye": ((2, cv2.fisheye.CALIB_FIX_K3 | cv2.fisheye.CALIB_FIX_K4), (3, cv2.fisheye.CALIB_FIX_K4), (4, 0)),
}
#: A model with fewer distortion terms is chosen when its RMS is at most this factor of the full
#: model's: its misfit over the views is then under a seventh of the corner noise
#: (sqrt(1.01^2 - 1) = 0.14), while its higher terms are not left free to bend the lens where no
#: view constrains it (the image corners the board rarely reaches). Terms that are truly zero
#: lower the RMS by about 0.05 % (two of ~4000 residuals); two terms against four on the sample
#: sessions' fisheyes (all their views): 0.001-1.07 %, median 0.09 %.
DISTORTION_RMS_FACTOR = 1.01
CORNER_NAMES = ("top-left", "top-right", "bottom-left", "bottom-right")


@dataclass(frozen=True)
class ViewDetection:
    """A board detection in one frame, with the frame index and the board's sharpness."""

    frame_index: int
    detection: BoardDetection
    sharpness: float


@dataclass(frozen=True)
class IntrinsicsResult:
    """Outcome of an intrinsics calibration.

    Attributes
    ----------
    status : ``"ok"`` or ``"failed"``
    reason : why it failed (empty when ok)
    camera : the calibrated Camera (identity pose), None when failed
    rms_px : RMS reprojection error over all used corners, pixels (NaN when failed)
    per_view_errors : RMS per used view, pixels
    frame_indices : frame index of each used view
    views_used, frames_scanned, frames_with_board : counts
    coverage : fraction of a 10 x 10 grid over the image holding at least one used corner
    distortion_terms : number of distortion coefficients fitted (the others are held at 0);
        0 when failed or when the caller's OpenCV flags set the model
    distortion_rms_px : RMS of each distortion model tried, {terms: pixels} (empty when the
        model was not chosen automatically)
    warnings : things the user should know (uncovered corners, blur, high error)
    """

    status: str
    reason: str = ""
    camera: Camera | None = None
    rms_px: float = float("nan")
    per_view_errors: tuple[float, ...] = ()
    frame_indices: tuple[int, ...] = ()
    views_used: int = 0
    frames_scanned: int = 0
    frames_with_board: int = 0
    coverage: float = 0.0
    warnings: tuple[str, ...] = field(default_factory=tuple)
    distortion_terms: int = 0
    distortion_rms_px: dict[int, float] = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        return self.status == "ok"


def _failed(reason: str, **kwargs: Any) -> IntrinsicsResult:
    logger.info("intrinsics failed: %s", reason)
    return IntrinsicsResult(status="failed", reason=reason, **kwargs)


def sharpness(image: np.ndarray, pixels: np.ndarray | None = None) -> float:
    """Variance of the Laplacian (grey levels^2) of the image smoothed with a 1-pixel Gaussian.

    The smoothing keeps sensor noise from passing for detail: a sharp board scores 50..150, a
    board blurred by 2 pixels ~15, by 3 pixels or more < 7. Over the bounding box of ``pixels``
    (the detected corners) if given.
    """
    if pixels is not None and len(pixels):
        x0, y0 = np.floor(pixels.min(axis=0)).astype(int)
        x1, y1 = np.ceil(pixels.max(axis=0)).astype(int)
        h, w = image.shape[:2]
        image = image[max(y0, 0): min(y1 + 1, h), max(x0, 0): min(x1 + 1, w)]
        if image.size < 16:
            return 0.0
    smooth = cv2.GaussianBlur(image.astype(np.float32), (0, 0), 1.0)
    return float(cv2.Laplacian(smooth, cv2.CV_32F).var())


def detect_views(
    source: Any, board: Board, *, max_candidates: int = 300, min_corners: int = 8
) -> tuple[list[ViewDetection], int, tuple[int, int], list[float]]:
    """Detect the board in up to ``max_candidates`` frames spread evenly over the footage.

    Returns
    -------
    views, frames_scanned, size (width, height), frame_sharpness (whole-frame, per scanned frame)

    Raises
    ------
    FootageError
        When the footage cannot be read.
    """
    info = footage_info(source)
    step = max(1, int(np.ceil(info.frame_count / max_candidates))) if info.frame_count else 1
    views: list[ViewDetection] = []
    frame_sharpness: list[float] = []
    scanned = 0
    size = info.size
    for index, image in iter_frames(source, step=step, gray=True, max_frames=max_candidates):
        scanned += 1
        size = (image.shape[1], image.shape[0])
        detection = board.detect(image, min_corners=min_corners)
        if detection is None:
            if len(frame_sharpness) < 50:
                frame_sharpness.append(sharpness(image))
            continue
        s = sharpness(image, detection.pixels)
        frame_sharpness.append(s)
        views.append(ViewDetection(index, detection, s))
    logger.info("%s: board found in %d of %d scanned frames", info.label, len(views), scanned)
    return views, scanned, size, frame_sharpness


def _view_features(view: ViewDetection, board: Board, size: tuple[int, int]) -> np.ndarray:
    """Board centre, scale and tilt in the image, each roughly in [0, 1]."""
    w, h = size
    pixels = view.detection.pixels
    centre = pixels.mean(axis=0) / np.array([w, h])
    spread = np.sqrt(np.prod(pixels.max(axis=0) - pixels.min(axis=0)) / (w * h))
    tilt = np.zeros(2)
    if view.detection.count >= 4:
        H, _ = cv2.findHomography(view.detection.object_points[:, :2], pixels, 0)
        if H is not None:
            # the perspective row of the board->image homography measures the tilt
            tilt = H[2, :2] / H[2, 2] * max(board.width, board.height)
    return np.array([centre[0], centre[1], spread, np.clip(tilt[0], -1, 1), np.clip(tilt[1], -1, 1)])


def select_views(views: Sequence[ViewDetection], board: Board, size: tuple[int, int], max_views: int) -> list[ViewDetection]:
    """Farthest-point sampling of well-spread views, starting with the one with the most corners."""
    if len(views) <= max_views:
        return list(views)
    features = np.stack([_view_features(v, board, size) for v in views]) * np.array([1.0, 1.0, 1.0, 0.7, 0.7])
    counts = np.array([v.detection.count for v in views], float)
    chosen = [int(np.argmax(counts))]
    distance = np.linalg.norm(features - features[chosen[0]], axis=1)
    while len(chosen) < max_views:
        # prefer views with many corners among the far ones
        score = distance * (0.5 + 0.5 * counts / counts.max())
        score[chosen] = -1
        nxt = int(np.argmax(score))
        chosen.append(nxt)
        distance = np.minimum(distance, np.linalg.norm(features - features[nxt], axis=1))
    return [views[i] for i in sorted(chosen)]


def corner_coverage(pixels: np.ndarray, size: tuple[int, int], corner_fraction: float = 0.2) -> tuple[float, list[str]]:
    """Fraction of a 10 x 10 image grid holding corners, and the image corners left uncovered."""
    w, h = size
    if len(pixels) == 0:
        return 0.0, list(CORNER_NAMES)
    cells = np.unique(np.clip((pixels / np.array([w, h]) * 10).astype(int), 0, 9), axis=0)
    fx, fy = pixels[:, 0] / w, pixels[:, 1] / h
    left, right = fx < corner_fraction, fx > 1 - corner_fraction
    top, bottom = fy < corner_fraction, fy > 1 - corner_fraction
    masks = (top & left, top & right, bottom & left, bottom & right)
    missing = [name for name, mask in zip(CORNER_NAMES, masks) if not np.any(mask)]
    return len(cells) / 100.0, missing


def _calibrate_once(
    views: Sequence[ViewDetection], size: tuple[int, int], lens: str, flags: int
) -> tuple[np.ndarray, np.ndarray, list[np.ndarray], list[np.ndarray]]:
    obj = [v.detection.object_points.astype(np.float64).reshape(-1, 1, 3) for v in views]
    img = [v.detection.pixels.astype(np.float64).reshape(-1, 1, 2) for v in views]
    criteria = (cv2.TERM_CRITERIA_COUNT + cv2.TERM_CRITERIA_EPS, 200, 1e-12)
    if lens == "fisheye":
        K = np.eye(3)
        D = np.zeros((4, 1))
        fisheye_flags = cv2.fisheye.CALIB_RECOMPUTE_EXTRINSIC | cv2.fisheye.CALIB_FIX_SKEW | flags
        _, K, D, rvecs, tvecs = cv2.fisheye.calibrate(obj, img, size, K, D, flags=fisheye_flags, criteria=criteria)
        return K, D.ravel(), [np.ravel(r) for r in rvecs], [np.ravel(t) for t in tvecs]
    obj32 = [o.astype(np.float32) for o in obj]
    img32 = [i.astype(np.float32) for i in img]
    _, K, D, rvecs, tvecs = cv2.calibrateCamera(obj32, img32, size, None, None, flags=flags, criteria=criteria)
    return K, D.ravel(), [np.ravel(r) for r in rvecs], [np.ravel(t) for t in tvecs]


def _residuals(camera: Camera, views: Sequence[ViewDetection], rvecs: list, tvecs: list) -> list[np.ndarray]:
    out = []
    for view, rvec, tvec in zip(views, rvecs, tvecs):
        posed = camera.with_pose(rvec, tvec)
        out.append(posed.reprojection_errors(view.detection.object_points, view.detection.pixels))
    return out


def _fit(views: Sequence[ViewDetection], size: tuple[int, int], lens: str, flags: int,
         **names: str) -> tuple[Camera, list[np.ndarray]]:
    """Calibrate once; the camera and each view's reprojection errors, pixels."""
    K, D, rvecs, tvecs = _calibrate_once(views, size, lens, flags)
    camera = Camera(size=size, K=K, dist=D, fisheye=lens == "fisheye", **names)
    return camera, _residuals(camera, views, rvecs, tvecs)


def _rms(residuals: Sequence[np.ndarray]) -> float:
    return float(np.sqrt(np.mean(np.concatenate(residuals) ** 2)))


def calibrate_views(
    views: Sequence[ViewDetection],
    size: tuple[int, int],
    *,
    name: str = "camera",
    role: str = "side",
    lens: str = "standard",
    model: str = "",
    flags: int = 0,
    min_views: int = 6,
    distortion: str = "auto",
) -> IntrinsicsResult:
    """Calibrate from board detections; drops outlier corners and views and calibrates again.

    Parameters
    ----------
    distortion : ``"auto"`` or ``"full"``
        ``"auto"`` (with ``flags == 0``) fits every model of :data:`DISTORTION_MODELS` to the
        final views and keeps the one with the fewest terms whose RMS is within
        :data:`DISTORTION_RMS_FACTOR` of the full model's. The terms a view set cannot tell
        apart otherwise take whatever values fit the noise, and bend the lens by pixels beyond
        the views (seen here: 8-20 px at a fisheye's image edge, where the disc flies past the
        ground camera). ``"full"``, or any ``flags``, fits the full model (or the flags' one).
    """
    if lens not in LENSES:
        raise ValueError(f"lens: expected one of {LENSES}, got {lens!r}")
    if distortion not in DISTORTIONS:
        raise ValueError(f"distortion: expected one of {DISTORTIONS}, got {distortion!r}")
    views = list(views)
    if len(views) < min_views:
        return _failed(
            f"too few views: the board was usable in {len(views)} frames, at least {min_views} are needed; "
            "film the board for longer, from more positions and tilts",
            views_used=len(views),
        )
    names = dict(name=name, role=role, model=model)
    models = DISTORTION_MODELS[lens]
    terms = models[-1][0]
    tried: dict[int, float] = {}
    try:
        for attempt in range(3):
            camera, residuals = _fit(views, size, lens, flags, **names)
            all_res = np.concatenate(residuals)
            limit = max(0.75, 4.0 * float(np.median(all_res)))
            view_rms = np.array([np.sqrt(np.mean(r**2)) for r in residuals])
            bad_view = view_rms > max(0.5, 3.0 * float(np.median(view_rms)))
            bad_corner = [r > limit for r in residuals]
            if attempt == 2 or (not np.any(bad_view) and not any(np.any(b) for b in bad_corner)):
                break
            kept: list[ViewDetection] = []
            for view, bad, drop in zip(views, bad_corner, bad_view):
                keep = ~bad
                if drop or keep.sum() < 6:
                    continue
                d = view.detection
                kept.append(ViewDetection(view.frame_index, BoardDetection(d.ids[keep], d.pixels[keep], d.object_points[keep]), view.sharpness))
            logger.info("%s: dropped %d views and %d outlier corners, recalibrating", name,
                        len(views) - len(kept), int(sum(b.sum() for b in bad_corner)))
            if len(kept) < min_views:
                break
            views = kept
        if distortion == "auto" and flags == 0:
            # the outliers were judged with the full model; the views are now the same for all
            full_rms = tried[terms] = _rms(residuals)
            for candidate_terms, candidate_flags in models[:-1]:
                try:
                    candidate, candidate_residuals = _fit(views, size, lens, candidate_flags, **names)
                except cv2.error as exc:  # a model that does not converge is not a candidate
                    logger.info("%s: %d distortion terms did not converge (%s)", name, candidate_terms, exc)
                    continue
                tried[candidate_terms] = _rms(candidate_residuals)
                if tried[candidate_terms] <= DISTORTION_RMS_FACTOR * full_rms:
                    camera, residuals, terms = candidate, candidate_residuals, candidate_terms
                    break
            logger.info("%s: %d distortion terms (RMS by terms: %s)", name, terms,
                        ", ".join(f"{t}: {r:.4f} px" for t, r in sorted(tried.items())))
        elif flags:
            terms = 0  # set by the caller's flags; not counted here
        view_rms = np.array([np.sqrt(np.mean(r**2)) for r in residuals])
    except cv2.error as exc:
        return _failed(f"OpenCV calibration did not converge ({lens} lens): {exc.err if hasattr(exc, 'err') else exc}; "
                       "check the lens setting and that views are not all nearly parallel to the image", views_used=len(views))
    K = camera.K
    rms = _rms(residuals)
    pixels = np.concatenate([v.detection.pixels for v in views])
    coverage, missing = corner_coverage(pixels, size)
    warnings = []
    if missing:
        warnings.append(
            f"views do not cover the image corners ({', '.join(missing)}): lens distortion there is extrapolated; "
            "film the board in every corner of the image"
        )
    if rms > 1.0:
        warnings.append(f"high reprojection error {rms:.2f} px: blurred or rolling-shutter frames, or the wrong lens model")
    if not np.all(np.isfinite(K)) or K[0, 0] <= 0:
        return _failed(f"calibration returned an invalid camera matrix {K.tolist()}", views_used=len(views))
    return IntrinsicsResult(
        status="ok", camera=camera, rms_px=rms, per_view_errors=tuple(float(v) for v in view_rms),
        frame_indices=tuple(v.frame_index for v in views), views_used=len(views), coverage=coverage,
        warnings=tuple(warnings), distortion_terms=terms, distortion_rms_px=tried,
    )


def calibrate_intrinsics(
    source: Any,
    board: Board,
    *,
    name: str = "camera",
    role: str = "side",
    lens: str = "standard",
    model: str = "",
    max_views: int = 40,
    min_views: int = 8,
    max_candidates: int = 300,
    flags: int = 0,
    distortion: str = "auto",
) -> IntrinsicsResult:
    """Intrinsics of a camera from a video (or images) of a board moved in front of it.

    Parameters
    ----------
    source : path to a video, an image folder, a glob, a list of image paths or of arrays
    board : the Board that was filmed
    lens : ``"standard"`` or ``"fisheye"``
    max_views : views used in the calibration (well spread, sharp)
    min_views : fewer usable views is a failure
    max_candidates : frames scanned, spread evenly through the footage
    flags : extra OpenCV calibration flags (e.g. ``cv2.CALIB_RATIONAL_MODEL``); they set the
        distortion model, which is then not chosen automatically
    distortion : ``"auto"`` (the fewest distortion terms that fit the views as well as the full
        model, see :func:`calibrate_views`) or ``"full"``

    Returns
    -------
    IntrinsicsResult
        ``status == "failed"`` with a reason for unreadable footage, no board, too few views.
    """
    label = footage_label(source)
    if lens not in LENSES:
        raise ValueError(f"lens: expected one of {LENSES}, got {lens!r}")
    try:
        views, scanned, size, frame_sharpness = detect_views(source, board, max_candidates=max_candidates)
    except FootageError as exc:
        return _failed(f"cannot read the footage: {exc}")
    common = dict(frames_scanned=scanned, frames_with_board=len(views))
    median_sharp = float(np.median(frame_sharpness)) if frame_sharpness else 0.0
    if not views:
        hint = ""
        if median_sharp < 15.0:
            hint = f"; the video looks blurred (sharpness {median_sharp:.1f}, a sharp board gives > 50)"
        return _failed(
            f"board never found in {scanned} frames scanned of {label} (looked for a {board.type} "
            f"{board.squares_x}x{board.squares_y} squares{', dictionary ' + board.dictionary if board.type == 'charuco' else ''}"
            f"){hint}; check the [board] table of session.toml",
            **common,
        )
    sharp = np.array([v.sharpness for v in views])
    keep = sharp >= 0.4 * float(np.median(sharp))
    usable = [v for v, k in zip(views, keep) if k]
    warnings = []
    if np.median(sharp) < 20.0:
        warnings.append(f"the video looks blurred (median sharpness over the board {np.median(sharp):.1f}); "
                        "use a faster shutter and good light")
    if len(usable) < min_views:
        reason = (f"too few views: the board was found in {len(views)} of {scanned} frames scanned, "
                  f"{len(usable)} sharp enough; at least {min_views} are needed")
        if len(usable) < len(views):
            reason += f" ({len(views) - len(usable)} frames too blurred)"
        return _failed(reason, **common)
    chosen = select_views(usable, board, size, max_views)
    result = calibrate_views(chosen, size, name=name, role=role, lens=lens, model=model, flags=flags, min_views=min_views,
                             distortion=distortion)
    return IntrinsicsResult(**{**result.__dict__, **common, "warnings": tuple(warnings) + result.warnings})
