"""The incremental frames of a fixed view (raster.FixedFrames, discs.TileRedraw) against full redraws.

Each frame drawn over the last, redrawn only in the tiles where a bead moved, must
equal the straightforward drawing (:func:`rasterize` over a cleared image) pixel for
pixel, and so must the montage accumulated from it and the yuv420p frames
render_outputs sends to the encoder (overlay drawn into the frame, converted only
where the frame changed).
"""

import numpy as np
import pytest

from pymgran.render import View, outputs, rasterize
from pymgran.render.camera import impact_view
from pymgran.render.montage import diff_step, difference_accumulate, montage_image
from pymgran.render.raster import FixedFrames, render_frame
from pymgran.render.video import yuv420

VIEW = View(0.0, 0.0, 0.08, 0.064, 200, 160)  # 2.5 px/mm


def scene(n_frames=40, seed=2):
    """A bed of 4.7 mm beads (most at rest, some jiggling by a fraction of a pixel, a few
    flowing), a falling rod of 3 steel beads, a large disc drawn per pixel, one bead
    that vanishes (NaN) for a while and one that leaves the view; markers on the rod and
    one jumping about over the bed."""
    rng = np.random.default_rng(seed)
    d = 0.0047
    xs, ys = np.meshgrid(np.arange(0.002, 0.08, d * 1.02), np.arange(0.002, 0.04, d * 0.9))
    bed = np.column_stack([xs.ravel(), ys.ravel()]) + rng.normal(0, 3e-4, (xs.size, 2))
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
        pos[:, nb + k] = np.column_stack([0.03 + 0.01 * s, 0.07 - k * d - 0.04 * s**2])
    pos[:, nb + 3] = np.column_stack([0.06 + 0.0 * s, 0.05 - 0.002 * s])  # large, per pixel; 1/8 px a frame
    pos[:, nb + 4] = np.column_stack([0.075 + 0.02 * s, 0.045 + 0.0 * s])  # leaves the view on the right
    pos[10:15, 7] = np.nan  # a bed bead vanishes for 5 frames
    kind = np.zeros(n, np.uint8)
    kind[nb : nb + 3] = 1
    kind[nb + 3] = 2
    kind[nb + 4] = 3
    radius = np.full(n, d / 2)
    radius[nb + 3] = 0.008  # 20 px: over the sprites' 16 px
    tip = np.column_stack([rng.uniform(0.005, 0.075, n_frames), rng.uniform(0.045, 0.06, n_frames)])  # jumps
    rec = dict(
        t=np.arange(n_frames) * 1e-3,
        pos=pos.astype(np.float32),
        radius=radius.astype(np.float32),
        kind=kind,
        cell=(0.001, 0.079, 0.001),
        surface_y=0.04,
        markers={"tip": tip, "centre": pos[:, nb + 1], "tail": pos[:, nb]},
    )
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


def test_frames_sent_to_the_encoder_equal_full_redraws(tmp_path, monkeypatch):
    rec = scene(n_frames=30)
    sent = []
    write = outputs.H264Stream.write
    monkeypatch.setattr(outputs.H264Stream, "write", lambda self, yuv: (sent.append(yuv.copy()), write(self, yuv)))
    opt = outputs.RenderOptions(px_per_mm=2.5, montage_threshold=16.0)
    rep = outputs.render_outputs(rec, video=tmp_path / "a.mp4", montage=tmp_path / "m.png", options=opt)
    view = impact_view(rec, 2.5)
    assert rep.frames == len(sent) == 30 and (rep.width_px, rep.height_px) == (view.width_px, view.height_px)
    acc = np.zeros((view.height_px, view.width_px), np.float32)
    prev = np.zeros_like(acc)
    for i in range(30):
        diff_step(render_frame(rec, i, view, markers=False, overlay=False), prev, acc, i == 0, 16.0)
        full_frame = render_frame(rec, i, view)  # beads, cell, time stamp, scale bar, markers
        assert np.array_equal(sent[i], yuv420(full_frame)), f"frame {i}"
    import imageio.v3 as iio

    assert np.array_equal(iio.imread(tmp_path / "m.png")[..., :3], montage_image(acc, view))


def test_yuv420_tiles_update_only_the_marked_tiles():
    rng = np.random.default_rng(5)
    a = rng.integers(0, 256, (36, 52, 3)).astype(np.uint8)
    b = a.copy()
    b[3:9, 20:29] = rng.integers(0, 256, (6, 9, 3))  # inside tile rows 0-1, columns 2-3 of 8 px
    out = yuv420(a)
    tiles = np.zeros((5, 7), np.bool_)
    tiles[0:2, 2:4] = True
    yuv420(b, out, tiles, 8)
    assert np.array_equal(out, yuv420(b))
    with pytest.raises(ValueError, match="even"):
        yuv420(a[:35])


def test_yuv420_is_ffmpegs_conversion_within_a_level_or_two(tmp_path):
    """BT.601 limited range as ffmpeg converts rgb24 to yuv420p: luma within 1 level; chroma, inside
    flat blocks (ffmpeg's chroma filter blurs the edges, its fixed point rounds otherwise), within 2."""
    import subprocess

    import imageio_ffmpeg

    rng = np.random.default_rng(6)
    img = np.repeat(np.repeat(rng.integers(0, 256, (6, 8, 3)), 8, 0), 8, 1).astype(np.uint8)  # 8 x 8 blocks
    (tmp_path / "a.rgb").write_bytes(img.tobytes())
    subprocess.run(
        [
            imageio_ffmpeg.get_ffmpeg_exe(),
            "-v",
            "error",
            "-f",
            "rawvideo",
            "-pix_fmt",
            "rgb24",
            "-s",
            "64x48",
            "-i",
            str(tmp_path / "a.rgb"),
            "-pix_fmt",
            "yuv420p",
            "-f",
            "rawvideo",
            str(tmp_path / "a.yuv"),
        ],
        check=True,
    )
    ref = np.frombuffer((tmp_path / "a.yuv").read_bytes(), np.uint8).astype(int)
    ours = yuv420(img).astype(int)
    y = 48 * 64
    assert np.abs(ours[:y] - ref[:y]).max() <= 1
    inner = np.zeros((24, 32), bool)  # chroma inside the blocks, away from where ffmpeg's filter blurs
    for k in (1, 2):
        inner[k::4, 1::4] = inner[k::4, 2::4] = True
    for plane in (ours[y : y + 768] - ref[y : y + 768], ours[y + 768 :] - ref[y + 768 :]):
        assert np.abs(plane.reshape(24, 32)[inner]).max() <= 2
