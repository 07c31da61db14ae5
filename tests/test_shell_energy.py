"""Shell energies (physics.md §1.3–1.7) integrated over a modal basis vs brute-force quadrature.

The reference written here shares no code with casfsi: numpy mode shapes, strains from the
metric vectors of the deformed middle surface, changes of curvature as printed in §1.2,
3-point Gauss through the thickness with the (1 + z/R) factor, Gauss–Legendre in x and the
uniform trapezoid rule in θ (exact for trigonometric polynomials), û from its §1.7 formula.
The integrated side is casfsi.model.energy.integrate (exact closed forms) of the terms from
casfsi.physics.shell.
"""
from collections import namedtuple

import casadi as ca
import numpy as np
import pytest

from casfsi.model.basis import shell_basis
from casfsi.model.energy import integrate
from casfsi.physics import shell
from casfsi.physics.material import isotropic_Q, orthotropic_Q

C = namedtuple("C", "field m n family")
L, R, h = 0.126, 0.01575, 0.361e-3
Q_ISO = isotropic_Q(10.0e6, 0.27)
COORDS = (C("u", 1, 0, None), C("u", 2, 2, "c"), C("u", 1, 2, "s"), C("v", 1, 2, "c"),
          C("v", 2, 2, "s"), C("w", 1, 0, None), C("w", 2, 0, None), C("w", 1, 2, "c"),
          C("w", 2, 2, "s"))
W0 = ((3, 0, 2e-4, None), (1, 2, 1e-4, "c"))     # (m, n, amplitude, family)


# ---------------------------------------------------------------------------- reference
def _theta(n, fam, psi, th):
    if n == 0:
        return np.ones_like(th), np.zeros_like(th), np.zeros_like(th)
    use_cos = (fam == "c") != psi
    if use_cos:
        return np.cos(n * th), -n * np.sin(n * th), -n * n * np.cos(n * th)
    return np.sin(n * th), n * np.cos(n * th), -n * n * np.sin(n * th)


def _axial(field, m, x):
    lam = m * np.pi / L
    if field == "u":
        return np.cos(lam * x), -lam * np.sin(lam * x), -lam**2 * np.cos(lam * x)
    return np.sin(lam * x), lam * np.cos(lam * x), -lam**2 * np.sin(lam * x)


def ref_fields(coords, q, qd, x, th, w0_terms=()):
    """Field values on the grid (x, th) (2-D arrays), numpy."""
    F = {k: np.zeros_like(x) for k in ("u", "u_x", "u_th", "v", "v_x", "v_th", "w", "w_x",
                                       "w_th", "w_xx", "w_xth", "w_thth", "u_dot", "v_dot",
                                       "w_dot", "w0", "w0_x", "w0_th")}
    for c, a, ad in zip(coords, q, qd):
        X, dX, ddX = _axial(c.field, c.m, x)
        T, dT, ddT = _theta(c.n, c.family, c.field == "v", th)
        f = c.field
        F[f] += a * X * T
        F[f + "_x"] += a * dX * T
        F[f + "_th"] += a * X * dT
        F[f + "_dot"] += ad * X * T
        if f == "w":
            F["w_xx"] += a * ddX * T
            F["w_xth"] += a * dX * dT
            F["w_thth"] += a * X * ddT
    for m, n, A, fam in w0_terms:
        X, dX, _ = _axial("w", m, x)
        T, dT, _ = _theta(n, fam, False, th)
        F["w0"] += A * X * T
        F["w0_x"] += A * dX * T
        F["w0_th"] += A * X * dT
    return F


def ref_uhat(coords, q, x, th, w0_terms=()):
    """û, û_x, û_θ of docs/physics.md §1.7 from Λ_e computed on the same θ values."""
    out = []
    for xe in (0.0, L):
        xe_arr = np.full_like(th, xe)
        F = ref_fields(coords, q, np.zeros_like(q), xe_arr, th, w0_terms)
        lam = F["w_x"]**2 + F["v_x"]**2 + 2 * F["w_x"] * F["w0_x"]
        out.append(lam)
    lam0, lamL = out
    g0 = x - x**2 / (2 * L) - L / 3
    gL = x**2 / (2 * L) - L / 6
    dg0, dgL = 1 - x / L, x / L
    return lam0, lamL, g0, gL, dg0, dgL


def ref_strain_energy_density(F, Q, coupling=True):
    """½ ∫ σᵀε (1 + z/R) dz by 3-point Gauss (exact: cubic in z); strains via the metric."""
    Q11, Q12, Q22, Q66 = Q

    def green(u_x, u_th, v, v_x, v_th, w, w_x, w_th):
        rx = (1 + u_x, w_x, v_x)               # components on (e_x, e_r, e_θ)
        rt = (u_th, w_th - v, R + w + v_th)
        axx = sum(a * a for a in rx)
        att = sum(a * a for a in rt)
        axt = sum(a * b for a, b in zip(rx, rt))
        return (axx - 1) / 2, (att - R**2) / (2 * R**2), axt / R

    z0 = np.zeros_like(F["w"])
    full = green(F["u_x"], F["u_th"], F["v"], F["v_x"], F["v_th"], F["w"] + F["w0"],
                 F["w_x"] + F["w0_x"], F["w_th"] + F["w0_th"])
    base = green(z0, z0, z0, z0, z0, F["w0"], F["w0_x"], F["w0_th"])
    e0 = [a - b for a, b in zip(full, base)]
    k = (-F["w_xx"], (F["v_th"] - F["w_thth"]) / R**2, -2 * F["w_xth"] / R + 2 * F["v_x"] / R)
    zs, ws = np.polynomial.legendre.leggauss(3)
    out = 0.0
    for zz, wz in zip(0.5 * h * zs, 0.5 * h * ws):
        ex, et, g = (e0[i] + zz * k[i] for i in range(3))
        fac = (1 + zz / R) if coupling else 1.0
        out = out + wz * 0.5 * fac * (Q11 * ex**2 + 2 * Q12 * ex * et + Q22 * et**2
                                      + Q66 * g**2)
    return out


def grid(nx=64, nth=72):
    xs, wx = np.polynomial.legendre.leggauss(nx)
    xs, wx = 0.5 * L * (xs + 1), 0.5 * L * wx
    th = 2 * np.pi * np.arange(nth) / nth
    X, TH = np.meshgrid(xs, th, indexing="ij")
    W = np.outer(wx, np.full(nth, 2 * np.pi / nth))
    return X, TH, W


def add_uhat(F, coords, q, X, TH, w0_terms):
    lam0, lamL, g0, gL, dg0, dgL = ref_uhat(coords, q, X, TH, w0_terms)
    dth = lambda f: np.gradient(f, axis=1)  # noqa: E731  (not used: Λ_θ computed exactly below)
    del dth
    # Λ_e,θ exactly: differentiate the grid fields in θ analytically through a second field set
    lt = []
    for xe in (0.0, L):
        Fe = ref_fields(coords, q, np.zeros_like(q), np.full_like(X, xe), TH, w0_terms)
        # ∂θ of w,x: build from coordinates directly
        wxt = np.zeros_like(X)
        vxt = np.zeros_like(X)
        w0xt = np.zeros_like(X)
        for c, a in zip(coords, q):
            if c.field in ("w", "v"):
                _, dX, _ = _axial(c.field, c.m, np.full_like(X, xe))
                _, dT, _ = _theta(c.n, c.family, c.field == "v", TH)
                if c.field == "w":
                    wxt += a * dX * dT
                else:
                    vxt += a * dX * dT
        for m, n, A, fam in w0_terms:
            _, dX, _ = _axial("w", m, np.full_like(X, xe))
            _, dT, _ = _theta(n, fam, False, TH)
            w0xt += A * dX * dT
        lt.append(2 * (Fe["w_x"] * wxt + Fe["v_x"] * vxt + wxt * Fe["w0_x"]
                       + Fe["w_x"] * w0xt))
    F = dict(F)
    F["u"] = F["u"] - 0.5 * (g0 * lam0 + gL * lamL)
    F["u_x"] = F["u_x"] - 0.5 * (dg0 * lam0 + dgL * lamL)
    F["u_th"] = F["u_th"] - 0.5 * (g0 * lt[0] + gL * lt[1])
    return F


# ---------------------------------------------------------------------------- helpers
def _basis(coords, w0_terms=(), uhat=False):
    b = shell_basis(L, coords, imperfection=w0_terms)
    if uhat:
        b = b.with_field_terms("u", shell.axial_correction_terms(b))
    return b


def _energy(term, basis, q, qd, p=None):
    poly = integrate(term, basis, p or {})
    return poly.evaluate(np.concatenate([q, qd]))


def _random_state(n, seed, scale=6e-4):
    rng = np.random.default_rng(seed)
    return rng.uniform(-1, 1, n) * scale, rng.uniform(-1, 1, n) * 0.05


# ---------------------------------------------------------------------------- tests
def test_thickness_gauss_equals_integrated_form():
    """½∫(ε0 + zκ)ᵀQ(ε0 + zκ)(1 + z/R)dz by Gauss (exact) = the h, h³/(6R), h³/12 form."""
    rng = np.random.default_rng(1)
    Q = orthotropic_Q(0.53e6, 7.15e6, 0.3, 1.4e6)
    for coupling in (True, False):
        for _ in range(5):
            f = {k: rng.normal() * s for k, s in
                 (("u_x", 1e-2), ("u_th", 1e-4), ("v", 1e-4), ("v_x", 1e-2), ("v_th", 1e-4),
                  ("w", 1e-4), ("w_x", 1e-2), ("w_th", 1e-4), ("w_xx", 1.0), ("w_xth", 1e-2),
                  ("w_thth", 1e-4), ("w0", 1e-4), ("w0_x", 1e-2), ("w0_th", 1e-4))}
            mine = float(shell.strain_energy_density(f, R, h, Q, thickness_coupling=coupling))
            F = {k: np.array([v]) for k, v in f.items()}
            ref = float(ref_strain_energy_density(F, Q, coupling)[0])
            # same polynomial, two summation orders: relative rounding ~1e-15
            assert mine == pytest.approx(ref, rel=1e-12)


@pytest.mark.parametrize("with_w0", [False, True])
def test_strain_energy_vs_bruteforce(with_w0):
    w0 = W0 if with_w0 else ()
    basis = _basis(COORDS, w0)
    q, qd = _random_state(len(COORDS), seed=4)
    X, TH, W = grid()
    F = ref_fields(COORDS, q, qd, X, TH, w0)
    ref = np.sum(W * ref_strain_energy_density(F, Q_ISO)) * R
    mine = _energy(shell.ShellStrainEnergy(R, h, Q_ISO), basis, q, qd)
    # exact integrals vs a quadrature that is exact to rounding for these trig polynomials
    assert mine == pytest.approx(ref, rel=1e-10)


def test_strain_energy_orthotropic_vs_bruteforce():
    Q = orthotropic_Q(0.53e6, 7.15e6, 0.3, 1.4e6)
    basis = _basis(COORDS, W0)
    q, qd = _random_state(len(COORDS), seed=8)
    X, TH, W = grid()
    F = ref_fields(COORDS, q, qd, X, TH, W0)
    ref = np.sum(W * ref_strain_energy_density(F, Q)) * R
    mine = _energy(shell.ShellStrainEnergy(R, h, Q), basis, q, qd)
    assert mine == pytest.approx(ref, rel=1e-10)   # as above


def test_strain_energy_with_axial_correction_vs_bruteforce():
    coords = (C("u", 1, 0, None), C("u", 1, 2, "c"), C("v", 1, 2, "c"), C("w", 1, 0, None),
              C("w", 2, 0, None), C("w", 1, 2, "c"))
    w0 = ((3, 0, 2e-4, None),)
    basis = _basis(coords, w0, uhat=True)
    q, qd = _random_state(len(coords), seed=9, scale=1.5e-3)
    X, TH, W = grid()
    F = add_uhat(ref_fields(coords, q, qd, X, TH, w0), coords, q, X, TH, w0)
    ref = np.sum(W * ref_strain_energy_density(F, Q_ISO)) * R
    mine = _energy(shell.ShellStrainEnergy(R, h, Q_ISO), basis, q, qd)
    assert mine == pytest.approx(ref, rel=1e-10)   # exact vs exact-to-rounding quadrature
    # the correction matters at this amplitude (the test would see a missing û)
    plain = _energy(shell.ShellStrainEnergy(R, h, Q_ISO), _basis(coords, w0), q, qd)
    assert abs(plain - ref) > 1e-4 * abs(ref)


def test_imperfection_alone_energy_and_gradient_vanish():
    """q = 0 with w0 is the stress-free state: U_S = 0 and ∇U_S = 0 (docs/physics.md §1.1)."""
    basis = _basis(COORDS, W0)
    poly = integrate(shell.ShellStrainEnergy(R, h, Q_ISO), basis, {})
    z = ca.SX.sym("z", 2 * len(COORDS))
    E = poly.expr(z)
    fn = ca.Function("e", [z], [E, ca.gradient(E, z)])
    e, g = fn(np.zeros(2 * len(COORDS)))
    assert abs(float(e)) < 1e-18 and np.max(np.abs(np.array(g))) < 1e-15
    # while the Hessian is not zero (the imperfection changes the stiffness)
    H = ca.Function("H", [z], [ca.hessian(E, z)[0]])(np.zeros(2 * len(COORDS)))
    assert np.max(np.abs(np.array(H))) > 1.0


def test_kinetic_energy_vs_bruteforce():
    basis = _basis(COORDS)
    q, qd = _random_state(len(COORDS), seed=5)
    X, TH, W = grid()
    F = ref_fields(COORDS, q, qd, X, TH)
    rho = 1350.0
    ref = np.sum(W * 0.5 * rho * h * (F["u_dot"]**2 + F["v_dot"]**2 + F["w_dot"]**2)) * R
    mine = _energy(shell.ShellKineticEnergy(R, h, rho), basis, q, qd)
    assert mine == pytest.approx(ref, rel=1e-12)   # quadratic: exact both sides


@pytest.mark.parametrize("form", ["prestress", "full", "w-only"])
def test_preload_vs_bruteforce(form):
    coords = COORDS
    basis = _basis(coords, W0, uhat=False)
    q, qd = _random_state(len(coords), seed=6)
    X, TH, W = grid()
    F = ref_fields(coords, q, qd, X, TH, W0)
    Nx = 59.6
    if form == "w-only":
        dens = 0.5 * Nx * F["w_x"]**2
    else:
        dens = Nx * (0.5 * (F["u_x"]**2 + F["v_x"]**2 + F["w_x"]**2) + F["w_x"] * F["w0_x"])
        if form == "full":
            dens = dens + Nx * F["u_x"]
    ref = np.sum(W * dens) * R
    mine = _energy(shell.ShellPreload(R, Nx, form), basis, q, qd)
    assert mine == pytest.approx(ref, rel=1e-10, abs=1e-14 * abs(Nx) * L * R)


def test_preload_is_runtime_parameter():
    basis = _basis(COORDS)
    N = ca.SX.sym("N")
    poly = integrate(shell.ShellPreload(R, 1.0), basis, {"structure.preload_Nx": N})
    z = ca.SX.sym("z", 2 * len(COORDS))
    q, qd = _random_state(len(COORDS), seed=7)
    f = ca.Function("f", [z, N], [poly.expr(z)])
    v1, v3 = float(f(np.r_[q, qd], 1.0)), float(f(np.r_[q, qd], 3.0))
    assert v3 == pytest.approx(3 * v1, rel=1e-14)   # linear in N_x^s


def test_end_springs_vs_bruteforce_with_axial_correction():
    coords = (C("u", 1, 0, None), C("u", 1, 2, "c"), C("u", 2, 2, "c"), C("v", 1, 2, "c"),
              C("w", 1, 0, None), C("w", 1, 2, "c"), C("w", 2, 2, "c"))
    basis = _basis(coords, uhat=True)
    q, qd = _random_state(len(coords), seed=10, scale=1e-3)
    ka, kr = 1.0e3, 1.0e2
    nth = 64
    th = 2 * np.pi * np.arange(nth) / nth
    ref = 0.0
    for xe in (0.0, L):
        Xe = np.full((1, nth), xe)
        TH = th[None, :]
        F = add_uhat(ref_fields(coords, q, qd, Xe, TH), coords, q, Xe, TH, ())
        uA = F["u"] - F["u"].mean()
        ref += 0.5 * R * (2 * np.pi / nth) * np.sum(ka * uA**2 + kr * F["w_x"]**2)
    mine = sum(_energy(shell.ShellEndSprings(R, ka, kr, xe), basis, q, qd) for xe in (0.0, L))
    assert mine == pytest.approx(ref, rel=1e-12)   # trapezoid exact in θ


def test_isotropic_limit_of_orthotropic_Q_gives_same_energy():
    basis = _basis(COORDS, W0)
    q, qd = _random_state(len(COORDS), seed=12)
    E, nu = 10.0e6, 0.27
    Q_o = orthotropic_Q(E, E, nu, E / (2 * (1 + nu)))
    a = _energy(shell.ShellStrainEnergy(R, h, Q_ISO), basis, q, qd)
    b = _energy(shell.ShellStrainEnergy(R, h, tuple(Q_o)), basis, q, qd)
    assert a == pytest.approx(b, rel=1e-12)


def test_reciprocal_law_hoop_stress_gives_nu_theta_x_contraction():
    """Linear membrane regime of the density: with σ_x = ∂U/∂ε_x = 0 at imposed ε_θ = w/R,
    ε_x/ε_θ = −ν_θx for the reciprocal orthotropic law (docs/physics.md §2)."""
    Q = orthotropic_Q(0.53e6, 7.15e6, 0.3, 0.9e6, "reciprocal")
    ux, w = ca.SX.sym("ux"), ca.SX.sym("w")
    U = shell.strain_energy_density({"u_x": ux, "w": w}, R, h, Q)
    H = np.array(ca.Function("H", [ux, w], [ca.hessian(U, ca.vertcat(ux, w))[0]])(0, 0).full())
    # σ_x = H00 ε_x + H01 w = 0  ->  ε_x/(w/R) = −H01 R/H00
    assert -H[0, 1] * R / H[0, 0] == pytest.approx(-0.3, rel=1e-13)
