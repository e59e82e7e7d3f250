"""Stop-at-rest, judged by displacement over a time window.

After the impact the bed keeps ringing and a stopped bead jiggles at a few mm/s
for a long time, so a speed threshold fires late or never. Here the intruder is
at rest when, over the last ``window_s``, no bead of it has strayed more than
``displacement_m`` from where it is now: its mean speed over the window is below
displacement_m / window_s (m/s).

What it measured is kept whether or not the run ends at rest:
``displacement_max_m`` = max over the window's samples and the beads of
|x_bead(t_i) - x_bead(t_now)| (m) at the last full window, and ``speed_m_s`` =
displacement_max_m / window_s (a bead creeping at v reports v).
"""

from __future__ import annotations

import numpy as np

from .base import Observer


class RestDetector(Observer):
    def __init__(self, window_s: float, displacement_m: float, sample_dt_s: float, stop: bool = True):
        """stop: return "rest" when at rest (False: only measure)."""
        self.window = max(2, int(round(window_s / sample_dt_s)) + 1)
        self.window_s = (self.window - 1) * sample_dt_s  # the time the window's samples span
        self.displacement_m = displacement_m
        self.stop = stop
        self.rest_time_s: float | None = None
        #: the largest bead displacement over the last full window, m (None: no full window yet)
        self.displacement_max_m: float | None = None
        self._ring = None
        self._times = np.zeros(self.window)
        self._count = 0

    @property
    def speed_m_s(self) -> float | None:
        """displacement_max_m / window_s, m/s (None: no full window yet)."""
        return None if self.displacement_max_m is None else self.displacement_max_m / self.window_s

    def quiet_time_s(self) -> float:
        """How long, up to the window, no bead of the intruder has been farther than
        displacement_m from where it is at the last sample, s (the window: at rest)."""
        n = min(self._count, self.window)
        if n < 2:
            return 0.0
        last = (self._count - 1) % self.window
        order = [(last - j) % self.window for j in range(n)]  # newest first
        dev = np.max(np.linalg.norm(self._ring[order] - self._ring[last], axis=-1), axis=-1)
        moved = np.flatnonzero(dev >= self.displacement_m)
        oldest_quiet = order[n - 1] if not len(moved) else order[moved[0] - 1] if moved[0] > 0 else last
        return float(self._times[last] - self._times[oldest_quiet])

    def observe(self, state):
        p = state.intruder_pos
        if self._ring is None:
            self._ring = np.zeros((self.window,) + p.shape)
        i = self._count % self.window
        self._ring[i] = p
        self._times[i] = state.t
        self._count += 1
        if self._count < self.window:
            return None
        dev = float(np.max(np.linalg.norm(self._ring - p, axis=-1)))
        self.displacement_max_m = dev
        if dev < self.displacement_m and self.rest_time_s is None:
            self.rest_time_s = float(self._times.min())  # rest began at the window's start
        if dev < self.displacement_m and self.stop:
            return "rest"
        return None

    def scan(self, t: np.ndarray, pos: np.ndarray) -> int | None:
        """Feed a recorded track (t (samples,) s, pos (samples, beads, 2) m) sample by
        sample; the index of the sample at which a run would have stopped at rest
        (None: never). A detector made with stop=False measures the whole track."""
        from ...engines.base import State

        for i, (ti, p) in enumerate(zip(t, pos)):
            if self.observe(State(float(ti), i, p, np.zeros_like(p))) is not None:
                return i
        return None
