"""Plane-stress laws of docs/physics.md §2 and the Moens–Korteweg speed of §7.1."""
import math

import numpy as np
import pytest

from casfsi.physics import material as mat

DACRON = dict(E_x=0.87e6, E_theta=12.0e6, nu_theta_x=0.3)


def _matrix(Q):
    Q11, Q12, Q22, _ = Q
    return np.array([[Q11, Q12], [Q12, Q22]])


def test_reciprocal_compliance_has_the_engineering_constants():
    # Second method: invert Q and read the compliance S = [[1/E_x, -nu_xt/E_x], [-nu_tx/E_t, 1/E_t]]
    Q = mat.orthotropic_Q(G=3.5e6, law="reciprocal", **DACRON)
    S = np.linalg.inv(_matrix(Q))
    nu_xt = 0.3 * 0.87e6 / 12.0e6
    expected = np.array([[1 / 0.87e6, -nu_xt / 0.87e6], [-0.3 / 12.0e6, 1 / 12.0e6]])
    # 2x2 inverse in double precision: relative error ~1e-15; assert 1e-12
    np.testing.assert_allclose(S, expected, rtol=1e-12)


def test_uniaxial_theta_stress_contracts_x_by_nu_theta_x():
    S = np.linalg.inv(_matrix(mat.orthotropic_Q(G=3.5e6, law="reciprocal", **DACRON)))
    eps = S @ np.array([0.0, 1.0])          # stress along theta only
    assert eps[0] / eps[1] == pytest.approx(-0.3, rel=1e-12)  # round-off only


def test_laws_differ_by_the_common_factor():
    rec = mat.orthotropic_Q(G=3.5e6, law="reciprocal", **DACRON)
    sym = mat.orthotropic_Q(G=3.5e6, law="symmetric-nu", **DACRON)
    delta = 1.0 - 0.3 * 0.3 * 0.87e6 / 12.0e6
    factor = delta / (1.0 - 0.09)
    for r, s in zip(rec[:3], sym[:3]):
        assert s / r == pytest.approx(factor, rel=1e-13)   # symmetric-nu = reciprocal × factor
    assert rec[3] == sym[3] == 3.5e6
    assert factor == pytest.approx(1.09, abs=0.005)        # physics §2: "≈ 1.09 for Dacron"


@pytest.mark.parametrize("law", mat.LAWS)
def test_orthotropic_laws_and_huber_are_isotropic_for_equal_moduli(law):
    E, nu = 10.0e6, 0.27
    G = mat.huber_G(E, E, nu)
    assert G == pytest.approx(E / (2 * (1 + nu)), rel=1e-14)
    np.testing.assert_allclose(mat.orthotropic_Q(E, E, nu, G, law), mat.isotropic_Q(E, nu),
                               rtol=1e-14)


def test_isotropic_Q_closed_form_and_plate_bending_stiffness():
    # D = Q11 h^3/12 = E h^3 / (12 (1 - nu^2)) for the steel plate of the plate case, N·m
    Q11, Q12, Q22, Q66 = mat.isotropic_Q(206e9, 0.3)
    D = Q11 * 0.002 ** 3 / 12.0
    assert D == pytest.approx(206e9 * 0.002 ** 3 / (12 * 0.91), rel=1e-14)
    assert Q12 == pytest.approx(0.3 * Q11, rel=1e-14)
    assert Q66 == pytest.approx((Q11 - Q12) / 2, rel=1e-14)  # isotropy: Q66 = (Q11 − Q12)/2


def test_positive_definiteness_is_checked():
    mat.check_positive_definite(mat.orthotropic_Q(G=3.5e6, law="reciprocal", **DACRON))
    # nu_xt = 0.3 taken as nu_tx: nu_tx = 0.3 * 12/0.87 = 4.14 -> Delta < 0 (docs/physics.md §2)
    bad = mat.orthotropic_Q(0.87e6, 12.0e6, 0.3 * 12.0 / 0.87, 3.5e6, "reciprocal")
    with pytest.raises(ValueError, match="positive definite"):
        mat.check_positive_definite(bad)
    with pytest.raises(ValueError, match="law"):
        mat.orthotropic_Q(G=1.0, law="cubic", **DACRON)


def test_moens_korteweg_dacron_value():
    # sqrt(12e6 * 0.361e-3 / (2 * 1050 * 0.015)) by hand = sqrt(137.5238) = 11.7271;
    # the case file states "11.7 m/s"
    c0 = mat.moens_korteweg(12.0e6, 0.361e-3, 1050.0, 0.015)
    assert c0 == pytest.approx(math.sqrt(4332.0 / 31.5), rel=1e-14)
    assert round(c0, 1) == 11.7
