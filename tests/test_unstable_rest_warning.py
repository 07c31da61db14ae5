"""A forced response started from an unstable rest state warns (twin well without x_rest).

Closed forms: the twin well x'' + 2ζx' − x + x³ = F cos Ωt has at F = 0 the saddle x = 0
(eigenvalues −ζ ± √(ζ² + 1), one positive) and the centres-with-damping x = ±1 (eigenvalues
−ζ ± i√(2 − ζ²), stable).
"""
import warnings

import casadi as ca
import pytest

from casfsi import System
from casfsi.continuation import ContinuationSettings
from casfsi.continuation.periodic import frequency_response


def _twin_well():
    x, t = ca.SX.sym("x", 2), ca.SX.sym("t")
    p = ca.SX.sym("p", 3)
    zeta, F, Om = ca.vertsplit(p)
    f = ca.vertcat(x[1], -2 * zeta * x[1] + x[0] - x[0] ** 3 + F * ca.cos(Om * t))
    return System.from_expr(f, x, p, t, param_names=["zeta", "F", "Omega"],
                            defaults=[0.1, 0.02, 0.8], forcing_parameter="Omega", compile=False)


SETTINGS = ContinuationSettings(ds=0.01, ds_max=0.05, max_steps=5)


def test_saddle_start_warns_and_names_x_rest():
    with pytest.warns(RuntimeWarning, match=r"unstable equilibrium .*x_rest="):
        frequency_response(_twin_well(), 0.8, 1.0, amplitude_param="F", ntst=10, ncol=4,
                           compile=False, settings=SETTINGS)


def test_stable_well_start_is_silent():
    with warnings.catch_warnings():
        warnings.filterwarnings("error", message="frequency_response")
        fr = frequency_response(_twin_well(), 0.8, 1.0, amplitude_param="F", x_rest=[1.0, 0.0],
                                ntst=10, ncol=4, compile=False, settings=SETTINGS)
    assert fr.branch is not None
