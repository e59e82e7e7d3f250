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
  The dynamics are chaotic (any change of numerics sends a run down another path
  on the same bed; docs/performance.md), so only seed means are compared, with a
  standard error of spread / sqrt(seeds).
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
* Frozen configurations (``Plan.frozen``): pymunk at 1e-4 and 2.5e-4 s and the
  reference at 5 (and 2.5) us again with ``skip.freeze_bed`` on, rows with
  ``frozen`` true, their error against the unfrozen converged run.
* Bed size (``Plan.sizes``, bench_size.py): the default scene's CPU time per
  simulated second on beds of several widths and depths, each engine, frozen and
  not, in this one process, into DIR/size_<engine>/.
* Overhead: ``space.step`` alone against ``PymunkEngine.step`` over the same space,
  and the whole runner loop (observers) per step.

Outputs in DIR: time_vs_error.csv (one row per run), time_vs_error_summary.csv
(one row per scene and configuration), skip.csv-like rows in the same table
(column ``group``), time_vs_error.png (log-log Pareto plot), overhead.json,
README.md (plot, tables, the recommended setting). The runs are assembled by
simulate.build_run and go through pymgran/study/executor.py; statistics in
bench_stats.py, plot and README in bench_report.py.
"""

from __future__ import annotations

import csv
import dataclasses
import json
import os
import statistics
import time
import warnings
from pathlib import Path

import numpy as np

from ..run.tables import write_csv
from .bench_report import plot, write_readme
from .bench_stats import attach_errors, failed_configs, recommend, skip_table, summarise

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
    (1 / 4000, 30, None, None),  # --fast
    (1 / 4000, 60, None, None),
    (1 / 10000, 30, None, None),
    (1 / 10000, 60, None, None),  # the default at H0 = 0.15 m
    (1 / 16000, 20, None, None),
    (1 / 10000, 60, 1e-4, None),
]
FULL_PYMUNK = [
    (1 / 500, 80, None, None),
    (1 / 2000, 30, None, None),
    (1 / 4000, 30, None, None),  # --fast
    (1 / 4000, 60, None, None),
    (1 / 10000, 30, None, None),
    (1 / 10000, 60, None, None),  # the default at H0 = 0.15 m
    (1 / 10000, 60, None, 0.1),
    (1 / 16000, 30, None, None),
]

#: configurations also run with the far bed frozen (skip.freeze_bed): (engine, dt or the pymunk tuple above)
QUICK_FROZEN = (("pymunk", (1 / 10000, 60, None, None)), ("pymunk", (1 / 4000, 60, None, None)), ("reference", 5e-6))
FULL_FROZEN = QUICK_FROZEN + (("reference", 2.5e-6),)

SKIP_VARIANTS = ("all_on", "no_freeze", "no_freefall", "no_rest", "record_all", "no_cache", "all_off")

COLUMNS = (
    "group",
    "scene",
    "engine",
    "frozen",
    "variant",
    "dt_s",
    "iterations",
    "collision_slop_m",
    "collision_bias",
    "seed",
    "bed_width_m",
    "bed_depth_m",
    "bed_particles",
    "status",
    "wall_s",
    "cpu_s",
    "loop_s",
    "bed_s",
    "steps",
    "ms_per_step",
    "final_depth_m",
    "y_conv_m",
    "error_rel",
    "track_rms_m",
    "stop_reason",
    "stop_time_s",
    "reached_floor",
    "above_bound",
    "frozen_fraction",
    "error",
)
SUMMARY_COLUMNS = (
    "scene",
    "engine",
    "frozen",
    "dt_s",
    "iterations",
    "collision_slop_m",
    "collision_bias",
    "seeds",
    "failed",
    "wall_s_median",
    "cpu_s_median",
    "y_mean_m",
    "y_sem_m",
    "y_conv_mean_m",
    "error_mean_rel",
    "error_sem_rel",
    "error_rel_mean",
    "track_rms_m_mean",
    "speedup_vs_ref5us",
    "pareto",
)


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
    #: grid configurations run frozen as well (QUICK_FROZEN's form)
    frozen: tuple = ()
    #: the bed-size series (bench_size.py): (width, depth) m, each engine, frozen and not, seed 0
    sizes: tuple = ()
    size_t_s: float = 0.2


def quick_plan(seeds=3) -> Plan:
    from .bench_size import QUICK_SIZES

    return Plan(
        width_m=0.10,
        depth_m=0.08,
        seeds=tuple(range(seeds)),
        scenes=tuple(SCENES),
        pymunk=QUICK_PYMUNK,
        t_max_s=1.2,
        no_rest_t_max_s=1.2,
        width_seeds=(0,),
        frozen=QUICK_FROZEN,
        sizes=QUICK_SIZES,
        size_t_s=0.02,
    )


def full_plan(seeds=3, scenes=("bead", "rigid15")) -> Plan:
    from .bench_size import FULL_SIZES

    return Plan(
        width_m=0.25,
        depth_m=0.15,
        seeds=tuple(range(seeds)),
        scenes=tuple(scenes),
        pymunk=FULL_PYMUNK,
        t_max_s=1.5,
        frozen=FULL_FROZEN,
        sizes=FULL_SIZES,
    )


# -- scenes and one run ------------------------------------------------------------
def make_scene(
    label, seed, width_m, depth_m, *, engine="pymunk", numerics=None, t_max_s=1.5, freeze=False, stop_at_rest=True
):
    from ..model.scene import Bed, Cell, Drop, Intruder, PymunkNumerics, ReferenceNumerics, RunControl, Scene, Skipping

    kw = {}
    if engine == "pymunk":
        kw["pymunk"] = PymunkNumerics(**(numerics or {}))
    else:
        kw["reference"] = ReferenceNumerics(friction=True, **(numerics or {}))
    return Scene(
        cell=Cell(width_m=width_m),
        bed=Bed(depth_m=depth_m, seed=seed),
        intruder=Intruder(**SCENES[label]),
        drop=Drop(h0_m=H0_M),
        run=RunControl(t_max_s=t_max_s, stop_at_rest=stop_at_rest),
        engine=engine,
        skip=Skipping(freeze_bed=freeze),
        **kw,
    )


def run_scene(scene, bed=None, *, freefall=True, record_all=False, use_cache=True) -> dict:
    """One run assembled as ``simulate`` does it (simulate.build_run), with the benchmark's switches.

    freefall=False: the intruder starts at rest at its release height and falls
    through the empty cell in the engine (time is then counted from the moment the
    analytic fall would have ended, so tracks compare). record_all: frames of the
    whole bed at every sample, in memory. Returns scalars plus the centre track."""
    from ..analysis.track import final_numbers
    from ..engines.pour import get_bed
    from ..physics.intruder import layout_intruder
    from ..run.runner import run
    from ..run.simulate import build_run

    t0 = time.perf_counter()
    if bed is None:
        bed = get_bed(scene, use_cache=use_cache)
    t1, c1 = time.perf_counter(), time.process_time()
    layout = layout_intruder(scene, bed)
    t_shift = 0.0
    if not freefall and layout.fall_height_m > 0:
        t_shift = layout.fall_time_s
        rail = layout.pos + np.array([0.0, layout.fall_height_m]) if layout.release_pos is None else layout.release_pos
        layout = dataclasses.replace(
            layout, pos=rail, release_pos=None, velocity=np.zeros(2), fall_time_s=0.0, fall_height_m=0.0
        )
    rc = scene.run
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # the reference's dt-above-bound warning: flagged below
        engine, obs = build_run(scene, bed, layout=layout, capture_hz=rc.sample_hz if record_all else None)
    outcome = run(engine, list(obs), t_max_s=rc.t_max_s + t_shift, sample_hz=rc.sample_hz, scene=scene, layout=layout)
    t2, c2 = time.perf_counter(), time.process_time()
    radius = float(layout.radius[0])
    final = final_numbers(layout.kind, outcome.state.intruder_pos, radius, bed.surface_y)
    at_rest = outcome.reason == "rest"
    return dict(
        final_depth_m=final["final_depth_m"],
        wall_s=t2 - t1,
        cpu_s=c2 - c1,
        loop_s=outcome.wall_time_s,
        bed_s=t1 - t0,
        steps=outcome.steps,
        dt_s=engine.dt,
        stop_reason=outcome.reason,
        stop_time_s=(obs.rest.rest_time_s if at_rest else outcome.state.t) - t_shift,
        reached_floor=bool(outcome.state.intruder_pos[:, 1].min() - radius < bed.walls[2] + radius),
        above_bound=bool(engine.dt > engine.stability_bound),
        frozen_fraction=None if obs.freezer is None else obs.freezer.mean_frozen_fraction,
        bed_particles=len(bed),
        t=obs.track.t - t_shift,
        centre=obs.track.pos.mean(axis=1),
    )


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
    return make_scene(
        job["scene"],
        job["seed"],
        job["width_m"],
        job["depth_m"],
        engine=job["engine"],
        numerics=job["numerics"],
        t_max_s=job["t_max_s"],
        freeze=sw.get("freeze", False),
        stop_at_rest=sw.get("rest", True),
    )


def job_key(job: dict) -> str:
    """What identifies a job across benchmark runs (everything but its cost estimate)."""
    return json.dumps({k: v for k, v in job.items() if k != "cost"}, sort_keys=True)


def run_job(job: dict) -> dict:
    """One benchmark row (a failed run is a row with status = error)."""
    os.environ.setdefault("PYMGRAN_NO_PROGRESS", "1")
    sw = job.get("switches", {})
    num = job["numerics"]
    row = dict(
        _job=job_key(job),
        group=job["group"],
        scene=job["scene"],
        engine=job["engine"],
        frozen=bool(sw.get("freeze", False)),
        variant=job.get("variant", ""),
        dt_s=num.get("dt_s"),
        iterations=num.get("iterations"),
        collision_slop_m=num.get("collision_slop_m"),
        collision_bias=num.get("collision_bias"),
        seed=job["seed"],
        bed_width_m=job["width_m"],
        bed_depth_m=job["depth_m"],
    )
    try:
        scene = _job_scene(job)
        if job["engine"] == "pymunk":
            row["iterations"] = scene.pymunk.iterations
            row["collision_slop_m"] = scene.pymunk.collision_slop_m
            row["collision_bias"] = scene.pymunk.collision_bias
        walls, cpus, res = [], [], None
        for _ in range(max(1, job.get("repeats", 1))):
            res = run_scene(
                scene,
                freefall=sw.get("freefall", True),
                record_all=sw.get("record_all", False),
                use_cache=sw.get("cache", True),
            )
            extra = res["bed_s"] if not sw.get("cache", True) else 0.0  # settling a bed: one process, CPU-bound
            walls.append(res["wall_s"] + extra)
            cpus.append(res["cpu_s"] + extra)
        row.update(
            {
                k: res[k]
                for k in (
                    "final_depth_m",
                    "loop_s",
                    "bed_s",
                    "steps",
                    "stop_reason",
                    "stop_time_s",
                    "reached_floor",
                    "above_bound",
                    "frozen_fraction",
                    "bed_particles",
                )
            }
        )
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
    """The benchmark's runs, the time-against-error grid first (an interrupted benchmark has
    it), then the frozen configurations, the skip and the width groups."""
    base = dict(width_m=plan.width_m, depth_m=plan.depth_m, t_max_s=plan.t_max_s, repeats=plan.repeats)
    jobs = []
    for dt in sorted(plan.ref_dts):
        for label in plan.scenes:
            for seed in plan.seeds:
                jobs.append(
                    dict(
                        base,
                        group="grid",
                        scene=label,
                        engine="reference",
                        seed=seed,
                        numerics=_numerics("reference", dt),
                        cost=1.0 / dt,
                    )
                )
    for cfg in plan.pymunk:
        for label in plan.scenes:
            for seed in plan.seeds:
                jobs.append(
                    dict(
                        base,
                        group="grid",
                        scene=label,
                        engine="pymunk",
                        seed=seed,
                        numerics=_numerics("pymunk", cfg),
                        cost=cfg[1] / cfg[0] * 1e-3,
                    )
                )
    for engine, cfg in plan.frozen:
        for label in plan.scenes:
            for seed in plan.seeds:
                jobs.append(
                    dict(
                        base,
                        group="grid",
                        scene=label,
                        engine=engine,
                        seed=seed,
                        numerics=_numerics(engine, cfg),
                        switches=dict(freeze=True),
                        cost=0.0,
                    )
                )
    if plan.skip_study:
        on = dict(freeze=True, freefall=True, rest=True, record_all=False, cache=True)
        flips = {
            "all_on": {},
            "no_freeze": {"freeze": False},
            "no_freefall": {"freefall": False},
            "no_rest": {"rest": False},
            "record_all": {"record_all": True},
            "no_cache": {"cache": False},
            "all_off": {"freeze": False, "freefall": False, "rest": False, "record_all": True, "cache": False},
        }
        for variant in SKIP_VARIANTS:
            for seed in plan.seeds:
                t_max = plan.no_rest_t_max_s if not dict(on, **flips[variant])["rest"] else plan.t_max_s
                jobs.append(
                    dict(
                        base,
                        group="skip",
                        scene=DEFAULT_SCENE,
                        engine="pymunk",
                        seed=seed,
                        variant=variant,
                        numerics={},
                        switches=dict(on, **flips[variant]),
                        t_max_s=t_max,
                        cost=0.0,
                    )
                )
    if plan.width_study:
        for factor in (1, 2):
            for variant, freeze in (("freeze", True), ("no_freeze", False)):
                for seed in plan.width_seeds or plan.seeds:
                    jobs.append(
                        dict(
                            base,
                            group="width",
                            scene=DEFAULT_SCENE,
                            engine="pymunk",
                            seed=seed,
                            variant=f"x{factor}_{variant}",
                            width_m=plan.width_m * factor,
                            numerics={},
                            switches=dict(freeze=freeze),
                            cost=0.0,
                        )
                    )
    return jobs


def _prepare_bed(args):
    from ..engines.pour import get_bed

    label, seed, width, depth = args
    get_bed(make_scene(label, seed, width, depth))
    return args


def run_jobs(jobs, workers: int, log=print, partial=None) -> list[dict]:
    """Settle the beds once (on the executor), then run every job; rows in job order.

    partial: a path; the rows done so far (with their tracks) are pickled there after
    every run, so that an interrupted benchmark can still be summarised (``finish``), and
    run again it runs only the jobs without an ok row there (resumed)."""
    from .executor import map_tasks, run_tasks

    rows = [None] * len(jobs)
    done = {r.get("_job"): r for r in _load(partial) if r.get("status") == "ok"} if partial else {}
    for i, j in enumerate(jobs):
        rows[i] = done.get(job_key(j))
    todo = [i for i, r in enumerate(rows) if r is None]
    if len(todo) < len(jobs):
        log(f"resumed: {len(jobs) - len(todo)} of {len(jobs)} runs already in {partial}")
    beds = sorted({(DEFAULT_SCENE, jobs[i]["seed"], jobs[i]["width_m"], jobs[i]["depth_m"]) for i in todo})
    t0 = time.perf_counter()
    map_tasks(_prepare_bed, beds, workers=workers)
    log(f"beds ready ({len(beds)}) after {time.perf_counter() - t0:.0f} s")
    results = run_tasks(run_job, [jobs[i] for i in todo], workers=workers)
    try:
        for k, (q, r, exc) in enumerate(results, 1):
            if exc is not None:  # run_job turns a failed run into a row: this is a lost worker
                raise exc
            i = todo[q]
            rows[i] = r
            what = r["variant"] or (
                f"dt {r['dt_s']:.3g} it {r['iterations']}" if r["engine"] == "pymunk" else f"dt {r['dt_s']:.3g}"
            )
            depth = f"{r['final_depth_m'] * 100:5.2f} cm" if r["status"] == "ok" else r.get("error", "")
            log(
                f"[{k}/{len(todo)} {time.perf_counter() - t0:5.0f} s] {r['group']} {r['scene']} {r['engine']} "
                f"{what} seed {r['seed']}: {depth} in {r.get('wall_s') or 0:.2f} s"
            )
            if partial is not None:
                _dump(partial, [x for x in rows if x is not None])
    finally:
        results.close()
    return rows


def _load(path) -> list:
    """The rows pickled at path by _dump ([] if there are none)."""
    import pickle

    if path is None or not Path(path).exists():
        return []
    with open(path, "rb") as f:
        return pickle.load(f)


def _dump(path, rows) -> None:
    import pickle

    tmp = Path(str(path) + ".part")
    with open(tmp, "wb") as f:
        pickle.dump(rows, f)
    os.replace(tmp, path)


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
    from ..engines import make_engine
    from ..engines.pour import get_bed
    from ..physics.intruder import layout_intruder
    from ..run.runner import steps_per_sample

    scene = make_scene(DEFAULT_SCENE, seed, width_m, depth_m)
    if bed is None:
        bed = get_bed(scene)
    else:
        scene = scene.replace(cell=dataclasses.replace(scene.cell, width_m=float(bed.walls[1])))
    eng = make_engine(scene, bed, layout_intruder(scene, bed))  # pymunk: make_scene's default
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
    e2 = make_engine(sc, bed, layout_intruder(sc, bed))
    k = steps_per_sample(dt, sc.run.sample_hz)
    c0 = time.process_time()
    for _ in range(run_steps // k):
        e2.step(k)
    engine_cpu = time.process_time() - c0
    c0 = time.process_time()
    res = run_scene(sc, bed)
    runner_cpu = time.process_time() - c0 - (res["wall_s"] - res["loop_s"])  # the loop, not the engine's build
    b, w = statistics.median(bare), statistics.median(wrapped)
    return dict(
        bed_particles=len(bed),
        iterations=scene.pymunk.iterations,
        dt_s=dt,
        steps_per_repeat=steps,
        repeats=repeats,
        bare_ms_per_step=1e3 * b,
        engine_ms_per_step=1e3 * w,
        engine_ratio=w / b,
        damping_ms_per_step=1e3 * corr,
        run_steps=res["steps"],
        engine_loop_cpu_ms_per_step=1e3 * engine_cpu / res["steps"],
        runner_loop_cpu_ms_per_step=1e3 * runner_cpu / res["steps"],
        runner_over_engine=runner_cpu / engine_cpu,
        runner_over_bare=runner_cpu / engine_cpu * w / b,
    )


# -- the whole benchmark -----------------------------------------------------------------------
def run_benchmark(plan: Plan, out, workers: int = 2, log=print) -> dict:
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    jobs = plan_jobs(plan)
    log(f"{len(jobs)} runs on {workers} workers, bed {plan.width_m:g} x {plan.depth_m:g} m, seeds {list(plan.seeds)}")
    rows = run_jobs(jobs, workers, log, partial=out / "rows.pkl")
    if plan.sizes:
        run_sizes(plan, out, log)
    return finish(out, plan, rows, log=log, t0=t0)


def run_sizes(plan: Plan, out, log=print) -> None:
    """The bed-size series (bench_size.py) for each engine, frozen and not, into
    DIR/size_<engine>/ (bed_size_cost.csv, awake.csv, awake.png), in this one process:
    its costs are compared with each other."""
    import csv

    from .bench_size import plot_awake, series

    for engine in ("pymunk", "reference"):
        where = Path(out) / f"size_{engine}"
        where.mkdir(parents=True, exist_ok=True)
        table = where / "bed_size_cost.csv"
        if table.exists():  # a resumed benchmark: a complete series is not measured again
            with open(table, newline="") as f:
                have = {
                    (float(r["width_m"]), float(r["depth_m"]), r["frozen"])
                    for r in csv.DictReader(f)
                    if r["status"] == "ok"
                }
            if all((w, d, fr) in have for w, d in plan.sizes for fr in ("false", "true")):
                log(f"size series ({engine}): already in {table}")
                continue
        _, awake = series(plan.sizes, engine=engine, t_s=plan.size_t_s, out=where, log=log)
        if awake:
            plot_awake([where / "awake.csv"], where / "awake.png")


def finish(out, plan: Plan, rows=None, log=print, t0=None) -> dict:
    """Errors, tables, plot, overhead and README from the rows (default: DIR/rows.pkl of a
    benchmark that was interrupted; its missing runs are simply absent)."""
    out = Path(out)
    again = t0 is None
    t0 = time.perf_counter() if t0 is None else t0
    if rows is None:
        rows = _load(out / "rows.pkl")
    ref_dt = min(plan.ref_dts)
    attach_errors(rows, ref_dt)
    write_csv(out / "time_vs_error.csv", rows, COLUMNS, nonfinite="")
    summary = summarise(rows)
    write_csv(out / "time_vs_error_summary.csv", summary, SUMMARY_COLUMNS, nonfinite="")
    skips = skip_table(rows)
    if skips:
        write_csv(out / "skip_summary.csv", skips, tuple(skips[0]), nonfinite="")
    if summary:
        plot(summary, out / "time_vs_error.png", tuple(SCENES))
    overhead = None
    if not plan.overhead and (out / "overhead.json").exists():  # measured before: kept
        overhead = json.loads((out / "overhead.json").read_text())
    if plan.overhead:
        try:
            overhead = measure_overhead()  # always the default bed: what pymgran run steps
        except Exception as exc:  # noqa: BLE001 - the tables are still worth writing
            log(f"overhead not measured: {type(exc).__name__}: {exc}")
    if overhead is not None:
        (out / "overhead.json").write_text(json.dumps(overhead, indent=2) + "\n")
        log(
            f"overhead: bare space.step {overhead['bare_ms_per_step']:.3f} ms/step, engine.step "
            f"{overhead['engine_ms_per_step']:.3f} ms/step, ratio {overhead['engine_ratio']:.3f}; runner loop / "
            f"engine.step {overhead['runner_over_engine']:.3f}, runner loop / bare {overhead['runner_over_bare']:.3f}"
        )
    rec = recommend(summary) if summary else None
    elapsed = time.perf_counter() - t0
    sizes = []
    for engine in ("pymunk", "reference"):
        path = out / f"size_{engine}" / "bed_size_cost.csv"
        if path.exists():
            with open(path, newline="") as f:
                sizes += list(csv.DictReader(f))
    write_readme(
        out, plan, summary, skips, overhead, rec, None if again else elapsed, ref_dt, failed_configs(rows), H0_M, sizes
    )
    log(f"wrote {out / 'time_vs_error.csv'}, {out / 'time_vs_error.png'}, {out / 'README.md'} in {elapsed:.0f} s")
    return dict(rows=rows, summary=summary, skips=skips, overhead=overhead, recommended=rec, elapsed_s=elapsed)
