"""Tests of pymgran.render.record (as_record) and the intruder track it feeds."""

import numpy as np
import pytest

from pymgran.render import as_record, intruder_track


def test_as_record_from_dict_npz_and_intruder_track(tmp_path):
    F, n = 4, 3
    pos = np.zeros((F, n, 2), np.float32)
    pos[:, 2, 0] = np.arange(F) * 0.01
    d = dict(
        t=np.arange(F) * 1e-3,
        pos=pos,
        radius=np.full(n, 0.00235, np.float32),
        kind=np.array([0, 0, 3], np.uint8),
        cell=np.array([-0.1, 0.1, 0.0]),
        surface_y=0.05,
        markers_tip=np.ones((F, 2), np.float32),
    )
    np.savez(tmp_path / "run.npz", **d)
    for src in (d, tmp_path / "run.npz", str(tmp_path / "run.npz")):
        rec = as_record(src)
        assert rec.n_frames == F and rec.n == n
        assert rec.cell == (-0.1, 0.1, 0.0) and rec.surface_y == 0.05
        assert set(rec.markers) == {"tip"}
        np.testing.assert_allclose(intruder_track(rec)[:, 0], np.arange(F) * 0.01, atol=1e-7)
    assert as_record(rec) is rec
    assert rec.frame_index(0.0021) == 2
    with pytest.raises(ValueError, match="kind"):
        as_record(dict(d, kind=np.zeros(2, np.uint8)))
    walls = dict(d, walls=d["cell"])
    del walls["cell"]
    assert as_record(walls).cell == (-0.1, 0.1, 0.0)
    with pytest.raises(ValueError, match="record lacks"):
        as_record(dict(t=d["t"]))
