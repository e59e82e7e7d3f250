"""Run folder names that tell runs apart, and the guard against overwriting a run.

``run_name(scene)`` is the scene's name (``rigid15_h15cm_seed0_pymunk``: intruder,
drop height, bed seed, engine) followed by a short word for each field that
differs from the default Scene of that intruder, drop and seed, e.g.
``rigid15_h15cm_seed0_pymunk_fast_bed8x6cm_glass-none``. A difference it has no
word for (a material constant, a numerics detail, a bed file), or a value the word
would round, adds the scene's hash (first 8 hex digits), so two different scenes
never share a default folder. The default scene keeps its plain name.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

from .errors import SceneError
from .glass import glass_law


def _flat(d: dict, prefix: str = "") -> dict:
    out = {}
    for k, v in d.items():
        if isinstance(v, dict):
            out.update(_flat(v, f"{prefix}{k}."))
        else:
            out[f"{prefix}{k}"] = v
    return out


def _num(value: float, scale: float = 1.0) -> tuple[str, bool]:
    """value x scale as a short number, and whether it reads back exactly."""
    text = f"{value * scale:g}"
    return text, float(text) / scale == value


def default_for(scene):
    """The default Scene with this scene's intruder shape, drop height, bed seed and engine,
    and the materials calibrated for this scene's glass law and its own pour (``--glass none``
    picks that law's beta and the plain pour: the word glass-none says it)."""
    from .scene import Intruder, Scene

    it = scene.intruder
    base = Scene()
    intr = Intruder(kind=it.kind, n=it.n, rows=it.rows, columns=it.columns)
    law = base.replace(glass=dataclasses.replace(base.glass, law=scene.glass.law), engine=scene.engine)
    return base.replace(
        intruder=intr,
        drop=dataclasses.replace(base.drop, h0_m=scene.drop.h0_m),
        bed=dataclasses.replace(base.bed, seed=scene.bed.seed, pour_glass=law.bed.pour_glass),
        engine=scene.engine,
        materials=law.with_glass_calibration(base.glass.law, base.engine).materials,
    )


#: single Scene fields and the word each adds to a run name: (dotted path, word(scene, num))
_ONE_FIELD_WORDS = (
    ("intruder.jet_release", lambda s, num: s.intruder.jet_release),
    ("intruder.tilt_deg", lambda s, num: f"tilt{num(s.intruder.tilt_deg)}deg"),
    ("intruder.offset_m", lambda s, num: f"offset{num(s.intruder.offset_m, 1000)}mm"),
    ("run.t_max_s", lambda s, num: f"tmax{num(s.run.t_max_s)}s"),
    ("run.sample_hz", lambda s, num: f"{num(s.run.sample_hz)}Hz"),
    ("run.stop_at_rest", lambda s, num: "norest"),
    ("skip.freeze_bed", lambda s, num: "frozen" if s.skip.freeze_bed else "unfrozen"),
    ("glass.rigid_friction", lambda s, num: s.glass.rigid_friction.replace("_", "")),
    ("bed.pour_glass", lambda s, num: "pourglass" if s.bed.pour_glass else "pourplain"),
)


def run_name(scene) -> str:
    """The default run folder name of a scene (see the module doc)."""
    from .scene import PymunkNumerics

    ref = default_for(scene)
    mine, theirs = _flat(scene.to_dict()), _flat(ref.to_dict())
    diff = {k for k in mine if mine[k] != theirs.get(k)}
    words, exact = [], True

    def num(v, scale=1.0):
        nonlocal exact
        text, ok = _num(v, scale)
        exact &= ok
        return text

    if diff & {"pymunk.dt_s", "pymunk.iterations"} and scene.engine == "pymunk":
        if scene.pymunk == PymunkNumerics.fast():
            words.append("fast")
        else:
            if "pymunk.dt_s" in diff:
                words.append(f"dt{num(scene.pymunk.dt_s)}s")
            if "pymunk.iterations" in diff:
                words.append(f"it{scene.pymunk.iterations}")
        diff -= {"pymunk.dt_s", "pymunk.iterations"}
    if "reference.dt_s" in diff and scene.engine == "reference":
        words.append(f"dt{num(scene.reference.dt_s)}s")
        diff.discard("reference.dt_s")
    if "reference.friction" in diff and scene.engine == "reference":
        words.append("friction" if scene.reference.friction else "frictionless")
        diff.discard("reference.friction")
    if diff & {"cell.width_m", "bed.depth_m"}:
        words.append(f"bed{num(scene.cell.width_m, 100)}x{num(scene.bed.depth_m, 100)}cm")
        diff -= {"cell.width_m", "bed.depth_m"}
    if "bed.target_phi" in diff and scene.bed.target_phi is not None:
        words.append(f"phi{num(scene.bed.target_phi)}")
        diff.discard("bed.target_phi")
    if diff & {"glass.law", "glass.weight_fraction"}:
        g = scene.glass
        words.append(f"glass-{g.law}" + (num(g.weight_fraction) if glass_law(g.law).uses_weight_fraction else ""))
        diff -= {"glass.law", "glass.weight_fraction"}
    for path, word in _ONE_FIELD_WORDS:
        if path in diff:
            words.append(word(scene, num))
            diff.discard(path)
    if diff or not exact:
        words.append(scene.hash()[:8])
    return "_".join([scene.name, *words])


#: the file that marks a folder as holding a finished (or failed-midway) run
RUN_MARKER = "result.json"


def check_not_a_run(out, overwrite: bool) -> None:
    """Refuse (SceneError, exit 2) to write a run into a folder that holds one, unless overwrite."""
    out = Path(out)
    if not overwrite and (out / RUN_MARKER).exists():
        raise SceneError(f"{out} already holds a run ({RUN_MARKER}); pass --overwrite to replace it, or another --out")
