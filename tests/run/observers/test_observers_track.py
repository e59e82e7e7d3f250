"""The track recorder on synthetic states: one copy per sample, (samples, beads, 2)."""

import numpy as np
import pytest

from pymgran.engines.base import State
from pymgran.run.observers import TrackRecorder


def test_records_every_sample_as_a_copy():
    rec = TrackRecorder()
    p = np.array([[0.0, 0.1], [0.0, 0.2]], dtype=np.float32)
    for i in range(3):
        assert rec.observe(State(i * 1e-3, i, p, np.zeros_like(p))) is None
        p[:, 1] -= 0.01  # the engine reuses its buffer: the recorder must have copied
    assert rec.t.tolist() == [0.0, 1e-3, 2e-3]
    assert rec.pos.shape == (3, 2, 2) and rec.pos.dtype == np.float64
    assert rec.pos[:, 0, 1] == pytest.approx([0.1, 0.09, 0.08])
    assert rec.pos[2, 1, 1] == pytest.approx(0.18)


def test_empty_track_says_so():
    rec = TrackRecorder()
    assert rec.t.shape == (0,)
    with pytest.raises(RuntimeError, match="empty"):
        rec.pos
