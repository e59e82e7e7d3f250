"""The time-against-error benchmark on a tiny grid: one seed, one reference dt, one
pymunk setting, a tiny bed (a few seconds)."""

import csv

import numpy as np
import pytest

from pymgran.study import bench, bench_stats


def test_pareto_mask_and_track_rms():
    m = bench_stats.pareto_mask([1, 2, 3, 4], [0.5, 0.1, 0.2, 0.05])
    assert m.tolist() == [True, True, False, True]
    t = np.linspace(0, 1, 11)
    a = np.column_stack([t, t])
    assert bench_stats.track_rms(t, a, t, a + [0.003, 0.004]) == pytest.approx(0.005)


@pytest.mark.slow
def test_tiny_benchmark(tmp_path):
    plan = bench.Plan(
        width_m=0.06,
        depth_m=0.05,
        seeds=(0,),
        scenes=("bead",),
        pymunk=[(1 / 2000, 10, None, None)],
        ref_dts=(5e-6,),
        t_max_s=0.6,
        skip_study=False,
        width_study=False,
        overhead=False,
        frozen=(("reference", 5e-6),),
        sizes=((0.06, 0.05), (0.12, 0.05)),
        size_t_s=0.01,
    )
    res = bench.run_benchmark(plan, tmp_path, workers=1, log=lambda m: None)
    with open(tmp_path / "time_vs_error.csv") as f:
        rows = list(csv.DictReader(f))
    for col in ("scene", "engine", "dt_s", "iterations", "seed", "wall_s", "final_depth_m", "error_rel", "track_rms_m"):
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
    # the frozen configuration: its own row and summary line, measured against the unfrozen converged run
    frozen = [r for r in rows if r["frozen"] == "true"]
    assert (
        len(frozen) == 1 and frozen[0]["engine"] == "reference" and float(frozen[0]["y_conv_m"]) == pytest.approx(y_ref)
    )
    assert len(res["summary"]) == 3 and sum(s["frozen"] for s in res["summary"]) == 1
    # the bed-size series: each engine, two beds, frozen and not, in one table of the README
    for engine in ("pymunk", "reference"):
        with open(tmp_path / f"size_{engine}" / "bed_size_cost.csv") as f:
            sizes = list(csv.DictReader(f))
        assert [(r["width_m"], r["frozen"]) for r in sizes] == [
            ("0.06", "false"),
            ("0.06", "true"),
            ("0.12", "false"),
            ("0.12", "true"),
        ]
        assert all(r["status"] == "ok" and float(r["cpu_per_sim_s"]) > 0 for r in sizes)
        assert 1.7 < int(sizes[2]["grains"]) / int(sizes[0]["grains"]) < 2.3
    readme = (tmp_path / "README.md").read_text()
    assert "ref 5us frozen" in readme and "Cost against bed size" in readme and "| reference | 0.12 x 0.05 |" in readme


def test_cli_has_bench_and_no_skip():
    from pymgran.cli import make_parser

    p = make_parser()
    assert p.parse_args(["bench", "--quick", "--out", "x"]).quick
    assert p.parse_args(["run", "--no-skip"]).no_skip


def test_overhead_measurement_runs_on_a_small_bed():
    from pymgran.engines.pour import get_bed

    bed = get_bed(bench.make_scene("rigid15", 0, 0.06, 0.05))
    o = bench.measure_overhead(steps=5, repeats=3, run_steps=40, bed=bed)
    assert o["bed_particles"] == len(bed) > 0
    for k in (
        "bare_ms_per_step",
        "engine_ms_per_step",
        "damping_ms_per_step",
        "engine_loop_cpu_ms_per_step",
        "runner_loop_cpu_ms_per_step",
    ):
        assert 0 < o[k] < 1e3, (k, o[k])
    # the ratios are of the measured times (no timing bound here: the machines are shared;
    # `pymgran bench` prints the measured overhead)
    assert o["engine_ratio"] == pytest.approx(o["engine_ms_per_step"] / o["bare_ms_per_step"])
    assert o["runner_over_engine"] == pytest.approx(o["runner_loop_cpu_ms_per_step"] / o["engine_loop_cpu_ms_per_step"])


def test_the_size_series_warms_up_untimed_before_its_first_bed(monkeypatch):
    """The reference's kernels compile on their first call in a process: the series runs the
    first size briefly per freeze setting first and records only the runs after it."""
    from pymgran.study import bench_size

    calls = []

    def fake(w, d, *, seed, t_s, dt, moving, freeze, engine):
        calls.append((w, d, t_s, freeze))
        return dict(
            grains=10,
            bed_s=0.0,
            cpu_per_sim_s=1.0,
            moving_grains=0,
            moving_fraction=0.0,
            awake_end=10,
            sim_s=t_s,
            width_m=w,
            depth_m=d,
            frozen=freeze,
            status="ok",
        ), []

    monkeypatch.setattr(bench_size, "measure", fake)
    rows, _ = bench_size.series([(0.08, 0.06), (0.16, 0.06)], engine="reference", t_s=0.1, log=lambda *_: None)
    warm = [(0.08, 0.06, bench_size.WARM_UP_S, False), (0.08, 0.06, bench_size.WARM_UP_S, True)]
    assert calls[:2] == warm and all(t == 0.1 for _, _, t, _ in calls[2:]) and len(calls) == 6
    assert len(rows) == 4 and all(r["sim_s"] == 0.1 for r in rows)


def test_plot_cost_draws_one_line_per_engine_and_freezing(tmp_path, monkeypatch):
    """plot_cost reads bed_size_cost.csv (frozen as the tables write it: true / false) and
    draws, per freezing, a line through the beds of one depth and one through the beds of one
    width, at (grains, CPU per simulated s); a failed bed and a lone bed draw no line."""
    import matplotlib.axes

    from pymgran.run.tables import write_csv
    from pymgran.study import bench_size

    rows = [
        dict(width_m=w, depth_m=0.5, frozen=fr, status="ok", grains=g, cpu_per_sim_s=c, engine="reference")
        for w, g, fr, c in (
            (0.25, 5814, False, 893.0),
            (1.0, 23360, False, 3612.0),
            (0.25, 5814, True, 321.5),
            (1.0, 23360, True, 522.2),
        )
    ]
    rows += [
        dict(width_m=0.25, depth_m=d, frozen=False, status="ok", grains=g, cpu_per_sim_s=c, engine="reference")
        for d, g, c in ((0.15, 1747, 208.3), (0.6, 6987, 1040.8))
    ]
    rows.append(dict(width_m=0.5, depth_m=0.5, frozen=True, status="bed failed: x", engine="reference"))
    write_csv(tmp_path / "bed_size_cost.csv", rows, bench_size.COLUMNS)
    lines = []
    real_plot = matplotlib.axes.Axes.plot
    monkeypatch.setattr(
        matplotlib.axes.Axes,
        "plot",
        lambda self, x, y, *a, **k: lines.append((list(x), list(y), k["label"])) or real_plot(self, x, y, *a, **k),
    )
    bench_size.plot_cost([tmp_path / "bed_size_cost.csv"], tmp_path / "cost.png")
    assert lines == [
        ([5814, 23360], [893.0, 3612.0], "reference, every grain, widths at 0.5 m deep"),
        ([1747, 5814, 6987], [208.3, 893.0, 1040.8], "reference, every grain, depths at 0.25 m wide"),
        ([5814, 23360], [321.5, 522.2], "reference, frozen far bed, widths at 0.5 m deep"),
    ]
    assert (tmp_path / "cost.png").stat().st_size > 5000


def test_an_interrupted_benchmark_resumes_from_its_rows(tmp_path, monkeypatch):
    """run_jobs with a partial file runs only the jobs without an ok row there: a second call
    runs nothing, a failed row is run again; rows come back in job order."""
    plan = bench.Plan(
        width_m=0.06,
        depth_m=0.05,
        seeds=(0, 1),
        scenes=("bead",),
        pymunk=[(1 / 2000, 10, None, None)],
        ref_dts=(5e-6,),
        skip_study=False,
        width_study=False,
        overhead=False,
    )
    jobs = bench.plan_jobs(plan)
    calls = []

    def fake_run_job(job):
        calls.append(bench.job_key(job))
        return dict(
            _job=bench.job_key(job),
            group=job["group"],
            scene=job["scene"],
            engine=job["engine"],
            seed=job["seed"],
            variant="",
            dt_s=job["numerics"]["dt_s"],
            iterations=10,
            status="ok",
            final_depth_m=0.05,
            wall_s=1.0,
        )

    monkeypatch.setattr(bench, "run_job", fake_run_job)
    monkeypatch.setattr(bench, "_prepare_bed", lambda args: args)
    partial = tmp_path / "rows.pkl"
    first = bench.run_jobs(jobs, 1, log=lambda m: None, partial=partial)
    assert len(calls) == len(jobs) == 4 and [r["_job"] for r in first] == [bench.job_key(j) for j in jobs]
    calls.clear()
    logs = []
    again = bench.run_jobs(jobs, 1, log=logs.append, partial=partial)
    assert calls == [] and again == first and "resumed: 4 of 4 runs" in logs[0]
    rows = bench._load(partial)
    rows[2]["status"] = "error"
    bench._dump(partial, rows)
    third = bench.run_jobs(jobs, 1, log=lambda m: None, partial=partial)
    assert calls == [bench.job_key(jobs[2])] and [r["_job"] for r in third] == [bench.job_key(j) for j in jobs]


def test_the_grid_comes_before_the_skip_and_width_groups():
    groups = [j["group"] for j in bench.plan_jobs(bench.full_plan())]
    assert groups == sorted(groups, key=["grid", "skip", "width"].index)


def test_a_complete_size_series_is_not_measured_again(tmp_path, monkeypatch):
    from pymgran.run.tables import write_csv
    from pymgran.study import bench_size

    plan = bench.Plan(
        width_m=0.06, depth_m=0.05, seeds=(0,), scenes=("bead",), pymunk=[], sizes=((0.06, 0.05), (0.12, 0.05))
    )
    measured = []
    monkeypatch.setattr(bench_size, "series", lambda sizes, engine, **kw: measured.append(engine) or ([], []))
    rows = [
        dict(width_m=w, depth_m=0.05, frozen=fr, status="ok", engine="pymunk")
        for w in (0.06, 0.12)
        for fr in (False, True)
    ]
    for engine in ("pymunk", "reference"):
        (tmp_path / f"size_{engine}").mkdir()
    write_csv(tmp_path / "size_pymunk" / "bed_size_cost.csv", rows, bench_size.COLUMNS)
    write_csv(tmp_path / "size_reference" / "bed_size_cost.csv", rows[:3], bench_size.COLUMNS)  # one bed short
    logs = []
    bench.run_sizes(plan, tmp_path, log=logs.append)
    assert measured == ["reference"] and any("size series (pymunk): already in" in m for m in logs)


@pytest.mark.slow
def test_a_killed_benchmark_stops_its_workers_and_resumes(tmp_path):
    """SIGTERM to `pymgran bench`: exit 130, no worker process left running (they used to go
    on, orphaned), the runs done kept in rows.pkl for the next run into the same folder."""
    import signal
    import subprocess
    import sys
    import time

    from test_sweep import assert_group_gone, kill_group

    out = tmp_path / "b"
    argv = [
        sys.executable,
        "-m",
        "pymgran.cli",
        "bench",
        "--quick",
        "--out",
        str(out),
        "--workers",
        "2",
        "--seeds",
        "1",
        "--no-sizes",
        "--no-overhead",
    ]
    proc = subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, start_new_session=True)
    try:
        deadline = time.monotonic() + 300
        while time.monotonic() < deadline and proc.poll() is None and not (out / "rows.pkl").exists():
            time.sleep(0.05)
        assert proc.poll() is None, proc.stderr.read()
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(timeout=30) == 130
        assert_group_gone(proc.pid, 10)
    finally:
        kill_group(proc)
    assert len(bench._load(out / "rows.pkl")) >= 1
