"""The glass joints' static body, shared or one per joint: Chipmunk's step on the same state.

    python scenarios/bench_glass_anchor.py [--repeats 9] [--steps 40]

The default scene (rigid rod of 15, default bed, janssen glass, 1e-4 s / 60 iterations) after
200 steps from the impact; then, alternately, every glass joint re-attached to the space's one
static body and to a static body of its own (the engine's way), each followed by --steps bare
space.step calls. Prints the median CPU ms per step of each (the same evolving state, so the
two differ only in where the joints hang; a re-attached joint starts without its warm-start
impulse, alike for both).
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

os.environ.setdefault("PYMGRAN_NO_PROGRESS", "1")

import pymunk  # noqa: E402

from pymgran.engines import make_engine  # noqa: E402
from pymgran.engines.pour import get_bed  # noqa: E402
from pymgran.model.scene import Scene  # noqa: E402
from pymgran.physics.intruder import layout_intruder  # noqa: E402


def reattach(space, joints, own: bool) -> list:
    """The joints again, each on the space's static body or on a new static body of its own."""
    new = []
    for c in joints:
        body = c.b  # the glass joints' body B is the grain or bead, A the static anchor
        anchor = space.static_body
        if own:
            anchor = pymunk.Body(body_type=pymunk.Body.STATIC)
            space.add(anchor)
        if isinstance(c, pymunk.PivotJoint):
            j = pymunk.PivotJoint(anchor, body, c.anchor_a, c.anchor_b)
        else:
            j = pymunk.GearJoint(anchor, body, c.phase, c.ratio)
        j.max_bias, j.max_force = 0.0, c.max_force
        space.remove(c)
        space.add(j)
        new.append(j)
    return new


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=9)
    ap.add_argument("--steps", type=int, default=40)
    a = ap.parse_args(argv)
    scene = Scene()
    bed = get_bed(scene)
    eng = make_engine(scene, bed, layout_intruder(scene, bed))
    eng.step(200)
    space, dt = eng.space, eng.dt
    joints = [c for c in space.constraints if c.a.body_type == pymunk.Body.STATIC]
    times = {"shared": [], "own": []}
    for _ in range(a.repeats):
        for mode in times:
            joints = reattach(space, joints, mode == "own")
            t = time.process_time()
            for _ in range(a.steps):
                space.step(dt)
            times[mode].append(1e3 * (time.process_time() - t) / a.steps)
    med = {k: statistics.median(v) for k, v in times.items()}
    print(
        f"{len(joints)} glass joints, {a.repeats} x {a.steps} steps, median CPU ms per space.step: "
        f"one shared static body {med['shared']:.3f}, one each {med['own']:.3f} (x{med['shared'] / med['own']:.2f})"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
