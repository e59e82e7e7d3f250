"""The ``pymgran`` command line.

Bad input prints one line on stderr and exits with code 2; an unstable run
exits with code 3; no traceback for either.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import os
import sys
from pathlib import Path

from .model.errors import PymgranError, SceneError
from .study.executor import sigterm_as_interrupt

DEFAULT_RENDERS = Path("renders")


class _Parser(argparse.ArgumentParser):
    """argparse, but a usage error is one line and exit code 2."""

    def error(self, message):
        sys.stderr.write(f"pymgran: error: {message}\n")
        raise SystemExit(2)


def _add_scene_options(p):
    """The scene flags; --engine and --glass offer what engines.REGISTRY and glass.GLASS_LAWS hold
    when the parser is built (make_parser, called by main)."""
    from .engines import REGISTRY
    from .model.glass import GLASS_LAWS
    from .model.scene import Bed, Cell, Glass, Scene

    p.add_argument("--engine", choices=list(REGISTRY), help=f"physics engine (default: {Scene.engine})")
    p.add_argument("--intruder", help="rigid | flexible | jet (default: rigid)")
    p.add_argument("--n", type=int, help="beads in the rod, or a jet's column height (default: 15)")
    p.add_argument("--rows", type=int, help="jet: beads tall (a)")
    p.add_argument("--columns", type=int, help="jet: columns side by side (b)")
    from .model.scene import Intruder

    it = Intruder(kind="jet")
    p.add_argument(
        "--jet-release",
        choices=list(Intruder.JET_RELEASES),
        help="jet: how the beads leave the rail "
        "(default: touching, one collinear block with one velocity; gapped: each bead falls from "
        f"the rail with its own glass damping, relative spread {it.jet_beta_spread:g}, and a lateral "
        f"jitter of {it.jet_lateral_jitter_m * 1e3:g} mm, seeded by the bed seed; see scene.Intruder)",
    )
    p.add_argument("--tilt", type=float, help="initial tilt from the vertical, degrees (default: 0)")
    p.add_argument("--offset", type=float, help="lateral offset of the release point, m (default: 0)")
    p.add_argument("--h0", type=float, help="drop height above the bed surface, m (default: 0.15)")
    p.add_argument("--seed", type=int, help="bed seed (default: 0)")
    p.add_argument("--bed", help="run on exactly this bed (npz from 'pymgran bed')")
    p.add_argument("--bed-width", type=float, help=f"cell and bed width, m (default: {Cell.width_m:g})")
    p.add_argument("--bed-depth", type=float, help=f"bed depth, m (default: {Bed.depth_m:g})")
    p.add_argument(
        "--phi",
        type=float,
        help="target bulk area fraction of the bed (default: none, "
        "deposition friction 0.5 gives ~0.80; reachable 0.78-0.80, with --no-pour-glass 0.79-0.88)",
    )
    p.add_argument(
        "--pour-glass",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="pour the bed with the glass's friction acting on the grains, as in a cell filled by "
        "pouring (bed.pour_glass; default: on for a glass law with static friction, off for "
        "--glass none; --no-pour-glass: the plain pour, denser beds, phi ~0.83)",
    )
    p.add_argument(
        "--dt",
        type=float,
        help="time step, s (default pymunk: 1e-4, finer for impacts "
        "faster than 1.76 m/s, see PymunkNumerics; reference: adaptive, from the contact pairs "
        "in play; a given dt is fixed)",
    )
    p.add_argument("--iterations", type=int, help="pymunk solver iterations (default: 60)")
    p.add_argument(
        "--fast",
        action="store_true",
        help="pymunk preview numerics (dt 2.5e-4 s, 30 iterations: "
        "about 5x cheaper, a single bead goes ~40%% too deep)",
    )
    laws = "; ".join(f"{name} = {law.help}" for name, law in GLASS_LAWS.items())
    p.add_argument("--glass", choices=list(GLASS_LAWS), help=f"static glass friction (default: {Glass.law}): {laws}")
    takers = " / ".join(name for name, law in GLASS_LAWS.items() if law.uses_weight_fraction)
    p.add_argument("--glass-weight-fraction", type=float, help=f"eps of --glass {takers}, F_max / (m g) (>= 0)")
    p.add_argument(
        "--rigid-friction",
        choices=list(Glass.RIGID_FRICTIONS),
        help=f"where a rigid rod's static glass friction acts (default: {Glass.rigid_friction}): "
        "centre = the beads' summed limit at the rod's centre, its torque limit that sum x the "
        "beads' mean distance; per_bead = each bead's limit against that bead's own velocity",
    )
    p.add_argument("--t-max", type=float, help="longest simulated time, s (default: 2)")
    p.add_argument("--sample-hz", type=float, help="track sample rate, Hz (default: 1000)")
    p.add_argument("--scene", help="a scene.json to run (options given as well override it)")


def build_scene(args):
    """A Scene from --scene (or the defaults) with the command-line overrides applied."""
    from .model.materials import load_calibration
    from .model.scene import Intruder, Scene, law_pour

    scene = Scene.load(args.scene) if getattr(args, "scene", None) else Scene()
    d = scene.to_dict()
    old_law, old_engine = scene.glass.law, scene.engine

    def put(section, key, value):
        if value is not None:
            d[section][key] = value

    if args.engine is not None:
        d["engine"] = args.engine
    if args.intruder is not None or args.n is not None or args.rows is not None or args.columns is not None:
        intr = d["intruder"]
        if args.intruder is not None and args.intruder != intr["kind"]:
            intr["material"] = None  # the new kind's own material
        put("intruder", "kind", args.intruder)
        if intr["kind"] == "jet":
            if args.n is not None and args.rows is None and args.columns is None:
                intr["rows"], intr["columns"] = args.n, 1
            if args.rows is not None:
                intr["rows"] = args.rows
            if args.columns is not None:
                intr["columns"] = args.columns
            if intr.get("rows") is None:
                intr["rows"], intr["columns"] = (args.n if args.n is not None else intr["n"]), intr.get("columns") or 1
        else:
            if args.rows is not None or args.columns is not None:
                raise SceneError(f"--rows and --columns are for --intruder jet, not {intr['kind']!r}")
            intr["rows"] = intr["columns"] = None
            put("intruder", "n", args.n)
            if args.intruder is not None:  # a rod has no jet release: back to its defaults
                for f in dataclasses.fields(Intruder):
                    if f.name.startswith("jet_") or f.name == "release_seed":
                        intr[f.name] = f.default
    if getattr(args, "jet_release", None) is not None:
        if d["intruder"]["kind"] != "jet":
            raise SceneError(f"--jet-release is for --intruder jet, not {d['intruder']['kind']!r}")
        put("intruder", "jet_release", args.jet_release)
    put("intruder", "tilt_deg", args.tilt)
    put("intruder", "offset_m", args.offset)
    put("drop", "h0_m", args.h0)
    put("bed", "seed", args.seed)
    put("bed", "depth_m", args.bed_depth)
    put("bed", "target_phi", args.phi)
    put("bed", "pour_glass", args.pour_glass)
    put("cell", "width_m", args.bed_width)
    put("glass", "law", args.glass)
    if args.pour_glass is None:
        d["bed"]["pour_glass"] = law_pour(d["bed"]["pour_glass"], old_law, d["glass"]["law"])
    put("glass", "weight_fraction", args.glass_weight_fraction)
    put("glass", "rigid_friction", args.rigid_friction)
    put("run", "t_max_s", args.t_max)
    put("run", "sample_hz", args.sample_hz)
    if getattr(args, "fast", False):
        from .model.scene import PymunkNumerics

        fast = PymunkNumerics.fast()
        d["pymunk"]["dt_s"], d["pymunk"]["iterations"] = fast.dt_s, fast.iterations
    put("pymunk", "iterations", args.iterations)
    if args.dt is not None:
        put("pymunk" if d["engine"] == "pymunk" else "reference", "dt_s", args.dt)
    if args.bed is not None:
        from .bed.bed import load_bed

        bed = load_bed(args.bed)
        d["bed"]["file"] = str(Path(args.bed).resolve())
        d["cell"]["width_m"] = bed.walls[1]
        d["bed"]["depth_m"] = round(bed.surface_y, 6)  # the file's bed, as it is
        if bed.seed >= 0:
            d["bed"]["seed"] = bed.seed
    scene = Scene.from_dict(d).with_glass_calibration(old_law, old_engine)
    if args.glass is not None and load_calibration(args.glass) is None:
        print(
            f"note: no calibrated beta for glass law {args.glass!r}: the materials keep "
            f"wall_damping_kg_s = {scene.materials.steel.wall_damping_kg_s:g} kg/s",
            file=sys.stderr,
        )
    return scene


def _add_render_options(p, *, run: bool):
    g = p.add_argument_group("rendering (from the recorded frames, after the run)")
    g.add_argument("--video", metavar="PATH", help="write an H.264 MP4 of the run")
    g.add_argument("--montage", metavar="PATH", help="write the frame-difference montage PNG")
    g.add_argument("--snapshots", metavar="PATH", help="write a strip of snapshots side by side (PNG)")
    g.add_argument(
        "--snapshot-times",
        metavar="T,T,...",
        help="snapshot times in s, e.g. 0,0.05,0.1 "
        "(default: --snapshot-count times evenly spread over the intruder's motion)",
    )
    g.add_argument(
        "--snapshot-count", type=int, default=6, metavar="K", help="snapshots when no times are given (default: 6)"
    )
    if run:
        g.add_argument(
            "--no-video",
            action="store_true",
            help="no default renders: a run into the default "
            "folder otherwise writes <scene>.mp4, montage.png and snapshots.png there",
        )
        g.add_argument(
            "--capture-hz",
            type=float,
            help="frames recorded per simulated second (default: 1000, the study's camera; at most --sample-hz)",
        )
    g.add_argument(
        "--fps",
        type=float,
        default=30.0,
        help="video playback rate (default: 30, so 1000 Hz captured plays ~33x slower than real time)",
    )
    g.add_argument(
        "--view",
        choices=["fixed", "follow"],
        default="fixed",
        help="fixed: the impact zone "
        "(cell width, floor to 5 cm above the surface; default); follow: a 16 cm window on the "
        "intruder",
    )
    g.add_argument(
        "--px-per-mm",
        type=float,
        default=None,
        help="image scale (default: 2.5, smaller if the view would exceed 1280x1024)",
    )
    g.add_argument(
        "--montage-threshold",
        type=float,
        default=16.0,
        metavar="GREY",
        help="montage: changes under this many grey levels between frames are not counted (default: 16; 0: all)",
    )
    g.add_argument("--no-markers", action="store_true", help="no tip / centre / tail markers")
    g.add_argument(
        "--preset",
        default=None,
        help="x264 preset (default: ultrafast; veryfast: a file ~3x smaller, ~1.6x the encoding)",
    )
    g.add_argument("--crf", type=int, default=None, help="x264 constant rate factor, lower is better (default: 20)")


def _render_options(args):
    from .render.outputs import DEFAULT_CRF, DEFAULT_PRESET, DEFAULT_PX_PER_MM, RenderOptions, parse_times

    try:
        times = parse_times(args.snapshot_times) if args.snapshot_times else None
        return RenderOptions(
            view=args.view,
            px_per_mm=DEFAULT_PX_PER_MM if args.px_per_mm is None else args.px_per_mm,
            fps=args.fps,
            crf=DEFAULT_CRF if args.crf is None else args.crf,
            preset=DEFAULT_PRESET if args.preset is None else args.preset,
            markers=not args.no_markers,
            snapshot_times=times,
            snapshot_count=args.snapshot_count,
            montage_threshold=args.montage_threshold,
        )
    except ValueError as exc:
        raise SceneError(str(exc)) from None


_PRESETS = ("ultrafast", "superfast", "veryfast", "faster", "fast", "medium", "slow", "slower", "veryslow")


def _outputs(args, run_dir: Path, name: str, default: bool) -> dict:
    """The render products asked for: name -> path (the three defaults when ``default``)."""
    asked = {k: getattr(args, k) for k in ("video", "montage", "snapshots") if getattr(args, k)}
    if args.preset is not None and args.preset not in _PRESETS:
        raise SceneError(f"--preset must be one of {', '.join(_PRESETS)}, got {args.preset!r}")
    if asked or not default:
        return {k: Path(v) for k, v in asked.items()}
    return {
        "video": run_dir / f"{name}.mp4",
        "montage": run_dir / "montage.png",
        "snapshots": run_dir / "snapshots.png",
    }


def _render(states_or_dir, outputs: dict, args) -> None:
    from .render.outputs import render_outputs

    try:
        rep = render_outputs(states_or_dir, options=_render_options(args), **outputs)
    except ValueError as exc:
        raise SceneError(str(exc)) from None
    print(rep.summary())


def _run_warnings(res: dict) -> list[str]:
    """The run summary's plain words for a result the cell limited or that did not end at rest."""
    notes = []
    if res.get("reached_floor"):
        notes.append(
            "the depth is floor-limited: the intruder or the grains it moved reached the floor "
            "(use a deeper bed, --bed-depth)"
        )
    if res.get("reached_wall"):
        notes.append(
            "the result is wall-limited: the intruder or the grains it moved reached a side wall "
            "(use a wider bed, --bed-width)"
        )
    if not res.get("at_rest"):
        speed = res.get("rest_speed_m_s")
        how = "" if speed is None else f" (last {res['rest_window_s']:g} s: {speed * 1000:.3f} mm/s)"
        notes.append(f"the intruder never came to rest{how}: the run ended on {res['stop_reason']}")
    return notes


def drag_fit_line(fit: dict) -> str:
    """The run summary's line for result.json's drag_fit."""
    kd, po = fit["katsuragi_durian"], fit["poncelet"]
    if kd is None:
        return "drag fit: too few samples in the penetration"
    p, e = kd["params"], kd["errors"]
    q, f = po["params"], po["errors"]
    return (
        f"drag fit over {fit['fit_t0_s'] * 1e3:.0f}-{fit['fit_t1_s'] * 1e3:.0f} ms: kappa {p['kappa_n_m']:.3g} +- "
        f"{e['kappa_n_m']:.2g} N/m, eta {p['eta_kg_m']:.3g} +- {e['eta_kg_m']:.2g} kg/m (R^2 {kd['r2']:.3f}); "
        f"Poncelet f0 {q['f0_n']:.3g} +- {f['f0_n']:.2g} N, eta {q['eta_kg_m']:.3g} +- {f['eta_kg_m']:.2g} kg/m "
        f"(R^2 {po['r2']:.3f})"
    )


def cmd_run(args) -> int:
    from .model.naming import check_not_a_run, run_name
    from .run.simulate import simulate

    scene = build_scene(args)
    out = Path(args.out) if args.out else DEFAULT_RENDERS / (run_name(scene) + ("_noskip" if args.no_skip else ""))
    check_not_a_run(out, args.overwrite)
    if args.no_video and args.video:
        raise SceneError("--no-video and --video contradict each other")
    # a run into the default folder (no --out) renders by default; --no-video switches that off
    outputs = _outputs(args, out, scene.name, default=not args.out and not args.no_video)
    _render_options(args)  # bad rendering flags fail before the run
    capture_hz = None
    if outputs:
        from .run.observers.frames import DEFAULT_CAPTURE_HZ

        capture_hz = DEFAULT_CAPTURE_HZ if args.capture_hz is None else args.capture_hz
        if args.capture_hz is None and scene.run.sample_hz < capture_hz:
            capture_hz = scene.run.sample_hz
    elif args.capture_hz is not None:
        raise SceneError("--capture-hz needs --video, --montage or --snapshots (or a run without --out)")
    bed = None
    if args.no_skip:  # every skip off, for comparison (see simulate.no_skip); frames at every sample
        from .run.simulate import no_skip

        scene, bed = no_skip(scene)
        capture_hz = scene.run.sample_hz if capture_hz is None else capture_hz
    forces = bool(args.forces or args.forces_plot)
    res = simulate(
        scene,
        out,
        bed=bed,
        progress=True,
        capture_hz=capture_hz,
        forces=forces,
        drag_fit=args.drag_fit,
        energy=args.energy,
    )
    tilt = "-" if res["final_tilt_deg"] is None else f"{res['final_tilt_deg']:.1f} deg ({res['turn_side']})"
    print(
        f"{scene.name}: final depth {res['final_depth_m'] * 100:.2f} cm (deepest point "
        f"{res['final_depth_max_m'] * 100:.2f} cm), tilt {tilt}, stopped at {res['stop_time_s'] * 1000:.0f} ms "
        f"({res['stop_reason']}), {res['steps']} steps in {res['wall_time_s']:.2f} s wall, "
        f"bed {res['bed_particles']} grains, phi {res['phi']:.3f}"
    )
    for note in _run_warnings(res):
        print(f"{scene.name}: {note}")
    if "drag_fit" in res:
        print(f"{scene.name}: {drag_fit_line(res['drag_fit'])}")
    if "energy" in res:
        from .run.observers.ledger import summary_line

        print(f"{scene.name}: {summary_line(res['energy'])}")
    wrote = [out / "result.json", out / "track.csv", out / "scene.json"] + (
        [out / "energy.csv"] if "energy" in res else []
    )
    from .render.track_plot import track_figure

    wrote.append(track_figure(out))  # the run at a glance, with or without --no-video
    if "frames" in res:
        fr = res["frames"]
        wrote.append(out / fr["file"])
        print(f"captured {fr['count']} frames at {fr['capture_hz']:g} Hz in {fr['capture_wall_s']:.2f} s wall")
    if args.forces_plot:
        from .analysis.forces_plot import plot_run

        num = plot_run(out / "track.npz", args.forces_plot, kind=scene.intruder.kind, title=scene.name)
        wrote.append(Path(args.forces_plot))
        if num is not None:
            print(
                f"forces: |F1| > |F2| in {num['f1_gt_f2']:.0%} of {num['samples']} tilted moving samples; "
                f"torque with the rotation in {num['torque_with_rotation']:.0%}, tilting further in "
                f"{num['torque_tilts']:.0%}; torque leads the tilt rate by {num['lead_s'] * 1e3:.0f} ms"
            )
    print("wrote " + ", ".join(str(p) for p in wrote))
    if outputs:
        _render(out, outputs, args)
    return 0


def cmd_render(args) -> int:
    from .run.states import load_states

    try:
        states = load_states(args.run_dir)
    except FileNotFoundError as exc:
        raise SceneError(str(exc)) from None
    except (ValueError, OSError) as exc:
        raise SceneError(f"{args.run_dir}: not a readable states file ({exc})") from None
    run_dir = states.path.parent
    outputs = _outputs(args, run_dir, states.name or run_dir.name, default=True)
    note = "" if states.complete else f" (incomplete: the run stopped on {states.stopped_by or 'an error'})"
    print(f"{states.path}: {states.record.n_frames} frames at {states.capture_hz:g} Hz, {states.record.n} beads{note}")
    _render(states, outputs, args)
    return 0


def cmd_bed(args) -> int:
    from .bed.bed import SETTLE_REST_WINDOW_S, save_bed
    from .engines.pour import get_bed

    scene = build_scene(args)
    bed = get_bed(scene)
    path = save_bed(args.out, bed)
    rest = (
        f"fastest grain {bed.rest_speed_m_s * 1000:.2f} mm/s (mean over the last {SETTLE_REST_WINDOW_S:g} s "
        f"of settling)"
        if math.isfinite(bed.rest_speed_m_s)
        else "rest speed not recorded"
    )
    print(
        f"bed: {len(bed)} grains, width {bed.walls[1]:g} m, surface at {bed.surface_y * 100:.2f} cm, "
        f"phi {bed.phi:.3f}, seed {bed.seed}, {rest}; wrote {path}"
    )
    return 0


def cmd_sweep(args) -> int:
    from .study.sweep import load_sweep, read_rows

    if args.workers is not None and args.workers < 1:
        raise SceneError(f"--workers must be at least 1, got {args.workers}")
    sweep = load_sweep(args.spec)
    out = Path(args.out)
    if args.dry_run:
        done = {r.get("scene_hash") for r in read_rows(out) if r.get("status") == "ok"} if out.exists() else set()
        for t in sweep.tasks:
            print(
                f"{t.hash}  {'done' if t.hash in done else 'todo'}  {t.name}  "
                + " ".join(f"{k}={v}" for k, v in t.params.items())
            )
        print(f"{len(sweep.tasks)} scenes, {sum(t.hash in done for t in sweep.tasks)} done")
        return 0
    with sigterm_as_interrupt():
        return _sweep(args, sweep, out)


def _sweep(args, sweep, out) -> int:
    from tqdm.auto import tqdm

    from .study.sweep import row_line, run_sweep

    where = args.scheduler or f"{min(args.workers or os.cpu_count() or 1, max(len(sweep.tasks), 1))} local processes"
    print(f"sweep: {len(sweep.tasks)} scenes from {args.spec} -> {out} on {where}", flush=True)

    def say(row, done, total):  # one line per finished scene (through tqdm: the bar stays whole)
        tqdm.write(row_line(row, done, total), file=sys.stdout)
        sys.stdout.flush()

    s = run_sweep(sweep, out, scheduler=args.scheduler, workers=args.workers, keep_runs=args.keep_runs, on_row=say)
    print(f"sweep: {s.ran} run ({s.ok} ok, {s.errors} failed), {s.skipped} already done; {s.wall_s:.1f} s; wrote {out}")
    if s.errors:
        sys.stderr.write(f"pymgran: {s.errors} run(s) failed: see the error column of {out} (a rerun retries them)\n")
        return 1
    return 0


def cmd_bench(args) -> int:
    from .study import bench

    if args.workers < 1 or args.seeds < 1 or args.repeats < 1:
        raise SceneError("--workers, --seeds and --repeats must be at least 1")
    scenes = None
    if args.scenes:
        scenes = tuple(s.strip() for s in args.scenes.split(",") if s.strip())
        bad = [s for s in scenes if s not in bench.SCENES]
        if bad:
            raise SceneError(f"--scenes: unknown {', '.join(bad)}; known: {', '.join(bench.SCENES)}")
    plan = bench.quick_plan(args.seeds) if args.quick else bench.full_plan(args.seeds, scenes or ("bead", "rigid15"))
    if scenes:
        plan.scenes = scenes
    plan.repeats = args.repeats
    plan.skip_study = plan.width_study = not args.no_skip_study
    plan.overhead = not args.no_overhead
    if args.no_sizes:
        plan.sizes = ()
    if args.no_frozen:
        plan.frozen = ()
    os.environ.setdefault("PYMGRAN_NO_PROGRESS", "1")
    with sigterm_as_interrupt():
        res = bench.run_benchmark(plan, args.out, args.workers, log=lambda m: print(m, file=sys.stderr, flush=True))
    rec = res["recommended"]
    if rec:
        print(
            f"recommended: dt 1/{round(1 / rec['dt_s'])} s, {rec['iterations']} iterations"
            f"{', bed frozen' if rec.get('frozen') else ''}: worst error "
            f"{rec['worst_error_mean_rel'] * 100:.1f} %, min speed-up vs reference 5 us "
            f"{rec['min_speedup_vs_ref5us'] or float('nan'):.2f}x"
        )
    return 0


def _add_sweep_command(sub) -> None:
    p = sub.add_parser(
        "sweep",
        help="run a grid of scenes in parallel into one CSV (resumable)",
        description="Run every scene of a sweep spec (TOML: [base], [grid], [[cases]]; see "
        "scenarios/sweep_example.toml) and append one CSV row per run as runs finish. "
        "Running it again skips the scenes that have an ok row and retries failed ones.",
    )
    p.add_argument("spec", metavar="SPEC.toml", help="the sweep spec")
    p.add_argument("--out", required=True, metavar="CSV", help="results table (created, or resumed)")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--workers", type=int, metavar="N", help="local processes (default: the number of CPUs)")
    g.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="run on this dask.distributed scheduler, e.g. tcp://HOST:8786, instead of local processes",
    )
    p.add_argument(
        "--keep-runs",
        action="store_true",
        help="also write each run's folder (result.json, track.csv, scene.json) to <out stem>_runs/<scene hash>/",
    )
    p.add_argument("--dry-run", action="store_true", help="list the scenes (and which are done) and stop")
    p.set_defaults(func=cmd_sweep)


def _add_bench_command(sub) -> None:
    from .study import bench

    p = sub.add_parser(
        "bench",
        help="run time against error: pymunk settings against a converged reference; skipping on/off; loop overhead",
        description=bench.__doc__.split("\n\n")[0],
    )
    p.add_argument(
        "--quick", action="store_true", help="small beds (0.10 x 0.08 m), a reduced grid (~5 min on 2 cores)"
    )
    p.add_argument(
        "--out",
        required=True,
        metavar="DIR",
        help="output folder (run again into the same "
        "folder, an interrupted benchmark goes on: DIR/rows.pkl keeps the runs done)",
    )
    p.add_argument("--workers", type=int, default=2, help="processes (default: 2)")
    p.add_argument("--seeds", type=int, default=3, help="bed seeds 0..N-1 (default: 3)")
    p.add_argument("--repeats", type=int, default=1, help="timing repeats per run, median (default: 1)")
    p.add_argument("--scenes", help=f"comma-separated subset of {','.join(bench.SCENES)} (full default: bead,rigid15)")
    p.add_argument("--no-skip-study", action="store_true", help="leave out the skip and width groups")
    p.add_argument("--no-overhead", action="store_true", help="leave out the overhead measurement")
    p.add_argument("--no-sizes", action="store_true", help="leave out the bed-size series (bench_size.py)")
    p.add_argument("--no-frozen", action="store_true", help="leave out the configurations run with the bed frozen")
    p.set_defaults(func=cmd_bench)


def cmd_export(args) -> int:
    """``pymgran export lammps``: the scene's LAMMPS deck (export_lammps.py)."""
    from .study.export_lammps import write_deck

    if args.engine == "pymunk":
        raise SceneError("--engine: the LAMMPS deck mirrors the reference engine; give --engine reference or none")
    args.engine = "reference"  # --dt is the reference's
    data, script, deck = write_deck(build_scene(args), args.out)
    print(
        f"lammps deck: {deck.n_atoms} atoms of {deck.n_types} types, dt {deck.dt_s:.4g} s, {deck.steps} steps; "
        f"wrote {data}, {script} (run: cd {script.parent} && lmp -in {script.name})"
    )
    return 0


def _add_export_command(sub) -> None:
    p = sub.add_parser("export", help="write the scene for another simulator (lammps: data file + input script)")
    targets = p.add_subparsers(dest="target", required=True, parser_class=_Parser)
    q = targets.add_parser("lammps", help="a LAMMPS deck of the reference engine's scene (docs/lammps.md)")
    _add_scene_options(q)
    q.add_argument("--out", required=True, metavar="DIR", help="folder for data.lammps and in.lammps")
    q.set_defaults(func=cmd_export)


def make_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="pymgran",
        description="Rods and granular jets penetrating a light granular bed (2D Hele-Shaw cell, SI units).",
    )
    sub = parser.add_subparsers(dest="command", parser_class=_Parser)
    p = sub.add_parser("run", help="run one scene (no options: the study's rigid rod N = 15, H0 = 0.15 m)")
    _add_scene_options(p)
    p.add_argument(
        "--out",
        help="output folder (default: renders/<scene name>_<what differs from the default "
        "scene>, e.g. renders/rigid15_h15cm_seed0_pymunk_fast)",
    )
    p.add_argument(
        "--overwrite",
        action="store_true",
        help="replace the run in an output folder that holds one (result.json); without it such a folder is refused",
    )
    p.add_argument(
        "--no-skip",
        action="store_true",
        help="turn all skipping off, for comparison: no frozen "
        "bed, no stop at rest, a newly settled bed, frames recorded at every sample",
    )
    p.add_argument(
        "--drag-fit",
        action="store_true",
        help="fit F = kappa z + eta v^2 (Katsuragi-Durian) and "
        "F = f0 + eta v^2 (Poncelet) to m (g - a) of the centre-of-mass track, with standard errors, "
        "into result.json's drag_fit (off: nothing computed)",
    )
    p.add_argument(
        "--energy",
        action="store_true",
        help="keep the energy ledger (kinetic energy in, gravity's "
        "work, glass and contact dissipation, what the bed carries away, the residual) into "
        "result.json's energy and energy.csv (off: nothing computed)",
    )
    g = p.add_argument_group("forces on the intruder (off by default)")
    g.add_argument(
        "--forces",
        action="store_true",
        help="record the contact and glass forces on every intruder "
        "bead at every sample into track.npz, their resultant, torque and rod thirds into track.csv "
        "(costs a few %% of the run time)",
    )
    g.add_argument(
        "--forces-plot",
        metavar="PATH",
        help="also draw the forces (rods: tilt, normal force on the tip "
        "and tail halves, torque against the tilt rate) into this PNG; implies --forces",
    )
    _add_render_options(p, run=True)
    p.set_defaults(func=cmd_run)
    p = sub.add_parser(
        "render",
        help="render a saved run again from its states file, without simulating "
        "(no output flags: <scene>.mp4, montage.png and snapshots.png in RUN_DIR)",
    )
    p.add_argument("run_dir", metavar="RUN_DIR", help="a run folder holding states.npz (or the file)")
    _add_render_options(p, run=False)
    p.set_defaults(func=cmd_render)
    p = sub.add_parser(
        "bed",
        help="make (or take from the cache, $PYMGRAN_CACHE/beds/, default "
        "~/.cache/pymgran/beds/) a settled bed and write it as npz",
    )
    _add_scene_options(p)
    p.add_argument("--out", required=True, help="bed npz file to write")
    p.set_defaults(func=cmd_bed)
    _add_sweep_command(sub)
    _add_bench_command(sub)
    _add_export_command(sub)
    return parser


def main(argv=None) -> int:
    parser = make_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "command", None):
        parser.print_help()
        return 0
    try:
        return args.func(args)
    except PymgranError as exc:
        sys.stderr.write(f"pymgran: {type(exc).__name__}: {exc}\n")
        return exc.exit_code
    except KeyboardInterrupt:
        sys.stderr.write("pymgran: interrupted (what was finished is written; a sweep run again goes on)\n")
        return 130


if __name__ == "__main__":
    raise SystemExit(main())
