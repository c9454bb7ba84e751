"""Coordinate frames of the flight model (the study's Appendix A).

Frames, all right-handed with z up (the study's convention, not the aeronautical z-down one):

1. field (earth) frame: x downrange, y left, z up; the *heading-aligned* frame used for
   integration is the field frame turned by the release yaw about z;
2. body frame: fixed to the disc (z along its top normal), attitude ``(phi, theta, psi)``;
3. zero-sideslip frame: body frame turned about its z axis by the sideslip ``beta``;
4. wind frame: zero-sideslip frame turned about its y axis by the angle of attack ``alpha``.

``T12(phi, theta, psi)`` maps field components to body components. Its rows are therefore the
body axes expressed in the field frame (row 2 is the disc's top normal).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray


def T12(attitude: ArrayLike) -> NDArray[np.float64]:
    """Field-to-body transformation of the model.

    Parameters
    ----------
    attitude : array_like, shape (..., 3), rad
        Euler angles ``(phi, theta, psi)``.

    Returns
    -------
    ndarray, shape (..., 3, 3)
        ``u_body = T12 @ u_field``.
    """
    a = np.asarray(attitude, dtype=float)
    phi, theta, psi = a[..., 0], a[..., 1], a[..., 2]
    cf, sf = np.cos(phi), np.sin(phi)
    ct, st = np.cos(theta), np.sin(theta)
    cp, sp = np.cos(psi), np.sin(psi)
    m = np.empty(a.shape[:-1] + (3, 3))
    m[..., 0, 0] = ct * cp
    m[..., 0, 1] = sf * st * cp - cf * sp
    m[..., 0, 2] = cf * st * cp + sf * sp
    m[..., 1, 0] = ct * sp
    m[..., 1, 1] = sf * st * sp + cf * cp
    m[..., 1, 2] = cf * st * sp - sf * cp
    m[..., 2, 0] = -st
    m[..., 2, 1] = sf * ct
    m[..., 2, 2] = cf * ct
    return m


def body_axes(attitude: ArrayLike) -> NDArray[np.float64]:
    """Body axes of the disc in the frame its attitude is given in.

    Parameters
    ----------
    attitude : array_like, shape (..., 3), rad
        Euler angles ``(phi, theta, psi)`` of the model.

    Returns
    -------
    ndarray, shape (..., 3, 3)
        Row ``i`` is body axis ``i`` (unit vector). Row 2 is the disc's top normal; row 0 the
        body x axis (the direction the attitude calls "forward").
    """
    return T12(attitude)


def rotation_z(angle: ArrayLike) -> NDArray[np.float64]:
    """Rotation matrix about +z by ``angle`` (rad, counter-clockwise), shape (..., 3, 3)."""
    a = np.asarray(angle, dtype=float)
    c, s = np.cos(a), np.sin(a)
    m = np.zeros(a.shape + (3, 3))
    m[..., 0, 0] = c
    m[..., 0, 1] = -s
    m[..., 1, 0] = s
    m[..., 1, 1] = c
    m[..., 2, 2] = 1.0
    return m


def attitude_from_axes(axes: ArrayLike) -> NDArray[np.float64]:
    """Euler angles ``(phi, theta, psi)`` whose :func:`T12` equals ``axes``.

    Parameters
    ----------
    axes : array_like, shape (..., 3, 3)
        Rotation matrices (rows = body axes), as returned by :func:`body_axes`.

    Returns
    -------
    ndarray, shape (..., 3), rad
        ``theta`` in [-pi/2, pi/2], ``phi`` and ``psi`` in (-pi, pi].
    """
    m = np.asarray(axes, dtype=float)
    theta = -np.arcsin(np.clip(m[..., 2, 0], -1.0, 1.0))
    phi = np.arctan2(m[..., 2, 1], m[..., 2, 2])
    psi = np.arctan2(m[..., 1, 0], m[..., 0, 0])
    return np.stack([phi, theta, psi], axis=-1)


def heading_to_field_attitude(attitude: ArrayLike, yaw: ArrayLike) -> NDArray[np.float64]:
    """Express model attitudes integrated in the heading-aligned frame in the field frame.

    Parameters
    ----------
    attitude : array_like, shape (..., 3), rad
        Euler angles in the frame turned by ``yaw`` about z.
    yaw : array_like, broadcastable to ``attitude[..., 0]``, rad
        Heading of that frame in the field frame, counter-clockwise about +z.

    Returns
    -------
    ndarray, shape (..., 3), rad
        Euler angles (same convention) of the same disc orientation in the field frame.
    """
    # u_body = T12(a_h) Rz(-yaw) u_field, so the field-frame matrix is T12(a_h) Rz(-yaw).
    m = T12(attitude) @ rotation_z(-np.asarray(yaw, dtype=float))
    return attitude_from_axes(m)
