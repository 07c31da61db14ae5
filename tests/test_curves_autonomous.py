"""Two-parameter LP, PD and TR curves of autonomous periodic orbits (period an unknown, integral
phase condition), against closed forms (casfsi.continuation.curves).

Test system (autonomous, 6 states): the Hopf normal form with a quintic term in polar form
ṙ = r(μ + a r² − r⁴), θ̇ = ω + b r² (ω = 1, b = 0.5), written in x = r cos θ, y = r sin θ,
plus two linear blocks driven by it:

* flip block Y' = [α I + [[x, y], [y, −x]] + (θ̇/2) J] Y (α = −0.4): on a cycle of radius r it
  is α I + r P(θ) + (θ̇/2) J with P(θ) = [[cos θ, sin θ], [sin θ, −cos θ]], so Y(t) =
  R(θ/2) diag(e^{(α+r)t}, e^{(α−r)t}) Y(0) and after one period (θ/2 advances by π) the
  multipliers are −e^{(α±r)T}: a flip exactly where r = 0.4;
* Neimark–Sacker block Z' = (σ₃ I + ω₃ J) Z, σ₃ = a − 0.4 + μ/2, ω₃ = 0.37: multipliers
  e^{σ₃T ± iω₃T}, on the unit circle exactly on the line σ₃ = 0.

Cycles have r² = s with μ + a s − s² = 0 and period T = 2π/(ω + b s); the cyclic fold (two
cycles merge) is the curve μ = −a²/4 with s = a/2. Hence, in closed form: LP curve μ = −a²/4
with LPPD at a = 0.32 (s = a/2 = 0.16) and LPNS at a²/8 − a + 0.4 = 0; PD curve s = 0.16, i.e.
μ = 0.0256 − 0.16 a, with LPPD at a = 0.32 and PDNS at 0.92 a = 0.3872; TR curve a + μ/2 = 0.4
with κ = cos θ = cos(2π ω₃/(ω + b s)), R3 where ω + b s = 3ω₃, LPNS at the fold, PDNS at s = 0.16.
"""
import casadi as ca
import numpy as np
import pytest

from casfsi import System
from casfsi.continuation.collocation import PeriodicProblem, newton
from casfsi.continuation.core import ContinuationSettings, continue_branch
from casfsi.continuation.curves import continue_curve

OM, B, ALPHA, OMEGA_NS = 1.0, 0.5, -0.4, 0.37
A_LPNS = 4.0 - np.sqrt(16.0 - 3.2)          # a²/8 − a + 0.4 = 0
A_PDNS = 0.3872 / 0.92


def hopf_quintic_with_blocks():
    s, p = ca.SX.sym("s", 6), ca.SX.sym("p", 2)
    mu, a = p[0], p[1]
    x, y, y1, y2, z1, z2 = (s[i] for i in range(6))
    r2 = x ** 2 + y ** 2
    g, w = mu + a * r2 - r2 ** 2, OM + B * r2
    sig3 = a - 0.4 + 0.5 * mu
    f = ca.vertcat(g * x - w * y, w * x + g * y,
                   ALPHA * y1 + (x * y1 + y * y2) - w / 2 * y2,
                   ALPHA * y2 + (y * y1 - x * y2) + w / 2 * y1,
                   sig3 * z1 - OMEGA_NS * z2, sig3 * z2 + OMEGA_NS * z1)
    return System.from_expr(f, s, p, param_names=["mu", "a"], defaults=[0.35, 0.25],
                            labels=["x", "y", "y1", "y2", "z1", "z2"],
                            name="hopf_quintic_blocks", compile=False)


def _radius2(mu, a):
    """s = r² of the large cycle."""
    return (a + np.sqrt(a * a + 4 * mu)) / 2


@pytest.fixture(scope="module")
def branch():
    """The μ branch of large cycles at a = 0.25, from μ = 0.35 down to the cyclic fold."""
    system = hopf_quintic_with_blocks()
    mu0, a0 = 0.35, 0.25
    prob = PeriodicProblem(system, "mu", ntst=20, ncol=4, params=[mu0, a0])
    s0 = _radius2(mu0, a0)
    tau = np.linspace(0.0, 1.0, 200)
    X = np.zeros((tau.size, 6))
    X[:, 0], X[:, 1] = np.sqrt(s0) * np.cos(2 * np.pi * tau), np.sqrt(s0) * np.sin(2 * np.pi * tau)
    u0 = prob.from_samples(tau, X, 2 * np.pi / (OM + B * s0))
    prob.set_reference(u0)
    u0, ok, _ = newton(prob, u0, mu0)
    assert ok
    st = ContinuationSettings(ds=-0.01, ds_max=0.05, max_steps=300, lam_min=-0.1, lam_max=0.4,
                              stop_at={"LP"})
    br = continue_branch(prob, u0, mu0, st)
    assert [sp.kind.value for sp in br.special] == ["TR", "PD", "LP"]
    return br, prob


def _orbit_s(curve, point):
    cp = curve._problem
    X = cp.orbit.states(cp.orbit_u(point))
    return float(np.mean(X[:, 0] ** 2 + X[:, 1] ** 2)), float(cp.orbit_u(point)[-1])


def test_one_parameter_points_of_the_autonomous_branch(branch):
    br, _ = branch
    tr, pd, lp = br.special
    assert abs(tr.lam - 0.3) < 1e-10                       # σ₃ = 0 at a = 0.25
    assert abs(pd.lam - (0.16 ** 2 - 0.25 * 0.16)) < 1e-10  # s = 0.16
    assert abs(lp.lam + 0.25 ** 2 / 4) < 1e-10


def test_cyclic_fold_curve_is_mu_equals_minus_a_squared_over_4(branch):
    br, prob = branch
    cv = continue_curve(br, br.of_kind("LP")[0], "a", to=0.5, problem=prob)
    assert cv.status == "left_range" and cv.points[-1].lam == pytest.approx(0.5, abs=1e-9)
    for p in cv.points:
        a, mu = p.params["a"], p.params["mu"]
        assert abs(mu + a * a / 4) < 1e-10
        s, T = _orbit_s(cv, p)
        assert abs(s - a / 2) < 1e-8
        assert abs(T - 2 * np.pi / (OM + B * a / 2)) < 1e-8
    assert [sp.kind.value for sp in cv.special] == ["LPPD", "LPNS"]
    assert all(sp.status == "located" for sp in cv.special)
    lppd, lpns = cv.special
    assert abs(lppd.point.params["a"] - 0.32) < 1e-9
    assert abs(lppd.point.params["mu"] + 0.32 ** 2 / 4) < 1e-9
    assert abs(lpns.point.params["a"] - A_LPNS) < 1e-9
    assert abs(abs(lpns.data["multiplier"]) - 1.0) < 1e-8


def test_autonomous_pd_curve_passes_lppd_and_pdns(branch):
    br, prob = branch
    cv = continue_curve(br, br.of_kind("PD")[0], "a", to=0.5, problem=prob)
    assert cv.status == "left_range"
    for p in cv.points:
        assert abs(p.params["mu"] - (0.0256 - 0.16 * p.params["a"])) < 1e-9
        assert abs(_orbit_s(cv, p)[0] - 0.16) < 1e-8
    assert [sp.kind.value for sp in cv.special] == ["LPPD", "PDNS"]
    lppd, pdns = cv.special
    assert abs(lppd.point.params["a"] - 0.32) < 1e-9
    assert abs(pdns.point.params["a"] - A_PDNS) < 1e-9
    assert abs(pdns.point.params["mu"] - (0.0256 - 0.16 * A_PDNS)) < 1e-9


def test_autonomous_tr_curve_kappa_and_its_codim2_points(branch):
    """Past the fold the small cycle shrinks onto the equilibrium at the Hopf–Hopf point
    (μ, a) = (0, 0.4), where the discretised curve passes through the collapsed orbit and
    retraces itself (r ↦ −r is the same orbit half a period later): every codimension-two
    point it reports is still at its closed form."""
    br, prob = branch
    cv = continue_curve(br, br.of_kind("TR")[0], "a", to=0.5, problem=prob,
                        settings=ContinuationSettings(ds=0.02, ds_max=0.2, max_steps=300))
    for p in cv.points:
        a, mu = p.params["a"], p.params["mu"]
        assert abs(a + 0.5 * mu - 0.4) < 1e-10
        s, _ = _orbit_s(cv, p)
        assert abs(p.record["curve"]["kappa"] - np.cos(2 * np.pi * OMEGA_NS / (OM + B * s))) \
            < 1e-8
    kinds = [sp.kind.value for sp in cv.special]
    assert kinds[:3] == ["R3", "LPNS", "PDNS"]
    a_r3 = (0.8 - ((3 * OMEGA_NS - OM) / B) ** 2) / (2 - (3 * OMEGA_NS - OM) / B)
    ref = {"R3": a_r3, "LPNS": A_LPNS, "PDNS": A_PDNS}
    for sp in cv.special:
        assert abs(sp.point.params["a"] - ref[sp.kind.value]) < 1e-9, sp.kind


def test_from_the_equilibria_through_hopf_to_the_cyclic_fold_curve():
    """The user's path on the plain quintic Hopf normal form (2 states): equilibria in μ →
    subcritical HB at μ = 0 → switch onto the cycles → their fold → switch with param2 onto
    the LP curve, which is μ = −a²/4 (closed form) to 1e-10."""
    from casfsi.continuation import switch
    from casfsi.continuation.equilibria import EquilibriumProblem
    z, p = ca.SX.sym("z", 2), ca.SX.sym("p", 2)
    mu, a = p[0], p[1]
    r2 = z[0] ** 2 + z[1] ** 2
    g, w = mu + a * r2 - r2 ** 2, OM + B * r2
    s = System.from_expr(ca.vertcat(g * z[0] - w * z[1], w * z[0] + g * z[1]), z, p,
                         param_names=["mu", "a"], defaults=[0.1, 0.25], labels=["x", "y"],
                         name="hopf_quintic", compile=False)
    eq = continue_branch(EquilibriumProblem(s, "mu"), [0.0, 0.0], 0.1,
                         ContinuationSettings(ds=-0.05, ds_max=0.1, max_steps=50, lam_min=-0.2,
                                              lam_max=0.2))
    hb = eq.of_kind("HB")[0]
    assert abs(hb.lam) < 1e-10
    cyc = switch(eq, hb, settings=ContinuationSettings(ds=0.005, ds_max=0.02, max_steps=200,
                                                       lam_min=-0.2, lam_max=0.1,
                                                       stop_at={"LP"}), ntst=20)
    lp = cyc.of_kind("LP")[0]
    assert abs(lp.lam + 0.25 ** 2 / 4) < 1e-9
    cv = switch(cyc, lp, "a", to=0.4)
    assert cv.status == "left_range" and cv.points[-1].lam == pytest.approx(0.4, abs=1e-9)
    for pt in cv.points:
        assert abs(pt.params["mu"] + pt.params["a"] ** 2 / 4) < 1e-10
