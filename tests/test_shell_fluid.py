"""Interior potential flow (physics.md §4.1, §4.3): closed forms vs quadrature of the potential.

The reference builds Φ on the wall from scipy.special.iv / ivp directly (not the scaled
Bessel functions of the implementation) and integrates ½ρ_F Φ (ẇ + U w,x) over one span with
Gauss–Legendre in x and the trapezoid rule in θ.
"""
from collections import namedtuple

import casadi as ca
import numpy as np
import pytest
from scipy.special import iv, ivp

from casfsi.model.basis import shell_basis
from casfsi.model.energy import integrate
from casfsi.physics import shell_fluid as sf

C = namedtuple("C", "field m n family")
L, R, rho = 0.126, 0.01575, 1050.0
COORDS = (C("w", 1, 0, None), C("w", 2, 0, None), C("w", 3, 0, None), C("w", 1, 2, "c"),
          C("w", 2, 2, "c"), C("w", 1, 2, "s"), C("w", 4, 2, "s"), C("u", 1, 0, None),
          C("v", 1, 2, "c"))


def _Itilde(n, lam):
    return iv(n, lam * R) / ivp(n, lam * R)


def _theta(c, th):
    if c.n == 0:
        return np.ones_like(th)
    return np.cos(c.n * th) if c.family == "c" else np.sin(c.n * th)


def _grid(nx=48, nth=32):
    xs, wx = np.polynomial.legendre.leggauss(nx)
    xs, wx = 0.5 * L * (xs + 1), 0.5 * L * wx
    th = 2 * np.pi * np.arange(nth) / nth
    X, TH = np.meshgrid(xs, th, indexing="ij")
    return X, TH, np.outer(wx, np.full(nth, 2 * np.pi / nth))


def _wall_fields(q, qd, qdd, U, X, TH):
    """Φ, Φ_t, Φ_x on r = R and ẇ, w,x (docs/physics.md §4.1 potential), numpy."""
    Phi = np.zeros_like(X)
    Phi_t = np.zeros_like(X)
    Phi_x = np.zeros_like(X)
    wd = np.zeros_like(X)
    wx = np.zeros_like(X)
    for c, a, ad, add in zip(COORDS, q, qd, qdd):
        if c.field != "w":
            continue
        lam = c.m * np.pi / L
        I = _Itilde(c.n, lam)
        T = _theta(c, TH)
        s, co = np.sin(lam * X), np.cos(lam * X)
        Phi += I / lam * T * (ad * s + U * a * lam * co)
        Phi_t += I / lam * T * (add * s + U * ad * lam * co)
        Phi_x += I / lam * T * (ad * lam * co - U * a * lam**2 * s)
        wd += ad * s * T
        wx += a * lam * co * T
    return Phi, Phi_t, Phi_x, wd, wx


def test_bessel_ratio_matches_iv_ivp():
    for n in (0, 1, 2, 4):
        for lam in (np.pi / L, 11 * np.pi / L, 372 * np.pi / 0.14):
            for r in (0.3 * R, R):
                ref = iv(n, lam * r) / ivp(n, lam * R)
                # iv/ivp are accurate to ~1e-15 relative in this range
                assert sf.bessel_ratio(n, lam, R, r) == pytest.approx(ref, rel=1e-12)


def test_added_mass_closed_form():
    MF = sf.added_mass(COORDS, rho, L, R)
    for k, c in enumerate(COORDS):
        if c.field != "w":
            assert MF[k, k] == 0.0
            continue
        lam = c.m * np.pi / L
        cn = 2 * np.pi if c.n == 0 else np.pi
        assert MF[k, k] == pytest.approx(0.5 * rho * L * R * cn * _Itilde(c.n, lam) / lam,
                                         rel=1e-12)
    assert np.count_nonzero(MF - np.diag(np.diag(MF))) == 0


def test_energies_vs_quadrature_of_the_potential():
    rng = np.random.default_rng(3)
    q, qd = rng.normal(size=len(COORDS)) * 1e-4, rng.normal(size=len(COORDS)) * 1e-2
    U = 0.37
    X, TH, W = _grid()
    Phi, _, _, wd, wx = _wall_fields(q, qd, np.zeros_like(q), U, X, TH)
    ref = 0.5 * rho * R * np.sum(W * Phi * (wd + U * wx))
    T, G, V = (float(v) for v in sf.fluid_energies(COORDS, ca.DM(q), ca.DM(qd), U, rho, L, R))
    # exact closed forms vs exact-to-rounding quadrature
    assert T + G - V == pytest.approx(ref, rel=1e-12)
    # the separate parts: U = 0 gives T_F; qd = 0 gives -V_F
    Phi0, _, _, wd0, wx0 = _wall_fields(q, qd, np.zeros_like(q), 0.0, X, TH)
    assert T == pytest.approx(0.5 * rho * R * np.sum(W * Phi0 * wd0), rel=1e-12)
    PhiV, _, _, wdV, wxV = _wall_fields(q, np.zeros_like(q), np.zeros_like(q), U, X, TH)
    assert -V == pytest.approx(0.5 * rho * R * np.sum(W * PhiV * U * wxV), rel=1e-12)
    assert V < 0.0   # V_F <= 0: flow destabilizes


def test_gyroscopic_matrix_structure():
    A = sf.gyroscopic_matrix(COORDS, rho, L, R)
    assert np.max(np.abs(A + A.T)) <= 1e-15 * np.max(np.abs(A))   # antisymmetric
    for k, a in enumerate(COORDS):
        for l, b in enumerate(COORDS):
            coupled = (a.field == b.field == "w" and a.n == b.n
                       and (a.n == 0 or a.family == b.family) and (a.m + b.m) % 2 == 1)
            assert (A[k, l] != 0.0) == coupled


def test_linearized_bernoulli_pressure_reproduces_the_equations():
    """Generalized force ∫ p φ_j dA with p = -ρ(Φ_t + U Φ_x) on the wall equals
    -[M_F q̈ + U(A1 - A1ᵀ) q̇ + U² K1 q] in its q̈, q and antisymmetric q̇ parts (§4.3)."""
    U = 0.5
    X, TH, W = _grid()
    N = len(COORDS)
    MF = sf.added_mass(COORDS, rho, L, R)
    K1 = sf.flow_stiffness(COORDS, rho, L, R)
    A1 = sf.gyroscopic_matrix(COORDS, rho, L, R)

    def force(q, qd, qdd):
        _, Pt, Px, _, _ = _wall_fields(q, qd, qdd, U, X, TH)
        p = -rho * (Pt + U * Px)
        out = np.zeros(N)
        for j, c in enumerate(COORDS):
            if c.field == "w":
                phi = np.sin(c.m * np.pi * X / L) * _theta(c, TH)
                out[j] = R * np.sum(W * p * phi)
        return out

    I = np.eye(N)
    Gq = np.column_stack([force(I[k], 0 * I[k], 0 * I[k]) for k in range(N)])
    Gd = np.column_stack([force(0 * I[k], I[k], 0 * I[k]) for k in range(N)])
    Gdd = np.column_stack([force(0 * I[k], 0 * I[k], I[k]) for k in range(N)])
    scale = np.max(np.abs(MF))
    assert np.max(np.abs(Gdd + MF)) < 1e-12 * scale
    assert np.max(np.abs(Gq + U**2 * K1)) < 1e-12 * U**2 * np.max(np.abs(K1))
    anti = 0.5 * (Gd - Gd.T)
    assert np.max(np.abs(anti + U * (A1 - A1.T))) < 1e-12 * U * np.max(np.abs(A1))


def test_density_route_equals_closed_forms():
    """InteriorPotentialFlow (ψ-weighted density, exact integration) = closed forms."""
    basis = shell_basis(L, COORDS)
    term = sf.InteriorPotentialFlow(R, L, rho)
    basis = basis.with_weighted_field("psi", "w", term.weights(COORDS))
    Us = ca.SX.sym("U")
    poly = integrate(term, basis, {"U": Us})
    z = ca.SX.sym("z", 2 * len(COORDS))
    f = ca.Function("f", [z, Us], [poly.expr(z)])
    rng = np.random.default_rng(5)
    q, qd = rng.normal(size=len(COORDS)) * 1e-4, rng.normal(size=len(COORDS)) * 1e-2
    for U in (0.0, 0.2, -0.6):
        T, G, V = (float(v) for v in sf.fluid_energies(COORDS, ca.DM(q), ca.DM(qd), U, rho, L, R))
        assert float(f(np.r_[q, qd], U)) == pytest.approx(T + G - V, rel=1e-12)


def test_modal_terms_carry_symbolic_U():
    """The modal terms keep U(t) symbolic: E_G ∝ U, V_F ∝ U² (so AD gives the U̇ terms)."""
    basis = shell_basis(L, COORDS)
    Ut = ca.SX.sym("U")
    args = (COORDS, R, L, rho)
    z = ca.SX.sym("z", 2 * len(COORDS))
    G = integrate(sf.FluidGyroscopic(*args), basis, {"U": Ut}).expr(z)
    V = integrate(sf.FluidFlowStiffness(*args), basis, {"U": Ut}).expr(z)
    rng = np.random.default_rng(6)
    zv = rng.normal(size=2 * len(COORDS)) * 1e-3
    fG, fV = ca.Function("g", [z, Ut], [G]), ca.Function("v", [z, Ut], [V])
    assert float(fG(zv, 2.0)) == pytest.approx(2 * float(fG(zv, 1.0)), rel=1e-14)
    assert float(fV(zv, 2.0)) == pytest.approx(4 * float(fV(zv, 1.0)), rel=1e-14)
    q, qd = zv[:len(COORDS)], zv[len(COORDS):]
    _, Gc, Vc = (float(v) for v in sf.fluid_energies(COORDS, ca.DM(q), ca.DM(qd), 1.0, rho, L, R))
    assert float(fG(zv, 1.0)) == pytest.approx(Gc, rel=1e-13)
    assert float(fV(zv, 1.0)) == pytest.approx(Vc, rel=1e-13)


def test_gyroscopic_energy_does_no_work_on_nonlinear_trajectories():
    """Constant U, no damping or loads: T + V (shell + fluid) is conserved (physics.md §4.3)."""
    from scipy.integrate import solve_ivp
    from casfsi.model.energy import Role
    from casfsi.model.lagrange import build_model, equations
    from casfsi.physics import shell
    from casfsi.physics.material import isotropic_Q
    coords = (C("u", 1, 0, None), C("w", 1, 0, None), C("w", 2, 0, None), C("w", 1, 2, "c"),
              C("w", 2, 2, "c"), C("v", 1, 2, "c"))
    h = 0.361e-3
    terms = [shell.ShellStrainEnergy(R, h, isotropic_Q(10e6, 0.27)),
             shell.ShellKineticEnergy(R, h, 1350.0),
             *(cls(coords, R, L, rho) for cls in (sf.FluidKinetic, sf.FluidGyroscopic,
                                                   sf.FluidFlowStiffness))]
    model = build_model(shell_basis(L, coords), terms, ("flow.U",), [3.0], coords=coords)
    eqs = equations(model, lambda t, P: {"U": P["flow.U"]})
    N = len(coords)
    rhs = ca.Function("f", [eqs.t, ca.vertcat(eqs.q, eqs.qd), eqs.p],
                      [ca.vertcat(eqs.qd, eqs.qdd)])
    E = model.energies(eqs.q, eqs.qd, eqs.p, {"U": eqs.p[0]})
    H = E[Role.KINETIC] + E[Role.POTENTIAL]
    Hf = ca.Function("H", [ca.vertcat(eqs.q, eqs.qd), eqs.p], [H])
    x0 = np.r_[np.array([0.0, 4e-4, 2e-4, 3e-4, -2e-4, 1e-4]), np.zeros(N)]
    A = sf.gyroscopic_matrix(coords, rho, L, R)
    assert A[1, 2] != 0.0          # w1,0 - w2,0 gyroscopic coupling is present
    sol = solve_ivp(lambda t, x: np.array(rhs(t, x, 3.0)).ravel(), (0, 0.02), x0,
                    method="DOP853", rtol=1e-12, atol=1e-16, dense_output=False)
    H0 = float(Hf(x0, 3.0))
    drift = max(abs(float(Hf(sol.y[:, k], 3.0)) - H0) for k in range(sol.y.shape[1]))
    # integrator tolerance 1e-12 relative over ~50 oscillations: drift ≪ 1e-8 H0
    assert sol.success and drift < 1e-8 * abs(H0)


def test_time_dependent_U_gives_the_pulsatile_gyroscopic_terms():
    """U(t) symbolic: the Lagrange equations carry −[2A(U)q̇ + A(U̇)q] (docs/physics.md §4.3)."""
    from casfsi.model.lagrange import build_model, equations
    coords = (C("w", 1, 0, None), C("w", 2, 0, None), C("w", 3, 0, None))
    terms = [cls(coords, R, L, rho) for cls in (sf.FluidKinetic, sf.FluidGyroscopic)]
    model = build_model(shell_basis(L, coords), terms, ("flow.U", "flow.Omega"), [0.3, 7.0],
                        coords=coords)

    def signals(t, P):
        U = P["flow.U"] * (1 + 0.4 * ca.sin(P["flow.Omega"] * t))
        return {"U": U}

    eqs = equations(model, signals)
    F = ca.Function("F", [eqs.t, eqs.q, eqs.qd, eqs.p], [eqs.F])
    A1 = sf.gyroscopic_matrix(coords, rho, L, R)
    rng = np.random.default_rng(9)
    for t in (0.0, 0.1, 0.37):
        q, qd = rng.normal(size=3) * 1e-3, rng.normal(size=3) * 1e-2
        U = 0.3 * (1 + 0.4 * np.sin(7.0 * t))
        Ud = 0.3 * 0.4 * 7.0 * np.cos(7.0 * t)
        ref = -(2 * U * A1 @ qd + Ud * A1 @ q)
        got = np.array(F(t, q, qd, [0.3, 7.0])).ravel()
        np.testing.assert_allclose(got, ref, rtol=1e-12, atol=1e-14 * np.max(np.abs(ref)))
