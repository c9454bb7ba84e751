"""The disc's attitude at release from its silhouettes in every near camera.

Each clean detection gives the area covariance of the disc's silhouette (pixels^2). For a
candidate top normal ``n`` and the disc centre from the motion fit, the predicted covariance is
that of the projected convex outline of the real disc shape (:mod:`.geometry`; rim thickness,
perspective and lens distortion included), plus two nuisance terms per camera: a boundary
offset of the segmentation (both semi-axes grow by ``delta`` pixels) and motion blur along the
image velocity (exposure time).

The normal is parametrised directly by the release definition: ``(roll, nose)`` with pitch and
yaw from the motion fit, ``n = normal_from_release(roll, nose, pitch, yaw)``, so the fit returns
the Table 1 angles; the uncertainty of pitch (and yaw) is propagated into nose (and roll)
afterwards, since nose is the attitude *relative* to the velocity. A coarse grid of the cost
picks the starts (the two best separated minima: the two-fold ambiguity of a single view,
normal tilted toward or away from a camera), each refined by one local least-squares fit.
"""

from __future__ import annotations

import dataclasses
import logging
import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import least_squares

from .geometry import moments_to_ellipse, normal_from_release, projection_jacobian, silhouette_moments

__all__ = ["AttitudeData", "AttitudeFit", "fit_attitude", "normal_rotations", "rotation_between"]

log = logging.getLogger(__name__)

#: A detection whose RMS weighted residual exceeds this many times its camera's median (and
#: :data:`OUTLIER_FLOOR`) is an outlier of the attitude fit. On rendered throws the largest
#: residual of a clean camera was 1.4-3.9x its median; silhouettes of a disc half hidden by
#: the hand that the tracker did not flag gave 5-10x.
OUTLIER_FACTOR = 5.0
#: Detections per camera (evenly spaced) and outline directions used to rank the coarse grid's
#: starting points (the refinements use all detections and 96 directions).
GRID_DETECTIONS = 12
GRID_DIRECTIONS = 48
#: Smallest residual treated as an outlier (weighted units; camera medians are 0.1-1.3).
OUTLIER_FLOOR = 1.0


@dataclass(frozen=True)
class AttitudeData:
    """Clean detections of one camera for the attitude fit.

    Attributes
    ----------
    camera : calibration.Camera
    positions : ndarray, shape (N, 3), field m, disc centre (motion fit) at each detection
    velocity_px : ndarray, shape (N, 2), pixels/s, image velocity of the disc
    covariance : ndarray, shape (N, 2, 2), pixels^2, measured area covariance
    scale : float
        Working scale of the measurement (segmentation noise is per working pixel).
    rotations : ndarray, shape (N, 3, 3), optional
        Per detection, the rotation taking the disc's top normal at release to its normal at the
        detection's time (the attitude changes after release: precession, :func:`normal_rotations`);
        None = the normal at release for every detection.
    correction : ndarray, shape (N, 2, 2), optional
        Pixels^2, added to the linearised predicted covariance of every candidate normal: the
        exact projected outline's covariance minus the linearised one at a nearby attitude
        (:func:`.geometry.silhouette_projection_correction`); None = no correction.
    """

    camera: object
    positions: NDArray[np.float64]
    velocity_px: NDArray[np.float64]
    covariance: NDArray[np.float64]
    scale: float = 1.0
    rotations: NDArray[np.float64] | None = None
    correction: NDArray[np.float64] | None = None

    def __post_init__(self) -> None:
        n = len(self.positions)
        if self.correction is not None and np.shape(self.correction) != (n, 2, 2):
            raise ValueError(f"AttitudeData.correction: expected shape ({n}, 2, 2) (one per detection), "
                             f"got {np.shape(self.correction)}")


@dataclass(frozen=True)
class AttitudeFit:
    """Result of :func:`fit_attitude`.

    Attributes
    ----------
    roll, nose : float, rad
    covariance : ndarray, shape (2, 2), rad^2 (fit only; pitch propagation is done by the caller)
    normal : ndarray, shape (3,)
    chi2 : float
    used : dict of str to int
    blur : dict of str to (float, float)
        Fitted boundary offset (px) and exposure (s) per camera.
    ok : bool
    message : str
    alternative : tuple of (float, float, float), optional
        The best other minimum of the cost, at least 20 deg away in (roll, nose) (the two-fold
        ambiguity of a view): ``(roll, nose, delta_chi2)``, rad, with ``delta_chi2`` its sum of
        squared residuals above the solution's over ``max(chi2, 1)``; None when no other
        minimum was refined (given ``starts``, or a grid with a single basin).
    rejected : dict of str to int
        Detections left out per camera as outliers of the fit (``robust``).
    """

    roll: float
    nose: float
    covariance: NDArray[np.float64]
    normal: NDArray[np.float64]
    chi2: float
    used: dict
    blur: dict
    ok: bool
    message: str = ""
    alternative: tuple | None = None
    rejected: dict = field(default_factory=dict)


def fit_attitude(data: list[AttitudeData], pitch: float, yaw: float, *, diameter: float = 0.211,
                 starts: tuple[tuple[float, float], ...] | None = None, robust: bool = True) -> AttitudeFit:
    """Fit roll and nose to the silhouettes of all cameras.

    Parameters
    ----------
    data : list of AttitudeData
    pitch, yaw : float
        Launch angle and heading of the velocity (motion fit), rad.
    diameter : float
        Disc diameter, m.
    starts : tuple of (roll, nose), optional
        Starting points, rad (default: the best minima of a coarse grid over +-60 deg roll and
        +-25 deg nose, each refined once).
    robust : bool
        Leave out detections whose residual exceeds :data:`OUTLIER_FACTOR` times the camera's
        median (and :data:`OUTLIER_FLOOR`) and refit once (``AttitudeFit.rejected``).

    Returns
    -------
    AttitudeFit
    """
    data = [d for d in data if len(d.positions) >= 2]
    if not data:
        return AttitudeFit(math.nan, math.nan, np.full((2, 2), np.nan), np.full(3, np.nan), math.nan, {}, {},
                           False, "no clean silhouettes for the attitude")
    # every camera's detections in one stack (one compiled silhouette pass per evaluation)
    n_cam = len(data)
    sizes = [len(d.positions) for d in data]
    cam = np.repeat(np.arange(n_cam), sizes)  # camera of each detection
    n_det = cam.size
    jac_all = np.concatenate([projection_jacobian(d.camera, d.positions) for d in data])
    rot_all = np.concatenate([np.broadcast_to(np.eye(3), (len(d.positions), 3, 3)) if d.rotations is None
                              else d.rotations for d in data])
    velocity = np.concatenate([d.velocity_px for d in data])
    covariance = np.concatenate([d.covariance for d in data])
    # the model is linearised covariance + correction: subtracting the correction from the
    # measurement is the same residual and keeps the silhouette cache per (roll, nose)
    correction = np.concatenate([np.zeros((len(d.positions), 2, 2)) if d.correction is None else d.correction
                                 for d in data])
    measured = _packed(covariance - correction)
    scales = np.array([d.scale for d in data], dtype=float)
    scale = scales[cam]
    # measured covariance noise: boundary noise (~0.15 working px) times the blob size
    size = np.sqrt(np.maximum(np.trace(covariance, axis1=1, axis2=2), 1e-6))
    weight = (1.0 / (0.25 / scale * 2.0 * size + 0.05 / scale ** 2))[:, None]
    rows = np.arange(3 * n_det).reshape(n_det, 3)
    cache: dict = {}

    def ellipses(normal, sub=slice(None), directions=96):
        # silhouette ellipses (axes (..., n, 2), angle (..., n)) of the detections ``sub`` for
        # release normal(s) (..., 3)
        normals = np.einsum("nij,...j->...ni", rot_all[sub], normal)
        lead, n = normals.shape[:-2], normals.shape[-2]
        jac = np.broadcast_to(jac_all[sub], lead + (n, 2, 3)).reshape(-1, 2, 3)
        axes, angle = moments_to_ellipse(silhouette_moments(jac, normals.reshape(-1, 3), diameter, directions)[1])
        return axes.reshape(lead + (n, 2)), angle.reshape(lead + (n,))

    def silhouettes(roll, nose):
        # the silhouettes depend on (roll, nose) only: the nuisances reuse them
        key = (float(roll), float(nose))
        if key not in cache:
            if len(cache) > 64:
                cache.clear()
            cache[key] = ellipses(normal_from_release(roll, nose, pitch, yaw))
        return cache[key]

    def detection_residuals(x, sil, sub=slice(None)):
        # weighted packed (xx, sqrt2 xy, yy) residuals of the detections ``sub``, shape (..., n, 3),
        # and their derivatives by each detection's camera's boundary offset and exposure
        c = cam[sub]
        model, d_delta, d_expo = _model_moments(sil[0], sil[1], x[2 + 2 * c], x[3 + 2 * c], velocity[sub])
        w = weight[sub]
        return (model - measured[sub]) * w, d_delta * w, d_expo * w

    def priors(x):
        # weak priors on the nuisances: a boundary offset of a pixel, exposure below 1/250 s
        out = np.empty(2 * n_cam)
        out[0::2] = x[2::2] * scales
        out[1::2] = x[3::2] / 4e-3
        return out

    def residuals(x):
        return np.concatenate([detection_residuals(x, silhouettes(x[0], x[1]))[0].ravel(), priors(x)])

    def jacobian(x, step=_FD_STEP, central=False):
        # roll, nose by finite differences of the silhouettes; the nuisances analytically. The
        # outline polygon's vertex jumps where the supporting ring of a direction changes (tiny
        # steps in the moments): a step of 1e-4 rad keeps them out of the derivative (scipy's
        # default 1.5e-8 turned one into a roll sigma of 0.001 deg on train_504/03)
        # one evaluation at x gives the base residuals and the nuisances' analytic derivatives
        res0, d_delta, d_expo = detection_residuals(x, silhouettes(x[0], x[1]))
        base = np.concatenate([res0.ravel(), priors(x)])
        jac = np.zeros((base.size, x.size))
        for i in range(2):
            h = step if x[i] + step <= upper[i] else -step
            xh = x.copy()
            xh[i] += h
            if central:
                xl = x.copy()
                xl[i] -= h
                jac[:, i] = (residuals(xh) - residuals(xl)) / (xh[i] - xl[i])
            else:
                jac[:, i] = (residuals(xh) - base) / (xh[i] - x[i])
        jac[rows, 2 + 2 * cam[:, None]] = d_delta
        jac[rows, 3 + 2 * cam[:, None]] = d_expo
        k = np.arange(n_cam)
        jac[3 * n_det + 2 * k, 2 + 2 * k] = scales
        jac[3 * n_det + 2 * k + 1, 3 + 2 * k] = 1 / 4e-3
        return jac

    lower = np.concatenate([[-1.5, -1.5], np.tile([-3.0, 0.0], n_cam)])
    upper = np.concatenate([[1.5, 1.5], np.tile([3.0, 5e-3], n_cam)])
    nuisance0 = np.tile([0.3, 5e-4], n_cam)
    if starts is None:
        # coarse grid of the cost with the nuisances at their typical values (all grid points in
        # one pass, on at most GRID_DETECTIONS evenly spaced detections per camera and a coarser
        # outline: the grid only ranks starts), then one local refinement from each of the two
        # best separated grid minima (the two-fold ambiguity)
        grid = [(math.radians(r), math.radians(n)) for r in np.arange(-60.0, 60.1, 7.5)
                for n in np.arange(-25.0, 25.1, 5.0)]
        g = np.array(grid)
        x_typ = np.concatenate([[0.0, 0.0], nuisance0])
        offsets = np.concatenate([[0], np.cumsum(sizes)[:-1]])
        sub = np.concatenate([o + np.unique(np.linspace(0, n - 1, min(n, GRID_DETECTIONS)).round().astype(int))
                              for o, n in zip(offsets, sizes)])
        sil = ellipses(normal_from_release(g[:, 0], g[:, 1], pitch, yaw), sub, GRID_DIRECTIONS)
        res = detection_residuals(x_typ, sil, sub)[0]
        costs = np.sum(res ** 2, axis=(1, 2))
        order = np.argsort(costs)
        chosen = [grid[order[0]]]
        for i in order[1:]:
            # the best grid point of another basin is always refined: whether that minimum is
            # excluded (the ambiguity resolved) is reported in ``alternative``
            if all(math.hypot(grid[i][0] - c[0], grid[i][1] - c[1]) > math.radians(20) for c in chosen):
                chosen.append(grid[i])
                break
        starts = tuple(chosen)
    solutions = []
    for s in starts:
        x0 = np.concatenate([s, nuisance0])
        x0 = np.clip(x0, lower + 1e-9, upper - 1e-9)
        solutions.append(least_squares(residuals, x0, jac=jacobian, bounds=(lower, upper), method="trf",
                                       x_scale="jac", max_nfev=100))
    solutions.sort(key=lambda sol: sol.cost)
    sol = solutions[0]
    if robust:
        # a detection the solution cannot explain (the disc partly hidden by the hand, another
        # blob merged in) is left out and the rest refitted from the solutions found
        chi = np.sqrt(np.mean(detection_residuals(sol.x, silhouettes(sol.x[0], sol.x[1]))[0] ** 2, axis=-1))
        keep = np.ones(n_det, bool)
        for k in range(n_cam):
            mine = cam == k
            keep[mine] = chi[mine] <= max(OUTLIER_FACTOR * float(np.median(chi[mine])), OUTLIER_FLOOR)
        if not keep.all():
            masks = np.split(keep, np.cumsum(sizes)[:-1])
            kept = [dataclasses.replace(d, positions=d.positions[m], velocity_px=d.velocity_px[m],
                                        covariance=d.covariance[m],
                                        rotations=None if d.rotations is None else d.rotations[m],
                                        correction=None if d.correction is None else d.correction[m])
                    for d, m in zip(data, masks)]
            rejected = {d.camera.name: int((~m).sum()) for d, m in zip(data, masks) if not m.all()}
            log.info("attitude: detections left out as outliers of the silhouette fit: %s", rejected)
            refit = fit_attitude(kept, pitch, yaw, diameter=diameter,
                                 starts=tuple((float(o.x[0]), float(o.x[1])) for o in solutions), robust=False)
            return dataclasses.replace(refit, rejected=rejected)
    r = sol.fun
    dof = max(r.size - sol.x.size, 1)
    chi2 = float(r @ r / dof)
    # the covariance from central differences over a wider step (the fit's own Jacobian is
    # local to its last step)
    jac = jacobian(sol.x, _COVARIANCE_STEP, central=True)
    cov = np.linalg.pinv(jac.T @ jac)[:2, :2] * max(chi2, 1.0)
    normal = normal_from_release(sol.x[0], sol.x[1], pitch, yaw)
    used = {d.camera.name: int(len(d.positions)) for d in data}
    blur = {d.camera.name: (float(sol.x[2 + 2 * k]), float(sol.x[3 + 2 * k])) for k, d in enumerate(data)}
    ok = bool(np.all(np.isfinite(cov)) and abs(sol.x[0]) < 1.45 and abs(sol.x[1]) < 1.45)
    alternative = None
    others = [o for o in solutions[1:]
              if math.hypot(o.x[0] - sol.x[0], o.x[1] - sol.x[1]) > math.radians(20) / 2]
    if others:
        o = others[0]
        alternative = (float(o.x[0]), float(o.x[1]), float(2 * (o.cost - sol.cost) / max(chi2, 1.0)))
    return AttitudeFit(float(sol.x[0]), float(sol.x[1]), cov, normal, chi2, used, blur, ok,
                       "" if ok else "attitude fit at its bounds", alternative)


#: Forward-difference step of the (roll, nose) derivatives in the fit, rad.
_FD_STEP = 1e-4
#: Central-difference step of the (roll, nose) derivatives for the covariance, rad (0.06 deg).
_COVARIANCE_STEP = 1e-3


def _model_moments(axes, angle, delta, expo, velocity):
    """Predicted packed silhouette covariance with the nuisances, and its derivatives by them.

    Parameters
    ----------
    axes : ndarray, shape (..., N, 2), px
        Semi-axes of the predicted silhouette's ellipse (:func:`.geometry.moments_to_ellipse`).
    angle : ndarray, shape (..., N), rad
    delta : ndarray, shape (N,), px
        Boundary offset of the segmentation (both semi-axes grow by it), per detection.
    expo : ndarray, shape (N,), s
        Exposure time (motion blur along the image velocity), per detection.
    velocity : ndarray, shape (N, 2), px/s

    Returns
    -------
    model, d_delta, d_expo : ndarray, shape (..., N, 3)
        :func:`_packed` covariance (px^2) and its derivatives (per px, per s).
    """
    a = axes[..., 0] + delta
    b_raw = axes[..., 1] + delta
    b = np.maximum(b_raw, 0.05)
    c, s = np.cos(angle), np.sin(angle)
    cc, ss, cs = c * c, s * s, math.sqrt(2) * c * s
    la, lb = a * a / 4, b * b / 4
    da, db = a / 2, np.where(b_raw > 0.05, b / 2, 0.0)
    vv = np.stack([velocity[:, 0] ** 2, math.sqrt(2) * velocity[:, 0] * velocity[:, 1], velocity[:, 1] ** 2], -1)

    def rotated(p, q):
        return np.stack([cc * p + ss * q, cs * (p - q), ss * p + cc * q], -1)

    blur = (expo ** 2 / 12.0)[:, None] * vv
    return rotated(la, lb) + blur, rotated(da, db), np.broadcast_to((expo / 6.0)[:, None] * vv, a.shape + (3,))


def _packed(m):
    """(..., 2, 2) symmetric -> (..., 3) ``(xx, sqrt(2) xy, yy)`` (the Frobenius norm kept)."""
    return np.stack([m[..., 0, 0], math.sqrt(2) * m[..., 0, 1], m[..., 1, 1]], axis=-1)

def rotation_between(a: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
    """Smallest rotations taking unit vectors ``a`` to ``b``.

    Parameters
    ----------
    a : ndarray, shape (3,)
    b : ndarray, shape (N, 3)
        Unit vectors.

    Returns
    -------
    ndarray, shape (N, 3, 3)
        ``R[i] @ a == b[i]``; the rotation is about ``a x b[i]`` (identity where they are equal).
    """
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float).reshape(-1, 3)
    axis = np.cross(a, b)  # sin(angle) * unit axis
    cos = b @ a
    k = np.zeros((b.shape[0], 3, 3))
    k[:, 0, 1], k[:, 0, 2], k[:, 1, 2] = -axis[:, 2], axis[:, 1], -axis[:, 0]
    k[:, 1, 0], k[:, 2, 0], k[:, 2, 1] = axis[:, 2], -axis[:, 1], axis[:, 0]
    # Rodrigues with K built from sin * axis: R = I + K + K^2 (1 - cos) / sin^2 = I + K + K^2 / (1 + cos)
    return np.eye(3)[None] + k + (k @ k) / (1.0 + np.maximum(cos, -1 + 1e-12))[:, None, None]


def normal_rotations(disc, release, times: NDArray[np.float64], wind=None) -> NDArray[np.float64]:
    """How the disc's top normal turns after release, predicted by the flight model.

    The disc is not frozen at its release attitude while the cameras watch it: the pitching
    moment precesses it (``dphi/dt = -M / (omega (I_xy - I_z))``, some 20-25 deg/s in roll for a
    typical throw), so detections 0.05-0.15 s after release show a normal a few degrees away
    from the release normal. This simulates the release (``simcore.simulate``) and returns, per
    time, the smallest rotation from the simulated normal at release to the simulated normal
    then; applied to a candidate release normal it predicts the normal at that detection.

    Parameters
    ----------
    disc : simcore.Disc
    release : simcore.ReleaseParameters
        The release to simulate (an estimate; the correction depends on it only weakly).
    times : ndarray, shape (N,), s since release
        Times of the detections; times <= 0 (still in the hand) get the identity.
    wind : simcore.Wind, optional
        Still air if None.

    Returns
    -------
    ndarray, shape (N, 3, 3)
        Rotations; the identity everywhere if the flight cannot be simulated (logged).
    """
    import simcore  # local: only this function needs the flight model

    times = np.asarray(times, dtype=float).reshape(-1)
    out = np.tile(np.eye(3), (times.size, 1, 1))
    after = times > 0
    if not after.any():
        return out
    try:
        traj = simcore.simulate(disc, release, wind)
    except (ValueError, simcore.FlightError) as exc:
        log.warning("attitude: release not simulated (%s); normal held constant", exc)
        return out
    # times beyond the simulated flight (a landing within the window cannot happen) are clipped
    sample_t = np.concatenate([[0.0], np.minimum(times[after], float(traj.t[-1]))])
    normals = simcore.frames.body_axes(traj.sample(sample_t).attitude)[..., 2, :]
    normals = normals / np.linalg.norm(normals, axis=-1, keepdims=True)
    out[after] = rotation_between(normals[0], normals[1:])
    return out
