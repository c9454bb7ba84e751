"""trackkit.aero without OpenFOAM: case files, parsing, convergence, collection, Dask, CLI."""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import numpy as np
import pytest
import trimesh
import yaml

from simcore import load_disc
from trackkit import aero
from trackkit.cli import main
from trackkit.aero.results import STATUS_FILE


def ellipsoid_stl(path: Path, *, inward: bool = True, tilt_deg: float = 0.0,
                  offset=(0.0, 0.0, 0.0)) -> Path:
    """A watertight flattened ellipsoid of diameter 0.211 m, 24 mm thick."""
    mesh = trimesh.creation.icosphere(subdivisions=3)
    mesh.apply_scale([0.1055, 0.1055, 0.012])
    if tilt_deg:
        mesh.apply_transform(trimesh.transformations.rotation_matrix(math.radians(tilt_deg), [1, 0, 0]))
    mesh.apply_translation(offset)
    if inward:
        mesh.invert()  # like the reference STLs
    mesh.export(path)
    return path


def read_stl_vertices(path: Path) -> np.ndarray:
    return np.asarray(trimesh.load_mesh(path).vertices)


def test_prepare_disc_orients_centres_and_aligns(tmp_path):
    stl = ellipsoid_stl(tmp_path / "d.stl", tilt_deg=20.0, offset=(0.3, -0.1, 0.05))
    disc = aero.prepare_disc(stl)
    assert disc.mesh.volume > 0
    np.testing.assert_allclose(disc.mesh.center_mass, 0.0, atol=1e-9)
    extent = disc.mesh.bounds[1] - disc.mesh.bounds[0]
    assert extent[2] == pytest.approx(0.024, rel=0.02)  # symmetry axis now along z
    assert disc.inertia.diameter == pytest.approx(0.211, rel=0.01)


def test_prepare_disc_rejects_open_mesh(tmp_path):
    mesh = trimesh.creation.icosphere(subdivisions=2)
    mesh.apply_scale([0.1, 0.1, 0.01])
    mesh.update_faces(np.arange(len(mesh.faces) - 3))
    path = tmp_path / "open.stl"
    mesh.export(path)
    with pytest.raises(ValueError, match=r"open\.stl.*not watertight"):
        aero.prepare_disc(path)


def test_prepare_disc_rejects_millimetres(tmp_path):
    mesh = trimesh.creation.icosphere(subdivisions=2)
    mesh.apply_scale([105.5, 105.5, 12.0])
    path = tmp_path / "mm.stl"
    mesh.export(path)
    with pytest.raises(ValueError, match="metres"):
        aero.prepare_disc(path)


def test_case_rotation_raises_leading_edge_and_reference_values(tmp_path):
    stl = ellipsoid_stl(tmp_path / "d.stl")
    sweep = aero.write_case(stl, tmp_path / "sweep", preset="smoke", alphas=[10, -10])
    assert sweep.alphas == (-10.0, 10.0)
    for alpha, sign in ((10, 1), (-10, -1)):
        case = sweep.case_dir(alpha)
        v = read_stl_vertices(case / "constant" / "triSurface" / "disc.stl")
        leading = v[np.argmin(v[:, 0])]  # most upstream point; flow runs along +x
        assert np.sign(leading[2]) == sign
        assert leading[2] == pytest.approx(sign * 0.1055 * math.sin(math.radians(10)), rel=0.05)
        control = (case / "system" / "controlDict").read_text()
        D = sweep.diameter
        assert float(re.search(r"lRef\s+([^;]+);", control).group(1)) == pytest.approx(D, rel=1e-6)
        assert float(re.search(r"Aref\s+([^;]+);", control).group(1)) == pytest.approx(math.pi * D**2 / 4, rel=1e-6)
        assert re.search(r"pitchAxis\s+\(0 1 0\)", control)
        assert re.search(r"liftDir\s+\(0 0 1\)", control)
        assert re.search(r"dragDir\s+\(1 0 0\)", control)
        assert re.search(r"CofR\s+\(0 0 0\)", control)
    manifest = json.loads((sweep.root / "aero.json").read_text())
    assert manifest["preset"]["name"] == "smoke"
    assert aero.load_sweep(sweep.root) == sweep


def test_case_folder_refuses_another_preset_and_extends_angles(tmp_path):
    stl = ellipsoid_stl(tmp_path / "d.stl")
    aero.write_case(stl, tmp_path / "s", preset="smoke", alphas=[0])
    extended = aero.write_case(stl, tmp_path / "s", preset="smoke", alphas=[5])
    assert extended.alphas == (0.0, 5.0)
    with pytest.raises(ValueError, match="preset 'smoke'"):
        aero.write_case(stl, tmp_path / "s", preset="coarse", alphas=[0])
    with pytest.raises(ValueError, match="-90..90"):
        aero.write_case(stl, tmp_path / "t", preset="smoke", alphas=[95])


def test_background_mesh_matches_preset(tmp_path):
    stl = ellipsoid_stl(tmp_path / "d.stl")
    sweep = aero.write_case(stl, tmp_path / "s", preset="coarse", alphas=[0])
    text = (sweep.case_dir(0) / "system" / "blockMeshDict").read_text()
    counts = [int(c) for c in re.search(r"\((\d+) (\d+) (\d+)\) simpleGrading", text).groups()]
    assert counts == [40, 20, 20]  # 20D x 10D x 10D at D/2
    snappy = (sweep.case_dir(0) / "system" / "snappyHexMeshDict").read_text()
    assert re.search(r"disc \{ level \(7 7\)", snappy)


def test_curvature_level_refines_only_where_the_surface_bends(tmp_path):
    stl = ellipsoid_stl(tmp_path / "d.stl")
    sweep = aero.write_case(stl, tmp_path / "s", alphas=[0],
                            preset=aero.PRESETS["coarse"].with_(curvature_level=8))
    snappy = (sweep.case_dir(0) / "system" / "snappyHexMeshDict").read_text()
    assert re.search(r"disc \{ level \(7 8\)", snappy)
    assert re.search(r"resolveFeatureAngle 30;", snappy)
    # A manifest written before the field existed still loads as the same preset.
    manifest = tmp_path / "s" / "aero.json"
    data = json.loads(manifest.read_text())
    data["preset"].pop("curvature_level")
    manifest.write_text(json.dumps(data))
    assert aero.load_sweep(tmp_path / "s").preset == aero.PRESETS["coarse"]


# ----------------------------------------------------------------------------------------
# Synthetic solver output

HEADER = ("# Force coefficients\n#\n# Time          \tCd              \tCs              \tCl              "
          "\tCmRoll          \tCmPitch         \tCmYaw           \tCd(f)\tCd(r)\tCs(f)\tCs(r)\tCl(f)\tCl(r)\n")


def write_history(case: Path, start: int, iterations, cl, cd, cm, *, truncate_last=False):
    folder = case / "postProcessing" / "forceCoeffs" / str(start)
    folder.mkdir(parents=True, exist_ok=True)
    lines = [HEADER]
    for it, l, d, m in zip(iterations, cl, cd, cm):
        lines.append(f"{it}\t{d:.8e}\t0\t{l:.8e}\t0\t{m:.8e}\t0\t0\t0\t0\t0\t0\t0\n")
    if truncate_last:
        lines[-1] = lines[-1][:20]
    (folder / "coefficient.dat").write_text("".join(lines))


def write_log(case: Path, residual: float = 1e-5, finished: bool = True):
    text = (f"Time = 1\n\nsmoothSolver:  Solving for Ux, Initial residual = {residual}, Final residual = 1e-9, No Iterations 2\n"
            f"GAMG:  Solving for p, Initial residual = {residual * 3}, Final residual = 1e-9, No Iterations 2\n")
    (case / "log.simpleFoam").write_text(text + ("\nEnd\n" if finished else ""))


def fake_sweep(tmp_path: Path, alphas=(0.0, 10.0), preset="smoke") -> aero.SweepCase:
    return aero.write_case(ellipsoid_stl(tmp_path / "disc.stl"), tmp_path / "sweep",
                           preset=preset, alphas=alphas)


def converge(case: Path, cl: float, cd: float, cm: float, n: int = 150, rng=None, noise=1e-4):
    rng = rng or np.random.default_rng(0)
    it = np.arange(1, n + 1)
    decay = np.exp(-it / 20.0)
    write_history(case, 0, it, cl * (1 - decay) + noise * rng.standard_normal(n),
                  cd * (1 + decay), cm * (1 - decay))
    write_log(case)


def test_read_coefficients_joins_restarts_and_drops_torn_lines(tmp_path):
    case = tmp_path / "c"
    write_history(case, 0, [1, 2, 3, 4], [0.1, 0.2, 0.3, 0.4], [1, 1, 1, 1], [0, 0, 0, 0], truncate_last=True)
    write_history(case, 3, [4, 5], [0.45, 0.5], [1, 1], [0.01, 0.02])
    h = aero.read_coefficients(case)
    assert h["iteration"].tolist() == [1, 2, 3, 4, 5]
    np.testing.assert_allclose(h["Cl"], [0.1, 0.2, 0.3, 0.45, 0.5])
    np.testing.assert_allclose(h["Cm"].iloc[-1], 0.02)


def test_read_coefficients_rejects_foreign_file(tmp_path):
    folder = tmp_path / "c" / "postProcessing" / "forceCoeffs" / "0"
    folder.mkdir(parents=True)
    (folder / "coefficient.dat").write_text("1 2 3\n")
    with pytest.raises(ValueError, match="column header"):
        aero.read_coefficients(tmp_path / "c")


def test_analyse_statuses(tmp_path):
    sweep = fake_sweep(tmp_path, alphas=(0.0, 5.0, 10.0, 15.0, 20.0))
    preset = sweep.preset
    converge(sweep.case_dir(0), 0.1, 0.04, -0.02)
    # oscillating beyond the tolerance over the window
    it = np.arange(1, 151)
    write_history(sweep.case_dir(5), 0, it, 0.3 + 0.2 * np.sin(it), 0.06 + 0 * it, 0.01 + 0 * it)
    write_log(sweep.case_dir(5))
    write_history(sweep.case_dir(10), 0, it, np.where(it > 90, np.inf, 0.5), 0.1 + 0 * it, 0 * it)
    (sweep.case_dir(15) / STATUS_FILE).write_text(json.dumps(
        {"state": "failed", "message": "snappyHexMesh failed (exit 1): FOAM FATAL ERROR"}))
    got = {a: aero.analyse_case(sweep.case_dir(a), preset) for a in sweep.alphas}
    assert got[0].status == "converged" and got[0].Cl == pytest.approx(0.1, abs=1e-3)
    assert got[5].status == "unconverged" and "Cl spread" in got[5].message
    assert got[10].status == "diverged" and "iteration 91" in got[10].message
    assert got[15].status == "failed" and "snappyHexMesh" in got[15].message
    assert got[20].status == "pending"
    results = aero.sweep_results(sweep)
    aero.write_report(sweep.root, results)
    report = (sweep.root / "report.csv").read_text()
    assert report.count("\n") == 6 and "diverged" in report


def test_residuals_limit_convergence(tmp_path):
    sweep = fake_sweep(tmp_path, alphas=(0.0,))
    converge(sweep.case_dir(0), 0.1, 0.04, -0.02)
    write_log(sweep.case_dir(0), residual=0.9)
    r = aero.analyse_case(sweep.case_dir(0), sweep.preset)
    assert r.status == "unconverged" and "residual of p" in r.message
    assert r.residuals == {"Ux": 0.9, "p": pytest.approx(2.7)}


def test_layers_snappy_added_are_reported(tmp_path):
    sweep = fake_sweep(tmp_path, alphas=(0.0, 5.0))
    converge(sweep.case_dir(0), 0.1, 0.04, -0.02)
    converge(sweep.case_dir(5), 0.3, 0.07, 0.01)
    # the two tables of a 15-layer dd2 case's log (OpenFOAM v1912, two ranks): what is asked
    # for, then what was added
    asked = ("patch faces    layers avg thickness[m]\n"
             "                      near-wall overall\n"
             "----- -----    ------ --------- -------\n"
             "disc 111536   15     4.65e-05  0.00221 \n")
    (sweep.case_dir(0) / "log.snappyHexMesh").write_text(
        asked + "Layer addition iteration 14\n"
        "patch faces    layers   overall thickness\n"
        "                       [m]       [%]\n"
        "----- -----    ------   ---       ---\n"
        "disc 111536   6.66     0.00151   68.1    \n\n"
        "Layer mesh : cells:1618802  faces:5037181  points:1807927\nEnd\n")
    # stopped while adding layers: none were added
    (sweep.case_dir(5) / "log.snappyHexMesh").write_text(asked + "Layer addition iteration 0\n")
    got = {r.alpha: r for r in aero.sweep_results(sweep)}
    assert (got[0].layers_added, got[0].layer_thickness) == (6.66, 68.1)
    assert math.isnan(got[5].layers_added) and math.isnan(got[5].layer_thickness)
    aero.write_report(sweep.root, list(got.values()))
    report = (sweep.root / "report.md").read_text().splitlines()
    assert "layers (thickness %)" in report[0]
    assert "| 6.66 (68.1 %) |" in report[2] and "| 5 | converged |" in report[3] and "%" not in report[3]


def test_merge_table_fills_outside_cfd_range():
    ref = load_disc("cd1")
    a, cl, cd, cm = aero.merge_table([-10, 0, 10, 30], [-0.2, 0.1, 0.5, 1.8], [0.08, 0.04, 0.13, 0.8],
                                     [-0.09, -0.02, 0.04, 0.17], ref)
    assert a[0] == -90 and a[-1] == 90 and np.all(np.diff(a) > 0)
    inside = (a >= -10) & (a <= 30)
    assert a[inside].tolist() == [-10, 0, 10, 30]
    outside = ~inside
    np.testing.assert_allclose(cl[outside], np.interp(a[outside], ref.alpha, ref.Cl))
    with pytest.raises(ValueError, match="cover only -10..30.*fill"):
        aero.merge_table([-10, 30], [0, 1], [0.1, 0.8], [0, 0.1], None)


def test_collect_keeps_converged_angles_and_records_sources(tmp_path):
    sweep = fake_sweep(tmp_path, alphas=(0.0, 10.0, 20.0))
    converge(sweep.case_dir(0), 0.11, 0.042, -0.018)
    converge(sweep.case_dir(20), 1.1, 0.36, 0.11)
    it = np.arange(1, 50)
    write_history(sweep.case_dir(10), 0, it, np.where(it > 40, np.nan, 0.5), 0.1 + 0 * it, 0 * it)
    out = tmp_path / "disc.yaml"
    done = aero.collect(sweep, out, fill="dd2", mass=0.17)
    assert done.cfd_alpha == (0.0, 20.0)
    assert [r.alpha for r in done.skipped] == [10.0] and done.skipped[0].status == "diverged"
    data = yaml.safe_load(out.read_text())
    assert data["cfd_alpha"] == [0.0, 20.0] and data["fill_source"] == "library:dd2"
    disc = load_disc(out)
    assert disc.mass == 0.17
    assert disc.coefficients(np.radians([0.0, 20.0]))[0] == pytest.approx([0.11, 1.1], rel=5e-3)
    # between CFD angles the table interpolates the CFD values, not the reference
    assert disc.coefficients(np.radians([10.0]))[0][0] == pytest.approx(0.605, abs=2e-3)
    assert disc.J_z == pytest.approx(aero.prepare_disc(tmp_path / "disc.stl").inertia.J_z, rel=1e-3)


def test_collect_without_any_converged_angle_names_each(tmp_path):
    sweep = fake_sweep(tmp_path, alphas=(0.0, 10.0))
    with pytest.raises(ValueError, match=r"no converged angle.*0: pending.*10: pending"):
        aero.collect(sweep, tmp_path / "x.yaml", fill="dd2")


def test_run_without_openfoam_fails_per_angle(tmp_path, monkeypatch):
    sweep = fake_sweep(tmp_path, alphas=(0.0, 10.0))
    converge(sweep.case_dir(10), 0.5, 0.13, 0.03)  # already converged: never run again
    monkeypatch.setenv("PATH", str(tmp_path / "empty"))
    results = aero.run_sweeps(sweep, settings=aero.RunSettings(poll=0.1))[sweep.root]
    assert [r.status for r in results] == ["failed", "converged"]
    assert "OpenFOAM not found" in results[0].message and "apt-get install" in results[0].message
    assert "failed" in (sweep.root / "report.md").read_text()


def test_run_through_dask_local_cluster(tmp_path, monkeypatch):
    pytest.importorskip("distributed")
    sweep = fake_sweep(tmp_path, alphas=(0.0, 5.0, 10.0))
    monkeypatch.setenv("PATH", str(tmp_path / "empty"))
    results = aero.run_sweeps(sweep, workers=2)[sweep.root]
    assert [r.alpha for r in results] == [0.0, 5.0, 10.0]
    assert all(r.status == "failed" and "OpenFOAM not found" in r.message for r in results)


def test_cli_case_status_and_bad_input(tmp_path, capsys):
    stl = ellipsoid_stl(tmp_path / "d.stl")
    assert main(["aero", "case", str(stl), "--out", str(tmp_path / "s"), "--preset", "smoke",
                          "--alphas=-10:10:10"]) == 0
    assert sorted(p.name for p in (tmp_path / "s").glob("alpha*")) == ["alpha+000.0", "alpha+010.0", "alpha-010.0"]
    assert main(["aero", "status", str(tmp_path / "s")]) == 1
    assert "pending" in capsys.readouterr().out
    assert main(["aero", "collect", str(tmp_path / "s"), "--out", str(tmp_path / "x.yaml")]) == 2
    assert "no converged angle" in capsys.readouterr().err
    assert main(["aero", "case", str(tmp_path / "missing.stl"), "--out", str(tmp_path / "t")]) == 2
    assert "no such file" in capsys.readouterr().err
    assert main(["aero", "case", str(stl), "--out", str(tmp_path / "t"), "--alphas", "a,b"]) == 2
    assert "expected angles like" in capsys.readouterr().err


def test_cli_layers_override_the_preset(tmp_path, capsys):
    stl = ellipsoid_stl(tmp_path / "d.stl")
    assert main(["aero", "case", str(stl), "--out", str(tmp_path / "s"), "--alphas", "0", "--layers", "3"]) == 0
    assert "preset coarse (layers=3)" in capsys.readouterr().out
    sweep = aero.load_sweep(tmp_path / "s")
    assert sweep.preset == aero.PRESETS["coarse"].with_(layers=3)
    snappy = (sweep.case_dir(0) / "system" / "snappyHexMeshDict").read_text()
    assert "addLayers       true;" in snappy and "nSurfaceLayers 3;" in snappy
    assert main(["aero", "case", str(stl), "--out", str(tmp_path / "t"), "--layers", "-1"]) == 2
    assert "layers must be a non-negative integer" in capsys.readouterr().err
    # a thin stack: 8 layers growing 1.4 times to a quarter of the surface cell
    assert main(["aero", "case", str(stl), "--out", str(tmp_path / "u"), "--alphas", "0", "--layers", "8",
                 "--layer-expansion", "1.4", "--final-layer", "0.25"]) == 0
    assert "preset coarse (layers=8, layer_expansion=1.4, final_layer=0.25)" in capsys.readouterr().out
    snappy = (aero.load_sweep(tmp_path / "u").case_dir(0) / "system" / "snappyHexMeshDict").read_text()
    assert re.search(r"expansionRatio\s+1\.4;", snappy) and re.search(r"finalLayerThickness\s+0\.25;", snappy)
    assert re.search(r"expansionRatio\s+1\.15;", (sweep.case_dir(0) / "system" / "snappyHexMeshDict").read_text())


def test_presets_validate():
    assert set(aero.PRESETS) == {"smoke", "coarse", "fine"}
    with pytest.raises(ValueError, match="window"):
        aero.PRESETS["smoke"].with_(window=10_000)
    assert aero.PRESETS["coarse"].describe() == "coarse"
    assert aero.PRESETS["coarse"].with_(layers=3, min_iterations=300).describe() == \
        "coarse (layers=3, min_iterations=300)"
    with pytest.raises(ValueError, match="curvature_level"):
        aero.PRESETS["coarse"].with_(curvature_level=6)  # below surface_level 7
    with pytest.raises(ValueError, match="layer_expansion"):
        aero.PRESETS["coarse"].with_(layer_expansion=0.9)
    with pytest.raises(ValueError, match="final_layer"):
        aero.PRESETS["coarse"].with_(final_layer=0.0)
    with pytest.raises(ValueError, match="preset"):
        aero.get_preset("medium")


def test_parallel_case_decomposes_and_restores_fields(tmp_path):
    from trackkit.aero.run import _restore_fields, _steps

    sweep = aero.write_case(ellipsoid_stl(tmp_path / "d.stl"), tmp_path / "s", preset="smoke",
                            alphas=[0], ranks=2)
    text = (sweep.case_dir(0) / "system" / "decomposeParDict").read_text()
    assert re.search(r"numberOfSubdomains 2;", text) and re.search(r"method\s+simple;", text)
    names = [name for name, _ in _steps(2)]
    assert names.index("decomposePar") < names.index("snappyHexMesh") < names.index("simpleFoam")
    assert dict(_steps(2))["simpleFoam"] == ["mpirun", "-np", "2", "simpleFoam", "-parallel"]
    for i in range(2):
        (sweep.case_dir(0) / f"processor{i}" / "0").mkdir(parents=True)
    _restore_fields(sweep.case_dir(0))
    u = (sweep.case_dir(0) / "processor1" / "0" / "U").read_text()
    assert "disc" in u and '"proc.*"' in u


def test_cli_sweep_of_two_discs_reports_each(tmp_path, monkeypatch, capsys):
    a = ellipsoid_stl(tmp_path / "a.stl")
    b = ellipsoid_stl(tmp_path / "b.stl", inward=False)
    monkeypatch.setenv("PATH", str(tmp_path / "empty"))
    code = main(["aero", "sweep", str(a), str(b), "--out", str(tmp_path / "runs"), "--preset", "smoke",
                          "--alphas", "0,10", "--fill", "dd2"])
    assert code == 1
    captured = capsys.readouterr()
    assert captured.out.count("failed") == 4
    assert "a: not collected" in captured.err and "b: not collected" in captured.err
    assert (tmp_path / "runs" / "a" / "report.md").is_file()
    assert (tmp_path / "runs" / "b" / "alpha+010.0" / "system" / "controlDict").is_file()


def test_clear_solution_keeps_mesh_and_initial_fields(tmp_path):
    from trackkit.aero.run import _clear_solution

    case = tmp_path / "c"
    for folder in ("0", "250", "500", "constant/polyMesh", "processor0/0", "processor0/250",
                   "processor0/constant/polyMesh", "postProcessing/forceCoeffs/0"):
        (case / folder).mkdir(parents=True)
    _clear_solution(case)
    left = sorted(str(p.relative_to(case)) for p in case.rglob("*") if p.is_dir())
    assert left == ["0", "constant", "constant/polyMesh", "processor0", "processor0/0",
                    "processor0/constant", "processor0/constant/polyMesh"]


def test_stop_request_rewrites_control_dict(tmp_path):
    from trackkit.aero.run import _set_stop_at, _settled

    sweep = fake_sweep(tmp_path, alphas=(0.0,), preset=aero.PRESETS["smoke"].with_(min_iterations=100))
    case = sweep.case_dir(0)
    converge(case, 0.1, 0.04, -0.02)
    assert not _settled(case, sweep.preset, 99)
    assert _settled(case, sweep.preset, 150)
    _set_stop_at(case, "writeNow")
    assert re.search(r"^stopAt\s+writeNow;", (case / "system" / "controlDict").read_text(), re.M)
    _set_stop_at(case, "endTime")
    assert re.search(r"^stopAt\s+endTime;", (case / "system" / "controlDict").read_text(), re.M)


def test_log_finished_serial_and_parallel_but_not_cut_short(tmp_path):
    from trackkit.aero.results import log_finished

    header = ("Exec   : checkMesh -parallel\n"
              "sigFpe : Enabling floating point exception trapping (FOAM_SIGFPE).\n\nMesh OK.\n\n")
    log = tmp_path / "log.checkMesh"
    log.write_text(header + "End\n\n")
    assert log_finished(log)
    log.write_text(header + "End\n\nFinalising parallel run\n")  # OpenFOAM v1912 with -parallel
    assert log_finished(log)
    log.write_text(header)
    assert not log_finished(log)
    log.write_text(header + "Finalising parallel run\n")
    assert not log_finished(log)
    assert not log_finished(tmp_path / "missing.log")


def test_fatal_lines_names_a_trapped_exception_not_the_header(tmp_path):
    from trackkit.aero.run import _fatal_lines

    header = "sigFpe : Enabling floating point exception trapping (FOAM_SIGFPE).\n\nTime = 12\n"
    log = tmp_path / "log.simpleFoam"
    log.write_text(header + "smoothSolver:  Solving for Ux\n")
    assert "floating point" not in _fatal_lines(log)
    log.write_text(header + "#0  Foam::error::printStack(Foam::Ostream&)\n#1  Foam::sigFpe::sigHandler(int)\n")
    assert _fatal_lines(log) == "floating point exception (the solution blew up)"


def test_sigterm_stops_the_running_tool(tmp_path):
    import os
    import signal
    import subprocess
    import sys
    import time

    sweep = fake_sweep(tmp_path, alphas=(0.0,))
    tools = tmp_path / "bin"
    tools.mkdir()
    pid_file = tmp_path / "tool.pid"
    for name in ("blockMesh", "surfaceFeatureExtract", "snappyHexMesh", "checkMesh", "simpleFoam"):
        script = tools / name
        script.write_text(f"#!/bin/sh\necho $$ > {pid_file}\nexec sleep 60\n")
        script.chmod(0o755)
    env = dict(os.environ, PATH=f"{tools}{os.pathsep}{os.environ['PATH']}", WM_PROJECT_DIR=str(tmp_path))
    runner = subprocess.Popen([sys.executable, "-m", "trackkit.cli", "aero", "run", str(sweep.root)],
                              env=env, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 60
        while not (pid_file.is_file() and pid_file.read_text().strip()):
            assert time.monotonic() < deadline and runner.poll() is None, "the fake blockMesh never started"
            time.sleep(0.1)
        tool = int(pid_file.read_text())
        runner.send_signal(signal.SIGTERM)
        _, err = runner.communicate(timeout=30)
        assert runner.returncode == 128 + signal.SIGTERM
        assert "terminated" in err
        with pytest.raises(ProcessLookupError):  # stopped and reaped, not left running as an orphan
            os.kill(tool, 0)
    finally:
        runner.kill()
        runner.communicate()
        if pid_file.is_file() and pid_file.read_text().strip():
            try:
                os.kill(int(pid_file.read_text()), signal.SIGKILL)
            except ProcessLookupError:
                pass
