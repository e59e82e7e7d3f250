"""The run at a glance, ``track.png`` (``pymgran run`` writes it; from track.npz and result.json).

Left: the path in the cell, x and y in cm, with the walls, the floor and the bed's initial
free surface (y = surface_y): a rod's tip, centre and tail (first bead, mean, last bead:
analysis.rod_points, the frames' marker colours), every bead of a jet thin with its centre
of mass, a single bead's path. Right: the depth of the centre (a jet's centre of mass)
below that surface, cm, against the time since impact, ms (analysis.track_table's
``depth_m``); for rods of two beads or more, below it the tilt of the tip-tail line from
the vertical, degrees (signed, ``tilt_deg``). A dotted line marks the stop at rest.
Drawn on matplotlib's Agg canvas (no pyplot, no global state): 0.2-0.5 s with the import.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ..analysis.track import jet_stats, rod_points, track_table
from ..model.errors import SceneError
from .look import DEFAULT_LOOK

#: the figure's size, inches, and resolution, dots per inch (900 x 450 px)
FIGSIZE_IN = (9.0, 4.5)
DPI = 100
CM, MS = 100.0, 1000.0


def _colour(name: str) -> tuple:
    return tuple(c / 255 for c in DEFAULT_LOOK.marker_colour(name))


def track_plot(t, pos, radius: float, surface_y: float, result: dict):
    """The figure (matplotlib Figure, not saved) of a track: t (samples,) s, pos
    (samples, beads, 2) m, radius m, surface_y m; result: result.json's dict (its
    ``intruder``; ``scene.cell`` for the walls, ``stop_time_s`` and ``at_rest``, if there)."""
    from matplotlib.collections import LineCollection
    from matplotlib.figure import Figure

    t, pos = np.asarray(t, float), np.asarray(pos, float)
    if pos.ndim != 3 or pos.shape[2] != 2 or pos.shape[0] != len(t) or len(t) == 0 or pos.shape[1] == 0:
        raise SceneError(
            f"track: pos must be (samples >= 1, beads >= 1, 2) with one t per sample, "
            f"got pos {pos.shape} and t {t.shape}"
        )
    kind = result.get("intruder", "rigid")
    cols = track_table(kind, t, pos, radius, surface_y)
    beads = pos.shape[1]
    rod = kind != "jet" and beads > 1
    fig = Figure(figsize=FIGSIZE_IN, dpi=DPI)
    grid = fig.add_gridspec(2 if rod else 1, 2, width_ratios=(1.0, 1.3))
    cell = fig.add_subplot(grid[:, 0])
    depth = fig.add_subplot(grid[0, 1])

    cell_cfg = result.get("scene", {}).get("cell", {})
    width = cell_cfg.get("width_m")
    xs = pos[..., 0].ravel()
    x_lo, x_hi = (0.0, width) if width else (xs.min() - radius, xs.max() + radius)
    y_hi = max(surface_y, float(pos[..., 1].max())) + 4 * radius
    ink = (0.45, 0.45, 0.45)
    cell.plot(np.array([x_lo, x_lo, x_hi, x_hi]) * CM, np.array([y_hi, 0.0, 0.0, y_hi]) * CM, color=ink, lw=1.5)
    cell.axhline(surface_y * CM, color=(0.55, 0.65, 0.8), lw=1.0, ls="--", label="bed surface")
    if kind == "jet":
        lines = LineCollection(np.transpose(pos, (1, 0, 2)) * CM, colors=[(0.1, 0.1, 0.1, 0.35)], linewidths=0.5)
        cell.add_collection(lines)
        com = jet_stats(pos, radius)["com"]
        cell.plot(com[:, 0] * CM, com[:, 1] * CM, color=_colour("centre"), lw=1.5, label="centre of mass")
    elif beads == 1:
        cell.plot(pos[:, 0, 0] * CM, pos[:, 0, 1] * CM, color=_colour("centre"), lw=1.5, label="bead")
    else:
        for name, p in rod_points(pos).items():
            cell.plot(p[:, 0] * CM, p[:, 1] * CM, color=_colour(name), lw=1.5, label=name)
    cell.set(xlim=(x_lo * CM, x_hi * CM), ylim=(0.0, y_hi * CM), xlabel="x (cm)", ylabel="y (cm)", aspect="equal")
    cell.legend(
        frameon=False,
        fontsize="small",
        loc="lower left",
        bbox_to_anchor=(0.0, 1.0),
        ncol=4,
        handlelength=1.5,
        columnspacing=1.0,
        borderaxespad=0.2,
    )  # above the cell: never on a path

    ms = t * MS
    depth.plot(ms, cols["depth_m"] * CM, color="k", lw=1.2)
    depth.invert_yaxis()  # deeper is lower, as in the cell
    what = "centre of mass" if kind == "jet" else ("bead" if beads == 1 else "centre")
    depth.set(ylabel=f"depth of the {what} (cm)")
    time_axes = [depth]
    if rod:
        tilt = fig.add_subplot(grid[1, 1], sharex=depth)
        tilt.plot(ms, cols["tilt_deg"], color="k", lw=1.2)
        tilt.axhline(0.0, color=ink, lw=0.6)
        tilt.set(ylabel="tilt from vertical (deg)")
        depth.tick_params(labelbottom=False)
        time_axes.append(tilt)
    stop = result.get("stop_time_s")
    for ax in time_axes:
        if result.get("at_rest") and stop is not None:
            ax.axvline(stop * MS, color=ink, lw=0.8, ls=":")
        ax.grid(alpha=0.3)
    time_axes[-1].set(xlabel="t since impact (ms)")
    fig.suptitle(_title(result), fontsize="medium")
    fig.tight_layout()
    return fig


def _title(result: dict) -> str:
    kind = result.get("intruder", "")
    if kind == "jet":
        what = f"jet {result.get('rows')} x {result.get('columns')}"
    else:
        what = "a single bead" if result.get("n") == 1 else f"{kind} rod, {result.get('n')} beads"
    words = [what]
    if "final_depth_m" in result:
        words.append(f"final depth {result['final_depth_m'] * CM:.2f} cm")
    if result.get("final_tilt_deg") is not None:
        words.append(f"tilt {result['final_tilt_deg']:.0f} deg")
    if result.get("stop_time_s") is not None:
        words.append(
            ("at rest at " if result.get("at_rest") else "stopped at ") + f"{result['stop_time_s'] * MS:.0f} ms"
        )
    return ", ".join(words)


def track_figure(run_dir, path=None) -> Path:
    """Draw run_dir's track.npz (t, pos, radius, surface_y) and result.json into path
    (default run_dir/track.png, FIGSIZE_IN at DPI); returns the path."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    run_dir = Path(run_dir)
    for name in ("track.npz", "result.json"):
        if not (run_dir / name).is_file():
            raise SceneError(f"run folder {run_dir} has no {name} (written by pymgran run)")
    with np.load(run_dir / "track.npz") as z:
        t, pos, radius, surface_y = z["t"], z["pos"], float(z["radius"]), float(z["surface_y"])
    result = json.loads((run_dir / "result.json").read_text())
    fig = track_plot(t, pos, radius, surface_y, result)
    path = run_dir / "track.png" if path is None else Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    FigureCanvasAgg(fig)
    fig.savefig(path, dpi=DPI)
    return path
