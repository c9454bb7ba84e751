"""Reading what an OpenFOAM disc case produced, and judging its convergence.

The coefficient history comes from ``postProcessing/forceCoeffs*/<start time>/coefficient*.dat``
(every restart of a resumed run writes a new start-time folder; later folders win where they
overlap), the residuals from the last ``log.simpleFoam``, y+ from the ``yPlus`` function object
and the cell count from ``log.checkMesh``. :func:`analyse_case` turns them into one
:class:`AngleResult` with a status:

``converged``
    the coefficients' spread over the preset's last ``window`` iterations is within its
    tolerance and every field's final initial residual is below ``max_residual``;
``unconverged``
    the run finished (or stopped) without meeting that; the values are kept but flagged;
``diverged``
    non-finite or absurd coefficients (|C| > 100) or a solver crash after it had started;
``failed``
    a tool failed before any coefficient was written, or OpenFOAM is missing;
``pending``
    nothing has run yet.
"""

from __future__ import annotations

import json
import logging
import math
import re
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from .presets import Preset

logger = logging.getLogger(__name__)

__all__ = ["AngleResult", "read_coefficients", "read_residuals", "analyse_case", "STATUS_FILE",
           "write_report", "DIVERGED_LIMIT"]

STATUS_FILE = "aero_status.json"
#: |C| above which a coefficient history is taken as diverged.
DIVERGED_LIMIT = 100.0
_COLUMNS = {"Cl": "Cl", "Cd": "Cd", "Cm": "CmPitch"}


@dataclass(frozen=True)
class AngleResult:
    """What one angle of attack's case gave.

    Attributes
    ----------
    alpha : float
        Degrees.
    case : str
        The case folder.
    status : str
        ``converged``, ``unconverged``, ``diverged``, ``failed`` or ``pending``.
    message : str
        Why, in one line (empty when converged).
    iterations : int
        Last iteration with coefficients.
    Cl, Cd, Cm : float
        Means over the convergence window (NaN when there are none).
    spread : dict
        Max - min of each coefficient over the window.
    residuals : dict
        Final initial residual of each solved field (``Ux``, ``p``, ``k``, ...).
    y_plus : float
        Mean y+ on the disc at the last write (NaN when unknown).
    cells : int
        Cells of the mesh (0 when unknown).
    layers_added : float
        Prism layers snappyHexMesh added on the disc, mean over its faces (NaN when the case
        asks for none or the mesher has not reported them); fewer than the preset's ``layers``
        where it collapsed them (thin gaps, sharp corners).
    layer_thickness : float
        Their overall thickness as a percentage of the thickness asked for (NaN as above).
    wall_time : float
        Seconds spent in the OpenFOAM tools in the last run (0 when unknown).
    """

    alpha: float
    case: str
    status: str
    message: str = ""
    iterations: int = 0
    Cl: float = math.nan
    Cd: float = math.nan
    Cm: float = math.nan
    spread: dict = field(default_factory=dict)
    residuals: dict = field(default_factory=dict)
    y_plus: float = math.nan
    cells: int = 0
    layers_added: float = math.nan
    layer_thickness: float = math.nan
    wall_time: float = 0.0

    @property
    def ok(self) -> bool:
        return self.status == "converged"

    def to_dict(self) -> dict:
        return asdict(self)

    def row(self) -> dict:
        """Flat record for the report table."""
        out = {k: v for k, v in asdict(self).items() if k not in ("spread", "residuals")}
        for key, value in self.spread.items():
            out[f"spread_{key}"] = value
        out["max_residual"] = max(self.residuals.values()) if self.residuals else math.nan
        return out


def _coefficient_files(case: Path) -> list[Path]:
    files = []
    for folder in sorted(case.glob("postProcessing/forceCoeffs*")):
        for start in folder.iterdir():
            try:
                t = float(start.name)
            except ValueError:
                continue
            for f in sorted(start.glob("coefficient*.dat")):
                files.append((t, f))
    return [f for _, f in sorted(files, key=lambda item: item[0])]


def _read_dat(path: Path) -> pd.DataFrame:
    header = None
    rows = []
    with open(path, encoding="utf-8", errors="replace") as handle:
        for line in handle:
            if line.startswith("#"):
                words = line[1:].split()
                if words and words[0] == "Time":
                    header = words
                continue
            parts = line.split()
            if parts:
                rows.append(parts)
    if header is None:
        raise ValueError(f"{path}: no '# Time ...' column header (not a forceCoeffs file?)")
    missing = [c for c in _COLUMNS.values() if c not in header]
    if missing:
        raise ValueError(f"{path}: no column(s) {', '.join(missing)} in the header")
    # A run killed mid-write can leave a short last line: drop rows of the wrong length.
    rows = [r for r in rows if len(r) == len(header)]
    frame = pd.DataFrame(rows, columns=header)
    return frame.apply(pd.to_numeric, errors="coerce")


def read_coefficients(case: str | Path) -> pd.DataFrame:
    """Coefficient history of a case.

    Parameters
    ----------
    case : path
        An OpenFOAM case folder.

    Returns
    -------
    DataFrame
        Columns ``iteration``, ``Cl``, ``Cd``, ``Cm`` (pitch, nose-up positive), one row per
        iteration, increasing; empty when the case has none.

    Raises
    ------
    ValueError
        If a coefficient file has no recognisable header.
    """
    case = Path(case)
    frames = []
    for path in _coefficient_files(case):
        data = _read_dat(path)
        frames.append(pd.DataFrame({"iteration": data["Time"], "Cl": data["Cl"],
                                    "Cd": data["Cd"], "Cm": data["CmPitch"]}))
    if not frames:
        return pd.DataFrame(columns=["iteration", "Cl", "Cd", "Cm"], dtype=float)
    history = pd.concat(frames, ignore_index=True).dropna(subset=["iteration"])
    history = history.drop_duplicates("iteration", keep="last").sort_values("iteration")
    history["iteration"] = history["iteration"].round().astype(int)
    return history.reset_index(drop=True)


_RESIDUAL = re.compile(r"Solving for (\w+), Initial residual = ([^,]+),")


def read_residuals(log: str | Path) -> dict[str, float]:
    """Final initial residual of every field in a solver log (the last value of each)."""
    log = Path(log)
    if not log.is_file():
        return {}
    out: dict[str, float] = {}
    with open(log, encoding="utf-8", errors="replace") as handle:
        for line in handle:
            match = _RESIDUAL.search(line)
            if match:
                try:
                    out[match.group(1)] = float(match.group(2))
                except ValueError:
                    out[match.group(1)] = math.nan
    return out


def read_y_plus(case: str | Path) -> float:
    """Mean y+ on the disc patch at the last write, or NaN."""
    files = sorted(Path(case).glob("postProcessing/yPlus/*/yPlus*.dat"),
                   key=lambda p: float(p.parent.name) if _is_number(p.parent.name) else -1)
    value = math.nan
    for path in files:
        for line in path.read_text(encoding="utf-8", errors="replace").splitlines():
            parts = line.split()
            if len(parts) >= 5 and not line.startswith("#") and parts[1] == "disc":
                try:
                    value = float(parts[4])
                except ValueError:
                    pass
    return value


def read_cells(case: str | Path) -> int:
    """Cell count from ``log.checkMesh`` (0 when not there)."""
    log = Path(case) / "log.checkMesh"
    if log.is_file():
        match = re.search(r"^\s*cells:\s+(\d+)", log.read_text(encoding="utf-8", errors="replace"), re.M)
        if match:
            return int(match.group(1))
    return 0


def read_layers(case: str | Path) -> tuple[float, float]:
    """Mean prism layers on the disc and their thickness (% of that asked for), or NaNs.

    From the table snappyHexMesh prints after adding layers (``log.snappyHexMesh``)::

        patch faces    layers   overall thickness
                               [m]       [%]
        ----- -----    ------   ---       ---
        disc 111536   6.66     0.00151   68.1

    Not from the table of what is asked for, which it prints before (``avg thickness[m]``,
    ``near-wall overall``): a mesher stopped in between has added none.
    """
    log = Path(case) / "log.snappyHexMesh"
    if log.is_file():
        text = log.read_text(encoding="utf-8", errors="replace")
        headers = list(re.finditer(r"^patch\s+faces\s+layers\s+overall thickness", text, re.M))
        row = re.search(r"^disc\s+\d+\s+(\S+)\s+\S+\s+(\S+)\s*$", text[headers[-1].end():], re.M) if headers else None
        if row and all(_is_number(value) for value in row.groups()):
            return float(row[1]), float(row[2])
    return math.nan, math.nan


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def read_status(case: str | Path) -> dict:
    """The runner's record of a case (``{}`` when it never ran)."""
    path = Path(case) / STATUS_FILE
    if not path.is_file():
        return {}
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError):
        return {}


def analyse_case(case: str | Path, preset: Preset, alpha: float | None = None) -> AngleResult:
    """Judge one case from its files (it need not be finished).

    Parameters
    ----------
    case : path
        The angle's case folder.
    preset : Preset
        Gives the window, tolerances and residual limit.
    alpha : float, optional
        Degrees; default from the case's ``alpha.json``.
    """
    case = Path(case)
    if alpha is None:
        try:
            alpha = float(json.loads((case / "alpha.json").read_text(encoding="utf-8"))["alpha_deg"])
        except (OSError, KeyError, ValueError):
            raise ValueError(f"{case}: no alpha.json; not a case written by trackkit.aero") from None
    state = read_status(case)
    layers_added, layer_thickness = read_layers(case)
    common = dict(alpha=float(alpha), case=str(case), cells=read_cells(case),
                  layers_added=layers_added, layer_thickness=layer_thickness,
                  wall_time=float(state.get("wall_time", 0.0)),
                  residuals=read_residuals(case / "log.simpleFoam"), y_plus=read_y_plus(case))
    try:
        history = read_coefficients(case)
    except ValueError as exc:
        return AngleResult(status="failed", message=str(exc), **common)
    run_state, run_message = state.get("state", ""), state.get("message", "")
    if history.empty:
        if run_state in ("failed", "diverged"):
            return AngleResult(status="failed", message=run_message, **common)
        return AngleResult(status="pending", message=run_message or "not run yet", **common)
    last = int(history["iteration"].iloc[-1])
    values = history[["Cl", "Cd", "Cm"]].to_numpy(dtype=float)
    bad = ~np.isfinite(values).all(axis=1) | (np.abs(np.nan_to_num(values, nan=np.inf)) > DIVERGED_LIMIT).any(axis=1)
    if bad.any():
        first = int(history["iteration"].iloc[int(np.argmax(bad))])
        return AngleResult(status="diverged", iterations=last,
                           message=f"coefficients diverged at iteration {first} "
                                   f"(non-finite or |C| > {DIVERGED_LIMIT:g})", **common)
    solver_done = _solver_finished(case)
    early = solver_done and last < preset.iterations  # SIMPLE residual controls were met
    window = history.tail(preset.window)
    means = {k: float(window[k].mean()) for k in ("Cl", "Cd", "Cm")}
    spread = {k: float(window[k].max() - window[k].min()) for k in ("Cl", "Cd", "Cm")}
    problems = []
    if run_state == "diverged":
        problems.append(run_message)
    if len(window) < preset.window and not early:
        problems.append(f"only {len(window)} iterations (window {preset.window})")
    loose = [f"{k} spread {spread[k]:.3g} > {preset.tolerance[k]:g}" for k in ("Cl", "Cd", "Cm")
             if spread[k] > preset.tolerance[k]]
    problems += loose
    residuals = common["residuals"]
    if residuals:
        worst = max(residuals, key=lambda f: residuals[f] if math.isfinite(residuals[f]) else math.inf)
        if not residuals[worst] <= preset.max_residual:
            problems.append(f"residual of {worst} {residuals[worst]:.3g} > {preset.max_residual:g}")
    if not solver_done and run_state != "diverged":
        problems.append(run_message or "solver has not finished")
    if run_state == "diverged":
        status = "diverged"
    else:
        status = "unconverged" if problems else "converged"
    return AngleResult(status=status, message="; ".join(p for p in problems if p), iterations=last,
                       spread=spread, **means, **common)


def _solver_finished(case: Path) -> bool:
    log = case / "log.simpleFoam"
    return log.is_file() and log_finished(log)


def log_finished(log: Path) -> bool:
    """True when an OpenFOAM log ends with ``End`` (the tool finished without an error).

    A parallel run (``-parallel``) prints ``Finalising parallel run`` after its ``End``.
    """
    try:
        with open(log, "rb") as handle:
            handle.seek(0, 2)
            size = handle.tell()
            handle.seek(max(0, size - 4096))
            tail = handle.read().decode("utf-8", errors="replace").split()
    except OSError:
        return False
    if tail[-3:] == ["Finalising", "parallel", "run"]:
        tail = tail[:-3]
    return bool(tail) and tail[-1] == "End"


def write_report(root: str | Path, results: list[AngleResult]) -> Path:
    """Write ``report.csv`` and ``report.md`` (one row per angle) into a sweep folder."""
    from trackkit.io import atomic_write_text

    root = Path(root)
    table = pd.DataFrame([r.row() for r in sorted(results, key=lambda r: r.alpha)])
    atomic_write_text(root / "report.csv", table.to_csv(index=False))
    lines = ["| alpha | status | iter | Cl | Cd | Cm | spread Cl/Cd/Cm | max residual | y+ | layers (thickness %) "
             "| cells | message |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in sorted(results, key=lambda r: r.alpha):
        s = r.spread
        spread = "/".join(f"{s[k]:.2g}" for k in ("Cl", "Cd", "Cm")) if s else ""
        resid = f"{max(r.residuals.values()):.2g}" if r.residuals else ""
        layers = f"{r.layers_added:.3g} ({r.layer_thickness:.3g} %)" if math.isfinite(r.layers_added) else ""
        lines.append(f"| {r.alpha:g} | {r.status} | {r.iterations} | {r.Cl:.4f} | {r.Cd:.4f} | "
                     f"{r.Cm:.4f} | {spread} | {resid} | {r.y_plus:.3g} | {layers} | {r.cells} | {r.message} |")
    atomic_write_text(root / "report.md", "\n".join(lines) + "\n")
    return root / "report.csv"
