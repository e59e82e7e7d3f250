"""Tests of pymgran.render.text (overlay: Pillow text, time stamp, scale bar, markers)."""

import numpy as np
import pytest

from pymgran.render import DEFAULT_LOOK, View, draw_overlay, rasterize
from pymgran.render import text as T


def test_overlay_time_scalebar_markers():
    v = View(0.0, 0.0, 0.3, 0.2, 300, 200)
    img = rasterize(np.zeros((0, 2)), np.zeros(0), np.zeros(0, np.uint8), v)
    draw_overlay(img, v, 0.0125, {"centre": (0.15, 0.1), "tail": (np.nan, np.nan)}, DEFAULT_LOOK)
    lum = img.astype(float).mean(axis=2)
    assert (lum[:20, :80] < 60).sum() > 20  # time stamp, top left
    # 10 cm scale bar = 100 px, bottom left
    bar_rows = np.nonzero((lum[150:, :] < 60).sum(axis=1) >= 100)[0]
    assert bar_rows.size > 0
    r, c = v.pixel_of((0.15, 0.1))
    assert tuple(img[r, c]) == pytest.approx(DEFAULT_LOOK.markers["centre"], abs=2)
    assert T._fmt_ms(0.0125) == "t = 12.5 ms" and T._fmt_ms(0.003) == "t = 3 ms"


def test_draw_text_stays_in_its_box_and_clips():
    img = np.full((60, 200, 3), 255, np.uint8)
    w, h = T.text_size("t = 12.5 ms", 3)
    assert h == 21 and 60 < w < 200 and T.text_size("t = 125.5 ms", 3)[0] > w
    T.draw_text(img, "t = 12.5 ms", 20, 10, (0, 0, 0), 3)
    rows, cols = np.nonzero(img.min(axis=2) < 255)
    assert rows.min() >= 20 - 1 and rows.max() < 20 + h + 1  # digits 7 sc tall, no descender
    assert cols.min() >= 10 - 1 and cols.max() < 10 + w + 1
    assert (img.min(axis=2) < 60).sum() > 100  # legible: solid strokes
    grey = img.min(axis=2)
    assert ((grey > 0) & (grey < 255)).any()  # anti-aliased edges
    T.draw_text(img, "9 mm", -5, 190, (0, 0, 0), 3)  # partly outside: clipped, no error
    T.draw_text(img, "9 mm", 500, 500, (0, 0, 0), 3)


@pytest.mark.parametrize("height_px", [200, 316, 1024])
def test_overlay_stays_in_its_bands(height_px):
    """impact_view keeps beads out of overlay_bands: the stamp and the bar must stay inside them."""
    v = View.fixed((0.0, 0.0), 0.3 * height_px / 200, 0.2 * height_px / 200, 1000.0)
    img = rasterize(np.zeros((0, 2)), np.zeros(0), np.zeros(0, np.uint8), v, DEFAULT_LOOK.with_(text_box=None))
    blank = img.copy()
    draw_overlay(img, v, 0.1235, None, DEFAULT_LOOK.with_(text_box=None))
    top, bottom = T.overlay_bands(height_px)
    changed = np.nonzero((img != blank).any(axis=(1, 2)))[0]
    assert changed.size > 0
    assert all(r < top or r >= height_px - bottom for r in changed)
    assert changed.min() < top and changed.max() >= height_px - bottom


@pytest.mark.parametrize("scale", [1, 2, 3, 4])
def test_text_put_together_from_glyphs_is_pillows(scale):
    """Stamps and labels are composed from glyphs rendered once; the result must be Pillow's
    own rendering of the whole string, pixel for pixel, and its width Pillow's."""
    texts = [T._fmt_ms(ms * 1e-3) for ms in list(range(0, 1000, 7)) + [12.5, 3.3, 1999]]
    texts += [T._fmt_len(m) for m in (0.1, 0.05, 0.02, 0.01, 0.005, 0.002, 0.001)]
    for text in texts:
        ref, rx, ry = T._pillow_alpha(text, scale)
        got, gx, gy = T._text_alpha(text, scale)
        a = np.zeros((80, 400), np.float32)
        b = np.zeros_like(a)
        a[40 + ry : 40 + ry + ref.shape[0], 10 + rx : 10 + rx + ref.shape[1]] = ref
        b[40 + gy : 40 + gy + got.shape[0], 10 + gx : 10 + gx + got.shape[1]] = got
        assert np.array_equal(a, b), text
        assert T.text_size(text, scale)[0] == int(np.ceil(T._font(scale).getlength(text))), text
