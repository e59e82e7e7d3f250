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


def _two_engines(tmp_path, monkeypatch):
    """A calibration file whose janssen law gives the reference engine its own beta and
    pymunk its own glass friction coefficient."""
    data = json.loads(calibration_path().read_text())
    law = data["glass_laws"]["janssen"]
    law["engines"] = {
        "pymunk": {"materials": {k: {"glass_friction": 0.4} for k in ("eps", "steel", "magnet")}},
        "reference": {"materials": {k: {"wall_damping_kg_s": 2.5e-4} for k in ("eps", "steel", "magnet")}},
    }
    alt = tmp_path / "cal.json"
    alt.write_text(json.dumps(data))
    monkeypatch.setenv(CALIBRATION_ENV, str(alt))
    return law["materials"]["steel"]["wall_damping_kg_s"]


def test_each_engine_has_its_own_calibration(tmp_path, monkeypatch):
    """The law's constants, each engine's own over them: a Scene built for an engine, from the
    constructor or a scene file without materials, takes that engine's."""
    from pymgran.model.materials import load_calibration

    beta = _two_engines(tmp_path, monkeypatch)
    assert load_calibration("janssen", engine="reference")["steel"] == {"wall_damping_kg_s": 2.5e-4}
    assert load_calibration("janssen", engine="pymunk")["steel"] == {"wall_damping_kg_s": beta, "glass_friction": 0.4}
    assert load_calibration("janssen")["steel"] == {"wall_damping_kg_s": beta}
    ref, pm = Scene(engine="reference"), Scene()
    assert (ref.materials.eps.wall_damping_kg_s, ref.materials.eps.glass_friction) == (2.5e-4, 0.5)
    assert (pm.materials.eps.wall_damping_kg_s, pm.materials.eps.glass_friction) == (beta, 0.4)
    assert Scene.from_dict({"engine": "reference"}).materials == ref.materials
    part = Scene.from_dict({"engine": "reference", "materials": {"eps": {"friction": 0.7}}}).materials
    assert (part.eps.friction, part.eps.wall_damping_kg_s, part.steel.wall_damping_kg_s) == (0.7, 2.5e-4, 2.5e-4)


def test_switching_engine_switches_calibration_but_keeps_a_users_constants(tmp_path, monkeypatch):
    import dataclasses

    from pymgran.cli import build_scene, make_parser

    _two_engines(tmp_path, monkeypatch)
    pm = Scene()
    ref = pm.replace(engine="reference")
    assert ref.materials == pm.materials  # replace is plain: the same physics on both engines
    cal = ref.with_glass_calibration("janssen", "pymunk")
    assert cal.materials == Scene(engine="reference").materials  # glass_friction back to the law's 0.5
    assert cal.with_glass_calibration("janssen", "reference") is cal
    own = dataclasses.replace(pm.materials, eps=dataclasses.replace(pm.materials.eps, glass_friction=0.45))
    assert pm.replace(materials=own, engine="reference").with_glass_calibration("janssen", "pymunk").materials == own
    args = make_parser().parse_args(["run", "--engine", "reference"])
    assert build_scene(args).materials == Scene(engine="reference").materials
