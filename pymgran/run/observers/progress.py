"""A run's progress: how far the intruder is from rest, on a terminal and in a log.

The run ends when the intruder comes to rest (observers/rest.py), long before
the t_max limit, so progress is measured towards rest, not towards t_max, in two
equal halves, the whole never decreasing:

    p = 0.5 log(v_peak / v) / log(v_peak / v_rest) + 0.5 q / W      (each term in [0, 0.5])

q: the quiet time, how long no intruder bead has strayed more than
run.rest_displacement_m (d) from where it is now (RestDetector.quiet_time_s);
W = run.rest_window_s: the run stops at rest when q reaches W. v: the fastest
bead's speed, or d / q when that is lower (a bead jiggling in place); v_peak: the
largest v seen (about the impact speed); v_rest = d / W. The first half is the
slowing down (linear in time for an exponential decay of the speed), the second
the rest window, linear in simulated time; the bar's ETA (tqdm's, from the recent
rate) is therefore about right in the second half, rough in the first.

On a terminal: a tqdm bar in per mille of p. When stderr is not a terminal
(a log, a pipe): one status line every ``log_every_s`` of wall time (default
pymgran.model.progress.LOG_EVERY_S, 5 s), e.g.::

    rigid15_h15cm_seed0_pymunk: t 0.210 s, 2100 steps, depth 6.12 cm, speed 31.4 mm/s, 61 % to rest, 5.0 s wall

PYMGRAN_NO_PROGRESS set: neither.
"""

from __future__ import annotations

import math

import numpy as np

from ...model.progress import LogTicker, progress_bar
from .base import Observer


def rest_progress(v: float, v_peak: float, v_rest: float) -> float:
    """log(v_peak / v) / log(v_peak / v_rest) in [0, 1] (1: at or below the rest speed)."""
    if not (v_peak > v_rest > 0):
        return 0.0
    if v <= v_rest:
        return 1.0
    return min(1.0, max(0.0, math.log(v_peak / v) / math.log(v_peak / v_rest)))


class ProgressObserver(Observer):
    def __init__(
        self,
        t_max_s: float,
        label: str = "simulating",
        interval: int = 10,
        *,
        rest=None,
        surface_y: float | None = None,
        log_every_s: float | None = None,
    ):
        """rest: the run's RestDetector (its window-mean speed); surface_y: the bed's
        free surface, m (for the depth in the status line); log_every_s: None takes
        pymgran.model.progress.LOG_EVERY_S."""
        self.interval = interval
        self.t_max_s = t_max_s
        self.label = label
        self.rest = rest
        self.surface_y = surface_y
        self.log_every_s = log_every_s
        self.bar = None
        self.ticker = None
        self.fraction = 0.0
        self.v_peak = 0.0
        self.v_rest = 0.0
        self._shown = 0
        self._engine = None

    def start(self, engine, scene, layout):
        self._engine = engine
        rc = scene.run if scene is not None else None
        self.v_rest = rc.rest_displacement_m / rc.rest_window_s if rc is not None else 0.0
        self.ticker = LogTicker(self.log_every_s)
        self.bar = progress_bar(
            total=1000,
            desc=self.label,
            unit="‰",
            bar_format=("{desc}: {percentage:3.0f}% to rest |{bar}| {elapsed}<{remaining} {postfix}"),
        )

    def observe(self, state):
        vel = np.asarray(state.intruder_vel, float)
        v = float(np.max(np.hypot(vel[:, 0], vel[:, 1]))) if vel.size else 0.0
        q, window = (0.0, 0.0) if self.rest is None else (self.rest.quiet_time_s(), self.rest.window_s)
        if q > 0:
            v = min(v, self.rest.displacement_m / q)
        self.v_peak = max(self.v_peak, v)
        now = 0.5 * rest_progress(v, self.v_peak, self.v_rest) + (0.5 * min(1.0, q / window) if window else 0.0)
        self.fraction = max(self.fraction, now)
        shown = int(round(1000 * self.fraction))
        if self.bar is not None and shown > self._shown:
            self.bar.update(shown - self._shown)
            self._shown = shown
        if self.bar is not None:
            self.bar.set_postfix_str(f"t {state.t:.3f} s of <= {self.t_max_s:g}", refresh=False)
        if self.ticker.due():
            self.ticker.write(self.status_line(state, v))
        return None

    def status_line(self, state, v: float) -> str:
        """One line: t simulated, steps, depth of the centre of mass, speed, progress, wall time."""
        depth = ""
        if self.surface_y is not None:
            depth = f", depth {(self.surface_y - float(np.mean(state.intruder_pos[:, 1]))) * 100:.2f} cm"
        steps = getattr(self._engine, "steps", state.step)
        return (
            f"{self.label}: t {state.t:.3f} s, {steps} steps{depth}, speed {v * 1000:.1f} mm/s, "
            f"{100 * self.fraction:.0f} % to rest, {self.ticker.wall_s:.1f} s wall"
        )

    def finish(self, state):
        if self.rest is not None and self.rest.stop and self.rest.rest_time_s is not None:
            self.fraction = 1.0  # stopped at rest (between two of this observer's samples)
        if self.bar is not None:
            self.bar.update(int(round(1000 * self.fraction)) - self._shown)
            self.bar.close()
