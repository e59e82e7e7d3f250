"""Cost of one simulated grain-second: LAMMPS running pymgran's exported deck against the
reference engine on the same scene, window and dt, one core each.

The scene: the default one (rigid rod N = 15 from H0 = 0.15 m on the default bed,
~2950 grains) with glass 'none' (the viscous glass alone: the physics both carry; LAMMPS has no
static glass) and the far-bed freezing off (LAMMPS has none), from impact for --window-s of
simulated time. Both start from the same particles (export_lammps builds the deck from a
ReferenceEngine). Cost = wall time / (grains x simulated time), s per grain-second; the engine's
stepping alone is timed (LAMMPS: its run command; reference: ReferenceEngine.step, kernel
compiled before timing). Medians over --repeats.
Run:  python scenarios/bench_lammps.py [--window-s 0.02] [--repeats 3] [--intruder rigid|jet]
Needs the lammps extra (pip install 'pymgran[lammps]').
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import statistics
import sys
import tempfile
import time

os.environ.setdefault("PYMGRAN_NO_PROGRESS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

from bench_reference import cpu_name  # noqa: E402  (scenarios/: the CPU named the same way)

from pymgran import __version__  # noqa: E402
from pymgran.model.scene import Glass, Intruder, Scene  # noqa: E402
from pymgran.study.export_lammps import _engine, run_deck, write_deck  # noqa: E402


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--window-s", type=float, default=0.02, help="simulated time from impact, s (default 0.02)")
    ap.add_argument("--repeats", type=int, default=1, help="timed runs of each engine, median (default 1)")
    ap.add_argument("--intruder", choices=["rigid", "jet"], default="rigid", help="default: rigid (N = 15)")
    args = ap.parse_args(argv)
    base = Scene()
    scene = base.replace(
        engine="reference",
        glass=Glass(law="none"),
        intruder=Intruder(kind=args.intruder, n=15),
        skip=dataclasses.replace(base.skip, freeze_bed=False),
    ).with_glass_calibration("janssen")
    from lammps import __version__ as lammps_version

    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        _, _, deck = write_deck(scene, tmp)
        steps = int(round(args.window_s / deck.dt_s))
        print(
            f"deck: {deck.n_atoms} atoms, dt {deck.dt_s:.4g} s, {steps} steps "
            f"({time.perf_counter() - t0:.1f} s to build)",
            flush=True,
        )
        eng = _engine(scene, None)
        grains, sim_s = eng.bed_count, steps * deck.dt_s
        eng.step(10)  # compile / load the kernel
        ref_wall = []
        for _ in range(args.repeats):
            e = _engine(scene, None)
            t = time.perf_counter()
            e.step(steps)
            ref_wall.append(time.perf_counter() - t)
            print(f"reference: {ref_wall[-1]:.2f} s", flush=True)
        lmp_wall = []
        for _ in range(args.repeats):
            out = run_deck(tmp, steps)
            lmp_wall.append(out["wall_s"])
            print(f"lammps:    {lmp_wall[-1]:.2f} s", flush=True)
    ref, lmp = statistics.median(ref_wall), statistics.median(lmp_wall)
    per = lambda w: w / (grains * sim_s)
    print(
        f"pymgran {__version__}, LAMMPS {lammps_version}, Python {sys.version.split()[0]}, {cpu_name()}, "
        f"{os.cpu_count()} cores (one used)"
    )
    print(f"scene {scene.name} glass none, {grains} grains, window {sim_s:.4g} s, {steps} steps, dt {deck.dt_s:.4g} s")
    print("| engine | wall s (median of %d) | s per grain-second | us per particle-step |" % args.repeats)
    print("| --- | --- | --- | --- |")
    for name, w in (("reference (numba)", ref), ("LAMMPS", lmp)):
        print(f"| {name} | {w:.2f} | {per(w):.4g} | {w / (deck.n_atoms * steps) * 1e6:.3f} |")
    print(f"ratio reference / LAMMPS: {ref / lmp:.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
