"""One run from a Scene to its outputs: bed -> intruder layout -> engine -> runner
-> result.json, track.csv (and track.npz with every bead), scene.json, and with
frame capture on (``capture_hz``) states.npz, the record that rendering reads;
with ``forces`` on, the forces on the intruder in both track files.

``build_run`` is the one place where a run is assembled (engine + observers):
``pymgran run``, sweeps, the benchmark and the scenario scripts all use it.
The scene is written first, so a run that fails midway still leaves what is
needed to repeat it; a run stopped by the stability guard writes its partial
track and re-raises; frame capture writes the frames it has in any case
(marked incomplete).
"""

from __future__ import annotations

import dataclasses
import json
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .. import __version__
from ..analysis.track import final_numbers, track_table
from ..engines import make_engine
from ..engines.pour import get_bed
from ..model.errors import StabilityError
from ..model.scene import Scene
from ..physics.forces import force_table
from ..physics.intruder import layout_intruder
from .observers import (
    BedFreezer,
    BedReach,
    ForceRecorder,
    FrameCapture,
    ProgressObserver,
    RestDetector,
    StabilityGuard,
    TrackRecorder,
)
from .observers.frames import capture_interval
from .runner import run
from .tables import write_csv


def write_json(path: Path, data) -> None:
    tmp = path.with_name(path.name + ".part")
    tmp.write_text(json.dumps(data, indent=2, sort_keys=False) + "\n")
    os.replace(tmp, path)


def write_track(out: Path, kind: str, t, pos, radius, surface_y, forces: dict | None = None) -> None:
    """track.csv (analysis.track_table's columns, then forces.force_table's if forces are
    given; 9 significant digits) and track.npz (every bead; forces: ForceRecorder.arrays(),
    each (samples, k, ...), the means over the interval ending at each sample, NaN at t = 0)."""
    cols = track_table(kind, t, pos, radius, surface_y)
    forces = {} if forces is None else {name: a[: len(t)] for name, a in forces.items()}
    if forces:
        cols.update(force_table(kind, pos, forces["contact"], forces["contact_moment"]))
    names = list(cols)
    write_csv(
        out / "track.csv",
        ({n: f"{v:.9g}" for n, v in zip(names, row)} for row in zip(*(cols[n] for n in names))),
        names,
    )
    np.savez_compressed(out / "track.npz", t=t, pos=pos, radius=radius, surface_y=surface_y, **forces)


@dataclass
class RunObservers:
    """The observers of one run, by role, and the intruder layout the engine was built
    with; iterating gives the observers in the runner's order: guard first (nothing
    records an exploded state), the bed freezer, the track, the forces, the rest
    detector, bed reach, progress, frame capture, then any extra ones."""

    layout: object
    guard: object
    track: object
    rest: object
    freezer: object = None
    reach: object = None
    progress: object = None
    capture: object = None
    forces: object = None
    extra: list = field(default_factory=list)

    def __iter__(self):
        core = (self.guard, self.freezer, self.track, self.forces, self.rest, self.reach, self.progress, self.capture)
        return iter([o for o in core if o is not None] + list(self.extra))


def build_run(
    scene: Scene,
    bed,
    *,
    layout=None,
    progress: bool = False,
    capture_hz: float | None = None,
    states_path=None,
    forces: bool = False,
    observers=(),
) -> tuple:
    """(engine, RunObservers) for a scene on a bed: the one assembly of a run.

    layout: the intruder's (default: ``layout_intruder(scene, bed)``; returned as
    ``observers.layout``). The rest detector measures in every run and
    stops it only with ``scene.run.stop_at_rest``; the far bed is frozen with
    ``scene.skip.freeze_bed`` or ``static_far_bed`` when the engine can freeze; capture_hz: frames for
    rendering, into states_path (None: in memory); forces: record the forces on the
    intruder at every sample (observers.forces; costs a little per step, nothing when
    off); observers: extra, run last."""
    layout = layout_intruder(scene, bed) if layout is None else layout
    engine = make_engine(scene, bed, layout)
    rc = scene.run
    rest = RestDetector(rc.rest_window_s, rc.rest_displacement_m, 1.0 / rc.sample_hz, stop=rc.stop_at_rest)
    obs = RunObservers(
        layout=layout,
        guard=StabilityGuard(scene, bed),
        track=TrackRecorder(),
        rest=rest,
        freezer=(
            BedFreezer(scene, bed)
            if (scene.skip.freeze_bed or scene.skip.static_far_bed) and len(bed) and engine.supports_freezing
            else None
        ),
        reach=BedReach(bed) if len(bed) else None,
        progress=ProgressObserver(rc.t_max_s, scene.name, rest=rest, surface_y=bed.surface_y) if progress else None,
        capture=None if capture_hz is None else FrameCapture(states_path, bed, capture_hz),
        forces=ForceRecorder() if forces else None,
        extra=list(observers),
    )
    return engine, obs


def _forces(obs: RunObservers) -> dict | None:
    """The recorded force arrays, or None when forces are off."""
    return None if obs.forces is None or not len(obs.forces) else obs.forces.arrays()


def no_skip(scene: Scene) -> tuple:
    """``pymgran run --no-skip``: (the scene with every skip off, a newly settled bed).

    Off: the frozen far bed, stop at rest (the run goes to t_max), the bed cache.
    The analytic free fall is not a Scene switch (intruder.layout_intruder always
    skips the fall); the benchmark measures it with ``bench.run_scene(freefall=False)``."""
    scene = scene.replace(
        skip=dataclasses.replace(scene.skip, freeze_bed=False, static_far_bed=False),
        run=dataclasses.replace(scene.run, stop_at_rest=False),
    )
    return scene, get_bed(scene, use_cache=False)


def simulate(
    scene: Scene,
    out_dir=None,
    *,
    bed=None,
    observers=(),
    progress: bool = True,
    capture_hz: float | None = None,
    forces: bool = False,
    drag_fit: bool = False,
    energy: bool = False,
) -> dict:
    """Run a scene; return the result dict (what result.json holds).

    observers: extra observers, run after the built-in ones.
    drag_fit: fit the drag laws of dragfit.py to the centre-of-mass track (result
    "drag_fit"). energy: keep the energy ledger (observers/ledger.py; result
    "energy", and energy.csv over time). Both off: nothing is computed.
    capture_hz: record frames for rendering at this rate (Hz of simulated time)
    into out_dir/states.npz (in memory when out_dir is None: the result's
    "frames" entry then holds the FrameCapture). None (default): no frame
    capture is attached, no bed state is recorded.
    forces: record the forces on the intruder into track.npz / track.csv; the returned
    dict's "forces" entry (not in result.json) holds ForceRecorder.arrays()."""
    out = None
    if out_dir is not None:
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        write_json(out / "scene.json", scene.to_dict())
    if capture_hz is not None:
        capture_interval(scene.run.sample_hz, capture_hz)  # a bad rate fails before the bed is made
    bed = get_bed(scene) if bed is None else bed
    ledger = None
    if energy:
        from .observers.ledger import EnergyLedger

        ledger = EnergyLedger(bed)
        observers = (*observers, ledger)
    engine, obs = build_run(
        scene,
        bed,
        progress=progress,
        capture_hz=capture_hz,
        states_path=None if out is None else out / "states.npz",
        forces=forces,
        observers=observers,
    )
    layout, rc = obs.layout, scene.run
    guard, track, rest, reach, freezer, capture = obs.guard, obs.track, obs.rest, obs.reach, obs.freezer, obs.capture
    radius = float(layout.radius[0])
    try:
        outcome = run(engine, list(obs), t_max_s=rc.t_max_s, sample_hz=rc.sample_hz, scene=scene, layout=layout)
    except StabilityError as exc:
        # nothing is lost: the last state that passed the guard and the track up to it
        if out is not None:
            saved = []
            try:
                if guard.save_last_good(out / "last_good_state.npz", str(exc)) is not None:
                    saved.append("last_good_state.npz")
                if len(track.t):
                    write_track(out, layout.kind, track.t, track.pos, radius, bed.surface_y, _forces(obs))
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
    dt_lo, dt_hi = engine.dt_range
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
        "reached_floor": bool(
            outcome.state.intruder_pos[:, 1].min() - radius < bed.walls[2] + radius
            or (reach is not None and reach.floor_moved > 0)
        ),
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
        # dt_s: the step, if it was one fixed step; dt_range_s: the shortest and longest taken (an
        # adaptive reference step varies, dt_s is then null); steps: clock steps of the sample clock,
        # integrator_steps: the engine's own (an adaptive step splits a clock step into several)
        "dt_s": engine.dt if dt_lo == dt_hi else None,
        "dt_range_s": [dt_lo, dt_hi],
        "integrator_steps": engine.integrator_steps,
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
    if drag_fit:
        from ..analysis.dragfit import com_depth, fit_track

        result["drag_fit"] = fit_track(
            track.t, com_depth(track.pos, bed.surface_y), layout.total_mass, scene.drop.gravity_m_s2
        )
    if ledger is not None:
        result["energy"] = ledger.summary()
        if out is not None:
            ledger.write_csv(out / "energy.csv")
    if capture is not None:
        result["frames"] = {
            "capture_hz": capture.effective_hz,
            "count": capture.n_frames,
            "capture_wall_s": capture.wall_s,
            "file": None if capture.states_file is None else capture.states_file.name,
        }
    if out is not None:
        write_track(out, layout.kind, track.t, track.pos, radius, bed.surface_y, _forces(obs))
        write_json(out / "result.json", result)
    if obs.forces is not None:
        result["forces"] = _forces(obs)  # not in result.json: the arrays of track.npz
    if capture is not None and out is None:
        result["frames"]["capture"] = capture  # not JSON: the in-memory frames
    return result
