"""The disc: its render mesh, its appearance, its pose over a throw, and its sprite renderer.

The mesh is the revolved cross-section of :mod:`simcore.geometry` (dome, rim, flight plate)
in the disc body frame (origin at the centre of mass, ``+z`` the top normal). Its pose in the
field frame at time ``t`` is ``X = c(t) + p_body @ A(t)``, ``A`` the (3, 3) axes whose rows are
the body axes in the field frame: ``simcore.frames.body_axes`` of the simulated attitude, turned
about the normal by the integrated spin angle (clockwise seen from above for
``spin_direction = +1``). The dark line is painted across the bottom plate along the body
``x`` axis of the *spinning* disc, so it turns with the spin.

A frame is rendered as a sprite: only the disc's region of interest is rasterized,
supersampled for anti-aliasing and averaged over sub-frame poses across the exposure (motion
and spin blur), then composited onto the frame with a depth test against what lies in front.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

import simcore
from calibration import Camera
from simcore.geometry import DiscProfile, profile_polyline, revolve_profile
from trackkit.synthetic.raster import rasterize_triangles, shade_disc_samples

__all__ = ["DISC_COLOURS", "DiscModel", "DiscSprite", "DiscTrack", "render_disc", "parse_colour"]

#: Named plastic colours (RGB 0-255).
DISC_COLOURS: dict[str, tuple[float, float, float]] = {
    "orange": (250.0, 120.0, 30.0),
    "yellow": (245.0, 225.0, 45.0),
    "pink": (245.0, 95.0, 170.0),
    "red": (215.0, 35.0, 40.0),
    "blue": (40.0, 110.0, 225.0),
    "green": (90.0, 210.0, 60.0),
    "white": (240.0, 240.0, 235.0),
    "purple": (150.0, 70.0, 200.0),
}


def parse_colour(colour) -> tuple[float, float, float]:
    """RGB (0-255) of a colour name of :data:`DISC_COLOURS`, an ``(r, g, b)`` triple or ``"r,g,b"``."""
    if isinstance(colour, str) and "," in colour:
        colour = colour.split(",")
    if isinstance(colour, str):
        key = colour.strip().lower()
        if key not in DISC_COLOURS:
            raise ValueError(f"colour: expected one of {sorted(DISC_COLOURS)} or an (r, g, b) triple, got {colour!r}")
        return DISC_COLOURS[key]
    try:
        rgb = tuple(float(c) for c in colour)
    except (TypeError, ValueError):
        raise ValueError(f"colour: expected a name or an (r, g, b) triple, got {colour!r}") from None
    if len(rgb) != 3 or not all(0.0 <= c <= 255.0 for c in rgb):
        raise ValueError(f"colour: expected three values 0-255, got {colour!r}")
    return rgb  # type: ignore[return-value]


@dataclass(frozen=True, eq=False)
class DiscModel:
    """Render mesh and appearance of a disc.

    Attributes
    ----------
    vertices : ndarray, shape (V, 3)
        Body frame, m (origin at the centre of mass, +z the top normal).
    faces : ndarray, shape (F, 3), int64
    normals : ndarray, shape (V, 3)
        Unit vertex normals, body frame.
    radius : float
        Outer radius, m.
    plate_radius : float
        Radius of the flight plate's underside (inside the rim), m.
    colour : ndarray, shape (3,)
        Plastic colour, RGB 0-255.
    line_width : float
        Width of the dark line across the bottom plate, m.
    """

    vertices: np.ndarray
    faces: np.ndarray
    normals: np.ndarray
    radius: float
    plate_radius: float
    colour: np.ndarray
    line_width: float = 0.012

    @classmethod
    def build(cls, diameter: float, colour="orange", *, sections: int = 48, line_width: float = 0.012) -> "DiscModel":
        """Mesh of the default driver profile scaled to ``diameter`` (m), coarse enough to rasterize
        at 240 fps and fine enough that its silhouette is smooth at the sizes the cameras see."""
        profile = DiscProfile().scaled(float(diameter))
        mesh = revolve_profile(profile_polyline(profile, arc_points=3, surface_points=10), sections)
        vertices = np.asarray(mesh.vertices, dtype=np.float64)
        normals = np.asarray(mesh.vertex_normals, dtype=np.float64)
        return cls(
            vertices=vertices,
            faces=np.asarray(mesh.faces, dtype=np.int64),
            normals=normals,
            radius=float(diameter) / 2,
            plate_radius=float(diameter) / 2 - profile.rim_width,
            colour=np.asarray(parse_colour(colour), dtype=np.float64),
            line_width=float(line_width),
        )

    def shade(self, p_body: np.ndarray, n_body: np.ndarray, axes: np.ndarray, view: np.ndarray,
              sun: np.ndarray) -> np.ndarray:
        """Colour of surface samples.

        Parameters
        ----------
        p_body, n_body : ndarray, shape (N, 3)
            Positions (m) and unit normals of the samples, body frame.
        axes : ndarray, shape (3, 3)
            Body axes in the field frame (rows).
        view : ndarray, shape (N, 3)
            Unit vectors from the samples toward the camera, field frame.
        sun : ndarray, shape (3,)
            Unit vector toward the sun, field frame.

        Returns
        -------
        ndarray, shape (N, 3), RGB 0-255
        """
        n = n_body @ axes
        # the front-most surface faces the camera; interpolated normals at the rim may not
        flip = np.sum(n * view, axis=1) < 0
        n[flip] *= -1
        r = np.hypot(p_body[:, 0], p_body[:, 1])
        underside = (n_body[:, 2] < -0.5) & (r < self.plate_radius)
        line = underside & (np.abs(p_body[:, 1]) < self.line_width / 2)
        top = n_body[:, 2] > 0.5
        # hot stamp on the top: a foil ring with a gap, darker than the plastic
        angle = np.arctan2(p_body[:, 1], p_body[:, 0])
        stamp = top & (r > 0.30 * self.radius) & (r < 0.42 * self.radius) & (np.cos(angle) > -0.6)
        base = np.broadcast_to(self.colour, (n.shape[0], 3)).copy()
        base[stamp] = base[stamp] * 0.55 + 40.0
        base[line] = (28.0, 26.0, 30.0)
        lambert = np.clip(n @ sun, 0.0, None)
        sky = 0.38 * (0.7 + 0.3 * n[:, 2])
        # translucent plastic: the bottom glows with the light through the top
        top_lit = max(float(axes[2] @ sun), 0.0)
        glow = np.where(n_body[:, 2] < -0.3, 0.3 * top_lit, 0.0)
        half = view + sun[None, :]
        half /= np.linalg.norm(half, axis=1, keepdims=True)
        specular = 0.35 * np.clip(np.sum(n * half, axis=1), 0.0, 1.0) ** 60 * (~line)
        shade = sky + 0.62 * lambert + glow
        out = base * shade[:, None] + 255.0 * specular[:, None]
        # dark marker ink is matte and absorbs the glow
        out[line] = base[line] * (0.5 + 0.5 * shade[line, None])
        return np.clip(out, 0.0, 255.0)


@dataclass(frozen=True)
class DiscSprite:
    """A rendered disc region.

    Attributes
    ----------
    x0, y0 : int
        Image position of the sprite's top-left pixel.
    rgb : ndarray, shape (h, w, 3), float32
        Premultiplied colour, RGB 0-255.
    alpha : ndarray, shape (h, w), float32
        Coverage 0-1 after occlusion.
    coverage : float
        Sum of ``alpha`` (pixels).
    unoccluded : float
        Sum of the coverage before the depth test against occluders (pixels).
    """

    x0: int
    y0: int
    rgb: np.ndarray
    alpha: np.ndarray
    coverage: float
    unoccluded: float

    @property
    def visible_fraction(self) -> float:
        """Fraction of the disc's projected area not hidden by occluders."""
        return self.coverage / self.unoccluded if self.unoccluded > 0 else 0.0


def render_disc(
    camera: Camera,
    model: DiscModel,
    centres: np.ndarray,
    axes: np.ndarray,
    sun: np.ndarray,
    *,
    supersample: int = 3,
    occluder_depth: np.ndarray | None = None,
    margin: int = 2,
) -> DiscSprite | None:
    """Render the disc averaged over sub-frame poses (motion and spin blur).

    Parameters
    ----------
    camera : calibration.Camera
    model : DiscModel
    centres : ndarray, shape (S, 3)
        Disc centre at each sub-frame instant, field m.
    axes : ndarray, shape (S, 3, 3)
        Disc axes (rows, field frame, spin included) at each instant.
    sun : ndarray, shape (3,)
        Unit vector toward the sun, field frame.
    supersample : int
        Samples per pixel along each axis.
    occluder_depth : ndarray, shape (H, W), optional
        Ray length (m) to the nearest surface in front of which the disc must pass to be
        seen (body, cones, ground), per image pixel; ``inf`` where none.
    margin : int
        Pixels added around the projected bounding box.

    Returns
    -------
    DiscSprite or None
        None when no part of the disc projects into the image.
    """
    centres = np.asarray(centres, dtype=np.float64).reshape(-1, 3)
    axes = np.asarray(axes, dtype=np.float64).reshape(-1, 3, 3)
    count = centres.shape[0]
    verts = model.vertices
    world = centres[:, None, :] + np.einsum("vj,sjk->svk", verts, axes)  # (S, V, 3)
    flat = world.reshape(-1, 3)
    pixels = camera.project(flat)
    depth = np.linalg.norm(flat - camera.center, axis=1)
    finite = np.all(np.isfinite(pixels), axis=1)
    if not np.any(finite):
        return None
    w, h = camera.size
    u0 = int(math.floor(np.min(pixels[finite, 0]))) - margin
    u1 = int(math.ceil(np.max(pixels[finite, 0]))) + margin
    v0 = int(math.floor(np.min(pixels[finite, 1]))) - margin
    v1 = int(math.ceil(np.max(pixels[finite, 1]))) + margin
    u0, v0 = max(u0, 0), max(v0, 0)
    u1, v1 = min(u1, w - 1), min(v1, h - 1)
    if u0 > u1 or v0 > v1:
        return None
    # a disc passing right by the lens would need an enormous sprite: cap it
    if (u1 - u0 + 1) * (v1 - v0 + 1) > 0.25 * w * h:
        supersample = 1
    s = int(supersample)
    bw, bh = (u1 - u0 + 1) * s, (v1 - v0 + 1) * s
    bx = ((pixels[:, 0] - u0 + 0.5) * s - 0.5).reshape(count, -1)
    by = ((pixels[:, 1] - v0 + 0.5) * s - 0.5).reshape(count, -1)
    bd = depth.reshape(count, -1)
    behind = ~finite.reshape(count, -1)
    bd = np.where(behind, -1.0, bd)
    if occluder_depth is not None:
        occ = np.asarray(occluder_depth)[v0:v1 + 1, u0:u1 + 1]
        occ = np.repeat(np.repeat(occ, s, axis=0), s, axis=1)
    else:
        occ = None
    sun = np.asarray(sun, dtype=np.float64)
    rgb_acc = np.zeros((bh, bw, 3), dtype=np.float64)
    cover_acc = np.zeros((bh, bw), dtype=np.float64)
    unoccluded = 0.0
    zbuf = np.empty((bh, bw))
    fid = np.empty((bh, bw), dtype=np.int64)
    b1 = np.empty((bh, bw))
    b2 = np.empty((bh, bw))
    if occ is None:
        occ = np.full((bh, bw), np.inf)
    for k in range(count):
        zbuf.fill(np.inf)
        fid.fill(-1)
        rasterize_triangles(bx[k], by[k], bd[k], model.faces, zbuf, fid, b1, b2)
        unoccluded += shade_disc_samples(
            fid, b1, b2, zbuf, occ, model.faces, verts, model.normals, axes[k], centres[k],
            camera.center, sun, model.colour, model.plate_radius, model.radius, model.line_width,
            rgb_acc, cover_acc)
    if cover_acc.max(initial=0.0) <= 0.0 and unoccluded <= 0.0:
        return None
    ph, pw = bh // s, bw // s
    norm = 1.0 / (count * s * s)
    rgb = rgb_acc.reshape(ph, s, pw, s, 3).sum(axis=(1, 3)) * norm
    alpha = cover_acc.reshape(ph, s, pw, s).sum(axis=(1, 3)) * norm
    return DiscSprite(
        x0=u0, y0=v0, rgb=rgb.astype(np.float32), alpha=alpha.astype(np.float32),
        coverage=float(alpha.sum()), unoccluded=unoccluded * norm,
    )


def spin_axes(axes: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """Turn disc axes (..., 3, 3) about their own normal (row 2) by ``angle`` (..., rad, CCW seen from the top)."""
    a = np.asarray(angle, dtype=np.float64)[..., None]
    x, y, z = axes[..., 0, :], axes[..., 1, :], axes[..., 2, :]
    c, s = np.cos(a), np.sin(a)
    return np.stack([c * x + s * y, -s * x + c * y, z], axis=-2)


@dataclass(frozen=True, eq=False)
class DiscTrack:
    """Where the disc is at any time of a throw: held in the pull, flying, lying on the ground.

    Parameters
    ----------
    trajectory : simcore.Trajectory
        The simulated flight (t = 0 at release).
    thrower : trackkit.synthetic.thrower.ThrowerMotion
        Carries the disc before release.
    spin0 : float
        Angle of the line on the bottom plate at release, rad, about the normal from body x.
    """

    trajectory: simcore.Trajectory
    thrower: object
    spin0: float = 0.0

    @property
    def release_axes(self) -> np.ndarray:
        """Disc axes at release (3, 3), rows in the field frame."""
        return simcore.frames.body_axes(simcore.release_attitude(self.trajectory.release))

    @property
    def flight_time(self) -> float:
        return self.trajectory.flight_time

    def spin_angle(self, t: np.ndarray) -> np.ndarray:
        """Spin angle about the normal (rad, CCW seen from the top) at times ``t`` (s)."""
        release = self.trajectory.release
        t = np.asarray(t, dtype=np.float64)
        flying = np.clip(t, 0.0, self.flight_time)
        return self.spin0 - release.spin_direction * release.spin * flying

    def state(self, t) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Disc pose at field times ``t``.

        Parameters
        ----------
        t : array_like, shape (N,), s (0 = release)

        Returns
        -------
        centres : ndarray, shape (N, 3), field m
        axes : ndarray, shape (N, 3, 3), rows = spinning body axes in the field frame
        phase : ndarray, shape (N,), int: 0 held, 1 flying, 2 landed
        """
        t = np.atleast_1d(np.asarray(t, dtype=np.float64))
        n = t.shape[0]
        centres = np.empty((n, 3))
        axes = np.empty((n, 3, 3))
        phase = np.where(t <= 0.0, 0, np.where(t < self.flight_time, 1, 2))
        held = phase == 0
        if np.any(held):
            centres[held] = self.thrower.disc_centre(t[held])
            axes[held] = self.release_axes
        flying = phase == 1
        if np.any(flying):
            sample = self.trajectory.sample(t[flying])
            centres[flying] = sample.position
            axes[flying] = simcore.frames.body_axes(sample.attitude)
        landed = phase == 2
        if np.any(landed):
            last = self.trajectory.sample([self.flight_time])
            forward = simcore.frames.body_axes(last.attitude)[0, 0]
            forward = np.array([forward[0], forward[1], 0.0])
            forward /= max(np.linalg.norm(forward), 1e-9)
            flat = np.stack([forward, np.cross([0.0, 0.0, 1.0], forward), [0.0, 0.0, 1.0]])
            centres[landed] = np.array([last.position[0, 0], last.position[0, 1], 0.012])
            axes[landed] = flat
        return centres, spin_axes(axes, self.spin_angle(t)), phase
