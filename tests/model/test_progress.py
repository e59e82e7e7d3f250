"""Progress: towards rest, not towards t_max; status lines in a log; quiet when asked."""

import pytest
from conftest import small_scene

from pymgran.model import progress as progress_mod
from pymgran.run.observers.progress import ProgressObserver, rest_progress
from pymgran.run.simulate import simulate


def test_rest_progress_is_log_speed_from_peak_to_rest():
    assert rest_progress(1.7, 1.7, 1e-4) == 0.0
    assert rest_progress(1e-4, 1.7, 1e-4) == 1.0 and rest_progress(0.0, 1.7, 1e-4) == 1.0
    assert rest_progress(1.7e-2, 1.7, 1.7e-4) == pytest.approx(0.5)  # half way in log speed
    assert rest_progress(0.5, 0.0, 1e-4) == 0.0  # nothing moved yet


def test_progress_reaches_rest_long_before_t_max_and_logs_lines(monkeypatch, capsys):
    """A run that stops at rest: the progress reaches 100 % when it stops (a bar over
    t_max would stand at t / t_max); stderr is not a terminal here, so status lines
    are written (one per observation with the interval set to 0)."""
    monkeypatch.delenv("PYMGRAN_NO_PROGRESS", raising=False)
    monkeypatch.setattr(progress_mod, "LOG_EVERY_S", 0.0)
    seen = []

    class Spy(ProgressObserver):
        def finish(self, state):
            super().finish(state)
            seen.append((self.fraction, state.t))

    monkeypatch.setattr("pymgran.run.simulate.ProgressObserver", Spy)
    scene = small_scene(n=1, h0=0.05)
    res = simulate(scene, progress=True)
    assert res["stop_reason"] == "rest"
    fraction, t_end = seen[0]
    assert fraction == 1.0 and t_end / scene.run.t_max_s < 0.6
    lines = [ln for ln in capsys.readouterr().err.splitlines() if ln.startswith(scene.name + ": t ")]
    assert len(lines) >= 5
    for word in (" steps", "depth ", " cm", "speed ", "% to rest", " s wall"):
        assert word in lines[-1]


def test_no_lines_with_pymgran_no_progress(monkeypatch, capsys):
    monkeypatch.setenv("PYMGRAN_NO_PROGRESS", "1")
    monkeypatch.setattr(progress_mod, "LOG_EVERY_S", 0.0)
    simulate(small_scene(n=1, h0=0.05).replace(run=small_scene().run.__class__(t_max_s=0.05)), progress=True)
    assert capsys.readouterr().err == ""
