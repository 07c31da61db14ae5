"""Refined-basis rebuild study: how frequencies and static deflections move (docs/physics.md §3.4).

:func:`refine_case` extends the m-lists of selected basis groups, keeping their parity
pattern: the leading arithmetic run of each m-list (``1, 2, 3`` step 1; ``1, 3, 5`` step 2;
``2, 4, 6`` step 2) is continued to ``factor × (its last value)``; isolated entries after the
run (``124, 372`` of the crimped graft) are kept unchanged. :func:`convergence_study` rebuilds
the System for each level, redoes the static state and modes (:mod:`casfsi.analysis.modes`),
tracks modes by dominant label and tabulates basis size, frequencies and their relative
changes to the previous and to the finest level, and the static deflection.

>>> refine_m_list([1, 3, 5], 2)
[1, 3, 5, 7, 9]
>>> refine_m_list([1, 2, 3, 4, 5, 6, 7, 9, 11, 124, 372], 2)
[1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 124, 372]
"""
from __future__ import annotations

import copy
import math
import time


def refine_m_list(ms, factor: float) -> list:
    """Extend the leading arithmetic run of ``ms`` to ``factor ×`` its last value."""
    ms = [int(m) for m in ms]
    if factor < 1:
        raise ValueError(f"factor must be >= 1, got {factor}")
    if len(ms) < 2:
        step = 2 if ms and ms[0] % 2 == 0 else 1
        run_end = 1
    else:
        step = ms[1] - ms[0]
        run_end = 2
        while run_end < len(ms) and ms[run_end] - ms[run_end - 1] == step:
            run_end += 1
    if step <= 0:
        raise ValueError(f"m-list {ms} is not increasing")
    last = ms[run_end - 1]
    target = int(math.floor(factor * last + 1e-9))
    new = list(range(ms[0], target + 1, step))
    return sorted(set(new) | set(ms))


def refine_case(case, factor: float, fields=("u", "v", "w")):
    """A copy of ``case`` with the m-lists of the groups of ``fields`` refined by ``factor``."""
    raw = copy.deepcopy(case.raw.get("basis", {}))
    overrides = {}
    for fld in fields:
        groups = raw.get(fld)
        if not groups:
            continue
        for g in groups:
            g["m"] = refine_m_list(g["m"], factor)
        overrides[f"basis.{fld}"] = groups
    return case.with_overrides(overrides) if overrides else case


def convergence_study(case, factors=(1, 2), fields=("u", "v", "w"), n_modes: int = 6,
                      compile: bool = False, flow=None) -> dict:
    """Static state and modes for each refinement level (level 1 = the case itself).

    Parameters
    ----------
    case : Case or case name
    factors : refinement factors of the m-lists (1 reproduces the case-file result)
    fields : groups of these fields are refined
    n_modes : modes tracked (the lowest of the first level, by dominant label)
    compile : compile each System (faster evaluation, slower build)

    Returns a JSON-ready dict: ``levels`` (factor, n_coordinates, build_s, frequencies by label,
    max_w_over_h, static status), ``table`` (label -> list of ω per level), ``relative_change``
    (to the previous and to the finest level).
    """
    from ..model.from_case import as_case, system_from_case
    from .modes import run_modes
    case = as_case(case)
    levels = []
    for fac in factors:
        c = refine_case(case, fac, fields) if fac != 1 else case
        t0 = time.perf_counter()
        system = system_from_case(c, compile=compile)
        build = time.perf_counter() - t0
        res = run_modes(system, None, flow, n_modes=None)
        freqs = frequencies_by_label(res["modes"])
        levels.append({"factor": fac, "n_coordinates": system.n_states // 2,
                       "build_s": build, "static_status": res["static"]["status"],
                       "max_w_over_h": res["static"]["max_w_over_h"], "omega": freqs,
                       "lowest": [m["omega"] for m in res["modes"][:n_modes]]})
    tracked = [m for m in list(levels[0]["omega"])[:n_modes]]
    table = {lab: [lv["omega"].get(lab) for lv in levels] for lab in tracked}
    rel = {}
    for lab, vals in table.items():
        fin = vals[-1]
        rel[lab] = {"to_previous": [None] + [_rel(vals[i], vals[i - 1]) for i in range(1, len(vals))],
                    "to_finest": [_rel(v, fin) for v in vals]}
    defl = [lv["max_w_over_h"] for lv in levels]
    return {"case": case.name, "fields": list(fields), "factors": list(factors),
            "levels": levels, "table": table, "relative_change": rel,
            "max_w_over_h": defl}


def frequencies_by_label(modes) -> dict:
    """{label: ω} from a ``modes_summary`` list: for each dominant label, the mode in which
    that label's participation is largest (a mode dominated by another field but labelled by
    the w preference of docs/physics.md §8.3 does not take the label of the true w mode); labels in
    order of first appearance (ascending ω)."""
    best = {}
    for m in modes:
        lab = m["dominant"]
        share = m["participation"].get(lab, 0.0)
        if lab not in best or share > best[lab][0]:
            best[lab] = (share, m["omega"])
    return {lab: om for lab, (_, om) in best.items()}


def _rel(a, b):
    if a is None or b is None or b == 0:
        return None
    return (a - b) / abs(b)
