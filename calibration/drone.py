"""Drone ground mapping: ground control points, frame registration and parallax.

Model: frame 0 of a drone clip sees the ground plane through a homography ``G`` (ideal frame-0
pixel -> field (x, y), from >= 4 ground control points). Every frame k is registered to frame 0
with a homography ``H_k`` (ideal frame-k pixel -> ideal frame-0 pixel: ORB or SIFT features,
RANSAC, least-squares refit on the inliers), so ``G @ H_k`` maps frame k to the ground. "Ideal"
pixels are undistorted with the drone camera's intrinsics when known (identity otherwise).

A point at height ``h`` seen at a pixel lies on the ray from the drone's centre ``C_k`` through the
ground point ``g`` the homography gives: ``P = C_k + (g - C_k) (C_z - h) / C_z``. ``C_k`` comes from
decomposing ``G @ H_k`` with K (exact for a calibrated camera); without K, the nadir is taken as the
ground point below the image centre and ``C_z`` is the configured drone height.

Use :func:`drone_ground_map` for a whole clip; :class:`DroneGroundMap` maps any frame cheaply
(one 3x3 product per frame, vectorised over pixels).
"""

from __future__ import annotations

import itertools
import logging
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Sequence

import cv2
import numpy as np

from calibration.camera import Camera, rodrigues
from calibration.video import FootageError, footage_label, iter_frames

logger = logging.getLogger(__name__)


@dataclass(frozen=True)
class GroundControlPoint:
    """A surveyed ground marker: field (x, y) m; optional pixel (u, v) in the drone's first frame."""

    name: str
    x: float
    y: float
    pixel: tuple[float, float] | None = None


# ---------------------------------------------------------------------- cones
def detect_cones(
    image: np.ndarray, *, min_area_px: int = 4, max_area_px: int | None = None, min_saturation: int = 120
) -> np.ndarray:
    """Orange cones (or orange markers) on grass: centroids, shape (M, 2), pixels.

    The mask is orange hue (5..25 on OpenCV's 0..180 scale) with strong saturation and
    brightness; the centroid is weighted by the saturation so the anti-aliased rim counts
    partially (sub-pixel centres).
    """
    image = np.asarray(image)
    if image.ndim != 3 or image.shape[2] != 3:
        raise ValueError(f"image: expected a BGR image (H, W, 3), got shape {image.shape}")
    hsv = cv2.cvtColor(image, cv2.COLOR_BGR2HSV)
    hue, sat, val = hsv[..., 0], hsv[..., 1], hsv[..., 2]
    core = (hue >= 5) & (hue <= 25) & (sat >= min_saturation) & (val >= 120)
    grown = cv2.dilate(core.astype(np.uint8), np.ones((3, 3), np.uint8))
    count, labels, stats, _ = cv2.connectedComponentsWithStats(core.astype(np.uint8), connectivity=8)
    weight = np.where((hue >= 3) & (hue <= 30) & grown.astype(bool), sat.astype(np.float64), 0.0)
    # weights relative to the grass' saturation so the rim pixels are partial members
    weight = np.clip((weight - 90.0) / (255.0 - 90.0), 0.0, 1.0)
    centres = []
    for label in range(1, count):
        x, y, w, h, area = stats[label]
        if area < min_area_px or (max_area_px is not None and area > max_area_px):
            continue
        x0, y0, x1, y1 = max(x - 2, 0), max(y - 2, 0), min(x + w + 2, image.shape[1]), min(y + h + 2, image.shape[0])
        wpatch = weight[y0:y1, x0:x1]
        total = wpatch.sum()
        if total <= 0:
            continue
        vv, uu = np.mgrid[y0:y1, x0:x1]
        centres.append([float((wpatch * uu).sum() / total), float((wpatch * vv).sum() / total)])
    return np.array(centres, dtype=np.float64).reshape(-1, 2)


def _similarity(a: np.ndarray, b: np.ndarray, reflect: bool) -> np.ndarray | None:
    """2x3 similarity (optionally mirrored) mapping two points a (2, 2) onto b (2, 2)."""
    za = complex(*(a[1] - a[0]))
    zb = complex(*(b[1] - b[0]))
    if abs(za) < 1e-9:
        return None
    if reflect:
        za = za.conjugate()
    s = zb / za
    M = np.array([[s.real, -s.imag], [s.imag, s.real]])
    if reflect:
        M = M @ np.diag([1.0, -1.0])
    t = b[0] - M @ a[0]
    return np.column_stack([M, t])


def match_ground_control(
    detections: np.ndarray,
    gcps: Sequence[GroundControlPoint],
    *,
    hint_pixels: np.ndarray | None = None,
    tolerance_px: float = 12.0,
    expected_scale: float | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Pair detected cone pixels with ground control points.

    With ``hint_pixels`` (rough positions per GCP, NaN for unknown) each GCP takes the nearest
    detection within ``tolerance_px``; otherwise a two-point similarity RANSAC over all pairs
    (valid for a drone looking roughly straight down) finds the assignment. A camera looking
    down sees the field mirrored (x right, y down in the image while field y is left of x), so
    only mirrored similarities are tried; ``expected_scale`` (pixels per metre, fx / height)
    rejects hypotheses off by more than 25 %. A layout with a rotational symmetry stays
    ambiguous: place the cones asymmetrically or give their pixels in session.toml.

    Returns
    -------
    gcp_index : (K,) int, detection_index : (K,) int
    """
    detections = np.asarray(detections, dtype=np.float64).reshape(-1, 2)
    field_xy = np.array([[g.x, g.y] for g in gcps], dtype=np.float64)
    if hint_pixels is not None:
        gi, di = [], []
        for i, hint in enumerate(np.asarray(hint_pixels, dtype=np.float64).reshape(-1, 2)):
            if not np.all(np.isfinite(hint)) or len(detections) == 0:
                continue
            d = np.linalg.norm(detections - hint, axis=1)
            j = int(np.argmin(d))
            if d[j] <= tolerance_px:
                gi.append(i)
                di.append(j)
        return np.array(gi, int), np.array(di, int)
    if len(detections) < 2 or len(field_xy) < 2:
        return np.zeros(0, int), np.zeros(0, int)
    best: tuple[int, float, np.ndarray, np.ndarray] = (0, np.inf, np.zeros(0, int), np.zeros(0, int))
    for g0, g1 in itertools.permutations(range(len(field_xy)), 2):
        if g0 > g1:
            continue
        for d0, d1 in itertools.permutations(range(len(detections)), 2):
            for reflect in (True,):
                T = _similarity(field_xy[[g0, g1]], detections[[d0, d1]], reflect)
                if T is None:
                    continue
                if expected_scale is not None:
                    scale = np.sqrt(abs(np.linalg.det(T[:, :2])))
                    if abs(scale / expected_scale - 1.0) > 0.25:
                        continue
                predicted = field_xy @ T[:, :2].T + T[:, 2]
                dist = np.linalg.norm(predicted[:, None, :] - detections[None, :, :], axis=2)
                nearest = dist.argmin(axis=1)
                ok = dist[np.arange(len(field_xy)), nearest] <= tolerance_px
                # one detection per GCP
                if len(set(nearest[ok])) < ok.sum():
                    continue
                n = int(ok.sum())
                cost = float(dist[np.arange(len(field_xy)), nearest][ok].sum())
                if n > best[0] or (n == best[0] and cost < best[1]):
                    best = (n, cost, np.flatnonzero(ok), nearest[ok])
    return best[2], best[3]


def ground_homography(field_xy: Any, pixels: Any) -> np.ndarray:
    """Least-squares homography ideal pixel -> field (x, y) from >= 4 correspondences.

    Parameters
    ----------
    field_xy : (N, 2) field m
    pixels : (N, 2) ideal (undistorted) pixels

    Raises
    ------
    ValueError
        Fewer than 4 points, mismatched shapes, or a degenerate (collinear) layout.
    """
    field_xy = np.asarray(field_xy, dtype=np.float64).reshape(-1, 2)
    pixels = np.asarray(pixels, dtype=np.float64).reshape(-1, 2)
    if len(field_xy) != len(pixels):
        raise ValueError(f"ground_homography: {len(field_xy)} field points but {len(pixels)} pixels")
    if len(field_xy) < 4:
        raise ValueError(f"ground_homography: {len(field_xy)} ground control points, at least 4 are needed")
    H, _ = cv2.findHomography(pixels, field_xy, 0)
    if H is None or not np.all(np.isfinite(H)):
        raise ValueError("ground_homography: degenerate ground control layout (collinear points?)")
    return H / H[2, 2]


def _apply(H: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Apply homographies H (3, 3) or (N, 3, 3) to points (N, 2)."""
    homogeneous = np.concatenate([points, np.ones((points.shape[0], 1))], axis=1)
    if H.ndim == 2:
        mapped = homogeneous @ H.T
    else:
        mapped = np.einsum("nij,nj->ni", H, homogeneous)
    with np.errstate(divide="ignore", invalid="ignore"):
        return mapped[:, :2] / mapped[:, 2:3]


# ---------------------------------------------------------------------- registration
@dataclass(frozen=True)
class DroneRegistration:
    """Homographies of every frame to frame 0 of a drone clip.

    Attributes
    ----------
    homographies : (F, 3, 3), ideal frame-k pixel -> ideal frame-0 pixel
    inliers : (F,) RANSAC inlier count per frame (frame 0: number of features)
    rms_px : (F,) RMS transfer error of the inliers, pixels
    registered : (F,) bool, False where the frame was interpolated from its neighbours
    size : (width, height)
    fps : frames per second (0 when unknown)
    """

    homographies: np.ndarray
    inliers: np.ndarray
    rms_px: np.ndarray
    registered: np.ndarray
    size: tuple[int, int]
    fps: float = 0.0
    warnings: tuple[str, ...] = ()

    @property
    def frame_count(self) -> int:
        return int(self.homographies.shape[0])


def _features(kind: str, max_features: int) -> Any:
    if kind == "orb":
        return cv2.ORB_create(nfeatures=max_features, scaleFactor=1.2, nlevels=8, fastThreshold=10)
    if kind == "sift":
        return cv2.SIFT_create(nfeatures=max_features)
    raise ValueError(f"features: expected 'orb' or 'sift', got {kind!r}")


class DroneFrameRegistrar:
    """Registers drone frames to a reference frame one at a time (the loop of
    :func:`register_drone_video`, for callers that decode the clip themselves).

    The first image given to :meth:`add` is the reference (frame 0 of the clip); every later
    image is matched against it directly (never chained), so frames may be skipped or come from
    any stretch of the clip.

    Parameters
    ----------
    camera, features, max_features, work_width, ransac_px, min_inliers
        As in :func:`register_drone_video`.
    label : str
        Footage name used in error messages.
    """

    def __init__(self, *, camera: Camera | None = None, features: str = "orb", max_features: int = 5000,
                 work_width: int = 1920, ransac_px: float = 2.0, min_inliers: int = 40, label: str = "footage") -> None:
        self.camera = camera
        self.detector = _features(features, max_features)
        self.matcher = cv2.BFMatcher(cv2.NORM_HAMMING if features == "orb" else cv2.NORM_L2)
        self.work_width = work_width
        self.ransac_px = ransac_px
        self.min_inliers = min_inliers
        self.label = label
        self.size = (0, 0)
        self._scale = 1.0
        self._ref_points: np.ndarray | None = None
        self._ref_desc = None

    @property
    def has_reference(self) -> bool:
        return self._ref_desc is not None

    def _keypoints(self, image: np.ndarray) -> tuple[np.ndarray, Any]:
        small = image if self._scale == 1.0 else cv2.resize(image, None, fx=self._scale, fy=self._scale,
                                                             interpolation=cv2.INTER_AREA)
        keypoints, desc = self.detector.detectAndCompute(small, None)
        points = np.array([k.pt for k in keypoints], dtype=np.float64).reshape(-1, 2)
        # keypoint (x, y) on the small image -> full-resolution pixel centre convention
        points = (points + 0.5) / self._scale - 0.5
        if self.camera is not None and len(points):
            points = self.camera.undistort_pixels(points)
        return points, desc

    def add(self, image: np.ndarray) -> tuple[np.ndarray | None, int, float]:
        """Register one grey image (H, W) uint8.

        Returns
        -------
        H : (3, 3) ideal pixel of this image -> ideal reference pixel, normalised, or None when
            the image has fewer than ``min_inliers`` RANSAC inliers (identity for the reference)
        inliers : int (the reference: its feature count)
        rms_px : float, RMS transfer error of the inliers (NaN when not registered)

        Raises
        ------
        FootageError
            The reference image has too few features.
        """
        if self._ref_desc is None:
            self.size = (image.shape[1], image.shape[0])
            self._scale = min(1.0, self.work_width / image.shape[1])
            points, desc = self._keypoints(image)
            if desc is None or len(points) < self.min_inliers:
                raise FootageError(f"{self.label}: frame 0 has too few features ({len(points)}) to register the clip")
            self._ref_points, self._ref_desc = points, desc
            return np.eye(3), len(points), 0.0
        points, desc = self._keypoints(image)
        H = None
        count, error = 0, np.nan
        if desc is not None and len(points) >= 8:
            pairs = self.matcher.knnMatch(desc, self._ref_desc, k=2)
            good = [m[0] for m in pairs if len(m) == 2 and m[0].distance < 0.8 * m[1].distance]
            if len(good) >= 8:
                src = points[[m.queryIdx for m in good]]
                dst = self._ref_points[[m.trainIdx for m in good]]
                H, mask = cv2.findHomography(src, dst, cv2.USAC_MAGSAC, self.ransac_px, maxIters=5000,
                                             confidence=0.9999)
                if H is not None:
                    keep = mask.ravel().astype(bool)
                    count = int(keep.sum())
                    if count >= 8:
                        # least-squares refit on the inliers (RANSAC keeps the minimal-sample fit)
                        refit, _ = cv2.findHomography(src[keep], dst[keep], 0)
                        if refit is not None:
                            H = refit
                        error = float(np.sqrt(np.mean(np.sum((_apply(H, src[keep]) - dst[keep]) ** 2, axis=1))))
        if H is None or count < self.min_inliers:
            return None, count, error
        return H / H[2, 2], count, error


def register_drone_video(
    source: Any,
    *,
    camera: Camera | None = None,
    features: str = "orb",
    max_features: int = 5000,
    work_width: int = 1920,
    ransac_px: float = 2.0,
    min_inliers: int = 40,
    max_frames: int | None = None,
) -> DroneRegistration:
    """Register every frame of a drone clip to its first frame.

    Parameters
    ----------
    source : video path, image folder/list, or sequence of BGR/grey arrays
    camera : drone intrinsics; keypoints are undistorted before fitting (ideal pixels)
    features : ``"orb"`` (fast) or ``"sift"`` (sub-pixel, slower)
    work_width : frames are downscaled to this width for feature detection
    ransac_px : RANSAC threshold in full-resolution pixels
    min_inliers : a frame with fewer inliers is interpolated from its neighbours (and reported)

    Raises
    ------
    FootageError
        If the footage cannot be read.
    """
    label = footage_label(source)
    registrar = DroneFrameRegistrar(camera=camera, features=features, max_features=max_features,
                                    work_width=work_width, ransac_px=ransac_px, min_inliers=min_inliers, label=label)
    homographies, inliers, rms, registered = [], [], [], []
    previous = np.eye(3)
    for index, image in iter_frames(source, gray=True, max_frames=max_frames):
        H, count, error = registrar.add(image)
        ok = H is not None
        homographies.append(H if ok else previous)
        inliers.append(count)
        rms.append(error)
        registered.append(ok)
        if ok:
            previous = H
    if not registrar.has_reference:
        raise FootageError(f"{label}: no frames")
    size = registrar.size
    registered_arr = np.array(registered)
    stack = np.array(homographies)
    warnings = []
    if not registered_arr.all():
        bad = np.flatnonzero(~registered_arr)
        warnings.append(f"{bad.size} frames could not be registered (first: {int(bad[0])}); their mapping is interpolated")
        good_idx = np.flatnonzero(registered_arr)
        for i in bad:
            stack[i] = _interpolate_h(stack, good_idx, i)
    fps = 0.0
    if isinstance(source, (str, Path)) and Path(source).is_file():
        from calibration.video import footage_info

        fps = footage_info(source).fps
    return DroneRegistration(stack, np.array(inliers), np.array(rms), registered_arr, size, fps, tuple(warnings))


def _interpolate_h(stack: np.ndarray, good: np.ndarray, i: int) -> np.ndarray:
    before, after = good[good < i], good[good > i]
    if before.size == 0:
        return stack[after[0]]
    if after.size == 0:
        return stack[before[-1]]
    a, b = before[-1], after[0]
    w = (i - a) / (b - a)
    H = (1 - w) * stack[a] + w * stack[b]
    return H / H[2, 2]


# ---------------------------------------------------------------------- mapping
def _pose_from_ground_homography(K: np.ndarray, field_to_pixel: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Camera (R, centre) of a ground homography field (x, y, 1) -> ideal pixel, by decomposition."""
    A = np.linalg.inv(K) @ field_to_pixel
    lam = 2.0 / (np.linalg.norm(A[:, 0]) + np.linalg.norm(A[:, 1]))
    if (lam * A[2, 2]) < 0:
        lam = -lam
    r1, r2, t = lam * A[:, 0], lam * A[:, 1], lam * A[:, 2]
    R = np.column_stack([r1, r2, np.cross(r1, r2)])
    u, _, vt = np.linalg.svd(R)
    R = u @ vt
    if np.linalg.det(R) < 0:
        R = u @ np.diag([1, 1, -1]) @ vt
    return R, -R.T @ t


@dataclass(frozen=True)
class DroneGroundMap:
    """Maps pixels of any frame of a registered drone clip to field coordinates.

    Attributes
    ----------
    frame_to_field : (F, 3, 3) homographies ideal frame-k pixel -> field (x, y) on the ground
    centres : (F, 3) drone camera centre per frame, field m
    camera : drone intrinsics used to undistort pixels (None: pixels are used as they are)
    """

    frame_to_field: np.ndarray
    centres: np.ndarray
    camera: Camera | None = None

    @classmethod
    def from_registration(
        cls, ground_h: np.ndarray, registration: DroneRegistration | np.ndarray, *, camera: Camera | None = None,
        height: float | None = None,
    ) -> "DroneGroundMap":
        """Combine frame-0 ground homography ``ground_h`` with per-frame homographies.

        Parameters
        ----------
        ground_h : (3, 3) ideal frame-0 pixel -> field (x, y)
        height : drone height above the ground, m; used (and required) only without ``camera``:
            with a calibrated camera the centre comes from the homography itself
        """
        stack = registration.homographies if isinstance(registration, DroneRegistration) else np.asarray(registration)
        frame_to_field = np.einsum("ij,njk->nik", ground_h, stack)
        frame_to_field /= frame_to_field[:, 2:3, 2:3]
        centres = np.zeros((stack.shape[0], 3))
        if camera is not None:
            for k, H in enumerate(frame_to_field):
                _, centres[k] = _pose_from_ground_homography(camera.K, np.linalg.inv(H))
        else:
            if height is None:
                raise ValueError("DroneGroundMap: give the drone height (m) or its calibrated camera for parallax")
            size = registration.size if isinstance(registration, DroneRegistration) else None
            if size is None:
                raise ValueError("DroneGroundMap: without a camera the registration's image size is needed")
            centre_px = np.array([[(size[0] - 1) / 2, (size[1] - 1) / 2]])
            for k, H in enumerate(frame_to_field):
                centres[k, :2] = _apply(H, centre_px)[0]
            centres[:, 2] = height
        return cls(frame_to_field=frame_to_field, centres=centres, camera=camera)

    @property
    def frame_count(self) -> int:
        return int(self.frame_to_field.shape[0])

    def _frame(self, frame_index: int) -> int:
        index = int(frame_index)
        if not 0 <= index < self.frame_count:
            raise ValueError(f"frame_index: {frame_index} outside 0..{self.frame_count - 1}")
        return index

    def pixel_to_field(self, frame_index: int, pixels: Any, height: float | np.ndarray = 0.0) -> np.ndarray:
        """Field (x, y), shape (N, 2), m, of pixels (N, 2) of frame ``frame_index`` for points at ``height`` m."""
        k = self._frame(frame_index)
        pixels = np.asarray(pixels, dtype=np.float64).reshape(-1, 2)
        ideal = self.camera.undistort_pixels(pixels) if self.camera is not None else pixels
        ground = _apply(self.frame_to_field[k], ideal)
        height = np.broadcast_to(np.asarray(height, dtype=np.float64), (ground.shape[0],))
        centre = self.centres[k]
        factor = (centre[2] - height) / centre[2]
        return centre[:2] + (ground - centre[:2]) * factor[:, None]

    def field_to_pixel(self, frame_index: int, field_points: Any) -> np.ndarray:
        """Pixels (N, 2) in frame ``frame_index`` of field points (N, 3) (or (N, 2) on the ground)."""
        k = self._frame(frame_index)
        points = np.asarray(field_points, dtype=np.float64)
        points = points.reshape(-1, points.shape[-1])
        xy = points[:, :2]
        if points.shape[1] == 3:
            centre = self.centres[k]
            # the ground point on the ray from the drone through the point at height z
            xy = centre[:2] + (xy - centre[:2]) * (centre[2] / (centre[2] - points[:, 2]))[:, None]
        ideal = _apply(np.linalg.inv(self.frame_to_field[k]), xy)
        if self.camera is None:
            return ideal
        normalized = (ideal - self.camera.K[:2, 2]) / np.diag(self.camera.K)[:2]
        return self.camera.distort_normalized(normalized)


@dataclass(frozen=True)
class DroneGroundResult:
    """Outcome of mapping a drone clip to the ground.

    Attributes
    ----------
    status, reason : ``"ok"``/``"failed"`` and why
    ground_map : the DroneGroundMap (None when failed)
    ground_h : (3, 3) ideal frame-0 pixel -> field (x, y)
    gcp_rms_m : RMS of the GCPs' mapped minus surveyed positions, m
    gcp_used : names of the GCPs used
    camera : drone camera with its frame-0 field pose (when intrinsics are known)
    registration : the DroneRegistration
    """

    status: str
    reason: str = ""
    ground_map: DroneGroundMap | None = None
    ground_h: np.ndarray | None = None
    gcp_rms_m: float = float("nan")
    gcp_used: tuple[str, ...] = ()
    camera: Camera | None = None
    registration: DroneRegistration | None = None
    warnings: tuple[str, ...] = field(default_factory=tuple)

    @property
    def ok(self) -> bool:
        return self.status == "ok"


def drone_ground_map(
    source: Any,
    gcps: Sequence[GroundControlPoint],
    *,
    camera: Camera | None = None,
    height: float | None = None,
    detect: bool = True,
    tolerance_px: float = 15.0,
    register: bool = True,
    **registration_options: Any,
) -> DroneGroundResult:
    """Ground map of a drone clip: GCPs in frame 0 (detected cones, toml pixels as fallback), then registration.

    Parameters
    ----------
    gcps : ground control points; their ``pixel`` (frame 0) serve as hints for the cone
        detector, or as the measurement when ``detect`` is False or no cone is found nearby
    camera : drone intrinsics (recommended: exact parallax and a field pose)
    height : drone height above the ground, m
    register : False maps frame 0 only (a still drone)
    """
    label = footage_label(source)
    if len(gcps) < 4:
        return DroneGroundResult("failed", reason=f"{len(gcps)} ground control points in session.toml, at least 4 are needed")
    try:
        first = next(iter(iter_frames(source, gray=False, max_frames=1)))[1]
    except FootageError as exc:
        return DroneGroundResult("failed", reason=f"cannot read the drone footage: {exc}")
    except StopIteration:
        return DroneGroundResult("failed", reason=f"{label}: no frames")
    if camera is not None and (first.shape[1], first.shape[0]) != camera.size:
        return DroneGroundResult("failed", reason=(
            f"{label}: frame size {first.shape[1]}x{first.shape[0]} differs from the drone intrinsics' {camera.size}"))
    hints = np.array([g.pixel if g.pixel is not None else (np.nan, np.nan) for g in gcps], dtype=np.float64)
    pixels = hints.copy()
    warnings = []
    if detect:
        cones = detect_cones(first)
        have_hints = np.isfinite(hints).all(axis=1)
        expected = camera.K[0, 0] / height if camera is not None and height else None
        gi, di = match_ground_control(cones, gcps, hint_pixels=hints if have_hints.all() else None,
                                      tolerance_px=tolerance_px, expected_scale=expected)
        detected = np.full(len(gcps), False)
        detected[gi] = True
        pixels[gi] = cones[di]
        missing = [g.name for g, d in zip(gcps, detected) if not d]
        if missing:
            warnings.append(f"cones not detected for {', '.join(missing)}; using their session.toml pixels where given")
    usable = np.isfinite(pixels).all(axis=1)
    if usable.sum() < 4:
        return DroneGroundResult("failed", reason=(
            f"only {int(usable.sum())} of {len(gcps)} ground control points found in frame 0 of {label} "
            "(no orange cone detected and no pixel = [u, v] in session.toml); at least 4 are needed"))
    field_xy = np.array([[g.x, g.y] for g in gcps])[usable]
    ideal = camera.undistort_pixels(pixels[usable]) if camera is not None else pixels[usable]
    try:
        G = ground_homography(field_xy, ideal)
    except ValueError as exc:
        return DroneGroundResult("failed", reason=str(exc))
    residual = _apply(G, ideal) - field_xy
    gcp_rms = float(np.sqrt(np.mean(np.sum(residual**2, axis=1))))
    if usable.sum() == 4:
        warnings.append("exactly 4 ground control points: no redundancy to check them; add more")
    try:
        registration = (
            register_drone_video(source, camera=camera, **registration_options) if register
            else DroneRegistration(np.eye(3)[None], np.array([0]), np.array([0.0]), np.array([True]),
                                   (first.shape[1], first.shape[0]))
        )
    except FootageError as exc:
        return DroneGroundResult("failed", reason=f"drone registration failed: {exc}", ground_h=G)
    warnings += list(registration.warnings)
    try:
        ground_map = DroneGroundMap.from_registration(G, registration, camera=camera, height=height)
    except ValueError as exc:
        return DroneGroundResult("failed", reason=str(exc), ground_h=G, registration=registration)
    posed = None
    if camera is not None:
        R, centre = _pose_from_ground_homography(camera.K, np.linalg.inv(G))
        posed = camera.with_pose(rodrigues(R), -R @ centre)
        if height is not None and abs(centre[2] - height) > 0.05 * height:
            warnings.append(f"drone height from the ground control points {centre[2]:.1f} m differs from session.toml's {height:.1f} m")
    return DroneGroundResult(
        "ok", ground_map=ground_map, ground_h=G, gcp_rms_m=gcp_rms, gcp_used=tuple(g.name for g, u in zip(gcps, usable) if u),
        camera=posed, registration=registration, warnings=tuple(warnings),
    )
