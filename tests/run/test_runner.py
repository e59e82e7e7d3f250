"""The runner's loop on a fake engine: sampling clock, observer order and intervals,
which samples read the bed, stop reasons, and finish() after an error."""

import os
import signal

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


class SwallowingEngine(FakeEngine):
    """A signal comes during the step, inside code that drops every exception (as cffi drops
    one raised in a Chipmunk callback such as a per-bead rod's velocity_func)."""

    def __init__(self, sig, at_step):
        super().__init__()
        self.sig, self.at_step = sig, at_step

    def step(self, n=1):
        if self.steps == self.at_step:
            os.kill(os.getpid(), self.sig)
            try:
                for _ in range(100_000):  # a Python handler runs (and raises) in here
                    pass
            except BaseException:  # noqa: BLE001 - what cffi does
                pass
        super().step(n)


def _raise(signum, frame):
    raise KeyboardInterrupt


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_inside_a_step_that_drops_exceptions_still_stops_the_run(sig):
    handler = signal.default_int_handler if sig == signal.SIGINT else _raise
    old = signal.signal(sig, handler)
    try:
        eng, log = SwallowingEngine(sig, at_step=50), []
        obs = Log("a", log)
        with pytest.raises(KeyboardInterrupt):
            run(eng, [obs], t_max_s=1.0, sample_hz=1000.0)
        assert eng.steps == 60  # stopped after the step the signal came in: 50 + one sample of 10
        assert obs.finished is not None  # observers finish (what was asked to be written is kept)
        assert signal.getsignal(sig) is handler  # the handler is given back
    finally:
        signal.signal(sig, old)


def test_an_ignored_signal_stays_ignored_during_a_run():
    old = signal.signal(signal.SIGINT, signal.SIG_IGN)  # a sweep worker's Ctrl-C: the parent stops it
    try:
        eng = SwallowingEngine(signal.SIGINT, at_step=50)
        out = run(eng, [Log("a", [])], t_max_s=0.02, sample_hz=1000.0)
        assert out.reason == "t_max" and signal.getsignal(signal.SIGINT) is signal.SIG_IGN
    finally:
        signal.signal(signal.SIGINT, old)
