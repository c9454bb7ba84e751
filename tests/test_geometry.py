"""Disc geometry and inertia: reference meshes, exact solids of revolution, the parametric profile."""

from pathlib import Path

import numpy as np
import pytest
import shapely
import trimesh
from hypothesis import given, settings
from hypothesis import strategies as st

from simcore.geometry import (
    DiscInertia,
    DiscProfile,
    disc_mesh,
    inertia_from_mesh,
    inertia_from_profile,
    profile_polyline,
    revolve_profile,
)




def annulus(inner, outer, z0, z1):
    """Rectangle outline r in [inner, outer], z in [z0, z1] (a solid cylinder for inner = 0)."""
    return np.array([[inner, z0], [outer, z0], [outer, z1], [inner, z1]], dtype=float)


def polygon_prism_inertia(inner, outer, height, sections):
    """Exact volume and J_xy, J_z of a regular-polygon annulus prism (circumradii inner, outer).

    A regular N-gon of circumradius rho has area N rho^2 sin(2 pi/N) / 2 and polar moment
    area * rho^2 (2 + cos(2 pi/N)) / 6; its in-plane second moments are isotropic.
    """
    s, c = np.sin(2 * np.pi / sections), np.cos(2 * np.pi / sections)
    area = lambda rho: sections * rho**2 * s / 2  # noqa: E731
    polar = lambda rho: area(rho) * rho**2 * (2 + c) / 6  # noqa: E731
    J_z = (polar(outer) - polar(inner)) / (area(outer) - area(inner))
    return (area(outer) - area(inner)) * height, J_z / 2 + height**2 / 12, J_z


# ------------------------------------------------------------------ reference meshes


def test_dd2_mesh_matches_the_published_inertia(reference):
    inertia = inertia_from_mesh(reference / "discs" / "dd2.stl", mass=0.175)
    assert inertia.J_xy == pytest.approx(3.755e-3, rel=5e-3)
    assert inertia.J_z == pytest.approx(7.465e-3, rel=5e-3)
    assert inertia.diameter == pytest.approx(0.211, abs=1e-3)
    assert inertia.volume > 0
    assert inertia.I_xy == pytest.approx(0.175 * inertia.J_xy)
    assert inertia.I_z == pytest.approx(0.175 * inertia.J_z)
    assert abs(inertia.axis[2]) == pytest.approx(1.0, abs=1e-6)


def test_inward_normals_are_oriented_without_touching_the_input(reference):
    mesh = trimesh.load_mesh(reference / "discs" / "cd1.stl")
    assert mesh.volume < 0  # the reference files are wound inward
    inertia = inertia_from_mesh(mesh)
    assert mesh.volume < 0
    assert inertia.volume == pytest.approx(-mesh.volume)
    assert 0.0035 < inertia.J_xy < 0.0040 and 0.0070 < inertia.J_z < 0.0080


def test_inverted_and_outward_meshes_agree():
    mesh = revolve_profile(annulus(0.08, 0.1, -0.01, 0.01), sections=48)
    inverted = mesh.copy()
    inverted.invert()
    a, b = inertia_from_mesh(mesh), inertia_from_mesh(inverted)
    assert a.volume > 0 and b.volume == pytest.approx(a.volume)
    assert (b.J_xy, b.J_z) == pytest.approx((a.J_xy, a.J_z), rel=1e-12)


def test_open_mesh_is_refused_naming_the_file(tmp_path):
    mesh = revolve_profile(annulus(0.0, 0.1, 0.0, 0.02), sections=16)
    holed = trimesh.Trimesh(mesh.vertices, mesh.faces[1:], process=False)
    path = tmp_path / "holed_disc.stl"
    holed.export(path)
    with pytest.raises(ValueError, match="holed_disc.stl.*not watertight"):
        inertia_from_mesh(path)


def test_missing_file_and_bad_mass_are_refused(tmp_path):
    with pytest.raises(ValueError, match="nope.stl"):
        inertia_from_mesh(tmp_path / "nope.stl")
    mesh = revolve_profile(annulus(0.0, 0.1, 0.0, 0.02), sections=16)
    with pytest.raises(ValueError, match="mass"):
        inertia_from_mesh(mesh, mass=-1.0)
    with pytest.raises(TypeError, match="path_or_trimesh"):
        inertia_from_mesh(42)


# ------------------------------------------------------------------ solids of revolution


@pytest.mark.parametrize("inner", [0.0, 0.06])
def test_revolved_annulus_matches_the_exact_prism(inner):
    outer, z0, z1, sections = 0.1, -0.004, 0.011, 40
    mesh = revolve_profile(annulus(inner, outer, z0, z1), sections=sections)
    assert mesh.is_watertight and mesh.is_winding_consistent and mesh.volume > 0
    volume, J_xy, J_z = polygon_prism_inertia(inner, outer, z1 - z0, sections)
    inertia = inertia_from_mesh(mesh)
    assert inertia.volume == pytest.approx(volume, rel=1e-10)
    assert inertia.J_xy == pytest.approx(J_xy, rel=1e-9)
    assert inertia.J_z == pytest.approx(J_z, rel=1e-9)
    assert inertia.height == pytest.approx(z1 - z0)
    assert inertia.diameter == pytest.approx(2 * outer)


@settings(max_examples=40, deadline=None)
@given(
    inner=st.floats(0.0, 0.1),
    width=st.floats(1e-3, 0.1),
    height=st.floats(1e-3, 0.05),
    z0=st.floats(-0.05, 0.05),
    sections=st.integers(3, 96),
    reverse=st.booleans(),
)
def test_revolved_rectangles_are_closed_and_exact(inner, width, height, z0, sections, reverse):
    rz = annulus(inner, inner + width, z0, z0 + height)
    rz = rz[::-1] if reverse else rz
    mesh = revolve_profile(rz, sections=sections)
    assert mesh.is_watertight and mesh.is_winding_consistent
    volume, J_xy, J_z = polygon_prism_inertia(inner, inner + width, height, sections)
    assert mesh.volume == pytest.approx(volume, rel=1e-9)
    exact = inertia_from_profile(rz)  # the smooth solid: the analytic cylinder formulas
    a, b = inner, inner + width
    assert exact.J_z == pytest.approx((a**2 + b**2) / 2, rel=1e-9)
    assert exact.J_xy == pytest.approx((a**2 + b**2) / 4 + height**2 / 12, rel=1e-9)
    assert exact.volume == pytest.approx(np.pi * (b**2 - a**2) * height, rel=1e-9)


def test_exact_profile_inertia_of_a_cone():
    radius, height = 0.1, 0.03
    rz = np.array([[0.0, 0.0], [radius, 0.0], [0.0, height]])
    inertia = inertia_from_profile(rz)
    assert inertia.J_z == pytest.approx(3 * radius**2 / 10)
    assert inertia.J_xy == pytest.approx(3 * radius**2 / 20 + 3 * height**2 / 80)
    mesh = revolve_profile(rz, sections=32)
    assert mesh.is_watertight and mesh.volume > 0


def test_axis_vertices_collapse_and_a_closing_vertex_is_accepted():
    rz = np.array([[0.0, 0.0], [0.1, 0.0], [0.1, 0.02], [0.0, 0.02], [0.0, 0.01], [0.0, 0.0]])
    mesh = revolve_profile(rz, sections=12)
    assert mesh.is_watertight and mesh.volume > 0
    assert len(mesh.vertices) == 2 * 12 + 2


@pytest.mark.parametrize(
    ("rz", "sections", "match"),
    [
        (annulus(0.0, 0.1, 0.0, 0.02), 2, "sections"),
        (np.array([[-0.01, 0.0], [0.1, 0.0], [0.1, 0.02]]), 16, "r must be >= 0"),
        (np.array([[0.0, 0.0], [0.1, 0.02], [0.1, 0.0], [0.0, 0.02]]), 16, "simple"),
        (np.array([[0.0, 0.0], [0.1, 0.0], [0.0, 0.01], [0.1, 0.02], [0.0, 0.03], [0.2, 0.03], [0.2, -0.01]]), 16,
         "touches the axis"),
        (np.zeros((4, 3)), 16, r"shape \(M, 2\)"),
        (np.array([[0.0, 0.0], [0.1, np.nan], [0.1, 0.02]]), 16, "non-finite"),
    ],
)
def test_bad_outlines_are_refused(rz, sections, match):
    with pytest.raises(ValueError, match=match):
        revolve_profile(rz, sections=sections)


# ------------------------------------------------------------------ parametric disc


def test_default_profile_is_a_distance_driver_outline():
    profile = DiscProfile()
    rz = profile_polyline(profile)
    assert rz.ndim == 2 and rz.shape[1] == 2
    assert np.all(rz[:, 0] >= 0) and rz[0, 0] == 0 and rz[-1, 0] == 0
    assert rz[:, 0].max() == pytest.approx(profile.diameter / 2, abs=1e-9)
    assert shapely.Polygon(rz).is_valid
    # dome up: the highest point is the top centre, the lowest is on the rim
    assert np.argmax(rz[:, 1]) == 0
    assert rz[np.argmin(rz[:, 1]), 0] > profile.diameter / 2 - profile.rim_width
    # rim depth: from the rim bottom to the plate underside at the inner wall
    inner_wall = np.isclose(rz[:, 0], profile.diameter / 2 - profile.rim_width)
    assert rz[inner_wall, 1].max() - rz[:, 1].min() == pytest.approx(profile.rim_depth)


def test_default_profile_inertia_resembles_the_wraith():
    inertia = inertia_from_profile(mass=0.175)
    assert inertia.J_xy == pytest.approx(3.755e-3, rel=0.01)
    assert inertia.J_z == pytest.approx(7.465e-3, rel=0.01)
    assert inertia.I_z == pytest.approx(0.175 * inertia.J_z)
    meshed = inertia_from_profile(sections=512)
    assert (meshed.J_xy, meshed.J_z) == pytest.approx((inertia.J_xy, inertia.J_z), rel=1e-4)
    assert meshed.volume == pytest.approx(inertia.volume, rel=1e-4)


def test_disc_mesh_is_centred_closed_and_dome_up():
    mesh = disc_mesh(diameter=0.27, sections=48)
    assert isinstance(mesh, trimesh.Trimesh)
    assert mesh.is_watertight and mesh.is_winding_consistent and mesh.volume > 0
    np.testing.assert_allclose(mesh.center_mass, 0.0, atol=1e-4 * 0.27)
    assert np.ptp(mesh.vertices[:, 0]) == pytest.approx(0.27)
    top = mesh.vertices[np.argmax(mesh.vertices[:, 2])]
    assert np.hypot(top[0], top[1]) == pytest.approx(0.0, abs=1e-12)
    assert mesh.vertex_normals.shape == mesh.vertices.shape


def test_scaling_the_profile_scales_the_inertia():
    small = inertia_from_profile(DiscProfile())
    large = inertia_from_profile(DiscProfile().scaled(0.25))
    factor = 0.25 / 0.211
    assert large.diameter == pytest.approx(0.25)
    assert (large.J_xy, large.J_z) == pytest.approx((small.J_xy * factor**2, small.J_z * factor**2), rel=1e-9)
    assert large.volume == pytest.approx(small.volume * factor**3, rel=1e-9)


@pytest.mark.parametrize(
    ("changes", "match"),
    [
        ({"diameter": -0.2}, "diameter"),
        ({"rim_depth": 0.0}, "rim_depth"),
        ({"bevel": 0.03}, "bevel"),
        ({"rim_width": 0.2}, "rim_width"),
        ({"nose_radius": float("nan")}, "nose_radius"),
    ],
)
def test_bad_profiles_are_refused(changes, match):
    with pytest.raises(ValueError, match=match):
        DiscProfile(**changes)


def test_roundings_that_do_not_fit_are_refused():
    with pytest.raises(ValueError, match="too large"):
        profile_polyline(DiscProfile(foot_radius=0.02))


def test_inertia_result_is_frozen():
    inertia = inertia_from_profile()
    assert isinstance(inertia, DiscInertia) and inertia.mass is None and inertia.I_z is None
    with pytest.raises(AttributeError):
        inertia.J_z = 1.0  # type: ignore[misc]
    assert inertia.with_mass(0.17).I_xy == pytest.approx(0.17 * inertia.J_xy)
