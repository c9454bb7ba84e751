"""Random throws in the ranges of the study's players: release parameters, wind, disc.

Ranges (the issue's, from the study's throws): speed 16-28 m/s, spin 4.5-6 x speed rad/s,
pitch 0-16 deg, hyzer -10..25 deg, nose -3..4 deg, yaw -30..30 deg, wind 0-6 m/s toward any
direction. The hyzer angle becomes the model's roll with the sign of the spin direction: a
right-handed backhand (clockwise spin, ``spin_direction = +1``) has roll = hyzer; a right-handed
forehand or left-handed backhand (counter-clockwise) has roll = -hyzer, so that in every style
positive hyzer tilts the disc's outside edge down.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

import simcore
from trackkit.synthetic.thrower import HANDEDNESS, STYLES

__all__ = ["ThrowSpec", "spin_direction", "sample_throw", "sample_wind", "RANGES"]

#: Sampling ranges: (low, high) in m/s, x speed, degrees.
RANGES: dict[str, tuple[float, float]] = {
    "speed": (16.0, 28.0),
    "spin_per_speed": (4.5, 6.0),
    "pitch": (0.0, 16.0),
    "hyzer": (-10.0, 25.0),
    "nose": (-3.0, 4.0),
    "yaw": (-30.0, 30.0),
    "wind_speed": (0.0, 6.0),
}


def spin_direction(handedness: str, style: str) -> int:
    """+1 (clockwise seen from above) for right backhand and left forehand, else -1."""
    if handedness not in HANDEDNESS:
        raise ValueError(f"handedness: expected one of {HANDEDNESS}, got {handedness!r}")
    if style not in STYLES:
        raise ValueError(f"style: expected one of {STYLES}, got {style!r}")
    return 1 if (handedness == "right") == (style == "backhand") else -1


@dataclass(frozen=True)
class ThrowSpec:
    """One throw of a session: what was thrown, how, in which wind.

    Attributes
    ----------
    release : simcore.ReleaseParameters
    wind : simcore.Wind
        The wind during this throw (the session's measured mean plus a gust).
    disc : str
        Library name of the disc.
    hyzer_deg : float
        Hyzer (+) / anhyzer (-) angle as a player would call it, degrees.
    pull_time : float
        Duration of the pull, s.
    """

    release: simcore.ReleaseParameters
    wind: simcore.Wind
    disc: str
    hyzer_deg: float
    pull_time: float


def sample_wind(rng: np.random.Generator) -> simcore.Wind:
    """A session wind: 0-6 m/s at 1.5 m toward a uniformly random direction (log profile)."""
    return simcore.Wind(speed=float(rng.uniform(*RANGES["wind_speed"])), direction=float(rng.uniform(-math.pi, math.pi)))


def sample_throw(rng: np.random.Generator, *, disc: str, session_wind: simcore.Wind, handedness: str = "right",
                 style: str = "backhand", release_height: float = 1.5) -> ThrowSpec:
    """Draw a throw.

    Parameters
    ----------
    rng : numpy.random.Generator
    disc : str
        Library disc name.
    session_wind : simcore.Wind
        The session's mean wind; the throw's wind varies around it (gusts of +-20 %, +-15 deg).
    handedness, style : str
    release_height : float
        Nominal release height, m; each throw varies by a few cm.
    """
    direction = spin_direction(handedness, style)
    speed = float(rng.uniform(*RANGES["speed"]))
    spin = speed * float(rng.uniform(*RANGES["spin_per_speed"]))
    hyzer = float(rng.uniform(*RANGES["hyzer"]))
    release = simcore.ReleaseParameters.from_degrees(
        speed=speed, spin=spin, pitch=float(rng.uniform(*RANGES["pitch"])), roll=direction * hyzer,
        nose=float(rng.uniform(*RANGES["nose"])), yaw=float(rng.uniform(*RANGES["yaw"])),
        release_height=float(release_height + rng.normal(0.0, 0.04)), spin_direction=direction,
    )
    gust = float(np.clip(rng.normal(1.0, 0.1), 0.8, 1.2))
    wind = simcore.Wind(speed=min(session_wind.speed * gust, RANGES["wind_speed"][1]),
                        direction=float(session_wind.direction + math.radians(rng.uniform(-15, 15))),
                        reference_height=session_wind.reference_height,
                        roughness_length=session_wind.roughness_length, profile=session_wind.profile)
    return ThrowSpec(release=release, wind=wind, disc=disc, hyzer_deg=hyzer, pull_time=float(rng.uniform(0.3, 0.38)))
