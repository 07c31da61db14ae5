"""Quasi-linear viscoelasticity (QLV) of woven Dacron (docs/physics.md §11).

- :mod:`.relaxation`: Fung's reduced relaxation function G(t), tan δ, G', G'' (§11.3, §11.5);
- :mod:`.hyperelastic`: the exponential strain energy, stresses by AD, uniaxial tests (§11.2);
- :mod:`.histories`: hereditary stress of constant-rate extension and ramp-and-hold (§11.4–11.5);
- :mod:`.fit`: the two-step fit of the reference, with confidence intervals (§11.5);
- :mod:`.parameters`: the ``[qlv]`` case section as objects, modal damping ζ = ½ tan δ (§9);
- :mod:`.plots`: figures.
"""
from .relaxation import ReducedRelaxation  # noqa: F401
from .hyperelastic import ExponentialLaw  # noqa: F401
