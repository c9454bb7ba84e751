"""Joint 3D motion fit of the disc just after release, from every near camera that saw it.

Model (field frame, m, s): ``p(t) = p0 + v0 t + a t^2 / 2 (+ c(t))`` over the first ~0.15 s of
flight; ``c(t)``, the flight model's departure from a constant acceleration (the jerk of lift
and drag settling after release), is optional and predicted by the caller (``curvature``).
Camera ``c`` sees the disc at video time ``s``; field time is ``t = s - tau_c``
(the cameras are not synchronised: each offset ``tau_c`` is a free parameter; relative offsets
are fixed by the geometry wherever two cameras see the same stretch of flight).

Time zero is the release. By the field frame's definition (origin on the ground below the
release point) the release is where the flight passes the origin: a soft constraint holds the
along-heading horizontal coordinate of ``p0`` at zero (``release_anchor="origin"``). With
``release_anchor="cameras"`` the offsets keep their priors (release instants detected in the
videos) instead.

Residuals are reprojection errors of the detected silhouette centroids (pixels, through each
camera's full lens model) over each detection's expected noise, plus the apparent size
(major semi-axis of the area moments against ``R`` times the lens's largest scale across the
line of sight, :func:`_major_scale`) at a low weight: the only
depth information a single camera has. The result's covariance is ``(J^T J)^-1`` scaled by
the reduced chi-square (never below 1).
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import least_squares

from .geometry import moments_to_ellipse, projection_jacobian

__all__ = ["CameraTrackData", "MotionFit", "fit_motion"]

log = logging.getLogger(__name__)

GRAVITY = np.array([0.0, 0.0, -9.81])


@dataclass(frozen=True)
class CameraTrackData:
    """Clean detections of one camera handed to the motion fit.

    Attributes
    ----------
    camera : calibration.Camera
    pts : ndarray, shape (N,), s, video time
    centre : ndarray, shape (N, 2), distorted pixels
    sigma : ndarray, shape (N,), pixels, centroid noise
    major : ndarray, shape (N,), pixels, major semi-axis of the area moments (NaN to skip)
    tau0 : float
        Prior video time of the release, s.
    tau_sigma : float
        Prior standard deviation of ``tau0``, s.
    """

    camera: object
    pts: NDArray[np.float64]
    centre: NDArray[np.float64]
    sigma: NDArray[np.float64]
    major: NDArray[np.float64]
    tau0: float
    tau_sigma: float


@dataclass(frozen=True)
class MotionFit:
    """Result of :func:`fit_motion`.

    Attributes
    ----------
    p0, v0, a : ndarray, shape (3,)
        Position (m), velocity (m/s), acceleration (m/s^2) at release, field frame.
    tau : dict of str to float
        Video time of the release in each camera, s.
    covariance : ndarray, shape (P, P)
        Of the parameter vector ``(p0, v0, a, tau...)``.
    rms : dict of str to float
        RMS reprojection residual per camera, pixels.
    chi2 : float
        Reduced chi-square of the fit.
    used : dict of str to int
        Detections used per camera.
    ok : bool
    message : str
    normalized_rms : dict of str to float
        RMS of each camera's reprojection residuals over their expected noise (about 1 for a
        camera consistent with the others; a wrong blob or a camera off by a frame gives much more).
    tau_shift : dict of str to float
        Fitted release video time minus its prior, in prior standard deviations.
    curvature : callable or None
        The ``curvature`` the fit was made with (:meth:`position` includes it).
    """

    p0: NDArray[np.float64]
    v0: NDArray[np.float64]
    a: NDArray[np.float64]
    tau: dict
    covariance: NDArray[np.float64]
    rms: dict
    chi2: float
    used: dict
    ok: bool
    message: str = ""
    normalized_rms: dict = field(default_factory=dict)
    tau_shift: dict = field(default_factory=dict)
    curvature: object = field(default=None, repr=False)

    def position(self, t) -> NDArray[np.float64]:
        """Fitted disc centre at field times ``t`` (shape (N,), s), shape (N, 3), m (with the curvature)."""
        t = np.asarray(t, dtype=float)
        pos = self.p0 + self.v0 * t[..., None] + 0.5 * self.a * t[..., None] ** 2
        return pos if self.curvature is None else pos + self.curvature(t)

    def derived(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Speed (m/s), pitch (rad), yaw (rad) and their 3x3 covariance."""
        v = self.v0
        speed = float(np.linalg.norm(v))
        horiz = math.hypot(v[0], v[1])
        values = np.array([speed, math.atan2(v[2], horiz), math.atan2(v[1], v[0])])
        jac = np.zeros((3, 3))
        jac[0] = v / speed
        jac[1] = np.array([-v[0] * v[2] / (horiz * speed ** 2), -v[1] * v[2] / (horiz * speed ** 2),
                           horiz / speed ** 2])
        jac[2] = np.array([-v[1] / horiz ** 2, v[0] / horiz ** 2, 0.0])
        cov_v = self.covariance[3:6, 3:6]
        return values, jac @ cov_v @ jac.T


def _initial(tracks: list[CameraTrackData], release_height: float) -> NDArray[np.float64]:
    """Rough p0, v0 from the best single camera (rays meeting a plausible plane)."""
    best = None
    for tr in tracks:
        role = getattr(tr.camera, "role", "")
        if role == "side":
            plane = (np.array([0.0, 0.0, release_height]), np.array([0.0, 1.0, 0.0]))
        elif role == "ground":
            plane = (np.array([0.0, 0.0, release_height]), np.array([0.0, 0.0, 1.0]))
        else:
            continue
        pts3 = tr.camera.intersect_plane(tr.centre, *plane)
        ok = np.all(np.isfinite(pts3), axis=1)
        if ok.sum() >= 3 and (best is None or ok.sum() > best[0]):
            t = tr.pts[ok] - tr.tau0
            A = np.column_stack([np.ones_like(t), t])
            coef, *_ = np.linalg.lstsq(A, pts3[ok], rcond=None)
            best = (ok.sum(), coef[0], coef[1])
    if best is None:
        return np.concatenate([[0.0, 0.0, release_height], [24.0, 0.0, 3.0]])
    p0, v0 = best[1], best[2]
    speed = np.linalg.norm(v0)
    if not 5.0 < speed < 60.0:
        v0 = v0 / max(speed, 1e-6) * 24.0
    return np.concatenate([p0, v0])


def fit_motion(tracks: list[CameraTrackData], *, release_height: float = 1.5,
               release_anchor: str = "origin", diameter: float = 0.211,
               size_weight: float = 0.3, curvature=None) -> MotionFit:
    """Fit the ballistic-with-drag motion model to the detections of all cameras.

    Parameters
    ----------
    tracks : list of CameraTrackData
        One per camera with clean post-release detections.
    release_height : float
        Nominal release height, m (initial guess only).
    release_anchor : {"origin", "cameras"}
        How time zero is fixed (module notes).
    diameter : float
        Disc diameter, m (apparent-size residuals).
    size_weight : float
        Weight of the apparent-size residuals relative to their nominal noise.
    curvature : callable, optional
        ``curvature(t) -> (N, 3)`` m: the flight's displacement beyond its quadratic Taylor
        expansion at release (zero with zero slope and curvature at ``t = 0``), added to the
        model at field times ``t``. Lift and drag change quickly after release (the angle of
        attack and the airspeed settle), so the acceleration is not constant over the window:
        in a 6 m/s cross-wind the quadratic alone biased the pitch by ~0.9 deg. The caller
        predicts it with the flight model from a first fit.

    Returns
    -------
    MotionFit
    """
    tracks = [t for t in tracks if len(t.pts) >= 3]
    nan3 = np.full(3, np.nan)
    if not tracks:
        return MotionFit(nan3, nan3, nan3, {}, np.full((9, 9), np.nan), {}, math.nan, {}, False,
                         "no camera has enough clean detections after the release")
    names = [t.camera.name for t in tracks]
    x0 = np.concatenate([_initial(tracks, release_height), GRAVITY, [t.tau0 for t in tracks]])
    radius = diameter / 2

    def model(x, tr, k):
        t = tr.pts - x[9 + k]
        pos = x[0:3] + x[3:6] * t[:, None] + 0.5 * x[6:9] * t[:, None] ** 2
        return pos if curvature is None else pos + curvature(t)

    def residuals(x, anchor):
        out = []
        for k, tr in enumerate(tracks):
            pos = model(x, tr, k)
            px = tr.camera.project(pos)
            r = (px - tr.centre) / tr.sigma[:, None]
            out.append(np.where(np.isfinite(r), r, 50.0).ravel())
            if size_weight > 0 and len(tracks) == 1:
                ok = np.isfinite(tr.major)
                if np.any(ok):
                    pred = radius * _major_scale(tr.camera, pos[ok])
                    r = size_weight * (tr.major[ok] - pred) / (0.05 * pred + 0.3)
                    out.append(np.where(np.isfinite(r), r, 50.0))
            out.append(np.array([(x[9 + k] - tr.tau0) / tr.tau_sigma]))
        # a ~ gravity + aerodynamic acceleration (|drag|, |lift| up to ~30 m/s^2)
        out.append((x[6:9] - GRAVITY) / 30.0)
        if anchor == "origin":
            heading = math.atan2(x[4], x[3])
            along = x[0] * math.cos(heading) + x[1] * math.sin(heading)
            out.append(np.array([along / 0.005]))
        return np.concatenate(out)

    # stage 1: offsets held at their priors, robust loss, from the rough start

    def stage1(y):
        return residuals(np.concatenate([y, x0[9:]]), "none")

    sol = least_squares(stage1, x0[:9], method="trf", loss="soft_l1", f_scale=3.0, x_scale="jac",
                        max_nfev=300)
    x = np.concatenate([sol.x, x0[9:]])
    keep_tracks = []
    for k, tr in enumerate(tracks):
        px = tr.camera.project(model(x, tr, k))
        err = np.linalg.norm(px - tr.centre, axis=1) / tr.sigma
        med = np.median(err)
        keep = err < max(5.0 * med, 6.0)
        keep_tracks.append(CameraTrackData(tr.camera, tr.pts[keep], tr.centre[keep], tr.sigma[keep],
                                           tr.major[keep], tr.tau0, tr.tau_sigma))
    tracks = keep_tracks
    # stage 2: everything free, the release anchored
    sol = least_squares(lambda y: residuals(y, release_anchor), x, method="trf", loss="linear",
                        x_scale="jac", max_nfev=400)
    x = sol.x
    r = sol.fun
    dof = max(r.size - x.size, 1)
    chi2 = float(r @ r / dof)
    try:
        jtj_inv = np.linalg.pinv(sol.jac.T @ sol.jac)
    except np.linalg.LinAlgError:
        jtj_inv = np.full((x.size, x.size), np.nan)
    cov = jtj_inv * max(chi2, 1.0)
    rms = {}
    used = {}
    nrms = {}
    shift = {}
    for k, tr in enumerate(tracks):
        px = tr.camera.project(model(x, tr, k))
        res = px - tr.centre
        if len(tr.pts) == 0:
            # every detection rejected as an outlier of the first stage: nothing agrees with the
            # others (inf fails the callers' consistency gate)
            rms[tr.camera.name] = nrms[tr.camera.name] = math.inf
        else:
            rms[tr.camera.name] = float(np.sqrt(np.mean(np.sum(res ** 2, axis=1))))
            nrms[tr.camera.name] = float(np.sqrt(np.mean(np.sum((res / tr.sigma[:, None]) ** 2, axis=1) / 2)))
        shift[tr.camera.name] = float((x[9 + k] - tr.tau0) / tr.tau_sigma)
        used[tr.camera.name] = int(len(tr.pts))
    speed = float(np.linalg.norm(x[3:6]))
    ok = bool(sol.success and 3.0 < speed < 80.0 and np.all(np.isfinite(cov[:6, :6])))
    message = "" if ok else f"motion fit failed ({sol.message}; speed {speed:.1f} m/s)"
    return MotionFit(x[0:3].copy(), x[3:6].copy(), x[6:9].copy(),
                     {n: float(x[9 + k]) for k, n in enumerate(names)}, cov, rms, chi2, used, ok, message,
                     nrms, shift, curvature)


def _major_scale(camera, points: NDArray[np.float64]) -> NDArray[np.float64]:
    """Largest image scale (pixels per m) of a length across the line of sight at each point.

    The disc's diameter perpendicular to the line of sight projects to the silhouette's major
    axis whatever the attitude. ``f / distance`` is that scale only on the optical axis: off
    axis the lens stretches it (a fisheye's tangential scale ``f theta / sin theta``; the ground
    camera sees the disc 40-65 deg off axis and measured it 10-15 % larger than ``f / distance``,
    which biased single-camera depths and speeds low by ~2 m/s). The largest singular value of
    the projection Jacobian restricted to the plane across the ray includes that.

    Parameters
    ----------
    camera : calibration.Camera
    points : ndarray, shape (N, 3), field m

    Returns
    -------
    ndarray, shape (N,), pixels per m (NaN where the point does not project)
    """
    jac = projection_jacobian(camera, points)
    ray = points - camera.center
    ray /= np.linalg.norm(ray, axis=1, keepdims=True)
    across = np.eye(3)[None] - ray[:, :, None] * ray[:, None, :]
    m = jac @ across
    out = np.full(points.shape[0], np.nan)
    # a point the lens cannot project (behind the camera, outside the model) has no scale
    finite = np.all(np.isfinite(m), axis=(1, 2))
    if finite.any():
        out[finite] = np.linalg.svd(m[finite], compute_uv=False)[:, 0]
    return out


def apparent_major(covariance: NDArray[np.float64]) -> NDArray[np.float64]:
    """Major semi-axis (pixels) of area-moment covariances, shape (N,)."""
    axes, _ = moments_to_ellipse(covariance)
    return axes[..., 0]
