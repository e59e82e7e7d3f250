"""The calibration file feeds the material defaults."""

import json

import pytest

from pymgran.model.errors import SceneError
from pymgran.model.materials import CALIBRATION_ENV, calibration_path, default_materials
from pymgran.model.scene import Scene


def test_calibration_file_sets_the_defaults(tmp_path, monkeypatch):
    data = json.loads(calibration_path().read_text())
    data["glass_laws"]["janssen"]["materials"]["steel"]["wall_damping_kg_s"] = 1.234e-3
    alt = tmp_path / "cal.json"
    alt.write_text(json.dumps(data))
    before = Scene().materials.steel.wall_damping_kg_s
    monkeypatch.setenv(CALIBRATION_ENV, str(alt))
    assert default_materials().steel.wall_damping_kg_s == pytest.approx(1.234e-3)
    assert Scene().materials.steel.wall_damping_kg_s == pytest.approx(1.234e-3) != before


def test_bad_calibration_file(tmp_path, monkeypatch):
    alt = tmp_path / "cal.json"
    alt.write_text("{}")
    monkeypatch.setenv(CALIBRATION_ENV, str(alt))
    with pytest.raises(SceneError, match="calibration"):
        default_materials()
    alt.write_text(json.dumps({"glass_laws": {"janssen": {"materials": {"steel": {"wall_damping_kg_s": -1}}}}}))
    with pytest.raises(SceneError, match="wall_damping_kg_s"):
        default_materials()


def test_each_glass_law_has_its_own_beta():
    """--glass none runs the viscous model with its own calibrated beta; a user's beta is kept."""
    import dataclasses

    from pymgran.model.materials import load_calibration

    viscous = load_calibration("none")["steel"]["wall_damping_kg_s"]
    sc = Scene()
    assert sc.materials.steel.wall_damping_kg_s == load_calibration("janssen")["steel"]["wall_damping_kg_s"]
    switched = sc.replace(glass=dataclasses.replace(sc.glass, law="none")).with_glass_calibration("janssen")
    assert switched.materials.eps.wall_damping_kg_s == viscous != sc.materials.eps.wall_damping_kg_s
    own = dataclasses.replace(sc.materials, eps=dataclasses.replace(sc.materials.eps, wall_damping_kg_s=7e-4))
    mine = sc.replace(materials=own, glass=dataclasses.replace(sc.glass, law="none")).with_glass_calibration("janssen")
    assert mine.materials.eps.wall_damping_kg_s == 7e-4
    assert load_calibration("constant") is None
