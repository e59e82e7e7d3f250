"""Records the intruder's bead positions at every sample (the track)."""

from __future__ import annotations

import numpy as np

from .base import Observer


class TrackRecorder(Observer):
    def __init__(self):
        self._t: list[float] = []
        self._pos: list[np.ndarray] = []

    def observe(self, state):
        self._t.append(state.t)
        self._pos.append(state.intruder_pos.astype(np.float64, copy=True))
        return None

    @property
    def t(self) -> np.ndarray:
        return np.asarray(self._t)

    @property
    def pos(self) -> np.ndarray:
        """(samples, beads, 2) m."""
        if not self._pos:
            raise RuntimeError("the track is empty: nothing was recorded yet")
        return np.stack(self._pos)
