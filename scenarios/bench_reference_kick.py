"""The reference kernel's half-kick loops, ns per particle, on the default scene's bed.

    python scenarios/bench_reference_kick.py [--calls 200] [--repeats 7]

The default scene (rigid rod of 15 on the default bed, the bed from $PYMGRAN_CACHE),
with the rod held still where the layout puts it; times the kernel's second half kick (_kick,
the whole bed) and the first half kick fused with the drift (_step, no list rebuild:
the bed is at rest) over --calls calls in one compiled loop, median of --repeats (process CPU time: the machine is shared). Prints
ns per particle.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

os.environ.setdefault("PYMGRAN_NO_PROGRESS", "1")

import numpy as np  # noqa: E402
from numba import njit  # noqa: E402

from pymgran.engines import reference_kernel as rk  # noqa: E402
from pymgran.engines.pour import get_bed  # noqa: E402
from pymgran.model.scene import Scene  # noqa: E402
from pymgran.run.simulate import build_run  # noqa: E402


@njit
def _kicks(calls, p, rigid, g, h, static, rows, n):
    for _ in range(calls):  # inside compiled code: no unboxing of the state per call
        rk._kick(p, rigid, g, h, static, rows, n)


@njit
def _steps(calls, p, walls, pl, tables, rigid, chain, num, tally, rows, n):
    for _ in range(calls):
        pl, _ = rk._step(p, walls, pl, tables, rigid, chain, num, tally, rows, n)
    return pl


def per_particle_ns(call, calls, repeats, n):
    call(1)  # compile
    times = []
    for _ in range(repeats):
        t = time.process_time()
        call(calls)
        times.append(time.process_time() - t)
    return 1e9 * statistics.median(times) / (calls * n)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--calls", type=int, default=200)
    ap.add_argument("--repeats", type=int, default=7)
    args = ap.parse_args(argv)
    scene = Scene(engine="reference")
    eng, _ = build_run(scene, get_bed(scene))
    p, num = eng.particles, eng.numerics
    eng.rigid.body[[rk.RB_VX, rk.RB_VY, rk.RB_OMEGA]] = 0.0  # held: no list rebuild in the timed steps
    rk.place_rigid(p, eng.rigid)
    n = len(p.radius)
    rows = np.arange(n)
    tally = rk.new_tally(0)
    kick = per_particle_ns(
        lambda c: _kicks(c, p, eng.rigid, num.g, 0.5 * num.dt, tally.static, rows, n), args.calls, args.repeats, n
    )
    step = per_particle_ns(
        lambda c: _steps(c, p, eng.walls, eng._list, eng.tables, eng.rigid, eng.chain, num, tally, rows, n),
        args.calls,
        args.repeats,
        n,
    )
    print(
        f"{n} particles, {args.calls} calls, median of {args.repeats}: second half kick {kick:.1f} ns per "
        f"particle, first half kick + drift {step:.1f} ns per particle"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
