"""Paired comparisons: two arms of one scene on the same bed seeds.

Each (scene, seed, arm) is one run; the table gives per scene the mean of
(arm b - arm a) of the final depth y_F and of the final tilt (rods) over the seeds
that have both runs, with its standard error (sd / sqrt(n)), and the mean CPU-time
ratio a / b. The runs are chaotic, so single pairs say little: only these means do.
A run that goes unstable is a row with stop_reason "unstable: ..." and no depth;
its pair is left out of the table, which counts such runs.

The CSV is appended as runs finish (a sweep stopped midway loses nothing already
run) and read back on a rerun, which runs only what is missing.
Used by scenarios/freeze_bias.py (arm column "freeze": 0 off, 1 frozen) and
scenarios/numerics_pair.py (arm column "numerics"); scenarios/realisations.py runs and
stores its drops with run_row and run_study (arm column "offset_m").
"""

from __future__ import annotations

import csv
import math
import os
import time
from typing import Callable

import numpy as np

#: the compared intruders, H0 = 0.15 m, the default glass (scene.Intruder keywords)
SCENES = {
    "bead": dict(kind="jet", rows=1, columns=1),
    "rigid15": dict(kind="rigid", n=15),
    "flexible15": dict(kind="flexible", n=15),
    "jet15x1": dict(kind="jet", rows=15, columns=1),
}
AWAKE_EVERY_S = 0.01
RESULT_COLUMNS = (
    "final_depth_m",
    "final_tilt_deg",
    "stop_reason",
    "stop_time_s",
    "steps",
    "wall_time_s",
    "cpu_time_s",
    "floor_limited",
    "wall_limited",
    "frozen_fraction_mean",
    "bed_particles",
    "awake",
    "shadow_displacement_m",
    "shadow_speed_m_s",
)


def columns(arm_col: str) -> tuple:
    return ("scene", "seed", arm_col, *RESULT_COLUMNS)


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


class ShadowLog:
    """An extra observer for an unfrozen run: far_bed.FarBedShadow run beside it (the
    grains the static far bed would hold, and what they did)."""

    needs_bed = False
    interval = 1

    def __init__(self, scene, bed):
        from pymgran.physics.far_bed import FarBedShadow

        self.scene, self.bed, self.make = scene, bed, FarBedShadow
        self.shadow = None

    def start(self, engine, scene, layout):
        self.shadow = self.make(self.scene.skip, self.bed.radius, float(np.max(layout.radius)))
        self.shadow.start(engine)
        engine.attach_freezer(self.shadow, self.scene.skip.check_steps(engine.dt))

    def observe(self, state):
        return None

    def finish(self, state):
        pass


def run_row(scene, label: str, seed: int, arm_col: str, arm, shadow: bool = False) -> dict:
    """Run one scene on its cached bed; the CSV row (an unstable run: a row that says so).
    shadow: in a run without a freeze rule, run the static far bed's rule beside it
    (ShadowLog: columns shadow_displacement_m, shadow_speed_m_s)."""
    from pymgran.engines.pour import get_bed
    from pymgran.model.errors import StabilityError
    from pymgran.run.simulate import simulate

    skip = scene.skip
    log = AwakeLog(scene.run.sample_hz, skip.freeze_bed or skip.static_far_bed)
    bed = get_bed(scene)
    extra = [log]
    if shadow and not (skip.freeze_bed or skip.static_far_bed):
        extra.append(ShadowLog(scene, bed))
    head = {"scene": label, "seed": seed, arm_col: arm}
    t, c = time.perf_counter(), time.process_time()
    try:
        res = simulate(scene, None, bed=bed, observers=extra, progress=False)
    except StabilityError as exc:
        return dict(
            head,
            final_depth_m=math.nan,
            final_tilt_deg=math.nan,
            stop_reason=f"unstable: {exc}",
            stop_time_s=math.nan,
            steps=0,
            wall_time_s=time.perf_counter() - t,
            cpu_time_s=time.process_time() - c,
            floor_limited="",
            wall_limited="",
            frozen_fraction_mean=math.nan,
            bed_particles=0,
            awake="",
        )
    return dict(
        head,
        **{
            k: res[k]
            for k in (
                "final_depth_m",
                "final_tilt_deg",
                "stop_reason",
                "stop_time_s",
                "steps",
                "frozen_fraction_mean",
                "bed_particles",
            )
        },
        wall_time_s=time.perf_counter() - t,
        cpu_time_s=time.process_time() - c,
        floor_limited=int(res["reached_floor"]),
        wall_limited=int(res["reached_wall"]),
        awake=" ".join(f"{a}:{b}" for a, b in log.rows),
        **shadow_columns(extra[-1] if len(extra) > 1 else None),
    )


def shadow_columns(log) -> dict:
    """The shadow's numbers for the CSV (blank without a shadow)."""
    if log is None:
        return {"shadow_displacement_m": "", "shadow_speed_m_s": ""}
    return {"shadow_displacement_m": log.shadow.max_displacement_m, "shadow_speed_m_s": log.shadow.max_speed_m_s}


def read_rows(path, arm_col: str, arm_type: Callable = str) -> list[dict]:
    """The runs a CSV of this module holds, with their numbers as numbers (blank: None)."""

    def num(v, kind=float):
        return None if v in ("", "None", None) else kind(v)

    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    return [
        dict(
            r,
            seed=int(r["seed"]),
            **{arm_col: arm_type(r[arm_col])},
            final_depth_m=num(r["final_depth_m"]),
            final_tilt_deg=num(r["final_tilt_deg"]),
            wall_time_s=float(r["wall_time_s"]),
            cpu_time_s=num(r.get("cpu_time_s")),
            frozen_fraction_mean=num(r["frozen_fraction_mean"]),
        )
        for r in rows
    ]


def paired(rows, key: str, arm_col: str, a, b):
    """(mean, sem, n) of arm b - arm a of `key` over the seeds with both runs."""
    by = {(r["seed"], r[arm_col]): r[key] for r in rows}
    d = [
        by[(s, b)] - by[(s, a)]
        for s, arm in by
        if arm == b and (s, a) in by and by[(s, b)] is not None and by[(s, a)] is not None
    ]
    d = np.array(d, float)
    d = d[np.isfinite(d)]  # a pair with an unstable run (no depth) is left out
    if len(d) == 0:
        return math.nan, math.nan, 0
    return float(d.mean()), float(d.std(ddof=1) / math.sqrt(len(d))) if len(d) > 1 else math.nan, len(d)


def is_limited(row) -> bool:
    """Whether a run touched the floor or a wall (its depth is not a result)."""
    return any(str(row.get(k, "")) in ("1", "True") for k in ("floor_limited", "wall_limited"))


def limited(rows) -> int:
    """How many runs touched the floor or a wall (a run with both flags counts once)."""
    return sum(is_limited(r) for r in rows)


def summary(rows, arm_col: str, a, b, names=("a", "b")) -> list[str]:
    """The table: per scene, n pairs, <y_F> of arm a, the paired difference b - a of y_F (cm, %)
    and of the tilt (deg), CPU time a / b (wall time where a row has none), the frozen fraction, unstable and limited runs."""
    lines = [
        f"scene        n  y_F {names[0]} (cm)  dy_F {names[1]}-{names[0]} (cm)    (%)    dtilt (deg)"
        "   time a/b  frozen  unstable  limited"
    ]
    for label in dict.fromkeys(r["scene"] for r in rows):
        mine = [r for r in rows if r["scene"] == label]
        bad = sum(str(r["stop_reason"]).startswith("unstable") for r in mine)
        base = np.nanmean([r["final_depth_m"] for r in mine if r[arm_col] == a and r["final_depth_m"] is not None])
        dy, sy, n = paired(mine, "final_depth_m", arm_col, a, b)
        rod = label.startswith(("rigid", "flex"))
        dt, st, _ = paired(mine, "final_tilt_deg", arm_col, a, b) if rod else (math.nan,) * 3
        ok = [r for r in mine if r["final_depth_m"] is not None and math.isfinite(r["final_depth_m"])]
        cost = {(r["seed"], r[arm_col]): r.get("cpu_time_s") or r["wall_time_s"] for r in ok}
        ratio = [cost[(s, a)] / cost[(s, b)] for s, arm in cost if arm == b and (s, a) in cost]
        frac = [r["frozen_fraction_mean"] for r in mine if r["frozen_fraction_mean"] is not None]
        lines.append(
            f"{label:11s} {n:2d}  {base * 100:8.2f}     {dy * 100:+6.2f} +- {sy * 100:4.2f}    "
            f"{dy / base * 100:+5.1f}   {dt:+6.1f} +- {st:4.1f}   x{np.mean(ratio):5.2f}   "
            f"{np.nanmean(frac) if frac else math.nan:5.2f}  {bad:5d}  {limited(mine):5d}"
        )
    return lines


def run_study(
    name: str, fn: Callable, tasks: list, out: str, arm_col: str, arm_type: Callable, key: Callable, workers: int
) -> list[dict]:
    """Run `fn` over the tasks not yet in OUT/<name>.csv (key(task) = (scene, seed, arm)),
    appending each row as it finishes; every row, old and new."""
    from pymgran.study.executor import map_tasks

    os.makedirs(out, exist_ok=True)
    path = os.path.join(out, f"{name}.csv")
    new = not os.path.exists(path)
    done = [] if new else read_rows(path, arm_col, arm_type)
    have = {(r["scene"], r["seed"], r[arm_col]) for r in done}
    todo = [t for t in tasks if key(t) not in have]
    if done:
        print(f"{name}: {len(done)} runs already in {path}, {len(todo)} to run", flush=True)
    with open(path, "a", newline="") as f:
        writer = csv.DictWriter(f, columns(arm_col))
        if new:
            writer.writeheader()

        def each(i, row):
            print(
                f"{row['scene']} seed {row['seed']} {arm_col} {row[arm_col]}: y_F {row['final_depth_m'] * 100:.2f} cm, "
                f"{row['wall_time_s']:.1f} s, {row['stop_reason']}",
                flush=True,
            )
            writer.writerow(row)
            f.flush()

        new_rows = map_tasks(fn, todo, workers=workers, each=each)
    return done + [dict(r, **{arm_col: arm_type(r[arm_col])}) for r in new_rows]


def report(name: str, lines: list[str], out: str, t0: float) -> None:
    """Write the table to OUT/summary.txt and print it, what was written and the wall time."""
    table = "\n".join(lines)
    with open(os.path.join(out, "summary.txt"), "w") as f:
        f.write(table + "\n")
    print(table)
    print(f"{name}: wrote {name}.csv and summary.txt in {out}")
    print(f"{name}: wall time {time.perf_counter() - t0:.0f} s")
