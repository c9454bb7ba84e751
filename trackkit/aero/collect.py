"""Collecting a sweep's coefficients into a disc file that simcore flies.

The disc file has the library's keys (``diameter``, ``J_xy``, ``J_z``, ``mass``, ``alpha``,
``Cl``, ``Cd``, ``Cm``; see :func:`simcore.discs.disc_from_mapping`) with the moments of inertia
from the same mesh the CFD used (:func:`simcore.geometry.inertia_from_mesh`), plus keys that
record where each number came from:

``cfd_alpha``
    the angles (degrees) whose coefficients are from this sweep's CFD;
``cfd_preset``, ``cfd_status``
    the preset and each CFD angle's convergence status;
``fill_source``
    the table the other angles were taken from, or ``null``.

simcore needs a table over -90..90 degrees. A sweep usually covers only part of it (the study's
fd2 table has CFD over -15..25 degrees and the rest from cd1), so the rest is filled from a
reference table the user names: every reference angle strictly outside the CFD range
[min(cfd_alpha), max(cfd_alpha)] is copied; inside the range only CFD values are used and
simcore interpolates linearly between them.
"""

from __future__ import annotations

import logging
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from simcore.discs import DEFAULT_MASS, Disc, disc_from_mapping, load_disc
from simcore.geometry import inertia_from_mesh
from trackkit.io import atomic_write_text

from .case import DISC_STL, SweepCase, load_sweep
from .results import AngleResult, write_report
from .run import sweep_results

logger = logging.getLogger(__name__)

__all__ = ["Collected", "collect", "merge_table"]


@dataclass(frozen=True)
class Collected:
    """The outcome of :func:`collect`.

    Attributes
    ----------
    path : Path
        The disc file written.
    disc : simcore.Disc
        The disc as simcore loads it from that file.
    cfd_alpha : tuple of float
        Angles whose coefficients are from CFD, degrees.
    skipped : tuple of AngleResult
        Angles left out (not converged, diverged, failed, pending), each with its reason.
    """

    path: Path
    disc: Disc
    cfd_alpha: tuple[float, ...]
    skipped: tuple[AngleResult, ...]

    def describe(self) -> str:
        lines = [f"{self.path}: {len(self.cfd_alpha)} CFD angle(s) "
                 f"{', '.join(f'{a:g}' for a in self.cfd_alpha)}"]
        for r in self.skipped:
            lines.append(f"  alpha {r.alpha:g}: {r.status}: {r.message}")
        return "\n".join(lines)


def merge_table(cfd_alpha, cfd_cl, cfd_cd, cfd_cm, fill: Disc | None, *, where: str = "sweep"):
    """Combine CFD angles with a reference table into one -90..90 table.

    Parameters
    ----------
    cfd_alpha, cfd_cl, cfd_cd, cfd_cm : array_like, shape (N,)
        CFD angles (degrees, distinct) and coefficients.
    fill : simcore.Disc or None
        Reference whose angles outside [min(cfd_alpha), max(cfd_alpha)] are copied.
    where : str
        Named in error messages.

    Returns
    -------
    tuple of ndarray
        ``(alpha, Cl, Cd, Cm)``, alpha increasing, from -90 to 90.

    Raises
    ------
    ValueError
        No CFD angle, or the CFD angles do not span -90..90 and no ``fill`` is given.
    """
    a = np.asarray(cfd_alpha, dtype=float)
    if a.size == 0:
        raise ValueError(f"{where}: no converged angle to collect")
    order = np.argsort(a)
    a = a[order]
    cl, cd, cm = (np.asarray(v, dtype=float)[order] for v in (cfd_cl, cfd_cd, cfd_cm))
    if fill is None:
        if a[0] != -90 or a[-1] != 90:
            raise ValueError(f"{where}: the CFD angles cover only {a[0]:g}..{a[-1]:g} degrees; simcore "
                             "needs -90..90: name a reference table for the rest (fill=, --fill: a "
                             "library disc such as cd1 or a disc YAML file)")
        return a, cl, cd, cm
    outside = (fill.alpha < a[0]) | (fill.alpha > a[-1])
    alpha = np.concatenate([fill.alpha[outside], a])
    order = np.argsort(alpha)
    pick = lambda ref, cfd: np.concatenate([ref[outside], cfd])[order]  # noqa: E731
    return alpha[order], pick(fill.Cl, cl), pick(fill.Cd, cd), pick(fill.Cm, cm)


def _numbers(values, digits: int = 5) -> list[float]:
    return [float(f"{v:.{digits}g}") for v in values]


def collect(sweep: SweepCase | str | os.PathLike, out: str | os.PathLike, *,
            fill: str | os.PathLike | Disc | None = None, mass: float | None = None,
            include_unconverged: bool = False, name: str | None = None) -> Collected:
    """Write a sweep's coefficients as a disc file for simcore.

    Parameters
    ----------
    sweep : SweepCase or path
        A sweep folder (after :func:`trackkit.aero.run_sweeps`).
    out : path
        Disc YAML file to write (atomically).
    fill : str, path or simcore.Disc, optional
        Reference table for the angles outside the CFD range: a library disc (``cd1``...), a
        disc YAML file or a :class:`simcore.Disc`. Needed unless the sweep spans -90..90.
    mass : float, optional
        kg; default the study's 0.175.
    include_unconverged : bool
        Also take angles whose run finished without meeting the convergence criterion.
    name : str, optional
        Disc name in the file (default the sweep's).

    Returns
    -------
    Collected

    Raises
    ------
    ValueError
        No usable angle, no ``fill`` where one is needed, or a table simcore rejects.
    """
    sweep = sweep if isinstance(sweep, SweepCase) else load_sweep(sweep)
    results = sweep_results(sweep)
    write_report(sweep.root, results)
    accept = {"converged", "unconverged"} if include_unconverged else {"converged"}
    used = [r for r in results if r.status in accept]
    skipped = tuple(r for r in results if r.status not in accept)
    for r in skipped:
        logger.warning("%s alpha %g: %s (%s); left out", sweep.name, r.alpha, r.status, r.message)
    where = f"sweep {sweep.root}"
    if not used:
        reasons = "; ".join(f"{r.alpha:g}: {r.status} ({r.message})" for r in results)
        raise ValueError(f"{where}: no converged angle to collect ({reasons})")
    fill_disc = None
    fill_name = None
    if fill is not None:
        fill_disc = fill if isinstance(fill, Disc) else load_disc(fill)
        fill_name = fill_disc.source or fill_disc.name
    alpha, cl, cd, cm = merge_table([r.alpha for r in used], [r.Cl for r in used],
                                    [r.Cd for r in used], [r.Cm for r in used], fill_disc, where=where)
    mesh = sweep.root / DISC_STL
    inertia = inertia_from_mesh(mesh if mesh.is_file() else sweep.source)
    data = {
        "name": name or sweep.name,
        "diameter": float(f"{sweep.diameter:.6g}"),
        "J_xy": float(f"{inertia.J_xy:.5g}"),
        "J_z": float(f"{inertia.J_z:.5g}"),
        "mass": float(mass if mass is not None else DEFAULT_MASS),
        "alpha": _numbers(alpha, 6),
        "Cl": _numbers(cl), "Cd": _numbers(cd), "Cm": _numbers(cm),
        "cfd_alpha": [float(r.alpha) for r in used],
        "cfd_status": {float(r.alpha): r.status for r in used},
        "cfd_preset": sweep.preset.describe(),
        "fill_source": fill_name,
        "source": f"trackkit.aero sweep {sweep.root} of {sweep.source}",
    }
    out = Path(out)
    disc = disc_from_mapping(dict(data), name=data["name"], source=str(out))  # what simcore will check
    out.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_text(out, "# Disc coefficients from OpenFOAM (trackkit.aero); angles in cfd_alpha "
                           "are CFD, the rest from fill_source.\n"
                      + yaml.safe_dump(data, sort_keys=False, default_flow_style=None, width=100))
    logger.info("wrote %s (%d CFD angles)", out, len(used))
    return Collected(path=out, disc=disc, cfd_alpha=tuple(data["cfd_alpha"]), skipped=skipped)
