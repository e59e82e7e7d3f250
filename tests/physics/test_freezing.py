"""The freezing rule (freezing.py) on synthetic arrays, and against a stub engine."""

import numpy as np
import pytest

from pymgran.engines.base import Engine, State
from pymgran.model.scene import Skipping
from pymgran.physics import freezing as fz

G = 9.81


def test_net_force_and_limit_are_the_glass_balance():
    F = np.array([[0.0, 2.0], [3.0, 1.0]])
    m = np.array([0.1, 0.1])
    assert fz.net_force(F, m, G) == pytest.approx([abs(2.0 - 0.981), np.hypot(3.0, 1.0 - 0.981)])
    assert fz.glass_limit(np.array([10.0, 0.0]), np.array([0.5, 0.5]), np.array([0.1, 0.1])) == pytest.approx(
        [1.5, 0.5]
    )


def test_candidates_are_slow_held_with_margin_and_far_from_movers():
    frozen = np.array([False, False, False, False, False, True])
    speed = np.array([0.0, 1e-3, 0.0, 0.0, 0.0, 0.0])
    net = np.array([0.5, 0.5, 0.99, 0.5, 0.0, 0.5])
    limit = np.array([1.0, 1.0, 1.0, 1.0, 0.0, 1.0])
    near = np.array([False, False, False, True, False, False])
    c = fz.candidates(frozen, speed, net, limit, near, rest_speed=1e-5, margin=0.02)
    # fast, too close to the limit, near a mover, no glass (glass "none": F_max = 0), already frozen
    assert c.tolist() == [True, False, False, False, False, False]


def test_decide_keeps_held_frozen_grains_and_wakes_loaded_or_approached_ones():
    frozen = np.array([True, True, True, True, False, False])
    net = np.array([1.0, 1.2, 1.3, 0.1, 0.1, 0.1])
    limit = np.ones(6)
    near = np.array([False, False, False, True, False, False])
    ready = np.array([False, False, False, False, True, False])
    new = fz.decide(frozen, ready, net, limit, near, allowance=np.full(6, 0.25))
    # held; within the allowance; beyond it; a mover within the skin; ready joins; not ready stays
    assert new.tolist() == [True, True, False, False, True, False]


@pytest.mark.parametrize("seed", range(5))
def test_near_moving_equals_the_brute_force_distance_test(seed):
    """near_moving's cell grid gives the answer of the distance to every mover."""
    rng = np.random.default_rng(seed)
    pos = rng.uniform(0, 0.3, (400, 2))
    radius = rng.uniform(0.002, 0.003, 400)
    movers = rng.uniform(0, 0.3, (rng.integers(1, 30), 2))
    d = np.linalg.norm(pos[:, None, :] - movers[None, :, :], axis=2).min(axis=1)
    assert np.array_equal(fz.near_moving(pos, radius, movers, 0.0024, 0.0047), d < radius + 0.0024 + 0.0047)


def brute_near(pos, radius, movers, mover_radius, skin):
    d = np.linalg.norm(pos[:, None, :] - movers[None, :, :], axis=2).min(axis=1)
    return d < radius + mover_radius + skin


@pytest.mark.parametrize("seed", range(3))
def test_near_moving_is_exact_for_grains_outside_the_movers_box_and_at_cell_edges(seed):
    """Movers in a small patch, grains over a wider field (outside the movers' cells too),
    and grains placed exactly at reach +- 1e-12 m from a mover."""
    rng = np.random.default_rng(seed)
    movers = rng.uniform(0.10, 0.13, (50, 2))
    pos = rng.uniform(0.0, 0.3, (3000, 2))
    radius = rng.uniform(0.002, 0.003, 3000)
    reach = radius[:20] + 0.0024 + 0.0047
    angle = rng.uniform(0, 2 * np.pi, 20)
    pos[:20] = movers[:20] + (reach + np.where(np.arange(20) % 2, 1e-12, -1e-12))[:, None] * np.column_stack(
        [np.cos(angle), np.sin(angle)]
    )
    got = fz.near_moving(pos, radius, movers, 0.0024, 0.0047)
    assert np.array_equal(got, brute_near(pos, radius, movers, 0.0024, 0.0047))
    assert 0 < got.sum() < len(got)


def test_near_moving_with_movers_far_apart_grows_its_cells():
    """Movers 10 km apart would need 1e12 cells of one reach: the cells grow, the answer stays exact."""
    movers = np.array([[0.0, 0.0], [1e4, 1e4], [0.05, 0.05]])
    rng = np.random.default_rng(1)
    pos = np.vstack([rng.uniform(-0.02, 0.08, (500, 2)), rng.uniform(1e4 - 0.02, 1e4 + 0.02, (200, 2))])
    radius = np.full(len(pos), 0.0025)
    got = fz.near_moving(pos, radius, movers, 0.0024, 0.0047)
    assert np.array_equal(got, brute_near(pos, radius, movers, 0.0024, 0.0047))
    assert got[500:].any() and got[:500].any()


def test_near_moving_with_nan_and_infinite_movers_still_finds_the_others():
    movers = np.array([[np.nan, 0.0], [0.3, 0.2], [np.inf, 0.1], [0.0, -np.inf]])
    pos = np.array([[0.305, 0.2], [0.5, 0.5], [0.0, 0.0]])
    assert fz.near_moving(pos, np.full(3, 0.002), movers, 0.002, 0.0047).tolist() == [True, False, False]
    assert not fz.near_moving(pos, np.full(3, 0.002), movers[[0, 2, 3]], 0.002, 0.0047).any()


def test_near_moving_measures_surface_gaps():
    pos = np.array([[0.0, 0.0], [0.011, 0.0], [0.02, 0.0]])
    radius = np.full(3, 0.002)
    movers = np.array([[0.0, 0.006]])  # 2 mm from grain 0's surface (mover radius 2 mm)
    assert fz.near_moving(pos, radius, movers, 0.002, skin=0.0025).tolist() == [True, False, False]
    assert fz.near_moving(pos, radius, movers, 0.002, skin=0.0015).tolist() == [False, False, False]
    assert fz.near_moving(pos, radius, np.zeros((0, 2)), 0.002, 1.0).tolist() == [False] * 3


def test_pair_sums_do_not_depend_on_the_order_of_the_rows():
    rng = np.random.default_rng(0)
    i = rng.integers(-1, 12, 500)
    f = rng.normal(size=(500, 2)) * 10.0 ** rng.uniform(-8, -2, (500, 1))
    F, L = fz.pair_sums(10, i, f)
    p = rng.permutation(500)
    F2, L2 = fz.pair_sums(10, i[p], f[p])
    assert np.array_equal(F, F2) and np.array_equal(L, L2)
    ok = (i >= 0) & (i < 10)
    assert F[3] == pytest.approx(f[ok & (i == 3)].sum(axis=0), abs=1e-13)
    assert L[3] == pytest.approx(np.hypot(*f[ok & (i == 3)].T).sum(), abs=1e-13)


def test_held_contacts_hold_static_pairs_and_drop_them_when_an_end_wakes():
    h = fz.HeldContacts(4)
    # contacts: 0-1, 1-2, 0-wall, 2-intruder (body 4), directed both ways where both are ours
    i = np.array([0, 1, 1, 2, 0, 2, 4])
    j = np.array([1, 0, 2, 1, -1, 4, 2])
    f = np.array([[0, 1], [0, -1], [1, 0], [-1, 0], [0, 2], [0, 3], [0, -3]], float)
    frozen = np.array([True, True, False, False])
    h.update(frozen, i, j, f)
    F, L = h.sums()
    # 0 holds its contact with 1 (frozen) and the wall; 1 holds 0; nothing with 2 (dynamic) or the intruder
    assert F.tolist() == [[0, 3], [0, -1], [0, 0], [0, 0]] and L.tolist() == [3, 1, 0, 0]
    h.update(frozen, i, j, f * 5)  # already held: kept at the freeze value
    assert np.array_equal(h.sums()[0], F)
    h.update(np.array([True, False, False, False]), i, j, f)  # 1 wakes: both directions of 0-1 go
    assert h.sums()[0].tolist() == [[0, 2], [0, 0], [0, 0], [0, 0]]


class StubEngine(Engine):
    """Two grains stacked on the floor, the contact forces set by hand (a stand-in for
    the engines' bulk reads; pymunk's kind: it does not report contacts between two
    static bodies)."""

    name = "stub"
    supports_freezing = True
    computes_frozen_contacts = False

    def __init__(self, m):
        self.bed_count, self.dt, self.time, self.steps = 2, 1e-4, 0.0, 0
        self.m = m
        self._frozen = np.zeros(2, bool)
        self.extra = np.zeros(2)  # an external push on grain 1 (top), N

    def all_contacts(self):
        w = self.m * G
        top = np.array([0.0, w]) + self.extra  # grain 0 holds up grain 1 (plus the push)
        return (np.array([1, 0, 0]), np.array([0, 1, -1]), np.array([top, -top, top + [0.0, w]]))

    def contact_pairs(self):
        i, j, f = self.all_contacts()
        static = np.append(self._frozen, True)
        live = ~(static[i] & static[j])
        return i[live], j[live], f[live]

    @property
    def frozen(self):
        return self._frozen.copy()

    def set_frozen(self, mask):
        self._frozen = np.asarray(mask, bool).copy()

    def state(self, bed=False):
        return State(
            self.time,
            self.steps,
            np.array([[1.0, 1.0]]),
            np.zeros((1, 2)),
            np.array([[0.0, 0.0], [0.0, 0.01]]),
            np.zeros((2, 2)),
        )


def test_rule_freezes_a_resting_stack_and_holds_its_contacts():
    m = 1e-3
    skip = Skipping(freeze_bed=True, wake_allowance=0.0, margin=0.0, freeze_after_s=0.0, skin_m=0.0)
    limit = 0.1 * m * G  # a constant glass limit of a tenth of the weight
    eng = StubEngine(m)
    rule = fz.FreezeRule(skip, np.full(2, limit), np.zeros(2), np.full(2, m), np.full(2, 0.005), 0.005, G)
    assert rule.check(eng).tolist() == [True, True]
    # frozen: Chipmunk reports nothing between them; the held contacts keep both in balance
    assert rule.check(eng).tolist() == [True, True]
    assert len(eng.contact_pairs()[0]) == 0 and rule.held.sums()[1].tolist() == pytest.approx([3 * m * G, m * G])


def test_rule_sees_a_push_from_a_dynamic_body_and_wakes_only_the_grain_it_loads():
    m = 1e-3
    skip = Skipping(freeze_bed=True, wake_allowance=0.0, margin=0.0, freeze_after_s=0.0, skin_m=0.0)
    limit = 0.1 * m * G
    eng = StubEngine(m)
    rule = fz.FreezeRule(skip, np.full(2, limit), np.zeros(2), np.full(2, m), np.full(2, 0.005), 0.005, G)
    eng.set_frozen(np.array([True, False]))  # the bottom grain frozen, the top one dynamic
    rule.held.update(eng.frozen, *eng.all_contacts())
    assert rule.check(eng).tolist() == [True, True]  # the top one rests: it joins
    eng.set_frozen(np.array([True, False]))  # wake the top one by hand and push it sideways
    rule.held.update(eng.frozen, *eng.all_contacts())
    eng.extra = np.array([3.0 * limit, 0.0])  # its contact pushes the bottom one by 3 limits
    new = rule.check(eng)
    assert not new[0] and rule.wakes == 1


def test_glass_none_freezes_nothing():
    eng = StubEngine(1e-3)
    rule = fz.FreezeRule(
        Skipping(freeze_bed=True), np.zeros(2), np.zeros(2), np.full(2, 1e-3), np.full(2, 0.005), 0.005, G
    )
    assert not rule.active and rule.check(eng).tolist() == [False, False]


def test_base_engine_refuses_freezing_by_name():
    class Plain(Engine):
        name = "plain"

    with pytest.raises(NotImplementedError, match="plain engine cannot freeze"):
        Plain().attach_freezer(None, 1)
    with pytest.raises(NotImplementedError, match="plain engine cannot freeze"):
        Plain().bed_loads()


def test_an_unset_margin_is_the_engines():
    """skip.margin None: the engine's freeze_margin (pymunk 0.02, reference 0); the top grain,
    pushed sideways by half its glass limit, is held with a margin of 0.4 but not of 0.6."""
    m = 1e-3
    limit = 0.1 * m * G
    skip = Skipping(freeze_bed=True, wake_allowance=0.0, freeze_after_s=0.0, skin_m=0.0)
    assert skip.margin is None
    for engine_margin, top_freezes in ((0.4, True), (0.6, False)):
        eng = StubEngine(m)
        eng.freeze_margin = engine_margin
        eng.extra = np.array([0.5 * limit, 0.0])
        rule = fz.FreezeRule(skip, np.full(2, limit), np.zeros(2), np.full(2, m), np.full(2, 0.005), 0.005, G)
        assert rule.check(eng).tolist() == [True, top_freezes]


def test_a_grain_on_two_walls_holds_both_contacts_whatever_their_order():
    """Both wall rows of a corner grain have j = -1: the held force is their sum, the same
    for either listing order (Chipmunk lists arbiters in memory-address order, which
    changes from process to process)."""
    frozen = np.array([True, True])
    i, j = np.array([0, 0, 1]), np.array([-1, -1, -1])
    f = np.array([[0.0, 3e-4], [-2e-4, 1e-5], [0.0, 1e-4]])
    sums = []
    for order in ([0, 1, 2], [1, 0, 2]):
        held = fz.HeldContacts(2)
        held.update(frozen, i[order], j[order], f[order])
        sums.append(held.sums())
    F, L = sums[0]
    assert np.allclose(F[0], f[0] + f[1], rtol=0, atol=1e-14) and np.allclose(F[1], f[2], atol=1e-14)
    assert np.array_equal(sums[0][0], sums[1][0]) and np.array_equal(sums[0][1], sums[1][1])
