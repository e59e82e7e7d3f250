"""Paired comparisons (pymgran/study/paired.py): the paired mean and its standard error, the
table's counts of unstable and floor/wall-limited runs, and a study that resumes."""

import math

import numpy as np

from pymgran.study import paired as pairs


def row(seed, arm, depth, unstable=False, floor=0, wall=1.0):
    return dict(
        scene="bead",
        seed=seed,
        arm=arm,
        final_depth_m=depth,
        final_tilt_deg=None,
        stop_reason="unstable: at step 9" if unstable else "rest",
        wall_time_s=wall,
        cpu_time_s=None,
        frozen_fraction_mean=None,
        floor_limited=floor,
        wall_limited=0,
    )


def test_paired_mean_and_standard_error_by_hand():
    a, b = [0.05, 0.06, 0.04], [0.052, 0.057, 0.046]
    rows = [row(s, "a", a[s]) for s in range(3)] + [row(s, "b", b[s]) for s in range(3)]
    mean, sem, n = pairs.paired(rows, "final_depth_m", "arm", "a", "b")
    d = np.subtract(b, a)
    assert n == 3 and math.isclose(mean, d.mean()) and math.isclose(sem, d.std(ddof=1) / math.sqrt(3))


def test_an_unstable_run_leaves_its_pair_out_and_the_table_counts_it():
    rows = [
        row(0, "a", 0.05, wall=2.0),
        row(0, "b", 0.049),
        row(1, "a", 0.06, floor=1),
        row(1, "b", float("nan"), unstable=True),
        row(2, "a", 0.05),
    ]  # seed 2 has no pair
    mean, _, n = pairs.paired(rows, "final_depth_m", "arm", "a", "b")
    assert n == 1 and abs(mean + 0.001) < 1e-12
    line = pairs.summary(rows, "arm", "a", "b")[1].split()
    assert line[:2] == ["bead", "1"] and line[-2:] == ["1", "1"]  # 1 unstable, 1 floor-limited
    assert "x" in line[-5] and math.isclose(float(line[-4]), 2.0)  # time a / b of the one pair


def test_a_study_appends_each_run_and_a_rerun_runs_only_what_is_missing(tmp_path):
    calls = []

    def fn(task):
        calls.append(task)
        label, seed, arm = task
        return dict(row(seed, arm, 0.01 * (seed + 1) + (0.001 if arm == "b" else 0.0)), scene=label)

    tasks = [("bead", s, arm) for s in range(2) for arm in ("a", "b")]
    rows = pairs.run_study("t", fn, tasks[:3], str(tmp_path), "arm", str, lambda t: t, workers=1)
    assert len(rows) == 3 and len(calls) == 3
    rows = pairs.run_study("t", fn, tasks, str(tmp_path), "arm", str, lambda t: t, workers=1)
    assert len(rows) == 4 and calls[3:] == [tasks[3]]  # only the missing run
    again = pairs.read_rows(tmp_path / "t.csv", "arm")
    assert sorted((r["seed"], r["arm"]) for r in again) == [(0, "a"), (0, "b"), (1, "a"), (1, "b")]
    mean, sem, n = pairs.paired(again, "final_depth_m", "arm", "a", "b")
    assert n == 2 and math.isclose(mean, 0.001) and sem < 1e-12


def test_a_run_with_both_flags_counts_once_as_limited():
    both = dict(row(0, "a", 0.05, floor=1), wall_limited=1)
    assert pairs.is_limited(both) and not pairs.is_limited(row(1, "a", 0.05))
    assert pairs.limited([both, row(1, "a", 0.05), row(2, "a", 0.05, floor=1)]) == 2
