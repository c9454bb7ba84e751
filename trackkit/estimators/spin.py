"""Spin from the dark line on the disc's bottom plate, seen by the ground camera.

For each clean ground-camera frame the bottom plate is sampled *in the disc's own plane*: points
``C + rho (cos(theta) e1 + sin(theta) e2) + z_plate n`` (disc centre ``C`` from the motion fit,
normal ``n`` from the attitude fit, ``(e1, e2, n)`` a fixed right-handed basis) are projected
through the calibrated camera and the image is sampled there. This maps the tilted, moving disc
back to a circle exactly (no affine approximation), so the angle of the line is measured in one
fixed frame for every frame. The line is a diameter: it looks the same after half a turn, so its
angle is the phase of the second angular harmonic of the ring profile (mod pi). Where the image
shows the plate away from where the camera model projects it (a calibrated fisheye extrapolated
towards the image corners), :func:`plate_shift` moves the annulus onto the observed plate.

Angles are unwrapped against the rate predicted from a periodogram of ``exp(2 i theta)``
(the spectral estimate, kept as a cross-check), then fitted with a straight line against the
frames' field times (sub-frame: real timestamps). A positive slope is counter-clockwise about
the top normal, i.e. counter-clockwise seen from above (``spin_direction = -1``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray

from .geometry import plane_basis, silhouette_centroid_offsets

__all__ = ["SpinFit", "line_angles", "plate_shift", "fit_spin", "periodogram_rate"]

#: Part of the plate shift (:func:`plate_shift`) left to the camera model, px: the silhouette
#: centroid's frame-to-frame scatter about its constant offset is ~0.3 px with the true cameras,
#: and shifting by that much only moved the annulus by its noise (sample median spin error 0.23
#: -> 0.31 %); a mapping error worth correcting is pixels (4-5 px on sample_105's ground camera).
SHIFT_DEADBAND_PX = 0.5

#: Height of the flight plate's underside above the disc's centre of mass, as a fraction of the
#: diameter (default driver profile: about 4 mm for 211 mm).
PLATE_Z = 0.004 / 0.211


@dataclass(frozen=True)
class SpinFit:
    """Result of :func:`fit_spin`.

    Attributes
    ----------
    rate : float
        Spin magnitude, rad/s.
    rate_sigma : float
        Its 1-sigma uncertainty from the fit, rad/s.
    direction : int
        +1 clockwise seen from above, -1 counter-clockwise (``ReleaseParameters.spin_direction``).
    spectral_rate : float
        Periodogram estimate, rad/s.
    frames : int
        Frames used.
    rms : float
        RMS of the angle residuals, rad.
    ok : bool
    message : str
    """

    rate: float
    rate_sigma: float
    direction: int
    spectral_rate: float
    frames: int
    rms: float
    ok: bool
    message: str = ""


def line_angles(images: NDArray[np.uint8], origin: tuple[int, int], scale: float, camera,
                centres: NDArray[np.float64], normal: NDArray[np.float64], diameter: float,
                plate_fraction: tuple[float, float] = (0.15, 0.7),
                shift: NDArray[np.float64] | None = None) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Angle of the plate line in each frame, in the plane basis of ``normal``.

    Parameters
    ----------
    images : ndarray, shape (N, h, w, 3) or (N, h, w), uint8
        Working crops (colour or luma) (see :class:`trackkit.estimators.tracking.DiscObservations`).
    origin : (int, int)
        Full-resolution pixel of the crops' top-left corner.
    scale : float
        Working scale of the crops.
    camera : calibration.Camera
    centres : ndarray, shape (N, 3), field m
    normal : ndarray, shape (3,) or (N, 3)
        The disc's top normal, one for all frames or one per frame (the normal precesses
        several degrees over a fit window: a plate sampled in a plane that is not the disc's
        turns slower or faster than the disc).
    diameter : float, m
    plate_fraction : (float, float)
        Inner and outer radius of the sampled annulus, as fractions of the flight plate's radius.
    shift : ndarray, shape (N, 2), full-resolution px, optional
        Added to every projected sample of a frame: where the image puts the plate against where
        the camera model puts it (:func:`plate_shift`). None = no shift.

    Returns
    -------
    angle : ndarray, shape (N,), rad in [0, pi)
    strength : ndarray, shape (N,)
        Relative depth of the line (second-harmonic amplitude over the mean level); NaN where
        the plate left the crop.
    """
    n = images.shape[0]
    normal = np.asarray(normal, dtype=float)
    if normal.shape not in ((3,), (n, 3)):
        raise ValueError(f"normal must have shape (3,) or ({n}, 3), got {normal.shape}")
    basis = plane_basis(np.broadcast_to(normal, (n, 3)))  # (N, 3, 3)
    radius = diameter / 2 * 0.8  # the flight plate inside the rim
    thetas = np.linspace(0.0, 2 * np.pi, 180, endpoint=False)
    rhos = np.linspace(plate_fraction[0], plate_fraction[1], 8) * radius
    rings = (rhos[None, :, None, None] * (np.cos(thetas)[None, None, :, None] * basis[:, None, None, 0]
                                          + np.sin(thetas)[None, None, :, None] * basis[:, None, None, 1])
             + PLATE_Z * diameter * basis[:, None, None, 2]).reshape(n, -1, 3)
    if shift is not None:
        shift = np.asarray(shift, dtype=float)
        if shift.shape != (n, 2):
            raise ValueError(f"shift: expected shape ({n}, 2) (one pixel offset per frame), got {shift.shape}")
    angle = np.full(n, np.nan)
    strength = np.full(n, np.nan)
    for i in range(n):
        px = camera.project(centres[i] + rings[i])
        if shift is not None and np.all(np.isfinite(shift[i])):
            px = px + shift[i]
        wx = (px[:, 0] - origin[0] + 0.5) * scale - 0.5
        wy = (px[:, 1] - origin[1] + 0.5) * scale - 0.5
        h, w = images.shape[1:3]
        if not (np.all(np.isfinite(wx)) and wx.min() >= 0 and wy.min() >= 0 and wx.max() <= w - 1 and wy.max() <= h - 1):
            continue
        gray = (images[i] if images[i].ndim == 2 else cv2.cvtColor(images[i], cv2.COLOR_BGR2GRAY)).astype(np.float32)
        vals = cv2.remap(gray, wx.astype(np.float32).reshape(1, -1), wy.astype(np.float32).reshape(1, -1),
                         cv2.INTER_LINEAR).reshape(rhos.size, thetas.size).mean(axis=0)
        z = np.sum(vals * np.exp(-2j * thetas))
        # a profile peaking at theta0 has z ~ exp(-2i theta0): the harmonic's peak is at
        # -arg(z) / 2 (the sign matters: +arg(z) / 2 mirrors the angle and with it the spin
        # direction); the dark line, the profile's minimum, is half a period from that peak
        angle[i] = (-np.angle(z) / 2 + np.pi / 2) % np.pi
        strength[i] = 2 * abs(z) / vals.size / max(float(vals.mean()), 1.0)
    return angle, strength


def plate_shift(camera, centres: NDArray[np.float64], normal: NDArray[np.float64], diameter: float,
                observed: NDArray[np.float64]) -> NDArray[np.float64]:
    """How far the image moves the plate from where the camera model puts it, per frame, in px.

    The sampled annulus is only a few pixels across on the ground camera (the plate's image is
    10-20 px across its short axis at 50-60 deg off axis), and a line angle moves by degrees when
    the annulus is a pixel off the plate. A calibrated fisheye whose views did not reach the
    image's corners extrapolates its distortion there: sample_105's ground camera projects the
    disc 4-5 px from where its image is at 57-59 deg off axis (the true lens: 0.03 px), which
    turned the line angles of the last frames into noise and biased the rate (8.8 % on
    sample_105/01). The silhouette centroid shows where the plate is: the observed centroid minus
    the one the model predicts (:func:`.geometry.silhouette_centroid_offsets`) is that error, plus
    the detector's own offset, which is about constant over a throw (0.5-1 px also with the true
    cameras, where shifting by it made sample_103/01's rate 2.6 % low instead of 0.4 %). So the
    median over the frames is taken off: what is left is the part that drifts as the disc crosses
    the image, the mapping's error, plus the centroid's scatter, which the shift's length less
    :data:`SHIFT_DEADBAND_PX` (and no shift below it) keeps out.

    Parameters
    ----------
    camera : calibration.Camera
    centres : ndarray, shape (N, 3), field m
        Disc centres (the motion fit's).
    normal : ndarray, shape (3,) or (N, 3)
        Top normal(s).
    diameter : float, m
    observed : ndarray, shape (N, 2), full-resolution px
        Silhouette centroids (``DiscObservations.centre``); NaN where not measured.

    Returns
    -------
    ndarray, shape (N, 2), px
        For :func:`line_angles`; NaN where either centroid is missing (no shift there), zeros
        when no frame has both.
    """
    centres = np.asarray(centres, dtype=float).reshape(-1, 3)
    observed = np.asarray(observed, dtype=float)
    if observed.shape != (centres.shape[0], 2):
        raise ValueError(f"observed: expected shape ({centres.shape[0]}, 2) like centres, got {observed.shape}")
    residual = observed - (camera.project(centres) + silhouette_centroid_offsets(camera, centres, normal, diameter))
    finite = np.all(np.isfinite(residual), axis=1)
    if not finite.any():
        return np.zeros_like(residual)
    drift = residual - np.median(residual[finite], axis=0)
    length = np.linalg.norm(drift, axis=1, keepdims=True)
    # soft threshold: continuous in the drift, zero within the centroid's scatter
    return drift * np.maximum(0.0, 1.0 - SHIFT_DEADBAND_PX / np.maximum(length, 1e-12))


def periodogram_rate(t: NDArray[np.float64], angle: NDArray[np.float64], *, low: float = 10.0,
                     high: float = 450.0) -> float:
    """Rate (rad/s, signed: + counter-clockwise) maximising the periodogram of exp(2 i angle)."""
    omega = np.linspace(-high, high, 4001)
    omega = omega[np.abs(omega) >= low]
    signal = np.exp(2j * angle)
    power = np.abs(np.exp(-2j * omega[:, None] * t[None, :]) @ signal)
    return float(omega[int(np.argmax(power))])


def fit_spin(t: NDArray[np.float64], angle: NDArray[np.float64], frame_period: float) -> SpinFit:
    """Unwrap line angles (mod pi) and fit their rate.

    Parameters
    ----------
    t : ndarray, shape (N,), s, field times of the frames
    angle : ndarray, shape (N,), rad mod pi
    frame_period : float, s (nominal, for the frames-per-revolution figure's caller)

    Returns
    -------
    SpinFit
    """
    ok = np.isfinite(angle)
    t, angle = t[ok], angle[ok]
    if t.size < 4:
        return SpinFit(math.nan, math.nan, 0, math.nan, int(t.size), math.nan, False,
                       f"spin: the plate line was measured in only {t.size} frames (need 4)")
    spectral = periodogram_rate(t, angle)
    # unwrap against the spectral prediction: robust to dropped frames and fast spin
    unwrapped = np.empty_like(angle)
    unwrapped[0] = angle[0]
    for i in range(1, angle.size):
        pred = unwrapped[i - 1] + spectral * (t[i] - t[i - 1])
        unwrapped[i] = angle[i] + np.pi * np.round((pred - angle[i]) / np.pi)
    A = np.column_stack([np.ones_like(t), t - t.mean()])
    coef, *_ = np.linalg.lstsq(A, unwrapped, rcond=None)
    res = unwrapped - A @ coef
    # one robust pass: drop frames off by more than 4 MAD (a hand or blur hiding the line)
    mad = 1.48 * np.median(np.abs(res)) + 1e-3
    keep = np.abs(res) < 4 * mad + 0.02
    if keep.sum() >= 4 and keep.sum() < keep.size:
        A, unwrapped, t = A[keep], unwrapped[keep], t[keep]
        coef, *_ = np.linalg.lstsq(A, unwrapped, rcond=None)
        res = unwrapped - A @ coef
    dof = max(t.size - 2, 1)
    s2 = max(float(res @ res / dof), (0.5 * math.pi / 180) ** 2)
    cov = np.linalg.inv(A.T @ A) * s2
    rate = float(coef[1])
    sigma = float(math.sqrt(cov[1, 1]))
    rms = float(np.sqrt(np.mean(res ** 2)))
    agree = abs(abs(spectral) - abs(rate)) < max(0.1 * abs(rate), 6 * sigma, 2 * math.pi / (float(np.ptp(t)) + frame_period) / 2)
    okfit = bool(rms < 0.15 and agree and abs(rate) > 5.0)
    msg = "" if okfit else (f"spin fit poor: rms {math.degrees(rms):.1f} deg, line fit {rate:.1f} rad/s vs "
                            f"periodogram {spectral:.1f} rad/s")
    return SpinFit(abs(rate), sigma, -1 if rate > 0 else 1, abs(spectral), int(t.size), rms, okfit, msg)
