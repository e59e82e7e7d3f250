"""The overlay drawn on frames: time stamp, scale bar, tracked-point markers.

Text is drawn with Pillow (``ImageDraw.text``, Pillow's bundled default
FreeType font; the coverage of each string is cached), anti-aliased, its digits ``7 sc`` px tall for a scale ``sc``
(``Look.font_scale``, or ``max(1, round(H / 400))`` for an image ``H`` rows
tall).  Layout, in px: margin ``3 sc + 2``; a box of ``look.text_box`` padded
by ``sc + 1`` behind each text; the scale bar ``max(2, 2 sc)`` thick, its
length written ``2 sc`` above it.  :func:`overlay_bands` gives the rows the
stamp (top) and the bar (bottom) take, for views that keep beads out of them.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from functools import lru_cache

import numpy as np
from PIL import Image, ImageDraw, ImageFont

from .cells import paint
from .discs import draw_solid_disc
from .look import DEFAULT_LOOK, Look
from .view import View

__all__ = ["draw_overlay", "draw_text", "text_size", "overlay_bands", "text_scale"]

#: text height (digits) per unit of scale, px
TEXT_H = 7
#: Pillow font size per px of digit height (the digits of the default font are ~0.7 em)
_EM_PER_PX = 10 / 7


def text_scale(img_h: int, look: Look) -> int:
    """The overlay's scale ``sc`` for an image ``img_h`` rows tall."""
    return int(look.font_scale) if look.font_scale else max(1, int(round(img_h / 400)))


def _margin(sc: int) -> int:
    return 3 * sc + 2


def _bar_h(sc: int) -> int:
    return max(2, 2 * sc)


def overlay_bands(height_px: int) -> tuple[int, int]:
    """Rows ``(top, bottom)`` the time stamp and the scale bar take in an image
    of about ``height_px`` rows (with the automatic scale), plus 2 rows of air."""
    sc = max(1, int(round(height_px / 400)))
    m, th, pad = _margin(sc), TEXT_H * sc, sc + 1
    return m + th + pad + 2, m + _bar_h(sc) + 2 * sc + th + pad + 2


@lru_cache(maxsize=16)
def _font(scale: int) -> ImageFont.FreeTypeFont:
    return ImageFont.load_default(size=round(TEXT_H * scale * _EM_PER_PX))


@lru_cache(maxsize=1024)
def _step(a: str, b: str, scale: int) -> float:
    """The pen's advance from character ``a`` to the next, ``b`` (kerning included), px."""
    font = _font(scale)
    return font.getlength(a + b) - font.getlength(b)


def _pens(text: str, scale: int) -> list[float]:
    """The pen position of each character of ``text`` and, last, the text's length (px)."""
    pens = [0.0]
    for a, b in zip(text, text[1:]):
        pens.append(pens[-1] + _step(a, b, scale))
    pens.append(pens[-1] + _font(scale).getlength(text[-1]))
    return pens


@lru_cache(maxsize=256)
def text_size(text: str, scale: int = 1) -> tuple[int, int]:
    """``(width_px, height_px)`` of ``text`` drawn by :func:`draw_text` (the height: digits)."""
    scale = max(1, int(scale))
    return (int(math.ceil(_pens(text, scale)[-1])) if text else 0, TEXT_H * scale)


@lru_cache(maxsize=256)
def _pillow_alpha(text: str, scale: int) -> tuple[np.ndarray, int, int]:
    """Pillow's anti-aliased coverage (h, w) float32 in 0..1 of ``text``, and the offsets
    (left, top) of its box from the start of the baseline."""
    font = _font(scale)
    x0, y0, x1, y1 = font.getbbox(text, anchor="ls")
    mask = Image.new("L", (max(x1 - x0, 1), max(y1 - y0, 1)), 0)
    ImageDraw.Draw(mask).text((-x0, -y0), text, fill=255, font=font, anchor="ls")
    return np.asarray(mask, np.float32) / np.float32(255), x0, y0


@lru_cache(maxsize=256)
def _text_alpha(text: str, scale: int) -> tuple[np.ndarray, int, int]:
    """:func:`_pillow_alpha` of ``text``, put together from its characters' (each rendered once)
    at their pen positions where those are whole pixels (the default font's are): the
    coverage of each pixel the largest of the glyphs', as Pillow composes them."""
    pens = _pens(text, scale) if text else [0.0]
    if len(text) < 2 or any(p != int(p) for p in pens):
        return _pillow_alpha(text, scale)
    glyphs = [(_pillow_alpha(c, scale), int(p)) for c, p in zip(text, pens)]
    x0 = min(p + gx for (_, gx, _), p in glyphs)
    y0 = min(gy for (_, _, gy), _ in glyphs)
    x1 = max(p + gx + a.shape[1] for (a, gx, _), p in glyphs)
    y1 = max(gy + a.shape[0] for (a, _, gy), _ in glyphs)
    out = np.zeros((y1 - y0, x1 - x0), np.float32)
    for (a, gx, gy), p in glyphs:
        sub = out[gy - y0 : gy - y0 + a.shape[0], p + gx - x0 : p + gx - x0 + a.shape[1]]
        np.maximum(sub, a, out=sub)
    return out, x0, y0


def draw_text(img: np.ndarray, text: str, row: int, col: int, rgb, scale: int = 1, touched=None) -> np.ndarray:
    """Draw ``text`` with its digits' top-left at pixel ``(row, col)`` (clipped); returns ``img``.

    Composited "over": ``out = out (1 - a) + rgb a``, ``a`` Pillow's coverage.  ``touched``:
    a list the drawn rectangle ``(r0, r1, c0, c1)`` is appended to.
    """
    scale = max(1, int(scale))
    alpha, dx, dy = _text_alpha(text, scale)
    top, left = int(row) + TEXT_H * scale + dy, int(col) + dx  # digits stand on the baseline
    H, W = img.shape[:2]
    r0, r1 = max(top, 0), min(top + alpha.shape[0], H)
    c0, c1 = max(left, 0), min(left + alpha.shape[1], W)
    if r0 >= r1 or c0 >= c1:
        return img
    if touched is not None:
        touched.append((r0, r1, c0, c1))
    a = alpha[r0 - top : r1 - top, c0 - left : c1 - left, None]
    sub = img[r0:r1, c0:c1]
    sub[...] = (sub * (1 - a) + np.asarray(rgb, np.float32) * a + np.float32(0.5)).astype(np.uint8)
    return img


def _box(img, r0, r1, c0, c1, rgb, touched) -> None:
    H, W = img.shape[:2]
    r0, r1 = max(int(r0), 0), min(int(r1), H)
    c0, c1 = max(int(c0), 0), min(int(c1), W)
    if r0 < r1 and c0 < c1:
        paint(img[r0:r1, c0:c1], rgb)
        if touched is not None:
            touched.append((r0, r1, c0, c1))


def _fmt_ms(t_s: float) -> str:
    ms = float(t_s) * 1e3
    if abs(ms - round(ms)) < 0.05:
        return f"t = {int(round(ms))} ms"
    return f"t = {ms:.1f} ms"


def _fmt_len(m: float) -> str:
    cm = m * 100.0
    if cm >= 1.0 - 1e-9:
        return f"{cm:g} cm"
    return f"{m * 1e3:g} mm"


def _scalebar_length(look: Look, view: View) -> float:
    """``look.scalebar_m``, or the longest of 5, 2, 1 cm, 5, 2, 1 mm within 60 % of the width."""
    limit = 0.6 * view.width_px / view.px_per_m
    if look.scalebar_m <= limit:
        return look.scalebar_m
    for m in (0.05, 0.02, 0.01, 0.005, 0.002, 0.001):
        if m <= limit:
            return m
    return 0.0


def draw_overlay(
    img: np.ndarray,
    view: View,
    t_s: float | None,
    markers: Mapping[str, object] | None = None,
    look: Look | None = None,
    *,
    scalebar: bool = True,
    touched: list | None = None,
) -> np.ndarray:
    """Draw the time stamp, the scale bar and markers onto ``img`` in place.

    ``t_s``: time in seconds, stamped top-left as "t = 123 ms" (``None``: no
    stamp).  The scale bar (``look.scalebar_m``; shorter if it would not fit)
    goes bottom-left with its length written above it.  ``markers``: name ->
    (x, y) m of this frame, dots coloured by ``look.markers`` with a thin ring;
    points with NaN are skipped.  ``touched``: a list every drawn rectangle ``(r0, r1, c0, c1)``
    (rows, columns; may reach outside the image) is appended to.  Returns ``img``.
    """
    look = DEFAULT_LOOK if look is None else look
    H, W = img.shape[:2]
    sc = text_scale(H, look)
    m = _margin(sc)
    if markers:
        rad = float(look.marker_radius_px)
        for name, xy in markers.items():
            xy = np.asarray(xy, dtype=np.float64).reshape(-1)
            if xy.size != 2 or not np.all(np.isfinite(xy)):
                continue
            u, v = view.to_px(xy)
            if touched is not None:
                ro = rad + 1.2 + 0.5
                touched.append((math.floor(v - ro), math.ceil(v + ro), math.floor(u - ro), math.ceil(u + ro)))
            draw_solid_disc(img, u, v, rad + 1.2, look.marker_ring)
            draw_solid_disc(img, u, v, rad, look.marker_colour(str(name)))
    if t_s is not None:
        text = _fmt_ms(t_s)
        tw, th = text_size(text, sc)
        if look.text_box is not None:
            _box(img, m - sc - 1, m + th + sc + 1, m - sc - 1, m + tw + sc + 1, look.text_box, touched)
        draw_text(img, text, m, m, look.text, sc, touched)
    if scalebar:
        L = _scalebar_length(look, view)
        if L > 0:
            lpx = int(round(L * view.px_per_m))
            label = _fmt_len(L)
            tw, th = text_size(label, sc)
            bot = H - m
            top_bar = bot - _bar_h(sc)
            text_row = top_bar - sc * 2 - th
            c0 = m
            if look.text_box is not None:
                _box(
                    img,
                    text_row - sc - 1,
                    bot + sc + 1,
                    c0 - sc - 1,
                    c0 + max(lpx, tw) + sc + 1,
                    look.text_box,
                    touched,
                )
            _box(img, top_bar, bot, c0, c0 + lpx, look.text, touched)
            draw_text(img, label, text_row, c0 + max(0, (lpx - tw) // 2), look.text, sc, touched)
    return img
