"""The Python API: build a scene, run it, read its numbers and track, render it.

    from pymgran import api
    scene = api.scene(intruder={"kind": "flexible", "n": 10}, bed={"depth_m": 0.1})
    run = api.run(scene, out="renders/my_run", frames=True)
    run.result["final_depth_m"], run.track["depth_m"]        # a dict, numpy arrays
    api.render(run.out, video="renders/my_run/run.mp4")

(docs/python_api.md has a complete example; the package's own ``pymgran.model.scene``
and ``pymgran.render`` are modules, hence ``from pymgran import api``.)
Everything is SI; bad values raise :class:`pymgran.model.errors.SceneError` naming the
field and its allowed range, as on the command line.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .model.errors import SceneError

__all__ = ["scene", "run", "render", "track_figure", "Run"]


def _merge(d: dict, key: str, value, where: str) -> None:
    if key not in d:
        raise SceneError(f"{where} has no field {key!r}; fields: {', '.join(d)}")
    if isinstance(d[key], dict):
        if not isinstance(value, dict):
            raise SceneError(f"{where}.{key} is a section: give a dict of its fields, got {value!r}")
        for k, v in value.items():
            _merge(d[key], k, v, f"{where}.{key}")
    else:
        d[key] = value


def scene(paths: dict | None = None, /, base=None, **sections):
    """A validated Scene: ``base`` (default: the default Scene) with overrides.

    sections: a dict per Scene section (``intruder={"kind": "jet", "rows": 25,
    "columns": 5}``, ``bed={"depth_m": 0.1}``, ``glass={"law": "none"}``,
    ``pymunk={"dt_s": 2.5e-4}``) or a plain value (``engine="reference"``);
    paths: the same as dotted keys, ``{"bed.depth_m": 0.1, "drop.h0_m": 0.1}``.
    A new intruder kind without a material takes that kind's default material; a
    new glass law or engine without materials takes its calibrated constants, and a new
    law without ``bed.pour_glass`` its own pour (as ``pymgran run --glass`` / ``--engine``
    and sweeps do)."""
    from .model.scene import Scene, law_pour

    d = copy.deepcopy((Scene() if base is None else base).to_dict())
    old_kind, old_law, old_engine = d["intruder"]["kind"], d["glass"]["law"], d["engine"]
    nested: dict = {}
    for path, value in (paths or {}).items():
        node = nested
        *heads, last = path.split(".")
        for h in heads:
            node = node.setdefault(h, {})
        node[last] = value
    for key, value in [*nested.items(), *sections.items()]:
        _merge(d, key, value, "scene")
    intr = d["intruder"]
    given = {**nested.get("intruder", {}), **sections.get("intruder", {})}
    if intr["kind"] != old_kind and "material" not in given:
        intr["material"] = None
    if intr["kind"] == "jet" and old_kind != "jet" and "rows" not in given and "columns" not in given:
        intr["rows"], intr["columns"] = None, None  # n beads in one column
    if intr["kind"] != "jet":
        if "rows" not in given and "columns" not in given:
            intr["rows"] = intr["columns"] = None
    if "pour_glass" not in {**nested.get("bed", {}), **sections.get("bed", {})}:
        d["bed"]["pour_glass"] = law_pour(d["bed"]["pour_glass"], old_law, d["glass"]["law"])
    out = Scene.from_dict(d)
    if "materials" not in nested and "materials" not in sections:
        out = out.with_glass_calibration(old_law, old_engine)
    return out


@dataclass
class Run:
    """What a run gave: ``result`` (the dict of result.json), ``track`` (track.csv's
    columns as numpy arrays, e.g. ``t_s``, ``depth_m``, ``tilt_deg``), ``pos`` (every
    intruder bead at every sample, (samples, beads, 2) m), ``out`` (its folder, or None)
    and, with forces=True, ``forces`` (track.npz's force arrays, observers/forces.py; the
    track then has the force columns too)."""

    result: dict
    track: dict
    pos: np.ndarray
    out: Path | None
    forces: dict | None = None


def run(
    scene,
    out=None,
    *,
    frames: bool = False,
    capture_hz: float | None = None,
    overwrite: bool = False,
    progress: bool = True,
    forces: bool = False,
    drag_fit: bool = False,
    energy: bool = False,
) -> Run:
    """Run a Scene; returns a :class:`Run`.

    out: a folder for result.json, track.csv, scene.json (and states.npz with
    frames); None keeps everything in memory. An existing run folder (one holding
    result.json) is refused unless ``overwrite``. frames: record frames for
    rendering at capture_hz (default 1000 Hz, the study's camera, at most the
    sample rate) into out/states.npz (needs out). forces: record the forces on the
    intruder at every sample (pymgran.physics.forces; off by default). drag_fit, energy: the
    result's "drag_fit" (pymgran.analysis.dragfit) and "energy" (the energy ledger,
    observers/ledger.py); off by default."""
    from .analysis.track import track_table
    from .model.naming import check_not_a_run
    from .physics.forces import force_table
    from .run.observers import TrackRecorder
    from .run.observers.frames import DEFAULT_CAPTURE_HZ
    from .run.simulate import simulate

    if frames and out is None:
        raise SceneError("frames=True needs an out folder (the frames go to out/states.npz)")
    if capture_hz is not None and not frames:
        raise SceneError("capture_hz is for frames=True")
    if out is not None:
        out = Path(out)
        check_not_a_run(out, overwrite)
    hz = None
    if frames:
        hz = min(DEFAULT_CAPTURE_HZ, scene.run.sample_hz) if capture_hz is None else capture_hz
    track = TrackRecorder()
    res = simulate(
        scene, out, observers=[track], progress=progress, capture_hz=hz, forces=forces, drag_fit=drag_fit, energy=energy
    )
    radius = scene.intruder_material.radius_m
    kind = scene.intruder.kind
    cols = track_table(kind, track.t, track.pos, radius, res["surface_y_m"])
    f = res.pop("forces", None)
    if f is not None:
        cols.update(force_table(kind, track.pos, f["contact"], f["contact_moment"]))
    return Run(result=res, track={k: np.asarray(v) for k, v in cols.items()}, pos=track.pos, out=out, forces=f)


def render(run_dir, *, video=None, montage=None, snapshots=None, **options):
    """Render a run folder's recorded frames (``api.run(..., frames=True)``).

    video, montage, snapshots: output paths (None: not written; all None: the
    three defaults, <scene name>.mp4, montage.png, snapshots.png in run_dir).
    options: pymgran.render.outputs.RenderOptions fields (view="follow",
    px_per_mm=..., fps=..., markers=False, ...). Returns the RenderReport."""
    from .render.outputs import RenderOptions, render_outputs
    from .run.states import load_states

    states = load_states(run_dir)
    if video is None and montage is None and snapshots is None:
        d = states.path.parent
        video, montage, snapshots = d / f"{states.name or d.name}.mp4", d / "montage.png", d / "snapshots.png"
    try:
        opt = RenderOptions(**options)
    except (TypeError, ValueError) as exc:
        raise SceneError(f"render options: {exc}") from None
    return render_outputs(states, video=video, montage=montage, snapshots=snapshots, options=opt)


def track_figure(run_dir, path=None) -> Path:
    """Draw a run folder's track.png (what ``pymgran run`` writes: the path in the cell, the
    depth and, for rods, the tilt against time; pymgran.render.track_plot) from its
    track.npz and result.json (``api.run(..., out=...)``); path: default run_dir/track.png."""
    from .render.track_plot import track_figure as draw

    return draw(run_dir, path)
