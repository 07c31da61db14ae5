"""Von Kármán plate in channel flow: closed forms of physics.md §3.2, §4.2, §4.3 and conservation.

Small bases are built directly from the physics terms (no case file); the full 29-dof case
only where the acceptance asks for it (M, compiled vs in-memory).
"""
import math

import casadi as ca
import numpy as np
import pytest
import scipy.linalg

from casfsi.model.basis import plate_basis
from casfsi.model.energy import Role
from casfsi.model.lagrange import build_model, equations, system_from_case
from casfsi.physics.channel_flow import (ChannelAddedMass, ChannelFlowStiffness,
                                         ChannelGyroscopic)
from casfsi.physics.plate import PlateKineticEnergy, VonKarmanStrainEnergy

A, B, H, E, NU, RHO = 1.0, 1.0, 0.002, 206e9, 0.3, 7850.0
RHO_F, HC = 1000.0, 0.5
D = E * H ** 3 / (12 * (1 - NU ** 2))


def steady(t, P):
    return {"U": P["flow.U"], "U_dot": 0.0}


def harmonic(t, P):
    U = P["flow.U"] * (1 + 0.3 * ca.sin(P["flow.Omega"] * t))
    return {"U": U, "U_dot": ca.jacobian(U, t)}


def make(coords, fluid=True, potential="galerkin", signals=steady):
    terms = [VonKarmanStrainEnergy(E, NU, H), PlateKineticEnergy(RHO, H)]
    if fluid:
        terms += [ChannelAddedMass(RHO_F, HC), ChannelFlowStiffness(RHO_F, HC, potential),
                  ChannelGyroscopic(RHO_F, HC)]
    model = build_model(plate_basis(A, B, coords), terms, ("flow.U", "flow.Omega"),
                        (0.0, 0.0))
    return model, equations(model, signals)


def g(m, n):   # coth(μH)/μ, written here independently of channel_flow.py
    mu = math.pi * math.sqrt((m / A) ** 2 + (n / B) ** 2)
    return math.cosh(mu * HC) / math.sinh(mu * HC) / mu


W9 = [("w", m, n) for m in (1, 2, 3) for n in (1, 2, 3)]
UV = [("u", 2, 1), ("u", 4, 1), ("u", 2, 2), ("v", 1, 2), ("v", 2, 2), ("v", 1, 4)]


def linear_stiffness(eqs, U, t=0.0, Om=0.0):
    """−M ∂q̈/∂q and −M ∂q̈/∂q̇ at rest (numerical Jacobians of the AD expressions)."""
    N = eqs.M.shape[0]
    J = ca.Function("J", [eqs.t, eqs.q, eqs.qd, eqs.p],
                    [ca.jacobian(eqs.qdd, eqs.q), ca.jacobian(eqs.qdd, eqs.qd)])
    Kq, Gq = J(t, np.zeros(N), np.zeros(N), [U, Om])
    return -eqs.M @ np.array(Kq.full()), -eqs.M @ np.array(Gq.full())


def test_in_vacuo_frequencies_closed_form():
    model, eqs = make(W9 + UV, fluid=False)
    K, _ = linear_stiffness(eqs, 0.0)
    lam = scipy.linalg.eigh(K, eqs.M, eigvals_only=True)
    w_num = np.sort(np.sqrt(lam))[:9]
    w_ref = np.sort([math.pi ** 2 * ((m / A) ** 2 + (n / B) ** 2) * math.sqrt(D / (RHO * H))
                     for _, m, n in W9])
    # exact integrals, eigh to rounding: 1e-12 relative
    np.testing.assert_allclose(w_num, w_ref, rtol=1e-12)


def test_mass_matrix_equals_closed_form():
    """M from the Hessian of T (case plate-pulsatile): ρh ab/4 (+ ρ_f (ab/4) coth(μH)/μ for w)."""
    s = system_from_case("plate-pulsatile", compile=False)
    ref = np.diag([RHO * H * A * B / 4 + (RHO_F * A * B / 4 * g(c.m, c.n) if c.field == "w" else 0.0)
                   for c in s.case.basis.coordinates])
    np.testing.assert_allclose(s.equations.M, ref, rtol=1e-13, atol=1e-13 * ref.max())


def _A1(coords):
    """A^(n)_jp / U of docs/physics.md §4.2 written independently (two-sum form)."""
    N = len(coords)
    A1 = np.zeros((N, N))
    for i, (fi, j, n) in enumerate(coords):
        for k, (fk, p, nn) in enumerate(coords):
            if fi == fk == "w" and n == nn and (j + p) % 2 == 1:
                A1[i, k] = RHO_F * B / 4 * (g(j, n) + g(p, n)) * j * p * 2 / (j * j - p * p)
    return A1


def test_gyroscopic_matrix_antisymmetric_and_closed_form():
    coords = W9 + UV
    model, eqs = make(coords)
    U = 3.0
    _, G = linear_stiffness(eqs, U)
    np.testing.assert_allclose(G, -G.T, atol=1e-12 * np.abs(G).max())
    # E_g = U q̇ᵀ A1 q gives M q̈ + U (A1 − A1ᵀ) q̇ + ... = 0, A1 antisymmetric: G = 2 U A1
    np.testing.assert_allclose(G, 2 * U * _A1(coords), rtol=1e-12, atol=1e-12 * np.abs(G).max())


def test_pulsatile_flow_gives_the_Udot_term():
    """physics §4.3: the linear stiffness at time t is K_s + U(t)² K1 + U̇(t) A1 (AD with t explicit)."""
    coords = W9
    model, eqs = make(coords, signals=harmonic)
    _, eq_s = make(coords)
    U0, Om, t = 2.0, 7.0, 0.31
    Ut = U0 * (1 + 0.3 * math.sin(Om * t))
    Udt = U0 * 0.3 * Om * math.cos(Om * t)
    K_t, G_t = linear_stiffness(eqs, U0, t, Om)
    K_ref, G_ref = linear_stiffness(eq_s, Ut)
    np.testing.assert_allclose(G_t, G_ref, rtol=1e-12, atol=1e-12 * np.abs(G_ref).max())
    np.testing.assert_allclose(K_t - K_ref, Udt * _A1(coords), rtol=1e-10,
                               atol=1e-10 * np.abs(K_ref).max())


@pytest.mark.parametrize("potential", ["galerkin", "exact"])
def test_single_mode_divergence_closed_form(potential):
    """w2,1 alone: K_p + K_f(U) = 0 at the closed-form speed (galerkin: M_Φ = 2, r = 1 only)."""
    m, n = 2, 1
    model, eqs = make([("w", m, n)], potential=potential)
    mu = math.pi * math.hypot(m / A, n / B)
    Kp = A * B / 4 * D * mu ** 4
    alpha = m * math.pi / A
    if potential == "galerkin":
        beta21 = 1 * (1 - (-1) ** 3) / (math.pi * (1 - 4))   # β_pr, p = 2, r = 1
        k1 = RHO_F * A * B / 4 * g(1, n) * (2 * alpha * beta21) ** 2
    else:
        k1 = RHO_F * A * B / 4 * g(m, n) * alpha ** 2
    U_div = math.sqrt(Kp / k1)
    K0, _ = linear_stiffness(eqs, 0.0)
    Kd, _ = linear_stiffness(eqs, U_div)
    assert K0[0, 0] == pytest.approx(Kp, rel=1e-12)
    assert abs(Kd[0, 0]) < 1e-11 * Kp          # rounding of Kp − U²k1
    assert linear_stiffness(eqs, 1.001 * U_div)[0][0, 0] < 0


def test_first_integral_conserved_with_steady_flow():
    """ζ = 0, steady U: T + V is conserved (E_G does no work), nonlinear motion, 100 periods."""
    # w only (the membrane quartic terms of w make the motion nonlinear; in-plane modes,
    # three orders of magnitude stiffer, would only make the test slow)
    coords = [("w", 1, 1), ("w", 2, 1), ("w", 3, 1), ("w", 1, 2), ("w", 2, 2)]
    model, eqs = make(coords)
    N = len(coords)
    U = 3.0
    x = ca.vertcat(eqs.q, eqs.qd)
    f = ca.vertcat(eqs.qd, eqs.qdd)
    T_per = 2 * math.pi / math.sqrt(linear_stiffness(eqs, U)[0][0, 0] / eqs.M[0, 0])
    ode = {"x": x, "p": eqs.p, "ode": ca.substitute(f, eqs.t, 0.0)}
    integ = ca.integrator("F", "cvodes", ode, 0.0, 100 * T_per,
                          {"abstol": 1e-16, "reltol": 1e-13, "max_num_steps": 5000000})
    en = model.energies(eqs.q, eqs.qd, eqs.p, {"U": eqs.p[0], "U_dot": 0.0})
    first = ca.Function("h", [x, eqs.p], [en[Role.KINETIC] + en[Role.POTENTIAL]])
    x0 = np.zeros(2 * N)
    x0[0], x0[1] = 0.8 * H, 0.3 * H    # |w| ~ h: the membrane (quartic) terms matter
    p = [U, 0.0]
    h0 = float(first(x0, p))
    x1 = np.array(integ(x0=x0, p=p)["xf"]).ravel()
    h1 = float(first(x1, p))
    assert np.max(np.abs(x1[:3])) > 0.1 * H      # still moving
    # drift measured 2e-8 at reltol 1e-12, 6e-10 at 1e-13 (it scales with the tolerance:
    # integration error, not a defect of the equations); acceptance 1e-8 relative
    assert abs(h1 - h0) <= 1e-8 * abs(h0)


def test_compiled_system_equals_in_memory():
    a = system_from_case("plate-pulsatile", compile=True)
    b = system_from_case("plate-pulsatile", compile=False)
    assert a.compiled and not b.compiled
    rng = np.random.default_rng(5)
    p = a.params({"flow.U": 4.0, "flow.Omega": 10.0, "pressure.p_mean": 500.0})
    for _ in range(3):
        t, x = rng.uniform(0, 1), rng.normal(size=a.n_states) * H
        fa, fb = a.f(t, x, p), b.f(t, x, p)
        # same arithmetic in C and in CasADi's VM up to compiler reassociation: 1e-12
        np.testing.assert_allclose(fa, fb, rtol=1e-12, atol=1e-12 * np.abs(fb).max())
        Ja, Jb = a.dfdx(t, x, p), b.dfdx(t, x, p)
        np.testing.assert_allclose(Ja, Jb, rtol=1e-12, atol=1e-12 * np.abs(Jb).max())


def test_observable_and_labels():
    s = system_from_case("plate-pulsatile", compile=False)
    assert s.labels[0] == "w1,1" and s.labels[29] == "w1,1_dot"
    assert s.forcing_parameter == "flow.Omega"
    x = np.zeros(s.n_states)
    x[s.state_index("w1,1")], x[s.state_index("w3,1")] = 1e-3, 2e-3
    ref = (1e-3 * 1.0 + 2e-3 * math.sin(3 * math.pi / 2)) / H   # sin(π/2)=1, sin(3π/2)=−1
    assert s.observe("w/h@x=0.5,y=0.5", 0.0, x) == pytest.approx(ref, rel=1e-14)


def test_modal_damping_rates():
    """docs/physics.md §9: with ζ, q̈_j gets −2ζ ω_j q̇_j, ω_j = √(K_jj/M_jj) at rest."""
    s = system_from_case("plate-pulsatile", compile=False)
    N = 29
    J = s.dfdx(0.0, np.zeros(2 * N), s.params({"damping.zeta": 0.05}))
    J0 = s.dfdx(0.0, np.zeros(2 * N), s.params({"damping.zeta": 0.0}))
    om = np.sqrt(np.diag(s.equations.K0) / np.diag(s.equations.M))
    np.testing.assert_allclose(np.diag(J - J0)[N:], -2 * 0.05 * om, rtol=1e-12)
    w11 = math.pi ** 2 * 2 * math.sqrt(D / (RHO * H)) / math.sqrt(
        1 + RHO_F * g(1, 1) / (RHO * H))
    assert om[0] == pytest.approx(w11, rel=1e-12)


STEADY_CASE = """
name = "plate-steady"
description = "small plate, steady flow"
[structure]
kind = "plate"
a = 1.0
b = 1.0
h = 0.002
[material]
kind = "isotropic"
E = 206e9
nu = 0.3
rho = 7850.0
[basis]
w = [ { m = [1, 2], n = [1] } ]
u = [ { m = [2], n = [1] } ]
v = [ { m = [1], n = [2] } ]
[imperfection]
w0 = [ { m = 1, n = 1, amplitude = 0.001 } ]
[fluid]
kind = "channel"
rho = 1000.0
H = 0.5
potential = "exact"
[flow]
U = 2.0
waveform = "steady"
[pressure]
p_mean = 0.0
[damping]
zeta = 0.0
"""


def test_steady_case_is_autonomous_and_stress_free_at_rest(tmp_path):
    path = tmp_path / "steady.toml"
    path.write_text(STEADY_CASE)
    s = system_from_case(str(path), compile=False)
    assert s.forcing_parameter is None and s.n_states == 8
    x = np.random.default_rng(2).normal(size=8) * H
    np.testing.assert_array_equal(s.f(0.0, x), s.f(123.0, x))   # no explicit time
    # imperfection stress-free, no load: q = 0 is an equilibrium (exactly)
    assert np.all(s.f(0.0, np.zeros(8)) == 0.0)


def test_explicit_jacobian_vs_central_differences():
    s = system_from_case("plate-pulsatile", compile=False)
    p = s.params({"flow.U": 4.0, "flow.Omega": 9.0, "pressure.p_mean": 400.0})
    rng = np.random.default_rng(3)
    t, x = 0.21, rng.normal(size=s.n_states) * H
    x[29:] *= 10.0
    J = s.dfdx(t, x, p)
    h = 1e-6 * np.maximum(np.abs(x), H)
    Jfd = np.column_stack([(s.f(t, x + hk * e, p) - s.f(t, x - hk * e, p)) / (2 * hk)
                           for hk, e in zip(h, np.eye(s.n_states))])
    # central differences of a quartic: relative truncation ~1e-12, rounding ~1e-10; 1e-7
    np.testing.assert_allclose(J, Jfd, atol=1e-7 * np.abs(J).max())


def test_mx_tensor_backend_equals_sx():
    """The MX backend (tables, gathers, sparse scatters) gives the SX numbers (rounding)."""
    a = system_from_case("plate-pulsatile", compile=False, backend="sx")
    b = system_from_case("plate-pulsatile", compile=False, backend="mx")
    assert b.meta["backend"] == "mx" and isinstance(b.f_expr, ca.MX)
    rng = np.random.default_rng(12)
    p = a.params({"flow.U": 4.0, "flow.Omega": 9.0, "pressure.p_mean": 300.0})
    for _ in range(2):
        t, x = rng.uniform(0, 1), rng.normal(size=58) * 2e-3
        # same sums in a different order: agreement to ~1e-15 relative; assert 1e-12
        np.testing.assert_allclose(b.f(t, x, p), a.f(t, x, p), rtol=1e-12,
                                   atol=1e-12 * np.abs(a.f(t, x, p)).max())
        np.testing.assert_allclose(b.dfdx(t, x, p), a.dfdx(t, x, p), rtol=1e-12,
                                   atol=1e-12 * np.abs(a.dfdx(t, x, p)).max())
        np.testing.assert_allclose(b.dfdp(t, x, p), a.dfdp(t, x, p), rtol=1e-12,
                                   atol=1e-12 * np.abs(a.dfdp(t, x, p)).max())
    np.testing.assert_array_equal(a.equations.K0, b.equations.K0)


def test_modal_damping_log_decrement(tmp_path):
    """docs/physics.md §9: free decay of one coordinate has log decrement δ = 2πζ/√(1−ζ²)."""
    text = STEADY_CASE.replace('w = [ { m = [1, 2], n = [1] } ]', 'w = [ { m = [1], n = [1] } ]')
    text = text.replace('u = [ { m = [2], n = [1] } ]\n', '').replace('v = [ { m = [1], n = [2] } ]\n', '')
    text = text.replace('[imperfection]\nw0 = [ { m = 1, n = 1, amplitude = 0.001 } ]\n', '')
    text = text.replace("U = 2.0", "U = 0.0").replace("zeta = 0.0", "zeta = 0.08")
    path = tmp_path / "one.toml"
    path.write_text(text)
    s = system_from_case(str(path), compile=False)
    assert s.n_states == 2
    om = s.equations.omegas[0]
    zeta = 0.08
    x = s.x
    ode = {"x": x, "p": s.p, "ode": ca.substitute(s.f_expr, s.t, 0.0)}
    Td = 2 * math.pi / (om * math.sqrt(1 - zeta ** 2))
    ts = np.linspace(0.0, 3 * Td, 3001)
    F = ca.integrator("F", "cvodes", ode, 0.0, ts, {"abstol": 1e-16, "reltol": 1e-12})
    xs = np.array(F(x0=[1e-7, 0.0], p=s.defaults)["xf"])[0]   # |w| << h: linear
    # successive maxima one damped period apart (refined by a parabola through 3 samples)
    peaks = []
    for k in range(1, len(ts) - 1):
        if xs[k] > xs[k - 1] and xs[k] >= xs[k + 1]:
            a, b, c = xs[k - 1], xs[k], xs[k + 1]
            peaks.append(b + 0.125 * (a - c) ** 2 / (2 * b - a - c))
    delta = math.log(peaks[0] / peaks[1])
    # parabolic peak refinement on 1000 samples per period: error ~1e-6 relative
    assert delta == pytest.approx(2 * math.pi * zeta / math.sqrt(1 - zeta ** 2), rel=1e-4)
