"""Overrides of a case's keys (the CLI's ``--set``): one dotted key set in the raw mapping."""
from __future__ import annotations

import re
from .structure import label, parse_label
from .validation import COEFF_KEYS, fail, is_number


_INDEX_RE = re.compile(r"^([A-Za-z_][\w.]*)\[([^\]]+)\]$")


def apply_override(raw: dict, case, key: str, value):
    """Set one dotted key (runtime name or file key) in the raw mapping ``raw``."""
    base = key.split("[", 1)[0]
    flow = raw.get("flow", {})
    if base in ("flow.U", "flow.a_v", "flow.b_v") and ("U_peak" in flow or "scale" in flow):
        flow.update(U=case.flow.U, a_v=list(case.flow.a_v), b_v=list(case.flow.b_v))
        flow.pop("U_peak", None)
        flow.pop("scale", None)
    match = _INDEX_RE.match(key)
    if match:
        name, idx = match.groups()
        section, sub = name.split(".", 1) if "." in name else ("", name)
        if name in COEFF_KEYS:
            lst = raw.get(section, {}).get(sub, [])
            try:
                k = int(idx)
            except ValueError:
                k = 0
            if not 1 <= k <= len(lst):
                fail(key, f"harmonic index must be 1..{len(lst)} (1-based), got {idx!r}")
            lst[k - 1] = value
            return
        if name == "damping.zeta":
            damp = raw.setdefault("damping", {})
            z = damp.get("zeta", 0.0)
            if not isinstance(z, dict):
                z = {"default": z}
            z[label(parse_label(idx))] = value
            damp["zeta"] = z
            return
        fail(key, "indexed overrides exist only for "
                   f"{list(COEFF_KEYS) + ['damping.zeta']}")
    parts = key.split(".")
    if not all(parts):
        fail(key or "''", "malformed dotted key")
    node = raw
    for p in parts[:-1]:
        nxt = node.setdefault(p, {})
        if not isinstance(nxt, dict):
            fail(key, f"{p!r} is not a table")
        node = nxt
    last = parts[-1]
    if key == "flow.Omega":
        node.pop("Omega_bpm", None)
    elif key == "flow.Omega_bpm":
        node.pop("Omega", None)
    elif key == "damping.zeta" and isinstance(node.get("zeta"), dict) and is_number(value):
        node["zeta"]["default"] = value
        return
    if value is None:
        node.pop(last, None)
    else:
        node[last] = value
