"""Frame rendering of the synthetic cameras: static backgrounds, the thrower, the disc, camera effects.

A near camera (back, side, ground) is static for a session, so its background (sky, clouds,
tree line, grass, tee pad, cones) is ray-cast once (:class:`NearView`) with its per-pixel ray
depth. Each frame then costs only the regions that change: the thrower's capsules (ray-cast in
their projected boxes), the disc sprite (rasterized in its region, supersampled, averaged over
the exposure), then exposure gain and sensor noise on the whole frame (lookup table and
pre-drawn noise frames, both cheap).

The drone moves, so its ground is re-mapped every frame through the calibration package's
ground renderer (:func:`calibration.synthetic.render_drone_frames`) from a top-view texture of
the same procedural field.

Time conventions (documented in ``docs/session.md``): a frame's field time is the centre of its
exposure (with a rolling shutter: the exposure centre of the middle row; row ``v`` is offset by
``(v / (H - 1) - 0.5) * readout``).
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from typing import Iterator

import cv2
import numpy as np

from calibration import Camera
from trackkit.synthetic.disc import DiscModel, DiscSprite, DiscTrack, render_disc
from trackkit.synthetic.presets import CameraMode
from trackkit.synthetic.raster import raycast_capsules, rasterize_triangles, shade_capsules
from trackkit.synthetic.scene import Scene, cone_mesh

logger = logging.getLogger(__name__)

__all__ = ["NearView", "DroneGround", "CameraEffects", "CapsuleLayer", "FrameTruth", "render_near_clip",
           "render_drone_clip", "pixel_grid_rays"]

_CONE_SS = 2


def pixel_grid_rays(camera: Camera, x0: int = 0, y0: int = 0, width: int | None = None,
                    height: int | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Rays of a block of pixels.

    Returns
    -------
    origin : ndarray, shape (3,), field m
    directions : ndarray, shape (h, w, 3), float32, unit, field frame
    pixel_angle : ndarray, shape (h, w), float32, rad (angle between neighbouring pixels' rays)
    """
    width = camera.size[0] - x0 if width is None else width
    height = camera.size[1] - y0 if height is None else height
    u, v = np.meshgrid(np.arange(x0, x0 + width + 1, dtype=np.float64),
                       np.arange(y0, y0 + height + 1, dtype=np.float64))
    origin, d = camera.rays(np.column_stack([u.ravel(), v.ravel()]))
    d = d.reshape(height + 1, width + 1, 3)
    du = np.linalg.norm(d[:-1, 1:] - d[:-1, :-1], axis=2)
    dv = np.linalg.norm(d[1:, :-1] - d[:-1, :-1], axis=2)
    angle = np.sqrt(du * dv)
    return origin, np.ascontiguousarray(d[:-1, :-1], dtype=np.float32), angle.astype(np.float32)


def _vignette(camera: Camera, strength: float) -> np.ndarray:
    w, h = camera.size
    u, v = np.meshgrid(np.arange(w, dtype=np.float32), np.arange(h, dtype=np.float32))
    r = np.hypot(u - camera.K[0, 2], v - camera.K[1, 2]) / math.hypot(w / 2, h / 2)
    return (1.0 - strength * r ** 2.5).astype(np.float32)


@dataclass(frozen=True, eq=False)
class NearView:
    """A static camera's pre-rendered world.

    Attributes
    ----------
    camera : calibration.Camera
    origin : ndarray, shape (3,)
    directions : ndarray, shape (H, W, 3), float32
        Unit ray direction of every pixel, field frame.
    pixel_angle : ndarray, shape (H, W), float32, rad
    background : ndarray, shape (H, W, 3), uint8
        BGR image of the world without thrower and disc (vignetting and lens softness applied).
    depth : ndarray, shape (H, W), float32
        Ray length to the background surface, m (inf for the sky).
    vignette : ndarray, shape (H, W), float32
        Relative illumination, applied to everything composited onto the background.
    sun : ndarray, shape (3,)
    """

    camera: Camera
    origin: np.ndarray
    directions: np.ndarray
    pixel_angle: np.ndarray
    background: np.ndarray
    depth: np.ndarray
    vignette: np.ndarray
    sun: np.ndarray

    @classmethod
    def build(cls, camera: Camera, scene: Scene, *, vignette: float = 0.35) -> "NearView":
        """Ray-cast the scene through ``camera`` (sky, trees, ground) and rasterize the cones."""
        w, h = camera.size
        origin, directions, pixel_angle = pixel_grid_rays(camera)
        colour, depth = scene.shade_rays(origin, directions.reshape(-1, 3), pixel_angle.ravel())
        colour = colour.reshape(h, w, 3)
        depth = depth.reshape(h, w).copy()
        _draw_cones(camera, scene, colour, depth)
        vig = _vignette(camera, vignette)
        colour = cv2.GaussianBlur(colour * vig[..., None], (0, 0), 0.6)
        background = np.clip(np.rint(colour[..., ::-1]), 0, 255).astype(np.uint8)
        return cls(camera=camera, origin=origin, directions=directions, pixel_angle=pixel_angle,
                   background=background, depth=depth, vignette=vig, sun=scene.sun)


def _draw_cones(camera: Camera, scene: Scene, colour: np.ndarray, depth: np.ndarray) -> None:
    """Rasterize the ground-control cones into a background (RGB float, depth) in place."""
    verts, faces = cone_mesh()
    w, h = camera.size
    for cx, cy in scene.cones:
        world = verts + np.array([cx, cy, 0.0])
        px = camera.project(world)
        if not np.all(np.isfinite(px)):
            continue
        u0, v0 = np.floor(px.min(axis=0)).astype(int) - 1
        u1, v1 = np.ceil(px.max(axis=0)).astype(int) + 1
        u0, v0, u1, v1 = max(u0, 0), max(v0, 0), min(u1, w - 1), min(v1, h - 1)
        if u0 > u1 or v0 > v1 or (u1 - u0) * (v1 - v0) > 0.25 * w * h:
            continue
        s = _CONE_SS
        bh, bw = (v1 - v0 + 1) * s, (u1 - u0 + 1) * s
        zbuf = np.full((bh, bw), np.inf)
        fid = np.full((bh, bw), -1, dtype=np.int64)
        b1 = np.zeros((bh, bw))
        b2 = np.zeros((bh, bw))
        bx = (px[:, 0] - u0 + 0.5) * s - 0.5
        by = (px[:, 1] - v0 + 0.5) * s - 0.5
        dist = np.linalg.norm(world - camera.center, axis=1)
        rasterize_triangles(bx, by, dist, faces, zbuf, fid, b1, b2)
        hit = fid >= 0
        if not np.any(hit):
            continue
        tri = world[faces]
        normals = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
        normals /= np.linalg.norm(normals, axis=1, keepdims=True)
        face_colour = scene.cone_colour(normals)
        sample = np.zeros((bh, bw, 3), dtype=np.float32)
        sample[hit] = face_colour[fid[hit]]
        occ = np.repeat(np.repeat(depth[v0:v1 + 1, u0:u1 + 1], s, 0), s, 1)
        hit &= zbuf < occ
        alpha = hit.reshape(bh // s, s, bw // s, s).mean(axis=(1, 3))[..., None]
        rgb = (sample * hit[..., None]).reshape(bh // s, s, bw // s, s, 3).mean(axis=(1, 3))
        block = colour[v0:v1 + 1, u0:u1 + 1]
        colour[v0:v1 + 1, u0:u1 + 1] = block * (1 - alpha) + rgb
        near = zbuf.reshape(bh // s, s, bw // s, s).min(axis=(1, 3))
        dblock = depth[v0:v1 + 1, u0:u1 + 1]
        depth[v0:v1 + 1, u0:u1 + 1] = np.where(alpha[..., 0] > 0.5, np.minimum(near, dblock), dblock)


class CapsuleLayer:
    """Ray-casts capsules for one camera over reusable buffers.

    Parameters
    ----------
    camera : calibration.Camera
    directions, pixel_angle : ndarray, shapes (H, W, 3) and (H, W)
        Rays of the whole image (static camera) or of a block starting at ``(x0, y0)``.
    origin : ndarray, shape (3,)
    x0, y0 : int
    """

    def __init__(self, camera: Camera, origin: np.ndarray, directions: np.ndarray, pixel_angle: np.ndarray,
                 x0: int = 0, y0: int = 0) -> None:
        self.camera = camera
        self.origin = np.asarray(origin, dtype=np.float64)
        self.directions = directions
        self.pixel_angle = pixel_angle
        self.x0, self.y0 = int(x0), int(y0)
        h, w = pixel_angle.shape
        self.shape = (h, w)
        self.stamp = np.zeros((h, w), dtype=np.int64)
        self.stamp_id = 0
        self.depth1 = np.empty((h, w))
        self.depth2 = np.empty((h, w))
        self.index1 = np.empty((h, w), dtype=np.int64)
        self.index2 = np.empty((h, w), dtype=np.int64)
        self.cover1 = np.empty((h, w))
        self.cover2 = np.empty((h, w))
        self.touched = np.empty(h * w, dtype=np.int64)

    def boxes(self, capsules: np.ndarray) -> np.ndarray:
        """Inclusive image boxes (M, 4) ``u0 v0 u1 v1`` that contain each capsule's projection."""
        cam = self.camera
        right, down, forward = cam.R[0], cam.R[1], cam.R[2]
        a = capsules[:, 0:3]
        b = capsules[:, 3:6]
        r = capsules[:, 6:7]
        # clip each segment to the space in front of the camera
        za = (a - cam.center) @ forward
        zb = (b - cam.center) @ forward
        near = 0.02 + capsules[:, 6]
        ta = np.clip((near - za) / np.where(np.abs(zb - za) > 1e-9, zb - za, 1e-9), 0.0, 1.0)
        tb = np.clip((near - zb) / np.where(np.abs(za - zb) > 1e-9, za - zb, 1e-9), 0.0, 1.0)
        a_c = np.where((za < near)[:, None], a + ta[:, None] * (b - a), a)
        b_c = np.where((zb < near)[:, None], b + tb[:, None] * (a - b), b)
        fractions = np.linspace(0.0, 1.0, 4)
        centres = a_c[:, None, :] + fractions[None, :, None] * (b_c - a_c)[:, None, :]  # (M, 4, 3)
        offsets = np.stack([right, -right, down, -down, forward, -forward])  # (6, 3)
        pts = centres[:, :, None, :] + r[:, None, None, :] * offsets[None, None, :, :] * 1.05
        m = capsules.shape[0]
        px = cam.project(pts.reshape(-1, 3)).reshape(m, -1, 2)
        boxes = np.empty((m, 4), dtype=np.int64)
        w, h = cam.size
        for i in range(m):
            good = np.isfinite(px[i]).all(axis=1)
            visible = (za[i] >= near[i]) or (zb[i] >= near[i])
            if not good.any() or not visible:
                boxes[i] = (1, 1, 0, 0)
                continue
            p = px[i][good]
            boxes[i, 0] = max(int(np.floor(p[:, 0].min())) - 2, 0)
            boxes[i, 1] = max(int(np.floor(p[:, 1].min())) - 2, 0)
            boxes[i, 2] = min(int(np.ceil(p[:, 0].max())) + 2, w - 1)
            boxes[i, 3] = min(int(np.ceil(p[:, 1].max())) + 2, h - 1)
        return boxes

    def render(self, capsules: np.ndarray, sun: np.ndarray, ambient: float = 0.4):
        """Render capsules.

        Returns
        -------
        flat : ndarray, shape (n,), int64
            Flat pixel indices into this layer's block.
        rgb : ndarray, shape (n, 3)
            Premultiplied colour, RGB 0-255.
        alpha : ndarray, shape (n,)
        depth : ndarray, shape (n,), ray length, m
        """
        capsules = np.ascontiguousarray(capsules, dtype=np.float64)
        boxes = self.boxes(capsules)
        self.stamp_id += 1
        n = raycast_capsules(self.origin, self.directions, self.x0, self.y0, self.pixel_angle, capsules, boxes,
                             self.stamp, self.stamp_id, self.depth1, self.index1, self.cover1, self.depth2,
                             self.index2, self.cover2, self.touched)
        rgb = np.empty((n, 3))
        alpha = np.empty(n)
        depth = np.empty(n)
        shade_capsules(self.origin, self.directions, capsules, np.asarray(sun, dtype=np.float64), float(ambient),
                       self.touched, n, self.shape[1], self.depth1, self.index1, self.cover1, self.depth2,
                       self.index2, self.cover2, rgb, alpha, depth)
        return self.touched[:n].copy(), rgb, alpha, depth


class CameraEffects:
    """Exposure changes and sensor noise of one camera clip.

    The gain drifts smoothly (auto exposure hunting) with an occasional dip as a cloud
    passes; the noise is Gaussian per pixel and channel, drawn once into a few frames that the
    clip cycles through at random (cheap, and indistinguishable after H.264).

    Parameters
    ----------
    size : (int, int)
    sigma : float
        Noise standard deviation, grey levels.
    rng : numpy.random.Generator
    duration : float
        Clip length, s (the gain curve's time scale).
    banks : int
        Number of pre-drawn noise frames.
    """

    def __init__(self, size: tuple[int, int], sigma: float, rng: np.random.Generator, duration: float,
                 banks: int = 4) -> None:
        w, h = size
        self.rng = rng
        self.positive = []
        self.negative = []
        for _ in range(banks):
            noise = rng.normal(0.0, sigma, size=(h, w, 3)).astype(np.float32)
            # luminance-correlated component: real sensor noise is mostly common to the channels
            noise += rng.normal(0.0, sigma * 0.6, size=(h, w, 1)).astype(np.float32)
            q = np.rint(noise).astype(np.int16)
            self.positive.append(np.clip(q, 0, 255).astype(np.uint8))
            self.negative.append(np.clip(-q, 0, 255).astype(np.uint8))
        self.gain0 = float(rng.uniform(0.95, 1.05))
        self.wobble = float(rng.uniform(0.01, 0.03))
        self.period = float(rng.uniform(0.8, 2.5))
        self.phase = float(rng.uniform(0, 2 * np.pi))
        self.dip_time = float(rng.uniform(0.0, max(duration, 1e-3)))
        self.dip_depth = float(rng.uniform(0.0, 0.08))
        self.dip_width = float(rng.uniform(0.2, 0.6))
        self._lut_cache: dict[int, np.ndarray] = {}

    @classmethod
    def none(cls, size: tuple[int, int]) -> "CameraEffects":
        """No exposure change and no noise (tests of the geometry)."""
        effects = cls(size, 0.0, np.random.default_rng(0), 1.0, banks=1)
        effects.gain0, effects.wobble, effects.dip_depth = 1.0, 0.0, 0.0
        return effects

    def gain(self, t: float) -> float:
        """Exposure gain at clip time ``t`` (s)."""
        dip = self.dip_depth * math.exp(-0.5 * ((t - self.dip_time) / self.dip_width) ** 2)
        return self.gain0 * (1.0 + self.wobble * math.sin(2 * math.pi * t / self.period + self.phase) - dip)

    def apply(self, frame: np.ndarray, t: float) -> np.ndarray:
        """Gain and noise on a BGR uint8 frame (returns a new array)."""
        key = int(round(self.gain(t) * 1000))
        lut = self._lut_cache.get(key)
        if lut is None:
            # a gentle shoulder instead of hard clipping, as a camera's tone curve
            x = np.arange(256, dtype=np.float64) * key / 1000.0
            lut = np.where(x < 220, x, 220 + 35 * np.tanh((x - 220) / 35)).clip(0, 255).astype(np.uint8)
            self._lut_cache[key] = lut
        out = cv2.LUT(frame, lut)
        k = int(self.rng.integers(len(self.positive)))
        cv2.add(out, self.positive[k], dst=out)
        cv2.subtract(out, self.negative[k], dst=out)
        return out


@dataclass(frozen=True)
class FrameTruth:
    """Truth of one frame: where the disc is and whether it can be seen.

    Attributes
    ----------
    frame : int
    pts : float
        Video time, s.
    t : float
        Field time (s since release) of the disc's pose.
    position : ndarray, shape (3,)
        Disc centre, field m.
    pixel : ndarray, shape (2,)
        Projected disc centre, distorted pixels (NaN behind the camera).
    in_image : bool
    visible_fraction : float
        Fraction of the disc's projected area not hidden by the thrower or the scene.
    phase : int
        0 held, 1 flying, 2 landed.
    """

    frame: int
    pts: float
    t: float
    position: np.ndarray
    pixel: np.ndarray
    in_image: bool
    visible_fraction: float
    phase: int

    @property
    def visible(self) -> bool:
        """In the image and at least half of the disc unoccluded."""
        return bool(self.in_image and self.visible_fraction >= 0.5)


def _composite_pixels(frame: np.ndarray, flat: np.ndarray, rgb: np.ndarray, alpha: np.ndarray,
                      vignette: np.ndarray | None) -> None:
    """Blend premultiplied RGB samples into a BGR uint8 frame at flat pixel indices (in place)."""
    pixels = frame.reshape(-1, 3)
    base = pixels[flat].astype(np.float32)
    colour = rgb[:, ::-1].astype(np.float32)
    if vignette is not None:
        colour *= vignette.reshape(-1)[flat, None]
    blended = base * (1.0 - alpha[:, None].astype(np.float32)) + colour
    pixels[flat] = np.clip(np.rint(blended), 0, 255).astype(np.uint8)


def _composite_sprite(frame: np.ndarray, sprite: DiscSprite, vignette: np.ndarray | None) -> None:
    h, w = sprite.alpha.shape
    y0, x0 = sprite.y0, sprite.x0
    block = frame[y0:y0 + h, x0:x0 + w].astype(np.float32)
    colour = sprite.rgb[..., ::-1]
    if vignette is not None:
        colour = colour * vignette[y0:y0 + h, x0:x0 + w, None]
    block = block * (1.0 - sprite.alpha[..., None]) + colour
    frame[y0:y0 + h, x0:x0 + w] = np.clip(np.rint(block), 0, 255).astype(np.uint8)


def _row_offset(camera: Camera, readout: float | None, pixel_v: float) -> float:
    if readout is None or not np.isfinite(pixel_v):
        return 0.0
    h = camera.size[1]
    return (float(np.clip(pixel_v, 0, h - 1)) / (h - 1) - 0.5) * readout


def _subframe_times(t: float, mode: CameraMode, samples: int) -> np.ndarray:
    if samples <= 1:
        return np.array([t])
    return t + mode.exposure * ((np.arange(samples) + 0.5) / samples - 0.5)


def _disc_truth_time(camera: Camera, track: DiscTrack, t: float, readout: float | None) -> tuple[float, np.ndarray, np.ndarray, int]:
    """Field time, centre, distorted pixel and phase of the disc as the row that sees it is exposed."""
    time = t
    for _ in range(2 if readout else 1):
        centre, _, phase = track.state([time])
        pixel = camera.project(centre)[0]
        time = t + _row_offset(camera, readout, pixel[1])
    centre, _, phase = track.state([time])
    return time, centre[0], camera.project(centre)[0], int(phase[0])


def render_near_clip(
    view: NearView,
    track: DiscTrack,
    model: DiscModel,
    start: float,
    frame_count: int,
    mode: CameraMode,
    effects: CameraEffects,
    *,
    supersample: int = 3,
    motion_samples: int = 4,
    draw_thrower: bool = True,
) -> Iterator[tuple[np.ndarray, FrameTruth]]:
    """Frames of a static near camera.

    Parameters
    ----------
    view : NearView
    track : DiscTrack
        The disc (and, through ``track.thrower``, the thrower).
    model : DiscModel
    start : float
        Field time of frame 0 (s; negative: before the release).
    frame_count : int
    mode : CameraMode
        fps, exposure, rolling-shutter readout.
    effects : CameraEffects
    supersample, motion_samples : int
        Disc anti-aliasing and sub-frame poses over the exposure.
    draw_thrower : bool
        False renders the disc alone (tests).

    Yields
    ------
    frame : ndarray, shape (H, W, 3), uint8 BGR
    truth : FrameTruth
    """
    camera = view.camera
    layer = CapsuleLayer(camera, view.origin, view.directions, view.pixel_angle)
    body_depth = np.full(view.depth.shape, np.inf, dtype=np.float32)
    thrower = track.thrower
    for k in range(frame_count):
        pts = k / mode.fps
        t = start + pts
        frame = view.background.copy()
        occluder = view.depth
        touched = None
        if draw_thrower:
            hand_px = camera.project(thrower.hand(t)[None])[0]
            t_body = t + _row_offset(camera, mode.readout, hand_px[1])
            flat, rgb, alpha, depth = layer.render(thrower.capsules(t_body), view.sun)
            if flat.size:
                in_front = depth < view.depth.reshape(-1)[flat]
                flat, rgb, alpha, depth = flat[in_front], rgb[in_front], alpha[in_front], depth[in_front]
                _composite_pixels(frame, flat, rgb, alpha, view.vignette)
                solid = alpha >= 0.5
                touched = flat[solid]
                body_depth.reshape(-1)[touched] = depth[solid]
                occluder = np.minimum(view.depth, body_depth)
        t_disc, centre, pixel, phase = _disc_truth_time(camera, track, t, mode.readout)
        times = _subframe_times(t_disc, mode, motion_samples)
        centres, axes, _ = track.state(times)
        sprite = render_disc(camera, model, centres, axes, view.sun, supersample=supersample, occluder_depth=occluder)
        fraction = 0.0
        if sprite is not None:
            _composite_sprite(frame, sprite, view.vignette)
            fraction = sprite.visible_fraction
        if touched is not None:
            body_depth.reshape(-1)[touched] = np.inf
        in_image = bool(np.all(np.isfinite(pixel)) and camera.in_image(pixel[None])[0])
        yield effects.apply(frame, pts), FrameTruth(k, pts, t_disc, centre, pixel, in_image, fraction, phase)


class DroneGround:
    """The field seen by a moving drone: a top-view texture re-mapped through each pose.

    Per frame this is one homography from the ideal image plane to the texture, applied to the
    camera's cached normalized pixel grid (:func:`calibration.synthetic.normalized_grid`, so the
    lens model is exactly the camera's), and one ``cv2.remap`` from the texture's pyramid level
    that matches the ground footprint of a pixel. It is the same mapping as
    :func:`calibration.synthetic.render_ground_frame`, in float32 with the level chosen once,
    which makes a 720p frame about five times cheaper (the drone writes hundreds per throw).

    Parameters
    ----------
    scene : calibration.synthetic.GroundScene
        BGR texture, its square extent and the cones.
    camera : calibration.Camera
        The drone camera (intrinsics and a typical pose: the pyramid level is chosen from it).
    """

    def __init__(self, scene, camera: Camera) -> None:
        from calibration.synthetic import normalized_grid

        self.scene = scene
        x_min, y_min, size = scene.extent
        n = scene.texture.shape[0]
        s = n / size
        self.to_texture = np.array([[s, 0.0, -x_min * s - 0.5], [0.0, -s, (y_min + size) * s - 0.5], [0.0, 0.0, 1.0]])
        footprint = camera.center[2] / camera.K[0, 0] * s  # texels per image pixel
        level = int(np.clip(np.floor(np.log2(max(footprint, 1.0))), 0, 6))
        texture = scene.texture
        for _ in range(level):
            texture = cv2.pyrDown(texture)
        self.level = level
        self.texture = texture
        self.grid = normalized_grid(camera).astype(np.float32)

    def render(self, camera: Camera) -> np.ndarray:
        """BGR uint8 image of the ground through ``camera``."""
        plane_to_camera = np.column_stack([camera.R[:, 0], camera.R[:, 1], camera.tvec])
        scale = np.diag([2.0 ** -self.level, 2.0 ** -self.level, 1.0])
        # pyrDown centres texel i of a level on texel 2 i of the level below
        M = scale @ self.to_texture @ np.linalg.inv(plane_to_camera)
        maps = cv2.perspectiveTransform(self.grid, M)
        return cv2.remap(self.texture, maps[..., 0], maps[..., 1], cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)


def _soft_blob(frame: np.ndarray, centre: np.ndarray, radius: float, opacity: float) -> None:
    """Darken a soft round spot (a shadow) into a BGR uint8 frame in place."""
    h, w = frame.shape[:2]
    reach = radius + 2.0
    u0, u1 = int(max(centre[0] - reach, 0)), int(min(centre[0] + reach + 1, w))
    v0, v1 = int(max(centre[1] - reach, 0)), int(min(centre[1] + reach + 1, h))
    if u0 >= u1 or v0 >= v1:
        return
    vv, uu = np.mgrid[v0:v1, u0:u1]
    d = np.hypot(uu - centre[0], vv - centre[1])
    a = np.clip(radius + 0.5 - d, 0.0, 1.0) * opacity
    block = frame[v0:v1, u0:u1].astype(np.float32) * (1.0 - a[..., None])
    frame[v0:v1, u0:u1] = np.clip(np.rint(block), 0, 255).astype(np.uint8)


def render_drone_clip(
    cameras: list[Camera],
    backgrounds: Iterator[np.ndarray],
    track: DiscTrack,
    model: DiscModel,
    start: float,
    mode: CameraMode,
    effects: CameraEffects,
    sun: np.ndarray,
    *,
    supersample: int = 4,
) -> Iterator[tuple[np.ndarray, FrameTruth]]:
    """Frames of the drone: ground from ``backgrounds``, the thrower, the disc and its shadow.

    Parameters
    ----------
    cameras : list of calibration.Camera
        The drone camera at each frame.
    backgrounds : iterator of ndarray, shape (H, W, 3), uint8 BGR
        The ground seen by each camera (from :func:`calibration.synthetic.render_drone_frames`).
    track, model : the disc
    start : float
        Field time of frame 0, s.
    mode : CameraMode
    effects : CameraEffects
    sun : ndarray, shape (3,)

    Yields
    ------
    frame : ndarray, shape (H, W, 3), uint8 BGR
    truth : FrameTruth
    """
    thrower = track.thrower
    shadow_dir = -np.asarray(sun) / max(float(sun[2]), 0.2)
    for k, (camera, background) in enumerate(zip(cameras, backgrounds)):
        pts = k / mode.fps
        t = start + pts
        frame = np.ascontiguousarray(background)
        capsules = thrower.capsules(t)
        # the thrower: a few pixels; ray-cast only the block around him
        ends = np.vstack([capsules[:, 0:3], capsules[:, 3:6]])
        px = camera.project(ends)
        good = np.isfinite(px).all(axis=1)
        if good.any():
            u0, v0 = np.floor(px[good].min(axis=0)).astype(int) - 4
            u1, v1 = np.ceil(px[good].max(axis=0)).astype(int) + 4
            u0, v0 = max(u0, 0), max(v0, 0)
            u1, v1 = min(u1, camera.size[0] - 1), min(v1, camera.size[1] - 1)
            if u0 <= u1 and v0 <= v1:
                origin, dirs, angle = pixel_grid_rays(camera, u0, v0, u1 - u0 + 1, v1 - v0 + 1)
                # the thrower's shadow on the grass, a soft dark patch away from the sun
                foot = np.array([capsules[0, 0], capsules[0, 1], 0.0]) + shadow_dir * 0.9
                foot[2] = 0.0
                shadow_px = camera.project(foot[None])[0]
                if np.isfinite(shadow_px).all():
                    _soft_blob(frame, shadow_px, 0.35 * camera.K[0, 0] / camera.center[2], 0.4)
                layer = CapsuleLayer(camera, origin, dirs, angle, u0, v0)
                flat, rgb, alpha, _ = layer.render(capsules, sun)
                if flat.size:
                    bh, bw = angle.shape
                    rows, cols = np.divmod(flat, bw)
                    block = np.ascontiguousarray(frame[v0:v0 + bh, u0:u0 + bw])
                    _composite_pixels(block, rows * bw + cols, rgb, alpha, None)
                    frame[v0:v0 + bh, u0:u0 + bw] = block
        t_disc, centre, pixel, phase = _disc_truth_time(camera, track, t, mode.readout)
        if phase == 1 and centre[2] > 0.05:
            shadow = centre + shadow_dir * centre[2]
            shadow[2] = 0.0
            spx = camera.project(shadow[None])[0]
            if np.isfinite(spx).all():
                _soft_blob(frame, spx, model.radius * camera.K[0, 0] / camera.center[2], 0.35)
        centres, axes, _ = track.state(np.array([t_disc]))
        sprite = render_disc(camera, model, centres, axes, sun, supersample=supersample)
        fraction = 0.0
        if sprite is not None:
            _composite_sprite(frame, sprite, None)
            fraction = sprite.visible_fraction
        in_image = bool(np.all(np.isfinite(pixel)) and camera.in_image(pixel[None])[0])
        yield effects.apply(frame, pts), FrameTruth(k, pts, t_disc, centre, pixel, in_image, fraction, phase)
