"""No library module over 1000 lines (issue 18, item 6: split by job, not by size alone).

The files are read as text (nothing is imported). Before the refactor the largest were
continuation/core.py 1282, case.py 1203, model/lagrange.py 1158 lines.
"""
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
LIMIT = 1000

#: Library modules still over the limit, with their owner's reason; an entry here must still be
#: over it (delete the entry once the module is split).
KNOWN_OVER: dict = {}


def _sizes() -> dict:
    return {str(p.relative_to(ROOT)): len(p.read_text(encoding="utf-8").splitlines())
            for p in sorted((ROOT / "casfsi").rglob("*.py"))}


def test_the_modules_are_read():
    sizes = _sizes()
    assert len(sizes) > 100 and "casfsi/system.py" in sizes


def test_no_library_module_over_the_limit():
    over = {f: n for f, n in _sizes().items() if n > LIMIT and f not in KNOWN_OVER}
    assert not over, f"library modules over {LIMIT} lines: {over}"


def test_known_exceptions_are_still_needed():
    sizes = _sizes()
    stale = [f for f in KNOWN_OVER if sizes.get(f, 0) <= LIMIT]
    assert not stale, f"now within {LIMIT} lines: delete their KNOWN_OVER entries {stale}"
