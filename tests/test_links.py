"""Every relative link of README.md, CHANGELOG.md and docs/*.md points at a file that exists,
and every #anchor at a heading of its page (GitHub's heading ids)."""

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
LINK = re.compile(r"!?\[[^\]]*\]\(([^)\s]+)\)")


def anchor(heading: str) -> str:
    """GitHub's id of a markdown heading: lower case, punctuation dropped, spaces to hyphens."""
    return re.sub(r"[^\w\- ]", "", heading.strip().lower()).replace(" ", "-")


def anchors(page: Path) -> set[str]:
    text = re.sub(r"```.*?```", "", page.read_text(), flags=re.S)
    return {anchor(m) for m in re.findall(r"^#+ (.+)$", text, re.M)}


def broken(page: Path) -> list[str]:
    """'page: target' for each relative link of a markdown page that leads nowhere."""
    text = re.sub(r"```.*?```", "", page.read_text(), flags=re.S)  # code blocks hold no links
    bad = []
    for target in LINK.findall(text):
        if re.match(r"[a-z]+:", target):  # http:, https:, mailto:
            continue
        path, _, frag = target.partition("#")
        dest = (page.parent / path).resolve() if path else page
        if not dest.exists() or (frag and dest.suffix == ".md" and frag not in anchors(dest)):
            bad.append(f"{page.relative_to(ROOT) if page.is_relative_to(ROOT) else page}: {target}")
    return bad


def pages() -> list[Path]:
    top = [p for p in (ROOT / "README.md", ROOT / "CHANGELOG.md") if p.exists()]
    return top + sorted((ROOT / "docs").glob("*.md"))


def test_every_relative_link_leads_somewhere():
    found = pages()
    assert ROOT / "README.md" in found and len(found) > 10
    bad = [b for p in found for b in broken(p)]
    assert not bad, "broken links:\n" + "\n".join(bad)


def test_broken_links_are_found(tmp_path):
    (tmp_path / "there.md").write_text("# A heading, with words\n")
    (tmp_path / "pic.png").write_bytes(b"")
    page = tmp_path / "page.md"
    page.write_text(
        "[ok](there.md) ![ok](pic.png) [ok](there.md#a-heading-with-words) [web](https://x.org/y)\n"
        "[gone](missing.md) ![gone](img/none.png) [bad anchor](there.md#nope) [self](#nope)\n"
        "```\n[in code](not/checked.md)\n```\n"
    )
    found = [b.split(": ", 1)[1] for b in broken(page)]
    assert found == ["missing.md", "img/none.png", "there.md#nope", "#nope"]
