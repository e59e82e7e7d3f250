"""Tests of pymgran.render.video: MP4 writing, decoding, probing, render_video."""

import numpy as np
import pytest

imageio = pytest.importorskip("imageio")
import imageio.v3 as iio  # noqa: E402

from pymgran.render import View, probe, render_video, write_mp4  # noqa: E402

PX_PER_M = 1000.0  # 1 px/mm, the study's camera scale


def moving_bead_record(n_frames=24, seed=0):
    """A pale bed of EPS beads with one dark jet bead falling along a known path."""
    rng = np.random.default_rng(seed)
    d = 0.0047
    xs, ys = np.meshgrid(np.arange(0.004, 0.156, d * 1.05), np.arange(0.003, 0.06, d * 0.95))
    bed = np.column_stack([xs.ravel(), ys.ravel()]) + rng.normal(0, 2e-4, (xs.size, 2))
    t = np.arange(n_frames) * 1e-3
    s = t / t[-1]
    path = np.column_stack([0.03 + 0.09 * s, 0.10 - 0.06 * s**2])  # enters the bed
    pos = np.empty((n_frames, len(bed) + 1, 2), np.float32)
    pos[:, :-1] = bed
    pos[:, -1] = path
    kind = np.zeros(len(bed) + 1, np.uint8)
    kind[-1] = 3
    radius = np.full(len(bed) + 1, d / 2, np.float32)
    radius[-1] = 0.003
    rec = dict(
        t=t,
        pos=pos,
        radius=radius,
        kind=kind,
        cell=(0.0, 0.16, 0.0),
        surface_y=0.06,
        markers={"centre": path.astype(np.float32)},
    )
    return rec, path


def decode(path):
    return iio.imread(path, plugin="FFMPEG", index=None)


def test_write_mp4_roundtrip_count_size_probe(tmp_path):
    frames = []
    for k in range(12):
        f = np.full((48, 64, 3), 40 + 15 * k, np.uint8)
        f[10:20, 5 + 3 * k : 15 + 3 * k] = 250
        frames.append(f)
    out = tmp_path / "a.mp4"
    n = write_mp4(out, iter(frames), fps=25)  # a generator: streamed
    assert n == 12
    dec = decode(out)
    assert abs(dec.shape[0] - 12) <= 1
    assert dec.shape[1:] == (48, 64, 3)
    # content survives (CRF 18): mean grey levels match
    assert abs(dec[5].astype(float).mean() - frames[5].astype(float).mean()) < 3
    info = probe(out)
    assert info.codec == "h264" and info.pix_fmt.startswith("yuv420p")
    assert (info.width, info.height) == (64, 48)
    assert abs(info.n_frames - 12) <= 1
    assert info.fps == pytest.approx(25)
    assert info.duration_s == pytest.approx(12 / 25, abs=0.05)


def test_write_mp4_pads_odd_sizes_and_rejects_bad_input(tmp_path):
    out = tmp_path / "odd.mp4"
    write_mp4(out, [np.zeros((33, 47), np.uint8)] * 3)  # grey, odd size
    info = probe(out)
    assert (info.width, info.height) == (48, 34)
    write_mp4(tmp_path / "crop.mp4", [np.zeros((33, 47, 3), np.uint8)] * 3, odd="crop")
    assert (probe(tmp_path / "crop.mp4").width, probe(tmp_path / "crop.mp4").height) == (46, 32)
    with pytest.raises(ValueError, match="no frames"):
        write_mp4(tmp_path / "empty.mp4", [])
    with pytest.raises(ValueError, match="shape"):
        write_mp4(tmp_path / "mixed.mp4", [np.zeros((32, 32, 3), np.uint8), np.zeros((32, 34, 3), np.uint8)])
    with pytest.raises(ValueError, match="uint8"):
        write_mp4(tmp_path / "float.mp4", [np.zeros((32, 32, 3))])
    with pytest.raises(FileNotFoundError):
        probe(tmp_path / "missing.mp4")


def test_render_video_dark_bead_follows_path(tmp_path):
    rec, path = moving_bead_record()
    view = View(0.0, 0.0, 0.16, 0.12, 160, 120)
    out = tmp_path / "bead.mp4"
    n = render_video(rec, out, view=view, fps=30, markers=False, overlay=False)
    assert n == len(rec["t"])
    dec = decode(out)
    assert abs(dec.shape[0] - n) <= 1 and dec.shape[1:] == (120, 160, 3)
    lum = dec.astype(float) @ np.array([0.299, 0.587, 0.114])
    for k in range(min(n, dec.shape[0])):
        rows, cols = np.nonzero(lum[k] < 90)
        assert rows.size > 10
        u, v = view.to_px(path[k])
        assert cols.mean() + 0.5 == pytest.approx(u, abs=2.0)
        assert rows.mean() + 0.5 == pytest.approx(v, abs=2.0)


def test_render_video_with_overlay_follow_and_capture_every(tmp_path):
    from pymgran.render import follow

    rec, path = moving_bead_record(n_frames=20)
    views = follow(rec, 0.06, 0.04, 2000.0)  # follows the 'centre' marker
    out = tmp_path / "follow.mp4"
    n = render_video(rec, out, view=views, capture_every=3, fps=10, markers=True, t0_s=0.0)
    assert n == 7  # frames 0, 3, ..., 18
    info = probe(out)
    assert (info.width, info.height) == (120, 80) and abs(info.n_frames - 7) <= 1
    dec = decode(out)
    # the followed bead stays at the window centre (blue centre marker drawn on it)
    lum = dec.astype(float) @ np.array([0.299, 0.587, 0.114])
    rows, cols = np.nonzero(lum[3, 14:60, 10:110] < 90)  # away from the stamp and the scale bar
    assert rows.size > 10
    assert cols.mean() + 10.5 == pytest.approx(60, abs=2) and rows.mean() + 14.5 == pytest.approx(40, abs=2)
    # the stamp (top left) and the scale bar (bottom left) are there
    assert (lum[3, :12, :60] < 60).sum() > 10 and (lum[3, 62:, :60] < 60).sum() > 20
    with pytest.raises(ValueError, match="capture_every"):
        render_video(rec, tmp_path / "x.mp4", view=views, capture_every=0)
    with pytest.raises(ValueError, match="one View per recorded frame"):
        render_video(rec, tmp_path / "y.mp4", view=views[:3])
