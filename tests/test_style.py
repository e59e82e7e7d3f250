"""The code keeps one style: ruff's lint and format (settings: pyproject.toml [tool.ruff])."""

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PATHS = ("pymgran", "scenarios", "tests")


def ruff(*args):
    return subprocess.run([sys.executable, "-m", "ruff", *args, *PATHS], cwd=ROOT, capture_output=True, text=True)


def test_ruff_lint_is_clean():
    proc = ruff("check", "--no-cache")
    assert proc.returncode == 0, proc.stdout[-4000:] + proc.stderr[-1000:]


def test_ruff_format_is_kept():
    proc = ruff("format", "--check", "--no-cache")
    assert proc.returncode == 0, "run `ruff format`: " + proc.stdout[-3000:] + proc.stderr[-1000:]
