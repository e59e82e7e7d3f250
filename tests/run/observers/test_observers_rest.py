"""The rest detector and the wall / floor reach, on synthetic states."""

import numpy as np
import pytest

from pymgran.bed.bed import BedState
from pymgran.engines.base import State
from pymgran.model.scene import RunControl
from pymgran.run.observers import BedReach, RestDetector

DT = 1e-3  # 1000 Hz samples


def _feed(det, track):
    """Feed (samples, beads, 2) positions; return the first stop reason's sample index or None."""
    for i, p in enumerate(track):
        if det.observe(State(i * DT, i, p, np.zeros_like(p))) is not None:
            return i
    return None


def _detector(**kw):
    rc = RunControl()
    return RestDetector(rc.rest_window_s, rc.rest_displacement_m, DT, **kw)


def test_default_rest_is_1e_4_m_s_over_50_ms():
    rc = RunControl()
    assert rc.rest_window_s == 0.05 and rc.rest_displacement_m / rc.rest_window_s == pytest.approx(1e-4)


def test_a_bead_creeping_at_0_3_mm_s_is_not_at_rest_and_reports_its_speed():
    t = np.arange(2000) * DT
    creep = 3e-4  # m/s, the creep of single beads under a glass without static friction
    track = np.stack([np.column_stack([0.1 + 0 * t, 0.05 - creep * t])], axis=1)  # (samples, 1, 2)
    det = _detector()
    assert _feed(det, track) is None and det.rest_time_s is None
    assert det.window_s == pytest.approx(0.05)
    assert det.displacement_max_m == pytest.approx(creep * 0.05, rel=1e-9)
    assert det.speed_m_s == pytest.approx(creep, rel=1e-9)


def test_a_still_bead_is_at_rest_after_one_window():
    track = np.tile([[[0.1, 0.05], [0.1, 0.0547]]], (2000, 1, 1))
    track[:300, 0, 1] += np.linspace(0.02, 0.01, 300)  # falls, then stops dead at sample 300
    det = _detector()
    i = _feed(det, track)
    assert i == 300 + 50  # stops once a whole still window has passed
    assert det.rest_time_s == pytest.approx(0.300)
    assert det.speed_m_s == pytest.approx(0.0, abs=1e-12)


def test_measuring_only_never_stops_and_keeps_the_last_window():
    track = np.tile([[[0.1, 0.05]]], (800, 1, 1))
    track[-100:, 0, 0] += np.linspace(0, 1e-4, 100)  # a 0.1 mm slip at the end
    det = RestDetector(0.5, 5e-5, DT, stop=False)
    assert _feed(det, track) is None
    assert det.displacement_max_m == pytest.approx(1e-4, rel=1e-9)
    assert det.speed_m_s == pytest.approx(2e-4, rel=1e-9)
    short = RestDetector(0.5, 5e-5, DT)
    assert _feed(short, track[:100]) is None and short.speed_m_s is None  # no full window yet


@pytest.mark.parametrize("speed, at_rest", [(1.5e-4, False), (0.5e-4, True)])
def test_the_default_window_parts_creep_on_either_side_of_1e_4_m_s(speed, at_rest):
    t = np.arange(1000) * DT
    track = np.column_stack([0.1 + 0 * t, 0.05 - speed * t])[:, None, :]
    track[:200, 0, 1] += np.linspace(0.02, 0.0, 200)  # falls fast, then creeps
    i = _feed(_detector(), track)
    if at_rest:  # found as soon as one window of creep has passed
        assert i == 199 + 50  # the fall ends at sample 199
    else:
        assert i is None


def test_scan_stops_a_recorded_track_where_the_run_would_have_stopped():
    track = np.tile([[[0.1, 0.05]]], (400, 1, 1))
    track[:120, 0, 1] += np.linspace(0.01, 0.0, 120)
    t = np.arange(len(track)) * DT
    assert _detector().scan(t, track) == _feed(_detector(), track) == 119 + 50
    assert _detector().scan(t[:150], track[:150]) is None


def _grid_bed(width=0.1, depth=0.05, r=2.35e-3):
    xs = np.arange(r, width - r + 1e-12, 2 * r)
    ys = np.arange(r, depth - r + 1e-12, 2 * r)
    pos = np.array([(x, y) for y in ys for x in xs])
    n = len(pos)
    return BedState(pos, np.full(n, r), np.full(n, 1.7e-6), depth, 0.9, (0.0, width, 0.0))


def _reach(bed, end, intruder=(0.05, 0.03)):
    """BedReach over a run whose intruder (one bead of the grains' size) ends at `intruder`."""
    obs = BedReach(bed)
    bead = np.array([intruder], float)
    obs.observe(State(0.0, 0, bead, np.zeros((1, 2)), bed.pos.copy(), np.zeros_like(bed.pos)))
    obs.finish(State(1.0, 10, bead, np.zeros((1, 2)), end, np.zeros_like(end)))
    return obs


def test_bed_reach_counts_the_intruders_disturbance_at_the_walls_and_the_floor_only():
    bed = _grid_bed()
    d = 2 * 2.35e-3
    assert BedReach.interval > 10**9 and BedReach.needs_bed  # the bed is read at t = 0 (and at the end)
    x, y = bed.pos.T
    end = bed.pos.copy()
    end[np.hypot(x - 0.05, y - 0.03) < 0.02] += (0, -2 * d)  # around the intruder: moved, 2.5 cm from every side
    end += 0.4 * d * np.array([1.0, 0.0])  # everything crept 0.4 d: below the 0.5 d threshold
    r = _reach(bed, end)
    assert r.wall_moved == 0 and r.floor_moved == 0
    end = bed.pos.copy()
    row = np.abs(y - y[np.argmin(np.abs(y - 0.03))]) < 1e-9  # one row of grains, wall to wall, at 3 cm
    column = np.rint((x - d / 2) / d).astype(int)  # the grid's column, 0 at the left wall
    end[row & (x < 0.05) & (column % 2 == 0)] += (0.0, 0.6 * d)  # every other grain, intruder to left wall
    r = _reach(bed, end)
    assert r.wall_moved == 1 and r.floor_moved == 0  # the chain (its gaps bridged) reached the left wall


def test_a_grain_moved_at_a_wall_away_from_the_intruders_disturbance_is_not_the_intruders():
    bed = _grid_bed()
    d = 2 * 2.35e-3
    x, y = bed.pos.T
    end = bed.pos.copy()
    end[np.hypot(x - 0.05, y - 0.03) < 0.01] += (0, -2 * d)  # the intruder's own disturbance
    corner, mid_wall = np.argmin(x + y), np.argmin(np.abs(y - 0.03) + x)
    mid_floor = np.argmin(np.abs(x - 0.05) + y)
    end[[corner, mid_wall, mid_floor]] += (0.0, 0.6 * d)  # creep at the walls and the floor, 4 cm away
    r = _reach(bed, end)
    assert r.wall_moved == 0 and r.floor_moved == 0
    r = _reach(bed, end, intruder=bed.pos[mid_floor] + (0.0, d))  # an intruder that ends beside the floor grain
    assert r.wall_moved == 0 and r.floor_moved == 1
