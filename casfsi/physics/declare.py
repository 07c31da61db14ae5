"""The declaration vocabulary of the physics: :class:`Parameter` and the extension-term registry.

Terms import from here (no term is imported statically: the registry imports the package's
modules once, when first read); :mod:`casfsi.physics.parameters` collects the
declarations of a case. See that module for the kinds and the rules.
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


def read(P, name: str, value):
    """The value a term uses for the declared parameter ``name``: ``P[name]`` when the
    parameter map holds it, else ``value`` (the term's own number).

    The one reading rule of the terms (:mod:`casfsi.model.terms`). In a case's System ``P``
    holds every runtime parameter and every design variable, so ``value`` is used only for a
    designable parameter kept numeric, and it is the declared value (the case's number):
    ``tests/test_term_parameters.py`` checks both on the packaged cases. A term evaluated on
    its own (``P = {}`` or None, unit tests) uses its own numbers.
    """
    return value if P is None else P.get(name, value)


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
    for cls in registered_terms():
        if case.structure.kind in cls.kinds:
            term = cls.from_case(case)
            if term is not None:
                out.append(term)
    return out


_DISCOVERED = False


def registered_terms() -> list:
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
