"""Collocation of periodic orbits: closed forms, finite differences, mesh handling."""
import numpy as np
import pytest

from casfsi.continuation.collocation import CollocationBasis, PeriodicProblem, newton
from studies.benchmarks._common import oscillator


@pytest.fixture(scope="module")
def linear():
    """Forced linear oscillator x'' + 2ζx' + x = F cos Ωt (α = 0)."""
    return oscillator("duffing", zeta=0.05, alpha=0.0, F=0.1, Omega=1.2)


def closed_form_amplitude(zeta, F, Om):
    return F / np.sqrt((1 - Om ** 2) ** 2 + (2 * zeta * Om) ** 2)


@pytest.mark.parametrize("ncol", [2, 3, 4, 5, 7])
def test_gauss_basis_integrates_and_differentiates_polynomials(ncol):
    b = CollocationBasis.make(ncol)
    # Gauss-Legendre with ncol points is exact for degree 2 ncol - 1: rounding only
    assert np.sum(b.w * b.z ** (2 * ncol - 1)) == pytest.approx(1 / (2 * ncol), rel=1e-13)
    # interpolation of ζ^ncol on ncol+1 nodes is exact; its derivative at z_c too
    vals = b.nodes ** ncol
    np.testing.assert_allclose(b.L @ vals, b.z ** ncol, atol=1e-13)
    np.testing.assert_allclose(b.D @ vals, ncol * b.z ** (ncol - 1), atol=1e-11)
    assert b.dm @ vals == pytest.approx(np.prod(np.arange(1, ncol + 1)), rel=1e-9)


def test_bad_settings_raise(linear):
    with pytest.raises(ValueError, match="ncol must be in 2..7"):
        PeriodicProblem(linear, "Omega", ntst=10, ncol=8)
    with pytest.raises(ValueError, match="unknown parameter"):
        PeriodicProblem(linear, "nope", ntst=10)
    with pytest.raises(ValueError, match="period_multiple"):
        PeriodicProblem(linear, "Omega", ntst=10, period_multiple=0)


@pytest.mark.parametrize("Om", [0.5, 1.0, 1.7])
def test_forced_linear_amplitude_closed_form(linear, Om):
    prob = PeriodicProblem(linear, "Omega", ntst=40, ncol=4)
    u, ok, it = newton(prob, prob.harmonic_guess(Om, {"x": 0.1}), Om)
    assert ok and it <= 3  # linear problem: one Newton step, one to confirm
    amp = prob.record(u, Om)["amplitude"]["x"]
    # collocation error ~ h^8 with h = 1/40 (≈1e-12 relative); max polishing to rounding
    assert amp == pytest.approx(closed_form_amplitude(0.05, 0.1, Om), rel=1e-9)
    # the phase too: x(0) = A cos(−φ), tan φ = 2ζΩ/(1−Ω²)
    phi = np.arctan2(2 * 0.05 * Om, 1 - Om ** 2)
    assert prob.states(u)[0, 0] == pytest.approx(amp * np.cos(phi), abs=1e-10)


def test_jacobian_against_central_differences(linear):
    duff = oscillator("duffing", alpha=1.0, F=0.3)
    for param in ("Omega", "F"):
        prob = PeriodicProblem(duff, param, ntst=12, ncol=3)
        lam = prob.params(0)[duff.param_index(param)] * 0 + (1.3 if param == "Omega" else 0.3)
        rng = np.random.default_rng(1)
        u = 0.3 * rng.normal(size=prob.n)
        Fu, Flam = prob.jacobian(u, lam)
        h = 1e-6
        v = rng.normal(size=prob.n)
        fd = (prob.residual(u + h * v, lam) - prob.residual(u - h * v, lam)) / (2 * h)
        # central differences, step 1e-6 on O(1) residuals: error ~1e-9; assert 1e-7
        np.testing.assert_allclose(Fu @ v, fd, atol=1e-7)
        fdl = (prob.residual(u, lam + h) - prob.residual(u, lam - h)) / (2 * h)
        np.testing.assert_allclose(Flam, fdl, atol=1e-7)


def test_remesh_interpolates_orbit(linear):
    prob = PeriodicProblem(linear, "Omega", ntst=30, ncol=4)
    u, ok, _ = newton(prob, prob.harmonic_guess(1.2, {"x": 0.1}), 1.2)
    mesh = np.linspace(0, 1, 31) ** 1.3
    u2 = prob.remesh(u, mesh)
    # the interpolated orbit already solves the collocation equations to ~h^5 (interpolation)
    assert np.max(np.abs(prob.residual(u2, 1.2))) < 1e-6
    u3, ok, _ = newton(prob, u2, 1.2)
    assert ok
    amp = prob.record(u3, 1.2)["amplitude"]["x"]
    # graded mesh, largest h ≈ 1.3/30: collocation error ~ (2π h)^8/8! ≈ 1e-9; assert 1e-8
    assert amp == pytest.approx(closed_form_amplitude(0.05, 0.1, 1.2), rel=1e-8)


def test_equidistribution_concentrates_mesh_on_sharp_features():
    """A stiff relaxation-like forced orbit: the adapted mesh is finer where x changes fast."""
    duff = oscillator("duffing", zeta=0.05, alpha=1.0, F=2.0, Omega=0.3)

    def orbit_at_F2(ntst):
        prob = PeriodicProblem(duff, "F", ntst=ntst, ncol=4)
        u = prob.harmonic_guess(0.0, {"x": 0.0})
        # reach F = 2 by natural continuation in F (small steps, Newton each)
        for F in np.linspace(0.1, 2.0, 20):
            u, ok, _ = newton(prob, u, F)
            assert ok
        return prob, u

    prob, u = orbit_at_F2(40)
    e = prob.error_density(u)
    assert np.ptp(e) > 1.0  # the premise: the error density varies along this orbit
    mesh = prob.equidistributed_mesh(u)
    h = np.diff(mesh)
    # after equidistribution, ∫ e dτ per interval is more uniform than on the uniform mesh
    # (measured: its spread drops to 0.16 of the uniform mesh's)
    x0_uniform = prob.states(u)[0]
    u2 = prob.remesh(u, mesh)
    e2 = prob.error_density(u2)
    assert np.std(e2 * h) < 0.5 * np.std(e * prob.h[0])
    u3, ok, _ = newton(prob, u2, 2.0)
    assert ok
    # and the orbit is more accurate for the same 40 intervals: the state at t = 0 against
    # a 160-interval reference (whose own error is (1/4)^8 smaller): measured 4.2e-8 on the
    # uniform mesh, 2.0e-8 adapted
    fine, uf = orbit_at_F2(160)
    x0_ref = fine.states(uf)[0]
    err_uniform = np.max(np.abs(x0_uniform - x0_ref))
    err_adapted = np.max(np.abs(prob.states(u3)[0] - x0_ref))
    assert err_adapted < 0.7 * err_uniform


def test_casadi_residual_equals_compiled_residual():
    duff = oscillator("duffing", alpha=1.0, F=0.3)
    prob = PeriodicProblem(duff, "Omega", ntst=8, ncol=3)
    rng = np.random.default_rng(2)
    u = 0.3 * rng.normal(size=prob.n)
    fun = prob.casadi_residual()
    # the same kernels through an MX graph: equal to rounding
    np.testing.assert_allclose(np.asarray(fun(u, 1.1)).ravel(), prob.residual(u, 1.1),
                               atol=1e-13)


def test_autonomous_residual_and_phase_condition():
    import casadi as ca
    from casfsi import System
    x, p = ca.SX.sym("x", 2), ca.SX.sym("p", 1)
    r2 = x[0] ** 2 + x[1] ** 2
    f = ca.vertcat(p[0] * x[0] - x[1] - x[0] * r2, x[0] + p[0] * x[1] - x[1] * r2)
    s = System.from_expr(f, x, p, param_names=["mu"], defaults=[0.25], labels=["x", "y"],
                         name="hopf_nf_c")
    prob = PeriodicProblem(s, "mu", ntst=10, ncol=4)
    tau = prob.node_times()
    exact = 0.5 * np.column_stack([np.cos(2 * np.pi * tau), np.sin(2 * np.pi * tau)])
    u = np.append(exact.ravel(), 2 * np.pi)
    prob.set_reference(u)
    # the exact orbit r = √μ = 0.5, T = 2π solves the discretisation up to the interpolation
    # error of cos/sin by quartics on h = 0.1 (measured 6e-6, vs O(1) for a wrong T); 1e-4
    assert np.max(np.abs(prob.residual(u, 0.25))) < 1e-4
    wrong = u.copy()
    wrong[-1] *= 1.1
    assert np.max(np.abs(prob.residual(wrong, 0.25))) > 1e-2
    shifted = prob.from_samples(tau[:-1] + 0.01, exact[:-1], T=2 * np.pi)
    # a delay δ = 0.01 violates ∫<x − x_ref, x_ref'> dτ = 0 by −2π r² sin(2πδ) (closed form);
    # the spline resampling and quartic derivative on h = 0.1 cost ~1 %; assert 5 %
    ph = prob.residual(shifted, 0.25)[-1]
    assert ph == pytest.approx(-2 * np.pi * 0.25 * np.sin(2 * np.pi * 0.01), rel=0.05)
    fun = prob.casadi_residual()
    np.testing.assert_allclose(np.asarray(fun(shifted, 0.25)).ravel(),
                               prob.residual(shifted, 0.25), atol=1e-12)


def test_mesh_adaptation_during_continuation_keeps_fold():
    from casfsi.continuation.core import ContinuationSettings
    from casfsi.continuation.periodic import frequency_response
    from casfsi.continuation.branch import PointKind
    duff = oscillator("duffing", zeta=0.05, alpha=1.0, F=0.1)
    st = ContinuationSettings(ds=0.01, ds_max=0.05, max_steps=600, locate_tol=1e-11)
    plain = frequency_response(duff, 0.5, 2.0, ntst=30, settings=st)
    adapted = frequency_response(duff, 0.5, 2.0, ntst=30, settings=st, adapt_every=3)
    assert adapted.branch.status == "left_range", adapted.branch.message
    assert np.max(np.abs(adapted.problem.mesh - np.linspace(0, 1, 31))) > 1e-4  # it moved
    f1 = sorted(sp.point.lam for sp in plain.branch.special if sp.kind is PointKind.LP)
    f2 = sorted(sp.point.lam for sp in adapted.branch.special if sp.kind is PointKind.LP)
    # both meshes resolve the orbit to ~h^8: folds agree to 1e-8 relative
    np.testing.assert_allclose(f1, f2, rtol=1e-8)


def test_orbit_from_simulation_is_the_attracting_orbit():
    from casfsi.continuation.periodic import orbit_from_simulation
    duff = oscillator("duffing", zeta=0.1, alpha=1.0, F=0.2, Omega=0.8)
    prob = PeriodicProblem(duff, "Omega", ntst=30, ncol=4)
    u_sim = orbit_from_simulation(prob, 0.8, [0.0, 0.0], periods=60)
    # transient decays like exp(−ζ t): after 59 periods (t ≈ 463) below 1e-18; the sampled
    # period already solves the collocation equations to their discretisation error
    assert np.max(np.abs(prob.residual(u_sim, 0.8))) < 1e-6
    u, ok, it = newton(prob, u_sim, 0.8)
    assert ok and it <= 3
    # CVODES at tol 1e-10: its global error after 460 time units is ~100 tol (measured 2e-8);
    # collocation at h^8 ≈ 1e-10: the same orbit to 1e-7
    np.testing.assert_allclose(u, u_sim, atol=1e-7)


def test_ipopt_corrector_follows_the_same_branch(linear):
    from casfsi.continuation.core import ContinuationSettings, Corrector, continue_branch
    prob = PeriodicProblem(linear, "Omega", ntst=20, ncol=4)
    st = ContinuationSettings(ds=0.05, ds_max=0.1, max_steps=4, corrector=Corrector.IPOPT,
                              newton_tol=1e-9)
    br = continue_branch(prob, prob.harmonic_guess(0.8, {"x": 0.1}), 0.8, st)
    assert len(br.points) >= 3, br.message
    for pt in br.points:
        # IPOPT stops at |F| ≤ 1e-9; times the conditioning of the collocation Jacobian
        # (~1e2) the orbit is good to ~1e-7 (measured 4e-7 relative); assert 2e-6
        assert pt.record["amplitude"]["x"] == pytest.approx(
            closed_form_amplitude(0.05, 0.1, pt.lam), rel=2e-6)


def _duffing_mx():
    """Duffing x'' + 2ζx' + x + αx³ = F cos Ωt written with MX symbols (as the large models)."""
    import casadi as ca
    from casfsi import System
    x, t, p = ca.MX.sym("x", 2), ca.MX.sym("t"), ca.MX.sym("p", 5)
    z, a, F, Om = p[0], p[1], p[2], p[3]
    acc = -2 * z * x[1] - x[0] - a * x[0] ** 3 + F * ca.cos(Om * t)
    return System.from_expr(ca.vertcat(x[1], acc), x, p, t,
                            param_names=["zeta", "alpha", "F", "Omega", "eps"],
                            defaults=[0.05, 1.0, 0.3, 2.0, 0.0], labels=["x", "v"],
                            forcing_parameter="Omega", name="duffing_mx", compile=False)


@pytest.mark.parametrize("param", ["Omega", "F"])
def test_mx_system_gives_the_sx_orbit_multipliers_and_jacobians(param):
    """The MX kernels (calls of rhs/jac_x/jac_p, chain rule written out) against the SX ones
    (rhs inlined, AD of the scalar graph): two independent derivations of the same equations."""
    from casfsi.continuation.collocation import is_mx
    sx = oscillator("duffing", alpha=1.0, F=0.3, Omega=2.0, compile=False)
    mx = _duffing_mx()
    assert is_mx(mx) and not is_mx(sx)
    lam = 2.0 if param == "Omega" else 0.3
    out = []
    for s in (sx, mx):
        prob = PeriodicProblem(s, param, ntst=20, ncol=4, compile=False)
        assert prob._jac_fun.is_a("MXFunction") is is_mx(s)
        u, ok, it = newton(prob, prob.harmonic_guess(lam, {"x": 0.1}), lam)
        assert ok
        Fu, Flam = prob.jacobian(u, lam)
        mu, _ = prob.multipliers(u, lam)
        out.append((u, np.sort_complex(mu), Fu.toarray(), Flam))
    (u1, mu1, J1, l1), (u2, mu2, J2, l2) = out
    # same equations evaluated in another order: agreement to rounding (~1e-14); assert 1e-10
    np.testing.assert_allclose(u2, u1, atol=1e-10)
    np.testing.assert_allclose(mu2, mu1, atol=1e-10)
    np.testing.assert_allclose(J2, J1, atol=1e-10)
    np.testing.assert_allclose(l2, l1, atol=1e-10)  # ∂/∂Ω exercises ∂f/∂t through T(Ω)


def test_mx_kernels_compile_and_call_the_system_functions():
    """Compiled MX kernels equal the in-memory ones; rhs and jac_x appear as call nodes."""
    import casadi as ca
    mx = _duffing_mx()
    mem = PeriodicProblem(mx, "Omega", ntst=6, ncol=3, compile=False)
    comp = PeriodicProblem(mx, "Omega", ntst=6, ncol=3, compile=True)
    calls = {mem._jac_fun.instruction_MX(k).which_function().name()
             for k in range(mem._jac_fun.n_instructions())
             if mem._jac_fun.instruction_id(k) == ca.OP_CALL}
    assert {"rhs", "jac_x", "jac_p", "rhs_t"} <= calls
    rng = np.random.default_rng(3)
    u = 0.3 * rng.normal(size=mem.n)
    # C vs CasADi's virtual machine, same operations: rounding; assert 1e-12
    np.testing.assert_allclose(comp.residual(u, 1.7), mem.residual(u, 1.7), atol=1e-12)
    np.testing.assert_allclose(comp.jacobian(u, 1.7)[0].toarray(),
                               mem.jacobian(u, 1.7)[0].toarray(), atol=1e-12)


@pytest.mark.slow
def test_shell_orbit_from_the_static_state_matches_cvodes():
    """shell-isotropic (MX backend, 102 states): the PeriodicProblem builds (kernels call the
    System's rhs/jac_x), one Newton solve from the loaded static state converges at the case
    Ω = 5.65 rad/s with the full pulsatile flow and pressure, and the orbit is the CVODES
    solution from its own x(0) (measured: collocation ntst 20 vs BDF 1e-8, w to 1.6e-7 m
    on amplitudes of 1.4e-3 m; ~1 min once compiled, ~10 min for the first compile)."""
    from casfsi import System
    from casfsi.commands.frc import rest_state
    from casfsi.continuation.collocation import is_mx
    from casfsi.continuation.periodic import orbit_from_rest
    from casfsi.dynamics.integrate import integrate
    s = System.from_case("shell-isotropic")
    assert is_mx(s) and s.n_states == 102
    p = s.defaults.copy()
    prob = PeriodicProblem(s, "flow.Omega", ntst=20, ncol=4, params=p)
    u0 = orbit_from_rest(prob, rest_state(s, p, "flow.ratio"))
    u, ok, it = newton(prob, u0, 5.65, tol=1e-10)
    assert ok and it <= 6   # measured 4 (quadratic convergence from the static state)
    X = prob.states(u)
    iw = [i for i, lab in enumerate(s.labels) if lab.startswith("w") and "_dot" not in lab]
    scale = np.max(np.abs(X[:, iw]))
    assert scale > 1e-4     # the pulsatile pressure deforms the wall (p_m amplitude ~ 4 kPa)
    T = prob.period(u, 5.65)
    tr = integrate(s, X[0], prob.node_times() * T, p=prob.params(5.65))
    assert tr.status == "ok", tr.message
    # collocation error ~ (h T ω)^8 on the slow modes with the fast in-plane modes
    # quasi-statically driven; BDF at rtol 1e-8: measured 1.2e-4 relative; assert 1e-3
    np.testing.assert_allclose(np.asarray(tr.x)[:, iw], X[:, iw], atol=1e-3 * scale)
