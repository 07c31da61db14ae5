"""Two-parameter LP and HB curves of equilibria (casfsi.continuation.curves_equilibria),
checked against the closed forms of the Bogdanov–Takens, cusp and Bautin normal forms
(Kuznetsov, Elements of applied bifurcation theory, §8.2–8.4)."""
import casadi as ca
import numpy as np
import pytest

from casfsi import System
from casfsi.continuation import ContinuationSettings, continue_branch, switch
from casfsi.continuation.equilibria import EquilibriumProblem

ST = dict(ds=0.05, ds_max=0.05, max_steps=200)


def _system(f_of, n, names, defaults, name):
    x, p = ca.SX.sym("x", n), ca.SX.sym("p", len(names))
    return System.from_expr(f_of(x, p), x, p, param_names=names, defaults=defaults,
                            labels=[f"x{i}" for i in range(n)], name=name, compile=False)


def test_bogdanov_takens_lp_and_hb_curves_meet_at_the_closed_form_bt_point():
    # x' = y, y' = β1 + β2 x + x² − x y: LP curve β1 = β2²/4, HB curve β1 = 0 (β2 < 0,
    # ω² = −β2), both ending at the BT point (β1, β2) = (0, 0)
    s = _system(lambda x, p: ca.vertcat(x[1], p[0] + p[1] * x[0] + x[0] ** 2 - x[0] * x[1]),
                2, ["beta1", "beta2"], [-0.5, -1.0], "bt_nf")
    x0 = 0.5 - np.sqrt(0.75)
    eq = continue_branch(EquilibriumProblem(s, "beta1"), [x0, 0.0], -0.5,
                         ContinuationSettings(**ST, lam_min=-0.6, lam_max=0.3))
    hb, lp = eq.of_kind("HB")[0], eq.of_kind("LP")[0]
    fold = switch(eq, lp, "beta2", to=0.5)
    hopf = switch(eq, hb, "beta2", to=0.5)
    for cv in (fold, hopf):
        assert cv.status == "left_range"
        bts = cv.of_kind("BT")
        assert len(bts) == 1 and bts[0].status == "located"
        assert abs(bts[0].point.params["beta1"]) < 1e-8
        assert abs(bts[0].point.params["beta2"]) < 1e-8
    for p in fold.points:
        assert p.params["beta1"] == pytest.approx(p.params["beta2"] ** 2 / 4, abs=1e-10)
    for p in hopf.points:
        assert abs(p.params["beta1"]) < 1e-10
        assert p.record["curve"]["kappa"] == pytest.approx(-p.params["beta2"], abs=1e-10)
    assert hopf.of_kind("GH") == [] and fold.of_kind("CP") == []


def test_cusp_point_on_the_fold_curve():
    # x' = β1 + β2 x − x³: folds β1 = ∓2 (β2/3)^{3/2}, cusp at (0, 0)
    s = _system(lambda x, p: p[0] + p[1] * x[0] - x[0] ** 3, 1, ["beta1", "beta2"],
                [-1.0, 1.0], "cusp_nf")
    x0 = float(np.real(np.roots([-1, 0, 1, -1.0])[np.isreal(np.roots([-1, 0, 1, -1.0]))][0]))
    eq = continue_branch(EquilibriumProblem(s, "beta1"), [x0], -1.0,
                         ContinuationSettings(**ST, lam_min=-1.0, lam_max=1.0))
    lps = eq.of_kind("LP")
    assert len(lps) == 2
    cv = switch(eq, lps[0], "beta2", to=-0.5)
    cps = cv.of_kind("CP")
    assert len(cps) == 1 and cps[0].status == "located"
    assert abs(cps[0].point.params["beta1"]) < 1e-8 and abs(cps[0].point.params["beta2"]) < 1e-8
    # down to the cusp and back up along the other fold to β2 = 1
    assert cv.status == "left_range" and cv.points[-1].lam == pytest.approx(1.0, abs=1e-9)
    assert cv.points[-1].params["beta1"] == pytest.approx(lps[1].lam, abs=1e-10)
    for p in cv.points:
        b2 = p.params["beta2"]
        assert abs(p.params["beta1"]) == pytest.approx(2 * (b2 / 3) ** 1.5, abs=1e-9)


def test_generalized_hopf_point_and_lyapunov_coefficient():
    # ż = (β1 + i) z + β2 z|z|² − z|z|⁴: Hopf curve β1 = 0, ℓ1 ∝ β2, GH at β2 = 0
    def f(x, p):
        r2 = x[0] ** 2 + x[1] ** 2
        a = p[0] + p[1] * r2 - r2 ** 2
        return ca.vertcat(a * x[0] - x[1], x[0] + a * x[1])
    s = _system(f, 2, ["beta1", "beta2"], [-0.5, -1.0], "bautin_nf")
    eq = continue_branch(EquilibriumProblem(s, "beta1"), [0.0, 0.0], -0.5,
                         ContinuationSettings(**ST, lam_min=-0.6, lam_max=0.3))
    hb = eq.of_kind("HB")[0]
    cv = switch(eq, hb, "beta2", to=1.0)
    gh = cv.of_kind("GH")
    assert len(gh) == 1 and gh[0].status == "located"
    assert abs(gh[0].point.params["beta2"]) < 1e-8 and abs(gh[0].point.params["beta1"]) < 1e-10
    # ℓ1 = 2 β2 / ω for ⟨q, q⟩ = ⟨p, q⟩ = 1 (|z|² = 2|w|² for q = (1, −i)/√2), ω = 1
    cp = cv._problem
    for p in cv.points[::7]:
        l1 = cp.lyapunov(p.u, p.lam)
        assert l1 == pytest.approx(2 * p.params["beta2"], abs=1e-9)


def test_equilibrium_curve_bad_input_names_the_point():
    s = _system(lambda x, p: p[0] + p[1] * x[0] - x[0] ** 3, 1, ["beta1", "beta2"],
                [-1.0, 1.0], "cusp_nf")
    x0 = float(np.real(np.roots([-1, 0, 1, -1.0])[np.isreal(np.roots([-1, 0, 1, -1.0]))][0]))
    eq = continue_branch(EquilibriumProblem(s, "beta1"), [x0], -1.0,
                         ContinuationSettings(**ST, lam_min=-1.0, lam_max=1.0))
    lp = eq.of_kind("LP")[0]
    with pytest.raises(ValueError, match=r"unknown parameter 'nope'.*LP point at beta1=0\.38"):
        switch(eq, lp, "nope", to=1.0)


def _z2_system():
    # a' = μa + d − a³ + εac, b' = ε − b − b³ + a², c' = b − 2c + ad, d' = εa − d + d³:
    # equivariant under (a, d) ↦ (−a, −d). On the fixed subspace a = d = 0: b = s with
    # s + s³ = ε, c = s/2, and the odd block [[μ + εc, 1], [ε, −1]] is singular on
    # μ = −ε(1 + s/2): the pitchfork locus in closed (parametric) form.
    def f(x, p):
        a, b, c, d = (x[i] for i in range(4))
        mu, eps = p[0], p[1]
        return ca.vertcat(mu * a + d - a ** 3 + eps * a * c, eps - b - b ** 3 + a ** 2,
                          b - 2 * c + a * d, eps * a - d + d ** 3)
    x, p = ca.SX.sym("x", 4), ca.SX.sym("p", 2)
    return System.from_expr(f(x, p), x, p, param_names=["mu", "eps"], defaults=[-2.0, 0.5],
                            labels=["a", "b", "c", "d"], name="z2_pitchfork", compile=False)


def _symmetric_branch(s, eps0=0.5):
    r = np.roots([1, 0, 1, -eps0])
    b0 = float(r[np.abs(r.imag) < 1e-12][0].real)
    prob = EquilibriumProblem(s, "mu")
    return continue_branch(prob, [0.0, b0, b0 / 2, 0.0], -2.0,
                           ContinuationSettings(**ST, lam_min=-2.0, lam_max=0.0)), b0


def test_symmetry_breaking_pitchfork_curve_is_the_closed_form_locus():
    s = _z2_system()
    eq, b0 = _symmetric_branch(s)
    bps = eq.of_kind("BP")
    assert len(bps) == 1 and abs(bps[0].lam + 0.5 * (1 + b0 / 2)) < 1e-8
    for to in (2.0, -0.9):
        cv = switch(eq, bps[0], "eps", to=to, symmetry=["a", "d"],
                    settings=ContinuationSettings(ds=0.1, ds_max=0.2, max_steps=200))
        assert cv.status == "left_range" and cv.points[-1].lam == pytest.approx(to, abs=1e-9)
        assert len(cv.points) > 10
        cp = cv._problem
        for p in cv.points:
            x = cp.state(p.u)
            b, eps, mu = x[1], p.params["eps"], p.params["mu"]
            assert x[0] == 0.0 and x[3] == 0.0
            assert abs(b + b ** 3 - eps) < 1e-10
            assert abs(x[2] - b / 2) < 1e-10
            assert abs(mu + eps * (1 + b / 2)) < 1e-10
            # the full Jacobian is singular there (an eigenvalue 0, from the odd block)
            assert np.min(np.abs(p.stability.values)) < 1e-8
        assert cv.curve["kind"] == "BP" and cv.special == []
    # the odd block's trace μ + εc − 1 = −ε − 1 vanishes at ε = −1: a double zero eigenvalue,
    # the Z2-symmetric Bogdanov–Takens point (b³ + b + 1 = 0 there), crossed by the curve
    cv = switch(eq, bps[0], "eps", to=-1.5, symmetry=["a", "d"],
                settings=ContinuationSettings(ds=0.1, ds_max=0.2, max_steps=200))
    assert cv.status == "left_range"
    bts = cv.of_kind("BT")
    assert len(bts) == 1 and bts[0].status == "located"
    r = np.roots([1, 0, 1, 1.0])
    b_bt = float(r[np.abs(r.imag) < 1e-12][0].real)
    assert abs(bts[0].point.params["eps"] + 1.0) < 1e-8
    assert abs(bts[0].point.params["mu"] - (1 + b_bt / 2)) < 1e-8


def test_symmetry_declaration_errors_name_the_point():
    s = _z2_system()
    eq, _ = _symmetric_branch(s)
    bp = eq.of_kind("BP")[0]
    with pytest.raises(ValueError, match=r"BP point at mu=-0\.6.*needs symmetry="):
        switch(eq, bp, "eps", to=1.0)
    with pytest.raises(ValueError, match=r"symmetry: unknown state 'q'"):
        switch(eq, bp, "eps", to=1.0, symmetry=["q"])
    with pytest.raises(ValueError, match=r"not equivariant under the sign change of \['a'\]"):
        switch(eq, bp, "eps", to=1.0, symmetry=["a"])
    with pytest.raises(ValueError, match=r"not equivariant under the sign change of \['b'\]"):
        switch(eq, bp, "eps", to=1.0, symmetry=["b"])
    import dataclasses
    regular = dataclasses.replace(bp, point=eq.points[0])
    with pytest.raises(ValueError, match=r"BP point at mu=-2 does not break the declared "
                                         r"symmetry.*smallest singular value"):
        switch(eq, regular, "eps", to=1.0, symmetry=["a", "d"])
    lp_like = dataclasses.replace(bp, kind=type(bp.kind)("LP"))
    with pytest.raises(ValueError, match=r"symmetry= applies to BP curves only, not to the LP"):
        switch(eq, lp_like, "eps", to=1.0, symmetry=["a", "d"])
