"""Cheap, vectorised checks that a run has not gone unstable (every run, both engines).

The guard sees only the engine-neutral State, so it works the same on the
pymunk and the reference engine. What it checks, and how often:

every sample (intruder only, O(beads)):
  * NaN / inf in the intruder's positions or velocities;
  * escape: an intruder bead farther than one EPS diameter outside the cell;
  * wall overlap: an intruder bead pressing into a wall or the floor by more
    than ``overlap_limit`` of its radius (a bead tunnelling through a wall);
  * joint drift (flexible rods): the two anchors of a pivot joint (the rims of
    two consecutive beads) more than ``drift_limit`` (10 %) of a bead diameter
    apart: the pivot joints have let go, and the rod is no longer the chain of
    magnets it models (the largest drift seen is kept as ``max_drift``, and
    reported in result.json);
every ``bed_interval`` samples (one full read of the bed):
  * NaN / inf and escape of the bed grains;
  * intruder-bed overlap: an intruder bead overlapping a bed grain by more
    than ``overlap_limit`` of the smaller radius (tunnelling or an explosion);
    only the grains in the intruder's bounding box are looked at;
  * overlap between the intruder's own beads (jets);
  * energy growth: the counted mechanical energy (translational kinetic +
    gravitational potential of every body, see pymgran/physics/energy.py for what is
    left out and why) above the initial one by more than
    ``energy_rel`` x the intruder's initial kinetic energy + the whole system's
    weight x ``energy_abs_height_m``. Walls damp and contacts are inelastic,
    so nothing may add energy;
every ``bed_overlap_every`` bed checks (a KD-tree of the bed):
  * grain-grain overlap beyond ``overlap_limit``.

A failure raises StabilityError naming the step, the time, the particle and
what broke, and suggesting a time step (a quarter of the current one). The
error carries ``failure`` (a dict of those facts) and ``last_good`` (the last
State that passed every check); ``save_last_good(path)`` writes it, with the
last good bed, to an npz file, so nothing of the run is lost (simulate.py does
this). A failure already in the initial state (t = 0) is bad input, not an
instability: it raises SceneError.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

from ...model.errors import SceneError, StabilityError
from ...physics import energy
from .base import Observer

#: overlap allowed before a pair counts as tunnelling, as a fraction of the smaller radius:
#: 1.0, the centres closer than one radius (a wall: the centre past its surface); the
#: overlaps measured in sound runs and why not 0.5: docs/stability.md
OVERLAP_LIMIT = 1.0
#: joint drift: a flexible rod's pivot anchors farther apart than this fraction of a
#: bead diameter is counted as drift by the stability map (scenarios/stability_map.py,
#: the 5 % of its spec)
DRIFT_LIMIT = 0.05
#: and farther than this stops a run: the joints have let go (the pivots correct
#: a smaller error within a few steps; result.json reports the run's largest drift,
#: max_joint_drift, either way)
GUARD_DRIFT_LIMIT = 0.10
#: the suggested time step is the current one divided by this
DT_SUGGESTION_FACTOR = 4.0


# -- pure checks: each returns (index, what) for the first failing particle, or None ------
def first_nonfinite(pos, vel=None):
    """Index of the first particle with a NaN or inf position (or velocity), or None."""
    bad = ~np.isfinite(pos).all(axis=1)
    if vel is not None:
        bad |= ~np.isfinite(vel).all(axis=1)
    if bad.any():
        return int(np.argmax(bad))
    return None


def first_outside(pos, lo, hi):
    """Index of the first particle outside the box [lo, hi], or None."""
    bad = (pos < lo).any(axis=1) | (pos > hi).any(axis=1)
    if bad.any():
        return int(np.argmax(bad))
    return None


def wall_overlap(pos, radius, walls):
    """Per particle, the deepest overlap with the left wall, right wall or floor
    divided by its radius (0 when clear; > 1 once the centre is past the surface)."""
    xl, xr, yf = walls
    r = np.broadcast_to(radius, (len(pos),))
    depth = np.maximum.reduce([xl - (pos[:, 0] - r), (pos[:, 0] + r) - xr, yf - (pos[:, 1] - r)])
    return np.maximum(depth, 0.0) / r


def pair_overlap(a_pos, a_rad, b_pos, b_rad):
    """Deepest overlap between a particle of set a and one of set b, relative to the
    smaller radius of the pair: (fraction, i_a, j_b); (0, -1, -1) when none overlap.

    Cheap for a small set a (the intruder's beads): only the b particles inside
    a's bounding box, grown by the largest contact distance, are compared."""
    if len(a_pos) == 0 or len(b_pos) == 0:
        return 0.0, -1, -1
    a_rad = np.broadcast_to(a_rad, (len(a_pos),))
    b_rad = np.broadcast_to(b_rad, (len(b_pos),))
    reach = float(a_rad.max() + b_rad.max())
    lo, hi = a_pos.min(axis=0) - reach, a_pos.max(axis=0) + reach
    near = np.flatnonzero(((b_pos >= lo) & (b_pos <= hi)).all(axis=1))
    if len(near) == 0:
        return 0.0, -1, -1
    if len(a_pos) * len(near) > 200_000:  # a huge jet: a tree instead of all pairs
        tree = cKDTree(b_pos[near])
        lists = tree.query_ball_point(a_pos, reach)
        ia = np.repeat(np.arange(len(a_pos)), [len(x) for x in lists])
        jb = near[np.concatenate([np.asarray(x, int) for x in lists])] if len(ia) else np.zeros(0, int)
        if len(ia) == 0:
            return 0.0, -1, -1
        dist = np.linalg.norm(a_pos[ia] - b_pos[jb], axis=1)
        frac = (a_rad[ia] + b_rad[jb] - dist) / np.minimum(a_rad[ia], b_rad[jb])
        k = int(np.argmax(frac))
        return (float(frac[k]), int(ia[k]), int(jb[k])) if frac[k] > 0 else (0.0, -1, -1)
    d = a_pos[:, None, :] - b_pos[near][None, :, :]
    dist = np.sqrt(np.einsum("ijk,ijk->ij", d, d))
    rr = a_rad[:, None] + b_rad[near][None, :]
    frac = (rr - dist) / np.minimum(a_rad[:, None], b_rad[near][None, :])
    k = int(np.argmax(frac))
    i, j = divmod(k, len(near))
    f = float(frac[i, j])
    return (f, i, int(near[j])) if f > 0 else (0.0, -1, -1)


def self_overlap(pos, radius):
    """Deepest overlap between two particles of one set, relative to the smaller
    radius: (fraction, i, j); (0, -1, -1) when none overlap (KD-tree pairs)."""
    if len(pos) < 2:
        return 0.0, -1, -1
    radius = np.broadcast_to(radius, (len(pos),))
    pairs = cKDTree(pos).query_pairs(2 * float(radius.max()), output_type="ndarray")
    if len(pairs) == 0:
        return 0.0, -1, -1
    i, j = pairs[:, 0], pairs[:, 1]
    dist = np.linalg.norm(pos[i] - pos[j], axis=1)
    frac = (radius[i] + radius[j] - dist) / np.minimum(radius[i], radius[j])
    k = int(np.argmax(frac))
    return (float(frac[k]), int(i[k]), int(j[k])) if frac[k] > 0 else (0.0, -1, -1)


def chain_drift(pos, angle, radius):
    """Largest gap between the two anchors of a flexible rod's pivot joints, as a
    fraction of the bead diameter: (fraction, joint index).

    Bead i's pivot to bead i + 1 sits on its rim towards the tail, at
    x_i + R u_i, and bead i + 1's at x_(i+1) - R u_(i+1), with u = (-sin theta,
    cos theta) the bead's rod axis (both engines build the joints so). A joint
    that holds keeps the two together. The spacing of the centres is no measure
    of that: a joint bent by theta holds the centres 2 R cos(theta / 2) apart
    (5 % closer at a 36 deg kink) with its pivot intact."""
    if len(pos) < 2:
        return 0.0, -1
    u = np.column_stack([-np.sin(angle), np.cos(angle)]) * radius
    gap = np.linalg.norm(pos[:-1] + u[:-1] - (pos[1:] - u[1:]), axis=1) / (2.0 * radius)
    k = int(np.argmax(gap))
    return float(gap[k]), k


def suggest_dt(dt: float) -> float:
    """A time step to try after a failure: the current one / DT_SUGGESTION_FACTOR, 2 digits."""
    s = dt / DT_SUGGESTION_FACTOR
    if not s > 0 or not math.isfinite(s):
        return s
    e = math.floor(math.log10(s))
    return math.floor(s / 10 ** (e - 1)) * 10 ** (e - 1)


class StabilityGuard(Observer):
    """The run guard (see the module docstring).

    scene: the Scene (cell, materials, gravity). bed: the run's BedState, for the
    grains' masses and radii; without it the energy check counts the intruder only
    and the overlap checks take the nominal EPS radius for every grain.
    check_energy: off, energy growth is not checked (the stability map turns it
    on and off on its own)."""

    def __init__(
        self,
        scene,
        bed=None,
        *,
        bed_interval: int = 10,
        bed_overlap_every: int = 5,
        overlap_limit: float = OVERLAP_LIMIT,
        energy_rel: float = energy.ENERGY_REL_TOL,
        energy_abs_height_m: float = energy.ENERGY_ABS_HEIGHT_M,
        check_energy: bool = True,
        drift_limit: float = GUARD_DRIFT_LIMIT,
    ):
        self.interval = 1
        self.drift_limit = float(drift_limit)
        self.chain = False
        self.bed_interval = max(1, int(bed_interval))
        self.bed_overlap_every = max(1, int(bed_overlap_every))
        self.overlap_limit = float(overlap_limit)
        self.energy_rel = float(energy_rel)
        self.energy_abs_height_m = float(energy_abs_height_m)
        self.check_energy = bool(check_energy)
        self.gravity = scene.drop.gravity_m_s2
        d = scene.materials.eps.diameter_m
        w, h = scene.cell.width_m, scene.cell.height_m
        self.walls = (0.0, w, 0.0)
        self.lo = np.array([-d, -d])
        self.hi = np.array([w + d, h + d])
        self.bed = bed
        self.bed_radius = None if bed is None else np.asarray(bed.radius, float)
        self.bed_mass = None if bed is None else np.asarray(bed.mass, float)
        self._eps_radius = scene.materials.eps.radius_m
        self._n = 0
        self._bed_checks = 0
        self.dt = None
        self.engine_name = "?"
        self.intruder_radius = None
        self.intruder_mass = None
        self.e0 = None
        self.energy_tolerance = None
        #: the largest counted energy rise seen (J) and the largest overlap fraction seen
        self.max_energy_rise = 0.0
        self.max_overlap = 0.0
        self.max_drift = 0.0
        self.last_good = None
        self.last_good_bed = None
        self.failure = None
        self.checks = 0

    def start(self, engine, scene, layout):
        self.dt = float(engine.dt)
        self.engine_name = getattr(engine, "name", "?")
        n_bed = int(getattr(engine, "bed_count", 0))
        if self.bed_radius is None or len(self.bed_radius) != n_bed:
            self.bed_radius = np.full(n_bed, self._eps_radius)
            self.bed_mass = None
        if layout is not None:
            self.intruder_radius = np.asarray(layout.radius, float)
            self.intruder_mass = np.asarray(layout.bead_mass, float)
            self.chain = getattr(layout, "kind", None) == "flexible" and len(layout.radius) > 1

    @property
    def needs_bed(self):
        return self._n % self.bed_interval == 0

    # -- failing ----------------------------------------------------------------
    def _fail(self, state, particle: str, what: str):
        step, t = int(state.step), float(state.t)
        sugg = suggest_dt(self.dt) if self.dt else None
        self.failure = {
            "step": step,
            "t_s": t,
            "particle": particle,
            "what": what,
            "dt_s": self.dt,
            "suggested_dt_s": sugg,
            "engine": self.engine_name,
        }
        if step == 0:
            raise SceneError(f"the initial state is invalid: {particle} {what} (check the bed file and the scene)")
        hint = f"; try a time step of {sugg:.2g} s or less (now {self.dt:.3g} s)" if sugg else ""
        err = StabilityError(
            f"unstable at step {step} (t = {t:.6g} s, {self.engine_name} engine): {particle} {what}{hint}"
        )
        err.failure = self.failure
        err.last_good = self.last_good
        raise err

    # -- observing ----------------------------------------------------------------
    def observe(self, state):
        self._n += 1
        self.checks += 1
        self._check_intruder(state)
        if state.bed_pos is not None and (self._n - 1) % self.bed_interval == 0:
            self._check_bed(state)
            self.last_good_bed = state
        elif self.last_good_bed is None and state.bed_pos is not None:
            self.last_good_bed = state
        self.last_good = state
        return None

    def _check_intruder(self, state):
        pos, vel = state.intruder_pos, state.intruder_vel
        i = first_nonfinite(pos, vel)
        if i is not None:
            self._fail(state, f"intruder bead {i}", "has a NaN or infinite position or velocity")
        i = first_outside(pos, self.lo, self.hi)
        if i is not None:
            self._fail(state, f"intruder bead {i}", f"left the cell (at x = {pos[i, 0]:.4g}, y = {pos[i, 1]:.4g} m)")
        if self.intruder_radius is not None:
            ov = wall_overlap(pos, self.intruder_radius, self.walls)
            k = int(np.argmax(ov))
            if ov[k] > self.overlap_limit:
                self._fail(
                    state,
                    f"intruder bead {k}",
                    f"is {ov[k]:.0%} of its radius into a wall or the floor (limit "
                    f"{self.overlap_limit:.0%}): it is tunnelling out of the cell",
                )
        if self.chain:
            f, k = chain_drift(pos, state.intruder_angle, float(self.intruder_radius[0]))
            self.max_drift = max(self.max_drift, f)
            if f > self.drift_limit:
                self._fail(
                    state,
                    f"flexible-rod joint {k} (beads {k} and {k + 1})",
                    f"has drifted: its pivot's two anchors {f:.1%} of a bead diameter apart "
                    f"(limit {self.drift_limit:.0%}), the pivot joints are not holding",
                )

    def _check_bed(self, state):
        self._bed_checks += 1
        bp, bv = state.bed_pos, state.bed_vel
        if len(bp):
            i = first_nonfinite(bp, bv)
            if i is not None:
                self._fail(state, f"bed grain {i}", "has a NaN or infinite position or velocity")
            i = first_outside(bp, self.lo, self.hi)
            if i is not None:
                self._fail(state, f"bed grain {i}", f"left the cell (at x = {bp[i, 0]:.4g}, y = {bp[i, 1]:.4g} m)")
        ip = state.intruder_pos
        r_i = self.intruder_radius if self.intruder_radius is not None else self._eps_radius
        f, i, j = pair_overlap(ip, r_i, bp, self.bed_radius)
        self.max_overlap = max(self.max_overlap, f)
        if f > self.overlap_limit:
            self._fail(
                state,
                f"intruder bead {i}",
                f"overlaps bed grain {j} by {f:.0%} of the smaller radius "
                f"(limit {self.overlap_limit:.0%}): tunnelling or an explosion",
            )
        if len(ip) > 1 and self.intruder_radius is not None:
            f, i, j = self_overlap(ip, self.intruder_radius)
            if f > self.overlap_limit:
                self._fail(
                    state,
                    f"intruder bead {i}",
                    f"overlaps intruder bead {j} by {f:.0%} of its radius (limit {self.overlap_limit:.0%})",
                )
        if len(bp) > 1 and self._bed_checks % self.bed_overlap_every == 0:
            f, i, j = self_overlap(bp, self.bed_radius)
            if f > self.overlap_limit:
                self._fail(
                    state,
                    f"bed grain {i}",
                    f"overlaps bed grain {j} by {f:.0%} of the smaller radius (limit {self.overlap_limit:.0%})",
                )
        if self.check_energy and self.intruder_mass is not None:
            self._check_energy(state)

    def _check_energy(self, state):
        e = energy.mechanical(state, self.intruder_mass, self.bed_mass, self.gravity)
        if self.e0 is None:
            self.e0 = e["total"]
            mass = float(self.intruder_mass.sum()) + (0.0 if self.bed_mass is None else float(self.bed_mass.sum()))
            self.energy_tolerance = energy.default_tolerance(
                e["intruder_kinetic"], mass, self.gravity, self.energy_rel, self.energy_abs_height_m
            )
            return
        rise = e["total"] - self.e0
        self.max_energy_rise = max(self.max_energy_rise, rise)
        if rise > self.energy_tolerance:
            particle, speed = self._fastest(state)
            self._fail(
                state,
                particle,
                f"is the fastest body ({speed:.3g} m/s) while the mechanical energy rose "
                f"to {e['total']:.4g} J, {rise:.3g} J above the initial {self.e0:.4g} J (tolerance "
                f"{self.energy_tolerance:.2g} J): the integrator is making energy",
            )

    @staticmethod
    def _fastest(state):
        si = np.einsum("ij,ij->i", state.intruder_vel, state.intruder_vel)
        best = ("intruder bead", int(np.argmax(si)), float(si.max()))
        if state.bed_vel is not None and len(state.bed_vel):
            sb = np.einsum("ij,ij->i", state.bed_vel, state.bed_vel)
            if sb.max() > best[2]:
                best = ("bed grain", int(np.argmax(sb)), float(sb.max()))
        return f"{best[0]} {best[1]}", math.sqrt(best[2])

    # -- saving -------------------------------------------------------------------
    def save_last_good(self, path, message: str = "") -> "Path | None":
        """Write the last good state (and the last good bed) to an npz file; returns
        the path, or None when no state passed the checks yet."""
        from pathlib import Path

        s, b = self.last_good, self.last_good_bed
        if s is None:
            return None
        path = Path(path)
        data = dict(
            t=s.t,
            step=s.step,
            intruder_pos=s.intruder_pos,
            intruder_vel=s.intruder_vel,
            intruder_radius=np.zeros(0) if self.intruder_radius is None else self.intruder_radius,
            dt=np.nan if self.dt is None else self.dt,
            engine=self.engine_name,
            message=message,
        )
        if b is not None:
            data.update(
                bed_t=b.t,
                bed_step=b.step,
                bed_pos=b.bed_pos,
                bed_vel=b.bed_vel,
                bed_radius=self.bed_radius,
                bed_intruder_pos=b.intruder_pos,
                bed_intruder_vel=b.intruder_vel,
            )
        if self.failure is not None:
            data.update(
                fail_step=self.failure["step"],
                fail_t=self.failure["t_s"],
                fail_particle=self.failure["particle"],
                fail_what=self.failure["what"],
            )
        tmp = path.with_name(path.name + ".part.npz")
        np.savez_compressed(tmp, **data)
        tmp.replace(path)
        return path
