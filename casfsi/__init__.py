"""casfsi: nonlinear dynamics and stability of plates and shells conveying pulsatile flow.

See README.md and docs/architecture.md.
"""
from .case import CaseError, load_case
from .system import System
from .model import from_case as _from_case  # noqa: F401  (registers System.from_case)

__all__ = ["System", "load_case", "CaseError"]
__version__ = "0.1.0"
