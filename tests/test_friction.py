"""Darcy friction-factor rules of docs/physics.md §6."""
import warnings

import casadi as ca
import numpy as np
import pytest
from scipy.optimize import brentq

from casfsi.physics import friction as fr

# Published inputs (docs/physics.md §6): isotropic graft R = 15.75 mm, nu = 3.6e-6 m²/s
R, NU, U_MEAN, U_PEAK = 0.01575, 3.6e-6, 0.07387, 0.61


def test_reynolds_numbers_of_the_reference():
    # docs/physics.md §6: Re ≈ 646 at the mean, ≈ 5338 at the peak (published to the unit)
    assert fr.reynolds(U_MEAN, R, NU) == pytest.approx(646, abs=0.5)
    assert fr.reynolds(U_PEAK, R, NU) == pytest.approx(5338, abs=0.5)
    assert fr.reynolds(-U_PEAK, R, NU) == fr.reynolds(U_PEAK, R, NU)


@pytest.mark.parametrize("rule, published", [("laminar", 0.099), ("blasius", 0.037),
                                             ("mean-peak-average", 0.068)])
def test_published_friction_factors(rule, published):
    U = U_PEAK if rule == "blasius" else U_MEAN
    with warnings.catch_warnings():
        warnings.simplefilter("error")            # all three are inside their ranges
        f = fr.friction_factor(rule, U, U_PEAK, R, NU)
    # published to three decimals: |error| <= 0.0005
    assert f == pytest.approx(published, abs=5e-4)


def _colebrook_brentq(Re, eps_r):
    g = lambda f: 1 / np.sqrt(f) + 2 * np.log10(eps_r / 3.7 + 2.51 / (Re * np.sqrt(f)))
    return brentq(g, 1e-4, 1.0, xtol=1e-15, rtol=1e-14)


@pytest.mark.parametrize("Re", [5e3, 1e5, 1e7])
@pytest.mark.parametrize("eps_r", [0.0, 1e-4, 1e-2])
def test_colebrook_fixed_point_matches_root_of_implicit_equation(Re, eps_r):
    # 12 contractions with factor ≈ 0.87/x ≤ 0.15 from Blasius: error ≲ 1e-10 relative; assert 1e-8
    assert fr.colebrook(Re, eps_r) == pytest.approx(_colebrook_brentq(Re, eps_r), rel=1e-8)


def test_colebrook_casadi_expression_value_and_derivative():
    Re, eps = ca.SX.sym("Re"), ca.SX.sym("eps")
    f = fr.colebrook(Re, eps)
    F = ca.Function("f", [Re, eps], [f, ca.jacobian(f, Re)])
    val, dval = F(1e5, 1e-4)
    assert float(val) == pytest.approx(_colebrook_brentq(1e5, 1e-4), rel=1e-8)
    # implicit-function derivative vs central difference of the brentq root, step 1 in Re = 1e5:
    # truncation ~ (1/Re)^2 relative, root tolerance 1e-14 / 2 -> error ~1e-9 relative; assert 1e-6
    fd = (_colebrook_brentq(1e5 + 1.0, 1e-4) - _colebrook_brentq(1e5 - 1.0, 1e-4)) / 2.0
    assert float(dval) == pytest.approx(fd, rel=1e-6)


def test_smooth_colebrook_matches_dacron_roughness_limit():
    # physics.md §6: Dacron delta = 2.1e-9 m is hydraulically smooth (eps_r < 1e-6): f within 0.1 %
    Re = 2e4
    assert fr.colebrook(Re, 2.1e-9 / 0.03) == pytest.approx(fr.colebrook(Re, 0.0), rel=1e-3)


def test_warnings_outside_range_and_bad_rules():
    with pytest.warns(fr.FrictionWarning, match="laminar"):
        fr.friction_factor("laminar", U_PEAK, U_PEAK, R, NU)     # Re 5338 > 2300
    with pytest.warns(fr.FrictionWarning, match="blasius"):
        fr.friction_factor("blasius", U_MEAN, U_PEAK, R, NU)     # Re 646 < 4000
    with pytest.raises(ValueError, match="one of"):
        fr.friction_factor("moody", U_MEAN, U_PEAK, R, NU)
    with pytest.raises(ValueError, match="nonzero"):
        fr.friction_factor("laminar", 0.0, U_PEAK, R, NU)


@pytest.mark.parametrize("rule", fr.RULES)
def test_symbolic_rules_equal_the_numeric_ones(rule):
    U, Up = ca.SX.sym("U"), ca.SX.sym("Up")
    F = ca.Function("f", [U, Up], [fr.friction_factor_expr(rule, U, Up, R, NU, 2e-6)])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", fr.FrictionWarning)
        for u in (0.07387, 0.3, 1.5):
            ref = fr.friction_factor(rule, u, 2 * u, R, NU, 2e-6)
            # same formulas evaluated by CasADi instead of numpy: round-off only
            assert float(F(u, 2 * u)) == pytest.approx(ref, rel=1e-12)
