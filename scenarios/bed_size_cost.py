"""Run time against bed size (issue 13, part 3): the default scene (a rigid rod of 15
from H0 = 0.15 m, the default glass law) on beds of several widths and depths, one
process, one seed, the same numerics: CPU seconds per simulated second over the first
``--t`` s after release, the bed's settling time, and how many grains move (faster than
``--moving`` m/s) at the end of that time - the work a run does that the far bed does
not need. Freezing off (as the default) is the baseline freezing must beat;
``--freeze`` runs every bed a second time with ``skip.freeze_bed`` on (the same bed,
the same process) and records the awake (not frozen) grains over time.

    python scenarios/bed_size_cost.py --out renders/bed_size_cost [--quick] [--freeze] [--engine E]
    python scenarios/bed_size_cost.py --out DIR --plot A/awake.csv,B/awake.csv   (draw only)

Writes OUT/bed_size_cost.csv (one row per bed and freezing), OUT/awake.csv (t, awake
grains per frozen run, every 10 ms) and OUT/awake.png (the awake fraction over time),
and prints the table.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

FULL_SIZES = ((0.25, 0.15), (0.5, 0.15), (1.0, 0.15), (0.25, 0.3), (0.25, 0.6))
QUICK_SIZES = ((0.08, 0.06), (0.16, 0.06))
COLUMNS = ("width_m", "depth_m", "frozen", "status", "grains", "bed_s", "steps", "sim_s", "cpu_s", "cpu_per_sim_s", "moving_grains",
           "moving_fraction", "awake_end", "awake_mean", "dt_s")


def measure(width: float, depth: float, *, seed: int, t_s: float, dt: float, moving: float,
            freeze: bool = False, engine: str = "pymunk") -> tuple[dict, list]:
    """(table row, [(t s, awake grains), ...]) of one bed: the scene run for t_s through
    the run's own loop and observers (frozen: with skip.freeze_bed on)."""
    import dataclasses

    from pymgran.bed import get_bed
    from pymgran.runner import run
    from pymgran.scene import Bed, Cell, PymunkNumerics, Scene
    from pymgran.simulate import build_run

    sc = Scene(cell=Cell(width_m=width), bed=Bed(depth_m=depth, seed=seed), pymunk=PymunkNumerics(dt_s=dt),
               engine=engine)
    sc = sc.replace(skip=dataclasses.replace(sc.skip, freeze_bed=freeze),
                    run=dataclasses.replace(sc.run, stop_at_rest=False))
    t0 = time.process_time()
    bed = get_bed(sc)
    bed_s = time.process_time() - t0
    engine, obs = build_run(sc, bed)
    t0 = time.process_time()
    run(engine, list(obs), t_max_s=t_s, sample_hz=sc.run.sample_hz, scene=sc, layout=obs.layout)
    cpu = time.process_time() - t0
    n = engine.steps
    st = engine.state(bed=True)
    speed = np.hypot(st.bed_vel[:, 0], st.bed_vel[:, 1])
    k = int((speed > moving).sum())
    awake = list(obs.freezer.awake) if obs.freezer is not None else []
    counts = [a for _, a in awake]
    row = dict(width_m=width, depth_m=depth, frozen=freeze, status="ok", grains=len(bed), bed_s=round(bed_s, 2),
               steps=n, sim_s=round(n * engine.dt, 6), cpu_s=round(cpu, 3),
               cpu_per_sim_s=round(cpu / (n * engine.dt), 2), moving_grains=k, moving_fraction=round(k / len(bed), 4),
               awake_end=counts[-1] if counts else len(bed),
               awake_mean=round(float(np.mean(counts)), 1) if counts else len(bed), dt_s=engine.dt)
    return row, awake


def plot_awake(csvs, png, engines=None) -> None:
    """The awake fraction of the bed over time, one line per (awake.csv, bed size)."""
    import csv

    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 3.6))
    for k, path in enumerate(csvs):
        with open(path, newline="") as f:
            rows = list(csv.DictReader(f))
        grains = {}
        cost = Path(path).with_name("bed_size_cost.csv")
        if cost.exists():
            with open(cost, newline="") as f:
                grains = {(r["width_m"], r["depth_m"]): int(r["grains"]) for r in csv.DictReader(f) if r["grains"]}
        for size in dict.fromkeys((r["width_m"], r["depth_m"]) for r in rows):
            sel = [r for r in rows if (r["width_m"], r["depth_m"]) == size]
            n = grains.get(size) or max(int(r["awake"]) for r in sel)
            label = f"{size[0]} x {size[1]} m ({n} grains)" + (f", {engines[k]}" if engines else "")
            ax.plot([1000 * float(r["t_s"]) for r in sel], [int(r["awake"]) / n for r in sel], marker=".", label=label)
    ax.set_xlabel("time after release (ms)")
    ax.set_ylabel("awake fraction of the bed")
    ax.set_ylim(0, 1.05)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(png, dpi=100)
    plt.close(fig)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", required=True, help="output folder")
    ap.add_argument("--quick", action="store_true", help="two small beds, 0.02 s (smoke test)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--t", type=float, default=None, help="simulated time per bed, s (default 0.2; quick 0.02)")
    ap.add_argument("--dt", type=float, default=2.5e-4, help="pymunk step, s (default: the screening step)")
    ap.add_argument("--moving", type=float, default=1e-3, help="speed above which a grain counts as moving, m/s")
    ap.add_argument("--engine", choices=("pymunk", "reference"), default="pymunk",
                    help="engine (default pymunk; --dt is pymunk's, the reference takes its own)")
    ap.add_argument("--freeze", action="store_true", help="also run every bed with the frozen far bed")
    ap.add_argument("--plot", default=None, help="only draw OUT/awake.png from these awake.csv files (comma-separated)")
    ap.add_argument("--labels", default=None, help="with --plot: a label per file (comma-separated), e.g. the engines")
    ap.add_argument("--sizes", default=None, help="WxD,WxD,... in m (default: 0.25x0.15 .. 1x0.15, 0.25x0.6)")
    a = ap.parse_args(argv)
    t0 = time.perf_counter()
    os.environ.setdefault("PYMGRAN_NO_PROGRESS", "1")
    if a.sizes:
        try:
            sizes = [tuple(float(v) for v in s.split("x")) for s in a.sizes.split(",")]
        except ValueError:
            ap.error(f"--sizes must be WxD,WxD,... in metres, got {a.sizes!r}")
    else:
        sizes = QUICK_SIZES if a.quick else FULL_SIZES
    t_s = a.t if a.t is not None else (0.02 if a.quick else 0.2)
    import study
    from pymgran.errors import BedError
    from pymgran.tables import write_csv

    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    if a.plot:
        csvs = a.plot.split(",")
        labels = a.labels.split(",") if a.labels else None
        if labels is not None and len(labels) != len(csvs):
            ap.error(f"--labels needs one label per --plot file ({len(csvs)}), got {len(labels)}")
        missing = [c for c in csvs if not Path(c).is_file()]
        if missing:
            ap.error(f"--plot: no such file: {', '.join(missing)}")
        plot_awake(csvs, out / "awake.png", labels)
        study.done(__file__, t0, [out / "awake.png"])
        return 0
    rows, awake_rows = [], []
    for w, d in sizes:
        for freeze in ((False, True) if a.freeze else (False,)):
            try:
                row, awake = measure(w, d, seed=a.seed, t_s=t_s, dt=a.dt, moving=a.moving, freeze=freeze,
                                     engine=a.engine)
            except BedError as e:   # a bed that cannot be made is a row that says so, and the others go on
                rows.append(dict(width_m=w, depth_m=d, frozen=freeze, status=f"bed failed: {e}"))
                print(f"{w:.2f} x {d:.2f} m: {e}", flush=True)
                write_csv(out / "bed_size_cost.csv", rows, COLUMNS)
                break
            rows.append(row)
            awake_rows += [dict(width_m=w, depth_m=d, t_s=round(t, 6), awake=n) for t, n in awake[::10]]
            write_csv(out / "bed_size_cost.csv", rows, COLUMNS)   # after every run: nothing lost on a failure
            if awake_rows:
                write_csv(out / "awake.csv", awake_rows, ("width_m", "depth_m", "t_s", "awake"))
            r = rows[-1]
            print(f"{w:.2f} x {d:.2f} m{' frozen' if freeze else ''}: {r['grains']:6d} grains, bed {r['bed_s']:7.1f} s CPU, "
                  f"{r['cpu_per_sim_s']:8.1f} s CPU per simulated s, {r['moving_grains']} moving "
                  f"({100 * r['moving_fraction']:.1f} %), {r['awake_end']} awake after {r['sim_s']} s", flush=True)
    for freeze in (False, True):
        ok = [r for r in rows if r["status"] == "ok" and r["frozen"] == freeze]
        base = ok[0]["cpu_per_sim_s"] if ok else None
        for r in ok[1:]:
            print(f"{r['width_m']:.2f} x {r['depth_m']:.2f} m{' frozen' if freeze else ''} costs "
                  f"x{r['cpu_per_sim_s'] / base:.2f} the {ok[0]['width_m']:.2f} x {ok[0]['depth_m']:.2f} m bed per "
                  f"simulated second")
    written = [out / "bed_size_cost.csv"]
    if awake_rows:
        plot_awake([out / "awake.csv"], out / "awake.png")
        written += [out / "awake.csv", out / "awake.png"]
    study.done(__file__, t0, written)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
