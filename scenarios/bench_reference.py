"""Throughput of the reference engine in particle-steps per second, one core.

A settled bed of ~5000 EPS grains (cell 0.45 m wide, bed 0.235 m deep; settled
once by pymunk and cached in $PYMGRAN_CACHE/beds/), a steel bead resting just above it,
dt = 5 microseconds (the study's), as the study's own simulation would run it.
Run:  python scenarios/bench_reference.py [--steps N] [--friction]

The numba kernel is compiled (or loaded from its cache) before timing. One
core: the kernel is serial; NUMBA_NUM_THREADS does not matter. Reference
point: LAMMPS granular on one core does 0.15-0.19 us per particle-step, i.e.
5.3-6.7 million particle-steps per second.
"""

from __future__ import annotations

import argparse
import os
import platform
import time

os.environ.setdefault("PYMGRAN_NO_PROGRESS", "1")

from pymgran.engines.pour import get_bed  # noqa: E402
from pymgran.model.scene import Bed, Cell, Drop, Intruder, ReferenceNumerics, Scene  # noqa: E402
from pymgran.run.simulate import build_run  # noqa: E402


def cpu_name() -> str:
    try:
        for line in open("/proc/cpuinfo"):
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=4000)
    ap.add_argument("--dt", type=float, default=5e-6)
    ap.add_argument("--friction", action="store_true", help="with tangential Coulomb friction and rotation")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--width", type=float, default=0.45, help="cell width, m")
    ap.add_argument("--depth", type=float, default=0.235, help="bed depth, m")
    args = ap.parse_args(argv)
    scene = Scene(
        cell=Cell(width_m=args.width),
        bed=Bed(depth_m=args.depth),
        intruder=Intruder(kind="jet", rows=1, columns=1),
        drop=Drop(h0_m=0.0),
        engine="reference",
        reference=ReferenceNumerics(dt_s=args.dt, friction=args.friction),
    )
    t0 = time.perf_counter()
    bed = get_bed(scene)
    print(f"bed: {len(bed)} grains, phi {bed.phi:.3f} ({time.perf_counter() - t0:.1f} s to settle or load)")
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # dt = 5 us is above the steel-wall bound; the bead stays in the middle
        eng, run_obs = build_run(scene, bed)  # the engine alone is timed, without observers
    eng.step(10)  # compile / load the kernel
    n = eng.bed_count + run_obs.layout.count
    best = 0.0
    for _ in range(args.repeats):
        r0 = eng.rebuilds
        t = time.perf_counter()
        eng.step(args.steps)
        wall = time.perf_counter() - t
        rate = n * args.steps / wall
        best = max(best, rate)
        print(
            f"{args.steps} steps of {n} particles in {wall:.3f} s: {rate / 1e6:.2f} M particle-steps/s "
            f"({1e6 / rate * 1e3:.0f} ns per particle-step, {eng.rebuilds - r0} list rebuilds, "
            f"{eng.pair_count} listed pairs)"
        )
    print(
        f"best: {best / 1e6:.2f} M particle-steps/s on one core of {cpu_name()} "
        f"(friction {'on' if args.friction else 'off'}, dt {args.dt:g} s)"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
