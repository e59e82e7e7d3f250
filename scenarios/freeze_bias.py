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
``--bed default`` the 0.25 x 0.25 m default bed (the scene's own run control).
Numerics: the scene default (pymunk 1e-4 s, 60 iterations) or ``--fast`` (2.5e-4 s, 30);
``--engine reference``: the reference engine (its default step; on the default bed with the
cross-check's run control, its runs costing ~100x pymunk's steps).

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
import csv
import math
import os
import sys
import time

os.environ.setdefault("PYMGRAN_NO_PROGRESS", "1")

import numpy as np  # noqa: E402

SCENES = {
    "bead": dict(kind="jet", rows=1, columns=1),
    "rigid15": dict(kind="rigid", n=15),
    "flexible15": dict(kind="flexible", n=15),
    "jet15x1": dict(kind="jet", rows=15, columns=1),
}
H0_M = 0.15
AWAKE_EVERY_S = 0.01
COLUMNS = ("scene", "seed", "freeze", "final_depth_m", "final_tilt_deg", "stop_reason", "stop_time_s", "steps",
           "wall_time_s", "frozen_fraction_mean", "bed_particles", "awake")


def make_scene(label: str, seed: int, freeze: bool, bed: str, fast: bool, engine: str = "pymunk"):
    from pymgran.scene import Bed, Cell, Drop, Intruder, PymunkNumerics, RunControl, Scene, Skipping

    kw = {}
    short = RunControl(t_max_s=2.0, rest_window_s=0.1, rest_displacement_m=5e-4)   # the cross-check's
    if bed == "small":
        kw = dict(cell=Cell(width_m=0.08), bed=Bed(depth_m=0.08, seed=seed), run=short)
    else:   # the reference (~100x pymunk's steps) with the cross-check's run control too
        kw = dict(bed=Bed(seed=seed), **(dict(run=short) if engine == "reference" else {}))
    sc = Scene(intruder=Intruder(**SCENES[label]), drop=Drop(h0_m=H0_M), skip=Skipping(freeze_bed=freeze),
               engine=engine, **kw)
    return sc.replace(pymunk=PymunkNumerics.fast()) if fast else sc


class AwakeLog:
    """An extra observer: the number of awake (not frozen) bed grains every AWAKE_EVERY_S."""

    needs_bed = False

    def __init__(self, sample_hz: float, on: bool):
        self.on = on
        self.interval = max(1, int(round(AWAKE_EVERY_S * sample_hz)))
        self.rows = []
        self.engine = None

    def start(self, engine, scene, layout):
        self.engine = engine

    def observe(self, state):
        if self.on:
            self.rows.append((round(state.t * 1000), int((~self.engine.frozen).sum())))
        return None

    def finish(self, state):
        pass


def run_one(task):
    label, seed, freeze, bed_kind, fast, engine = task
    from pymgran.bed import get_bed
    from pymgran.simulate import simulate

    from pymgran.errors import StabilityError

    sc = make_scene(label, seed, freeze, bed_kind, fast, engine)
    log = AwakeLog(sc.run.sample_hz, freeze)
    t = time.perf_counter()
    try:
        res = simulate(sc, None, bed=get_bed(sc), observers=[log], progress=False)
    except StabilityError as exc:
        return dict(scene=label, seed=seed, freeze=int(freeze), final_depth_m=math.nan, final_tilt_deg=math.nan,
                    stop_reason=f"unstable: {exc}", stop_time_s=math.nan, steps=0,
                    wall_time_s=time.perf_counter() - t, frozen_fraction_mean=math.nan, bed_particles=0, awake="")
    return dict(scene=label, seed=seed, freeze=int(freeze), final_depth_m=res["final_depth_m"],
                final_tilt_deg=res["final_tilt_deg"], stop_reason=res["stop_reason"], stop_time_s=res["stop_time_s"],
                steps=res["steps"], wall_time_s=time.perf_counter() - t,
                frozen_fraction_mean=res["frozen_fraction_mean"], bed_particles=res["bed_particles"],
                awake=" ".join(f"{a}:{b}" for a, b in log.rows))


def read_rows(path) -> list[dict]:
    """The runs a freeze_bias.csv holds, with their numbers as numbers (blank: None)."""
    def num(v, kind=float):
        return None if v in ("", "None") else kind(v)

    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    return [dict(r, seed=int(r["seed"]), freeze=int(r["freeze"]), final_depth_m=num(r["final_depth_m"]),
                 final_tilt_deg=num(r["final_tilt_deg"]), wall_time_s=float(r["wall_time_s"]),
                 frozen_fraction_mean=num(r["frozen_fraction_mean"])) for r in rows]


def paired(rows, key):
    """(mean, sem, n) of frozen - unfrozen of `key` over the seeds with both runs."""
    by = {(r["seed"], int(r["freeze"])): r[key] for r in rows}
    d = [by[(s, 1)] - by[(s, 0)] for s, f in by if f == 1 and (s, 0) in by
         and by[(s, 1)] is not None and by[(s, 0)] is not None]
    d = np.array(d, float)
    d = d[np.isfinite(d)]   # a pair with an unstable run (no depth) is left out
    if len(d) == 0:
        return math.nan, math.nan, 0
    return float(d.mean()), float(d.std(ddof=1) / math.sqrt(len(d))) if len(d) > 1 else math.nan, len(d)


def summary(rows) -> list[str]:
    lines = ["scene        n  y_F off (cm)  dy_F frozen-off (cm)    (%)    dtilt (deg)     speedup  frozen  unstable"]
    for label in dict.fromkeys(r["scene"] for r in rows):
        mine = [r for r in rows if r["scene"] == label]
        bad = sum(str(r["stop_reason"]).startswith("unstable") for r in mine)
        off = np.nanmean([r["final_depth_m"] for r in mine if not int(r["freeze"])])
        dy, sy, n = paired(mine, "final_depth_m")
        dt, st, _ = paired(mine, "final_tilt_deg") if label.startswith(("rigid", "flex")) else (math.nan,) * 3
        wall = {(r["seed"], int(r["freeze"])): r["wall_time_s"] for r in mine}
        ratio = [wall[(s, 0)] / wall[(s, 1)] for s, f in wall if f == 1 and (s, 0) in wall]
        frac = np.nanmean([r["frozen_fraction_mean"] for r in mine if int(r["freeze"])])
        lines.append(f"{label:11s} {n:2d}  {off * 100:8.2f}     {dy * 100:+6.2f} +- {sy * 100:4.2f}    {dy / off * 100:+5.1f}"
                     f"   {dt:+6.1f} +- {st:4.1f}   x{np.mean(ratio):5.2f}   {frac:5.2f}  {bad:5d}")
    return lines


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=8, help="bed seeds 0..N-1")
    ap.add_argument("--first-seed", type=int, default=0)
    ap.add_argument("--scenes", default=",".join(SCENES), help=f"comma-separated, of {', '.join(SCENES)}")
    ap.add_argument("--bed", choices=("small", "default"), default="small")
    ap.add_argument("--fast", action="store_true", help="pymunk 2.5e-4 s, 30 iterations")
    ap.add_argument("--engine", choices=("pymunk", "reference"), default="pymunk")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", default="renders/freeze_bias", help="output folder")
    ap.add_argument("--quick", action="store_true", help="smoke test: seed 0, the bead, small bed")
    args = ap.parse_args(argv)
    from pymgran.bed import get_bed
    from pymgran.executor import map_tasks

    scenes = ["bead"] if args.quick else [s.strip() for s in args.scenes.split(",") if s.strip()]
    bad = [s for s in scenes if s not in SCENES]
    if bad:
        ap.error(f"--scenes: unknown {', '.join(bad)}; allowed: {', '.join(SCENES)}")
    seeds = [args.first_seed] if args.quick else list(range(args.first_seed, args.first_seed + args.seeds))
    for seed in seeds:   # settle each bed once, before the workers share the cache
        get_bed(make_scene(scenes[0], seed, False, args.bed, args.fast, args.engine))
    t0 = time.perf_counter()
    os.makedirs(args.out, exist_ok=True)
    path = os.path.join(args.out, "freeze_bias.csv")
    new = not os.path.exists(path)
    done = [] if new else read_rows(path)
    have = {(r["scene"], r["seed"], r["freeze"]) for r in done}
    tasks = [(label, seed, freeze, args.bed, args.fast, args.engine) for label in scenes for seed in seeds for freeze in (False, True)
             if (label, seed, int(freeze)) not in have]
    if done:
        print(f"freeze_bias: {len(done)} runs already in {path}, {len(tasks)} to run", flush=True)
    out = open(path, "a", newline="")
    writer = csv.DictWriter(out, COLUMNS)
    if new:
        writer.writeheader()

    def each(i, row):
        print(f"{row['scene']} seed {row['seed']} freeze {row['freeze']}: y_F {row['final_depth_m'] * 100:.2f} cm, "
              f"{row['wall_time_s']:.1f} s, frozen {row['frozen_fraction_mean']}", flush=True)
        writer.writerow(row)
        out.flush()

    try:
        rows = done + list(map_tasks(run_one, tasks, workers=args.workers, each=each))
    finally:
        out.close()
    table = "\n".join(summary(rows))
    with open(os.path.join(args.out, "summary.txt"), "w") as f:
        f.write(table + "\n")
    print(table)
    print(f"freeze_bias: wrote {path} and summary.txt in {args.out}")
    print(f"freeze_bias: wall time {time.perf_counter() - t0:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
