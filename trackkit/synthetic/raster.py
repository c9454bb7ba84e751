"""Small rasterizers of the synthetic-footage renderer: triangles (z-buffer) and capsules (rays).

Two numba kernels, both limited to a region of interest so that a 240 fps clip costs little:

* :func:`rasterize_triangles` scan-converts projected triangles into a (supersampled) buffer
  and keeps, per sample, the nearest face and its barycentric coordinates; shading happens
  afterwards in numpy (deferred shading), so attributes such as the disc's body-frame
  coordinates (the line on the bottom plate) are interpolated per sample.
* :func:`raycast_capsules` intersects camera rays with capsules (sphere-swept segments: the
  thrower's limbs and torso), shading them with a Lambert term and anti-aliasing their
  silhouettes from the ray-to-segment distance; it keeps the two nearest surfaces per pixel so
  that overlapping limbs composite correctly.

Pixel convention (OpenCV): pixel ``(u, v)`` covers ``[u - 0.5, u + 0.5] x [v - 0.5, v + 0.5]``;
the centre of pixel column ``j`` is at ``u = j``.

numba earns its place here: the loops over triangles and pixels have data-dependent extents
that numpy cannot vectorise without materialising every (triangle, pixel) pair;
``benchmarks/bench_render.py`` times the kernels.
"""

from __future__ import annotations

import math

import numba

__all__ = ["rasterize_triangles", "raycast_capsules", "shade_capsules", "CAPSULE_FIELDS"]

#: Columns of the capsule table passed to :func:`raycast_capsules`.
CAPSULE_FIELDS = ("ax", "ay", "az", "bx", "by", "bz", "radius", "r", "g", "b")


@numba.njit(cache=True, nogil=True)
def rasterize_triangles(px, py, depth, faces, zbuf, face_id, bary1, bary2):  # pragma: no cover - numba
    """Scan-convert triangles into a z-buffer (in place).

    Parameters
    ----------
    px, py : ndarray, shape (V,), float64
        Vertex positions in buffer coordinates (sample centres at integers), NaN for vertices
        that could not be projected.
    depth : ndarray, shape (V,), float64
        Vertex depth along the camera axis, m (> 0 in front of the camera).
    faces : ndarray, shape (F, 3), int64
        Vertex indices of the triangles.
    zbuf : ndarray, shape (H, W), float64
        Depth buffer, initialised by the caller (``inf`` = empty); nearer samples overwrite.
    face_id : ndarray, shape (H, W), int64
        Index of the nearest face per sample (``-1`` where none), written where ``zbuf`` is.
    bary1, bary2 : ndarray, shape (H, W), float64
        Barycentric weights of the face's vertices 1 and 2 at the sample.

    Returns
    -------
    int
        Number of samples written.
    """
    height, width = zbuf.shape
    written = 0
    for f in range(faces.shape[0]):
        i0 = faces[f, 0]
        i1 = faces[f, 1]
        i2 = faces[f, 2]
        x0 = px[i0]
        y0 = py[i0]
        x1 = px[i1]
        y1 = py[i1]
        x2 = px[i2]
        y2 = py[i2]
        d0 = depth[i0]
        d1 = depth[i1]
        d2 = depth[i2]
        if not (d0 > 0.0 and d1 > 0.0 and d2 > 0.0):
            continue
        if math.isnan(x0) or math.isnan(x1) or math.isnan(x2):
            continue
        area = (x1 - x0) * (y2 - y0) - (x2 - x0) * (y1 - y0)
        if abs(area) < 1e-12:
            continue
        xmin = max(int(math.ceil(min(x0, min(x1, x2)))), 0)
        xmax = min(int(math.floor(max(x0, max(x1, x2)))), width - 1)
        ymin = max(int(math.ceil(min(y0, min(y1, y2)))), 0)
        ymax = min(int(math.floor(max(y0, max(y1, y2)))), height - 1)
        if xmin > xmax or ymin > ymax:
            continue
        inv = 1.0 / area
        for y in range(ymin, ymax + 1):
            for x in range(xmin, xmax + 1):
                w1 = ((x - x0) * (y2 - y0) - (x2 - x0) * (y - y0)) * inv
                w2 = ((x1 - x0) * (y - y0) - (x - x0) * (y1 - y0)) * inv
                w0 = 1.0 - w1 - w2
                if w0 < 0.0 or w1 < 0.0 or w2 < 0.0:
                    continue
                z = w0 * d0 + w1 * d1 + w2 * d2
                if z < zbuf[y, x]:
                    zbuf[y, x] = z
                    face_id[y, x] = f
                    bary1[y, x] = w1
                    bary2[y, x] = w2
                    written += 1
    return written


@numba.njit(cache=True, nogil=True, inline="always")
def _capsule_hit(ox, oy, oz, dx, dy, dz, ax, ay, az, bx, by, bz, radius):  # pragma: no cover - numba
    """Nearest ray parameter where the ray enters the capsule (inf if it misses), and the
    ray parameter and distance of its closest approach to the segment."""
    # Closest approach between the ray o + t d (|d| = 1, t > 0) and the segment a + s (b - a).
    ux = bx - ax
    uy = by - ay
    uz = bz - az
    wx = ox - ax
    wy = oy - ay
    wz = oz - az
    uu = ux * ux + uy * uy + uz * uz
    ud = ux * dx + uy * dy + uz * dz
    uw = ux * wx + uy * wy + uz * wz
    dw = dx * wx + dy * wy + dz * wz
    denom = uu - ud * ud
    if uu > 1e-12 and denom > 1e-12 * uu:
        s = (uw - ud * dw) / denom
    else:
        s = 0.0
    s = min(max(s, 0.0), 1.0)
    # ray parameter of the point nearest to the segment point at s
    t = ux * s * dx + uy * s * dy + uz * s * dz - dw
    if t < 0.0:
        t = 0.0
    # re-project onto the segment for the chosen t
    px = ox + t * dx - ax
    py = oy + t * dy - ay
    pz = oz + t * dz - az
    if uu > 1e-12:
        s = min(max((px * ux + py * uy + pz * uz) / uu, 0.0), 1.0)
    else:
        s = 0.0
    qx = px - s * ux
    qy = py - s * uy
    qz = pz - s * uz
    dist = math.sqrt(qx * qx + qy * qy + qz * qz)
    if dist >= radius:
        return math.inf, t, dist
    # Entry point: infinite cylinder first, then the end spheres.
    k = uu
    a = k - ud * ud
    b = k * dw - uw * ud
    c = k * (wx * wx + wy * wy + wz * wz) - uw * uw - radius * radius * k
    hit = math.inf
    if k > 1e-12 and a > 1e-12 * k:
        h = b * b - a * c
        if h >= 0.0:
            tc = (-b - math.sqrt(h)) / a
            along = uw + tc * ud
            if along > 0.0 and along < k and tc > 0.0:
                hit = tc
    if hit == math.inf:
        # spheres at both ends
        for end in range(2):
            if end == 0:
                cx = wx
                cy = wy
                cz = wz
            else:
                cx = ox - bx
                cy = oy - by
                cz = oz - bz
            bb = dx * cx + dy * cy + dz * cz
            cc = cx * cx + cy * cy + cz * cz - radius * radius
            h = bb * bb - cc
            if h > 0.0:
                ts = -bb - math.sqrt(h)
                if ts > 0.0 and ts < hit:
                    hit = ts
    if hit == math.inf:
        # grazing: use the closest approach
        hit = t
    return hit, t, dist


@numba.njit(cache=True, nogil=True)
def raycast_capsules(origin, directions, x0, y0, pixel_angle, capsules, boxes, stamp, stamp_id, depth1, index1, cover1, depth2, index2, cover2,
                     touched):  # pragma: no cover - numba
    """Ray-cast capsules over their pixel boxes, keeping the two nearest surfaces per pixel.

    Parameters
    ----------
    origin : ndarray, shape (3,)
        Ray origin (camera centre), field m.
    directions : ndarray, shape (H, W, 3), float32
        Unit ray directions, field frame, of the pixels of a region whose top-left pixel is
        ``(x0, y0)`` of the image.
    x0, y0 : int
        Image position of ``directions[0, 0]``.
    pixel_angle : ndarray, shape (H, W), float32
        Angular size of a pixel, rad (metres per pixel at depth ``t`` is ``t * pixel_angle``).
    capsules : ndarray, shape (M, 10)
        Rows of :data:`CAPSULE_FIELDS`: end points a, b (field m), radius (m), colour (0-255).
    boxes : ndarray, shape (M, 4), int64
        Inclusive image boxes ``(u0, v0, u1, v1)`` to test per capsule.
    stamp, stamp_id
        ``stamp`` (H, W) int64 marks pixels already initialised for render ``stamp_id``, so the
        per-pixel buffers never need clearing.
    depth1, index1, cover1, depth2, index2, cover2 : ndarray, shape (H, W)
        Nearest and second-nearest surface per pixel: ray depth (m), capsule index, coverage.
    touched : ndarray, shape (H * W,), int64
        Receives the flat indices of the pixels touched.

    Returns
    -------
    int
        Number of entries written to ``touched``.
    """
    height, width = stamp.shape
    n_touched = 0
    for m in range(capsules.shape[0]):
        ax = capsules[m, 0]
        ay = capsules[m, 1]
        az = capsules[m, 2]
        bx = capsules[m, 3]
        by = capsules[m, 4]
        bz = capsules[m, 5]
        radius = capsules[m, 6]
        u0 = max(boxes[m, 0] - x0, 0)
        v0 = max(boxes[m, 1] - y0, 0)
        u1 = min(boxes[m, 2] - x0, width - 1)
        v1 = min(boxes[m, 3] - y0, height - 1)
        for v in range(v0, v1 + 1):
            for u in range(u0, u1 + 1):
                dx = directions[v, u, 0]
                dy = directions[v, u, 1]
                dz = directions[v, u, 2]
                hit, t, dist = _capsule_hit(origin[0], origin[1], origin[2], dx, dy, dz,
                                            ax, ay, az, bx, by, bz, radius)
                pixel = max(t, 1e-3) * pixel_angle[v, u]
                cover = 0.5 - (dist - radius) / pixel
                if cover <= 0.0:
                    continue
                if cover > 1.0:
                    cover = 1.0
                if stamp[v, u] != stamp_id:
                    stamp[v, u] = stamp_id
                    depth1[v, u] = math.inf
                    depth2[v, u] = math.inf
                    index1[v, u] = -1
                    index2[v, u] = -1
                    cover1[v, u] = 0.0
                    cover2[v, u] = 0.0
                    touched[n_touched] = v * width + u
                    n_touched += 1
                if hit < depth1[v, u]:
                    depth2[v, u] = depth1[v, u]
                    index2[v, u] = index1[v, u]
                    cover2[v, u] = cover1[v, u]
                    depth1[v, u] = hit
                    index1[v, u] = m
                    cover1[v, u] = cover
                elif hit < depth2[v, u]:
                    depth2[v, u] = hit
                    index2[v, u] = m
                    cover2[v, u] = cover
    return n_touched


@numba.njit(cache=True, nogil=True)
def shade_capsules(origin, directions, capsules, light, ambient, touched, n_touched, width,
                   depth1, index1, cover1, depth2, index2, cover2,
                   out_rgb, out_alpha, out_depth):  # pragma: no cover - numba
    """Shade the pixels found by :func:`raycast_capsules` (Lambert + ambient, two layers).

    Writes, for each touched flat pixel index ``p``, ``out_rgb[p]`` (premultiplied colour
    0-255), ``out_alpha[p]`` (coverage 0-1) and ``out_depth[p]`` (nearest ray depth, m).
    """
    for k in range(n_touched):
        p = touched[k]
        v = p // width
        u = p - v * width
        dx = directions[v, u, 0]
        dy = directions[v, u, 1]
        dz = directions[v, u, 2]
        rgb0 = 0.0
        rgb1 = 0.0
        rgb2 = 0.0
        alpha = 0.0
        for layer in range(2):
            if layer == 0:
                m = index1[v, u]
                t = depth1[v, u]
                cover = cover1[v, u]
            else:
                m = index2[v, u]
                t = depth2[v, u]
                cover = cover2[v, u]
            if m < 0:
                continue
            ax = capsules[m, 0]
            ay = capsules[m, 1]
            az = capsules[m, 2]
            ux = capsules[m, 3] - ax
            uy = capsules[m, 4] - ay
            uz = capsules[m, 5] - az
            hx = origin[0] + t * dx - ax
            hy = origin[1] + t * dy - ay
            hz = origin[2] + t * dz - az
            uu = ux * ux + uy * uy + uz * uz
            s = 0.0
            if uu > 0.0:
                s = min(max((hx * ux + hy * uy + hz * uz) / uu, 0.0), 1.0)
            nx = hx - s * ux
            ny = hy - s * uy
            nz = hz - s * uz
            nn = math.sqrt(nx * nx + ny * ny + nz * nz)
            if nn > 0.0:
                nx /= nn
                ny /= nn
                nz /= nn
            lambert = max(nx * light[0] + ny * light[1] + nz * light[2], 0.0)
            # light from the sky dome: brighter on upward-facing surfaces
            sky = ambient * (0.75 + 0.25 * nz)
            shade = sky + (1.0 - ambient) * lambert
            weight = cover * (1.0 - alpha)
            rgb0 += weight * capsules[m, 7] * shade
            rgb1 += weight * capsules[m, 8] * shade
            rgb2 += weight * capsules[m, 9] * shade
            alpha += weight
        out_rgb[k, 0] = rgb0
        out_rgb[k, 1] = rgb1
        out_rgb[k, 2] = rgb2
        out_alpha[k] = alpha
        out_depth[k] = depth1[v, u]


@numba.njit(cache=True, nogil=True)
def shade_disc_samples(face_id, bary1, bary2, zbuf, occluder, faces, vertices, normals, axes, centre,
                       eye, sun, colour, plate_radius, radius, line_width,
                       rgb_acc, cover_acc):  # pragma: no cover - numba
    """Shade the disc samples of one sub-frame and accumulate them (in place).

    Deferred shading of :func:`rasterize_triangles`' output: per sample, the body-frame
    position and normal are interpolated from the face's vertices, so the line on the bottom
    plate and the stamp on the top have sample-accurate edges.

    Parameters
    ----------
    face_id, bary1, bary2, zbuf : ndarray, shape (H, W)
        Rasterizer output.
    occluder : ndarray, shape (H, W)
        Ray length to the nearest occluder per sample, m (``inf``: none).
    faces, vertices, normals : mesh (body frame, m)
    axes : ndarray, shape (3, 3)
        Disc axes (rows) in the field frame.
    centre, eye, sun : ndarray, shape (3,)
        Disc centre and camera centre (field m), unit vector toward the sun.
    colour : ndarray, shape (3,)
        Plastic colour, RGB 0-255.
    plate_radius, radius, line_width : float, m
    rgb_acc : ndarray, shape (H, W, 3)
        Accumulated colour (RGB 0-255 times coverage).
    cover_acc : ndarray, shape (H, W)
        Accumulated coverage.

    Returns
    -------
    int
        Number of samples covered by the disc before the occlusion test.
    """
    height, width = face_id.shape
    top_lit = max(axes[2, 0] * sun[0] + axes[2, 1] * sun[1] + axes[2, 2] * sun[2], 0.0)
    covered = 0
    for y in range(height):
        for x in range(width):
            f = face_id[y, x]
            if f < 0:
                continue
            covered += 1
            if zbuf[y, x] >= occluder[y, x]:
                continue
            w1 = bary1[y, x]
            w2 = bary2[y, x]
            w0 = 1.0 - w1 - w2
            i0 = faces[f, 0]
            i1 = faces[f, 1]
            i2 = faces[f, 2]
            px = w0 * vertices[i0, 0] + w1 * vertices[i1, 0] + w2 * vertices[i2, 0]
            py = w0 * vertices[i0, 1] + w1 * vertices[i1, 1] + w2 * vertices[i2, 1]
            pz = w0 * vertices[i0, 2] + w1 * vertices[i1, 2] + w2 * vertices[i2, 2]
            nx = w0 * normals[i0, 0] + w1 * normals[i1, 0] + w2 * normals[i2, 0]
            ny = w0 * normals[i0, 1] + w1 * normals[i1, 1] + w2 * normals[i2, 1]
            nz = w0 * normals[i0, 2] + w1 * normals[i1, 2] + w2 * normals[i2, 2]
            nn = math.sqrt(nx * nx + ny * ny + nz * nz)
            if nn > 0.0:
                nx /= nn
                ny /= nn
                nz /= nn
            # to the field frame
            wx = nx * axes[0, 0] + ny * axes[1, 0] + nz * axes[2, 0]
            wy = nx * axes[0, 1] + ny * axes[1, 1] + nz * axes[2, 1]
            wz = nx * axes[0, 2] + ny * axes[1, 2] + nz * axes[2, 2]
            sx = centre[0] + px * axes[0, 0] + py * axes[1, 0] + pz * axes[2, 0]
            sy = centre[1] + px * axes[0, 1] + py * axes[1, 1] + pz * axes[2, 1]
            sz = centre[2] + px * axes[0, 2] + py * axes[1, 2] + pz * axes[2, 2]
            vx = eye[0] - sx
            vy = eye[1] - sy
            vz = eye[2] - sz
            vn = math.sqrt(vx * vx + vy * vy + vz * vz)
            vx /= vn
            vy /= vn
            vz /= vn
            if wx * vx + wy * vy + wz * vz < 0.0:
                wx = -wx
                wy = -wy
                wz = -wz
            r = math.sqrt(px * px + py * py)
            underside = nz < -0.5 and r < plate_radius
            line = underside and abs(py) < 0.5 * line_width
            stamp = nz > 0.5 and r > 0.30 * radius and r < 0.42 * radius and px > -0.6 * r
            c0 = colour[0]
            c1 = colour[1]
            c2 = colour[2]
            if stamp:
                c0 = c0 * 0.55 + 40.0
                c1 = c1 * 0.55 + 40.0
                c2 = c2 * 0.55 + 40.0
            lambert = max(wx * sun[0] + wy * sun[1] + wz * sun[2], 0.0)
            sky = 0.38 * (0.7 + 0.3 * wz)
            glow = 0.3 * top_lit if nz < -0.3 else 0.0
            shade = sky + 0.62 * lambert + glow
            if line:
                shade = 0.5 + 0.5 * shade
                c0 = 28.0 * shade
                c1 = 26.0 * shade
                c2 = 30.0 * shade
            else:
                hx = vx + sun[0]
                hy = vy + sun[1]
                hz = vz + sun[2]
                hn = math.sqrt(hx * hx + hy * hy + hz * hz)
                spec = 0.0
                if hn > 0.0:
                    spec = max((wx * hx + wy * hy + wz * hz) / hn, 0.0)
                    spec = 0.35 * 255.0 * spec ** 60
                c0 = c0 * shade + spec
                c1 = c1 * shade + spec
                c2 = c2 * shade + spec
            rgb_acc[y, x, 0] += min(c0, 255.0)
            rgb_acc[y, x, 1] += min(c1, 255.0)
            rgb_acc[y, x, 2] += min(c2, 255.0)
            cover_acc[y, x] += 1.0
    return covered
