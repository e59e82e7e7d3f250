"""The pymunk engine's Python work around Chipmunk's step, piece by piece.

    python scenarios/bench_step.py [--steps 50] [--repeats 9] [--warm 200] [--state PATH]

The default scene (rigid rod N = 15, janssen glass) on the default bed (seed 0)
at the scene's numerics (1e-4 s, 60 iterations), after ``--warm`` engine steps from the impact.
Per repeat, over ``--steps`` steps each: ``PymunkEngine.step`` and a bare ``space.step`` alternated
(the same evolving bed), then the engine's pre-step work (apply_wall_damping) and its pieces,
each on the last step's arbiters: the batch arbiter read, the per-body contact loads
(BodyBatch.contacts), the glass joints' limits (glass_limits and _set_glass_limits), and the
damping forces (the rest of apply_wall_damping: velocity read, forces, batch write).
Prints the median CPU ms per step of each and the ratio engine step / space.step.
--state PATH: save the full state after the warm-up steps (npz) to compare two versions bit for bit.
--split: then Chipmunk's own step taken apart: bare space.step at 1 and at the scene's iterations,
alternated, with the glass joints and (at the end) without them: its fixed part (collision
detection, arbiter and joint set-up) and its cost per solver iteration, contacts and glass joints.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from pymgran.engines import make_engine
from pymgran.engines.chipmunk import _PAIR_IMPULSE
from pymgran.engines.pour import get_bed
from pymgran.model.scene import Scene
from pymgran.physics.intruder import layout_intruder


def per_step_ms(fn, steps: int) -> float:
    t = time.process_time()  # CPU time: steadier than wall time on a shared machine
    for _ in range(steps):
        fn()
    return 1e3 * (time.process_time() - t) / steps


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=50)
    ap.add_argument("--repeats", type=int, default=9)
    ap.add_argument("--warm", type=int, default=200)
    ap.add_argument("--state", default=None)
    ap.add_argument("--split", action="store_true")
    a = ap.parse_args(argv)
    scene = Scene()
    bed = get_bed(scene)
    eng = make_engine(scene, bed, layout_intruder(scene, bed))
    eng.step(a.warm)
    if a.state:
        s = eng.state(bed=True)
        np.savez(
            a.state,
            intruder_pos=s.intruder_pos,
            intruder_vel=s.intruder_vel,
            bed_pos=s.bed_pos,
            bed_vel=s.bed_vel,
            angle=s.intruder_angle,
        )
    space, dt, batch = eng.space, eng.dt, eng.batch
    phi = eng._glass_phi
    load = batch.contacts(True)[1]
    pieces = {
        "arbiter read": lambda: batch.arbiters(_PAIR_IMPULSE),
        "contact loads": lambda: batch.contacts(True),
        "glass limits": lambda: eng._set_glass_limits(eng.glass_limits(load / dt) * phi),
        "apply_wall_damping": eng.apply_wall_damping,
    }
    rows = {k: [] for k in ("engine.step", "space.step", *pieces)}
    for _ in range(a.repeats):
        rows["engine.step"].append(per_step_ms(lambda: eng.step(1), a.steps))
        rows["space.step"].append(per_step_ms(lambda: space.step(dt), a.steps))
        for k, fn in pieces.items():
            rows[k].append(per_step_ms(fn, a.steps))
    med = {k: statistics.median(v) for k, v in rows.items()}
    med["loads after the read"] = med["contact loads"] - med["arbiter read"]
    med["damping forces (rest)"] = med["apply_wall_damping"] - med["contact loads"] - med["glass limits"]
    print(
        f"bed {len(bed)} grains, dt {dt:g} s, {scene.pymunk.iterations} iterations, "
        f"{a.repeats} repeats x {a.steps} steps, medians, CPU ms per step"
    )
    for k, v in med.items():
        print(f"  {k:24s} {v:8.3f}")
    print(
        f"  engine.step / space.step {med['engine.step'] / med['space.step']:.3f}; "
        f"engine.step - space.step {med['engine.step'] - med['space.step']:.3f} ms"
    )
    if a.split:
        split_space_step(space, dt, a.steps, a.repeats)


def split_space_step(space, dt: float, steps: int, repeats: int) -> None:
    """Bare space.step (CPU ms) at 1 and at the space's iterations, with the glass joints (every
    constraint on the static body) and then without them; prints the fixed part and the cost
    per iteration of contacts and of glass joints (a straight line through the two counts)."""
    its = space.iterations

    def at(n_it):
        space.iterations = n_it
        return per_step_ms(lambda: space.step(dt), steps)

    def line(label):
        one, full = [], []
        for _ in range(repeats):
            one.append(at(1))
            full.append(at(its))
        t1, tn = statistics.median(one), statistics.median(full)
        per_it = (tn - t1) / (its - 1)
        print(f"  {label}: space.step {t1:.3f} ms at 1 iteration, {tn:.3f} at {its}; per iteration {per_it:.4f} ms")
        return t1 - per_it, per_it

    glass = [c for c in space.constraints if space.static_body in (c.a, c.b)]
    bodies = len(space.bodies)
    fixed_g, it_g = line(f"with the {len(glass)} glass joints")
    space.remove(*glass)
    fixed_n, it_n = line("without them")
    space.iterations = its
    print(
        f"  fixed part {fixed_n:.3f} ms (+{fixed_g - fixed_n:.3f} for the glass joints' set-up); per iteration: "
        f"contacts {it_n:.4f} ms, glass joints {it_g - it_n:.4f} ms; at {its} iterations the solver is "
        f"{its * it_g:.2f} of {fixed_g + its * it_g:.2f} ms ({bodies} bodies)"
    )


if __name__ == "__main__":
    main()
