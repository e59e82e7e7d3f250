"""What the reference kernel's own sin/cos costs: ns per call against libm's, and per step.

Times (median of --repeats) 1e6 calls of engines/portable_math.sincos and of math.sin +
math.cos (glibc) on a rod's angle as the kernel steps it, then the reference engine's step
on the small scene (8 x 6 cm bed, seed 0, rigid 5-bead rod from 5 cm) that calls it once per
step (place_rigid): the extra per step is the difference of the two per-call figures.
Run:  python scenarios/bench_sincos.py
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import time

os.environ.setdefault("PYMGRAN_NO_PROGRESS", "1")

from numba import njit  # noqa: E402

from pymgran.engines.portable_math import sincos  # noqa: E402


@njit(cache=True)
def _ours(n, w_dt):
    a, acc = 0.0, 0.0
    for _ in range(n):
        a += w_dt
        s, c = sincos(a)
        acc += s + c
    return acc


@njit(cache=True)
def _libm(n, w_dt):
    a, acc = 0.0, 0.0
    for _ in range(n):
        a += w_dt
        acc += math.sin(a) + math.cos(a)
    return acc


def _median_ns(f, n, repeats):
    f(10, 1e-6)
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        f(n, 5.3e-6)
        times.append(time.perf_counter() - t)
    return statistics.median(times) / n * 1e9


def _step_ns(steps, repeats):
    from pymgran.engines.pour import get_bed
    from pymgran.model.scene import Bed, Cell, Drop, Intruder, Scene
    from pymgran.run.simulate import build_run

    scene = Scene(
        cell=Cell(width_m=0.08),
        bed=Bed(depth_m=0.06, seed=0),
        intruder=Intruder(kind="rigid", n=5),
        drop=Drop(h0_m=0.05),
        engine="reference",
    )
    eng, _ = build_run(scene, get_bed(scene))
    eng.step(10)
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        eng.step(steps)
        times.append(time.perf_counter() - t)
    return statistics.median(times) / steps * 1e9, eng.bed_count


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--calls", type=int, default=1_000_000)
    p.add_argument("--steps", type=int, default=5000)
    p.add_argument("--repeats", type=int, default=5)
    a = p.parse_args(argv)
    ours, libm = _median_ns(_ours, a.calls, a.repeats), _median_ns(_libm, a.calls, a.repeats)
    step, grains = _step_ns(a.steps, a.repeats)
    print(f"sincos: {ours:.1f} ns per call, libm sin + cos: {libm:.1f} ns (ratio {ours / libm:.2f})")
    print(
        f"reference step, {grains} grains + rigid rod: {step:.0f} ns; the own sin/cos adds "
        f"{ours - libm:+.1f} ns per step ({(ours - libm) / step:+.2%})"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
