"""Wind: a log-law atmospheric boundary layer or a uniform wind (the study's Eq. 7)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

#: von Kármán constant.
KAPPA = 0.41
#: Roughness length of a mown field, m (the study's value).
ROUGHNESS_LENGTH = 0.1
#: Height at which the wind speed is given, m.
REFERENCE_HEIGHT = 1.5

PROFILES = ("log", "uniform")


@dataclass(frozen=True)
class Wind:
    """Wind over the field.

    Parameters
    ----------
    speed : float
        Wind speed at ``reference_height``, m/s (>= 0).
    direction : float
        Direction the wind blows *toward*, rad, counter-clockwise from field +x about +z.
    profile : {"log", "uniform"}
        ``"log"``: u(z) = (u*/kappa) ln((z + z0)/z0) with u* set by ``speed`` at the reference
        height; ``"uniform"``: the same speed at every height.
    reference_height, roughness_length : float
        m; the study used 1.5 m and 0.1 m.
    """

    speed: float = 0.0
    direction: float = 0.0
    profile: str = "log"
    reference_height: float = REFERENCE_HEIGHT
    roughness_length: float = ROUGHNESS_LENGTH

    def __post_init__(self) -> None:
        for name in ("speed", "direction", "reference_height", "roughness_length"):
            value = getattr(self, name)
            if not isinstance(value, (int, float, np.floating, np.integer)) or not math.isfinite(value):
                raise ValueError(f"Wind.{name} must be a finite number, got {value!r}")
        if self.speed < 0:
            raise ValueError(f"Wind.speed must be >= 0 m/s, got {self.speed}")
        if self.profile not in PROFILES:
            raise ValueError(f"Wind.profile must be one of {PROFILES}, got {self.profile!r}")
        if self.reference_height <= 0 or self.roughness_length <= 0:
            raise ValueError("Wind.reference_height and Wind.roughness_length must be > 0 m")

    @classmethod
    def from_degrees(cls, speed: float = 0.0, direction: float = 0.0, **kwargs) -> "Wind":
        """Wind with ``direction`` in degrees (toward which it blows, CCW from +x)."""
        return cls(speed=float(speed), direction=math.radians(float(direction)), **kwargs)

    @property
    def direction_deg(self) -> float:
        """Direction the wind blows toward, degrees."""
        return math.degrees(self.direction)

    @property
    def profile_code(self) -> int:
        """0 for uniform, 1 for the log law (used by the compiled right-hand side)."""
        return 1 if self.profile == "log" else 0

    def rotated(self, angle: float) -> "Wind":
        """The same wind with its direction turned by ``angle`` rad about +z."""
        return Wind(self.speed, self.direction + angle, self.profile,
                    self.reference_height, self.roughness_length)

    def speed_at(self, z: ArrayLike) -> NDArray[np.float64]:
        """Wind speed at height ``z`` (m, clipped at the ground), m/s."""
        z = np.maximum(np.asarray(z, dtype=float), 0.0)
        if self.profile == "uniform":
            return np.full_like(z, self.speed)
        z0 = self.roughness_length
        return self.speed * np.log((z + z0) / z0) / math.log((self.reference_height + z0) / z0)

    def velocity_at(self, z: ArrayLike) -> NDArray[np.float64]:
        """Wind velocity at height ``z``, shape (..., 3), m/s, field frame."""
        s = self.speed_at(z)
        return np.stack([s * math.cos(self.direction), s * math.sin(self.direction),
                         np.zeros_like(s)], axis=-1)
