"""Neimark–Sacker (TR) detection and Floquet multipliers on a model with stiff damped modes.

The two-mass Duffing chain (studies.benchmarks.chain, N = 2, F = 0.5: TR at Ω ≈ 1.35882 rad/s)
is embedded in M = 60 stiff linear modes (120 states), eigenfrequencies 50–500× the forcing
frequency, damping ratio 0.05, driven by x1 (one-way, weak coupling c = 0.01):

    q_k'' + 2 ζ_f ω_k q_k' + ω_k² (q_k − c x1) = 0.

The coupling is lower block-triangular, so the embedded system's multipliers are exactly those
of the chain plus those of the fast modes, exp(λ_k T) with |·| = exp(−ζ_f ω_k T) < 1e-6: the
combined TR is the chain's TR (the independent reference: the chain alone), and the
multipliers are checked against CVODES monodromy integration. On the NTST = 20 mesh the fast
modes have |λ|·h·T = 16–160: Gauss–Legendre collocation (A- but not L-stable, |R(z)| → 1)
gives them spurious multipliers |μ| ≈ 0.3–0.8; Radau IIA (``nodes="radau"``, L-stable) gives
them ≈ 0.
"""
import casadi as ca
import numpy as np
import pytest

from casfsi.continuation import floquet
from casfsi.continuation.collocation import PeriodicProblem, newton, radau_points
from casfsi.continuation.core import ContinuationSettings, continue_branch
from casfsi.continuation.periodic import frequency_response
from casfsi.system import System
from studies.benchmarks._common import chain

M_FAST, COUPLING, ZETA_FAST = 60, 0.01, 0.05
NTST = 20


def embedded_chain(M=M_FAST, ratio=(50.0, 500.0), omega_ref=1.36, beta=0.0):
    """Chain N = 2 (states x1, x2, v1, v2 as in ``chain``) with M fast modes q_k, states
    ordered (x, q, v, q'); ω_k geometric from ratio[0]·omega_ref to ratio[1]·omega_ref (rad/s)."""
    x, v = ca.SX.sym("x", 2), ca.SX.sym("v", 2)
    q, w = ca.SX.sym("q", M), ca.SX.sym("w", M)
    t, p = ca.SX.sym("t"), ca.SX.sym("p", 5)
    z, a, F, Om, kc = (p[i] for i in range(5))
    acc = [-2 * z * v[0] - x[0] - a * x[0] ** 3 - kc * (x[0] - x[1]) + F * ca.cos(Om * t),
           -2 * z * v[1] - x[1] - a * x[1] ** 3 - kc * (x[1] - x[0])]
    om = omega_ref * np.geomspace(ratio[0], ratio[1], M)
    accq = [-2 * ZETA_FAST * om[k] * w[k] - om[k] ** 2 * ((1 + beta * x[0]) * q[k]
                                                          - COUPLING * x[0])
            for k in range(M)]
    return System.from_expr(ca.vertcat(v, w, *acc, *accq), ca.vertcat(x, q, v, w), p, t,
                            param_names=["zeta", "alpha", "F", "Omega", "k"],
                            defaults=[0.05, 1.0, 0.5, 1.2, 0.5], forcing_parameter="Omega",
                            name=f"chain2_stiff{M}")


@pytest.fixture(scope="module")
def small():
    """The chain alone (Gauss collocation): its branch and first TR point."""
    fr = frequency_response(chain(2, F=0.5, Omega=1.2), 1.2, 1.8, amplitude=0.5, ntst=NTST,
                            ncol=4, settings=ContinuationSettings(ds=0.01, ds_max=0.05,
                                                                  max_steps=400))
    tr = fr.branch.of_kind("TR")
    assert tr, fr.branch
    return fr, tr[0]


@pytest.fixture(scope="module")
def big():
    return embedded_chain()


def embedded_start(small_problem, u_small, system, nodes):
    """A PeriodicProblem of the embedded system and the chain's orbit u_small lifted to it
    (fast modes at their quasi-static response q = c x1, q' = c v1)."""
    prob = PeriodicProblem(system, "Omega", NTST, 4, params=small_problem.base_params,
                           nodes=nodes)
    X = small_problem.evaluate_orbit(u_small, prob.node_times())
    X[-1] = X[0]
    lift = np.hstack([X[:, :2], COUPLING * np.repeat(X[:, :1], M_FAST, axis=1),
                      X[:, 2:], COUPLING * np.repeat(X[:, 2:3], M_FAST, axis=1)])
    return prob, lift.ravel()


def embedded_tr(small, system, nodes):
    """Continue the embedded orbit across the chain's TR; returns (branch, TR points)."""
    fr, tr = small
    a = fr.branch.points[max(tr.index - 3, 0)]
    prob, u0 = embedded_start(fr.problem, a.u, system, nodes)
    u0, ok, _ = newton(prob, u0, a.lam)
    assert ok
    lo, hi = sorted((a.lam, tr.point.lam))
    settings = ContinuationSettings(ds=0.005, ds_max=0.01, max_steps=60,
                                    direction=1 if tr.point.lam > a.lam else -1,
                                    lam_min=lo - 0.01, lam_max=hi + 0.01, detect={"TR"})
    branch = continue_branch(prob, u0, a.lam, settings)
    return branch, branch.of_kind("TR")


def cvodes_multipliers(problem, point, system):
    X0 = problem.states(point.u)[0]
    Phi, xT = floquet.monodromy_by_integration(system, X0, problem.params(point.lam),
                                               problem.period(point.u, point.lam), tol=1e-10)
    assert np.max(np.abs(xT - X0)) < 1e-5           # the collocation orbit is periodic
    mu = np.linalg.eigvals(Phi)
    return mu[np.argsort(-np.abs(mu))]


def test_radau_points_are_the_radau_iia_nodes():
    """Radau IIA, 2 stages: c = (1/3, 1), b = (3/4, 1/4) (Hairer–Wanner II, Table IV.5.5);
    the m-point rule integrates ζ^k exactly up to k = 2m − 2."""
    z, w = radau_points(2)
    assert np.allclose(z, [1 / 3, 1]) and np.allclose(w, [0.75, 0.25])
    for m in range(2, 8):
        z, w = radau_points(m)
        assert z[-1] == 1.0 and np.all(np.diff(z) > 0) and z[0] > 0
        for k in range(2 * m - 1):
            assert abs(w @ z ** k - 1.0 / (k + 1)) < 1e-13


def test_chain_tr_confirmed_by_cvodes(small):
    """The reference TR: a complex pair on the unit circle by CVODES monodromy to 1e-6."""
    fr, tr = small
    assert abs(tr.point.lam - 1.35882) < 1e-5
    mu = cvodes_multipliers(fr.problem, tr.point, fr.problem.system)
    cpx = mu[np.abs(mu.imag) > 1e-3]
    assert np.min(np.abs(np.abs(cpx) - 1.0)) < 1e-6


@pytest.mark.parametrize("nodes", [pytest.param("equispaced", marks=pytest.mark.slow), "radau"])
def test_embedded_tr_matches_chain(small, big, nodes):
    """Same TR as the chain alone to 1e-6, with Gauss (one discretisation, exact block
    triangularity: agrees to rounding; slow, 170 s at load 14) and with Radau (order 7 vs 8 at
    NTST 20)."""
    branch, trs = embedded_tr(small, big, nodes)
    assert len(trs) == 1, branch
    assert abs(trs[0].point.lam - small[1].point.lam) < 1e-6


@pytest.mark.parametrize("ratio, beta", [((50.0, 500.0), 0.0),
                                         pytest.param((500.0, 5000.0), 0.5,
                                                      marks=pytest.mark.slow)])
def test_radau_has_no_spurious_multipliers(small, big, ratio, beta):
    """Radau multipliers equal CVODES' to 1e-6 (all 4 + 2M = 124, the fast ones ≈ 0); the
    Gauss ones of the fast modes are spurious (|μ| > 0.1 where exp(λT) < 1e-6): the failure Radau fixes.
    Second case, toward the shell models: modes 500–5000× Ω (|λ|hT up to 1600) with
    time-periodic stiffness ω_k²(1 + β x1(t)) (the Jacobian still block-triangular)."""
    fr, tr = small
    if beta or ratio != (50.0, 500.0):
        big = embedded_chain(ratio=ratio, beta=beta)
    for nodes in ("radau", "equispaced"):
        prob, u = embedded_start(fr.problem, tr.point.u, big, nodes)
        u, ok, _ = newton(prob, u, tr.point.lam)
        assert ok
        pt = type("P", (), {"u": u, "lam": tr.point.lam})
        ref = cvodes_multipliers(prob, pt, big)
        mu = np.asarray(prob.stability(u, tr.point.lam).values)
        assert np.sum(np.abs(ref) > 1e-6) == 4       # the chain's 4, the fast ones decayed
        if nodes == "radau":
            assert np.max(np.abs(mu[:4] - ref[:4])) < 1e-6
            assert np.max(np.abs(mu[4:])) < 1e-6
            # the condensed linear algebra (halved LU of the second-order form) agrees
            cond = PeriodicProblem(big, "Omega", NTST, 4, params=prob.base_params,
                                   nodes="radau", linear_solver="condensed")
            mu_c = np.asarray(cond.stability(u, tr.point.lam).values)
            assert np.max(np.abs(mu_c[:4] - ref[:4])) < 1e-6
            assert np.max(np.abs(mu_c[4:])) < 1e-6
        else:
            assert np.sum(np.abs(mu) > 0.1) > 4 + 2 * M_FAST // 2


def test_radau_autonomous_orbits_closed_form():
    """nodes="radau" on an autonomous orbit (phase condition with the Radau quadrature): the
    Hopf normal form's cycles have radius √μ, period 2π and multiplier exp(−4πμ) (closed form)."""
    from casfsi.continuation.periodic import start_from_hopf
    x, p = ca.SX.sym("x", 2), ca.SX.sym("p", 1)
    mu, r2 = p[0], x[0] ** 2 + x[1] ** 2
    f = ca.vertcat(mu * x[0] - x[1] - x[0] * r2, x[0] + mu * x[1] - x[1] * r2)
    s = System.from_expr(f, x, p, param_names=["mu"], defaults=[0.0], labels=["x", "y"],
                         name="hopf_nf")
    prob, u0, lam0, tangent = start_from_hopf(s, "mu", 0.0, [0.0, 0.0], 1.0, [1.0, -1j],
                                              amplitude=1e-3, ntst=20, ncol=4, nodes="radau")
    st = ContinuationSettings(ds=0.01, ds_max=0.05, max_steps=100, lam_max=0.3,
                              newton_tol=1e-10)
    br = continue_branch(prob, u0, lam0, st, tangent=tangent)
    assert br.status == "left_range", br.message
    pts = [pt for pt in br.points[1:] if pt.lam > 1e-3]
    assert len(pts) > 5
    for pt in pts:
        assert pt.record["amplitude"]["x"] == pytest.approx(np.sqrt(pt.lam), rel=1e-7)
        assert pt.u[-1] == pytest.approx(2 * np.pi, rel=1e-7)
        m = np.sort(np.abs(pt.stability.values))
        assert m[0] == pytest.approx(np.exp(-4 * np.pi * pt.lam), rel=1e-6)
        assert m[1] == pytest.approx(1.0, abs=1e-6)
