"""The ``[qlv]`` case section as objects, and modal damping from the loss tangent (physics §9, §11).

Schema (docs/cases.md, [qlv])::

    [qlv]
    C = 0.1641e6                       # Pa (optional; needed for stresses and fits)
    c = { "0,2" = 799.2, "1,1" = -54.15, "3,0" = 25.21 }   # monomials ε_xx^i ε_θθ^j of Q
    [qlv.theta]                        # circumferential; also [qlv.x] (axial)
    tau1 = 0.005                       # s
    tau2 = 300.0                       # s
    a = 0.0437
    t0 = 1.841                         # end of the ramp of the relaxation test, s (optional)
    rate = 0.01869                     # ramp rate γ, 1/s (optional)

Errors are ValueErrors whose message starts with the dotted key (``"qlv.theta.tau1: ..."``);
the case loader turns them into CaseErrors.
"""
from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

from .hyperelastic import ExponentialLaw, parse_monomial
from .relaxation import ReducedRelaxation

SECTION_KEYS = ("C", "c", "theta", "x")
DIRECTION_KEYS = ("tau1", "tau2", "a", "t0", "rate")
FIELD_DIRECTION = {"w": "theta", "v": "theta", "u": "x"}
"""Relaxation function used for the modal damping of each field (docs/physics.md §9 convention)."""


@dataclass(frozen=True)
class DirectionQLV:
    """One direction: its relaxation G and, optionally, its ramp-and-hold test (t0 s, rate 1/s)."""

    relaxation: ReducedRelaxation
    t0: float | None = None
    rate: float | None = None


@dataclass(frozen=True)
class QLVParameters:
    """Validated ``[qlv]`` section: law (None without C) and per-direction data (None if absent)."""

    law: ExponentialLaw | None
    theta: DirectionQLV | None
    x: DirectionQLV | None

    @classmethod
    def from_section(cls, section: Mapping, prefix: str = "qlv",
                     need_directions: bool = False) -> "QLVParameters":
        """Validate a ``[qlv]`` mapping; ``need_directions``: require [qlv.theta] and [qlv.x]."""
        if not isinstance(section, Mapping):
            raise ValueError(f"{prefix}: must be a table, got {section!r}")
        _reject_unknown(section, SECTION_KEYS, prefix)
        law = None
        if "c" in section and "C" not in section:
            raise ValueError(f"{prefix}.C: missing (required with {prefix}.c)")
        if "C" in section:
            C = _number(section["C"], f"{prefix}.C")
            if C <= 0:
                raise ValueError(f"{prefix}.C: must be > 0 (Pa), got {C!r}")
            c = section.get("c", {})
            if not isinstance(c, Mapping):
                raise ValueError(f"{prefix}.c: must be a table of monomials, got {c!r}")
            for k, v in c.items():
                try:
                    parse_monomial(k)
                except ValueError as err:
                    raise ValueError(f"{prefix}.c.{k}: {str(err).split(': ', 1)[1]}") from None
                _number(v, f"{prefix}.c.{k}")
            law = ExponentialLaw(C, dict(c))
        dirs = {}
        for d in ("theta", "x"):
            if d in section:
                dirs[d] = _direction(section[d], f"{prefix}.{d}")
            elif need_directions:
                raise ValueError(f"{prefix}.{d}: missing (damping.zeta = 'qlv' needs tau1, "
                                 f"tau2, a of both directions)")
        return cls(law=law, theta=dirs.get("theta"), x=dirs.get("x"))

    def relaxation(self, direction: str) -> ReducedRelaxation:
        d = getattr(self, direction, None) if direction in ("theta", "x") else None
        if d is None:
            raise ValueError(f"qlv.{direction}: no relaxation parameters for direction "
                             f"{direction!r}")
        return d.relaxation

    def modal_zeta(self, field: str, omega: float) -> float:
        """ζ_j = ½ tan δ(ω_j) with the direction of ``field`` (w, v: θ; u: x), physics.md §9."""
        if field not in FIELD_DIRECTION:
            raise ValueError(f"field: must be one of {sorted(FIELD_DIRECTION)}, got {field!r}")
        return float(self.relaxation(FIELD_DIRECTION[field]).modal_damping_ratio(omega))


def _direction(m, prefix) -> DirectionQLV:
    if not isinstance(m, Mapping):
        raise ValueError(f"{prefix}: must be a table with tau1, tau2, a, got {m!r}")
    _reject_unknown(m, DIRECTION_KEYS, prefix)
    vals = {}
    for k in ("tau1", "tau2", "a"):
        if k not in m:
            raise ValueError(f"{prefix}.{k}: missing")
        vals[k] = _number(m[k], f"{prefix}.{k}")
    if vals["a"] < 0:
        raise ValueError(f"{prefix}.a: must be >= 0, got {vals['a']!r}")
    if vals["tau1"] <= 0:
        raise ValueError(f"{prefix}.tau1: must be > 0 s, got {vals['tau1']!r}")
    if vals["tau2"] <= vals["tau1"]:
        raise ValueError(f"{prefix}.tau2: must be > tau1 = {vals['tau1']!r} s, "
                         f"got {vals['tau2']!r}")
    opt = {}
    for k in ("t0", "rate"):
        if k in m:
            opt[k] = _number(m[k], f"{prefix}.{k}")
            if opt[k] <= 0:
                raise ValueError(f"{prefix}.{k}: must be > 0, got {opt[k]!r}")
    return DirectionQLV(ReducedRelaxation(**vals), opt.get("t0"), opt.get("rate"))


def _number(v, key) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise ValueError(f"{key}: must be a finite number, got {v!r}")
    return float(v)


def _reject_unknown(m, valid, prefix):
    bad = sorted(set(m) - set(valid))
    if bad:
        raise ValueError(f"{prefix}.{bad[0]}: unknown key; valid: {list(valid)}")
