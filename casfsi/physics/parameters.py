"""Parameters declared by the physics: the one source of the parameter vector, the design
variables and the units.

Every term and signal of :mod:`casfsi.physics` declares the numbers it reads as
:class:`Parameter` s — name, the case key they come from, kind, unit — through a
``parameters(case)`` function or classmethod next to its code. :func:`case_parameters`
collects them, in a fixed order, for one case; from that single list derive

* the runtime parameters (``kind == "runtime"``: :meth:`casfsi.case.Case.runtime_parameters`,
  the System's parameter vector, ``--set NAME=VALUE`` without rebuilding),
* the design variables (``"runtime"`` and ``"designable"``: build-time numbers the builder may
  keep symbolic, :mod:`casfsi.model.variables`); ``"build-time"`` numbers are refused as
  design variables with the declared reason,
* the units (:func:`parameter_units`, ``System.units``).

Kinds: ``"runtime"`` (a symbol of the System, changed at run time), ``"designable"`` (a case
number, symbolic only when declared a design variable), ``"build-time"`` (a case number that
must stay numeric: it enters the mass matrix or the basis; ``reason`` says why).

New physics (**extension terms**): a term class with ``from_case(case)`` (the term instance,
or None when the case does not use it), ``parameters(case)`` and ``kinds = ("plate",)`` /
``("shell",)``, registered with :func:`register_term`, is added to the model of every case of
those kinds, and its parameters join the case's declaration (after the built-in ones). The
term's case keys must exist in the case schema (:mod:`casfsi.case`). Every module of this
package is imported once before the registry is read, so a new term file registers itself.

Units are SI strings (``"Pa"``, ``"m/s"``, ``"rad/s"``, ``"N/m"``); ``"-"`` marks a
dimensionless number (ratios ζ, ν, χ, Darcy friction factors).
"""
from __future__ import annotations

from .declare import (DIMENSIONLESS, IMPERFECTION, KINDS, Parameter, extension_terms,
                      indexed, read, register_term, registered_terms, unregister_term)

__all__ = ["DIMENSIONLESS", "IMPERFECTION", "KINDS", "Parameter", "extension_terms", "indexed",
           "read", "register_term", "registered_terms", "unregister_term", "case_parameters",
           "runtime_parameters", "parameter_units"]


# ------------------------------------------------------------------ the declaration
def case_parameters(case) -> list[Parameter]:
    """Every parameter the physics of ``case`` reads, with the case's values, in the order of
    the System's parameter vector for the runtime ones: the signals (flow, pressure), the
    damping, the viscous friction, the structure's terms (plate or shell), then the registered
    extension terms."""
    from . import damping, friction, waveforms
    out = waveforms.signal_parameters(case) + damping.damping_parameters(case) \
        + friction.friction_parameters(case)
    if case.structure.kind == "plate":
        from . import channel_flow, plate
        out += plate.plate_parameters(case) + channel_flow.channel_parameters(case)
    else:
        from . import shell, shell_fluid
        out += shell.shell_parameters(case) + shell_fluid.shell_fluid_parameters(case)
    for cls in registered_terms():
        if case.structure.kind in cls.kinds:
            out += list(cls.parameters(case))
    names = [p.name for p in out]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise ValueError(f"parameters declared twice: {dup}")
    return out


def runtime_parameters(case) -> dict[str, float]:
    """{name: value} of the runtime parameters of ``case``, in the declaration's order."""
    return {p.name: float(p.value) for p in case_parameters(case) if p.kind == "runtime"}


def parameter_units(case) -> dict[str, str]:
    """{name: unit} of every declared parameter of ``case`` (indexed names included)."""
    return {p.name: p.unit for p in case_parameters(case)}
