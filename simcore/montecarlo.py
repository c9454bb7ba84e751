"""Monte Carlo over release-parameter uncertainties: landing points, landing area, sensitivity."""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np
import pandas as pd
import shapely
from numpy.typing import NDArray

from . import model
from .columns import MONTE_CARLO_INPUTS
from .discs import Disc
from .release import ReleaseParameters, initial_state_heading, release_attitude_heading
from .simulate import Integration, _run_batch, parameter_vector, simulate
from .wind import Wind


@dataclass(frozen=True)
class Uncertainty:
    """Half-widths of uniform intervals around the nominal release (SI units, radians).

    The defaults are the study's measurement intervals: speed ±0.6 m/s, spin ±2 rad/s,
    pitch, nose and yaw ±2°, roll ±5°, wind speed ±1 m/s, wind direction ±2°.
    """

    speed: float = 0.6
    spin: float = 2.0
    pitch: float = math.radians(2.0)
    roll: float = math.radians(5.0)
    nose: float = math.radians(2.0)
    yaw: float = math.radians(2.0)
    wind_speed: float = 1.0
    wind_direction: float = math.radians(2.0)

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if not isinstance(value, (int, float)) or not math.isfinite(value) or value < 0:
                raise ValueError(f"Uncertainty.{f.name} must be a finite number >= 0, got {value!r}")

    @classmethod
    def from_degrees(cls, **kwargs: float) -> "Uncertainty":
        """Uncertainty with pitch, roll, nose, yaw and wind_direction given in degrees."""
        angles = {"pitch", "roll", "nose", "yaw", "wind_direction"}
        unknown = set(kwargs) - {f.name for f in fields(cls)}
        if unknown:
            raise ValueError(f"unknown uncertainty field(s): {', '.join(sorted(unknown))}")
        return cls(**{k: math.radians(v) if k in angles else float(v) for k, v in kwargs.items()})

    def as_array(self) -> NDArray[np.float64]:
        """Half-widths in the order of :data:`simcore.columns.MONTE_CARLO_INPUTS`."""
        return np.array([getattr(self, name) for name in MONTE_CARLO_INPUTS])


@dataclass(frozen=True, eq=False)
class MonteCarloResult:
    """Landing spread of a throw under uncertain release parameters.

    Attributes
    ----------
    inputs : ndarray, shape (N, 8)
        Sampled inputs, columns :data:`MONTE_CARLO_INPUTS` (m/s, rad/s, rad, m/s, rad).
    landing : ndarray, shape (N, 2)
        Landing points, field frame, m.
    flight_time : ndarray, shape (N,)
    landed : ndarray of bool, shape (N,)
    nominal_landing : ndarray, shape (2,)
        Landing of the nominal throw, m.
    area : shapely.Polygon
        Concave hull of the landing points (as the study's alpha shapes).
    sensitivity : dict
        Landing displacement (m) that each input causes across its half-interval, from a
        linear fit of the landing points to the normalised inputs.
    """

    inputs: NDArray
    landing: NDArray
    flight_time: NDArray
    landed: NDArray
    nominal_landing: NDArray
    area: object
    sensitivity: dict

    @property
    def area_m2(self) -> float:
        """Area of the landing region, m^2."""
        return float(self.area.area)

    @property
    def most_influential(self) -> str:
        """The input that moves the landing point most."""
        return max(self.sensitivity, key=self.sensitivity.get)

    @property
    def spread(self) -> dict[str, float]:
        """Standard deviations of the landing x and y and the mean distance from the nominal, m."""
        ok = self.landing[self.landed]
        return {"std_x": float(np.std(ok[:, 0])), "std_y": float(np.std(ok[:, 1])),
                "mean_offset": float(np.mean(np.hypot(*(ok - self.nominal_landing).T)))}

    def samples_frame(self) -> pd.DataFrame:
        """One row per sample: the inputs, the landing point, the flight time."""
        frame = pd.DataFrame(self.inputs, columns=list(MONTE_CARLO_INPUTS))
        frame["landing_x"] = self.landing[:, 0]
        frame["landing_y"] = self.landing[:, 1]
        frame["flight_time"] = self.flight_time
        frame["landed"] = self.landed
        return frame


def sample_inputs(release: ReleaseParameters, wind: Wind, uncertainty: Uncertainty, samples: int,
                  rng: np.random.Generator) -> NDArray[np.float64]:
    """Uniform samples around the nominal inputs, shape (samples, 8); speed, spin, wind kept valid."""
    nominal = np.array([release.speed, release.spin, release.pitch, release.roll, release.nose,
                        release.yaw, wind.speed, wind.direction])
    half = uncertainty.as_array()
    draws = nominal + rng.uniform(-1.0, 1.0, size=(samples, nominal.size)) * half
    draws[:, 0] = np.maximum(draws[:, 0], 0.1)
    draws[:, 1] = np.maximum(draws[:, 1], 0.1)
    draws[:, 6] = np.maximum(draws[:, 6], 0.0)
    return draws


def landing_area(points: NDArray, ratio: float = 0.3):
    """Concave hull of landing points (shapely), the analogue of the study's alpha shapes.

    Parameters
    ----------
    points : ndarray, shape (N, 2), m
    ratio : float
        0 gives the most concave hull, 1 the convex hull.
    """
    points = np.asarray(points, dtype=float)
    if points.ndim != 2 or points.shape[1] != 2:
        raise ValueError(f"points must have shape (N, 2), got {points.shape}")
    return shapely.concave_hull(shapely.MultiPoint(points), ratio=ratio)


def monte_carlo(disc: Disc, release: ReleaseParameters, wind: Wind | None = None, *,
                uncertainty: Uncertainty = Uncertainty(), samples: int = 1000,
                rng: np.random.Generator | int | None = 0, hull_ratio: float = 0.3,
                integration: Integration = Integration()) -> MonteCarloResult:
    """Sample the release within its uncertainty and simulate every sample in one batch.

    Parameters
    ----------
    disc, release, wind
        The nominal throw.
    uncertainty : Uncertainty
        Half-widths of the uniform intervals.
    samples : int
        Number of throws (>= 3).
    rng : numpy.random.Generator or int or None
        Random generator or seed.

    Returns
    -------
    MonteCarloResult
    """
    wind = wind or Wind()
    if not isinstance(samples, (int, np.integer)) or samples < 3:
        raise ValueError(f"samples must be an integer >= 3, got {samples!r}")
    rng = np.random.default_rng(rng)
    draws = sample_inputs(release, wind, uncertainty, int(samples), rng)
    n = draws.shape[0]
    speed, spin, pitch, roll, nose, yaw, wind_speed, wind_dir = draws.T

    # Initial states and parameters vectorised over the batch (the same formulas as a single run).
    base = initial_state_heading(release)
    y0s = np.tile(base, (n, 1))
    y0s[:, 3] = speed * np.cos(pitch)
    y0s[:, 5] = speed * np.sin(pitch)
    y0s[:, 6:9] = release_attitude_heading(roll, nose, pitch)
    ps = np.tile(parameter_vector(disc, release, wind, integration), (n, 1))
    ps[:, model.P_OMEGA] = spin
    ps[:, model.P_WIND_SPEED] = wind_speed
    ps[:, model.P_WIND_COS] = np.cos(wind_dir - yaw)
    ps[:, model.P_WIND_SIN] = np.sin(wind_dir - yaw)
    origins = np.tile(np.asarray(release.release_position), (n, 1))
    batch = _run_batch(disc, y0s, ps, yaw, origins, integration)

    nominal = simulate(disc, release, wind, output_dt=None, integration=integration).landing_point
    ok = batch.landed
    half = uncertainty.as_array()
    varied = half > 0
    normalised = (draws - np.array([release.speed, release.spin, release.pitch, release.roll,
                                    release.nose, release.yaw, wind.speed, wind.direction]))
    normalised = normalised[:, varied] / half[varied]
    design = np.column_stack([np.ones(ok.sum()), normalised[ok]])
    coef, *_ = np.linalg.lstsq(design, batch.landing[ok], rcond=None)
    effects = np.hypot(coef[1:, 0], coef[1:, 1])
    names = [name for name, v in zip(MONTE_CARLO_INPUTS, varied) if v]
    sensitivity = {name: float(e) for name, e in zip(names, effects)}
    area = landing_area(batch.landing[ok], hull_ratio) if ok.sum() >= 3 else shapely.Polygon()
    return MonteCarloResult(inputs=draws, landing=batch.landing, flight_time=batch.flight_time,
                            landed=ok, nominal_landing=nominal, area=area, sensitivity=sensitivity)
