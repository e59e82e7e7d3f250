"""scenarios/compare_means.py on hand-made tables: scene labels from both table kinds, the seed
means, standard errors and the combined error of their difference, the arm pick and flags."""

import csv
import importlib.util
import math
from pathlib import Path

import pytest

spec = importlib.util.spec_from_file_location(
    "compare_means", Path(__file__).parent.parent / "scenarios" / "compare_means.py"
)
compare_means = importlib.util.module_from_spec(spec)
spec.loader.exec_module(compare_means)


def write(path, rows):
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    return str(path)


def paired_row(scene, seed, arm, y, tilt="", wall=0):
    return dict(
        scene=scene,
        seed=seed,
        numerics=arm,
        final_depth_m=y,
        final_tilt_deg=tilt,
        stop_reason="rest",
        wall_limited=wall,
    )


def sweep_row(kind, y, n="", rows="", columns="", tilt="", wall="false", status="ok"):
    return {
        "status": status,
        "intruder.kind": kind,
        "intruder.n": n,
        "intruder.rows": rows,
        "intruder.columns": columns,
        "final_depth_m": y,
        "final_tilt_deg": tilt,
        "reached_wall": wall,
    }


def test_scene_labels_from_a_paired_and_a_sweep_row():
    assert compare_means.scene_label({"scene": "rigid15"}) == "rigid15"
    assert compare_means.scene_label(sweep_row("jet", 0.05, rows=1, columns=1)) == "bead"
    assert compare_means.scene_label(sweep_row("jet", 0.09, rows=15, columns=1)) == "jet15x1"
    assert compare_means.scene_label(sweep_row("flexible", 0.1, n=15)) == "flexible15"
    assert compare_means.scene_label(sweep_row("rigid", 0.1, n=5)) is None  # not a screening scene


def test_means_errors_and_their_difference(tmp_path):
    a = write(
        tmp_path / "a.csv",
        [
            paired_row("rigid15", 0, "x", 0.10, 10.0, 1),
            paired_row("rigid15", 1, "x", 0.12, 20.0),
            paired_row("rigid15", 0, "y", 0.50, 0.0),  # the other arm: left out
        ],
    )
    b = write(
        tmp_path / "b.csv",
        [
            sweep_row("rigid", 0.13, n=15, tilt=30.0, wall="true"),
            sweep_row("rigid", 0.15, n=15, tilt=40.0),
            sweep_row("rigid", 0.99, n=15, status="error"),  # a failed run: left out
        ],
    )
    lines = compare_means.compare(compare_means.read_table(a + "@numerics=x"), compare_means.read_table(b), ("a", "b"))
    assert len(lines) == 3
    cells = [c.strip() for c in lines[2].strip("|").split("|")]
    se = 100 * 0.02 / math.sqrt(2) / math.sqrt(2)  # sample sd 0.02 / sqrt(2), in cm
    assert cells[:4] == ["rigid15", "2 / 2", f"11.00 +- {se:.2f}", f"14.00 +- {se:.2f}"]
    assert cells[4] == f"+3.00 +- {math.hypot(se, se):.2f}"
    assert float(cells[5]) == pytest.approx(3.0 / math.hypot(se, se), abs=0.05)
    assert cells[6] == "15.0 +- 5.0 / 35.0 +- 5.0" and cells[7] == "1 / 1"


def test_an_arm_column_the_table_lacks_is_a_clear_error(tmp_path):
    a = write(tmp_path / "a.csv", [paired_row("bead", 0, "x", 0.05)])
    with pytest.raises(SystemExit, match="no column 'arm'"):
        compare_means.read_table(a + "@arm=x")
