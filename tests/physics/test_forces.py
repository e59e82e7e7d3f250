"""pymgran/physics/forces.py against hand-computed cases: rigid sharing, resultant, torque
about the centre of mass, a rod's thirds and track.csv's force columns."""

import numpy as np
import pytest

from pymgran.physics.forces import force_table, resultant, rigid_share, third_count, thirds, torque_about
from pymgran.physics.intruder import rod_offsets


@pytest.mark.parametrize("k", [2, 3, 5, 15])
def test_rigid_share_keeps_the_force_and_the_torque(k):
    r = rod_offsets(k, 0.004) @ np.array([[np.cos(0.3), np.sin(0.3)], [-np.sin(0.3), np.cos(0.3)]])
    f = rigid_share((1e-3, -2e-3), 5e-6, r)
    assert np.allclose(f.sum(axis=0), (1e-3, -2e-3), rtol=0, atol=1e-15)
    assert (r[:, 0] * f[:, 1] - r[:, 1] * f[:, 0]).sum() == pytest.approx(5e-6, rel=1e-12)
    # its power on a rigid motion V, omega is F . V + T omega
    v, w = np.array([0.1, -0.2]), 3.0
    vel = v + w * np.column_stack([-r[:, 1], r[:, 0]])
    assert (f * vel).sum() == pytest.approx(1e-3 * 0.1 + 2e-3 * 0.2 + 5e-6 * 3.0, rel=1e-12)


def test_rigid_share_of_one_bead_is_the_force():
    assert np.allclose(rigid_share((1.0, 2.0), 3.0, np.zeros((1, 2))), [[1.0, 2.0]])


def test_torque_of_a_rod_pushed_at_one_end_is_force_times_lever():
    """A horizontal rod of 5 beads 4 mm apart, pushed up at its tip (x = +8 mm) by 1 N:
    torque +8e-3 N m about its centre, plus the tip's own moment."""
    pos = np.column_stack([np.array([8, 4, 0, -4, -8]) * 1e-3, np.zeros(5)])
    f = np.zeros((5, 2))
    f[0] = (0.0, 1.0)
    assert torque_about(pos, f) == pytest.approx(8e-3)
    assert torque_about(pos, f, np.array([1e-4, 0, 0, 0, 0])) == pytest.approx(8.1e-3)
    assert np.allclose(resultant(f), (0.0, 1.0))


@pytest.mark.parametrize("k, m", [(1, 1), (2, 1), (3, 1), (5, 1), (6, 2), (10, 3), (15, 5)])
def test_thirds(k, m):
    assert third_count(k) == m
    f = np.arange(2 * k, dtype=float).reshape(1, k, 2)
    lead, tail = thirds(f)
    assert np.allclose(lead, f[0, :m].sum(axis=0)) and np.allclose(tail, f[0, k - m :].sum(axis=0))


def test_force_table_columns():
    pos = np.zeros((3, 5, 2))
    pos[..., 0] = np.arange(5)[None, :] * 1e-3
    f = np.ones((3, 5, 2))
    rod = force_table("rigid", pos, f, np.zeros((3, 5)))
    assert list(rod) == ["force_x_n", "force_y_n", "torque_n_m", "lead_x_n", "lead_y_n", "tail_x_n", "tail_y_n"]
    assert np.allclose(rod["force_y_n"], 5) and np.allclose(rod["lead_y_n"], 1) and np.allclose(rod["torque_n_m"], 0)
    assert list(force_table("jet", pos, f, np.zeros((3, 5)))) == ["force_x_n", "force_y_n"]
