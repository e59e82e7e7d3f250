"""Realisations from one bed: several drop positions on a wide bed, against separate seeds.

For each bed seed (one pour each) and each lateral offset of the release point, one run
of the scene (pymgran/study/paired.py's SCENES, H0 = 0.15 m, the default glass) on a fresh
copy of that bed. The table (pymgran/study/realisations.py) gives per scene the sd of y_F
across positions on one bed and across beds at one position, and F tests of a bed and a
position effect: drops far enough apart are as independent as separate seeds when
neither explains the spread (p not small, the two sds alike).

Writes OUT/realisations.csv (appended as runs finish; rerun, it runs only what is
missing) and OUT/summary.txt.
Run:  python scenarios/realisations.py --width 1.0 --depth 0.5 --offsets=-0.3,0,0.3 --seeds 3 \\
          --numerics 2.5e-4/60 --out renders/realisations
      python scenarios/realisations.py --quick --out /tmp/re   (smoke test: 2 seeds x 2 offsets, 16 x 6 cm bed)
"""

from __future__ import annotations

import argparse
import os
import sys
import time

os.environ.setdefault("PYMGRAN_NO_PROGRESS", "1")

from pymgran.study import paired as pairs  # noqa: E402
from pymgran.study import realisations  # noqa: E402

H0_M = 0.15
QUICK = dict(width=0.16, depth=0.06, offsets="-0.04,0.04", seeds=2, numerics="2.5e-4/30")


def make_scene(label: str, seed: int, offset: float, width: float, depth: float, setting: str | None):
    from pymgran.model.numerics import PymunkNumerics
    from pymgran.model.scene import Bed, Cell, Drop, Intruder, Scene

    sc = Scene(
        intruder=Intruder(**pairs.SCENES[label], offset_m=offset),
        drop=Drop(h0_m=H0_M),
        cell=Cell(width_m=width),
        bed=Bed(depth_m=depth, seed=seed),
    )
    return sc if setting is None else sc.replace(pymunk=PymunkNumerics.parse(setting))


def run_one(task):
    label, seed, offset, width, depth, setting = task
    return pairs.run_row(make_scene(label, seed, offset, width, depth, setting), label, seed, "offset_m", offset)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--width", type=float, default=1.0, help="cell and bed width, m (default: 1.0)")
    ap.add_argument("--depth", type=float, default=0.5, help="bed depth, m (default: 0.5)")
    ap.add_argument(
        "--offsets",
        default="-0.3,0,0.3",
        help="drop positions from the centre line, m, comma-separated; a leading minus needs "
        "the = form: --offsets=-0.3,0,0.3 (default)",
    )
    ap.add_argument("--seeds", type=int, default=4, help="bed seeds FIRST..FIRST+N-1 (default: 4)")
    ap.add_argument("--first-seed", type=int, default=0)
    ap.add_argument("--scenes", default="bead", help=f"comma-separated, of {', '.join(pairs.SCENES)}")
    ap.add_argument("--numerics", default=None, help="pymunk DT/ITERATIONS (default: the scene's, 1e-4 s / 60)")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", default="renders/realisations", help="output folder")
    ap.add_argument("--quick", action="store_true", help="smoke test: 2 seeds x 2 offsets, the bead, a 16 x 6 cm bed")
    args = ap.parse_args(argv)
    from pymgran.engines.pour import get_bed
    from pymgran.model.errors import SceneError

    if args.quick:
        for k, v in QUICK.items():
            setattr(args, k, v)
        args.scenes = "bead"
    scenes = [s.strip() for s in args.scenes.split(",") if s.strip()]
    bad = [s for s in scenes if s not in pairs.SCENES]
    if bad:
        ap.error(f"--scenes: unknown {', '.join(bad)}; allowed: {', '.join(pairs.SCENES)}")
    try:
        offsets = sorted({float(o) for o in args.offsets.split(",")})
    except ValueError:
        ap.error(f"--offsets must be numbers in m, comma-separated, got {args.offsets!r}")
    if len(offsets) < 2 or args.seeds < 2:
        ap.error(f"--offsets needs at least 2 positions and --seeds at least 2 (got {len(offsets)} and {args.seeds})")
    seeds = list(range(args.first_seed, args.first_seed + args.seeds))
    try:
        for label in scenes:  # every offset checked against the cell before anything runs
            for o in offsets:
                make_scene(label, seeds[0], o, args.width, args.depth, args.numerics)
    except SceneError as exc:
        ap.error(str(exc))
    t0 = time.perf_counter()
    for seed in seeds:  # pour each bed once, before the workers share the cache
        get_bed(make_scene(scenes[0], seed, offsets[0], args.width, args.depth, args.numerics))
    print(f"realisations: {len(seeds)} beds poured or read in {time.perf_counter() - t0:.0f} s", flush=True)
    tasks = [
        (label, seed, o, args.width, args.depth, args.numerics) for label in scenes for seed in seeds for o in offsets
    ]
    rows = pairs.run_study("realisations", run_one, tasks, args.out, "offset_m", float, lambda t: t[:3], args.workers)
    rows = [r for r in rows if r["offset_m"] in offsets and r["scene"] in scenes and r["seed"] in seeds]
    pairs.report("realisations", realisations.summary(rows), args.out, t0)
    return 0


if __name__ == "__main__":
    sys.exit(main())
