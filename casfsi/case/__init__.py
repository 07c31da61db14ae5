"""Case files: load, validate and name the inputs of one physical system.

A case file (TOML in UTF-8, schema in ``docs/cases.md``, physics in ``docs/physics.md``; the
packaged files in ``casfsi/cases/`` show every section, and docs/architecture.md, *Cases*, the
contract) becomes a :class:`Case`, a tree of frozen dataclasses validated at construction. Bad
input raises :class:`CaseError` naming the dotted key and the reason (``"structure.h: must be
> 0, got -0.001"``); unknown keys are rejected with the list of valid ones. Valid but physically
implausible inputs emit a :class:`CaseWarning` (:func:`plausibility_warnings`). Reading is the
only place where the file's strings are interpreted.

Coordinates are :class:`Coordinate` ``(field, m, n, family)``; :func:`label` and
:func:`parse_label` are the only label functions of the package (``"w1,2,c"``, ``"u3,0"``,
plates ``"w1,1"``).

>>> case = load_case("plate-pulsatile")
>>> len(case.basis.coordinates), label(case.basis.coordinates[0])
(29, 'w1,1')
>>> case.with_overrides({"flow.U": 0.2}).flow.U
0.2
"""
from __future__ import annotations

from .core import CONTINUATION_KEYS, Case
from .loading import case_path, list_cases, load_case
from .loads import Damping, Flow, Fluid, Modes, Pressure, PulseWave, Viscous
from .plausibility import PLAUSIBLE, plausibility_warnings
from .structure import (Basis, BasisGroup, Coordinate, Imperfection, ImperfectionTerm,
                        IsotropicMaterial, OrthotropicMaterial, PlateStructure, ShellStructure,
                        label, parse_label)
from .validation import COEFF_KEYS, FAMILIES, FIELDS, CaseError, CaseWarning

__all__ = ["CaseError", "CaseWarning", "Case", "Coordinate", "BasisGroup", "Basis", "PlateStructure",
           "ShellStructure", "IsotropicMaterial", "OrthotropicMaterial", "ImperfectionTerm",
           "Imperfection", "Fluid", "Flow", "Pressure", "Viscous", "Damping", "PulseWave",
           "Modes", "load_case", "list_cases", "label", "parse_label", "plausibility_warnings", "case_path",
           "CONTINUATION_KEYS", "COEFF_KEYS", "FIELDS", "FAMILIES", "PLAUSIBLE"]
