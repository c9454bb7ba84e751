"""Column names of simcore's tables, defined once (``trackkit.columns`` re-exports them)."""

from __future__ import annotations

#: Columns of :meth:`simcore.Trajectory.to_frame` and of ``paths/<throw>_simulated.csv``.
#: Units: s, m, m/s, rad (field-frame Euler angles of the model's convention), rad, N, N m, rad/s.
TRAJECTORY_COLUMNS: tuple[str, ...] = (
    "t", "x", "y", "z", "vx", "vy", "vz", "phi", "theta", "psi",
    "alpha", "beta", "lift", "drag", "moment", "roll_rate",
)

#: Columns of :meth:`simcore.MonteCarloResult.samples_frame`.
MONTE_CARLO_INPUTS: tuple[str, ...] = (
    "speed", "spin", "pitch", "roll", "nose", "yaw", "wind_speed", "wind_direction",
)
