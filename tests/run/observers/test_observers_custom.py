"""The observer protocol as the extension point: an observer of one's own, passed through
simulate(observers=[...]), sees every sample (its interval's share of them, t = 0 first),
leaves the run as it was, and stops it with its own reason; only the bed freezer says it
changes the engine; docs/python_api.md's observer example runs as written."""

import os
import re
import sys
from pathlib import Path

import numpy as np
import pytest

from pymgran.model.scene import RunControl
from pymgran.run import observers
from pymgran.run.observers import Observer
from pymgran.run.observers.ledger import EnergyLedger
from pymgran.run.simulate import simulate

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.dirname(__file__))))
from conftest import small_scene  # noqa: E402

DOC = Path(__file__).resolve().parents[3] / "docs" / "python_api.md"


class Watch(Observer):
    """Logs its calls and every state it is shown."""

    def __init__(self, interval=1):
        self.interval = interval
        self.calls, self.t, self.pos, self.last = [], [], [], None

    def start(self, engine, scene, layout):
        self.calls.append("start")

    def observe(self, state):
        self.calls.append("observe")
        self.t.append(state.t)
        self.pos.append(np.array(state.intruder_pos, dtype=float))

    def finish(self, state):
        self.calls.append("finish")
        self.last = state


class StopAfter(Observer):
    """Asks to stop at every sample after the first k + 1 (t = 0 counted)."""

    def __init__(self, k):
        self.k, self.seen = k, 0

    def observe(self, state):
        self.seen += 1
        return "enough samples" if self.seen > self.k else None


def scene(t_max_s=0.03):
    return small_scene("rigid", n=3).replace(run=RunControl(t_max_s=t_max_s))


def test_a_watching_observer_sees_every_sample_and_changes_nothing(tmp_path):
    every, third = Watch(), Watch(interval=3)
    res = simulate(scene(), tmp_path / "with", progress=False, observers=[every, third])
    track = np.load(tmp_path / "with" / "track.npz")
    n = len(track["t"])
    assert res["stop_reason"] == "t_max" and n == 31  # t = 0, then every 1 ms to 30 ms
    assert every.calls == ["start"] + ["observe"] * n + ["finish"]
    assert np.array_equal(every.t, track["t"])
    assert np.array_equal(np.stack(every.pos), track["pos"])
    assert third.t == every.t[::3]  # t = 0, then every third sample
    assert every.last.t == pytest.approx(res["stop_time_s"]) and third.last is every.last
    simulate(scene(), tmp_path / "without", progress=False)
    assert np.array_equal(np.load(tmp_path / "without" / "track.npz")["pos"], track["pos"])


@pytest.mark.parametrize("k, samples", [(0, 2), (4, 5)])
def test_an_observer_stops_the_run_with_its_reason(tmp_path, k, samples):
    """A reason at t = 0 is ignored (k = 0: the run stops at the next sample)."""
    sc = scene(t_max_s=0.2)
    stop, after = StopAfter(k), Watch()
    res = simulate(sc, tmp_path, progress=False, observers=[stop, after])
    t = np.load(tmp_path / "track.npz")["t"]
    assert res["stop_reason"] == "enough samples" and not res["at_rest"]
    assert len(t) == samples and stop.seen == samples
    assert res["stop_time_s"] == pytest.approx((samples - 1) / sc.run.sample_hz)
    assert after.t == list(t)  # the sample that stops the run is seen by all


def test_only_the_bed_freezer_changes_the_engine():
    assert Observer.changes_engine is False
    flags = {name: getattr(observers, name).changes_engine for name in observers.__all__}
    assert flags == {**{name: False for name in observers.__all__}, "BedFreezer": True}
    assert EnergyLedger.changes_engine is False


def test_the_documented_observer_example_runs(capsys):
    code = re.findall(r"```python\n(.*?)```", DOC.read_text(), re.S)[1]
    assert "observers=[" in code and "class " in code
    exec(compile(code, str(DOC), "exec"), {})
    out = capsys.readouterr().out.strip()
    assert re.fullmatch(r"tip 1 cm down at t = 0\.\d{3} s, \d+ samples seen", out), out
