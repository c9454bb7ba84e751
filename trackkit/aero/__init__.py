"""trackkit.aero: a disc's lift, drag and pitching-moment table from its mesh, with OpenFOAM.

The study's CFD step as a pipeline: case generation (:func:`write_case`: one OpenFOAM case per
angle of attack), running (:func:`run_sweeps`: resumable, locally or through Dask) and
collecting (:func:`collect`: a disc file that :func:`simcore.load_disc` reads).

>>> from trackkit import aero
>>> sweep = aero.write_case("disc.stl", "runs/disc", preset="coarse", alphas=[-10, 0, 10, 20, 30])
>>> results = aero.run_sweeps(sweep, workers=1)            # doctest: +SKIP
>>> aero.collect(sweep, "disc.yaml", fill="cd1")           # doctest: +SKIP

See ``docs/aero.md``.
"""

from .case import DEFAULT_ALPHAS, PreparedDisc, SweepCase, angle_dirname, load_sweep, prepare_disc, write_case
from .collect import Collected, collect, merge_table
from .presets import PRESETS, Preset, get_preset
from .results import AngleResult, analyse_case, read_coefficients, read_residuals, write_report
from .run import RunSettings, foam_environment, openfoam_missing, run_angle, run_sweeps, sweep_results

__all__ = [
    "DEFAULT_ALPHAS", "PRESETS", "AngleResult", "Collected", "Preset", "PreparedDisc", "RunSettings",
    "SweepCase", "analyse_case", "angle_dirname", "collect", "foam_environment",
    "get_preset", "load_sweep", "merge_table", "openfoam_missing", "prepare_disc",
    "read_coefficients", "read_residuals", "run_angle", "run_sweeps", "sweep_results",
    "write_case", "write_report",
]
