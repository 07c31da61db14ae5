"""Shell loads (physics §5.2, §6), û in its two forms (§1.7), symmetry, and the reference cases."""
from collections import namedtuple

import casadi as ca
import numpy as np
import pytest
from scipy.integrate import quad

from casfsi.model.basis import shell_basis
from casfsi.model.energy import integrate
from casfsi.physics import shell, shell_loads
from casfsi.physics.material import isotropic_Q
from casfsi.physics.shell_model import axial_correction_shapes

C = namedtuple("C", "field m n family")
W0T = namedtuple("W0T", "m n amplitude family")
L, R, h = 0.126, 0.01575, 0.361e-3
Q_ISO = isotropic_Q(10.0e6, 0.27)
COORDS = (C("u", 1, 0, None), C("u", 2, 0, None), C("u", 1, 2, "c"), C("v", 1, 2, "c"),
          C("w", 1, 0, None), C("w", 2, 0, None), C("w", 3, 0, None), C("w", 1, 2, "c"),
          C("w", 2, 2, "c"))


def _gradient(term, basis, p, N):
    z = ca.SX.sym("z", 2 * N)
    syms = [v for v in p.values() if isinstance(v, ca.SX)]
    E = integrate(term, basis, p).expr(z)
    return ca.Function("g", [z] + syms, [ca.gradient(E, z)[:N]])


# ---------------------------------------------------------------------------- pressure
def test_uniform_pressure_loads_only_odd_m_axisymmetric_w():
    basis = shell_basis(L, COORDS)
    pm = ca.SX.sym("p_m")
    g = np.array(_gradient(shell_loads.TransmuralPressure(R, 0.0), basis, {"p_m": pm},
                           len(COORDS))(np.zeros(2 * len(COORDS)), 1000.0).full()).ravel()
    for k, c in enumerate(COORDS):
        # ∫∫ p φ dA = p R · 2π · ∫ sin(mπx/L) dx = p R 2π · 2L/(mπ) for odd m, n = 0
        ref = 1000.0 * R * 2 * np.pi * 2 * L / (c.m * np.pi) \
            if (c.field == "w" and c.n == 0 and c.m % 2) else 0.0
        assert g[k] == pytest.approx(ref, rel=1e-13, abs=1e-13 * 1000 * R * L)


def test_pressure_work_gradient_equals_load_integral_with_imperfection_and_follower_off():
    """∂W/∂q_j = ∫ p φ_j dA (linear in q), checked by quadrature in x."""
    basis = shell_basis(L, COORDS, imperfection=[(3, 0, 1e-4)])
    pm = ca.SX.sym("p_m")
    fn = _gradient(shell_loads.TransmuralPressure(R, 0.0), basis, {"p_m": pm}, len(COORDS))
    rng = np.random.default_rng(0)
    z = rng.normal(size=2 * len(COORDS)) * 1e-3
    g = np.array(fn(z, 500.0).full()).ravel()
    k = COORDS.index(C("w", 3, 0, None))
    ref = 500.0 * R * 2 * np.pi * quad(lambda x: np.sin(3 * np.pi * x / L), 0, L, epsabs=1e-16)[0]
    assert g[k] == pytest.approx(ref, rel=1e-10)   # quad converges to ~1e-14


# ---------------------------------------------------------------------------- viscous
def test_viscous_pressure_drop_identity_and_direction():
    rho, f, U, Ud = 1050.0, 0.068, 0.3, 0.8
    P0 = shell_loads.viscous_pressure(0.0, U, Ud, f, R, L, rho)
    PL = shell_loads.viscous_pressure(L, U, Ud, f, R, L, rho)
    assert P0 - PL == pytest.approx(rho * (f * U * abs(U) / (4 * R) + Ud) * L, rel=1e-14)
    assert shell_loads.viscous_pressure(0.5 * L, U, Ud, f, R, L, rho) == 0.0
    # steady U > 0: P falls downstream and the traction points downstream
    assert shell_loads.viscous_pressure(0.0, U, 0.0, f, R, L, rho) > \
        shell_loads.viscous_pressure(L, U, 0.0, f, R, L, rho)
    assert shell_loads.wall_traction(U, 0.0, f, R, rho) > 0
    assert shell_loads.wall_traction(-U, 0.0, f, R, rho) < 0      # U|U| for reversed flow
    assert shell_loads.wall_traction(0.0, Ud, f, R, rho, acceleration=False) == 0.0


def test_viscous_loads_selection_rules():
    """P loads only even-m axisymmetric w (value by quadrature); a uniform τ_x does no work on
    the cos basis of u nor on the û modes (zero-mean g0, gL)."""
    rho, f = 1050.0, 0.068
    coords = COORDS
    modes = shell.axial_correction_modes(coords)
    basis = shell_basis(L, coords).with_auxiliary(axial_correction_shapes(modes, L))
    N, K = len(coords), len(modes)
    z = ca.SX.sym("z", 2 * N + K)
    U, Ud = ca.SX.sym("U"), ca.SX.sym("U_dot")
    term = shell_loads.ViscousLoads(R, L, rho, f)
    E = integrate(term, basis, {"U": U, "U_dot": Ud}).expr(z)
    g = ca.Function("g", [z, U, Ud], [ca.gradient(E, z)])(np.zeros(2 * N + K), 0.4, 1.5)
    g = np.array(g.full()).ravel()
    G = rho * (f * 0.4 * 0.4 / (4 * R) + 1.5)
    tau = rho * (f * 0.16 / 8 + 0.5 * R * 1.5)
    for k, c in enumerate(coords):
        if c.field == "w" and c.n == 0:
            ref = G * R * 2 * np.pi * quad(lambda x: (0.5 * L - x) * np.sin(c.m * np.pi * x / L),
                                           0, L, epsabs=1e-16)[0]
            assert g[k] == pytest.approx(ref, rel=1e-9, abs=1e-12 * G * R * L**2)
            assert (abs(g[k]) > 1e-8 * G * R * L**2) == (c.m % 2 == 0)
        else:
            assert g[k] == 0.0
    # uniform τ_x on the û modes (z indices 2N..): zero work
    assert np.max(np.abs(g[2 * N:])) <= 1e-14 * tau * R * L**2
    # but on a sine basis of u it does work: ∫ sin(πx/L) dx = 2L/π
    b_sin = shell_basis(L, [C("u", 1, 0, None)], u_axial="sin")
    z1 = ca.SX.sym("z", 2)
    E1 = integrate(term, b_sin, {"U": 0.4, "U_dot": 1.5}).expr(z1)
    g1 = float(ca.Function("g", [z1], [ca.gradient(E1, z1)[0]])(np.zeros(2)))
    assert g1 == pytest.approx(tau * R * 2 * np.pi * 2 * L / np.pi, rel=1e-13)


# ---------------------------------------------------------------------------- û forms
def _uhat_aux_energy(terms, coords, w0=()):
    modes = shell.axial_correction_modes(coords, w0)
    basis = shell_basis(L, coords, imperfection=w0).with_auxiliary(
        axial_correction_shapes(modes, L))
    N = len(coords)
    q = ca.SX.sym("q", N)
    z = ca.vertcat(q, ca.SX.zeros(N), shell.axial_correction_amplitudes(coords, q, L, modes, w0))
    E = sum(integrate(t, basis, {}).expr(z) for t in terms)
    return ca.Function("E", [q], [E])


def _uhat_extra_energy(terms, coords, w0=()):
    basis = shell_basis(L, coords, imperfection=w0)
    basis = basis.with_field_terms("u", shell.axial_correction_terms(basis))
    N = len(coords)
    q = ca.SX.sym("q", N)
    z = ca.vertcat(q, ca.SX.zeros(N))
    E = sum(integrate(t, basis, {}).expr(z) for t in terms)
    return ca.Function("E", [q], [E])


def test_uhat_auxiliary_modes_equal_quadratic_field_terms():
    """Two forms of û (amplitudes of g_e Θ_k modes vs quadratic field terms) agree."""
    coords = (C("u", 1, 0, None), C("u", 1, 2, "c"), C("v", 1, 2, "c"), C("w", 1, 0, None),
              C("w", 2, 0, None), C("w", 1, 2, "c"))
    w0 = (W0T(3, 0, 2e-4, None),)
    terms = [shell.ShellStrainEnergy(R, h, Q_ISO), shell.ShellPreload(R, 59.6),
             shell.ShellEndSprings(R, 1e3, 1e2, 0.0), shell.ShellEndSprings(R, 1e3, 1e2, L)]
    fa = _uhat_aux_energy(terms, coords, w0)
    fb = _uhat_extra_energy(terms, coords, [(3, 0, 2e-4)])
    rng = np.random.default_rng(4)
    for _ in range(3):
        q = rng.uniform(-1, 1, len(coords)) * 1.5e-3
        # both exact; different summation orders of the same degree-8 polynomial
        assert float(fa(q)) == pytest.approx(float(fb(q)), rel=1e-11)


def test_uhat_amplitudes_give_minus_half_lambda_at_the_ends():
    """u,x(x_e, θ) = -½ Λ_e(θ) with the û modes (cos basis: u,x = 0 there) (physics.md §1.7)."""
    coords = (C("u", 2, 2, "c"), C("v", 1, 2, "c"), C("v", 2, 2, "s"), C("w", 1, 0, None),
              C("w", 2, 2, "c"), C("w", 3, 4, "s"))
    w0 = (W0T(5, 2, 1e-4, "c"),)
    modes = shell.axial_correction_modes(coords, w0)
    shapes = axial_correction_shapes(modes, L)
    rng = np.random.default_rng(8)
    q = rng.normal(size=len(coords)) * 1e-3
    a = np.array(shell.axial_correction_amplitudes(coords, ca.DM(q), L, modes, w0).full()).ravel()
    th = np.linspace(0, 2 * np.pi, 37)
    for xe in (0.0, L):
        ux = sum(ai * s.x.derivative(L)(xe, L) * s.y(th, 2 * np.pi) for ai, s in zip(a, shapes))
        wx = np.zeros_like(th)
        vx = np.zeros_like(th)
        for c, qi in zip(coords, q):
            lam = c.m * np.pi / L
            ang = c.n * th
            T = np.ones_like(th) if c.n == 0 else (np.cos(ang) if c.family == "c" else np.sin(ang))
            P = np.cos(ang) if c.family == "s" else np.sin(ang)
            if c.field == "w":
                wx += qi * lam * np.cos(lam * xe) * T
            elif c.field == "v":
                vx += qi * lam * np.cos(lam * xe) * P
        lam0 = 5 * np.pi / L
        w0x = 1e-4 * lam0 * np.cos(lam0 * xe) * np.cos(2 * th)
        Lam = wx**2 + vx**2 + 2 * wx * w0x
        np.testing.assert_allclose(ux, -0.5 * Lam, rtol=1e-12, atol=1e-12 * np.max(np.abs(Lam)))


# ---------------------------------------------------------------------------- symmetry
def test_rotation_maps_driven_onto_companion_family():
    """θ -> θ + π/(2n): (u, v, w) of family c become (-u, +v, -w) of family s (n = 2);
    the energy, û included, is unchanged."""
    drv = (C("u", 1, 2, "c"), C("v", 1, 2, "c"), C("w", 1, 2, "c"), C("w", 2, 2, "c"))
    cmp_ = tuple(C(c.field, c.m, c.n, "s") for c in drv)
    axi = (C("u", 1, 0, None), C("w", 1, 0, None))
    coords = drv + cmp_ + axi
    terms = [shell.ShellStrainEnergy(R, h, Q_ISO), shell.ShellEndSprings(R, 1e3, 1e2, 0.0),
             shell.ShellEndSprings(R, 1e3, 1e2, L), shell.ShellPreload(R, 30.0)]
    f = _uhat_aux_energy(terms, coords)
    rng = np.random.default_rng(2)
    a = rng.normal(size=len(drv)) * 1e-3
    b = rng.normal(size=len(axi)) * 1e-3
    sign = np.array([-1.0 if c.field in ("u", "w") else 1.0 for c in drv])
    q1 = np.concatenate([a, np.zeros(len(drv)), b])
    q2 = np.concatenate([np.zeros(len(drv)), sign * a, b])
    e1, e2 = float(f(q1)), float(f(q2))
    assert e1 > 0 and e2 == pytest.approx(e1, rel=1e-12)


# ---------------------------------------------------------------------------- cases
def _static_and_modes(case_name):
    import scipy.linalg as sl
    from casfsi.case import load_case
    from casfsi.model.energy import Role
    from casfsi.model.lagrange import case_signals, model_from_case
    case = load_case(case_name)
    m = model_from_case(case)
    N = m.n
    q, qd, s = ca.SX.sym("q", N), ca.SX.sym("qd", N), ca.SX.sym("s")
    p = ca.SX(m.defaults)
    for k in ("pressure.p_mean", "structure.preload_Nx"):
        i = m.param_names.index(k)
        p[i] = s * m.defaults[i]
    P = {nm: p[i] for i, nm in enumerate(m.param_names)}
    sig = case_signals(case, ca.SX(0), P, mean=True)
    sig["U"], sig["U_dot"] = ca.SX(0), ca.SX(0)
    E = m.energies(q, qd, p, sig)
    Pi = E[Role.POTENTIAL] - E.get(Role.WORK, 0)
    fg = ca.Function("g", [q, s], [ca.gradient(Pi, q), ca.hessian(Pi, q)[0]])
    M = np.array(ca.Function("M", [qd], [ca.hessian(E[Role.KINETIC], qd)[0]])(np.zeros(N)).full())
    g0 = np.array(fg(np.zeros(N), 0.0)[0].full()).ravel()
    x = np.zeros(N)
    for sv in np.linspace(0.1, 1.0, 10):       # load stepping + Newton (a test-side solver)
        for _ in range(25):
            g, H = (np.array(v.full()) for v in fg(x, sv))
            dx = np.linalg.solve(H, -g.ravel())
            x += dx
            if np.linalg.norm(dx) <= 1e-13 * np.linalg.norm(x):
                break
    g, H = (np.array(v.full()) for v in fg(x, 1.0))
    f_hz = np.sqrt(sl.eigh(H, M, eigvals_only=True)) / (2 * np.pi)
    return m, g0, x, g.ravel(), f_hz


def test_dacron_modal_builds_and_reaches_the_pressurized_state():
    m, g0, x, g, f_hz = _static_and_modes("dacron-modal")
    assert m.n == 22
    # unloaded: q = 0 is an exact equilibrium (stress-free crimp)
    assert np.max(np.abs(g0)) < 1e-12
    # loaded: Newton residual at machine level relative to the load scale p R L
    assert np.linalg.norm(g) < 1e-10 * 13332.2 * 0.0145 * 0.14
    # measured (1,0), (2,0): 36.48, 69.74 Hz (physics.md §8.4)
    # the frequencies of this test-side route (energy Hessians, load stepping, eigh) equal
    # those of casfsi.analysis.modes on the System (its equations of motion, the static state
    # by pseudo-arclength continuation, K_T φ = ω² M φ): both converged to ~1e-12; 1e-8
    from casfsi.case import load_case
    from casfsi.model.lagrange import system_from_case
    from casfsi.analysis.modes import run_modes
    res = run_modes(system_from_case(load_case("dacron-modal"), compile=False), None,
                    "quiescent")
    f_modes = sorted(md["f_hz"] for md in res["modes"])
    np.testing.assert_allclose(f_hz[:6], f_modes[:6], rtol=1e-8)
    # and the physics: the lowest mode is within 5 % of the measured (1,0) 36.48 Hz (the
    # model of the thesis, ch. 7, is 3.4 % low there: a 5 % band catches a lost load or
    # added mass, each of which moves it by > 10 %)
    assert f_hz[0] == pytest.approx(36.48, rel=0.05)


@pytest.mark.slow
@pytest.mark.parametrize("name,n", [("shell-isotropic-quiescent", 48), ("shell-isotropic", 51)])
def test_isotropic_cases_build(name, n):
    m, g0, x, g, f_hz = _static_and_modes(name)
    assert m.n == n
    assert np.max(np.abs(g0)) < 1e-12
    assert np.linalg.norm(g) < 1e-10 * 11884.0 * R * L
    # membrane estimate w = p R²/(E h) at mid-span: 0.815 mm; the static state is within 10 %
    w_mid = m.basis.shape_matrix("w", [0.5 * L], [0.0])[0] @ x
    assert w_mid == pytest.approx(11884.0 * R**2 / (10e6 * h), rel=0.1)


# ---------------------------------------------------------------------------- follower
def _fields_grid(coords, q, X, TH):
    """u, v, w and first derivatives on a grid (numpy), for the volume check."""
    F = {k: np.zeros_like(X) for k in ("u", "u_x", "u_th", "v", "v_x", "v_th", "w", "w_x",
                                       "w_th")}
    for c, a in zip(coords, q):
        lam = c.m * np.pi / L
        if c.n == 0:
            T, dT = np.ones_like(TH), np.zeros_like(TH)
        else:
            cos_first = (c.family == "c") != (c.field == "v")
            T = np.cos(c.n * TH) if cos_first else np.sin(c.n * TH)
            dT = -c.n * np.sin(c.n * TH) if cos_first else c.n * np.cos(c.n * TH)
        if c.field == "u":
            X0, dX = np.cos(lam * X), -lam * np.sin(lam * X)
        else:
            X0, dX = np.sin(lam * X), lam * np.cos(lam * X)
        F[c.field] += a * X0 * T
        F[c.field + "_x"] += a * dX * T
        F[c.field + "_th"] += a * X0 * dT
    return F


def test_follower_work_is_p_times_volume_change_to_second_order():
    """W_follower/p = ΔV − πR²[ū(L) − ū(0)] + O(q³), ΔV the exact enclosed-volume change
    (flux of F = (0, y, z)/2 through the deformed lateral surface) (docs/physics.md §5.3)."""
    basis = shell_basis(L, COORDS)
    pm = 1.0
    term = shell_loads.TransmuralPressure(R, pm, follower=True)
    N = len(COORDS)
    z = ca.SX.sym("z", 2 * N)
    W = ca.Function("W", [z], [integrate(term, basis, {"p_m": pm}).expr(z)])
    xs, wx = np.polynomial.legendre.leggauss(40)
    xs, wx = 0.5 * L * (xs + 1), 0.5 * L * wx
    th = 2 * np.pi * np.arange(24) / 24
    X, TH = np.meshgrid(xs, th, indexing="ij")
    Wq = np.outer(wx, np.full(th.size, 2 * np.pi / th.size))
    rng = np.random.default_rng(1)
    q = rng.normal(size=N) * 1e-3

    def defect(s):
        F = _fields_grid(COORDS, s * q, X, TH)
        r_x = np.stack([1 + F["u_x"], F["w_x"], F["v_x"]])                 # (e_x, e_r, e_θ)
        r_t = np.stack([F["u_th"], F["w_th"] - F["v"], R + F["w"] + F["v_th"]])
        Nrm = np.cross(r_t, r_x, axis=0)                                   # outward normal
        Fv = np.stack([np.zeros_like(X), 0.5 * (R + F["w"]), 0.5 * F["v"]])
        dV = np.sum(Wq * (np.sum(Fv * Nrm, axis=0) - 0.5 * R**2))
        ubar = lambda x: sum(a * np.cos(c.m * np.pi * x / L)  # noqa: E731
                             for c, a in zip(COORDS, s * q) if c.field == "u" and c.n == 0)
        end = np.pi * R**2 * (ubar(L) - ubar(0.0))
        return dV - end - float(W(np.r_[s * q, np.zeros(N)])) / pm, dV - end

    d1, v1 = defect(1.0)
    d2, _ = defect(0.5)
    assert abs(d1) < 1e-2 * abs(v1)           # the defect is higher order ...
    assert d1 / d2 == pytest.approx(8.0, rel=0.05)   # ... and cubic (8 for halving)


# ---------------------------------------------------------------------------- term lists
def test_term_lists_of_the_cases():
    from casfsi.case import load_case
    springs = shell.shell_energy_terms(load_case("shell-isotropic"))
    ends = [t for t in springs if isinstance(t, shell.ShellEndSprings)]
    assert sorted(t.x_end for t in ends) == [0.0, 0.126]
    assert ends[0].k_a == 1.0e3 and ends[0].k_r == 1.0e2
    free = shell.shell_energy_terms(load_case("dacron-modal"))
    assert not any(isinstance(t, (shell.ShellEndSprings, shell.ShellEndPenalty)) for t in free)
    pen = shell.shell_energy_terms(load_case("dacron-modal", {"structure.axial_end": "penalty",
                                                              "structure.k_penalty": 1e4}))
    assert sum(isinstance(t, shell.ShellEndPenalty) for t in pen) == 2
    assert not shell.uses_axial_correction(load_case("dacron-modal"))
    assert shell.uses_axial_correction(load_case("shell-isotropic"))


def test_end_penalty_constrains_every_n():
    """½ k_pen R ∫ u(x_e, θ)² dθ at both ends: u = Σ a cos(λx) Θ → ends ±a; n = 0 included."""
    coords = (C("u", 1, 0, None), C("u", 2, 2, "c"))
    basis = shell_basis(L, coords)
    kp = 1e4
    z = ca.SX.sym("z", 4)
    E = sum(integrate(shell.ShellEndPenalty(R, kp, xe), basis, {}).expr(z) for xe in (0.0, L))
    H = np.array(ca.Function("H", [z], [ca.hessian(E, z)[0]])(np.zeros(4)).full())[:2, :2]
    # ∂²/∂a²: k_pen R c_n · 2 ends, (cos 0)² = (cos mπ)² = 1
    np.testing.assert_allclose(np.diag(H), [kp * R * 2 * np.pi * 2, kp * R * np.pi * 2],
                               rtol=1e-13)
    assert H[0, 1] == 0.0


def test_end_spring_modal_form_equals_end_density_form():
    """Springs: the exact θ-integral of ``modal`` = the engine's end integral of ``expr``
    (field "u_A", x = x_end), û modes included (two independent code paths)."""
    from casfsi.model.energy import integrate_density
    coords = (C("u", 1, 0, None), C("u", 1, 2, "c"), C("u", 2, 4, "c"), C("v", 1, 2, "c"),
              C("w", 1, 0, None), C("w", 1, 2, "c"), C("w", 2, 2, "c"))
    modes = shell.axial_correction_modes(coords)
    basis = shell_basis(L, coords).with_auxiliary(axial_correction_shapes(modes, L))
    N, K = len(coords), len(modes)
    rng = np.random.default_rng(3)
    zv = np.r_[rng.normal(size=N) * 1e-3, np.zeros(N), rng.normal(size=K) * 1e-5]
    for xe in (0.0, L):
        term = shell.ShellEndSprings(R, 1e3, 1e2, xe)
        a = integrate(term, basis, {}).evaluate(zv)
        b = integrate_density(term.expr, basis, {}, x_end=xe).evaluate(zv)
        assert a == pytest.approx(b, rel=1e-12) and a > 0
