"""Tests of pymgran.render.discs: the numba sprite kernel against the numpy reference."""

import numpy as np
import pytest
from test_render_raster import dark_centroid

from pymgran.render import DEFAULT_LOOK, View, rasterize


def test_fast_kernel_matches_numpy_reference():
    rng = np.random.default_rng(3)
    v = View(0.0, 0.0, 0.12, 0.1, 240, 200)  # 2 px/mm
    n = 300
    # centres on the 1/4-px grid and radii on the 1/8-px grid: sprites are exact
    pos = np.column_stack([rng.integers(0, 240 * 4, n) / 4 / 2000, rng.integers(0, 200 * 4, n) / 4 / 2000])
    radius = rng.integers(30, 60, n) / 8 / 2000
    kind = rng.integers(0, 4, n).astype(np.uint8)
    ref = rasterize(pos, radius, kind, v, backend="numpy").astype(int)
    fast = rasterize(pos, radius, kind, v, backend="numba").astype(int)
    # tolerance: 1 grey level on < 1 % of the pixels (float32 sprites vs float64 maths)
    assert np.abs(fast - ref).max() <= 1
    assert (fast != ref).mean() < 0.01
    # arbitrary positions: sprite quantisation (1/4 px) moves a bead by <= 1/8 px
    bg = np.array(DEFAULT_LOOK.background, float).mean()
    rows, cols = np.mgrid[0:200, 0:240] + 0.5
    for xy in rng.uniform(0.01, 0.09, (10, 2)):
        img = rasterize(xy[None], [0.00235], [3], v, backend="numba").astype(float).mean(axis=2)
        wgt = bg - img
        u, vv = v.to_px(xy)
        assert (wgt * cols).sum() / wgt.sum() == pytest.approx(u, abs=0.13)
        assert (wgt * rows).sum() / wgt.sum() == pytest.approx(vv, abs=0.13)


def test_rasterize_large_discs_use_analytic_path():
    v = View(0.0, 0.0, 0.02, 0.02, 200, 200)  # 10 px/mm: a 4 mm radius is 40 px
    pos = np.array([[0.01, 0.01]])
    a = rasterize(pos, [0.004], [1], v, backend="numba").astype(int)
    b = rasterize(pos, [0.004], [1], v, backend="numpy").astype(int)
    assert np.abs(a - b).max() <= 1
    assert dark_centroid(a.astype(np.uint8)) == pytest.approx((100.0, 100.0), abs=0.3)


def test_unknown_backend_is_refused():
    v = View(0.0, 0.0, 0.02, 0.02, 20, 20)
    with pytest.raises(ValueError, match="backend must be one of numba, numpy"):
        rasterize(np.array([[0.01, 0.01]]), 0.002, [0], v, backend="analytic")


def test_solid_disc_of_the_fast_kernel_matches_the_reference():
    """Markers: opaque discs drawn by the kernel's per-pixel path, as the numpy formula draws them."""
    from pymgran.render.discs import disc_reference, draw_solid_disc

    rng = np.random.default_rng(4)
    a = rng.integers(0, 256, (40, 40, 3)).astype(np.uint8)
    b, before = a.copy(), a.copy()
    c = np.array([[30, 90, 235]], np.float32)
    one = np.ones(1, np.float32)
    tab = {"fill": c, "rim": c, "fill_alpha": one, "rim_alpha": one, "rim_frac": np.zeros(1, np.float32)}
    for u, v, r in [(10.3, 12.7, 3.7), (25.0, 25.5, 2.5), (39.2, 0.4, 6.0), (20.1, 30.9, 0.4)]:
        draw_solid_disc(a, u, v, r, (30, 90, 235))
        disc_reference(b, np.array([u]), np.array([v]), np.array([r]), np.zeros(1, np.uint8), [0], tab)
    assert (a != before).any(axis=2).sum() > 100  # drawn
    assert np.abs(a.astype(int) - b).max() <= 1  # tolerance: 1 grey level (fastmath); here they are equal
    assert tuple(a[13, 10]) == (30, 90, 235)  # the centre is the colour itself
