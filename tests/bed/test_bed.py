"""Bed preparation, measurement, files and cache."""

import numpy as np
import pytest
from conftest import small_scene

from pymgran.bed import bed as bedmod
from pymgran.bed.bed import BedState, bulk_phi, free_surface, load_bed, max_overlap, save_bed
from pymgran.engines import pour
from pymgran.engines.pour import get_bed
from pymgran.model.errors import SceneError


@pytest.fixture(scope="module")
def beds():
    return [get_bed(small_scene(seed=s)) for s in (0, 1)]


def test_settled_bed_is_disordered_loose_and_not_overlapping(beds):
    for b in beds:
        assert 150 < len(b) < 300
        # frictional deposition: looser than the hexagonal crystal (0.907), denser than random loose 2D (~0.75)
        assert 0.76 < b.phi < 0.88
        assert max_overlap(b.pos, b.radius) < 0.05  # stated tolerance: 5 % of a diameter
        assert abs(b.surface_y - 0.06) < 0.005
        assert np.all(b.pos[:, 1] + b.radius < 0.06 + 0.005)


def test_same_seed_same_bed_other_seed_other_packing(beds, tmp_path, monkeypatch):
    monkeypatch.setenv("PYMGRAN_CACHE", str(tmp_path))  # force a fresh settle
    again = get_bed(small_scene(seed=0))
    assert np.array_equal(again.pos, beds[0].pos)
    a, b = beds
    assert len(a) != len(b) or not np.allclose(a.pos, b.pos)
    # visibly different: most grains of seed 1 sit more than a radius from any grain of seed 0
    from scipy.spatial import cKDTree

    dist, _ = cKDTree(a.pos).query(b.pos)
    assert np.mean(dist > 0.5 * 2.35e-3) > 0.5


def test_cache_is_used(beds, monkeypatch):
    def boom(*a, **k):
        raise AssertionError("settled again despite the cache")

    monkeypatch.setattr(pour, "generate_bed", boom)
    cached = get_bed(small_scene(seed=0))
    assert np.array_equal(cached.pos, beds[0].pos)


def test_npz_round_trip_and_bad_files(beds, tmp_path):
    path = save_bed(tmp_path / "bed.npz", beds[0])
    b = load_bed(path)
    assert np.array_equal(b.pos, beds[0].pos) and b.phi == beds[0].phi and b.walls == beds[0].walls
    with pytest.raises(SceneError, match="does not exist"):
        load_bed(tmp_path / "missing.npz")
    (tmp_path / "junk.npz").write_bytes(b"this is not a zip file")
    with pytest.raises(SceneError, match="not an npz bed file"):
        load_bed(tmp_path / "junk.npz")
    (tmp_path / "notes.txt").write_text("a text file given as a bed\n")  # np.load would call it pickled data
    with pytest.raises(SceneError, match="notes.txt is not an npz bed file") as exc:
        load_bed(tmp_path / "notes.txt")
    assert "pickle" not in str(exc.value)
    np.savez(tmp_path / "partial.npz", pos=b.pos)
    with pytest.raises(SceneError, match="lacks"):
        load_bed(tmp_path / "partial.npz")
    bad = b.pos.copy()
    bad[3] = np.nan
    np.savez(
        tmp_path / "nan.npz",
        pos=bad,
        radius=b.radius,
        mass=b.mass,
        surface_y=b.surface_y,
        phi=b.phi,
        walls=np.array(b.walls),
    )
    with pytest.raises(SceneError, match="NaN"):
        load_bed(tmp_path / "nan.npz")
    out = b.pos.copy()
    out[0, 0] = -0.01
    np.savez(
        tmp_path / "out.npz",
        pos=out,
        radius=b.radius,
        mass=b.mass,
        surface_y=b.surface_y,
        phi=b.phi,
        walls=np.array(b.walls),
    )
    with pytest.raises(SceneError, match="outside the walls"):
        load_bed(tmp_path / "out.npz")


def test_phi_and_surface_of_a_known_packing():
    """A square lattice of touching discs has phi = pi/4 and a flat top."""
    r, w = 1e-3, 0.1
    xs, ys = np.meshgrid(np.arange(r, w - r / 2, 2 * r), np.arange(r, 0.05, 2 * r))
    pos = np.column_stack([xs.ravel(), ys.ravel()])
    rad = np.full(len(pos), r)
    top = free_surface(pos, rad, w)
    assert top == pytest.approx(ys.max() + r)
    assert bulk_phi(pos, rad, w, top) == pytest.approx(np.pi / 4, abs=0.01)


def test_target_phi_outside_the_reachable_range_is_refused():
    with pytest.raises(SceneError, match="bed.target_phi must be in"):
        get_bed(small_scene().replace(bed=small_scene().bed.__class__(depth_m=0.06, target_phi=0.66)))


def test_top_between_and_empty_bed(beds):
    b = beds[0]
    assert b.top_between(0.0, 0.08) == pytest.approx(np.max(b.pos[:, 1] + b.radius))
    assert BedState.empty(0.1).top_between(0, 0.1) == 0.0


def test_a_bed_that_does_not_come_to_rest_is_a_one_line_error_with_exit_code_2(tmp_path, monkeypatch, capsys):
    from pymgran.cli import main

    # an impossible rest (nothing is faster than 0 m/s... nor slower) and short limits: the failure path, fast
    monkeypatch.setattr(bedmod, "SETTLE_MAX_S", 0.3)
    monkeypatch.setattr(pour, "SETTLE_MAX_S", 0.3)
    monkeypatch.setattr(bedmod, "SETTLE_FINAL_MAX_S", 0.3)
    monkeypatch.setattr(pour, "SETTLE_FINAL_MAX_S", 0.3)
    monkeypatch.setattr(bedmod, "SETTLE_REST_SPEED_M_S", 0.0)
    monkeypatch.setattr(pour, "SETTLE_REST_SPEED_M_S", 0.0)
    monkeypatch.setattr(bedmod, "SETTLE_ACCEPT_SPEED_M_S", 0.0)
    monkeypatch.setattr(pour, "SETTLE_ACCEPT_SPEED_M_S", 0.0)
    code = main(["bed", "--bed-width", "0.05", "--bed-depth", "0.04", "--seed", "3", "--out", str(tmp_path / "b.npz")])
    err = capsys.readouterr().err
    assert code == 2
    assert err.count("\n") == 1 and "Traceback" not in err
    assert err.startswith("pymgran: BedError: bed (0.05 m x 0.04 m, seed 3) did not come to rest within 0.3 s")
    assert "mm/s over the last 0.25 s (needs < 0 mm/s)" in err
    assert not (tmp_path / "b.npz").exists()


def test_settle_limits_grow_with_depth():
    from pymgran.model.scene import Bed, Scene

    shallow = pour.settle_limits(Scene(bed=Bed(depth_m=0.15)), 0.3)
    deep = pour.settle_limits(Scene(bed=Bed(depth_m=0.45)), 0.9)
    assert shallow[1] == bedmod.SETTLE_FINAL_MAX_S and deep[1] == pytest.approx(3 * bedmod.SETTLE_FINAL_MAX_S)
    assert deep[0] - shallow[0] == pytest.approx((0.9**0.5 - 0.3**0.5) * (2 / 9.81) ** 0.5)


@pytest.mark.slow
def test_a_deeper_bed_settles_to_rest_and_stays_there():
    """0.10 m x 0.20 m (~900 grains, deeper than the default): made, at rest by the
    window criterion, and still at rest when settled again from where it ended."""
    bed = get_bed(small_scene(width=0.10, depth=0.20))
    assert 800 < len(bed) < 1100 and abs(bed.surface_y - 0.20) < 0.005 and 0.78 < bed.phi < 0.86
    assert bed.rest_speed_m_s < bedmod.SETTLE_ACCEPT_SPEED_M_S
    assert max_overlap(bed.pos, bed.radius) < 0.05
    sc = small_scene(width=0.10, depth=0.20)
    _, _, speed = pour._settle(
        sc, bed.pos, bed.radius, bed.mass, sc.bed.deposition_friction, np.zeros_like(bed.pos), 0.3, "again"
    )
    assert speed < bedmod.SETTLE_ACCEPT_SPEED_M_S  # its fastest grain, mean over 0.25 s


def test_a_bed_poured_in_layers_is_at_rest_uniform_and_keyed_apart(tmp_path, monkeypatch):
    """With the layer threshold lowered to 4 cm, a 0.08 x 0.10 m bed is poured in
    layers of 3 cm on static supports: it fills its depth, is at rest by the window
    criterion, does not overlap, has the monolithic bed's packing in every band, and
    a layered bed never shares the cache key of one poured at once."""
    monkeypatch.setenv("PYMGRAN_CACHE", str(tmp_path))
    sc = small_scene(width=0.08, depth=0.10)
    key_at_once = bedmod.bed_key(sc)
    monkeypatch.setattr(bedmod, "LAYERED_ABOVE_M", 0.04)
    monkeypatch.setattr(bedmod, "LAYER_M", 0.03)
    monkeypatch.setattr(pour, "LAYER_M", 0.03)  # the pour's own binding
    labels = []
    real_settle = pour._settle
    monkeypatch.setattr(pour, "_settle", lambda *a, **k: labels.append(a[7]) or real_settle(*a, **k))
    bed = pour.generate_bed(sc)
    assert sum("layer" in s for s in labels) >= 3 and labels[-1] == "settling bed"
    assert bedmod.bed_key(sc) != key_at_once
    assert abs(bed.surface_y - 0.10) < 0.005 and 0.78 < bed.phi < 0.86
    assert bed.rest_speed_m_s < bedmod.SETTLE_ACCEPT_SPEED_M_S
    assert max_overlap(bed.pos, bed.radius) < 0.05
    d = 2 * float(np.median(bed.radius))
    for lo in (3 * d, 0.04, 0.07):  # bottom, middle and top bands, each 2 cm
        sel = (bed.pos[:, 1] >= lo) & (bed.pos[:, 1] < lo + 0.02)
        n_expected = 0.08 * 0.02 * bed.phi / (np.pi * (d / 2) ** 2)
        assert abs(sel.sum() - n_expected) < 0.2 * n_expected  # no gap or pile-up at a layer's seam


def test_the_key_holds_the_pouring_code_and_nothing_else(monkeypatch):
    """Without a pour: an edit to a pouring definition's text changes the key, the same text
    gives the same key, an edit elsewhere in the same files (the run's code) does not."""
    from pymgran.model.scene import Scene

    real = bedmod._pour_sources()
    texts = dict(real)

    def key_with(rel, old, new):
        assert old in texts[rel]
        edited = [(r, t.replace(old, new, 1) if r == rel else t) for r, t in real]
        monkeypatch.setattr(bedmod, "_pour_sources", lambda: edited)
        bedmod.pour_code_hash.cache_clear()
        return bedmod.bed_key(Scene())

    try:
        bedmod.pour_code_hash.cache_clear()
        base = bedmod.bed_key(Scene())
        assert bedmod.bed_key(Scene()) == base and key_with("bed/bed.py", "", "") == base
        # the pour itself, a pymunk helper it calls, the kernel that orders its bodies
        assert key_with("engines/pour.py", "space.damping = 0.5", "space.damping = 0.6") != base
        assert key_with("engines/chipmunk.py", "space.collision_bias = ", "space.collision_bias = 1.0 * ") != base
        assert key_with("engines/chipmunk_kernel.py", "(x >> np.uint64(4))", "(x >> np.uint64(5))") != base
        # the run's code and the bed files' checks are not the pour
        assert (
            key_with(
                "engines/chipmunk.py", "class PymunkEngine(Engine):", "class PymunkEngine(Engine):\n    edited = True"
            )
            == base
        )
        assert key_with("bed/bed.py", "def load_bed(path) -> BedState:", "def load_bed(path, x=0) -> BedState:") == base
        assert key_with("engines/chipmunk_kernel.py", "def rod_bead_loads(", "def rod_bead_loads_(") == base
        # a listed definition that no longer exists is an error, not a silent key
        with pytest.raises(RuntimeError, match="'_settle'"):
            key_with("engines/pour.py", "def _settle(", "def _settle_renamed(")
    finally:
        monkeypatch.undo()
        bedmod.pour_code_hash.cache_clear()
    assert bedmod.bed_key(Scene()) == base


def test_every_definition_the_pour_names_is_in_the_key():
    """Each top-level function, class or constant of the listed files that a listed
    definition names (directly, or by a local import) is listed too; bed.py's settling
    constants are in the key's settings instead."""
    import ast
    from pathlib import Path

    root = Path(bedmod.__file__).parent.parent
    trees = {rel: ast.parse((root / rel).read_text()) for rel, _ in bedmod.POUR_CODE}
    top = {}
    for rel, tree in trees.items():
        for node in tree.body:
            names = (
                [node.name]
                if isinstance(node, (ast.FunctionDef, ast.ClassDef))
                else [
                    t.id for t in getattr(node, "targets", [getattr(node, "target", None)]) if isinstance(t, ast.Name)
                ]
            )
            for name in names:
                top[name] = node
    entries = [n for _, names in bedmod.POUR_CODE for n in names]
    listed = set(entries) | {n.split(".")[0] for n in entries}  # "Class.method": the class is named

    def body(name):
        head, _, method = name.partition(".")
        node = top[head]
        return next(n for n in node.body if getattr(n, "name", None) == method) if method else node

    def named(node):
        for n in ast.walk(node):
            if isinstance(n, ast.Name):
                yield n.id
            elif isinstance(n, ast.ImportFrom):
                yield from (a.name for a in n.names)

    # bed_key's settings, the key itself, and the container the pour returns its bed in
    not_code = set(named(top["bed_key"])) | {"bed_key", "BedState"}
    missing = {
        (name, used)
        for name in entries
        for used in named(body(name))
        if used in top and used not in listed and used not in not_code
    }
    assert not missing, f"add these to bed.POUR_CODE (or to bed_key's settings): {sorted(missing)}"
    assert {"_settle", "generate_bed", "make_space", "add_walls", "add_discs", "body_index"} <= listed


# -- beds poured with the glass acting (bed.pour_glass) ------------------------------------
def _glass(scene, **bed):
    import dataclasses

    return scene.replace(bed=dataclasses.replace(scene.bed, pour_glass=True, **bed))


def test_a_bed_poured_with_the_glass_is_looser_and_at_rest(beds):
    """The glass's static friction arrests grains as they come to rest: the same seed packs
    looser (0.815 -> 0.803 on the 0.15 x 0.10 m table beds; here at least 0.005 looser), at rest."""
    glassy = get_bed(_glass(small_scene(seed=0)))
    assert glassy.phi < beds[0].phi - 0.005
    assert glassy.rest_speed_m_s < bedmod.SETTLE_ACCEPT_SPEED_M_S
    assert max_overlap(glassy.pos, glassy.radius) < 0.05


def test_the_glass_pour_has_its_own_key_and_phi_table():
    import dataclasses

    plain, glassy = small_scene(), _glass(small_scene())
    assert bedmod.bed_key(plain) != bedmod.bed_key(glassy)
    # the pour's glass is pymunk's calibrated one: a scene's own glass constants (a calibration
    # scan) and its engine leave the bed as it is; the glass law and its tilt shape it
    weak = dataclasses.replace(glassy.materials.eps, glass_friction=0.2)
    assert bedmod.bed_key(glassy.replace(materials=dataclasses.replace(glassy.materials, eps=weak))) == (
        bedmod.bed_key(glassy)
    )
    assert bedmod.bed_key(glassy.replace(engine="reference")) == bedmod.bed_key(glassy)
    steep = glassy.replace(glass=dataclasses.replace(glassy.glass, tilt_sine=0.1))
    assert bedmod.bed_key(steep) != bedmod.bed_key(glassy)
    assert bedmod.bed_key(plain.replace(glass=steep.glass)) == bedmod.bed_key(plain)
    # the key reads the pour's glass constants as the pour takes them
    assert pour.pour_glass_scene(glassy.replace(engine="reference")) == glassy.replace(materials=None)
    per_bead = glassy.replace(glass=dataclasses.replace(glassy.glass, rigid_friction="per_bead"))
    assert bedmod.bed_key(per_bead) == bedmod.bed_key(glassy)  # the rod's friction is not the bed's
    # each pour has its own measured range; a target outside it names the other's
    lo_glass = min(r["phi_mean"] for r in bedmod.phi_table()["rows"] if r["pour_glass"])
    lo_plain = min(r["phi_mean"] for r in bedmod.phi_table()["rows"] if not r["pour_glass"])
    assert lo_glass < lo_plain - 0.01
    assert bedmod.friction_for_phi(lo_glass + 0.002, pour_glass=True) > 1.0
    with pytest.raises(SceneError, match=r"bed.target_phi must be in .*pour_glass false.*pour_glass true it is"):
        bedmod.friction_for_phi(lo_glass + 0.002)
    with pytest.raises(SceneError, match=r"bed.pour_glass needs a glass law with static friction"):
        glassy.replace(glass=dataclasses.replace(glassy.glass, law="none"), bed=glassy.bed)  # asked for, refused


@pytest.mark.slow
def test_the_loosest_glass_bed_is_at_its_target_and_at_rest_under_both_engines():
    """`--pour-glass --phi 0.785`: the bed is within 0.02 of its target (the done-when of the
    packing), and 0.3 s under each engine's run model (the intruder out of reach) leave its phi
    within 0.01 (the reference engine's Hertz relaxation loses ~0.005 on every bed) and, under
    pymunk, 99 % of the grains within a tenth of a diameter, all within one."""
    import dataclasses

    from pymgran.bed.bed import bulk_phi, free_surface
    from pymgran.engines import make_engine
    from pymgran.physics.intruder import layout_intruder

    scene = _glass(small_scene(width=0.15, depth=0.10), target_phi=0.785)  # the table beds' size
    scene = scene.replace(cell=dataclasses.replace(scene.cell, height_m=1.5))
    for engine in ("pymunk", "reference"):
        s = scene.replace(engine=engine, materials=None)
        bed = get_bed(s)
        assert abs(bed.phi - 0.785) < 0.02
        lay = layout_intruder(s, bed)
        lay = dataclasses.replace(lay, pos=lay.pos + np.array([0.0, 1.0]), velocity=np.zeros(2))
        eng = make_engine(s, bed, lay)
        eng.step(int(round(0.3 / eng.dt)))
        after = eng.state(bed=True).bed_pos
        w = s.cell.width_m
        assert abs(bulk_phi(after, bed.radius, w, free_surface(after, bed.radius, w)) - bed.phi) < 0.01
        if engine == "pymunk":  # a surface grain may roll: 99 % stay within 0.1 d, all within 1 d
            move = np.hypot(*(after - bed.pos).T) / (2 * bed.radius.mean())
            assert np.quantile(move, 0.99) < 0.1 and move.max() < 1.0
