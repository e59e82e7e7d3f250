"""Figure 2: a rigid and a flexible rod (N = 15, H0 = 0.15 m) on the same bed: snapshots and frame differences.

    python scenarios/fig2_rigid_vs_flexible.py [--quick] [--out DIR] [--seed 0] [--n 15] [--workers 2]

Both rods are run with frame capture at 1000 Hz (the study's camera) and drawn
with pymgran's own renderer, as ``pymgran run --snapshots --montage`` draws
them. Writes into renders/fig2_rigid_vs_flexible/ (or --out):

- runs/<kind>/: each run's folder (result.json, track.csv, states.npz, ...);
- <kind>_snapshots.png, <kind>_montage.png: the snapshot strip (times evenly
  spread over the rod's motion) and the accumulated frame differences;
- fig2.png: both rods side by side (snapshots | montage, one row per rod);
- fig2.csv: kind, n, h0_m, seed, final_depth_m, final_depth_max_m,
  final_tilt_deg, turn_side, stop_time_s, stop_reason, at_rest, reached_floor.
"""

from __future__ import annotations

import time

import matplotlib.pyplot as plt
import study

COLUMNS = (
    "kind",
    "n",
    "h0_m",
    "seed",
    "final_depth_m",
    "final_depth_max_m",
    "final_tilt_deg",
    "turn_side",
    "stop_time_s",
    "stop_reason",
    "at_rest",
    "reached_floor",
)


def main(argv=None) -> int:
    ap = study.parser(__doc__)
    ap.add_argument("--seed", type=int, default=0, help="bed seed (the same bed for both rods)")
    ap.add_argument("--n", type=int, default=15, help="beads per rod")
    ap.add_argument("--h0", type=float, default=study.ROD_H0_M, help="drop height, m")
    a = ap.parse_args(argv)
    t0 = time.perf_counter()
    out = study.out_dir(a, __file__)
    from pymgran.render.outputs import RenderOptions, render_outputs
    from pymgran.run.observers.frames import DEFAULT_CAPTURE_HZ

    scenes = [(study.make_scene(a.quick, kind=k, n=a.n, seed=a.seed, h0_m=a.h0), out / "runs" / k) for k in study.KINDS]
    results = study.simulate_many(scenes, a.workers, capture_hz=DEFAULT_CAPTURE_HZ)
    rows, images, wrote = [], [], []
    for (scene, run_dir), res in zip(scenes, results):
        kind = scene.intruder.kind
        rows.append({**res, "kind": kind})
        snap, mont = out / f"{kind}_snapshots.png", out / f"{kind}_montage.png"
        render_outputs(run_dir, snapshots=snap, montage=mont, options=RenderOptions())
        images.append((kind, res, plt.imread(snap), plt.imread(mont)))
        wrote += [snap, mont]
        floor = " (reached the floor)" if res["reached_floor"] else ""
        print(
            f"{kind}: final depth {res['final_depth_m'] * 100:.2f} cm, tilt {res['final_tilt_deg']:.1f} deg "
            f"({res['turn_side']}), stopped at {res['stop_time_s'] * 1000:.0f} ms ({res['stop_reason']}){floor}"
        )
    wrote.insert(0, study.write_csv(out / "fig2.csv", rows, COLUMNS))

    # one row per rod: the strip, then the montage; widths in proportion to the images
    ratios = [images[0][2].shape[1] / images[0][2].shape[0], images[0][3].shape[1] / images[0][3].shape[0]]
    fig, axes = plt.subplots(
        len(images),
        2,
        figsize=(3.2 * sum(ratios), 3.4 * len(images)),
        gridspec_kw={"width_ratios": ratios},
        squeeze=False,
    )
    for row, (kind, res, snap, mont) in zip(axes, images):
        row[0].imshow(snap)
        row[0].set_title(
            f"{kind} rod, N = {a.n}, H0 = {a.h0 * 100:g} cm: y_F = {res['final_depth_m'] * 100:.1f} cm, "
            f"tilt {res['final_tilt_deg']:.0f} deg",
            fontsize=9,
            loc="left",
        )
        row[1].imshow(mont, cmap="gray")
        row[1].set_title("frame differences", fontsize=9)
        for ax in row:
            ax.axis("off")
    wrote.insert(1, study.save_figure(fig, out / "fig2.png", dpi=150, quick=a.quick, title=f"bed seed {a.seed}"))
    study.done(__file__, t0, wrote)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
