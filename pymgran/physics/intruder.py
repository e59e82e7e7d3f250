"""Engine-neutral geometry of the intruders: where each bead starts, its mass,
and how the bodies are grouped. Both engines build their bodies from this.

Bead 0 of a rod is its tip (lowest at release), bead n-1 its tail.
Angles: a body angle theta rotates the rod counter-clockwise; theta = +tilt
puts the tip to the right of the tail (tilt > 0).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..model.scene import Scene
from .freefall import damped_distance, damped_velocity, fall_speed

#: vertical gap between the intruder's lowest point and the highest bed grain below it
START_GAP_FRACTION = 0.05
#: spawn key of the gapped release's random stream: the same seed as the bed's, another stream
RELEASE_STREAM = 0x6A6574


@dataclass(frozen=True)
class IntruderLayout:
    kind: str
    pos: np.ndarray  # (k, 2) bead centres at the start, m
    radius: np.ndarray  # (k,) m
    bead_mass: np.ndarray  # (k,) kg
    bead_beta: np.ndarray  # (k,) wall damping per bead, kg/s
    angle: float  # body angle at the start, rad (rods)
    velocity: np.ndarray  # (k, 2) m/s, per bead at the start
    fall_time_s: float  # duration of the skipped free fall
    fall_height_m: float  # height fallen in the skipped free fall (the lowest bead's)
    #: (k, 2) bead centres on the rail before the skipped fall, where beads fell unequal
    #: heights (gapped jets); None: every bead fell fall_height_m
    release_pos: np.ndarray | None = None

    @property
    def count(self) -> int:
        return len(self.radius)

    @property
    def total_mass(self) -> float:
        return float(self.bead_mass.sum())

    @property
    def max_speed(self) -> float:
        """The fastest bead's start speed, m/s (a (2,) velocity counts for every bead)."""
        v = np.reshape(np.asarray(self.velocity, dtype=float), (-1, 2))
        return float(np.hypot(v[:, 0], v[:, 1]).max())


def rod_offsets(n: int, d: float) -> np.ndarray:
    """Bead centres along a straight rod in its own frame, tip (bead 0) lowest, COM at 0."""
    s = (np.arange(n) - 0.5 * (n - 1)) * d
    return np.column_stack([np.zeros(n), s])


def rotate(points: np.ndarray, theta: float) -> np.ndarray:
    c, s = math.cos(theta), math.sin(theta)
    return points @ np.array([[c, s], [-s, c]])


def rigid_rod_moment(bead_mass: float, radius: float, offsets: np.ndarray) -> float:
    """Moment of inertia of the bead line about its centre of mass.

    Assumption for the epoxy: the putty is spread along the rod in proportion to
    the beads, so each bead with its share of putty is a solid sphere of mass
    bead_mass at its own centre: I = sum_i (m r_i^2 + 2/5 m R^2).
    """
    r2 = (offsets**2).sum(axis=1)
    return float(np.sum(bead_mass * r2) + len(offsets) * 0.4 * bead_mass * radius**2)


def rotary_spring(scene) -> tuple[float, float]:
    """(stiffness N m/rad, damping N m s/rad) of each joint of a flexible rod.

    Stiffness k from the magnets' dipole interaction (magnets.py). Damping: a
    fraction ``intruder.joint_damping_ratio`` of critical for the relative
    rotation of two beads about their contact point, whose reduced moment of
    inertia is I/2 with I = 7/5 m R^2 (a sphere about a point on its surface).
    Both engines use these numbers."""
    from .magnets import joint_rotary_stiffness

    mat = scene.intruder_material
    k = joint_rotary_stiffness(mat.diameter_m, mat.remanence_t)
    i_pivot = 1.4 * mat.mass_kg * mat.radius_m**2
    c = scene.intruder.joint_damping_ratio * 2.0 * math.sqrt(k * 0.5 * i_pivot)
    return k, c


def layout_intruder(scene: Scene, bed) -> IntruderLayout:
    """Place the intruder just above the bed with the velocity of the skipped fall.

    bed: a BedState (its free surface ``surface_y`` and ``top_between(x_lo, x_hi)``).
    The release height h0 is that of the intruder's lowest point above the bed's
    free surface; the start is START_GAP_FRACTION * d above the highest grain
    under it, so the skipped fall height is h0 minus the start's height above
    the free surface (exact under gravity and wall damping; see freefall.py).
    A jet with ``intruder.jet_release = "gapped"`` is laid out by gapped_jet_release.
    """
    it = scene.intruder
    mat = scene.intruder_material
    d, r = mat.diameter_m, mat.radius_m
    x0 = 0.5 * scene.cell.width_m + it.offset_m
    if it.kind == "jet":
        cols = (np.arange(it.columns) - 0.5 * (it.columns - 1)) * d
        rows = np.arange(it.rows) * d
        gx, gy = np.meshgrid(cols, rows)
        local = np.column_stack([gx.ravel(), gy.ravel()])
        local[:, 1] -= local[:, 1].min()
        theta = 0.0
        mass = np.full(len(local), mat.mass_kg)
    else:
        theta = math.radians(it.tilt_deg)
        local = rotate(rod_offsets(it.n, d), theta)
        local[:, 1] -= local[:, 1].min()
        bead_mass = it.rigid_bead_mass_kg if it.kind == "rigid" else mat.mass_kg
        mass = np.full(it.n, bead_mass)
    # contact in a jet: a hair of clearance so that no pair starts overlapping
    if it.kind == "jet":
        local = local * (1 + 1e-6)
        if it.jet_release == "gapped":
            return gapped_jet_release(scene, bed, local, mass, x0)
    beta = np.full(len(local), mat.wall_damping_kg_s)
    xs = local[:, 0] + x0
    top = bed.top_between(xs.min() - r, xs.max() + r)
    bottom = top + START_GAP_FRACTION * d  # lowest point of the intruder
    pos = np.column_stack([xs, local[:, 1] + bottom + r])
    fall = scene.drop.h0_m - (bottom - bed.surface_y)
    k = beta.sum() / mass.sum()
    speed, t_fall = fall_speed(max(fall, 0.0), scene.drop.gravity_m_s2, k)
    velocity = np.tile([0.0, -speed], (len(local), 1))
    return IntruderLayout(it.kind, pos, np.full(len(local), r), mass, beta, theta, velocity, t_fall, max(fall, 0.0))


def release_draws(scene, k: int) -> tuple[np.ndarray, np.ndarray]:
    """(xi, u) for k beads: xi ~ N(0, 1) clipped at +-3, u ~ U(-1/2, 1/2).

    Seeded by ``intruder.release_seed`` or, if None, ``bed.seed``, on a stream of
    its own (spawn key RELEASE_STREAM), so that it is not the bed's stream."""
    seed = scene.intruder.release_seed
    seed = scene.bed.seed if seed is None else seed
    rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(RELEASE_STREAM,)))
    xi = np.clip(rng.standard_normal(k), -3.0, 3.0)
    u = rng.uniform(-0.5, 0.5, k)
    return xi, u


def falling_clusters(beta: np.ndarray, mass: np.ndarray) -> list[tuple[int, int]]:
    """Split a column of touching beads (bottom first) into the groups that fall together.

    Released at rest, bead i alone would fall with k_i = beta_i / m_i. The contact
    force between a group's lower part B and the rest is F = v m_B (k_B - k_c),
    k_c = sum beta / sum m of the group: a pushing contact holds while every lower
    part is at least as damped as its group, and a gap opens where the group below
    is less damped (faster) than the group above. The signs do not change in the
    fall, so the groups are those of the weighted isotonic (pool-adjacent-violators)
    fit of k upward. Returns [(start, stop)] index ranges, bottom first."""
    blocks: list[list] = []  # [beta sum, mass sum, start, stop]
    for i, (b, m) in enumerate(zip(beta, mass)):
        blocks.append([float(b), float(m), i, i + 1])
        while len(blocks) > 1 and blocks[-2][0] * blocks[-1][1] > blocks[-1][0] * blocks[-2][1]:
            top = blocks.pop()
            blocks[-1][0] += top[0]
            blocks[-1][1] += top[1]
            blocks[-1][3] = top[3]
    return [(b[2], b[3]) for b in blocks]


def gapped_jet_release(scene: Scene, bed, local: np.ndarray, mass: np.ndarray, x0: float) -> IntruderLayout:
    """A jet whose beads leave the rail at rest and fall each with its own glass damping.

    beta_i = beta (1 + s xi_i) (s = ``intruder.jet_beta_spread``) and a lateral
    offset jitter * u_i (``intruder.jet_lateral_jitter_m``; columns stand that much
    further apart so that no neighbours overlap), xi_i and u_i from release_draws.
    In each column the groups of falling_clusters fall the exact damped fall of
    freefall.py with k = sum beta / sum m (a lone bead: k_i = beta_i / m_i) from the
    rail, whose lowest point is h0 above the free surface. The layout is taken when
    the lowest bead reaches the start height (START_GAP_FRACTION * d above the
    highest grain under the jet): each group with its own position and velocity."""
    it, mat = scene.intruder, scene.intruder_material
    d, r, g = mat.diameter_m, mat.radius_m, scene.drop.gravity_m_s2
    k = len(local)
    xi, u = release_draws(scene, k)
    beta = mat.wall_damping_kg_s * (1.0 + it.jet_beta_spread * xi)
    jitter = it.jet_lateral_jitter_m
    col = np.arange(k) % it.columns  # beads are row-major, bottom row first
    xs = x0 + local[:, 0] + (col - 0.5 * (it.columns - 1)) * jitter + jitter * u
    top = bed.top_between(xs.min() - r, xs.max() + r)
    bottom = top + START_GAP_FRACTION * d  # lowest point of the jet at the start
    fall = max(scene.drop.h0_m - (bottom - bed.surface_y), 0.0)
    k_bead = np.empty(k)  # decay rate of each bead's group, 1/s
    for c in range(it.columns):
        idx = np.flatnonzero(col == c)  # bottom to top
        for a, b in falling_clusters(beta[idx], mass[idx]):
            group = idx[a:b]
            k_bead[group] = beta[group].sum() / mass[group].sum()
    k_low = float(k_bead[: it.columns].min())  # the least damped bottom group reaches the start first
    _, t_fall = fall_speed(fall, g, k_low)
    drop_low = damped_distance(g, k_low, t_fall)
    lag = np.array([drop_low - damped_distance(g, kb, t_fall) for kb in k_bead])  # >= 0, m
    speed = np.array([damped_velocity(0.0, g, kb, t_fall) for kb in k_bead])
    pos = np.column_stack([xs, local[:, 1] + bottom + r + lag])
    velocity = np.column_stack([np.zeros(k), -speed])
    rail = np.column_stack([xs, local[:, 1] + bottom + r + fall])
    return IntruderLayout(it.kind, pos, np.full(k, r), mass, beta, 0.0, velocity, t_fall, fall, rail)
