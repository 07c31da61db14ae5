"""The documentation a user gets is self-contained: no pointer to a file outside the repository
(the developers' design folder), and every section the docstrings and pages cite in
docs/physics.md exists, as does every relative link of docs/ (figures under out/ excepted).

Independent source: the repository's files themselves (a plain text scan, no casfsi code).
"""
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
SCANNED = [ROOT / "casfsi", ROOT / "studies", ROOT / "docs", ROOT / "README.md"]
SUFFIXES = {".py", ".md", ".toml", ".json", ".txt", ".cfg", ".rst"}
#: strings that point outside the repository (the developers' design folder)
FORBIDDEN = ("../shared", "shared/spec", "shared/data", "DESIGN.md", "spec §", "spec/physics")
#: a citation of docs/physics.md by section: "docs/physics.md §4.2", "physics.md §4", "physics §7.5"
CITATION = re.compile(r"(?:docs/)?physics(?:\.md)?\]?(?:\([^)]*\))?\s*§(\d+(?:\.\d+)?)")
LINK = re.compile(r"\]\(([^)#\s]+)(?:#[^)]*)?\)")


def _files():
    for root in SCANNED:
        paths = [root] if root.is_file() else sorted(root.rglob("*"))
        for p in paths:
            if p.is_file() and p.suffix in SUFFIXES and "__pycache__" not in p.parts:
                yield p


def _sections():
    """Section numbers of docs/physics.md: '## 4. Fluid' -> '4', '### 4.2 Plate' -> '4.2'."""
    text = (ROOT / "docs" / "physics.md").read_text()
    return set(re.findall(r"^#{2,3} (\d+(?:\.\d+)?)\.? ", text, flags=re.M))


def test_scan_covers_the_sources():
    files = list(_files())
    assert any(p.name == "lagrange.py" for p in files)
    assert any(p.name == "architecture.md" for p in files)
    assert len(files) > 100


def test_no_pointer_outside_the_repository():
    hits = [f"{p.relative_to(ROOT)}:{i}: {line.strip()}"
            for p in _files() if p.name != Path(__file__).name
            for i, line in enumerate(p.read_text(errors="replace").splitlines(), 1)
            if any(s.lower() in line.lower() for s in FORBIDDEN)]
    assert not hits, "pointers outside the repository:\n" + "\n".join(hits)


def test_physics_page_has_every_section_of_its_outline():
    sections = _sections()
    assert {str(n) for n in range(12)} <= sections
    assert {"1.1", "1.8", "4.1", "4.2", "4.3", "7.5", "8.4", "11.6"} <= sections


def test_every_cited_physics_section_exists():
    sections = _sections()
    cited = {}
    for p in _files():
        for i, line in enumerate(p.read_text(errors="replace").splitlines(), 1):
            for m in CITATION.finditer(line):
                cited.setdefault(m.group(1), f"{p.relative_to(ROOT)}:{i}")
    assert len(cited) > 30                      # the docstrings do cite it
    missing = {sec: where for sec, where in cited.items() if sec not in sections}
    assert not missing, f"sections cited but absent from docs/physics.md: {missing}"


def test_open_points_cited_exist():
    text = (ROOT / "docs" / "physics.md").read_text()
    listed = set(re.findall(r"^(\d+)\. \*\*", text.split("## Open points")[1], flags=re.M))
    assert listed == {str(n) for n in range(1, 16)}
    for p in _files():
        for n in re.findall(r"open point (\d+)", p.read_text(errors="replace")):
            assert n in listed, (p, n)


@pytest.mark.parametrize("page", sorted((ROOT / "docs").rglob("*.md")) + [ROOT / "README.md"],
                         ids=lambda p: str(p.relative_to(ROOT)))
def test_relative_links_resolve(page):
    for target in LINK.findall(page.read_text()):
        if "://" in target or target.startswith("mailto:") or "out/" in target:
            continue                # out/ holds the figures a run writes (not versioned)
        assert (page.parent / target).exists(), f"{page.relative_to(ROOT)}: broken link {target}"
