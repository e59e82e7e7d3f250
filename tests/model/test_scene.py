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


def test_the_default_bed_is_the_glass_pour_and_a_law_without_static_friction_pours_plain():
    """The default model: the glass pour on a 0.40 m deep bed, the rigid rod's friction per bead;
    Bed.pour_glass None resolves by the glass law (none: the plain pour), Scene.replace of the law
    re-resolves a default pour, keeps a chosen one, and the CLI's --glass / --no-pour-glass do the same."""
    from pymgran.cli import build_scene, make_parser
    from pymgran.model.scene import Glass

    s = Scene()
    assert s.bed.pour_glass is True and s.bed.depth_m == 0.40 and s.glass.rigid_friction == "per_bead"
    assert Bed().pour_glass is None and Scene(glass=Glass(law="none")).bed.pour_glass is False
    assert Scene.from_json(s.to_json()) == s and Scene.from_dict(s.to_dict()).bed.pour_glass is True
    none = s.replace(glass=Glass(law="none"))
    assert none.bed.pour_glass is False and none.replace(glass=Glass()).bed.pour_glass is True
    plain = s.replace(bed=Bed(pour_glass=False))
    assert plain.replace(glass=Glass(law="constant", weight_fraction=0.5)).bed.pour_glass is False
    with pytest.raises(SceneError, match=r"^bed.pour_glass needs a glass law with static friction"):
        Scene(glass=Glass(law="none"), bed=Bed(pour_glass=True))
    with pytest.raises(SceneError, match=r"^bed.pour_glass must be true, false or null, got 'yes'$"):
        Bed(pour_glass="yes")
    cli = lambda *a: build_scene(make_parser().parse_args(["run", *a]))  # noqa: E731
    assert cli().bed.pour_glass is True and cli("--no-pour-glass").bed.pour_glass is False
    assert (
        cli("--glass", "none").bed.pour_glass is False and not cli("--glass", "none", "--no-pour-glass").bed.pour_glass
    )
    with pytest.raises(SceneError, match=r"bed.pour_glass needs a glass law"):
        cli("--glass", "none", "--pour-glass")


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
