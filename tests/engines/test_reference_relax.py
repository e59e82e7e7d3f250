"""The bed brought to rest under the reference engine's own contacts (reference_relax.py)."""

import dataclasses

import numpy as np
from conftest import small_scene

from pymgran.engines import reference_relax
from pymgran.engines.pour import get_bed
from pymgran.engines.reference import ReferenceEngine
from pymgran.physics.intruder import layout_intruder
from pymgran.physics.material_map import pair_models


def _pymunk_bed():
    scene = small_scene("jet", n=1)
    return scene, get_bed(scene)


def test_relax_moves_the_grains_by_about_their_overlaps_and_is_cached(tmp_path, monkeypatch):
    """A pymunk bed's overlaps are tens of Hertz overlaps of a grain's weight: relaxing it
    takes steps and moves grains by about the overlaps (the bed expands: a top grain of
    this 6 cm bed rises ~0.1 d); the second call reads
    the cache. (That the result is at rest: the test below, through the engine.)"""
    monkeypatch.setenv("PYMGRAN_CACHE", str(tmp_path))
    scene, bed = _pymunk_bed()
    pairs = pair_models(scene, None, has_bed=True)
    args = (bed.radius, bed.mass, pairs, scene.cell.width_m, 9.81, True, scene.reference.skin_m)
    x0, steps0 = reference_relax._relax(bed.pos, *args)
    assert steps0 > 0
    moved = np.hypot(*(x0 - bed.pos).T)
    d = 2 * bed.radius.min()
    assert np.median(moved) < 0.05 * d and moved.max() < 0.25 * d  # the overlaps, not a rearrangement
    assert np.array_equal(reference_relax.relax_bed(bed.pos, *args), x0)  # cached, same numbers


def test_a_settled_bed_stays_still_in_the_engine_built_on_it(tmp_path, monkeypatch):
    """get_bed of a reference scene settles the bed under the full dynamics and caches its
    contact history: an engine built on it (intruder 1 m up) starts at rest and stays so
    (no grain moves 1e-9 m in 10 ms; the settle ends when none is faster than 1e-5 m/s),
    while on the bare pymunk bed grains move by micrometres."""
    monkeypatch.setenv("PYMGRAN_CACHE", str(tmp_path))
    scene, raw = _pymunk_bed()
    scene = scene.replace(engine="reference")
    bed = get_bed(scene)
    assert len(list(tmp_path.glob("beds/settled_*.npz"))) == 2  # keyed by the raw and the settled bed
    assert bed.surface_y != raw.surface_y

    def moved_after(b, t=0.01):
        lay = layout_intruder(scene, b)
        lay = dataclasses.replace(lay, pos=lay.pos + (0.0, 1.0), velocity=np.zeros(2))
        eng = ReferenceEngine(scene, b, lay)
        x0 = eng.particles.pos[: len(b)].copy()
        eng.step(int(round(t / eng.dt)))
        return np.abs(eng.particles.pos[: len(b)] - x0).max()

    assert moved_after(bed) < 1e-9
    assert moved_after(raw) > 1e-6
