"""engines/neighbours.py: the Verlet list against a brute-force pair search."""

import math

import numpy as np
import pytest

from pymgran.engines.neighbours import MAX_CELLS, PairTables, build_verlet_list, empty_pair_list, rebuild_verlet_list
from pymgran.physics.contact import hertz_stiffness

TABLES = PairTables(
    e_star=np.array([[2.7e6, 5.4e6], [5.4e6, 1.1e11]]),
    alpha=np.array([[1e-2, 2e-2], [2e-2, 3e-2]]),
    mu=np.array([[0.5, 0.4], [0.4, 0.3]]),
)


def discs(n=300, seed=1, width=0.05):
    rng = np.random.default_rng(seed)
    x = rng.uniform(0, width, (n, 2))
    rad = rng.uniform(2.0e-3, 2.6e-3, n)
    mat = (rng.random(n) < 0.2).astype(np.int64)
    group = np.zeros(n, np.int64)
    group[:5] = 1  # a rigid rod: its beads are never paired
    group[5:12] = -1  # a flexible chain: only its neighbours i, i + 1 are not
    return x, rad, group, mat


def brute_force(x, rad, group, skin):
    out = set()
    for i in range(len(x)):
        for j in range(i + 1, len(x)):
            if group[i] > 0 and group[i] == group[j]:
                continue
            if group[i] < 0 and group[i] == group[j] and j == i + 1:
                continue
            if np.hypot(*(x[j] - x[i])) < rad[i] + rad[j] + skin:
                out.add((i, j))
    return out


def pairs_of(pl):
    return {(i, int(j)) for i in range(len(pl.start) - 1) for j in pl.nbr[pl.start[i] : pl.start[i + 1]]}


@pytest.mark.parametrize("skin", [0.0, 5e-4, 3e-3])
def test_the_list_is_every_pair_within_the_skin_with_its_constants(skin):
    x, rad, group, mat = discs()
    pl = build_verlet_list(x, rad, group, mat, skin, TABLES, empty_pair_list())
    assert pairs_of(pl) == brute_force(x, rad, group, skin)
    assert len(pl.start) == len(x) + 1 and pl.start[0] == 0 and pl.start[-1] == len(pl.nbr)
    for i in range(len(x)):
        row = pl.nbr[pl.start[i] : pl.start[i + 1]]
        assert np.all(np.diff(row) > 0) and np.all(row > i)  # sorted, i < j
        for k in range(pl.start[i], pl.start[i + 1]):
            j = pl.nbr[k]
            a, b = mat[i], mat[j]
            r_star = rad[i] * rad[j] / (rad[i] + rad[j])
            assert pl.k_n[k] == pytest.approx(hertz_stiffness(TABLES.e_star[a, b], r_star), rel=1e-14)
            assert pl.alpha[k] == TABLES.alpha[a, b] and pl.mu[k] == TABLES.mu[a, b]
    assert np.all(pl.ft == 0.0)


def test_no_contact_is_missed_until_something_moved_half_the_skin():
    skin = 1e-3
    x, rad, group, mat = discs(seed=2)
    pl = build_verlet_list(x, rad, group, mat, skin, TABLES, empty_pair_list())
    rng = np.random.default_rng(3)
    step = rng.normal(size=x.shape)
    step *= (0.4999 * skin / np.linalg.norm(step, axis=1))[:, None]
    assert brute_force(x + step, rad, group, 0.0) <= pairs_of(pl)


def test_tangential_force_is_carried_over_a_rebuild_and_the_build_is_deterministic():
    x, rad, group, mat = discs(seed=4)
    pl = build_verlet_list(x, rad, group, mat, 1e-3, TABLES, empty_pair_list())
    pl.ft[:] = np.arange(len(pl.ft)) + 1.0
    old = {p: f for p, f in zip(sorted(pairs_of(pl)), pl.ft)}  # rows are sorted: same order
    x2 = x + 2e-4
    x2[7] += 0.01  # one disc jumps: new partners
    new = build_verlet_list(x2, rad, group, mat, 1e-3, TABLES, pl)
    for (i, j), f in zip(sorted(pairs_of(new)), new.ft):
        assert f == old.get((i, j), 0.0)
    again = build_verlet_list(x2, rad, group, mat, 1e-3, TABLES, pl)
    for a, b in zip(new, again):
        assert np.array_equal(a, b)


def test_a_runaway_particle_and_a_tall_sparse_world_still_give_the_right_list():
    """Particles beyond GRID_LIMIT_M (a run gone unstable) or NaN fall into the edge
    cells; a world of more than MAX_CELLS cells gets larger cells."""
    x, rad, group, mat = discs(n=60, seed=5)
    x[10] = (1e9, -1e9)
    x[11] = (math.nan, 0.01)
    pl = build_verlet_list(x, rad, group, mat, 1e-3, TABLES, empty_pair_list())
    finite = np.isfinite(x).all(axis=1)
    want = {(i, j) for i, j in brute_force(np.where(finite[:, None], x, 1e12), rad, group, 1e-3)}
    assert pairs_of(pl) == want
    tall = np.array([[0.0, 0.0], [0.004, 0.0], [0.0, 90.0], [90.0, 90.0]])
    r = np.full(4, 2.35e-3)
    z = np.zeros(4, np.int64)
    assert (90.0 / (2 * 2.35e-3)) ** 2 > MAX_CELLS
    assert pairs_of(build_verlet_list(tall, r, z, z, 1e-4, TABLES, empty_pair_list())) == {(0, 1)}


def test_a_folded_chain_touches_itself_but_not_its_bonded_neighbours():
    """Seven chain beads (group -1) in a tight zigzag and a rigid rod's three (group 1):
    every chain pair but i, i + 1 within reach is listed; no rigid pair is."""
    d = 4.7e-3
    chain = np.array([[0, 0], [d, 0], [d, d], [0, d], [0, 2 * d], [d, 2 * d], [d, 3 * d]], float) + 0.01
    rigid = np.array([[0.03, 0.01], [0.03 + d, 0.01], [0.03 + 2 * d, 0.01]])
    x = np.vstack([chain, rigid])
    rad = np.full(len(x), d / 2)
    group = np.array([-1] * 7 + [1] * 3, np.int64)
    pl = build_verlet_list(x, rad, group, np.ones(len(x), np.int64), 1e-4, TABLES, empty_pair_list())
    got = pairs_of(pl)
    assert got == brute_force(x, rad, group, 1e-4)
    assert (0, 3) in got and (2, 5) in got and (3, 4) not in got and not any(i >= 7 for i, _ in got)


@pytest.mark.parametrize("seed, fraction", [(6, 0.1), (7, 0.1), (8, 0.0)])
def test_a_rebuild_that_searches_only_what_moved_is_the_full_build_bit_for_bit(seed, fraction):
    """Some discs move (one jumps, into new partners), the rest keep their positions
    exactly (frozen grains): the rebuild's arrays equal a full build's, the carried
    tangential forces included; with nothing moved it is the old list."""
    x, rad, group, mat = discs(n=600, seed=seed, width=0.08)
    pl = build_verlet_list(x, rad, group, mat, 1e-3, TABLES, empty_pair_list())
    pl.ft[:] = np.arange(len(pl.ft)) + 1.0
    rng = np.random.default_rng(seed)
    x2 = x.copy()
    moving = rng.random(len(x)) < fraction
    x2[moving] += rng.normal(0, 3e-4, (int(moving.sum()), 2))
    x2[np.flatnonzero(~moving)[-1]] += 0.02  # a disc far from its old partners
    full = build_verlet_list(x2, rad, group, mat, 1e-3, TABLES, pl)
    part = rebuild_verlet_list(x2, x, rad, group, mat, 1e-3, TABLES, pl)
    for a, b in zip(full, part):
        assert np.array_equal(a, b)
    assert pairs_of(part) == brute_force(x2, rad, group, 1e-3)
    same = rebuild_verlet_list(x, x, rad, group, mat, 1e-3, TABLES, pl)
    for a, b in zip(pl, same):
        assert np.array_equal(a, b)
