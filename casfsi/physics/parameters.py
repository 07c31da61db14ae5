"""Parameters declared by the physics: the one source of the parameter vector, the design
variables and the units.

Every term and signal of :mod:`casfsi.physics` declares the numbers it reads as
:class:`Parameter` s — name, the case key they come from, kind, unit — through a
``parameters(case)`` function or classmethod next to its code. :func:`case_parameters`
collects them, in a fixed order, for one case; from that single list derive

* the runtime parameters (``kind == "runtime"``: :meth:`casfsi.case.Case.runtime_parameters`,
  the System's parameter vector, ``--set NAME=VALUE`` without rebuilding),
* the design variables (``"runtime"`` and ``"designable"``: build-time numbers the builder may
  keep symbolic, :mod:`casfsi.optimize.variables`); ``"build-time"`` numbers are refused as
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

from dataclasses import dataclass, replace

KINDS = ("runtime", "designable", "build-time")
DIMENSIONLESS = "-"


@dataclass(frozen=True)
class Parameter:
    """One number read by the physics.

    name : dotted name (the System parameter and design-variable name, ``"material.E"``);
    unit : SI unit string (``"-"`` dimensionless); kind : one of :data:`KINDS`;
    value : the case's number (None until read); source : the case key it is read from
    (default ``name``; ``flow.Omega`` may come from ``flow.Omega_bpm``); reason : for
    ``"build-time"``, why it cannot be symbolic.
    """
    name: str
    unit: str
    kind: str
    value: float | None = None
    source: str = ""
    reason: str = ""

    def __post_init__(self):
        if self.kind not in KINDS:
            raise ValueError(f"parameter {self.name!r}: kind must be one of {KINDS}, "
                             f"got {self.kind!r}")
        if not self.source:
            object.__setattr__(self, "source", self.name)

    def of(self, value) -> "Parameter":
        """The same declaration with the case's value."""
        return replace(self, value=None if value is None else float(value))

    @property
    def designable(self) -> bool:
        """True when it may be a design variable (runtime and designable kinds)."""
        return self.kind != "build-time"


#: imperfection amplitudes (build-time, plates and shells: declared by both structures)
IMPERFECTION = Parameter("imperfection.w0", "m", "build-time",
                         reason="imperfection amplitudes enter the basis as constant field terms")


def indexed(name: str, unit: str, values, kind: str = "runtime") -> list[Parameter]:
    """``name[1]``, ``name[2]``, ... (1-based harmonic indices) for a list of values."""
    return [Parameter(f"{name}[{k}]", unit, kind, float(v), source=name)
            for k, v in enumerate(values, start=1)]


# ------------------------------------------------------------------ extension terms
_EXTENSIONS: list = []


def register_term(cls):
    """Register an extension term class (see the module docstring); returns ``cls`` (a
    decorator). Registering the same class twice has no effect."""
    for attr in ("from_case", "parameters", "kinds"):
        if not hasattr(cls, attr):
            raise TypeError(f"{cls.__name__}: an extension term needs {attr!r}")
    if cls not in _EXTENSIONS:
        _EXTENSIONS.append(cls)
    return cls


def unregister_term(cls) -> None:
    """Remove a registered extension term class (no error when absent)."""
    if cls in _EXTENSIONS:
        _EXTENSIONS.remove(cls)


def extension_terms(case) -> list:
    """Instances of the registered extension terms that ``case`` uses."""
    out = []
    for cls in _registered():
        if case.structure.kind in cls.kinds:
            term = cls.from_case(case)
            if term is not None:
                out.append(term)
    return out


_DISCOVERED = False


def _registered() -> list:
    """The registered extension classes, after importing every module of this package once
    (plotting modules ``*_plots`` aside): a new term file registers itself, no list to edit."""
    global _DISCOVERED
    if not _DISCOVERED:
        import importlib
        import pkgutil
        from pathlib import Path
        _DISCOVERED = True
        for info in pkgutil.iter_modules([str(Path(__file__).parent)]):
            if not info.name.endswith("_plots") and not info.name.startswith("_"):
                importlib.import_module(f"{__package__}.{info.name}")
    return list(_EXTENSIONS)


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
    for cls in _registered():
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
