"""Scene validation and the JSON round trip."""

import pytest

from pymgran.model.errors import SceneError
from pymgran.model.scene import Bed, Cell, Drop, Intruder, PymunkNumerics, RunControl, Scene


def test_defaults_are_the_study():
    s = Scene()
    assert s.intruder.kind == "rigid" and s.intruder.n == 15 and s.drop.h0_m == 0.15
    assert s.intruder.material == "steel" and s.intruder.rigid_bead_mass_kg == pytest.approx(0.48e-3)
    assert s.materials.steel.mass_kg == pytest.approx(0.44e-3)
    assert s.materials.magnet.mass_kg == pytest.approx(0.48e-3)
    assert s.materials.eps.mass_kg == pytest.approx(1.69e-6)
    assert s.materials.eps.diameter_m == pytest.approx(4.7e-3)
    assert s.run.sample_hz == 1000
    assert Scene(intruder=Intruder(kind="flexible")).intruder.material == "magnet"


@pytest.mark.parametrize(
    "make, name",
    [
        (lambda: Intruder(n=0), "intruder.n"),
        (lambda: Intruder(n=-3), "intruder.n"),
        (lambda: Intruder(kind="spoon"), "intruder.kind"),
        (lambda: Intruder(kind="jet", rows=0, columns=2), "intruder.rows"),
        (lambda: Intruder(kind="rigid", rows=3), "intruder.rows"),
        (lambda: Intruder(tilt_deg=120), "intruder.tilt_deg"),
        (lambda: Drop(h0_m=-0.1), "drop.h0_m"),
        (lambda: Drop(h0_m=float("nan")), "drop.h0_m"),
        (lambda: PymunkNumerics(dt_s=0), "pymunk.dt_s"),
        (lambda: PymunkNumerics(dt_s=-1e-4), "pymunk.dt_s"),
        (lambda: PymunkNumerics(iterations=0), "pymunk.iterations"),
        (lambda: PymunkNumerics.parse("1e-4/0"), "pymunk.iterations"),
        (lambda: PymunkNumerics.parse("0.5/60"), "pymunk.dt_s"),
        (lambda: PymunkNumerics.parse("1e-4"), "DT/ITERATIONS"),
        (lambda: RunControl(t_max_s=0), "run.t_max_s"),
        (lambda: Cell(width_m=0.0), "cell.width_m"),
        (lambda: Bed(depth_m=-1), "bed.depth_m"),
        (lambda: Bed(seed=-1), "bed.seed"),
        (lambda: Scene(cell=Cell(width_m=0.1, height_m=0.3), bed=Bed(depth_m=0.25)), "cell.height_m"),
        (lambda: Scene(intruder=Intruder(offset_m=0.2)), "intruder.offset_m"),
        (lambda: Scene(engine="bullet"), "engine"),
    ],
)
def test_bad_values_name_the_parameter(make, name):
    with pytest.raises(SceneError) as err:
        make()
    msg = str(err.value)
    assert name in msg and "\n" not in msg


def test_jet_n_means_a_column():
    j = Intruder(kind="jet", n=7)
    assert (j.rows, j.columns, j.n) == (7, 1, 7)
    j = Intruder(kind="jet", rows=25, columns=5)
    assert j.n == 125


def test_json_round_trip():
    s = Scene(intruder=Intruder(kind="jet", rows=4, columns=3), drop=Drop(h0_m=0.3), bed=Bed(seed=7))
    again = Scene.from_json(s.to_json())
    assert again == s and again.hash() == s.hash()


def test_json_refuses_unknown_and_malformed():
    d = Scene().to_dict()
    d["intruder"]["colour"] = "red"
    with pytest.raises(SceneError, match="colour"):
        Scene.from_dict(d)
    with pytest.raises(SceneError, match="JSON"):
        Scene.from_json("{not json")
    with pytest.raises(SceneError, match="scene"):
        Scene.from_json("[1, 2]")
    d = Scene().to_dict()
    d["drop"]["h0_m"] = "high"
    with pytest.raises(SceneError, match="drop.h0_m"):
        Scene.from_dict(d)


def test_load_missing_file(tmp_path):
    with pytest.raises(SceneError, match="scene file"):
        Scene.load(tmp_path / "nope.json")


def test_numerics_parse_reads_dt_and_iterations():
    assert PymunkNumerics.parse("2.5e-4/60") == PymunkNumerics(dt_s=2.5e-4, iterations=60)


def test_automatic_pymunk_step_keeps_the_travel_per_step():
    num, r = PymunkNumerics(), 2.35e-3
    assert num.dt_s is None
    assert num.resolved_dt(r, 1.72) == 1e-4  # the study's H0 = 0.15 m: 1e-4 s
    assert num.resolved_dt(r, 0.0) == 1e-4
    fast = num.resolved_dt(r, 6.26)  # H0 = 2 m
    assert fast == pytest.approx(0.075 * r / 6.26) and fast * 6.26 / r == pytest.approx(0.075)
    assert PymunkNumerics(dt_s=2e-4).resolved_dt(r, 6.26) == 2e-4  # an explicit dt wins
    with pytest.raises(SceneError, match="pymunk.step_travel"):
        PymunkNumerics(step_travel=0)
