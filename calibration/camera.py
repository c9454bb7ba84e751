"""Pinhole camera with lens distortion and a pose in the field frame.

The field frame: origin on the ground below the release point, x along the throw direction,
z up, y = z x x. A camera maps a field point ``X`` to camera coordinates with the OpenCV
convention ``X_cam = R(rvec) @ X + tvec`` (camera x right, y down, z forward), then applies
the lens model (``standard``: OpenCV's Brown-Conrady ``k1 k2 p1 p2 [k3 ...]``; ``fisheye``:
OpenCV's equidistant ``k1 k2 k3 k4``) and the intrinsic matrix ``K``.
"""

from __future__ import annotations

import dataclasses
import logging
from dataclasses import dataclass, field
from typing import Any

import cv2
import numpy as np

logger = logging.getLogger(__name__)

ROLES = ("back", "side", "ground", "drone")
STANDARD_DIST_LENGTHS = (4, 5, 8, 12, 14)
# Iterative undistortion: OpenCV's default (5 fixed iterations) leaves visible errors towards
# the corners of strongly distorted images; iterate to convergence instead.
_UNDISTORT_CRITERIA = (cv2.TERM_CRITERIA_COUNT + cv2.TERM_CRITERIA_EPS, 200, 1e-10)


def _readonly(array: np.ndarray) -> np.ndarray:
    array = np.array(array, dtype=np.float64)
    array.setflags(write=False)
    return array


def _as_points(points: Any, dim: int, argument: str) -> np.ndarray:
    array = np.asarray(points, dtype=np.float64)
    if array.ndim == 1 and array.shape[0] == dim:
        array = array[None, :]
    if array.ndim != 2 or array.shape[1] != dim:
        raise ValueError(f"{argument}: expected an array of shape (N, {dim}), got shape {array.shape}")
    return array


def rotation_matrix(rvec: Any) -> np.ndarray:
    """Rotation matrix of a Rodrigues vector.

    Parameters
    ----------
    rvec : array_like, shape (3,), rad (axis * angle)

    Returns
    -------
    ndarray, shape (3, 3)
    """
    matrix, _ = cv2.Rodrigues(np.asarray(rvec, dtype=np.float64).reshape(3, 1))
    return matrix


def rodrigues(matrix: Any) -> np.ndarray:
    """Rodrigues vector, shape (3,), of a rotation matrix, shape (3, 3)."""
    vector, _ = cv2.Rodrigues(np.asarray(matrix, dtype=np.float64).reshape(3, 3))
    return vector.ravel()


@dataclass(frozen=True, eq=False)
class Camera:
    """A calibrated camera: intrinsics, lens distortion, image size and pose in the field frame.

    Parameters
    ----------
    name : str
        Camera name, unique in a session (``"side"``, ``"drone"``, ...).
    role : str
        One of ``back``, ``side``, ``ground``, ``drone``.
    size : (int, int)
        Image (width, height) in pixels.
    K : array_like, shape (3, 3)
        Intrinsic matrix, pixels.
    dist : array_like, shape (D,)
        Distortion coefficients: 4, 5, 8, 12 or 14 for the standard model, exactly 4 for fisheye.
    fisheye : bool
        True for OpenCV's fisheye (equidistant) model.
    rvec, tvec : array_like, shape (3,)
        Pose: ``X_cam = R(rvec) @ X_field + tvec``; rvec in rad (Rodrigues), tvec in m.
    model : str
        Free text: camera make/model and mode (used to decide whether intrinsics can be reused).
    """

    name: str
    role: str
    size: tuple[int, int]
    K: np.ndarray
    dist: np.ndarray = field(default_factory=lambda: np.zeros(5))
    fisheye: bool = False
    rvec: np.ndarray = field(default_factory=lambda: np.zeros(3))
    tvec: np.ndarray = field(default_factory=lambda: np.zeros(3))
    model: str = ""

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise ValueError(f"Camera name: expected a non-empty string, got {self.name!r}")
        if self.role not in ROLES:
            raise ValueError(f"Camera {self.name!r} role: expected one of {ROLES}, got {self.role!r}")
        size = tuple(int(v) for v in np.asarray(self.size).ravel())
        if len(size) != 2 or min(size) <= 0:
            raise ValueError(f"Camera {self.name!r} size: expected (width, height) > 0, got {self.size!r}")
        K = np.asarray(self.K, dtype=np.float64)
        if K.shape != (3, 3):
            raise ValueError(f"Camera {self.name!r} K: expected shape (3, 3), got {K.shape}")
        if not np.all(np.isfinite(K)) or K[0, 0] <= 0 or K[1, 1] <= 0 or K[2, 2] != 1.0:
            raise ValueError(f"Camera {self.name!r} K: expected finite fx, fy > 0 and K[2, 2] == 1, got {K.tolist()}")
        dist = np.asarray(self.dist, dtype=np.float64).ravel()
        fisheye = bool(self.fisheye)
        if fisheye and dist.size != 4:
            raise ValueError(f"Camera {self.name!r} dist: the fisheye model needs exactly 4 coefficients, got {dist.size}")
        if not fisheye and dist.size not in STANDARD_DIST_LENGTHS:
            raise ValueError(
                f"Camera {self.name!r} dist: the standard model needs {STANDARD_DIST_LENGTHS} coefficients, got {dist.size}"
            )
        rvec = np.asarray(self.rvec, dtype=np.float64).ravel()
        tvec = np.asarray(self.tvec, dtype=np.float64).ravel()
        for label, value in (("dist", dist), ("rvec", rvec), ("tvec", tvec)):
            if not np.all(np.isfinite(value)):
                raise ValueError(f"Camera {self.name!r} {label}: values must be finite, got {value.tolist()}")
        if rvec.size != 3 or tvec.size != 3:
            raise ValueError(f"Camera {self.name!r} rvec/tvec: expected 3 values each, got {rvec.size} and {tvec.size}")
        object.__setattr__(self, "size", size)
        object.__setattr__(self, "K", _readonly(K))
        object.__setattr__(self, "dist", _readonly(dist))
        object.__setattr__(self, "fisheye", fisheye)
        object.__setattr__(self, "rvec", _readonly(rvec))
        object.__setattr__(self, "tvec", _readonly(tvec))
        object.__setattr__(self, "_R", _readonly(rotation_matrix(rvec)))

    # ------------------------------------------------------------------ construction
    @classmethod
    def look_at(
        cls,
        name: str,
        role: str,
        size: tuple[int, int],
        K: Any,
        dist: Any,
        fisheye: bool,
        position: Any,
        target: Any,
        up: Any = (0.0, 0.0, 1.0),
        model: str = "",
    ) -> "Camera":
        """Camera at ``position`` (field, m) looking at ``target`` with image "up" towards ``up``.

        Raises
        ------
        ValueError
            If ``target == position`` or the viewing direction is parallel to ``up``
            (e.g. a drone looking straight down needs ``up=(1, 0, 0)`` or similar).
        """
        position = np.asarray(position, dtype=np.float64).reshape(3)
        forward = np.asarray(target, dtype=np.float64).reshape(3) - position
        norm = np.linalg.norm(forward)
        if norm < 1e-12:
            raise ValueError(f"Camera.look_at {name!r}: target equals position {position.tolist()}")
        forward /= norm
        right = np.cross(forward, np.asarray(up, dtype=np.float64).reshape(3))
        if np.linalg.norm(right) < 1e-9:
            raise ValueError(f"Camera.look_at {name!r}: up {tuple(up)} is parallel to the viewing direction; pass another up")
        right /= np.linalg.norm(right)
        down = np.cross(forward, right)
        R = np.stack([right, down, forward])
        return cls(
            name=name, role=role, size=size, K=K, dist=dist, fisheye=fisheye,
            rvec=rodrigues(R), tvec=-R @ position, model=model,
        )

    def with_pose(self, rvec: Any, tvec: Any) -> "Camera":
        """Copy with another pose (rvec rad, tvec m)."""
        return dataclasses.replace(self, rvec=np.asarray(rvec, float), tvec=np.asarray(tvec, float))

    def with_intrinsics(self, K: Any, dist: Any, fisheye: bool | None = None, size: Any = None) -> "Camera":
        """Copy with other intrinsics (pose kept)."""
        return dataclasses.replace(
            self, K=np.asarray(K, float), dist=np.asarray(dist, float),
            fisheye=self.fisheye if fisheye is None else fisheye, size=self.size if size is None else size,
        )

    def replace(self, **changes: Any) -> "Camera":
        """Copy with fields replaced (``dataclasses.replace``)."""
        return dataclasses.replace(self, **changes)

    # ------------------------------------------------------------------ geometry
    @property
    def R(self) -> np.ndarray:
        """(3, 3) rotation field -> camera."""
        return self._R  # type: ignore[attr-defined]

    @property
    def center(self) -> np.ndarray:
        """(3,) camera centre in the field frame, m."""
        return -self.R.T @ self.tvec

    @property
    def width(self) -> int:
        return self.size[0]

    @property
    def height(self) -> int:
        return self.size[1]

    @property
    def lens(self) -> str:
        """``"fisheye"`` or ``"standard"``."""
        return "fisheye" if self.fisheye else "standard"

    @property
    def projection_matrix(self) -> np.ndarray:
        """(3, 4) ``K [R | t]`` of the ideal (undistorted) pinhole."""
        return self.K @ np.hstack([self.R, self.tvec[:, None]])

    def to_camera(self, points: Any) -> np.ndarray:
        """Field points (N, 3) m -> camera-frame points (N, 3) m."""
        points = _as_points(points, 3, "points")
        return points @ self.R.T + self.tvec

    def distort_normalized(self, normalized: Any) -> np.ndarray:
        """Ideal normalized image coordinates (N, 2) -> distorted pixels (N, 2)."""
        normalized = _as_points(normalized, 2, "normalized")
        if normalized.shape[0] == 0:
            return np.zeros((0, 2))
        obj = np.hstack([normalized, np.ones((normalized.shape[0], 1))]).reshape(-1, 1, 3)
        zero = np.zeros(3)
        if self.fisheye:
            out, _ = cv2.fisheye.projectPoints(obj, zero, zero, self.K, self.dist)
        else:
            out, _ = cv2.projectPoints(obj, zero, zero, self.K, self.dist)
        return out.reshape(-1, 2)

    def project(self, points: Any) -> np.ndarray:
        """Project field points to pixels, distortion applied.

        Parameters
        ----------
        points : array_like, shape (N, 3), field frame, m

        Returns
        -------
        ndarray, shape (N, 2), pixels
            NaN for points on or behind the camera plane (z_cam <= 0).
        """
        cam = self.to_camera(points)
        z = cam[:, 2]
        front = z > 1e-12
        out = np.full((cam.shape[0], 2), np.nan)
        if np.any(front):
            out[front] = self.distort_normalized(cam[front, :2] / z[front, None])
        return out

    def normalized(self, pixels: Any) -> np.ndarray:
        """Distorted pixels (N, 2) -> ideal normalized coordinates (N, 2) (x/z, y/z in the camera)."""
        pixels = _as_points(pixels, 2, "pixels")
        if pixels.shape[0] == 0:
            return np.zeros((0, 2))
        src = pixels.reshape(-1, 1, 2)
        if self.fisheye:
            out = cv2.fisheye.undistortPoints(src, self.K, self.dist, criteria=_UNDISTORT_CRITERIA)
        else:
            out = cv2.undistortPoints(src, self.K, self.dist, criteria=_UNDISTORT_CRITERIA)
        return out.reshape(-1, 2)

    def undistort_pixels(self, pixels: Any) -> np.ndarray:
        """Distorted pixels (N, 2) -> ideal (undistorted) pixels (N, 2) with the same K."""
        normalized = self.normalized(pixels)
        return normalized @ self.K[:2, :2].T + self.K[:2, 2]

    def rays(self, pixels: Any) -> tuple[np.ndarray, np.ndarray]:
        """Back-project pixels to rays in the field frame.

        Parameters
        ----------
        pixels : array_like, shape (N, 2), distorted pixels

        Returns
        -------
        origin : ndarray, shape (3,), m, the camera centre
        directions : ndarray, shape (N, 3), unit vectors, field frame
        """
        normalized = self.normalized(pixels)
        directions = np.hstack([normalized, np.ones((normalized.shape[0], 1))]) @ self.R
        directions /= np.linalg.norm(directions, axis=1, keepdims=True)
        return self.center, directions

    def intersect_plane(self, pixels: Any, point: Any, normal: Any) -> np.ndarray:
        """Intersect the rays of pixels with a plane.

        Parameters
        ----------
        pixels : array_like, shape (N, 2), distorted pixels
        point : array_like, shape (3,), a point of the plane, field m
        normal : array_like, shape (3,), the plane normal, field frame

        Returns
        -------
        ndarray, shape (N, 3), field m; NaN where the ray is parallel to the plane or the
        intersection lies behind the camera.
        """
        point = np.asarray(point, dtype=np.float64).reshape(3)
        normal = np.asarray(normal, dtype=np.float64).reshape(3)
        if np.linalg.norm(normal) < 1e-12:
            raise ValueError("intersect_plane normal: must be a non-zero vector")
        origin, directions = self.rays(pixels)
        denom = directions @ normal
        with np.errstate(divide="ignore", invalid="ignore"):
            s = ((point - origin) @ normal) / denom
        valid = (np.abs(denom) > 1e-12) & (s > 0)
        out = origin + s[:, None] * directions
        out[~valid] = np.nan
        return out

    def reprojection_errors(self, points: Any, pixels: Any) -> np.ndarray:
        """Per-point reprojection error, shape (N,), pixels, of field points (N, 3) observed at pixels (N, 2)."""
        pixels = _as_points(pixels, 2, "pixels")
        projected = self.project(points)
        if projected.shape != pixels.shape:
            raise ValueError(f"points and pixels: {projected.shape[0]} points but {pixels.shape[0]} pixels")
        return np.linalg.norm(projected - pixels, axis=1)

    def in_image(self, pixels: Any, margin: float = 0.0) -> np.ndarray:
        """Boolean mask (N,) of pixels inside the image (with ``margin`` pixels kept clear)."""
        pixels = _as_points(pixels, 2, "pixels")
        w, h = self.size
        with np.errstate(invalid="ignore"):
            return (
                (pixels[:, 0] >= -0.5 + margin) & (pixels[:, 0] <= w - 0.5 - margin)
                & (pixels[:, 1] >= -0.5 + margin) & (pixels[:, 1] <= h - 0.5 - margin)
            )

    def __repr__(self) -> str:
        c = self.center
        return (
            f"Camera(name={self.name!r}, role={self.role!r}, size={self.size}, lens={self.lens}, "
            f"fx={self.K[0, 0]:.1f}, fy={self.K[1, 1]:.1f}, cx={self.K[0, 2]:.1f}, cy={self.K[1, 2]:.1f}, "
            f"center=({c[0]:.3f}, {c[1]:.3f}, {c[2]:.3f}))"
        )
