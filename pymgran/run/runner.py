"""The one loop that advances an engine and feeds the observers.

Order of work, for each sample of the scene's sample clock (sample_hz):
  1. the engine takes ``steps_per_sample`` fixed steps of dt (no Python work per
     step beyond the engine's own);
  2. the observers due at this sample are collected; if any needs the bed, the
     state is read with the bed, otherwise the intruder alone, in one batch call;
  3. every due observer sees that same state, in the order given (put the
     stability guard first, so that nothing records an exploded state);
  4. the run stops when an observer returns a reason, or when t reaches t_max.
The initial state (t = 0) is sampled once before the first step.
Ctrl-C (and a SIGTERM that a handler turns into KeyboardInterrupt) is taken between the
engine's steps (_signals_between_steps), so that it stops the run wherever it lands.
"""

from __future__ import annotations

import contextlib
import signal
import threading
import time
from dataclasses import dataclass


@dataclass
class RunOutcome:
    reason: str  # "rest" or another observer's reason, or "t_max"
    state: object  # the last State
    steps: int
    wall_time_s: float


def steps_per_sample(dt: float, sample_hz: float) -> int:
    return max(1, int(round(1.0 / (sample_hz * dt))))


@contextlib.contextmanager
def _signals_between_steps():
    """Hold SIGINT and SIGTERM while the engine steps and deliver them to their handlers
    between steps (the yielded check()). A Python handler's exception raised inside a cffi
    callback of Chipmunk's step (a per-bead rigid rod's velocity_func) is printed and dropped
    by cffi, and the run would go on. Only Python handlers are held: an ignored or default
    signal (a sweep worker's Ctrl-C, its SIGTERM) keeps its disposition. Main thread only."""
    pending: list = []
    held = {}
    if threading.current_thread() is threading.main_thread():
        for sig in (signal.SIGINT, signal.SIGTERM):
            handler = signal.getsignal(sig)
            if callable(handler):
                held[sig] = handler
                signal.signal(sig, lambda signum, frame: pending.append((signum, frame)))

    def check():
        if pending:
            signum, frame = pending[0]
            pending.clear()
            held[signum](signum, frame)

    try:
        yield check
    finally:
        for sig, handler in held.items():
            signal.signal(sig, handler)
        check()  # one that came during the last step


def run(engine, observers, *, t_max_s: float, sample_hz: float, scene=None, layout=None) -> RunOutcome:
    n = steps_per_sample(engine.dt, sample_hz)
    wall0 = time.perf_counter()
    reason = None
    k = 0
    state = engine.state(bed=any(o.needs_bed for o in observers))
    for o in observers:
        o.start(engine, scene, layout)
    for o in observers:
        o.observe(state)
    try:
        with _signals_between_steps() as between_steps:
            while reason is None:
                if engine.time >= t_max_s - 0.5 * engine.dt:
                    reason = "t_max"
                    break
                engine.step(n)
                between_steps()
                k += 1
                due = [o for o in observers if k % o.interval == 0]
                if not due:
                    continue
                state = engine.state(bed=any(o.needs_bed for o in due))
                for o in due:
                    r = o.observe(state)
                    if r is not None and reason is None:
                        reason = r
    finally:
        for o in observers:
            o.finish(state)
    return RunOutcome(reason, state, engine.steps, time.perf_counter() - wall0)
