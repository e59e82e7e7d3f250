"""Figure 4: a 25 x 5 granular jet of steel beads dropped from H0 = 0.30 m: snapshots and its spreading over time.

    python scenarios/fig4_jet.py [--quick] [--out DIR] [--rows 25] [--columns 5] [--h0 0.30] [--seed 0]

One run with frame capture at 1000 Hz, drawn with pymgran's own renderer (as
``pymgran run --snapshots`` draws it). Writes into renders/fig4_jet/ (or --out):

- run/: the run's folder (result.json, track.csv, states.npz, ...);
- fig4_snapshots.png: the snapshot strip (times evenly spread over the jet's motion);
- fig4_jet.csv: t_s, com_x_m (centre of mass from the release line), com_depth_m
  (below the bed's initial free surface), spread_x_m, spread_y_m (standard
  deviations of the bead positions), deepest_depth_m (the deepest bead's lowest
  point), from the run's track.csv;
- fig4_track.png: those columns against time (cm).
"""

from __future__ import annotations

import time

import matplotlib.pyplot as plt
import study

COLUMNS = ("t_s", "com_x_m", "com_depth_m", "spread_x_m", "spread_y_m", "deepest_depth_m")


def main(argv=None) -> int:
    ap = study.parser(__doc__, workers=False)
    ap.add_argument("--rows", type=int, default=25, help="beads tall (a)")
    ap.add_argument("--columns", type=int, default=5, help="columns side by side (b)")
    ap.add_argument("--h0", type=float, default=0.30, help="drop height, m (the study's jet snapshot: 0.30)")
    ap.add_argument("--seed", type=int, default=0, help="bed seed")
    a = ap.parse_args(argv)
    t0 = time.perf_counter()
    out = study.out_dir(a, __file__)
    from pymgran.render.outputs import RenderOptions, render_outputs
    from pymgran.run.observers.frames import DEFAULT_CAPTURE_HZ

    scene = study.make_scene(a.quick, kind="jet", rows=a.rows, columns=a.columns, seed=a.seed, h0_m=a.h0)
    run_dir = out / "run"
    (res,) = study.simulate_many([(scene, run_dir)], 1, capture_hz=DEFAULT_CAPTURE_HZ)
    print(
        f"jet {a.rows} x {a.columns} from {a.h0 * 100:g} cm: final depth {res['final_depth_m'] * 100:.2f} cm "
        f"(deepest point {res['final_depth_max_m'] * 100:.2f} cm), stopped at {res['stop_time_s'] * 1000:.0f} ms "
        f"({res['stop_reason']})" + (" (reached the floor)" if res["reached_floor"] else "")
    )
    snap = out / "fig4_snapshots.png"
    render_outputs(run_dir, snapshots=snap, options=RenderOptions())

    tr = study.read_track(run_dir)
    surface, x0 = res["surface_y_m"], 0.5 * scene.cell.width_m + scene.intruder.offset_m
    cols = {
        "t_s": tr["t_s"],
        "com_x_m": tr["com_x_m"] - x0,
        "com_depth_m": surface - tr["com_y_m"],
        "spread_x_m": tr["spread_x_m"],
        "spread_y_m": tr["spread_y_m"],
        "deepest_depth_m": surface - tr["deepest_y_m"],
    }
    rows = [{k: f"{v:.6g}" for k, v in zip(COLUMNS, vals)} for vals in zip(*(cols[c] for c in COLUMNS))]
    csv_path = study.write_csv(out / "fig4_jet.csv", rows, COLUMNS)

    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(9, 3.6))
    t_ms = 1e3 * cols["t_s"]
    ax1.plot(t_ms, 100 * cols["com_depth_m"], label="centre of mass")
    ax1.plot(t_ms, 100 * cols["deepest_depth_m"], label="deepest bead")
    ax1.axhline(0, color="0.6", lw=0.6)
    ax1.invert_yaxis()
    ax1.set(xlabel="t (ms)", ylabel="depth below the free surface (cm)")
    ax1.legend(fontsize=8)
    ax2.plot(t_ms, 100 * cols["spread_x_m"], label="horizontal")
    ax2.plot(t_ms, 100 * cols["spread_y_m"], label="vertical")
    ax2.set(xlabel="t (ms)", ylabel="spread of the beads, std (cm)")
    ax2.legend(fontsize=8)
    png = study.save_figure(
        fig,
        out / "fig4_track.png",
        dpi=150,
        quick=a.quick,
        title=f"jet {a.rows} x {a.columns}, H0 = {a.h0 * 100:g} cm, bed seed {a.seed}",
    )
    study.done(__file__, t0, [snap, csv_path, png])
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
