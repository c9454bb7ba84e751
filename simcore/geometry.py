"""Disc geometry and moments of inertia.

Two routes to the moments of inertia the flight model needs (per unit mass, m^2, ``I = m J``):

* :func:`inertia_from_mesh` reads a closed triangle mesh (the study's revolved STL files) and
  takes trimesh's principal moments of inertia for unit density divided by the volume, which is
  how the study computed its tables.
* A parametric cross-section, :class:`DiscProfile`, turned into a closed ``(r, z)`` outline by
  :func:`profile_polyline`, revolved into a watertight mesh by :func:`revolve_profile`, or
  integrated exactly as a solid of revolution by :func:`inertia_from_profile`.

:func:`disc_mesh` is the render-ready disc used by the synthetic-footage renderer and the viewer.

Disc frame used throughout: symmetry axis ``+z``, top (dome) toward ``+z``, origin at the centre
of mass. Lengths in metres.
"""

from __future__ import annotations

import logging
import os
from dataclasses import dataclass, fields, replace
from pathlib import Path

import numpy as np
import shapely
import trimesh

logger = logging.getLogger(__name__)

__all__ = [
    "DiscInertia",
    "DiscProfile",
    "inertia_from_mesh",
    "profile_polyline",
    "revolve_profile",
    "inertia_from_profile",
    "disc_mesh",
]

#: Relative difference of the two transverse principal moments above which a mesh is reported
#: (in the log) as not axisymmetric.
_ASYMMETRY_WARNING = 0.01


@dataclass(frozen=True)
class DiscInertia:
    """Mass properties of a disc about its centre of mass.

    Attributes
    ----------
    J_xy : float
        Moment of inertia per unit mass about a diameter, m^2 (mean of the two transverse
        principal moments).
    J_z : float
        Moment of inertia per unit mass about the symmetry axis, m^2 (largest principal moment).
    diameter : float
        Outer diameter, m: twice the largest distance of the geometry from the symmetry axis.
    height : float
        Extent along the symmetry axis, m.
    volume : float
        Volume of the solid, m^3 (positive).
    mass : float or None
        Mass the ``I_*`` values are for, kg; ``None`` when no mass was given.
    I_xy, I_z : float or None
        ``mass * J_xy`` and ``mass * J_z``, kg m^2; ``None`` without a mass.
    axis : tuple of 3 float
        Unit symmetry axis in the geometry's frame (sign arbitrary for meshes).
    source : str
        Where the geometry came from (a file name, ``"<Trimesh>"`` or ``"<profile>"``).
    """

    J_xy: float
    J_z: float
    diameter: float
    height: float
    volume: float
    mass: float | None = None
    I_xy: float | None = None
    I_z: float | None = None
    axis: tuple[float, float, float] = (0.0, 0.0, 1.0)
    source: str = ""

    def with_mass(self, mass: float) -> "DiscInertia":
        """The same geometry with ``I_xy``, ``I_z`` for ``mass`` (kg)."""
        mass = _check_mass(mass)
        return replace(self, mass=mass, I_xy=mass * self.J_xy, I_z=mass * self.J_z)


def _check_mass(mass) -> float:
    try:
        value = float(mass)
    except (TypeError, ValueError):
        raise ValueError(f"mass: expected a positive number of kg, got {mass!r}") from None
    if not np.isfinite(value) or value <= 0.0:
        raise ValueError(f"mass: expected a positive number of kg, got {mass!r}")
    return value


def _load_mesh(path_or_trimesh) -> tuple[trimesh.Trimesh, str]:
    if isinstance(path_or_trimesh, trimesh.Trimesh):
        return path_or_trimesh.copy(), "<Trimesh>"
    if not isinstance(path_or_trimesh, (str, os.PathLike)):
        raise TypeError(
            "path_or_trimesh: expected a path to a mesh file or a trimesh.Trimesh, "
            f"got {type(path_or_trimesh).__name__}"
        )
    path = Path(path_or_trimesh)
    if not path.is_file():
        raise ValueError(f"mesh file {path}: no such file")
    try:
        mesh = trimesh.load_mesh(path)
    except Exception as exc:  # trimesh raises many types for unreadable files
        raise ValueError(f"mesh file {path}: cannot read a triangle mesh ({exc})") from exc
    if isinstance(mesh, trimesh.Scene):
        geometries = list(mesh.geometry.values())
        if len(geometries) != 1:
            raise ValueError(f"mesh file {path}: expected one mesh, found {len(geometries)}")
        mesh = geometries[0]
    if not isinstance(mesh, trimesh.Trimesh):
        raise ValueError(f"mesh file {path}: not a triangle mesh ({type(mesh).__name__})")
    return mesh, str(path)


def _oriented(mesh: trimesh.Trimesh, source: str) -> trimesh.Trimesh:
    """Return ``mesh`` with consistent outward normals, or raise naming ``source``."""
    if len(mesh.faces) == 0:
        raise ValueError(f"mesh {source}: has no faces")
    if not mesh.is_watertight:
        raise ValueError(
            f"mesh {source}: not watertight (open edges or holes); a closed surface is needed "
            "to compute a volume and moments of inertia"
        )
    if not mesh.is_winding_consistent:
        trimesh.repair.fix_winding(mesh)
    # The reference STLs are consistently wound but inward (negative signed volume).
    if mesh.volume < 0.0:
        mesh.invert()
    if not mesh.volume > 0.0:
        raise ValueError(f"mesh {source}: encloses no volume (volume {mesh.volume!r})")
    return mesh


def _inertia_of_oriented_mesh(mesh: trimesh.Trimesh, source: str, mass) -> DiscInertia:
    volume = float(mesh.volume)
    # trimesh's default density is 1, so its moments are volume-weighted: dividing by the
    # volume gives moments per unit mass.
    components = np.asarray(mesh.principal_inertia_components, dtype=float) / volume
    vectors = np.asarray(mesh.principal_inertia_vectors, dtype=float)
    order = np.argsort(components)
    J_z = float(components[order[2]])
    transverse = components[order[:2]]
    J_xy = float(np.mean(transverse))
    asymmetry = float(abs(transverse[1] - transverse[0]) / J_xy)
    if asymmetry > _ASYMMETRY_WARNING:
        logger.warning(
            "mesh %s: transverse moments differ by %.1f %% (not axisymmetric); J_xy is their mean",
            source, 100 * asymmetry,
        )
    axis = vectors[order[2]] / np.linalg.norm(vectors[order[2]])
    axis = axis * np.sign(axis[np.argmax(np.abs(axis))])  # the eigenvector's sign is arbitrary
    relative = np.asarray(mesh.vertices, dtype=float) - np.asarray(mesh.center_mass, dtype=float)
    along = relative @ axis
    radial = np.linalg.norm(relative - along[:, None] * axis, axis=1)
    inertia = DiscInertia(
        J_xy=J_xy,
        J_z=J_z,
        diameter=float(2.0 * radial.max()),
        height=float(along.max() - along.min()),
        volume=volume,
        axis=tuple(float(c) for c in axis),
        source=source,
    )
    return inertia if mass is None else inertia.with_mass(mass)


def inertia_from_mesh(path_or_trimesh, *, mass: float | None = None) -> DiscInertia:
    """Moments of inertia per unit mass of a closed disc mesh.

    The mesh is taken as a homogeneous solid. Inward-facing normals (negative signed volume, as
    in the reference STLs) are inverted and inconsistent winding is repaired before the mass
    properties are computed. The symmetry axis is the principal axis with the largest moment.

    Parameters
    ----------
    path_or_trimesh : str, os.PathLike or trimesh.Trimesh
        A mesh file readable by trimesh (STL, OBJ, PLY, ...) in metres, or a mesh (not modified).
    mass : float, optional
        Disc mass, kg; when given, ``I_xy`` and ``I_z`` (kg m^2) are filled in.

    Returns
    -------
    DiscInertia
        ``J_xy`` (mean of the two smaller principal moments), ``J_z`` (largest), m^2, plus
        diameter, height and volume of the mesh.

    Raises
    ------
    ValueError
        If the file is missing or unreadable, or the mesh is not watertight or has no volume;
        the message names the file.
    """
    if mass is not None:
        mass = _check_mass(mass)
    mesh, source = _load_mesh(path_or_trimesh)
    mesh = _oriented(mesh, source)
    return _inertia_of_oriented_mesh(mesh, source, mass)


# --------------------------------------------------------------------------------------------
# Parametric cross-section


@dataclass(frozen=True)
class DiscProfile:
    """Parametric cross-section of a golf disc (a distance driver by default), metres.

    The outline, in the ``(r, z)`` half-plane: a parabolic dome across the top, a rounded nose
    at the outer edge, an outer wall bevelled inward down to the rim foot, a flat rim bottom with
    rounded corners, a vertical inner rim wall, and a flight plate of constant thickness whose
    underside follows the dome. The defaults resemble a distance driver (the study's Wraith):
    they give J_xy = 3.73e-3 m^2 and J_z = 7.41e-3 m^2, within 1 % of the Wraith's mesh.

    Attributes
    ----------
    diameter : float
        Outer diameter, m.
    rim_width : float
        Radial width of the rim, from the outer edge to the inner rim wall, m.
    rim_depth : float
        Height of the inner rim wall: from the rim bottom to the underside of the flight plate, m.
    dome_height : float
        Rise of the top surface from the outer edge to the centre, m.
    plate_thickness : float
        Thickness of the flight plate, m.
    nose_radius : float
        Radius of the rounding of the outer edge (the nose), m.
    bevel : float
        How far the rim foot's outer corner sits inward of the outer edge, m.
    foot_radius : float
        Radius of the rounding of both corners of the rim bottom, m.
    """

    diameter: float = 0.211
    rim_width: float = 0.021
    rim_depth: float = 0.0125
    dome_height: float = 0.006
    plate_thickness: float = 0.002
    nose_radius: float = 0.002
    bevel: float = 0.012
    foot_radius: float = 0.003

    def __post_init__(self):
        for field in fields(self):
            value = getattr(self, field.name)
            if not isinstance(value, (int, float, np.floating, np.integer)) or not np.isfinite(value):
                raise ValueError(f"DiscProfile.{field.name}: expected a finite number of metres, got {value!r}")
            allow_zero = field.name in ("dome_height", "nose_radius", "bevel", "foot_radius")
            if value < 0.0 or (value == 0.0 and not allow_zero):
                raise ValueError(f"DiscProfile.{field.name}: must be {'>= 0' if allow_zero else '> 0'}, got {value!r}")
        radius = self.diameter / 2.0
        if self.rim_width >= radius:
            raise ValueError(f"DiscProfile.rim_width: must be less than the radius {radius}, got {self.rim_width}")
        if self.bevel >= self.rim_width:
            raise ValueError(f"DiscProfile.bevel: must be less than rim_width {self.rim_width}, got {self.bevel}")

    def scaled(self, diameter: float) -> "DiscProfile":
        """The same shape scaled uniformly to ``diameter`` (m)."""
        if not np.isfinite(diameter) or diameter <= 0.0:
            raise ValueError(f"diameter: expected a positive number of metres, got {diameter!r}")
        factor = float(diameter) / self.diameter
        return DiscProfile(**{f.name: getattr(self, f.name) * factor for f in fields(self)})


def _unit(vector: np.ndarray) -> np.ndarray:
    return vector / np.linalg.norm(vector)


def _fillet(corner, incoming, outgoing, radius, points) -> tuple[np.ndarray, float]:
    """Arc rounding a polyline corner.

    Returns the arc's points, shape (points + 1, 2), from the tangent point on the incoming
    segment to the one on the outgoing segment, and the tangent distance from the corner.
    """
    incoming, outgoing = _unit(incoming), _unit(outgoing)
    turn = np.arccos(np.clip(incoming @ outgoing, -1.0, 1.0))
    if radius == 0.0 or turn < 1e-12:
        return corner[None, :].copy(), 0.0
    tangent_distance = radius * np.tan(turn / 2.0)
    side = np.sign(incoming[0] * outgoing[1] - incoming[1] * outgoing[0])
    normal = side * np.array([-incoming[1], incoming[0]])
    start = corner - incoming * tangent_distance
    centre = start + normal * radius
    start_angle = np.arctan2(*(start - centre)[::-1])
    angles = start_angle + side * turn * np.linspace(0.0, 1.0, points + 1)
    arc = centre + radius * np.column_stack([np.cos(angles), np.sin(angles)])
    return arc, tangent_distance


def _outline(profile: DiscProfile, edge: float, arc_points: int, surface_points: int) -> np.ndarray:
    """Outline with the sharp nose corner (before rounding) at radius ``edge``; z = 0 at the rim bottom."""
    radius = profile.diameter / 2.0
    h = profile.dome_height
    inner = radius - profile.rim_width

    def dome(r):  # rise of the top surface above the nose corner, m
        return h * (1.0 - (r / edge) ** 2)

    # Shoulder height (top surface at the nose corner) such that the plate underside meets the
    # inner rim wall at rim_depth above the rim bottom.
    shoulder = profile.rim_depth + profile.plate_thickness - dome(inner)

    nose = np.array([edge, shoulder])
    foot_outer = np.array([radius - profile.bevel, 0.0])
    foot_inner = np.array([inner, 0.0])
    wall_top = np.array([inner, profile.rim_depth])
    dome_tangent = np.array([1.0, -2.0 * h / edge])

    nose_arc, nose_cut = _fillet(nose, dome_tangent, foot_outer - nose, profile.nose_radius, arc_points)
    outer_arc, outer_cut = _fillet(foot_outer, foot_outer - nose, foot_inner - foot_outer, profile.foot_radius, arc_points)
    inner_arc, inner_cut = _fillet(foot_inner, foot_inner - foot_outer, wall_top - foot_inner, profile.foot_radius, arc_points)
    wall_length = np.linalg.norm(foot_outer - nose)
    if nose_cut + outer_cut > wall_length or outer_cut + inner_cut > profile.rim_width - profile.bevel \
            or inner_cut > profile.rim_depth or nose_cut > edge - inner:
        raise ValueError(
            "DiscProfile: nose_radius/foot_radius too large for the rim "
            f"(outer wall {wall_length:.4g} m, rim bottom {profile.rim_width - profile.bevel:.4g} m)"
        )

    # The nose rounding starts on the dome's tangent line at the corner; the dome's curvature
    # makes that a sub-micrometre step from the dome itself.
    top_r = np.linspace(0.0, nose_arc[0, 0], surface_points + 1)[:-1]
    top = np.column_stack([top_r, shoulder + dome(top_r)])
    under_r = np.linspace(inner, 0.0, surface_points + 1)
    underside = np.column_stack([under_r, shoulder - profile.plate_thickness + dome(under_r)])
    return np.vstack([top, nose_arc, outer_arc, inner_arc, underside])


def profile_polyline(profile: DiscProfile | None = None, *, arc_points: int = 8, surface_points: int = 32) -> np.ndarray:
    """Closed outline of the disc cross-section in the ``(r, z)`` half-plane.

    Parameters
    ----------
    profile : DiscProfile, optional
        The shape; the default distance driver if omitted.
    arc_points : int
        Segments per rounded corner.
    surface_points : int
        Segments across the dome and across the flight plate underside.

    Returns
    -------
    ndarray, shape (M, 2), metres
        ``(r, z)`` vertices, ``r >= 0``. The first vertex is the top centre and the last the
        centre of the plate underside, both on the axis (``r = 0``); the outline closes along the
        axis from the last vertex back to the first (the first vertex is not repeated). Traversal
        is clockwise in the ``(r, z)`` plane (outward along the top first). ``z = 0`` is at the
        height of the centre of mass of the solid of revolution, the dome toward ``+z``.

    Raises
    ------
    ValueError
        If the parameters give a self-intersecting outline or roundings that do not fit.
    """
    profile = DiscProfile() if profile is None else profile
    if not isinstance(profile, DiscProfile):
        raise TypeError(f"profile: expected a DiscProfile, got {type(profile).__name__}")
    for name, value in (("arc_points", arc_points), ("surface_points", surface_points)):
        if int(value) != value or value < 1:
            raise ValueError(f"{name}: expected a positive integer, got {value!r}")
    radius = profile.diameter / 2.0
    # The nose rounding cuts into the sharp corner of the top and the bevelled outer wall;
    # place that corner outside the radius so the rounded outline reaches the diameter.
    edge = radius
    for _ in range(20):
        rz = _outline(profile, edge, arc_points, surface_points)
        shortfall = radius - rz[:, 0].max()
        if abs(shortfall) < 1e-10 * radius:
            break
        edge += shortfall
    keep = np.r_[True, np.linalg.norm(np.diff(rz, axis=0), axis=1) > 1e-12]
    rz = rz[keep]
    if not shapely.Polygon(rz).is_valid:
        raise ValueError(f"DiscProfile: the parameters give a self-intersecting cross-section: {profile}")
    moments = _revolved_moments(rz)
    rz[:, 1] -= moments["z"]
    return rz


# --------------------------------------------------------------------------------------------
# Solids of revolution


def _check_rz(rz, name: str = "rz") -> np.ndarray:
    array = np.asarray(rz, dtype=float)
    if array.ndim != 2 or array.shape[1] != 2:
        raise ValueError(f"{name}: expected an array of shape (M, 2) of (r, z) metres, got shape {array.shape}")
    if not np.all(np.isfinite(array)):
        raise ValueError(f"{name}: contains non-finite values")
    if len(array) > 1 and np.array_equal(array[0], array[-1]):
        array = array[:-1]
    keep = np.r_[True, np.linalg.norm(np.diff(array, axis=0), axis=1) > 0.0]
    array = array[keep]
    if len(array) < 3:
        raise ValueError(f"{name}: need at least 3 distinct vertices, got {len(array)}")
    if np.any(array[:, 0] < 0.0):
        raise ValueError(f"{name}: r must be >= 0 (the outline lies in the half-plane r >= 0); row {int(np.argmax(array[:, 0] < 0))} has r < 0")
    polygon = shapely.Polygon(array)
    if not polygon.is_valid or polygon.area <= 0.0:
        raise ValueError(f"{name}: the outline is not a simple closed polygon with area (self-intersecting or degenerate)")
    return array


def _counter_clockwise(rz: np.ndarray) -> np.ndarray:
    r, z = rz[:, 0], rz[:, 1]
    signed_area = 0.5 * np.sum(r * np.roll(z, -1) - np.roll(r, -1) * z)
    return rz if signed_area > 0 else rz[::-1].copy()


# Gauss-Legendre nodes on [0, 1]: exact for the polynomial edge integrals below (degree <= 7).
_GL_X, _GL_W = np.polynomial.legendre.leggauss(4)
_GL_X, _GL_W = (_GL_X + 1.0) / 2.0, _GL_W / 2.0


def _area_moment(rz: np.ndarray, p: int, q: int) -> float:
    """Integral of r^p z^q over the polygon (any orientation: sign follows it), by Green's theorem."""
    start, end = rz, np.roll(rz, -1, axis=0)
    r = start[:, 0, None] + (end[:, 0] - start[:, 0])[:, None] * _GL_X
    z = start[:, 1, None] + (end[:, 1] - start[:, 1])[:, None] * _GL_X
    dz = (end[:, 1] - start[:, 1])[:, None]
    return float(np.sum(_GL_W * r ** (p + 1) * z**q * dz) / (p + 1))


def _revolved_moments(rz: np.ndarray) -> dict[str, float]:
    """Volume, centroid height and moments per unit mass of the solid of revolution of ``rz``."""
    weight = _area_moment(rz, 1, 0)  # integral of r dA; the volume is 2 pi times it
    mean = lambda p, q: _area_moment(rz, p + 1, q) / weight  # noqa: E731  volume average of r^p z^q
    z_c = mean(0, 1)
    r2 = mean(2, 0)
    return {
        "volume": abs(2.0 * np.pi * weight),
        "z": z_c,
        "J_z": r2,
        "J_xy": 0.5 * r2 + mean(0, 2) - z_c**2,
    }


def revolve_profile(rz, sections: int = 64) -> trimesh.Trimesh:
    """Revolve a closed ``(r, z)`` outline about the ``z`` axis into a watertight mesh.

    Parameters
    ----------
    rz : array_like, shape (M, 2), metres
        Vertices of a simple polygon in the half-plane ``r >= 0``, either orientation, closed
        implicitly (a repeated first vertex is accepted). Vertices with ``r == 0`` must be
        consecutive (one stretch along the axis, or a single point on it); they become single
        vertices of the mesh.
    sections : int
        Number of angular sections (>= 3).

    Returns
    -------
    trimesh.Trimesh
        Watertight, consistently wound with outward normals (positive volume), symmetry axis
        ``+z``; the coordinates are those of ``rz`` (``x = r cos(theta)``, ``y = r sin(theta)``,
        ``z = z``), not re-centred.

    Raises
    ------
    ValueError
        If ``rz`` is not a simple polygon in ``r >= 0``, touches the axis in separate places,
        or ``sections`` is not an integer >= 3.
    """
    if isinstance(sections, bool) or int(sections) != sections or sections < 3:
        raise ValueError(f"sections: expected an integer >= 3, got {sections!r}")
    sections = int(sections)
    rz = _counter_clockwise(_check_rz(rz))
    on_axis = rz[:, 0] == 0.0
    if on_axis.any():
        if on_axis.all():
            raise ValueError("rz: every vertex lies on the axis")
        # Rotate so the outline starts right after the stretch on the axis, then keep only
        # that stretch's two ends (interior axis vertices would be unused by any face).
        first_off = int(np.argmax(~on_axis & np.roll(on_axis, 1)))
        rz, on_axis = np.roll(rz, -first_off, axis=0), np.roll(on_axis, -first_off)
        axis_run = np.flatnonzero(on_axis)
        if axis_run[0] != len(rz) - len(axis_run) or np.any(np.diff(axis_run) != 1):
            raise ValueError("rz: the outline touches the axis (r = 0) in more than one place")
        keep = ~on_axis
        keep[axis_run[0]] = keep[axis_run[-1]] = True
        rz, on_axis = rz[keep], on_axis[keep]

    theta = np.linspace(0.0, 2.0 * np.pi, sections, endpoint=False)
    index = np.empty((len(rz), sections), dtype=np.int64)
    vertices = []
    count = 0
    for i, (r, z) in enumerate(rz):
        if on_axis[i]:
            vertices.append(np.array([[0.0, 0.0, z]]))
            index[i] = count
            count += 1
        else:
            vertices.append(np.column_stack([r * np.cos(theta), r * np.sin(theta), np.full(sections, z)]))
            index[i] = count + np.arange(sections)
            count += sections
    vertices = np.vstack(vertices)

    faces = []
    nxt = np.roll(np.arange(sections), -1)
    for i in range(len(rz)):
        j = (i + 1) % len(rz)
        if on_axis[i] and on_axis[j]:
            continue
        a, b = index[i], index[j]  # a, b: section k; a[nxt], b[nxt]: section k + 1
        # For a counter-clockwise outline, (a, a+, b+) / (a, b+, b) face outward.
        if not on_axis[i]:
            faces.append(np.column_stack([a, a[nxt], b[nxt]]))
        if not on_axis[j]:
            faces.append(np.column_stack([a, b[nxt], b]))
    mesh = trimesh.Trimesh(vertices=vertices, faces=np.vstack(faces), process=False)
    if mesh.volume < 0.0:  # defensive: never expected for a counter-clockwise outline
        mesh.invert()
    return mesh


def inertia_from_profile(
    profile: DiscProfile | np.ndarray | None = None,
    *,
    mass: float | None = None,
    sections: int | None = None,
) -> DiscInertia:
    """Moments of inertia per unit mass of a disc given by its cross-section.

    Parameters
    ----------
    profile : DiscProfile or array_like, shape (M, 2), optional
        A parametric profile (default: the default :class:`DiscProfile`) or a closed ``(r, z)``
        outline in metres as accepted by :func:`revolve_profile`.
    mass : float, optional
        Disc mass, kg, to fill in ``I_xy`` and ``I_z``.
    sections : int, optional
        ``None`` (default): exact integrals over the solid of revolution of the polygonal
        outline. An integer: revolve into a mesh with that many sections and use
        :func:`inertia_from_mesh`, as the study did with its revolved spline.

    Returns
    -------
    DiscInertia
        About the centre of mass; ``axis`` is ``+z``.
    """
    if mass is not None:
        mass = _check_mass(mass)
    rz = profile_polyline(profile) if profile is None or isinstance(profile, DiscProfile) else _check_rz(profile, "profile")
    if sections is not None:
        return _inertia_of_oriented_mesh(revolve_profile(rz, sections), "<profile>", mass)
    moments = _revolved_moments(rz)
    inertia = DiscInertia(
        J_xy=moments["J_xy"],
        J_z=moments["J_z"],
        diameter=float(2.0 * rz[:, 0].max()),
        height=float(np.ptp(rz[:, 1])),
        volume=moments["volume"],
        source="<profile>",
    )
    return inertia if mass is None else inertia.with_mass(mass)


def disc_mesh(diameter: float = 0.211, *, sections: int = 64, profile: DiscProfile | None = None) -> trimesh.Trimesh:
    """Render-ready mesh of a disc.

    Parameters
    ----------
    diameter : float
        Outer diameter, m; the profile is scaled uniformly to it.
    sections : int
        Angular sections (>= 3).
    profile : DiscProfile, optional
        Shape to scale; the default distance driver if omitted.

    Returns
    -------
    trimesh.Trimesh
        Watertight, outward normals, in the disc body frame: origin at the centre of mass,
        symmetry axis ``+z``, top (dome) toward ``+z``. ``mesh.vertices`` (V, 3) m,
        ``mesh.faces`` (F, 3) int, ``mesh.vertex_normals`` (V, 3) for shading.
    """
    profile = (DiscProfile() if profile is None else profile).scaled(diameter)
    return revolve_profile(profile_polyline(profile), sections)
