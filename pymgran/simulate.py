"""One run from a Scene to its outputs: bed -> intruder layout -> engine -> runner
-> result.json, track.csv (and track.npz with every bead), scene.json, and with
frame capture on (``capture_hz``) states.npz, the record that rendering reads.

The scene is written first, so a run that fails midway still leaves what is
needed to repeat it; a run stopped by the stability guard writes its partial
track and re-raises; frame capture writes the frames it has in any case
(marked incomplete).
"""

from __future__ import annotations

import csv
import json
import os
from pathlib import Path

import numpy as np

from . import __version__
from .analysis import final_numbers, track_table
from .bed import get_bed
from .engines import make_engine
from .errors import StabilityError
from .intruder import layout_intruder
from .observers import BedFreezer, BedReach, FrameCapture, ProgressObserver, RestDetector, StabilityGuard, TrackRecorder
from .observers.frames import capture_interval
from .runner import run
from .scene import Scene


def write_json(path: Path, data) -> None:
    tmp = path.with_name(path.name + ".part")
    tmp.write_text(json.dumps(data, indent=2, sort_keys=False) + "\n")
    os.replace(tmp, path)


def write_track(out: Path, kind: str, t, pos, radius, surface_y) -> None:
    cols = track_table(kind, t, pos, radius, surface_y)
    names = list(cols)
    tmp = out / "track.csv.part"
    with open(tmp, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(names)
        for row in zip(*(cols[n] for n in names)):
            w.writerow([f"{v:.9g}" for v in row])
    os.replace(tmp, out / "track.csv")
    np.savez_compressed(out / "track.npz", t=t, pos=pos, radius=radius, surface_y=surface_y)


def simulate(scene: Scene, out_dir=None, *, bed=None, observers=(), progress: bool = True,
             capture_hz: float | None = None) -> dict:
    """Run a scene; return the result dict (what result.json holds).

    observers: extra observers, run after the built-in ones.
    capture_hz: record frames for rendering at this rate (Hz of simulated time)
    into out_dir/states.npz (in memory when out_dir is None: the result's
    "frames" entry then holds the FrameCapture). None (default): no frame
    capture is attached, no bed state is recorded."""
    out = None
    if out_dir is not None:
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        write_json(out / "scene.json", scene.to_dict())
    if capture_hz is not None:
        capture_interval(scene.run.sample_hz, capture_hz)  # a bad rate fails before the bed is made
    bed = get_bed(scene) if bed is None else bed
    layout = layout_intruder(scene, bed)
    engine = make_engine(scene, bed, layout)
    rc = scene.run
    guard, track = StabilityGuard(scene, bed), TrackRecorder()
    obs = [guard, track]
    freezer = None
    if scene.skip.freeze_bed and len(bed) and engine.supports_freezing:
        freezer = BedFreezer(scene)
        obs.insert(1, freezer)  # after the guard, before anything records
    # measures the intruder's speed over the last window in every run; stops the run only with stop_at_rest
    rest = RestDetector(rc.rest_window_s, rc.rest_displacement_m, 1.0 / rc.sample_hz, stop=rc.stop_at_rest)
    obs.append(rest)
    reach = BedReach(bed) if len(bed) else None
    if reach is not None:
        obs.append(reach)
    if progress:
        obs.append(ProgressObserver(rc.t_max_s, scene.name, rest=rest, surface_y=bed.surface_y))
    capture = None
    if capture_hz is not None:
        capture = FrameCapture(None if out is None else out / "states.npz", bed, capture_hz)
        obs.append(capture)
    obs.extend(observers)
    radius = float(layout.radius[0])
    try:
        outcome = run(engine, obs, t_max_s=rc.t_max_s, sample_hz=rc.sample_hz, scene=scene, layout=layout)
    except StabilityError as exc:
        # nothing is lost: the last state that passed the guard and the track up to it
        if out is not None:
            saved = []
            try:
                if guard.save_last_good(out / "last_good_state.npz", str(exc)) is not None:
                    saved.append("last_good_state.npz")
                if len(track.t):
                    write_track(out, layout.kind, track.t, track.pos, radius, bed.surface_y)
                    saved.append("track.csv (partial)")
            except OSError as oserr:
                saved.append(f"(saving failed: {oserr})")
            if saved:
                exc.args = (f"{exc}; wrote {', '.join(saved)} to {out}",)
        raise
    final = final_numbers(layout.kind, outcome.state.intruder_pos, radius, bed.surface_y)
    it = scene.intruder
    # the intruder's closest approach to a side wall at any sample, bead surface to wall, m
    xl, xr, _ = bed.walls
    tx = track.pos[..., 0]
    wall_gap = float(min(np.min(tx - radius - xl), np.min(xr - tx - radius)))
    at_rest = outcome.reason == "rest"
    result = {
        "engine": engine.name,
        "intruder": it.kind,
        "n": it.n,
        "rows": it.rows,
        "columns": it.columns,
        "h0_m": scene.drop.h0_m,
        "seed": scene.bed.seed,
        **final,
        "at_rest": at_rest,
        # floor-limited: the intruder's deepest point within one bead radius of the floor at the end, or
        # bed grains starting within 2 grain diameters of the floor moved > 0.5 diameter (observers/reach.py)
        "reached_floor": bool(outcome.state.intruder_pos[:, 1].min() - radius < bed.walls[2] + radius
                              or (reach is not None and reach.floor_moved > 0)),
        # wall-limited: an intruder bead's surface within 2 of its diameters of a side wall at any sample, or
        # bed grains starting within 2 grain diameters of a side wall moved > 0.5 diameter (observers/reach.py)
        "reached_wall": bool(wall_gap < 2 * (2 * radius) or (reach is not None and reach.wall_moved > 0)),
        "wall_gap_min_m": wall_gap,
        "floor_grains_moved": None if reach is None else reach.floor_moved,
        "wall_grains_moved": None if reach is None else reach.wall_moved,
        "stop_reason": outcome.reason,
        "stop_time_s": rest.rest_time_s if at_rest else outcome.state.t,
        # rest: the largest intruder-bead displacement over the last rest window (m) at the end of the
        # run, and that over the window (m/s); null if the run was shorter than one window
        "rest_window_s": rest.window_s,
        "rest_displacement_max_m": rest.displacement_max_m,
        "rest_speed_m_s": rest.speed_m_s,
        "sim_time_s": outcome.state.t,
        "steps": outcome.steps,
        "dt_s": engine.dt,
        "wall_time_s": outcome.wall_time_s,
        "bed_particles": len(bed),
        "phi": bed.phi,
        "surface_y_m": bed.surface_y,
        "impact_speed_m_s": layout.max_speed,  # the fastest bead
        "fall_time_s": layout.fall_time_s,
        # flexible rods: the largest relative error of a bead spacing seen (the pivots' drift)
        "max_joint_drift": guard.max_drift if it.kind == "flexible" else None,
        "frozen_fraction_mean": None if freezer is None else freezer.mean_frozen_fraction,
        "pymgran_version": __version__,
        "scene_hash": scene.hash(),
        "scene": scene.to_dict(),
    }
    if capture is not None:
        result["frames"] = {"capture_hz": capture.effective_hz, "count": capture.n_frames,
                            "capture_wall_s": capture.wall_s,
                            "file": None if capture.states_file is None else capture.states_file.name}
    if out is not None:
        write_track(out, layout.kind, track.t, track.pos, radius, bed.surface_y)
        write_json(out / "result.json", result)
    if capture is not None and out is None:
        result["frames"]["capture"] = capture  # not JSON: the in-memory frames
    return result
