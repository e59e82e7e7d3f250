"""Benchmark of rendering (pymgran.render).

1. The rasteriser: renders 50 frames of a random scene of 5000 discs of 4.7 mm
   (mostly bed beads, plus a few intruder beads of each kind) into a
   1280 x 1024 image, on one core, and prints the median milliseconds per
   frame at 1 px/mm (the study's camera) and at 2.5 px/mm, for the discs alone
   and for discs + overlay (time stamp, scale bar, three markers).
2. ``--run``: a whole run of the default scene (rigid rod N = 15 on the
   0.25 x 0.15 m bed) rendered as ``pymgran run`` does: the cost of frame
   capture per frame (reading the bed and streaming it to states.npz), then
   MP4 + montage + snapshots from the states file: medians over ``--repeats``
   renders of the ms per frame of rasterising (with its stages where the report
   has them: bare frame, montage step, overlay, yuv conversion, pipe) and of
   encoding, the seconds of the montage and snapshot PNGs and the total, and
   the MP4 size, for several x264 presets.
   ``--run-dir DIR`` renders an existing run folder instead of simulating one
   (the bed comes from the cache, $PYMGRAN_CACHE/beds/).

    python scenarios/bench_render.py [--frames 50] [--backend numba|numpy]
    python scenarios/bench_render.py --run [--run-dir DIR] [--presets veryfast,ultrafast] [--repeats 3]
"""

from __future__ import annotations

import argparse
import os
import sys
import time

os.environ.setdefault("NUMBA_NUM_THREADS", "1")

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))

import numpy as np  # noqa: E402

from pymgran.render import DEFAULT_LOOK, View, draw_overlay, rasterize  # noqa: E402

N_DISCS = 5000
D_M = 4.7e-3
W_PX, H_PX = 1280, 1024


def scene(px_per_m: float, n_frames: int, seed: int = 0):
    rng = np.random.default_rng(seed)
    view = View.camera((0.0, 0.0), px_per_m, W_PX, H_PX)
    x_lo, x_hi, y_lo, y_hi = view.bounds
    base = np.column_stack([rng.uniform(x_lo, x_hi, N_DISCS), rng.uniform(y_lo, y_hi, N_DISCS)])
    kind = np.zeros(N_DISCS, np.uint8)
    kind[:15] = 1
    kind[15:30] = 2
    kind[30:80] = 3
    radius = np.full(N_DISCS, D_M / 2, np.float32)
    frames = [(base + rng.normal(0.0, 1e-3, base.shape)).astype(np.float32) for _ in range(n_frames)]
    return view, frames, radius, kind


def bench(px_per_m: float, n_frames: int, backend: str):
    view, frames, radius, kind = scene(px_per_m, n_frames)
    out = np.empty(view.shape, np.uint8)
    look = DEFAULT_LOOK
    rasterize(frames[0], radius, kind, view, look, out, backend=backend)  # warm-up / JIT
    draw_overlay(out, view, 0.0, {"tip": (0, 0), "centre": (0.01, 0), "tail": (0.02, 0)}, look)
    t_disc, t_all = [], []
    for i, p in enumerate(frames):
        t0 = time.perf_counter()
        rasterize(p, radius, kind, view, look, out, backend=backend)
        t1 = time.perf_counter()
        draw_overlay(out, view, i * 1e-3, {"tip": p[0], "centre": p[7], "tail": p[14]}, look)
        t2 = time.perf_counter()
        t_disc.append(t1 - t0)
        t_all.append(t2 - t0)
    return 1e3 * float(np.median(t_disc)), 1e3 * float(np.median(t_all)), view


def bench_capture(scene, samples: int = 200) -> dict:
    """ms per frame that capture adds: a state read with the bed instead of without, plus the copy."""
    import tempfile

    from pymgran.engines.pour import get_bed
    from pymgran.run.simulate import build_run
    from pymgran.run.states import StatesWriter

    bed = get_bed(scene)
    engine, obs = build_run(scene, bed)
    layout = obs.layout
    n = len(bed) + layout.count
    with tempfile.TemporaryDirectory() as tmp:
        w = StatesWriter(
            os.path.join(tmp, "states.npz"),
            radius=np.zeros(n),
            kind=np.zeros(n),
            n_bed=len(bed),
            intruder_kind=layout.kind,
            cell=bed.walls,
            surface_y=bed.surface_y,
            capture_hz=1000,
        )
        t0 = time.perf_counter()
        for _ in range(samples):
            engine.state(bed=False)
        t1 = time.perf_counter()
        for i in range(samples):
            st = engine.state(bed=True)
            w.append(i * 1e-3, st.bed_pos, st.intruder_pos)
        t2 = time.perf_counter()
        w.close()
    return {"grains": len(bed), "state_ms": 1e3 * (t1 - t0) / samples, "capture_ms": 1e3 * (t2 - t1) / samples}


def _stages(states, out: str, preset: str) -> dict:
    """One render of the three products as ``pymgran run`` does, and one of the snapshots alone;
    the per-stage seconds (the montage stage derived from the total where the report has none)."""
    from pymgran.render.outputs import RenderOptions, render_outputs

    opt = RenderOptions(preset=preset)
    rep = render_outputs(
        states,
        video=os.path.join(out, f"{preset}.mp4"),
        montage=os.path.join(out, "montage.png"),
        snapshots=os.path.join(out, "snaps.png"),
        options=opt,
    )
    t0 = time.perf_counter()
    render_outputs(states, snapshots=os.path.join(out, "snaps_only.png"), options=opt)
    snaps = time.perf_counter() - t0
    st = {
        "frames": rep.frames,
        "size": f"{rep.width_px}x{rep.height_px}",
        "mp4_mb": rep.video_bytes / 1e6,
        "raster": rep.raster_s,
        "encode": rep.encode_s,
        "snapshots": getattr(rep, "snapshots_s", snaps),
        "total": rep.total_s,
    }
    st["montage"] = getattr(rep, "montage_s", rep.total_s - rep.raster_s - rep.encode_s - snaps)
    for k, v in getattr(rep, "frame_stages_s", {}).items():
        st["frame." + k] = v
    return st


def bench_run(run_dir: str | None, presets: list[str], repeats: int = 3) -> None:
    import tempfile

    from pymgran.model.scene import Scene
    from pymgran.run.simulate import simulate
    from pymgran.run.states import load_states

    tmp = None
    if run_dir is None:
        scene = Scene()
        cap = bench_capture(scene)
        print(
            f"default scene {scene.name}, {cap['grains']} grains: a state read without the bed "
            f"{cap['state_ms']:.3f} ms, with the bed + streaming it to states.npz {cap['capture_ms']:.3f} ms "
            f"-> capture adds {cap['capture_ms'] - cap['state_ms']:.3f} ms per frame"
        )
        tmp = tempfile.TemporaryDirectory()
        run_dir = tmp.name
        res = simulate(scene, run_dir, progress=False, capture_hz=1000.0)
        fr = res["frames"]
        print(
            f"run: {res['sim_time_s'] * 1e3:.0f} ms simulated in {res['wall_time_s']:.2f} s wall "
            f"({1e3 * res['wall_time_s'] / fr['count']:.2f} ms per captured frame), capture observer "
            f"{1e3 * fr['capture_wall_s'] / fr['count']:.3f} ms/frame"
        )
    states = load_states(run_dir)
    print(
        f"states.npz: {states.record.n_frames} frames, {os.path.getsize(states.path) / 1e6:.1f} MB; "
        f"medians over {repeats} renders (after one warm-up)"
    )
    with tempfile.TemporaryDirectory() as out:
        for preset in presets:
            _stages(states, out, preset)  # warm-up: numba's cache, the sprite bank, the font
            runs = [_stages(states, out, preset) for _ in range(repeats)]
            med = {k: float(np.median([r[k] for r in runs])) for k in runs[0] if k not in ("size",)}
            f = runs[0]["frames"]
            per = "".join(f", {k[6:]} {1e3 * med[k] / f:.2f}" for k in med if k.startswith("frame."))
            print(
                f"  preset {preset:>9}: {runs[0]['size']}, {f} frames; ms/frame: raster "
                f"{1e3 * med['raster'] / f:.2f} + encode {1e3 * med['encode'] / f:.2f}"
                + (f" ({per[2:]})" if per else "")
                + f"; montage {med['montage']:.3f} s, snapshots {med['snapshots']:.3f} s, "
                f"total {med['total']:.2f} s; MP4 {med['mp4_mb']:.2f} MB"
            )
    if tmp is not None:
        tmp.cleanup()


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=50)
    ap.add_argument("--backend", default="numba", choices=["numba", "numpy"])
    ap.add_argument("--run", action="store_true", help="benchmark a whole default run (capture + render + encode)")
    ap.add_argument("--run-dir", help="with --run: render this run folder instead of simulating")
    ap.add_argument("--presets", default="veryfast,ultrafast", help="with --run: x264 presets to compare")
    ap.add_argument("--repeats", type=int, default=3, help="with --run: renders per preset (medians)")
    args = ap.parse_args(argv)
    if args.run or args.run_dir:
        bench_run(args.run_dir, [p for p in args.presets.split(",") if p], args.repeats)
        return 0
    backend = args.backend
    print(
        f"backend: {backend}; {N_DISCS} discs of {D_M * 1e3:.1f} mm; {W_PX}x{H_PX} px; median over {args.frames} frames"
    )
    worst = 0.0
    for ppmm in (1.0, 2.5):
        disc, full, view = bench(ppmm * 1000.0, args.frames, backend)
        worst = max(worst, full)
        print(
            f"  {ppmm:>4.1f} px/mm (bead {D_M * ppmm * 1e3:.1f} px): rasterize {disc:6.2f} ms/frame, "
            f"+ overlay {full:6.2f} ms/frame"
        )
    print(f"target 5 ms/frame: {'met' if worst <= 5.0 else 'NOT met'} (worst {worst:.2f} ms)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
