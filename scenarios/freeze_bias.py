"""Bed freezing's bias, paired: frozen against unfrozen on the same beds.

For each scene (a single steel bead, rigid and flexible rods of N = 15, a 15 x 1
jet; H0 = 0.15 m, the default glass "janssen", pymunk) and each bed seed, the run
with ``skip.freeze_bed`` on and the run with it off start from the same bed; the
table gives per scene the mean difference (frozen - unfrozen) of the final depth
y_F and of the final tilt (rods) with its standard error over the seeds, the mean
wall-time ratio (unfrozen / frozen: the speedup), and the frozen fraction. Each
run's awake-grain count is sampled every 10 ms (the ``awake`` column: t_ms:count
pairs, frozen runs only).

Beds: ``--bed small`` (default) the cross-check's 8 x 8 cm beds (tests/test_crosscheck.py,
~290 grains, run control of the cross-check: t_max 2 s, rest 0.5 mm over 0.1 s);
``--bed default`` the default bed (the scene's own run control).
Numerics: the scene default (pymunk 1e-4 s, 60 iterations) or ``--fast`` (2.5e-4 s, 30);
``--engine reference``: the reference engine (its default step and, on the default bed, the
scene's own run control, as pymunk's).

Writes OUT/freeze_bias.csv (every run, appended as runs finish: a run that fails midway
loses nothing already run; run again, the script skips the runs the CSV holds and
summarises them all) and OUT/summary.txt (the table). A run that goes unstable is a row
with stop_reason "unstable: ..." and no depth; its seed's pair is left out of the table,
which counts such runs.
Run:  nice -n 10 python scenarios/freeze_bias.py --seeds 8 --out renders/freeze_bias
      python scenarios/freeze_bias.py --quick --out /tmp/fb   (smoke test: seed 0, the bead, small bed)
"""

from __future__ import annotations

import argparse
import os
import sys
import time

os.environ.setdefault("PYMGRAN_NO_PROGRESS", "1")

from pymgran.study import paired as pairs  # noqa: E402

SCENES = pairs.SCENES
H0_M = 0.15


def make_scene(label: str, seed: int, freeze: bool, bed: str, fast: bool, engine: str = "pymunk", rule: str = "load"):
    from pymgran.model.scene import Bed, Cell, Drop, Intruder, PymunkNumerics, RunControl, Scene, Skipping

    kw = {}
    short = RunControl(t_max_s=2.0, rest_window_s=0.1, rest_displacement_m=5e-4)  # the cross-check's
    if bed == "small":
        kw = dict(cell=Cell(width_m=0.08), bed=Bed(depth_m=0.08, seed=seed), run=short)
    else:
        kw = dict(bed=Bed(seed=seed))
    skip = Skipping(static_far_bed=freeze) if rule == "far" else Skipping(freeze_bed=freeze)
    sc = Scene(intruder=Intruder(**SCENES[label]), drop=Drop(h0_m=H0_M), skip=skip, engine=engine, **kw)
    if fast is True:
        return sc.replace(pymunk=PymunkNumerics.fast())
    return sc.replace(pymunk=PymunkNumerics(dt_s=float(fast))) if fast else sc


def run_one(task):
    label, seed, freeze, bed_kind, fast, engine, rule = task
    return pairs.run_row(
        make_scene(label, seed, freeze, bed_kind, fast, engine, rule),
        label,
        seed,
        "freeze",
        int(freeze),
        shadow=rule == "far",
    )


def paired(rows, key):
    """(mean, sem, n) of frozen - unfrozen of `key` over the seeds with both runs."""
    return pairs.paired(rows, key, "freeze", 0, 1)


def summary(rows) -> list[str]:
    """The paired table; with the far rule's shadow columns, per scene the largest
    displacement and speed of a grain while the rule would have held it static."""
    lines = pairs.summary(rows, "freeze", 0, 1, ("off", "frozen"))
    shadow = [r for r in rows if r.get("shadow_displacement_m") not in (None, "", "None")]
    for label in dict.fromkeys(r["scene"] for r in shadow):
        mine = [r for r in shadow if r["scene"] == label]
        d = max(float(r["shadow_displacement_m"]) for r in mine)
        v = max(float(r["shadow_speed_m_s"]) for r in mine)
        lines.append(
            f"{label}: in {len(mine)} unfrozen runs, a grain the far rule would hold static moved at most "
            f"{d * 1e6:.1f} um (speed at most {v * 1e3:.2f} mm/s) while it held it"
        )
    return lines


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=8, help="bed seeds 0..N-1")
    ap.add_argument("--first-seed", type=int, default=0)
    ap.add_argument("--scenes", default=",".join(SCENES), help=f"comma-separated, of {', '.join(SCENES)}")
    ap.add_argument("--bed", choices=("small", "default"), default="small")
    ap.add_argument("--fast", action="store_true", help="pymunk 2.5e-4 s, 30 iterations")
    ap.add_argument("--dt", type=float, help="pymunk step, s (60 iterations; instead of --fast)")
    ap.add_argument(
        "--rule",
        choices=("load", "far"),
        default="load",
        help="load: skip.freeze_bed (freezing.py); far: skip.static_far_bed (far_bed.py), whose "
        "unfrozen runs also report what the grains it would hold static did (shadow columns)",
    )
    ap.add_argument("--engine", choices=("pymunk", "reference"), default="pymunk")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", default="renders/freeze_bias", help="output folder")
    ap.add_argument("--quick", action="store_true", help="smoke test: seed 0, the bead, small bed")
    args = ap.parse_args(argv)
    from pymgran.engines.pour import get_bed

    scenes = ["bead"] if args.quick else [s.strip() for s in args.scenes.split(",") if s.strip()]
    bad = [s for s in scenes if s not in SCENES]
    if bad:
        ap.error(f"--scenes: unknown {', '.join(bad)}; allowed: {', '.join(SCENES)}")
    seeds = [args.first_seed] if args.quick else list(range(args.first_seed, args.first_seed + args.seeds))
    fast = args.dt if args.dt is not None else args.fast
    for seed in seeds:  # settle each bed once, before the workers share the cache
        get_bed(make_scene(scenes[0], seed, False, args.bed, fast, args.engine))
    t0 = time.perf_counter()
    tasks = [
        (label, seed, freeze, args.bed, fast, args.engine, args.rule)
        for label in scenes
        for seed in seeds
        for freeze in (False, True)
    ]
    rows = pairs.run_study(
        "freeze_bias", run_one, tasks, args.out, "freeze", int, lambda t: (t[0], t[1], int(t[2])), args.workers
    )
    pairs.report("freeze_bias", summary(rows), args.out, t0)
    return 0


if __name__ == "__main__":
    sys.exit(main())
