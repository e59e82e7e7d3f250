"""Tests of pymgran.render.view (View: sizes, scale, metres <-> pixels)."""

import numpy as np
import pytest

from pymgran.render import View


@pytest.mark.parametrize(
    "kwargs, name",
    [
        (dict(width_px=101), "width_px"),
        (dict(height_px=79), "height_px"),
        (dict(width_px=0), "width_px"),
        (dict(height_px=0), "height_px"),
        (dict(height_px=-2), "height_px"),
        (dict(width_m=0.0), "width_m"),
        (dict(height_m=0.0), "height_m"),
        (dict(width_px=100.5), "width_px"),
    ],
)
def test_view_rejects_bad_sizes(kwargs, name):
    args = dict(x0_m=0.0, y0_m=0.0, width_m=0.1, height_m=0.08, width_px=100, height_px=80)
    args.update(kwargs)
    with pytest.raises(ValueError, match=name):
        View(**args)


def test_view_rejects_anisotropic_and_bad_scale():
    with pytest.raises(ValueError, match="height_m"):
        View(0.0, 0.0, 0.1, 0.1, 100, 80)
    with pytest.raises(ValueError, match="px_per_m"):
        View.fixed((0, 0), 0.1, 0.1, 0.0)
    with pytest.raises(ValueError, match="width_m"):
        View.fixed((0, 0), 0.0, 0.1, 1000.0)


def test_view_fixed_even_exact_scale_and_mapping():
    v = View.fixed((0.05, 0.04), 0.1013, 0.0795, 1000.0)
    assert v.width_px % 2 == 0 and v.height_px % 2 == 0
    assert v.px_per_m == pytest.approx(1000.0)
    assert v.center == pytest.approx((0.05, 0.04))
    cam = View.camera((0.0, 0.0))
    assert (cam.width_px, cam.height_px) == (1280, 1024) and cam.px_per_m == pytest.approx(1000.0)
    xy = np.array([[0.01, 0.02], [0.09, 0.07]])
    np.testing.assert_allclose(v.to_m(v.to_px(xy)), xy, atol=1e-12)
    # y up -> rows down: the top edge of the window is row 0.
    top = v.to_px([v.x0_m, v.y0_m + v.height_m])
    assert top[1] == pytest.approx(0.0, abs=1e-9)
