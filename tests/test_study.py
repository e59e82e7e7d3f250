"""scenarios/study.py: the figure scripts' cell options (--width / --depth) and the sweep base they write."""

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "scenarios"))
import study  # noqa: E402


def parse(*argv):
    return study.parser("test", dt=True, cell=True).parse_args(list(argv))


def test_default_cell_is_the_figure_bed():
    a = parse()
    assert study.cell_size(a) is None
    base = study.base_overrides(False, None, study.cell_size(a))
    assert base == {"cell": {"width_m": 0.25}, "bed": {"depth_m": 0.25}}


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
