"""OpenFOAM case generation: one case folder per angle of attack of a disc.

A sweep folder holds a manifest (``aero.json``), the disc as meshed (``disc.stl``: centred on
its centre of mass, symmetry axis along +z, top up, outward normals) and one OpenFOAM case per
angle (``alpha+010.0/`` ...). Each case has the disc turned by the angle of attack about +y
through its centre (positive alpha raises the leading edge; the flow runs along +x), a blockMesh
box, snappyHexMesh refinement on the disc, along its edges, around it and in its wake, optional
prism layers, k-omega SST with wall functions, SIMPLE with linearUpwind, and a ``forceCoeffs``
function object with reference length D, area pi D^2 / 4, lift along +z, drag along +x and the
pitch axis +y (nose-up positive, as the tables' C_M), moments about the disc centre.

The dictionaries are written from the templates in this module; nothing is copied from a
tutorial case.
"""

from __future__ import annotations

import json
import logging
import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import trimesh

from simcore.geometry import DiscInertia, inertia_from_mesh
from trackkit.io import atomic_write_bytes, atomic_write_text

from .presets import Preset, get_preset

logger = logging.getLogger(__name__)

__all__ = ["PreparedDisc", "SweepCase", "prepare_disc", "write_case", "load_sweep", "angle_dirname"]

MANIFEST = "aero.json"
DISC_STL = "disc.stl"
#: Angles of attack the CLI uses when none are given, degrees.
DEFAULT_ALPHAS = (-10.0, -5.0, 0.0, 5.0, 10.0, 15.0, 20.0, 25.0, 30.0)


@dataclass(frozen=True)
class PreparedDisc:
    """A disc mesh in the case frame.

    Attributes
    ----------
    mesh : trimesh.Trimesh
        Watertight, outward normals, centre of mass at the origin, symmetry axis +z, top (the
        side toward +z of the file, or the other side with ``upside_down``) up; metres.
    inertia : DiscInertia
        From :func:`simcore.geometry.inertia_from_mesh` of the same file.
    source : str
        The mesh file.
    """

    mesh: trimesh.Trimesh
    inertia: DiscInertia
    source: str


@dataclass(frozen=True)
class SweepCase:
    """A sweep folder: the manifest of the cases written by :func:`write_case`.

    Attributes
    ----------
    root : Path
    name : str
        Disc name (the STL's stem unless given).
    source : str
        The STL the cases were made from.
    preset : Preset
    alphas : tuple of float
        Degrees, increasing.
    diameter : float
        m, the reference length.
    ranks : int
        MPI ranks per case (``simple`` decomposition along x when > 1).
    """

    root: Path
    name: str
    source: str
    preset: Preset
    alphas: tuple[float, ...]
    diameter: float
    ranks: int = 1

    def case_dir(self, alpha: float) -> Path:
        """The case folder of angle ``alpha`` (degrees)."""
        return self.root / angle_dirname(alpha)

    @property
    def case_dirs(self) -> list[Path]:
        return [self.case_dir(a) for a in self.alphas]


def angle_dirname(alpha: float) -> str:
    """Case folder name of an angle of attack in degrees, e.g. ``alpha+010.0``."""
    return f"alpha{alpha:+06.1f}"


def prepare_disc(stl: os.PathLike | str, *, upside_down: bool = False) -> PreparedDisc:
    """Read a watertight disc mesh and put it in the case frame.

    Parameters
    ----------
    stl : path
        A closed triangle mesh in metres (STL or anything trimesh reads), as
        :func:`simcore.geometry.inertia_from_mesh` reads it; inward normals are fine.
    upside_down : bool
        The file's top is toward -z of its own frame (the default takes +z as the top side).

    Raises
    ------
    ValueError
        Missing or unreadable file, a mesh that is not watertight or encloses no volume, or one
        whose size is not a flying disc's; the message names the file.
    """
    inertia = inertia_from_mesh(stl)  # validates: watertight, volume, names the file on error
    if not 0.1 <= inertia.diameter <= 0.4:
        raise ValueError(f"mesh {stl}: diameter {inertia.diameter:.4g} m is not a flying disc's "
                         "(0.1-0.4 m); is the file in metres?")
    mesh = trimesh.load_mesh(stl)
    if isinstance(mesh, trimesh.Scene):
        mesh = next(iter(mesh.geometry.values()))
    if not mesh.is_winding_consistent:
        trimesh.repair.fix_winding(mesh)
    if mesh.volume < 0:
        mesh.invert()  # the reference STLs are wound inward; snappy wants the solid outside
    mesh.apply_translation(-np.asarray(mesh.center_mass))
    axis = np.asarray(inertia.axis, dtype=float)
    if axis[2] < 0:
        axis = -axis
    if upside_down:
        axis = -axis
    mesh.apply_transform(trimesh.geometry.align_vectors(axis, [0.0, 0.0, 1.0]))
    return PreparedDisc(mesh=mesh, inertia=inertia, source=str(stl))


def _rotation_y(alpha_deg: float) -> np.ndarray:
    """Rotation by ``alpha`` about +y: positive raises the leading (-x) edge."""
    return trimesh.transformations.rotation_matrix(math.radians(alpha_deg), [0.0, 1.0, 0.0])


def _check_alphas(alphas) -> tuple[float, ...]:
    try:
        values = sorted({round(float(a), 3) for a in alphas})
    except (TypeError, ValueError):
        raise ValueError(f"alphas: expected numbers of degrees, got {alphas!r}") from None
    if not values:
        raise ValueError("alphas: expected at least one angle of attack")
    bad = [a for a in values if not -90.0 <= a <= 90.0]
    if bad:
        raise ValueError(f"alphas: angles of attack must lie in -90..90 degrees, got {bad}")
    return tuple(values)


def write_case(stl: os.PathLike | str, out: os.PathLike | str, *, preset: str | Preset = "coarse",
               alphas=DEFAULT_ALPHAS, ranks: int = 1, name: str | None = None,
               upside_down: bool = False) -> SweepCase:
    """Write one OpenFOAM case per angle of attack of a disc.

    Cases that already exist with the same settings are left alone (so that a sweep can be
    extended by new angles and a finished angle is never redone); an existing folder with
    another preset or disc is an error.

    Parameters
    ----------
    stl : path
        Watertight disc mesh in metres (see :func:`prepare_disc`).
    out : path
        Sweep folder (created).
    preset : str or Preset
        ``smoke``, ``coarse``, ``fine`` or a :class:`Preset`.
    alphas : iterable of float
        Angles of attack, degrees in -90..90.
    ranks : int
        MPI ranks per case.
    name : str, optional
        Disc name for the collected table (default: the STL's stem).
    upside_down : bool
        See :func:`prepare_disc`.

    Returns
    -------
    SweepCase
    """
    preset = get_preset(preset)
    alphas = _check_alphas(alphas)
    if not isinstance(ranks, int) or ranks < 1:
        raise ValueError(f"ranks: expected a positive integer, got {ranks!r}")
    root = Path(out)
    disc = prepare_disc(stl, upside_down=upside_down)
    name = name or Path(stl).stem
    manifest_path = root / MANIFEST
    if manifest_path.is_file():
        old = load_sweep(root)
        if old.preset != preset or old.name != name or old.ranks != ranks:
            raise ValueError(f"{root}: already holds cases of disc {old.name!r} with preset "
                             f"{old.preset.name!r} and {old.ranks} rank(s); use another --out")
        alphas = tuple(sorted(set(old.alphas) | set(alphas)))
    root.mkdir(parents=True, exist_ok=True)
    atomic_write_bytes(root / DISC_STL, trimesh.exchange.stl.export_stl(disc.mesh))
    sweep = SweepCase(root=root, name=name, source=str(Path(stl).resolve()), preset=preset,
                      alphas=alphas, diameter=float(disc.inertia.diameter), ranks=ranks)
    for alpha in alphas:
        case = sweep.case_dir(alpha)
        if (case / "system" / "controlDict").is_file():
            continue
        _write_angle(case, disc, alpha, preset, sweep.diameter, ranks)
        logger.info("wrote case %s", case)
    manifest = {"name": name, "source": sweep.source, "preset": preset.to_dict(),
                "alphas": list(alphas), "diameter": sweep.diameter, "ranks": ranks,
                "J_xy": disc.inertia.J_xy, "J_z": disc.inertia.J_z}
    atomic_write_text(manifest_path, json.dumps(manifest, indent=1) + "\n")
    return sweep


def load_sweep(root: os.PathLike | str) -> SweepCase:
    """Read the manifest of a sweep folder written by :func:`write_case`."""
    root = Path(root)
    path = root / MANIFEST
    if not path.is_file():
        raise ValueError(f"{root}: not a sweep folder (no {MANIFEST}; write one with `trackkit aero case`)")
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
        preset = Preset(**data["preset"])
        return SweepCase(root=root, name=str(data["name"]), source=str(data["source"]), preset=preset,
                         alphas=tuple(float(a) for a in data["alphas"]),
                         diameter=float(data["diameter"]), ranks=int(data.get("ranks", 1)))
    except (KeyError, TypeError, ValueError, json.JSONDecodeError) as exc:
        raise ValueError(f"{path}: not a valid sweep manifest ({exc})") from None


# --------------------------------------------------------------------------------------------
# Dictionaries

_HEADER = """FoamFile
{{
    version     2.0;
    format      ascii;
    class       {cls};
    location    "{location}";
    object      {obj};
}}
"""


def _foam_file(path: Path, obj: str, body: str, cls: str = "dictionary") -> None:
    location = path.parent.name
    text = "// written by trackkit.aero\n" + _HEADER.format(cls=cls, location=location, obj=obj) + body
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_text(path, text, durable=False)


def _vec(v) -> str:
    return "(" + " ".join(f"{float(c):.9g}" for c in v) + ")"


def _write_angle(case: Path, disc: PreparedDisc, alpha: float, preset: Preset, diameter: float,
                 ranks: int) -> None:
    D = diameter
    mesh = disc.mesh.copy()
    mesh.apply_transform(_rotation_y(alpha))
    tri = case / "constant" / "triSurface"
    tri.mkdir(parents=True, exist_ok=True)
    atomic_write_bytes(tri / "disc.stl", trimesh.exchange.stl.export_stl_ascii(mesh).encode(),
                       durable=False)
    lo, hi = np.asarray(mesh.bounds[0]), np.asarray(mesh.bounds[1])

    # Background box: cell counts rounded so the cells stay cubes of about D / cells_per_diameter.
    h = D / preset.cells_per_diameter
    box_lo = np.array([-preset.upstream, -preset.half_width, -preset.half_width]) * D
    box_hi = np.array([preset.downstream, preset.half_width, preset.half_width]) * D
    n = np.maximum(1, np.round((box_hi - box_lo) / h)).astype(int)
    # A point in the fluid, off every cell face and the disc: a third of the way to the inlet.
    inside = box_lo + (box_hi - box_lo) * np.array([0.1234, 0.4371, 0.4623])

    margin = 0.1 * D
    near_lo, near_hi = lo - 2 * margin, hi + 2 * margin
    wake_lo = lo - margin
    wake_hi = np.array([preset.wake_length * D, hi[1] + margin, hi[2] + margin])
    wake_lo[1:] -= 0.2 * D
    wake_hi[1:] += 0.2 * D

    U = preset.speed
    k = 1.5 * (preset.turbulence_intensity * U) ** 2
    omega = k / (preset.viscosity_ratio * preset.nu)
    area = math.pi * D**2 / 4

    sysd, const, zero = case / "system", case / "constant", case / "0"

    _foam_file(sysd / "blockMeshDict", "blockMeshDict", f"""
scale 1;
vertices
(
    ({box_lo[0]:.9g} {box_lo[1]:.9g} {box_lo[2]:.9g})
    ({box_hi[0]:.9g} {box_lo[1]:.9g} {box_lo[2]:.9g})
    ({box_hi[0]:.9g} {box_hi[1]:.9g} {box_lo[2]:.9g})
    ({box_lo[0]:.9g} {box_hi[1]:.9g} {box_lo[2]:.9g})
    ({box_lo[0]:.9g} {box_lo[1]:.9g} {box_hi[2]:.9g})
    ({box_hi[0]:.9g} {box_lo[1]:.9g} {box_hi[2]:.9g})
    ({box_hi[0]:.9g} {box_hi[1]:.9g} {box_hi[2]:.9g})
    ({box_lo[0]:.9g} {box_hi[1]:.9g} {box_hi[2]:.9g})
);
blocks ( hex (0 1 2 3 4 5 6 7) ({n[0]} {n[1]} {n[2]}) simpleGrading (1 1 1) );
edges ();
boundary
(
    inlet  {{ type patch; faces ((0 4 7 3)); }}
    outlet {{ type patch; faces ((1 2 6 5)); }}
    sides  {{ type patch; faces ((0 1 5 4) (3 7 6 2) (0 3 2 1) (4 5 6 7)); }}
);
mergePatchPairs ();
""")

    _foam_file(sysd / "surfaceFeatureExtractDict", "surfaceFeatureExtractDict", """
disc.stl
{
    extractionMethod    extractFromSurface;
    includedAngle       150;
    subsetFeatures { nonManifoldEdges no; openEdges yes; }
    writeObj            no;
}
""")

    layers = preset.layers
    # snappy refines a surface cell from the first level to the second where the surface normals
    # inside it differ by more than resolveFeatureAngle: the rim's nose and corners, and also a
    # cell that spans a plate thinner than itself (its top and bottom face opposite ways).
    surface_max = preset.surface_level if preset.curvature_level is None else preset.curvature_level
    _foam_file(sysd / "snappyHexMeshDict", "snappyHexMeshDict", f"""
castellatedMesh true;
snap            true;
addLayers       {'true' if layers else 'false'};

geometry
{{
    disc.stl {{ type triSurfaceMesh; name disc; }}
    near {{ type searchableBox; min {_vec(near_lo)}; max {_vec(near_hi)}; }}
    wake {{ type searchableBox; min {_vec(wake_lo)}; max {_vec(wake_hi)}; }}
}}

castellatedMeshControls
{{
    maxLocalCells       20000000;
    maxGlobalCells      100000000;
    minRefinementCells  10;
    maxLoadUnbalance    0.10;
    nCellsBetweenLevels 3;
    features ( {{ file "disc.eMesh"; level {preset.feature_level}; }} );
    refinementSurfaces
    {{
        disc {{ level ({preset.surface_level} {surface_max}); patchInfo {{ type wall; }} }}
    }}
    resolveFeatureAngle 30;
    refinementRegions
    {{
        near {{ mode inside; levels ((1e15 {preset.near_level})); }}
        wake {{ mode inside; levels ((1e15 {preset.wake_level})); }}
    }}
    locationInMesh {_vec(inside)};
    allowFreeStandingZoneFaces true;
}}

snapControls
{{
    nSmoothPatch        3;
    tolerance           2.0;
    nSolveIter          100;
    nRelaxIter          5;
    nFeatureSnapIter    10;
    implicitFeatureSnap false;
    explicitFeatureSnap true;
    multiRegionFeatureSnap false;
}}

addLayersControls
{{
    relativeSizes       true;
    layers {{ disc {{ nSurfaceLayers {layers}; }} }}
    expansionRatio      {preset.layer_expansion:g};
    finalLayerThickness {preset.final_layer:g};
    minThickness        0.05;
    nGrow               0;
    featureAngle        150;
    slipFeatureAngle    30;
    nRelaxIter          3;
    nSmoothSurfaceNormals 1;
    nSmoothNormals      3;
    nSmoothThickness    10;
    maxFaceThicknessRatio 0.5;
    maxThicknessToMedialRatio 0.3;
    minMedialAxisAngle  90;
    nBufferCellsNoExtrude 0;
    nLayerIter          50;
}}

meshQualityControls
{{
    maxNonOrtho         65;
    maxBoundarySkewness 20;
    maxInternalSkewness 4;
    maxConcave          80;
    minVol              1e-16;
    minTetQuality       1e-15;
    minArea             -1;
    minTwist            0.02;
    minDeterminant      0.001;
    minFaceWeight       0.05;
    minVolRatio         0.01;
    minTriangleTwist    -1;
    nSmoothScale        4;
    errorReduction      0.75;
    relaxed {{ maxNonOrtho 75; }}
}}

mergeTolerance 1e-6;
""")

    _foam_file(sysd / "decomposeParDict", "decomposeParDict", f"""
numberOfSubdomains {ranks};
method          simple;
coeffs {{ n ({ranks} 1 1); delta 0.001; }}
""")

    _foam_file(sysd / "controlDict", "controlDict", f"""
application     simpleFoam;
startFrom       latestTime;
startTime       0;
stopAt          endTime;
endTime         {preset.iterations};
deltaT          1;
writeControl    timeStep;
writeInterval   {preset.write_interval};
purgeWrite      2;
writeFormat     binary;
writePrecision  8;
writeCompression off;
timeFormat      general;
timePrecision   8;
runTimeModifiable true;  // the runner sets stopAt writeNow once the coefficients settle
// The runner replaces controlDict atomically on this machine: no clock skew to wait for.
OptimisationSwitches {{ fileModificationSkew 0; }}

functions
{{
    forceCoeffs
    {{
        type            forceCoeffs;
        libs            ("libforces.so");
        writeControl    timeStep;
        writeInterval   1;
        log             false;
        patches         (disc);
        rho             rhoInf;
        rhoInf          1.225;
        CofR            (0 0 0);
        liftDir         (0 0 1);
        dragDir         (1 0 0);
        pitchAxis       (0 1 0);
        magUInf         {U:.9g};
        lRef            {D:.9g};
        Aref            {area:.9g};
    }}
    yPlus
    {{
        type            yPlus;
        libs            ("libfieldFunctionObjects.so");
        writeControl    writeTime;
        log             false;
    }}
}}
""")

    _foam_file(sysd / "fvSchemes", "fvSchemes", """
ddtSchemes      { default steadyState; }
gradSchemes
{
    default         Gauss linear;
    grad(U)         cellLimited Gauss linear 1;
    grad(k)         cellLimited Gauss linear 1;
    grad(omega)     cellLimited Gauss linear 1;
}
divSchemes
{
    default         none;
    div(phi,U)      bounded Gauss linearUpwind grad(U);
    div(phi,k)      bounded Gauss linearUpwind grad(k);
    div(phi,omega)  bounded Gauss linearUpwind grad(omega);
    div((nuEff*dev2(T(grad(U))))) Gauss linear;
}
laplacianSchemes { default Gauss linear limited corrected 0.5; }
interpolationSchemes { default linear; }
snGradSchemes   { default limited corrected 0.5; }
wallDist        { method meshWave; }
""")

    _foam_file(sysd / "fvSolution", "fvSolution", """
solvers
{
    p
    {
        solver          GAMG;
        smoother        GaussSeidel;
        tolerance       1e-7;
        relTol          0.1;
    }
    "(U|k|omega)"
    {
        solver          smoothSolver;
        smoother        symGaussSeidel;
        tolerance       1e-8;
        relTol          0.1;
        nSweeps         1;
    }
}
SIMPLE
{
    nNonOrthogonalCorrectors 0;
    consistent      yes;
    residualControl { p 1e-5; U 1e-6; "(k|omega)" 1e-6; }
}
relaxationFactors
{
    equations       { U 0.9; "(k|omega)" 0.7; }
}
""")

    _foam_file(const / "transportProperties", "transportProperties", f"""
transportModel  Newtonian;
nu              {preset.nu:.9g};
""")
    _foam_file(const / "turbulenceProperties", "turbulenceProperties", """
simulationType  RAS;
RAS
{
    RASModel        kOmegaSST;
    turbulence      on;
    printCoeffs     off;
}
""")

    def field(name: str, cls: str, dims: str, internal: str, bcs: str) -> None:
        _foam_file(zero / name, name, f"""
dimensions      {dims};
internalField   uniform {internal};
boundaryField
{{
{bcs}
    "proc.*" {{ type processor; value uniform {internal}; }}
}}
""", cls=cls)

    # A uniform initial field: potentialFoam blew up at the rim (|U| ~ 5e7 m/s in one cell).
    field("U", "volVectorField", "[0 1 -1 0 0 0 0]", f"({U:.9g} 0 0)", f"""
    inlet  {{ type fixedValue; value uniform ({U:.9g} 0 0); }}
    outlet {{ type zeroGradient; }}
    sides  {{ type slip; }}
    disc   {{ type noSlip; }}""")
    field("p", "volScalarField", "[0 2 -2 0 0 0 0]", "0", """
    inlet  { type zeroGradient; }
    outlet { type fixedValue; value uniform 0; }
    sides  { type slip; }
    disc   { type zeroGradient; }""")
    field("k", "volScalarField", "[0 2 -2 0 0 0 0]", f"{k:.9g}", f"""
    inlet  {{ type fixedValue; value uniform {k:.9g}; }}
    outlet {{ type inletOutlet; inletValue uniform {k:.9g}; value uniform {k:.9g}; }}
    sides  {{ type slip; }}
    disc   {{ type kqRWallFunction; value uniform {k:.9g}; }}""")
    field("omega", "volScalarField", "[0 0 -1 0 0 0 0]", f"{omega:.9g}", f"""
    inlet  {{ type fixedValue; value uniform {omega:.9g}; }}
    outlet {{ type inletOutlet; inletValue uniform {omega:.9g}; value uniform {omega:.9g}; }}
    sides  {{ type slip; }}
    disc   {{ type omegaWallFunction; value uniform {omega:.9g}; }}""")
    field("nut", "volScalarField", "[0 2 -1 0 0 0 0]", "0", """
    inlet  { type calculated; value uniform 0; }
    outlet { type calculated; value uniform 0; }
    sides  { type calculated; value uniform 0; }
    disc   { type nutUSpaldingWallFunction; value uniform 0; }""")
    (case / "case.foam").touch()
    atomic_write_text(case / "alpha.json", json.dumps({"alpha_deg": alpha, "diameter": D,
                                                       "preset": preset.name}) + "\n")
