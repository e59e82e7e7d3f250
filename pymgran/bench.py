"""Run time against error: the pymunk engine's accuracy knobs against a converged reference.

    pymgran bench [--quick] --out DIR [--workers 2] [--seeds 3] [--repeats 1]
    python scenarios/bench_time_vs_error.py [--quick] --out DIR

What is measured
----------------
* Scenes (all from H0 = 0.15 m): a single steel bead (a 1 x 1 jet), a rigid rod
  N = 15, a flexible rod N = 15, a 15 x 2 jet, each on ``--seeds`` bed seeds.
* The converged answer: the reference engine (Hertz, velocity Verlet, with its
  Coulomb friction on, as tests/test_crosscheck.py: the pymunk beds are frictional)
  at dt = 5, 2.5 and 1.25 microseconds, set explicitly (reference.dt_s); the
  finest is "converged", the other two show how far from converged they are. Jets
  have steel-steel contacts whose Hertz time (~13 us) is resolved by only ~3
  steps at 5 us, above the reference's own stability bound: those rows are
  flagged ``above_bound`` (and fail if the stability guard stops them).
* pymunk over a grid of dt, solver iterations, collision slop and bias.
* Error: per row ``error_rel`` = |y_F - y_F,conv| / y_F,conv against the converged
  reference run of the *same scene and bed seed*, and per configuration
  ``error_mean_rel`` = |<y_F> - <y_F,conv>| / <y_F,conv> of the means over seeds.
  The dynamics are chaotic: any change of numerics (even the reference's own dt)
  sends a run down another path on the same bed, so per-seed differences are
  dominated by that scatter (~ +/-10 % for a single bead); only seed means can be
  compared, and they carry a standard error of spread / sqrt(seeds).
  ``track_rms_m``: RMS distance between the intruder's centre track and the
  converged one, over the time both runs have in common.
* Cost: wall time of the run (engine construction + the loop; the bed comes from
  the cache), median over ``--repeats`` repeats (the runs are deterministic, so a
  repeat only re-measures time).
* Skipping (the ``skip`` group, default scene = rigid rod N = 15): every switch
  off in turn against all on, and all off (= ``pymgran run --no-skip``): frozen far
  bed, analytic free fall, stop at rest, recording only what was asked (off =
  frames of the whole bed at every sample), bed cache (off = the bed is settled
  anew). The ``width`` group runs the default scene on a bed twice as wide.
* Overhead: ``space.step`` alone against ``PymunkEngine.step`` over the same space,
  and the whole runner loop (observers) per step.

Outputs in DIR: time_vs_error.csv (one row per run), time_vs_error_summary.csv
(one row per scene and configuration), skip.csv-like rows in the same table
(column ``group``), time_vs_error.png (log-log Pareto plot), overhead.json,
README.md (plot, tables, the recommended setting).
"""

from __future__ import annotations

import csv
import dataclasses
import json
import math
import os
import statistics
import sys
import time
import warnings
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path

import numpy as np

SCENES = {
    "bead": dict(kind="jet", rows=1, columns=1),
    "rigid15": dict(kind="rigid", n=15),
    "flexible15": dict(kind="flexible", n=15),
    "jet15x2": dict(kind="jet", rows=15, columns=2),
}
#: the scene of ``pymgran run`` without options
DEFAULT_SCENE = "rigid15"
REFERENCE_DTS = (5e-6, 2.5e-6, 1.25e-6)
H0_M = 0.15

#: pymunk configurations: (dt_s, iterations, collision_slop_m, collision_bias); None = the Scene default
QUICK_PYMUNK = [
    (1 / 1000, 10, None, None),
    (1 / 2000, 30, None, None),
    (1 / 4000, 30, None, None),   # --fast
    (1 / 4000, 60, None, None),
    (1 / 10000, 30, None, None),
    (1 / 10000, 60, None, None),  # the default at H0 = 0.15 m
    (1 / 16000, 20, None, None),
    (1 / 10000, 60, 1e-4, None),
]
FULL_PYMUNK = [
    (1 / 500, 80, None, None),
    (1 / 2000, 30, None, None),
    (1 / 4000, 30, None, None),   # --fast
    (1 / 4000, 60, None, None),
    (1 / 10000, 30, None, None),
    (1 / 10000, 60, None, None),  # the default at H0 = 0.15 m
    (1 / 10000, 60, None, 0.1),
    (1 / 16000, 30, None, None),
]

SKIP_VARIANTS = ("all_on", "no_freeze", "no_freefall", "no_rest", "record_all", "no_cache", "all_off")

COLUMNS = ("group", "scene", "engine", "variant", "dt_s", "iterations", "collision_slop_m", "collision_bias",
           "seed", "bed_width_m", "bed_depth_m", "bed_particles", "status", "wall_s", "cpu_s", "loop_s", "bed_s",
           "steps", "ms_per_step", "final_depth_m", "y_conv_m", "error_rel", "track_rms_m", "stop_reason",
           "stop_time_s", "reached_floor", "above_bound", "frozen_fraction", "error")
SUMMARY_COLUMNS = ("scene", "engine", "dt_s", "iterations", "collision_slop_m", "collision_bias", "seeds",
                   "failed", "wall_s_median", "cpu_s_median", "y_mean_m", "y_sem_m", "y_conv_mean_m", "error_mean_rel", "error_sem_rel", "error_rel_mean",
                   "track_rms_m_mean", "speedup_vs_ref5us", "pareto")


@dataclasses.dataclass
class Plan:
    width_m: float
    depth_m: float
    seeds: tuple
    scenes: tuple
    pymunk: list
    ref_dts: tuple = REFERENCE_DTS
    t_max_s: float = 1.5
    repeats: int = 1
    skip_study: bool = True
    width_study: bool = True
    overhead: bool = True
    #: t_max of the runs that do not stop at rest (the Scene's default: 2 s)
    no_rest_t_max_s: float = 2.0
    #: seeds of the width study (None: all)
    width_seeds: tuple | None = None


def quick_plan(seeds=3) -> Plan:
    return Plan(width_m=0.10, depth_m=0.08, seeds=tuple(range(seeds)), scenes=tuple(SCENES), pymunk=QUICK_PYMUNK,
                t_max_s=1.2, no_rest_t_max_s=1.2, width_seeds=(0,))


def full_plan(seeds=3, scenes=("bead", "rigid15")) -> Plan:
    return Plan(width_m=0.25, depth_m=0.15, seeds=tuple(range(seeds)), scenes=tuple(scenes), pymunk=FULL_PYMUNK,
                t_max_s=1.5)


# -- scenes and one run ------------------------------------------------------------
def make_scene(label, seed, width_m, depth_m, *, engine="pymunk", numerics=None, t_max_s=1.5, freeze=False,
               stop_at_rest=True):
    from .scene import Bed, Cell, Drop, Intruder, PymunkNumerics, ReferenceNumerics, RunControl, Scene, Skipping

    kw = {}
    if engine == "pymunk":
        kw["pymunk"] = PymunkNumerics(**(numerics or {}))
    else:
        kw["reference"] = ReferenceNumerics(friction=True, **(numerics or {}))
    return Scene(cell=Cell(width_m=width_m), bed=Bed(depth_m=depth_m, seed=seed), intruder=Intruder(**SCENES[label]),
                 drop=Drop(h0_m=H0_M), run=RunControl(t_max_s=t_max_s, stop_at_rest=stop_at_rest), engine=engine,
                 skip=Skipping(freeze_bed=freeze), **kw)


def no_skip(scene):
    """``pymgran run --no-skip``: the scene with every skip switched off, and a newly settled bed.

    Off: the frozen far bed, stop at rest (the run goes to t_max), the bed cache.
    The analytic free fall is not a Scene switch (intruder.layout_intruder always
    skips the fall); the benchmark measures it with ``run_scene(freefall=False)``."""
    from .bed import get_bed

    scene = scene.replace(skip=dataclasses.replace(scene.skip, freeze_bed=False),
                          run=dataclasses.replace(scene.run, stop_at_rest=False))
    return scene, get_bed(scene, use_cache=False)


def run_scene(scene, bed=None, *, freefall=True, record_all=False, use_cache=True) -> dict:
    """One run as ``simulate`` does it (guard, freezer, track, rest), with the benchmark's switches.

    freefall=False: the intruder starts at rest at its release height and falls
    through the empty cell in the engine (time is then counted from the moment the
    analytic fall would have ended, so tracks compare). record_all: frames of the
    whole bed at every sample, in memory. Returns scalars plus the centre track."""
    from .analysis import final_numbers
    from .bed import get_bed
    from .engines import make_engine
    from .intruder import layout_intruder
    from .observers import BedFreezer, FrameCapture, RestDetector, StabilityGuard, TrackRecorder
    from .runner import run

    t0 = time.perf_counter()
    if bed is None:
        bed = get_bed(scene, use_cache=use_cache)
    t1, c1 = time.perf_counter(), time.process_time()
    layout = layout_intruder(scene, bed)
    t_shift = 0.0
    if not freefall and layout.fall_height_m > 0:
        t_shift = layout.fall_time_s
        rail = layout.pos + np.array([0.0, layout.fall_height_m]) if layout.release_pos is None else layout.release_pos
        layout = dataclasses.replace(layout, pos=rail, release_pos=None,
                                     velocity=np.zeros(2), fall_time_s=0.0, fall_height_m=0.0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # the reference's dt-above-bound warning: flagged below
        engine = make_engine(scene, bed, layout)
    rc = scene.run
    obs = [StabilityGuard(scene, bed), TrackRecorder()]
    track = obs[1]
    freezer = None
    if scene.skip.freeze_bed and len(bed) and engine.supports_freezing:
        freezer = BedFreezer(scene)
        obs.insert(1, freezer)
    rest = None
    if rc.stop_at_rest:
        rest = RestDetector(rc.rest_window_s, rc.rest_displacement_m, 1.0 / rc.sample_hz)
        obs.append(rest)
    if record_all:
        obs.append(FrameCapture(None, bed, rc.sample_hz))
    outcome = run(engine, obs, t_max_s=rc.t_max_s + t_shift, sample_hz=rc.sample_hz, scene=scene, layout=layout)
    t2, c2 = time.perf_counter(), time.process_time()
    radius = float(layout.radius[0])
    final = final_numbers(layout.kind, outcome.state.intruder_pos, radius, bed.surface_y)
    at_rest = outcome.reason == "rest"
    return dict(final_depth_m=final["final_depth_m"], wall_s=t2 - t1, cpu_s=c2 - c1, loop_s=outcome.wall_time_s, bed_s=t1 - t0,
                steps=outcome.steps, dt_s=engine.dt, stop_reason=outcome.reason,
                stop_time_s=(rest.rest_time_s if at_rest else outcome.state.t) - t_shift,
                reached_floor=bool(outcome.state.intruder_pos[:, 1].min() - radius < bed.walls[2] + radius),
                above_bound=bool(engine.dt > engine.stability_bound),
                frozen_fraction=None if freezer is None else freezer.mean_frozen_fraction,
                bed_particles=len(bed), t=track.t - t_shift, centre=track.pos.mean(axis=1))


# -- jobs --------------------------------------------------------------------------------
def _numerics(engine, cfg):
    if engine == "reference":
        return {"dt_s": cfg}
    dt, it, slop, bias = cfg
    d = {"dt_s": dt, "iterations": it}
    if slop is not None:
        d["collision_slop_m"] = slop
    if bias is not None:
        d["collision_bias"] = bias
    return d


def _job_scene(job):
    sw = job.get("switches", {})
    return make_scene(job["scene"], job["seed"], job["width_m"], job["depth_m"], engine=job["engine"],
                      numerics=job["numerics"], t_max_s=job["t_max_s"], freeze=sw.get("freeze", False),
                      stop_at_rest=sw.get("rest", True))


def run_job(job: dict) -> dict:
    """One benchmark row (a failed run is a row with status = error)."""
    os.environ.setdefault("PYMGRAN_NO_PROGRESS", "1")
    sw = job.get("switches", {})
    num = job["numerics"]
    row = dict(group=job["group"], scene=job["scene"], engine=job["engine"], variant=job.get("variant", ""),
               dt_s=num.get("dt_s"), iterations=num.get("iterations"),
               collision_slop_m=num.get("collision_slop_m"), collision_bias=num.get("collision_bias"),
               seed=job["seed"], bed_width_m=job["width_m"], bed_depth_m=job["depth_m"])
    try:
        scene = _job_scene(job)
        if job["engine"] == "pymunk":
            row["iterations"] = scene.pymunk.iterations
            row["collision_slop_m"] = scene.pymunk.collision_slop_m
            row["collision_bias"] = scene.pymunk.collision_bias
        walls, cpus, res = [], [], None
        for _ in range(max(1, job.get("repeats", 1))):
            res = run_scene(scene, freefall=sw.get("freefall", True), record_all=sw.get("record_all", False),
                            use_cache=sw.get("cache", True))
            extra = res["bed_s"] if not sw.get("cache", True) else 0.0   # settling a bed: one process, CPU-bound
            walls.append(res["wall_s"] + extra)
            cpus.append(res["cpu_s"] + extra)
        row.update({k: res[k] for k in ("final_depth_m", "loop_s", "bed_s", "steps", "stop_reason", "stop_time_s",
                                        "reached_floor", "above_bound", "frozen_fraction", "bed_particles")})
        row["dt_s"] = res["dt_s"]
        row["wall_s"] = statistics.median(walls)
        row["cpu_s"] = statistics.median(cpus)
        row["ms_per_step"] = 1e3 * res["loop_s"] / max(1, res["steps"])
        row["status"] = "ok"
        row["_t"], row["_c"] = res["t"], res["centre"]
    except Exception as exc:  # noqa: BLE001 - a failed run is data
        row["status"] = "error"
        row["error"] = f"{type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''}"[:300]
    return row


def plan_jobs(plan: Plan) -> list[dict]:
    base = dict(width_m=plan.width_m, depth_m=plan.depth_m, t_max_s=plan.t_max_s, repeats=plan.repeats)
    jobs = []
    for dt in sorted(plan.ref_dts):
        for label in plan.scenes:
            for seed in plan.seeds:
                jobs.append(dict(base, group="grid", scene=label, engine="reference", seed=seed,
                                 numerics=_numerics("reference", dt), cost=1.0 / dt))
    if plan.skip_study:
        on = dict(freeze=True, freefall=True, rest=True, record_all=False, cache=True)
        flips = {"all_on": {}, "no_freeze": {"freeze": False}, "no_freefall": {"freefall": False},
                 "no_rest": {"rest": False}, "record_all": {"record_all": True}, "no_cache": {"cache": False},
                 "all_off": {"freeze": False, "freefall": False, "rest": False, "record_all": True, "cache": False}}
        for variant in SKIP_VARIANTS:
            for seed in plan.seeds:
                t_max = plan.no_rest_t_max_s if not dict(on, **flips[variant])["rest"] else plan.t_max_s
                jobs.append(dict(base, group="skip", scene=DEFAULT_SCENE, engine="pymunk", seed=seed, variant=variant,
                                 numerics={}, switches=dict(on, **flips[variant]), t_max_s=t_max, cost=0.0))
    if plan.width_study:
        for factor in (1, 2):
            for variant, freeze in (("freeze", True), ("no_freeze", False)):
                for seed in (plan.width_seeds or plan.seeds):
                    jobs.append(dict(base, group="width", scene=DEFAULT_SCENE, engine="pymunk", seed=seed,
                                     variant=f"x{factor}_{variant}", width_m=plan.width_m * factor, numerics={},
                                     switches=dict(freeze=freeze), cost=0.0))
    for cfg in plan.pymunk:
        for label in plan.scenes:
            for seed in plan.seeds:
                jobs.append(dict(base, group="grid", scene=label, engine="pymunk", seed=seed,
                                 numerics=_numerics("pymunk", cfg), cost=cfg[1] / cfg[0] * 1e-3))
    return jobs


def _prepare_bed(args):
    from .bed import get_bed

    label, seed, width, depth = args
    get_bed(make_scene(label, seed, width, depth))
    return args


def run_jobs(jobs, workers: int, log=print, partial=None) -> list[dict]:
    """Settle the beds once (in the pool), then run every job; rows in job order.

    partial: a path; the rows done so far (with their tracks) are pickled there after
    every run, so that an interrupted benchmark can still be summarised (``finish``)."""
    beds = sorted({(DEFAULT_SCENE, j["seed"], j["width_m"], j["depth_m"]) for j in jobs})
    rows = [None] * len(jobs)
    t0 = time.perf_counter()
    with ProcessPoolExecutor(max_workers=workers) as ex:
        for _ in ex.map(_prepare_bed, beds):
            pass
        log(f"beds ready ({len(beds)}) after {time.perf_counter() - t0:.0f} s")
        futures = {ex.submit(run_job, j): i for i, j in enumerate(jobs)}
        for k, fut in enumerate(as_completed(futures), 1):
            i = futures[fut]
            r = rows[i] = fut.result()
            what = r["variant"] or (f"dt {r['dt_s']:.3g} it {r['iterations']}" if r["engine"] == "pymunk"
                                    else f"dt {r['dt_s']:.3g}")
            depth = f"{r['final_depth_m'] * 100:5.2f} cm" if r["status"] == "ok" else r.get("error", "")
            log(f"[{k}/{len(jobs)} {time.perf_counter() - t0:5.0f} s] {r['group']} {r['scene']} {r['engine']} "
                f"{what} seed {r['seed']}: {depth} in {r.get('wall_s') or 0:.2f} s")
            if partial is not None:
                _dump(partial, [x for x in rows if x is not None])
    return rows


def _dump(path, rows) -> None:
    import pickle

    tmp = Path(str(path) + ".part")
    with open(tmp, "wb") as f:
        pickle.dump(rows, f)
    os.replace(tmp, path)


# -- errors against the converged reference ------------------------------------------------
def track_rms(t_a, c_a, t_b, c_b) -> float:
    """RMS distance between two centre tracks over the time both cover (1 ms grid)."""
    t_end = min(t_a[-1], t_b[-1])
    if t_end <= 0:
        return float("nan")
    t = np.linspace(0.0, t_end, max(2, int(t_end / 1e-3) + 1))
    a = np.column_stack([np.interp(t, t_a, c_a[:, i]) for i in range(2)])
    b = np.column_stack([np.interp(t, t_b, c_b[:, i]) for i in range(2)])
    return float(np.sqrt(np.mean(np.sum((a - b) ** 2, axis=1))))


def attach_errors(rows: list[dict], ref_dt: float) -> None:
    """error_rel, y_conv_m, track_rms_m of every grid row against the reference at ref_dt (same scene, seed)."""
    conv = {(r["scene"], r["seed"]): r for r in rows
            if r["group"] == "grid" and r["engine"] == "reference" and r["status"] == "ok"
            and abs(r["dt_s"] - ref_dt) < 1e-12}
    for r in rows:
        if r["group"] != "grid" or r["status"] != "ok":
            continue
        c = conv.get((r["scene"], r["seed"]))
        if c is None:
            continue
        r["y_conv_m"] = c["final_depth_m"]
        r["error_rel"] = abs(r["final_depth_m"] - c["final_depth_m"]) / c["final_depth_m"]
        r["track_rms_m"] = track_rms(r["_t"], r["_c"], c["_t"], c["_c"])


def config_key(r):
    return (r["scene"], r["engine"], r["dt_s"], r["iterations"], r["collision_slop_m"], r["collision_bias"])


def pareto_mask(x, y) -> np.ndarray:
    """True for points no other point beats in both x and y (lower is better)."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    keep = np.ones(len(x), bool)
    for i in range(len(x)):
        keep[i] = not np.any((x <= x[i]) & (y <= y[i]) & ((x < x[i]) | (y < y[i])))
    return keep


def summarise(rows: list[dict]) -> list[dict]:
    groups: dict = {}
    failed: dict = {}
    for r in rows:
        if r["group"] == "grid" and r["status"] == "ok" and r.get("y_conv_m") is not None:
            groups.setdefault(config_key(r), []).append(r)
        elif r["group"] == "grid" and r["status"] != "ok":
            failed[config_key(r)] = failed.get(config_key(r), 0) + 1
    ref5 = {}
    out = []
    for key, rs in groups.items():
        y = np.array([r["final_depth_m"] for r in rs])
        yc = np.array([r["y_conv_m"] for r in rs])
        s = dict(zip(("scene", "engine", "dt_s", "iterations", "collision_slop_m", "collision_bias"), key))
        s.update(seeds=len(rs), failed=failed.get(key, 0), wall_s_median=float(np.median([r["wall_s"] for r in rs])),
                 cpu_s_median=float(np.median([r["cpu_s"] for r in rs])),
                 y_mean_m=float(y.mean()), y_sem_m=float(y.std(ddof=1) / math.sqrt(len(y))) if len(y) > 1 else None,
                 y_conv_mean_m=float(yc.mean()), error_mean_rel=float(abs(y.mean() - yc.mean()) / yc.mean()),
                 # how well the seeds resolve that error: the two means' standard errors combined
                 # (chaos makes a run and its converged twin independent draws)
                 error_sem_rel=(float(math.hypot(y.std(ddof=1), yc.std(ddof=1)) / math.sqrt(len(y)) / yc.mean())
                                if len(y) > 1 and not np.array_equal(y, yc) else None),   # None: converged itself
                 error_rel_mean=float(np.mean([r["error_rel"] for r in rs])),
                 track_rms_m_mean=float(np.nanmean([r["track_rms_m"] for r in rs])))
        if s["engine"] == "reference" and abs(s["dt_s"] - 5e-6) < 1e-12:
            ref5[s["scene"]] = s["cpu_s_median"]
        out.append(s)
    for s in out:
        s["speedup_vs_ref5us"] = ref5[s["scene"]] / s["cpu_s_median"] if s["scene"] in ref5 else None
    for scene in {s["scene"] for s in out}:
        for s in out:
            s.setdefault("pareto", False)  # a configuration with a failed run is never on the front
        mine = [s for s in out if s["scene"] == scene and not s["failed"]]
        mask = pareto_mask([s["cpu_s_median"] for s in mine], [max(s["error_mean_rel"], 1e-4) for s in mine])
        for s, m in zip(mine, mask):
            s["pareto"] = bool(m)
    out.sort(key=lambda s: (s["scene"], s["engine"], s["cpu_s_median"]))
    return out


# -- outputs --------------------------------------------------------------------------------
def _fmt(v):
    if v is None:
        return ""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return repr(v) if math.isfinite(v) else ""
    return str(v)


def write_csv(path: Path, rows, columns) -> None:
    tmp = path.with_name(path.name + ".part")
    with open(tmp, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(columns)
        for r in rows:
            w.writerow([_fmt(r.get(c)) for c in columns])
    os.replace(tmp, path)


def cfg_label(s) -> str:
    if s["engine"] == "reference":
        return f"ref {s['dt_s'] * 1e6:g}us"
    lab = f"1/{round(1 / s['dt_s'])} it{s['iterations']}"
    if s["collision_slop_m"] is not None and abs(s["collision_slop_m"] - 2e-5) > 1e-12:
        lab += f" slop{s['collision_slop_m']:g}"
    if s["collision_bias"] is not None and abs(s["collision_bias"] - 1e-3) > 1e-12:
        lab += f" bias{s['collision_bias']:g}"
    return lab


def plot(summary, path: Path, floor=1e-3) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    scenes = sorted({s["scene"] for s in summary}, key=list(SCENES).index)
    ncol = min(2, len(scenes))
    nrow = math.ceil(len(scenes) / ncol)
    fig, axes = plt.subplots(nrow, ncol, figsize=(6.2 * ncol, 4.6 * nrow), squeeze=False)
    colours = {"pymunk": "tab:blue", "reference": "tab:red"}
    for ax, scene in zip(axes.flat, scenes):
        mine = [s for s in summary if s["scene"] == scene]
        for eng in ("pymunk", "reference"):
            pts = [s for s in mine if s["engine"] == eng]
            if not pts:
                continue
            ok = [s for s in pts if not s["failed"]]
            bad = [s for s in pts if s["failed"]]
            # up to error + 2 standard errors: how far off the setting may be, given the seeds' scatter
            for i, s in enumerate(p for p in ok if p.get("error_sem_rel")):
                y0 = max(s["error_mean_rel"], floor)
                ax.plot([s["cpu_s_median"]] * 2, [y0, y0 + 2 * s["error_sem_rel"]], c=colours[eng], alpha=0.3,
                        lw=2, zorder=1, label=f"{eng}: error + 2 sem" if i == 0 else None)
            ax.scatter([s["cpu_s_median"] for s in ok], [max(s["error_mean_rel"], floor) for s in ok],
                       c=colours[eng], label=eng, s=30, zorder=3)
            if bad:
                ax.scatter([s["cpu_s_median"] for s in bad], [max(s["error_mean_rel"], floor) for s in bad],
                           c=colours[eng], marker="x", s=30, zorder=3, label=f"{eng}: some seeds unstable")
            for s in pts:
                ax.annotate(cfg_label(s) + (f" ({s['failed']} failed)" if s["failed"] else ""),
                            (s["cpu_s_median"], max(s["error_mean_rel"], floor)), fontsize=6.5,
                            xytext=(3, 2), textcoords="offset points")
        front = sorted([s for s in mine if s.get("pareto")], key=lambda s: s["cpu_s_median"])
        ax.step([s["cpu_s_median"] for s in front], [max(s["error_mean_rel"], floor) for s in front], where="post",
                c="k", lw=1, alpha=0.6, label="Pareto front", zorder=2)
        ax.scatter([s["cpu_s_median"] for s in front], [max(s["error_mean_rel"], floor) for s in front],
                   facecolors="none", edgecolors="k", s=90, zorder=4)
        ax.axhline(0.05, c="tab:green", ls="--", lw=0.8, label="5 % target")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("run time per run, s (process CPU = wall time on an idle core; median over seeds)")
        ax.set_ylabel("|<y_F> - <y_F,conv>| / <y_F,conv>")
        ax.set_title(f"{scene} (seed means; floor {floor:g} = converged itself)", fontsize=9)
        ax.grid(True, which="both", alpha=0.25)
        ax.legend(fontsize=7, loc="best")
    for ax in list(axes.flat)[len(scenes):]:
        ax.axis("off")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def skip_table(rows) -> list[dict]:
    """Per skip variant: median wall time, speed-up of all_on over it, y_F change against all_on per seed."""
    sk = [r for r in rows if r["group"] in ("skip", "width") and r["status"] == "ok"]
    by = {}
    for r in sk:
        by.setdefault((r["group"], r["variant"]), {})[r["seed"]] = r
    on = by.get(("skip", "all_on"), {})
    out = []
    for (group, variant), seeds in by.items():
        ref = on if group == "skip" else by.get(("width", "x1_" + variant.split("_", 1)[1]), {})
        common = sorted(set(seeds) & set(ref))
        dy = [seeds[s]["final_depth_m"] - ref[s]["final_depth_m"] for s in common]
        rel = [abs(d) / ref[s]["final_depth_m"] for d, s in zip(dy, common)]
        wall = float(np.median([r["cpu_s"] for r in seeds.values()]))
        wall_ref = float(np.median([ref[s]["cpu_s"] for s in common])) if common else float("nan")
        out.append(dict(group=group, variant=variant, seeds=len(seeds), cpu_s_median=wall,
                        wall_s_median=float(np.median([r["wall_s"] for r in seeds.values()])),
                        time_ratio=wall / wall_ref if wall_ref else None,
                        y_mean_m=float(np.mean([r["final_depth_m"] for r in seeds.values()])),
                        dy_max_cm=100 * max(map(abs, dy)) if dy else None,
                        dy_mean_cm=100 * float(np.mean(dy)) if dy else None,
                        rel_change_max=max(rel) if rel else None,
                        frozen_fraction=np.mean([r["frozen_fraction"] or 0 for r in seeds.values()])))
    out.sort(key=lambda d: (d["group"], d["variant"]))
    return out


# -- overhead -------------------------------------------------------------------------------
def measure_overhead(width_m=0.25, depth_m=0.15, steps=50, repeats=9, seed=0, run_steps=800, bed=None) -> dict:
    """The pymunk loop's overhead on the default scene (rigid rod N = 15, default bed).

    1. bare ``space.step(dt)`` against ``PymunkEngine.step`` over the same space,
       alternated in chunks of ``steps`` (so both see the same evolving bed):
       median ms per step of each and their ratio; the engine adds the exact
       glass-wall damping (one batch read, numpy, one batch write per step);
    2. the whole runner loop (guard, track, rest detector; what ``pymgran run``
       does) against ``PymunkEngine.step`` alone over the same ``run_steps`` steps
       from the same start (deterministic: the same trajectory), CPU time."""
    from .bed import get_bed
    from .engines.chipmunk import PymunkEngine
    from .intruder import layout_intruder
    from .runner import steps_per_sample

    scene = make_scene(DEFAULT_SCENE, seed, width_m, depth_m)
    if bed is None:
        bed = get_bed(scene)
    else:
        scene = scene.replace(cell=dataclasses.replace(scene.cell, width_m=float(bed.walls[1])))
    eng = PymunkEngine(scene, bed, layout_intruder(scene, bed))
    space, dt = eng.space, eng.dt
    eng.step(20)
    bare, wrapped = [], []
    for _ in range(repeats):
        t = time.perf_counter()
        for _ in range(steps):
            space.step(dt)
        bare.append((time.perf_counter() - t) / steps)
        t = time.perf_counter()
        eng.step(steps)
        wrapped.append((time.perf_counter() - t) / steps)
    t = time.perf_counter()
    for _ in range(steps):
        eng.apply_wall_damping()
    corr = (time.perf_counter() - t) / steps
    # runner against engine.step on the same trajectory
    sc = scene.replace(run=dataclasses.replace(scene.run, t_max_s=run_steps * dt, stop_at_rest=False))
    e2 = PymunkEngine(sc, bed, layout_intruder(sc, bed))
    k = steps_per_sample(dt, sc.run.sample_hz)
    c0 = time.process_time()
    for _ in range(run_steps // k):
        e2.step(k)
    engine_cpu = time.process_time() - c0
    c0 = time.process_time()
    res = run_scene(sc, bed)
    runner_cpu = time.process_time() - c0 - (res["wall_s"] - res["loop_s"])  # the loop, not the engine's build
    b, w = statistics.median(bare), statistics.median(wrapped)
    return dict(bed_particles=len(bed), iterations=scene.pymunk.iterations, dt_s=dt, steps_per_repeat=steps,
                repeats=repeats, bare_ms_per_step=1e3 * b, engine_ms_per_step=1e3 * w, engine_ratio=w / b,
                damping_ms_per_step=1e3 * corr, run_steps=res["steps"],
                engine_loop_cpu_ms_per_step=1e3 * engine_cpu / res["steps"],
                runner_loop_cpu_ms_per_step=1e3 * runner_cpu / res["steps"],
                runner_over_engine=runner_cpu / engine_cpu, runner_over_bare=runner_cpu / engine_cpu * w / b)


# -- the whole benchmark -----------------------------------------------------------------------
def recommend(summary, max_error=0.05):
    """The fastest pymunk configuration whose seed-mean error is <= max_error on every scene it ran."""
    by = {}
    scenes = {s["scene"] for s in summary}
    for s in summary:
        if s["engine"] == "pymunk":
            by.setdefault(config_key(s)[2:], []).append(s)
    cands = []
    for cfg, ss in by.items():
        if {s["scene"] for s in ss} != scenes:
            continue
        worst = max(s["error_mean_rel"] if not s["failed"] else math.inf for s in ss)
        wall = sum(s["cpu_s_median"] for s in ss)
        cands.append((worst <= max_error, -wall if worst <= max_error else -worst, cfg, worst, wall, ss))
    if not cands:
        return None
    cands.sort(key=lambda c: (c[0], c[1] if math.isfinite(c[1]) else -1e300), reverse=True)
    ok, _, cfg, worst, wall, ss = cands[0]
    # error + 2 standard errors: how far off the setting may be, given the seeds' scatter
    upper = {s["scene"]: s["error_mean_rel"] + 2 * (s.get("error_sem_rel") or math.inf) for s in ss}
    return dict(meets_target=ok, dt_s=cfg[0], iterations=cfg[1], collision_slop_m=cfg[2], collision_bias=cfg[3],
                worst_error_mean_rel=worst, total_wall_s=wall, worst_error_upper_rel=max(upper.values()),
                worst_upper_scene=max(upper, key=upper.get),
                min_speedup_vs_ref5us=min((s["speedup_vs_ref5us"] for s in ss if s["speedup_vs_ref5us"]), default=None),
                per_scene={s["scene"]: dict(error_mean_rel=s["error_mean_rel"], cpu_s=s["cpu_s_median"],
                                            speedup_vs_ref5us=s["speedup_vs_ref5us"]) for s in ss})


def failed_configs(rows) -> list[str]:
    """Grid configurations of which every run failed (no summary row), with the first error."""
    ok = {config_key(r) for r in rows if r["group"] == "grid" and r["status"] == "ok"}
    out = {}
    for r in rows:
        if r["group"] == "grid" and r["status"] != "ok" and config_key(r) not in ok:
            out.setdefault(config_key(r), r.get("error", ""))
    return [f"{k[0]} {cfg_label(dict(zip(('scene', 'engine', 'dt_s', 'iterations', 'collision_slop_m', 'collision_bias'), k)))}"
            f": all seeds failed ({e[:160]})" for k, e in out.items()]


def write_readme(out: Path, plan, summary, skips, overhead, rec, elapsed, ref_dt, failures=()) -> None:
    L = [f"# Run time against error ({'quick' if plan.width_m < 0.2 else 'full'} benchmark)", "",
         f"Bed {plan.width_m:g} x {plan.depth_m:g} m, seeds {list(plan.seeds)}, H0 = {H0_M} m; converged = the "
         f"reference (friction on) at dt = {ref_dt * 1e6:g} us, same bed seed. Error = |<y_F> - <y_F,conv>| / "
         f"<y_F,conv> on seed means (the runs are chaotic: per-seed errors, column error_rel_mean, are dominated "
         f"by path scatter). Wall time = engine construction + loop, bed from the cache, median over seeds. "
         + (f"Total benchmark time {elapsed:.0f} s." if elapsed is not None else
            "Summarised again from rows.pkl (the runs' times are in the table).")
         + " error +/- sem: the seed-mean error and the standard error of the two means combined.",
         "", "![time vs error](time_vs_error.png)", "",
         "| scene | engine | setting | failed | CPU s | wall s | speed-up vs ref 5 us | <y_F> cm | +/- sem | <y_F,conv> cm | "
         "error (means) +/- sem | error (per seed, mean) | track RMS mm | front |",
         "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for s in summary:
        L.append(f"| {s['scene']} | {s['engine']} | {cfg_label(s)} | {s['failed']} | {s['cpu_s_median']:.2f} | "
                 f"{s['wall_s_median']:.2f} | "
                 f"{(s['speedup_vs_ref5us'] or float('nan')):.2f} | {s['y_mean_m'] * 100:.2f} | "
                 f"{(s['y_sem_m'] or 0) * 100:.2f} | {s['y_conv_mean_m'] * 100:.2f} | {s['error_mean_rel'] * 100:.1f} "
                 f"+/- {(s.get('error_sem_rel') or math.nan) * 100:.1f} % | "
                 f"{s['error_rel_mean'] * 100:.1f} % | {s['track_rms_m_mean'] * 1e3:.1f} | "
                 f"{'*' if s['pareto'] else ''} |")
    if failures:
        L += ["", "Configurations with no successful run:", ""] + [f"- {f}" for f in failures]
    if skips:
        L += ["", "## Skipping (default scene rigid15, pymunk defaults; change of y_F against all skips on, same seeds)",
              "", "| group | variant | CPU s | wall s | time / all_on (CPU) | <y_F> cm | max abs dy_F cm | mean dy_F cm | "
              "max rel change | frozen fraction |", "|---|---|---|---|---|---|---|---|---|---|"]
        for d in skips:
            L.append(f"| {d['group']} | {d['variant']} | {d['cpu_s_median']:.2f} | {d['wall_s_median']:.2f} | {(d['time_ratio'] or 0):.2f} | "
                     f"{d['y_mean_m'] * 100:.2f} | {(d['dy_max_cm'] or 0):.2f} | {(d['dy_mean_cm'] or 0):+.2f} | "
                     f"{(d['rel_change_max'] or 0) * 100:.1f} % | {d['frozen_fraction']:.2f} |")
    if overhead:
        o = overhead
        L += ["", "## Overhead (pymunk loop, default scene)", "",
              f"bed {o['bed_particles']} grains, {o['iterations']} iterations, dt {o['dt_s']:g} s: bare space.step "
              f"{o['bare_ms_per_step']:.3f} ms/step, PymunkEngine.step {o['engine_ms_per_step']:.3f} ms/step "
              f"(median of {o['repeats']} x {o['steps_per_repeat']} steps, alternated on the same space; ratio "
              f"{o['engine_ratio']:.3f}); the damping correction alone (batch read, numpy, batch write) "
              f"{o['damping_ms_per_step']:.3f} ms/step. Runner loop with guard, track and rest detector against "
              f"PymunkEngine.step alone on the same {o['run_steps']} steps: {o['runner_loop_cpu_ms_per_step']:.3f} vs "
              f"{o['engine_loop_cpu_ms_per_step']:.3f} ms/step CPU (ratio {o['runner_over_engine']:.3f}; "
              f"{o['runner_over_bare']:.3f} to bare space.step)."]
    if rec:
        L += ["", "## Recommended pymunk setting", "",
              f"dt = 1/{round(1 / rec['dt_s'])} s, {rec['iterations']} iterations, slop {rec['collision_slop_m']:g} m, "
              f"bias {rec['collision_bias']:g}: worst seed-mean error {rec['worst_error_mean_rel'] * 100:.1f} % "
              f"({'meets' if rec['meets_target'] else 'does NOT meet'} the 5 % target), smallest speed-up against the "
              f"reference at 5 us {rec['min_speedup_vs_ref5us'] or float('nan'):.2f}x (CPU time). With the seeds' "
              f"scatter, error + 2 standard errors reaches {rec['worst_error_upper_rel'] * 100:.0f} % "
              f"({rec['worst_upper_scene']}): "
              + ("the 5 % is resolved on every scene." if rec["worst_error_upper_rel"] <= 0.05 else
                 "these seeds do not resolve a 5 % error there; more seeds would.")]
    (out / "README.md").write_text("\n".join(L) + "\n")


def run_benchmark(plan: Plan, out, workers: int = 2, log=print) -> dict:
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    jobs = plan_jobs(plan)
    log(f"{len(jobs)} runs on {workers} workers, bed {plan.width_m:g} x {plan.depth_m:g} m, seeds {list(plan.seeds)}")
    rows = run_jobs(jobs, workers, log, partial=out / "rows.pkl")
    return finish(out, plan, rows, log=log, t0=t0)


def finish(out, plan: Plan, rows=None, log=print, t0=None) -> dict:
    """Errors, tables, plot, overhead and README from the rows (default: DIR/rows.pkl of a
    benchmark that was interrupted; its missing runs are simply absent)."""
    import pickle

    out = Path(out)
    again = t0 is None
    t0 = time.perf_counter() if t0 is None else t0
    if rows is None:
        with open(out / "rows.pkl", "rb") as f:
            rows = pickle.load(f)
    ref_dt = min(plan.ref_dts)
    attach_errors(rows, ref_dt)
    write_csv(out / "time_vs_error.csv", rows, COLUMNS)
    summary = summarise(rows)
    write_csv(out / "time_vs_error_summary.csv", summary, SUMMARY_COLUMNS)
    skips = skip_table(rows)
    if skips:
        write_csv(out / "skip_summary.csv", skips, tuple(skips[0]))
    if summary:
        plot(summary, out / "time_vs_error.png")
    overhead = None
    if not plan.overhead and (out / "overhead.json").exists():   # measured before: kept
        overhead = json.loads((out / "overhead.json").read_text())
    if plan.overhead:
        try:
            overhead = measure_overhead()  # always the default bed: what pymgran run steps
        except Exception as exc:  # noqa: BLE001 - the tables are still worth writing
            log(f"overhead not measured: {type(exc).__name__}: {exc}")
    if overhead is not None:
        (out / "overhead.json").write_text(json.dumps(overhead, indent=2) + "\n")
        log(f"overhead: bare space.step {overhead['bare_ms_per_step']:.3f} ms/step, engine.step "
            f"{overhead['engine_ms_per_step']:.3f} ms/step, ratio {overhead['engine_ratio']:.3f}; runner loop / "
            f"engine.step {overhead['runner_over_engine']:.3f}, runner loop / bare {overhead['runner_over_bare']:.3f}")
    rec = recommend(summary) if summary else None
    elapsed = time.perf_counter() - t0
    write_readme(out, plan, summary, skips, overhead, rec, None if again else elapsed, ref_dt, failed_configs(rows))
    log(f"wrote {out / 'time_vs_error.csv'}, {out / 'time_vs_error.png'}, {out / 'README.md'} in {elapsed:.0f} s")
    return dict(rows=rows, summary=summary, skips=skips, overhead=overhead, recommended=rec, elapsed_s=elapsed)


# -- command line ---------------------------------------------------------------------------------
def add_bench_command(subparsers):
    """Register ``bench`` on an argparse subparsers object (cli.make_parser)."""
    p = subparsers.add_parser("bench", help="run time against error: pymunk settings against a converged "
                              "reference; skipping on/off; loop overhead",
                              description=__doc__.split("\n\n")[0])
    p.add_argument("--quick", action="store_true", help="small beds (0.10 x 0.08 m), a reduced grid (~5 min on 2 cores)")
    p.add_argument("--out", required=True, metavar="DIR", help="output folder")
    p.add_argument("--workers", type=int, default=2, help="processes (default: 2)")
    p.add_argument("--seeds", type=int, default=3, help="bed seeds 0..N-1 (default: 3)")
    p.add_argument("--repeats", type=int, default=1, help="timing repeats per run, median (default: 1)")
    p.add_argument("--scenes", help=f"comma-separated subset of {','.join(SCENES)} (full default: bead,rigid15)")
    p.add_argument("--no-skip-study", action="store_true", help="leave out the skip and width groups")
    p.add_argument("--no-overhead", action="store_true", help="leave out the overhead measurement")
    p.set_defaults(func=cmd_bench)
    return p


def cmd_bench(args) -> int:
    from .errors import SceneError

    if args.workers < 1 or args.seeds < 1 or args.repeats < 1:
        raise SceneError("--workers, --seeds and --repeats must be at least 1")
    scenes = None
    if args.scenes:
        scenes = tuple(s.strip() for s in args.scenes.split(",") if s.strip())
        bad = [s for s in scenes if s not in SCENES]
        if bad:
            raise SceneError(f"--scenes: unknown {', '.join(bad)}; known: {', '.join(SCENES)}")
    plan = quick_plan(args.seeds) if args.quick else full_plan(args.seeds, scenes or ("bead", "rigid15"))
    if scenes:
        plan.scenes = scenes
    plan.repeats = args.repeats
    plan.skip_study = plan.width_study = not args.no_skip_study
    plan.overhead = not args.no_overhead
    os.environ.setdefault("PYMGRAN_NO_PROGRESS", "1")
    res = run_benchmark(plan, args.out, args.workers, log=lambda m: print(m, file=sys.stderr, flush=True))
    rec = res["recommended"]
    if rec:
        print(f"recommended: dt 1/{round(1 / rec['dt_s'])} s, {rec['iterations']} iterations: worst error "
              f"{rec['worst_error_mean_rel'] * 100:.1f} %, min speed-up vs reference 5 us "
              f"{rec['min_speedup_vs_ref5us'] or float('nan'):.2f}x")
    return 0


def main(argv=None) -> int:
    import argparse

    ap = argparse.ArgumentParser(prog="bench_time_vs_error")
    sub = ap.add_subparsers(dest="command")
    add_bench_command(sub)
    args = ap.parse_args(["bench", *(sys.argv[1:] if argv is None else argv)])
    return args.func(args)
