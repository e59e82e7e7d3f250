"""scenarios/readme_numbers.py rewrites the README's headline block from a real run, and nothing else."""

import json
import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
SCRIPT = ROOT / "scenarios" / "readme_numbers.py"
START, END = "<!-- headline:start -->", "<!-- headline:end -->"


def split(text):
    head, rest = text.split(START)
    block, tail = rest.split(END)
    return head, block, tail


def run(*args):
    return subprocess.run([sys.executable, str(SCRIPT), *args], capture_output=True, text=True, timeout=600)


def test_quick_run_rewrites_the_block_only(tmp_path):
    readme = tmp_path / "README.md"
    shutil.copy(ROOT / "README.md", readme)
    before = split(readme.read_text())
    proc = run("--quick", "--out", str(tmp_path / "run"), "--readme", str(readme))
    assert proc.returncode == 0, proc.stderr
    after = split(readme.read_text())
    assert (after[0], after[2]) == (before[0], before[2])  # the rest of the README untouched
    assert after[1] != before[1]
    res = json.loads((tmp_path / "run" / "result.json").read_text())
    assert res["bed_particles"] < 400 and res["scene"]["intruder"]["n"] == 5  # the quick scene ran
    block = after[1]
    summary = next(ln for ln in proc.stdout.splitlines() if ln.startswith("readme_numbers: rewrote"))
    assert summary.split("(", 1)[1].rstrip(")") in block  # the printed summary line, verbatim
    for text in (
        f"{res['final_depth_m'] * 100:.2f} cm",
        f"{res['final_depth_max_m'] * 100:.2f} cm",
        f"{res['steps']} steps",
        f"bed {res['bed_particles']} grains",
        f"phi {res['phi']:.3f}",
        f"the run {res['wall_time_s']:.0f} s of wall",
        f"pymgran {res['pymgran_version']}",
        f"stopped at {res['stop_time_s'] * 1000:.0f} ms ({res['stop_reason']}",
    ):
        assert text in block, text
    assert "-core machine" in block and (ROOT / "README.md").read_text() != readme.read_text()


def test_refuses_without_a_block_and_quick_on_the_real_readme(tmp_path):
    bare = tmp_path / "README.md"
    bare.write_text("# no block here\n")
    proc = run("--readme", str(bare), "--out", str(tmp_path / "never"))
    assert proc.returncode != 0 and "headline:start" in proc.stderr and not (tmp_path / "never").exists()
    assert bare.read_text() == "# no block here\n"
    proc = run("--quick")
    assert proc.returncode == 2 and "--readme" in proc.stderr


def test_the_readme_holds_one_headline_block():
    text = (ROOT / "README.md").read_text()
    assert text.count(START) == 1 and text.count(END) == 1 and text.index(START) < text.index(END)
