"""Poincaré sections, period detection and brute-force diagrams."""
import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

from casfsi.dynamics import (Diagram, DiagramSettings, HyperplaneSection, IntegratorSettings,
                             bifurcation_diagram, detect_period, hyperplane_section,
                             stroboscopic)
from casfsi.dynamics.examples import duffing, linear_oscillator, lorenz, ueda
from casfsi.dynamics.lyapunov import periodic_orbit_shooting

TIGHT = IntegratorSettings(rtol=1e-10, atol=1e-12)


def steady_state(s, F=None):
    """Closed-form stroboscopic point (x, x') at t = kT of the linear oscillator."""
    z, w0, F0, Om = s.defaults
    H = (F0 if F is None else F) / (w0 ** 2 - Om ** 2 + 2j * z * w0 * Om)
    return np.array([H.real, (1j * Om * H).real])


def _scipy_map(c, a, b, F, Om, x0, periods=1):
    """(x(kT), monodromy dx(kT)/dx0) of x'' + c x' + a x + b x³ = F cos Ωt from t = 0, by
    scipy DOP853 on the state and its variational equations (closed-form Jacobian written
    here): independent of casfsi's System, integrators and shooting."""
    def rhs(t, y):
        x, v = y[0], y[1]
        A = np.array([[0.0, 1.0], [-a - 3.0 * b * x * x, -c]])
        return np.concatenate([[v, -c * v - a * x - b * x ** 3 + F * np.cos(Om * t)],
                               (A @ y[2:].reshape(2, 2)).ravel()])
    y0 = np.concatenate([np.asarray(x0, float), np.eye(2).ravel()])
    y = solve_ivp(rhs, (0.0, periods * 2 * np.pi / Om), y0, method="DOP853", rtol=1e-12,
                  atol=1e-12).y[:, -1]
    return y[:2], y[2:].reshape(2, 2)


def _scipy_periodic_orbit(prm, x, k):
    """Fixed point of the k-th stroboscopic map by Newton with the scipy monodromy, from x:
    (point, Floquet multipliers of the k-period orbit)."""
    x = np.asarray(x, float)
    for _ in range(30):
        xk, M = _scipy_map(*prm, x, k)
        dx = np.linalg.solve(M - np.eye(2), x - xk)
        x = x + dx
        if np.max(np.abs(dx)) < 1e-11 * (1 + np.max(np.abs(x))):
            return x, np.linalg.eigvals(_scipy_map(*prm, x, k)[1])
    raise AssertionError(f"no periodic orbit of period {k} near {x}")


def _assert_stable_minimal_period(prm, x_guess, k):
    """A stable orbit of minimal period k near x_guess (scipy): its point."""
    x, mu = _scipy_periodic_orbit(prm, x_guess, k)
    assert np.max(np.abs(mu)) < 0.99
    for j in range(1, k):
        if k % j == 0:
            assert np.linalg.norm(_scipy_map(*prm, x, j)[0] - x) > 1e-2
    return x


def test_stroboscopic_linear_oscillator_is_period_one_at_the_closed_form():
    s = linear_oscillator()
    tr = stroboscopic(s, [0.0, 0.0], periods=10, transient=150, settings=TIGHT)
    assert detect_period(tr.x) == 1
    np.testing.assert_allclose(tr.t, (150 + np.arange(11)) * s.period(), rtol=1e-14)
    # transient e^{-ζω0 t} = e^{-146}: gone; global error ~1e-10; assert 1e-8
    np.testing.assert_allclose(tr.x, np.tile(steady_state(s), (11, 1)), atol=1e-8)


@pytest.mark.parametrize("k", [1, 2, 3, 5, 7, 11, 16])
def test_detect_period_of_exact_cycles(k):
    rng = np.random.default_rng(k)
    cycle = rng.normal(size=(k, 3))
    pts = np.tile(cycle, (64 // k + 2, 1))[:64]
    pts += 1e-9 * rng.normal(size=pts.shape)  # integration-like noise, below tol = 1e-6
    assert detect_period(pts, tol=1e-6) == k


def test_detect_period_rejects_rotation_and_noise():
    n = np.arange(128)
    # irrational rotation: |√2 k mod 1| >= 0.029 for k <= 16, so no return within 1e-6
    circle = np.column_stack([np.cos(2 * np.pi * np.sqrt(2) * n), np.sin(2 * np.pi * np.sqrt(2) * n)])
    assert detect_period(circle) is None
    # a period-3 cycle whose noise (1e-3) exceeds the tolerance is not accepted
    pts = np.tile([[0.0], [1.0], [2.0]], (30, 1)) + 1e-3 * np.random.default_rng(0).normal(size=(90, 1))
    assert detect_period(pts, tol=1e-6) is None
    assert detect_period(pts, tol=1e-2) == 3
    # period 17 is beyond k_max = 16
    assert detect_period(np.tile(np.arange(17.0)[:, None], (4, 1))) is None


def test_ueda_periodic_windows():
    s = ueda()
    # Ueda k = 0.05: a subharmonic period-3 window at B = 9.5, period-2 at B = 5.0. The
    # reference: a stable orbit of minimal period k found by scipy (Newton on the k-th
    # stroboscopic map with a DOP853 monodromy), near which the package's attractor lies
    for B, k in ((9.5, 3), (5.0, 2)):
        tr = stroboscopic(s, [2.5, 0.0], {"B": B}, periods=48, transient=400, settings=TIGHT)
        assert detect_period(tr.x, tol=1e-5) == k
        x_ref = _assert_stable_minimal_period((0.05, 0.0, 1.0, B, 1.0), tr.x[-1], k)
        # after 400 periods the transient (|μ| ≈ 0.6-0.7 per k periods) is gone; both
        # integrations at 1e-10..1e-12 over k periods: assert 1e-5
        np.testing.assert_allclose(tr.x[-1], x_ref, atol=1e-5)


def test_hyperplane_section_matches_scipy_events():
    s = lorenz()
    sec = HyperplaneSection.coordinate(s.labels, "z", 27.0, direction=1)
    tr = hyperplane_section(s, [1.0, 1.0, 20.0], sec, duration=6.0, dt=0.02,
                            settings=IntegratorSettings(method="adams", rtol=1e-12, atol=1e-12))
    # points are on the plane to the refinement accuracy (Newton to 1e-13 in time)
    np.testing.assert_allclose(tr["z"], 27.0, atol=1e-10)

    def event(t, y):
        return y[2] - 27.0
    event.direction = 1
    ref = solve_ivp(lambda t, y: s.f(t, y), (0.0, 6.0), [1.0, 1.0, 20.0], method="DOP853",
                    rtol=1e-13, atol=1e-13, events=event)
    t_ref, x_ref = ref.t_events[0], ref.y_events[0]
    assert tr.t.size == t_ref.size >= 4
    # two independent integrators at 1e-12..1e-13, errors grown by e^{0.9 t} <= 250 over 6 s
    # (Lorenz's largest exponent): agreement ~1e-9; assert 1e-7
    np.testing.assert_allclose(tr.t, t_ref, atol=1e-7)
    np.testing.assert_allclose(tr.x, x_ref, atol=1e-7)


def test_diagram_of_linear_oscillator_up_and_down(tmp_path):
    s = linear_oscillator()
    values = np.linspace(0.1, 0.5, 5)
    st = DiagramSettings(transient=120, record=8, perturbation=1e-6)
    up = bifurcation_diagram(s, "F", values, [0.0, 0.0], settings=st, integrator=TIGHT,
                             progress=False)
    down = bifurcation_diagram(s, "F", values[::-1], up.finals[-1], settings=st,
                               integrator=TIGHT, progress=False)
    assert up.direction == "up" and down.direction == "down"
    for d in (up, down):
        assert d.periods == [1] * 5 and d.status == ["ok"] * 5
        for F, P in zip(d.values, d.points):
            # linear response: the section point is F times the unit-force closed form;
            # kicks of 1e-6 decay by e^{-0.2*580}; assert 1e-8
            np.testing.assert_allclose(P, np.tile(steady_state(s, F), (len(P), 1)), atol=1e-8)
    back = Diagram.load(up.save(tmp_path / "up.npz"))
    assert back.periods == up.periods and back.param == "F"
    assert all(np.array_equal(a, b) for a, b in zip(back.times, up.times))
    assert all(np.array_equal(a, b) for a, b in zip(back.points, up.points))
    pv, xv = up.coordinate("x")
    assert pv.size == xv.size == 5 * 9


def test_twin_well_period_doubling_matches_floquet():
    """Brute-force cascade vs the PD point from Floquet multipliers computed by shooting."""
    s = duffing(zeta=0.15, alpha=-1.0, beta=1.0, F=0.25, Omega=1.2)
    x = stroboscopic(s, [0.4, 0.3], periods=2, transient=100, settings=TIGHT).final
    orbit = periodic_orbit_shooting(s, x, {"F": 0.25})
    assert orbit.converged
    # Liouville: det M = exp(−2ζT) exactly (trace of f_x is −2ζ); shooting at 1e-10 tolerance
    assert np.prod(orbit.multipliers).real == pytest.approx(np.exp(-0.3 * s.period()), rel=1e-7)

    def pd_test(F):
        r = periodic_orbit_shooting(s, orbit.x0, {"F": F})
        assert r.converged
        return np.min(r.multipliers.real) + 1.0
    F_pd = brentq(pd_test, 0.25, 0.27, xtol=1e-8)
    # the reference: the same PD by scipy (DOP853 monodromy, Newton, brentq), and the next
    # one, of the period-2 orbit
    def twin(F):  # (c, a, b, F, Ω) of x'' + 0.3x' − x + x³ = F cos 1.2t
        return 0.3, -1.0, 1.0, F, 1.2

    def pd_scipy(F, x0, k):
        return np.min(_scipy_periodic_orbit(twin(F), x0, k)[1].real) + 1.0
    x1 = _scipy_periodic_orbit(twin(0.25), orbit.x0, 1)[0]
    F_pd_ref = brentq(pd_scipy, 0.25, 0.27, args=(x1, 1), xtol=1e-11)
    # both brentq on multipliers from monodromies at 1e-10..1e-12: assert 1e-7
    assert F_pd == pytest.approx(F_pd_ref, abs=1e-7)
    values = np.round(np.arange(0.24, 0.2951, 0.01), 3)
    d = bifurcation_diagram(s, "F", values, x, settings=DiagramSettings(transient=200, record=32),
                            integrator=TIGHT, progress=False)
    per = dict(zip(d.values, d.periods))
    pts = dict(zip(d.values, d.points))
    x2 = _scipy_periodic_orbit(twin(0.28), pts[0.28][-1], 2)[0]
    F_pd2_ref = brentq(pd_scipy, 0.28, 0.29, args=(x2, 2), xtol=1e-9)
    # period 1 below F_PD, period 2 between the first two PDs (scipy), then a stable
    # period-4 orbit at 0.29 (scipy, from the diagram's last point): the cascade
    assert F_pd_ref < 0.27 and 0.28 < F_pd2_ref < 0.29
    assert all(per[v] == 1 for v in values if v < F_pd_ref)
    assert per[0.27] == 2 and per[0.28] == 2 and per[0.29] == 4
    x4 = _assert_stable_minimal_period(twin(0.29), pts[0.29][-1], 4)
    assert np.min(np.linalg.norm(np.asarray(pts[0.29]) - x4, axis=1)) < 1e-5


def test_cli_poincare_up_and_down(tmp_path):
    import json
    from casfsi.cli import main
    out = tmp_path / "pc.json"
    assert main(["poincare", "example:linear_oscillator", "--param", "F", "--from", "0.1",
                 "--to", "0.3", "--steps", "3", "--both", "--transient", "100", "--record", "4",
                 "--scheduler", "serial", "--json", str(out),
                 "--plot", str(tmp_path / "pc.png")]) == 0
    d = json.loads(out.read_text())
    assert [sw["direction"] for sw in d["sweeps"]] == ["up", "down"]
    assert all(sw["periods"] == [1, 1, 1] for sw in d["sweeps"])
    assert d["sweeps"][1]["values"] == pytest.approx([0.3, 0.2, 0.1], rel=1e-15)


def test_interrupted_diagram_resumes_from_its_checkpoints(tmp_path, monkeypatch):
    import casfsi.dynamics.poincare as pc
    s = duffing(zeta=0.15, alpha=-1.0, beta=1.0, F=0.25, Omega=1.2)
    values = np.array([0.26, 0.27, 0.28, 0.29, 0.30])
    st = DiagramSettings(transient=60, record=16, perturbation=1e-4)
    ref = bifurcation_diagram(s, "F", values, [0.4, 0.3], settings=st, integrator=TIGHT,
                              progress=False)
    real_step, calls = pc.diagram_step, []

    def crashing_step(*a, **k):
        calls.append(1)
        if len(calls) == 4:
            raise KeyboardInterrupt("simulated interruption during step 3")
        return real_step(*a, **k)
    monkeypatch.setattr(pc, "diagram_step", crashing_step)
    with pytest.raises(KeyboardInterrupt):
        bifurcation_diagram(s, "F", values, [0.4, 0.3], settings=st, integrator=TIGHT,
                            progress=False, checkpoint_dir=tmp_path)
    calls.clear()
    monkeypatch.setattr(pc, "diagram_step", lambda *a, **k: (calls.append(1), real_step(*a, **k))[1])
    res = bifurcation_diagram(s, "F", values, [0.4, 0.3], settings=st, integrator=TIGHT,
                              progress=False, checkpoint_dir=tmp_path)
    assert res.timing["loaded_steps"] == 3 and len(calls) == 2  # only steps 3 and 4 recomputed
    # same perturbations and restart states as the uninterrupted run: bitwise identical
    assert res.periods == ref.periods
    assert all(np.array_equal(a, b) for a, b in zip(res.points, ref.points))


def test_continuation_pd_matches_shooting_and_overlays(tmp_path):
    """Collocation continuation (other engineer's code) vs this package's shooting Floquet."""
    cont = pytest.importorskip("casfsi.continuation.collocation")
    from casfsi.continuation.core import ContinuationSettings, continue_branch
    from casfsi.continuation.periodic import orbit_from_simulation
    from casfsi.dynamics import plots
    s = duffing(zeta=0.15, alpha=-1.0, beta=1.0, F=0.25, Omega=1.2)
    x = stroboscopic(s, [0.4, 0.3], periods=2, transient=100, settings=TIGHT).final
    prob = cont.PeriodicProblem(s, "F", 40, 4)
    br = continue_branch(prob, orbit_from_simulation(prob, 0.25, x, periods=1), 0.25,
                         ContinuationSettings(ds=0.002, ds_max=0.005, lam_max=0.28,
                                              max_steps=100))
    pd = [sp for sp in br.special if sp.kind.value == "PD"]
    assert len(pd) == 1
    orbit = periodic_orbit_shooting(s, x, {"F": 0.25})

    def pd_test(F):
        return np.min(periodic_orbit_shooting(s, orbit.x0, {"F": F}).multipliers.real) + 1.0
    F_pd = brentq(pd_test, 0.25, 0.27, xtol=1e-10)
    # two independent methods (collocation 40x4 + located test function vs shooting with
    # CVODES at 1e-10 and brentq): measured agreement 1e-9; assert 1e-6
    assert pd[0].point.lam == pytest.approx(F_pd, abs=1e-6)
    # overlay: the branch's τ = 0 state is the stroboscopic point of the periodic orbit
    d = bifurcation_diagram(s, "F", [0.25, 0.26], x, settings=DiagramSettings(transient=100,
                            record=8), integrator=TIGHT, progress=False)
    ax = plots.diagram_plot(d, "x", branches=[br])
    lines = [ln for ln in ax.get_lines() if ln.get_linestyle() in ("-", "--")]
    assert {ln.get_linestyle() for ln in lines} == {"-", "--"}  # stable and unstable parts
    start = br.points[0]
    assert start.lam == 0.25
    # collocation and integration of the same orbit: ~1e-8; assert 1e-6
    assert start.u[0] == pytest.approx(d.points[0][0, 0], abs=1e-6)
    plots.save(ax, tmp_path / "overlay.png")


def test_time_dependent_scalar_section_matches_scipy_events():
    import pickle
    from casfsi.dynamics.poincare import ScalarSection
    s = duffing(zeta=0.15, alpha=-1.0, beta=1.0, F=0.25, Omega=1.2)
    # crossings of x(t) = 0.8 + 0.3 cos(Ωt) downwards: a section depending on t and x
    g = s.x[0] - 0.8 - 0.3 * ca_cos(1.2 * s.t)
    sec = ScalarSection.from_expr(s, g, direction=-1)
    sec = pickle.loads(pickle.dumps(sec))  # travels to sweep workers
    tr = hyperplane_section(s, [0.4, 0.3], sec, duration=40.0, dt=0.05, settings=TIGHT)

    def event(t, y):
        return y[0] - 0.8 - 0.3 * np.cos(1.2 * t)
    event.direction = -1
    ref = solve_ivp(lambda t, y: s.f(t, y), (0.0, 40.0), [0.4, 0.3], method="DOP853",
                    rtol=1e-12, atol=1e-13, events=event)
    assert tr.t.size == ref.t_events[0].size >= 5
    # CVODES 1e-10 vs DOP853 1e-12 over 40 s (a transient onto a period-1 orbit): measured
    # ~1e-8; assert 1e-6
    np.testing.assert_allclose(tr.t, ref.t_events[0], atol=1e-6)
    np.testing.assert_allclose(tr["x"], 0.8 + 0.3 * np.cos(1.2 * tr.t), atol=1e-10)  # on it


def ca_cos(v):
    import casadi as ca
    return ca.cos(v)


def test_settle_detects_steady_states():
    from casfsi.dynamics.poincare import settle
    s = linear_oscillator()
    st = settle(s, [1.0, 0.0], block=40, tol=1e-6)
    # transient e^{-ζω0 t}, ζω0 = 0.2, T = 4.83 s: below 1e-6 relative after ~15 periods,
    # so the first or second block of 40 periods is periodic
    assert st.converged and st.period == 1 and st.periods_run <= 80
    np.testing.assert_allclose(st.final, steady_state(s), atol=1e-6)
    assert st.t_final == pytest.approx(st.periods_run * s.period(), rel=1e-12)
    u = ueda()
    assert settle(u, [2.5, 0.0], {"B": 9.5}, max_periods=800).period == 3
    chaos = settle(u, [2.5, 0.0], max_periods=96)  # B = 7.5: never periodic
    assert not chaos.converged and chaos.periods_run == 96


def test_adaptive_diagram_agrees_with_fixed_transient():
    s = duffing(zeta=0.15, alpha=-1.0, beta=1.0, F=0.25, Omega=1.2)
    values = [0.24, 0.25, 0.27, 0.29]
    fixed = bifurcation_diagram(s, "F", values, [0.4, 0.3], settings=DiagramSettings(
        transient=300, record=48), integrator=TIGHT, progress=False)
    adapt = bifurcation_diagram(s, "F", values, [0.4, 0.3], settings=DiagramSettings(
        transient=300, record=48, adaptive=True), integrator=TIGHT, progress=False)
    assert adapt.periods == fixed.periods == [1, 1, 2, 4]
    for a, b, k in zip(adapt.points, fixed.points, fixed.periods):
        # same attracting cycle, different phase within the cycle: compare as sets of points
        # (the orbit is converged to tol = 1e-5 relative in both runs); assert 1e-4
        np.testing.assert_allclose(np.sort(a[:k, 0]), np.sort(b[:k, 0]), atol=1e-4)
    with pytest.raises(ValueError, match="adaptive"):
        DiagramSettings(adaptive=True, record=16)


def test_maxima_section_gives_the_frf_amplitude():
    from casfsi.dynamics import maxima_section
    s = linear_oscillator()
    z, w0, F, Om = s.defaults
    amp = F / abs(w0 ** 2 - Om ** 2 + 2j * z * w0 * Om)
    T = s.period()
    tr = hyperplane_section(s, [0.0, 0.0], maxima_section(s, "x"), duration=10 * T,
                            dt=T / 16, t0=0.0, transient=150 * T, settings=TIGHT)
    assert tr.t.size == 10  # one maximum per period
    # maxima located by Newton on x' = 0 to 1e-13 in time; integration error ~1e-10
    np.testing.assert_allclose(tr["x"], amp, atol=1e-8)
    np.testing.assert_allclose(tr["xd"], 0.0, atol=1e-9)
    with pytest.raises(ValueError, match="unknown state or observable"):
        maxima_section(s, "w/h")


def test_peak_diagram_of_a_forced_system():
    from casfsi.dynamics import maxima_section
    s = linear_oscillator()
    z, w0, F0, Om = s.defaults
    st = DiagramSettings(transient=150, record=4, section=maxima_section(s, "x"))
    d = bifurcation_diagram(s, "F", [0.2, 0.4], [0.0, 0.0], settings=st, integrator=TIGHT,
                            progress=False)
    for F, P in zip(d.values, d.points):
        # one maximum per period, equal to F |H| (closed form); integration error ~1e-10
        assert len(P) in (3, 4, 5)
        np.testing.assert_allclose(P[:, 0], F / abs(w0 ** 2 - Om ** 2 + 2j * z * w0 * Om),
                                   atol=1e-8)
    # the section times are kept: each maximum of the steady state lags the force by the
    # phase of H, so Ω t_k − arg H is a multiple of 2π
    H = 1.0 / (w0 ** 2 - Om ** 2 + 2j * z * w0 * Om)
    phase = np.mod(Om * np.concatenate(d.times) + np.angle(H) + np.pi, 2 * np.pi) - np.pi
    np.testing.assert_allclose(phase, 0.0, atol=1e-8)


def test_diagram_observable_at_section_points(tmp_path):
    from casfsi.dynamics import plots
    s = duffing()  # observable "energy" = x'²/2 + αx²/2 + βx⁴/4
    d = bifurcation_diagram(s, "F", [0.1, 0.2], [0.0, 0.0], settings=DiagramSettings(
        transient=50, record=4), integrator=TIGHT, progress=False)
    pv, E = d.observable(s, "energy")
    X = np.vstack(d.points)
    np.testing.assert_allclose(E, 0.5 * X[:, 1] ** 2 + 0.5 * X[:, 0] ** 2 + 0.25 * X[:, 0] ** 4,
                               rtol=1e-14)
    assert pv.tolist() == [0.1] * 5 + [0.2] * 5
    ax = plots.diagram_plot(d, "energy", system=s)
    assert ax.get_lines()[0].get_ydata().size == 10
