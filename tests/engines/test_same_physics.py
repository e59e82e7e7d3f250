"""One Scene, one physics: the reference and pymunk engines resolve the same contact
coefficients (friction, restitution), the same glass law and the same glass limits."""

import math

import numpy as np
import pytest
from conftest import small_scene

from pymgran.engines.chipmunk import PymunkEngine
from pymgran.engines.pour import get_bed
from pymgran.engines.reference import ReferenceEngine
from pymgran.engines.reference_kernel import RB_GLASS_CONST, RB_GLASS_PER_LOAD
from pymgran.model.scene import Glass, ReferenceNumerics
from pymgran.physics.intruder import layout_intruder


def _shape(body):
    return next(iter(body.shapes))


def _pymunk_pairs(eng):
    """Chipmunk's pair coefficients: the product of the two shapes' values."""
    bed, intr = _shape(eng.bed_bodies[0]), _shape(eng.intruder_bodies[0])
    wall = next(iter(eng.space.static_body.shapes))
    shapes = {"eps": bed, "intruder": intr, "wall": wall}
    return {
        f"{a}-{b}": (shapes[a].friction * shapes[b].friction, shapes[a].elasticity * shapes[b].elasticity)
        for a, b in (
            ("eps", "eps"),
            ("eps", "wall"),
            ("intruder", "eps"),
            ("intruder", "wall"),
            ("intruder", "intruder"),
        )
    }


def _pymunk_glass(eng, n_bodies):
    const, coeff = np.zeros(n_bodies), np.zeros(n_bodies)
    const[eng._glass_idx], coeff[eng._glass_idx] = eng._glass_const, eng._glass_coeff
    return const, coeff


def test_reference_friction_is_on_by_default():
    assert ReferenceNumerics().friction is True


@pytest.mark.parametrize(
    "kind, glass",
    [
        ("jet", Glass()),
        ("rigid", Glass()),
        ("flexible", Glass(law="constant", weight_fraction=0.5)),
        ("jet", Glass(law="none")),
    ],
)
def test_both_engines_resolve_the_same_contact_physics(kind, glass):
    kw = dict(rows=2, columns=2) if kind == "jet" else dict(n=3)
    scene = small_scene(kind=kind, **kw).replace(glass=glass)
    bed = get_bed(scene)
    layout = layout_intruder(scene, bed)
    pm = PymunkEngine(scene, bed, layout)
    ref = ReferenceEngine(scene.replace(engine="reference"), bed, layout)
    nb = len(bed)

    # friction on in the reference, as in pymunk: discs rotate, tangential forces act
    assert ref.friction and ref.rotates
    # every pair: the same Coulomb coefficient and the same restitution (at v_ref)
    pairs = _pymunk_pairs(pm)
    assert set(ref.pairs) <= set(pairs)
    for name, p in ref.pairs.items():
        mu, e = pairs[name]
        assert p.mu == pytest.approx(mu, rel=1e-12), name
        assert p.restitution == pytest.approx(e, rel=1e-12), name
        assert p.restitution_at(scene.reference.restitution_speed_m_s) == pytest.approx(e, abs=2e-3), name
    # the reference's contact tables are those pairs
    m_tab, muw = ref.tables.mu, ref.walls.mu
    assert m_tab[0, 0] == ref.pairs["eps-eps"].mu and m_tab[0, 1] == ref.pairs["intruder-eps"].mu
    assert np.all(muw[:nb] == ref.pairs["eps-wall"].mu) and np.all(muw[nb:] == ref.pairs["intruder-wall"].mu)
    # glass: the same law, the same static limits per body (const N, coeff N/N)
    pc, pk = _pymunk_glass(pm, len(pm.bed_bodies) + len(pm.intruder_bodies))
    gc, gk = ref.particles.glass_const, ref.particles.glass_per_load
    assert np.allclose(gc[:nb], pc[:nb], rtol=1e-12, atol=0)
    assert np.allclose(gk[:nb], pk[:nb], rtol=1e-12, atol=0)
    if kind == "rigid":  # one body in both engines
        rb = ref.rigid.body
        assert rb[RB_GLASS_CONST] == pytest.approx(pc[nb]) and rb[RB_GLASS_PER_LOAD] == pytest.approx(pk[nb])
    else:
        assert np.allclose(gc[nb:], pc[nb:]) and np.allclose(gk[nb:], pk[nb:])
    if glass.law == "none":
        assert not pc.any() and not pk.any() and not gc.any() and not gk.any()
    elif glass.law == "janssen":
        assert pk[:nb] == pytest.approx(scene.materials.eps.glass_friction * glass.tilt_sine)
    else:
        assert pc[:nb] == pytest.approx(glass.weight_fraction * scene.drop.gravity_m_s2 * bed.mass)
    # the viscous glass: the same beta per body
    beta_pm = np.array([b.mass for b in pm.bed_bodies]) * -np.log1p(-pm._lose[:nb, 0] * pm.dt) / pm.dt
    assert np.allclose(ref.beta[:nb], beta_pm, rtol=1e-9)
    assert math.isfinite(ref.dt) and ref.dt > 0
