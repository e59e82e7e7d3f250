"""Tests of pymgran.run.states: the states file written in chunks, read back, in memory."""

import numpy as np

from pymgran.run.states import CHUNK_FRAMES, KIND_CODES, StatesBuffer, StatesWriter, decode_positions, load_states


def static(n_bed, k):
    return dict(
        radius=np.full(n_bed + k, 0.002),
        kind=np.r_[np.zeros(n_bed), 2 * np.ones(k)],
        n_bed=n_bed,
        intruder_kind="flexible",
        cell=(0, 0.1, 0),
        surface_y=0.05,
        capture_hz=1000,
    )


def test_writer_streams_in_chunks(tmp_path):
    n_bed, k, F = 50, 3, 3 * CHUNK_FRAMES + 5
    rng = np.random.default_rng(1)
    frames = rng.uniform(0, 0.1, (F, n_bed + k, 2)).astype(np.float32)
    w = StatesWriter(tmp_path / "states.npz", **static(n_bed, k))
    for i in range(F):
        w.append(i * 1e-3, frames[i, :n_bed], frames[i, n_bed:])
        # never more than one chunk in memory: the rest is on disk already
        assert w.raw_path.stat().st_size == (i + 1) // CHUNK_FRAMES * CHUNK_FRAMES * (n_bed + k) * 8
    path = w.close()
    st = load_states(path)
    um = 0.5e-6 + 1e-8  # stored to the micrometre
    assert np.allclose(np.asarray(st.record.pos), frames, rtol=0, atol=um) and not w.raw_path.exists()
    assert st.record.kind.tolist() == [0] * n_bed + [2] * k
    assert np.allclose(load_states(path, mmap=False).record.pos, frames, rtol=0, atol=um)
    with np.load(path) as z:  # a plain npz for anyone else
        assert z["pos_delta_um"].shape == (F, n_bed + k, 2) and z["pos_delta_um"].dtype == np.int32
        assert np.array_equal(decode_positions(z["pos_delta_um"]), st.record.pos)
        assert np.array_equal(z["pos_delta_um"][0], np.rint(frames[0].astype(float) * 1e6))


def test_buffer_gives_the_record_the_file_loads_as(tmp_path):
    n_bed, k, F = 20, 4, 40
    rng = np.random.default_rng(2)
    frames = rng.uniform(0, 0.1, (F, n_bed + k, 2))
    w, b = StatesWriter(tmp_path / "states.npz", **static(n_bed, k)), StatesBuffer(**static(n_bed, k))
    for i in range(F):
        w.append(i * 1e-3, frames[i, :n_bed], frames[i, n_bed:])
        b.append(i * 1e-3, frames[i, :n_bed], frames[i, n_bed:])
    from_file, in_memory = load_states(w.close()).record, b.record()
    for key in ("t", "pos", "radius", "kind"):
        a, m = getattr(from_file, key), getattr(in_memory, key)
        assert a.dtype == m.dtype and np.array_equal(a, m), key
    assert from_file.pos.dtype == np.float32
    assert set(from_file.markers) == set(in_memory.markers) == {"tip", "centre", "tail"}
    for name in from_file.markers:
        assert np.array_equal(from_file.markers[name], in_memory.markers[name])
    assert from_file.cell == in_memory.cell and from_file.surface_y == in_memory.surface_y
    assert KIND_CODES == {"bed": 0, "rigid": 1, "flexible": 2, "jet": 3}
