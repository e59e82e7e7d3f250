"""The time-against-error benchmark on a tiny grid: one seed, one reference dt, one
pymunk setting, a tiny bed (a few seconds)."""

import csv

import numpy as np
import pytest

from pymgran import bench, bench_stats


def test_pareto_mask_and_track_rms():
    m = bench_stats.pareto_mask([1, 2, 3, 4], [0.5, 0.1, 0.2, 0.05])
    assert m.tolist() == [True, True, False, True]
    t = np.linspace(0, 1, 11)
    a = np.column_stack([t, t])
    assert bench_stats.track_rms(t, a, t, a + [0.003, 0.004]) == pytest.approx(0.005)


@pytest.mark.slow
def test_tiny_benchmark(tmp_path):
    plan = bench.Plan(width_m=0.06, depth_m=0.05, seeds=(0,), scenes=("bead",), pymunk=[(1 / 2000, 10, None, None)],
                      ref_dts=(5e-6,), t_max_s=0.6, skip_study=False, width_study=False, overhead=False)
    res = bench.run_benchmark(plan, tmp_path, workers=1, log=lambda m: None)
    with open(tmp_path / "time_vs_error.csv") as f:
        rows = list(csv.DictReader(f))
    for col in ("scene", "engine", "dt_s", "iterations", "seed", "wall_s", "final_depth_m", "error_rel",
                "track_rms_m"):
        assert col in rows[0]
    assert {r["engine"] for r in rows} == {"pymunk", "reference"}
    assert all(r["status"] == "ok" for r in rows), rows
    ref = next(r for r in rows if r["engine"] == "reference")
    pm = next(r for r in rows if r["engine"] == "pymunk")
    assert float(ref["dt_s"]) == pytest.approx(5e-6)
    assert float(ref["error_rel"]) == 0.0 and float(ref["track_rms_m"]) == 0.0
    y, y_ref = float(pm["final_depth_m"]), float(ref["final_depth_m"])
    assert float(pm["y_conv_m"]) == pytest.approx(y_ref)
    assert float(pm["error_rel"]) == pytest.approx(abs(y - y_ref) / y_ref)
    assert float(pm["wall_s"]) > 0 and int(pm["iterations"]) == 10
    assert (tmp_path / "time_vs_error.png").stat().st_size > 0
    assert (tmp_path / "README.md").exists()
    assert len(res["summary"]) == 2


def test_cli_has_bench_and_no_skip():
    from pymgran.cli import make_parser

    p = make_parser()
    assert p.parse_args(["bench", "--quick", "--out", "x"]).quick
    assert p.parse_args(["run", "--no-skip"]).no_skip


def test_overhead_measurement_runs_on_a_small_bed():
    from pymgran.bed import get_bed

    bed = get_bed(bench.make_scene("rigid15", 0, 0.06, 0.05))
    o = bench.measure_overhead(steps=5, repeats=3, run_steps=40, bed=bed)
    assert o["bed_particles"] == len(bed) > 0
    for k in ("bare_ms_per_step", "engine_ms_per_step", "damping_ms_per_step", "engine_loop_cpu_ms_per_step",
              "runner_loop_cpu_ms_per_step"):
        assert 0 < o[k] < 1e3, (k, o[k])
    # the ratios are of the measured times (no timing bound here: the machines are shared;
    # `pymgran bench` prints the measured overhead)
    assert o["engine_ratio"] == pytest.approx(o["engine_ms_per_step"] / o["bare_ms_per_step"])
    assert o["runner_over_engine"] == pytest.approx(o["runner_loop_cpu_ms_per_step"] / o["engine_loop_cpu_ms_per_step"])
