"""simcore: the flight model of disc golf throws (the study's Eqs. 1-13 and Appendix A).

>>> from simcore import load_disc, ReleaseParameters, Wind, simulate
>>> disc = load_disc("dd2")
>>> release = ReleaseParameters.from_degrees(speed=24.7, spin=138, pitch=15.5, roll=21.8,
...                                          nose=0.0, yaw=-31.6)
>>> traj = simulate(disc, release, Wind.from_degrees(4.8, 0.0))
"""

from . import frames
from .compare import PathComparison, compare_paths, heading, path_length
from .discs import ALIASES, DEFAULT_MASS, LIBRARY, Disc, disc_from_mapping, library, load_disc
from .frames import body_axes
from .geometry import (DiscInertia, DiscProfile, disc_mesh, inertia_from_mesh, inertia_from_profile,
                       profile_polyline, revolve_profile)
from .montecarlo import MonteCarloResult, Uncertainty, monte_carlo
from .release import (
    DEFAULT_RELEASE_HEIGHT,
    ReleaseParameters,
    release_attitude,
    release_attitude_heading,
    release_velocity,
)
from .simulate import (
    BatchResult,
    FlightError,
    Integration,
    Trajectory,
    simulate,
    simulate_batch,
)
from .wind import Wind

__all__ = [
    "ALIASES", "DEFAULT_MASS", "DEFAULT_RELEASE_HEIGHT", "LIBRARY", "BatchResult", "Disc",
    "FlightError", "Integration", "ReleaseParameters", "Trajectory", "Wind", "body_axes",
    "disc_from_mapping", "frames", "library", "load_disc", "release_attitude",
    "release_attitude_heading", "release_velocity", "simulate", "simulate_batch",
    "PathComparison", "compare_paths", "heading", "path_length", "DiscInertia", "DiscProfile",
    "disc_mesh", "inertia_from_mesh", "inertia_from_profile", "profile_polyline",
    "revolve_profile", "MonteCarloResult", "Uncertainty", "monte_carlo",
]
