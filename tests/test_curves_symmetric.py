"""Symmetry-breaking pitchfork (BP) curves of periodic orbits under a declared Z2 symmetry
(casfsi.continuation.curves_symmetric), forced and autonomous.

Independent references: the even (symmetric) orbit by scipy shooting (solve_ivp DOP853 and
fsolve) or in closed form, and the odd (antisymmetric) block's monodromy matrix of the
variational equation integrated by solve_ivp (DOP853, rtol 1e-13), whose multiplier nearest
+1 must equal +1 at every point of the curve; one-parameter BPs by Brent's method on
det(M − I) = 1 − tr M + det M.
"""
import casadi as ca
import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.optimize import brentq, fsolve

from casfsi import System
from casfsi.continuation import ContinuationSettings, continue_branch, switch
from casfsi.continuation.collocation import PeriodicProblem, newton

ODE = dict(method="DOP853", rtol=1e-13, atol=1e-14)
CURVE = ContinuationSettings(ds=0.02, ds_max=0.1, max_steps=300)

# ---------------------------------------------------------------- forced: parametric pumping
# x'' + 2ζ1 x' + 4x + κx³ = F cos Ωt (even), y'' + 2ζ y' + (1 + γx) y + y³ = 0 (odd):
# equivariant under (y, w) ↦ (−y, −w). On Fix(S) (y ≡ 0) the odd block is a damped Mathieu
# equation pumped by the Duffing response x(t); its +1 tongue (the second instability tongue)
# sits near Ω = 1.
Z1, GAMMA, ZETA, KAPPA = 0.05, 1.0, 0.02, 0.5


def _forced_system():
    s, t, p = ca.SX.sym("s", 4), ca.SX.sym("t"), ca.SX.sym("p", 6)
    x, v, y, w = (s[i] for i in range(4))
    z1, g, z, k, F, Om = (p[i] for i in range(6))
    f = ca.vertcat(v, -2 * z1 * v - 4 * x - k * x ** 3 + F * ca.cos(Om * t),
                   w, -2 * z * w - (1 + g * x) * y - y ** 3)
    return System.from_expr(f, s, p, t, param_names=["zeta1", "gamma", "zeta", "kappa", "F",
                                                     "Omega"],
                            defaults=[Z1, GAMMA, ZETA, KAPPA, 2.0, 0.85],
                            labels=["x", "v", "y", "w"], forcing_parameter="Omega",
                            name="z2_parametric", compile=False)


def _even_orbit(Om, F, guess):
    """x(0), v(0) of the T-periodic Duffing response by shooting (scipy only)."""
    T = 2 * np.pi / Om

    def rhs(t, s):
        return [s[1], -2 * Z1 * s[1] - 4 * s[0] - KAPPA * s[0] ** 3 + F * np.cos(Om * t)]

    def res(s0):
        return solve_ivp(rhs, (0, T), s0, **ODE).y[:, -1] - s0
    return fsolve(res, guess, xtol=1e-13)


def _odd_monodromy(Om, F, s0, zeta=ZETA):
    """Monodromy of y'' + 2ζy' + (1 + γx(t))y = 0 along the Duffing orbit through s0."""
    T = 2 * np.pi / Om

    def rhs(t, s):
        x, v, y1, w1, y2, w2 = s
        k = 1 + GAMMA * x
        return [v, -2 * Z1 * v - 4 * x - KAPPA * x ** 3 + F * np.cos(Om * t),
                w1, -2 * zeta * w1 - k * y1, w2, -2 * zeta * w2 - k * y2]
    y = solve_ivp(rhs, (0, T), [*s0, 1, 0, 0, 1], **ODE).y[:, -1]
    return np.array([[y[2], y[4]], [y[3], y[5]]])


def _scipy_bp(Om0, F, zeta=ZETA):
    """Ω of the odd multiplier +1 near Om0 at amplitude F (Brent on det(M − I))."""
    def h(Om):
        s0 = _even_orbit(Om, F, [F / (4 - Om ** 2), 0.0])
        M = _odd_monodromy(Om, F, s0, zeta)
        return 1 - np.trace(M) + np.linalg.det(M)
    return brentq(h, Om0 - 0.005, Om0 + 0.005, xtol=1e-13)


@pytest.fixture(scope="module")
def forced_branch():
    system = _forced_system()
    prob = PeriodicProblem(system, "Omega", ntst=30, ncol=4, compile=False)
    u, ok, _ = newton(prob, np.zeros(prob.n), 0.85)
    assert ok
    br = continue_branch(prob, u, 0.85, ContinuationSettings(ds=0.01, ds_max=0.02,
                                                             max_steps=200, lam_min=0.85,
                                                             lam_max=1.1))
    return system, prob, br


def test_one_parameter_branch_locates_the_pitchforks_of_the_symmetric_orbit(forced_branch):
    # the symmetric orbit's pitchforks are BPs of the full system (its Jacobian is singular):
    # the core locates them by its determinant test, no declaration needed
    _, _, br = forced_branch
    bps = br.of_kind("BP")
    assert [b.status for b in bps] == ["located", "located"]
    for bp in bps:
        assert abs(bp.lam - _scipy_bp(bp.lam, 2.0)) < 1e-8


def test_forced_bp_curve_keeps_an_odd_multiplier_at_plus_one(forced_branch):
    system, prob, br = forced_branch
    bps = br.of_kind("BP")
    cv = switch(br, bps[0], "F", to=1.0, symmetry=["y", "w"], settings=CURVE)
    # down the left boundary of the +1 tongue, round its tip and up the right one to F = 2
    assert cv.status == "left_range" and cv.curve["kind"] == "BP"
    assert cv.points[-1].params["F"] == pytest.approx(2.0, abs=1e-10)
    assert abs(cv.points[-1].params["Omega"] - bps[1].lam) < 1e-8
    F_min = min(p.params["F"] for p in cv.points)
    assert 1.0 < F_min < 1.5 and cv.special == []
    cp = cv._problem
    worst_mu = worst_x = 0.0
    for p in cv.points[::3]:
        Om, F = p.params["Omega"], p.params["F"]
        X = cp.orbit.states(cp.orbit_u(p))
        assert np.all(X[:, 2:] == 0.0)                     # the orbit stays in Fix(S)
        s0 = _even_orbit(Om, F, X[0, :2])
        worst_x = max(worst_x, float(np.max(np.abs(s0 - X[0, :2]))))
        mu = np.linalg.eigvals(_odd_monodromy(Om, F, s0))
        worst_mu = max(worst_mu, float(np.min(np.abs(mu - 1.0))))
        # the code's own odd multipliers agree, and +1 is among the full system's ones
        assert np.min(np.abs(cp.odd_multipliers(p.u, p.lam) - 1.0)) < 1e-10
        assert np.min(np.abs(p.stability.values - 1.0)) < 1e-8
    assert worst_mu < 1e-8      # measured 8e-11 (ntst 30, ncol 4)
    assert worst_x < 1e-8       # measured 4e-12


def test_r1_on_the_bp_curve_where_the_odd_damping_vanishes(forced_branch):
    # on the BP curve in (Ω, ζ) the odd multipliers are 1 and det M = e^(−2ζT) (Liouville):
    # a double odd multiplier +1 (R1) exactly at ζ = 0, at the undamped tongue boundary
    _, _, br = forced_branch
    cv = switch(br, br.of_kind("BP")[0], "zeta", to=-0.02, symmetry=["y", "w"],
                settings=ContinuationSettings(ds=0.002, ds_max=0.01, max_steps=300))
    assert cv.status == "left_range"
    r1 = cv.of_kind("R1")
    assert len(r1) == 1 and r1[0].status == "located" and len(cv.special) == 1
    prm = r1[0].point.params
    assert abs(prm["zeta"]) < 1e-8                                # measured 2e-14
    assert abs(prm["Omega"] - _scipy_bp(prm["Omega"], 2.0, zeta=0.0)) < 1e-8
    mu = np.sort(r1[0].data["odd_multipliers"].real)
    assert np.all(np.abs(mu - 1.0) < 1e-6)    # a Jordan block: each member to √eps only
    cp = cv._problem
    for p in cv.points:   # Liouville: the other odd multiplier is e^(−2ζT)
        mu = cp.odd_multipliers(p.u, p.lam)
        other = mu[np.argmax(np.abs(mu - 1.0))]
        T = 2 * np.pi / p.params["Omega"]
        if abs(p.params["zeta"]) > 1e-3:
            assert abs(other - np.exp(-2 * p.params["zeta"] * T)) < 1e-9


# ---------------------------------------------------------------- autonomous
# ż = (μ + i(1 + b|z|²)) z − z|z|² (z = a + ib, even) pumps y'' + 2ζy' + (ω² + γa) y + y³ = 0
# (odd): the symmetric orbit a = √μ cos(W t), W = 1 + bμ, period 2π/W, in closed form.
B_AUT = 0.3


def _autonomous_system():
    s, p = ca.SX.sym("s", 4), ca.SX.sym("p", 3)
    a, b, y, w = (s[i] for i in range(4))
    mu, om, g = p[0], p[1], p[2]
    r2 = a ** 2 + b ** 2
    f = ca.vertcat(mu * a - (1 + B_AUT * r2) * b - r2 * a, mu * b + (1 + B_AUT * r2) * a - r2 * b,
                   w, -2 * ZETA * w - (om ** 2 + g * a) * y - y ** 3)
    return System.from_expr(f, s, p, param_names=["mu", "omega", "gamma"],
                            defaults=[0.5, 1.1, 1.0], labels=["a", "b", "y", "w"],
                            name="z2_autonomous", compile=False)


def _autonomous_odd_monodromy(mu, om, g=1.0):
    W = 1 + B_AUT * mu

    def rhs(t, s):
        k = om ** 2 + g * np.sqrt(mu) * np.cos(W * t)
        return [s[1], -2 * ZETA * s[1] - k * s[0], s[3], -2 * ZETA * s[3] - k * s[2]]
    y = solve_ivp(rhs, (0, 2 * np.pi / W), [1, 0, 0, 1], **ODE).y[:, -1]
    return np.array([[y[0], y[2]], [y[1], y[3]]])


def test_autonomous_bp_curve_against_the_closed_form_orbit_and_scipy_monodromy():
    system = _autonomous_system()
    prob = PeriodicProblem(system, "omega", ntst=30, ncol=4, compile=False,
                           params=[0.5, 1.1, 1.0])
    tau = np.linspace(0, 1, 200)
    r = np.sqrt(0.5)
    X = np.stack([r * np.cos(2 * np.pi * tau), r * np.sin(2 * np.pi * tau), 0 * tau, 0 * tau], 1)
    u0 = prob.from_samples(tau, X, 2 * np.pi / (1 + B_AUT * 0.5))
    prob.set_reference(u0)
    u, ok, _ = newton(prob, u0, 1.1)
    assert ok
    br = continue_branch(prob, u, 1.1, ContinuationSettings(ds=0.01, ds_max=0.02, max_steps=200,
                                                            lam_min=1.1, lam_max=1.3))
    bps = br.of_kind("BP")
    assert len(bps) == 2

    def h(om, mu=0.5):
        M = _autonomous_odd_monodromy(mu, om)
        return 1 - np.trace(M) + np.linalg.det(M)
    for bp in bps:
        assert abs(bp.lam - brentq(h, bp.lam - 0.005, bp.lam + 0.005, xtol=1e-13)) < 1e-8
    # in (ω, μ): μ down to the tongue's tip and back up along its other boundary to μ = 0.5
    cv = switch(br, bps[0], "mu", to=0.1, symmetry=["y", "w"], settings=CURVE)
    assert cv.status == "left_range"
    assert cv.points[-1].params["mu"] == pytest.approx(0.5, abs=1e-10)
    assert abs(cv.points[-1].params["omega"] - bps[1].lam) < 1e-8
    cp = cv._problem
    worst = 0.0
    for p in cv.points:
        mu, om = p.params["mu"], p.params["omega"]
        u_full = cp.orbit_u(p)
        assert u_full[-1] == pytest.approx(2 * np.pi / (1 + B_AUT * mu), abs=1e-9)  # period
        M = _autonomous_odd_monodromy(mu, om)
        worst = max(worst, float(np.min(np.abs(np.linalg.eigvals(M) - 1.0))))
    assert worst < 1e-8


# ---------------------------------------------------------------- bad input
def test_bp_curve_of_orbits_bad_input_names_the_point(forced_branch):
    system, prob, br = forced_branch
    bp = br.of_kind("BP")[0]
    with pytest.raises(ValueError, match=r"no two-parameter curve from the BP point at "
                                         r"Omega=0\.928.* without symmetry="):
        switch(br, bp, "F", to=1.0)
    with pytest.raises(ValueError, match=r"not equivariant under the sign change of \['y'\]"):
        switch(br, bp, "F", to=1.0, symmetry=["y"])
    with pytest.raises(ValueError, match=r"unknown state 'q'"):
        switch(br, bp, "F", to=1.0, symmetry=["q"])
    # (x, v) ↦ (−x, −v) is not a symmetry of the forced equations (the forcing breaks it)
    with pytest.raises(ValueError, match=r"not equivariant"):
        switch(br, bp, "F", to=1.0, symmetry=["x", "v"])
    # a regular symmetric orbit (first point of the branch) is no pitchfork
    from casfsi.continuation.curves_symmetric import check_orbit_symmetry_breaking, odd_states
    p0 = br.points[0]
    with pytest.raises(ValueError, match=r"the orbit at Omega=0\.85 does not break the "
                                         r"declared symmetry"):
        check_orbit_symmetry_breaking(prob, p0.u, prob.params(p0.lam),
                                      odd_states(system, ["y", "w"]), "orbit at Omega=0.85")


def test_bp_curve_of_orbits_checkpointed_interrupted_and_resumed(forced_branch, tmp_path,
                                                                 monkeypatch):
    # Ctrl-C in the 3rd chunk; the resumed run (curve problem rebuilt from the BP point,
    # borders restored) equals the uninterrupted checkpointed run bit for bit and the plain
    # run to 1e-10
    from casfsi.continuation.branch import Branch
    from casfsi.continuation.checkpoint import Checkpointing
    from casfsi.continuation.curves_symmetric import SymmetricPeriodicCurveProblem
    _, _, br = forced_branch
    bp = br.of_kind("BP")[0]
    kw = dict(to=1.5, symmetry=["y", "w"], settings=CURVE)
    ref, ck = tmp_path / "ref.npz", tmp_path / "ck.npz"
    plain = switch(br, bp, "F", **kw)
    full = switch(br, bp, "F", checkpoint=Checkpointing(str(ref), 4), **kw)
    real, calls = SymmetricPeriodicCurveProblem.stability, []

    def stability(self, *a, **k):
        calls.append(1)
        if len(calls) == 11:
            raise KeyboardInterrupt
        return real(self, *a, **k)
    monkeypatch.setattr(SymmetricPeriodicCurveProblem, "stability", stability)
    with pytest.raises(KeyboardInterrupt):
        switch(br, bp, "F", checkpoint=Checkpointing(str(ck), 4), **kw)
    monkeypatch.setattr(SymmetricPeriodicCurveProblem, "stability", real)
    part = Branch.load(ck)
    assert part.status == "checkpoint" and len(part.points) < len(full.points)
    again = switch(br, bp, "F", checkpoint=Checkpointing(str(ck), 4, resume=str(ck)), **kw)
    assert again.status == full.status == plain.status == "left_range"
    assert np.array_equal([p.z for p in again.points], [p.z for p in full.points])
    assert np.array_equal([p.z for p in Branch.load(ck).points],
                          [p.z for p in Branch.load(ref).points])
    assert again.points[-1].params["Omega"] == pytest.approx(plain.points[-1].params["Omega"],
                                                             abs=1e-10)


def _odd_max_multiplier(Om, F):
    s0 = _even_orbit(Om, F, [F / (4 - Om ** 2), 0.0])
    return float(np.max(np.abs(np.linalg.eigvals(_odd_monodromy(Om, F, s0)))))


def test_stability_chart_of_the_bp_tongue_matches_scipy_monodromy(forced_branch):
    # the BP curve closes the +1 tongue in (Ω, F); samples: the F = 2 branch (unstable
    # between its BPs) and a branch at F = 1.1 below the tongue's tip (stable throughout)
    import matplotlib
    matplotlib.use("Agg")
    from casfsi.charts import curve_record, samples_from_branch, stability_chart
    system, _, br = forced_branch
    cv = switch(br, br.of_kind("BP")[0], "F", to=1.0, symmetry=["y", "w"], settings=CURVE)
    params = dict(zip(system.param_names, system.defaults), F=1.1)
    low = PeriodicProblem(system, "Omega", ntst=30, ncol=4, compile=False,
                          params=[params[k] for k in system.param_names])
    u, ok, _ = newton(low, np.zeros(low.n), 0.85)
    assert ok
    low_br = continue_branch(low, u, 0.85, ContinuationSettings(ds=0.01, ds_max=0.02,
                                                               max_steps=200, lam_min=0.85,
                                                               lam_max=1.1))
    assert low_br.of_kind("BP") == [] and all(p.stability.stable for p in low_br.points)
    samples = samples_from_branch(br, "Omega", "F") + samples_from_branch(low_br, "Omega", "F")
    chart = stability_chart([curve_record(cv)], samples=samples, x="Omega", y="F", grid=200)
    region = chart.region
    assert region is not None and region.unstable.any()
    assert "BP curve" in [t.get_text() for t in chart.ax.get_legend().get_texts()]
    om_c = np.array([p.params["Omega"] for p in cv.points])
    F_c = np.array([p.params["F"] for p in cv.points])
    rng = np.random.default_rng(5)
    verdicts = []
    for om, F in zip(rng.uniform(om_c.min(), om_c.max(), 40),
                     rng.uniform(F_c.min(), F_c.max(), 40)):
        if np.min(np.hypot((om_c - om) / 0.004, (F_c - F) / 0.04)) < 1.0:
            continue  # within a few raster cells of the boundary
        unstable = _odd_max_multiplier(om, F) > 1.0
        assert region.contains(om, F) == unstable, (om, F)
        verdicts.append(unstable)
    assert len(verdicts) > 15 and 3 <= sum(verdicts) <= len(verdicts) - 3
