"""The disc's flight path from the drone footage: detection, tracking, ground mapping, release time.

The disc is a few pixels wide in a drone clip filmed ~100 m above the field, on textured grass,
among the thrower, the cones and the disc's own shadow. :func:`track_drone_path` finds it and
follows it from the first frames after release to landing, then maps every tracked pixel to the
field with the calibration package's per-frame registration and ground homography
(:class:`calibration.drone.DroneGroundMap`), correcting for parallax with the disc's height.

Method
------
Detection (per frame ``k``, in a region of interest only)
    The background is the same patch of ground in *earlier* frames ``k - d`` (``d`` in
    :attr:`DroneTrackSettings.reference_offsets`), warped into frame ``k`` with the ground map's
    frame-to-frame mapping (so a drifting, yawing drone is handled). The per-pixel score is the
    colour residual ``|I - a B|`` with ``a = clip(I.B / B.B, a_min, 1)``: a *shadow* darkens the
    grass by a factor ``a < 1`` and scores zero, a disc that is brighter or of another colour
    scores high. The minimum over the references removes the "ghosts" of the disc at its earlier
    positions. Past references only, so a disc that stops on the grass is still seen for a few
    frames (which is how the landing is found).
Acquisition
    In a disc around the release point (outside the thrower's zone), small blobs are linked
    into chains of consecutive frames with a plausible horizontal speed, moving away from the
    release point; the first chain of three is the disc (the chain whose line passes closest to
    the release point wins a tie).
Tracking
    A motion model (a least-squares polynomial of the last detections in time, per pixel
    coordinate) predicts the next position; the detection must lie within a gate that grows
    with every missed frame. Frames where the disc is faint or hidden are bridged by the model
    (``found`` is False there and the position is interpolated); the track ends when the disc
    stops (landing) or has not been seen for :attr:`DroneTrackSettings.max_missed` frames.
Mapping and release time
    Pixels map to the field at the disc's height ``h(t)`` (``height``: a constant, a function of
    the time since release, or a simulated ``(t, z)`` profile); the release time on the drone's
    clock is where a quadratic fit of the early track passes the release point, and its velocity
    there gives the initial heading (the yaw). Mapping, release time and heading are redone
    cheaply by :meth:`DronePath.with_height` (the pipeline iterates with the simulation).
"""

from __future__ import annotations

import logging
import math
import os
from collections import deque
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Callable, Iterable, Sequence

import cv2
import numpy as np
import pandas as pd
from numba import njit
from scipy.optimize import minimize_scalar

from trackkit.video import frame_planes, full_range_luma

logger = logging.getLogger(__name__)

__all__ = [
    "DroneClipResult",
    "DronePath",
    "DroneTrackSettings",
    "HeightProfile",
    "REGISTRATION_WORK_WIDTH",
    "detect_blobs",
    "detection_parallax",
    "fit_flight_nuisance",
    "residual_score",
    "ReviewCopyRequest",
    "ShapeNuisance",
    "release_from_shape",
    "release_from_track",
    "track_drone_clip",
    "track_drone_path",
]

#: px: drone frames wider than this are registered on a copy this wide (the sample preset's width)
REGISTRATION_WORK_WIDTH = 1280

#: px: landing candidates this close to the edge of the picture or of an anchor frame's are not
#: the disc (the bilinear warp's margin of 2 px plus the disc's radius)
_EDGE_PX = 4

#: ``height`` argument: None (the release height throughout), metres, ``f(tau) -> z`` with tau
#: the seconds since release, or ``(t, z)`` arrays of a simulated path.
HeightProfile = None | float | Callable[[np.ndarray], np.ndarray] | tuple[np.ndarray, np.ndarray]


@dataclass(frozen=True)
class DroneTrackSettings:
    """Tuning of the drone tracker (defaults suit a 4K drone 60-120 m above the field).

    Attributes
    ----------
    disc_diameter : float
        m, sets the expected blob size.
    reference_offsets : tuple of int
        Earlier frames used as background for frame ``k`` (``k - d``); the disc must have moved
        more than its diameter in ``min(d)`` frames.
    shadow_factor_min : float
        Smallest darkening factor treated as shadow (``a_min`` of the score).
    threshold_sigma : float
        Detection threshold in robust standard deviations of the score in the region.
    min_contrast : float
        Smallest detection threshold, colour levels (0-255).
    acquire_radius : float
        m, radius around the release point where the disc is first looked for.
    thrower_radius : float
        m, detections this close to the release point are not used to acquire the disc.
    acquire_start : float
        m, an acquisition chain must start within this distance outside ``thrower_radius``.
    acquire_miss : float
        m, the straight line through an acquisition chain must pass this close to the release.
    min_speed, max_speed : float
        m/s, plausible horizontal speeds while acquiring.
    gate_m : float
        m on the ground, radius of the tracking gate around the motion model's prediction.
    gate_growth_m : float
        m the gate grows per frame without a detection.
    outlier_m : float
        m (at least 2 px): a detection farther than this from a fit through its neighbours is
        dropped (compression ghosts of a 2-3 px disc in B-frames, distractors).
    max_missed : int
        Frames without a detection before the track ends.
    model_points : int
        Detections the motion model is fitted to.
    stop_speed : float
        m/s: the disc has landed once it moves slower than this for ``stop_frames`` steps.
    stop_frames : int
    release_window : float
        s, length of the early track fitted for the release time and heading (a quadratic in
        time; 1 s balances the pixel noise of a 2-3 px disc against the path's curvature).
    max_release_gap : float
        s, the release may precede the first detection by at most this.
    shape_window : float
        s of the early track aligned with a simulated flight (:func:`release_from_shape`, when
        the mapping is given a ``shape``); 0.8 s was the most robust to errors of the simulated
        release on the benchmark throws (docs/process.md).
    shape_heading_floor : float
        rad, model error added in quadrature to the aligned heading's fit uncertainty (the
        simulated shape's own error: wind, roll, nose; calibrated on the benchmark throws).
    shape_offset_sigma : float
        m, prior sigma of a constant offset of the mapped detections from the disc across the
        track (left of the initial heading), fitted with
        the shape alignment (:func:`release_from_shape`): the track's smooth errors (ground map,
        registration, parallax) do not show in the detections' scatter about the fit, yet an
        offset of the early track from the release point turns the heading. 0.05 m is of the
        order of the tracker's path error against the truth with true heights (0.08 m RMS over
        whole flights, ``bench_drone.py``); 0.03-0.08 m gave the same heading errors on the
        benchmark throws (docs/process.md). Used with a shape's nuisances only: they would bend
        the shape to follow such an offset, while with the exact shape the offset alone made the
        heading worse (``bench_drone.py`` ``release_shape``: 0.170 -> 0.211 deg mean). 0 leaves
        the offset out.
    shape_time_scale_floor : float
        Relative 1-sigma error of the track's own time scale (its ground map's and
        registration's scale), added in quadrature to the simulated speed's uncertainty
        (``ShapeNuisance.time_scale_sigma``) in the prior of the aligned time scale. With the
        true release's shape and the true heights the fitted time scale was within 0.7 % of 1
        on the 20 sample throws (RMS 0.3 %; docs/process.md).
    smooth_window : int
        Frames of the local quadratic smoother of the mapped path (odd; 1 = no smoothing).
    max_fill : int
        Longest run of frames without a detection that is interpolated; longer gaps stay NaN.
    landing_search : float
        s after the last in-flight detection during which a disc that was lost in flight (too
        faint against the grass, e.g. edge-on late in the flight) is looked for where it landed
        (3 s: on the benchmark throws lost in flight the disc landed 0.8-2.6 s after its last
        detection; 2 s missed train_502/03, 503/03 and 507/04).
    landing_frames : int
        Frames a stationary candidate must be seen in (against the frames of the last detection)
        before it is taken as the landed disc.
    landing_spread : float
        Half-width of the landing search corridor per unit of its length along its axis (the
        extrapolation of the last detections, bent with their curvature: the fade and the turn
        move the disc sideways from it). 0.4: the lost throws' landings lay up to 0.36 of the
        way off the bent axis (train_502/03; 0.29 other_305).
    curve_window : float
        s of the last detections whose sideways acceleration bends the landing search corridor
        (:func:`_landing_curve`).
    marker_radius : float
        m: landing candidates this close to a ground control marker (a cone) are not the disc
        (other_305: a cone near the corridor's edge scored against the fixed background and was
        taken for the landing, 6 m from it). A disc landing this close to a cone is reported as
        a landing not seen.
    """

    disc_diameter: float = 0.211
    reference_offsets: tuple[int, ...] = (4, 8)
    shadow_factor_min: float = 0.25
    threshold_sigma: float = 6.0
    min_contrast: float = 14.0
    acquire_radius: float = 15.0
    thrower_radius: float = 2.5
    acquire_start: float = 6.0
    acquire_miss: float = 2.5
    min_speed: float = 4.0
    max_speed: float = 45.0
    gate_m: float = 0.4
    gate_growth_m: float = 0.3
    outlier_m: float = 0.2
    max_missed: int = 12
    model_points: int = 7
    stop_speed: float = 1.5
    stop_frames: int = 2
    release_window: float = 1.0
    max_release_gap: float = 0.6
    shape_window: float = 0.8
    shape_heading_floor: float = math.radians(0.3)
    shape_offset_sigma: float = 0.05
    shape_time_scale_floor: float = 0.005
    smooth_window: int = 5
    max_fill: int = 6
    landing_search: float = 3.0
    landing_frames: int = 4
    landing_spread: float = 0.4
    curve_window: float = 1.0
    marker_radius: float = 0.5

    def __post_init__(self) -> None:
        if not self.reference_offsets or min(self.reference_offsets) < 1:
            raise ValueError(f"reference_offsets: expected positive frame offsets, got {self.reference_offsets!r}")
        for name in ("disc_diameter", "acquire_radius", "gate_m", "release_window", "max_release_gap", "curve_window"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ValueError(f"DroneTrackSettings.{name}: expected a positive number, got {value!r}")
        if self.smooth_window < 1 or self.smooth_window % 2 == 0:
            raise ValueError(f"DroneTrackSettings.smooth_window: expected an odd number >= 1, got {self.smooth_window}")
        floor = self.shape_time_scale_floor
        if not (isinstance(floor, (int, float)) and math.isfinite(floor) and floor >= 0):
            raise ValueError(f"DroneTrackSettings.shape_time_scale_floor: expected a non-negative number, got {floor!r}")


@dataclass(frozen=True, eq=False)
class DronePath:
    """The disc's measured flight path from the drone.

    Attributes
    ----------
    t : ndarray, shape (N,)
        s since release (``pts - release_time``; NaN where the release time is unknown).
    xy : ndarray, shape (N, 2)
        Field m, parallax-corrected and lightly smoothed; short runs of frames where the disc
        was not seen are interpolated (see ``found``), longer ones are NaN.
    pixels : ndarray, shape (N, 2)
        Drone image pixels (distorted, as in the video) of the disc centre; NaN where not found.
    frames : ndarray of int, shape (N,)
        Frame indices in the drone video.
    pts : ndarray, shape (N,)
        s, presentation times of those frames (drone video clock).
    found : ndarray of bool, shape (N,)
        Whether the disc was detected in the frame.
    release_time : float
        s on the drone video clock (NaN if unknown).
    status : str
        ``"ok"`` or a short failure keyword (``"not found"``, ``"no video"`` ...).
    message : str
        Why, or notes (empty when nothing to say).
    heights : ndarray, shape (N,)
        m, disc heights used for the parallax correction.
    xy_raw : ndarray, shape (N, 2)
        Field m of the detections before smoothing (NaN where not found).
    heading : float
        rad, initial heading of the velocity at release (counter-clockwise from +x).
    heading_unc : float
        rad, 1-sigma uncertainty of ``heading`` from the fit's residuals.
    release_time_unc : float
        s, 1-sigma uncertainty of ``release_time``.
    speed : float
        m/s, horizontal speed at release from the early-track fit.
    release_point : ndarray, shape (2,)
        Field m, where the release was placed (the extrapolation target).
    landed : bool
        True if the track ended because the disc stopped, False if it was lost or left the clip
        (then ``message`` says where, and there is no :attr:`landing_point`).
    """

    t: np.ndarray
    xy: np.ndarray
    pixels: np.ndarray
    frames: np.ndarray
    pts: np.ndarray
    found: np.ndarray
    release_time: float
    status: str
    message: str = ""
    heights: np.ndarray = field(default_factory=lambda: np.zeros(0))
    xy_raw: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    heading: float = float("nan")
    heading_unc: float = float("nan")
    release_time_unc: float = float("nan")
    speed: float = float("nan")
    release_point: np.ndarray = field(default_factory=lambda: np.zeros(2))
    landed: bool = False

    @property
    def ok(self) -> bool:
        return self.status == "ok"

    @property
    def landing_point(self) -> np.ndarray:
        """(2,) field m: where the disc stopped, the last point of the path; NaN when the
        drone did not see it land (lost, left the image, clip ended: ``landed`` is False)."""
        return self.xy[-1].copy() if len(self.xy) and self.landed else np.full(2, np.nan)

    def __len__(self) -> int:
        return int(self.t.shape[0])

    @classmethod
    def failed(cls, status: str, message: str) -> "DronePath":
        """An empty path that says why."""
        empty = np.zeros(0)
        return cls(t=empty, xy=np.zeros((0, 2)), pixels=np.zeros((0, 2)), frames=np.zeros(0, int), pts=empty,
                   found=np.zeros(0, bool), release_time=float("nan"), status=status, message=message,
                   heights=empty, xy_raw=np.zeros((0, 2)))

    def to_frame(self) -> pd.DataFrame:
        """One row per frame: t, x, y, frame, pts, found, u, v, height_m, x_raw, y_raw."""
        return pd.DataFrame({
            "t": self.t, "x": self.xy[:, 0], "y": self.xy[:, 1], "frame": self.frames, "pts": self.pts,
            "found": self.found, "u": self.pixels[:, 0], "v": self.pixels[:, 1], "height_m": self.heights,
            "x_raw": self.xy_raw[:, 0], "y_raw": self.xy_raw[:, 1],
        })

    def with_height(self, ground_map: Any, height: HeightProfile, *, settings: "DroneTrackSettings | None" = None,
                    release_height: float = 1.5, shape: "FlightShape | None" = None,
                    nuisance: "ShapeNuisance | None" = None) -> "DronePath":
        """Redo the mapping, release time and heading with another height profile.

        The detections (pixels) are kept; only the parallax correction changes. Two passes of
        (release time -> heights -> mapping) make the heights consistent with the release time.

        Parameters
        ----------
        ground_map : calibration.drone.DroneGroundMap
        height : HeightProfile
        settings : DroneTrackSettings, optional
        release_height : float, m
        shape : (t, xy, heading), optional
            A simulated flight of the measured release (s since release, (M, 2) field m, rad):
            the release time and heading then come from aligning it with the early track
            (:func:`release_from_shape`) instead of a quadratic fit (:func:`release_from_track`).
        nuisance : ShapeNuisance, optional
            How ``shape`` (and the heights) change with the simulated release's uncertain
            parameters: they are fitted with the alignment under their priors and the heading's
            uncertainty includes them (:func:`release_from_shape`). Only used with ``shape``.
        """
        if len(self) == 0:
            return self
        return _map_path(self, ground_map, height, settings or DroneTrackSettings(), release_height, shape, nuisance)

    def remapped(self, ground_map: Any, height: HeightProfile, *, settings: "DroneTrackSettings | None" = None,
                 release_height: float = 1.5) -> "DronePath":
        """The detections mapped with another height profile at this path's release time.

        Unlike :meth:`with_height`, the release time, heading and their uncertainties are kept:
        the heights only move the mapped points (by their parallax). A path without a release
        time is returned unchanged.
        """
        if len(self) == 0 or not np.isfinite(self.release_time):
            return self
        return _map_path(self, ground_map, height, settings or DroneTrackSettings(), release_height, fixed_release=True)


# ------------------------------------------------------------------------------------ scoring
def residual_score(image: np.ndarray, background: np.ndarray, *, shadow_factor_min: float = 0.25,
                   shadow_offset_max: float = 90.0) -> np.ndarray:
    """Shadow-insensitive colour change of ``image`` against ``background``.

    A shadow only darkens: it scales the background colour (direct light blocked) and/or
    subtracts a grey level (how renderers and cameras' tone curves darken), so the shadow model
    is ``S = a B + b (1, 1, 1)`` with ``a`` in ``[shadow_factor_min, 1]`` and ``b`` in
    ``[-shadow_offset_max, 0]``. The score is the distance of the pixel from the nearest such
    colour: zero for a shadow (or no change), large for a disc that is brighter in any channel
    or of another hue than the grass.

    Parameters
    ----------
    image, background : ndarray, shape (H, W, 3), BGR (any numeric type)
    shadow_factor_min : float
        Smallest darkening factor ``a``.
    shadow_offset_max : float
        Largest grey level a shadow subtracts, colour levels.

    Returns
    -------
    ndarray, shape (H, W), float32, colour levels.
    """
    image = np.asarray(image)
    background = np.asarray(background)
    if image.shape != background.shape or image.ndim != 3 or image.shape[2] != 3:
        raise ValueError(f"image and background: expected equal (H, W, 3) shapes, got {image.shape} and {background.shape}")
    return _score_and_luma(image, background, shadow_factor_min, shadow_offset_max)[0]


def _score_and_luma(image: np.ndarray, background: np.ndarray, shadow_factor_min: float,
                    shadow_offset_max: float = 90.0) -> tuple[np.ndarray, np.ndarray]:
    """(:func:`residual_score`, signed luma change ``image - background``) of equal (H, W, 3) BGR
    arrays, float32 (H, W) each, in one pass over the pixels (numba; no GIL held)."""
    if image.dtype != background.dtype or image.dtype not in (np.uint8, np.float32):
        image, background = image.astype(np.float32), background.astype(np.float32)
    return _score_kernel(np.ascontiguousarray(image), np.ascontiguousarray(background), float(shadow_factor_min),
                         float(shadow_offset_max))


@njit(cache=True, nogil=True, fastmath=True)
def _score_kernel(image, background, a_min, b_max):  # pragma: no cover - compiled
    """Per pixel: the shadow model ``a B + b`` (least squares of I on [B, 1], then the bounds,
    alternating once; ``B`` is the background + 1), the distance of I from it, and the BT.601
    luma of ``I - background``. float32 arithmetic, as the colour levels need no more."""
    h, w = image.shape[0], image.shape[1]
    score = np.empty((h, w), np.float32)
    luma = np.empty((h, w), np.float32)
    amin, bmax = np.float32(a_min), np.float32(b_max)
    one, three, zero, tiny = np.float32(1.0), np.float32(3.0), np.float32(0.0), np.float32(1e-3)
    wb, wg, wr = np.float32(0.114), np.float32(0.587), np.float32(0.299)
    for i in range(h):
        for j in range(w):
            i0, i1, i2 = np.float32(image[i, j, 0]), np.float32(image[i, j, 1]), np.float32(image[i, j, 2])
            r0, r1, r2 = np.float32(background[i, j, 0]), np.float32(background[i, j, 1]), np.float32(background[i, j, 2])
            b0, b1, b2 = r0 + one, r1 + one, r2 + one
            bb = b0 * b0 + b1 * b1 + b2 * b2
            bs = b0 + b1 + b2
            ib = i0 * b0 + i1 * b1 + i2 * b2
            isum = i0 + i1 + i2
            det = max(bb * three - bs * bs, tiny)
            a = min(max((three * ib - bs * isum) / det, amin), one)
            b = min(max((isum - a * bs) / three, -bmax), zero)
            a = min(max((ib - b * bs) / bb, amin), one)
            b = min(max((isum - a * bs) / three, -bmax), zero)
            d0, d1, d2 = i0 - a * b0 - b, i1 - a * b1 - b, i2 - a * b2 - b
            score[i, j] = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
            luma[i, j] = wb * (i0 - r0) + wg * (i1 - r1) + wr * (i2 - r2)
    return score, luma


@njit(cache=True, nogil=True, fastmath=True)
def _yuv_box_kernel(y, u, v, x0, y0, x1, y1, full_range):  # pragma: no cover - compiled
    """BGR float32 (y1 - y0, x1 - x0, 3) of a box of a 4:2:0 picture: BT.601, each chroma sample
    used for its 2x2 luma block (as the decoder's own conversion does)."""
    out = np.empty((y1 - y0, x1 - x0, 3), np.float32)
    if full_range:
        scale, offset = np.float32(1.0), np.float32(0.0)
        cb, cg1, cg2, cr = np.float32(1.772), np.float32(0.344136), np.float32(0.714136), np.float32(1.402)
    else:
        scale, offset = np.float32(255.0 / 219.0), np.float32(16.0)
        cb, cg1, cg2, cr = np.float32(2.017232), np.float32(0.391762), np.float32(0.812968), np.float32(1.596027)
    zero, top, half = np.float32(0.0), np.float32(255.0), np.float32(128.0)
    for i in range(y0, y1):
        for j in range(x0, x1):
            luma = scale * (np.float32(y[i, j]) - offset)
            du = np.float32(u[i >> 1, j >> 1]) - half
            dv = np.float32(v[i >> 1, j >> 1]) - half
            out[i - y0, j - x0, 0] = min(max(luma + cb * du, zero), top)
            out[i - y0, j - x0, 1] = min(max(luma - cg1 * du - cg2 * dv, zero), top)
            out[i - y0, j - x0, 2] = min(max(luma + cr * dv, zero), top)
    return out


class _ArrayPicture:
    """A frame given as a BGR array (``(images, pts)`` input, or a decoder format without planes)."""

    __slots__ = ("image", "shape", "b_frame", "key_frame")

    def __init__(self, image: np.ndarray, b_frame: bool = False, key_frame: bool = False) -> None:
        image = np.asarray(image)
        if image.ndim == 2:
            image = cv2.cvtColor(image, cv2.COLOR_GRAY2BGR)
        self.image = image
        self.shape = image.shape
        self.b_frame = bool(b_frame)
        self.key_frame = bool(key_frame)

    def bgr(self, box: tuple[int, int, int, int]) -> np.ndarray:
        """(y1 - y0, x1 - x0, 3) BGR of ``box = (x0, y0, x1, y1)`` (a view)."""
        x0, y0, x1, y1 = box
        return self.image[y0:y1, x0:x1]

    def grey(self) -> np.ndarray:
        """(H, W) uint8 grey of the whole frame (for the registration)."""
        return cv2.cvtColor(self.image, cv2.COLOR_BGR2GRAY)


class _PlanePicture:
    """A decoded 4:2:0 frame kept as its planes (no conversion of the whole picture).

    The tracker looks at small regions only: :meth:`bgr` converts just the box asked for, and
    the registration takes the luma plane (:meth:`grey`), so a 4K drone frame is never turned
    into a full BGR array. The planes are views of the decoder's frame, which they keep alive.
    """

    __slots__ = ("y", "u", "v", "shape", "full_range", "b_frame", "key_frame")

    def __init__(self, frame: Any) -> None:
        self.y, self.u, self.v, self.full_range = frame_planes(frame)
        self.shape = (frame.height, frame.width, 3)
        self.b_frame = _is_b_frame(frame)
        self.key_frame = _is_key_frame(frame)

    def bgr(self, box: tuple[int, int, int, int]) -> np.ndarray:
        """(y1 - y0, x1 - x0, 3) float32 BGR of ``box = (x0, y0, x1, y1)`` (inside the picture)."""
        x0, y0, x1, y1 = (int(c) for c in box)
        return _yuv_box_kernel(self.y, self.u, self.v, x0, y0, x1, y1, self.full_range)

    def grey(self) -> np.ndarray:
        """(H, W) uint8 full-range grey (the luma plane; limited range expanded)."""
        return full_range_luma(self.y, self.full_range)


_B_PICTURE = 3  # AV_PICTURE_TYPE_B, the decoder's picture type of a B-frame
_I_PICTURE = 1  # AV_PICTURE_TYPE_I: an intra-coded frame (a keyframe)


def _is_b_frame(frame: Any) -> bool:
    """Whether a decoded ``av.VideoFrame`` is a B-frame (the slice headers' type, which the
    decoder reports with the picture: no second pass over the file)."""
    try:
        return int(frame.pict_type) == _B_PICTURE
    except (AttributeError, TypeError, ValueError):
        return False


def _is_key_frame(frame: Any) -> bool:
    """Whether a decoded ``av.VideoFrame`` is intra-coded (a keyframe: coded afresh, where a
    low-bitrate encoder renews the picture of a faint disc that its other frames copy)."""
    try:
        return int(frame.pict_type) == _I_PICTURE or bool(frame.key_frame)
    except (AttributeError, TypeError, ValueError):
        return False


def _picture(frame: Any) -> "_ArrayPicture | _PlanePicture":
    """The tracker's view of a decoded frame (``av.VideoFrame``) or of a BGR/grey array."""
    if isinstance(frame, (_ArrayPicture, _PlanePicture)):
        return frame
    if isinstance(frame, np.ndarray):
        return _ArrayPicture(frame)
    if frame.format.name in ("yuv420p", "yuvj420p"):
        return _PlanePicture(frame)
    return _ArrayPicture(frame.to_ndarray(format="bgr24"), b_frame=_is_b_frame(frame), key_frame=_is_key_frame(frame))


@dataclass(frozen=True)
class _Blob:
    centre: np.ndarray  # (2,) pixels, full image
    area: int
    strength: float  # sum of the score above threshold


def detect_blobs(score: np.ndarray, threshold: float, *, origin: tuple[int, int] = (0, 0), min_area: int = 2,
                 max_area: int = 10_000, luma: np.ndarray | None = None, floor: float | None = None) -> list[_Blob]:
    """Connected regions of ``score > threshold`` with their weighted centres.

    Parameters
    ----------
    score : ndarray, shape (H, W)
    threshold : float
    origin : (x0, y0)
        Pixel of ``score[0, 0]`` in the full image.
    min_area, max_area : int
        Blob size limits, pixels.
    luma : ndarray, shape (H, W), optional
        Signed luma change against the background. When the blob's luma change is clear, the
        centre is weighted by it instead of by ``score``: compressed video stores colour at half
        resolution (4:2:0), so a colour-weighted centre of a 2-3 px disc snaps to the chroma
        grid, while luma is sampled at every pixel. Only the luma change of the blob's own sign
        counts (a bright disc's dark shadow does not pull the centre).
    floor : float, optional
        Score of the background (noise level) subtracted before weighting; default half the
        threshold. The weights stay linear in the disc's coverage of a pixel (and of a 2x2
        chroma block, which the region includes), so the centre is not pulled to pixel or
        chroma-block centres.

    Returns
    -------
    list of blobs (centre (2,) full-image pixels, area, strength), strongest first.
    """
    mask = (score > threshold).astype(np.uint8)
    count, labels, stats, _ = cv2.connectedComponentsWithStats(mask, connectivity=8)
    blobs = []
    floor = 0.5 * threshold if floor is None else float(floor)
    weight_all = np.clip(score - floor, 0.0, None)
    for label in range(1, count):
        x, y, w, h, area = stats[label]
        if area < min_area or area > max_area:
            continue
        # weighted centre over the blob grown by two pixels, so the anti-aliased rim and the
        # partly covered chroma blocks count
        x0, y0 = max(x - 2, 0), max(y - 2, 0)
        x1, y1 = min(x + w + 2, score.shape[1]), min(y + h + 2, score.shape[0])
        core = labels[y0:y1, x0:x1] == label
        region = cv2.dilate(core.astype(np.uint8), np.ones((5, 5), np.uint8)).astype(bool)
        weights = np.where(region, weight_all[y0:y1, x0:x1], 0.0)
        if luma is not None:
            change = luma[y0:y1, x0:x1]
            sign = 1.0 if change[core].sum() >= 0 else -1.0
            signed = np.where(region, np.clip(sign * change, 0.0, None), 0.0)
            # trust luma only when it carries the disc's contrast (not for a disc of the grass' brightness)
            if signed.max() > 0.5 * float(score[y0:y1, x0:x1][core].max()):
                weights = np.clip(signed - 0.1 * signed.max(), 0.0, None)
        total = float(weights.sum())
        if total <= 0:
            continue
        vv, uu = np.mgrid[y0:y1, x0:x1]
        centre = np.array([(weights * uu).sum() / total + origin[0], (weights * vv).sum() / total + origin[1]])
        strength = float(np.clip(score[y0:y1, x0:x1] - threshold, 0, None)[region].sum())
        blobs.append(_Blob(centre, int(area), strength))
    blobs.sort(key=lambda b: -b.strength)
    return blobs


def _robust_threshold(score: np.ndarray, settings: DroneTrackSettings) -> tuple[float, float]:
    """(detection threshold, background level) of a score image from its median and MAD."""
    sample = score[:: max(1, score.shape[0] // 64), :: max(1, score.shape[1] // 64)]
    median = float(np.median(sample))
    mad = float(np.median(np.abs(sample - median)))
    return max(settings.min_contrast, median + settings.threshold_sigma * 1.4826 * mad), median


# ------------------------------------------------------------------------------------ frames
def _frame_source(video: Any, start: float | None, stop: float | None) -> Iterable[tuple[int, float, np.ndarray]]:
    """(index, pts, picture) from a video path (the decoded ``av.VideoFrame``, converted only where
    the tracker looks), or from a sequence of BGR images (pts = index / fps given; an image may be
    an ``_ArrayPicture`` that carries its picture type)."""
    if isinstance(video, (str, os.PathLike)):
        from trackkit.video import read_frames

        return ((f.index, f.pts, f.image) for f in read_frames(video, start=start, stop=stop, strict=False, raw=True))
    if isinstance(video, tuple) and len(video) == 2:
        images, pts = video
        return ((i, float(p), img if isinstance(img, _ArrayPicture) else np.asarray(img))
                for i, (img, p) in enumerate(zip(images, pts))
                if (start is None or p >= start) and (stop is None or p < stop))
    raise TypeError(f"video: expected a video path or (images, pts), got {type(video).__name__}")


def _frame_count_hint(video: Any) -> int | None:
    if isinstance(video, (str, os.PathLike)):
        try:
            from trackkit.video import probe

            return probe(video).frame_count
        except ValueError:
            return None
    return len(video[0])


class _Warp:
    """Maps a region of frame k into reference frame r through the ground (local homography)."""

    def __init__(self, ground_map: Any) -> None:
        self.ground_map = ground_map

    def patch(self, reference: Any, k: int, r: int, roi: tuple[int, int, int, int]) -> np.ndarray | None:
        """The reference frame's picture of the ground under ``roi`` of frame k, (h, w, 3) BGR.

        Only the reference's box around the warped region is converted and sampled (a margin
        of 2 px for the bilinear interpolation; clipped to the picture, where the border is
        replicated as for the whole picture).
        """
        x0, y0, x1, y1 = roi
        corners = np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]], dtype=np.float64)
        ground = self.ground_map.pixel_to_field(k, corners, 0.0)
        in_ref = self.ground_map.field_to_pixel(r, ground)
        if not np.all(np.isfinite(in_ref)):
            return None
        height, width = reference.shape[:2]
        lo = np.floor(in_ref.min(axis=0)).astype(int) - 2
        hi = np.ceil(in_ref.max(axis=0)).astype(int) + 3
        bx0, by0 = min(max(int(lo[0]), 0), width - 1), min(max(int(lo[1]), 0), height - 1)
        bx1, by1 = max(min(int(hi[0]), width), bx0 + 1), max(min(int(hi[1]), height), by0 + 1)
        # homography: ROI pixel (relative) -> pixel of the reference box
        H = cv2.getPerspectiveTransform((corners - [x0, y0]).astype(np.float32),
                                        (in_ref - [bx0, by0]).astype(np.float32))
        return cv2.warpPerspective(reference.bgr((bx0, by0, bx1, by1)), H, (x1 - x0, y1 - y0),
                                   flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP, borderMode=cv2.BORDER_REPLICATE)


def _clip_roi(centre: np.ndarray, half: float, size: tuple[int, int]) -> tuple[int, int, int, int] | None:
    w, h = size
    x0, y0 = int(math.floor(centre[0] - half)), int(math.floor(centre[1] - half))
    x1, y1 = int(math.ceil(centre[0] + half)) + 1, int(math.ceil(centre[1] + half)) + 1
    x0, y0, x1, y1 = max(x0, 0), max(y0, 0), min(x1, w), min(y1, h)
    if x1 - x0 < 4 or y1 - y0 < 4:
        return None
    return x0, y0, x1, y1


def _score_roi(image: np.ndarray, buffer: dict[int, np.ndarray], warp: _Warp, k: int, roi,
               settings) -> tuple[np.ndarray, np.ndarray] | None:
    """(score, signed luma change) of a region of frame k against the earlier frames."""
    references = {k - d: buffer[k - d] for d in sorted(settings.reference_offsets) if (k - d) in buffer}
    return _score_against(image, references, warp, k, roi, settings)


def _score_against(image: np.ndarray, references: dict[int, np.ndarray], warp: _Warp, k: int, roi,
                   settings) -> tuple[np.ndarray, np.ndarray] | None:
    """(score, signed luma change) of a region of frame k against the given frames (the
    minimum over them; the luma change against the first)."""
    current = image.bgr(roi)
    score = luma = None
    for r, reference in references.items():
        patch = warp.patch(reference, k, r, roi)
        if patch is None:
            continue
        s, change = _score_and_luma(current, patch, settings.shadow_factor_min)
        if score is None:
            score, luma = s, change
        else:
            np.minimum(score, s, out=score)
    if score is None:
        return None
    return score, luma


# ------------------------------------------------------------------------------------ motion
def _predict(times: Sequence[float], points: Sequence[np.ndarray], at: float, degree_max: int = 2,
             outlier_px: float = 2.0) -> np.ndarray:
    """Position at time ``at`` from a polynomial fit of recent detections (the worst point is
    dropped when it misses the fit by more than ``outlier_px``: a compression ghost or a
    distractor accepted once must not steer the gate)."""
    t = np.asarray(times, dtype=np.float64)
    p = np.asarray(points, dtype=np.float64)
    if len(t) == 1:
        return p[0]
    t0 = t[-1]
    for _ in range(2):
        degree = min(degree_max, len(t) - 1) if len(t) >= 4 else 1
        coef = np.polyfit(t - t0, p, degree)
        if len(t) < 5:
            break
        residual = np.linalg.norm(np.vander(t - t0, degree + 1) @ coef - p, axis=1)
        worst = int(np.argmax(residual))
        if residual[worst] <= outlier_px:
            break
        t, p = np.delete(t, worst), np.delete(p, worst, axis=0)
    powers = np.array([(at - t0) ** (degree - i) for i in range(degree + 1)])
    return powers @ coef


def _judge_weak(pts: np.ndarray, pixels: np.ndarray, found: np.ndarray, weak: np.ndarray,
                max_median_px: float = 0.6) -> tuple[np.ndarray, str]:
    """Keep B-frame detections only if they agree with the I/P-frame ones.

    Each B-frame detection is compared with a local quadratic through the neighbouring I/P
    detections; when their median miss exceeds ``max_median_px`` the clip's B-frames are not to
    be trusted (low bitrate: the encoder moved the disc with a reference block) and all are
    dropped, otherwise only those missing by more than 3x that.
    """
    found = found.copy()
    strong = np.flatnonzero(found & ~weak)
    candidates = np.flatnonzero(found & weak)
    misses = np.full(len(found), np.nan)
    for i in candidates:
        order = np.argsort(np.abs(pts[strong] - pts[i]))[:6]
        neighbours = strong[order]
        t = pts[neighbours] - pts[i]
        if (t < 0).sum() == 0 or (t > 0).sum() == 0:
            continue
        coef = np.polyfit(t, pixels[neighbours], 2 if len(neighbours) >= 5 else 1)
        misses[i] = float(np.linalg.norm(coef[-1] - pixels[i]))
    tested = np.isfinite(misses)
    if not tested.any():
        return found, ""
    median = float(np.median(misses[tested]))
    if median > max_median_px:
        found[candidates] = False
        return found, (f"B-frame detections dropped (median {median:.1f} px off the I/P-frame track: "
                       "compression moves the disc in B-frames)")
    found[tested & (misses > 3 * max_median_px)] = False
    return found, ""


def _reject_outliers(pts: np.ndarray, pixels: np.ndarray, found: np.ndarray, threshold_px: float,
                     keep_last: int) -> np.ndarray:
    """``found`` without detections that miss a quadratic through their neighbours.

    Leave-one-out: each detection is compared with a fit to up to four detections on either
    side (the last ``keep_last`` ones, the landing, are neither tested nor used: the stop is a
    kink no polynomial follows).
    """
    found = found.copy()
    n_flight = len(found) - keep_last
    for _ in range(2):
        index = np.flatnonzero(found[:n_flight])
        rejected = []
        for j, i in enumerate(index):
            neighbours = np.concatenate([index[max(j - 4, 0):j], index[j + 1:j + 5]])
            if len(neighbours) < 4:
                continue
            t = pts[neighbours] - pts[i]
            degree = 2 if (t < 0).sum() >= 2 and (t > 0).sum() >= 2 else 1
            coef = np.polyfit(t, pixels[neighbours], degree)
            if np.linalg.norm(coef[-1] - pixels[i]) > threshold_px:
                rejected.append(i)
        if not rejected:
            break
        found[rejected] = False
    return found


def _pixel_scale(ground_map: Any, k: int, pixel: np.ndarray) -> float:
    """m per pixel on the ground around ``pixel`` in frame k."""
    pts = np.array([pixel, pixel + [1.0, 0.0], pixel + [0.0, 1.0]])
    xy = ground_map.pixel_to_field(k, pts, 0.0)
    return float(0.5 * (np.linalg.norm(xy[1] - xy[0]) + np.linalg.norm(xy[2] - xy[0])))


# ------------------------------------------------------------------------------------ tracking
def track_drone_path(
    video: Any,
    ground_map: Any,
    *,
    height: HeightProfile = None,
    release_xy: Sequence[float] = (0.0, 0.0),
    release_height: float = 1.5,
    start: float | None = None,
    stop: float | None = None,
    settings: DroneTrackSettings | None = None,
    progress: bool | str = False,
    markers: Sequence[Sequence[float]] | None = None,
) -> DronePath:
    """Track the disc in a drone clip and map its path to the field.

    Parameters
    ----------
    video : str or os.PathLike, or (images, pts)
        The drone clip (decoded with its real timestamps), or BGR images (H, W, 3) with their
        times in s.
    ground_map : calibration.drone.DroneGroundMap
        Per-frame mapping of this clip's pixels to the field (``pixel_to_field(k, px, height)``
        and ``field_to_pixel(k, xyz)``); frame indices are the video's.
    height : None, float, callable or (t, z)
        Disc height for the parallax correction: None uses ``release_height`` throughout (a
        first guess; see :meth:`DronePath.with_height`), a float in m, ``f(tau) -> z`` with
        ``tau`` s since release, or a simulated path's ``(t, z)`` arrays (s since release, m).
    release_xy : (2,) field m
        The release point (the field origin by definition of the field frame).
    release_height : float
        m, height at release (used before the release and without ``height``).
    start, stop : float, optional
        s, the stretch of the clip to read (default all of it).
    settings : DroneTrackSettings
    progress : bool or str
        Show a tqdm bar (a str is its label).
    markers : (M, 2) field m, optional
        Ground control markers (cones), never taken for the landed disc.

    Returns
    -------
    DronePath
        ``status`` is ``"ok"``, or says why not (``"not found"``, ``"lost"`` with a message
        naming the frame, ``"unreadable"``); expected failures are not raised.

    Raises
    ------
    TypeError
        ``video`` is neither a path nor (images, pts).
    """
    settings = settings or DroneTrackSettings()
    release_xy = np.asarray(release_xy, dtype=np.float64).reshape(2)
    label = str(video) if isinstance(video, (str, os.PathLike)) else "drone frames"
    try:
        source = iter(_frame_source(video, start, stop))
    except ValueError as exc:  # VideoError
        return DronePath.failed("unreadable", str(exc))
    total = _frame_count_hint(video)
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=total, desc=progress if isinstance(progress, str) else "drone", unit="frame",
                   leave=False, disable=None)
    # B-frames are known from the decoded pictures themselves (``pict_type``) as they come
    tracker = _DiscTracker(ground_map, release_xy=release_xy, release_height=release_height, settings=settings,
                           label=label, markers=None if markers is None else np.asarray(markers, float))
    try:
        for k, pts, image in source:
            if bar is not None:
                bar.update(1)
            if not tracker.step(k, pts, image):
                break
    except ValueError as exc:  # decoding problems surface as VideoError
        if not tracker.decoding_failed(exc):
            return DronePath.failed("unreadable", f"{label}: {exc}")
    finally:
        if bar is not None:
            bar.close()
        close = getattr(source, "close", None)
        if close is not None:
            close()
    return tracker.finish(ground_map, height)


class _DiscTracker:
    """The acquisition and tracking state of :func:`track_drone_path`, fed one frame at a time.

    ``step(k, pts, image)`` takes the frames in order (the ground map must already cover frame
    ``k``) and returns False once the track has ended (landing, lost, left the image);
    ``finish`` cleans the track and maps it to the field.
    """

    def __init__(self, ground_map: Any, *, release_xy: np.ndarray, release_height: float,
                 settings: DroneTrackSettings, label: str, markers: np.ndarray | None = None) -> None:
        self.ground_map = ground_map
        # (M, 2) field m of the ground control markers (cones): never a landed disc
        self.markers = np.zeros((0, 2)) if markers is None else np.asarray(markers, dtype=np.float64).reshape(-1, 2)
        self.release_xy = release_xy
        self.release_height = release_height
        self.settings = settings
        # the B-frames seen so far (their detections are trusted less), from the decoded pictures
        self.weak: set[int] = set()
        self.label = label
        self.warp = _Warp(ground_map)
        self.keep = max(settings.reference_offsets)
        self.buffer: dict[int, np.ndarray] = {}
        self.order: deque[int] = deque()
        self.size: tuple[int, int] | None = None
        # acquisition state
        self.chains: list[list[tuple[int, float, np.ndarray]]] = []
        self.acquire_ring: np.ndarray | None = None
        self.confirmed: list[tuple[int, float, np.ndarray]] | None = None
        # tracking state
        self.track: list[tuple[int, float, np.ndarray | None]] = []  # (frame, pts, pixel or None)
        self.missed = 0
        self.end_reason = ""
        self.landed = False
        self.frames_seen = 0
        # landing search (after a miss): the frames of the last detection as fixed background,
        # the stationary candidates seen against them, and whether the flight track is lost
        self.anchor: dict[int, np.ndarray] = {}
        self.candidates: list[dict] = []
        # every blob of the landing search since the last detection, (frame, pts, field xy at z = 0):
        # a stationary candidate that the disc is seen moving on from is a compression ghost
        self.corridor: list[tuple[int, float, np.ndarray]] = []
        # the same blobs with their pixels, (frame, pts, pixel, field xy at z = 0), of the last
        # three frames: three in a row moving on at flight speed are the disc, found again
        self.flying: list[tuple[int, float, np.ndarray, np.ndarray]] = []
        self.resumed: list[int] = []
        # frames whose detection was the landing hypothesis of _track_step (not the gated prediction)
        self.hypotheses: list[int] = []
        self.keyframes: set[int] = set()
        self.lost = False
        self.note = ""
        self.done = False

    @property
    def acquired(self) -> bool:
        return self.confirmed is not None

    def step(self, k: int, pts: float, image: Any) -> bool:
        """Process frame ``k`` (a BGR or grey array, or a decoded ``av.VideoFrame``); False when
        the track has ended."""
        if self.done:
            return False
        settings, ground_map = self.settings, self.ground_map
        self.frames_seen += 1
        if k >= ground_map.frame_count:
            self.end_reason = f"the ground map covers frames 0..{ground_map.frame_count - 1} only"
            self.done = True
            return False
        image = _picture(image)
        if image.b_frame:
            self.weak.add(int(k))
        if image.key_frame:
            self.keyframes.add(int(k))
        if self.size is None:
            self.size = (image.shape[1], image.shape[0])
        buffer = self.buffer
        if any((k - d) in buffer for d in settings.reference_offsets):
            if self.confirmed is None:
                if self.acquire_ring is None:
                    self.acquire_ring = _acquisition_ring(self.release_xy, settings)
                self.confirmed = _acquire_step(image, buffer, self.warp, ground_map, k, pts, self.chains,
                                               self.acquire_ring, self.release_xy, self.release_height, self.size,
                                               settings)
                if self.confirmed is not None:
                    self.track = [(f, p, px) for f, p, px in self.confirmed]
                    self.missed = 0
                    self._set_anchor(k, image)
            elif self.lost:
                # the flight track is lost: only the landed disc is looked for
                self.track.append((k, pts, None))
                if self._landing_step(k, pts, image):
                    return False
                held = any(c.get("held") and pts - c["first_pts"] <= settings.landing_search for c in self.candidates)
                if pts - _last_found(self.track)[1] > settings.landing_search and not held:
                    self.end_reason += f"; no landed disc found within {settings.landing_search:g} s"
                    self.done = True
                    return False
            else:
                track = self.track
                status = _track_step(image, buffer, self.warp, ground_map, k, pts, track, self.missed, self.size,
                                     settings, self.weak, k in self.weak, self.release_xy)
                if status == "landing?":
                    # a blob on the way back to the last detection, taken for the disc landed while
                    # unseen: a landing only once the stop is seen (see finish)
                    self.hypotheses.append(int(k))
                    status = "found"
                candidate = None
                if status == "found" and self.candidates:
                    candidate, match_m, xy = self._candidate_at(k, track[-1][2])
                if candidate is not None:
                    # the flight tracker found the disc where the landing search sees a stationary
                    # candidate: the disc lies there, and the rolling background it is found against
                    # has it in its earlier frames too (a jittery, partial residual that may not show
                    # a stop). The frame counts for the candidate instead of restarting the search
                    # with the landed disc in its fixed background (sample_102/03: found in frames
                    # 170, 174, 175, 178-181 after its landing at 168, each restarting the search,
                    # until the clip ended "before the disc stopped"); a stop seen by the flight
                    # tracker still ends the track as before
                    candidate["points"].append(xy)
                    candidate["xy"] = np.mean(candidate["points"], axis=0)
                    candidate["last"] = k
                    candidate["held"] &= k not in self.keyframes
                    if self._end_if_stopped(track, ground_map):
                        return False
                    flight = [e for e in track if e[2] is not None and e[0] < candidate["first"]]
                    if flight:
                        last_frame, _, last_px = flight[-1]
                        last_xy = ground_map.pixel_to_field(last_frame, last_px[None], 0.0)[0]
                        if self._confirm_landing(last_frame, last_xy, match_m):
                            return False
                elif status == "found":
                    self.missed = 0
                    self.candidates = []
                    self.corridor = []
                    self.flying = []
                    self._set_anchor(k, image)
                    if self._end_if_stopped(track, ground_map):
                        return False
                elif status == "missed":
                    self.missed += 1
                    if self._landing_step(k, pts, image):
                        return False
                    if self.missed > settings.max_missed:
                        last = _last_found(track)
                        self.end_reason = f"disc lost after frame {last[0]} (not seen for {self.missed} frames)"
                        logger.debug("%s: %s; looking for the landed disc", self.label, self.end_reason)
                        self.lost = True
                else:  # left the image
                    self.end_reason = f"disc left the image after frame {_last_found(track)[0]}"
                    self.done = True
                    return False
        buffer[k] = image
        self.order.append(k)
        while self.order and self.order[0] < k - self.keep:
            buffer.pop(self.order.popleft(), None)
        return True

    def _end_if_stopped(self, track: list, ground_map: Any) -> bool:
        """End the track where the disc came to rest, if the detections show it stopped.

        Returns
        -------
        bool
            True when the disc landed: the detections after its stop are dropped and tracking is done.
        """
        stop = _stopped(track, ground_map, self.settings)
        if stop is None:
            return False
        self.landed = True
        del track[stop + 1:]
        self.done = True
        return True

    def _set_anchor(self, k: int, image: np.ndarray) -> None:
        """Keep frame k (the disc detected) and its references as the landing search's background."""
        self.anchor = {k: image}
        self.anchor.update({k - d: self.buffer[k - d] for d in sorted(self.settings.reference_offsets)
                            if (k - d) in self.buffer})

    def _landing_step(self, k: int, pts: float, image: np.ndarray) -> bool:
        """Look for the landed disc in frame k after the flight track missed it; True once found.

        A disc too faint to follow in flight (edge-on, the grass' brightness) is often plain again
        once it lies on the grass, but the tracker's rolling background (``k - d``) absorbs a
        stationary disc within a few frames. Here the background is fixed: the frames of the last
        detection (the minimum over them removes the disc's own ghosts), so a landed disc scores
        in every later frame. Candidates are blobs in a corridor along the extrapolation of the
        last detections bent with their curvature (:func:`_landing_curve`; length: the last speed
        times the time since, +15 %; half-width ``landing_spread`` of the distance along it),
        seen by every anchor frame (:meth:`_inside_anchor`); three of them moving on at flight
        speed in consecutive frames are the disc still flying, and the flight track is taken up
        again from them (:meth:`_resume_flight`). One candidate seen at the same ground point in
        ``landing_frames`` frames is the landed disc, and the first frame it was seen in is the
        landing, unless the disc is seen moving on from it (:meth:`_moving_on`): a disc still in
        flight leaves a stationary ghost where a keyframe (or another reference frame) caught it,
        which the encoder copies into the following frames at a low bitrate. A candidate first
        seen in a keyframe is held until a later keyframe shows it too (the search goes on for
        up to ``landing_search`` after it appeared): a faint flying disc may be seen in keyframes
        only, its ghost then lasts until the next keyframe renews the picture, a landed disc
        stays.
        """
        settings, ground_map, track = self.settings, self.ground_map, self.track
        found = [(f, p, px) for f, p, px in track if px is not None]
        strong = [entry for entry in found if entry[0] not in self.weak]
        model = (strong if len(strong) >= 3 else found)[-settings.model_points:]
        if len(model) < 3 or len(self.anchor) < 2 or self.size is None:
            return False
        times = np.array([p for _, p, _ in model])
        points = np.array([px for _, _, px in model])
        velocity = np.polyfit(times - times[-1], points, 1)[0]  # px/s
        last_pts, last_px = found[-1][1], found[-1][2]
        elapsed = min(pts - last_pts, settings.landing_search)
        curve = _landing_curve(found, velocity, elapsed, settings)
        length = float(np.linalg.norm(np.diff(curve, axis=0), axis=1).sum())
        scale = _pixel_scale(ground_map, k, last_px)
        margin = settings.gate_m / scale + 3.0
        half = settings.landing_spread * length + margin
        lo, hi = curve.min(axis=0) - half, curve.max(axis=0) + half
        roi = _clip_roi((lo + hi) / 2, float(np.max(hi - lo)) / 2, self.size)
        if roi is None:
            return False
        scored = _score_against(image, self.anchor, self.warp, k, roi, settings)
        if scored is None:
            return False
        score, luma = scored
        threshold, floor = _robust_threshold(score, settings)
        disc_area = math.pi * (settings.disc_diameter / 2 / scale) ** 2
        blobs = detect_blobs(score, threshold, origin=(roi[0], roi[1]), min_area=1,
                             max_area=int(12 * disc_area + 30), luma=luma, floor=floor)[:20]
        match_m = max(settings.outlier_m, 1.5 * scale)
        seen = []
        # a disc flying on lands ahead of its last detection: a stationary blob behind it (by more
        # than a candidate's extent) is a ghost of the disc where it flew (train_505/03: 6 px
        # behind, 'landed' there 15 m short after it left the image)
        behind = max(2.0, match_m / scale)
        for blob in blobs:
            along, across = _along_curve(blob.centre, curve)
            if not (-behind <= along <= length + margin and across <= settings.landing_spread * max(along, 0) + margin):
                continue
            xy = ground_map.pixel_to_field(k, blob.centre[None], 0.0)[0]
            if np.linalg.norm(xy - self.release_xy) <= settings.thrower_radius:
                continue
            if not self._inside_anchor(k, blob.centre, xy):
                continue
            if len(self.markers) and np.min(np.linalg.norm(self.markers - xy, axis=1)) <= settings.marker_radius:
                continue
            self.corridor.append((k, pts, xy))
            self.flying.append((k, pts, blob.centre, xy))
            match = min(self.candidates, key=lambda c: float(np.linalg.norm(c["xy"] - xy)), default=None)
            if match is not None and np.linalg.norm(match["xy"] - xy) <= match_m and match["last"] != k:
                match["points"].append(xy)
                match["xy"] = np.mean(match["points"], axis=0)
                match["last"] = k
                match["held"] &= k not in self.keyframes
            else:
                match = {"first": k, "first_pts": pts, "xy": xy, "points": [xy], "last": k,
                         "held": k in self.keyframes}
                self.candidates.append(match)
            seen.append(match)
        # a landed disc stays visible against the fixed background; a candidate missed twice is not it
        self.candidates = [c for c in self.candidates if k - c["last"] <= 2]
        last_frame = found[-1][0]
        last_xy = ground_map.pixel_to_field(last_frame, last_px[None], 0.0)[0]
        self.flying = [entry for entry in self.flying if entry[0] >= k - 2]
        if self._resume_flight(k, image, last_xy, float(np.linalg.norm(velocity)) * scale, scale):
            return False
        return self._confirm_landing(last_frame, last_xy, match_m)

    def _resume_flight(self, k: int, image: Any, last_xy: np.ndarray, last_speed: float, scale: float) -> bool:
        """Take up the flight track again where the landing search sees the disc flying on.

        Against the fixed background of the landing search a faint disc can still score where
        the rolling background (``k - 4``, ``k - 8``) loses it: its picture there overlaps its
        own earlier, as faint, pictures (other_304: a dull red disc lost after 7 detections at
        frame 35, seen in the corridor in frames 37-45 moving on at 17 m/s, while a stationary
        blob it flew past was taken for its landing at frame 42, 59 m short). Three corridor
        blobs in frames ``k - 2``, ``k - 1``, ``k`` are the disc when each step moves away from
        the last detection ``last_xy`` (field m, z = 0) at ``min_speed`` up to 1.15 times the
        last speed ``last_speed`` (m/s; + 2 m/s) and the two steps agree as in the acquisition
        (constant velocity within 15 % plus 1.5 px, ``scale`` m/px). They go into the track
        as detections and the flight tracking goes on from frame k.

        Returns
        -------
        bool
            True when the track was taken up again.
        """
        settings = self.settings
        by_frame = {f: [e for e in self.flying if e[0] == f] for f in (k - 2, k - 1, k)}
        if not all(by_frame.values()):
            return False
        fastest = 1.15 * last_speed + 2.0

        def flying_on(p, q):
            """(dt, step, speed) from blob p to blob q when q is at flight speed and farther
            from the last detection than p, else None."""
            dt = q[1] - p[1]
            step = q[3] - p[3]
            speed = float(np.linalg.norm(step)) / max(dt, 1e-9)
            if not settings.min_speed <= speed <= fastest:
                return None
            if not np.linalg.norm(p[3] - last_xy) < np.linalg.norm(q[3] - last_xy):
                return None
            return dt, step, speed

        best = None
        for a in by_frame[k - 2]:
            for b in by_frame[k - 1]:
                first = flying_on(a, b)
                if first is None:
                    continue
                dt1, step1, speed1 = first
                for c in by_frame[k]:
                    second = flying_on(b, c)
                    if second is None:
                        continue
                    dt2 = second[0]
                    miss = float(np.linalg.norm(c[3] - (b[3] + step1 * dt2 / max(dt1, 1e-9))))
                    if miss > 0.15 * speed1 * dt2 + 1.5 * scale:
                        continue
                    if best is None or miss < best[0]:
                        best = (miss, (a, b, c))
        if best is None:
            return False
        index = {f: i for i, (f, _, _) in enumerate(self.track)}
        chain = best[1]
        if not all(e[0] in index for e in chain):
            return False
        for f, p, pixel, _ in chain:
            self.track[index[f]] = (f, p, np.asarray(pixel, dtype=np.float64))
        logger.debug("%s: the disc found flying on at frames %d-%d in the landing search (lost after frame %d)",
                     self.label, chain[0][0], k, _last_found(self.track[:index[chain[0][0]]])[0])
        self.resumed.append(int(chain[0][0]))
        self.missed = 0
        self.lost = False
        self.end_reason = ""
        self.candidates = []
        self.corridor = []
        self.flying = []
        self._set_anchor(k, image)
        return True

    def _confirm_landing(self, last_frame: int, last_xy: np.ndarray, match_m: float) -> bool:
        """Take the landing search's best confirmed candidate as the landing; True if there is one.

        A candidate is confirmed once seen in ``landing_frames`` frames, unless it is a ghost
        (:meth:`_moving_on`) or held for a later keyframe. ``last_frame`` and ``last_xy`` (field m,
        z = 0) are the flight's last detection, ``match_m`` (m) a candidate's extent.
        """
        confirmed = []
        for c in self.candidates:
            if len(c["points"]) < self.settings.landing_frames or c.get("ghost") or c["held"]:
                continue
            if self._moving_on(c, last_xy, match_m):
                c["ghost"] = True  # kept (so its blobs match it) but never the landing
                logger.debug("%s: stationary blob first seen at frame %d is a ghost: the disc moves on from it",
                             self.label, c["first"])
                continue
            confirmed.append(c)
        if not confirmed:
            return False
        best = min(confirmed, key=lambda c: (c["first"], -len(c["points"])))
        first = best["first"]
        # the last detection already on the landing spot: the disc stopped there
        if np.linalg.norm(last_xy - best["xy"]) <= match_m:
            first = last_frame
        index = next(i for i, (f, _, _) in enumerate(self.track) if f == first)
        pixel = self.ground_map.field_to_pixel(first, best["xy"][None])[0]
        self.track[index] = (first, self.track[index][1], pixel)
        del self.track[index + 1:]
        if first > last_frame + 1:
            self.note = (f"landing found at frame {first} after the disc was lost in flight after frame "
                         f"{last_frame} (frames {last_frame + 1}..{first - 1} not tracked)")
        else:
            self.note = f"landing found at frame {first} against the frames of the last detection"
        logger.debug("%s: %s", self.label, self.note)
        self.landed = True
        self.done = True
        return True

    def _candidate_at(self, k: int, pixel: np.ndarray) -> tuple[dict | None, float, np.ndarray]:
        """(the landing candidate, not a ghost, that ``pixel`` of frame k lies on, or None; a
        candidate's extent in m; the pixel's field point at z = 0)."""
        scale = _pixel_scale(self.ground_map, k, pixel)
        match_m = max(self.settings.outlier_m, 1.5 * scale)
        xy = self.ground_map.pixel_to_field(k, np.asarray(pixel, dtype=np.float64)[None], 0.0)[0]
        near = [c for c in self.candidates if not c.get("ghost") and np.linalg.norm(c["xy"] - xy) <= match_m]
        return min(near, key=lambda c: float(np.linalg.norm(c["xy"] - xy)), default=None), match_m, xy

    def _inside_anchor(self, k: int, pixel: np.ndarray, xy: np.ndarray) -> bool:
        """Whether frame k and every anchor frame see the ground point ``xy`` (field m, z = 0; at
        ``pixel`` in frame k) at least ``_EDGE_PX`` inside their picture.

        Where a drifting drone brings new ground in at the image's edge, the anchor frames did
        not see it: their patch there is the replicated border, and the residual against it is
        a stationary blob along the edge (other_305: the bottom edge, v = 718 of 720, taken for
        the landing 6.5 m from it).
        """
        w, h = self.size

        def inside(px: np.ndarray) -> bool:
            return bool(_EDGE_PX <= px[0] <= w - 1 - _EDGE_PX and _EDGE_PX <= px[1] <= h - 1 - _EDGE_PX)

        if not inside(pixel):
            return False
        for r in self.anchor:
            if r == k:
                continue
            seen = self.ground_map.field_to_pixel(r, xy[None])[0]
            if not (np.all(np.isfinite(seen)) and inside(seen)):
                return False
        return True

    def _moving_on(self, candidate: dict, last_xy: np.ndarray, match_m: float) -> bool:
        """Whether the disc is seen moving on from a stationary landing ``candidate``.

        In at least two frames after the candidate was first seen, a corridor blob lies farther
        from the last detection ``last_xy`` (field m at z = 0) than the candidate, and the blobs'
        mean velocities since the candidate's first frame agree within 25 % at a flight speed
        (``min_speed``..``max_speed``, m/s on the ground): the disc flew on while a ghost of it
        stayed behind. ``match_m`` (m) is the candidate's own extent. A landed disc has nothing
        leaving it along the flight line; the thrower and other movers are outside the corridor
        or not as fast.
        """
        settings = self.settings
        origin, t0 = candidate["xy"], candidate["first_pts"]
        reach = float(np.linalg.norm(origin - last_xy))
        velocities: list[tuple[int, np.ndarray]] = []
        for f, p, xy in self.corridor:
            dt = p - t0
            if f <= candidate["first"] or dt <= 0:
                continue
            step = xy - origin
            distance = float(np.linalg.norm(step))
            if distance <= match_m or float(np.linalg.norm(xy - last_xy)) <= reach:
                continue
            if settings.min_speed <= distance / dt <= settings.max_speed:
                velocities.append((f, step / dt))
        for i, (fa, va) in enumerate(velocities):
            for fb, vb in velocities[i + 1:]:
                if fb != fa and np.linalg.norm(va - vb) <= 0.25 * max(np.linalg.norm(va), np.linalg.norm(vb)):
                    return True
        return False

    def decoding_failed(self, exc: Exception) -> bool:
        """Note a decoding error; False when nothing was acquired (the clip is unreadable)."""
        self.done = True
        if self.confirmed is None:
            return False
        self.end_reason = f"decoding stopped: {exc}"
        return True

    def finish(self, ground_map: Any, height: HeightProfile) -> DronePath:
        """The cleaned track mapped to the field through ``ground_map`` (a failed path if none)."""
        settings, release_xy, label = self.settings, self.release_xy, self.label
        if self.confirmed is None:
            return DronePath.failed("not found", (
                f"{label}: no disc found leaving the release point in {self.frames_seen} frames "
                f"(searched {settings.acquire_radius:g} m around ({release_xy[0]:g}, {release_xy[1]:g}))"))
        track, weak, landed = self.track, self.weak, self.landed
        # trim trailing misses; after a stop keep the first stationary frame as the landing
        while track and track[-1][2] is None:
            track.pop()
        frames = np.array([f for f, _, _ in track], dtype=int)
        pts = np.array([p for _, p, _ in track], dtype=np.float64)
        pixels = np.array([px if px is not None else (np.nan, np.nan) for _, _, px in track], dtype=np.float64)
        found = np.isfinite(pixels[:, 0])
        is_weak = np.array([int(f) in weak for f in frames])
        # the landing was confirmed in later frames (stationary against a fixed background, or by
        # the stop), so it is not a lone B-frame picture: judged with the flight's B-frame
        # detections it could be dropped, cutting the path short of its landing yet "landed";
        # nor is it a neighbour of theirs (the stop is a kink no quadratic follows)
        landing = bool(landed and found[-1])
        flight = found.copy()
        flight[-1] &= not landing
        weak_note = ""
        if (flight & is_weak).any() and (flight & ~is_weak).sum() >= 8:
            flight, weak_note = _judge_weak(pts, pixels, flight, is_weak)
            found = flight
            found[-1] |= landing
            pixels[~found] = np.nan
        if found.sum() >= 8:
            middle = pixels[found][len(pixels[found]) // 2]
            scale = _pixel_scale(ground_map, int(frames[found][len(pixels[found]) // 2]), middle)
            cleaned = _reject_outliers(pts, pixels, found, max(2.0, settings.outlier_m / scale), 1 if landed else 0)
            if (cleaned != found).any():
                logger.debug("%s: %d detections inconsistent with their neighbours dropped (frames %s)", label,
                             int((found & ~cleaned).sum()), frames[found & ~cleaned].tolist())
            pixels[~cleaned] = np.nan
            found = cleaned
        if not landed and self.hypotheses and found.any():
            # the track ended on detections taken for a landing (a blob near the last detection
            # after a miss) that was never seen to stop, nor did the disc fly on from there: not the
            # disc (train_505/03: a stationary ghost 3 px behind the disc's last detection, 4 frames
            # before it left the image, 'found' twice and left as the path's end, 2 m off it)
            start = int(np.searchsorted(frames, self.hypotheses[-1]))
            if int(found[start:].sum()) < settings.model_points:
                logger.debug("%s: unconfirmed landing detections dropped (frames %s)", label,
                             frames[start:][found[start:]].tolist())
                found[start:] = False
                pixels[~found] = np.nan
        # the path ends at its last kept detection (a rejected one is not where the disc was lost)
        end = int(np.flatnonzero(found)[-1]) + 1 if found.any() else len(found)
        if landed and end < len(found):
            # the landing detection itself was dropped: the path's end is not where it landed
            landed = False
            self.end_reason = self.end_reason or f"landing at frame {int(frames[-1])} dropped as inconsistent"
        frames, pts, pixels, found = frames[:end], pts[:end], pixels[:end], found[:end]
        if landed:
            message = self.note
        else:
            message = (self.end_reason or "the clip ended before the disc stopped") + ": landing not seen"
            # the last kept detection can come before the frame the tracker says it lost the disc
            # after: detections past it were dropped as inconsistent with the flight
            message += (f" (the path ends at its last kept detection, frame {int(frames[found][-1])})"
                        if found.any() else "")

        if self.resumed:
            resumed = (f"disc found again flying on at frame{'s' if len(self.resumed) > 1 else ''} "
                       f"{', '.join(map(str, self.resumed))} after it was lost")
            message = "; ".join(m for m in (resumed, message) if m)
        if weak_note:
            message = "; ".join(m for m in (message, weak_note) if m)
        path = DronePath(t=np.full(len(frames), np.nan), xy=np.full((len(frames), 2), np.nan), pixels=pixels,
                         frames=frames, pts=pts, found=found, release_time=float("nan"), status="ok", message=message,
                         heights=np.zeros(len(frames)), xy_raw=np.full((len(frames), 2), np.nan),
                         release_point=release_xy, landed=landed)
        logger.info("%s: disc tracked over frames %d..%d (%d detections, %s)", label, frames[0], frames[-1],
                    found.sum(), "landed" if landed else message)
        return _map_path(path, ground_map, height, settings, self.release_height)


def _last_found(track):
    for entry in reversed(track):
        if entry[2] is not None:
            return entry
    return track[-1]


def _acquisition_ring(release_xy: np.ndarray, settings: DroneTrackSettings) -> np.ndarray:
    angles = np.linspace(0, 2 * np.pi, 24, endpoint=False)
    return release_xy + settings.acquire_radius * np.column_stack([np.cos(angles), np.sin(angles)])


def _acquire_step(image, buffer, warp, ground_map, k, pts, chains, ring, release_xy, release_height, size, settings):
    """Look for the disc around the release point; return the confirmed chain (or None)."""
    ring_px = ground_map.field_to_pixel(k, ring)
    ring_px = ring_px[np.all(np.isfinite(ring_px), axis=1)]
    if len(ring_px) < 3:
        return None
    x0, y0 = np.floor(ring_px.min(axis=0)).astype(int)
    x1, y1 = np.ceil(ring_px.max(axis=0)).astype(int)
    roi = (max(x0, 0), max(y0, 0), min(x1, size[0]), min(y1, size[1]))
    if roi[2] - roi[0] < 8 or roi[3] - roi[1] < 8:
        return None
    scored = _score_roi(image, buffer, warp, k, roi, settings)
    if scored is None:
        return None
    score, luma = scored
    threshold, floor = _robust_threshold(score, settings)
    centre_px = np.array([(roi[0] + roi[2]) / 2, (roi[1] + roi[3]) / 2])
    scale = _pixel_scale(ground_map, k, centre_px)
    disc_area = math.pi * (settings.disc_diameter / 2 / scale) ** 2
    blobs = detect_blobs(score, threshold, origin=(roi[0], roi[1]), min_area=1, max_area=int(12 * disc_area + 30),
                         luma=luma, floor=floor)
    candidates = []
    for blob in blobs[:40]:
        xy = ground_map.pixel_to_field(k, blob.centre[None], release_height)[0]
        distance = float(np.linalg.norm(xy - release_xy))
        if settings.thrower_radius < distance < settings.acquire_radius:
            candidates.append((blob, xy, distance))
    new_chains = []
    for blob, xy, distance in candidates:
        entry = (k, pts, blob.centre, xy, distance)
        extended = False
        for chain in chains:
            last = chain[-1]
            if last[0] != k - 1:
                continue
            dt = pts - last[1]
            if dt <= 0:
                continue
            step = xy - last[3]
            speed = float(np.linalg.norm(step)) / dt
            if not settings.min_speed <= speed <= settings.max_speed:
                continue
            if distance - last[4] < 0.6 * speed * dt:  # moving away from the release point
                continue
            if len(chain) >= 2:
                before = chain[-2]
                predicted = last[3] + (last[3] - before[3]) * dt / (last[1] - before[1])
                if np.linalg.norm(xy - predicted) > 0.15 * speed * dt + 1.5 * scale:
                    continue
            new_chains.append(chain + [entry])
            extended = True
        # a new chain starts where the disc leaves the thrower, not anywhere in the field
        if not extended and distance < settings.thrower_radius + settings.acquire_start:
            new_chains.append([entry])
    # chains not extended this frame are dropped (the disc is bright while it leaves the thrower)
    chains[:] = [c for c in new_chains][:200]
    complete = [c for c in chains if len(c) >= 3]
    if not complete:
        return None

    def miss_distance(chain):
        # distance of the release point from the chain's straight line
        a, b = chain[0][3], chain[-1][3]
        direction = (b - a) / max(np.linalg.norm(b - a), 1e-9)
        offset = release_xy - a
        return abs(direction[0] * offset[1] - direction[1] * offset[0])

    def steadiness(chain):
        # departure of the chain from constant velocity, m (a compression ghost of the disc at
        # its next position makes an uneven chain)
        xy = np.array([e[3] for e in chain])
        return float(np.linalg.norm(xy[2:] - 2 * xy[1:-1] + xy[:-2], axis=1).max())

    complete = [c for c in complete if miss_distance(c) < settings.acquire_miss]
    if not complete:
        return None
    best = min(complete, key=lambda c: steadiness(c) + 0.25 * miss_distance(c))
    logger.debug("acquired the disc at frame %d (%d candidate chains)", best[0][0], len(complete))
    return [(e[0], e[1], e[2]) for e in best]


def _landing_curve(found: Sequence[tuple[int, float, np.ndarray]], velocity: np.ndarray, elapsed: float,
                   settings: DroneTrackSettings, samples: int = 17) -> np.ndarray:
    """The axis of the landing search corridor: where the lost disc may have gone, (samples, 2) px.

    ``last + 1.15 v tau + a_perp (1.15 tau)**2 / 2`` for ``tau`` in ``[0, elapsed]`` s: the
    straight extrapolation of the last detections (``velocity``, px/s; +15 % along it, as the
    disc may slow down less than assumed) bent by the sideways part ``a_perp`` of the
    acceleration of a quadratic fit over the last ``curve_window`` s of detections (``found``:
    (frame, pts, pixel)), as a function of the distance along (``1.15 |v| tau``): the disc slows
    down, so it has turned that far at a shorter distance than the time would say. A disc lost
    late in its flight keeps turning (the fade): on the benchmark throws lost 0.8-2.6 s before
    landing, the landing lay 0.33-0.56 of the distance along a straight corridor off its axis
    (outside the former ``landing_spread`` of 0.3), on the side of the track's own curvature in
    every case, and 0.00-0.36 of the way off this curve. The bend is left out when the
    detections span less than half ``curve_window`` (the curvature is not measured), and capped
    at half the corridor's length sideways.

    Parameters
    ----------
    found : sequence of (frame, pts, pixel)
        The track's detections so far (pts in s, pixel (2,) px), the last one last.
    velocity : ndarray, shape (2,)
        px/s, the disc's image velocity at the last detection.
    elapsed : float
        s since the last detection (the corridor's reach in time).
    settings : DroneTrackSettings
    samples : int
        Points of the returned polyline.

    Returns
    -------
    ndarray, shape (samples, 2)
        px, from the last detection (``elapsed`` = 0: every sample there).
    """
    last_pts, last_px = found[-1][1], np.asarray(found[-1][2], dtype=np.float64)
    tau = np.linspace(0.0, max(float(elapsed), 0.0), samples)
    recent = [(p, px) for _, p, px in found if p >= last_pts - settings.curve_window]
    bend = np.zeros(2)
    speed = float(np.linalg.norm(velocity))
    if len(recent) >= 6 and last_pts - recent[0][0] >= 0.5 * settings.curve_window and speed > 0:
        t = np.array([p for p, _ in recent]) - last_pts
        acceleration = 2.0 * np.polyfit(t, np.array([px for _, px in recent]), 2)[0]  # px/s^2
        direction = velocity / speed
        bend = acceleration - (acceleration @ direction) * direction
        reach = 1.15 * speed * tau[-1]
        sideways = 0.5 * float(np.linalg.norm(bend)) * tau[-1] ** 2
        if sideways > 0.5 * reach:
            bend *= 0.5 * reach / sideways
    return last_px + 1.15 * tau[:, None] * velocity + 0.5 * (1.15 * tau[:, None]) ** 2 * bend


def _along_curve(point: np.ndarray, curve: np.ndarray) -> tuple[float, float]:
    """(distance along ``curve`` (M, 2) to the foot of ``point`` (2,), distance from it), px.

    Before the curve's start the distance along is negative (the straight line back)."""
    a, b = curve[:-1], curve[1:]
    ab = b - a
    length2 = np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-12)
    s = np.clip(np.einsum("ij,ij->i", point - a, ab) / length2, 0.0, 1.0)
    feet = a + s[:, None] * ab
    distance = np.linalg.norm(point - feet, axis=1)
    i = int(np.argmin(distance))
    cumulative = np.concatenate([[0.0], np.cumsum(np.sqrt(length2))])
    if i == 0 and s[0] == 0.0:
        # behind the start: signed distance along the first segment's direction
        first = ab[0] / math.sqrt(length2[0])
        offset = point - a[0]
        along = float(offset @ first)
        return along, abs(float(first[0] * offset[1] - first[1] * offset[0]))
    return float(cumulative[i] + s[i] * math.sqrt(length2[i])), float(distance[i])


def _segment_distance(points: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance of points (N, 2) from the segment a-b, pixels."""
    ab = b - a
    length2 = float(ab @ ab)
    if length2 < 1e-12:
        return np.linalg.norm(points - a, axis=1)
    s = np.clip((points - a) @ ab / length2, 0.0, 1.0)
    return np.linalg.norm(points - (a + s[:, None] * ab), axis=1)


def _track_step(image, buffer, warp, ground_map, k, pts, track, missed, size, settings,
                weak: set[int] = frozenset(), this_weak: bool = False,
                release_xy: np.ndarray = np.zeros(2)) -> str:
    found = [(f, p, px) for f, p, px in track if px is not None]
    strong = [entry for entry in found if entry[0] not in weak]
    # the motion model trusts I/P-frame detections; B-frame ones only while there are too few
    model = (strong if len(strong) >= 3 else found)[-settings.model_points:]
    times = [p for _, p, _ in model]
    points = [px for _, _, px in model]
    predicted = _predict(times, points, pts)
    last = points[-1]
    w, h = size
    scale = _pixel_scale(ground_map, k, np.clip(predicted, 0, [w - 1, h - 1]))
    gate = (settings.gate_m + settings.gate_growth_m * missed) / scale
    if this_weak:
        gate = min(gate, settings.gate_m / scale)
    # the disc has left once its predicted position is outside the picture by more than the
    # base gate: the gate grown by misses would keep the track open at the edge, where blobs the
    # disc left behind were taken for its landing (train_505/03 "landed" 15 m short, at the
    # bottom edge it flew out of 4 frames after its last detection)
    out = settings.gate_m / scale
    if not (-out < predicted[0] < w + out and -out < predicted[1] < h + out):
        return "left"
    # the region covers the prediction and, after a miss, the way back to the last detection
    # (a disc that landed while it was not seen stops somewhere on that stretch)
    lo = np.minimum(predicted, last) if missed else predicted
    hi = np.maximum(predicted, last) if missed else predicted
    roi = _clip_roi((lo + hi) / 2, float(np.max(hi - lo)) / 2 + gate + 6, size)
    if roi is None:
        return "left"
    scored = _score_roi(image, buffer, warp, k, roi, settings)
    if scored is None:
        track.append((k, pts, None))
        return "missed"
    score, luma = scored
    disc_area = math.pi * (settings.disc_diameter / 2 / scale) ** 2
    threshold, floor = _robust_threshold(score, settings)
    blobs = detect_blobs(score, threshold, origin=(roi[0], roi[1]), min_area=1, max_area=int(12 * disc_area + 30),
                         luma=luma, floor=floor)
    best = None
    best_cost = np.inf
    for blob in blobs:
        distance = float(np.linalg.norm(blob.centre - predicted))
        if distance > gate:
            continue
        cost = (distance / gate) ** 2 - 0.25 * math.log1p(blob.strength)
        if cost < best_cost:
            best, best_cost = blob, cost
    if best is None and missed and blobs and not this_weak:
        centres = np.array([b.centre for b in blobs])
        near = _segment_distance(centres, last, predicted) <= gate
        # a landed disc is not the thrower
        field = ground_map.pixel_to_field(k, centres, 0.0)
        near &= np.linalg.norm(field - release_xy, axis=1) > settings.thrower_radius
        if near.any():
            # the landing hypothesis: the candidate closest to the last detection
            index = int(np.argmin(np.where(near, np.linalg.norm(centres - last, axis=1), np.inf)))
            track.append((k, pts, blobs[index].centre))
            return "landing?"
    if best is None:
        track.append((k, pts, None))
        return "missed"
    track.append((k, pts, best.centre))
    return "found"


def _stopped(track, ground_map, settings) -> int | None:
    """Index into ``track`` of the first of the last ``stop_frames + 1`` detections if the disc
    stood still over them (frames without a detection in between allowed), else None."""
    recent = [(i, f, p, px) for i, (f, p, px) in enumerate(track) if px is not None][-(settings.stop_frames + 1):]
    if len(recent) < settings.stop_frames + 1 or track[-1][2] is None:
        return None
    if recent[-1][2] - recent[0][2] > 0.5:  # a stop is seen within half a second
        return None
    for (_, f0, p0, a), (_, f1, p1, b) in zip(recent[:-1], recent[1:]):
        xa = ground_map.pixel_to_field(f0, a[None], 0.0)[0]
        xb = ground_map.pixel_to_field(f1, b[None], 0.0)[0]
        if np.linalg.norm(xb - xa) / max(p1 - p0, 1e-6) >= settings.stop_speed:
            return None
    return recent[0][0]


# ------------------------------------------------------------------------------------ mapping
def _height_function(height: HeightProfile, release_height: float) -> Callable[[np.ndarray], np.ndarray]:
    if height is None:
        return lambda tau: np.full(np.shape(tau), float(release_height))
    if callable(height):
        return lambda tau: np.asarray(height(np.asarray(tau, dtype=np.float64)), dtype=np.float64)
    if isinstance(height, tuple) and len(height) == 2:
        t_sim = np.asarray(height[0], dtype=np.float64)
        z_sim = np.asarray(height[1], dtype=np.float64)
        if t_sim.ndim != 1 or t_sim.shape != z_sim.shape or len(t_sim) < 2:
            raise ValueError(f"height: expected (t, z) arrays of equal shape (M,), got {t_sim.shape} and {z_sim.shape}")
        return lambda tau: np.interp(tau, t_sim, z_sim, left=z_sim[0], right=0.0)
    value = float(height)
    if not math.isfinite(value):
        raise ValueError(f"height: expected a finite height in m, got {height!r}")
    return lambda tau: np.full(np.shape(tau), value)


def _smooth(t: np.ndarray, values: np.ndarray, window: int) -> np.ndarray:
    """Local quadratic least-squares smoother over ``window`` samples (ends use one-sided windows)."""
    n = len(t)
    if window <= 1 or n < window:
        return values.copy()
    half = window // 2
    out = np.empty_like(values)
    for i in range(n):
        lo = min(max(i - half, 0), n - window)
        sl = slice(lo, lo + window)
        tt = t[sl] - t[i]
        coef = np.polyfit(tt, values[sl], 2)
        out[i] = coef[-1]
    return out


def release_from_track(t: np.ndarray, xy: np.ndarray, release_xy: np.ndarray, *, window: float = 0.5,
                       max_gap: float = 0.6) -> tuple[float, float, float, float, float]:
    """Release time and initial heading from the early track.

    A quadratic in time is fitted to ``x`` and ``y`` over the first ``window`` s of valid
    points; the release time is where the fitted curve passes closest to ``release_xy``
    (searched up to ``max_gap`` s before the first point), the heading is the direction of the
    fitted velocity there.

    Parameters
    ----------
    t : ndarray, shape (N,), s (any clock)
    xy : ndarray, shape (N, 2), field m (NaN rows ignored)
    release_xy : ndarray, shape (2,), field m

    Returns
    -------
    release_time : float, s on the clock of ``t``
    release_time_unc : float, s (1 sigma)
    heading : float, rad
    heading_unc : float, rad (1 sigma)
    speed : float, m/s, horizontal speed at release

    Raises
    ------
    ValueError
        Fewer than 4 valid points in the window.
    """
    valid = np.all(np.isfinite(xy), axis=1) & np.isfinite(t)
    t, xy = t[valid], xy[valid]
    if len(t) < 4:
        raise ValueError(f"release_from_track: {len(t)} valid points, at least 4 are needed")
    select = t <= t[0] + window
    if select.sum() < 4:
        select[: min(4, len(t))] = True
    tt, pp = t[select] - t[0], xy[select]
    degree = 2 if len(tt) >= 6 else 1
    design = np.vander(tt, degree + 1, increasing=True)
    coef, *_ = np.linalg.lstsq(design, pp, rcond=None)
    residual = pp - design @ coef
    dof = max(len(tt) - (degree + 1), 1)
    sigma = math.sqrt(float(np.sum(residual**2)) / (2 * dof))
    sigma = max(sigma, 0.005)
    cov = np.linalg.inv(design.T @ design) * sigma**2

    def position(tau):
        return np.vander(np.atleast_1d(tau), degree + 1, increasing=True) @ coef

    def distance(tau):
        return float(np.linalg.norm(position(tau)[0] - release_xy))

    result = minimize_scalar(distance, bounds=(-max_gap, 0.0), method="bounded", options={"xatol": 1e-6})
    tau0 = float(result.x)
    gradient = np.array([0.0] + [i * tau0 ** (i - 1) for i in range(1, degree + 1)])
    velocity = gradient @ coef
    speed = float(np.linalg.norm(velocity))
    heading = float(np.arctan2(velocity[1], velocity[0]))
    velocity_var = float(gradient @ cov @ gradient)  # per component
    heading_unc = math.sqrt(velocity_var) / max(speed, 1e-6)
    # release time: the along-track position error at tau0 over the speed
    basis = np.vander(np.array([tau0]), degree + 1, increasing=True)[0]
    position_var = float(basis @ cov @ basis)
    time_unc = math.sqrt(position_var) / max(speed, 1e-6)
    return t[0] + tau0, time_unc, heading, heading_unc, speed


#: ``shape`` argument: a simulated flight ``(t, xy, heading)`` — s since release, (M, 2) field m
#: starting at the release point, rad initial heading — whose early path the track is aligned to.
FlightShape = tuple[np.ndarray, np.ndarray, float]


def _shape_positions(t_model: np.ndarray, xy_model: np.ndarray, tau: np.ndarray) -> np.ndarray:
    """Model positions at ``tau`` (s since release, (K,)); before release along the initial velocity."""
    out = np.column_stack([np.interp(tau, t_model, xy_model[:, c]) for c in range(2)])
    early = tau < t_model[0]
    if early.any():
        v0 = (xy_model[1] - xy_model[0]) / (t_model[1] - t_model[0])
        out[early] = xy_model[0] + (tau[early] - t_model[0])[:, None] * v0
    return out


@dataclass(frozen=True, eq=False)
class ShapeNuisance:
    """How a simulated flight (a :data:`FlightShape`) changes with its uncertain inputs.

    Each column is the change of the simulated path when one input (a release parameter, a
    wind component) moves by its 1-sigma uncertainty, on the shape's time axis; the inputs'
    priors are then standard normal. :func:`release_from_shape` fits them with the alignment,
    so an error of the measured release (a nose angle that changes the lift, a gust that
    turns the wind) is taken up where the track shows it, and the heading's uncertainty is
    the marginal one over them.

    Attributes
    ----------
    xy : ndarray, shape (M, 2, P)
        Field m per 1 sigma of each of the P inputs, at the shape's times.
    z : ndarray, shape (M, P), optional
        m of height per 1 sigma (the parallax of the mapped detections changes with it).
    names : tuple of str
        The P inputs (for the provenance), e.g. ``("nose", "roll", "wind_x", "wind_y")``.
    flight_time : ndarray, shape (P,), optional
        s of flight time per 1 sigma (:func:`fit_flight_nuisance` compares it with the landing
        the drone saw).
    time_scale_sigma : float
        Relative 1-sigma uncertainty of the shape's horizontal speed (the measured release's
        speed and pitch): the prior of the time scale :func:`release_from_shape` fits, the
        speed ratio of the track to the shape. 0 leaves the time scale free.
    """

    xy: np.ndarray
    z: np.ndarray | None = None
    names: tuple[str, ...] = ()
    flight_time: np.ndarray | None = None
    time_scale_sigma: float = 0.0

    def __post_init__(self) -> None:
        xy = np.asarray(self.xy, dtype=np.float64)
        if xy.ndim != 3 or xy.shape[1] != 2:
            raise ValueError(f"ShapeNuisance.xy: expected shape (M, 2, P), got {xy.shape}")
        object.__setattr__(self, "xy", xy)
        if self.z is not None:
            z = np.asarray(self.z, dtype=np.float64)
            if z.shape != (xy.shape[0], xy.shape[2]):
                raise ValueError(f"ShapeNuisance.z: expected shape {(xy.shape[0], xy.shape[2])}, got {z.shape}")
            object.__setattr__(self, "z", z)
        if self.flight_time is not None:
            flight_time = np.asarray(self.flight_time, dtype=np.float64)
            if flight_time.shape != (xy.shape[2],):
                raise ValueError(f"ShapeNuisance.flight_time: expected shape {(xy.shape[2],)}, got {flight_time.shape}")
            object.__setattr__(self, "flight_time", flight_time)
        if self.names and len(self.names) != xy.shape[2]:
            raise ValueError(f"ShapeNuisance.names: {len(self.names)} names for {xy.shape[2]} inputs")
        sigma = self.time_scale_sigma
        if isinstance(sigma, bool) or not isinstance(sigma, (int, float)) or not (math.isfinite(sigma) and sigma >= 0):
            raise ValueError(f"ShapeNuisance.time_scale_sigma: expected a non-negative number, got {sigma!r}")


def _mixed_soft_l1(n_robust: int, scale: float) -> Callable[[np.ndarray], np.ndarray]:
    """``least_squares`` loss: soft-L1 with ``scale`` on the first ``n_robust`` residuals, plain
    squares on the rest (the priors: a robust prior would let a nuisance run away)."""
    c2 = scale * scale

    def loss(z):
        rho = np.empty((3, z.size))
        rho[0], rho[1], rho[2] = z, 1.0, 0.0
        zr = z[:n_robust] / c2
        root = np.sqrt(1.0 + zr)
        rho[0, :n_robust] = 2.0 * c2 * (root - 1.0)
        rho[1, :n_robust] = 1.0 / root
        rho[2, :n_robust] = -0.5 / (c2 * root**3)
        return rho

    return loss


def _robust_refit(residual: Callable, data_residual: Callable, x0: np.ndarray, bounds: tuple, x_scale: np.ndarray, *,
                  n_data: int, robust_scale: float, min_sigma: float, dof_params: int,
                  rounds: int) -> tuple[np.ndarray, float]:
    """Bounded soft-L1 least squares with the data's sigma re-estimated from its residuals.

    ``residual(params, sigma)`` is the data (its first `n_data` entries, in units of `sigma`)
    followed by the priors; ``data_residual(params)`` the data in m. Each round fits with the
    data soft-L1 weighted beyond `robust_scale` m (:func:`_mixed_soft_l1`), then sets sigma to
    the data's rms over ``size - dof_params`` degrees of freedom (at least `min_sigma`); at most
    `rounds` rounds, fewer once sigma changes by <= 10 %.

    Returns
    -------
    params : ndarray
        The last fit's parameters.
    sigma : float
        The data's sigma from them, m.
    """
    from scipy.optimize import least_squares

    lower, upper = bounds
    sigma = min_sigma
    for _ in range(rounds):
        fit = least_squares(residual, x0, args=(sigma,), bounds=(lower, upper),
                            loss=_mixed_soft_l1(n_data, robust_scale / sigma), x_scale=x_scale)
        r = data_residual(fit.x)
        new_sigma = max(math.sqrt(float(r @ r) / max(r.size - dof_params, 1)), min_sigma)
        x0, converged = fit.x, abs(new_sigma - sigma) <= 0.1 * sigma
        sigma = new_sigma
        if converged:
            break
    return x0, sigma


def release_from_shape(t: np.ndarray, xy: np.ndarray, release_xy: np.ndarray, shape: FlightShape, *,
                       window: float = 1.2, max_gap: float = 0.6, min_sigma: float = 0.02,
                       start: tuple[float, float] | None = None, nuisance: ShapeNuisance | None = None,
                       parallax: np.ndarray | None = None, offset_sigma: float = 0.0,
                       time_scale_sigma: float = 0.0) -> tuple[float, float, float, float, float]:
    """Release time and initial heading by aligning a simulated flight with the early track.

    The measured points ``xy`` at clock times ``t`` are modelled as the simulated path turned
    about the release point by ``delta`` and run with a time shift and a time scale::

        xy(t) = r0 + R(delta) (s(k (t - t_r)) - r0)

    (``s`` the simulated ground path, ``r0 = release_xy``, ``t_r`` the release time, ``k`` the
    speed ratio). The shape of the early flight (the hyzer/anhyzer curvature, the slowing down)
    comes from the model, so the heading is not pulled by the curvature like a polynomial's
    velocity extrapolated to the release. The three parameters are a least-squares fit over the
    first ``window`` s of valid points; the heading is the simulated one plus ``delta``; the
    uncertainties are the fit's covariance with the residual scatter (at least ``min_sigma``).

    With ``nuisance``, the simulated path is ``s + X theta`` (``X`` = ``nuisance.xy``, theta
    standard normal under its prior) and, with ``nuisance.z`` and ``parallax``, each detection
    moves by its parallax for the heights' change ``Z theta``; theta is fitted with the three
    parameters (a linearised joint fit, its prior as extra residuals) and the heading's sigma
    is the marginal one: an error of the simulated release that the track cannot tell from a
    turn of the heading widens it instead of biasing it unseen. With ``offset_sigma``, a
    constant offset ``o n`` of the detections across the initial heading (``n`` its left
    normal, prior ``o ~ N(0, offset_sigma^2)``; along the track an offset is a release time
    shift) is fitted the same way: ``xy(t) = r0 + R(delta) (s(k (t - t_r)) - r0) + o n``.
    With ``time_scale_sigma``, ``log k ~ N(0, time_scale_sigma^2)``: the shape was simulated
    with the measured speed, and a free ``k`` trades with the heading through the curvature (run
    faster, the shape turns more within the window; with the nuisances the fit took a 4 %
    faster flight with more nose and turned the heading by -1 deg on sample_102/02, where the
    speed was measured to 0.75 %).

    Parameters
    ----------
    t : ndarray, shape (N,), s (any clock)
    xy : ndarray, shape (N, 2), field m (NaN rows ignored)
    release_xy : ndarray, shape (2,), field m
    shape : (t_model, xy_model, heading_model)
        ``t_model`` (M,) s since release (increasing, starting at 0), ``xy_model`` (M, 2) field m,
        ``heading_model`` rad: the simulated flight and the heading it was simulated with.
    window : float, s
    max_gap : float, s
        The release may precede the first valid point by at most this.
    min_sigma : float, m
        Floor of the position scatter used for the covariance (and for the weight of the
        detections against the nuisances' priors).
    start : (release_time, heading), optional
        Initial guess (default: :func:`release_from_track`).
    nuisance : ShapeNuisance, optional
        The shape's change per 1 sigma of its uncertain inputs, on ``t_model``.
    parallax : ndarray, shape (N, 2), optional
        Field m per m of height of each point of ``xy`` (how its mapping moves with the disc's
        height); needed for ``nuisance.z`` to be used.
    offset_sigma : float, m
        Prior sigma of a constant offset of the detections across the track (0: none).
    time_scale_sigma : float
        Prior sigma of ``log k``, the time scale (relative; 0: free).

    Returns
    -------
    release_time, release_time_unc, heading, heading_unc, speed
        As :func:`release_from_track`.

    Raises
    ------
    ValueError
        Fewer than 4 valid points, or a malformed ``shape``, ``nuisance`` or ``parallax``.
    """
    t_model, xy_model, heading_model = shape
    t_model = np.asarray(t_model, dtype=np.float64)
    xy_model = np.asarray(xy_model, dtype=np.float64)[:, :2]
    if t_model.ndim != 1 or len(t_model) < 3 or xy_model.shape[0] != len(t_model) or np.any(np.diff(t_model) <= 0):
        raise ValueError(f"shape: expected increasing times (M,) and positions (M, 2), got {t_model.shape} and "
                         f"{xy_model.shape}")
    n_shape = 0
    if nuisance is not None:
        if nuisance.xy.shape[0] != len(t_model):
            raise ValueError(f"nuisance: {nuisance.xy.shape[0]} samples for a shape of {len(t_model)}")
        n_shape = nuisance.xy.shape[2]
    if not (math.isfinite(offset_sigma) and offset_sigma >= 0):
        raise ValueError(f"offset_sigma: expected a non-negative number of m, got {offset_sigma!r}")
    if not (math.isfinite(time_scale_sigma) and time_scale_sigma >= 0):
        raise ValueError(f"time_scale_sigma: expected a non-negative number, got {time_scale_sigma!r}")
    # across the track only: an offset along it is a shift of the release time
    n_offset = 1 if offset_sigma > 0 else 0
    n_nuisance = n_shape + n_offset
    release_xy = np.asarray(release_xy, dtype=np.float64).reshape(2)
    valid = np.all(np.isfinite(xy), axis=1) & np.isfinite(t)
    use_parallax = nuisance is not None and nuisance.z is not None and parallax is not None
    if use_parallax:
        parallax = np.asarray(parallax, dtype=np.float64)
        if parallax.shape != np.shape(xy):
            raise ValueError(f"parallax: expected the shape of xy {np.shape(xy)}, got {parallax.shape}")
        valid &= np.all(np.isfinite(parallax), axis=1)
        parallax = parallax[valid]
    t, xy = t[valid], xy[valid]
    if len(t) < 4:
        raise ValueError(f"release_from_shape: {len(t)} valid points, at least 4 are needed")
    if start is None:
        rt0, _, heading0, _, _ = release_from_track(t, xy, release_xy, window=min(window, 1.0), max_gap=max_gap)
    else:
        rt0, heading0 = start
    select = t <= t[0] + window
    tt, pp = t[select], xy[select]
    if use_parallax:
        parallax = parallax[select]
    origin = xy_model[0]

    def model(params):
        delta, t_r, log_k = params[:3]
        path_model = xy_model if not n_shape else xy_model + nuisance.xy @ params[3:3 + n_shape]
        tau = np.exp(log_k) * (tt - t_r)
        rel = _shape_positions(t_model, path_model, tau) - origin
        c, s = math.cos(delta), math.sin(delta)
        out = release_xy + np.column_stack([c * rel[:, 0] - s * rel[:, 1], s * rel[:, 0] + c * rel[:, 1]])
        if n_offset:
            out = out + (offset_sigma * params[-1]) * across
        return out

    def data_residual(params):
        observed = pp
        if use_parallax:
            # the detections were mapped at the shape's heights: they move with its height change
            dz = np.interp(np.exp(params[2]) * (tt - params[1]), t_model, nuisance.z @ params[3:3 + n_shape],
                           right=0.0)
            observed = pp + parallax * dz[:, None]
        return (model(params) - observed).ravel()

    time_prior = [] if time_scale_sigma == 0 else [2]  # the index of log k, when it has a prior

    def residual(params, sigma):
        # data in units of their sigma, then the nuisances' standard-normal prior (and the time
        # scale's, around the simulated speed)
        return np.concatenate([data_residual(params) / sigma, params[3:], params[time_prior] / (time_scale_sigma or 1.0)])

    delta0 = (heading0 - heading_model + math.pi) % (2 * math.pi) - math.pi
    across = np.array([-math.sin(heading0), math.cos(heading0)])  # left of the initial heading
    x0 = np.concatenate([[delta0, rt0, 0.0], np.zeros(n_nuisance)])
    # a nuisance beyond 4 sigma of its prior is not an error of the measured release
    lower = np.concatenate([[-math.pi / 6, t[0] - max_gap, math.log(0.6)], np.full(n_nuisance, -4.0)])
    upper = np.concatenate([[math.pi / 6, t[0], math.log(1.6)], np.full(n_nuisance, 4.0)])
    x0 = np.clip(x0, lower + 1e-9, upper - 1e-9)
    n_data = 2 * len(tt)
    x_scale = np.concatenate([[0.01, 0.01, 0.02], np.ones(n_nuisance)])
    # soft-L1 beyond 0.1 m of the data (compression ghosts, a stray detection)
    x0, sigma = _robust_refit(residual, data_residual, x0, (lower, upper), x_scale, n_data=n_data,
                              robust_scale=0.1, min_sigma=min_sigma, dof_params=3,
                              rounds=2 if n_nuisance else 1)
    # the plain (not robust-weighted) Jacobian, by central differences
    steps = np.full(3 + n_nuisance, 1e-5)
    J = np.column_stack([(residual(x0 + e, sigma) - residual(x0 - e, sigma)) / (2 * e[i])
                         for i, e in enumerate(np.diag(steps))])
    try:
        cov = np.linalg.inv(J.T @ J)
    except np.linalg.LinAlgError:
        cov = np.full((3 + n_nuisance, 3 + n_nuisance), np.nan)
    delta, t_r, log_k = map(float, x0[:3])
    heading = (heading_model + delta + math.pi) % (2 * math.pi) - math.pi
    v0 = (xy_model[1] - xy_model[0]) / (t_model[1] - t_model[0])
    speed = float(np.exp(log_k) * np.linalg.norm(v0))
    return t_r, math.sqrt(max(cov[1, 1], 0.0)), heading, math.sqrt(max(cov[0, 0], 0.0)), speed


def _map_path(path: DronePath, ground_map: Any, height: HeightProfile, settings: DroneTrackSettings,
              release_height: float, shape: FlightShape | None = None,
              nuisance: ShapeNuisance | None = None, fixed_release: bool = False) -> DronePath:
    h_of_tau = _height_function(height, release_height)
    found = path.found
    frames = path.frames
    # fill the missed frames in pixel space (the motion is smooth over a few frames)
    pixels_filled = path.pixels.copy()
    if (~found).any() and found.sum() >= 2:
        for c in range(2):
            pixels_filled[~found, c] = np.interp(path.pts[~found], path.pts[found], path.pixels[found, c])
        # a long gap is not bridged: a straight line in the image is not the disc's curve
        index = np.flatnonzero(found)
        position = np.searchsorted(index, np.arange(len(found)))
        before = index[np.clip(position - 1, 0, len(index) - 1)]
        after = index[np.clip(position, 0, len(index) - 1)]
        gap = np.where(found, 0, after - before - 1)
        pixels_filled[gap > settings.max_fill] = np.nan

    def mapped(heights):
        out = np.full((len(frames), 2), np.nan)
        for i, (k, px, h) in enumerate(zip(frames, pixels_filled, heights)):
            if np.isfinite(px[0]):
                out[i] = ground_map.pixel_to_field(int(k), px[None], float(h))[0]
        return out

    release_time = path.release_time if np.isfinite(path.release_time) else None
    heights = np.full(len(frames), float(release_height))
    xy = mapped(heights)
    message = path.message
    rt_unc = heading = heading_unc = speed = float("nan")
    if fixed_release:
        # the heights at the path's own release time; release time and heading stay
        rt_unc, heading, heading_unc, speed = path.release_time_unc, path.heading, path.heading_unc, path.speed
        heights = np.clip(h_of_tau(path.pts - release_time), 0.0, None)
        xy = mapped(heights)
    for _ in range(0 if fixed_release else 3):
        try:
            release_time, rt_unc, heading, heading_unc, speed = release_from_track(
                path.pts, np.where(found[:, None], xy, np.nan), path.release_point,
                window=settings.release_window, max_gap=settings.max_release_gap)
            if shape is not None:
                parallax = None
                if nuisance is not None and nuisance.z is not None:
                    # field m per m of height of each detection, where it was mapped
                    parallax = _parallax_rows(ground_map, frames, pixels_filled, heights,
                                              found & np.isfinite(pixels_filled[:, 0]))
                release_time, rt_unc, heading, heading_unc, speed = release_from_shape(
                    path.pts, np.where(found[:, None], xy, np.nan), path.release_point, shape,
                    window=settings.shape_window, max_gap=settings.max_release_gap,
                    start=(release_time, heading), nuisance=nuisance, parallax=parallax,
                    offset_sigma=settings.shape_offset_sigma if nuisance is not None else 0.0,
                    time_scale_sigma=_time_scale_prior(nuisance, settings))
                heading_unc = math.hypot(heading_unc, settings.shape_heading_floor)
        except ValueError as exc:
            message = "; ".join(m for m in (message, f"no release time: {exc}") if m)
            release_time = None
            break
        new_heights = np.clip(h_of_tau(path.pts - release_time), 0.0, None)
        if np.allclose(new_heights, heights, atol=1e-3):
            break
        heights = new_heights
        xy = mapped(heights)
    xy_raw = np.where(found[:, None], xy, np.nan)
    smooth = np.full_like(xy, np.nan)
    finite = np.isfinite(xy[:, 0])
    edges = np.flatnonzero(np.diff(np.concatenate([[0], finite.astype(int), [0]])))
    for start, stop in zip(edges[::2], edges[1::2]):  # each stretch without a long gap
        for c in range(2):
            smooth[start:stop, c] = _smooth(path.pts[start:stop], xy[start:stop, c], settings.smooth_window)
    t = path.pts - release_time if release_time is not None else np.full(len(frames), np.nan)
    return replace(path, t=t, xy=smooth, xy_raw=xy_raw, heights=heights,
                   release_time=float("nan") if release_time is None else float(release_time),
                   release_time_unc=rt_unc, heading=heading, heading_unc=heading_unc, speed=speed, message=message)


def _time_scale_prior(nuisance: ShapeNuisance | None, settings: DroneTrackSettings) -> float:
    """Prior sigma of the shape fit's ``log k``: the shape's speed uncertainty with the track's own
    scale error in quadrature; 0 (free) without a speed uncertainty."""
    if nuisance is None or nuisance.time_scale_sigma == 0:
        return 0.0
    return math.hypot(nuisance.time_scale_sigma, settings.shape_time_scale_floor)


def detection_parallax(path: DronePath, ground_map: Any) -> np.ndarray:
    """Field m per m of height of each detection of ``path`` where it was mapped (NaN where not found).

    The mapping at height ``h`` is linear in ``h`` (the ray from the drone through the pixel cut
    by the plane ``z = h``), so ``xy_raw + parallax * (h_new - heights)`` is the detection mapped
    at another height ``h_new`` exactly.
    """
    rows = path.found & np.isfinite(path.pixels[:, 0]) & np.isfinite(path.heights)
    return _parallax_rows(ground_map, path.frames, path.pixels, path.heights, rows)


def _parallax_rows(ground_map: Any, frames: np.ndarray, pixels: np.ndarray, heights: np.ndarray,
                   rows: np.ndarray) -> np.ndarray:
    """Field m per m of height of the detections ``rows`` (bool, shape (N,)) of ``pixels`` (N, 2)
    at ``frames`` (N,) mapped at ``heights`` (N,), m; NaN in the other rows."""
    out = np.full((len(frames), 2), np.nan)
    for i in np.flatnonzero(rows):
        k, px, h = int(frames[i]), pixels[i][None], float(heights[i])
        out[i] = ground_map.pixel_to_field(k, px, h + 1.0)[0] - ground_map.pixel_to_field(k, px, h)[0]
    return out


def fit_flight_nuisance(t: np.ndarray, xy: np.ndarray, heights: np.ndarray, parallax: np.ndarray,
                        release_xy: np.ndarray, flight: tuple[np.ndarray, np.ndarray], nuisance: ShapeNuisance, *,
                        prior_offset: np.ndarray | None = None, min_sigma: float = 0.02,
                        robust_scale: float = 0.1, bound: float = 4.0, landing_time: float | None = None,
                        landing_sigma: float = 0.05) -> tuple[np.ndarray, float]:
    """The simulated flight's nuisance inputs that best explain the whole measured path, with
    their parallax.

    Each detection ``xy`` (mapped at ``heights``) is compared with the simulated ground path
    turned about the release point by a free ``delta`` and run at a free time scale ``k``,
    while the detection itself moves by its parallax for the simulated height's change::

        xy_i + parallax_i (z(k t_i) + Z(k t_i) theta - heights_i) = r0 + R(delta) (s(k t_i) + X(k t_i) theta - s(0))

    (``s``, ``z`` the simulated ground path and height, ``X``, ``Z`` = ``nuisance.xy``,
    ``nuisance.z``). Unlike :func:`release_from_shape` (the early flight only, for the heading),
    the whole flight is used: the height profile the parallax needs is made by the lift over all
    of it. ``theta`` is standard normal under its prior around ``-prior_offset`` (the
    linearisation point's own nuisance values, when the fit is iterated with re-simulations);
    the detections are soft-L1 weighted beyond ``robust_scale`` m and in units of their residual
    scatter (at least ``min_sigma``). With ``landing_time`` and ``nuisance.flight_time``, the
    flight run at the time scale also lands when the drone saw the disc land
    (``k t_land = T + flight_time theta``, sigma ``landing_sigma`` s of measured time).

    Parameters
    ----------
    t : ndarray, shape (N,), s since release
    xy : ndarray, shape (N, 2), field m of the detections (NaN rows ignored)
    heights : ndarray, shape (N,), m the detections were mapped at
    parallax : ndarray, shape (N, 2), field m per m of height (:func:`detection_parallax`)
    release_xy : ndarray, shape (2,), field m
    flight : (t_model (M,), position (M, 3))
        The simulated flight, s since release and field m.
    nuisance : ShapeNuisance
        With ``z``: the flight's change per 1 sigma of each input, on ``t_model``.
    prior_offset : ndarray, shape (P,), optional
        The nuisance values (in sigma) the flight was simulated with (default 0).
    bound : float
        |theta + prior_offset| is kept within this many sigma.
    landing_time : float, optional
        s since release when the drone saw the disc land (None: the landing was not seen).
    landing_sigma : float
        s, its 1-sigma uncertainty.

    Returns
    -------
    theta : ndarray, shape (P,)
        The change of the nuisances from the flight's, in sigma.
    time_scale : float
        ``k``: the flight's seconds per measured second (its ``z(k t)`` is the height at ``t``).

    Raises
    ------
    ValueError
        Fewer than 8 valid detections, or malformed inputs.
    """
    t_model, position = np.asarray(flight[0], dtype=np.float64), np.asarray(flight[1], dtype=np.float64)
    if t_model.ndim != 1 or position.shape != (len(t_model), 3) or np.any(np.diff(t_model) <= 0):
        raise ValueError(f"flight: expected increasing times (M,) and positions (M, 3), got {t_model.shape} and "
                         f"{position.shape}")
    if nuisance.z is None or nuisance.xy.shape[0] != len(t_model):
        raise ValueError("nuisance: expected height columns on the flight's time axis")
    n = nuisance.xy.shape[2]
    offset = np.zeros(n) if prior_offset is None else np.asarray(prior_offset, dtype=np.float64).reshape(n)
    t, xy = np.asarray(t, dtype=np.float64), np.asarray(xy, dtype=np.float64)
    heights, parallax = np.asarray(heights, dtype=np.float64), np.asarray(parallax, dtype=np.float64)
    if xy.shape != (len(t), 2) or parallax.shape != xy.shape or heights.shape != t.shape:
        raise ValueError(f"t, xy, heights, parallax: expected (N,), (N, 2), (N,), (N, 2); got {t.shape}, "
                         f"{xy.shape}, {heights.shape}, {parallax.shape}")
    valid = (np.isfinite(t) & (t >= 0) & np.all(np.isfinite(xy), axis=1) & np.all(np.isfinite(parallax), axis=1)
             & np.isfinite(heights))
    if valid.sum() < 8:
        raise ValueError(f"fit_flight_nuisance: {int(valid.sum())} valid detections, at least 8 are needed")
    t, xy, heights, parallax = t[valid], xy[valid], heights[valid], parallax[valid]
    release_xy = np.asarray(release_xy, dtype=np.float64).reshape(2)
    origin = position[0, :2]

    def residual_data(params):
        delta, log_k, theta = params[0], params[1], params[2:]
        tau = np.exp(log_k) * t
        ground = position[:, :2] + nuisance.xy @ theta
        rel = np.column_stack([np.interp(tau, t_model, ground[:, c]) for c in range(2)]) - origin
        c, s = math.cos(delta), math.sin(delta)
        model = release_xy + np.column_stack([c * rel[:, 0] - s * rel[:, 1], s * rel[:, 0] + c * rel[:, 1]])
        # after the simulated landing the disc is on the ground
        z = np.clip(np.interp(tau, t_model, position[:, 2] + nuisance.z @ theta, right=0.0), 0.0, None)
        observed = xy + parallax * (z - heights)[:, None]
        return (observed - model).ravel()

    use_landing = landing_time is not None and nuisance.flight_time is not None and math.isfinite(landing_time)

    def residual(params, sigma):
        parts = [residual_data(params) / sigma]
        if use_landing:
            # the flight, run at the time scale, lands when the drone saw the disc land
            k = math.exp(params[1])
            simulated = t_model[-1] + float(nuisance.flight_time @ params[2:])
            parts.append([(k * landing_time - simulated) / (k * landing_sigma)])
        return np.concatenate([*parts, params[2:] + offset])

    lower = np.concatenate([[-math.pi / 18, math.log(0.7)], -bound - offset])
    upper = np.concatenate([[math.pi / 18, math.log(1.4)], bound - offset])
    x0 = np.clip(np.zeros(2 + n), lower + 1e-9, upper - 1e-9)
    x_scale = np.concatenate([[0.01, 0.02], np.ones(n)])
    x0, _ = _robust_refit(residual, residual_data, x0, (lower, upper), x_scale, n_data=2 * len(t),
                          robust_scale=robust_scale, min_sigma=min_sigma, dof_params=2 + n, rounds=3)
    return x0[2:].copy(), float(np.exp(x0[1]))


# ------------------------------------------------------------------------------------ ground map
def clip_ground_map(video: str | os.PathLike, gcps: Sequence[Any], *, camera: Any = None, height: float | None = None,
                    stride: int = 3, start: float | None = None, stop: float | None = None,
                    **registration_options: Any) -> Any:
    """Ground map of every frame of a drone clip, registering only every ``stride``-th frame.

    The ground control (cones) comes from frame 0 (calibration's
    :func:`calibration.drone.drone_ground_map` with ``register=False``); every ``stride``-th
    frame of the decoded stretch is registered to frame 0 (calibration's
    :class:`~calibration.drone.DroneFrameRegistrar`, on the luma plane) and the frames in
    between get linearly interpolated homographies (a hovering drone drifts and turns smoothly:
    over 0.1 s the interpolation error is far below a pixel), which cuts the feature matching,
    the costliest step, by ``stride``. This is the ground map :func:`track_drone_clip` builds
    in its single pass (without the tracking).

    Parameters
    ----------
    video, gcps, camera, height, stride
        As in :func:`track_drone_clip`.
    start, stop : float, optional
        s on the drone clock: the stretch registered (default the whole clip; frames outside it
        hold the nearest registered homography and are not ``registered``).
    **registration_options
        ``min_inliers`` and the other options of :class:`calibration.drone.DroneFrameRegistrar`
        (``features``, ``max_features``, ``work_width`` (default :data:`REGISTRATION_WORK_WIDTH`),
        ``ransac_px``); ``detect`` and
        ``tolerance_px`` of :func:`calibration.drone.drone_ground_map`.

    Returns
    -------
    calibration.drone.DroneGroundResult
        With ``ground_map`` covering every frame of the clip (``status`` and ``reason`` as the
        calibration package reports them).
    """
    options = {"work_width": REGISTRATION_WORK_WIDTH, **registration_options}
    return _drone_pass(video, gcps, camera=camera, height=height, start=start, stop=stop, stride=stride,
                       options=options).ground


# ------------------------------------------------------------------------------------ single pass
@dataclass(frozen=True)
class ReviewCopyRequest:
    """A downscaled AV1 copy of the drone clip, encoded from the frames the single pass decodes.

    Attributes
    ----------
    path : pathlib.Path
        Output file (``.mp4``), written atomically.
    max_width : int
        px; the copy is never upscaled.
    lead : float
        s of footage kept before the first detection of the disc (the release precedes it by
        at most ``DroneTrackSettings.max_release_gap``).
    tail : float
        s of footage kept after the last tracked frame (the landing).
    crf : int
    preset : str
        SVT-AV1 settings (as :class:`trackkit.video.VideoWriter`).
    encoder : trackkit.review_encoder.ReviewEncoder, optional
        Encodes the copy in its process once the pass knows the stretch (the pass returns
        without waiting: :attr:`DroneClipResult.review_job`); None: encoded in the pass's thread
        before it returns.
    """

    path: Path
    max_width: int = 800
    lead: float = 1.1
    tail: float = 1.0
    crf: int = 38
    preset: str = "13"
    encoder: Any = None


@dataclass(frozen=True, eq=False)
class DroneClipResult:
    """Outcome of :func:`track_drone_clip`.

    Attributes
    ----------
    ground : calibration.drone.DroneGroundResult
        The ground map (``ground.ground_map`` covers every frame of the clip; frames outside the
        decoded stretch hold the nearest registered homography and are not ``registered``).
    path : DronePath or None
        None when the ground map failed (``ground.reason`` says why).
    review_copy : pathlib.Path or None
        The AV1 copy, when one was asked for, the disc was found and the pass encoded it itself.
    frames_decoded : int
        Frames the single pass decoded (frame 0 included).
    review_job : concurrent.futures.Future or None
        Of the copy's path, when the request's encoder encodes it (its ``result()`` raises
        the encoder's error).
    """

    ground: Any
    path: DronePath | None
    review_copy: Path | None = None
    frames_decoded: int = 0
    review_job: Any = None


class _GrowingGroundMap:
    """Ground map of the frames registered so far (``pixel_to_field``/``field_to_pixel`` like
    :class:`calibration.drone.DroneGroundMap`), filled frame by frame during the single pass."""

    def __init__(self, frame_count: int, ground_h: np.ndarray, camera: Any, height: float | None,
                 size: tuple[int, int]) -> None:
        self.frame_count = int(frame_count)
        self.ground_h, self.camera, self.height, self.size = ground_h, camera, height, size
        self.maps: dict[int, Any] = {}

    def set(self, k: int, H: np.ndarray) -> None:
        from calibration.drone import DroneGroundMap, DroneRegistration

        registration = DroneRegistration(H[None], np.zeros(1), np.zeros(1), np.ones(1, bool), self.size)
        self.maps[int(k)] = DroneGroundMap.from_registration(self.ground_h, registration, camera=self.camera,
                                                             height=self.height)

    def _map(self, k: int):
        try:
            return self.maps[int(k)]
        except KeyError:
            raise ValueError(f"frame_index: {k} is not registered yet") from None

    def pixel_to_field(self, frame_index: int, pixels: Any, height: float | np.ndarray = 0.0) -> np.ndarray:
        return self._map(frame_index).pixel_to_field(0, pixels, height)

    def field_to_pixel(self, frame_index: int, field_points: Any) -> np.ndarray:
        return self._map(frame_index).field_to_pixel(0, field_points)


def _strided_homography(coarse: dict[int, np.ndarray], good: list[int], j: int) -> np.ndarray:
    """Homography of strided frame ``j``: registered, or interpolated between the registered
    neighbours (held at the ends), as :func:`calibration.drone.register_drone_video` does."""
    if j in coarse:
        return coarse[j]
    index = np.searchsorted(good, j)
    if index == 0:
        return coarse[good[0]]
    if index >= len(good):
        return coarse[good[-1]]
    a, b = good[index - 1], good[index]
    w = (j - a) / (b - a)
    H = (1 - w) * coarse[a] + w * coarse[b]
    return H / H[2, 2]


def _frame_homography(coarse: dict[int, np.ndarray], good: list[int], k: int, stride: int, last: int) -> np.ndarray:
    """Frame k's homography, linear between the strided frames around it (:func:`clip_ground_map`)."""
    lo = min(k // stride, last)
    hi = min(lo + 1, last)
    weight = k / stride - lo if lo < last else 0.0
    H = (1 - weight) * _strided_homography(coarse, good, lo) + weight * _strided_homography(coarse, good, hi)
    return H / H[2, 2]


def track_drone_clip(
    video: str | os.PathLike,
    gcps: Sequence[Any],
    *,
    camera: Any = None,
    height: float | None = None,
    release_xy: Sequence[float] = (0.0, 0.0),
    release_height: float = 1.5,
    start: float | None = None,
    stop: float | None = None,
    settings: DroneTrackSettings | None = None,
    stride: int = 3,
    min_inliers: int = 40,
    work_width: int = REGISTRATION_WORK_WIDTH,
    review_copy: ReviewCopyRequest | None = None,
    progress: bool | str = False,
) -> DroneClipResult:
    """Ground map and disc path of a drone clip from one decoding pass.

    What :func:`clip_ground_map` followed by :func:`track_drone_path` computes, with each frame
    decoded once and never converted whole: frame 0 gives the ground control (cones) and the
    registration reference; then the stretch from ``start`` is decoded in order, every
    ``stride``-th frame is registered to frame 0 on its luma plane (calibration's
    :class:`~calibration.drone.DroneFrameRegistrar`), the frames in between get interpolated
    homographies as soon as the next registered frame is in (a look-ahead of ``stride``
    frames), and the tracker runs on them, converting to BGR only the regions it scores.
    Decoding stops once the disc has landed (or is lost) and the review copy, if asked for, has
    its tail.

    Parameters
    ----------
    video : str or os.PathLike
        The drone clip.
    gcps : sequence of calibration.drone.GroundControlPoint
    camera : calibration.Camera, optional
        Drone intrinsics (exact parallax).
    height : float, optional
        m, the drone's height (needed without ``camera``).
    release_xy, release_height, settings
        As in :func:`track_drone_path`.
    start : float, optional
        s on the drone clock where the stretch to decode starts (default: the beginning); the
        release must come at least ``max(settings.reference_offsets)`` frames after it.
    stop : float, optional
        s on the drone clock where decoding stops at the latest (a track not ended by then is
        reported as not landed).
    stride : int, default 3
        Register every n-th frame.
    min_inliers : int, default 40
        RANSAC inliers a registered frame needs (fewer: interpolated, and reported).
    work_width : int, default 1280
        px: frames wider than this are registered at this width (the registrar's own scaling:
        the features of a 4K frame are found on a 1280 px copy, the sample preset's resolution).
    review_copy : ReviewCopyRequest, optional
        Also encode a downscaled AV1 copy of the stretch around the flight from the decoded
        pictures (scaled straight from the decoder's yuv420p, no BGR round trip).
    progress : bool or str
        tqdm bar.

    Returns
    -------
    DroneClipResult
        Expected failures are values: ``ground.status``/``reason``, ``path.status``/``message``.
    """
    tracking = (np.asarray(release_xy, dtype=np.float64).reshape(2), float(release_height),
                settings or DroneTrackSettings())
    return _drone_pass(video, gcps, camera=camera, height=height, start=start, stop=stop, stride=stride,
                       options={"min_inliers": min_inliers, "work_width": work_width}, tracking=tracking,
                       review_copy=review_copy,
                       progress=progress)


def _drone_pass(video: str | os.PathLike, gcps: Sequence[Any], *, camera: Any, height: float | None,
                start: float | None, stop: float | None, stride: int, options: dict[str, Any],
                tracking: tuple[np.ndarray, float, DroneTrackSettings] | None = None,
                review_copy: ReviewCopyRequest | None = None, progress: bool | str = False) -> DroneClipResult:
    """The single decoding pass of :func:`track_drone_clip` (``tracking`` = (release_xy,
    release_height, settings)) or, without ``tracking``, of :func:`clip_ground_map`."""
    from dataclasses import replace as _replace
    from itertools import chain

    from calibration.drone import (DroneFrameRegistrar, DroneGroundMap, DroneGroundResult, DroneRegistration,
                                   drone_ground_map)
    from calibration.video import FootageError
    from trackkit.video import ReviewFrames, VideoError, probe, read_frames, read_timestamps

    options = dict(options)
    ground_options = {name: options.pop(name) for name in ("detect", "tolerance_px") if name in options}
    stride = max(1, int(stride))
    label = str(video)
    try:
        info = probe(video)
        count = len(read_timestamps(video, strict=False))
        head = []
        if start is None:
            reader = read_frames(video, stop=stop, strict=False, raw=True)
            first = next(reader, None)  # frame 0 opens the pass
            head = [] if first is None else [first]
        else:
            with read_frames(video, stop=float(info.frame_period or 0.04) / 2, strict=False, raw=True) as zero:
                first = next(zero, None)
            reader = read_frames(video, start=start, stop=stop, strict=False, raw=True)
    except VideoError as exc:
        return DroneClipResult(DroneGroundResult("failed", reason=str(exc)), None)
    if first is None or count == 0:
        reader.close()
        return DroneClipResult(DroneGroundResult("failed", reason=f"{label}: no frames"), None)
    decoded = 1 if start is not None else 0
    first_picture = _picture(first.image)
    # ground control from frame 0 alone (the one whole-frame BGR conversion); the registration follows
    ground0 = drone_ground_map([first.image.to_ndarray(format="bgr24")], gcps, camera=camera, height=height,
                               register=False, **ground_options)
    registrar = DroneFrameRegistrar(camera=camera, label=label, **options)
    try:
        if not ground0.ok:
            return DroneClipResult(ground0, None, frames_decoded=max(decoded, 1))
        try:
            _, reference_features, _ = registrar.add(first_picture.grey())
        except FootageError as exc:
            return DroneClipResult(_replace(ground0, status="failed", reason=f"drone registration failed: {exc}",
                                            ground_map=None), None, frames_decoded=max(decoded, 1))
    finally:
        if not ground0.ok or not registrar.has_reference:
            reader.close()
    size = (first_picture.shape[1], first_picture.shape[0])
    del first, first_picture
    last_strided = (count - 1) // stride
    coarse: dict[int, np.ndarray] = {0: np.eye(3)}
    good: list[int] = [0]
    stats: dict[int, tuple[int, float, bool]] = {0: (reference_features, 0.0, True)}
    tracker = growing = None
    if tracking is not None:
        release_xy, release_height, settings = tracking
        growing = _GrowingGroundMap(count, ground0.ground_h, camera, height, size)
        tracker = _DiscTracker(growing, release_xy=release_xy, release_height=release_height, settings=settings,
                               label=label, markers=[(g.x, g.y) for g in gcps])
    pending: deque[tuple[int, float, Any]] = deque()
    highest_strided = 0  # the last strided frame whose registration has been attempted

    # the review copy's pictures, encoded once the pass knows its stretch (the area filter keeps
    # the few-pixel disc visible in the copy)
    copy_frames = None
    copy_from = copy_until = None
    if review_copy is not None and tracker is not None:
        copy_frames = ReviewFrames(video, review_copy.max_width, interpolation="AREA")

    def feed_tracker(final: bool) -> None:
        """Track the pending frames whose homography is final (all of them when ``final``): the
        registered strided frames on both sides of a frame must be in."""
        while pending and not tracker.done and (
                final or good[-1] >= min(pending[0][0] // stride + 1, last_strided)):
            k, pts, picture = pending.popleft()
            growing.set(k, _frame_homography(coarse, good, k, stride, last_strided))
            tracker.step(k, pts, picture)
        if tracker.done:
            pending.clear()

    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=count, desc=progress if isinstance(progress, str) else "drone", unit="frame", leave=False,
                   disable=None)
    last_tracked_pts = None
    try:
        for k, pts, frame in chain(head, reader):
            decoded += 1
            if bar is not None:
                bar.update(1)
            if copy_frames is not None:
                copy_frames(frame, k, pts)
                if copy_from is None:  # only the lead before the disc is found is kept
                    copy_frames.keep(pts - review_copy.lead, math.inf)
            if tracker is None or not tracker.done:
                strided = k % stride == 0 and k // stride > highest_strided
                picture = _picture(frame) if strided or tracker is not None else None
                if strided:
                    j = k // stride
                    H, inliers, rms = registrar.add(picture.grey())
                    stats[j] = (inliers, rms, H is not None)
                    if H is not None:
                        coarse[j] = H
                        good.append(j)
                    highest_strided = j
                if tracker is not None:
                    pending.append((k, pts, picture))
                    feed_tracker(False)
            if tracker is None:
                continue
            if copy_frames is not None and copy_from is None and tracker.acquired:
                copy_from = tracker.track[0][1] - review_copy.lead
                copy_frames.keep(copy_from, math.inf)
            if tracker.done:
                if last_tracked_pts is None:
                    found = [p for _, p, px in tracker.track if px is not None]
                    last_tracked_pts = found[-1] if found else pts
                    copy_until = last_tracked_pts + (review_copy.tail if review_copy is not None else 0.0)
                if copy_frames is None or copy_from is None or pts >= copy_until:
                    break
        if tracker is not None and not tracker.done:
            feed_tracker(True)  # the clip (or the stretch) ended: the last registered frame holds
            last = reader.last_good
            if stop is not None and not tracker.done and last is not None and last.index < count - 1:
                tracker.end_reason = f"decoding stopped at {stop:.3f} s (the end of the stretch asked for)"
        if reader.truncated and reader.error is not None and tracker is not None and not tracker.done:
            tracker.decoding_failed(reader.error)
    except BaseException as exc:
        if isinstance(exc, FootageError):
            return DroneClipResult(_replace(ground0, status="failed", reason=f"drone registration failed: {exc}",
                                            ground_map=None), None, frames_decoded=decoded)
        raise
    finally:
        reader.close()
        pending.clear()
        if bar is not None:
            bar.close()
    if reader.truncated and reader.error is not None:
        logger.warning("%s: %s", label, reader.error)

    # the whole clip's ground map: registered stretch interpolated, outside it held
    stack = np.array([_frame_homography(coarse, good, k, stride, last_strided) for k in range(count)])
    registered = np.zeros(count, bool)
    inliers = np.zeros(count, int)
    rms = np.full(count, np.nan)
    for j, (n, e, ok) in stats.items():
        block = slice(j * stride, min((j + 1) * stride, count))
        inliers[block], rms[block], registered[block] = n, e, ok
    warnings: list[str] = []
    bad = [j for j, (_, _, ok) in stats.items() if not ok]
    if bad:
        warnings.append(f"{len(bad)} frames could not be registered (first: {bad[0] * stride}); their mapping is "
                        "interpolated")
    registration = DroneRegistration(stack, inliers, rms, registered, size, float(info.fps or 0.0), tuple(warnings))
    try:
        ground_map = DroneGroundMap.from_registration(ground0.ground_h, registration, camera=camera, height=height)
    except ValueError as exc:
        return DroneClipResult(_replace(ground0, status="failed", reason=str(exc), ground_map=None), None,
                               frames_decoded=decoded)
    ground = _replace(ground0, ground_map=ground_map, registration=registration,
                      warnings=tuple(ground0.warnings) + tuple(warnings))
    path = tracker.finish(ground_map, None) if tracker is not None else None
    copy_path = copy_job = None
    if copy_frames is not None and copy_from is not None:
        copy_frames.keep(copy_from, math.inf if copy_until is None else copy_until)
        if len(copy_frames) and review_copy.encoder is not None:
            copy_job = review_copy.encoder.write(copy_frames, review_copy.path, crf=review_copy.crf,
                                                 preset=review_copy.preset)
        elif len(copy_frames):
            copy_frames.write(review_copy.path, crf=review_copy.crf, preset=review_copy.preset)
            copy_path = Path(review_copy.path)
    if copy_frames is not None:
        copy_frames.release()  # encoded or copied: the next tee reuses the pictures
    logger.info("%s: single pass decoded %d of %d frames", label, decoded, count)
    return DroneClipResult(ground, path, copy_path, decoded, copy_job)
