"""Stability map: where each engine's time step stops giving trustworthy numbers.

For each engine, a grid over time step dt x drop height H0 (impact speeds up to
sqrt(2 g 2 m) = 6.3 m/s) x intruder (a single steel bead, a 15 x 2 jet, rigid
and flexible rods of N = 15) x, for pymunk, solver iterations. Each run is short
(0.3 s of simulated time after the skipped free fall, stop-at-rest off) on a
small bed (0.10 m wide, 0.08 m deep, ~360 grains), with wall damping and
inelastic contacts on as in every run.

Detected per run, at every sample (the bed read at every sample, sampled fast
enough that an intruder bead moves at most half a radius between two samples,
or at every step when dt is coarser than that):
  nan      NaN or inf in any position or velocity;
  escape   a particle more than one EPS diameter outside the cell;
  tunnel   an intruder bead through a bed grain or a wall: an overlap deeper
           than the guard's OVERLAP_LIMIT (1.0: centres closer than the smaller
           radius) at a sample, or along the straight relative path between two
           samples, or a bead centre past a wall (the max_overlap column keeps
           the deepest overlap, so another limit can be applied to the CSV);
  energy   counted mechanical energy (pymgran/physics/energy.py) above the initial one
           by more than 5 % of the intruder's initial kinetic energy + the
           system's weight x 0.25 mm;
  drift    flexible rods: a pivot's two anchors > 5 % of a bead diameter apart.
A run is stable when none of them fires. Besides, each row says whether the
production run guard (pymgran/run/observers/guard.py, at its own cheaper sampling)
caught the run, so the map also measures the guard.

Outputs: renders/stability_<engine>.csv (one row per run) and
renders/stability_<engine>.png (heat maps: dt across, H0 up, one panel per
intruder, and for pymunk one row of panels per iteration count; colour = the
worst failure; the scene default is marked), and renders/stability_summary.md
with the largest stable dt per engine at H0 = 0.15 m and 1 m and the margins
of the defaults.

    python scenarios/stability_map.py                    # pymunk and, if it works, reference
    python scenarios/stability_map.py --engine pymunk --workers 2
    python scenarios/stability_map.py --engine reference --quick   # a smaller grid
    python scenarios/stability_map.py --plot-only        # redraw from the CSVs
"""

from __future__ import annotations

import argparse
import csv
import math
import os
import sys
import time
import warnings
from pathlib import Path

import numpy as np

os.environ.setdefault("PYMGRAN_NO_PROGRESS", "1")

from pymgran.model.errors import PymgranError, StabilityError  # noqa: E402
from pymgran.physics import energy  # noqa: E402
from pymgran.run.observers.base import Observer  # noqa: E402
from pymgran.run.observers.guard import (  # noqa: E402
    DRIFT_LIMIT,
    OVERLAP_LIMIT,
    StabilityGuard,
    chain_drift,
    first_nonfinite,
    first_outside,
    pair_overlap,
    self_overlap,
    wall_overlap,
)
from pymgran.run.tables import cell, csv_line  # noqa: E402
from pymgran.study.executor import run_tasks  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
RENDERS = ROOT / "renders"

INTRUDERS = {  # label -> Intruder kwargs
    "bead": dict(kind="jet", rows=1, columns=1),
    "jet15x2": dict(kind="jet", rows=15, columns=2),
    "rigid15": dict(kind="rigid", n=15),
    "flexible15": dict(kind="flexible", n=15),
}
H0S = (0.05, 0.15, 0.3, 0.6, 1.0, 2.0)
GRID = {
    "pymunk": dict(dt=(5e-5, 1e-4, 2.5e-4, 5e-4, 1e-3, 2e-3), iterations=(60,)),
    "reference": dict(dt=(5e-7, 1e-6, 2e-6, 4e-6, 8e-6, 1.6e-5, 3.2e-5), iterations=(None,)),
}
QUICK = {
    "pymunk": dict(dt=(1e-4, 2.5e-4, 1e-3, 4e-3), iterations=(30,)),
    "reference": dict(dt=(1e-6, 2e-6, 4e-6, 8e-6, 1.6e-5), iterations=(None,)),
}
QUICK_H0S = (0.15, 1.0, 2.0)
KINDS = ("stable", "drift", "energy", "tunnel", "escape", "nan")  # worst last
T_MAX_S = 0.3
WIDTH_M, DEPTH_M, HEIGHT_M = 0.10, 0.08, 2.5
SEED = 0

COLUMNS = [
    "engine",
    "intruder",
    "h0_m",
    "impact_speed_m_s",
    "dt_s",
    "iterations",
    "default_dt_s",
    "status",
    "failures",
    "first_failure",
    "first_failure_t_s",
    "first_failure_what",
    "guard_caught",
    "guard_t_s",
    "guard_what",
    "max_overlap",
    "max_energy_rise_over_tol",
    "max_joint_drift",
    "final_depth_m",
    "sim_time_s",
    "steps",
    "wall_time_s",
    "sample_hz",
    "bed_particles",
]


def map_scene(engine: str, intruder: str, h0: float, dt: float, iterations, sample_hz: float = 1000.0):
    from pymgran.model.scene import Bed, Cell, Drop, Intruder, PymunkNumerics, ReferenceNumerics, RunControl, Scene

    kw = {}
    if engine == "pymunk":
        kw["pymunk"] = PymunkNumerics(dt_s=dt, iterations=iterations)
    else:
        kw["reference"] = ReferenceNumerics(dt_s=dt)
    return Scene(
        cell=Cell(width_m=WIDTH_M, height_m=HEIGHT_M),
        bed=Bed(depth_m=DEPTH_M, seed=SEED),
        intruder=Intruder(**INTRUDERS[intruder]),
        drop=Drop(h0_m=h0),
        run=RunControl(t_max_s=T_MAX_S, sample_hz=sample_hz, stop_at_rest=False),
        engine=engine,
        **kw,
    )


def crossing(b0, b1, rb, g0, g1, rg, limit=OVERLAP_LIMIT):
    """Deepest overlap along the straight relative path of each (intruder bead,
    bed grain) pair between two samples, relative to the smaller radius:
    (fraction, bead, grain). A bead that passes through a grain between two
    samples shows up here even when both samples look clean."""
    if len(g0) == 0:
        return 0.0, -1, -1
    move = float(np.max(np.linalg.norm(b1 - b0, axis=1))) + float(np.max(np.linalg.norm(g1 - g0, axis=1)))
    reach = float(np.max(rb) + np.max(rg)) + move
    lo = np.minimum(b0.min(axis=0), b1.min(axis=0)) - reach
    hi = np.maximum(b0.max(axis=0), b1.max(axis=0)) + reach
    near = np.flatnonzero(((g1 >= lo) & (g1 <= hi)).all(axis=1))
    if len(near) == 0:
        return 0.0, -1, -1
    p0 = g0[near][None, :, :] - b0[:, None, :]
    p1 = g1[near][None, :, :] - b1[:, None, :]
    dp = p1 - p0
    dd = np.einsum("ijk,ijk->ij", dp, dp)
    s = np.clip(-np.einsum("ijk,ijk->ij", p0, dp) / np.where(dd > 0, dd, 1.0), 0.0, 1.0)
    closest = p0 + s[..., None] * dp
    dist = np.sqrt(np.einsum("ijk,ijk->ij", closest, closest))
    rb_ = np.broadcast_to(rb, (len(b0),))[:, None]
    rg_ = np.asarray(rg)[near][None, :]
    frac = (rb_ + rg_ - dist) / np.minimum(rb_, rg_)
    k = int(np.argmax(frac))
    i, j = divmod(k, len(near))
    return float(frac[i, j]), i, int(near[j])


class Probe(Observer):
    """Every detector of the map at every sample, plus the production guard in
    a non-stopping harness. Stops the run on nan or escape (nothing more to learn)."""

    needs_bed = True

    def __init__(self, scene, bed):
        self.scene, self.bed = scene, bed
        self.guard = StabilityGuard(scene, bed)
        self.rg = np.asarray(bed.radius, float)
        self.mg = np.asarray(bed.mass, float)
        d = scene.materials.eps.diameter_m
        self.lo = np.array([-d, -d])
        self.hi = np.array([scene.cell.width_m + d, scene.cell.height_m + d])
        self.walls = (0.0, scene.cell.width_m, 0.0)
        self.found = {}  # kind -> (t, what)
        self.guard_hit = None
        self.max_overlap = 0.0
        self.max_rise_ratio = -math.inf
        self.max_drift = 0.0
        self.prev = None
        self.e0 = self.tol = None
        self.samples = 0
        self.stop_at = None  # after nan / escape: a few more samples, so the guard may see it too

    def start(self, engine, scene, layout):
        self.guard.start(engine, scene, layout)
        self.rb = np.asarray(layout.radius, float)
        self.mb = np.asarray(layout.bead_mass, float)
        self.kind = layout.kind
        self.diam = float(2 * layout.radius[0])

    def _hit(self, kind, state, what):
        if kind not in self.found:
            self.found[kind] = (float(state.t), what)

    def observe(self, state):
        self.samples += 1
        if self.stop_at is not None:
            if self.guard_hit is None and self.samples <= self.stop_at:
                self._guard(state)
            return "unstable" if (self.guard_hit is not None or self.samples > self.stop_at) else None
        self._guard(state)
        return self._detect(state)

    def _guard(self, state):
        # the production guard sees the states it would see in a run (it reads the bed every 10th)
        if self.guard_hit is None:
            try:
                self.guard.observe(state)
            except StabilityError as exc:
                self.guard_hit = (float(state.t), str(exc))
            except PymgranError as exc:  # an invalid initial state
                self.guard_hit = (float(state.t), str(exc))

    def _unstable(self):
        self.stop_at = self.samples + self.guard.bed_interval + 1
        return None

    def _detect(self, state):
        ip, iv, bp, bv = state.intruder_pos, state.intruder_vel, state.bed_pos, state.bed_vel
        for who, p, v in (("intruder bead", ip, iv), ("bed grain", bp, bv)):
            i = first_nonfinite(p, v)
            if i is not None:
                self._hit("nan", state, f"{who} {i} NaN/inf")
                return self._unstable()
        for who, p in (("intruder bead", ip), ("bed grain", bp)):
            i = first_outside(p, self.lo, self.hi)
            if i is not None:
                self._hit("escape", state, f"{who} {i} left the cell")
                return self._unstable()
        # grains through each other: the production guard checks this too (it stopped
        # one map run that this probe, without the check, had called stable)
        f, i, j = self_overlap(bp, self.rg)
        if f > OVERLAP_LIMIT:
            self._hit("tunnel", state, f"grain {i} {f:.0%} into grain {j}")
        f, i, j = pair_overlap(ip, self.rb, bp, self.rg)
        self.max_overlap = max(self.max_overlap, f)
        if f > OVERLAP_LIMIT:
            self._hit("tunnel", state, f"bead {i} {f:.0%} into grain {j}")
        ov = wall_overlap(ip, self.rb, self.walls)
        if ov.max() > 1.0:
            self._hit("tunnel", state, f"bead {int(np.argmax(ov))} centre past a wall")
        if self.prev is not None:
            f, i, j = crossing(self.prev.intruder_pos, ip, self.rb, self.prev.bed_pos, bp, self.rg)
            self.max_overlap = max(self.max_overlap, f)
            if f > OVERLAP_LIMIT:
                self._hit("tunnel", state, f"bead {i} passed {f:.0%} through grain {j} between samples")
        e = energy.mechanical(state, self.mb, self.mg, self.scene.drop.gravity_m_s2)
        if self.e0 is None:
            self.e0 = e["total"]
            self.tol = energy.default_tolerance(
                e["intruder_kinetic"], self.mb.sum() + self.mg.sum(), self.scene.drop.gravity_m_s2
            )
        else:
            ratio = (e["total"] - self.e0) / self.tol
            self.max_rise_ratio = max(self.max_rise_ratio, ratio)
            if ratio > 1.0:
                self._hit("energy", state, f"energy +{e['total'] - self.e0:.3g} J (tol {self.tol:.2g} J)")
        if self.kind == "flexible":
            f, k = chain_drift(ip, state.intruder_angle, self.diam / 2.0)
            self.max_drift = max(self.max_drift, f)
            if f > DRIFT_LIMIT:
                self._hit("drift", state, f"joint {k} anchors {f:.1%} of a diameter apart")
        self.prev = state
        return None


def run_one(params: dict) -> dict:
    """One map run (in a worker process); returns its CSV row."""
    from pymgran.analysis.track import final_numbers
    from pymgran.engines.pour import get_bed
    from pymgran.physics.intruder import layout_intruder
    from pymgran.run.runner import run
    from pymgran.run.simulate import build_run

    engine_name, intruder, h0, dt, iters = (params[k] for k in ("engine", "intruder", "h0_m", "dt_s", "iterations"))
    scene = map_scene(engine_name, intruder, h0, dt, iters)
    bed = get_bed(scene)
    layout = layout_intruder(scene, bed)
    v = layout.max_speed
    # an intruder bead moves at most half a radius between samples (or one sample per step)
    r = float(layout.radius[0])
    sample_hz = min(max(1000.0, 2.0 * max(v, 0.5) / r), 1.0 / dt)
    scene = map_scene(engine_name, intruder, h0, dt, iters, sample_hz=sample_hz)
    row = dict(
        engine=engine_name,
        intruder=intruder,
        h0_m=h0,
        impact_speed_m_s=round(v, 4),
        dt_s=dt,
        iterations="" if iters is None else iters,
        sample_hz=round(sample_hz, 1),
        bed_particles=len(bed),
    )
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        engine, _ = build_run(scene, bed, layout=layout)  # the map runs its probe alone, not the run's observers
    from pymgran.model.scene import PymunkNumerics

    # the default a run of this scene would use (pymunk's depends on the impact speed)
    row["default_dt_s"] = (
        PymunkNumerics().resolved_dt(r, v) if engine_name == "pymunk" else getattr(engine, "default_dt", "")
    )
    probe = Probe(scene, bed)
    t0 = time.perf_counter()
    err = None
    try:
        with np.errstate(all="ignore"), warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            out = run(engine, [probe], t_max_s=T_MAX_S, sample_hz=sample_hz, scene=scene, layout=layout)
        state = out.state
    except Exception as exc:  # an engine that breaks on an exploded state (e.g. a neighbour list overflow)
        err = f"{type(exc).__name__}: {exc}"[:200]
        state = probe.prev
        probe.found.setdefault("nan", (float(engine.time), f"engine error {err}"))
    row["wall_time_s"] = round(time.perf_counter() - t0, 3)
    row["sim_time_s"] = round(float(engine.time), 6)
    row["steps"] = int(engine.steps)
    kinds = [k for k in KINDS[1:] if k in probe.found]
    worst = kinds[-1] if kinds else "stable"
    row["status"] = worst
    row["failures"] = "+".join(kinds)
    if kinds:
        first = min(kinds, key=lambda k: probe.found[k][0])
        row["first_failure"] = first
        row["first_failure_t_s"] = round(probe.found[first][0], 6)
        row["first_failure_what"] = probe.found[first][1]
    else:
        row["first_failure"] = row["first_failure_t_s"] = row["first_failure_what"] = ""
    row["guard_caught"] = probe.guard_hit is not None
    row["guard_t_s"] = "" if probe.guard_hit is None else round(probe.guard_hit[0], 6)
    row["guard_what"] = "" if probe.guard_hit is None else probe.guard_hit[1][:200]
    row["max_overlap"] = round(probe.max_overlap, 4)
    row["max_energy_rise_over_tol"] = round(probe.max_rise_ratio, 4) if math.isfinite(probe.max_rise_ratio) else ""
    row["max_joint_drift"] = round(probe.max_drift, 5) if intruder == "flexible15" else ""
    fin = ""
    if state is not None and np.all(np.isfinite(state.intruder_pos)):
        fin = round(final_numbers(layout.kind, state.intruder_pos, r, bed.surface_y)["final_depth_m"], 5)
    row["final_depth_m"] = fin
    return row


def engine_works(name: str) -> str | None:
    """None when the engine builds and steps a tiny scene, else why not."""
    try:
        from pymgran.engines.pour import get_bed
        from pymgran.run.simulate import build_run

        scene = map_scene(name, "bead", 0.15, GRID[name]["dt"][1], GRID[name]["iterations"][-1] or None)
        eng, _ = build_run(scene, get_bed(scene))
        eng.step(10)
        s = eng.state(bed=True)
        if not np.all(np.isfinite(s.intruder_pos)):
            return "non-finite state after 10 steps"
    except Exception as exc:  # ImportError, NotImplementedError, ...
        return f"{type(exc).__name__}: {exc}"
    return None


def run_map(
    engine: str, workers: int = 2, quick: bool = False, out_dir: Path = RENDERS, intruders=tuple(INTRUDERS)
) -> Path:
    """Run the map; with a subset of intruders, the other intruders' rows of an
    existing CSV are kept and only the named ones are run again."""
    grid = (QUICK if quick else GRID)[engine]
    h0s = QUICK_H0S if quick else H0S
    jobs = [
        dict(engine=engine, intruder=i, h0_m=h, dt_s=dt, iterations=it)
        for it in grid["iterations"]
        for i in intruders
        for h in h0s
        for dt in grid["dt"]
    ]
    jobs.sort(key=lambda j: j["dt_s"])  # the slow, small-dt runs first, so the pool stays busy
    from pymgran.engines.pour import get_bed

    get_bed(map_scene(engine, "bead", 0.15, grid["dt"][0], grid["iterations"][0]))  # settle the bed once
    out_dir.mkdir(parents=True, exist_ok=True)
    path = out_dir / f"stability_{engine}.csv"
    tmp = path.with_name(path.name + ".part")
    kept = [r for r in read_rows(path) if r["intruder"] not in intruders] if path.exists() else []
    t0 = time.perf_counter()
    rows = []
    results = run_tasks(run_one, jobs, workers=workers)
    with open(tmp, "w", newline="", encoding="utf-8") as f:
        f.write(csv_line(COLUMNS))
        for row in kept:
            f.write(csv_line([cell(row.get(c)) for c in COLUMNS]))
        try:
            for k, (i, row, exc) in enumerate(results, 1):
                if exc is not None:
                    row = {
                        **jobs[i],
                        "status": "nan",
                        "failures": "nan",
                        "first_failure": "nan",
                        "first_failure_what": f"worker error {type(exc).__name__}: {exc}"[:200],
                    }
                rows.append(row)
                f.write(csv_line([cell(row.get(c)) for c in COLUMNS]))
                f.flush()
                print(
                    f"[{k}/{len(jobs)} {time.perf_counter() - t0:6.0f} s] {engine} {row['intruder']:>10} "
                    f"H0={row['h0_m']:<4} dt={row['dt_s']:.2g} it={row.get('iterations', '')}: {row['status']}"
                    f" ({row.get('failures', '')}) {row.get('wall_time_s', '')} s",
                    flush=True,
                )
        finally:
            results.close()
    os.replace(tmp, path)
    print(f"{engine}: {len(jobs)} runs in {time.perf_counter() - t0:.0f} s wall -> {path}")
    return path


# -- reading and summarising ------------------------------------------------------------
def read_rows(path: Path) -> list[dict]:
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    for r in rows:
        r["h0_m"], r["dt_s"] = float(r["h0_m"]), float(r["dt_s"])
        r["iterations"] = int(r["iterations"]) if r.get("iterations") else None
    return rows


def largest_stable_dt(rows, h0: float, iterations=None, intruders=None, ignore=()) -> float | None:
    """Largest dt at which every intruder is stable at this H0, and every smaller dt of
    the grid is too (a stable island above a failure does not count). ignore: failure
    kinds not counted (e.g. "drift")."""
    intruders = intruders or list(INTRUDERS)
    sel = [
        r for r in rows if abs(r["h0_m"] - h0) < 1e-9 and r["iterations"] == iterations and r["intruder"] in intruders
    ]
    dts = sorted({r["dt_s"] for r in sel})
    best = None
    for dt in dts:
        here = [r for r in sel if r["dt_s"] == dt]

        def ok(r):
            return all(k in ignore for k in (r.get("failures") or "").split("+") if k)

        if len(here) < len(intruders) or not all(ok(r) for r in here):
            break
        best = dt
    return best


def summary(engine: str, rows: list[dict]) -> list[str]:
    lines = []
    iters = sorted({r["iterations"] for r in rows}, key=lambda x: -1 if x is None else x)
    for it in iters:
        tag = "" if it is None else f", {it} iterations"
        for h0 in (0.15, 1.0, 2.0):
            if not any(abs(r["h0_m"] - h0) < 1e-9 for r in rows):
                continue
            best = largest_stable_dt(rows, h0, it)
            nodrift = largest_stable_dt(rows, h0, it, ignore=("drift",))
            per = {i: largest_stable_dt(rows, h0, it, [i]) for i in INTRUDERS}
            defaults = sorted(
                {
                    float(r["default_dt_s"])
                    for r in rows
                    if r.get("default_dt_s") and abs(r["h0_m"] - h0) < 1e-9 and r["iterations"] == it
                }
            )
            dflt = max(defaults) if defaults else None
            margin = "" if (best is None or dflt is None) else f"; default {dflt:.3g} s, margin x{best / dflt:.3g}"
            nd = (
                "none"
                if nodrift is None
                else f"{nodrift:.3g} s" + ("" if dflt is None else f" (x{nodrift / dflt:.3g} the default)")
            )
            pers = ", ".join(f"{k} {'-' if v is None else f'{v:.3g}'}" for k, v in per.items())
            lines.append(
                f"- {engine}{tag}, H0 = {h0:g} m: largest stable dt (all intruders) "
                f"{'none in the grid' if best is None else f'{best:.3g} s'}{margin}; not counting joint "
                f"drift: {nd} (per intruder: {pers})"
            )
    caught = [r for r in rows if r["status"] != "stable"]
    n_caught = sum(1 for r in caught if str(r.get("guard_caught")).lower() == "true")
    false = sum(1 for r in rows if r["status"] == "stable" and str(r.get("guard_caught")).lower() == "true")
    lines.append(
        f"- {engine}: the run guard caught {n_caught} of {len(caught)} failed runs; "
        f"it stopped {false} of {len(rows) - len(caught)} stable runs"
    )
    return lines


def plot(engine: str, rows: list[dict], path: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import BoundaryNorm, ListedColormap

    colours = ["#2ca02c", "#bcbd22", "#ff7f0e", "#d62728", "#9467bd", "#000000"]
    cmap = ListedColormap(colours)
    norm = BoundaryNorm(np.arange(len(KINDS) + 1) - 0.5, len(KINDS))
    iters = sorted({r["iterations"] for r in rows}, key=lambda x: -1 if x is None else x)
    dts = sorted({r["dt_s"] for r in rows})
    h0s = sorted({r["h0_m"] for r in rows})
    fig, axes = plt.subplots(
        len(iters),
        len(INTRUDERS),
        figsize=(3.3 * len(INTRUDERS), 2.9 * len(iters) + 0.8),
        squeeze=False,
        sharex=True,
        sharey=True,
    )
    for a, it in enumerate(iters):
        for b, intr in enumerate(INTRUDERS):
            ax = axes[a, b]
            img = np.full((len(h0s), len(dts)), np.nan)
            for r in rows:
                if r["intruder"] == intr and r["iterations"] == it:
                    img[h0s.index(r["h0_m"]), dts.index(r["dt_s"])] = KINDS.index(r["status"])
            ax.imshow(np.ma.masked_invalid(img), origin="lower", cmap=cmap, norm=norm, aspect="auto")
            for r in rows:  # the guard's verdict: x where it stopped the run
                if r["intruder"] == intr and r["iterations"] == it and str(r.get("guard_caught")).lower() == "true":
                    ax.text(
                        dts.index(r["dt_s"]),
                        h0s.index(r["h0_m"]),
                        "x",
                        ha="center",
                        va="center",
                        color="white",
                        fontsize=8,
                    )
            # the default dt (pymunk: one value; reference: per scene, nearly constant)
            dflt = [
                float(r["default_dt_s"])
                for r in rows
                if r["intruder"] == intr and r["iterations"] == it and r.get("default_dt_s")
            ]
            if dflt:
                xd = np.interp(np.log(np.median(dflt)), np.log(dts), np.arange(len(dts)))
                ax.axvline(xd, color="k", ls="--", lw=1)
            if 0.15 in h0s:
                ax.axhline(h0s.index(0.15), color="k", ls=":", lw=0.8)
            ax.set_title(intr + ("" if it is None else f", {it} it."), fontsize=9)
            ax.set_xticks(range(len(dts)))
            ax.set_xticklabels([f"{d:.2g}" for d in dts], rotation=60, fontsize=7)
            ax.set_yticks(range(len(h0s)))
            ax.set_yticklabels([f"{h:g}" for h in h0s], fontsize=7)
            if b == 0:
                ax.set_ylabel("H0 (m)")
            if a == len(iters) - 1:
                ax.set_xlabel("dt (s)")
    handles = [plt.Rectangle((0, 0), 1, 1, color=c) for c in colours]
    fig.legend(handles, KINDS, loc="lower center", ncol=len(KINDS), fontsize=8, frameon=False)
    fig.suptitle(
        f"{engine}: stability over dt x H0 (worst failure per run; x = the run guard stopped it; "
        f"dashed: default dt; dotted: H0 = 0.15 m)",
        fontsize=9,
    )
    fig.tight_layout(rect=(0, 0.05, 1, 0.96))
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def write_summary(out_dir: Path = RENDERS) -> Path:
    lines = [
        "# Stability map summary",
        "",
        f"Written by scenarios/stability_map.py: {T_MAX_S} s runs on a {WIDTH_M} x {DEPTH_M} m bed; "
        "a dt is stable at an H0 when all four intruders are stable at it and at every smaller dt.",
        "",
    ]
    for engine in ("pymunk", "reference"):
        p = out_dir / f"stability_{engine}.csv"
        if p.exists():
            lines += summary(engine, read_rows(p))
    path = out_dir / "stability_summary.md"
    path.write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    return path


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--engine", choices=["pymunk", "reference", "both"], default="both")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--quick", action="store_true", help="a smaller grid (a few minutes)")
    ap.add_argument("--plot-only", action="store_true", help="redraw the PNGs and summary from the CSVs")
    ap.add_argument(
        "--intruders",
        default=",".join(INTRUDERS),
        help="comma-separated subset to run again (the others' rows of an existing CSV are "
        f"kept); default all: {','.join(INTRUDERS)}",
    )
    ap.add_argument("--out", type=Path, default=RENDERS)
    args = ap.parse_args(argv)
    engines = ["pymunk", "reference"] if args.engine == "both" else [args.engine]
    intruders = tuple(i for i in args.intruders.split(",") if i)
    bad = [i for i in intruders if i not in INTRUDERS]
    if bad or not intruders:
        ap.error(f"--intruders must name some of {', '.join(INTRUDERS)}, got {args.intruders!r}")
    for e in engines:
        csv_path = args.out / f"stability_{e}.csv"
        if not args.plot_only:
            why = engine_works(e)
            if why is not None:
                print(f"{e}: engine not usable ({why}); skipped", file=sys.stderr)
                continue
            run_map(e, args.workers, args.quick, args.out, intruders)
        if csv_path.exists():
            print("wrote", plot(e, read_rows(csv_path), args.out / f"stability_{e}.png"))
    write_summary(args.out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
