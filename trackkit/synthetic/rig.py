"""The four cameras of the study, placed around a thrower in the field frame.

* ``back``: behind the thrower on the throw line, level with the release (roll is visible);
* ``side``: beside the release point, perpendicular to the throw, on the side away from the
  thrower's body (pitch, nose angle, speed);
* ``ground``: on the ground just behind and beside the release point, looking straight up at
  the disc's bottom plate (spin from the line on the plate, heading); the image width runs
  along the throw so that the pull and the first metres of flight cross it;
* ``drone``: 100 m above the field looking down (the flight path), hovering with slow drift
  and yaw.

The near cameras are action cameras (OpenCV fisheye model, ~120 degrees horizontal field of
view, GoPro-like distortion); the drone has a rectilinear lens with mild radial distortion.
"""

from __future__ import annotations

import math

import numpy as np

from calibration import Camera

__all__ = ["near_intrinsics", "drone_intrinsics", "study_cameras", "NEAR_ROLES"]

NEAR_ROLES = ("back", "side", "ground")


def near_intrinsics(size: tuple[int, int], rng: np.random.Generator | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Intrinsic matrix and fisheye coefficients of an action camera in a wide mode.

    Parameters
    ----------
    size : (int, int)
        Image (width, height), pixels.
    rng : numpy.random.Generator, optional
        Unit-to-unit variation (focal length +-1 %, principal point +-0.5 %, coefficients).

    Returns
    -------
    K : ndarray, shape (3, 3), pixels
    dist : ndarray, shape (4,), OpenCV fisheye ``k1..k4``
    """
    w, h = size
    jitter = (lambda scale: 0.0) if rng is None else (lambda scale: float(rng.normal(0.0, scale)))
    f = 0.49 * w * (1.0 + jitter(0.01))
    cx = (w - 1) / 2 + jitter(0.005) * w
    cy = (h - 1) / 2 + jitter(0.005) * h
    K = np.array([[f, 0.0, cx], [0.0, f, cy], [0.0, 0.0, 1.0]])
    dist = np.array([0.045 + jitter(0.005), -0.012 + jitter(0.002), 0.004 + jitter(0.001), -0.0008])
    return K, dist


def drone_intrinsics(size: tuple[int, int], rng: np.random.Generator | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Intrinsic matrix and standard (Brown) coefficients of a drone camera (~72 degrees HFOV).

    Returns
    -------
    K : ndarray, shape (3, 3), pixels
    dist : ndarray, shape (5,), ``k1 k2 p1 p2 k3``
    """
    w, h = size
    jitter = (lambda scale: 0.0) if rng is None else (lambda scale: float(rng.normal(0.0, scale)))
    f = 0.69 * w * (1.0 + jitter(0.005))
    K = np.array([[f, 0.0, (w - 1) / 2 + jitter(0.003) * w], [0.0, f, (h - 1) / 2 + jitter(0.003) * h], [0.0, 0.0, 1.0]])
    dist = np.array([-0.018 + jitter(0.002), 0.012, 0.0, 0.0, 0.0])
    return K, dist


def study_cameras(
    near_size: tuple[int, int],
    drone_size: tuple[int, int],
    rng: np.random.Generator,
    *,
    release_height: float = 1.5,
    body_side: float = -1.0,
    drone_height: float = 100.0,
    drone_centre_x: float = 55.0,
    model_near: str = "action camera, wide, 240 fps",
    model_drone: str = "drone camera, 30 fps",
) -> dict[str, Camera]:
    """The four cameras of a session, set up on tripods around the release point.

    Parameters
    ----------
    near_size, drone_size : (int, int)
        Image sizes (width, height), pixels.
    rng : numpy.random.Generator
        Placement and unit-to-unit variation.
    release_height : float
        Nominal release height, m (the back and side cameras are level with it).
    body_side : float
        Sign of the field y of the thrower's body relative to the release point (-1: the body
        is to the right of the throw line, as for a right-handed backhand).
    drone_height : float
        m above the ground.
    drone_centre_x : float
        Field x the drone hovers above, m.

    Returns
    -------
    dict of str to calibration.Camera
        ``back``, ``side``, ``ground`` and ``drone`` (the drone at its nominal hover pose).
    """
    cams: dict[str, Camera] = {}
    K, dist = near_intrinsics(near_size, rng)
    back_pos = (-rng.uniform(5.5, 7.0), rng.uniform(-0.3, 0.3) - 0.3 * body_side, release_height + rng.uniform(-0.1, 0.1))
    cams["back"] = Camera.look_at("back", "back", near_size, K, dist, True, back_pos,
                                  (15.0, back_pos[1] * 0.5, release_height + 0.3 + rng.uniform(-0.2, 0.2)),
                                  model=model_near)
    K, dist = near_intrinsics(near_size, rng)
    side_x = rng.uniform(0.5, 1.5)
    side_pos = (side_x, -body_side * rng.uniform(7.0, 9.0), release_height + rng.uniform(-0.2, 0.0))
    cams["side"] = Camera.look_at("side", "side", near_size, K, dist, True, side_pos,
                                  (side_x + rng.uniform(-0.3, 0.3), 0.0, release_height + 0.2), model=model_near)
    K, dist = near_intrinsics(near_size, rng)
    # just behind and beside the release point, so that the whole pull passes over it
    ground_pos = (-rng.uniform(0.15, 0.35), -body_side * rng.uniform(0.25, 0.4), 0.04)
    tilt = math.radians(rng.uniform(-3.0, 3.0))
    target = (ground_pos[0] + math.sin(tilt), ground_pos[1], ground_pos[2] + math.cos(tilt))
    # image width along the throw, image right toward downrange: the disc crosses left to right
    cams["ground"] = Camera.look_at("ground", "ground", near_size, K, dist, True, ground_pos, target,
                                    up=(0.0, -1.0, 0.0), model=model_near)
    K, dist = drone_intrinsics(drone_size, rng)
    centre = (drone_centre_x + rng.uniform(-3, 3), rng.uniform(-3, 3), drone_height)
    yaw = math.radians(rng.uniform(-4.0, 4.0))
    # image right along field +x (downrange), image up along field +y
    up = (-math.sin(yaw), math.cos(yaw), 0.0)
    cams["drone"] = Camera.look_at("drone", "drone", drone_size, K, dist, False, centre,
                                   (centre[0], centre[1], 0.0), up=up, model=model_drone)
    return cams
