"""Forces on the intruder, engine-neutral: sharing a rigid body's load over its beads,
the resultant, the torque about the centre of mass, the load on a rod's thirds.

Conventions: forces in N, torques in N m about +z (counter-clockwise positive: with
y up and tilt_deg = atan2(tip_x - tail_x, tail_y - tip_y), a positive torque drives
the signed tilt up, d(tilt)/dt = omega). Arrays are per bead, bead 0 = a rod's tip;
a leading axis of samples is allowed everywhere. Plain numpy, no engine imports.
"""

from __future__ import annotations

import numpy as np


def rigid_share(force, torque, offsets) -> np.ndarray:
    """A rigid body's force F (2,) N and torque T (N m) shared over its beads at offsets
    r_i (k, 2) m from its centre of mass (sum r_i = 0): f_i = F / k + T z x r_i / sum |r_i|^2,
    so that sum f_i = F and sum r_i x f_i = T (the least-norm such sharing; a bead's
    own velocity v_i = V + omega z x r_i then gives sum f_i . v_i = F . V + T omega).
    One bead (sum |r_i|^2 = 0): f_0 = F, the torque is dropped."""
    r = np.asarray(offsets, float)
    rr = float((r**2).sum())
    f = np.broadcast_to(np.asarray(force, float) / len(r), r.shape).copy()
    if rr > 0:
        f += (float(torque) / rr) * np.column_stack([-r[:, 1], r[:, 0]])
    return f


def resultant(force: np.ndarray) -> np.ndarray:
    """Sum over the beads: (..., k, 2) -> (..., 2) N."""
    return np.asarray(force).sum(axis=-2)


def torque_about(pos: np.ndarray, force: np.ndarray, moment: np.ndarray | None = None) -> np.ndarray:
    """Torque about the beads' centre of mass (equal beads), N m: sum_i (x_i - x_c) x f_i,
    plus sum_i moment_i (the forces' moments about each bead's own centre) if given.
    pos, force (..., k, 2); moment (..., k)."""
    r = pos - pos.mean(axis=-2, keepdims=True)
    t = (r[..., 0] * force[..., 1] - r[..., 1] * force[..., 0]).sum(axis=-1)
    return t if moment is None else t + np.asarray(moment).sum(axis=-1)


def third_count(k: int) -> int:
    """Beads in a third of a rod of k beads: k // 3, at least 1."""
    return max(1, int(k) // 3)


def thirds(force: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(leading, trailing): the resultant on the tip's third (beads 0 .. k//3 - 1) and on
    the tail's third (the last k//3 beads), (..., 2) N."""
    m = third_count(force.shape[-2])
    return force[..., :m, :].sum(axis=-2), force[..., -m:, :].sum(axis=-2)


def force_table(kind: str, pos: np.ndarray, contact: np.ndarray, moment: np.ndarray) -> dict:
    """track.csv's force columns, name -> (samples,) array: the resultant contact force
    (force_x_n, force_y_n) and, for rods, its torque about the centre of mass with the
    beads' own moments (torque_n_m), and the resultants on the leading (tip) and
    trailing (tail) third (lead_x_n ... tail_y_n). pos, contact (samples, k, 2), moment
    (samples, k)."""
    f = resultant(contact)
    cols = {"force_x_n": f[:, 0], "force_y_n": f[:, 1]}
    if kind != "jet":
        cols["torque_n_m"] = torque_about(pos, contact, moment)
        lead, tail = thirds(contact)
        cols.update(lead_x_n=lead[:, 0], lead_y_n=lead[:, 1], tail_x_n=tail[:, 0], tail_y_n=tail[:, 1])
    return cols
