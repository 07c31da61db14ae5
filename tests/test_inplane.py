"""``System.from_case(case, inplane="quasi-static")``: the plate System on (w, ẇ) with u, v at
their minimiser y*(w) (physics.md §1.8, von Kármán: Π quadratic in y = (u, v) for given w), against
the full System of the same case (13-dof set of physics §3.2) and against linear algebra done here.

Every claim is checked with something outside the condensation: the full System's own
equilibria, spectra and time histories, and Π of the full model minimised over y by a linear
solve written in this file.
"""
import dataclasses

import casadi as ca
import numpy as np
import pytest
import scipy.linalg

import casfsi
from casfsi.continuation import (ContinuationSettings, EquilibriumProblem, continue_branch,
                                 switch_branch)
from casfsi.dynamics import IntegratorSettings, simulate
from casfsi.analysis import modes as md
from casfsi.model.basis import plate_basis
from casfsi.model.energy import Role
from casfsi.model.lagrange import (build_model, case_signals, inplane_condensation,
                                   potential_derivatives)

H = 0.002
#: 13-dof set of physics.md §3.2 (w11 w21 w31; u21 u41 u61 u81; v12 v14 v16 v18 v22 v34), plus a
#: uniform pressure pulsation a_p (a forced orbit at U = 0), without the gradient load
OVERRIDES = {"basis.w": [{"m": [1, 2, 3], "n": [1]}],
             "basis.u": [{"m": [2, 4, 6, 8], "n": [1]}],
             "basis.v": [{"m": [1], "n": [2, 4, 6, 8]}, {"m": [2], "n": [2]},
                         {"m": [3], "n": [4]}],
             "pressure.a_p": [40.0], "pressure.b_p": [0.0], "pressure.gradient_load": False}


@pytest.fixture(scope="module")
def pair():
    case = casfsi.load_case("plate-pulsatile", OVERRIDES)
    return case, casfsi.System.from_case(case), casfsi.System.from_case(case, inplane="quasi-static")


def _newton(s, x, p, iters=12):
    """Plain Newton on f(0, x, p) = 0 (written here; a few iterations past convergence)."""
    x = np.array(x, float)
    for _ in range(iters):
        x = x - np.linalg.solve(s.dfdx(0.0, x, p), s.f(0.0, x, p))
    return x


def _U_div(s):
    """Smallest U with K(U) = K0 − U² K1 singular, K from the System's Jacobian at rest."""
    N = s.n_states // 2
    M = s.equations.M

    def K(U):
        return -M @ s.dfdx(0.0, np.zeros(2 * N), s.params({"flow.U": U, "pressure.a_p[1]": 0.0,
                                                           "flow.ratio": 0.0}))[N:, :N]
    K0 = K(0.0)
    lam = scipy.linalg.eigvals(K0, K0 - K(1.0))
    lam = lam[np.isfinite(lam)]
    return float(np.sqrt(np.min(lam.real[(lam.real > 0) & (np.abs(lam.imag) < 1e-9 * lam.real)])))


def test_labels_meta_and_refusals(pair):
    case, full, red = pair
    c = red.inplane
    assert red.labels == ("w1,1", "w2,1", "w3,1", "w1,1_dot", "w2,1_dot", "w3,1_dot")
    assert red.meta["inplane"] == "quasi-static" and full.meta["inplane"] == "dynamic"
    assert red.meta["condensed"] == [lab for lab in full.labels[:13] if lab[0] in "uv"]
    assert full.inplane is None and c.labels_y == tuple(red.meta["condensed"])
    # K_yy is the (u, v) block of the full rest stiffness (constant: Π quadratic in y)
    Y = list(c.Y)
    np.testing.assert_allclose(c.K_yy, full.equations.K0[np.ix_(Y, Y)], rtol=1e-13,
                               atol=1e-13 * np.max(np.abs(c.K_yy)))
    with pytest.raises(ValueError, match="inplane: must be one of"):
        casfsi.System.from_case(case, inplane="static", compile=False)


def test_term_not_quadratic_in_uv_is_refused_by_name():
    """A potential u² w² (not quadratic in y for given w) is refused, naming the term."""
    @dataclasses.dataclass(frozen=True)
    class UWCoupling:
        role = Role.POTENTIAL

        def expr(self, f, p):
            return f["u_x"] ** 2 + f["w_x"] ** 2 + f["u"] ** 2 * f["w"] ** 2

    basis = plate_basis(1.0, 1.0, [("w", 1, 1), ("u", 2, 1)])
    terms = [UWCoupling()]
    model = build_model(basis, terms, (), [])
    with pytest.raises(ValueError, match="UWCoupling"):
        inplane_condensation(model, terms=terms)


def test_static_state_under_p_mean_equals_full(pair):
    """p̄ = 200 Pa at U = 0 (membrane-dominated: w ≈ 2 h): the static state (docs/physics.md §8.1,
    continuation in the load factor, then Newton here) of the reduced System is the full
    System's, w and u, v = y*(w)."""
    _, full, red = pair
    p = full.params({"pressure.p_mean": 200.0, "flow.U": 0.0})
    sr, sf = md.static_state(red, p, flow="quiescent"), md.static_state(full, p, flow="quiescent")
    assert sr.status == sf.status == "converged"
    xr = _newton(red, np.r_[sr.q, np.zeros(3)], p)
    xf = _newton(full, np.r_[sf.q, np.zeros(13)], p)
    c = red.inplane
    w_full = xf[list(c.W)]
    assert np.max(np.abs(w_full)) > H            # large deflection: the coupling matters
    # both Newton-converged to rounding (cond(J) ≈ 1e8 on the full one): assert 1e-10
    np.testing.assert_allclose(xr[:3], w_full, rtol=0, atol=1e-10 * np.max(np.abs(w_full)))
    y, yd = c.inplane(0.0, xr, p)
    np.testing.assert_allclose(y, xf[list(c.Y)], rtol=0, atol=1e-10 * np.max(np.abs(y)))
    assert np.max(np.abs(yd)) == 0.0              # static: ẇ = 0, no pulsation at t = 0 … T
    np.testing.assert_allclose(c.lift(0.0, xr, p), xf, rtol=0, atol=1e-10 * np.max(np.abs(xf)))


def test_divergence_and_buckled_branch_equal_full(pair):
    """Divergence speed (linear, identical matrices at q = 0) and an equilibrium of the
    buckled branch at U ≈ 1.25 U_div (followed on the reduced System from its BP, then
    Newton on both)."""
    _, full, red = pair
    U_div = _U_div(red)
    assert U_div == pytest.approx(_U_div(full), rel=1e-12)   # generalized eig, rounding
    p = red.params({"pressure.p_mean": 0.0, "pressure.a_p[1]": 0.0, "flow.ratio": 0.0})
    prob = EquilibriumProblem(red, "flow.U", p=p, weights=np.full(red.n_states, 1.0 / H ** 2))
    sett = ContinuationSettings(ds=0.25, ds_max=0.5, max_steps=100, lam_min=-0.1,
                                lam_max=1.25 * U_div, detect={"BP"})
    trivial = continue_branch(prob, np.zeros(red.n_states), 0.0, sett)
    bp = trivial.of_kind("BP")[0]
    assert bp.point.lam == pytest.approx(U_div, rel=1e-8)     # BP located to 1e-10 in s
    buckled = switch_branch(trivial, bp, dataclasses.replace(sett, ds=0.02, ds_max=0.25))
    last = buckled.points[-1]
    U = float(last.lam)
    assert U > 1.1 * U_div and np.max(np.abs(last.u[:3])) > 0.5 * H
    pU = red.params({"flow.U": U}, base=p)
    xr = _newton(red, last.u, pU)
    xf = _newton(full, red.inplane.lift(0.0, xr, pU), pU)
    scale = np.max(np.abs(xr))
    np.testing.assert_allclose(xf[list(red.inplane.W)], xr[:3], rtol=0, atol=1e-10 * scale)
    y, _ = red.inplane.inplane(0.0, xr, pU)
    np.testing.assert_allclose(xf[list(red.inplane.Y)], y, rtol=0,
                               atol=1e-10 * np.max(np.abs(y)))


def test_linear_frequencies_at_rest_unchanged(pair):
    """At q = 0 the in-plane coordinates decouple linearly (Π_wy ∝ w), so the w frequencies
    of the reduced System are the full System's lowest ones (quiescent, and gyroscopic with
    mean flow at 0.8 U_div), to rounding."""
    _, full, red = pair
    U_div = _U_div(red)
    for flow, U in (("quiescent", 0.0), ("mean", 0.8 * U_div)):
        p = full.params({"flow.U": U, "pressure.p_mean": 0.0})
        mr = md.natural_modes(red, np.zeros(3), p, flow=flow)
        mf = md.natural_modes(full, np.zeros(13), p, flow=flow)
        assert len(mr.omega) == 3
        # eigensolvers on matrices equal to rounding: 1e-12 relative
        np.testing.assert_allclose(mr.omega, mf.omega[:3], rtol=1e-12)
        assert mf.omega[3] > 100 * mf.omega[2]     # the next ones are in-plane (ω ≈ 3e4)


def test_reduced_potential_is_full_potential_minimised_over_uv(pair):
    """Π_red(w) = min_y Π(w, y), Π = V − W of the full model (its own polynomial tables),
    minimised here by a linear solve on its Hessian (exact: quadratic in y); the reduced
    forces −M ẅ at ẇ = 0 are the central differences of that minimum (envelope theorem), and
    the reduced stiffness block of the Jacobian is that of the forces."""
    case, full, red = pair
    model, c = full.model, red.inplane
    N = model.n
    q, t = ca.SX.sym("q", N), ca.SX.sym("t")
    psym = ca.SX.sym("p", len(model.param_names))
    P = {nm: psym[i] for i, nm in enumerate(model.param_names)}
    Pi, g, Hs = potential_derivatives(model, q, psym, case_signals(case, t, P))
    fun = ca.Function("Pi", [q, t, psym], [Pi, g, Hs])
    p = full.params({"flow.U": 0.5 * _U_div(red), "pressure.p_mean": 100.0, "flow.ratio": 0.0,
                     "flow.Omega": 3.0})
    W, Y = list(c.W), list(c.Y)
    M = red.equations.M

    def pi_min(w):
        q0 = np.zeros(N)
        q0[W] = w
        _, g0, H0 = (np.asarray(v).squeeze() for v in fun(q0, 0.0, p))
        q0[Y] = -np.linalg.solve(H0[np.ix_(Y, Y)], g0[Y])
        Pv, g1, _ = (np.asarray(v).squeeze() for v in fun(q0, 0.0, p))
        return float(Pv), g1[Y], q0

    rng = np.random.default_rng(7)
    for _ in range(3):
        w = rng.normal(size=3) * 2 * H
        x = np.r_[w, np.zeros(3)]
        Pm, gy, q0 = pi_min(w)
        assert np.max(np.abs(gy)) < 1e-9 * np.max(np.abs(c.K_yy @ q0[Y]))   # stationary
        # same polynomial summed in two orders: rounding, 1e-12 of the terms' size
        Pr = c.potential(0.0, x, p)
        assert abs(Pr - Pm) < 1e-12 * (abs(Pm) + 0.5 * abs(q0[Y] @ c.K_yy @ q0[Y]))
        # central differences, step 1e-6·2h: truncation ~1e-12, rounding ~1e-10 relative
        d = 2e-6 * H
        grad = np.array([(pi_min(w + d * e)[0] - pi_min(w - d * e)[0]) / (2 * d)
                         for e in np.eye(3)])
        force = M @ red.f(0.0, x, p)[3:]
        np.testing.assert_allclose(-force, grad, rtol=0, atol=1e-6 * np.max(np.abs(grad)))
        Kc = np.array([(M @ (red.f(0.0, x + d * e, p) - red.f(0.0, x - d * e, p))[3:]) / (2 * d)
                       for e in np.eye(6)[:3]]).T
        Kj = M @ red.dfdx(0.0, x, p)[3:, :3]
        np.testing.assert_allclose(Kj, Kc, rtol=0, atol=1e-6 * np.max(np.abs(Kj)))


def test_forced_orbit_amplitude_equals_full_integration(pair):
    """Uniform pressure pulsation p_s = 40 Pa cos Ωt at U = 0, Ω = 0.9 ω1 (response ≈ 0.75 h:
    membrane stiffening present): CVODES on the full System (u, v dynamic, BDF) and on the
    reduced one, same grid, after 20 periods.

    Estimate of the neglected in-plane dynamics: y* oscillates at 2Ω (quadratic in w); its
    inertia and its modal damping C_yy = 2ζ ω_j M_yy (physics.md §9, ω_j ≥ ω_y,min ≈ 3.3e4 rad/s)
    shift y relative to y* by ε = (2Ω/ω_y)² + 2ζ(2Ω/ω_y) ≈ 4e-7 + 8e-5; the w response
    changes by at most this fraction (the membrane force is part of the restoring force).
    """
    _, full, red = pair
    c = red.inplane
    p0 = red.params({"flow.U": 0.0, "pressure.p_mean": 0.0})
    w1 = float(md.natural_modes(red, np.zeros(3), p0, flow="quiescent").omega[0])
    Om = 0.9 * w1
    p = red.params({"flow.Omega": Om}, base=p0)
    Y = list(c.Y)
    wy = np.sqrt(scipy.linalg.eigh(c.K_yy, full.equations.M[np.ix_(Y, Y)], eigvals_only=True))
    zeta = p[red.param_index("damping.zeta")]
    r = 2 * Om / np.min(wy)
    eps = r ** 2 + 2 * zeta * r
    ist = IntegratorSettings(rtol=1e-8, atol=1e-12, max_order=2)
    tr_r = simulate(red, None, p, periods=2, samples_per_period=256, transient=20, settings=ist)
    tr_f = simulate(full, None, p, periods=2, samples_per_period=256, transient=20, settings=ist)
    assert tr_r.status == tr_f.status == "ok"
    wr, wf = tr_r.x[:, :3], tr_f.x[:, list(c.W)]
    amp_r, amp_f = np.max(np.abs(wr[:, 0])), np.max(np.abs(wf[:, 0]))
    assert amp_r > 0.5 * H
    # measured: amplitude 7e-7, time history 8e-6 (the damping lag of y); assert ε
    assert abs(amp_f / amp_r - 1) < eps
    assert np.max(np.abs(wf - wr)) < eps * amp_r
    # the full in-plane coordinates follow y*(w, t) of the reduced orbit to the same order
    yq = c.inplane(tr_r.t, tr_r.x, p)[0]
    assert np.max(np.abs(tr_f.x[:, Y] - yq)) < 3 * eps * np.max(np.abs(yq))


def test_follower_pressure_is_condensed_with_time_dependent_ystar():
    """The follower work −p_s w (u,x + v,y) (physics.md §5.3) is linear in y: allowed, and then y*
    depends on t through p_s(t) = p̄ + a_p cos Ωt: y* = y_w(w) + p_s(t) y_f(w), so
    ẏ* at ẇ = 0 is ṗ_s(t) (y*(t_a) − y*(t_b))/(p_s(t_a) − p_s(t_b)) exactly."""
    ov = dict(OVERRIDES, **{"pressure.follower": True})
    red = casfsi.System.from_case("plate-pulsatile", inplane="quasi-static", compile=False,
                                  overrides=ov)
    c = red.inplane
    Om, pm, ap = 5.0, 100.0, 40.0
    p = red.params({"pressure.p_mean": pm, "flow.Omega": Om, "flow.U": 0.0})
    x = np.r_[np.array([1.0, -0.5, 0.3]) * 0.1 * H, np.zeros(3)]
    ta, tb, t0 = 0.0, np.pi / Om, 0.3
    yf = (c.inplane(ta, x, p)[0] - c.inplane(tb, x, p)[0]) / (2 * ap)   # p_s: 140 and 60 Pa
    _, yd = c.inplane(t0, x, p)
    expected = yf * (-ap * Om * np.sin(Om * t0))
    assert np.max(np.abs(yd)) > 0
    # rounding of the difference of y* (y_w and p_s y_f of similar size here): 1e-9
    np.testing.assert_allclose(yd, expected, rtol=0, atol=1e-9 * np.max(np.abs(yd)))


def test_info_command_builds_the_condensed_system(tmp_path, capsys):
    """``casfsi info plate-pulsatile --inplane quasi-static``: 29-dof case, 9 w coordinates
    kept (18 states); a pulse-wave shell (not condensed: tests/test_inplane_shell.py) is
    reported as not available, with the reason."""
    import json

    from casfsi import cli
    path = tmp_path / "info.json"
    assert cli.main(["info", "plate-pulsatile", "--inplane", "quasi-static",
                     "--json", str(path)]) == 0
    data = json.loads(path.read_text())
    assert data["model"]["n_states"] == 18 and data["model"]["inplane"] == "quasi-static"
    small = [f'basis.{f}=[{{m=[1], n=[2], family="c"}}]' for f in "uvw"]
    assert cli.main(["info", "dacron-pulsewave", "--inplane", "quasi-static", "--json", str(path)]
                    + [a for kv in small for a in ("--case-set", kv)]) == 0
    data = json.loads(path.read_text())
    assert not data["model"]["available"] and "pulse-wave" in data["model"]["reason"]
    capsys.readouterr()
