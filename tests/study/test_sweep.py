"""Sweeps: spec expansion and validation, the resumable CSV, local processes vs a
Dask cluster, a killed sweep resumed, a failing scene recorded.

The runs are tiny (80 x 60 mm bed, H0 = 5 cm, N = 2-4, t_max 0.2 s), about a
second each on a warm worker. The time step is 1e-4 s rather than the default
2.5e-4 s: on a bed this small the stability guard may stop a default-step run
(a row with status error), and these tests want to know which rows fail."""

import contextlib
import io
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pymgran import cli
from pymgran.model.errors import SceneError
from pymgran.model.scene import Scene
from pymgran.study.sweep import (
    RESULT_COLUMNS,
    ResultsTable,
    SweepError,
    columns_for,
    expand,
    load_sweep,
    read_rows,
    run_sweep,
)


def main(argv):
    """``pymgran sweep ARGS``."""
    return cli.main(["sweep", *argv])


TINY_BASE = """
[base.cell]
width_m = 0.08
[base.bed]
depth_m = 0.06
[base.drop]
h0_m = 0.05
[base.run]
t_max_s = 0.2
stop_at_rest = true
[base.pymunk]
dt_s = 1e-4
"""

# 2 kinds x 2 seeds of N = 3 rods, a 2 x 2 jet, and one scene whose bed file
# does not exist: it passes validation (only values are checked) and fails when run
MIXED_SPEC = (
    TINY_BASE
    + """
[grid]
"intruder.kind" = ["rigid", "flexible"]
"intruder.n" = [3]
"bed.seed" = [0, 1]

[[cases]]
"intruder.kind" = "jet"
"intruder.rows" = 2
"intruder.columns" = 2

[[cases]]
"intruder.n" = 3
"bed.file" = "no_such_bed.npz"
"""
)

# six rod runs for the kill test
KILL_SPEC = (
    TINY_BASE
    + """
[grid]
"intruder.kind" = ["rigid", "flexible"]
"intruder.n" = [2, 3, 4]
"bed.seed" = [0]
"""
)


def write(path: Path, text: str) -> Path:
    path.write_text(text)
    return path


def comparable(rows):
    """Rows as a set, without the one column that differs from run to run."""
    return {tuple(sorted((k, v) for k, v in r.items() if k != "wall_time_s")) for r in rows}


# -- the spec ------------------------------------------------------------------


def test_expand_grid_and_cases(tmp_path):
    sweep = load_sweep(write(tmp_path / "s.toml", MIXED_SPEC))
    names = [t.name for t in sweep.tasks]
    assert names == [
        "rigid3_h5cm_seed0_pymunk",
        "rigid3_h5cm_seed1_pymunk",
        "flexible3_h5cm_seed0_pymunk",
        "flexible3_h5cm_seed1_pymunk",
        "jet2x2_h5cm_seed0_pymunk",
        "rigid3_h5cm_seed0_pymunk",
    ]
    assert len({t.hash for t in sweep.tasks}) == 6
    assert sweep.param_columns == (
        "intruder.kind",
        "intruder.n",
        "bed.seed",
        "intruder.rows",
        "intruder.columns",
        "bed.file",
    )
    jet = sweep.tasks[4]
    assert jet.scene.intruder.material == "steel" and jet.params["intruder.n"] == 4
    assert sweep.tasks[2].scene.intruder.material == "magnet"  # the kind's own material
    assert sweep.tasks[0].scene.cell.width_m == 0.08 and sweep.tasks[0].scene.run.t_max_s == 0.2
    # a relative bed file is taken from the spec's folder
    assert sweep.tasks[5].params["bed.file"] == str(tmp_path / "no_such_bed.npz")
    cols = sweep.columns
    assert cols[:3] == ("scene_hash", "scene_name", "status") and cols[-1] == "error"
    assert set(RESULT_COLUMNS) <= set(cols) and "intruder.kind" in cols


def test_key_spellings_are_equivalent():
    a = expand({"grid": {"intruder.n": [1, 2], "bed": {"seed": 3}}})
    b = expand({"grid": {"intruder": {"n": [1, 2]}, "bed.seed": [3]}})
    assert [t.hash for t in a.tasks] == [t.hash for t in b.tasks] and len(a.tasks) == 2
    assert len(expand({}).tasks) == 1  # no grid: the base scene
    # identical scenes are run once
    assert len(expand({"grid": {"bed.seed": [0, 0, 1]}}).tasks) == 2
    assert expand({"grid": {"engine": ["pymunk", "reference"]}}).columns.count("engine") == 1


def test_the_reference_by_glass_friction_spec_is_the_bead_and_rod_at_pymunks_kind_of_constant():
    """scenarios/reference_by_glass_friction.toml: the reference engine, beta 1e-5 kg/s and one glass
    friction on every material, the bead and the rigid rod of 15 on the default bed, 8 seeds each."""
    spec = Path(__file__).resolve().parents[2] / "scenarios" / "reference_by_glass_friction.toml"
    tasks = load_sweep(spec).tasks
    assert len(tasks) == 32 and {t.scene.engine for t in tasks} == {"reference"}
    for t in tasks:
        m = t.scene.materials
        assert {x.wall_damping_kg_s for x in (m.eps, m.steel, m.magnet)} == {1e-5}
        assert len({x.glass_friction for x in (m.eps, m.steel, m.magnet)}) == 1
        assert t.scene.bed.pour_glass and t.scene.bed.depth_m == 0.40
    assert sorted({(t.scene.intruder.kind, t.scene.intruder.n) for t in tasks}) == [("jet", 1), ("rigid", 15)]


def test_the_width_check_spec_is_the_four_screening_scenes_on_a_bed_twice_the_default_width():
    """scenarios/width_check.toml: the default model but the cell (and bed) 0.5 m wide, the bead,
    the 15 x 1 jet and the rods of 15, 8 seeds each."""
    spec = Path(__file__).resolve().parents[2] / "scenarios" / "width_check.toml"
    tasks = load_sweep(spec).tasks
    default = Scene()
    assert len(tasks) == 32
    for t in tasks:
        assert t.scene.cell.width_m == 2 * default.cell.width_m
        assert t.scene.replace(cell=default.cell, intruder=default.intruder, bed=default.bed) == default
    scenes = {(t.scene.intruder.kind, t.scene.intruder.n, t.scene.intruder.rows) for t in tasks}
    assert len(scenes) == 4 and {t.scene.bed.seed for t in tasks} == set(range(8))


def test_a_glass_law_axis_takes_each_laws_own_pour_unless_the_spec_sets_it():
    pours = lambda spec: [t.scene.bed.pour_glass for t in expand(spec).tasks]  # noqa: E731
    assert pours({"grid": {"glass.law": ["janssen", "none"]}}) == [True, False]
    assert pours({"grid": {"glass.law": ["janssen", "constant"], "bed.pour_glass": [False]}}) == [False, False]


@pytest.mark.parametrize(
    "spec, words",
    [
        ({"grid": {"intruder.nn": [1]}}, ["intruder.nn", "[grid]"]),
        ({"grid": {"intruder.n": [5, 0]}}, ["intruder.n", "intruder.n = 0"]),
        ({"grid": {"drop.h0_m": [-1.0]}}, ["drop.h0_m"]),
        ({"grid": {"intruder.rows": [3]}}, ["intruder.rows", "jets only"]),
        ({"grid": {"engine": ["pymunk", "box2d"]}}, ["engine", "box2d"]),
        ({"grid": {"bed.seed": []}}, ["bed.seed", "empty"]),
        ({"grid": {"bed": [1]}}, ["'bed'", "section"]),
        ({"base": {"bed": {"seed": [1, 2]}}}, ["bed.seed", "[base]"]),
        ({"base": {"cell": {"width": 0.1}}}, ["cell.width", "[base]"]),
        ({"cases": [{"intruder.kind": "jet", "intruder.columns": [1, 0]}]}, ["intruder.columns", "[[cases]] #1"]),
        ({"grids": {}}, ["grids"]),
    ],
)
def test_bad_spec_names_the_key(spec, words):
    with pytest.raises(SceneError) as ex:
        expand(spec)
    msg = str(ex.value)
    assert all(w in msg for w in words), msg
    assert "\n" not in msg


def test_bad_spec_is_one_line_exit_2(tmp_path, capsys):
    spec = write(tmp_path / "s.toml", TINY_BASE + '[grid]\n"intruder.n" = [3, -1]\n')
    assert main([str(spec), "--out", str(tmp_path / "r.csv")]) == 2
    err = capsys.readouterr().err
    assert "intruder.n" in err and err.count("\n") == 1 and "Traceback" not in err
    assert not (tmp_path / "r.csv").exists()  # nothing ran, nothing written
    write(spec, "[grid\n")
    assert main([str(spec), "--out", str(tmp_path / "r.csv")]) == 2
    assert "not valid TOML" in capsys.readouterr().err
    assert main([str(tmp_path / "missing.toml"), "--out", str(tmp_path / "r.csv")]) == 2
    with pytest.raises(SystemExit) as ex:
        main([str(spec), "--out", "r.csv", "--workers", "2", "--scheduler", "tcp://127.0.0.1:1"])
    assert ex.value.code == 2


def test_cli_registers_the_sweep_subcommand(tmp_path, capsys):
    parser = cli.make_parser()
    spec = write(tmp_path / "s.toml", MIXED_SPEC)
    args = parser.parse_args(["sweep", str(spec), "--out", str(tmp_path / "r.csv"), "--dry-run"])
    assert args.func is cli.cmd_sweep and args.workers is None and args.scheduler is None
    assert args.func(args) == 0
    out = capsys.readouterr().out
    assert "6 scenes, 0 done" in out and out.count("todo") == 6


# -- the table -----------------------------------------------------------------

COLS = columns_for(["bed.seed"])


def _row(h, status="ok", **kw):
    return {"scene_hash": h, "scene_name": f"scene{h}", "status": status, "bed.seed": 0, **kw}


def test_resume_drops_partial_line_duplicates_and_retried_errors(tmp_path):
    path = tmp_path / "r.csv"
    with ResultsTable(path, COLS) as t:
        t.append(_row("a", final_depth_m=0.05, at_rest=True, final_tilt_deg=None))
        t.append(_row("b", "error", error="SceneError: boom"))
        t.append(_row("c", "error", error="x"))
        t.append(_row("d"))
        t.append(_row("d"))  # a duplicate (not written by a sweep, but possible by hand)
    with open(path, "a") as f:
        f.write("e,scene_e,ok,0,pym")  # a line cut short by a kill
    with ResultsTable(path, COLS, retry={"a", "b", "d", "e"}) as t:
        assert t.done == {"a", "d"}  # c's error row is kept: c is not in this sweep
        assert t.kept_errors == 1 and t.dropped == 3
        t.append(_row("b"))
    rows = read_rows(path)
    assert [r["scene_hash"] for r in rows] == ["a", "c", "d", "b"]
    assert rows[0]["at_rest"] == "true" and rows[0]["final_tilt_deg"] == "" and rows[0]["final_depth_m"] == "0.05"
    assert path.read_text().count("\n") == 5 and path.read_text().endswith("\n")


def test_resume_refuses_another_column_set(tmp_path):
    path = tmp_path / "r.csv"
    with ResultsTable(path, COLS) as t:
        t.append(_row("a"))
    with pytest.raises(SweepError, match="other columns"):
        with ResultsTable(path, columns_for(["drop.h0_m"])):
            pass


def test_two_sweeps_cannot_write_one_table(tmp_path):
    path = tmp_path / "r.csv"
    with ResultsTable(path, COLS):
        with pytest.raises(SweepError, match="another sweep"):
            with ResultsTable(path, COLS):
                pass
    with ResultsTable(path, COLS):  # released
        pass


@settings(max_examples=40, deadline=None)
@given(st.text())
def test_any_error_text_stays_on_one_line(tmp_path_factory, text):
    path = tmp_path_factory.mktemp("t") / "r.csv"
    with ResultsTable(path, COLS) as t:
        t.append(_row("a", "error", error=text))
        t.append(_row("b"))
    assert path.read_text(encoding="utf-8").count("\n") == 3
    rows = read_rows(path)
    assert [r["scene_hash"] for r in rows] == ["a", "b"] and rows[0]["error"] == " ".join(text.split())


# -- real sweeps -----------------------------------------------------------------


@pytest.fixture(scope="module")
def local_sweep(tmp_path_factory):
    """The mixed spec run once on 2 local processes, keeping the run folders."""
    d = tmp_path_factory.mktemp("local")
    spec = write(d / "s.toml", MIXED_SPEC)
    out = d / "results.csv"
    printed = io.StringIO()
    with contextlib.redirect_stdout(printed):
        code = main([str(spec), "--out", str(out), "--workers", "2", "--keep-runs"])
    (d / "stdout.txt").write_text(printed.getvalue())
    return spec, out, code


@pytest.mark.slow
def test_a_line_per_finished_scene(local_sweep):
    """name, y_F, wall time, n done of N, and the limits in words; errors say so."""
    spec, out, code = local_sweep
    lines = [
        ln for ln in (out.parent / "stdout.txt").read_text().splitlines() if ln.startswith("sweep: ") and "/6 " in ln
    ]
    assert len(lines) == 6
    assert [ln.split()[1] for ln in lines] == [f"{i}/6" for i in range(1, 7)]
    names = {r["scene_name"] for r in read_rows(out)}
    assert {ln.split()[2].rstrip(":") for ln in lines} == names
    assert sum(": error: SceneError: bed file" in ln for ln in lines) == 1
    assert sum(" y_F " in ln and " s wall" in ln for ln in lines) == 5


def test_row_line_says_the_limits_in_words():
    from pymgran.study.sweep import row_line

    ok = {
        "status": "ok",
        "scene_name": "rigid3",
        "final_depth_m": 0.0412,
        "wall_time_s": 3.21,
        "reached_floor": False,
        "reached_wall": False,
        "at_rest": True,
        "stop_reason": "rest",
    }
    assert row_line(ok, 2, 5) == "sweep: 2/5 rigid3: y_F 4.12 cm, 3.2 s wall"
    bad = {**ok, "reached_floor": True, "reached_wall": True, "at_rest": False, "stop_reason": "t_max"}
    assert row_line(bad, 5, 5).endswith("; floor-limited, wall-limited, never came to rest (stopped on t_max)")


@pytest.mark.slow
def test_failing_scene_is_recorded_and_the_others_finish(local_sweep, capsys):
    spec, out, code = local_sweep
    assert code == 1  # some run failed
    rows = read_rows(out)
    assert len(rows) == 6 and len({r["scene_hash"] for r in rows}) == 6
    bad = [r for r in rows if r["status"] == "error"]
    assert len(bad) == 1
    assert bad[0]["error"].startswith("SceneError: bed file") and "does not exist" in bad[0]["error"]
    assert bad[0]["final_depth_m"] == "" and bad[0]["intruder"] == "rigid" and bad[0]["n"] == "3"
    ok = [r for r in rows if r["status"] == "ok"]
    assert all(r["error"] == "" and 0 < float(r["final_depth_m"]) < 0.1 for r in ok)
    assert {r["intruder.kind"] for r in ok} == {"rigid", "flexible", "jet"}
    jet = next(r for r in ok if r["intruder"] == "jet")
    assert (jet["rows"], jet["columns"], jet["n"], jet["final_tilt_deg"]) == ("2", "2", "4", "")


@pytest.mark.slow
def test_every_scalar_of_result_json_is_a_column(local_sweep):
    spec, out, _ = local_sweep
    rows = [r for r in read_rows(out) if r["status"] == "ok"]
    run_dir = out.with_name("results_runs") / rows[0]["scene_hash"]
    result = json.loads((run_dir / "result.json").read_text())
    scalars = {k: v for k, v in result.items() if not isinstance(v, (dict, list))}
    extra = json.loads(rows[0]["extra"] or "{}")
    # every scalar is in a column of its own or, if RESULT_COLUMNS does not list it yet, in extra
    assert set(scalars) == (set(RESULT_COLUMNS) & set(scalars)) | set(extra) | {"scene_hash"}
    assert all(extra[k] == scalars[k] for k in extra)
    assert rows[0]["final_depth_m"] == repr(result["final_depth_m"])
    assert rows[0]["scene_hash"] == result["scene_hash"]
    assert json.loads((run_dir / "scene.json").read_text()) == result["scene"]


@pytest.mark.slow
def test_dask_cluster_gives_the_same_rows_as_local_processes(local_sweep, tmp_path):
    distributed = pytest.importorskip("dask.distributed")
    spec, local_out, _ = local_sweep
    sweep = load_sweep(spec)
    out = tmp_path / "dask.csv"
    with distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1", dashboard_address=None
    ) as cluster:
        assert cluster.scheduler_address.startswith("tcp://127.0.0.1:")
        summary = run_sweep(sweep, out, scheduler=cluster.scheduler_address, progress=False)
    assert (summary.ok, summary.errors) == (5, 1)
    assert comparable(read_rows(out)) == comparable(read_rows(local_out))


def test_one_worker_runs_in_this_process_and_a_rerun_skips_it(tmp_path):
    spec = write(tmp_path / "one.toml", TINY_BASE + '[grid]\n"intruder.n" = [2]\n')
    out = tmp_path / "r.csv"
    s = run_sweep(load_sweep(spec), out, workers=1, progress=False)
    assert (s.scenes, s.ok, s.errors, s.skipped) == (1, 1, 0, 0)
    rows = read_rows(out)
    assert len(rows) == 1 and rows[0]["status"] == "ok" and float(rows[0]["final_depth_m"]) != 0
    again = run_sweep(load_sweep(spec), out, workers=1, progress=False)
    assert (again.ran, again.skipped) == (0, 1) and read_rows(out) == rows


@pytest.mark.slow
def test_killed_sweep_resumes_without_losing_or_repeating_rows(tmp_path):
    spec = write(tmp_path / "kill.toml", KILL_SPEC)
    out = tmp_path / "results.csv"
    expected = {t.hash for t in load_sweep(spec).tasks}
    argv = [sys.executable, "-m", "pymgran.cli", "sweep", str(spec), "--out", str(out), "--workers", "2"]
    proc = subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and proc.poll() is None:
            if out.exists() and out.read_bytes().count(b"\n") >= 2:  # the header and a first row
                break
            time.sleep(0.02)
    finally:  # the sweep, its workers, its whole process group
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
    before = out.read_text()
    before = before[: before.rfind("\n") + 1]  # its complete lines
    done_before = [r["scene_hash"] for r in read_rows(out)]
    assert 1 <= len(done_before) < len(expected), "the kill came too late to test anything"
    # a kill in the middle of a write leaves a partial last line: make one
    with open(out, "a") as f:
        f.write(done_before[0][:5] + "abc,partial")

    assert main([str(spec), "--out", str(out), "--workers", "2"]) == 0
    after = out.read_text()
    rows = read_rows(out)
    hashes = [r["scene_hash"] for r in rows]
    assert sorted(hashes) == sorted(expected)  # each scene exactly once
    assert all(r["status"] == "ok" and r["error"] == "" for r in rows)
    assert after.startswith(before) and "partial" not in after  # finished rows kept as they were
    assert all(line.count(",") == len(rows[0]) - 1 for line in after.splitlines())
    # a third run has nothing to do
    assert main([str(spec), "--out", str(out)]) == 0 and out.read_text() == after


@pytest.mark.slow
def test_interrupted_sweep_stops_its_workers_and_keeps_its_rows(tmp_path):
    """Ctrl-C (SIGINT) or SIGTERM: exit 130 at once, no worker left running, rows intact."""
    spec = write(tmp_path / "kill.toml", KILL_SPEC)
    out = tmp_path / "results.csv"
    argv = [sys.executable, "-m", "pymgran.cli", "sweep", str(spec), "--out", str(out), "--workers", "2"]
    proc = subprocess.Popen(
        argv,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        start_new_session=True,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and proc.poll() is None:
            if out.exists() and out.read_bytes().count(b"\n") >= 2:
                break
            time.sleep(0.02)
        proc.send_signal(signal.SIGINT)
        assert proc.wait(timeout=10) == 130
        assert b"interrupted" in proc.stderr.read()
        assert_group_gone(proc.pid, 5)  # no worker of it still runs
    finally:
        kill_group(proc)
    rows = read_rows(out)
    assert len(rows) >= 1 and all(r["status"] == "ok" for r in rows)
    assert out.read_text().endswith("\n")


def assert_group_gone(pgid, timeout_s):
    """Within timeout_s, no process of the group pgid is left alive (its workers stopped)."""
    deadline = time.monotonic() + timeout_s
    while _live_in_group(pgid) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not _live_in_group(pgid)


def kill_group(proc):
    """Cleanup: SIGKILL what is left of proc's process group, then reap proc."""
    try:
        os.killpg(proc.pid, signal.SIGKILL)
    except ProcessLookupError:
        pass
    proc.wait()


def _live_in_group(pgid):
    """Pids of processes (not zombies) in this process group (Linux /proc; [] elsewhere)."""
    live = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[2]) == pgid and fields[0] != "Z":
            live.append(int(stat.parent.name))
    return live
