"""Disc records and the disc library.

A disc is its diameter, mass, moments of inertia and a table of aerodynamic coefficients
(lift, drag, pitching moment) against angle of attack from CFD. The four discs of the study
ship as package data (coefficients published with the study's open-source simulator; see
``docs/references.md``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

import numpy as np
import yaml
from numpy.typing import NDArray

#: Default disc mass of the study, kg.
DEFAULT_MASS = 0.175

_DATA = "data/discs"

#: Study names of the shipped discs and what they are.
LIBRARY: dict[str, str] = {
    "dd2": "Innova Wraith, distance driver (the study's 'DD')",
    "cd1": "Innova Firebird, control driver (the study's 'CD')",
    "cd5": "Innova Roadrunner, control driver (the study's 'CD2')",
    "fd2": "Innova Teebird, fairway driver",
}

#: Other names users know them by (case-insensitive).
ALIASES: dict[str, str] = {
    "dd": "dd2", "wraith": "dd2", "innova wraith": "dd2",
    "cd": "cd1", "firebird": "cd1", "innova firebird": "cd1",
    "cd2": "cd5", "roadrunner": "cd5", "innova roadrunner": "cd5",
    "fd": "fd2", "teebird": "fd2", "innova teebird": "fd2",
}


@dataclass(frozen=True, eq=False)
class Disc:
    """A flying disc for the flight model.

    Parameters
    ----------
    name : str
    diameter : float
        m.
    mass : float
        kg.
    J_xy, J_z : float
        Moments of inertia per unit mass about a diameter and about the symmetry axis, m^2.
    alpha : ndarray, shape (K,)
        Angles of attack of the coefficient table, degrees, strictly increasing, covering
        -90..90.
    Cl, Cd, Cm : ndarray, shape (K,)
        Lift, drag and pitching-moment coefficients (F = q C S, M = q C_M D S).
    source : str
        Where the record came from.
    """

    name: str
    diameter: float
    mass: float
    J_xy: float
    J_z: float
    alpha: NDArray[np.float64]
    Cl: NDArray[np.float64]
    Cd: NDArray[np.float64]
    Cm: NDArray[np.float64]
    source: str = ""
    _table: tuple = field(init=False, repr=False)

    def __post_init__(self) -> None:
        where = f"disc {self.name!r}" + (f" ({self.source})" if self.source else "")
        for key in ("diameter", "mass", "J_xy", "J_z"):
            value = getattr(self, key)
            if not isinstance(value, (int, float, np.floating)) or not math.isfinite(value):
                raise ValueError(f"{where}: {key} must be a finite number, got {value!r}")
        if not 0.1 <= self.diameter <= 0.4:
            raise ValueError(f"{where}: diameter must be 0.1-0.4 m for a flying disc, got {self.diameter}")
        if not 0.01 <= self.mass <= 1.0:
            raise ValueError(f"{where}: mass must be 0.01-1 kg, got {self.mass}")
        r2 = (self.diameter / 2) ** 2
        # A thin ring has J_z = r^2, a uniform plate r^2/2; J_xy = J_z/2 for a flat body.
        if not 0.05 * r2 <= self.J_z <= 1.0 * r2:
            raise ValueError(f"{where}: J_z = {self.J_z} m^2 is not physical for diameter "
                             f"{self.diameter} m (expected {0.05 * r2:.3g}-{r2:.3g})")
        if not 0.3 * self.J_z <= self.J_xy < self.J_z:
            raise ValueError(f"{where}: J_xy = {self.J_xy} m^2 must lie in [0.3 J_z, J_z) for a "
                             f"disc (J_z = {self.J_z}); the spin axis must be the largest moment")
        arrays = {}
        for key in ("alpha", "Cl", "Cd", "Cm"):
            a = np.asarray(getattr(self, key), dtype=float)
            if a.ndim != 1:
                raise ValueError(f"{where}: {key} must be a list of numbers")
            if not np.all(np.isfinite(a)):
                raise ValueError(f"{where}: {key} contains NaN or infinite values")
            arrays[key] = a
            object.__setattr__(self, key, a)
            a.flags.writeable = False
        n = arrays["alpha"].size
        for key in ("Cl", "Cd", "Cm"):
            if arrays[key].size != n:
                raise ValueError(f"{where}: {key} has {arrays[key].size} values but alpha has {n}")
        alpha = arrays["alpha"]
        if n < 3 or np.any(np.diff(alpha) <= 0):
            raise ValueError(f"{where}: alpha must be strictly increasing with at least 3 values")
        if alpha[0] != -90 or alpha[-1] != 90:
            raise ValueError(f"{where}: alpha must run from -90 to 90 degrees, got {alpha[0]}..{alpha[-1]}")
        if not np.any(alpha < 0) or not np.any(alpha == 0) and not np.any(alpha > 0):
            raise ValueError(f"{where}: alpha must include angles on both sides of 0")
        if np.any(arrays["Cd"] < 0):
            raise ValueError(f"{where}: Cd must be >= 0")
        object.__setattr__(self, "_table", extend_table(alpha, arrays["Cl"], arrays["Cd"], arrays["Cm"]))

    @property
    def I_xy(self) -> float:
        """Moment of inertia about a diameter, kg m^2."""
        return self.mass * self.J_xy

    @property
    def I_z(self) -> float:
        """Moment of inertia about the symmetry axis, kg m^2."""
        return self.mass * self.J_z

    @property
    def area(self) -> float:
        """Planform area pi D^2 / 4, m^2."""
        return math.pi * self.diameter**2 / 4

    @property
    def table(self) -> tuple[NDArray, NDArray, NDArray, NDArray]:
        """Coefficient table extended to the full circle: ``(alpha_deg, Cl, Cd, Cm)``."""
        return self._table

    def coefficients(self, alpha: NDArray) -> tuple[NDArray, NDArray, NDArray]:
        """Lift, drag and moment coefficients at angles of attack ``alpha`` (rad), linear."""
        a = np.degrees(np.arctan2(np.sin(alpha), np.cos(alpha)))
        t, cl, cd, cm = self._table
        return np.interp(a, t, cl), np.interp(a, t, cd), np.interp(a, t, cm)

    def with_mass(self, mass: float) -> "Disc":
        """The same disc with another mass, kg."""
        return Disc(self.name, self.diameter, float(mass), self.J_xy, self.J_z,
                    self.alpha, self.Cl, self.Cd, self.Cm, self.source)


def extend_table(alpha, cl, cd, cm):
    """Extend a -90..90 degree coefficient table to the full circle by fore-aft symmetry.

    The study's rule: C_L(-180 - a) = -C_L(a), C_D(-180 - a) = C_D(a), C_M(-180 - a) = -C_M(a)
    for the tabulated a in (-90, 0], and C(180 - a) from C(a) likewise for the tabulated a from
    the last negative angle up to (not including) 90, so the table spans -180 to a little
    beyond 180 (182 degrees for the study's grid) and interpolates linearly everywhere.

    Parameters
    ----------
    alpha : ndarray, shape (K,), degrees
    cl, cd, cm : ndarray, shape (K,)

    Returns
    -------
    tuple of ndarray, each shape (2K,)
        ``(alpha, Cl, Cd, Cm)``, alpha strictly increasing.
    """
    alpha, cl, cd, cm = (np.asarray(v, dtype=float) for v in (alpha, cl, cd, cm))
    zero = int(np.argmin(np.abs(alpha)))
    low = np.arange(zero, 0, -1)                    # table entries a in (-90, 0], 0 first
    high = np.arange(alpha.size - 2, zero - 2, -1)  # entries from just below 90 down to the last negative
    a = np.concatenate([-180.0 - alpha[low], alpha, 180.0 - alpha[high]])
    out_cl = np.concatenate([-cl[low], cl, -cl[high]])
    out_cd = np.concatenate([cd[low], cd, cd[high]])
    out_cm = np.concatenate([-cm[low], cm, -cm[high]])
    if np.any(np.diff(a) <= 0):
        raise ValueError("coefficient table does not extend to a monotonic full circle; "
                         "alpha must span -90..90 degrees")
    for v in (a, out_cl, out_cd, out_cm):
        v.flags.writeable = False
    return a, out_cl, out_cd, out_cm


def resolve_disc_name(name: str) -> str:
    """Study name (``dd2``...) of a library disc given its name or an alias."""
    key = name.strip().lower()
    if key in LIBRARY:
        return key
    if key in ALIASES:
        return ALIASES[key]
    known = ", ".join(sorted(set(LIBRARY) | set(ALIASES)))
    raise ValueError(f"unknown disc {name!r}: expected a library disc ({known}) or a path to a YAML file")


def disc_from_mapping(data: dict, *, name: str, mass: float | None = None, source: str = "") -> Disc:
    """Build a :class:`Disc` from a mapping with the library's keys.

    Keys: ``diameter`` (m), ``J_xy``, ``J_z`` (m^2 per kg), ``alpha`` (deg), ``Cl``, ``Cd``,
    ``Cm``; optional ``mass`` (kg) and ``name``.
    """
    where = source or name
    if not isinstance(data, dict):
        raise ValueError(f"{where}: expected a mapping of disc keys, got {type(data).__name__}")
    missing = [k for k in ("diameter", "J_xy", "J_z", "alpha", "Cl", "Cd", "Cm") if k not in data]
    if missing:
        raise ValueError(f"{where}: missing key(s) {', '.join(missing)}")
    for key in ("alpha", "Cl", "Cd", "Cm"):
        value = data[key]
        if not isinstance(value, (list, tuple, np.ndarray)) or not all(
            isinstance(v, (int, float)) for v in np.asarray(value, dtype=object).ravel()
        ):
            raise ValueError(f"{where}: key {key!r} must be a list of numbers")
    for key in ("diameter", "J_xy", "J_z"):
        if not isinstance(data[key], (int, float)):
            raise ValueError(f"{where}: key {key!r} must be a number, got {data[key]!r}")
    m = mass if mass is not None else data.get("mass", DEFAULT_MASS)
    return Disc(
        name=str(data.get("name", name)), diameter=float(data["diameter"]), mass=float(m),
        J_xy=float(data["J_xy"]), J_z=float(data["J_z"]),
        alpha=np.asarray(data["alpha"], dtype=float), Cl=np.asarray(data["Cl"], dtype=float),
        Cd=np.asarray(data["Cd"], dtype=float), Cm=np.asarray(data["Cm"], dtype=float),
        source=source,
    )


def load_disc(name_or_path: str | Path, *, mass: float | None = None) -> Disc:
    """Load a library disc by name or alias, or a user disc from a YAML file.

    Parameters
    ----------
    name_or_path : str or Path
        ``"dd2"``, ``"DD"``, ``"Wraith"``..., or the path of a YAML file with the library's
        keys (see :func:`disc_from_mapping`).
    mass : float, optional
        kg; default the file's ``mass`` or the study's 0.175 kg.
    """
    path = Path(name_or_path)
    if path.suffix.lower() in (".yaml", ".yml") or path.exists():
        if not path.is_file():
            raise ValueError(f"disc file {path} does not exist")
        try:
            data = yaml.safe_load(path.read_text(encoding="utf-8"))
        except yaml.YAMLError as exc:
            raise ValueError(f"disc file {path} is not valid YAML: {exc}") from None
        return disc_from_mapping(data, name=path.stem, mass=mass, source=str(path))
    study = resolve_disc_name(str(name_or_path))
    text = resources.files(__package__).joinpath(f"{_DATA}/{study}.yaml").read_text(encoding="utf-8")
    return disc_from_mapping(yaml.safe_load(text), name=study, mass=mass, source=f"library:{study}")


def library() -> dict[str, Disc]:
    """Every shipped disc, by study name."""
    return {name: load_disc(name) for name in LIBRARY}
