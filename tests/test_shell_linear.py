"""Linear in-vacuo vibration of one (m, n) triple (u, v, w) vs a hand-written closed form.

Simply supported shell, u = A cos λx cos nθ, v = B sin λx sin nθ, w = C sin λx cos nθ.
By hand (Novozhilov/Love linear strains of docs/physics.md §1.1–1.2):
  ε_x = −λA sc,  ε_θ = (nB + C)/R sc,  γ_xθ = (λB − nA/R) cs,
  k_x = λ²C sc,  k_θ = (nB + n²C)/R² sc,  k_xθ = 2λ(B + nC)/R cs,
with sc = sin λx cos nθ, cs = cos λx sin nθ; ∫∫ sc² = ∫∫ cs² = πL/2 (n ≥ 1), so
  K = (πLR/2) [h Eᵀ Q E + (h³/(12R)) (Eᵀ Q K + Kᵀ Q E) + (h³/12) Kᵀ Q K],  M = ρh(πLR/2) I,
E, K the 3×3 maps (A, B, C) -> (ε_x, ε_θ, γ) and (k_x, k_θ, k_xθ). Written out below.
"""
import casadi as ca
import numpy as np
import pytest
import scipy.linalg as sl
from collections import namedtuple

from casfsi.model.basis import shell_basis
from casfsi.model.energy import integrate
from casfsi.physics import shell
from casfsi.physics.material import isotropic_Q, orthotropic_Q

C = namedtuple("C", "field m n family")
L, R, h, rho = 0.126, 0.01575, 0.361e-3, 1350.0


def hand_K_M(m, n, Q, coupling=True):
    lam = m * np.pi / L
    Q11, Q12, Q22, Q66 = Q
    Qm = np.array([[Q11, Q12, 0], [Q12, Q22, 0], [0, 0, Q66]])
    E = np.array([[-lam, 0, 0], [0, n / R, 1 / R], [-n / R, lam, 0]])
    K = np.array([[0, 0, lam**2], [0, n / R**2, n**2 / R**2], [0, 2 * lam / R, 2 * n * lam / R]])
    c = np.pi * L * R / 2
    cpl = h**3 / (12 * R) if coupling else 0.0
    Kmat = c * (h * E.T @ Qm @ E + cpl * (E.T @ Qm @ K + K.T @ Qm @ E) + h**3 / 12 * K.T @ Qm @ K)
    return Kmat, rho * h * c * np.eye(3)


def engine_K_M(m, n, Q, coupling=True):
    coords = [C("u", m, n, "c"), C("v", m, n, "c"), C("w", m, n, "c")]
    basis = shell_basis(L, coords)
    z = ca.SX.sym("z", 6)
    V = integrate(shell.ShellStrainEnergy(R, h, Q, coupling), basis, {}).expr(z)
    T = integrate(shell.ShellKineticEnergy(R, h, rho), basis, {}).expr(z)
    H = ca.Function("H", [z], [ca.hessian(V, z)[0], ca.hessian(T, z)[0]])(np.zeros(6))
    return np.array(H[0].full())[:3, :3], np.array(H[1].full())[3:, 3:]


@pytest.mark.parametrize("m,n", [(1, 2), (3, 4), (2, 1), (5, 3)])
@pytest.mark.parametrize("law", ["isotropic", "orthotropic"])
def test_single_triple_frequencies_match_hand_closed_form(m, n, law):
    Q = isotropic_Q(10.0e6, 0.27) if law == "isotropic" else orthotropic_Q(0.53e6, 7.15e6, 0.3,
                                                                             0.9e6)
    Kh, Mh = hand_K_M(m, n, Q)
    Ke, Me = engine_K_M(m, n, Q)
    wh = np.sqrt(sl.eigh(Kh, Mh, eigvals_only=True))
    we = np.sqrt(sl.eigh(Ke, Me, eigvals_only=True))
    # exact integrals both ways; the eigenvalues spread over ~4 decades (bending vs
    # membrane), conditioning leaves ~1e-13 relative
    np.testing.assert_allclose(we, wh, rtol=1e-10)
    np.testing.assert_allclose(Me, Mh, rtol=1e-13)


def test_thickness_coupling_switch_changes_only_the_coupling():
    Q = isotropic_Q(10.0e6, 0.27)
    Kh_off, _ = hand_K_M(1, 2, Q, coupling=False)
    Ke_off, _ = engine_K_M(1, 2, Q, coupling=False)
    np.testing.assert_allclose(Ke_off, Kh_off, rtol=1e-11, atol=1e-12 * np.max(np.abs(Kh_off)))
    Kh_on, _ = hand_K_M(1, 2, Q, coupling=True)
    assert np.max(np.abs(Kh_on - Kh_off)) > 1e-8 * np.max(np.abs(Kh_on))   # the switch acts


def test_axisymmetric_u_w_pair():
    """n = 0: u = A cos λx, w = C sin λx; ∫∫ sin² = πL (c_0 = 2π). Hand 2×2 closed form."""
    m = 3
    Q = orthotropic_Q(0.53e6, 7.15e6, 0.3, 0.9e6)
    Q11, Q12, Q22, _ = Q
    lam = m * np.pi / L
    c = np.pi * L * R      # ½ · 2π · L/2 · R · 2 (Hessian of ½ x K x)
    # ε_x = −λA s, ε_θ = C/R s, k_x = λ² C s, k_θ = 0
    K = c * np.array([
        [h * Q11 * lam**2, -h * Q12 * lam / R - h**3 / (12 * R) * Q11 * lam**3],
        [-h * Q12 * lam / R - h**3 / (12 * R) * Q11 * lam**3,
         h * Q22 / R**2 + h**3 / (6 * R) * Q12 * lam**2 / R + h**3 / 12 * Q11 * lam**4]])
    coords = [C("u", m, 0, None), C("w", m, 0, None)]
    basis = shell_basis(L, coords)
    z = ca.SX.sym("z", 4)
    V = integrate(shell.ShellStrainEnergy(R, h, Q), basis, {}).expr(z)
    He = np.array(ca.Function("H", [z], [ca.hessian(V, z)[0]])(np.zeros(4)).full())[:2, :2]
    np.testing.assert_allclose(He, K, rtol=1e-12)
