"""The "projected" gyroscopic form of the Galerkin channel potential (physics §4.2, open point 13)
against a brute-force quadrature of the Galerkin fluid energy, and its relation to the two-sum form."""
import math
from types import SimpleNamespace

import numpy as np

from casfsi.physics.channel_flow import ChannelGyroscopic

A_LEN, B_LEN, H, RHO = 1.2, 0.8, 0.3, 1000.0
WAVES = (("w", 1, 1, None), ("w", 2, 1, None), ("w", 3, 1, None), ("w", 1, 2, None),
         ("w", 2, 2, None))
BASIS = SimpleNamespace(lx=A_LEN, ly=B_LEN, n=len(WAVES), waves=WAVES)


def galerkin_energy(wd, w, U, nx=200, ny=60):
    """E_f = -½ρ ∫∫ Φ(x,y,0)(ẇ + U w,x) dx dy with Φ from the one-bay sine projection (quadrature)."""
    gx, gwx = np.polynomial.legendre.leggauss(nx)
    gy, gwy = np.polynomial.legendre.leggauss(ny)
    x, wx = 0.5 * A_LEN * (gx + 1), 0.5 * A_LEN * gwx
    y, wy = 0.5 * B_LEN * (gy + 1), 0.5 * B_LEN * gwy
    m_phi = max(m for _, m, _, _ in WAVES)
    energy = 0.0
    for n in sorted({n for _, _, n, _ in WAVES}):
        # x-profile of ẇ + U w,x for the y-harmonic n
        s = np.zeros_like(x)
        for k, (_, m, nn, _) in enumerate(WAVES):
            if nn == n:
                am = m * math.pi / A_LEN
                s += wd[k] * np.sin(am * x) + U * w[k] * am * np.cos(am * x)
        phi0 = np.zeros_like(x)
        for r in range(1, m_phi + 1):
            ar = r * math.pi / A_LEN
            k_rn = 2.0 / A_LEN * np.sum(wx * s * np.sin(ar * x))
            mu = math.pi * math.hypot(r / A_LEN, n / B_LEN)
            phi0 -= k_rn / (math.tanh(mu * H) * mu) * np.sin(ar * x)
        yint = np.sum(wy * np.sin(n * math.pi * y / B_LEN) ** 2)
        energy += -0.5 * RHO * np.sum(wx * phi0 * s) * yint
    return energy


def test_projected_cross_term_equals_the_galerkin_energy():
    rng = np.random.default_rng(3)
    wd, w = rng.normal(size=5), rng.normal(size=5)
    U = 1.7
    cross = galerkin_energy(wd, w, U) - galerkin_energy(wd, 0 * w, U) - galerkin_energy(0 * wd, w, U)
    P = ChannelGyroscopic(RHO, H, form="projected").matrix(BASIS)
    # 200-point Gauss in x integrates the trig products (wave numbers ≤ 6π/a) to rounding
    np.testing.assert_allclose(U * wd @ P @ w, cross, rtol=1e-11)


def test_projected_antisymmetric_part_is_the_two_sum_form():
    P = ChannelGyroscopic(RHO, H, form="projected").matrix(BASIS)
    A = ChannelGyroscopic(RHO, H, form="two-sum").matrix(BASIS)
    np.testing.assert_allclose(0.5 * (P - P.T), A, rtol=1e-13, atol=1e-12 * np.abs(A).max())
    # the symmetric part is not zero (it acts through U-dot only)
    assert np.abs(0.5 * (P + P.T)).max() > 1e-3 * np.abs(A).max()


def test_projected_equals_two_sum_for_the_exact_potential():
    P = ChannelGyroscopic(RHO, H, form="projected", potential="exact").matrix(BASIS)
    A = ChannelGyroscopic(RHO, H, form="two-sum", potential="exact").matrix(BASIS)
    np.testing.assert_array_equal(P, A)


def test_projected_form_changes_the_equations_only_through_U_dot():
    """Steady flow: same right-hand side. Pulsating flow: the accelerations differ by
    M⁻¹(−U̇ S q), S the symmetric part of P (Lagrange of E_g = U q̇ᵀPq gives U̇Pq + U(P−Pᵀ)q̇)."""
    from casfsi import System, load_case
    from casfsi.physics.channel_flow import g_factor

    base = load_case("plate-pulsatile")
    two = System.from_case(base, compile=False)
    proj = System.from_case(base.with_overrides({"fluid.gyroscopic_form": "projected"}),
                            compile=False)
    rng = np.random.default_rng(5)
    x = 1e-4 * rng.normal(size=two.n_states)
    steady = two.params({"flow.U": 3.0, "flow.ratio": 0.0, "flow.Omega": 10.0})
    pulsed = two.params({"flow.U": 3.0, "flow.ratio": 0.3, "flow.Omega": 10.0})
    np.testing.assert_allclose(proj.f(0.4, x, steady), two.f(0.4, x, steady), rtol=1e-12,
                               atol=1e-12 * np.abs(two.f(0.4, x, steady)).max())
    # closed form of the difference at t = 0, where U̇ = Ū χ Ω
    st, fl = base.structure, base.fluid
    labels = list(two.labels)
    nq = two.n_states // 2
    w_idx = [k for k in range(nq) if labels[k].startswith("w")]
    waves = tuple(("w",) + tuple(int(v) for v in labels[k][1:].split(",")) + (None,)
                  for k in w_idx)
    small = SimpleNamespace(lx=st.a, ly=st.b, n=len(waves), waves=waves)
    P = ChannelGyroscopic(fl.rho, fl.H, form="projected").matrix(small)
    S = 0.5 * (P + P.T)
    mass = np.array([st.a * st.b / 4 * (base.material.rho * st.h
                                        + fl.rho * g_factor(m, n, st.a, st.b, fl.H))
                     for _, m, n, _ in waves])
    U_dot = 3.0 * 0.3 * 10.0
    expected = -U_dot * (S @ x[w_idx]) / mass
    got = (proj.f(0.0, x, pulsed) - two.f(0.0, x, pulsed))[[nq + k for k in w_idx]]
    # the difference is a small part of f: cancellation ~1e-16·|f| ≈ 1e-10 of it; assert 1e-6
    np.testing.assert_allclose(got, expected, rtol=1e-6, atol=1e-9 * np.abs(expected).max())
    assert np.abs(expected).max() > 0
