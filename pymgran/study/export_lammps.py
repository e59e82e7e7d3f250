"""A LAMMPS deck for a Scene: the reference engine's particles, contacts and step, as
``data.lammps`` (atom_style sphere, 2D) and ``in.lammps`` (pair_style granular), so that
the same scene runs on LAMMPS with MPI (``mpirun -np N lmp -in in.lammps``).

What is carried over exactly (engines/reference.py builds the particles; this module reads
them from a ReferenceEngine, so the deck starts where the reference run starts, at impact):
* every grain and intruder bead: position, velocity, spin, diameter and a density that gives
  its mass (LAMMPS: m = (4/3) pi r^3 rho, also in 2D);
* normal contacts F = max(0, (4/3) E* sqrt(R*) delta^1.5 + alpha v_n): ``hertz/material
  2E* alpha 0`` (with Poisson 0 LAMMPS takes E_eff = E / 2 for a pair and for a wall),
  ``damping velocity`` (a constant dashpot alpha) and ``limit_damping`` (the clamp);
* tangential contacts (reference.friction on): the incremental spring k_t = (2/7) dF_n/d delta
  = (4/7) E* a, a = sqrt(R* delta), with dashpot alpha, capped at mu F_n: ``mindlin/force
  (4/7)E* 1 mu``; off: ``linear_nohistory 0 0`` and no rotation (fix nve);
* the side walls and the floor (fix wall/gran, R* = r, per material), gravity, discs
  (I = m r^2 / 2: fix nve/sphere disc), a rigid rod as one body (fix rigid: I = sum m r_i^2 +
  (2/5) m R^2, as intruder.rigid_rod_moment), the time step.
* the glass's viscous part -beta v: beta = k m with k = beta / m one number per atom type
  (the bed grains' beta scales with their mass), so fix langevin at T = 0 (F = -m v / damp,
  no random force) carries it exactly; fix viscous's gamma is per type, not per mass.
What differs: engines' notes in deck_notes() (written into the script's header).
Refused: a flexible rod (its rim bonds and rotary springs have no stock atom_style sphere
counterpart).
"""

from __future__ import annotations

import ctypes
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..model.errors import SceneError

#: height of the box above the highest particle, in units of the drop height h0 + 2 diameters
BOX_HEADROOM = 1.5


def deck_notes(scene) -> list[str]:
    """The differences between the deck and the reference engine, one line each."""
    law = scene.glass.law
    notes = [
        "glass: only the viscous part -beta v is carried (fix langevin at T = 0); the static "
        "(Coulomb) part of the glass",
        f"  has no stock LAMMPS counterpart and is left out (glass.law = {law!r}: "
        + ("nothing is left out here)" if law == "none" else "this deck's bed and intruder are not held)"),
        "slip: LAMMPS caps the total tangential force (spring + dashpot) at mu F_n and rescales the "
        "spring; the reference",
        "  caps the spring first, then the total",
        "damping: the reference integrates -beta v exactly over each half step; LAMMPS adds it as a force (relative",
        "  difference ~ (k dt)^2 per step, k = beta / m)",
        "start: the settled bed's tangential springs are not carried (they start at zero); no far-bed "
        "freezing, no stop at rest",
    ]
    return notes


@dataclass(frozen=True)
class Deck:
    """What write_deck writes: the two files' text and the numbers they hold."""

    data: str
    script: str
    n_atoms: int
    n_types: int
    dt_s: float
    steps: int
    mass_kg: np.ndarray
    box: tuple


def _check(scene) -> None:
    if scene.intruder.kind == "flexible":
        raise SceneError(
            "intruder.kind 'flexible' cannot be exported to LAMMPS: its rim bonds and rotary "
            "springs have no stock atom_style sphere counterpart (rigid or jet only)"
        )


def _engine(scene, bed):
    """The ReferenceEngine of the scene (the deck's particles and constants), at a fixed
    step: LAMMPS runs one dt throughout, so the deck takes the stiffest pair's (the
    reference's step with reference.adaptive_dt off, or the given reference.dt_s)."""
    import dataclasses

    from ..engines.pour import get_bed
    from ..engines.reference import ReferenceEngine
    from ..physics.intruder import layout_intruder

    bed = get_bed(scene) if bed is None else bed
    scene = scene.replace(reference=dataclasses.replace(scene.reference, adaptive_dt=False))
    return ReferenceEngine(scene, bed, layout_intruder(scene, bed))


def _model(pm, friction: bool) -> str:
    """The pair granular / wall/gran model of one PairModel (see the module docstring)."""
    normal = f"hertz/material {2.0 * pm.E_star:.10g} {pm.alpha:.10g} 0.0 damping velocity"
    tangential = (
        f"tangential mindlin/force {4.0 / 7.0 * pm.E_star:.10g} 1.0 {pm.mu:.10g}"
        if friction
        else "tangential linear_nohistory 0.0 0.0"
    )
    return f"{normal} {tangential} limit_damping"


def build_deck(scene, bed=None) -> Deck:
    """The deck of a scene (its bed: ``bed``, or the one the reference engine starts from)."""
    _check(scene)
    scene = scene.replace(engine="reference")
    eng = _engine(scene, bed)
    p, nb = eng.particles, eng.bed_count
    n = len(p.radius)
    rigid = eng.kind == "rigid"
    k = eng.beta / eng.mass  # the glass's damping rate per particle, 1/s
    # types: 1 the bed grains, then one per damping rate among the intruder's beads
    rates, inverse = np.unique(np.round(k[nb:], 12), return_inverse=True)
    types = np.concatenate([np.ones(nb, int), 2 + inverse.reshape(-1)])
    n_types = 1 + len(rates)
    type_rate = np.concatenate([[k[0] if nb else 0.0], rates])  # rate of type t at [t - 1]
    rho = eng.mass / (4.0 / 3.0 * np.pi * p.radius**3)
    width = float(eng.width)
    top = float((p.pos[:, 1] + p.radius).max())
    y_hi = top + BOX_HEADROOM * (scene.drop.h0_m + 4 * float(p.radius.max()))
    z = float(p.radius.max())
    box = (0.0, width, 0.0, y_hi, -z, z)
    rows = "\n".join(
        f"{i + 1} {types[i]} {2 * p.radius[i]:.12g} {rho[i]:.12g} {p.pos[i, 0]:.12g} {p.pos[i, 1]:.12g} 0"
        for i in range(n)
    )
    vels = "\n".join(f"{i + 1} {p.vel[i, 0]:.12g} {p.vel[i, 1]:.12g} 0 0 0 {p.omega[i]:.12g}" for i in range(n))
    data = (
        f"pymgran scene {scene.name} ({scene.hash()}): {nb} bed grains, {n - nb} intruder beads; SI units\n\n"
        f"{n} atoms\n{n_types} atom types\n\n{box[0]:.12g} {box[1]:.12g} xlo xhi\n"
        f"{box[2]:.12g} {box[3]:.12g} ylo yhi\n"
        f"{box[4]:.12g} {box[5]:.12g} zlo zhi\n\nAtoms # sphere\n\n{rows}\n\nVelocities\n\n{vels}\n"
    )
    steps = max(1, int(round(scene.run.t_max_s / eng.dt)))
    script = _script(scene, eng, n_types, type_rate, rigid, steps)
    return Deck(data, script, n, n_types, float(eng.dt), steps, eng.mass.copy(), box)


def _script(scene, eng, n_types, type_rate, rigid, steps) -> str:
    pairs, friction, nb = eng.pairs, eng.friction, eng.bed_count
    intr = f"2*{n_types}" if n_types > 2 else "2"
    ii = pairs.get("intruder-intruder", pairs["intruder-wall"])
    lines = [
        f"# pymgran {scene.name} (scene {scene.hash()}) as a LAMMPS deck: the reference engine's "
        f"particles, contacts and dt",
        "# what differs from the reference engine:",
    ]
    lines += [f"#   {s}" for s in deck_notes(scene)]
    if "intruder-intruder" not in pairs:
        lines.append("# the intruder's beads never touch each other here (type pairs excluded)")
    lines += [
        "",
        "units si",
        "dimension 2",
        "atom_style sphere",
        "boundary f fm p",
        "comm_modify vel yes",
        "variable data index data.lammps",
        f"variable steps index {steps}",
        "read_data ${data}",
        "group bed type 1",
        f"group intruder type {intr.replace('*', ':')}",
        f"neighbor {eng.skin:.6g} bin",
        "neigh_modify delay 0 every 1 check yes",
    ]
    if rigid or "intruder-intruder" not in pairs:
        lines.append("neigh_modify exclude group intruder intruder")
    lines.append("pair_style granular")
    if nb:
        lines += [
            f"pair_coeff 1 1 {_model(pairs['eps-eps'], friction)}",
            f"pair_coeff 1 {intr} {_model(pairs['intruder-eps'], friction)}",
        ]
    else:
        lines.append(f"pair_coeff 1 {intr} {_model(pairs['intruder-wall'], friction)}   # no bed: unused")
    lines.append(f"pair_coeff {intr} {intr} {_model(ii, friction)}")
    for group, name in (("bed", "eps-wall"), ("intruder", "intruder-wall")):
        if name in pairs:
            m = _model(pairs[name], friction)
            lines += [
                f"fix wall_{group} {group} wall/gran granular {m} xplane 0.0 {eng.width:.12g}",
                f"fix floor_{group} {group} wall/gran granular {m} yplane 0.0 NULL",
            ]
    lines.append(f"fix gravity all gravity {eng.g:.10g} vector 0 -1 0")
    damped = [t + 1 for t in range(n_types) if type_rate[t] > 0 and (t > 0 or nb)]
    if damped:
        ref = type_rate[damped[0] - 1]
        scale = " ".join(f"scale {t} {ref / type_rate[t - 1]:.12g}" for t in damped[1:])
        lines += [
            f"group glass type {' '.join(map(str, damped))}",
            "# glass -beta v: F = -m v / (damp ratio_t), damp ratio_t = m / beta of each type",
            f"fix glass glass langevin 0.0 0.0 {1.0 / ref:.12g} 1 {scale}".rstrip(),
        ]
    move = "nve/sphere disc" if friction else "nve"
    if rigid:
        lines += [f"fix move bed {move}" if nb else "", "fix rod intruder rigid single"]
    else:
        lines.append(f"fix move all {move}")
    every = max(1, int(round(1.0 / (scene.run.sample_hz * eng.dt))))
    lines += [
        "fix plane all enforce2d",
        f"timestep {eng.dt:.12g}",
        f"dump track intruder custom {every} track.dump id type x y vx vy",
        "dump_modify track sort id",
        "thermo 1000",
        "run ${steps}",
        "",
    ]
    return "\n".join(line for line in lines if line != "") + "\n"


def write_deck(scene, out_dir, bed=None) -> tuple[Path, Path, Deck]:
    """Write DIR/data.lammps and DIR/in.lammps; returns their paths and the Deck."""
    deck = build_deck(scene, bed)
    out = Path(out_dir)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise SceneError(f"--out {out}: cannot create the folder ({exc.strerror or exc})") from None
    data, script = out / "data.lammps", out / "in.lammps"
    data.write_text(deck.data)
    script.write_text(deck.script)
    return data, script, deck


def load_lammps():
    """The ``lammps`` class of the LAMMPS Python package (pip install 'pymgran[lammps]'), with
    the MPI library of the ``mpich`` wheel loaded first (the wheel's library needs it on the
    loader's path, which a running process cannot change). ImportError if absent."""
    try:
        from importlib import metadata

        lib = next(f for f in metadata.files("mpich") or () if f.name == "libmpi.so.12")
        ctypes.CDLL(str(lib.locate()), mode=ctypes.RTLD_GLOBAL)
    except (metadata.PackageNotFoundError, StopIteration, OSError):
        pass  # an MPI of the system's, or the import below says what is missing
    from lammps import lammps

    return lammps


def run_deck(out_dir, steps: int, *, dump: bool = False) -> dict:
    """Run a written deck for ``steps`` steps in this process on one core (LAMMPS's Python
    module; cwd is out_dir while it runs). Returns id, type, x (n, 2), v (n, 2) of every
    atom sorted by id, and the wall time of the run command, s."""
    import os
    import time

    lammps = load_lammps()
    here = os.getcwd()
    os.chdir(out_dir)
    try:
        lmp = lammps(cmdargs=["-log", "none", "-screen", "none", "-var", "steps", "0"])
        try:
            lmp.file("in.lammps")
            if not dump:
                lmp.command("undump track")
            t0 = time.perf_counter()
            lmp.command(f"run {int(steps)}")
            wall = time.perf_counter() - t0
            ids = lmp.numpy.extract_atom("id").copy()
            order = np.argsort(ids)
            out = {
                "id": ids[order],
                "type": lmp.numpy.extract_atom("type")[order].copy(),
                "x": lmp.numpy.extract_atom("x")[order, :2].copy(),
                "v": lmp.numpy.extract_atom("v")[order, :2].copy(),
                "wall_s": wall,
            }
        finally:
            lmp.close()
    finally:
        os.chdir(here)
    return out
