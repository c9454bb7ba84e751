"""Release parameters and the one definition of a release shared by the whole toolkit."""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np
from numpy.typing import NDArray

from .frames import T12, heading_to_field_attitude

#: Release height of the study, m.
DEFAULT_RELEASE_HEIGHT = 1.5


def _check_finite(owner: str, **values) -> None:
    for name, value in values.items():
        if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
            raise ValueError(f"{owner}.{name} must be a number, got {value!r}")
        if not math.isfinite(value):
            raise ValueError(f"{owner}.{name} must be finite, got {value!r}")


@dataclass(frozen=True)
class ReleaseParameters:
    """The release of a throw, in the study's Table 1 definitions (SI units, radians).

    Parameters
    ----------
    speed : float
        Release speed, m/s (> 0).
    spin : float
        Spin rate magnitude, rad/s (> 0).
    pitch : float
        Launch angle of the velocity above the horizontal, rad.
    roll : float
        Roll angle, rad: hyzer (+) / anhyzer (-) for a right-handed backhand (the disc's left
        edge, seen from behind, down for +).
    nose : float
        Nose angle of the disc relative to the velocity, rad (+ nose up).
    yaw : float
        Initial heading of the velocity in the field frame, rad, counter-clockwise about +z.
    release_height : float
        Height of the disc centre at release, m.
    spin_direction : int
        +1: clockwise seen from above (right-handed backhand, left-handed forehand; the
        study's throws); -1: counter-clockwise. Sets the sign of the gyroscopic roll rate.
    release_position : tuple of float
        (x, y) of the release point in the field frame, m.
    """

    speed: float
    spin: float
    pitch: float = 0.0
    roll: float = 0.0
    nose: float = 0.0
    yaw: float = 0.0
    release_height: float = DEFAULT_RELEASE_HEIGHT
    spin_direction: int = 1
    release_position: tuple[float, float] = field(default=(0.0, 0.0))

    def __post_init__(self) -> None:
        _check_finite("ReleaseParameters", speed=self.speed, spin=self.spin, pitch=self.pitch,
                      roll=self.roll, nose=self.nose, yaw=self.yaw,
                      release_height=self.release_height)
        if self.speed <= 0:
            raise ValueError(f"ReleaseParameters.speed must be > 0 m/s, got {self.speed}")
        if self.spin <= 0:
            raise ValueError(f"ReleaseParameters.spin must be > 0 rad/s (a magnitude), got {self.spin}")
        if abs(self.pitch) >= math.pi / 2:
            raise ValueError(f"ReleaseParameters.pitch must lie in (-90, 90) degrees, got "
                             f"{math.degrees(self.pitch):.1f}")
        if abs(self.roll) >= math.pi / 2 or abs(self.nose) >= math.pi / 2:
            raise ValueError("ReleaseParameters.roll and .nose must lie in (-90, 90) degrees")
        if self.release_height <= 0:
            raise ValueError(f"ReleaseParameters.release_height must be > 0 m, got {self.release_height}")
        if self.spin_direction not in (1, -1):
            raise ValueError(f"ReleaseParameters.spin_direction must be +1 or -1, got {self.spin_direction!r}")
        if len(self.release_position) != 2:
            raise ValueError("ReleaseParameters.release_position must be (x, y)")
        object.__setattr__(self, "release_position",
                           (float(self.release_position[0]), float(self.release_position[1])))

    @classmethod
    def from_degrees(cls, speed: float, spin: float, pitch: float = 0.0, roll: float = 0.0,
                     nose: float = 0.0, yaw: float = 0.0,
                     release_height: float = DEFAULT_RELEASE_HEIGHT, **kwargs) -> "ReleaseParameters":
        """Release with angles in degrees (speed m/s, spin rad/s, height m)."""
        return cls(speed=float(speed), spin=float(spin), pitch=math.radians(pitch),
                   roll=math.radians(roll), nose=math.radians(nose), yaw=math.radians(yaw),
                   release_height=float(release_height), **kwargs)

    def degrees(self) -> dict[str, float]:
        """The parameters with angles in degrees, keys as in :meth:`from_degrees`."""
        return {"speed": self.speed, "spin": self.spin, "pitch": math.degrees(self.pitch),
                "roll": math.degrees(self.roll), "nose": math.degrees(self.nose),
                "yaw": math.degrees(self.yaw), "release_height": self.release_height}

    def replace(self, **changes) -> "ReleaseParameters":
        """A copy with some fields changed."""
        return replace(self, **changes)


def release_attitude_heading(roll: float, nose: float, pitch: float) -> NDArray[np.float64]:
    """Model Euler angles at release in the heading-aligned frame (the study's definition).

    ``(roll, nose, 0) + T12(roll, nose, 0) @ (0, pitch, 0)``: the launch angle is added to the
    disc's attitude through the transformation of the rolled, nosed disc.

    Parameters
    ----------
    roll, nose, pitch : float or ndarray, rad

    Returns
    -------
    ndarray, shape (..., 3), rad
    """
    roll, nose, pitch = np.broadcast_arrays(np.asarray(roll, float), np.asarray(nose, float),
                                            np.asarray(pitch, float))
    base = np.stack([roll, nose, np.zeros_like(roll)], axis=-1)
    lift = T12(base) @ np.stack([np.zeros_like(pitch), pitch, np.zeros_like(pitch)], axis=-1)[..., None]
    return base + lift[..., 0]


def release_attitude(release: ReleaseParameters) -> NDArray[np.float64]:
    """Model Euler angles ``(phi, theta, psi)`` of the disc at release, in the FIELD frame.

    This is the one definition of a release used by the renderer, the estimators and the
    simulator; :func:`simcore.frames.body_axes` turns it into the disc's axes.
    """
    heading = release_attitude_heading(release.roll, release.nose, release.pitch)
    return heading_to_field_attitude(heading, release.yaw)


def release_velocity(release: ReleaseParameters) -> NDArray[np.float64]:
    """Release velocity in the field frame, shape (3,), m/s."""
    c = math.cos(release.pitch)
    return release.speed * np.array([c * math.cos(release.yaw), c * math.sin(release.yaw),
                                     math.sin(release.pitch)])


def initial_state_heading(release: ReleaseParameters) -> NDArray[np.float64]:
    """Model state at release in the heading-aligned frame, shape (9,).

    Position is relative to the release point's ground projection (x = y = 0), so that the
    heading rotation happens about the release point.
    """
    y0 = np.zeros(9)
    y0[2] = release.release_height
    y0[3] = release.speed * math.cos(release.pitch)
    y0[5] = release.speed * math.sin(release.pitch)
    y0[6:9] = release_attitude_heading(release.roll, release.nose, release.pitch)
    return y0
