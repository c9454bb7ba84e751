"""Comparison of a measured flight path with a simulated one (top view, field frame).

Both paths are in the field frame (x downrange, y left, z up; metres) and only their ground
projection ``(x, y)`` is compared. The simulated path starts at release (its first point is the
release point); the measured path (from the drone) runs on its own clock, which
``release_time_measured`` aligns with the simulation's.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["PathComparison", "compare_paths", "path_length", "heading"]


@dataclass(frozen=True)
class PathComparison:
    """Measured against simulated path of one throw.

    Attributes
    ----------
    measured_length : float
        Distance from the release point (the simulated path's first point) to the measured
        landing point (the last valid measured point), m.
    simulated_length : float
        Distance from the release point to the simulated landing point (its last point), m.
    length_error : float
        ``simulated_length - measured_length``, m.
    lateral_error : float
        Signed distance of the simulated landing point from the line through the release point
        and the measured landing point, m; positive to the left of that line (``+z`` up).
        NaN if the measured landing point is the release point.
    path_rms : float
        RMS of the distances between the measured points and the simulated path at the same
        times since release, over the times both paths cover, m; NaN without overlap.
    landing_distance : float
        Distance between the measured and the simulated landing points, m.
    n_points : int
        Number of measured points in ``path_rms``.
    measured_landing, simulated_landing : tuple of 2 float
        The landing points ``(x, y)``, m, field frame.
    """

    measured_length: float
    simulated_length: float
    length_error: float
    lateral_error: float
    path_rms: float
    landing_distance: float
    n_points: int
    measured_landing: tuple[float, float]
    simulated_landing: tuple[float, float]

    def to_dict(self) -> dict[str, float]:
        """The comparison in ``comparison.csv`` column names (``measured_length_m``, ...)."""
        return {
            "measured_length_m": self.measured_length,
            "simulated_length_m": self.simulated_length,
            "length_error_m": self.length_error,
            "lateral_error_m": self.lateral_error,
            "path_rms_m": self.path_rms,
        }


def _times(values, name: str) -> np.ndarray:
    array = np.asarray(values, dtype=float)
    if array.ndim != 1:
        raise ValueError(f"{name}: expected shape (N,) of seconds, got shape {array.shape}")
    return array


def _points(values, name: str) -> np.ndarray:
    array = np.asarray(values, dtype=float)
    if array.ndim != 2 or array.shape[1] not in (2, 3):
        raise ValueError(f"{name}: expected shape (N, 2) or (N, 3) of field metres, got shape {array.shape}")
    return array[:, :2]


def _valid_rows(xy: np.ndarray, t: np.ndarray | None = None) -> np.ndarray:
    valid = np.all(np.isfinite(xy), axis=1)
    if t is not None:
        valid &= np.isfinite(t)
    return valid


def _check_increasing(t: np.ndarray, name: str) -> None:
    steps = np.diff(t)
    if np.any(steps <= 0.0):
        row = int(np.argmax(steps <= 0.0)) + 1
        raise ValueError(f"{name}: times must increase strictly; row {row} ({t[row]!r}) does not")


def _cross(a: np.ndarray, b: np.ndarray) -> float:
    return float(a[0] * b[1] - a[1] * b[0])


def compare_paths(
    measured_t,
    measured_xy,
    simulated_t,
    simulated_xy,
    *,
    release_time_measured: float = 0.0,
) -> PathComparison:
    """Compare a measured flight path with a simulated one.

    Parameters
    ----------
    measured_t : array_like, shape (N,), s
        Times of the measured points on the measurement's clock.
    measured_xy : array_like, shape (N, 2) or (N, 3), m, field frame
        Measured positions; only ``x, y`` are used. Rows with a NaN (in time or position) are
        ignored (frames where the disc was not seen).
    simulated_t : array_like, shape (M,), s
        Times since release, strictly increasing.
    simulated_xy : array_like, shape (M, 2) or (M, 3), m, field frame
        Simulated positions, finite; the first is the release point, the last the landing point.
    release_time_measured : float, s
        The release instant on the measurement's clock: measured time ``t`` corresponds to
        simulated time ``t - release_time_measured``.

    Returns
    -------
    PathComparison

    Raises
    ------
    ValueError
        On mismatched lengths or shapes, a simulated path that is not finite or whose times do
        not increase, measured times that do not increase, or no valid measured point.
    """
    measured_t = _times(measured_t, "measured_t")
    measured_xy = _points(measured_xy, "measured_xy")
    simulated_t = _times(simulated_t, "simulated_t")
    simulated_xy = _points(simulated_xy, "simulated_xy")
    if len(measured_t) != len(measured_xy):
        raise ValueError(f"measured_t and measured_xy: lengths differ ({len(measured_t)} and {len(measured_xy)})")
    if len(simulated_t) != len(simulated_xy):
        raise ValueError(f"simulated_t and simulated_xy: lengths differ ({len(simulated_t)} and {len(simulated_xy)})")
    if len(simulated_t) == 0:
        raise ValueError("simulated_t: the simulated path is empty")
    if not (np.all(np.isfinite(simulated_t)) and np.all(np.isfinite(simulated_xy))):
        raise ValueError("simulated_t, simulated_xy: the simulated path must be finite")
    _check_increasing(simulated_t, "simulated_t")
    release_time = float(release_time_measured)
    if not np.isfinite(release_time):
        raise ValueError(f"release_time_measured: expected a finite time in s, got {release_time_measured!r}")

    valid = _valid_rows(measured_xy, measured_t)
    if not valid.any():
        raise ValueError("measured_xy: no valid (non-NaN) measured point")
    tau = measured_t[valid] - release_time
    points = measured_xy[valid]
    _check_increasing(tau, "measured_t (valid rows)")

    release = simulated_xy[0]
    measured_landing = points[-1]
    simulated_landing = simulated_xy[-1]
    measured_length = float(np.linalg.norm(measured_landing - release))
    simulated_length = float(np.linalg.norm(simulated_landing - release))
    if measured_length > 0.0:
        direction = (measured_landing - release) / measured_length
        lateral = _cross(direction, simulated_landing - release)
    else:
        lateral = float("nan")

    overlap = (tau >= simulated_t[0]) & (tau <= simulated_t[-1])
    n_points = int(overlap.sum())
    if n_points:
        at = tau[overlap]
        sim_x = np.interp(at, simulated_t, simulated_xy[:, 0])
        sim_y = np.interp(at, simulated_t, simulated_xy[:, 1])
        distance = np.hypot(points[overlap, 0] - sim_x, points[overlap, 1] - sim_y)
        path_rms = float(np.sqrt(np.mean(distance**2)))
    else:
        path_rms = float("nan")

    return PathComparison(
        measured_length=measured_length,
        simulated_length=simulated_length,
        length_error=simulated_length - measured_length,
        lateral_error=lateral,
        path_rms=path_rms,
        landing_distance=float(np.linalg.norm(simulated_landing - measured_landing)),
        n_points=n_points,
        measured_landing=(float(measured_landing[0]), float(measured_landing[1])),
        simulated_landing=(float(simulated_landing[0]), float(simulated_landing[1])),
    )


def path_length(xy) -> float:
    """Arc length of a path, m.

    Parameters
    ----------
    xy : array_like, shape (N, 2) or (N, 3), m
        Points in order; rows containing NaN are skipped (the path joins their neighbours).

    Returns
    -------
    float
        Sum of the segment lengths between consecutive valid points; 0 for fewer than two.
    """
    points = np.asarray(xy, dtype=float)
    if points.ndim != 2 or points.shape[1] not in (2, 3):
        raise ValueError(f"xy: expected shape (N, 2) or (N, 3) of metres, got shape {points.shape}")
    points = points[np.all(np.isfinite(points), axis=1)]
    return float(np.sum(np.linalg.norm(np.diff(points, axis=0), axis=1)))


def heading(xy, t, window: float = 0.3) -> float:
    """Initial heading of a path from straight-line fits over its first points.

    ``x(t)`` and ``y(t)`` are fitted by least squares with straight lines over the valid points
    within ``window`` seconds of the first valid time; the heading is the direction of the fitted
    velocity, so it follows the direction of travel and is robust to noise across the path.
    The fit measures the mean velocity over the window (the velocity near its middle), so the
    window should be short against the path's curvature: a few frames to a few tenths of a
    second for a drone track.

    Parameters
    ----------
    xy : array_like, shape (N, 2) or (N, 3), m, field frame
        Positions; rows with NaN (in time or position) are ignored.
    t : array_like, shape (N,), s
        Times of the positions.
    window : float, s
        Length of the fitted stretch from the first valid time (> 0).

    Returns
    -------
    float
        Heading, rad, in (-pi, pi], counter-clockwise about ``+z`` from ``+x``.

    Raises
    ------
    ValueError
        On mismatched shapes, a non-positive window, fewer than two valid points with distinct
        times within the window, or no motion over the window.
    """
    points = _points(xy, "xy")
    times = _times(t, "t")
    if len(times) != len(points):
        raise ValueError(f"t and xy: lengths differ ({len(times)} and {len(points)})")
    window = float(window)
    if not (np.isfinite(window) and window > 0.0):
        raise ValueError(f"window: expected a positive duration in s, got {window!r}")
    valid = _valid_rows(points, times)
    if not valid.any():
        raise ValueError("xy: no valid (non-NaN) point")
    points, times = points[valid], times[valid]
    start = times.min()
    selected = times <= start + window
    points, times = points[selected], times[selected]
    if np.unique(times).size < 2:
        raise ValueError(f"window: fewer than two points with distinct times within {window} s of the start")
    centred = times - times.mean()
    velocity = centred @ (points - points.mean(axis=0)) / (centred @ centred)
    if not np.any(velocity):
        raise ValueError("xy: the path does not move over the window; heading undefined")
    angle = float(np.arctan2(velocity[1], velocity[0]))
    return np.pi if angle == -np.pi else angle  # arctan2 gives -pi for vy = -0.0
