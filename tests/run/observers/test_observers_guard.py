"""The run guard: pure checks, and injected faults on both engines.

Each fault (a NaN put into the engine's state, a huge dt, a grain pushed out of
the cell, a burst of energy) must stop the run with a StabilityError that names
the step, the time, the particle and what broke and suggests a dt, and must leave
the last good state (npz) and the partial track on disk; the CLI prints one line
and exits with code 3.
"""

import contextlib
import io
import json
import math
import re

import numpy as np
import pytest
from conftest import small_scene

from pymgran.engines.base import State
from pymgran.model.errors import SceneError, StabilityError
from pymgran.model.scene import Cell, Drop, Glass, ReferenceNumerics, RunControl, Scene
from pymgran.physics import energy
from pymgran.run.observers.base import Observer
from pymgran.run.observers.guard import (
    OVERLAP_LIMIT,
    StabilityGuard,
    chain_drift,
    pair_overlap,
    self_overlap,
    suggest_dt,
    wall_overlap,
)
from pymgran.run.simulate import simulate

MESSAGE = re.compile(
    r"unstable at step (\d+) \(t = ([0-9.e+-]+) s, (\w+) engine\): (intruder bead|bed grain) (\d+) "
    r".*; try a time step of ([0-9.e+-]+) s or less"
)


# -- pure checks ---------------------------------------------------------------------
def test_pair_overlap_finds_the_deepest_pair():
    a = np.array([[0.0, 0.0], [1.0, 0.0]])
    b = np.array([[0.0, 1.5], [1.0, 1.2], [5.0, 5.0]])
    f, i, j = pair_overlap(a, 1.0, b, 0.5)
    assert (i, j) == (1, 1) and f == pytest.approx((1.5 - 1.2) / 0.5)
    assert pair_overlap(a, 0.1, b, 0.1) == (0.0, -1, -1)
    assert pair_overlap(a, 1.0, np.zeros((0, 2)), 0.5) == (0.0, -1, -1)


def test_self_overlap_wall_overlap_and_chain_drift():
    pos = np.array([[0.0, 0.0], [1.5, 0.0], [10.0, 0.0]])
    f, i, j = self_overlap(pos, 1.0)
    assert {i, j} == {0, 1} and f == pytest.approx(0.5)
    ov = wall_overlap(np.array([[0.5, 5.0], [5.0, 5.0], [9.0, 0.2]]), 1.0, (0.0, 10.0, 0.0))
    assert ov == pytest.approx([0.5, 0.0, 0.8])
    # straight chain of unit diameter, the second joint opened by 0.1
    f, k = chain_drift(np.array([[0.0, 0.0], [0.0, 1.0], [0.0, 2.1]]), np.zeros(3), 0.5)
    assert k == 1 and f == pytest.approx(0.1)
    # a joint bent by 60 deg about its intact pivot: centres 2 R cos(30 deg) apart, no drift
    th = math.radians(60.0)
    tail = np.array([0.0, 0.5]) + 0.5 * np.array([-math.sin(th), math.cos(th)])
    f, k = chain_drift(np.array([[0.0, 0.0], tail]), np.array([0.0, th]), 0.5)
    assert f == pytest.approx(0.0, abs=1e-12)
    assert np.linalg.norm(tail) == pytest.approx(math.cos(th / 2))


def test_suggest_dt_is_a_round_quarter():
    assert suggest_dt(2.5e-4) == pytest.approx(6.2e-5)
    assert suggest_dt(0.01) == pytest.approx(2.5e-3)


# -- the guard on synthetic states (no engine) ----------------------------------------------
class _Eng:
    name, dt, bed_count = "fake", 1e-4, 2


class _Lay:
    radius = np.full(1, 2e-3)
    bead_mass = np.full(1, 1e-3)


def _guard_with(state0):
    from pymgran.bed.bed import BedState

    scene = Scene(cell=Cell(width_m=0.1))
    bed = BedState(state0.bed_pos, np.full(2, scene_eps_radius()), np.full(2, 1.7e-6), 0.02, 0.8, (0.0, 0.1, 0.0))
    g = StabilityGuard(scene, bed, bed_interval=1)
    g.start(_Eng(), scene, _Lay())
    g.observe(state0)
    return g


def _state(step, ip, iv, bp=((0.02, 0.01), (0.08, 0.01)), bv=((0, 0), (0, 0))):
    return State(step * 1e-4, step, np.array(ip, float), np.array(iv, float), np.array(bp, float), np.array(bv, float))


def test_guard_energy_growth_names_the_fastest_body():
    g = _guard_with(_state(0, [[0.05, 0.05]], [[0.0, -1.0]]))
    g.observe(_state(1, [[0.05, 0.05]], [[0.0, -1.0]]))  # unchanged: fine
    with pytest.raises(StabilityError, match=r"bed grain 1 is the fastest body .* mechanical energy rose") as ei:
        g.observe(_state(2, [[0.05, 0.05]], [[0.0, -1.0]], bv=((0, 0), (0, 30.0))))
    assert ei.value.failure["step"] == 2 and ei.value.last_good.step == 1


def test_guard_failure_in_the_initial_state_is_bad_input():
    scene = Scene(cell=Cell(width_m=0.1))
    g = StabilityGuard(scene)
    g.start(_Eng(), scene, _Lay())
    with pytest.raises(SceneError, match="initial state is invalid: bed grain 0 left the cell"):
        g.observe(_state(0, [[0.05, 0.05]], [[0, 0]], bp=((-0.5, 0.01), (0.08, 0.01))))


def test_guard_overlap_limit():
    g = _guard_with(_state(0, [[0.05, 0.05]], [[0.0, 0.0]]))
    r = 2e-3 + scene_eps_radius()
    ok = (0.05, 0.05 - r * (1 - 0.9 * OVERLAP_LIMIT * 2e-3 / r))  # just under the limit
    g.observe(_state(1, [[0.05, 0.05]], [[0, 0]], bp=(ok, (0.08, 0.01))))
    with pytest.raises(StabilityError, match=r"intruder bead 0 overlaps bed grain 0 by \d+% .*tunnelling"):
        g.observe(_state(2, [[0.05, 0.05]], [[0, 0]], bp=((0.05, 0.0505), (0.08, 0.01))))


def scene_eps_radius():
    return Scene().materials.eps.radius_m


# -- injected faults in real runs ----------------------------------------------------------
class Inject(Observer):
    """At the first sample at or after t_s, does something to the engine's state."""

    def __init__(self, t_s, action):
        self.t_s, self.action, self.done_at = t_s, action, None

    def start(self, engine, scene, layout):
        self.engine = engine

    def observe(self, state):
        if self.done_at is None and state.t >= self.t_s:
            self.action(self.engine)
            self.done_at = state.t
        return None


def set_bed(engine, i, pos=None, vel=None):
    """Engine-specific writes (tests only): pymunk bodies, or the reference's arrays."""
    if engine.name == "pymunk":
        b = engine.bed_bodies[i]
        if pos is not None:
            b.position = tuple(pos)
        if vel is not None:
            b.velocity = tuple(vel)
    else:
        if pos is not None:
            engine.particles.pos[i] = pos
        if vel is not None:
            engine.particles.vel[i] = vel


def set_intruder_velocity(engine, vel):
    if engine.name == "pymunk":
        bed = set(engine.bed_bodies)
        for b in [b for b in engine.space.bodies if b not in bed]:
            b.velocity = tuple(vel)
    else:
        engine.particles.vel[engine.bed_count :] = vel


def quick_scene(engine="pymunk", t_max=0.1, **kw):
    """A bead on a small bed under the viscous glass: it keeps an injected NaN or kick on its
    body until the next sample (under the Janssen glass a NaN spreads through the contact
    loads, and the guard names whichever body it reads first)."""
    sc = small_scene("jet", n=1, h0=0.05, **kw)
    run = RunControl(t_max_s=t_max, stop_at_rest=False)
    sc = sc.replace(engine=engine, run=run, glass=Glass(law="none")).with_glass_calibration(Glass.law)
    if engine == "reference":
        sc = sc.replace(reference=ReferenceNumerics(dt_s=4e-6))  # 4x the default: still stable, 4x faster
    return sc


def check_failure(exc, out, particle, t_inject=None):
    msg = str(exc)
    assert "\n" not in msg
    m = MESSAGE.search(msg)
    assert m, msg
    step, t = int(m.group(1)), float(m.group(2))
    assert f"{m.group(4)} {m.group(5)}" == particle
    assert step > 0 and t > 0 and float(m.group(6)) > 0
    if t_inject is not None:
        assert t >= t_inject
    assert "last_good_state.npz" in msg and "track.csv" in msg
    with np.load(out / "last_good_state.npz") as z:
        assert float(z["t"]) < t and int(z["step"]) < step
        assert np.all(np.isfinite(z["intruder_pos"])) and np.all(np.isfinite(z["bed_pos"]))
        assert str(z["fail_particle"]) == particle
    lines = (out / "track.csv").read_text().splitlines()
    assert len(lines) >= 2
    assert float(lines[-1].split(",")[0]) < t
    assert not (out / "result.json").exists()
    return step, t


@pytest.mark.parametrize("engine", ["pymunk", "reference"])
def test_nan_in_a_bed_grain_stops_the_run(engine, tmp_path):
    sc = quick_scene(engine, t_max=0.1 if engine == "pymunk" else 0.03)
    inj = Inject(0.012, lambda e: set_bed(e, 7, vel=(math.nan, 0.0)))
    with pytest.raises(StabilityError, match="bed grain 7 has a NaN or infinite") as ei:
        simulate(sc, tmp_path, observers=[inj], progress=False)
    check_failure(ei.value, tmp_path, "bed grain 7", inj.done_at)
    assert ei.value.failure["engine"] == engine


def test_nan_in_the_intruder_is_caught_at_the_next_sample(tmp_path):
    inj = Inject(0.02, lambda e: set_intruder_velocity(e, (0.0, math.nan)))
    with pytest.raises(StabilityError, match="intruder bead 0 has a NaN") as ei:
        simulate(quick_scene(), tmp_path, observers=[inj], progress=False)
    step, t = check_failure(ei.value, tmp_path, "intruder bead 0", inj.done_at)
    assert t == pytest.approx(inj.done_at + 1e-3)


def pull_magnet(engine, k, dx):
    """Move magnet k of a flexible rod sideways by dx (m), past what its joints allow."""
    bed = set(engine.bed_bodies)
    b = [b for b in engine.space.bodies if b not in bed][k]
    b.position = (b.position.x + dx, b.position.y)


def test_joint_drift_of_a_flexible_rod_stops_the_run(tmp_path):
    # pymunk only: the reference's bonds are stiff springs that pull a displaced
    # magnet back within a sample, so there an injected drift heals before it is seen
    # (the check itself is engine-neutral: it reads only the State)
    sc = small_scene("flexible", n=5, h0=0.05).replace(run=RunControl(t_max_s=0.05, stop_at_rest=False))
    d = sc.materials.magnet.diameter_m
    inj = Inject(0.01, lambda e: pull_magnet(e, 2, 0.8 * d))
    with pytest.raises(
        StabilityError,
        match=r"flexible-rod joint [12] \(beads \d and \d\) has drifted: its pivot's two "
        r"anchors \d+\.\d% of a bead diameter apart \(limit 10%\)",
    ) as ei:
        simulate(sc, tmp_path, observers=[inj], progress=False)
    assert ei.value.failure["t_s"] == pytest.approx(inj.done_at, abs=1.5e-3)
    assert (tmp_path / "last_good_state.npz").exists() and (tmp_path / "track.csv").exists()


@pytest.mark.slow
def test_a_sound_flexible_rod_run_does_not_trip_the_drift_check():
    sc = small_scene("flexible", n=5, h0=0.05)
    res = simulate(sc, None, progress=False)
    assert res["at_rest"] and 0 < res["max_joint_drift"] < 0.05


@pytest.mark.parametrize("engine", ["pymunk", "reference"])
def test_grain_pushed_out_of_the_cell(engine, tmp_path):
    sc = quick_scene(engine, t_max=0.1 if engine == "pymunk" else 0.03)
    # above the open top of the cell (through a side wall, the reference's Hertz wall
    # would throw it back at once: the guard then reports the energy that made)
    inj = Inject(0.01, lambda e: set_bed(e, 3, pos=(0.04, 1.5), vel=(0.0, 0.0)))
    with pytest.raises(StabilityError, match="bed grain 3 left the cell") as ei:
        simulate(sc, tmp_path, observers=[inj], progress=False)
    check_failure(ei.value, tmp_path, "bed grain 3", inj.done_at)


def test_energy_burst_is_energy_growth(tmp_path):
    # the bead kicked upwards at 5 m/s: energy from nowhere (a kicked EPS grain would not
    # do: its wall damping, beta / m ~ 600 /s, takes the energy out within a few ms)
    inj = Inject(0.0305, lambda e: set_intruder_velocity(e, (0.0, 5.0)))
    with pytest.raises(
        StabilityError,
        match=r"intruder bead 0 is the fastest .* mechanical energy rose .* "
        r"making energy",
    ) as ei:
        simulate(quick_scene(), tmp_path, observers=[inj], progress=False)
    check_failure(ei.value, tmp_path, "intruder bead 0", inj.done_at)


def huge_dt_scene(engine):
    from pymgran.model.scene import Bed, Intruder

    sc = Scene(
        cell=Cell(width_m=0.08, height_m=2.2),
        bed=Bed(depth_m=0.06),
        intruder=Intruder(kind="jet", rows=1),
        drop=Drop(h0_m=2.0),
        engine=engine,
        run=RunControl(t_max_s=0.2, stop_at_rest=False),
    )
    if engine == "pymunk":
        return sc.replace(pymunk=sc.pymunk.__class__(dt_s=0.01))
    return sc.replace(reference=ReferenceNumerics(dt_s=5e-5))


@pytest.mark.parametrize("engine", ["pymunk", "reference"])
def test_huge_dt_stops_the_run(engine, tmp_path):
    with pytest.warns(RuntimeWarning) if engine == "reference" else contextlib.nullcontext():
        with pytest.raises(StabilityError) as ei:
            simulate(huge_dt_scene(engine), tmp_path, progress=False)
    msg = str(ei.value)
    assert re.search(r"left the cell|into a wall|overlaps|NaN|energy", msg), msg
    m = MESSAGE.search(msg)
    assert m and float(m.group(6)) < (0.01 if engine == "pymunk" else 5e-5)
    assert (tmp_path / "last_good_state.npz").exists() and (tmp_path / "track.csv").exists()
    assert json.loads((tmp_path / "scene.json").read_text())["engine"] == engine


def test_cli_prints_one_line_and_exits_3(tmp_path):
    from pymgran.cli import main

    scene_file = tmp_path / "scene.json"
    scene_file.write_text(huge_dt_scene("pymunk").to_json())
    out = tmp_path / "run"
    err, std = io.StringIO(), io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(std):
        rc = main(["run", "--scene", str(scene_file), "--out", str(out)])
    assert rc == 3
    lines = err.getvalue().strip().splitlines()
    assert len(lines) == 1, err.getvalue()
    assert lines[0].startswith("pymgran: StabilityError: unstable at step ")
    assert "Traceback" not in err.getvalue()
    assert (out / "last_good_state.npz").exists() and (out / "track.csv").exists()


def test_guard_is_quiet_on_a_normal_run():
    sc = small_scene("rigid", n=5).replace(run=RunControl(t_max_s=0.3, stop_at_rest=False))
    res = simulate(sc, progress=False)
    assert res["stop_reason"] == "t_max"


def test_energy_counts_what_it_says():
    st = State(0.0, 0, np.array([[0.0, 1.0]]), np.array([[3.0, 4.0]]), np.array([[0.0, 2.0]]), np.array([[0.0, 0.0]]))
    e = energy.mechanical(st, np.array([2.0]), np.array([1.0]), 10.0)
    assert e["kinetic"] == pytest.approx(25.0) and e["potential"] == pytest.approx(40.0)
    assert e["intruder_kinetic"] == pytest.approx(25.0)
    assert energy.default_tolerance(100.0, 3.0, 10.0, 0.05, 0.01) == pytest.approx(5.3)
