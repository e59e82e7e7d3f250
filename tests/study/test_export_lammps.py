"""pymgran export lammps: the written deck holds the scene's particles, masses, box and dt, and
(slow, with the lammps package) LAMMPS runs it along the reference engine's track."""

import math
import re

import numpy as np
import pytest

from pymgran.bed.bed import BedState
from pymgran.cli import main
from pymgran.model.errors import SceneError
from pymgran.model.scene import Bed, Cell, Drop, Glass, Intruder, ReferenceNumerics, Scene
from pymgran.physics.intruder import layout_intruder
from pymgran.physics.material_map import time_step
from pymgran.study.export_lammps import build_deck, run_deck, write_deck


def _scene(kind="jet", n=1, friction=True, width=0.06, depth=0.04, law="none"):
    intr = Intruder(kind="jet", rows=n) if kind == "jet" else Intruder(kind=kind, n=n)
    return Scene(
        cell=Cell(width_m=width),
        bed=Bed(depth_m=depth, seed=0),
        intruder=intr,
        drop=Drop(h0_m=0.05),
        glass=Glass(law=law),
        engine="reference",
        reference=ReferenceNumerics(friction=friction),
    ).with_glass_calibration("janssen")


def _row_bed(width=0.06, k=8, rows=3):
    """rows x k EPS grains on a square lattice on the floor, slightly polydisperse (masses ~ d^3)."""
    n = k * rows
    d = 4.7e-3 * (1 + 0.02 * np.linspace(-1, 1, n))
    x = 0.5 * width + (np.arange(n) % k - 0.5 * (k - 1)) * 5.2e-3
    y = 0.5 * 4.8e-3 + (np.arange(n) // k) * 5.2e-3
    mass = 1.69e-6 * (d / 4.7e-3) ** 3
    return BedState(np.column_stack([x, y]), 0.5 * d, mass, float((y + 0.5 * d).max()), 0.0, (0.0, width, 0.0))


def _atoms(data: str) -> np.ndarray:
    body = data.split("Atoms # sphere\n\n")[1].split("\n\nVelocities")[0]
    return np.array([[float(v) for v in line.split()] for line in body.splitlines()])


@pytest.mark.parametrize("kind, n", [("jet", 1), ("jet", 3), ("rigid", 3)])
def test_deck_holds_the_scenes_particles_masses_box_and_dt(kind, n):
    scene, bed = _scene(kind, n), _row_bed()
    deck = build_deck(scene, bed)
    layout = layout_intruder(scene, bed)
    a = _atoms(deck.data)
    assert deck.n_atoms == len(a) == len(bed) + n and f"{len(a)} atoms" in deck.data
    mass = a[:, 3] * 4.0 / 3.0 * math.pi * (0.5 * a[:, 2]) ** 3  # LAMMPS: m = (4/3) pi r^3 rho
    want = np.concatenate([bed.mass, layout.bead_mass])
    assert np.allclose(mass, want, rtol=1e-9)
    assert np.allclose(layout.bead_mass, 0.48e-3 if kind == "rigid" else 0.44e-3)
    assert np.all(a[: len(bed), 1] == 1) and np.all(a[len(bed) :, 1] == 2)
    x0, x1, y0, y1, _, _ = deck.box
    assert (x0, x1, y0) == (0.0, scene.cell.width_m, 0.0)
    assert f"xplane 0.0 {scene.cell.width_m:.12g}" in deck.script
    r = 0.5 * a[:, 2]
    assert np.all(a[:, 4] - r >= x0 - 1e-9) and np.all(a[:, 4] + r <= x1 + 1e-9) and np.all(a[:, 5] + r < y1)
    dt = time_step(scene, layout)[0]
    assert float(re.search(r"^timestep (\S+)$", deck.script, re.M).group(1)) == pytest.approx(dt, rel=1e-10)
    assert deck.steps == round(scene.run.t_max_s / dt)
    vel = deck.data.split("Velocities\n\n")[1].splitlines()[len(bed) :]
    assert np.allclose([float(v.split()[2]) for v in vel], layout.velocity[:, 1], rtol=1e-9)
    assert ("fix rod intruder rigid single" in deck.script) == (kind == "rigid")
    assert ("exclude group intruder intruder" in deck.script) == (kind == "rigid" or n == 1)


def test_glass_damping_per_type_is_beta_over_mass():
    """fix langevin at T = 0: F = -m v / (damp ratio_t); damp ratio_t must be m / beta of every atom."""
    scene, bed = _scene("jet", 2), _row_bed()
    deck = build_deck(scene, bed)
    line = re.search(r"^fix glass glass langevin 0\.0 0\.0 (\S+) 1(.*)$", deck.script, re.M)
    ratio = {1: 1.0, **{int(t): float(v) for t, v in re.findall(r"scale (\d+) (\S+)", line.group(2))}}
    eps, steel = scene.materials.eps, scene.materials.steel
    assert float(line.group(1)) * ratio[1] == pytest.approx(eps.mass_kg / eps.wall_damping_kg_s, rel=1e-9)
    assert float(line.group(1)) * ratio[2] == pytest.approx(steel.mass_kg / steel.wall_damping_kg_s, rel=1e-9)


def test_pair_moduli_are_twice_e_star():
    """hertz/material with Poisson 0 takes E_eff = E / 2 (pair and wall): the deck writes 2 E*."""
    from pymgran.physics.material_map import pair_models

    scene, bed = _scene("jet", 1), _row_bed()
    deck = build_deck(scene, bed)
    pairs = pair_models(scene, layout_intruder(scene, bed))
    e11 = float(re.search(r"^pair_coeff 1 1 hertz/material (\S+) (\S+) 0\.0", deck.script, re.M).group(1))
    alpha11 = float(re.search(r"^pair_coeff 1 1 hertz/material \S+ (\S+)", deck.script, re.M).group(1))
    ew = float(
        re.search(r"^fix floor_intruder intruder wall/gran granular hertz/material (\S+)", deck.script, re.M).group(1)
    )
    assert e11 == pytest.approx(2 * pairs["eps-eps"].E_star, rel=1e-9)
    assert alpha11 == pytest.approx(pairs["eps-eps"].alpha, rel=1e-9)
    assert ew == pytest.approx(2 * pairs["intruder-wall"].E_star, rel=1e-9)


def test_flexible_rod_is_refused():
    with pytest.raises(SceneError, match="flexible"):
        build_deck(_scene("flexible", 3), _row_bed())


def test_cli_export_writes_the_two_files(tmp_path, capsys):
    bed = tmp_path / "bed.npz"
    from pymgran.bed.bed import save_bed

    save_bed(bed, _row_bed())
    out = tmp_path / "deck"
    assert (
        main(
            [
                "export",
                "lammps",
                "--out",
                str(out),
                "--bed",
                str(bed),
                "--h0",
                "0.05",
                "--intruder",
                "jet",
                "--n",
                "1",
                "--glass",
                "none",
            ]
        )
        == 0
    )
    assert (out / "data.lammps").is_file() and (out / "in.lammps").is_file()
    assert "25 atoms" in (out / "data.lammps").read_text() and "lammps deck: 25 atoms" in capsys.readouterr().out


@pytest.mark.parametrize(
    "argv, name",
    [
        (["export", "lammps", "--out", "X", "--intruder", "flexible"], "flexible"),
        (["export", "lammps", "--out", "X", "--engine", "pymunk"], "--engine"),
        (["export", "lammps", "--out", "X", "--h0=-1"], "drop.h0_m"),
        (["export", "lammps"], "--out"),
        (["export"], "target"),
    ],
)
def test_export_bad_input_is_one_line_exit_2(argv, name, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(SystemExit) as ex:
        raise SystemExit(main(argv))
    assert ex.value.code == 2
    err = capsys.readouterr().err
    assert name in err and err.count("\n") == 1 and "Traceback" not in err
    assert not (tmp_path / "X").exists()


WINDOW_S = 5e-3


@pytest.mark.slow
@pytest.mark.parametrize("friction", [False, True])
def test_lammps_runs_the_bead_along_the_reference_track(friction, tmp_path):
    """A steel bead dropped on a 0.06 x 0.04 m bed, glass 'none' (viscous only), 5 ms from impact.

    Tolerances, from what differs (export_lammps.deck_notes):
    * frictionless: the same Hertz + dashpot law and step; LAMMPS applies -beta v as an explicit
      force where the reference integrates it exactly, a relative error ~ k dt in each grain's drag
      (k = beta / m, largest on EPS: k dt ~ 1e-3). Allowed: 2 k_max dt of the bead's change of
      velocity and of its displacement over the window.
    * friction on: the slip rule differs (LAMMPS caps spring + dashpot together), only on
      contacts entering or leaving sliding; their tangential impulse is at most mu (0.39 for
      steel-EPS) of the normal impulse. Allowed: a quarter of that budget, 0.1 of the change of
      velocity, and 0.01 of the displacement (the position integrates the velocity difference,
      which grows from 0 over the window)."""
    pytest.importorskip("lammps", reason="the LAMMPS Python package is not installed (pip install 'pymgran[lammps]')")
    from pymgran.study.export_lammps import _engine

    scene = _scene("jet", 1, friction=friction)
    _, _, deck = write_deck(scene, tmp_path)
    steps = int(round(WINDOW_S / deck.dt_s))
    eng = _engine(scene.replace(engine="reference"), None)
    s0 = eng.state()
    eng.step(steps)
    s1 = eng.state()
    out = run_deck(tmp_path, steps)
    nb = eng.bed_count
    assert len(out["x"]) == nb + 1  # no atom lost
    dx_ref = float(np.abs(s1.intruder_pos - s0.intruder_pos).max())
    dv_ref = float(np.abs(s1.intruder_vel - s0.intruder_vel).max())
    assert dx_ref > 2e-3 and dv_ref > 0.05  # the bead went into the bed and was slowed
    if friction:
        tol_x, tol_v = 0.01 * dx_ref, 0.1 * dv_ref
    else:
        k_max = float((eng.beta / eng.mass).max())
        tol_x, tol_v = 2 * k_max * deck.dt_s * dx_ref, 2 * k_max * deck.dt_s * dv_ref
    assert np.abs(out["x"][nb] - s1.intruder_pos[0]).max() < tol_x
    assert np.abs(out["v"][nb] - s1.intruder_vel[0]).max() < tol_v
