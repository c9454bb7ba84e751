"""The whole CFD chain with OpenFOAM on the ``smoke`` preset: case, mesh, solve, collect, fly.

A flattened ellipsoid (thick enough for the smoke preset's 6.6 mm surface cells) at 0 and 10
degrees, plus one angle whose surface file is broken and one whose solver settings make it
diverge, on purpose. About a minute on two cores.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import trimesh
import yaml

from simcore import ReleaseParameters, Wind, load_disc, simulate
from trackkit import aero
from trackkit.cli import main

_missing = aero.openfoam_missing()
pytestmark = [
    pytest.mark.openfoam,
    pytest.mark.slow,
    pytest.mark.skipif(_missing is not None, reason=f"OpenFOAM smoke chain skipped: {_missing}"),
]


@pytest.fixture(scope="module")
def smoke_sweep(tmp_path_factory):
    root = tmp_path_factory.mktemp("aero")
    mesh = trimesh.creation.icosphere(subdivisions=4)
    mesh.apply_scale([0.1055, 0.1055, 0.012])
    mesh.invert()  # inward normals, like the reference STLs
    stl = root / "ellipsoid.stl"
    mesh.export(stl)
    out = root / "sweep"
    code = main(["aero", "case", str(stl), "--out", str(out), "--preset", "smoke", "--alphas", "0,5,10,15"])
    assert code == 0
    # Break the 5-degree case: its angle must fail with a message and the others must survive.
    (out / aero.angle_dirname(5.0) / "constant" / "triSurface" / "disc.stl").write_text("solid broken\n")
    # Make the 15-degree case diverge: plain SIMPLE without under-relaxation blows up in a few
    # iterations.
    solution = out / aero.angle_dirname(15.0) / "system" / "fvSolution"
    text = solution.read_text()
    assert "consistent      yes;" in text and "U 0.9;" in text
    solution.write_text(text.replace("consistent      yes;", "consistent      no;")
                        .replace("U 0.9;", "U 1.0;"))
    code = main(["aero", "run", str(out), "--nice", "19"])
    return stl, out, code


def test_smoke_chain_runs_and_reports_per_angle(smoke_sweep):
    _, out, code = smoke_sweep
    assert code == 1  # one angle failed
    results = {r.alpha: r for r in aero.sweep_results(out)}
    assert results[0.0].status == "converged", results[0.0].message
    assert results[10.0].status == "converged", results[10.0].message
    assert results[5.0].status == "failed"
    assert "failed" in results[5.0].message and "log." in results[5.0].message
    assert results[15.0].status == "diverged", results[15.0].message
    assert "diverged" in results[15.0].message
    assert results[0.0].cells > 5000 and results[0.0].residuals
    report = (out / "report.md").read_text()
    assert "| 5 | failed |" in report


def test_smoke_coefficients_have_the_tables_signs(smoke_sweep):
    _, out, _ = smoke_sweep
    results = {r.alpha: r for r in aero.sweep_results(out)}
    # A body symmetric about its mid-plane: no lift at 0; nose-up lift and moment at +10
    # (the study's sign conventions: lift +z, pitch about +y, nose-up positive).
    assert abs(results[0.0].Cl) < 0.05
    assert results[10.0].Cl > 0.15
    assert results[10.0].Cm > 0.02
    assert 0.005 < results[0.0].Cd < results[10.0].Cd < 0.3


def test_smoke_resume_never_reruns_converged_angles(smoke_sweep):
    _, out, _ = smoke_sweep
    case = out / aero.angle_dirname(0.0)
    before = (case / "log.simpleFoam").stat().st_mtime_ns
    results = aero.run_sweeps(out, alphas=[0.0, 10.0])[out]
    assert [r.status for r in results if r.alpha in (0.0, 10.0)] == ["converged", "converged"]
    assert (case / "log.simpleFoam").stat().st_mtime_ns == before
    assert not (case / "log.simpleFoam.1").exists()


def test_smoke_collect_and_fly(smoke_sweep, tmp_path):
    _, out, _ = smoke_sweep
    disc_file = tmp_path / "ellipsoid.yaml"
    code = main(["aero", "collect", str(out), "--out", str(disc_file), "--fill", "dd2"])
    assert code == 1  # collected, but the broken angle was left out
    data = yaml.safe_load(disc_file.read_text())
    assert data["cfd_alpha"] == [0.0, 10.0] and data["fill_source"] == "library:dd2"
    disc = load_disc(disc_file)
    cl, _, _ = disc.coefficients(np.radians([0.0, 10.0]))
    results = {r.alpha: r for r in aero.sweep_results(out)}
    assert cl == pytest.approx([results[0.0].Cl, results[10.0].Cl], abs=1e-4)
    release = ReleaseParameters.from_degrees(speed=24.7, spin=138.0, pitch=15.5, roll=21.8,
                                             nose=0.0, yaw=-31.6)
    flight = simulate(disc, release, Wind.from_degrees(4.8, 0.0))
    assert math.isfinite(flight.length) and 10.0 < flight.length < 200.0
    # and the project's CLI flies the file as it is
    assert main(["simulate", "--disc", str(disc_file), "--speed", "24.7", "--spin", "138",
                 "--pitch", "15.5", "--roll", "21.8", "--yaw", "-31.6", "--json"]) == 0


def test_settled_run_is_asked_to_stop_early(tmp_path):
    mesh = trimesh.creation.icosphere(subdivisions=3)
    mesh.apply_scale([0.1055, 0.1055, 0.012])
    mesh.export(tmp_path / "e.stl")
    preset = aero.PRESETS["smoke"].with_(iterations=400, write_interval=400, min_iterations=40)
    sweep = aero.write_case(tmp_path / "e.stl", tmp_path / "s", preset=preset, alphas=[0])
    result = aero.run_sweeps(sweep, settings=aero.RunSettings(nice=19, poll=0.5))[sweep.root][0]
    assert result.status == "converged", result.message
    assert 40 <= result.iterations < 400
    log = (sweep.case_dir(0) / "log.simpleFoam").read_text()
    assert "SIMPLE solution converged" not in log  # stopped on the coefficients, not on SIMPLE's residuals
    control = (sweep.case_dir(0) / "system" / "controlDict").read_text()
    assert "stopAt          writeNow;" in control
    assert (sweep.case_dir(0) / str(result.iterations)).is_dir()  # it wrote before stopping


def test_two_mpi_ranks_give_the_serial_coefficients(smoke_sweep, tmp_path):
    stl, out, _ = smoke_sweep
    if aero.openfoam_missing(ranks=2):
        pytest.skip(f"no MPI: {aero.openfoam_missing(ranks=2)}")
    sweep = aero.write_case(stl, tmp_path / "parallel", preset="smoke", alphas=[0], ranks=2)
    (result,) = aero.run_sweeps(sweep, settings=aero.RunSettings(nice=19))[sweep.root]
    assert result.status == "converged", result.message
    case = sweep.case_dir(0)
    assert (case / "processor1").is_dir()
    assert "Finalising parallel run" in (case / "log.simpleFoam").read_text()
    serial = {r.alpha: r for r in aero.sweep_results(out)}[0.0]
    # the parallel mesher refines and snaps the same surface; the meshes differ a little
    assert result.cells == pytest.approx(serial.cells, rel=0.05)
    assert result.Cl == pytest.approx(serial.Cl, abs=0.01)
    assert result.Cd == pytest.approx(serial.Cd, rel=0.1)
    assert result.Cm == pytest.approx(serial.Cm, abs=0.01)
