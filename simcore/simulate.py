"""Simulating throws: one throw to a trajectory record, or a batch to landing points."""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np
import pandas as pd
from numpy.typing import ArrayLike, NDArray

from . import model
from .columns import TRAJECTORY_COLUMNS
from .discs import Disc
from .frames import heading_to_field_attitude, body_axes
from .release import ReleaseParameters, initial_state_heading
from .wind import Wind

#: Air density of the study, kg/m^3.
AIR_DENSITY = 1.225
#: Gravitational acceleration, m/s^2 (the value the reference landing points were computed with).
GRAVITY = 9.81

DEFAULT_RTOL = 1e-7
DEFAULT_ATOL = 1e-9
DEFAULT_MAX_TIME = 30.0
DEFAULT_MAX_STEPS = 20000


@dataclass(frozen=True)
class Integration:
    """Integrator settings: tolerances (scipy's error norm), maximum flight time (s), steps."""

    rtol: float = DEFAULT_RTOL
    atol: float = DEFAULT_ATOL
    max_time: float = DEFAULT_MAX_TIME
    max_steps: int = DEFAULT_MAX_STEPS
    air_density: float = AIR_DENSITY
    gravity: float = GRAVITY

    def __post_init__(self) -> None:
        if not (0 < self.rtol < 1 and 0 < self.atol < 1):
            raise ValueError(f"Integration.rtol and .atol must lie in (0, 1), got {self.rtol}, {self.atol}")
        if not self.max_time > 0 or self.max_steps < 10:
            raise ValueError("Integration.max_time must be > 0 s and max_steps >= 10")


def parameter_vector(disc: Disc, release: ReleaseParameters, wind: Wind,
                     integration: Integration) -> NDArray[np.float64]:
    """The compiled model's parameter vector, with the wind turned into the heading frame."""
    p = np.empty(model.N_PARAMS)
    p[model.P_MASS] = disc.mass
    p[model.P_AREA] = disc.area
    p[model.P_DIAMETER] = disc.diameter
    p[model.P_IXY] = disc.I_xy
    p[model.P_IZ] = disc.I_z
    p[model.P_OMEGA] = release.spin
    p[model.P_SPIN_SIGN] = release.spin_direction
    p[model.P_RHO] = integration.air_density
    p[model.P_G] = integration.gravity
    direction = wind.direction - release.yaw
    p[model.P_WIND_SPEED] = wind.speed
    p[model.P_WIND_COS] = math.cos(direction)
    p[model.P_WIND_SIN] = math.sin(direction)
    p[model.P_WIND_PROFILE] = wind.profile_code
    p[model.P_WIND_ZREF] = wind.reference_height
    p[model.P_WIND_Z0] = wind.roughness_length
    return p


class FlightError(RuntimeError):
    """The integration did not reach the ground (cut at max_time or max_steps)."""


@dataclass(frozen=True, eq=False)
class Trajectory:
    """A simulated flight, in the field frame.

    Attributes
    ----------
    t : ndarray, shape (N,)
        s since release; the last sample is the landing.
    position, velocity : ndarray, shape (N, 3)
        m, m/s, field frame.
    attitude : ndarray, shape (N, 3)
        Model Euler angles (phi, theta, psi) of the disc's orientation in the field frame, rad.
    attitude_heading : ndarray, shape (N, 3)
        The integrated Euler angles in the heading-aligned frame (phi is the roll angle the
        study plots).
    alpha, beta : ndarray, shape (N,)
        Angle of attack and sideslip, rad.
    lift, drag, moment : ndarray, shape (N,)
        N, N, N m.
    roll_rate : ndarray, shape (N,)
        rad/s.
    disc, release, wind : the inputs.
    """

    t: NDArray
    position: NDArray
    velocity: NDArray
    attitude: NDArray
    attitude_heading: NDArray
    alpha: NDArray
    beta: NDArray
    lift: NDArray
    drag: NDArray
    moment: NDArray
    roll_rate: NDArray
    disc: Disc
    release: ReleaseParameters
    wind: Wind
    max_height: float
    _steps: tuple
    _params: NDArray

    @property
    def landing_point(self) -> NDArray[np.float64]:
        """(x, y) of the landing in the field frame, m."""
        return self.position[-1, :2].copy()

    @property
    def flight_time(self) -> float:
        """s from release to landing."""
        return float(self.t[-1])

    @property
    def length(self) -> float:
        """Horizontal distance from the release point to the landing point, m."""
        return float(np.hypot(*(self.position[-1, :2] - self.position[0, :2])))

    @cached_property
    def body_axes(self) -> NDArray[np.float64]:
        """Disc axes in the field frame, shape (N, 3, 3) (rows x, y, z; z the top normal)."""
        return body_axes(self.attitude)

    def sample(self, times: ArrayLike) -> "Trajectory":
        """The trajectory at other times (s since release, clipped to the flight)."""
        times = np.clip(np.asarray(times, dtype=float).ravel(), 0.0, self.flight_time)
        return _record(self._steps, times, self._params, self.disc, self.release, self.wind,
                       self.max_height)

    def to_frame(self) -> pd.DataFrame:
        """Long-format table with :data:`simcore.columns.TRAJECTORY_COLUMNS`."""
        data = np.column_stack([self.t, self.position, self.velocity, self.attitude, self.alpha,
                                self.beta, self.lift, self.drag, self.moment, self.roll_rate])
        return pd.DataFrame(data, columns=list(TRAJECTORY_COLUMNS))

    def summary(self) -> dict[str, float]:
        """Landing point, flight time, maximum height and length (m, s)."""
        x, y = self.landing_point
        return {"landing_x": float(x), "landing_y": float(y), "flight_time": self.flight_time,
                "max_height": float(self.max_height), "length": self.length}


def _to_field(xy_heading: NDArray, release: ReleaseParameters) -> NDArray:
    c, s = math.cos(release.yaw), math.sin(release.yaw)
    x = c * xy_heading[..., 0] - s * xy_heading[..., 1]
    y = s * xy_heading[..., 0] + c * xy_heading[..., 1]
    return np.stack([x, y], axis=-1)


def _record(steps, times, p, disc, release, wind, max_height) -> Trajectory:
    ts, ys, fs = steps
    states = model.sample_steps(ts, ys, fs, times)
    table = disc.table
    aero = model.aero_many(states, p, *table)
    position = states[:, 0:3].copy()
    velocity = states[:, 3:6].copy()
    position[:, :2] = _to_field(position[:, :2], release) + np.asarray(release.release_position)
    velocity[:, :2] = _to_field(velocity[:, :2], release)
    heading = states[:, 6:9].copy()
    return Trajectory(
        t=times, position=position, velocity=velocity,
        attitude=heading_to_field_attitude(heading, release.yaw), attitude_heading=heading,
        alpha=aero[:, 0], beta=aero[:, 1], drag=aero[:, 2], lift=aero[:, 3],
        moment=aero[:, 4], roll_rate=aero[:, 5], disc=disc, release=release, wind=wind,
        max_height=float(max_height), _steps=steps, _params=p,
    )


def _check_inputs(disc, release, wind):
    if not isinstance(disc, Disc):
        raise TypeError(f"disc must be a simcore.Disc (see simcore.load_disc), got {type(disc).__name__}")
    if not isinstance(release, ReleaseParameters):
        raise TypeError(f"release must be a simcore.ReleaseParameters, got {type(release).__name__}")
    if wind is None:
        wind = Wind()
    if not isinstance(wind, Wind):
        raise TypeError(f"wind must be a simcore.Wind or None, got {type(wind).__name__}")
    return wind


def simulate(disc: Disc, release: ReleaseParameters, wind: Wind | None = None, *,
             output_dt: float | None = 0.01, integration: Integration = Integration()) -> Trajectory:
    """Simulate one throw with the study's model until the disc centre reaches the ground.

    Parameters
    ----------
    disc : Disc
    release : ReleaseParameters
    wind : Wind, optional
        Still air by default.
    output_dt : float or None
        Spacing of the returned samples, s (the landing is always the last sample); ``None``
        returns the integrator's own steps.
    integration : Integration

    Returns
    -------
    Trajectory
        In the field frame.

    Raises
    ------
    FlightError
        If the disc did not land within ``integration.max_time``.
    """
    wind = _check_inputs(disc, release, wind)
    p = parameter_vector(disc, release, wind, integration)
    y0 = initial_state_heading(release)
    ts, ys, fs, max_height, status = model.integrate(
        y0, p, *disc.table, integration.rtol, integration.atol, integration.max_time,
        integration.max_steps, True)
    if status != model.LANDED:
        reason = "max_time" if status == model.TIMED_OUT else "max_steps"
        raise FlightError(f"flight did not land before {reason} (t = {ts[-1]:.2f} s, z = {ys[-1, 2]:.2f} m)")
    if output_dt is None:
        times = ts
    else:
        if not output_dt > 0:
            raise ValueError(f"output_dt must be > 0 s or None, got {output_dt}")
        times = np.append(np.arange(0.0, ts[-1], output_dt), ts[-1])
        if times.size > 1 and times[-1] - times[-2] < 1e-9:
            times = times[:-1]
    return _record((ts, ys, fs), times, p, disc, release, wind, max_height)


@dataclass(frozen=True)
class BatchResult:
    """Landing of a batch of throws, field frame.

    Attributes
    ----------
    landing : ndarray, shape (N, 2)
        m.
    flight_time, max_height : ndarray, shape (N,)
        s, m.
    landed : ndarray of bool, shape (N,)
        False where the flight was cut (its values are where it was cut).
    """

    landing: NDArray
    flight_time: NDArray
    max_height: NDArray
    landed: NDArray

    @property
    def length(self) -> NDArray:
        """Horizontal distance from the release point (ground origin) to each landing, m."""
        return np.hypot(self.landing[:, 0], self.landing[:, 1])


def simulate_batch(disc: Disc, releases: list[ReleaseParameters],
                   winds: list[Wind] | Wind | None = None, *,
                   integration: Integration = Integration()) -> BatchResult:
    """Landing points of many throws at once (compiled, parallel over the batch).

    Each throw uses the same integrator as :func:`simulate`, so the landing points agree with
    single runs to rounding.
    """
    n = len(releases)
    if n == 0:
        raise ValueError("releases must hold at least one ReleaseParameters")
    if winds is None or isinstance(winds, Wind):
        winds = [winds or Wind()] * n
    if len(winds) != n:
        raise ValueError(f"winds has {len(winds)} entries but releases has {n}")
    y0s = np.empty((n, model.N_STATE))
    ps = np.empty((n, model.N_PARAMS))
    for k, (release, wind) in enumerate(zip(releases, winds)):
        _check_inputs(disc, release, wind)
        y0s[k] = initial_state_heading(release)
        ps[k] = parameter_vector(disc, release, wind, integration)
    return _run_batch(disc, y0s, ps, np.array([r.yaw for r in releases]),
                      np.array([r.release_position for r in releases]), integration)


def _run_batch(disc, y0s, ps, yaws, origins, integration) -> BatchResult:
    landing, flight_time, max_height, status = model.integrate_batch(
        y0s, ps, *disc.table, integration.rtol, integration.atol, integration.max_time,
        integration.max_steps)
    c, s = np.cos(yaws), np.sin(yaws)
    xy = np.column_stack([c * landing[:, 0] - s * landing[:, 1],
                          s * landing[:, 0] + c * landing[:, 1]]) + origins
    return BatchResult(landing=xy, flight_time=flight_time, max_height=max_height,
                       landed=status == model.LANDED)
