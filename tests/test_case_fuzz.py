"""Fuzzing the case loader (issue 16): seeded mutations of the packaged case files -- wrong
types, flipped signs, zeros, NaN/inf, out-of-range numbers, missing and unknown keys, other
text encodings, truncations -- each ends in a valid :class:`Case` or a clean
:class:`CaseError` (one line starting with a dotted key), never another exception.

Only the loading and validation are exercised (``Case.from_dict`` for mutations of the
parsed tables, ``load_case`` for mutations of the file's bytes); no model is built, so the
~900 mutations take a few seconds.
"""
from __future__ import annotations

import copy
import math
import random
import re
import tomllib
import warnings
from importlib import resources

import pytest

from casfsi.case import Case, CaseError, list_cases, load_case

CASES = list_cases()
N_DICT = 100      # table mutations per packaged case
N_TEXT = 50       # byte-level mutations per packaged case


def _text(name: str) -> str:
    return resources.files("casfsi").joinpath("cases", f"{name.replace('-', '_')}.toml") \
        .read_text(encoding="utf-8")


def _leaves(node, path=()):
    """(path, value) of every table entry and list item, tables and lists included."""
    if isinstance(node, dict):
        for k, v in node.items():
            yield path + (k,), v
            yield from _leaves(v, path + (k,))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            yield path + (i,), v
            yield from _leaves(v, path + (i,))


def _tables(node, path=()):
    if isinstance(node, dict):
        yield path, node
        for k, v in node.items():
            yield from _tables(v, path + (k,))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            yield from _tables(v, path + (i,))


def _parent(raw, path):
    node = raw
    for p in path[:-1]:
        node = node[p]
    return node


REPLACEMENTS = [
    "text", "", True, False, [], [1, 2], {}, {"x": 1}, 0, 0.0, -1, -1.0, 1e-320, 1e308,
    -1e308, 10 ** 400, -(10 ** 400), 10 ** 20, 2 ** 63, float("nan"), float("inf"),
    float("-inf"), 1, 0.5, 3, 1000.0, None, "qlv", "infinite", "moens-korteweg", "c", "w1,1",
]


def _mutate(raw: dict, rng: random.Random) -> str:
    """Apply one random mutation in place; returns its description."""
    op = rng.choice(["replace", "replace", "replace", "negate", "scale", "delete", "unknown",
                     "retype"])
    if op == "unknown":
        path, table = rng.choice(list(_tables(raw)))
        table[rng.choice(["bogus", "E", "h", "zeta", "m", "kind", "ntst", "default"])] = \
            rng.choice(REPLACEMENTS)
        return f"unknown key in {path}"
    path, value = rng.choice(list(_leaves(raw)))
    parent = _parent(raw, path)
    if op == "delete":
        del parent[path[-1]]
        return f"delete {path}"
    if op == "negate" and isinstance(value, (int, float)) and not isinstance(value, bool):
        parent[path[-1]] = -value
        return f"negate {path}"
    if op == "scale" and isinstance(value, (int, float)) and not isinstance(value, bool):
        parent[path[-1]] = value * rng.choice([1e-12, 1e-3, 10.0, 1e6, 1e300])
        return f"scale {path}"
    if op == "retype" and isinstance(value, (int, float)) and not isinstance(value, bool):
        parent[path[-1]] = rng.choice([str(value), [value], {"v": value}, float(value),
                                       int(value) if math.isfinite(value) else 0])
        return f"retype {path}"
    new = copy.deepcopy(rng.choice(REPLACEMENTS))
    parent[path[-1]] = new
    return f"replace {path} by {new!r:.40}"


def _check(build, what):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # implausible-but-valid inputs warn; not the point
        try:
            case = build()
        except CaseError as err:
            msg = str(err)
            assert msg and "\n" not in msg.strip(), (what, msg)
            assert re.match(r"^[\w.\[\],' -]+: ", msg), (what, msg)  # starts with a key
            return "error"
        except Exception as err:  # noqa: BLE001 - the point of the test
            pytest.fail(f"{what}: {type(err).__name__}: {err}")
    assert isinstance(case, Case), what
    case.runtime_parameters()  # a valid case answers its parameters
    return "valid"


@pytest.mark.parametrize("name", CASES)
def test_mutated_tables_give_a_case_or_a_case_error(name):
    base = tomllib.loads(_text(name))
    rng = random.Random(f"tables-{name}")
    outcomes = []
    for k in range(N_DICT):
        raw = copy.deepcopy(base)
        what = [_mutate(raw, rng) for _ in range(rng.choice([1, 1, 2, 3]))]
        outcomes.append(_check(lambda: Case.from_dict(raw), f"{name} #{k}: {what}"))
    # the mutations are not all trivially caught nor all harmless
    assert outcomes.count("error") > N_DICT // 3 and outcomes.count("valid") > 0


NUMBER = re.compile(r"(?<=[=\[,{ ])\s*-?\d[\d_]*(\.\d+)?([eE][-+]?\d+)?(?=\s*[,\]}\n#])")


def _text_mutation(text: str, rng: random.Random) -> tuple[bytes, str]:
    op = rng.choice(["encoding", "number", "number", "truncate", "flip", "duplicate",
                     "delete_line"])
    if op == "encoding":
        enc = rng.choice(["utf-16", "utf-16-le", "utf-16-be", "utf-32", "utf-8-sig",
                          "latin-1", "cp1252"])
        changed = text.replace("description = \"", "description = \"Ré ", 1)
        return changed.encode(enc, errors="replace"), f"encoding {enc}"
    if op == "number":
        spots = list(NUMBER.finditer(text))
        m = rng.choice(spots)
        new = rng.choice(["nan", "inf", "-inf", "+nan", "1" + "0" * 399, "9" * 5000, "0",
                          "-0.0", "1e999", "-1e-999", "0x10", "1_000", "1e", "--1", "true",
                          "\"1.0\"", "[1.0]"])
        return (text[:m.start()] + " " + new + text[m.end():]).encode(), \
            f"number at {m.start()} -> {new[:12]}"
    data = text.encode()
    if op == "truncate":
        k = rng.randrange(len(data))
        return data[:k], f"truncate at {k}"
    if op == "flip":
        b = bytearray(data)
        for _ in range(rng.choice([1, 2, 5])):
            b[rng.randrange(len(b))] = rng.randrange(256)
        return bytes(b), "byte flips"
    lines = text.splitlines(keepends=True)
    i = rng.randrange(len(lines))
    if op == "duplicate":
        lines.insert(i, lines[i])
    else:
        del lines[i]
    return "".join(lines).encode(), f"{op} line {i + 1}"


@pytest.mark.parametrize("name", CASES)
def test_mutated_files_give_a_case_or_a_case_error(name, tmp_path):
    text = _text(name)
    rng = random.Random(f"text-{name}")
    path = tmp_path / "case.toml"
    for k in range(N_TEXT):
        data, what = _text_mutation(text, rng)
        path.write_bytes(data)
        _check(lambda: load_case(path), f"{name} #{k}: {what}")


@pytest.mark.parametrize("name", CASES)
def test_every_key_removed_or_retyped(name):
    """Exhaustive single mutations: each entry deleted, set to a string, to NaN and to a
    400-digit integer."""
    base = tomllib.loads(_text(name))
    for path, _ in list(_leaves(base)):
        for new in ("__delete__", "text", float("nan"), 10 ** 400):
            raw = copy.deepcopy(base)
            parent = _parent(raw, path)
            if new == "__delete__":
                del parent[path[-1]]
            else:
                parent[path[-1]] = new
            _check(lambda: Case.from_dict(raw), f"{name}: {path} -> {new!r:.20}")


@pytest.mark.parametrize("name", CASES)
def test_overrides_give_a_case_or_a_case_error(name):
    """The ``--set``/``--case-set`` path: ``with_overrides`` of runtime-parameter names, file
    keys, indexed names and malformed keys with the replacement values."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        case = load_case(name)
    keys = list(case.runtime_parameters()) + [".".join(map(str, p)) for p, _ in _leaves(
        case.raw) if all(isinstance(q, str) for q in p)]
    keys += ["flow.a_v[0]", "flow.a_v[99]", "flow.a_v[x]", "damping.zeta[w9,9]",
             "damping.zeta[bogus]", "structure.h.x", "a..b", "", "structure[1]", "bogus.key"]
    rng = random.Random(f"overrides-{name}")
    for k in range(150):
        key, value = rng.choice(keys), copy.deepcopy(rng.choice(REPLACEMENTS))
        _check(lambda: case.with_overrides({key: value}), f"{name}: {key} = {value!r:.30}")
