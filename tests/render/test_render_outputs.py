"""pymgran.render.outputs end to end: `pymgran run` with rendering flags, and `pymgran render RUN_DIR`.

One small run (a 5-bead rigid rod on a 8 x 6 cm bed, ~210 grains) is shared by
the module; its MP4 is decoded and compared with track.csv.
"""

import csv
import json

import numpy as np
import pytest

iio = pytest.importorskip("imageio.v3")

from pymgran.cli import main  # noqa: E402
from pymgran.render import probe  # noqa: E402
from pymgran.render.camera import follow_views, impact_view, snapshot_view  # noqa: E402
from pymgran.render.outputs import default_snapshot_times, parse_times  # noqa: E402
from pymgran.run.states import load_states  # noqa: E402

SMALL = ["--bed-width", "0.08", "--bed-depth", "0.06", "--h0", "0.05", "--n", "5"]
LUMA = np.array([0.299, 0.587, 0.114])


def read_track(path):
    with open(path) as f:
        rows = list(csv.DictReader(f))
    return {k: np.array([float(r[k]) for r in rows]) for k in rows[0]}


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("run") / "small"
    argv = [
        "run",
        *SMALL,
        "--out",
        str(out),
        "--video",
        str(out / "bare.mp4"),
        "--no-markers",
        "--montage",
        str(out / "montage.png"),
        "--snapshots",
        str(out / "snaps.png"),
    ]
    assert main(argv) == 0
    return out


def test_video_frames_size_and_dark_centroid_follow_track(run_dir):
    res = json.loads((run_dir / "result.json").read_text())
    track = read_track(run_dir / "track.csv")
    states = load_states(run_dir)
    rec = states.record
    view = impact_view(rec)
    info = probe(run_dir / "bare.mp4")
    assert info.codec == "h264" and info.pix_fmt.startswith("yuv420p")
    assert (info.width, info.height) == (view.width_px, view.height_px)
    assert info.width % 2 == 0 and info.height % 2 == 0
    assert info.fps == pytest.approx(30)
    frames = iio.imread(run_dir / "bare.mp4", plugin="FFMPEG", index=None)
    # the run stops at sim_time_s (rest onset stop_time_s + the rest window); one frame per ms from t = 0
    assert abs(len(frames) - res["sim_time_s"] * 1000) <= 1
    assert res["frames"]["count"] == len(frames) == rec.n_frames
    assert np.allclose(rec.t, track["t_s"][: rec.n_frames])
    # dark pixels (steel beads) inside the cell; the time stamp and the scale
    # bar are drawn in strips above it and below its floor
    lum = frames.astype(np.float32) @ LUMA.astype(np.float32)
    xl, xr, yf = rec.cell
    c0, c1 = int(view.to_px((xl, 0))[0]) + 1, int(view.to_px((xr, 0))[0]) - 1
    r0, r1 = 0, view.pixel_of((0, yf))[0] - 1
    r0 = view.pixel_of((0, rec.surface_y + 0.05))[0]  # the stamp stays above this line
    assert (lum[:, :r0, :70] < 60).sum() > 10
    assert (lum[:, r1 + 4 :, :60] < 60).sum() > 10  # the scale bar is under the floor
    centre = np.column_stack([track["centre_x_m"], track["centre_y_m"]])[: len(frames)]
    for k in range(len(frames)):
        rows, cols = np.nonzero(lum[k, r0:r1, c0:c1] < 100)
        assert rows.size > 30
        u, v = view.to_px(centre[k])
        assert cols.mean() + c0 + 0.5 == pytest.approx(u, abs=2.0), k
        assert rows.mean() + r0 + 0.5 == pytest.approx(v, abs=2.0), k


def test_montage_dark_along_track_blank_far_from_it(run_dir):
    rec = load_states(run_dir).record
    view = impact_view(rec)
    img = iio.imread(run_dir / "montage.png")
    assert img.shape == view.shape
    grey = img[..., 0].astype(float)
    track = read_track(run_dir / "track.csv")
    # the rod's tip leads it: every pixel it passes changed from bed (or air) to steel
    uv = view.to_px(np.column_stack([track["tip_x_m"], track["tip_y_m"]])).astype(int)
    uv = np.unique(uv, axis=0)  # each pixel once: the 0.5 s at rest is one pixel, not half the samples
    along = grey[uv[:, 1], uv[:, 0]]
    assert np.median(along) < 128  # dark = much change
    # the air above the bed beside the falling rod: no change at all
    xl, xr, _ = rec.cell
    top = view.bounds[3]
    for x in (xl + 0.006, xr - 0.006):
        r, c = view.pixel_of((x, top - 0.004))
        assert grey[r - 2 : r + 3, c - 2 : c + 3].min() >= 250


def test_montage_of_a_known_path_is_zero_off_the_path(tmp_path):
    """A still bed and one steel bead moving along a known line: the montage is
    dark along the line and exactly blank everywhere else."""
    from pymgran.render.outputs import render_outputs

    d, n_f = 0.0047, 40
    xs, ys = np.meshgrid(np.arange(0.004, 0.08, d * 1.05), np.arange(0.003, 0.05, d * 0.95))
    bed = np.column_stack([xs.ravel(), ys.ravel()])
    t = np.arange(n_f) * 1e-3
    path = np.column_stack([np.full(n_f, 0.04), 0.075 - 0.05 * t / t[-1]])
    pos = np.empty((n_f, len(bed) + 1, 2), np.float32)
    pos[:, :-1], pos[:, -1] = bed, path
    kind = np.r_[np.zeros(len(bed), np.uint8), 3]
    rec = dict(
        t=t,
        pos=pos,
        radius=np.full(len(bed) + 1, d / 2, np.float32),
        kind=kind,
        cell=(0.0, 0.084, 0.0),
        surface_y=0.05,
        markers={"centre": path.astype(np.float32)},
    )
    m = tmp_path / "m.png"
    render_outputs(rec, montage=m)
    grey = iio.imread(m)[..., 0].astype(int)
    view = impact_view(rec)
    uv = view.to_px(path[1:]).astype(int)
    assert np.median(grey[uv[:, 1], uv[:, 0]]) < 60
    u0 = int(view.to_px(path[0])[0])
    off = np.ones_like(grey, bool)
    off[:, u0 - 8 : u0 + 9] = False  # the bead's lane (radius 2.35 mm = 6 px at 2.5 px/mm)
    off[-30:, :] = False  # the scale bar
    assert (grey[off] == 255).mean() > 0.999


def test_snapshot_strip_default_times(run_dir):
    rec = load_states(run_dir).record
    times = default_snapshot_times(rec, 6)
    assert times[0] == 0.0 and len(times) == 6 and times[-1] <= rec.t[-1]
    img = iio.imread(run_dir / "snaps.png")
    sv = snapshot_view(rec)
    assert img.shape == (sv.height_px, 6 * sv.width_px + 5 * 4, 3)
    # every panel shows the dark rod
    lum = img.astype(float) @ LUMA
    for j in range(6):
        panel = lum[14:, j * (sv.width_px + 4) : j * (sv.width_px + 4) + sv.width_px]
        assert (panel < 80).sum() > 30


def test_render_from_record_without_simulating(run_dir, tmp_path, capsys):
    # markers on, chosen times, follow view; the record is re-rendered, not re-run
    v, s = tmp_path / "again.mp4", tmp_path / "chosen.png"
    assert (
        main(
            [
                "render",
                str(run_dir),
                "--video",
                str(v),
                "--snapshots",
                str(s),
                "--snapshot-times",
                "0,0.02,0.04",
                "--fps",
                "60",
            ]
        )
        == 0
    )
    out = capsys.readouterr().out
    assert "frames at 1000 Hz" in out and "ms/frame" in out
    n = load_states(run_dir).record.n_frames
    info = probe(v)
    assert abs(info.n_frames - n) <= 1 and info.fps == pytest.approx(60)
    sv = snapshot_view(load_states(run_dir).record)
    assert iio.imread(s).shape[1] == 3 * sv.width_px + 2 * 4
    f = tmp_path / "follow.mp4"
    assert main(["render", str(run_dir / "states.npz"), "--video", str(f), "--view", "follow"]) == 0
    fv = follow_views(load_states(run_dir).record)[0]
    assert (probe(f).width, probe(f).height) == (fv.width_px, fv.height_px)
    # no output flag: the three defaults go into the run folder
    copy = tmp_path / "copy"
    copy.mkdir()
    (copy / "states.npz").write_bytes((run_dir / "states.npz").read_bytes())
    assert main(["render", str(copy)]) == 0
    name = load_states(copy).name
    assert (copy / f"{name}.mp4").is_file() and (copy / "montage.png").is_file()
    assert (copy / "snapshots.png").is_file()


def test_render_errors(run_dir, tmp_path, capsys):
    assert main(["render", str(tmp_path)]) == 2
    assert "no states file" in capsys.readouterr().err
    assert main(["render", str(run_dir), "--snapshots", str(tmp_path / "x.png"), "--snapshot-times", "0,5"]) == 2
    assert "after the last recorded frame" in capsys.readouterr().err
    assert main(["render", str(run_dir), "--snapshots", str(tmp_path / "x.png"), "--snapshot-times", "0,abc"]) == 2
    assert main(["render", str(run_dir), "--video", str(tmp_path / "x.mp4"), "--preset", "warp"]) == 2
    with pytest.raises(ValueError):
        parse_times("")
    assert parse_times("0, 0.05,0.1") == [0.0, 0.05, 0.1]


def test_default_run_renders_into_its_folder(tmp_path, monkeypatch, capsys):
    """`pymgran run` without --out (here on the small bed) writes the MP4, the
    montage and the snapshot strip next to its result; --no-video writes none (track.png is
    not made from frames: every run draws it)."""
    monkeypatch.chdir(tmp_path)
    assert main(["run", *SMALL, "--t-max", "0.06"]) == 0
    capsys.readouterr()
    runs = list((tmp_path / "renders").iterdir())
    assert len(runs) == 1
    d = runs[0]
    name = load_states(d).name  # the video is named after the scene (d is that name + what differs)
    assert d.name.startswith(name)
    assert (d / f"{name}.mp4").is_file() and (d / "montage.png").is_file() and (d / "snapshots.png").is_file()
    info = probe(d / f"{name}.mp4")
    assert info.codec == "h264" and abs(info.n_frames - 61) <= 1
    for f in ("states.npz", f"{name}.mp4", "montage.png", "snapshots.png"):
        (d / f).unlink()
    assert main(["run", *SMALL, "--t-max", "0.02", "--no-video"]) == 0
    # another scene (t_max), so another default folder (pymgran/model/naming.py): the first run is kept
    (d2,) = [p for p in (tmp_path / "renders").iterdir() if p != d]
    assert sorted(p.name for p in d2.iterdir()) == ["result.json", "scene.json", "track.csv", "track.npz", "track.png"]
    assert (d / "result.json").is_file()


def test_streamed_montage_is_the_standalone_one(tmp_path):
    """render_outputs' montage taken while the video is encoded is the one
    difference_accumulate + montage_image make on their own."""
    from pymgran.render.montage import difference_accumulate, montage_image
    from pymgran.render.outputs import render_outputs
    from pymgran.render.record import as_record

    d, n_f = 0.0047, 12
    xs, ys = np.meshgrid(np.arange(0.004, 0.06, d * 1.05), np.arange(0.003, 0.03, d * 0.95))
    bed = np.column_stack([xs.ravel(), ys.ravel()])
    t = np.arange(n_f) * 1e-3
    path = np.column_stack([np.full(n_f, 0.03), 0.05 - 0.03 * t / t[-1]])
    pos = np.empty((n_f, len(bed) + 1, 2), np.float32)
    pos[:, :-1], pos[:, -1] = bed + np.random.default_rng(0).normal(0, 3e-4, (n_f, len(bed), 2)), path
    rec = as_record(
        dict(
            t=t,
            pos=pos,
            radius=np.full(len(bed) + 1, d / 2, np.float32),
            kind=np.r_[np.zeros(len(bed), np.uint8), 1],
            cell=(0.0, 0.064, 0.0),
            surface_y=0.03,
        )
    )
    render_outputs(rec, video=tmp_path / "v.mp4", montage=tmp_path / "with_video.png")
    render_outputs(rec, montage=tmp_path / "alone.png")
    view = impact_view(rec)
    expected = montage_image(difference_accumulate(rec, view, threshold=16.0), view)
    for name in ("with_video.png", "alone.png"):
        assert np.array_equal(iio.imread(tmp_path / name), expected), name
