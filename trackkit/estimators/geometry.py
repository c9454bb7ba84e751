"""Geometry of a disc seen by a calibrated camera: silhouettes, their second moments, attitude.

The disc is a solid of revolution (``simcore.geometry.profile_polyline``: ``(r, z)`` outline in
the disc frame, symmetry axis ``+z`` = top normal). Its image is not an ellipse of a circle: the
rim has a thickness (about 18 mm for a 211 mm driver), which matters most when the disc is seen
nearly edge-on, as the side camera sees it. The estimators therefore compare measured blob
moments with the moments of the *predicted silhouette* of the real shape:

1. the disc's convex outline in 3D, ``outline_offsets``: the profile's convex hull revolved;
2. linearised projection at the disc centre, ``projection_jacobian``: pixel offsets
   ``du = J @ dX`` (2x3, pixels per metre, perspective and lens distortion included; the disc is
   small against its distance, so the second-order terms are below 0.1 px, but on the ground
   camera's fisheye they make the ellipse ~0.03 px too elongated, worth 0.3 deg of nose:
   ``silhouette_projection_correction`` gives the exact outline's difference for the fit);
3. the silhouette polygon = convex hull of ``J @ offsets``; its area moments
   (``silhouette_moments``) are what a segmentation mask measures.

Frames: field frame (x downrange, y left, z up), metres; pixels in the camera's distorted image.
"""

from __future__ import annotations

import math

import cv2
import numba
import numpy as np
from numpy.typing import NDArray

import simcore
from simcore.frames import body_axes

__all__ = [
    "outline_offsets",
    "projection_jacobian",
    "silhouette_moments",
    "silhouette_centroid_offsets",
    "silhouette_projection_correction",
    "profile_rings",
    "moments_to_ellipse",
    "plane_basis",
    "normal_from_release",
    "roll_nose_from_normal",
]

_HULL_CACHE: dict[tuple[float, int], NDArray[np.float64]] = {}
_RINGS_CACHE: dict[float, NDArray[np.float64]] = {}


def _profile_hull(diameter: float) -> NDArray[np.float64]:
    """Outer convex hull of the disc's ``(r, z)`` profile (r >= 0 side), shape (M, 2), m.

    The whole hull: the dome's top (up to 3 mm above the rim's top at the nose) and the rim
    foot both reach the silhouette when the disc is seen nearly edge-on.
    """
    rz = simcore.profile_polyline(simcore.DiscProfile().scaled(diameter))
    pts = np.vstack([rz, rz * [-1.0, 1.0]]).astype(np.float32)
    hull = cv2.convexHull(pts).reshape(-1, 2).astype(np.float64)
    hull = hull[hull[:, 0] >= 0]
    if hull.shape[0] > 16:
        # keep the extremes (top, bottom, outermost) and thin the rest evenly
        keep = {int(np.argmax(hull[:, 1])), int(np.argmin(hull[:, 1])), int(np.argmax(hull[:, 0]))}
        keep |= set(np.linspace(0, hull.shape[0] - 1, 14).astype(int).tolist())
        hull = hull[sorted(keep)]
    return hull


def profile_rings(diameter: float) -> NDArray[np.float64]:
    """The disc's convex hull as a stack of horizontal circles: rows ``(r, z)``, m, shape (M, 2)."""
    key = round(float(diameter), 6)
    if key not in _RINGS_CACHE:
        _RINGS_CACHE[key] = _profile_hull(diameter)
    return _RINGS_CACHE[key]


def outline_offsets(diameter: float, azimuths: int = 48) -> NDArray[np.float64]:
    """Points of the disc's convex outline in the disc frame.

    Parameters
    ----------
    diameter : float
        Outer diameter, m.
    azimuths : int
        Number of directions around the symmetry axis.

    Returns
    -------
    ndarray, shape (azimuths * M, 3), m
        Disc-frame points (x, y in the disc plane, z along the top normal) whose convex hull is
        the disc's convex hull.
    """
    key = (round(float(diameter), 6), int(azimuths))
    if key not in _HULL_CACHE:
        hull = profile_rings(diameter)
        phi = np.linspace(0.0, 2 * np.pi, azimuths, endpoint=False)
        # slightly enlarge r so the polygon (inscribed) keeps the circle's area moments
        r = hull[:, 0][None, :] * math.sqrt((2 * np.pi / azimuths) / math.sin(2 * np.pi / azimuths))
        z = np.broadcast_to(hull[:, 1][None, :], (azimuths, hull.shape[0]))
        pts = np.stack([r * np.cos(phi)[:, None], r * np.sin(phi)[:, None], z], axis=-1)
        _HULL_CACHE[key] = pts.reshape(-1, 3)
    return _HULL_CACHE[key]


def plane_basis(normal: NDArray[np.float64]) -> NDArray[np.float64]:
    """Right-handed orthonormal basis ``(e1, e2, n)`` with ``n`` along ``normal``.

    Parameters
    ----------
    normal : ndarray, shape (..., 3)

    Returns
    -------
    ndarray, shape (..., 3, 3)
        Rows e1, e2, n (field frame); e1 = ``normalize(x_hat - (x_hat . n) n)`` (the plane's
        downrange direction), e2 = n x e1.
    """
    n = np.asarray(normal, dtype=float)
    n = n / np.linalg.norm(n, axis=-1, keepdims=True)
    ref = np.broadcast_to(np.array([1.0, 0.0, 0.0]), n.shape)
    e1 = ref - np.sum(ref * n, axis=-1, keepdims=True) * n
    e1 /= np.linalg.norm(e1, axis=-1, keepdims=True)
    e2 = np.cross(n, e1)
    return np.stack([e1, e2, n], axis=-2)


def projection_jacobian(camera, points: NDArray[np.float64], step: float = 1e-3) -> NDArray[np.float64]:
    """d(pixel)/d(field point) of a camera at field points (central differences).

    Parameters
    ----------
    camera : calibration.Camera
    points : ndarray, shape (N, 3), field m
    step : float
        Difference step, m.

    Returns
    -------
    ndarray, shape (N, 2, 3), pixels per metre
    """
    p = np.asarray(points, dtype=float).reshape(-1, 3)
    n = p.shape[0]
    offsets = np.vstack([np.eye(3) * step, -np.eye(3) * step])
    probe = (p[:, None, :] + offsets[None, :, :]).reshape(-1, 3)
    px = camera.project(probe).reshape(n, 6, 2)
    jac = (px[:, :3, :] - px[:, 3:, :]) / (2 * step)  # (N, 3, 2)
    return np.transpose(jac, (0, 2, 1))


def silhouette_moments(jacobians: NDArray[np.float64], normals: NDArray[np.float64],
                       diameter: float, directions: int = 96) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Area, centroid offset and covariance of predicted disc silhouettes.

    The disc's convex hull is a stack of horizontal circles (:func:`profile_rings`); under the
    linearised projection each circle is an ellipse ``c_j + r_j (A cos(phi) + B sin(phi))``
    (``A = J e1``, ``B = J e2``, ``c_j = z_j J n``) whose support point in any image direction is
    analytic. The silhouette is the polygon of the union's support points in ``directions``
    evenly spaced directions (exact outline points; its moments converge as 1/directions^2).
    One compiled pass per silhouette (:func:`_silhouette_kernel`): the attitude fit evaluates
    thousands of them.

    Parameters
    ----------
    jacobians : ndarray, shape (N, 2, 3), pixels per metre
        Linearised projection at each disc centre (:func:`projection_jacobian`).
    normals : ndarray, shape (N, 3) or (3,)
        Disc top normal, field frame (unit).
    diameter : float
        m.
    directions : int
        Support directions of the outline polygon.

    Returns
    -------
    offset : ndarray, shape (N, 2), pixels
        Silhouette centroid minus the projected disc centre.
    covariance : ndarray, shape (N, 2, 2), pixels^2
        Second central area moments divided by the area.
    """
    jac = np.ascontiguousarray(np.asarray(jacobians, dtype=float).reshape(-1, 2, 3))
    normals = np.ascontiguousarray(np.broadcast_to(np.asarray(normals, dtype=float), (jac.shape[0], 3)))
    rings = profile_rings(diameter)  # (M, 2) r, z
    dirs = _directions(directions)  # (2, D)
    offset = np.empty((jac.shape[0], 2))
    cov = np.empty((jac.shape[0], 2, 2))
    _silhouette_kernel(jac, normals, np.ascontiguousarray(rings[:, 0]), np.ascontiguousarray(rings[:, 1]),
                       dirs[0], dirs[1], offset, cov)
    return offset, cov



def _projected_outlines(camera, positions, normals, diameter: float, azimuths: int):
    """Centroid offsets and covariances of the disc's outline projected through the full lens model.

    Returns ``(offset (N, 2), covariance (N, 2, 2))`` in pixels / pixels^2; NaN where the outline
    does not project.
    """
    pos = np.asarray(positions, dtype=float).reshape(-1, 3)
    normals = np.broadcast_to(np.asarray(normals, dtype=float), pos.shape)
    offsets = outline_offsets(diameter, azimuths)  # (K, 3) disc frame
    basis = plane_basis(normals)  # (N, 3, 3)
    points = pos[:, None, :] + np.einsum("kj,nji->nki", offsets, basis)
    px = camera.project(points.reshape(-1, 3)).reshape(pos.shape[0], -1, 2)
    centre = camera.project(pos)
    out = np.full((pos.shape[0], 2), np.nan)
    cov = np.full((pos.shape[0], 2, 2), np.nan)
    for i in range(pos.shape[0]):
        rel = px[i] - centre[i]
        if not np.all(np.isfinite(rel)):
            continue
        hull = cv2.convexHull(rel.astype(np.float32), returnPoints=False).reshape(-1)
        # the hull's vertices in float64, counter-clockwise or not: polygon_moments divides by
        # the signed area
        c, m = polygon_moments(rel[hull][None])
        out[i], cov[i] = c[0], m[0]
    return out, cov


def silhouette_centroid_offsets(camera, positions: NDArray[np.float64], normals: NDArray[np.float64],
                                diameter: float, azimuths: int = 96) -> NDArray[np.float64]:
    """Silhouette centroid minus the projected disc centre, through the full lens model.

    The linearised projection (:func:`silhouette_moments`) gets the silhouette's centroid wrong
    where the lens bends the image across the disc: the ground camera's fisheye sees the disc
    40-65 deg off axis at 1-2 m, and there the centroid of the disc's image lies 0.5-1 px from
    the image of its centre (0.1-0.2 px linearised), drifting as the disc flies away. Motion fits
    on centroids need this offset.

    Parameters
    ----------
    camera : calibration.Camera
    positions : ndarray, shape (N, 3), field m
        Disc centres.
    normals : ndarray, shape (N, 3) or (3,)
        Disc top normals (unit).
    diameter : float
        m.
    azimuths : int
        Directions around the axis at which the outline is sampled.

    Returns
    -------
    ndarray, shape (N, 2), pixels (NaN where the outline does not project)
    """
    return _projected_outlines(camera, positions, normals, diameter, azimuths)[0]


def silhouette_projection_correction(camera, positions: NDArray[np.float64], normals: NDArray[np.float64],
                                     diameter: float, azimuths: int = 192,
                                     directions: int = 96) -> NDArray[np.float64]:
    """Covariance of the silhouette through the full lens model minus the linearised one.

    :func:`silhouette_moments` projects the outline through the lens linearised at the disc
    centre. On the ground camera's fisheye (disc 40-65 deg off axis, 1-2 m away) the second-order
    terms leave the predicted ellipse's long semi-axis ~0.03 px long and the short one ~0.02 px
    short against the exact projected outline: small, but a ground-only attitude fit turns the
    difference into a nose 0.3 deg low (sample_104/02, 105/04 with every input from the render
    truth). The correction varies slowly with the normal, so the attitude fit adds it, evaluated
    at a nearby solution, to the linearised moments of every candidate normal.

    Parameters
    ----------
    camera : calibration.Camera
    positions : ndarray, shape (N, 3), field m
        Disc centres.
    normals : ndarray, shape (N, 3) or (3,)
        Disc top normals (unit), field frame.
    diameter : float
        m.
    azimuths : int
        Outline samples around the axis for the exact projection.
    directions : int
        Support directions of the linearised outline (as the attitude fit evaluates it).

    Returns
    -------
    ndarray, shape (N, 2, 2), pixels^2 (zero where the outline does not project)
    """
    pos = np.asarray(positions, dtype=float).reshape(-1, 3)
    normals = np.ascontiguousarray(np.broadcast_to(np.asarray(normals, dtype=float), pos.shape))
    _, exact = _projected_outlines(camera, pos, normals, diameter, azimuths)
    _, linear = silhouette_moments(projection_jacobian(camera, pos), normals, diameter, directions)
    out = exact - linear
    return np.where(np.isfinite(out), out, 0.0)


@numba.njit(cache=True, nogil=True)
def _silhouette_kernel(jac, normals, ring_r, ring_z, cos_d, sin_d, offset, cov):  # pragma: no cover - numba
    """Support-point outline polygon and its area moments, per silhouette (in place).

    Per row ``i``: the plane basis of ``normals[i]`` (as :func:`plane_basis`), its image
    ``A = J e1, B = J e2, C = J n``; in each direction ``d`` the ring ``j`` reaching furthest
    (``r_j |(A.d, B.d)| + z_j C.d``, first maximum) gives the outline vertex
    ``r_j (A cos + B sin) + z_j C``; centroid and central second moments of that polygon
    (shoelace sums as :func:`polygon_moments`; NaN for a degenerate polygon).
    """
    n_rows = jac.shape[0]
    n_dir = cos_d.shape[0]
    n_ring = ring_r.shape[0]
    px = np.empty(n_dir)
    py = np.empty(n_dir)
    for i in range(n_rows):
        nx, ny, nz = normals[i, 0], normals[i, 1], normals[i, 2]
        nn = math.sqrt(nx * nx + ny * ny + nz * nz)
        nx, ny, nz = nx / nn, ny / nn, nz / nn
        # e1 = normalize(x_hat - (x_hat . n) n), e2 = n x e1
        e1x, e1y, e1z = 1.0 - nx * nx, -nx * ny, -nx * nz
        en = math.sqrt(e1x * e1x + e1y * e1y + e1z * e1z)
        e1x, e1y, e1z = e1x / en, e1y / en, e1z / en
        e2x = ny * e1z - nz * e1y
        e2y = nz * e1x - nx * e1z
        e2z = nx * e1y - ny * e1x
        ax = jac[i, 0, 0] * e1x + jac[i, 0, 1] * e1y + jac[i, 0, 2] * e1z
        ay = jac[i, 1, 0] * e1x + jac[i, 1, 1] * e1y + jac[i, 1, 2] * e1z
        bx = jac[i, 0, 0] * e2x + jac[i, 0, 1] * e2y + jac[i, 0, 2] * e2z
        by = jac[i, 1, 0] * e2x + jac[i, 1, 1] * e2y + jac[i, 1, 2] * e2z
        cx = jac[i, 0, 0] * nx + jac[i, 0, 1] * ny + jac[i, 0, 2] * nz
        cy = jac[i, 1, 0] * nx + jac[i, 1, 1] * ny + jac[i, 1, 2] * nz
        for d in range(n_dir):
            da = ax * cos_d[d] + ay * sin_d[d]
            db = bx * cos_d[d] + by * sin_d[d]
            dn = cx * cos_d[d] + cy * sin_d[d]
            norm = math.sqrt(da * da + db * db) + 1e-300
            best = 0
            best_s = ring_r[0] * norm + ring_z[0] * dn
            for j in range(1, n_ring):
                s = ring_r[j] * norm + ring_z[j] * dn
                if s > best_s:
                    best_s = s
                    best = j
            r = ring_r[best]
            z = ring_z[best]
            ca = da / norm
            sa = db / norm
            px[d] = r * ca * ax + r * sa * bx + z * cx
            py[d] = r * ca * ay + r * sa * by + z * cy
        area2 = 0.0
        sx = 0.0
        sy = 0.0
        sxx = 0.0
        syy = 0.0
        sxy = 0.0
        for d in range(n_dir):
            x, y = px[d], py[d]
            k = d + 1 if d + 1 < n_dir else 0
            x1, y1 = px[k], py[k]
            c = x * y1 - x1 * y
            area2 += c
            sx += (x + x1) * c
            sy += (y + y1) * c
            sxx += (x * x + x * x1 + x1 * x1) * c
            syy += (y * y + y * y1 + y1 * y1) * c
            sxy += (x * y1 + 2 * x * y + 2 * x1 * y1 + x1 * y) * c
        area = 0.5 * area2
        if abs(area) <= 1e-12:
            area = math.nan
        mx = sx / (6 * area)
        my = sy / (6 * area)
        offset[i, 0] = mx
        offset[i, 1] = my
        cov[i, 0, 0] = sxx / (12 * area) - mx * mx
        cov[i, 1, 1] = syy / (12 * area) - my * my
        cov[i, 0, 1] = cov[i, 1, 0] = sxy / (24 * area) - mx * my


_DIRECTION_CACHE: dict[int, NDArray[np.float64]] = {}


def _directions(count: int) -> NDArray[np.float64]:
    if count not in _DIRECTION_CACHE:
        a = np.linspace(0, 2 * np.pi, count, endpoint=False)
        _DIRECTION_CACHE[count] = np.stack([np.cos(a), np.sin(a)])
    return _DIRECTION_CACHE[count]


def polygon_moments(polygon: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Centroid and area covariance of closed polygons (vertices in order), vectorised.

    Parameters
    ----------
    polygon : ndarray, shape (N, V, 2)

    Returns
    -------
    centroid : ndarray, shape (N, 2)
    covariance : ndarray, shape (N, 2, 2)
    """
    x, y = polygon[..., 0], polygon[..., 1]
    x1, y1 = np.roll(x, -1, axis=-1), np.roll(y, -1, axis=-1)
    cross = x * y1 - x1 * y
    area = 0.5 * cross.sum(-1)
    area = np.where(np.abs(area) > 1e-12, area, np.nan)
    cx = ((x + x1) * cross).sum(-1) / (6 * area)
    cy = ((y + y1) * cross).sum(-1) / (6 * area)
    sxx = ((x * x + x * x1 + x1 * x1) * cross).sum(-1) / (12 * area)
    syy = ((y * y + y * y1 + y1 * y1) * cross).sum(-1) / (12 * area)
    sxy = ((x * y1 + 2 * x * y + 2 * x1 * y1 + x1 * y) * cross).sum(-1) / (24 * area)
    cov = np.stack([np.stack([sxx - cx * cx, sxy - cx * cy], -1),
                    np.stack([sxy - cx * cy, syy - cy * cy], -1)], -2)
    return np.stack([cx, cy], -1), cov


def moments_to_ellipse(covariance: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Semi-axes and orientation of the ellipse with the given area covariance.

    Parameters
    ----------
    covariance : ndarray, shape (..., 2, 2), pixels^2

    Returns
    -------
    axes : ndarray, shape (..., 2), pixels
        (major, minor) semi-axes, ``2 * sqrt(eigenvalue)`` (exact for a filled ellipse).
    angle : ndarray, shape (...,), rad
        Direction of the major axis from image +x toward image +y, in (-pi/2, pi/2].
    """
    c = np.asarray(covariance, dtype=float)
    a, b, d = c[..., 0, 0], c[..., 0, 1], c[..., 1, 1]
    mean = 0.5 * (a + d)
    diff = np.sqrt(np.maximum(0.25 * (a - d) ** 2 + b * b, 0.0))
    lam1 = mean + diff
    lam2 = np.maximum(mean - diff, 0.0)
    angle = 0.5 * np.arctan2(2 * b, a - d)
    return np.stack([2 * np.sqrt(lam1), 2 * np.sqrt(lam2)], axis=-1), angle


def normal_from_release(roll, nose, pitch, yaw) -> NDArray[np.float64]:
    """Disc top normal at release in the field frame, by ``simcore.release_attitude``'s definition.

    Parameters
    ----------
    roll, nose, pitch, yaw : float or ndarray, rad

    Returns
    -------
    ndarray, shape (..., 3)
    """
    heading = simcore.release_attitude_heading(roll, nose, pitch)
    field = simcore.frames.heading_to_field_attitude(heading, yaw)
    return body_axes(field)[..., 2, :]


def roll_nose_from_normal(normal, pitch: float, yaw: float) -> tuple[float, float, float]:
    """Invert the release definition: roll and nose whose release normal is ``normal``.

    Parameters
    ----------
    normal : array_like, shape (3,)
        Measured disc top normal, field frame.
    pitch, yaw : float
        Launch angle and heading of the velocity, rad.

    Returns
    -------
    roll, nose : float, rad
    residual : float
        Angle between the reached normal and ``normal``, rad (0 unless ``normal`` is unreachable
        within (-90, 90) degrees of roll and nose).
    """
    target = np.asarray(normal, dtype=float)
    target = target / np.linalg.norm(target)
    # first guess in the heading frame: roll tips the normal toward +y_h, nose up toward -x_h
    c, s = math.cos(yaw), math.sin(yaw)
    nh = np.array([c * target[0] + s * target[1], -s * target[0] + c * target[1], target[2]])
    x = np.array([math.atan2(nh[1], nh[2]), -math.asin(float(np.clip(nh[0], -1, 1))) - pitch])
    for _ in range(30):
        f = normal_from_release(x[0], x[1], pitch, yaw) - target
        h = 1e-6
        jr = (normal_from_release(x[0] + h, x[1], pitch, yaw) - normal_from_release(x[0] - h, x[1], pitch, yaw)) / (2 * h)
        jn = (normal_from_release(x[0], x[1] + h, pitch, yaw) - normal_from_release(x[0], x[1] - h, pitch, yaw)) / (2 * h)
        jac = np.column_stack([jr, jn])
        step, *_ = np.linalg.lstsq(jac, -f, rcond=None)
        x = x + step
        x = np.clip(x, -1.55, 1.55)
        if np.max(np.abs(step)) < 1e-12:
            break
    reached = normal_from_release(x[0], x[1], pitch, yaw)
    residual = float(np.arccos(np.clip(reached @ target, -1.0, 1.0)))
    return float(x[0]), float(x[1]), residual
