"""The world around a synthetic throw: sky, clouds, tree line, mown grass, tee pad and cones.

Everything is procedural and evaluated along camera rays, so that every camera (fisheye or
not, static or flying) sees the same world through its own lens model. Texture detail that a
pixel cannot resolve fades to its mean (a cheap level of detail), which keeps distant grass
from aliasing into noise that no real lens would show.

Colours are display values (sRGB, 0-255) as float32.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field

import cv2
import numpy as np

logger = logging.getLogger(__name__)

__all__ = ["Scene", "cone_mesh", "CONE_HEIGHT", "CONE_RADIUS"]

#: Ground control cone (a 45 cm traffic cone): height and base radius, m.
CONE_HEIGHT = 0.45
CONE_RADIUS = 0.19
_CONE_COLOUR = np.array([245.0, 105.0, 25.0])
_TILE = 256
_SKY_HEIGHT = 1500.0  # m, cloud layer
_CHUNK = 1 << 20


def cone_mesh(sections: int = 20) -> tuple[np.ndarray, np.ndarray]:
    """Triangle mesh of a ground-control cone standing on ``z = 0``.

    Returns
    -------
    vertices : ndarray, shape (V, 3), m (cone frame: base centre at the origin, apex on +z)
    faces : ndarray, shape (F, 3), int64
    """
    angles = np.linspace(0.0, 2 * np.pi, sections, endpoint=False)
    ring = np.column_stack([CONE_RADIUS * np.cos(angles), CONE_RADIUS * np.sin(angles), np.zeros(sections)])
    # a square-ish base plate like the real cones, slightly wider than the cone
    vertices = np.vstack([ring, [[0.0, 0.0, CONE_HEIGHT]], [[0.0, 0.0, 0.0]]])
    apex, base = sections, sections + 1
    idx = np.arange(sections)
    nxt = (idx + 1) % sections
    sides = np.column_stack([idx, nxt, np.full(sections, apex)])
    bottom = np.column_stack([nxt, idx, np.full(sections, base)])
    return vertices, np.vstack([sides, bottom]).astype(np.int64)


def _smoothstep(edge0, edge1, x):
    t = np.clip((x - edge0) / (edge1 - edge0), 0.0, 1.0)
    return t * t * (3.0 - 2.0 * t)


@dataclass(frozen=True, eq=False)
class Scene:
    """A procedural outdoor field, fixed for a session.

    Attributes
    ----------
    sun : ndarray, shape (3,)
        Unit vector toward the sun, field frame.
    tiles : ndarray, shape (K, 256, 256), float32
        Value-noise tiles (0-1) the textures are built from.
    stripe_angle : float
        Direction of the mowing stripes in the field, rad from +x.
    stripe_width : float
        Width of one mowing stripe, m.
    tree_centre : ndarray, shape (2,)
        Centre of the ring of trees around the field, m.
    tree_radius : float
        Mean distance of the tree line from ``tree_centre``, m.
    cones : ndarray, shape (C, 2)
        Ground-control cone positions (field x, y), m.
    grass : ndarray, shape (3,)
        Mean grass colour.
    cloudiness : float
        0 (clear) .. 1 (overcast).
    """

    sun: np.ndarray
    tiles: np.ndarray
    stripe_angle: float
    stripe_width: float
    tree_centre: np.ndarray
    tree_radius: float
    cones: np.ndarray
    grass: np.ndarray = field(default_factory=lambda: np.array([72.0, 118.0, 42.0]))
    cloudiness: float = 0.4
    tee_size: tuple[float, float] = (3.0, 1.6)

    @classmethod
    def random(cls, rng: np.random.Generator, cones: np.ndarray, *, field_centre=(60.0, 0.0)) -> "Scene":
        """Draw a scene: sun position, textures, stripes, tree line and clouds.

        Parameters
        ----------
        rng : numpy.random.Generator
        cones : array_like, shape (C, 2)
            Ground-control cone positions, field m.
        field_centre : (float, float)
            Centre of the ring of trees, field m.
        """
        cones = np.asarray(cones, dtype=float).reshape(-1, 2)
        elevation = math.radians(rng.uniform(30.0, 60.0))
        azimuth = rng.uniform(-np.pi, np.pi)
        sun = np.array([math.cos(elevation) * math.cos(azimuth), math.cos(elevation) * math.sin(azimuth),
                        math.sin(elevation)])
        tiles = rng.random((6, _TILE, _TILE), dtype=np.float32)
        # a light blur turns white noise into band-limited value noise (sampled bicubically)
        tiles = np.stack([cv2.GaussianBlur(np.pad(t, 4, mode="wrap"), (0, 0), 0.7)[4:-4, 4:-4] for t in tiles])
        tiles = (tiles - tiles.min(axis=(1, 2), keepdims=True)) / np.ptp(tiles, axis=(1, 2), keepdims=True)
        grass = np.array([72.0, 118.0, 42.0]) * rng.uniform(0.85, 1.1) + rng.uniform(-8, 8, 3)
        return cls(
            sun=sun,
            tiles=tiles.astype(np.float32),
            stripe_angle=float(rng.uniform(-0.2, 0.2)),
            stripe_width=float(rng.uniform(4.0, 7.0)),
            tree_centre=np.asarray(field_centre, dtype=float),
            tree_radius=float(rng.uniform(125.0, 150.0)),
            cones=cones,
            grass=grass,
            cloudiness=float(rng.uniform(0.2, 0.7)),
        )

    # ------------------------------------------------------------------ noise
    def noise(self, tile: int, u: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Value noise (0-1, mean ~0.5) of tile ``tile`` at lattice coordinates (u, v), shape (N,)."""
        u = np.asarray(u, dtype=np.float32).ravel()
        v = np.asarray(v, dtype=np.float32).ravel()
        out = np.empty(u.shape[0], dtype=np.float32)
        src = self.tiles[tile % self.tiles.shape[0]]
        # remap needs 2-D maps of bounded size: process in square-ish chunks
        for start in range(0, u.shape[0], _CHUNK):
            stop = min(start + _CHUNK, u.shape[0])
            n = stop - start
            cols = 1024
            rows = -(-n // cols)
            mu = np.zeros(rows * cols, dtype=np.float32)
            mv = np.zeros(rows * cols, dtype=np.float32)
            mu[:n] = np.mod(u[start:stop], _TILE)
            mv[:n] = np.mod(v[start:stop], _TILE)
            sampled = cv2.remap(src, mu.reshape(rows, cols), mv.reshape(rows, cols), cv2.INTER_CUBIC,
                                borderMode=cv2.BORDER_WRAP)
            out[start:stop] = sampled.ravel()[:n]
        return out

    def fbm(self, x, y, scales, weights, footprint, tile0: int = 0) -> np.ndarray:
        """Sum of noise octaves at field coordinates, with unresolvable octaves faded to 0.5.

        Parameters
        ----------
        x, y : ndarray, shape (N,), m
        scales : sequence of float
            Feature size of each octave, m.
        weights : sequence of float
            Amplitude of each octave.
        footprint : ndarray, shape (N,) or float
            Size of a pixel on the surface, m.
        tile0 : int
            First noise tile used.

        Returns
        -------
        ndarray, shape (N,), float32, centred on 0 (sum of weighted ``noise - 0.5``)
        """
        x = np.asarray(x, dtype=np.float32)
        y = np.asarray(y, dtype=np.float32)
        footprint = np.broadcast_to(np.asarray(footprint, dtype=np.float32), x.shape)
        total = np.zeros(x.shape, dtype=np.float32)
        for k, (scale, weight) in enumerate(zip(scales, weights)):
            fade = 1.0 - _smoothstep(0.25 * scale, 1.0 * scale, footprint)
            live = fade > 0.0
            if not np.any(live):
                continue
            # rotate each octave's lattice so that the octaves do not line up
            c, s = math.cos(0.7 * k + 0.3), math.sin(0.7 * k + 0.3)
            u = (c * x[live] - s * y[live]) / scale + 37.0 * k
            v = (s * x[live] + c * y[live]) / scale + 11.0 * k
            total[live] += weight * fade[live] * (self.noise(tile0 + k, u, v) - 0.5)
        return total

    # ------------------------------------------------------------------ ground
    def ground_colour(self, x: np.ndarray, y: np.ndarray, footprint) -> np.ndarray:
        """Colour of the field surface (grass, tee pad) at field points.

        Parameters
        ----------
        x, y : ndarray, shape (N,), m
        footprint : ndarray, shape (N,) or float, m per pixel on the ground

        Returns
        -------
        ndarray, shape (N, 3), float32, 0-255
        """
        x = np.asarray(x, dtype=np.float32).ravel()
        y = np.asarray(y, dtype=np.float32).ravel()
        footprint = np.broadcast_to(np.asarray(footprint, dtype=np.float32), x.shape)
        patches = self.fbm(x, y, (22.0, 7.0), (0.9, 0.6), footprint, tile0=0)
        detail = self.fbm(x, y, (0.6, 0.12, 0.03, 0.008), (0.35, 0.45, 0.6, 0.7), footprint, tile0=2)
        c, s = math.cos(self.stripe_angle), math.sin(self.stripe_angle)
        across = -s * x + c * y
        phase = np.sin(np.pi * across / self.stripe_width)
        # mowing stripes: a soft square wave whose edges blur when a pixel is wide
        edge = np.maximum(footprint / self.stripe_width, 0.05)
        stripes = np.tanh(phase / edge) * 0.08
        brightness = 1.0 + stripes + 0.25 * patches + 0.5 * detail
        colour = self.grass[None, :] * brightness[:, None]
        # dry, yellowish patches
        dry = np.clip(patches * 2.0, 0.0, 1.0)[:, None]
        colour = colour * (1 - 0.35 * dry) + 0.35 * dry * np.array([125.0, 128.0, 70.0])[None, :]
        # tee pad: a worn artificial-turf rectangle behind the release point
        length, width = self.tee_size
        tee = ((x > -length + 0.6) & (x < 0.6) & (np.abs(y) < width / 2))
        if np.any(tee):
            pad = np.array([98.0, 112.0, 84.0]) * (1.0 + 0.6 * detail[tee, None])
            colour[tee] = pad
        # contact darkness around each cone's base (ambient occlusion)
        if self.cones.size:
            for cx, cy in self.cones:
                d2 = (x - cx) ** 2 + (y - cy) ** 2
                near = d2 < 0.6 ** 2
                if np.any(near):
                    shade = 1.0 - 0.35 * np.exp(-d2[near] / (2 * 0.18 ** 2))
                    colour[near] *= shade[:, None]
        return np.clip(colour, 0, 255).astype(np.float32)

    # ------------------------------------------------------------------ sky and trees
    def _sky_colour(self, d: np.ndarray, origin: np.ndarray) -> np.ndarray:
        elev = np.clip(d[:, 2], -1.0, 1.0)
        up = np.sqrt(np.clip(elev, 0.0, 1.0))
        horizon = np.array([205.0, 218.0, 232.0], dtype=np.float32)
        zenith = np.array([78.0, 128.0, 205.0], dtype=np.float32)
        colour = horizon[None, :] * (1 - up[:, None]) + zenith[None, :] * up[:, None]
        cos_sun = d @ self.sun
        glow = np.clip(cos_sun, 0.0, 1.0) ** 40
        colour += glow[:, None] * np.array([60.0, 55.0, 40.0], dtype=np.float32)
        sky = elev > 0.01
        if np.any(sky):
            t = (_SKY_HEIGHT - origin[2]) / elev[sky]
            px = origin[0] + t * d[sky, 0]
            py = origin[1] + t * d[sky, 1]
            footprint = t * 0.002
            density = self.fbm(px, py, (900.0, 350.0, 120.0, 45.0), (1.0, 0.6, 0.35, 0.2), footprint, tile0=4)
            threshold = 0.35 - 0.5 * self.cloudiness
            cover = _smoothstep(threshold, threshold + 0.35, density + 0.0)
            cover *= _smoothstep(0.01, 0.2, elev[sky])  # clouds fade into the haze at the horizon
            cloud = np.array([238.0, 238.0, 242.0], dtype=np.float32)[None, :] * (
                1.0 - 0.25 * _smoothstep(0.2, 0.8, density)[:, None])
            colour[sky] = colour[sky] * (1 - cover[:, None]) + cloud * cover[:, None]
        return colour

    def _tree_line(self, azimuth: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Distance from the ring centre and crown height of the tree line at azimuths (rad)."""
        a = np.asarray(azimuth, dtype=np.float32)
        u = (a / (2 * np.pi)) * _TILE
        radius = self.tree_radius + 25.0 * (self.noise(1, u * 0.05, np.full_like(u, 3.0)) - 0.5)
        height = (14.0 + 14.0 * (self.noise(3, u * 0.3, np.full_like(u, 7.0)) - 0.5)
                  + 5.0 * (self.noise(5, u * 4.0, np.full_like(u, 1.0)) - 0.5))
        return radius, height

    def shade_rays(self, origin: np.ndarray, directions: np.ndarray, pixel_angle) -> tuple[np.ndarray, np.ndarray]:
        """Colour and depth of the world along camera rays.

        Parameters
        ----------
        origin : array_like, shape (3,)
            Ray origin (camera centre), field m.
        directions : ndarray, shape (N, 3)
            Unit ray directions, field frame.
        pixel_angle : ndarray, shape (N,) or float
            Angular size of the pixel of each ray, rad.

        Returns
        -------
        colour : ndarray, shape (N, 3), float32, 0-255
        depth : ndarray, shape (N,), float32, ray length to the surface, m (inf for sky)
        """
        origin = np.asarray(origin, dtype=np.float64).reshape(3)
        d = np.asarray(directions, dtype=np.float32).reshape(-1, 3)
        n = d.shape[0]
        pixel_angle = np.broadcast_to(np.asarray(pixel_angle, dtype=np.float32), (n,))
        colour = np.empty((n, 3), dtype=np.float32)
        depth = np.full(n, np.inf, dtype=np.float32)

        with np.errstate(divide="ignore", invalid="ignore"):
            t_ground = np.where(d[:, 2] < -1e-6, -origin[2] / d[:, 2], np.inf).astype(np.float32)
        horiz = np.hypot(d[:, 0], d[:, 1])
        # tree line: intersection of the horizontal ray with the (perturbed) ring
        rel = origin[:2] - self.tree_centre
        with np.errstate(divide="ignore", invalid="ignore"):
            hx = np.where(horiz > 1e-6, d[:, 0] / horiz, 1.0)
            hy = np.where(horiz > 1e-6, d[:, 1] / horiz, 0.0)
        b = rel[0] * hx + rel[1] * hy
        radius = np.full(n, self.tree_radius, dtype=np.float32)
        for _ in range(2):
            s = -b + np.sqrt(np.maximum(b * b - (rel @ rel - radius ** 2), 0.0))
            hit_x = rel[0] + s * hx
            hit_y = rel[1] + s * hy
            radius, crown = self._tree_line(np.arctan2(hit_y, hit_x))
        with np.errstate(divide="ignore", invalid="ignore"):
            t_tree = np.where(horiz > 1e-6, s / horiz, np.inf).astype(np.float32)
        z_tree = origin[2] + t_tree * d[:, 2]
        tree = (t_tree < t_ground) & (z_tree < crown) & np.isfinite(t_tree)
        ground = np.isfinite(t_ground) & ~tree
        sky = ~tree & ~ground

        if np.any(ground):
            t = t_ground[ground]
            gx = origin[0] + t * d[ground, 0]
            gy = origin[1] + t * d[ground, 1]
            slant = np.maximum(-d[ground, 2], 0.05)
            footprint = t * pixel_angle[ground] / slant
            col = self.ground_colour(gx, gy, footprint)
            lit = 0.55 + 0.45 * max(self.sun[2], 0.0)
            haze = (1.0 - np.exp(-t / 900.0))[:, None]
            colour[ground] = col * lit * (1 - haze) + haze * np.array([205.0, 218.0, 232.0])
            depth[ground] = t
        if np.any(tree):
            t = t_tree[tree]
            az = np.arctan2(origin[1] + t * d[tree, 1] - self.tree_centre[1],
                            origin[0] + t * d[tree, 0] - self.tree_centre[0])
            along = az * self.tree_radius
            footprint = t * pixel_angle[tree]
            foliage = self.fbm(along, z_tree[tree], (4.0, 1.2, 0.35), (0.8, 0.6, 0.5), footprint, tile0=1)
            base = np.array([38.0, 62.0, 30.0], dtype=np.float32)
            shade = np.clip(0.8 + 1.2 * foliage, 0.3, 1.6)
            col = base[None, :] * shade[:, None]
            haze = (1.0 - np.exp(-t / 700.0))[:, None]
            colour[tree] = col * (1 - haze) + haze * np.array([185.0, 200.0, 215.0])
            depth[tree] = t
        if np.any(sky):
            colour[sky] = self._sky_colour(d[sky], origin)
        return np.clip(colour, 0, 255), depth

    def cone_colour(self, normals: np.ndarray) -> np.ndarray:
        """Shaded colour of cone surface samples with unit normals (N, 3) -> (N, 3) 0-255."""
        lambert = np.clip(normals @ self.sun, 0.0, 1.0)
        shade = 0.4 * (0.75 + 0.25 * normals[:, 2]) + 0.6 * lambert
        return np.clip(_CONE_COLOUR[None, :] * shade[:, None], 0, 255).astype(np.float32)

    def top_view(self, x_range, y_range, resolution: float) -> np.ndarray:
        """Orthographic top view of the ground (grass, tee pad, cones and their shadows).

        Parameters
        ----------
        x_range, y_range : (float, float)
            Extent of the view, field m.
        resolution : float
            Metres per texture pixel.

        Returns
        -------
        ndarray, shape (rows, cols, 3), uint8 RGB
            Row ``i`` is at ``y = y_range[1] - (i + 0.5) * resolution`` (+y up), column
            ``j`` at ``x = x_range[0] + (j + 0.5) * resolution``.
        """
        cols = int(math.ceil((x_range[1] - x_range[0]) / resolution))
        rows = int(math.ceil((y_range[1] - y_range[0]) / resolution))
        xs = x_range[0] + (np.arange(cols, dtype=np.float32) + 0.5) * resolution
        ys = y_range[1] - (np.arange(rows, dtype=np.float32) + 0.5) * resolution
        out = np.empty((rows, cols, 3), dtype=np.uint8)
        lit = 0.55 + 0.45 * max(self.sun[2], 0.0)
        band = max(1, (1 << 20) // cols)
        for r0 in range(0, rows, band):
            r1 = min(rows, r0 + band)
            gx, gy = np.meshgrid(xs, ys[r0:r1])
            colour = self.ground_colour(gx.ravel(), gy.ravel(), resolution) * lit
            out[r0:r1] = np.clip(np.rint(colour), 0, 255).astype(np.uint8).reshape(r1 - r0, cols, 3)
        # cones seen from above: a lit cone with its shadow cast away from the sun
        shadow_dir = -self.sun[:2] / max(float(np.hypot(*self.sun[:2])), 1e-6)
        shadow_len = CONE_HEIGHT / max(math.tan(math.asin(self.sun[2])), 0.2)
        for cx, cy in self.cones:
            j = (cx - x_range[0]) / resolution - 0.5
            i = (y_range[1] - cy) / resolution - 0.5
            if not (-10 < j < cols + 10 and -10 < i < rows + 10):
                continue
            r = CONE_RADIUS / resolution
            sj = j + shadow_dir[0] * shadow_len / resolution
            si = i - shadow_dir[1] * shadow_len / resolution
            _soft_disc(out, sj, si, r * 0.8, np.array([0, 0, 0], np.float32), 0.4)
            _soft_disc(out, j, i, r, _CONE_COLOUR.astype(np.float32) * (0.75 + 0.25 * lit), 1.0)
            _soft_disc(out, j, i, r * 0.3, np.array([255, 175, 110], np.float32), 0.7)
        return out


def _soft_disc(image: np.ndarray, cx: float, cy: float, radius: float, colour: np.ndarray, opacity: float) -> None:
    """Blend an anti-aliased filled circle (centre in pixel coordinates) into ``image`` in place."""
    rows, cols = image.shape[:2]
    reach = radius + 1.5
    i0, i1 = max(int(cy - reach), 0), min(int(cy + reach) + 2, rows)
    j0, j1 = max(int(cx - reach), 0), min(int(cx + reach) + 2, cols)
    if i0 >= i1 or j0 >= j1:
        return
    ii, jj = np.mgrid[i0:i1, j0:j1]
    dist = np.hypot(ii - cy, jj - cx)
    alpha = (np.clip(radius + 0.5 - dist, 0.0, 1.0) * opacity)[..., None]
    patch = image[i0:i1, j0:j1].astype(np.float32) * (1 - alpha) + colour[None, None, :] * alpha
    image[i0:i1, j0:j1] = np.clip(np.rint(patch), 0, 255).astype(image.dtype)
