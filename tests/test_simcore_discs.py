"""The disc library and user disc files."""

from __future__ import annotations

import numpy as np
import pytest
import yaml

from simcore import LIBRARY, load_disc


@pytest.mark.parametrize("alias, study", [("DD", "dd2"), ("wraith", "dd2"), ("CD", "cd1"),
                                          ("Firebird", "cd1"), ("CD2", "cd5"), ("Roadrunner", "cd5"),
                                          ("Teebird", "fd2"), ("fd2", "fd2")])
def test_library_names_and_aliases(alias, study):
    assert load_disc(alias).name == study


def test_library_discs_match_published_tables(reference):
    for name in LIBRARY:
        published = yaml.safe_load((reference / "discs" / f"{name}.yaml").read_text())
        disc = load_disc(name)
        np.testing.assert_array_equal(disc.alpha, published["alpha"])
        np.testing.assert_array_equal(disc.Cl, published["Cl"])
        assert disc.I_z == pytest.approx(0.175 * published["J_z"])
        assert disc.diameter == published["diameter"]


def test_mass_override():
    assert load_disc("dd2", mass=0.170).I_xy == pytest.approx(0.170 * 3.755e-3)


def _write(tmp_path, **changes):
    data = yaml.safe_load((tmp_path.parent / "x.yaml").read_text()) if False else None
    base = {"diameter": 0.211, "J_xy": 3.755e-3, "J_z": 7.465e-3,
            "alpha": [-90, -10, 0, 10, 90], "Cl": [0, -0.2, 0.1, 0.5, 0],
            "Cd": [1.0, 0.08, 0.04, 0.13, 1.1], "Cm": [0, -0.1, -0.02, 0.04, 0]}
    base.update(changes)
    path = tmp_path / "mydisc.yaml"
    path.write_text(yaml.safe_dump(base))
    del data
    return path


def test_user_disc_file_loads(tmp_path):
    disc = load_disc(_write(tmp_path))
    assert disc.name == "mydisc" and disc.table[0][0] == -180


@pytest.mark.parametrize("changes, match", [
    ({"alpha": [-90, 0, -10, 10, 90]}, "increasing"),
    ({"Cl": [0, 0.1, 0.2]}, "Cl has 3 values"),
    ({"diameter": 2.1}, "diameter"),
    ({"J_z": 1.0}, "J_z"),
    ({"J_xy": 9e-3}, "J_xy"),
    ({"alpha": [-80, -10, 0, 10, 90]}, "-90 to 90"),
    ({"Cd": [1.0, 0.08, float("nan"), 0.13, 1.1]}, "NaN"),
    ({"Cm": "zero"}, "list of numbers"),
])
def test_bad_disc_files_name_the_problem(tmp_path, changes, match):
    path = _write(tmp_path, **changes)
    with pytest.raises(ValueError, match=match) as info:
        load_disc(path)
    assert "mydisc" in str(info.value)


def test_unknown_disc_and_missing_file():
    with pytest.raises(ValueError, match="unknown disc 'frisbee'"):
        load_disc("frisbee")
    with pytest.raises(ValueError, match="does not exist"):
        load_disc("/nonexistent/disc.yaml")
