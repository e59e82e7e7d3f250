"""Realisations from one bed (pymgran/study/realisations.py): the two-way table by hand, and
that a bed effect shows in F_bed while independent drops do not."""

import math

import numpy as np
from scipy import stats

from pymgran.study import realisations


def rows_of(y, offsets, **extra):
    return [
        dict(scene="bead", seed=s, offset_m=o, final_depth_m=float(y[s][j]), floor_limited=0, wall_limited=0, **extra)
        for s in range(len(y))
        for j, o in enumerate(offsets)
    ]


def test_two_way_table_by_hand():
    y = [[0.050, 0.054], [0.047, 0.049], [0.056, 0.052]]
    s = realisations.spread(rows_of(y, [-0.3, 0.3]))
    a = np.array(y)
    bed_ss = 2 * np.sum((a.mean(1) - a.mean()) ** 2)
    off_ss = 3 * np.sum((a.mean(0) - a.mean()) ** 2)
    res_ss = np.sum((a - a.mean()) ** 2) - bed_ss - off_ss
    f_bed = (bed_ss / 2) / (res_ss / 2)
    assert s["beds"] == 3 and s["offsets"] == 2 and s["used"] == 6
    assert math.isclose(s["F_bed"], f_bed) and math.isclose(s["p_bed"], stats.f.sf(f_bed, 2, 2))
    assert math.isclose(s["F_offset"], (off_ss / 1) / (res_ss / 2))
    within = np.sum((a - a.mean(1, keepdims=True)) ** 2) / 3
    assert math.isclose(s["sd_within_bed"], math.sqrt(within))
    assert math.isclose(s["mean"], a.mean()) and math.isclose(s["sem"], a.std(ddof=1) / math.sqrt(6))


def test_a_bed_effect_is_found_and_independent_drops_are_not():
    rng = np.random.default_rng(1)
    offsets = [-0.3, 0.0, 0.3]
    noise = rng.normal(0.05, 0.003, (12, 3))
    shared = noise + rng.normal(0.0, 0.01, (12, 1))  # each bed shifts all its drops together
    free, tied = realisations.spread(rows_of(noise, offsets)), realisations.spread(rows_of(shared, offsets))
    assert tied["p_bed"] < 1e-3 and tied["sd_within_bed"] < 0.5 * tied["sd_across_beds"]
    assert free["p_bed"] > 0.01 and 0.6 < free["sd_within_bed"] / free["sd_across_beds"] < 1.6


def test_limited_runs_and_incomplete_beds_are_left_out_and_counted():
    rows = rows_of([[0.05, 0.051], [0.049, 0.052], [0.048, 0.05]], [-0.3, 0.3])
    rows[0]["wall_limited"] = 1  # bed 0 loses a position: the whole bed goes
    rows.append(dict(rows[2], seed=3, offset_m=-0.3))  # bed 3 has one position only
    s = realisations.spread(rows)
    assert s["beds"] == 2 and s["seeds"] == [1, 2] and s["runs"] == 7
    line = realisations.summary(rows)[1].split()
    assert line[0] == "bead" and line[-1] == "1"  # one limited run
