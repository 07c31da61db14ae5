"""Energy engine vs an independent brute-force 2-D Gauss quadrature (numpy, written here).

The brute force evaluates the modal fields and the von Kármán / channel densities on a tensor
Gauss-Legendre grid, with no code shared with casfsi.model (only the coordinate list).
"""
import math

import casadi as ca
import numpy as np
import pytest

from casfsi.model.basis import plate_basis
from casfsi.model.energy import Role, integrate, monomial_coefficients
from casfsi.model.lagrange import build_model
from casfsi.physics.plate import PlateKineticEnergy, VonKarmanStrainEnergy
from casfsi.physics.plate_loads import PressureGradientWork, UniformPressureWork

A, B, H = 1.0, 0.8, 0.002
E, NU, RHO = 206e9, 0.3, 7850.0
W = [("w", m, n) for m in (1, 2, 3) for n in (1, 2, 3)]
U = [("u", m, n) for m in (2, 4) for n in (1, 2, 3, 4)] + [("u", 6, 1), ("u", 8, 1)]
V = [("v", 1, n) for n in (2, 4, 6, 8)] + [("v", m, n) for m in (2, 3, 4) for n in (2, 4)]
COORDS = W + U + V
IMP = [(1, 1, 0.3 * H), (2, 1, -0.2 * H)]


def gauss(n, length):
    x, w = np.polynomial.legendre.leggauss(n)
    return 0.5 * length * (x + 1.0), 0.5 * length * w


def brute_fields(q, qd, coords, imp, nx=90, ny=90):
    """Fields on a Gauss grid: dict name -> 2-D array, plus the weights (independent code)."""
    x, wx = gauss(nx, A)
    y, wy = gauss(ny, B)
    X, Y = np.meshgrid(x, y, indexing="ij")
    f = {k: np.zeros_like(X) for k in ("u_x", "u_y", "v_x", "v_y", "w", "w_x", "w_y", "w_xx",
                                       "w_xy", "w_yy", "u_dot", "v_dot", "w_dot", "w0_x", "w0_y")}
    for (fld, m, n), a, ad in list(zip(coords, q, qd)) + [(("w0", m, n), amp, 0.0) for m, n, amp in imp]:
        km, kn = m * math.pi / A, n * math.pi / B
        s, c = np.sin(km * X), np.cos(km * X)
        sy, cy = np.sin(kn * Y), np.cos(kn * Y)
        if fld in ("u", "v"):
            f[fld + "_x"] += a * km * c * sy
            f[fld + "_y"] += a * kn * s * cy
            f[fld + "_dot"] += ad * s * sy
        elif fld == "w":
            f["w"] += a * s * sy
            f["w_x"] += a * km * c * sy
            f["w_y"] += a * kn * s * cy
            f["w_xx"] += -a * km ** 2 * s * sy
            f["w_yy"] += -a * kn ** 2 * s * sy
            f["w_xy"] += a * km * kn * c * cy
            f["w_dot"] += ad * s * sy
        else:
            f["w0_x"] += a * km * c * sy
            f["w0_y"] += a * kn * s * cy
    return f, np.outer(wx, wy), X


def brute_strain_energy(f, wts):
    ex = f["u_x"] + 0.5 * f["w_x"] ** 2 + f["w_x"] * f["w0_x"]
    ey = f["v_y"] + 0.5 * f["w_y"] ** 2 + f["w_y"] * f["w0_y"]
    g = f["u_y"] + f["v_x"] + f["w_x"] * f["w_y"] + f["w_x"] * f["w0_y"] + f["w0_x"] * f["w_y"]
    C = E * H / (1 - NU ** 2)
    D = E * H ** 3 / (12 * (1 - NU ** 2))
    dens = 0.5 * C * (ex ** 2 + ey ** 2 + 2 * NU * ex * ey + 0.5 * (1 - NU) * g ** 2)
    kx, ky, kxy = -f["w_xx"], -f["w_yy"], -2 * f["w_xy"]
    dens += 0.5 * D * (kx ** 2 + ky ** 2 + 2 * NU * kx * ky + 0.5 * (1 - NU) * kxy ** 2)
    return float(np.sum(dens * wts))


@pytest.fixture(scope="module")
def basis():
    return plate_basis(A, B, COORDS, IMP)


def _value(poly, q, qd, coefs=None):
    return poly.evaluate(np.concatenate([q, qd]), coefs)


def test_strain_energy_matches_brute_force(basis):
    poly = integrate(VonKarmanStrainEnergy(E, NU, H), basis, {})
    rng = np.random.default_rng(1)
    for _ in range(3):
        q = rng.normal(size=len(COORDS)) * H
        qd = np.zeros(len(COORDS))
        f, wts, _ = brute_fields(q, qd, COORDS, IMP)
        ref = brute_strain_energy(f, wts)
        # 90-point Gauss rule on integrands of frequency <= 16 pi: error ~1e-15 relative;
        # exact integration: rounding only. Assert 1e-10 (acceptance).
        assert _value(poly, q, qd) == pytest.approx(ref, rel=1e-10)


def test_refining_the_brute_force_changes_nothing(basis):
    """The reference itself is converged: 60 vs 90 points agree far below 1e-10."""
    rng = np.random.default_rng(2)
    q, qd = rng.normal(size=len(COORDS)) * H, np.zeros(len(COORDS))
    a = brute_strain_energy(*brute_fields(q, qd, COORDS, IMP)[:2])
    b = brute_strain_energy(*brute_fields(q, qd, COORDS, IMP, 60, 60)[:2])
    assert a == pytest.approx(b, rel=1e-12)


def test_zero_at_rest_with_imperfection(basis):
    """Stress-free imperfection (docs/physics.md §1.8): energy and gradient vanish at q = 0."""
    poly = integrate(VonKarmanStrainEnergy(E, NU, H), basis, {})
    assert all(len(m) >= 2 for g in poly.groups for m, v in g.table.items() if v != 0.0)


def test_kinetic_energy_matches_brute_force(basis):
    poly = integrate(PlateKineticEnergy(RHO, H), basis, {})
    rng = np.random.default_rng(3)
    qd = rng.normal(size=len(COORDS))
    f, wts, _ = brute_fields(np.zeros(len(COORDS)), qd, COORDS, IMP)
    ref = 0.5 * RHO * H * float(np.sum((f["u_dot"] ** 2 + f["v_dot"] ** 2 + f["w_dot"] ** 2) * wts))
    assert _value(poly, np.zeros(len(COORDS)), qd) == pytest.approx(ref, rel=1e-12)


def test_loads_match_brute_force_and_closed_forms(basis):
    """W_I, W_II (docs/physics.md §5.1) with symbolic p_s, U̇: quadrature and the closed forms."""
    ps, ud = ca.SX.sym("ps"), ca.SX.sym("ud")
    P = {"p_s": ps, "U_dot": ud}
    rho_f = 1000.0
    w1 = integrate(UniformPressureWork(), basis, P)
    w2 = integrate(PressureGradientWork(rho_f, 0.0), basis, P)
    rng = np.random.default_rng(4)
    q = rng.normal(size=len(COORDS)) * H
    f, wts, X = brute_fields(q, np.zeros(len(COORDS)), COORDS, IMP)
    ref1 = -float(np.sum(f["w"] * wts))            # per unit p_s
    ref2 = rho_f * float(np.sum(X * f["w"] * wts))  # per unit U̇
    z = np.concatenate([q, np.zeros(len(COORDS))])
    zs = ca.SX.sym("z", z.size)
    fn = ca.Function("w", [zs, ps, ud], [w1.expr(zs), w2.expr(zs)])
    v1, _ = fn(z, 1.0, 0.0)
    _, v2 = fn(z, 0.0, 1.0)
    # Gauss rule converged to rounding; exact integrals: assert 1e-12
    assert float(v1) == pytest.approx(ref1, rel=1e-12)
    assert float(v2) == pytest.approx(ref2, rel=1e-12)
    cf1 = -(4 * A * B / math.pi ** 2) * sum(a / (m * n) for (fld, m, n), a in zip(COORDS, q)
                                           if fld == "w" and m % 2 and n % 2)
    cf2 = -(2 * A * A * B * rho_f / math.pi ** 2) * sum(
        (-1.0) ** m * a / (m * n) for (fld, m, n), a in zip(COORDS, q) if fld == "w" and n % 2)
    assert float(v1) == pytest.approx(cf1, rel=1e-12)
    assert float(v2) == pytest.approx(cf2, rel=1e-12)


def test_monomial_extraction_is_exact():
    a, b, c = ca.SX.sym("a"), ca.SX.sym("b"), ca.SX.sym("c")
    k = ca.SX.sym("k")
    expr = 3 * a ** 2 * b ** 2 - k * a * c + 0.5 * c ** 4 + 2.0
    co = monomial_coefficients(expr, [a, b, c])
    assert float(co[()]) == 2.0 and float(co[(0, 0, 1, 1)]) == 3.0
    assert float(co[(2, 2, 2, 2)]) == 0.5
    assert str(co[(0, 2)]) == "(-k)"
    with pytest.raises(ValueError, match="not a polynomial"):
        monomial_coefficients(ca.sin(a), [a], max_degree=6)


# ----------------------------------------------------------------------------- channel flow
RHO_F, HC = 1000.0, 0.5
WC = [("w", m, n) for m in (1, 2, 3, 4) for n in (1, 2)]


def _g(m, n):
    mu = math.pi * math.sqrt((m / A) ** 2 + (n / B) ** 2)
    return math.cosh(mu * HC) / (mu * math.sinh(mu * HC))   # h_mn(0) of docs/physics.md §4.2


def brute_fluid_energy(q, qd, U, potential, nx=80, ny=60):
    """E_f = −½ ρ_f ∫ Φ|_{z=0} (ẇ + U w,x) dA with Φ built here from physics.md §4.2 (Gauss)."""
    x, wx = gauss(nx, A)
    y, wy = gauss(ny, B)
    X, Y = np.meshgrid(x, y, indexing="ij")
    wts = np.outer(wx, wy)
    wdot = sum(a * np.sin(m * math.pi * X / A) * np.sin(n * math.pi * Y / B)
               for (_, m, n), a in zip(WC, qd))
    w_x = sum(a * m * math.pi / A * np.cos(m * math.pi * X / A) * np.sin(n * math.pi * Y / B)
              for (_, m, n), a in zip(WC, q))
    phi = np.zeros_like(X)
    if potential == "exact":
        for (_, m, n), a, ad in zip(WC, q, qd):
            al = m * math.pi / A
            phi -= _g(m, n) * (ad * np.sin(al * X) + U * al * a * np.cos(al * X)) \
                * np.sin(n * math.pi * Y / B)
    else:
        m_phi = max(m for _, m, _ in WC)
        for n in sorted({n for _, _, n in WC}):
            for r in range(1, m_phi + 1):
                k = sum(ad for (_, m, nn), ad in zip(WC, qd) if nn == n and m == r)
                for (_, p, nn), a in zip(WC, q):
                    if nn == n and p != r:
                        beta = r * (1 - (-1) ** (p + r)) / (math.pi * (r * r - p * p))
                        k += 2 * U * p * math.pi / A * beta * a
                phi -= k * _g(r, n) * np.sin(r * math.pi * X / A) * np.sin(n * math.pi * Y / B)
    return -0.5 * RHO_F * float(np.sum(phi * (wdot + U * w_x) * wts))


@pytest.mark.parametrize("potential", ["exact", "galerkin"])
def test_channel_flow_energies_vs_brute_force(potential):
    """T_f, V_f(U) and E_g of the modal closed forms vs the potential integrated here:
    T_f = E_f(U=0); −V_f = U² part; E_g = antisymmetric part of the U part (physics.md §4.2)."""
    from casfsi.physics.channel_flow import (ChannelAddedMass, ChannelFlowStiffness,
                                             ChannelGyroscopic)
    basis = plate_basis(A, B, WC)
    N = len(WC)
    Us = ca.SX.sym("U")
    P = {"U": Us}
    polys = [integrate(t, basis, P) for t in (ChannelAddedMass(RHO_F, HC),
                                              ChannelFlowStiffness(RHO_F, HC, potential),
                                              ChannelGyroscopic(RHO_F, HC))]
    zs = ca.SX.sym("z", 2 * N)
    fn = ca.Function("e", [zs, Us], [p.expr(zs) for p in polys])
    rng = np.random.default_rng(11)
    q, qd = rng.normal(size=N), rng.normal(size=N)
    z = np.concatenate([q, qd])
    T, Vf, Eg = (float(v) for v in fn(z, 1.0))
    e0 = brute_fluid_energy(q, qd, 0.0, potential)
    ep, em = brute_fluid_energy(q, qd, 1.0, potential), brute_fluid_energy(q, qd, -1.0, potential)
    e_zero_qd = brute_fluid_energy(q, 0 * qd, 1.0, potential)
    # Gauss 80 x 60 on trigonometric integrands of frequency <= 8π: converged to rounding
    assert T == pytest.approx(e0, rel=1e-12)
    assert -Vf == pytest.approx(e_zero_qd, rel=1e-12)
    # U-linear part q̇ᵀ B q: its antisymmetric part is the two-sum E_g
    Bb = np.zeros((N, N))
    for i in range(N):
        for j in range(N):
            ei, ej = np.eye(N)[i], np.eye(N)[j]
            # 40 x 24 points still integrate these products (frequency <= 8π) to rounding
            Bb[i, j] = 0.5 * (brute_fluid_energy(ej, ei, 1.0, potential, 40, 24)
                              - brute_fluid_energy(ej, ei, -1.0, potential, 40, 24))
    A1 = 0.5 * (Bb - Bb.T)
    assert Eg == pytest.approx(qd @ A1 @ q, rel=1e-10)
    # and the full U part of the potential energy differs from E_g only by a symmetric part
    assert 0.5 * (ep - em) == pytest.approx(qd @ Bb @ q, rel=1e-10)


def test_auxiliary_coordinates_chain_rule():
    """A field term a(q) X Y with a quadratic in q (the û mechanism): Π, ∇Π, ∇²Π of
    potential_derivatives vs the energy with a(q) substituted, differentiated by AD and FD."""
    from dataclasses import dataclass

    from casfsi.model.basis import Shape
    from casfsi.model.lagrange import build_model, potential_derivatives
    from casfsi.model.quadrature import Profile

    @dataclass(frozen=True)
    class Membrane:
        role = Role.POTENTIAL

        def expr(self, f, p):
            ex = f["u_x"] + 0.5 * f["w_x"] ** 2
            return 1e3 * ex ** 2 + 2.0 * f["w_xx"] ** 2

    coords = [("w", 1, 1), ("w", 2, 1), ("u", 2, 1)]
    basis = plate_basis(1.0, 1.0, coords).with_auxiliary(
        [Shape("u", Profile.polynomial([-1 / 3, 1.0, -0.5]), Profile.trig("s", 1))])

    def aux(q):
        return ca.vertcat(-0.5 * (q[0] ** 2 + 0.3 * q[0] * q[1]))

    model = build_model(basis, [Membrane()], (), (), aux=aux)
    q = ca.SX.sym("q", 3)
    Pi, grad, hess = potential_derivatives(model, q, ca.SX.zeros(0, 1), {})
    V = model.energies(q, ca.SX.zeros(3), ca.SX.zeros(0, 1), {})[Role.POTENTIAL]
    fn = ca.Function("f", [q], [Pi, grad, hess, V, ca.gradient(V, q), ca.hessian(V, q)[0]])
    q0 = np.array([0.03, -0.02, 0.01])
    Pi0, g0, H0, V0, gV, HV = (np.array(v.full()) for v in fn(q0))
    Pi0, V0 = Pi0.item(), V0.item()
    assert float(Pi0) == pytest.approx(float(V0), rel=1e-14)
    np.testing.assert_allclose(g0, gV, rtol=1e-12, atol=1e-14 * np.abs(gV).max())
    np.testing.assert_allclose(H0, HV, rtol=1e-12, atol=1e-12 * np.abs(HV).max())
    # the MX pair-product form (large models) gives the same three quantities
    from casfsi.model.lagrange import potential_derivatives_mx
    qm = ca.MX.sym("q", 3)
    out = potential_derivatives_mx(model, qm, ca.MX.zeros(0, 1), {})
    Pm, gm, Hm = (np.array(v.full()) for v in ca.Function("m", [qm], list(out))(q0))
    assert Pm.item() == pytest.approx(Pi0, rel=1e-13)
    np.testing.assert_allclose(gm, g0, rtol=1e-12, atol=1e-14 * np.abs(g0).max())
    np.testing.assert_allclose(Hm, H0, rtol=1e-12, atol=1e-12 * np.abs(H0).max())
    # and the energy itself vs brute-force quadrature of the density with û inserted
    x, wx = gauss(60, 1.0)
    X, Y = np.meshgrid(x, x, indexing="ij")
    wts = np.outer(wx, wx)
    a = -0.5 * (q0[0] ** 2 + 0.3 * q0[0] * q0[1])
    pi = math.pi
    w_x = (q0[0] * pi * np.cos(pi * X) * np.sin(pi * Y)
           + q0[1] * 2 * pi * np.cos(2 * pi * X) * np.sin(pi * Y))
    w_xx = -(q0[0] * pi ** 2 * np.sin(pi * X) + q0[1] * 4 * pi ** 2 * np.sin(2 * pi * X)) * np.sin(pi * Y)
    u_x = q0[2] * 2 * pi * np.cos(2 * pi * X) * np.sin(pi * Y) + a * (1.0 - X) * np.sin(pi * Y)
    ref = float(np.sum((1e3 * (u_x + 0.5 * w_x ** 2) ** 2 + 2.0 * w_xx ** 2) * wts))
    assert float(V0) == pytest.approx(ref, rel=1e-12)


def test_shell_end_domain_asymmetric_part_and_weighted_field():
    """Engine features the shell uses: ∫ dθ at x = x_end, the n != 0 part ``u_A``, and a
    weighted field ``psi``; vs a brute-force θ rule and a 2-D Gauss rule written here."""
    from dataclasses import dataclass

    from casfsi.model.basis import shell_basis
    from casfsi.model.energy import integrate_density

    L = 0.3
    coords = [("u", 1, 0, None), ("u", 2, 2, "c"), ("u", 1, 2, "s"), ("w", 1, 2, "c"),
              ("w", 2, 0, None), ("v", 1, 2, "c")]
    basis = shell_basis(L, coords)
    rng = np.random.default_rng(9)
    q = rng.normal(size=len(coords))
    z = np.concatenate([q, np.zeros(len(coords))])
    th = 2 * math.pi * np.arange(64) / 64          # exact for trig degree < 64
    dth = 2 * math.pi / 64

    def u_at(x, asym):
        out = np.zeros_like(th)
        for (f, m, n, fam), a in zip(coords, q):
            if f == "u" and (n != 0 or not asym):
                Th = 1.0 if n == 0 else (np.cos(n * th) if fam == "c" else np.sin(n * th))
                out += a * math.cos(m * math.pi * x / L) * Th
        return out

    for x_end in (0.0, L):
        poly = integrate_density(lambda f, p: 0.5 * 7.0 * f["u_A"] ** 2 + f["u"], basis, {},
                                 x_end=x_end)
        ref = float(np.sum(0.5 * 7.0 * u_at(x_end, True) ** 2 + u_at(x_end, False)) * dth)
        assert poly.evaluate(z) == pytest.approx(ref, rel=1e-13)
    weights = [0.0, 0.0, 0.0, 0.7, -1.3, 0.0]
    wb = basis.with_weighted_field("psi", "w", weights)
    poly = integrate_density(lambda f, p: f["psi_x"] * f["w_x"], wb, {})
    xg, wg = gauss(40, L)
    X, TH = np.meshgrid(xg, th, indexing="ij")
    psi_x = sum(wt * a * m * math.pi / L * np.cos(m * math.pi * X / L) * (np.cos(n * TH) if n else 1.0)
                for (f, m, n, fam), a, wt in zip(coords, q, weights) if f == "w")
    w_x = sum(a * m * math.pi / L * np.cos(m * math.pi * X / L) * (np.cos(n * TH) if n else 1.0)
              for (f, m, n, fam), a in zip(coords, q) if f == "w")
    ref = float(np.sum(psi_x * w_x * wg[:, None]) * dth)
    assert poly.evaluate(z) == pytest.approx(ref, rel=1e-12)
