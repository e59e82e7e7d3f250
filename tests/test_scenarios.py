"""The study's figure scripts (scenarios/fig*.py, rotation_stats.py, forces_f1f2.py) end to end in --quick mode.

Each script runs as a user runs it (``python scenarios/NAME.py --quick --out DIR``,
one worker) on the test run's fresh bed cache; the tests check the exit code,
the CSV columns and rows, and that every PNG holds a picture. The quick runs are
smoke tests (small bed, cheap numerics): no number of them is a result, so only
their form and physical sense are checked. About a minute for the file on 2 cores.
"""

import csv
import json
import math
import subprocess
import sys
from pathlib import Path

import imageio.v3 as iio
import numpy as np
import pytest

pytestmark = pytest.mark.slow

SCENARIOS = Path(__file__).resolve().parent.parent / "scenarios"


def run_script(name, out, *extra):
    cmd = [sys.executable, str(SCENARIOS / f"{name}.py"), "--quick", "--out", str(out), *extra]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, f"{name} exited {proc.returncode}\n{proc.stdout}\n{proc.stderr}"
    assert f"{name}: wrote" in proc.stdout and str(out) in proc.stdout
    assert f"{name}: wall time" in proc.stdout
    return proc.stdout


def read_csv(path):
    with open(path, newline="") as f:
        reader = csv.DictReader(f)
        return reader.fieldnames, list(reader)


def assert_picture(path):
    img = iio.imread(path)
    assert img.ndim >= 2 and img.shape[0] > 50 and img.shape[1] > 50, (path, img.shape)
    assert float(np.asarray(img, dtype=float).std()) > 5.0, f"{path} looks blank"


def positive(value):
    v = float(value)
    return math.isfinite(v) and v > 0


def test_fig2_rigid_vs_flexible(tmp_path):
    out = tmp_path / "fig2"
    run_script("fig2_rigid_vs_flexible", out, "--workers", "1")
    cols, rows = read_csv(out / "fig2.csv")
    assert cols == [
        "kind",
        "n",
        "h0_m",
        "seed",
        "final_depth_m",
        "final_depth_max_m",
        "final_tilt_deg",
        "turn_side",
        "stop_time_s",
        "stop_reason",
        "at_rest",
        "reached_floor",
    ]
    assert [r["kind"] for r in rows] == ["rigid", "flexible"]
    for r in rows:
        assert (r["n"], float(r["h0_m"]), r["seed"]) == ("15", 0.15, "0")
        assert positive(r["final_depth_m"]) and float(r["final_depth_max_m"]) >= float(r["final_depth_m"])
        assert 0 <= float(r["final_tilt_deg"]) <= 180 and r["turn_side"] in ("left", "right", "none")
        assert positive(r["stop_time_s"])
    for png in ("fig2", "rigid_snapshots", "rigid_montage", "flexible_snapshots", "flexible_montage"):
        assert_picture(out / f"{png}.png")
    assert (out / "runs" / "flexible" / "states.npz").exists()


def test_fig3_paths(tmp_path):
    out = tmp_path / "fig3"
    run_script("fig3_paths", out, "--workers", "1")
    cols, rows = read_csv(out / "fig3_paths_long.csv")
    assert cols == ["kind", "n", "seed", "t_s", "point", "x_m", "depth_m"]
    runs = {}
    for r in rows:
        runs.setdefault((r["kind"], int(r["n"]), int(r["seed"]), r["point"]), []).append(r)
    assert set(runs) == {
        (k, n, 0, p) for k in ("rigid", "flexible") for n in (3, 15) for p in ("tip", "centre", "tail")
    }
    for key, path in runs.items():
        t = np.array([float(r["t_s"]) for r in path])
        x = np.array([float(r["x_m"]) for r in path])
        depth = np.array([float(r["depth_m"]) for r in path])
        assert len(path) > 50 and np.all(np.diff(t) > 0), key
        assert np.all(np.isfinite(x)) and np.all(np.isfinite(depth)), key
        assert abs(x[0]) < 1e-6, key  # released on the release line
        if key[3] != "tail":
            assert depth[-1] > 0, key  # ends below the free surface
    # the sweep's own table and its spec sit beside it
    _, sweep_rows = read_csv(out / "fig3_paths.csv")
    assert len(sweep_rows) == 4 and all(r["status"] == "ok" for r in sweep_rows)
    assert_picture(out / "fig3.png")
    # --from-csv draws the same paths from the table and its kept runs, running nothing;
    # --ns picks among them
    again = tmp_path / "again"
    run_script("fig3_paths", again, "--from-csv", str(out / "fig3_paths.csv"), "--ns", "15")
    _, again_rows = read_csv(again / "fig3_paths_long.csv")
    assert again_rows == [r for r in rows if r["n"] == "15"] and not (again / "fig3_paths.csv").exists()


def test_fig4_jet(tmp_path):
    out = tmp_path / "fig4"
    run_script("fig4_jet", out)
    cols, rows = read_csv(out / "fig4_jet.csv")
    assert cols == ["t_s", "com_x_m", "com_depth_m", "spread_x_m", "spread_y_m", "deepest_depth_m"]
    data = {c: np.array([float(r[c]) for r in rows]) for c in cols}
    assert len(rows) > 50 and np.all(np.diff(data["t_s"]) > 0)
    assert all(np.all(np.isfinite(v)) for v in data.values())
    assert data["com_depth_m"][0] < 0 < data["com_depth_m"][-1]  # from above the surface into the bed
    assert np.all(data["deepest_depth_m"] >= data["com_depth_m"])
    assert data["spread_x_m"][-1] > data["spread_x_m"][0]  # the jet ends wider than it came
    assert_picture(out / "fig4_snapshots.png")
    assert_picture(out / "fig4_track.png")


def test_fig6_jet_arrays(tmp_path):
    from pymgran.study.sweep import load_sweep

    out = tmp_path / "fig6"
    run_script("fig6_jet_arrays", out, "--workers", "1")
    _, rows = read_csv(out / "fig6_jet_arrays.csv")
    assert all(r["status"] == "ok" and r["intruder"] == "jet" and r["rows"] == "25" for r in rows)
    assert sorted((int(r["columns"]), float(r["h0_m"])) for r in rows) == [(1, 0.15), (1, 0.3), (2, 0.15), (2, 0.3)]
    assert all(positive(r["final_depth_m"]) for r in rows)
    # the spec written beside the table is the sweep that made it
    assert {t.hash for t in load_sweep(out / "fig6_jet_arrays.toml").tasks} == {r["scene_hash"] for r in rows}
    cols, summary = read_csv(out / "fig6_summary.csv")
    assert cols == ["h0_m", "columns", "runs", "yf_mean_m", "yf_std_m", "reached_floor"]
    assert len(summary) == 4 and all(r["runs"] == "1" and positive(r["yf_mean_m"]) for r in summary)
    assert_picture(out / "fig6.png")


def test_rotation_stats(tmp_path):
    out = tmp_path / "rotation"
    run_script("rotation_stats", out, "--workers", "1")
    cols, counts = read_csv(out / "rotation_counts.csv")
    assert cols == ["kind", "n", "runs", "left", "right", "none", "p_value"]
    assert [(r["kind"], r["n"]) for r in counts] == [(k, n) for k in ("rigid", "flexible") for n in ("3", "5", "all")]
    for r in counts:
        runs, left, right, none = (int(r[c]) for c in ("runs", "left", "right", "none"))
        assert runs == (4 if r["n"] == "all" else 2) and left + right + none == runs
        if left + right:
            assert 0 < float(r["p_value"]) <= 1
    cols, runs = read_csv(out / "rotation_runs.csv")
    assert len(runs) == 8
    # each (kind, N) has its own beds; rigid and flexible rods of one N share them
    seeds = {}
    for r in runs:
        seeds.setdefault((r["kind"], r["n"]), []).append(int(r["seed"]))
    assert seeds[("rigid", "3")] == seeds[("flexible", "3")] == [0, 1]
    assert seeds[("rigid", "5")] == seeds[("flexible", "5")] == [2, 3]
    for r in runs:
        assert positive(r["final_depth_m"])
        if r["kind"] == "flexible":
            assert math.isfinite(float(r["final_buckling_m"])) and float(r["max_buckling_m"]) >= 0
        else:
            assert r["max_buckling_m"] == ""
    assert_picture(out / "rotation_stats.png")


def test_fig5_depth_vs_n(tmp_path):
    out = tmp_path / "fig5"
    stdout = run_script("fig5_depth_vs_n", out, "--workers", "1")
    _, rows = read_csv(out / "fig5_depth_vs_n.csv")
    assert all(r["status"] == "ok" and positive(r["final_depth_m"]) for r in rows)
    sizes = sorted(
        (r["intruder"], int(r["rows"]) * int(r["columns"]) if r["intruder"] == "jet" else int(r["n"])) for r in rows
    )
    assert sizes == sorted((k, n) for k in ("rigid", "flexible", "jet") for n in (1, 3, 6))
    assert all(r["columns"] == "1" for r in rows if r["intruder"] == "jet")  # N x 1 columns
    cols, summary = read_csv(out / "fig5_summary.csv")
    assert (
        cols
        == [
            "kind",
            "n",
            "runs",
            "yf_mean_m",
            "yf_std_m",
            "yf_sem_m",
            "tilt_mean_deg",
            "creep_max_m_s",
            "at_rest",
            "reached_floor",
            "reached_wall",
            "spread_ratio_mean",
            "spread_ratio_sem",
        ]
        and len(summary) == 9
    )
    for r in summary:  # the standard error is the sample std over sqrt(runs); a rod's tilt lies in 0-90
        assert r["runs"] == "1" or float(r["yf_sem_m"]) > 0
        assert r["kind"] == "jet" or 0 <= float(r["tilt_mean_deg"]) <= 90
        # a jet's final spread x / y: from its own track (a column of one bead has none)
        if r["kind"] == "jet" and r["n"] != "1":
            jet = next(j for j in rows if j["intruder"] == "jet" and j["rows"] == r["n"])
            track = np.genfromtxt(
                out / "fig5_depth_vs_n_runs" / jet["scene_hash"] / "track.csv", delimiter=",", names=True
            )
            assert float(r["spread_ratio_mean"]) == pytest.approx(track["spread_x_m"][-1] / track["spread_y_m"][-1])
        else:
            assert r["spread_ratio_mean"] == "nan"
    cols, fits = read_csv(out / "fig5_fits.csv")
    assert cols == ["kind", "a_m", "a_err_m", "n_star", "n_star_err", "rms_m", "runs", "reached_floor"]
    assert [f["kind"] for f in fits] == ["rigid", "flexible", "jet"]
    for f in fits:
        # A is of the order of the depths it was fitted to; printed as the table says
        deepest = max(float(r["yf_mean_m"]) for r in summary if r["kind"] == f["kind"])
        assert 0.5 * deepest < float(f["a_m"]) < 2 * deepest and float(f["n_star"]) > 0
        assert f"{f['kind']:8s} A = {100 * float(f['a_m']):.2f} +- " in stdout
    assert_picture(out / "fig5.png")
    # --from-csv summarises the same table again without running anything
    again = tmp_path / "again"
    run_script("fig5_depth_vs_n", again, "--from-csv", str(out / "fig5_depth_vs_n.csv"))
    assert read_csv(again / "fig5_summary.csv") == read_csv(out / "fig5_summary.csv")
    assert not (again / "fig5_depth_vs_n.csv").exists()


def test_glass_ablation(tmp_path):
    """calibrate then screen one variant in --quick mode: beta interpolated (or the closest
    scanned one when 5 cm is not bracketed), the summary has one row per scene."""
    import json

    out = tmp_path / "abl"
    stdout = run_script(
        "glass_ablation",
        out,
        "calibrate",
        "--variants",
        "janssen_mean",
        "--betas",
        "1e-5,1e-3",
        "--seeds",
        "1",
        "--workers",
        "1",
    )
    assert "janssen_mean: beta 1e-05 kg/s: y_F =" in stdout
    cal = json.loads((out / "calibration.json").read_text())["janssen_mean"]
    assert set(cal["scan"]) == {"1e-05", "0.001"} and all(positive(v) for v in cal["scan"].values())
    assert cal["bracketed"] == (cal["beta_kg_s"] is not None)
    run_script(
        "glass_ablation",
        out,
        "screen",
        "--variants",
        "janssen_mean",
        "--scenes",
        "bead,rigid15",
        "--seeds",
        "1",
        "--workers",
        "1",
    )
    cols, rows = read_csv(out / "summary.csv")
    assert [r["scene"] for r in rows] == ["bead", "rigid15"] and {r["variant"] for r in rows} == {"janssen_mean"}
    for r in rows:
        assert positive(r["y_f_cm"]) and r["runs"] == "1" and positive(r["beta_kg_s"])
        assert math.isfinite(float(r["creep_mm_s"])) and float(r["creep_mm_s"]) >= 0
    assert_picture(out / "screen.png")


def test_bed_screening(tmp_path):
    """beds, calibrate and screen one glass-poured variant in --quick mode on pymunk: its glass
    friction coefficient scanned, the six scenes summarised, each of the study's claims scored."""
    out = tmp_path / "bs"
    common = ("--variants", "pourglass", "--engine", "pymunk", "--seeds", "2", "--workers", "1")
    assert "pourglass seed 1: phi 0." in run_script("bed_screening", out, "beds", *common)
    stdout = run_script("bed_screening", out, "calibrate", *common)
    assert "pourglass: glass_friction 0.5: bead y_F =" in stdout
    cal = json.loads((out / "calibration.json").read_text())["pymunk"]["pourglass"]
    assert cal["field"] == "glass_friction" and set(cal["scan"]) == {"0.35", "0.5", "0.7"}
    assert 0.35 <= cal["value"] <= 0.7 and all(positive(v) for v in cal["scan"].values())
    run_script("bed_screening", out, "screen", *common)
    summary = (out / "summary_pymunk.md").read_text().splitlines()
    assert sum(line.startswith("| pourglass | 0.") for line in summary) == 6  # one row per scene
    claims = [line for line in (out / "claims_pymunk.md").read_text().splitlines() if line.startswith("| pourglass")]
    assert len(claims) == 6 and all(line.endswith(("| holds |", "| fails |")) for line in claims)
    cols, rows = read_csv(out / "screen_pymunk.csv")
    assert len(rows) == 12 and {"phi", "final_depth_m", "at_rest"} <= set(cols)


def test_drag_law(tmp_path):
    """Both drag laws fitted per run, summarised per kind and N, compared with the recorded force."""
    out = tmp_path / "drag"
    run_script("drag_law", out, "--workers", "1", "--kinds", "jet,rigid", "--forces")
    cols, rows = read_csv(out / "drag_law_runs.csv")
    assert cols[:3] == ["kind", "n", "seed"] and "kd_kappa_n_m" in cols and "po_vs_measured_rel" in cols
    assert [(r["kind"], r["n"]) for r in rows] == [("jet", "1"), ("jet", "5"), ("rigid", "1"), ("rigid", "5")]
    for r in rows:
        assert 1.0 < float(r["impact_speed_m_s"]) < 2.0  # the damped fall from 0.15 m: ~1.6 m/s
        assert 0 <= float(r["fit_t0_s"]) < float(r["fit_t1_s"]) and int(r["samples"]) > 10
        for key in ("kd_kappa", "kd_eta", "po_f0", "po_eta"):
            assert float(r[f"{key}_err"]) >= 0
        assert math.isfinite(float(r["kd_vs_measured_rel"])) and float(r["kd_vs_measured_rel"]) >= 0
    cols, summary = read_csv(out / "drag_law_summary.csv")
    assert [(s["kind"], s["n"], s["runs"]) for s in summary] == [
        ("jet", "1", "1"),
        ("jet", "5", "1"),
        ("rigid", "1", "1"),
        ("rigid", "5", "1"),
    ]
    assert_picture(out / "drag_law.png")
    res = json.loads((out / "runs" / "rigid5_seed0" / "result.json").read_text())
    assert set(res["drag_fit"]) >= {"katsuragi_durian", "poncelet", "fit_t0_s", "window_s"}


def test_forces_f1f2(tmp_path):
    out = tmp_path / "f1f2"
    stdout = run_script("forces_f1f2", out, "--workers", "1")
    cols, rows = read_csv(out / "forces_f1f2_runs.csv")
    assert cols[:5] == ["kind", "n", "seed", "final_depth_m", "final_tilt_deg"] and "f1_gt_f2" in cols
    assert [(r["kind"], r["n"]) for r in rows] == [("rigid", "5"), ("flexible", "5")]
    for r in rows:
        assert int(r["samples"]) > 0 and 0 <= float(r["f1_gt_f2"]) <= 1 and 0 <= float(r["torque_tilts"]) <= 1
        assert abs(float(r["lead_s"])) <= 0.02
    cols, summary = read_csv(out / "forces_f1f2_summary.csv")
    assert len(summary) == 2 and "f1_gt_f2_mean" in cols and "|F1| > |F2| in" in stdout
    assert_picture(out / "forces_f1f2.png")
    npz = np.load(next((out / "runs").glob("rigid5*")) / "track.npz")
    assert npz["contact"].shape[1:] == (5, 2)
    # run again: every run is found done and only the analysis is repeated
    assert "done rigid" in run_script("forces_f1f2", out, "--workers", "1")


def test_freeze_bias(tmp_path):
    out = tmp_path / "freeze_bias"
    stdout = run_script("freeze_bias", out, "--workers", "1")
    cols, rows = read_csv(out / "freeze_bias.csv")
    assert cols[:4] == ["scene", "seed", "freeze", "final_depth_m"]
    assert sorted((r["scene"], r["freeze"]) for r in rows) == [("bead", "0"), ("bead", "1")]
    assert all(positive(r["final_depth_m"]) for r in rows)
    frozen = next(r for r in rows if r["freeze"] == "1")
    assert 0 <= float(frozen["frozen_fraction_mean"]) < 1 and frozen["awake"].startswith("0:")
    assert "bead " in stdout and (out / "summary.txt").read_text().startswith("scene")
    table = (out / "summary.txt").read_text()
    again = run_script("freeze_bias", out, "--workers", "1")  # resumes: nothing left to run
    assert "2 runs already in" in again and ", 0 to run" in again
    assert len(read_csv(out / "freeze_bias.csv")[1]) == 2 and (out / "summary.txt").read_text() == table


def test_numerics_pair(tmp_path):
    out = tmp_path / "numerics_pair"
    run_script("numerics_pair", out, "--workers", "1")
    cols, rows = read_csv(out / "numerics_pair.csv")
    assert cols[:4] == ["scene", "seed", "numerics", "final_depth_m"] and "floor_limited" in cols
    assert sorted((r["scene"], r["numerics"]) for r in rows) == [("bead", "1e-4/60"), ("bead", "2.5e-4/60")]
    assert all(positive(r["final_depth_m"]) and r["stop_reason"] == "rest" for r in rows)
    for r in rows:  # each setting steps at its own dt up to its stop (the rest window's end, 50 ms on)
        dt = float(r["numerics"].split("/")[0])
        assert int(r["steps"]) * dt == pytest.approx(float(r["stop_time_s"]) + 0.05, abs=2e-3)
    assert (out / "summary.txt").read_text().splitlines()[1].split()[:2] == ["bead", "1"]


def test_numerics_pair_reference(tmp_path):
    """The reference engine's settings: its adaptive step against a fixed one, on the same bed;
    a setting that is neither is a one-line usage error."""
    out = tmp_path / "numerics_pair_ref"
    run_script("numerics_pair", out, "--workers", "1", "--engine", "reference", "--a", "adaptive", "--b", "2e-6")
    _, rows = read_csv(out / "numerics_pair.csv")
    assert sorted(r["numerics"] for r in rows) == ["2e-6", "adaptive"]
    assert all(positive(r["final_depth_m"]) and r["stop_reason"] == "rest" for r in rows)
    fixed = next(r for r in rows if r["numerics"] == "2e-6")
    assert int(fixed["steps"]) * 2e-6 == pytest.approx(float(fixed["stop_time_s"]) + 0.05, abs=2e-4)
    cmd = [
        sys.executable,
        str(SCENARIOS / "numerics_pair.py"),
        "--engine",
        "reference",
        "--a",
        "fast",
        "--out",
        str(out),
    ]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2 and "--a" in proc.stderr and "'adaptive' or a step in s" in proc.stderr


def test_numerics_pair_engines(tmp_path):
    """ENGINE:SETTING arms pair the two engines on one bed, each with its own calibrated constant;
    an unknown engine is a one-line usage error."""
    from pymgran.model.scene import Scene

    out = tmp_path / "numerics_pair_engines"
    run_script("numerics_pair", out, "--workers", "1", "--a", "pymunk:1e-4/30", "--b", "reference:adaptive")
    _, rows = read_csv(out / "numerics_pair.csv")
    assert sorted(r["numerics"] for r in rows) == ["pymunk:1e-4/30", "reference:adaptive"]
    assert all(positive(r["final_depth_m"]) and r["stop_reason"] == "rest" for r in rows)
    runs = {r["numerics"]: r for r in rows}
    assert int(runs["pymunk:1e-4/30"]["steps"]) * 1e-4 == pytest.approx(
        float(runs["pymunk:1e-4/30"]["stop_time_s"]) + 0.05, abs=2e-3
    )
    assert int(runs["reference:adaptive"]["steps"]) > 10 * int(runs["pymunk:1e-4/30"]["steps"])  # Hertz steps
    assert Scene(engine="reference").materials != Scene().materials  # the two calibrations the arms take
    cmd = [sys.executable, str(SCENARIOS / "numerics_pair.py"), "--a", "bullet:1e-4/60", "--out", str(out)]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2 and "--a" in proc.stderr and "pymunk or reference, got 'bullet'" in proc.stderr


def test_realisations(tmp_path):
    """Two beds x two drop positions, each run once on a fresh copy of its bed: a row per
    (seed, offset), the table and a resume that runs nothing."""
    out = tmp_path / "realisations"
    stdout = run_script("realisations", out, "--workers", "1")
    cols, rows = read_csv(out / "realisations.csv")
    assert cols[:4] == ["scene", "seed", "offset_m", "final_depth_m"] and "wall_limited" in cols
    assert sorted((r["seed"], float(r["offset_m"])) for r in rows) == [
        ("0", -0.04),
        ("0", 0.04),
        ("1", -0.04),
        ("1", 0.04),
    ]
    assert all(positive(r["final_depth_m"]) for r in rows)
    assert len({r["final_depth_m"] for r in rows}) == 4  # four different drops, not one run four times
    assert (out / "summary.txt").read_text().splitlines()[1].split()[0] == "bead"
    assert "2 beds poured or read" in stdout
    again = run_script("realisations", out, "--workers", "1")
    assert "4 runs already in" in again and ", 0 to run" in again


def test_bed_size_cost(tmp_path):
    """Two small beds, the second twice as wide, each unfrozen and frozen: a row per bed
    and freezing, the wider one with about twice the grains and a positive cost; the
    frozen runs' awake counts over time, never more than the bed's grains."""
    out = tmp_path / "bsc"
    stdout = run_script("bed_size_cost", out, "--freeze")
    cols, rows = read_csv(out / "bed_size_cost.csv")
    assert cols[:5] == ["width_m", "depth_m", "frozen", "status", "grains"] and len(rows) == 4
    assert [r["status"] for r in rows] == ["ok"] * 4 and [r["frozen"] for r in rows] == ["false", "true"] * 2
    g0, g1 = (int(r["grains"]) for r in rows[::2])
    assert 1.7 < g1 / g0 < 2.3
    assert all(float(r["cpu_per_sim_s"]) > 0 and 0 <= float(r["moving_fraction"]) <= 1 for r in rows)
    _, awake = read_csv(out / "awake.csv")
    grains = {r["width_m"]: int(r["grains"]) for r in rows}
    assert len(awake) >= 2 * 2 and all(0 <= int(a["awake"]) <= grains[a["width_m"]] for a in awake)
    assert (out / "awake.png").stat().st_size > 1000
    assert_picture(out / "cost.png")
    assert "per simulated second" in stdout


def test_rest_check(tmp_path):
    out = tmp_path / "rest_check"
    stdout = run_script("rest_check", out, "--workers", "1", "--t-max", "0.3")
    cols, rows = read_csv(out / "rest_check.csv")
    assert cols[:3] == ["scene", "seed", "engine"] and len(rows) == 1
    r = rows[0]
    assert 0 < float(r["stop_s"]) < float(r["t_end_s"]) == pytest.approx(0.3, abs=2e-3)
    assert 0 <= float(r["later_displacement_m"]) < 1e-3 and positive(r["y_stop_m"])
    assert "bead seed 0" in stdout and (out / "summary.txt").read_text().startswith("scene")
