"""Verlet neighbour list of discs, built from a cell list (numba).

The list holds every pair (i, j), i < j, whose gap is below ``skin`` at build
time, as CSR rows: the partners of i are nbr[start[i]:start[i+1]]. Pairs of one
rigid rod (group > 0 and equal) are left out (its beads never move apart), and of
one flexible chain (group < 0 and equal) the neighbours i, i + 1 (their bond holds
them): a bent chain's other beads touch each other.
A pair that is not in the list cannot touch before some particle has moved
skin / 2 since the build, which is when the engine rebuilds.
A rebuild (``rebuild_verlet_list``) scans only the rows that can have changed: of a
particle that moved since the old build, with a moved particle in its 3 x 3 cells (a
new partner is closer than one cell) or in its old row; every other row is the old
one, copied with its constants and tangential force. Frozen grains move by exactly
zero, so a frozen far bed costs a copy, not a search, and the list is the same, bit
for bit, as a full build's.

Per pair the build also stores the contact constants (k_n, alpha, mu from the
material-pair tables, k_n = (4/3) E* sqrt(R*) with the pair's own radii,
contact.stiffness) and carries the tangential spring force of pairs that were
already in the list over from the old list (friction history survives a rebuild).

Determinism: cells are visited in a fixed order and a row's partners are sorted
by index, so the same positions give the same list.
"""

from __future__ import annotations

from collections import namedtuple

import numpy as np
from numba import njit

from ..physics.contact import stiffness

#: the list, CSR: partners of i are nbr[start[i]:start[i + 1]]; per listed pair its
#: Hertz stiffness k_n (N m^-1.5), dashpot alpha (kg/s), Coulomb mu and tangential
#: spring force ft (N, carried over rebuilds)
PairList = namedtuple("PairList", "start nbr k_n alpha mu ft")
#: material-pair tables, indexed [material_i, material_j]: E* (Pa), alpha (kg/s), mu
PairTables = namedtuple("PairTables", "e_star alpha mu")

#: more cells than this: the cells are made larger (sparse, tall worlds)
MAX_CELLS = 4_000_000
#: the cell grid never reaches further than this from the origin, m
GRID_LIMIT_M = 100.0


@njit(cache=True)
def _scan(x, rad, group, skin, cell, count, order, ncx, ncy, start, nbr, fillpos, fill, dirty):
    n = x.shape[0]
    for i in range(n):
        if not dirty[i]:
            continue
        ci = cell[i]
        cx0 = ci % ncx
        cy0 = ci // ncx
        for cy in range(max(cy0 - 1, 0), min(cy0 + 2, ncy)):
            for cx in range(max(cx0 - 1, 0), min(cx0 + 2, ncx)):
                c = cy * ncx + cx
                for q in range(count[c], count[c + 1]):
                    j = order[q]
                    if j <= i:
                        continue
                    g = group[i]
                    if g != 0 and g == group[j] and (g > 0 or j == i + 1):
                        continue
                    dx = x[j, 0] - x[i, 0]
                    dy = x[j, 1] - x[i, 1]
                    lim = rad[i] + rad[j] + skin
                    if dx * dx + dy * dy < lim * lim:
                        if fill:
                            nbr[fillpos[i]] = j
                            fillpos[i] += 1
                        else:
                            start[i + 1] += 1


@njit(cache=True)
def build_verlet_list(x, rad, group, mat, skin, tables, old):
    """The PairList of the discs at x (m) with radii rad (m): every pair whose gap is
    below skin (m), except pairs of one rigid rod (group > 0 and equal) and neighbours
    of one flexible chain (group < 0 and equal, j = i + 1); constants from
    tables (PairTables) by material id mat; tangential forces carried over from old."""
    return _build(x, x, rad, group, mat, skin, tables, old, True)


@njit(cache=True)
def rebuild_verlet_list(x, x_old, rad, group, mat, skin, tables, old):
    """build_verlet_list's list, where old was built at positions x_old of the same
    particles: only the rows that can have changed are searched (module docstring)."""
    return _build(x, x_old, rad, group, mat, skin, tables, old, False)


@njit(cache=True)
def _dirty_rows(x, x_old, old, cell, ncx, ncy):
    """Rows to search: a particle that moved, with a moved one in its 3 x 3 cells or in its old row."""
    n = x.shape[0]
    moved = np.empty(n, np.bool_)
    hot = np.zeros(ncx * ncy, np.bool_)
    for i in range(n):
        moved[i] = x[i, 0] != x_old[i, 0] or x[i, 1] != x_old[i, 1]
        if moved[i]:
            hot[cell[i]] = True
    dirty = moved.copy()
    for i in range(n):
        if dirty[i]:
            continue
        cx0 = cell[i] % ncx
        cy0 = cell[i] // ncx
        for cy in range(max(cy0 - 1, 0), min(cy0 + 2, ncy)):
            for cx in range(max(cx0 - 1, 0), min(cx0 + 2, ncx)):
                if hot[cy * ncx + cx]:
                    dirty[i] = True
        if not dirty[i]:
            for k in range(old.start[i], old.start[i + 1]):
                if moved[old.nbr[k]]:
                    dirty[i] = True
                    break
    return dirty


@njit(cache=True)
def _build(x, x_old, rad, group, mat, skin, tables, old, full):
    n = x.shape[0]
    rmax = 0.0
    xmin, xmax, ymin, ymax = np.inf, -np.inf, np.inf, -np.inf
    for i in range(n):
        rmax = max(rmax, rad[i])
        # the grid spans the particles within GRID_LIMIT_M of the origin; any others
        # (a run gone unstable: the stability guard reports it) fall into the edge cells
        px, py = x[i, 0], x[i, 1]
        if abs(px) <= GRID_LIMIT_M and abs(py) <= GRID_LIMIT_M:
            xmin = min(xmin, px)
            xmax = max(xmax, px)
            ymin = min(ymin, py)
            ymax = max(ymax, py)
    cs = 2.0 * rmax + skin
    if not xmax >= xmin:  # no particle inside the limits
        xmin, xmax, ymin, ymax = 0.0, 0.0, 0.0, 0.0
    ncx = int((xmax - xmin) / cs) + 1
    ncy = int((ymax - ymin) / cs) + 1
    while ncx * ncy > MAX_CELLS:
        cs *= 2.0
        ncx = int((xmax - xmin) / cs) + 1
        ncy = int((ymax - ymin) / cs) + 1
    ncell = ncx * ncy
    cell = np.empty(n, np.int64)
    count = np.zeros(ncell + 1, np.int64)
    for i in range(n):
        fx = (x[i, 0] - xmin) / cs
        fy = (x[i, 1] - ymin) / cs
        cx = 0 if not fx > 0.0 else (ncx - 1 if fx >= ncx else int(fx))
        cy = 0 if not fy > 0.0 else (ncy - 1 if fy >= ncy else int(fy))
        c = cy * ncx + cx
        cell[i] = c
        count[c + 1] += 1
    for c in range(ncell):
        count[c + 1] += count[c]
    order = np.empty(n, np.int64)
    fill = count[:-1].copy()
    for i in range(n):  # counting sort: particles of a cell in increasing index
        order[fill[cell[i]]] = i
        fill[cell[i]] += 1
    old_start, old_nbr, old_ft = old.start, old.nbr, old.ft
    n_old = old_start.shape[0] - 1
    if full or n_old != n:
        dirty = np.ones(n, np.bool_)
    else:
        dirty = _dirty_rows(x, x_old, old, cell, ncx, ncy)
    # two passes: count the partners of each i, then fill (rows not dirty: the old ones)
    start = np.zeros(n + 1, np.int64)
    for i in range(n):
        if not dirty[i]:
            start[i + 1] = old_start[i + 1] - old_start[i]
    dummy = np.empty(0, np.int64)
    _scan(x, rad, group, skin, cell, count, order, ncx, ncy, start, dummy, dummy, False, dirty)
    for i in range(n):
        start[i + 1] += start[i]
    nbr = np.empty(start[n], np.int64)
    fillpos = start[:-1].copy()
    _scan(x, rad, group, skin, cell, count, order, ncx, ncy, start, nbr, fillpos, True, dirty)
    m = start[n]
    kn = np.empty(m)
    al = np.empty(m)
    mu = np.empty(m)
    ft = np.zeros(m)
    for i in range(n):
        a, b = start[i], start[i + 1]
        if not dirty[i]:
            q0 = old_start[i]
            for k in range(a, b):
                nbr[k] = old_nbr[q0 + k - a]
                kn[k] = old.k_n[q0 + k - a]
                al[k] = old.alpha[q0 + k - a]
                mu[k] = old.mu[q0 + k - a]
                ft[k] = old_ft[q0 + k - a]
            continue
        insertion_sort(nbr, a, b)  # rows hold a handful of partners
        for k in range(a, b):
            j = nbr[k]
            mi, mj = mat[i], mat[j]
            rs = rad[i] * rad[j] / (rad[i] + rad[j])
            kn[k] = stiffness(tables.e_star[mi, mj], rs)
            al[k] = tables.alpha[mi, mj]
            mu[k] = tables.mu[mi, mj]
            if i < n_old:
                for q in range(old_start[i], old_start[i + 1]):
                    if old_nbr[q] == j:
                        ft[k] = old_ft[q]
                        break
    return PairList(start, nbr, kn, al, mu, ft)


@njit(cache=True, inline="always")
def insertion_sort(a, lo, hi):
    """Sort a[lo:hi] in place, ascending (stable; the right sort for the handful of entries of
    one row: a Verlet-list row here, a body's contact impulses in chipmunk_kernel)."""
    for k in range(lo + 1, hi):
        v = a[k]
        q = k - 1
        while q >= lo and a[q] > v:
            a[q + 1] = a[q]
            q -= 1
        a[q + 1] = v


def empty_pair_list() -> PairList:
    """A list of no pairs (the `old` of a first build)."""
    return PairList(np.zeros(1, np.int64), np.zeros(0, np.int64), np.zeros(0), np.zeros(0), np.zeros(0), np.zeros(0))
