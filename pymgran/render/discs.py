"""Drawing anti-aliased shaded discs (the beads) into a uint8 RGB image.

A disc of pixel radius ``r`` at continuous pixel coordinates ``(cx, cy)`` covers
a pixel whose centre is at distance ``d`` by ``cov = clip(r + 0.5 - d, 0, 1)``
(times ``2 r`` when ``r < 0.5``) and is shaded with the rim weight
``w = smoothstep((d - r (1 - rim_frac)) / (r rim_frac))``: colour ``fill + (rim -
fill) w``, opacity ``a = (fill_alpha + (rim_alpha - fill_alpha) w) cov``,
composited "over" the image: ``out = out (1 - a) + colour a``, rounded to uint8.

Two implementations: :func:`disc_reference`, that formula in numpy, one disc at
a time (slow, exact); and the numba kernel (``backend="numba"``, the default):
discs up to ``SPRITE_MAX_R`` = 16 px radius are blitted from precomputed sprites
(radius quantised to 1/``RADIUS_Q`` = 1/8 px, centre to 1/``SUB_Q`` = 1/4 px,
so a bead is placed within 1/8 px) stored as ``1 - a`` and premultiplied
``colour a``; larger discs, and the overlay's opaque marker dots
(:func:`draw_solid_disc`), are shaded per pixel by the formula.  On the sprite
grid the two agree within 1 grey level (tests/render/test_render_discs.py).
"""

from __future__ import annotations

import math
import weakref

import numba
import numpy as np

from .look import Look

__all__ = [
    "draw_discs",
    "TileRedraw",
    "draw_solid_disc",
    "disc_reference",
    "BACKENDS",
    "SUB_Q",
    "RADIUS_Q",
    "SPRITE_MAX_R",
]

BACKENDS = ("numba", "numpy")
SUB_Q = 4  # sub-pixel offset quantum: 1/4 px (position error <= 1/8 px)
RADIUS_Q = 8  # radius quantum: 1/8 px
SPRITE_MAX_R = 16  # px; larger discs use the analytic path


def _shade(dx: np.ndarray, dy: np.ndarray, r: float, style_k: tuple) -> tuple[np.ndarray, np.ndarray]:
    """Opacity (h, w) and colour (h, w, 3) of a disc at pixel offsets dx, dy."""
    fill, rim, fa, ra, rf = style_k
    d = np.sqrt(dy[:, None] ** 2 + dx[None, :] ** 2, dtype=np.float64)
    cov = np.clip(r + 0.5 - d, 0.0, 1.0)
    if r < 0.5:
        cov *= 2.0 * r
    rin = r * (1.0 - rf)
    rimw = r - rin
    if rimw > 0:
        w = np.clip((d - rin) / rimw, 0.0, 1.0)
        w = w * w * (3.0 - 2.0 * w)
    else:
        w = np.zeros_like(d)
    a = (fa + (ra - fa) * w) * cov
    col = fill[None, None, :] + (rim - fill)[None, None, :] * w[..., None]
    return a, col


def _style_k(tab: dict, k: int) -> tuple:
    return (
        tab["fill"][k].astype(np.float64),
        tab["rim"][k].astype(np.float64),
        float(tab["fill_alpha"][k]),
        float(tab["rim_alpha"][k]),
        float(tab["rim_frac"][k]),
    )


def _disc_box(cx: float, cy: float, r: float) -> tuple:
    """The pixel box [x0, x1) x [y0, y1) a disc of radius r px at (cx, cy) may touch (coverage
    reaches r + 0.5 px from its centre), unclipped: (x0, x1, y0, y1)."""
    ro = r + 0.5
    return int(math.floor(cx - ro)), int(math.ceil(cx + ro)), int(math.floor(cy - ro)), int(math.ceil(cy + ro))


_disc_box_nb = numba.njit(cache=True, inline="always")(_disc_box)


def disc_reference(img, u, v, rpx, kind, order, tab) -> None:
    """The numpy reference: the shading formula, one disc at a time (``order``: indices to draw)."""
    H, W = img.shape[0], img.shape[1]
    for i in order:
        r = float(rpx[i])
        cx = float(u[i])
        cy = float(v[i])
        if not (r > 0.0) or not math.isfinite(cx) or not math.isfinite(cy):
            continue
        x0, x1, y0, y1 = _disc_box(cx, cy, r)
        x0, x1, y0, y1 = max(x0, 0), min(x1, W), max(y0, 0), min(y1, H)
        if x0 >= x1 or y0 >= y1:
            continue
        dx = np.arange(x0, x1) + (0.5 - cx)
        dy = np.arange(y0, y1) + (0.5 - cy)
        a, col = _shade(dx, dy, r, _style_k(tab, int(kind[i])))
        patch = img[y0:y1, x0:x1].astype(np.float64)
        a3 = a[..., None]
        img[y0:y1, x0:x1] = (patch * (1.0 - a3) + col * a3 + 0.5).astype(np.uint8)


class _SpriteBank:
    """Precomputed disc sprites of one Look, grown on demand.

    ``lut[kind, rq]`` is the index of the first of the SUB_Q**2 sprites of
    kind ``kind`` and radius ``rq / RADIUS_Q`` px (-1: not built yet).  Sprite
    ``s`` is a (P, 3P) block of the flat pools starting at ``off[s]`` with
    ``P = side[s]`` and half-width ``half[s]``; its row ``ky`` is visible only
    over pixel columns ``span[row_off[s] + ky]`` (start, stop); sprite ``base + qy*SUB_Q +
    qx`` is the disc centred at ``(half + qx/SUB_Q, half + qy/SUB_Q)`` in
    sprite pixel coordinates.
    """

    def __init__(self, look: Look) -> None:
        self.tab = look.tables
        self.lut = np.full((len(self.tab["defined"]), SPRITE_MAX_R * RADIUS_Q + 1), -1, np.int64)
        self.off = np.zeros(0, np.int64)
        self.side = np.zeros(0, np.int64)
        self.half = np.zeros(0, np.int64)
        self.row_off = np.zeros(0, np.int64)
        self.span = np.zeros((0, 2), np.int64)
        self.inv_a = np.zeros(0, np.float32)
        self.col_a = np.zeros(0, np.float32)

    def ensure(self, kinds: np.ndarray, rqs: np.ndarray) -> None:
        need = self.lut[kinds, rqs] < 0
        if not need.any():
            return
        pairs = np.unique(np.stack([kinds[need].astype(np.int64), rqs[need].astype(np.int64)], 1), axis=0)
        offs, sides, halves, ias, cas, row_offs, spans = [], [], [], [], [], [], []
        pos = int(self.inv_a.size)
        n_rows = int(self.span.shape[0])
        n_sprites = int(self.off.size)
        for k, rq in pairs:
            r = rq / RADIUS_Q
            half = int(math.ceil(r + 1.0))
            P = 2 * half + 1
            style = _style_k(self.tab, int(k))
            self.lut[k, rq] = n_sprites
            for qy in range(SUB_Q):
                for qx in range(SUB_Q):
                    fx, fy = qx / SUB_Q, qy / SUB_Q
                    dx = np.arange(P) - half + 0.5 - fx
                    dy = np.arange(P) - half + 0.5 - fy
                    a, col = _shade(dx, dy, r, style)
                    ia = np.repeat(1.0 - a, 3, axis=1)  # (P, 3P)
                    ca = (col * a[..., None]).reshape(P, 3 * P)  # (P, 3P)
                    vis = a > 0.0
                    cols = np.arange(P)
                    lo = np.where(vis.any(1), np.where(vis, cols, P).min(1), 0)
                    hi = np.where(vis.any(1), np.where(vis, cols + 1, 0).max(1), 0)
                    spans.append(np.stack([lo, hi], 1))
                    row_offs.append(n_rows)
                    n_rows += P
                    offs.append(pos)
                    sides.append(P)
                    halves.append(half)
                    ias.append(ia.astype(np.float32).ravel())
                    cas.append(ca.astype(np.float32).ravel())
                    pos += 3 * P * P
                    n_sprites += 1
        self.off = np.concatenate([self.off, np.asarray(offs, np.int64)])
        self.side = np.concatenate([self.side, np.asarray(sides, np.int64)])
        self.half = np.concatenate([self.half, np.asarray(halves, np.int64)])
        self.row_off = np.concatenate([self.row_off, np.asarray(row_offs, np.int64)])
        self.span = np.concatenate([self.span] + [sp.astype(np.int64) for sp in spans])
        self.inv_a = np.concatenate([self.inv_a] + ias)
        self.col_a = np.concatenate([self.col_a] + cas)


_BANKS: "weakref.WeakKeyDictionary[Look, _SpriteBank]" = weakref.WeakKeyDictionary()


def _bank(look: Look) -> _SpriteBank:
    b = _BANKS.get(look)
    if b is None:
        b = _SpriteBank(look)
        _BANKS[look] = b
    return b


@numba.njit(cache=True, nogil=True, fastmath=True, boundscheck=False)
def _analytic_disc_nb(img2, cx, cy, r, k, fill, rim, fa, ra, rf, x_lo, x_hi, y_lo, y_hi):  # pragma: no cover
    """The formula per pixel, over the pixels of columns [x_lo, x_hi) and rows [y_lo, y_hi) only."""
    x0, x1, y0, y1 = _disc_box_nb(cx, cy, r)
    x0, x1, y0, y1 = max(x0, x_lo), min(x1, x_hi), max(y0, y_lo), min(y1, y_hi)
    if x0 >= x1 or y0 >= y1:
        return
    ro = r + 0.5
    ro2 = ro * ro
    small = 2.0 * r if r < 0.5 else 1.0
    rin = r * (1.0 - rf[k])
    rimw = r - rin
    inv_rimw = 1.0 / rimw if rimw > 0.0 else 0.0
    f0, f1, f2 = fill[k, 0], fill[k, 1], fill[k, 2]
    g0, g1, g2 = rim[k, 0] - f0, rim[k, 1] - f1, rim[k, 2] - f2
    fak = fa[k]
    dak = ra[k] - fak
    for y in range(y0, y1):
        dy = y + 0.5 - cy
        dy2 = dy * dy
        for x in range(x0, x1):
            dx = x + 0.5 - cx
            d2 = dx * dx + dy2
            if d2 >= ro2:
                continue
            d = math.sqrt(d2)
            cov = ro - d
            if cov > 1.0:
                cov = 1.0
            cov *= small
            w = (d - rin) * inv_rimw
            if w < 0.0:
                w = 0.0
            elif w > 1.0:
                w = 1.0
            w = w * w * (3.0 - 2.0 * w)
            a = (fak + dak * w) * cov
            b = 1.0 - a
            j = 3 * x
            img2[y, j] = np.uint8(img2[y, j] * b + (f0 + g0 * w) * a + 0.5)
            img2[y, j + 1] = np.uint8(img2[y, j + 1] * b + (f1 + g1 * w) * a + 0.5)
            img2[y, j + 2] = np.uint8(img2[y, j + 2] * b + (f2 + g2 * w) * a + 0.5)


@numba.njit(cache=True, nogil=True, boundscheck=False)
def _footprints_nb(u, v, rpx, base, sub_q, side, half, foot):  # pragma: no cover - jitted
    """Where each disc lands: ``foot[i] = (s, c0, r0, c1, r1)``, its sprite (-1: per pixel,
    -2: not drawn) and the pixel box [c0, c1) x [r0, r1) it may touch (unclipped)."""
    for i in range(u.shape[0]):
        cx, cy, r = u[i], v[i], rpx[i]
        if not (r > 0.0) or not (abs(cx) < 1e9) or not (abs(cy) < 1e9):  # also NaN
            foot[i, 0], foot[i, 1], foot[i, 2], foot[i, 3], foot[i, 4] = -2, 0, 0, 0, 0
            continue
        if base[i] < 0:
            x0, x1, y0, y1 = _disc_box_nb(cx, cy, r)
            foot[i, 0], foot[i, 1], foot[i, 2], foot[i, 3], foot[i, 4] = -1, x0, y0, x1, y1
            continue
        ix = int(math.floor(cx))
        iy = int(math.floor(cy))
        qx = int((cx - ix) * sub_q + 0.5)
        qy = int((cy - iy) * sub_q + 0.5)
        if qx == sub_q:
            qx = 0
            ix += 1
        if qy == sub_q:
            qy = 0
            iy += 1
        sp = base[i] + qy * sub_q + qx
        P = side[sp]
        foot[i, 0], foot[i, 1], foot[i, 2] = sp, ix - half[sp], iy - half[sp]
        foot[i, 3], foot[i, 4] = ix - half[sp] + P, iy - half[sp] + P


@numba.njit(cache=True, nogil=True, fastmath=True, boundscheck=False)
def _draw_nb(
    img2, foot, u, v, rpx, kind, order, off, side, row_off, span, inv_a, col_a, fill, rim, fa, ra, rf, dirty, tile
):  # pragma: no cover - jitted
    """Composite the discs ``order`` at footprints ``foot`` over the tiles (``tile`` px
    square) marked in ``dirty``, each clipped to each tile: blitted from its sprite, or
    shaded per pixel by the formula (sprite -1).  One tile over the image draws it all."""
    H = img2.shape[0]
    W = img2.shape[1] // 3
    for ii in range(order.shape[0]):
        i = order[ii]
        s = foot[i, 0]
        if s == -2:
            continue
        c0, r0 = foot[i, 1], foot[i, 2]
        bx0, by0, bx1, by1 = max(c0, 0), max(r0, 0), min(foot[i, 3], W), min(foot[i, 4], H)
        if bx0 >= bx1 or by0 >= by1:
            continue
        for ty in range(by0 // tile, (by1 - 1) // tile + 1):
            tx, tx_end = bx0 // tile, (bx1 - 1) // tile
            while tx <= tx_end:  # each run of dirty tiles in this row of tiles is one clip
                if not dirty[ty, tx]:
                    tx += 1
                    continue
                t0 = tx
                while tx < tx_end and dirty[ty, tx + 1]:
                    tx += 1
                x_lo, x_hi = t0 * tile, min((tx + 1) * tile, W)
                y_lo, y_hi = ty * tile, min((ty + 1) * tile, H)
                tx += 1
                if s == -1:
                    _analytic_disc_nb(img2, u[i], v[i], rpx[i], kind[i], fill, rim, fa, ra, rf, x_lo, x_hi, y_lo, y_hi)
                    continue
                P = side[s]
                j0 = 0 if c0 >= x_lo else x_lo - c0
                j1 = P if c0 + P <= x_hi else x_hi - c0
                k0 = 0 if r0 >= y_lo else y_lo - r0
                k1 = P if r0 + P <= y_hi else y_hi - r0
                o = off[s]
                stride = 3 * P
                ro = row_off[s]
                for ky in range(k0, k1):
                    lo = span[ro + ky, 0]
                    hi = span[ro + ky, 1]
                    if lo < j0:
                        lo = j0
                    if hi > j1:
                        hi = j1
                    if lo >= hi:
                        continue
                    so = o + ky * stride
                    dst = img2[r0 + ky, 3 * (c0 + lo) : 3 * (c0 + hi)]
                    ia = inv_a[so + 3 * lo : so + 3 * hi]
                    ca = col_a[so + 3 * lo : so + 3 * hi]
                    for jj in range(dst.shape[0]):
                        dst[jj] = np.uint8(dst[jj] * ia[jj] + ca[jj] + np.float32(0.5))


@numba.njit(cache=True, nogil=True, boundscheck=False)
def _mark_nb(dirty, tile, W, H, c0, r0, c1, r1):  # pragma: no cover - jitted
    c0, r0, c1, r1 = max(c0, 0), max(r0, 0), min(c1, W), min(r1, H)
    if c0 < c1 and r0 < r1:
        for ty in range(r0 // tile, (r1 - 1) // tile + 1):
            for tx in range(c0 // tile, (c1 - 1) // tile + 1):
                dirty[ty, tx] = True


@numba.njit(cache=True, nogil=True, boundscheck=False)
def _changed_nb(img2, ground2, foot, new, uv, u, v, dirty, tile):  # pragma: no cover - jitted
    """Mark dirty every tile a changed footprint touches (``foot``, centres ``uv``: what
    ``img2`` holds; ``new``: at ``u``, ``v``; per-pixel discs compare centres), take the
    new ones into ``foot``/``uv``, and copy ``ground2`` into the dirty tiles.  Returns their count."""
    H = img2.shape[0]
    W = img2.shape[1] // 3
    for i in range(foot.shape[0]):
        s = new[i, 0]
        if (
            s == foot[i, 0]
            and new[i, 1] == foot[i, 1]
            and new[i, 2] == foot[i, 2]
            and (s != -1 or (u[i] == uv[i, 0] and v[i] == uv[i, 1]))
        ):
            continue
        if foot[i, 0] != -2:
            _mark_nb(dirty, tile, W, H, foot[i, 1], foot[i, 2], foot[i, 3], foot[i, 4])
        if s != -2:
            _mark_nb(dirty, tile, W, H, new[i, 1], new[i, 2], new[i, 3], new[i, 4])
        for k in range(5):
            foot[i, k] = new[i, k]
        uv[i, 0], uv[i, 1] = u[i], v[i]
    n_dirty = 0
    for ty in range(dirty.shape[0]):
        tx = 0
        while tx < dirty.shape[1]:  # each run of dirty tiles, row by row
            if not dirty[ty, tx]:
                tx += 1
                continue
            t0 = tx
            while tx + 1 < dirty.shape[1] and dirty[ty, tx + 1]:
                tx += 1
            n_dirty += tx + 1 - t0
            x0, x1 = 3 * t0 * tile, 3 * min((tx + 1) * tile, W)
            for y in range(ty * tile, min((ty + 1) * tile, H)):
                img2[y, x0:x1] = ground2[y, x0:x1]
            tx += 1
    return n_dirty


def _plan(rpx, kind, look: Look) -> tuple:
    """``(rpx_draw, base, bank)``: each disc's first sprite (-1: shaded per pixel) in the
    look's sprite bank (grown as needed); sprites are drawn at the quantised radius."""
    bank = _bank(look)
    with np.errstate(invalid="ignore"):
        rq = np.rint(np.nan_to_num(rpx, nan=0.0, posinf=1e9) * RADIUS_Q)
    ok = (rq <= SPRITE_MAX_R * RADIUS_Q) & (rq >= 0)
    rq = np.where(ok, rq, 0).astype(np.int64)
    kk = kind.astype(np.int64)
    bank.ensure(kk[ok], rq[ok])
    return np.where(ok, rq / RADIUS_Q, rpx), np.where(ok, bank.lut[kk, rq], -1), bank


def _draw(img2, foot, u, v, rpx_draw, kind, order, bank, tab, dirty, tile) -> None:
    _draw_nb(
        img2,
        foot,
        u,
        v,
        rpx_draw,
        kind,
        order,
        bank.off,
        bank.side,
        bank.row_off,
        bank.span,
        bank.inv_a,
        bank.col_a,
        tab["fill"],
        tab["rim"],
        tab["fill_alpha"],
        tab["rim_alpha"],
        tab["rim_frac"],
        dirty,
        tile,
    )


def draw_discs(img, u, v, rpx, kind, order, look: Look, backend: str = "numba") -> None:
    """Composite discs ``order`` (indices) at pixel coordinates ``u``, ``v`` (float64), radii
    ``rpx`` px, styles ``look.tables[...][kind]`` over the C-contiguous (H, W, 3) uint8 ``img``."""
    if backend == "numpy":
        disc_reference(img, u, v, rpx, kind, order, look.tables)
        return
    if backend != "numba":
        raise ValueError(f"backend must be one of {', '.join(BACKENDS)}, got {backend!r}")
    rpx_draw, base, bank = _plan(rpx, kind, look)
    foot = np.empty((u.shape[0], 5), np.int64)
    _footprints_nb(u, v, rpx_draw, base, SUB_Q, bank.side, bank.half, foot)
    img2 = img.reshape(img.shape[0], img.shape[1] * 3)
    _draw(img2, foot, u, v, rpx_draw, kind, order, bank, look.tables, np.ones((1, 1), np.bool_), max(img.shape[:2]))


class TileRedraw:
    """Discs drawn frame after frame into one image, redrawn only where they changed.

    The image is cut into ``tile_px`` square tiles; a tile is redrawn (``ground`` copied
    in, then every disc overlapping it, in ``order``, clipped to it) when a disc's
    footprint (sprite and pixel offset, or centre for per-pixel discs) touching it
    changed, appeared or vanished, or when :meth:`touch` marked it.  Every pixel sees
    the same composite operations as a full redraw, so the image equals
    :func:`draw_discs` over ``ground`` exactly.  ``dirty`` holds the tiles redrawn by
    the last :meth:`draw`, ``pending`` those marked for the next.
    """

    def __init__(self, ground: np.ndarray, rpx, kind, order, look: Look, tile_px: int = 16) -> None:
        if not (ground.ndim == 3 and ground.shape[2] == 3 and ground.dtype == np.uint8):
            raise ValueError(f"ground must be a uint8 (H, W, 3) image, got {ground.dtype} {ground.shape}")
        if int(tile_px) < 1:
            raise ValueError(f"tile_px must be >= 1, got {tile_px!r}")
        self.tile = int(tile_px)
        H, W = ground.shape[:2]
        self.ground = np.ascontiguousarray(ground)
        self.img = self.ground.copy()
        self.kind = np.ascontiguousarray(kind, dtype=np.uint8)
        self.order = np.ascontiguousarray(order, dtype=np.int64)
        self.tab = look.tables
        self.rpx, self.base, self.bank = _plan(np.asarray(rpx, np.float64), self.kind, look)
        n = self.kind.shape[0]
        self.foot = np.full((n, 5), -2, np.int64)
        self._new = np.empty_like(self.foot)
        self.uv = np.zeros((n, 2), np.float64)
        self.dirty = np.ones((-(-H // self.tile), -(-W // self.tile)), np.bool_)
        self.pending = self.dirty.copy()

    def touch(self, r0: int, r1: int, c0: int, c1: int) -> None:
        """Have the next :meth:`draw` redraw rows [r0, r1) x columns [c0, c1) (e.g. under an overlay)."""
        H, W = self.img.shape[:2]
        _mark_nb(self.pending, self.tile, W, H, int(c0), int(r0), int(c1), int(r1))

    def draw(self, u, v) -> np.ndarray:
        """The image with the discs at pixel coordinates ``u``, ``v`` (float64); returns it (owned)."""
        u = np.ascontiguousarray(u, np.float64)
        v = np.ascontiguousarray(v, np.float64)
        self.dirty[...] = self.pending
        self.pending[...] = False
        H, W = self.img.shape[:2]
        img2 = self.img.reshape(H, W * 3)
        _footprints_nb(u, v, self.rpx, self.base, SUB_Q, self.bank.side, self.bank.half, self._new)
        if _changed_nb(img2, self.ground.reshape(H, W * 3), self.foot, self._new, self.uv, u, v, self.dirty, self.tile):
            _draw(img2, self.foot, u, v, self.rpx, self.kind, self.order, self.bank, self.tab, self.dirty, self.tile)
        return self.img


def draw_solid_disc(img, u: float, v: float, r: float, rgb) -> None:
    """One opaque anti-aliased disc of colour ``rgb``, radius ``r`` px, at pixel coordinates
    ``(u, v)`` (the formula with fill = rim, opacity 1), by the numba kernel's per-pixel path."""
    c = np.asarray(rgb, np.float32).reshape(1, 3)
    one = np.ones(1, np.float32)
    img2 = img.reshape(img.shape[0], img.shape[1] * 3)
    _analytic_disc_nb(
        img2, float(u), float(v), float(r), 0, c, c, one, one, np.zeros(1, np.float32), 0, img.shape[1], 0, img.shape[0]
    )
