"""The runner's loop on a fake engine: sampling clock, observer order and intervals,
which samples read the bed, stop reasons, and finish() after an error."""

import numpy as np
import pytest

from pymgran.engines.base import State
from pymgran.run.observers.base import Observer
from pymgran.run.runner import run, steps_per_sample


class FakeEngine:
    """Moves one bead down at 1 m/s; counts state reads with and without the bed."""

    name = "fake"
    bed_count = 3

    def __init__(self, dt=1e-4):
        self.dt, self.time, self.steps = dt, 0.0, 0
        self.reads = []  # bed flag of every state read

    def step(self, n=1):
        self.steps += n
        self.time = self.steps * self.dt

    def state(self, bed=False):
        self.reads.append(bed)
        p = np.array([[0.0, -self.time]])
        return State(
            self.time,
            self.steps,
            p,
            np.array([[0.0, -1.0]]),
            bed_pos=np.zeros((3, 2)) if bed else None,
            bed_vel=np.zeros((3, 2)) if bed else None,
        )


class Log(Observer):
    def __init__(self, name, log, interval=1, needs_bed=False, stop_at=None, fail_at=None):
        self.name, self.log, self.interval, self.needs_bed = name, log, interval, needs_bed
        self.stop_at, self.fail_at = stop_at, fail_at
        self.seen, self.started, self.finished = [], False, None

    def start(self, engine, scene, layout):
        self.started = True
        self.log.append((self.name, "start"))

    def observe(self, state):
        self.log.append((self.name, state.step))
        self.seen.append(state)
        if self.fail_at is not None and state.step >= self.fail_at:
            raise RuntimeError("boom")
        return "enough" if self.stop_at is not None and state.step >= self.stop_at else None

    def finish(self, state):
        self.finished = state


def test_steps_per_sample():
    assert steps_per_sample(1e-4, 1000.0) == 10
    assert steps_per_sample(2.5e-4, 1000.0) == 4
    assert steps_per_sample(1e-2, 1000.0) == 1  # never zero


def test_samples_until_t_max_in_order():
    eng, log = FakeEngine(), []
    a, b = Log("a", log), Log("b", log)
    out = run(eng, [a, b], t_max_s=0.005, sample_hz=1000.0)
    assert out.reason == "t_max" and out.steps == 50 and out.state.t == pytest.approx(0.005)
    assert [s.step for s in a.seen] == [0, 10, 20, 30, 40, 50]  # t = 0 once, then every 10 steps
    assert log[:2] == [("a", "start"), ("b", "start")]
    assert log[2:6] == [("a", 0), ("b", 0), ("a", 10), ("b", 10)]  # the given order at every sample
    assert a.finished is out.state and b.finished is out.state
    assert out.wall_time_s >= 0


def test_intervals_and_bed_reads():
    eng, log = FakeEngine(), []
    every = Log("every", log)
    bed = Log("bed", log, interval=3, needs_bed=True)
    run(eng, [every, bed], t_max_s=0.006, sample_hz=1000.0)
    assert [s.step for s in every.seen] == [0, 10, 20, 30, 40, 50, 60]
    assert [s.step for s in bed.seen] == [0, 30, 60]  # every third sample (and t = 0)
    assert all(s.bed_pos is not None for s in bed.seen)
    # the bed is read only at the samples where an observer that needs it is due
    assert eng.reads == [True, False, False, True, False, False, True]
    only_due = Log("sparse", [], interval=2)
    eng2 = FakeEngine()
    run(eng2, [only_due], t_max_s=0.004, sample_hz=1000.0)
    assert len(eng2.reads) == 3  # t = 0, sample 2, sample 4: no read when nobody is due


def test_first_reason_stops_the_run_after_every_due_observer_saw_the_sample():
    eng, log = FakeEngine(), []
    a, b = Log("a", log, stop_at=20), Log("b", log, stop_at=10)
    out = run(eng, [a, b], t_max_s=1.0, sample_hz=1000.0)
    assert out.reason == "enough" and out.steps == 10
    assert log[-2:] == [("a", 10), ("b", 10)]


def test_finish_is_called_when_an_observer_raises():
    eng, log = FakeEngine(), []
    a, bad = Log("a", log), Log("bad", log, fail_at=20)
    with pytest.raises(RuntimeError, match="boom"):
        run(eng, [a, bad], t_max_s=1.0, sample_hz=1000.0)
    assert a.finished is not None and a.finished.step == 20 and bad.finished is not None
