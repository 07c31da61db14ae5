"""Continuation of equilibria and periodic orbits, with bifurcation detection.

One pseudo-arclength predictor-corrector (:mod:`.core`) for every problem that implements
:class:`ContinuationProblem`; results are :class:`Branch` objects (:mod:`.branch`).
"""
from .branch import Branch, BranchPoint, PointKind, SpecialPoint, Stability
from .core import (ContinuationProblem, ContinuationSettings, Corrector, continue_branch,
                   resume_branch, switch_branch)

__all__ = ["Branch", "BranchPoint", "PointKind", "SpecialPoint", "Stability",
           "ContinuationProblem", "ContinuationSettings", "Corrector", "continue_branch",
           "resume_branch", "switch_branch", "EquilibriumProblem", "find_equilibrium",
           "PeriodicProblem", "frequency_response", "switch", "continue_curve",
           "continue_torus", "Torus", "TorusBranch", "torus_summary", "diagram",
           "BifurcationDiagram"]

_LAZY = {"EquilibriumProblem": "equilibria", "find_equilibrium": "equilibria",
         "PeriodicProblem": "collocation", "frequency_response": "periodic",
         "switch": "switching", "continue_curve": "curves",
         "continue_torus": "torus", "Torus": "torus", "TorusBranch": "torus",
         "torus_summary": "torus", "diagram": "diagram", "BifurcationDiagram": "diagram"}


def __getattr__(name):  # late import: problems are optional modules owned elsewhere
    if name in _LAZY:
        import importlib
        return getattr(importlib.import_module(f".{_LAZY[name]}", __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
