"""scenarios/study.py: the figure scripts' cell options (--width / --depth) and the sweep base they write."""

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "scenarios"))
import study  # noqa: E402

from pymgran.model.scene import Bed, Cell  # noqa: E402


def parse(*argv):
    return study.parser("test", dt=True, cell=True).parse_args(list(argv))


def test_default_cell_is_the_figure_bed():
    a = parse()
    assert study.cell_size(a) is None
    base = study.base_overrides(False, None, study.cell_size(a))
    assert base == {"cell": {"width_m": Cell().width_m}, "bed": {"depth_m": Bed().depth_m}}  # the default bed


def test_study_scale_cell_reaches_the_sweep_base():
    a = parse("--width", "1.0", "--depth", "0.5", "--dt", "2.5e-4")
    assert study.cell_size(a) == (1.0, 0.5)
    base = study.base_overrides(False, a.dt, study.cell_size(a))
    assert base == {"cell": {"width_m": 1.0}, "bed": {"depth_m": 0.5}, "pymunk": {"dt_s": 2.5e-4}}


def test_cell_options_refused_with_quick():
    with pytest.raises(SystemExit, match="--width and --depth do not go with --quick"):
        study.cell_size(parse("--quick", "--depth", "0.5"))


def test_scripts_without_the_option_keep_the_figure_bed():
    a = study.parser("test").parse_args([])
    assert study.cell_size(a) is None


def test_scheduler_reaches_the_sweep(tmp_path, monkeypatch):
    """--scheduler is passed to pymgran's sweep (the dask path itself: tests/study/test_sweep.py)."""
    import pymgran.study.sweep

    seen = {}

    def fake_run_sweep(sweep, out, **kw):
        seen.update(kw, tasks=len(sweep.tasks))
        Path(out).write_text(",".join(sweep.columns) + "\n")  # the table, no run finished
        return pymgran.study.sweep.Summary(scenes=len(sweep.tasks), skipped=0)

    monkeypatch.setattr(pymgran.study.sweep, "run_sweep", fake_run_sweep)
    a = study.parser("test", cell=True, scheduler=True).parse_args(
        ["--scheduler", "tcp://10.0.0.1:8786", "--width", "1.0", "--depth", "0.5"]
    )
    rows, _, failed = study.run_sweep(
        tmp_path, "t", False, {"bed.seed": [0, 1]}, a.workers, cell=study.cell_size(a), scheduler=a.scheduler
    )
    assert seen["scheduler"] == "tcp://10.0.0.1:8786" and seen["tasks"] == 2 and (rows, failed) == ([], 0)
    assert "width_m = 1.0" in (tmp_path / "t.toml").read_text()


def test_scheduler_option_only_where_runs_go_through_the_sweep():
    with pytest.raises(SystemExit):
        study.parser("test").parse_args(["--scheduler", "tcp://10.0.0.1:8786"])


def test_a_cell_out_of_range_is_a_one_line_error(tmp_path):
    with pytest.raises(SystemExit, match=r"^fig: sweep spec .*cell.width_m must be in \[0.02, 5\], got -1.0$"):
        study.run_sweep(tmp_path, "fig", False, {"bed.seed": [0]}, 1, cell=(-1.0, 0.5))


@pytest.mark.parametrize("script", ["fig3_paths", "fig5_depth_vs_n", "rotation_stats", "drag_law", "forces_f1f2"])
def test_dt_refused_with_quick(script, tmp_path):
    """--quick keeps the smoke test's step: a --dt beside it would be ignored, so it is an error
    before anything runs."""
    import importlib

    main = importlib.import_module(script).main
    with pytest.raises(SystemExit, match=r"^--dt does not go with --quick"):
        main(["--quick", "--dt", "1e-4", "--out", str(tmp_path / "out")])
    assert not (tmp_path / "out").exists()


def test_rows_from_csvs_combines_tables_once_per_scene_with_their_run_folders(tmp_path):
    a, b = tmp_path / "a.csv", tmp_path / "wide.csv"
    a.write_text("scene_hash,status,n\nh1,ok,1\nh2,error,2\n")
    b.write_text("scene_hash,status,n\nh1,ok,99\nh3,ok,30\n")
    rows = study.rows_from_csvs([a, b])
    assert [(r["scene_hash"], r["n"]) for r in rows] == [("h1", "1"), ("h3", "30")]  # failed rows and repeats out
    assert rows[0]["run_dir"] == tmp_path / "a_runs" / "h1" and rows[1]["run_dir"] == tmp_path / "wide_runs" / "h3"
    with pytest.raises(SystemExit, match=r"^--from-csv: no sweep table at .*missing.csv$"):
        study.rows_from_csvs([tmp_path / "missing.csv"])
