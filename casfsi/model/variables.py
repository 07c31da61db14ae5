"""Design variables: build-time numbers of a case kept as CasADi symbols (issue 8, item 1).

A design variable is one more parameter of the :class:`~casfsi.System`, next to the runtime
parameters of :meth:`casfsi.case.Case.runtime_parameters`: the model builder appends it to the
parameter vector (default: its value), the physics reads it from the parameter mapping ``p``
instead of the case's number, and the energies, Lagrange equations, compiled ``f``, ``∂f/∂x``
and ``∂f/∂p`` carry it symbolically (it becomes one more coefficient group of the exact
integration engine, :mod:`casfsi.model.energy`). Declared by a ``[design]`` table in the case::

    [design]
    "material.E_x" = { lower = 0.1e6, upper = 5.0e6 }      # Pa
    "structure.preload_Nx" = { lower = 0.0, upper = 200.0, value = 50.0 }   # N/m

(keys: ``value`` the start / default, the case's number if absent; ``lower``, ``upper``
bounds; ``scale`` the typical magnitude used to scale the NLP, |value| if absent) or by names
(``casfsi identify CASE --design material.E_x``).

Which numbers can be design variables: those the physics declares ``"designable"`` and every
runtime parameter (:func:`casfsi.physics.parameters.case_parameters`, the one declaration;
:func:`valid_names` lists them for a case), e.g.

* materials: ``material.E``, ``material.nu`` (isotropic, shells and plates);
  ``material.E_x``, ``material.E_theta``, ``material.nu_theta_x``, ``material.G``
  (orthotropic shells; a Huber G that is not itself declared follows the symbolic moduli);
* shell end springs ``structure.k_axial``, ``structure.k_rot`` (``ends = "springs"``) and the
  end penalty ``structure.k_penalty`` (``axial_end = "penalty"``);
* any runtime parameter (``structure.preload_Nx``, ``pressure.p_mean``, ``damping.zeta``...).

Refused, with a :class:`~casfsi.case.CaseError` naming the key and the declared reason
(``"build-time"`` parameters): the thickness, densities and geometry (h, ρ, ρ_F, L, R, a, b,
H) enter the mass matrix, which the builder keeps numeric and inverts once, or the modal basis
itself (λ_m = mπ/L, the fluid's Bessel ratios); imperfection amplitudes enter the basis as
constant field terms. Vary those by rebuilding the System (``--case-set`` / a sweep): no exact
derivatives there.

Default bounds: build-time moduli and stiffnesses (positive numbers) [value/1000, 1000·value];
runtime parameters unbounded.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Mapping

from ..case import CaseError
from ..physics.parameters import case_parameters

_KEYS = ("value", "lower", "upper", "scale")


@dataclass(frozen=True)
class DesignVariable:
    """One design variable: a parameter name with its start value, bounds and scale.

    name : dotted name (``"material.E_x"``); value : start value and System default (units of
    the case key); lower, upper : bounds (±inf for none); scale : typical magnitude (> 0), the
    NLP works on name/scale; build_time : True when the builder had to keep a case number
    symbolic (False for runtime parameters).
    """
    name: str
    value: float
    lower: float = -math.inf
    upper: float = math.inf
    scale: float = 1.0
    build_time: bool = False

    def __post_init__(self):
        key = f"design.{self.name}"
        if not self.scale > 0.0:
            raise CaseError(f"{key}.scale: must be > 0, got {self.scale!r}")
        if not self.lower <= self.value <= self.upper:
            raise CaseError(f"{key}: value {self.value!r} outside its bounds "
                            f"[{self.lower!r}, {self.upper!r}]")

    def summary(self) -> dict:
        return {"name": self.name, "value": self.value, "lower": self.lower,
                "upper": self.upper, "scale": self.scale, "build_time": self.build_time}


def valid_names(case) -> list[str]:
    """Names that can be declared design variables of ``case`` (runtime ones included)."""
    decl = case_parameters(case)
    return [p.name for p in decl if p.kind == "designable"] + \
        [p.name for p in decl if p.kind == "runtime"]


def design_variables(case, spec=None) -> tuple[DesignVariable, ...]:
    """The design variables of ``case``.

    Parameters
    ----------
    case : Case
    spec : None (the case's ``[design]`` table, none without one), an iterable of names, or
        a mapping name -> {value, lower, upper, scale} (or a (lower, upper) pair); entries for
        the same name in the case table provide what a name-only spec leaves out.

    Raises
    ------
    CaseError naming ``design.<name>`` for unknown names, names that cannot be symbolic
    (declared ``"build-time"``), bad bounds or values.
    """
    table = _flatten(case.design or {}, "design")
    if spec is None:
        spec = table
    elif not isinstance(spec, Mapping):
        spec = {str(n): table.get(str(n), {}) for n in spec}
    out = []
    for name, entry in spec.items():
        if isinstance(entry, (tuple, list)) and len(entry) == 2:
            entry = {"lower": entry[0], "upper": entry[1]}
        if not isinstance(entry, Mapping):
            raise CaseError(f"design.{name}: must be a table with keys {list(_KEYS)}, "
                            f"got {entry!r}")
        out.append(_variable(case, str(name), {**table.get(str(name), {}), **entry}))
    names = [dv.name for dv in out]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise CaseError(f"design: declared twice: {dup}")
    return tuple(out)


def _flatten(table, path) -> dict:
    """``[design]`` entries as {dotted name: entry}: keys may be quoted dotted names or nested
    tables (``material.E_x = {...}`` in TOML nests)."""
    out = {}
    for k, v in table.items():
        if isinstance(v, Mapping) and v and not set(v) <= set(_KEYS):
            for kk, vv in _flatten(v, f"{path}.{k}").items():
                out[f"{k}.{kk}"] = vv
        else:
            out[str(k)] = v
    return out


def _variable(case, name, entry) -> DesignVariable:
    key = f"design.{name}"
    unknown = sorted(set(entry) - set(_KEYS))
    if unknown:
        raise CaseError(f"{key}: unknown keys {unknown}; valid: {list(_KEYS)}")
    decl = {p.name: p for p in case_parameters(case)}
    fixed = decl.get(name, decl.get(name.split("[", 1)[0]))
    if fixed is not None and fixed.kind == "build-time":
        raise CaseError(f"{key}: cannot be a symbolic design variable: {fixed.reason}; vary it "
                        f"by rebuilding the System (a sweep over --case-set values)")
    runtime = case.runtime_parameters()
    param = decl.get(name)
    if param is None or param.value is None:
        raise CaseError(f"{key}: not a design variable of case {case.name!r}; valid: "
                        f"{valid_names(case)}")
    nominal = param.value
    build = name not in runtime
    for k in _KEYS:
        if k in entry and not _is_number(entry[k]):
            raise CaseError(f"{key}.{k}: must be a number, got {entry[k]!r}")
    value = float(entry.get("value", nominal))
    lo_default, hi_default = ((abs(value) / 1e3, abs(value) * 1e3) if build and value > 0
                              else (-math.inf, math.inf))
    scale = float(entry.get("scale", abs(value) or 1.0))
    return DesignVariable(name, value, float(entry.get("lower", lo_default)),
                          float(entry.get("upper", hi_default)), scale, build)


def _is_number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def as_design(system, spec=None) -> tuple[DesignVariable, ...]:
    """Design variables of any System (hand-written ones too).

    ``spec``: None (``system.design``, the builder's), DesignVariable s, parameter names
    (value: the System default, unbounded, scale |value|), or a mapping name -> {value, lower,
    upper, scale} or (lower, upper). Names must be parameters of the System.
    """
    if spec is None:
        return tuple(system.design)
    built = {dv.name: dv for dv in system.design}
    items = spec.items() if isinstance(spec, Mapping) else [(s, None) for s in spec]
    out = []
    for name, entry in items:
        if isinstance(name, DesignVariable):
            out.append(name)
            continue
        name = str(name)
        if name not in system.param_names:
            raise ValueError(f"design: {name!r} is not a parameter of System "
                             f"{system.name!r}; parameters {list(system.param_names)}")
        if isinstance(entry, (tuple, list)):
            entry = {"lower": entry[0], "upper": entry[1]}
        entry = dict(entry or {})
        dv = built.get(name)
        value = float(entry.get("value", system.defaults[system.param_index(name)]))
        lower = float(entry.get("lower", dv.lower if dv else -math.inf))
        upper = float(entry.get("upper", dv.upper if dv else math.inf))
        scale = float(entry.get("scale", dv.scale if dv else (abs(value) or 1.0)))
        out.append(DesignVariable(name, value, lower, upper, scale,
                                  dv.build_time if dv else False))
    return tuple(out)
