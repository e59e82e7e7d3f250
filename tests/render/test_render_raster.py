"""Tests of pymgran.render.raster (rasterize: placement, layers, styles, input checks)."""

import numpy as np
import pytest

from pymgran.render import DEFAULT_LOOK, View, rasterize


def dark_centroid(img, thresh=90):
    lum = img.astype(float) @ np.array([0.299, 0.587, 0.114])
    rows, cols = np.nonzero(lum < thresh)
    assert rows.size > 0, "no dark pixels"
    return rows.mean() + 0.5, cols.mean() + 0.5


def test_rasterize_places_bead_where_view_maps_it():
    v = View(0.0, 0.0, 0.1, 0.08, 100, 80)  # 1 px/mm
    img = rasterize(np.array([[0.03, 0.06]]), np.array([0.003]), np.array([3], np.uint8), v)
    assert img.shape == (80, 100, 3) and img.dtype == np.uint8
    row, col = dark_centroid(img)
    assert col == pytest.approx(30.0, abs=0.3)
    assert row == pytest.approx(20.0, abs=0.3)  # (0.08 - 0.06) m * 1000 px/m from the top
    # background elsewhere
    assert tuple(img[75, 95]) == DEFAULT_LOOK.background
    # y up: a bead lower in the cell appears further down the image
    img2 = rasterize(np.array([[0.03, 0.01]]), np.array([0.003]), np.array([3], np.uint8), v)
    assert dark_centroid(img2)[0] == pytest.approx(70.0, abs=0.3)


def test_bed_is_pale_translucent_and_drawn_under_intruders():
    v = View(0.0, 0.0, 0.04, 0.04, 100, 100)  # 2.5 px/mm
    look = DEFAULT_LOOK
    # the steel bead comes first in the arrays but must be drawn over the bed bead
    pos = np.array([[0.02, 0.02], [0.02, 0.02], [0.03, 0.03]])
    img = rasterize(pos, [0.00235, 0.004, 0.00235], [3, 0, 0], v, look)
    r, c = v.pixel_of((0.02, 0.02))
    assert img[r, c].astype(int).sum() < 3 * 60  # dark steel on top
    r, c = v.pixel_of((0.03, 0.03))
    centre = img[r, c].astype(int)
    bg = np.array(look.background)
    fill = np.array(look.styles[0].fill)
    assert centre.mean() > 180  # pale
    # translucent: the centre is a blend of backlight and fill, not the fill itself
    assert np.all(np.abs(centre - (0.45 * fill + 0.55 * bg)) <= 2)
    # rim darker than centre (touching beads stay distinguishable)
    rr, cc = v.pixel_of((0.03 + 0.0021, 0.03))
    assert img[rr, cc].astype(int).mean() < centre.mean() - 20


def test_kinds_are_told_apart():
    v = View(0.0, 0.0, 0.04, 0.0096, 100, 24)
    pos = np.array([[0.005, 0.005], [0.015, 0.005], [0.025, 0.005], [0.035, 0.005]])
    img = rasterize(pos, np.full(4, 0.00235), np.arange(4, dtype=np.uint8), v)
    cols = [img[v.pixel_of(p)].astype(int) for p in pos]
    lum = [c.mean() for c in cols]
    assert lum[0] > 150 and max(lum[1:]) < 100  # EPS pale, steel/magnets dark
    assert lum[3] < lum[1]  # jet near black, rigid dark grey
    assert cols[2][2] > cols[2][0] + 20  # flexible rod tinted blue
    assert len({tuple(c) for c in cols}) == 4


def test_rasterize_skips_nan_and_culls_and_checks_kinds():
    v = View(0.0, 0.0, 0.02, 0.02, 20, 20)
    img = rasterize(np.array([[np.nan, 0.01], [5.0, 5.0], [-1e12, 0.0]]), 0.002, [3, 3, 3], v)
    assert np.all(img == np.array(DEFAULT_LOOK.background, np.uint8))
    with pytest.raises(ValueError, match="style"):
        rasterize(np.zeros((1, 2)), 0.002, [7], v)
    with pytest.raises(ValueError, match="pos"):
        rasterize(np.zeros((3,)), 0.002, [0], v)
    out = np.zeros((20, 20, 3), np.uint8)
    assert rasterize(np.array([[0.01, 0.01]]), 0.002, [0], v, out=out) is out
    with pytest.raises(ValueError, match="out"):
        rasterize(np.zeros((1, 2)), 0.002, [0], v, out=np.zeros((10, 20, 3), np.uint8))
