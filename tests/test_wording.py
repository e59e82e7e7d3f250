"""The product speaks of itself: no work-log words in the README, the CHANGELOG, docs/, the
package, its data, the scenarios or the tests (.py, .md, .json, .toml files; .csv headers)."""

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
FOLDERS = ("docs", "pymgran", "scenarios", "tests")
FILES = ("README.md", "CHANGELOG.md")
SUFFIXES = {".py", ".md", ".json", ".toml"}
WORDS = re.compile(r"\bsessions?\b|\bissues?[ -]#?\d+", re.I)
#: pytest's fixture scope keyword is an API name, not a work log
ALLOWED = ('scope="session"',)


def offending(path: Path) -> list[str]:
    """'path:line: text' for every line of a text file that holds a work-log word."""
    if path.suffix == ".csv":
        with open(path, encoding="utf-8", errors="replace") as f:
            lines = [f.readline()]
    else:
        lines = path.read_text(encoding="utf-8", errors="replace").splitlines()
    hits = []
    for i, line in enumerate(lines, 1):
        text = line
        for ok in ALLOWED:
            text = text.replace(ok, "")
        if WORDS.search(text):
            name = path.relative_to(ROOT) if path.is_relative_to(ROOT) else path
            hits.append(f"{name}:{i}: {line.strip()}")
    return hits


def scanned() -> list[Path]:
    files = [ROOT / f for f in FILES if (ROOT / f).exists()]
    for folder in FOLDERS:
        files += [
            p
            for p in sorted((ROOT / folder).rglob("*"))
            if p.is_file() and (p.suffix in SUFFIXES or p.suffix == ".csv") and "__pycache__" not in p.parts
        ]
    return files


def test_no_work_log_words():
    files = scanned()
    assert len(files) > 100 and ROOT / "README.md" in files
    assert ROOT / "pymgran" / "model" / "data" / "calibration.json" in files
    hits = [h for p in files for h in offending(p)]
    assert not hits, "work-log words (say what the thing is instead):\n" + "\n".join(hits)


def test_the_scan_finds_each_form(tmp_path):
    word = "sess" + "ion"  # spelled apart, so that this file passes its own scan
    issue = "iss" + "ue"
    cases = {
        "a.md": f"measured in {word} 5\n",
        "b.py": f"x = 1  # {word.capitalize()}s 2-4\n",
        "c.json": '{"what": "stage 2 of ' + issue + ' 12"}\n',
        "d.toml": f"# the {issue.title()}-13 rule\n",
        "e.csv": f"t_s,{word},depth_m\n1,2,3\n",
        "f.md": f"line one\nsee {issue} #7\n",
    }
    for name, text in cases.items():
        (tmp_path / name).write_text(text)
        hits = offending(tmp_path / name)
        assert len(hits) == 1 and hits[0].startswith(str(tmp_path / name) + ":"), (name, hits)
    assert offending(tmp_path / "f.md")[0].split(":")[1] == "2"  # the line number
    (tmp_path / "ok.py").write_text('@pytest.fixture(scope="session")\n# issues are tracked online; a tissue 3\n')
    (tmp_path / "g.csv").write_text(f"t_s,depth_m\n{word} 1,2\n")  # only a csv's header is read
    assert offending(tmp_path / "ok.py") == [] and offending(tmp_path / "g.csv") == []
