"""What recording the forces on the intruder costs (Engine.record_forces), per engine and intruder.

An intruder is dropped into the bed as in a run (H0 = 0.15 m) and stepped for
--warm-ms past the impact, so that it is ploughing the bed; then blocks of one sample
(1 ms of steps) are timed alternately with recording on (the tally every step and
one read_forces per block, as the ForceRecorder does) and off, --blocks of each. It
prints the median wall time per block on and off and their ratio. One process: run it
under nice on a shared machine, and compare medians, not single blocks.
Run:  python scenarios/bench_forces.py [--quick] [--engines pymunk,reference] [--kinds rigid,flexible,jet]
"""

from __future__ import annotations

import argparse
import os
import time
import warnings

os.environ.setdefault("PYMGRAN_NO_PROGRESS", "1")

import numpy as np  # noqa: E402

from pymgran.engines.pour import get_bed  # noqa: E402
from pymgran.model.scene import Bed, Cell, Intruder, PymunkNumerics, Scene  # noqa: E402
from pymgran.run.runner import steps_per_sample  # noqa: E402
from pymgran.run.simulate import build_run  # noqa: E402


def scene_for(engine: str, kind: str, n: int, quick: bool, dt: float | None, reference_bed: str) -> Scene:
    intr = Intruder(kind="jet", rows=n, columns=1) if kind == "jet" else Intruder(kind=kind, n=n)
    sc = Scene(intruder=intr, engine=engine)
    if quick or (engine == "reference" and reference_bed == "small"):  # microsecond steps: the cross-check's bed
        sc = sc.replace(cell=Cell(width_m=0.08), bed=Bed(depth_m=0.08))
    if dt is not None and engine == "pymunk":
        sc = sc.replace(pymunk=PymunkNumerics(dt_s=dt, iterations=sc.pymunk.iterations))
    return sc


def time_blocks(eng, steps: int, blocks: int) -> tuple[float, float]:
    """(median s per block off, on), the blocks interleaved."""
    on, off = [], []
    for _ in range(blocks):
        eng.record_forces(False)
        t0 = time.perf_counter()
        eng.step(steps)
        off.append(time.perf_counter() - t0)
        eng.record_forces(True)  # (outside the timing: once per run in a real run)
        t0 = time.perf_counter()
        eng.step(steps)
        eng.read_forces()
        on.append(time.perf_counter() - t0)
    return float(np.median(off)), float(np.median(on))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--engines", default="pymunk,reference")
    ap.add_argument("--kinds", default="rigid,flexible,jet")
    ap.add_argument("--n", type=int, default=15, help="rod beads, or the jet's column height (default: 15)")
    ap.add_argument("--dt", type=float, help="pymunk dt, s (default: the scene's, 1e-4)")
    ap.add_argument("--warm-ms", type=float, default=30.0, help="ms stepped past the impact before timing")
    ap.add_argument("--blocks", type=int, default=40, help="timed blocks of each kind (default: 40)")
    ap.add_argument("--quick", action="store_true", help="the 8 x 8 cm bed for pymunk too")
    ap.add_argument(
        "--reference-bed",
        choices=["small", "default"],
        default="small",
        help="the reference engine's bed: the 8 x 8 cm cross-check bed, or the default bed",
    )
    args = ap.parse_args(argv)
    print("engine     kind      grains  dt_s      steps/block  off_ms  on_ms   on/off")
    for engine in args.engines.split(","):
        for kind in args.kinds.split(","):
            scene = scene_for(engine, kind, args.n, args.quick, args.dt, args.reference_bed)
            bed = get_bed(scene)
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                eng, _ = build_run(scene, bed)
            steps = steps_per_sample(eng.dt, scene.run.sample_hz)
            eng.step(int(round(args.warm_ms * 1e-3 / eng.dt)))
            off, on = time_blocks(eng, steps, args.blocks)
            print(
                f"{engine:10s} {kind:9s} {len(bed):6d}  {eng.dt:.3g}  {steps:11d}  {off * 1e3:6.2f}  {on * 1e3:6.2f}  "
                f"{on / off:6.3f}",
                flush=True,
            )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
