"""The far bed static until reached (Scene.skip.static_far_bed), engine-neutral (numpy).

Rule: before the first step every bed grain farther than ``far_reach_m`` (surface to
surface, m) from the intruder is made static (immovable; pymunk: a static body
without its glass joint). At each check (every ``check_interval_s``, at least every
step) a static grain wakes, for good, when a mover comes within ``far_reach_m`` of its
surface: an intruder bead, or an awake grain faster than ``mover_speed_m_s``. Grains
never freeze again, so the rule cannot churn: each grain changes state at most once,
and the cost of the checks is one bulk read of the bed and one grid query per check
(freezing.near_moving, O(grains + movers)).

Why it is safe where it is: a static grain stands for a grain the disturbance has not
reached. The reach is the wake front's lead: a grain is woken while the nearest moving
grain is still ``far_reach_m`` away, so the front can advance by at most that much per
check before it touches a static grain. What a static grain would have done is
measured, not assumed (scenarios/freeze_bias.py ``--rule far``: the largest displacement,
in the unfrozen run, of the grains the rule kept static). Limits: Chipmunk's solver
carries a push through a chain of touching grains within one step, so a static grain
can take a load a dynamic one would have passed on; the paired bias measures it.
"""

from __future__ import annotations

import numpy as np

from .freezing import near_moving


class FarBedRule:
    """The rule above applied to an engine with supports_freezing (engines/base.py):
    ``start(engine)`` before the first step, ``check(engine)`` at each check. skip: a
    scene.Skipping; radius: the bed grains' radii (m); intruder_radius: the largest
    intruder bead's (m)."""

    def __init__(self, skip, radius, intruder_radius: float):
        self.reach, self.mover_speed = float(skip.far_reach_m), float(skip.mover_speed_m_s)
        self.radius = np.asarray(radius, float)
        self.mover_radius = max(float(self.radius.max(initial=0.0)), float(intruder_radius))
        self.checks = 0
        self.wakes = 0
        self.all_awake = False

    def _near(self, pos, which, movers) -> np.ndarray:
        """The grains of mask ``which`` within the reach of a mover (bool, every grain)."""
        out = np.zeros(len(self.radius), dtype=bool)
        out[which] = near_moving(pos[which], self.radius[which], movers, self.mover_radius, self.reach)
        return out

    # the engine's frozen mask, read and set (FarBedShadow keeps its own instead)
    def _frozen(self, engine) -> np.ndarray:
        return engine.frozen

    def _set(self, engine, mask: np.ndarray, st) -> None:
        engine.set_frozen(mask)

    def start(self, engine) -> np.ndarray:
        """Make static every grain out of the intruder's reach; the frozen mask."""
        st = engine.state(bed=True)
        everyone = np.ones(len(self.radius), dtype=bool)
        static = ~self._near(st.bed_pos, everyone, st.intruder_pos)
        self._set(engine, static, st)
        self.all_awake = not static.any()
        return static

    def check(self, engine) -> np.ndarray:
        """One check: wake the static grains a mover has reached; the new frozen mask."""
        if self.all_awake:
            return np.zeros(len(self.radius), dtype=bool)
        self.checks += 1
        frozen = self._frozen(engine)
        st = engine.state(bed=True)
        fast = ~frozen & (np.hypot(st.bed_vel[:, 0], st.bed_vel[:, 1]) > self.mover_speed)
        movers = np.concatenate([st.bed_pos[fast], st.intruder_pos])
        wake = self._near(st.bed_pos, frozen, movers)
        if wake.any():
            frozen &= ~wake
            self.wakes += int(wake.sum())
            self.all_awake = not frozen.any()
        self._set(engine, frozen, st)
        return frozen


class FarBedShadow(FarBedRule):
    """The rule run beside an unfrozen run without freezing anything: which grains it
    would hold static, and what those did. ``max_displacement_m``: the largest
    displacement from its start of a grain while the rule would hold it static (m);
    ``max_speed_m_s``: the largest speed of such a grain (m/s, at the checks)."""

    def __init__(self, skip, radius, intruder_radius: float):
        super().__init__(skip, radius, intruder_radius)
        self.mask = np.zeros(len(self.radius), dtype=bool)
        self.start_pos = None
        self.max_displacement_m = 0.0
        self.max_speed_m_s = 0.0

    def _frozen(self, engine) -> np.ndarray:
        return self.mask.copy()

    def _set(self, engine, mask: np.ndarray, st) -> None:
        if self.start_pos is None:
            self.start_pos = st.bed_pos.copy()
        held = self.mask  # static up to this check (the grains it wakes now included)
        if held.any():
            d = st.bed_pos[held] - self.start_pos[held]
            self.max_displacement_m = max(self.max_displacement_m, float(np.hypot(d[:, 0], d[:, 1]).max()))
            v = st.bed_vel[held]
            self.max_speed_m_s = max(self.max_speed_m_s, float(np.hypot(v[:, 0], v[:, 1]).max()))
        self.mask = mask.copy()
