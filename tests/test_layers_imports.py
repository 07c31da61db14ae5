"""The import graph of the casfsi package (read with ``ast``, nothing is imported): layers
point one way, no circle, no module reaches into another's ``_private`` names.

Edges are every ``import``/``from ... import`` of a casfsi module anywhere in a file (also
inside functions: a late import is still a dependency), except under ``if TYPE_CHECKING:``.
A name imported from a package resolves through the package's ``__init__`` to the submodule
that defines it (``from casfsi.continuation import continue_branch`` is an edge to
``casfsi.continuation.core``); the ``__init__`` modules themselves (pure re-exports) are left
out of the circle search, since every submodule import runs its package's ``__init__``.
"""
from __future__ import annotations

import ast
import functools
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1] / "casfsi"

#: Library layers: none of them may import the command-line layer.
LIBRARY = ("casfsi.model", "casfsi.physics", "casfsi.continuation", "casfsi.dynamics",
           "casfsi.optimize")
UPPER = ("casfsi.commands", "casfsi.cli")

#: Known import circles (none left: the model/resources/system and curves/curves_ns circles
#: were removed in the refactor of issue 18); an entry here must still be a circle.
KNOWN_CIRCLES: list = []
#: Allowed exceptions: upward imports (library -> commands/cli) and private-name imports
#: (module, name) — none left.
KNOWN_UPWARD: set = set()
KNOWN_PRIVATE: set = set()


def _module_name(path: Path) -> str:
    parts = path.relative_to(ROOT.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _modules() -> dict:
    return {_module_name(p): p for p in ROOT.rglob("*.py")}


MODULES = _modules()
PACKAGES = {name for name, p in MODULES.items() if p.name == "__init__.py"}


def _is_type_checking(node) -> bool:
    t = node.test
    return (isinstance(t, ast.Name) and t.id == "TYPE_CHECKING") or \
        (isinstance(t, ast.Attribute) and t.attr == "TYPE_CHECKING")


def _walk(tree):
    """All nodes, skipping the bodies of ``if TYPE_CHECKING:``."""
    stack = [tree]
    while stack:
        node = stack.pop()
        yield node
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.If) and _is_type_checking(child):
                stack.extend(child.orelse)
                continue
            stack.append(child)


def _absolute(module: str, level: int, target: str | None) -> str:
    if level == 0:
        return target or ""
    pkg = module if module in PACKAGES else module.rpartition(".")[0]
    for _ in range(level - 1):
        pkg = pkg.rpartition(".")[0]
    return f"{pkg}.{target}" if target else pkg


def _reexports(package: str) -> dict:
    """name -> defining submodule, for the ``from .x import name`` lines of an __init__."""
    tree = ast.parse(MODULES[package].read_text())
    out = {}
    for node in tree.body:
        if isinstance(node, ast.ImportFrom):
            src = _absolute(package, node.level, node.module)
            for a in node.names:
                out[a.asname or a.name] = _resolve(src, a.name)
    return out


def _resolve(src: str, name: str) -> str:
    """The module an imported ``name`` of module ``src`` comes from."""
    if f"{src}.{name}" in MODULES:
        return f"{src}.{name}"
    if src in PACKAGES:
        return _reexports_cached(src).get(name, src)
    return src


_CACHE: dict = {}


def _reexports_cached(package: str) -> dict:
    if package not in _CACHE:
        _CACHE[package] = {}  # a package re-exporting from itself stops here
        _CACHE[package] = _reexports(package)
    return _CACHE[package]


@functools.lru_cache(maxsize=None)
def _imports(module: str):
    """[(imported module, imported name or None, line)] of one module."""
    tree = ast.parse(MODULES[module].read_text())
    out = []
    for node in _walk(tree):
        if isinstance(node, ast.Import):
            out += [(a.name, None, node.lineno) for a in node.names
                    if a.name.split(".")[0] == "casfsi"]
        elif isinstance(node, ast.ImportFrom):
            src = _absolute(module, node.level, node.module)
            if src.split(".")[0] != "casfsi":
                continue
            out += [(_resolve(src, a.name), a.name, node.lineno) for a in node.names]
    return out


@functools.lru_cache(maxsize=None)
def _graph() -> dict:
    return {m: {dst for dst, _, _ in _imports(m) if dst in MODULES and dst != m}
            for m in MODULES}


def _cycles(graph: dict) -> list:
    """Strongly connected components with more than one module (Tarjan), __init__ excluded."""
    nodes = [m for m in graph if m not in PACKAGES]
    index, low, on, stack, out = {}, {}, set(), [], []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in graph[v]:
            if w in PACKAGES:
                continue
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = set()
            while True:
                w = stack.pop()
                on.discard(w)
                comp.add(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(comp)

    for v in sorted(nodes):
        if v not in index:
            visit(v)
    return out


def _in(module: str, prefixes) -> bool:
    return any(module == p or module.startswith(p + ".") for p in prefixes)


def test_the_graph_is_read():
    """The reader sees the package's real dependencies (a test that reads nothing passes)."""
    g = _graph()
    assert len(MODULES) > 50
    assert "casfsi.continuation.settings" in g["casfsi.continuation.core"]
    assert "casfsi.continuation.core" in g["casfsi.continuation.periodic"]
    # through the package's re-exports (casfsi/__init__ exports System from casfsi.system)
    assert any("casfsi.system" in deps for deps in g.values())


def test_no_import_circle():
    found = _cycles(_graph())
    unknown = [sorted(c) for c in found if not any(c <= k or k <= c for k in KNOWN_CIRCLES)]
    assert not unknown, f"import circles: {unknown}"


def test_known_circles_still_exist():
    """Fails once a listed circle is gone: then delete it from KNOWN_CIRCLES."""
    cycles = _cycles(_graph())
    for known in KNOWN_CIRCLES:
        assert all(m in MODULES for m in known), f"{sorted(known)}: a module was renamed"
        assert any(known <= c for c in cycles), \
            f"{sorted(known)} is no longer a circle: remove it from KNOWN_CIRCLES"


def test_library_does_not_import_the_command_line():
    bad = []
    for m in MODULES:
        if not _in(m, LIBRARY):
            continue
        for dst, _, line in _imports(m):
            if _in(dst, UPPER) and not any(m == a and _in(dst, (b,)) for a, b in KNOWN_UPWARD):
                bad.append(f"{m}:{line} imports {dst}")
    assert not bad, "\n".join(bad)


#: the model layer (case, physics, model, system) builds equations and imports no solver
MODEL_LAYER = ("casfsi.case", "casfsi.physics", "casfsi.model", "casfsi.system")
SOLVER_LAYER = ("casfsi.continuation", "casfsi.dynamics", "casfsi.optimize", "casfsi.analysis")


def test_the_model_layer_imports_no_solver():
    """Issue 18: model/modes.py imported continuation (late); the modal analysis now lives in
    casfsi.analysis, above both."""
    bad = [f"{m}:{line} imports {dst}" for m in MODULES if _in(m, MODEL_LAYER)
           for dst, _, line in _imports(m) if _in(dst, SOLVER_LAYER)]
    assert any(_in(m, ("casfsi.model",)) for m in MODULES)
    assert not bad, "\n".join(bad)


def test_no_module_imports_another_modules_private_name():
    bad = []
    for m in MODULES:
        for dst, name, line in _imports(m):
            private = name and name.startswith("_") and not name.startswith("__")
            if not private or dst == m or (m, name) in KNOWN_PRIVATE:
                continue
            if dst in MODULES and dst.rpartition(".")[2] == name:
                continue  # a private *module* of a package (e.g. commands._dynamics_args)
            bad.append(f"{m}:{line} imports {name} from {dst}")
    assert not bad, "\n".join(bad)


def test_known_exceptions_are_still_needed():
    """Fails once a listed upward or private import is gone: then delete its entry."""
    private = {(m, name) for m in MODULES for _, name, _ in _imports(m) if name}
    stale = sorted(KNOWN_PRIVATE - private)
    upward = {(m, b) for m in MODULES for dst, _, _ in _imports(m)
              for a, b in KNOWN_UPWARD if m == a and _in(dst, (b,))}
    stale += sorted(KNOWN_UPWARD - upward)
    assert not stale, f"no longer needed, remove from the known exceptions: {stale}"


def test_studies_use_the_library_not_the_command_line():
    """The studies sit beside the command line, on the library: none imports
    ``casfsi.commands`` or ``casfsi.cli`` (the CLI's ``study`` command imports the studies)."""
    studies = ROOT.parent / "studies"
    bad = []
    for path in sorted(studies.rglob("*.py")):
        tree = ast.parse(path.read_text(encoding="utf-8"))
        for node in ast.walk(tree):
            names = ([a.name for a in node.names] if isinstance(node, ast.Import) else
                     [node.module or ""] if isinstance(node, ast.ImportFrom) else [])
            bad += [f"{path.relative_to(studies.parent)}:{node.lineno} {n}" for n in names
                    if n.startswith(("casfsi.commands", "casfsi.cli"))]
    assert len(list(studies.rglob("*.py"))) > 10   # the reader sees the studies
    assert not bad, f"studies importing the command line: {bad}"
