"""Frame capture: attached only when asked for, streamed to states.npz, kept on failure."""

import numpy as np
import pytest
from conftest import small_scene

from pymgran.cli import main
from pymgran.model.errors import SceneError, StabilityError
from pymgran.run.observers import FrameCapture, Observer
from pymgran.run.observers.frames import capture_interval
from pymgran.run.simulate import simulate
from pymgran.run.states import decode_positions, load_states


def short(scene, t_max=0.03):
    return scene.replace(run=scene.run.__class__(t_max_s=t_max, stop_at_rest=False))


@pytest.fixture
def attached(monkeypatch):
    """The observers each run was given."""
    import pymgran.run.simulate as sim

    seen = []
    real = sim.run

    def spy(engine, observers, **kw):
        seen.append(list(observers))
        return real(engine, observers, **kw)

    monkeypatch.setattr(sim, "run", spy)
    return seen


def test_capture_interval():
    assert capture_interval(1000, 1000) == 1
    assert capture_interval(1000, 250) == 4
    with pytest.raises(SceneError, match="above the run's sample rate"):
        capture_interval(1000, 2000)
    with pytest.raises(SceneError, match="> 0"):
        capture_interval(1000, 0)


def test_no_capture_unless_asked(tmp_path, attached, monkeypatch, capsys):
    scene = short(small_scene())
    simulate(scene, tmp_path / "a", progress=False)
    assert not any(isinstance(o, FrameCapture) for o in attached[-1])
    assert not (tmp_path / "a" / "states.npz").exists()
    # the CLI too: a run with --out and no rendering flag records no frame
    assert (
        main(
            [
                "run",
                "--bed-width",
                "0.08",
                "--bed-depth",
                "0.06",
                "--h0",
                "0.05",
                "--n",
                "5",
                "--t-max",
                "0.02",
                "--out",
                str(tmp_path / "b"),
            ]
        )
        == 0
    )
    assert not any(isinstance(o, FrameCapture) for o in attached[-1])
    assert not (tmp_path / "b" / "states.npz").exists()
    assert "captured" not in capsys.readouterr().out


def test_states_file_matches_track(tmp_path, attached):
    scene = short(small_scene(), 0.04)
    res = simulate(scene, tmp_path, progress=False, capture_hz=500)
    cap = [o for o in attached[-1] if isinstance(o, FrameCapture)]
    assert len(cap) == 1 and cap[0].interval == 1 and cap[0].frame_every == 2
    st = load_states(tmp_path)
    rec = st.record
    assert st.complete and st.stopped_by == "" and st.capture_hz == 500
    assert st.name == scene.name and st.seed == scene.bed.seed and st.scene == scene
    track = np.load(tmp_path / "track.npz")
    assert np.allclose(rec.t, track["t"][::2])  # every second 1 ms sample
    assert res["frames"]["count"] == rec.n_frames == len(track["t"][::2])
    k = track["pos"].shape[1]
    assert rec.pos.shape == (rec.n_frames, st.n_bed + k, 2) and rec.pos.dtype == np.float32
    um = 0.5e-6 + 1e-7  # positions are stored to the micrometre (float32 rounding on top)
    assert np.allclose(st.intruder_pos, track["pos"][::2], rtol=0, atol=um)
    with np.load(tmp_path / "states.npz") as z:  # the intruder alone at every sample (the full rate)
        assert np.allclose(z["intruder_t"], track["t"])
        assert np.allclose(decode_positions(z["intruder_delta_um"]), track["pos"], rtol=0, atol=um)
    # compact: frame-to-frame changes in um, compressed (a bed at rest: zeros)
    import zipfile

    raw = rec.n_frames * rec.n * 2 * 4  # format 1: float32, uncompressed
    with zipfile.ZipFile(tmp_path / "states.npz") as zf:
        assert zf.getinfo("pos_delta_um.npy").compress_size < raw / 1.6  # 2.1x right at impact
    assert (rec.kind[: st.n_bed] == 0).all() and (rec.kind[st.n_bed :] == 1).all()
    assert np.allclose(rec.markers["tip"], track["pos"][::2, 0], atol=1e-7)
    assert np.allclose(rec.markers["centre"], track["pos"][::2].mean(axis=1), atol=1e-7)
    assert np.allclose(rec.markers["tail"], track["pos"][::2, -1], atol=1e-7)
    assert rec.cell == (0.0, scene.cell.width_m, 0.0) and rec.surface_y == pytest.approx(res["surface_y_m"])
    assert not list(tmp_path.glob("*.part"))


def test_jet_kinds_and_centre_of_mass_marker(tmp_path):
    scene = short(small_scene("jet", rows=3, columns=2), 0.01)
    res = simulate(scene, None, progress=False, capture_hz=1000)
    rec = res["frames"]["capture"].record()  # in memory: no out_dir
    assert set(rec.markers) == {"centre"}
    assert (rec.kind[-6:] == 3).all() and rec.n_frames == 11
    assert np.allclose(rec.markers["centre"], rec.pos[:, -6:].mean(axis=1), atol=1e-7)


class Boom(Observer):
    def __init__(self, exc, at_s):
        self.exc, self.at_s = exc, at_s

    def observe(self, state):
        if state.t >= self.at_s:
            raise self.exc("stop here")


@pytest.mark.parametrize("exc", [StabilityError, KeyboardInterrupt])
def test_partial_run_keeps_its_frames(tmp_path, exc):
    scene = short(small_scene(), 0.05)
    with pytest.raises(exc):
        simulate(scene, tmp_path, progress=False, capture_hz=1000, observers=[Boom(exc, 0.0125)])
    st = load_states(tmp_path)
    assert not st.complete and st.stopped_by == exc.__name__
    # Boom runs after the capture: the frame it raised on (t = 13 ms) is kept
    assert st.record.t[-1] == pytest.approx(0.013) and st.record.n_frames == 14
    assert not list(tmp_path.glob("*.part"))


def test_cli_rejects_capture_faster_than_sampling(tmp_path, capsys):
    argv = [
        "run",
        "--bed-width",
        "0.08",
        "--bed-depth",
        "0.06",
        "--out",
        str(tmp_path),
        "--video",
        str(tmp_path / "v.mp4"),
        "--capture-hz",
        "5000",
    ]
    assert main(argv) == 2
    assert "above the run's sample rate" in capsys.readouterr().err
    assert main(["run", "--out", str(tmp_path), "--capture-hz", "500"]) == 2


def test_frame_capture_imports_no_rendering():
    """The states format is pymgran.run.states: capturing frames loads nothing of pymgran.render."""
    import subprocess
    import sys

    code = (
        "import sys, pymgran.run.observers.frames, pymgran.run.simulate; "
        "print([m for m in sys.modules if m.startswith('pymgran.render')])"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"
