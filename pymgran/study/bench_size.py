"""Run time against bed size: the default scene (a rigid rod of 15 from
H0 = 0.15 m, the default glass) on beds of several widths and depths, one process, one
seed, the same numerics: CPU seconds per simulated second over the first t_s after
release (process CPU time; the bed comes from the cache and is not counted), the grains
moving faster than ``moving`` m/s at the end, and with freezing the awake (not frozen)
grains over time. Used by ``pymgran bench`` (its "size" series) and
scenarios/bed_size_cost.py.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

#: simulated time of the untimed warm-up run (series), s
WARM_UP_S = 2e-3
FULL_SIZES = ((0.25, 0.15), (0.5, 0.15), (1.0, 0.15), (0.25, 0.3), (0.25, 0.6))
QUICK_SIZES = ((0.08, 0.06), (0.16, 0.06))
COLUMNS = (
    "width_m",
    "depth_m",
    "frozen",
    "status",
    "grains",
    "bed_s",
    "steps",
    "sim_s",
    "cpu_s",
    "cpu_per_sim_s",
    "moving_grains",
    "moving_fraction",
    "awake_end",
    "awake_mean",
    "dt_s",
    "engine",
)


def measure(
    width: float,
    depth: float,
    *,
    seed: int,
    t_s: float,
    dt: float,
    moving: float,
    freeze: bool = False,
    engine: str = "pymunk",
) -> tuple[dict, list]:
    """(table row, [(t s, awake grains), ...]) of one bed: the scene run for t_s through
    the run's own loop and observers (frozen: with skip.freeze_bed on)."""
    import dataclasses

    from ..engines.pour import get_bed
    from ..model.scene import Bed, Cell, PymunkNumerics, Scene
    from ..run.runner import run
    from ..run.simulate import build_run

    sc = Scene(
        cell=Cell(width_m=width), bed=Bed(depth_m=depth, seed=seed), pymunk=PymunkNumerics(dt_s=dt), engine=engine
    )
    sc = sc.replace(
        skip=dataclasses.replace(sc.skip, freeze_bed=freeze), run=dataclasses.replace(sc.run, stop_at_rest=False)
    )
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
    row = dict(
        engine=sc.engine,
        width_m=width,
        depth_m=depth,
        frozen=freeze,
        status="ok",
        grains=len(bed),
        bed_s=round(bed_s, 2),
        steps=n,
        sim_s=round(n * engine.dt, 6),
        cpu_s=round(cpu, 3),
        cpu_per_sim_s=round(cpu / (n * engine.dt), 2),
        moving_grains=k,
        moving_fraction=round(k / len(bed), 4),
        awake_end=counts[-1] if counts else len(bed),
        awake_mean=round(float(np.mean(counts)), 1) if counts else len(bed),
        dt_s=engine.dt,
    )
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


def series(
    sizes, *, engine="pymunk", freeze=(False, True), seed=0, t_s=0.2, dt=2.5e-4, moving=1e-3, out=None, log=print
) -> tuple[list, list]:
    """measure() over sizes x freeze: (rows, awake rows). A bed that cannot be made is a row
    that says so (the others go on); with out, bed_size_cost.csv and awake.csv are rewritten
    after every run, so nothing is lost on a failure. First a short untimed run of the first
    size per freeze setting: the reference's numba kernels compile on their first call in a
    process (tens of seconds with a cold cache), which would be counted to the first bed."""
    from ..model.errors import BedError
    from ..run.tables import write_csv

    rows, awake_rows = [], []

    def save():
        if out is not None:
            write_csv(Path(out) / "bed_size_cost.csv", rows, COLUMNS)
            if awake_rows:
                write_csv(Path(out) / "awake.csv", awake_rows, ("width_m", "depth_m", "t_s", "awake"))

    for fr in freeze:  # the warm-up, not recorded
        try:
            measure(*sizes[0], seed=seed, t_s=min(t_s, WARM_UP_S), dt=dt, moving=moving, freeze=fr, engine=engine)
        except BedError:
            break  # the first size's row says so below
    for w, d in sizes:
        for fr in freeze:
            try:
                row, awake = measure(w, d, seed=seed, t_s=t_s, dt=dt, moving=moving, freeze=fr, engine=engine)
            except BedError as e:
                rows.append(dict(engine=engine, width_m=w, depth_m=d, frozen=fr, status=f"bed failed: {e}"))
                save()
                log(f"{w:.2f} x {d:.2f} m: {e}")
                break
            rows.append(row)
            awake_rows += [dict(width_m=w, depth_m=d, t_s=round(t, 6), awake=n) for t, n in awake[::10]]
            save()
            log(
                f"{engine} {w:.2f} x {d:.2f} m{' frozen' if fr else ''}: {row['grains']:6d} grains, bed "
                f"{row['bed_s']:7.1f} s CPU, {row['cpu_per_sim_s']:8.1f} s CPU per simulated s, {row['moving_grains']} "
                f"moving ({100 * row['moving_fraction']:.1f} %), {row['awake_end']} awake after {row['sim_s']} s"
            )
    return rows, awake_rows


def plot_cost(csvs, png, labels=None) -> None:
    """CPU s per simulated s against the bed's grains (log-log): per (bed_size_cost.csv,
    freezing) a line through the beds of one depth (a width series) and one through the beds
    of one width (a depth series), each with two beds or more, points labelled W x D (m);
    labels: one per file (e.g. the engine)."""
    import csv

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    for k, path in enumerate(csvs):
        with open(path, newline="") as f:
            rows = [r for r in csv.DictReader(f) if r["status"] == "ok"]
        name = labels[k] if labels else (rows[0]["engine"] if rows else str(path))
        for frozen in (False, True):
            mine = [r for r in rows if (r["frozen"].lower() == "true") == frozen]
            series = [
                (f"widths at {d} m deep", [r for r in mine if r["depth_m"] == d])
                for d in dict.fromkeys(r["depth_m"] for r in mine)
            ]
            series += [
                (f"depths at {w} m wide", [r for r in mine if r["width_m"] == w])
                for w in dict.fromkeys(r["width_m"] for r in mine)
            ]
            for what, sel in series:
                if len(sel) < 2:
                    continue
                sel = sorted(sel, key=lambda r: int(r["grains"]))
                n, cost = [int(r["grains"]) for r in sel], [float(r["cpu_per_sim_s"]) for r in sel]
                ax.plot(
                    n,
                    cost,
                    marker="o" if frozen else "s",
                    ls="-" if frozen else "--",
                    label=f"{name}, {'frozen far bed' if frozen else 'every grain'}, {what}",
                )
                for r, x, y in zip(sel, n, cost):
                    ax.annotate(
                        f"{float(r['width_m']):g}x{float(r['depth_m']):g}",
                        (x, y),
                        fontsize=6,
                        textcoords="offset points",
                        xytext=(3, 3),
                    )
    ax.set(xscale="log", yscale="log", xlabel="grains in the bed", ylabel="CPU s per simulated s")
    ax.set_title("cost against bed size: the rigid rod of 15 (bed W x D, m)", fontsize=9)
    ax.legend(fontsize=6)
    fig.tight_layout()
    fig.savefig(png, dpi=100)
    plt.close(fig)


def ratios(rows) -> list[str]:
    """Each bed's cost per simulated second against the first bed's, per engine and freezing."""
    lines = []
    for eng in dict.fromkeys(r["engine"] for r in rows):
        for fr in (False, True):
            ok = [r for r in rows if r["engine"] == eng and r["status"] == "ok" and r["frozen"] == fr]
            for r in ok[1:]:
                lines.append(
                    f"{eng} {r['width_m']:.2f} x {r['depth_m']:.2f} m{' frozen' if fr else ''} costs "
                    f"x{r['cpu_per_sim_s'] / ok[0]['cpu_per_sim_s']:.2f} the {ok[0]['width_m']:.2f} x "
                    f"{ok[0]['depth_m']:.2f} m bed per simulated second"
                )
    return lines
