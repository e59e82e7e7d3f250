"""The benchmark's outputs: the log-log plot of CPU time against error (Pareto front
marked) and the README of a benchmark folder."""

from __future__ import annotations

import math
from pathlib import Path

from .bench_stats import cfg_label


def plot(summary, path: Path, scene_order=(), floor=1e-3) -> None:
    """One log-log panel per scene (in scene_order), CPU time across, seed-mean error up."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    scenes = sorted(
        {s["scene"] for s in summary},
        key=lambda n: (list(scene_order).index(n) if n in scene_order else len(scene_order), n),
    )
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
                ax.plot(
                    [s["cpu_s_median"]] * 2,
                    [y0, y0 + 2 * s["error_sem_rel"]],
                    c=colours[eng],
                    alpha=0.3,
                    lw=2,
                    zorder=1,
                    label=f"{eng}: error + 2 sem" if i == 0 else None,
                )
            ax.scatter(
                [s["cpu_s_median"] for s in ok],
                [max(s["error_mean_rel"], floor) for s in ok],
                c=colours[eng],
                label=eng,
                s=30,
                zorder=3,
            )
            if bad:
                ax.scatter(
                    [s["cpu_s_median"] for s in bad],
                    [max(s["error_mean_rel"], floor) for s in bad],
                    c=colours[eng],
                    marker="x",
                    s=30,
                    zorder=3,
                    label=f"{eng}: some seeds unstable",
                )
            for s in pts:
                ax.annotate(
                    cfg_label(s) + (f" ({s['failed']} failed)" if s["failed"] else ""),
                    (s["cpu_s_median"], max(s["error_mean_rel"], floor)),
                    fontsize=6.5,
                    xytext=(3, 2),
                    textcoords="offset points",
                )
        front = sorted([s for s in mine if s.get("pareto")], key=lambda s: s["cpu_s_median"])
        ax.step(
            [s["cpu_s_median"] for s in front],
            [max(s["error_mean_rel"], floor) for s in front],
            where="post",
            c="k",
            lw=1,
            alpha=0.6,
            label="Pareto front",
            zorder=2,
        )
        ax.scatter(
            [s["cpu_s_median"] for s in front],
            [max(s["error_mean_rel"], floor) for s in front],
            facecolors="none",
            edgecolors="k",
            s=90,
            zorder=4,
        )
        ax.axhline(0.05, c="tab:green", ls="--", lw=0.8, label="5 % target")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("run time per run, s (process CPU = wall time on an idle core; median over seeds)")
        ax.set_ylabel("|<y_F> - <y_F,conv>| / <y_F,conv>")
        ax.set_title(f"{scene} (seed means; floor {floor:g} = converged itself)", fontsize=9)
        ax.grid(True, which="both", alpha=0.25)
        ax.legend(fontsize=7, loc="best")
    for ax in list(axes.flat)[len(scenes) :]:
        ax.axis("off")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def write_readme(
    out: Path, plan, summary, skips, overhead, rec, elapsed, ref_dt, failures=(), h0_m=0.15, sizes=()
) -> None:
    """DIR/README.md: the plot, the tables, the bed-size series, the overhead and the recommended setting."""
    L = [
        f"# Run time against error ({'quick' if plan.width_m < 0.2 else 'full'} benchmark)",
        "",
        f"Bed {plan.width_m:g} x {plan.depth_m:g} m, seeds {list(plan.seeds)}, H0 = {h0_m} m; converged = the "
        f"reference (friction on) at dt = {ref_dt * 1e6:g} us, same bed seed. Error = |<y_F> - <y_F,conv>| / "
        f"<y_F,conv> on seed means (the runs are chaotic: per-seed errors, column error_rel_mean, are dominated "
        f"by path scatter). Wall time = engine construction + loop, bed from the cache, median over seeds. "
        + (
            f"Total benchmark time {elapsed:.0f} s."
            if elapsed is not None
            else "Summarised again from rows.pkl (the runs' times are in the table)."
        )
        + " error +/- sem: the seed-mean error and the standard error of the two means combined.",
        "",
        "![time vs error](time_vs_error.png)",
        "",
        "| scene | engine | setting | failed | CPU s | wall s | speed-up vs ref 5 us | <y_F> cm | +/- sem | <y_F,conv> cm | "
        "error (means) +/- sem | error (per seed, mean) | track RMS mm | front |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for s in summary:
        L.append(
            f"| {s['scene']} | {s['engine']} | {cfg_label(s)} | {s['failed']} | {s['cpu_s_median']:.2f} | "
            f"{s['wall_s_median']:.2f} | "
            f"{(s['speedup_vs_ref5us'] or float('nan')):.2f} | {s['y_mean_m'] * 100:.2f} | "
            f"{(s['y_sem_m'] or 0) * 100:.2f} | {s['y_conv_mean_m'] * 100:.2f} | {s['error_mean_rel'] * 100:.1f} "
            f"+/- {(s.get('error_sem_rel') or math.nan) * 100:.1f} % | "
            f"{s['error_rel_mean'] * 100:.1f} % | {s['track_rms_m_mean'] * 1e3:.1f} | "
            f"{'*' if s['pareto'] else ''} |"
        )
    if failures:
        L += ["", "Configurations with no successful run:", ""] + [f"- {f}" for f in failures]
    if skips:
        L += [
            "",
            "## Skipping (default scene rigid15, pymunk defaults; change of y_F against all skips on, same seeds)",
            "",
            "| group | variant | CPU s | wall s | time / all_on (CPU) | <y_F> cm | max abs dy_F cm | mean dy_F cm | "
            "max rel change | frozen fraction |",
            "|---|---|---|---|---|---|---|---|---|---|",
        ]
        for d in skips:
            L.append(
                f"| {d['group']} | {d['variant']} | {d['cpu_s_median']:.2f} | {d['wall_s_median']:.2f} | {(d['time_ratio'] or 0):.2f} | "
                f"{d['y_mean_m'] * 100:.2f} | {(d['dy_max_cm'] or 0):.2f} | {(d['dy_mean_cm'] or 0):+.2f} | "
                f"{(d['rel_change_max'] or 0) * 100:.1f} % | {d['frozen_fraction']:.2f} |"
            )
    if sizes:
        L += [
            "",
            f"## Cost against bed size (default scene, seed 0, {plan.size_t_s:g} s after release, one process)",
            "",
            "CPU s per simulated s; x first: against the first bed of the same engine and freezing; awake: grains not "
            "frozen at the end (size_<engine>/awake.png over time).",
            "",
            "| engine | bed (w x d, m) | grains | frozen | CPU s per sim s | x first | moving grains | awake at end |",
            "|---|---|---|---|---|---|---|---|",
        ]
        first = {}
        for r in sizes:
            if r["status"] != "ok":
                L.append(f"| {r['engine']} | {r['width_m']} x {r['depth_m']} | | {r['frozen']} | {r['status']} | | | |")
                continue
            c = float(r["cpu_per_sim_s"])
            base = first.setdefault((r["engine"], r["frozen"]), c)
            L.append(
                f"| {r['engine']} | {r['width_m']} x {r['depth_m']} | {r['grains']} | {r['frozen']} | {c:.1f} | "
                f"x{c / base:.2f} | {r['moving_grains']} | {r['awake_end']} |"
            )
    if overhead:
        o = overhead
        L += [
            "",
            "## Overhead (pymunk loop, default scene)",
            "",
            f"bed {o['bed_particles']} grains, {o['iterations']} iterations, dt {o['dt_s']:g} s: bare space.step "
            f"{o['bare_ms_per_step']:.3f} ms/step, PymunkEngine.step {o['engine_ms_per_step']:.3f} ms/step "
            f"(median of {o['repeats']} x {o['steps_per_repeat']} steps, alternated on the same space; ratio "
            f"{o['engine_ratio']:.3f}); the damping correction alone (batch read, numpy, batch write) "
            f"{o['damping_ms_per_step']:.3f} ms/step. Runner loop with guard, track and rest detector against "
            f"PymunkEngine.step alone on the same {o['run_steps']} steps: {o['runner_loop_cpu_ms_per_step']:.3f} vs "
            f"{o['engine_loop_cpu_ms_per_step']:.3f} ms/step CPU (ratio {o['runner_over_engine']:.3f}; "
            f"{o['runner_over_bare']:.3f} to bare space.step).",
        ]
    if rec:
        L += [
            "",
            "## Recommended pymunk setting",
            "",
            f"dt = 1/{round(1 / rec['dt_s'])} s, {rec['iterations']} iterations, slop {rec['collision_slop_m']:g} m, "
            f"bias {rec['collision_bias']:g}{', bed frozen' if rec.get('frozen') else ''}: worst seed-mean error {rec['worst_error_mean_rel'] * 100:.1f} % "
            f"({'meets' if rec['meets_target'] else 'does NOT meet'} the 5 % target), smallest speed-up against the "
            f"reference at 5 us {rec['min_speedup_vs_ref5us'] or float('nan'):.2f}x (CPU time). With the seeds' "
            f"scatter, error + 2 standard errors reaches {rec['worst_error_upper_rel'] * 100:.0f} % "
            f"({rec['worst_upper_scene']}): "
            + (
                "the 5 % is resolved on every scene."
                if rec["worst_error_upper_rel"] <= 0.05
                else "these seeds do not resolve a 5 % error there; more seeds would."
            ),
        ]
    (out / "README.md").write_text("\n".join(L) + "\n")
