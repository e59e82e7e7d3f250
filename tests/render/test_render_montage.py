"""Tests of pymgran.render.montage: frame-difference montage, snapshot strip, PNG."""

import numpy as np
import pytest

from pymgran.render import View, difference_montage, save_png, snapshot_strip
from pymgran.render.montage import difference_accumulate


def moving_bead_record(n_frames=30, seed=1):
    rng = np.random.default_rng(seed)
    d = 0.0047
    xs, ys = np.meshgrid(np.arange(0.004, 0.156, d * 1.05), np.arange(0.003, 0.06, d * 0.95))
    bed = np.column_stack([xs.ravel(), ys.ravel()]) + rng.normal(0, 2e-4, (xs.size, 2))
    t = 0.002 + np.arange(n_frames) * 1e-3
    s = np.arange(n_frames) / (n_frames - 1)
    path = np.column_stack([0.03 + 0.09 * s, 0.10 - 0.06 * s**2])
    pos = np.empty((n_frames, len(bed) + 1, 2), np.float32)
    pos[:, :-1] = bed
    pos[:, -1] = path
    kind = np.zeros(len(bed) + 1, np.uint8)
    kind[-1] = 1
    radius = np.full(len(bed) + 1, d / 2, np.float32)
    return dict(t=t, pos=pos, radius=radius, kind=kind), path


VIEW = View(0.0, 0.0, 0.16, 0.12, 160, 120)


def test_difference_montage_shows_path_only():
    rec, path = moving_bead_record()
    acc = difference_accumulate(rec, VIEW)
    img = difference_montage(rec, VIEW)
    assert img.shape == (120, 160, 3) and img.dtype == np.uint8
    grey = img[..., 0].astype(int)
    # along the path: strong change -> dark (dark path on light background)
    for p in path[1:-1]:
        r, c = VIEW.pixel_of(p)
        assert acc[r, c] > 50
        assert grey[r, c] < 150
    # far from the path (static bed, empty cell): no change -> white
    for p in [(0.01, 0.02), (0.14, 0.1), (0.01, 0.11), (0.15, 0.01)]:
        r, c = VIEW.pixel_of(p)
        assert acc[max(r - 3, 0) : r + 3, max(c - 3, 0) : c + 3].max() == 0
        assert grey[r, c] >= 250
    inv = difference_montage(rec, VIEW, dark_on_light=False)
    assert inv[VIEW.pixel_of((0.01, 0.02))][0] <= 5
    with pytest.raises(ValueError, match="fixed View"):
        difference_montage(rec, [VIEW] * len(rec["t"]))


def test_snapshot_strip_nearest_frames_with_stamps(tmp_path):
    rec, path = moving_bead_record()
    times = [0.002, 0.0114, 0.031]  # nearest frames 0, 9, 29 (clamped to the last)
    strip = snapshot_strip(rec, times, VIEW, gap_px=4)
    assert strip.shape == (120, 3 * 160 + 2 * 4, 3)
    panels = [strip[:, k * 164 : k * 164 + 160] for k in range(3)]
    lum = [p.astype(float).mean(axis=2) for p in panels]
    for k, idx in enumerate([0, 9, 29]):
        assert (lum[k][:12, :70] < 60).sum() > 10  # time stamp in each panel
        r, c = VIEW.pixel_of(path[idx])
        assert lum[k][r, c] < 100  # the rod bead of that frame
    assert np.all(strip[:, 160:164] == 255)  # gap
    png = save_png(tmp_path / "sub" / "strip.png", strip)
    import imageio.v3 as iio

    back = iio.imread(png)
    assert np.array_equal(back[..., :3], strip)
    with pytest.raises(ValueError, match="uint8"):
        save_png(tmp_path / "bad.png", strip.astype(float))


def test_threshold_drops_small_changes():
    rec, path = moving_bead_record()
    full = difference_accumulate(rec, VIEW)
    thr = difference_accumulate(rec, VIEW, threshold=16.0)
    assert (thr <= full).all() and thr.sum() < full.sum()
    assert thr[VIEW.pixel_of(path[10])] > 50  # the rod's path stays
    assert not difference_accumulate(rec, VIEW, threshold=256.0).any()
