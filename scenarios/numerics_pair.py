"""Numerics, paired: two settings of one engine's numerics on the same beds.

For each scene (bead, rigid15, flexible15, jet15x1 of pymgran/study/paired.py; H0 = 0.15 m,
the default glass, the default bed) and bed seed, one run at each
setting; the table (pymgran/study/paired.py) gives per scene the mean paired difference
b - a of y_F and of the tilt with its standard error, and the wall-time ratio a / b.
A setting is "DT/ITERATIONS", e.g. 1e-4/60 (the step in s, Chipmunk's iterations); with
--engine reference it is "adaptive" (the reference's default step) or a fixed step in s.
"ENGINE:SETTING" runs that arm on that engine, e.g. --a pymunk:1e-4/60 --b reference:adaptive:
the two engines paired on the same beds, each with its own calibrated constants.

Writes OUT/numerics_pair.csv (appended as runs finish; rerun, it runs only what is
missing) and OUT/summary.txt.
Run:  python scenarios/numerics_pair.py --a 1e-4/60 --b 2.5e-4/60 --seeds 16 --out renders/numerics_pair
      python scenarios/numerics_pair.py --engine reference --a adaptive --b 1.6e-6 --scenes rigid15 --seeds 8 --out DIR
      python scenarios/numerics_pair.py --a pymunk:1e-4/60 --b reference:adaptive --seeds 8 --out DIR
      python scenarios/numerics_pair.py --quick --out /tmp/np   (smoke test: seed 0, the bead, 8 x 6 cm bed)
"""

from __future__ import annotations

import argparse
import os
import sys
import time

os.environ.setdefault("PYMGRAN_NO_PROGRESS", "1")

from pymgran.study import paired as pairs  # noqa: E402

H0_M = 0.15


def arm(engine: str, setting: str) -> tuple[str, str]:
    """(engine, setting) of an arm: "ENGINE:SETTING" names its own engine, else --engine's."""
    head, sep, rest = setting.partition(":")
    return (head, rest) if sep else (engine, setting)


def numerics(engine: str, setting: str) -> dict:
    """The Scene section of a setting: pymunk "DT/ITERATIONS"; reference "adaptive" or a fixed dt (s)."""
    from pymgran.model.errors import SceneError
    from pymgran.model.numerics import PymunkNumerics, ReferenceNumerics

    engine, setting = arm(engine, setting)
    if engine not in ("pymunk", "reference"):
        raise SceneError(f"an arm's engine is pymunk or reference, got {engine!r}")

    if engine == "pymunk":
        return dict(pymunk=PymunkNumerics.parse(setting))
    if setting == "adaptive":
        return dict(reference=ReferenceNumerics())
    try:
        return dict(reference=ReferenceNumerics(dt_s=float(setting)))
    except ValueError:
        raise SceneError(f"a reference setting is 'adaptive' or a step in s, got {setting!r}") from None


def make_scene(label: str, seed: int, setting: str, quick: bool, engine: str = "pymunk"):
    from pymgran.model.scene import Bed, Cell, Drop, Intruder, Scene

    kw = dict(cell=Cell(width_m=0.08), bed=Bed(depth_m=0.06, seed=seed)) if quick else dict(bed=Bed(seed=seed))
    return Scene(
        engine=arm(engine, setting)[0],
        intruder=Intruder(**pairs.SCENES[label]),
        drop=Drop(h0_m=H0_M),
        **numerics(engine, setting),
        **kw,
    )


def run_one(task):
    label, seed, setting, quick, engine = task
    return pairs.run_row(make_scene(label, seed, setting, quick, engine), label, seed, "numerics", setting)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--a", default="1e-4/60", help="first setting DT/ITERATIONS (default: 1e-4/60)")
    ap.add_argument("--b", default="2.5e-4/60", help="second setting (default: 2.5e-4/60)")
    ap.add_argument("--seeds", type=int, default=16, help="bed seeds FIRST..FIRST+N-1 (default: 16)")
    ap.add_argument("--first-seed", type=int, default=0)
    ap.add_argument(
        "--scenes", default="bead,rigid15,flexible15,jet15x1", help=f"comma-separated, of {', '.join(pairs.SCENES)}"
    )
    ap.add_argument("--engine", default="pymunk", choices=["pymunk", "reference"])
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", default="renders/numerics_pair", help="output folder")
    ap.add_argument("--quick", action="store_true", help="smoke test: seed 0, the bead, an 8 x 6 cm bed")
    args = ap.parse_args(argv)
    from pymgran.engines.pour import get_bed
    from pymgran.model.errors import SceneError

    scenes = ["bead"] if args.quick else [s.strip() for s in args.scenes.split(",") if s.strip()]
    bad = [s for s in scenes if s not in pairs.SCENES]
    if bad:
        ap.error(f"--scenes: unknown {', '.join(bad)}; allowed: {', '.join(pairs.SCENES)}")
    if args.seeds < 1:
        ap.error(f"--seeds must be >= 1, got {args.seeds}")
    for name in ("a", "b"):
        try:
            numerics(args.engine, getattr(args, name))
        except SceneError as exc:
            ap.error(f"--{name}: {exc}")
    seeds = [args.first_seed] if args.quick else list(range(args.first_seed, args.first_seed + args.seeds))
    for seed in seeds:  # settle each bed once, before the workers share the cache
        get_bed(make_scene(scenes[0], seed, args.a, args.quick, args.engine))
    t0 = time.perf_counter()
    tasks = [(label, seed, s, args.quick, args.engine) for label in scenes for seed in seeds for s in (args.a, args.b)]
    rows = pairs.run_study("numerics_pair", run_one, tasks, args.out, "numerics", str, lambda t: t[:3], args.workers)
    rows = [r for r in rows if r["numerics"] in (args.a, args.b) and r["scene"] in scenes]
    pairs.report("numerics_pair", pairs.summary(rows, "numerics", args.a, args.b, (args.a, args.b)), args.out, t0)
    return 0


if __name__ == "__main__":
    sys.exit(main())
