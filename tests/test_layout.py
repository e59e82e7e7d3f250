"""The repository's own descriptions match it: the README's test command is what CI
runs, and docs/layout.md names every module of the package."""

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def test_readme_test_command_is_what_ci_runs():
    ci = [ln for ln in (ROOT / ".ci" / "run").read_text().splitlines() if "pytest" in ln and not ln.startswith("#")]
    readme = [
        ln
        for ln in (ROOT / "README.md").read_text().splitlines()
        if ln.startswith("python3 -m venv") and "pytest" in ln
    ]
    assert len(ci) == 1 and readme == ci
    # the default suite, then the slow one, each on every core (pytest-xdist)
    assert "python -m pytest -q -n auto && python -m pytest -q -m slow -n auto" in ci[0]


def test_layout_names_every_module():
    text = (ROOT / "docs" / "layout.md").read_text()
    layout = text[text.index("```") :]
    layout = layout[: layout.index("```", 3)]
    named = set(re.findall(r"[\w]+\.py|[\w]+/", layout))
    package = ROOT / "pymgran"
    missing = [
        str(p.relative_to(package))
        for p in sorted(package.rglob("*.py"))
        if p.name != "__init__.py" and p.parent.name not in ("observers", "render") and p.name not in named
    ]
    assert not missing, f"docs/layout.md does not name {missing}"
    for folder in ("engines/", "observers/", "render/", "data/", "scenarios/", "tests/", "docs/"):
        assert folder in named, folder
