"""The observer protocol: the one way to watch a run (and, for a few observers, to steer
it), with do-nothing defaults. Duck-typed: the runner (runner.py) reads only these names,
so subclassing Observer is a convenience, not a requirement.

How the runner drives a list of observers (in the order given; simulate(observers=[...])
puts extra ones after the built-in ones, the stability guard first):
  * ``start(engine, scene, layout)``: once each, before the first step, after the state at
    t = 0 is read; engine: the Engine (engines/base.py; None of its methods is needed to
    watch), scene: the Scene, layout: the intruder's layout (intruder.layout_intruder).
  * ``observe(state)``: every observer at t = 0 (its return value is ignored there), then at
    every ``interval``-th sample of the scene's clock (run.sample_hz, Hz), at most one
    call per sample. state: engines.base.State (t s, step, intruder_pos m and intruder_vel
    m/s (beads, 2); bed_pos / bed_vel (grains, 2) only when an observer due at that sample
    has ``needs_bed``), one object shared by the observers of a sample: read it, do not
    change it. Returns None to go on, or a reason (a short str) to stop: every observer due
    at that sample still sees it, then the run ends and the first reason given becomes
    result.json's "stop_reason" ("rest" is the rest detector's, "t_max" the runner's own).
  * ``finish(state)``: once each, with the last state, also when a step or an observe raised.
  * ``interval`` (int >= 1, samples) and ``needs_bed`` (bool) are read at every sample:
    they may be properties (the guard reads the bed every bed_interval samples). The bed
    costs a read of every grain: ask for it only where it is used.
  * ``changes_engine`` (bool): False (the default) for an observer that only watches: it
    reads states, or switches on an engine record that leaves the motion bit-identical
    (ForceRecorder's forces, EnergyLedger's ledger; tests/run/observers/ checks both). True for
    one that changes what the engine computes, so that a run with it is not the run
    without it: BedFreezer (freezes bed grains inside the step loop). Extra observers that
    set it True make their runs incomparable with the plain scene's.
docs/python_api.md ("Writing an observer") has an example.
"""

from __future__ import annotations


class Observer:
    #: observe every this many samples (>= 1)
    interval: int = 1
    #: whether observe() needs the bed's positions and velocities in the state
    needs_bed: bool = False
    #: whether the observer changes what the engine computes (see the module's docstring)
    changes_engine: bool = False

    def start(self, engine, scene, layout) -> None:
        """Called once before the first step, after the initial sample is read."""

    def observe(self, state) -> str | None:
        """Look at a sample; return a reason to stop the run, or None."""
        return None

    def finish(self, state) -> None:
        """Called once after the last sample."""
