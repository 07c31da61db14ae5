"""CVODES integration: closed forms, conservation laws, reuse, failures, Trajectory I/O."""
import json

import casadi as ca
import numpy as np
import pytest

from casfsi import System
from casfsi.dynamics import (IntegratorSettings, Trajectory, integrate, integrator_for,
                             simulate)
from casfsi.dynamics.examples import duffing, linear_oscillator

TIGHT = IntegratorSettings(rtol=1e-11, atol=1e-13)


@pytest.fixture(scope="module")
def linear():
    return linear_oscillator()


def linear_closed_form(s, t):
    """x(t) of x'' + 2ζω0 x' + ω0² x = F cos Ωt with x(0) = x'(0) = 0."""
    z, w0, F, Om = s.defaults
    H = F / (w0 ** 2 - Om ** 2 + 2j * z * w0 * Om)
    xp, vp = np.real(H * np.exp(1j * Om * t)), np.real(1j * Om * H * np.exp(1j * Om * t))
    wd = w0 * np.sqrt(1 - z ** 2)
    A = -np.real(H)
    B = (-np.real(1j * Om * H) + z * w0 * A) / wd
    e = np.exp(-z * w0 * t)
    xh = e * (A * np.cos(wd * t) + B * np.sin(wd * t))
    vh = e * ((-z * w0 * A + B * wd) * np.cos(wd * t) + (-z * w0 * B - A * wd) * np.sin(wd * t))
    return xp + xh, vp + vh


@pytest.mark.parametrize("method", ["bdf", "adams"])
def test_linear_oscillator_closed_form(linear, method):
    st = IntegratorSettings(method=method, rtol=1e-10, atol=1e-12)
    tr = simulate(linear, [0.0, 0.0], periods=20, samples_per_period=32, settings=st)
    x, v = linear_closed_form(linear, tr.t)
    assert tr.ok and tr.x.shape == (641, 2)
    # local tolerance 1e-10 over ~7000 steps of a damped (non-accumulating) oscillator: the
    # global error measured is ~1e-9 (BDF) / 1e-10 (Adams); assert 1e-7, i.e. 1e3 x rtol
    np.testing.assert_allclose(tr["x"], x, atol=1e-7)
    np.testing.assert_allclose(tr["xd"], v, atol=1e-7)
    # tolerances are stated in the result
    assert tr.tolerances == {"rtol": 1e-10, "atol": 1e-12}


def test_error_shrinks_with_tolerance(linear):
    errs = []
    for tol in (1e-6, 1e-9):
        tr = simulate(linear, [0.0, 0.0], periods=5, samples_per_period=8,
                      settings=IntegratorSettings(rtol=tol, atol=tol * 1e-2))
        errs.append(np.max(np.abs(tr["x"] - linear_closed_form(linear, tr.t)[0])))
    # three decades of tolerance: the error must drop by at least two decades
    assert errs[1] < 1e-2 * errs[0]


@pytest.mark.parametrize("method", ["bdf", "adams"])
def test_undamped_duffing_conserves_energy(method):
    s = duffing(zeta=0.0, F=0.0)
    st = IntegratorSettings(method=method, rtol=1e-12, atol=1e-14)
    tr = simulate(s, [1.5, 0.0], duration=50.0, dt=0.05, settings=st)
    from casfsi.dynamics.spectra import signal
    E = signal(tr, "energy", s)
    E0 = 0.5 * 1.5 ** 2 + 0.25 * 1.5 ** 4
    assert E[0] == pytest.approx(E0, rel=1e-15)
    # ~10 oscillations, local tolerance 1e-12: drift measured ~1e-10; claim 1e-8 relative
    assert np.max(np.abs(E - E0)) / E0 < 1e-8


def test_chunked_and_nonuniform_grids_agree(linear):
    ref = simulate(linear, [0.1, 0.0], periods=4, samples_per_period=16, settings=TIGHT)
    chunked = simulate(linear, [0.1, 0.0], periods=4, samples_per_period=16,
                       settings=IntegratorSettings(rtol=1e-11, atol=1e-13, chunk=5))
    # restarting CVODES every 5 samples changes the steps, not the solution: both are within
    # ~1e-10 of the exact one; assert 1e-9
    np.testing.assert_allclose(chunked.x, ref.x, atol=1e-9)
    rng = np.random.default_rng(1)
    t = np.sort(np.concatenate([[0.0], rng.uniform(0.0, 20.0, 50)]))
    nonu = integrate(linear, [0.0, 0.0], t, settings=TIGHT)
    np.testing.assert_allclose(nonu["x"], linear_closed_form(linear, t)[0], atol=1e-9)


def test_integrator_is_built_once_and_reused(linear):
    a = integrator_for(linear, TIGHT)
    assert integrator_for(linear, IntegratorSettings(rtol=1e-11, atol=1e-13)) is a
    simulate(linear, [0.0, 0.0], periods=1, samples_per_period=16, settings=TIGHT)
    n_cached = len(a._cache)
    # another start state, parameter value and forcing frequency: same CasADi integrator
    simulate(linear, [1.0, 0.0], {"Omega": 2.1, "F": 0.2}, periods=1, samples_per_period=16,
             settings=TIGHT)
    assert len(a._cache) == n_cached


def test_transient_keeps_forcing_phase(linear):
    long = simulate(linear, [0.0, 0.0], periods=6, samples_per_period=4, settings=TIGHT)
    tail = simulate(linear, [0.0, 0.0], periods=2, samples_per_period=4, transient=4,
                    settings=TIGHT)
    assert tail.t[0] == pytest.approx(4 * linear.period(), rel=1e-14)
    # same solution, different restart points of CVODES: tolerance-level agreement
    np.testing.assert_allclose(tail.x, long.x[16:], atol=1e-9)


def test_blow_up_is_reported_not_raised():
    x = ca.SX.sym("x")
    s = System.from_expr(x ** 2, x, name="blowup")  # x = 1/(1 - t): singular at t = 1
    tr = integrate(s, [1.0], np.linspace(0.0, 2.0, 21),
                   settings=IntegratorSettings(rtol=1e-11, atol=1e-13, chunk=1,
                                               max_num_steps=2000))
    assert tr.status == "failed" and tr.message
    assert tr.t[-1] < 1.0 and tr.t.size == tr.x.shape[0]
    # the samples reached are right: x = 1/(1 - t); errors are amplified by dx(t)/dx0 = x²
    # (<= 100 here), rtol 1e-11 -> ~1e-8 relative; assert 1e-6
    np.testing.assert_allclose(tr.x[:, 0], 1.0 / (1.0 - tr.t), rtol=1e-6)


def test_bad_input_raises(linear):
    with pytest.raises(ValueError, match="rtol"):
        IntegratorSettings(rtol=0.0)
    with pytest.raises(ValueError, match="method"):
        IntegratorSettings(method="rk4")
    with pytest.raises(ValueError, match="x0 has 3 entries"):
        integrate(linear, [0.0, 0.0, 0.0], [0.0, 1.0])
    with pytest.raises(ValueError, match="strictly increasing"):
        integrate(linear, [0.0, 0.0], [0.0, 1.0, 1.0])
    with pytest.raises(ValueError, match="exactly one of"):
        simulate(linear, [0.0, 0.0])


def test_trajectory_save_load_and_summary(linear, tmp_path):
    tr = simulate(linear, [0.0, 0.0], periods=2, samples_per_period=8)
    path = tr.save(tmp_path / "tr.npz")
    back = Trajectory.load(path)
    assert np.array_equal(back.x, tr.x) and np.array_equal(back.t, tr.t)
    assert back.labels == tr.labels and back.params == tr.params
    assert back.settings == tr.settings and back.meta["period"] == tr.meta["period"]
    summ = json.loads(json.dumps(tr.summary()))
    assert summ["case"] == "linear_osc" and summ["n_states"] == 2
    assert summ["parameters"]["Omega"] == 1.3
    assert {"build_s", "wall_s", "cpu_s", "steps"} <= set(summ["timing"])
    assert summ["timing"]["steps"] == tr.stats["steps"] > 0


def test_cli_simulate_reports_the_frf_amplitude(tmp_path):
    from casfsi.cli import main
    out = tmp_path / "sim.json"
    assert main(["simulate", "example:linear_oscillator", "--periods", "16", "--transient", "150",
                 "--rtol", "1e-10", "--atol", "1e-12", "--json", str(out),
                 "--plot", str(tmp_path / "sim.png")]) == 0
    d = json.loads(out.read_text())
    z, w0, F, Om = 0.1, 2.0, 0.5, 1.3  # linear_oscillator defaults
    amp = F / abs(w0 ** 2 - Om ** 2 + 2j * z * w0 * Om)
    h = {e["label"]: e["amplitude"] for e in d["signals"]["x"]["harmonics"]}
    # on-bin harmonic of the steady state, integration error ~1e-10: assert 1e-8
    assert h["Ω"] == pytest.approx(amp, abs=1e-8)
    assert d["stroboscopic"]["period"] == 1 and d["case"] == "example:linear_oscillator"
    assert (tmp_path / "sim.png").stat().st_size > 10_000


def test_casfsi_and_scipy_bdf_agree_on_a_chain():
    from casfsi.dynamics.benchmark import run
    out = run(n_masses=4, periods=10, rtol=1e-8, atol=1e-10, samples_per_period=8)
    # both integrators at rtol 1e-8 against an Adams run at 1e-12 (a third, tighter run):
    # global errors measured ~1e-8; assert 1e-6 for each
    assert out["casfsi"]["status"] == "ok" and out["scipy_bdf"]["status"] == "ok"
    assert out["casfsi"]["max_error"] < 1e-6 and out["scipy_bdf"]["max_error"] < 1e-6
    assert out["n_states"] == 8 and out["casfsi"]["steps"] > 0
    # bookkeeping: steps are integrator steps, not output samples (10 periods x 8 = 81
    # samples); every step costs at least one f evaluation, and a BDF run factorizes
    for name in ("casfsi", "scipy_bdf"):
        run_ = out[name]
        assert run_["rhs_evals"] >= run_["steps"] > 10 * 8 + 1
        assert run_["lin_setups"] >= 1 and len(run_["cpu_runs_s"]) == out["repeats"]


def test_integrator_cache_does_not_keep_systems_alive():
    import gc
    import weakref
    s = linear_oscillator()
    simulate(s, [0.0, 0.0], periods=1, samples_per_period=4)
    ref = weakref.ref(s)
    del s
    gc.collect()
    assert ref() is None  # the shared integrator cache is keyed weakly on the System


def _duffing_mx(compile):
    """The examples' Duffing x'' + 2ζx' + αx + βx³ = F cos Ωt written with MX symbols (as the
    large shell models, whose integrator calls the System's compiled rhs/jac_x)."""
    x, t, p = ca.MX.sym("x", 2), ca.MX.sym("t"), ca.MX.sym("p", 5)
    z, a, b, F, Om = (p[i] for i in range(5))
    f = ca.vertcat(x[1], -2 * z * x[1] - a * x[0] - b * x[0] ** 3 + F * ca.cos(Om * t))
    return System.from_expr(f, x, p, t, param_names=["zeta", "alpha", "beta", "F", "Omega"],
                            defaults=[0.05, 1.0, 1.0, 0.1, 1.2], labels=["x", "xd"],
                            forcing_parameter="Omega", name="duffing_mx_integrate",
                            compile=compile)


@pytest.mark.parametrize("compile", [True, False])
def test_mx_system_integrates_like_its_sx_twin(compile):
    sx, mx = duffing(compile=compile), _duffing_mx(compile)
    x0 = [0.3, -0.1]
    a = simulate(sx, x0, periods=5, samples_per_period=8, settings=TIGHT)
    b = simulate(mx, x0, periods=5, samples_per_period=8, settings=TIGHT)
    assert a.ok and b.ok and b.stats["jac_evals"] > 0
    # two CVODES runs at rtol 1e-11 of the same equations (SX inlined vs MX calls): the
    # global errors are ~1e-10 on |x| ~ 0.3; assert 1e-8
    np.testing.assert_allclose(b.x, a.x, rtol=0, atol=1e-8)


def test_mx_integrator_newton_matrix_is_one_jac_x_call():
    """CVODES' Newton matrix of an MX system is h·jac_x(t0 + σh, x, p) from one call of the
    System's jac_x (no AD of the graph, no t/p blocks, no second sweep); the custom Jacobian's
    t and p blocks equal those of the SX twin's AD-compiled scaled ODE."""
    integ_mod = __import__("sys").modules["casfsi.dynamics.integrate"]
    sx, mx = duffing(), _duffing_mx(True)
    integ = integrator_for(mx)
    fn = integ._function((0.5, 1.0))
    jf = fn.get_function("jacF")
    calls = [str(jf.instruction_MX(k)) for k in range(jf.n_instructions())
             if jf.instruction_id(k) == ca.OP_CALL]
    assert len(calls) == 1 and "jac_x(" in calls[0]
    tau, x = 0.3, np.array([0.4, -0.7])
    P = np.concatenate([mx.defaults, [1.1, 0.25]])      # t0 = 1.1 s, h = 0.25 s
    J = np.asarray(ca.DM(jf(tau, x, [], P, [])[0]).full())
    np.testing.assert_allclose(J, 0.25 * sx.dfdx(1.1 + 0.3 * 0.25, x), rtol=1e-14, atol=1e-15)
    ref = integ_mod._scaled_ode(sx, 0).jacobian()(tau, x, P, np.zeros(2))
    got = integ._ode.jacobian()(tau, x, P, np.zeros(2))
    for r, g in zip(ref, got):       # same formulas, rounding-level differences only
        np.testing.assert_allclose(np.asarray(ca.DM(g).full()), np.asarray(ca.DM(r).full()),
                                   rtol=1e-13, atol=1e-15)


def test_mx_integrator_newton_matrix_has_the_pattern_of_jac_x():
    """The compiled library of an MX System carries the Jacobian pattern of its rhs, so CVODES'
    Newton matrix (jacF) is sparse with the pattern of ∂f/∂x (not dense n × n), and the run
    equals the SX twin's."""
    x, t, p = ca.MX.sym("x", 4), ca.MX.sym("t"), ca.MX.sym("p", 1)
    f = ca.vertcat(x[1], -0.1 * x[1] - x[0] - x[0] ** 3 + 0.2 * ca.cos(p[0] * t),
                   x[3], -0.1 * x[3] - 2.0 * x[2])           # two uncoupled oscillators
    mx = System.from_expr(f, x, p, t, param_names=["Omega"], defaults=[1.1],
                          forcing_parameter="Omega", name="two_osc_mx_pattern")
    if not mx.compiled:
        pytest.skip("no C compiler")
    xs, ts, ps = ca.SX.sym("x", 4), ca.SX.sym("t"), ca.SX.sym("p", 1)
    fs = ca.vertcat(xs[1], -0.1 * xs[1] - xs[0] - xs[0] ** 3 + 0.2 * ca.cos(ps[0] * ts),
                    xs[3], -0.1 * xs[3] - 2.0 * xs[2])
    sx = System.from_expr(fs, xs, ps, ts, param_names=["Omega"], defaults=[1.1],
                          forcing_parameter="Omega", name="two_osc_sx_pattern")
    pattern = mx.functions["jac_x"].sparsity_out(0)
    assert pattern.nnz() == 6                       # (0,1) (1,0) (1,1) (2,3) (3,2) (3,3)
    assert mx.functions["rhs"].sparsity_jac(1, 0) == pattern
    jf = integrator_for(mx)._function((0.5, 1.0)).get_function("jacF")
    assert jf.sparsity_out(0) == pattern
    x0 = [0.3, -0.1, 0.2, 0.0]
    a = simulate(sx, x0, periods=3, samples_per_period=8, settings=TIGHT)
    b = simulate(mx, x0, periods=3, samples_per_period=8, settings=TIGHT)
    assert a.ok and b.ok
    np.testing.assert_allclose(b.x, a.x, rtol=0, atol=1e-8)


def test_max_order_reaches_cvodes(linear):
    """``max_order`` limits CVODES' BDF order: on the smooth linear oscillator order ≤ 2 needs
    many more steps than the default (≤ 5) for the same tolerance, and both runs meet the
    closed form."""
    base = IntegratorSettings(rtol=1e-8, atol=1e-10)
    runs = {mo: simulate(linear, [0.0, 0.0], periods=5, samples_per_period=16,
                         settings=IntegratorSettings(rtol=1e-8, atol=1e-10, max_order=mo))
            for mo in (None, 2)}
    assert runs[None].stats["steps"] == simulate(linear, [0.0, 0.0], periods=5,
                                                  samples_per_period=16,
                                                  settings=base).stats["steps"]
    # BDF2's local error ~h³ against BDF5's ~h⁶: measured ~3x the steps here; assert 1.5x
    assert runs[2].stats["steps"] > 1.5 * runs[None].stats["steps"]
    for tr in runs.values():
        assert tr.ok
        np.testing.assert_allclose(tr["x"], linear_closed_form(linear, tr.t)[0], atol=1e-5)
