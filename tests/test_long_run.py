"""Long-run robustness with the default solver settings (pymunk engine).

1. A settled small bed left alone for 5 s (an engine always holds an intruder:
   here one EPS grain set down on the surface, h0 = 0, i.e. one more bed grain)
   stays put: no explosion (the guard watches the whole run), the bulk packing
   fraction is constant within 0.5 %, and the residual creep dies out.
2. A steel bead set down on a bed deep enough to hold it (6 cm wide, 10 cm deep)
   comes to rest inside it within 0.5 s, and then sinks by less than 0.02 d over
   the next second (the glass's static friction holds it; solver creep would go on).
The measurements behind both bounds: docs/stability.md.
"""

import numpy as np
import pytest
from conftest import small_scene

from pymgran.bed.bed import bulk_phi, free_surface
from pymgran.engines.pour import get_bed
from pymgran.model.scene import Bed, Cell, Drop, Intruder, RunControl, Scene
from pymgran.run.observers.base import Observer
from pymgran.run.simulate import simulate

pytestmark = pytest.mark.slow

T_RUN_S = 5.0


class Snapshots(Observer):
    """The bed and the bead every 0.5 s."""

    needs_bed = True

    def __init__(self, sample_hz):
        self.interval = int(round(0.5 * sample_hz))
        self.t, self.bed, self.bead = [], [], []

    def observe(self, state):
        self.t.append(state.t)
        self.bed.append(state.bed_pos.copy())
        self.bead.append(state.intruder_pos.copy())
        return None


@pytest.fixture(scope="module")
def long_run():
    scene = small_scene("jet", n=1, h0=0.0, material="eps").replace(run=RunControl(t_max_s=T_RUN_S, stop_at_rest=False))
    bed = get_bed(scene)
    snaps = Snapshots(scene.run.sample_hz)
    res = simulate(scene, bed=bed, observers=[snaps], progress=False)  # the guard would raise on an explosion
    return scene, bed, res, snaps


def test_bed_left_alone_stays_put(long_run):
    scene, bed, res, s = long_run
    assert res["stop_reason"] == "t_max" and res["sim_time_s"] == pytest.approx(T_RUN_S)
    assert s.t[-1] == pytest.approx(T_RUN_S)
    d = scene.materials.eps.diameter_m
    width = scene.cell.width_m
    first, last = s.bed[0], s.bed[-1]
    moved = np.linalg.norm(last - first, axis=1)
    late = np.linalg.norm(last - s.bed[-2], axis=1)  # the last 0.5 s
    print(
        f"bed over {T_RUN_S:g} s: max {moved.max() / d:.3f} d, median {np.median(moved) / d:.4f} d; "
        f"last 0.5 s: max {late.max() / d:.4f} d, median {np.median(late) / d:.4f} d"
    )
    # measured: median 0.05 d, max 0.31 d (one grain, in the first 0.5 s); last 0.5 s: 0.003 d, 0.015 d
    assert np.max(moved) < 0.5 * d and np.median(moved) < 0.1 * d  # no explosion, no large creep
    assert np.max(late) < 0.05 * d and np.median(late) < 0.01 * d  # and what creep there is dies out
    phi = [bulk_phi(p, bed.radius, width, free_surface(p, bed.radius, width), samples=250) for p in (first, last)]
    print(f"phi {phi[0]:.4f} -> {phi[1]:.4f}")
    assert abs(phi[1] - phi[0]) / phi[0] < 0.005, phi
    # the surface settles by 0.07 d (measured): less than a tenth of a diameter
    assert abs(free_surface(last, bed.radius, width) - free_surface(first, bed.radius, width)) < 0.1 * d


def test_resting_steel_bead_does_not_sink():
    scene = Scene(
        cell=Cell(width_m=0.06),
        bed=Bed(depth_m=0.10),
        intruder=Intruder(kind="jet", rows=1),
        drop=Drop(h0_m=0.0),
        run=RunControl(t_max_s=1.5, stop_at_rest=False),
    )
    bed = get_bed(scene)
    snaps = Snapshots(scene.run.sample_hz)
    simulate(scene, bed=bed, observers=[snaps], progress=False)
    d = scene.materials.steel.diameter_m
    t = np.array(snaps.t)
    depth = bed.surface_y - np.array([b[0, 1] for b in snaps.bead])
    at = lambda s: depth[np.argmin(np.abs(t - s))]  # noqa: E731
    # Measured with the default numerics (dt 1e-4 s, 60 iterations), janssen glass at pymunk's calibrated
    # glass friction 0.453 (2026-12-24): the bead sinks in within ~0.6 s (3.83 cm at 0.5 s, 3.8483 at
    # 0.625 s), 3.8489 cm at 1 s and 3.8491 cm at every 0.125 s from 1.25 s to 2.5 s: the glass holds it.
    # (At the former 0.5 it was in by 0.2 s: 2.955 cm from 0.25 s to 3 s.)
    print(f"bead depth {at(1.0) * 100:.4f} cm at 1 s, {at(1.5) * 100:.4f} at 1.5 s")
    assert 0.02 < at(1.5) < bed.surface_y - 2 * d  # it stopped inside the bed, above the floor
    assert abs(at(1.5) - at(1.0)) < 0.02 * d, (at(1.5) - at(1.0)) / d  # and stays there
