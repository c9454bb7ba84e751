"""Mesh and solver presets for the disc CFD cases.

A preset fixes everything about a case except the disc and the angle of attack: the size of the
flow box, the background cell size, the snappyHexMesh refinement levels around the disc and in
its wake, the prism layers, the number of SIMPLE iterations and the convergence criterion.

``smoke`` runs in a minute or two on one core (for tests: the numbers are rough), ``coarse``
is a 0.9-1.1 M-cell set-up (dd2) at 25-140 minutes per angle on two cores, ``fine`` is the
study's set-up (20D x 10D x 10D box, 7 levels to about 0.3 mm, 15 prism layers, 6000
iterations; about 23 M cells, a cluster job). How close ``coarse`` comes to the published dd2
table, with and without prism layers, is measured in docs/aero.md: not within the 10 % the
project aims at at every angle.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

__all__ = ["Preset", "PRESETS", "get_preset"]


@dataclass(frozen=True)
class Preset:
    """Everything about a CFD case except the disc and its angle of attack.

    Lengths are in disc diameters D unless stated; levels are snappyHexMesh refinement levels
    (a level-n cell is the background cell halved n times).

    Attributes
    ----------
    name : str
    upstream, downstream, half_width : float
        Box extent from the disc centre: ``upstream`` D toward the inlet (-x), ``downstream``
        D toward the outlet (+x), ``half_width`` D to each side (y) and up/down (z).
    cells_per_diameter : float
        Background (blockMesh) cells per D.
    surface_level : int
        Refinement level of the cells that touch the disc.
    feature_level : int
        Refinement level along the disc's feature edges (sharp corners; a smooth mesh such as
        the reference discs has none).
    curvature_level : int or None
        Refinement level of the surface cells across which the disc's surface turns by more
        than 30 degrees (the rim's nose and the corners under it, and a flight plate thinner
        than a cell, whose top and bottom share cells); None: ``surface_level`` everywhere.
    near_level, wake_level : int
        Levels in a box around the disc and in a box that runs ``wake_length`` D downstream.
    wake_length : float
        D behind the disc centre.
    layers : int
        Prism layers on the disc (0: none, wall functions on the snapped cells).
    layer_expansion : float
        Thickness ratio of neighbouring layers (1 or more), outward.
    final_layer : float
        Thickness of the outermost layer as a share of the surface cell; the first layer is
        ``final_layer / layer_expansion ** (layers - 1)`` of it and the stack about
        ``final_layer * layer_expansion / (layer_expansion - 1)`` (for many layers). A stack
        much thicker than a cell makes snappyHexMesh collapse layers where moving the mesh away
        spoils its cells (``AngleResult.layers_added`` reports what it kept).
    iterations : int
        SIMPLE iterations (the solver stops earlier when the residual controls are met).
    write_interval : int
        Iterations between field writes (what a resumed run restarts from).
    window : int
        Last iterations over which the coefficients are averaged and their spread measured.
    tolerance : dict
        Largest spread (max - min over ``window``) of ``Cl``, ``Cd``, ``Cm`` for "converged".
    max_residual : float
        Largest final initial residual of any field for "converged".
    min_iterations : int or None
        From this iteration on, the solver is asked to write and stop as soon as the
        coefficients and residuals meet the convergence criterion (None: always run
        ``iterations``, or until SIMPLE's residual controls are met).
    speed : float
        Free-stream speed, m/s (the study: 26.9).
    nu : float
        Kinematic viscosity, m^2/s (Re = speed D / nu; 3.78e5 for the study's discs).
    turbulence_intensity, viscosity_ratio : float
        Inlet k = 1.5 (I U)^2 and omega = k / (ratio nu).
    """

    name: str
    upstream: float
    downstream: float
    half_width: float
    cells_per_diameter: float
    surface_level: int
    feature_level: int
    near_level: int
    wake_level: int
    wake_length: float
    layers: int
    iterations: int
    write_interval: int
    window: int
    tolerance: dict = field(default_factory=lambda: {"Cl": 0.01, "Cd": 0.004, "Cm": 0.004})
    max_residual: float = 1e-2
    min_iterations: int | None = None
    curvature_level: int | None = None
    layer_expansion: float = 1.15
    final_layer: float = 0.4
    speed: float = 26.9
    nu: float = 1.5e-5
    turbulence_intensity: float = 0.01
    viscosity_ratio: float = 10.0

    def __post_init__(self) -> None:
        for key in ("upstream", "downstream", "half_width", "cells_per_diameter", "wake_length",
                    "speed", "nu", "turbulence_intensity", "viscosity_ratio", "max_residual", "final_layer"):
            value = getattr(self, key)
            if not isinstance(value, (int, float)) or not value > 0:
                raise ValueError(f"preset {self.name!r}: {key} must be a positive number, got {value!r}")
        for key in ("surface_level", "feature_level", "near_level", "wake_level", "layers"):
            value = getattr(self, key)
            if not isinstance(value, int) or value < 0:
                raise ValueError(f"preset {self.name!r}: {key} must be a non-negative integer, got {value!r}")
        for key in ("iterations", "write_interval", "window"):
            value = getattr(self, key)
            if not isinstance(value, int) or value < 1:
                raise ValueError(f"preset {self.name!r}: {key} must be a positive integer, got {value!r}")
        if not (isinstance(self.layer_expansion, (int, float)) and self.layer_expansion >= 1):
            raise ValueError(f"preset {self.name!r}: layer_expansion must be a number of at least 1, "
                             f"got {self.layer_expansion!r}")
        if self.curvature_level is not None and not (
                isinstance(self.curvature_level, int) and self.curvature_level >= self.surface_level):
            raise ValueError(f"preset {self.name!r}: curvature_level must be None or an integer of at "
                             f"least surface_level ({self.surface_level}), got {self.curvature_level!r}")
        if self.min_iterations is not None and not (
                isinstance(self.min_iterations, int) and self.window <= self.min_iterations <= self.iterations):
            raise ValueError(f"preset {self.name!r}: min_iterations must be None or an integer from "
                             f"window ({self.window}) to iterations ({self.iterations}), got {self.min_iterations!r}")
        if self.window > self.iterations:
            raise ValueError(f"preset {self.name!r}: window ({self.window}) exceeds iterations "
                             f"({self.iterations})")
        if set(self.tolerance) != {"Cl", "Cd", "Cm"}:
            raise ValueError(f"preset {self.name!r}: tolerance needs exactly the keys Cl, Cd, Cm")

    def with_(self, **changes) -> "Preset":
        """A copy with some fields changed (validated like a new preset)."""
        return replace(self, **changes)

    def describe(self) -> str:
        """The name, and the fields that differ from the named preset's: ``coarse (layers=3)``."""
        base = PRESETS.get(self.name)
        if base is None or base == self:
            return self.name
        changed = [f"{k}={v}" for k, v in self.__dict__.items() if k != "name" and getattr(base, k) != v]
        return f"{self.name} ({', '.join(changed)})"

    def to_dict(self) -> dict:
        """Plain mapping of every field (for the case manifest)."""
        return {k: (dict(v) if isinstance(v, dict) else v) for k, v in self.__dict__.items()}


PRESETS: dict[str, Preset] = {
    # ~15-30 k cells: the chain end to end in a minute or two. The surface cells (D/32, 6.6 mm)
    # are too coarse for a real 1.5-2 mm flight plate; use it to test, not to measure.
    "smoke": Preset(name="smoke", upstream=2.0, downstream=5.0, half_width=2.0,
                    cells_per_diameter=2.0, surface_level=4, feature_level=4, near_level=3,
                    wake_level=2, wake_length=2.0, layers=0, iterations=150, write_interval=150,
                    window=30, tolerance={"Cl": 0.1, "Cd": 0.05, "Cm": 0.05}, max_residual=0.5),
    # 0.88-1.06 M cells on dd2: level 7 (0.82 mm) on the surface from a D/2 background, so the
    # thin flight plate survives snapping; wall functions, no layers (layers=3 measured: better
    # at -5 degrees and on C_M, worse on C_L and C_D at 0-10 degrees; 8 layers to y+ ~ 1 at 0
    # degrees: C_L within 4 % of no layers; docs/aero.md).
    "coarse": Preset(name="coarse", upstream=5.0, downstream=15.0, half_width=5.0,
                     cells_per_diameter=2.0, surface_level=7, feature_level=7, near_level=5,
                     wake_level=4, wake_length=3.0, layers=0, iterations=1000, write_interval=250,
                     window=200, min_iterations=400),
    # The study: 0.3 mm surface cells (level 7 from a D/5.5 background), 15 prism layers.
    "fine": Preset(name="fine", upstream=5.0, downstream=15.0, half_width=5.0,
                   cells_per_diameter=5.5, surface_level=7, feature_level=7, near_level=5,
                   wake_level=4, wake_length=4.0, layers=15, iterations=6000, write_interval=500,
                   window=1000, tolerance={"Cl": 0.005, "Cd": 0.002, "Cm": 0.002}, min_iterations=2000),
}


def get_preset(preset: str | Preset) -> Preset:
    """The preset named ``preset`` (``smoke``, ``coarse``, ``fine``) or ``preset`` itself."""
    if isinstance(preset, Preset):
        return preset
    if not isinstance(preset, str) or preset not in PRESETS:
        raise ValueError(f"preset: expected one of {', '.join(PRESETS)}, got {preset!r}")
    return PRESETS[preset]
