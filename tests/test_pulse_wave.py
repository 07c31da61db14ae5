"""Pulse-wave propagation (docs/physics.md §7): the checks listed there, on reduced bases.

Independent references: scipy.integrate.quad and scipy.special.iv/ivp (not the scaled Bessel
ratios nor the Gauss rule of the implementation), numpy evaluations of the travelling series
(casfsi.physics.waveforms), the uniform-U closed forms of docs/physics.md §4.1, and the §4–§6 System
(wave_speed = "infinite").
"""
import dataclasses
import math
from collections import namedtuple

import casadi as ca
import numpy as np
import pytest
from scipy.integrate import quad
from scipy.special import iv, ivp

from casfsi import load_case
from casfsi.model.lagrange import model_from_case, system_from_case
from casfsi.physics import pulse_wave as pw
from casfsi.physics import shell_fluid as sf
from casfsi.physics.waveforms import fourier, fourier_dt, travelling_expr

C = namedtuple("C", "field m n family")
L, R, RHO = 0.18, 0.015, 1050.0
#: reduced dacron-pulsewave basis: axisymmetric w, u and one n = 2 group
SMALL = {"basis.w": [{"m": [1, 2, 3, 4], "n": [0]}, {"m": [1, 2], "n": [2], "family": "c"}],
         "basis.u": [{"m": [1, 2], "n": [0]}, {"m": [1], "n": [2], "family": "c"}],
         "basis.v": [{"m": [1], "n": [2], "family": "c"}]}


def _case(**extra):
    ov = dict(SMALL)
    ov.update({k.replace("__", "."): v for k, v in extra.items()})
    return load_case("dacron-pulsewave", ov)


def _numeric_P(model, values, t):
    """Placeholder map of a model with numbers: parameters from ``values`` (defaults
    otherwise), signals U(0, t), U̇(0, t), p_m(0, t), t from the numpy series."""
    case = model.case
    P = dict(zip(model.param_names, model.defaults))
    P.update(values)
    mean, a, b = pw.flow_series(case, P)
    Om = P["flow.Omega"]
    pm, ap, bp = pw.pressure_series(case, P)
    sig = {"U": float(fourier(t, mean, a, b, Om)), "U_dot": float(fourier_dt(t, a, b, Om)),
           "p_m": float(fourier(t, pm, ap, bp, Om)), "t": t}
    return {**{k: ca.SX(v) for k, v in P.items()}, **{k: ca.SX(v) for k, v in sig.items()}}


def _model(case):
    m = model_from_case(case)
    m.case = case
    return m


def _value(expr):
    return np.array(ca.evalf(expr)).ravel()


@pytest.fixture(scope="module")
def wave_model():
    return _model(_case(pulse_wave__flux_terms=True))


# ------------------------------------------------------------------ waves and quadrature
def test_delta_series_is_the_travelling_difference_and_exactly_zero_without_waves():
    a, b, Om, c0 = [0.15, -0.07], [0.22, 0.19], 225.0, 3.6
    for x, t in [(0.03, 0.011), (0.17, 0.4), (0.36, 1.3)]:
        ref = float(fourier(t - x / c0, 0.0, a, b, Om)) - float(fourier(t, 0.0, a, b, Om))
        assert float(ca.evalf(pw.delta_series(x, t, c0, a, b, Om))) == pytest.approx(
            ref, rel=1e-12, abs=1e-15)
        assert float(ca.evalf(pw.delta_series(x, t, math.inf, a, b, Om))) == 0.0
    # no cancellation for huge c0: first order in x/c0 to 1e-9 relative
    d = float(ca.evalf(pw.delta_series(0.1, 0.2, 1e12, [1.0], [0.0], 2.0)))
    assert d == pytest.approx(2.0 * 0.1 / 1e12 * math.sin(2.0 * 0.2), rel=1e-9)


def test_gauss_nodes_reproduce_the_uniform_closed_forms():
    coords = (C("w", 1, 0, None), C("w", 2, 0, None), C("w", 5, 0, None), C("w", 1, 2, "c"),
              C("w", 4, 2, "c"), C("u", 1, 0, None))
    x, w = pw.wave_quadrature(L, 5, 1)
    pairs, Bg, Kg = pw.wall_node_matrices(coords, x, w, RHO, L, R)
    A1 = sf.gyroscopic_matrix(coords, RHO, L, R)
    K1 = sf.flow_stiffness(coords, RHO, L, R)
    B = np.zeros((6, 6))
    K = np.zeros((6, 6))
    for r, (k, l) in enumerate(pairs):
        B[k, l], K[k, l] = Bg[r].sum(), Kg[r].sum()
    scale = np.abs(A1).max()
    assert np.abs(B - A1).max() <= 1e-12 * scale        # antisymmetric for uniform U
    assert np.abs(K - K1).max() <= 1e-12 * np.abs(K1).max()


@pytest.mark.parametrize("phase", [0.5, 11.25, pw.PHASE_MAX])
def test_gauss_nodes_integrate_travelling_integrands_to_rounding(phase):
    """U(x)² harmonics 2κ with N κ L = phase (the bound of the rule) times mode products."""
    m_max = 6
    x, w = pw.wave_quadrature(L, m_max, 1, pw.PHASE_MAX)
    kap = phase / L
    lk, ll = 6 * np.pi / L, 5 * np.pi / L
    f = lambda s: np.cos(2 * kap * s + 0.3) * np.sin(lk * s) * np.cos(ll * s)
    ref = quad(f, 0.0, L, limit=400, epsabs=1e-15, epsrel=1e-13)[0]
    assert w @ f(x) == pytest.approx(ref, abs=1e-13 * L)


def test_lommel_integrals_and_section_integrals_vs_quadrature():
    coords = (C("w", 1, 0, None), C("w", 3, 0, None), C("w", 2, 2, "c"), C("w", 5, 2, "c"),
              C("w", 1, 4, "s"))
    pairs, S = pw.lommel_matrix(coords, L, R)
    assert len(pairs) == 2 * 2 + 2 * 2 + 1            # blocks (n=0), (n=2, c), (n=4, s)
    for (k, l), v in zip(pairs, S):
        a, b, n = coords[k].m * np.pi / L, coords[l].m * np.pi / L, coords[k].n
        ref = quad(lambda r: iv(n, a * r) * iv(n, b * r) * r, 0.0, R, epsrel=1e-13)[0] / (
            ivp(n, a * R) * ivp(n, b * R))
        assert v == pytest.approx(ref, rel=1e-11)
    J = pw.section_integrals(coords, L, R)
    for k, c in enumerate(coords):
        a = c.m * np.pi / L
        ref = quad(lambda r: iv(c.n, a * r) * r, 0.0, R, epsrel=1e-13)[0] / ivp(c.n, a * R)
        assert J[k] == pytest.approx(ref, rel=1e-11)
    assert J[0] == pytest.approx(R / (np.pi / L), rel=1e-14)      # R/λ for n = 0


# ------------------------------------------------------------------ no-wave limit
def _with_speed(terms, c0):
    out = []
    for t in terms:
        src = dataclasses.replace(t.source, c0=c0)
        out.append(dataclasses.replace(t, source=src))
    return out


def test_every_addition_vanishes_identically_for_infinite_speed(wave_model):
    """docs/physics.md §7 checks: c0 = ∞ makes every §7 term exactly 0 (values, not tolerances)."""
    m = wave_model
    terms = [t for _, t in m.direct] + list(m.forces)
    names = {type(t).__name__ for t in terms}
    assert names == {"TravellingWallFluid", "InletOutletGyroscopic", "PulseWaveLoads",
                     "TravellingPressure", "TravellingViscousLoads", "FluxPotential",
                     "FluxForces"}
    rng = np.random.default_rng(3)
    q, qd = ca.DM(rng.normal(size=m.n) * 1e-4), ca.DM(rng.normal(size=m.n) * 1e-2)
    for t in (0.0, 0.37):
        P = _numeric_P(m, {"flow.Omega": 225.0}, t)
        for term in _with_speed(terms, math.inf):
            e = term.force(m.coords, q, qd, P) if term.domain == "force" \
                else term.modal_expr(m.coords, q, qd, P)
            assert np.all(_value(e) == 0.0), type(term).__name__
        for term in terms:                            # and they are not trivially 0
            e = term.force(m.coords, q, qd, P) if term.domain == "force" \
                else term.modal_expr(m.coords, q, qd, P)
            assert np.abs(_value(e)).max() > 0.0, type(term).__name__


def test_infinite_speed_system_is_the_no_propagation_model_term_by_term():
    m_inf = model_from_case(_case(flow__wave_speed="infinite"))
    m_fin = model_from_case(_case())
    assert m_inf.direct == [] and m_inf.forces == [] and m_inf.pulse_wave is None
    # the §4–§6 polynomial terms are identical: the §7 terms only add
    for role, poly in m_inf.polys.items():
        other = m_fin.polys[role]
        assert len(poly.groups) == len(other.groups)
        for g, h in zip(poly.groups, other.groups):
            assert g.table == h.table


@pytest.fixture(scope="module")
def systems():
    s_inf = system_from_case(_case(flow__wave_speed="infinite"), compile=False)
    s_w = system_from_case(_case(), compile=False)
    return s_inf, s_w


def test_residuals_at_1e9_agree_with_infinite_and_converge_like_one_over_c0(systems):
    s_inf, s_w = systems
    assert s_w.meta["pulse_wave"]["x_nodes"] > 0
    rng = np.random.default_rng(0)
    x = rng.normal(size=s_inf.n_states) * 1e-4
    trend = []
    for c0 in (1e3, 1e5, 1e7, 1e9):
        rel = 0.0
        for t in (0.0, 0.31, 0.77):
            fi = s_inf.f(t, x, s_inf.params({}))
            fw = s_w.f(t, x, s_w.params({"flow.wave_speed": c0}))
            rel = max(rel, np.linalg.norm(fw - fi) / np.linalg.norm(fi))
        trend.append(rel * c0)
    assert trend[-1] / 1e9 <= 1e-9                       # heart rate Ω = 6.58 rad/s
    # first order in 1/c0: rel·c0 settles to a constant (the trend reported in the PR)
    assert trend[-1] == pytest.approx(trend[-2], rel=1e-4)
    assert trend[1] == pytest.approx(trend[-1], rel=1e-3)


# ------------------------------------------------------------------ §7.2 structure
def test_symmetric_part_of_B_enters_only_through_B_dot(wave_model):
    """AD of q̇ᵀB(t)q − ½qᵀK(t)q gives −(B − Bᵀ)q̇ − Ḃq − ΔK q, with B, K from the per-node
    matrices (pair form, not the block fields of the term) and Ḃ by central differences."""
    m = wave_model
    term = next(t for _, t in m.direct if isinstance(t, pw.TravellingWallFluid))
    coords = m.coords
    pairs, Bg, Kg = pw.wall_node_matrices(coords, term.x, term.w, RHO, L, R)
    q, qd, ts = ca.SX.sym("q", m.n), ca.SX.sym("qd", m.n), ca.SX.sym("t")
    Pn = _numeric_P(m, {"flow.Omega": 225.0, "flow.wave_speed": 3.6}, 0.0)
    case = m.case
    mean, a, b = 0.1458, [0.14994], [0.22103]
    U0 = travelling_expr(ts, 0.0, math.inf, mean, a, b, 225.0)
    P = dict(Pn, t=ts, U=U0)
    Lag = term.modal_expr(coords, q, qd, P)
    g = ca.gradient(Lag, qd)
    F = ca.gradient(Lag, q) - ca.mtimes(ca.jacobian(g, q), qd) - ca.jacobian(g, ts)
    Ffun = ca.Function("F", [q, qd, ts], [F])
    rng = np.random.default_rng(1)
    qv, qdv = rng.normal(size=m.n), rng.normal(size=m.n)

    def mats(t):
        Ux = np.array([fourier(t - x / 3.6, mean, a, b, 225.0) for x in term.x])
        U0v = fourier(t, mean, a, b, 225.0)
        B, K = np.zeros((m.n, m.n)), np.zeros((m.n, m.n))
        for r, (k, l) in enumerate(pairs):
            B[k, l] = Bg[r] @ (Ux - U0v)
            K[k, l] = Kg[r] @ (Ux**2 - U0v**2)
        return B, K

    t0, h = 0.013, 1e-6
    B, K = mats(t0)
    Bdot = (mats(t0 + h)[0] - mats(t0 - h)[0]) / (2 * h)
    assert np.abs(B - B.T).max() > 0.1 * np.abs(B).max()     # not antisymmetric any more
    ref = -(B - B.T) @ qdv - Bdot @ qv - K @ qv
    got = np.array(Ffun(qv, qdv, t0)).ravel()
    assert np.allclose(got, ref, rtol=1e-6, atol=1e-7 * np.abs(ref).max())


# ------------------------------------------------------------------ §7.3 and §7.4
def test_inlet_outlet_energy_has_the_published_time_factor(wave_model):
    m = wave_model
    term = next(t for _, t in m.direct if isinstance(t, pw.InletOutletGyroscopic))
    q, qd = ca.SX.sym("q", m.n), ca.SX.sym("qd", m.n)
    base = sum(term.coef[r] * q[k] * qd[l] for r, (k, l) in enumerate(term.pairs))
    U_P, Om, c0 = 0.3, 225.0, 3.6
    rng = np.random.default_rng(2)
    qv, qdv = rng.normal(size=m.n), rng.normal(size=m.n)
    bval = float(ca.Function("b", [q, qd], [base])(qv, qdv))
    for t in (0.0, 0.004, 0.0151):
        P = _numeric_P(m, {"flow.Omega": Om, "flow.wave_speed": c0, "flow.a_v[1]": U_P,
                           "flow.b_v[1]": 0.0}, t)
        E = float(ca.Function("E", [q, qd], [term.modal_expr(m.coords, q, qd, P)])(qv, qdv))
        published = -U_P * (math.cos(Om * t) - math.cos(Om * (t - 2 * L / c0)))
        assert E / bval == pytest.approx(published, rel=1e-12)
    # symmetric S: E_G,io contributes only ½ Ġ_io q (no q̇ term)
    S = np.zeros((m.n, m.n))
    for r, (k, l) in enumerate(term.pairs):
        S[k, l] = term.coef[r]
    assert np.allclose(S, S.T, rtol=1e-13, atol=0.0)


def test_pulse_wave_loads_only_n0_w_and_match_quadrature(wave_model):
    m = wave_model
    term = next(t for _, t in m.direct if isinstance(t, pw.PulseWaveLoads))
    q = ca.SX.sym("q", m.n)
    Om, c0, t = 225.0, 3.6, 0.0123
    P = _numeric_P(m, {"flow.Omega": Om, "flow.wave_speed": c0}, t)
    Q = _value(ca.gradient(term.modal_expr(m.coords, q, ca.SX.zeros(m.n), P), q))
    mean, a, b = 0.1458, [0.14994], [0.22103]
    U = lambda x: fourier(t - x / c0, mean, a, b, Om)
    Ux = lambda x: -(fourier(t - x / c0 + 1e-7, mean, a, b, Om) -
                     fourier(t - x / c0 - 1e-7, mean, a, b, Om)) / (2e-7 * c0)
    Uxt = lambda x: (a[0] * Om**2 * math.cos(Om * (t - x / c0)) +
                     b[0] * Om**2 * math.sin(Om * (t - x / c0))) / c0
    for k, c in enumerate(m.coords):
        if c.field != "w" or c.n != 0:
            assert Q[k] == 0.0, c
            continue
        lam = c.m * np.pi / L
        ref = -RHO * 2 * np.pi * R / lam * quad(lambda x: U(x) * Ux(x) * np.cos(lam * x),
                                                0, L, epsrel=1e-12)[0] + \
            RHO * 2 * np.pi * R / lam**2 * quad(lambda x: Uxt(x) * np.sin(lam * x), 0, L,
                                                epsrel=1e-12)[0]
        assert Q[k] == pytest.approx(ref, rel=1e-6)
        assert abs(Q[k]) > 0.0


def test_travelling_pressure_and_viscous_pressure_drop_forms_vs_quadrature(wave_model):
    m = wave_model
    Om, c0, t = 225.0, 3.6, 0.021
    q = ca.SX.sym("q", m.n)
    P = _numeric_P(m, {"flow.Omega": Om, "flow.wave_speed": c0}, t)
    press = next(tt for _, tt in m.direct if isinstance(tt, pw.TravellingPressure))
    Q = _value(ca.gradient(press.modal_expr(m.coords, q, ca.SX.zeros(m.n), P), q))
    dp = lambda x: fourier(t - x / c0, 0.0, [-840.7], [3700.1], Om) - \
        fourier(t, 0.0, [-840.7], [3700.1], Om)
    for k, c in enumerate(m.coords):
        lam = c.m * np.pi / L
        ref = 2 * np.pi * R * quad(lambda x: dp(x) * np.sin(lam * x), 0, L)[0] \
            if (c.field == "w" and c.n == 0) else 0.0
        assert Q[k] == pytest.approx(ref, rel=1e-9, abs=1e-9)
    # integral form ρ ∫_x^{L/2} g dξ: its kernel vs a double quadrature, g = linear + wave
    basis = m.basis
    x, w = pw.quadrature_of_case(m.case)
    Kint = pw.pressure_drop_kernel(basis, x, w, R, "integral")
    g = lambda s: 1.0 + 3.0 * s + np.cos(9.0 * s)
    for k, c in enumerate(m.coords):
        if c.field != "w" or c.n != 0:
            assert not np.any(Kint[k])
            continue
        lam = c.m * np.pi / L
        Pint = lambda s: quad(g, s, 0.5 * L)[0]
        ref = 2 * np.pi * R * quad(lambda s: Pint(s) * np.sin(lam * s), 0, L, epsrel=1e-11)[0]
        assert Kint[k] @ g(x) == pytest.approx(ref, rel=1e-9)


def test_follower_pressure_with_waves_is_refused():
    with pytest.raises(NotImplementedError, match="follower"):
        model_from_case(_case(pressure__follower=True))


# ------------------------------------------------------------------ phase lag in time
def _lag_system(c0):
    """dacron-pulsewave, pressure wave only (no flow, no viscous loads), 7 axisymmetric w
    modes, with the observables w(L/4), w(3L/4)."""
    ov = {"basis.w": [{"m": [1, 2, 3, 4, 5, 6, 7], "n": [0]}],
          "basis.u": [{"m": [1, 2], "n": [0]}], "basis.v": [{"m": [1], "n": [2], "family": "c"}],
          "flow.U": 0.0, "flow.a_v": [0.0], "flow.b_v": [0.0], "viscous": None,
          "flow.wave_speed": c0}
    return system_from_case(load_case("dacron-pulsewave", ov), compile=False,
                            observables=[(L / 4, 0.0), (3 * L / 4, 0.0)])


def _wrap(lag):
    lag = lag % (2 * np.pi)
    return lag - 2 * np.pi if lag > np.pi else lag


def _lag_of_response(c0):
    """Phase lag (rad) of the fundamental of w(3L/4) behind w(L/4) over one settled period
    (CVODES) of :func:`_lag_system`, and Ω (rad/s)."""
    from casfsi.dynamics.integrate import simulate
    s = _lag_system(c0)
    # transient: the slowest mode (ω ≈ 225 rad/s, ζ = 0.1) decays by e^-10 in 0.5 period
    tr = simulate(s, None, None, periods=1, transient=0.5, samples_per_period=32)
    assert tr.status == "ok"
    ph = [np.angle(np.fft.rfft([s.observe(name, t, x) for t, x in zip(tr.t[:-1],
                                                                      tr.x[:-1])])[1])
          for name in s.observables]
    return _wrap(ph[0] - ph[1]), s.defaults[s.param_index("flow.Omega")]


def _linear_lag(c0):
    """The same lag by another route: the equations linearized about the mean static state
    (scipy root of f with the pressure harmonic off) and solved in the frequency domain,
    x̂ = (iΩ − ∂f/∂x)⁻¹ b̂, b̂ the fundamental of f(t, x_s) (numpy FFT of 64 samples)."""
    import scipy.optimize as so
    s = _lag_system(c0)
    p = s.defaults
    Om = p[s.param_index("flow.Omega")]
    pm = s.params({"pressure.a_p[1]": 0.0, "pressure.b_p[1]": 0.0})
    xs = so.root(lambda y: np.asarray(s.f(0.0, y, pm)).ravel(), np.zeros(s.n_states),
                 jac=lambda y: np.asarray(s.dfdx(0.0, y, pm)), method="hybr").x
    ts = np.arange(64) * 2 * np.pi / (64 * Om)
    b1 = np.fft.fft([np.asarray(s.f(t, xs, p)).ravel() for t in ts], axis=0)[1] / 32
    xh = np.linalg.solve(1j * Om * np.eye(s.n_states) - np.asarray(s.dfdx(0.0, xs, p)), b1)
    zero = np.zeros(s.n_states)
    w = [s.observe(n, 0.0, xh.real) - s.observe(n, 0.0, zero)
         + 1j * (s.observe(n, 0.0, xh.imag) - s.observe(n, 0.0, zero)) for n in s.observables]
    return _wrap(np.angle(w[0]) - np.angle(w[1]))


def test_radial_response_lags_by_the_wave_travel_time():
    """At the heart rate (Ω = 6.58 rad/s, quasi-static) w(3L/4) lags w(L/4) by about the
    travel time of the pressure wave over L/2, Ω L/(2 c0) = 0.1645 rad at c0 = 3.6 m/s;
    exactly 0 without propagation."""
    lag, Om = _lag_of_response(3.6)
    # the number: the frequency-domain solution of the linearized model. Their difference
    # is the left transient (e^-10 ≈ 5e-5 relative), the cubic terms' correction to the
    # fundamental ((w/R)² ~ 1e-4 at w ≈ 0.5 h) and CVODES at its default 1e-8: assert 1e-3
    # (measured 2.6e-5)
    assert lag == pytest.approx(_linear_lag(3.6), rel=1e-3)
    # the physics: the travel time to first order; the 7 truncated modes and the immovable
    # ends filter the travelling load (the linear solve gives 1.045 times the travel time)
    assert lag == pytest.approx(Om * L / (2 * 3.6), rel=0.1)
    assert _lag_of_response("infinite")[0] == pytest.approx(0.0, abs=1e-9)


def test_heart_rate_conversions():
    assert pw.bpm(2 * math.pi) == pytest.approx(60.0, rel=1e-15)
    assert pw.omega_from_bpm(62.8) == pytest.approx(6.5764, abs=1e-4)   # docs/physics.md §10 Ω₀
    assert np.allclose(pw.bpm(pw.omega_from_bpm(np.array([55.0, 200.0]))), [55.0, 200.0])


def test_mx_backend_equals_sx_backend_with_all_terms():
    """The MX backend evaluates and differentiates the §7 terms in MX (tables as matrix
    products); same f, ∂f/∂x, ∂f/∂p as the SX backend (flux terms on)."""
    case = _case(pulse_wave__flux_terms=True)
    s_sx = system_from_case(case, compile=False, backend="sx")
    s_mx = system_from_case(case, compile=False, backend="mx")
    rng = np.random.default_rng(5)
    x = rng.normal(size=s_sx.n_states) * 1e-4
    p = s_sx.params({"flow.Omega": 225.0, "flow.wave_speed": 3.6})
    for t in (0.0, 0.0123):
        for fn in ("f", "dfdx", "dfdp"):
            a, b = getattr(s_sx, fn)(t, x, p), getattr(s_mx, fn)(t, x, p)
            assert np.abs(a - b).max() <= 1e-13 * np.abs(a).max(), fn


def test_velocity_scale_is_a_runtime_factor_on_the_whole_travelling_flow():
    """flow.velocity_scale = 2 (runtime) equals Ū, a_v, b_v doubled in the file."""
    s1 = system_from_case(_case(flow__velocity_scale=1.0), compile=False)
    s2 = system_from_case(_case(flow__U=2 * 0.1458, flow__a_v=[2 * 0.14994],
                                flow__b_v=[2 * 0.22103]), compile=False)
    assert "flow.velocity_scale" in s1.param_names
    assert "flow.velocity_scale" not in s2.param_names
    rng = np.random.default_rng(7)
    x = rng.normal(size=s1.n_states) * 1e-4
    common = {"flow.Omega": 225.0, "flow.wave_speed": 3.6}
    for t in (0.0, 0.0171):
        a = s1.f(t, x, s1.params(dict(common, **{"flow.velocity_scale": 2.0})))
        b = s2.f(t, x, s2.params(common))
        assert np.abs(a - b).max() <= 1e-12 * np.abs(b).max()
        assert np.abs(a - s1.f(t, x, s1.params(common))).max() > 1e-6 * np.abs(b).max()
