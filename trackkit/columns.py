"""Column names of every table the toolkit reads or writes, defined once.

The CSV files are the output contract of ``docs/design.md``: ``release.csv`` and a synthetic
session's ``truth.csv`` share :data:`RELEASE_COLUMNS`.
"""

from __future__ import annotations

from simcore.columns import TRAJECTORY_COLUMNS

#: Release parameters in CSV units (degrees, m/s, rad/s), in the order they are written.
RELEASE_PARAMETERS: tuple[str, ...] = (
    "speed_mps",
    "pitch_deg",
    "nose_deg",
    "roll_deg",
    "yaw_deg",
    "spin_radps",
    "spin_frames_per_rev",
)

#: Uncertainty column of a release parameter.
def uncertainty_column(name: str) -> str:
    """Name of the uncertainty column of release parameter ``name`` (``speed_mps_unc``)."""
    return f"{name}_unc"


THROW = "throw"
STATUS = "status"
MESSAGE = "message"

#: ``release.csv``: one row per throw.
RELEASE_COLUMNS: tuple[str, ...] = (
    (THROW,)
    + tuple(c for name in RELEASE_PARAMETERS for c in (name, uncertainty_column(name)))
    + (STATUS, MESSAGE)
)

#: ``paths/<throw>_measured.csv``
MEASURED_PATH_COLUMNS: tuple[str, ...] = ("t", "x", "y")

#: ``paths/<throw>_simulated.csv`` and the true paths of a synthetic session.
SIMULATED_PATH_COLUMNS: tuple[str, ...] = TRAJECTORY_COLUMNS

#: ``comparison.csv``: one row per throw.
COMPARISON_COLUMNS: tuple[str, ...] = (
    THROW,
    "measured_length_m",
    "simulated_length_m",
    "length_error_m",
    "lateral_error_m",
    "path_rms_m",
    "landing_area_m2",
    STATUS,
    MESSAGE,
)
