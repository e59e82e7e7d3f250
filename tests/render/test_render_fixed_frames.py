"""The incremental frames of a fixed view (raster.FixedFrames, discs.TileRedraw) against full redraws.

Each frame drawn over the last, redrawn only in the tiles where a bead moved, must
equal the straightforward drawing (:func:`rasterize` over a cleared image) pixel for
pixel, and so must the montage accumulated from it.
"""

import numpy as np
import pytest

from pymgran.render import View, rasterize
from pymgran.render.montage import diff_step, difference_accumulate
from pymgran.render.raster import FixedFrames

VIEW = View(0.0, 0.0, 0.08, 0.064, 200, 160)  # 2.5 px/mm


def scene(n_frames=40, seed=2):
    """A bed of 4.7 mm beads (most at rest, some jiggling by a fraction of a pixel, a few
    flowing), a falling rod of 3 steel beads, a large disc drawn per pixel, one bead
    that vanishes (NaN) for a while and one that leaves the view."""
    rng = np.random.default_rng(seed)
    d = 0.0047
    xs, ys = np.meshgrid(np.arange(0.002, 0.08, d * 1.02), np.arange(0.002, 0.04, d * 0.9))
    bed = (np.column_stack([xs.ravel(), ys.ravel()]) + rng.normal(0, 3e-4, (xs.size, 2)))
    nb = len(bed)
    n = nb + 5
    pos = np.empty((n_frames, n, 2), np.float64)
    pos[:] = np.concatenate([bed, np.zeros((5, 2))])
    jiggle = rng.random(nb) < 0.3
    flow = rng.random(nb) < 0.05
    for f in range(1, n_frames):
        pos[f, :nb][jiggle] = pos[f - 1, :nb][jiggle] + rng.normal(0, 5e-5, (jiggle.sum(), 2))
        pos[f, :nb][flow] = pos[f - 1, :nb][flow] + rng.normal(0, 6e-4, (flow.sum(), 2))
    s = np.arange(n_frames) / (n_frames - 1)
    for k in range(3):  # the rod, falling and drifting
        pos[:, nb + k] = np.column_stack([0.03 + 0.01 * s, 0.07 - k * d - 0.04 * s ** 2])
    pos[:, nb + 3] = np.column_stack([0.06 + 0.0 * s, 0.05 - 0.002 * s])  # large, per pixel; 1/8 px a frame
    pos[:, nb + 4] = np.column_stack([0.075 + 0.02 * s, 0.045 + 0.0 * s])  # leaves the view on the right
    pos[10:15, 7] = np.nan  # a bed bead vanishes for 5 frames
    kind = np.zeros(n, np.uint8)
    kind[nb:nb + 3] = 1
    kind[nb + 3] = 2
    kind[nb + 4] = 3
    radius = np.full(n, d / 2)
    radius[nb + 3] = 0.008  # 20 px: over the sprites' 16 px
    rec = dict(t=np.arange(n_frames) * 1e-3, pos=pos.astype(np.float32), radius=radius.astype(np.float32),
               kind=kind, cell=(0.001, 0.079, 0.001))
    return rec


def full(rec, i):
    return rasterize(rec["pos"][i], rec["radius"], rec["kind"], VIEW, cell=rec["cell"])


@pytest.mark.parametrize("tile_px", [16, 5])
def test_incremental_frames_equal_full_redraws(tile_px):
    rec = scene()
    frames = FixedFrames(rec, VIEW, tile_px=tile_px)
    redrawn = []
    for i in list(range(40)) + [3, 39, 0]:  # consecutive frames, then jumps back and forth
        img = frames.frame(i)
        assert np.array_equal(img, full(rec, i)), f"frame {i}"
        redrawn.append(frames.dirty.mean())
    assert redrawn[0] == 1.0  # the first frame is drawn whole
    assert 0.0 < np.median(redrawn[1:40]) < 0.7  # then only where beads moved


def test_touched_region_is_redrawn():
    rec = scene()
    frames = FixedFrames(rec, VIEW)
    img = frames.frame(0)
    img[20:40, 30:90] = 0  # drawn over, e.g. by an overlay
    frames.touch(20, 40, 30, 90)
    assert np.array_equal(frames.frame(1), full(rec, 1))


def test_montage_of_incremental_frames_equals_full_redraws():
    rec = scene()
    acc = np.zeros((VIEW.height_px, VIEW.width_px), np.float32)
    prev = np.zeros_like(acc)
    for k, i in enumerate(range(0, 40, 2)):
        diff_step(full(rec, i), prev, acc, k == 0, 16.0)
    fast = difference_accumulate(rec, VIEW, capture_every=2, threshold=16.0)
    assert acc.max() > 100  # the rod's path
    assert np.array_equal(fast, acc)
