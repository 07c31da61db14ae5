"""Pseudo-arclength core: branches, events and branch switching against closed forms.

The problems are the minimal ``AlgebraicProblem`` of tests/problems.py (CasADi AD Jacobians,
numpy eigenvalues), so nothing here depends on casfsi.continuation.equilibria.
"""
import dataclasses
import math

import casadi as ca
import numpy as np
import pytest
import scipy.sparse as sp

import problems
from casfsi.continuation import (ContinuationSettings, Corrector, PointKind, continue_branch,
                                 switch_branch)
from casfsi.continuation import bordered, stepper


def settings(**kw):
    base = dict(ds=0.05, ds_max=0.1, max_steps=400)
    base.update(kw)
    return ContinuationSettings(**base)


def lams(branch, kind):
    return [sp_.point.lam for sp_ in branch.of_kind(kind)]


# ---------------------------------------------------------------------------------- folds
@pytest.fixture(scope="module")
def cubic_branch():
    pr = problems.cubic_fold_2d()
    x0 = -2.0
    # λ = x − x³/3 decreases as x grows past -2: direction -1 runs through both folds
    return continue_branch(pr, [x0, x0], x0 - x0 ** 3 / 3,
                           settings(lam_min=-1.5, lam_max=1.5, direction=-1))


def test_folds_of_the_cubic_located_to_1e_9(cubic_branch):
    br = cubic_branch
    lp = br.of_kind(PointKind.LP)
    assert [sp_.status for sp_ in lp] == ["located", "located"]
    # closed form: LP at x = ±1, λ = ±2/3; the location tolerance 1e-10 in arclength gives λ
    # to O(1e-20) at a fold (λ is quadratic in s there) and x to |τ_x|·1e-10; assert 1e-9
    got = sorted((sp_.point.lam, sp_.point.u[0]) for sp_ in lp)
    assert got[0] == pytest.approx((-2 / 3, -1.0), abs=1e-9)
    assert got[1] == pytest.approx((2 / 3, 1.0), abs=1e-9)
    for sp_ in lp:  # the λ-component of the tangent vanishes there (it is the test function)
        assert abs(sp_.point.tangent[-1]) < 1e-9


def test_cubic_points_lie_on_the_closed_form_curve(cubic_branch):
    br = cubic_branch
    x = np.array([p.u[0] for p in br.points])
    y = np.array([p.u[1] for p in br.points])
    # Newton tolerance 1e-10 on the update (quadratic convergence): residual ~1e-16; assert 1e-9
    np.testing.assert_allclose(br.lam, x - x ** 3 / 3, atol=1e-9)
    np.testing.assert_allclose(y, x, atol=1e-9)
    # the whole S-curve from x = -2 to the far branch, passing both folds
    assert br.status == "left_range" and x[-1] > 1.0


def test_left_range_ends_exactly_on_the_bound(cubic_branch):
    br = cubic_branch
    # located by Brent in arclength to 1e-10 on g = λ - bound (|dλ/ds| <= 1): assert 1e-9
    assert br.lam[-1] == pytest.approx(-1.5, abs=1e-9)
    assert np.all(br.lam <= 1.5 + 1e-12) and np.all(br.lam >= -1.5 - 1e-12)


def test_tangents_are_unit_null_vectors(cubic_branch):
    pr = problems.cubic_fold_2d()
    for p in cubic_branch.points:
        F_u, F_l = pr.jacobian(p.u, p.lam)
        J = np.column_stack([F_u.toarray(), F_l])
        # the null vector comes from one LU solve of a well-conditioned bordered system
        assert np.linalg.norm(J @ p.tangent) < 1e-10
        assert np.linalg.norm(p.tangent) == pytest.approx(1.0, abs=1e-12)


def test_stability_changes_at_the_folds(cubic_branch):
    # closed form: F_u eigenvalues -1 + x² and -1: stable iff |x| < 1
    br = cubic_branch
    for p in br.points:
        if abs(abs(p.u[0]) - 1.0) > 1e-6:
            assert p.stability.stable == (abs(p.u[0]) < 1.0)
            assert p.stability.n_unstable == int(abs(p.u[0]) > 1.0)


def test_newton_and_ipopt_give_the_same_points():
    pr = problems.cubic_fold_2d()
    s = settings(lam_min=-1.0, lam_max=1.0, detect={"LP"}, direction=-1)
    x0 = -1.8
    res = {}
    for corr in (Corrector.NEWTON, Corrector.IPOPT):
        br = continue_branch(pr, [x0, x0], x0 - x0 ** 3 / 3,
                             dataclasses.replace(s, corrector=corr))
        res[corr] = sorted(lams(br, "LP"))
        assert br.status == "left_range", br.message
    # both correctors converge to newton_tol = 1e-10 and share the location: assert 1e-8
    np.testing.assert_allclose(res[Corrector.NEWTON], res[Corrector.IPOPT], atol=1e-8)
    np.testing.assert_allclose(res[Corrector.IPOPT], [-2 / 3, 2 / 3], atol=1e-8)


# ---------------------------------------------------------------------------------- branch points
@pytest.fixture(scope="module")
def trivial_branch():
    pr = problems.diagonal_pitchfork()
    return pr, continue_branch(pr, np.zeros(3), 0.0, settings(lam_max=3.0))


def test_branch_points_of_the_diagonal_problem(trivial_branch):
    _, br = trivial_branch
    bp = br.of_kind(PointKind.BP)
    # closed form: BPs at λ = c_i; the trial point may be shifted by a quarter locate_tol
    # (1e-10) when the secant hits the singular point exactly; assert 1e-9
    np.testing.assert_allclose(sorted(lams(br, "BP")), [0.5, 1.0, 2.0], atol=1e-9)
    assert all(s.status == "located" for s in bp)
    assert not br.of_kind(PointKind.LP)  # λ increases monotonically on u = 0
    for s in bp:  # special points lie inside their bracket of accepted points
        assert min(s.interval) <= s.point.lam <= max(s.interval)


def test_stability_count_on_the_trivial_branch(trivial_branch):
    _, br = trivial_branch
    c = np.array([0.5, 1.0, 2.0])
    for p in br.points:
        if np.min(np.abs(p.lam - c)) > 1e-6:  # closed form: eigenvalues λ - c_i
            assert p.stability.n_unstable == int(np.sum(c < p.lam))


@pytest.mark.parametrize("sign", [1, -1])
def test_switch_at_pitchfork_onto_sqrt_branch(trivial_branch, sign):
    pr, br = trivial_branch
    bp = min(br.of_kind(PointKind.BP), key=lambda s: abs(s.point.lam - 1.0))
    new = switch_branch(br, bp, settings(ds=sign * 0.05, lam_max=2.5))
    assert new.status == "left_range", new.message
    u = np.array([p.u for p in new.points])
    lam = new.lam
    # closed form: u_1 = ±√(λ − 1), u_0 = u_2 = 0; Newton-converged points: assert 1e-9
    np.testing.assert_allclose(u[:, 1] ** 2, lam - 1.0, atol=1e-9)
    np.testing.assert_allclose(u[:, [0, 2]], 0.0, atol=1e-9)
    assert np.all(sign * u[2:, 1] > 0)  # sign(ds) chooses the half-branch
    assert new.points[0].lam == pytest.approx(1.0, abs=1e-9)  # starts at the BP
    # the ±√ branch from λ = 1 crosses λ = 2 where (λ − 2) u_2 − u_2³ gets a BP too
    np.testing.assert_allclose(lams(new, "BP"), [2.0], atol=1e-9)


def test_switch_at_transcritical_follows_the_oblique_branch():
    pr = problems.transcritical_1d()
    br = continue_branch(pr, [0.0], -1.0, settings(lam_max=1.0))
    (bp,) = br.of_kind(PointKind.BP)
    assert bp.point.lam == pytest.approx(0.0, abs=1e-9)
    for sign in (1, -1):
        new = switch_branch(br, bp, settings(ds=sign * 0.05, lam_min=-1.0, lam_max=1.0))
        x = np.array([p.u[0] for p in new.points])
        # closed form: the other branch is x = λ (the ABE gives the oblique direction, the
        # orthogonal rule would not); assert 1e-9 as for converged points
        np.testing.assert_allclose(x, new.lam, atol=1e-9)
        assert new.lam[-1] == pytest.approx(float(sign), abs=1e-9)


# ---------------------------------------------------------------------------------- Hopf (generic)
def test_problem_test_function_located_by_the_core():
    pr = problems.shifted_hopf()
    br = continue_branch(pr, [1.0, -1.0], -1.0, settings(lam_max=1.0))
    (hb,) = br.of_kind(PointKind.HB)
    # closed form: eigenvalues μ ± i, HB at μ = 0 on the branch (1, μ); Brent on the problem's
    # test function (= Re of the pair) to locate_tol 1e-10 in arclength; assert 1e-9
    assert hb.point.lam == pytest.approx(0.0, abs=1e-9)
    assert hb.point.u == pytest.approx([1.0, 0.0], abs=1e-9)
    assert hb.data["omega"] == pytest.approx(1.0, rel=1e-9)
    assert hb.status == "located"
    assert [p.stability.n_unstable for p in br.points if abs(p.lam) > 1e-6] == \
        [2 * int(p.lam > 0) for p in br.points if abs(p.lam) > 1e-6]


def test_stop_at_hopf():
    pr = problems.hopf_nf_problem()
    br = continue_branch(pr, [0.0, 0.0], -1.0, settings(lam_max=1.0, stop_at={"HB"}))
    assert br.status == "stopped_at"
    assert br.points[-1] is br.special[-1].point
    assert br.points[-1].lam == pytest.approx(0.0, abs=1e-9)


def test_rejected_event_is_not_reported():
    pr = problems.hopf_nf_problem(reject={PointKind.HB})
    br = continue_branch(pr, [0.0, 0.0], -1.0, settings(lam_max=1.0))
    assert br.status == "left_range" and not br.special
    assert any("rejected" in w for w in br.warnings)


# ---------------------------------------------------------------------------------- loops, steps
def test_closed_loop_is_done_with_both_folds():
    br = continue_branch(problems.circle(), [-1.0], 0.0, settings(ds=0.05, ds_max=0.2))
    assert br.status == "done", br.message
    # closed form: LPs at λ = ±1, x = 0 (λ quadratic in s near a fold); assert 1e-9
    np.testing.assert_allclose(sorted(lams(br, "LP")), [-1.0, 1.0], atol=1e-9)
    x = np.array([p.u[0] for p in br.points])
    np.testing.assert_allclose(x ** 2 + br.lam ** 2, 1.0, atol=1e-9)


def test_step_grows_to_ds_max_on_an_easy_branch():
    pr = problems.AlgebraicProblem(lambda u, lam: u[0] - 2 * lam, 1)  # a straight line
    br = continue_branch(pr, [0.0], 0.0, settings(ds=0.01, ds_max=0.2, max_steps=20))
    d = [np.linalg.norm(b.z - a.z) for a, b in zip(br.points, br.points[1:])]
    # Newton converges in one iteration on a linear problem: ds ×1.5 per step up to ds_max
    assert d[0] == pytest.approx(0.01, rel=1e-12)
    assert d[1] == pytest.approx(0.015, rel=1e-12)
    assert d[-1] == pytest.approx(0.2, rel=1e-12)
    assert br.status == "max_steps" and len(br.points) == 21
    assert all(p.iterations <= 1 for p in br.points[1:])


def test_tangent_angle_bounded_by_max_angle(cubic_branch):
    w = np.ones(3)
    pts = cubic_branch.points
    angles = [stepper.tangent_angle(a.tangent, b.tangent, w) for a, b in zip(pts, pts[1:])]
    assert max(angles) <= cubic_branch.settings.max_angle + 1e-12


def test_weights_scale_the_arclength():
    w = np.array([4.0, 1.0])  # ‖τ‖_W = 1 with w = 4 on x
    pr = problems.AlgebraicProblem(lambda u, lam: u[0] - lam, 1, weights=w)
    br = continue_branch(pr, [0.0], 0.0, settings(ds=0.01, max_steps=3))
    t = br.points[1].tangent
    # closed form: τ ∝ (1, 1), W-unit: τ = (1, 1)/√5
    np.testing.assert_allclose(t, np.array([1.0, 1.0]) / math.sqrt(5.0), rtol=1e-12)
    dz = br.points[1].z - br.points[0].z
    assert math.sqrt(np.sum(w * dz * dz)) == pytest.approx(0.01, rel=1e-12)


def test_restart_from_a_saved_point_reproduces_the_branch(cubic_branch, tmp_path):
    from casfsi.continuation import Branch
    br = Branch.load(cubic_branch.save(tmp_path / "cubic.npz"))
    k = 5
    p = br.points[k]
    again = continue_branch(problems.cubic_fold_2d(), p.u, p.lam, br.settings, tangent=p.tangent)
    # the restart reaches the same special points and the same end (located to 1e-10)
    np.testing.assert_allclose(sorted(lams(again, "LP")),
                               sorted(s.point.lam for s in br.special if s.index > k), atol=1e-9)
    assert again.points[-1].u == pytest.approx(br.points[-1].u, abs=1e-9)
    assert again.points[0].u == pytest.approx(p.u, abs=1e-12)  # the start point is kept


def test_restart_reversed_goes_back():
    pr = problems.cubic_fold_2d()
    x0 = -2.0
    br = continue_branch(pr, [x0, x0], x0 - x0 ** 3 / 3, settings(max_steps=10))
    p = br.points[-1]
    back = continue_branch(pr, p.u, p.lam, settings(ds=-0.05, max_steps=10), tangent=p.tangent)
    # forwards x decreased (λ increasing); ds < 0 goes back against the saved tangent
    assert back.points[1].u[0] > p.u[0]
    fwd = continue_branch(pr, p.u, p.lam, settings(direction=-1, max_steps=2), tangent=p.tangent)
    assert fwd.points[1].u[0] < p.u[0]  # with a tangent, direction does not reverse
    assert not back.special  # no spurious BP from re-orienting the tangent


# ---------------------------------------------------------------------------------- failures
def test_start_point_without_solution_reports_no_convergence():
    pr = problems.AlgebraicProblem(lambda u, lam: u[0] ** 2 + 1.0 + lam ** 2, 1)
    br = continue_branch(pr, [0.3], 0.0, settings())
    assert br.status == "no_convergence" and br.points == []
    assert "starting point did not converge" in br.message


def test_branch_ending_in_nan_stops_at_min_step_and_keeps_points():
    import casadi as ca
    # u = √λ is defined for λ >= 0 only: going down, the corrector meets NaN for λ < 0
    pr = problems.AlgebraicProblem(lambda u, lam: u[0] - ca.sqrt(lam), 1)
    br = continue_branch(pr, [1.0], 1.0, settings(ds=-0.05, ds_min=1e-4))
    assert br.status == "min_step"
    assert "ds_min" in br.message
    assert len(br.points) > 5
    u = np.array([p.u[0] for p in br.points])
    np.testing.assert_allclose(u, np.sqrt(br.lam), atol=1e-9)  # every kept point is a solution
    assert br.lam[-1] < 0.05


def test_max_steps_status():
    br = continue_branch(problems.circle(), [-1.0], 0.0, settings(ds=0.01, max_steps=7))
    assert br.status == "max_steps" and len(br.points) == 8
    assert br.timing["steps"] == 7


def test_adapt_failure_is_reported_with_points_kept():
    calls = []

    def bad_adapt(u, lam):
        calls.append(lam)
        return None if len(calls) < 3 else np.full_like(u, np.nan)

    pr = problems.AlgebraicProblem(lambda u, lam: u[0] - lam, 1, adapt=bad_adapt)
    br = continue_branch(pr, [0.0], 0.0, settings(ds=0.01))
    assert br.status == "adapt_failed"
    assert len(br.points) == 4  # start, two adapted-fine steps, the step whose adapt failed
    np.testing.assert_allclose([p.u[0] for p in br.points], br.lam, atol=1e-12)


def test_adapt_replacement_is_corrected():
    # adapt perturbs u; the core re-corrects onto the branch
    pr = problems.AlgebraicProblem(lambda u, lam: u[0] - lam ** 2, 1,
                                   adapt=lambda u, lam: u + 1e-3)
    br = continue_branch(pr, [0.0], 0.0, settings(ds=0.05, max_steps=10))
    np.testing.assert_allclose([p.u[0] for p in br.points], br.lam ** 2, atol=1e-10)


def test_bad_start_input_raises():
    pr = problems.circle()
    with pytest.raises(ValueError, match="u0 has 2 entries"):
        continue_branch(pr, [0.0, 1.0], 0.0, settings())
    with pytest.raises(ValueError, match="tangent must have"):
        continue_branch(pr, [0.0], 1.0, settings(), tangent=[1.0])


# ---------------------------------------------------------------------------------- settings
@pytest.mark.parametrize("kw, match", [
    (dict(ds=0.1, ds_max=0.05), r"ds_max=0.05 < \|ds\|=0.1"),
    (dict(ds=0.0), "ds must be finite and nonzero"),
    (dict(ds_min=0.0), "ds_min must be > 0"),
    (dict(ds=1e-9, ds_min=1e-6), r"\|ds\|=1e-09 < ds_min"),
    (dict(max_steps=0), "max_steps must be an integer >= 1"),
    (dict(newton_max_iter=2.5), "newton_max_iter must be an integer"),
    (dict(newton_tol=-1.0), "newton_tol must be > 0"),
    (dict(max_angle=4.0), "max_angle must be in"),
    (dict(direction=0), "direction must be"),
    (dict(lam_min=1.0, lam_max=0.0), "lam_min=1 must be < lam_max=0"),
    (dict(detect={"XX"}), "detect: unknown point kind 'XX'"),
    (dict(stop_at="QQ"), "stop_at: unknown point kind"),
    (dict(corrector="bfgs"), "corrector must be one of"),
    (dict(locate_tol=0.0), "locate_tol must be > 0"),
])
def test_settings_validation(kw, match):
    with pytest.raises(ValueError, match=match):
        ContinuationSettings(**kw)


def test_settings_coercion():
    s = ContinuationSettings(corrector="IPOPT", detect=["lp", PointKind.HB], stop_at="BP")
    assert s.corrector is Corrector.IPOPT
    assert s.detect == frozenset({PointKind.LP, PointKind.HB})
    assert s.stop_at == frozenset({PointKind.BP})


# ---------------------------------------------------------------------------------- linear algebra
def test_bordered_determinant_sign_and_log_equal_numpy():
    rng = np.random.default_rng(3)
    for n in (1, 4, 17):
        for _ in range(5):
            A = sp.random(n, n, density=0.4, random_state=rng) + sp.identity(n) * rng.normal()
            col, row = rng.normal(size=n), rng.normal(size=n + 1)
            fac = bordered.factorize(sp.csc_matrix(A), col, row)
            dense = np.block([[A.toarray(), col[:, None]], [row[None, :]]])
            sign, logdet = np.linalg.slogdet(dense)
            assert fac.sign == sign
            # LU in double precision, well-conditioned random matrices: assert 1e-9 absolute
            assert fac.logdet == pytest.approx(logdet, abs=1e-9)


def test_progress_lines(capsys):
    continue_branch(problems.circle(), [-1.0], 0.0,
                    settings(ds=0.01, max_steps=20, progress=True, progress_every=5))
    err = capsys.readouterr().err
    assert err.count("/20 steps |") == 4  # steps 5, 10, 15, 20
    assert err.count("ETA ") == 4
    assert "LP (located)" in err


# ---------------------------------------------------------------------------------- large n
def test_large_problem_close_events_and_sparse_switching():
    # 500 unknowns: n + 1 > 400 takes the sparse inverse-iteration null vectors; BPs at
    # c_1 = 1.098 and c_2 = 1.196 are closer than ds_max = 0.2, so one step may cross both
    # (no sign change of det): the unstable count (1 -> 3) makes the core halve the step
    c = np.linspace(1.0, 50.0, 500)
    c[0] = 0.5
    pr = problems.LargeDiagonalPitchfork(c)
    s = settings(ds=0.05, ds_max=0.2, lam_max=1.25)
    br = continue_branch(pr, np.zeros(500), 0.0, s)
    # closed form: BPs at λ = c_i; location to 1e-10 in arclength (|τ_λ| = 1); assert 1e-9
    np.testing.assert_allclose(sorted(lams(br, "BP")), c[:3], atol=1e-9)
    assert not br.warnings
    new = switch_branch(br, br.of_kind("BP")[0], s)
    u = np.array([p.u for p in new.points])
    np.testing.assert_allclose(u[:, 0] ** 2, new.lam - 0.5, atol=1e-9)  # u_0 = √(λ − 0.5)
    np.testing.assert_allclose(u[:, 1:], 0.0, atol=1e-9)
    assert new.status == "left_range" and len(new.points) > 5


def test_missed_events_are_reported_when_unresolvable():
    # a complex pair crosses (n_unstable 0 -> 2) but the problem has no HB test function and
    # ds cannot shrink (ds = ds_min): reported as a warning, never silent
    pr = problems.AlgebraicProblem(
        lambda u, mu: ca.vertcat(mu * u[0] - u[1], u[0] + mu * u[1]), 2)
    br = continue_branch(pr, [0.0, 0.0], -0.5, settings(ds=0.1, ds_min=0.1, ds_max=0.1,
                                                        lam_max=0.5))
    assert br.status == "left_range"
    assert any("more than the detected events explain" in w for w in br.warnings)


def test_newton_and_ipopt_locate_the_same_branch_points():
    pr = problems.diagonal_pitchfork(c=(0.5, 1.0))
    out = {}
    for corr in ("newton", "ipopt"):
        br = continue_branch(pr, np.zeros(2), 0.0, settings(lam_max=1.5, corrector=corr))
        out[corr] = sorted(lams(br, "BP"))
    # both correctors solve the same square system to newton_tol = 1e-10: assert 1e-8
    np.testing.assert_allclose(out["newton"], out["ipopt"], atol=1e-8)
    np.testing.assert_allclose(out["ipopt"], [0.5, 1.0], atol=1e-8)


def test_adapt_exception_is_reported_not_raised():
    def raising(u, lam):
        if lam > 0.02:
            raise ValueError("mesh too coarse")
        return None

    pr = problems.AlgebraicProblem(lambda u, lam: u[0] - lam, 1, adapt=raising)
    br = continue_branch(pr, [0.0], 0.0, settings(ds=0.01))
    assert br.status == "adapt_failed" and "mesh too coarse" in br.message
    assert br.lam[-1] > 0.02 and len(br.points) >= 3


# ---------------------------------------------------------------------------------- no closed form
@pytest.fixture(scope="module")
def chain_branch():
    pr = problems.symmetric_chain()
    return pr, continue_branch(pr, np.zeros(4), 0.0, settings(ds=0.1, ds_max=0.3,
                                                              lam_min=-4.0, lam_max=4.0))


def _singular_point_by_fsolve(pr, p):
    """Independent solve of F = 0, F_u v = 0, |v| = 1 (MINPACK hybrd, finite differences),
    started 1e-3 away from the core's point."""
    import scipy.optimize as so
    n = pr.n
    w, V = np.linalg.eigh(pr.jacobian(p.u, p.lam)[0].toarray())
    v0 = V[:, np.argmin(np.abs(w))]

    def G(y):
        x, lam, v = y[:n], y[n], y[n + 1:]
        return np.concatenate([pr.residual(x, lam), pr.jacobian(x, lam)[0] @ v, [v @ v - 1]])

    y0 = np.concatenate([p.u + 1e-3, [p.lam + 1e-3], v0])
    y, _, ier, msg = so.fsolve(G, y0, xtol=1e-14, full_output=True)
    # ier 3: "no further improvement possible" at xtol 1e-14 is convergence to rounding
    assert ier in (1, 3) and np.max(np.abs(G(y))) < 1e-12, msg
    return y[:n], y[n], y[n + 1:]


def test_chain_fold_and_pitchfork_agree_with_an_independent_solve(chain_branch):
    pr, br = chain_branch
    kinds = [s.kind.value for s in br.special]
    assert kinds == ["LP", "BP"], kinds
    for s in br.special:
        x, lam, v = _singular_point_by_fsolve(pr, s.point)
        # λ located to locate_tol = 1e-10 (arclength) vs fsolve at xtol 1e-14: assert 1e-9
        assert s.point.lam == pytest.approx(lam, abs=1e-9)
        # u: the corrector is ill-conditioned along the null vector at the singular point
        # (error ~ rounding/σ_min ~ 1e-8 observed at the BP); assert 1e-6
        np.testing.assert_allclose(s.point.u, x, atol=1e-6)
        # the fold's null vector is symmetric (i ↔ n−1−i), the pitchfork's antisymmetric
        sym = 1.0 if s.kind is PointKind.LP else -1.0
        np.testing.assert_allclose(v, sym * v[::-1], atol=1e-6)
    bp = br.of_kind("BP")[0]
    # the known branch's tangent at the BP is symmetric, the second null vector antisymmetric
    t, phi2 = bp.data["null_vectors"].T
    np.testing.assert_allclose(t[:4], t[3::-1], atol=1e-6)
    np.testing.assert_allclose(phi2[:4], -phi2[3::-1], atol=1e-6)


def test_chain_switch_gives_mirror_image_branches(chain_branch):
    pr, br = chain_branch
    bp = br.of_kind("BP")[0]
    s = settings(ds=0.1, ds_max=0.3, max_steps=25, lam_min=-4.0, lam_max=4.0)
    a = switch_branch(br, bp, s)
    b = switch_branch(br, bp, dataclasses.replace(s, ds=-0.1))
    assert len(a.points) == len(b.points) > 10
    ua = np.array([p.u for p in a.points])
    ub = np.array([p.u for p in b.points])
    # off the symmetric branch: clearly asymmetric points
    assert np.max(np.abs(ua[-1] - ua[-1][::-1])) > 0.1
    # the reflection i ↔ n−1−i maps one half-branch onto the other, step by step (the
    # continuation is equivariant); the BP itself is only symmetric to ~1e-8 (see above)
    np.testing.assert_allclose(ua, ub[:, ::-1], atol=1e-6)
    np.testing.assert_allclose(a.lam, b.lam, atol=1e-6)
    for p in a.points:
        assert np.max(np.abs(pr.residual(p.u, p.lam))) < 1e-10


# ---------------------------------------------------------------------------------- checkpoints
def test_interrupted_run_resumes_from_its_checkpoint(tmp_path):
    from casfsi.continuation import Branch, resume_branch
    x0 = -2.0
    s = settings(lam_min=-1.5, lam_max=1.5, direction=-1)
    full = continue_branch(problems.cubic_fold_2d(), [x0, x0], x0 - x0 ** 3 / 3, s)

    calls = []

    def interrupt(u, lam):  # the run is killed during step 23
        calls.append(lam)
        if len(calls) == 23:
            raise KeyboardInterrupt
        return None

    path = tmp_path / "run.npz"
    pr = problems.cubic_fold_2d(adapt=interrupt)
    with pytest.raises(KeyboardInterrupt):
        continue_branch(pr, [x0, x0], x0 - x0 ** 3 / 3,
                        dataclasses.replace(s, checkpoint=str(path), checkpoint_every=10))
    saved = Branch.load(path)
    assert saved.status == "checkpoint" and saved.timing["steps"] == 20
    done = resume_branch(saved, problem=problems.cubic_fold_2d(),
                         settings=dataclasses.replace(s, checkpoint=str(path)))
    assert done.status == full.status == "left_range"
    # the same folds, located to 1e-10 in both runs; the same end on the bound
    np.testing.assert_allclose(sorted(lams(done, "LP")), sorted(lams(full, "LP")), atol=1e-9)
    assert done.points[-1].u == pytest.approx(full.points[-1].u, abs=1e-9)
    k = len(saved.points) - 1  # the restart point is re-corrected (to rounding), not copied
    assert [p.lam for p in done.points[:k]] == [p.lam for p in saved.points[:k]]
    assert done.points[k].lam == pytest.approx(saved.points[k].lam, abs=1e-12)
    assert [s_.index for s_ in done.special[:len(saved.special)]] == \
        [s_.index for s_ in saved.special]
    assert Branch.load(path).status == "left_range"  # the final state overwrote the checkpoint


def test_lam_weight_shortens_the_steps_in_lambda():
    pr = problems.AlgebraicProblem(lambda u, lam: u[0] - lam, 1)
    br = continue_branch(pr, [0.0], 0.0, settings(ds=0.01, max_steps=2, lam_weight=99.0))
    # closed form: τ ∝ (1, 1) with W = diag(1, 99): τ = (1, 1)/10, the first step moves λ by
    # ds/10
    np.testing.assert_allclose(br.points[1].tangent, [0.1, 0.1], rtol=1e-12)
    assert br.lam[1] == pytest.approx(0.001, rel=1e-12)
    with pytest.raises(ValueError, match="lam_weight must be finite and > 0"):
        settings(lam_weight=0.0)


def test_quadratic_fold():
    pr = problems.AlgebraicProblem(lambda u, lam: lam + u[0] ** 2, 1)
    br = continue_branch(pr, [-1.0], -1.0, settings(lam_min=-1.0, lam_max=1.0))
    (lp,) = br.of_kind(PointKind.LP)
    # closed form: x = ±√(−λ), LP at (0, 0); x is linear in arclength there (|τ_x| = 1), so
    # locate_tol 1e-10 gives x to 1e-10 and λ = −x² to 1e-20; assert 1e-9
    assert lp.point.u[0] == pytest.approx(0.0, abs=1e-9)
    assert lp.point.lam == pytest.approx(0.0, abs=1e-9)
    assert br.status == "left_range" and br.points[-1].u[0] == pytest.approx(1.0, abs=1e-9)
    # stable branch x < 0 (F_x = 2x < 0), unstable x > 0
    for p in br.points:
        if abs(p.u[0]) > 1e-6:
            assert p.stability.stable == (p.u[0] < 0)


def test_switch_on_a_badly_scaled_pitchfork_needs_no_small_ds_min():
    # F = λx − 10⁶x³: the new branch is x = ±10⁻³√λ; with unit weights the hyperplane x = h
    # meets it at λ = 10⁶h², more than h/2 from the predictor for every h > 5e-7 < ds_min; the
    # first point is accepted because its deviation is quadratic in h (checked at h/2)
    pr = problems.AlgebraicProblem(lambda u, lam: lam * u[0] - 1e6 * u[0] ** 3, 1)
    s = settings(ds=0.1, lam_min=-1.0, lam_max=1.0)  # ds_min = 1e-6 (the default)
    br, bp, _ = _bp_of(pr, s)
    new = switch_branch(br, bp, s)
    assert new.status == "left_range", new.message
    x = np.array([p.u[0] for p in new.points])
    np.testing.assert_allclose(1e6 * x ** 2, new.lam, atol=1e-9)  # closed form, converged
    assert np.all(x >= 0) and new.lam[-1] == pytest.approx(1.0, abs=1e-9)
    # the verified half step is kept: the branch starts next to the BP, not at the first point
    assert new.points[1].lam < 0.5 * new.points[2].lam


def test_switch_on_a_pitchfork_in_metres_and_metres_per_second():
    # plate-like scaling: coordinates ~1e-3, λ ~ 10, unit weights (default settings: ds 0.01,
    # ds_min 1e-6). F0 = (λ−10)x0 − 10⁶x0³, F1 = 2x1 − x0: x0 = ±10⁻³√(λ−10), x1 = x0/2
    pr = problems.AlgebraicProblem(
        lambda u, lam: ca.vertcat((lam - 10) * u[0] - 1e6 * u[0] ** 3, 2 * u[1] - u[0]), 2)
    s = ContinuationSettings(lam_min=9.0, lam_max=12.0)
    br = continue_branch(pr, np.zeros(2), 9.0, s)
    (bp,) = br.of_kind("BP")
    assert bp.point.lam == pytest.approx(10.0, abs=1e-9)
    for sign, direction in ((1, 1), (-1, -1)):  # direction picks the half branch (sign of x0)
        new = switch_branch(br, bp, dataclasses.replace(s, direction=direction))
        assert new.status == "left_range", new.message
        u = np.array([p.u for p in new.points[1:]])  # point 0 is the BP (λ to 1e-10)
        # on the closed form to the corrector tolerance (newton_tol 1e-10 on F ~ 1e-3·x): 1e-9
        np.testing.assert_allclose(u[:, 0], sign * 1e-3 * np.sqrt(new.lam[1:] - 10.0),
                                   atol=1e-9)
        np.testing.assert_allclose(u[:, 1], 0.5 * u[:, 0], atol=1e-12)
        assert new.lam[-1] == pytest.approx(12.0, abs=1e-9)
        assert new.points[1].lam - 10.0 < 1.0  # starts near the BP


def test_switch_reports_a_new_branch_outside_the_range():
    # subcritical F = λx + x³: the new branch x = ±√(−λ) lies at λ < 0, outside [0, 1]
    pr = problems.AlgebraicProblem(lambda u, lam: lam * u[0] + u[0] ** 3, 1)
    br = continue_branch(pr, [0.0], 0.5, settings(ds=0.1, lam_min=-1.0, lam_max=1.0,
                                                    direction=-1))
    (bp,) = br.of_kind("BP")
    new = switch_branch(br, bp, settings(ds=0.1, lam_min=0.0, lam_max=1.0))
    assert new.status == "no_convergence" and "lower ds_min" in new.message
    assert "outside" in new.message and not new.points


def _bp_of(pr, s):
    br = continue_branch(pr, [0.0], -1.0, s)
    (bp,) = br.of_kind("BP")
    return br, bp, s


def test_event_exactly_at_an_accepted_point_is_not_duplicated():
    # F = u − λ² from λ = −0.1 with ds chosen so that an accepted point lands on λ = 0 where
    # the problem's test function (λ itself) is exactly 0
    class Exact(problems.AlgebraicProblem):
        def test_functions(self, u, lam, F_u, stab):
            return {PointKind.HB: float(np.round(lam, 12))}  # exactly 0 at λ ≈ 1e-17

    pr = Exact(lambda u, lam: u[0] - lam, 1)
    h = 0.05 * math.sqrt(2.0)  # arclength of a step of 0.05 in λ along u = λ
    br = continue_branch(pr, [-0.1], -0.1, settings(ds=h, ds_max=h, max_steps=4))
    lam = br.lam
    assert np.min(np.abs(lam)) < 1e-15  # the accepted point 2 where the test is exactly 0
    assert len(set(np.round(lam, 12))) == len(lam)  # no point twice
    assert len(br.of_kind("HB")) == 1


def test_settings_from_a_case_table():
    table = {"ds": 0.02, "ds_max": 0.5, "ntst": 40, "detect": ["LP", "HB"]}
    s = ContinuationSettings.from_mapping(table, ignore=("ntst", "ncol"), max_steps=7)
    assert (s.ds, s.ds_max, s.max_steps) == (0.02, 0.5, 7)
    assert s.detect == frozenset({PointKind.LP, PointKind.HB})
    with pytest.raises(ValueError, match=r"unknown continuation settings \['ntst'\]"):
        ContinuationSettings.from_mapping(table)


def test_newton_and_ipopt_agree_on_a_rich_branch():
    # 20-unknown symmetric chain: a snaking branch with many folds and symmetry-breaking BPs,
    # some of them close together (LP/BP pairs 1e-5 apart in λ)
    pr = problems.symmetric_chain(n=20)
    s = settings(ds=0.1, ds_max=0.3, max_steps=120, lam_min=-4.0, lam_max=4.0)
    out = {}
    for corr in ("newton", "ipopt"):
        br = continue_branch(pr, np.zeros(20), 0.0, dataclasses.replace(s, corrector=corr))
        assert not br.warnings and all(sp_.status == "located" for sp_ in br.special)
        out[corr] = [(sp_.kind, sp_.point.lam) for sp_ in br.special]
        for sp_ in br.special:  # each is genuine, checked by a symmetric eigen-solve here
            mu, V = np.linalg.eigh(pr.jacobian(sp_.point.u, sp_.point.lam)[0].toarray())
            k = int(np.argmin(np.abs(mu)))
            # F_u singular (|μ| ~ 1e-11 observed; 1e-7 where an LP and a BP lie 1e-9 apart)
            assert abs(mu[k]) < 1e-6
            # LP: symmetric null vector; BP: antisymmetric (symmetry breaking)
            sign = 1.0 if sp_.kind is PointKind.LP else -1.0
            np.testing.assert_allclose(V[:, k], sign * V[::-1, k], atol=1e-3)
    assert [k for k, _ in out["newton"]] == [k for k, _ in out["ipopt"]]
    assert len(out["newton"]) >= 8
    # both correctors converge to newton_tol = 1e-10 and share the location: assert 1e-8
    np.testing.assert_allclose([v for _, v in out["newton"]], [v for _, v in out["ipopt"]],
                               atol=1e-8)


def test_test_function_undefined_at_trial_points_gives_approximate():
    # an HB test that exists only at the accepted points (NaN elsewhere): the event is kept
    # as "approximate" with a message, the run goes on
    class Flaky(problems.AlgebraicProblem):
        def test_functions(self, u, lam, F_u, stab):
            k = (lam + 0.125) * 20  # accepted points: λ = -0.125 + 0.05 k
            on_grid = abs(k - round(k)) < 1e-9
            return {PointKind.HB: float(lam) if on_grid else math.nan}

    pr = Flaky(lambda u, lam: u[0] - lam, 1)
    h = 0.05 * math.sqrt(2.0)
    br = continue_branch(pr, [-0.125], -0.125, settings(ds=h, ds_max=h, max_steps=4,
                                                        locate_tol=1e-10))
    (hb,) = br.of_kind("HB")
    assert hb.status == "approximate" and "undefined" in hb.data["message"]
    assert br.status == "max_steps" and len(br.points) == 6


# ---------------------------------------------------------------------------------- a real case
@pytest.mark.slow
def test_plate_divergence_against_an_eigenvalue_root_and_switch():
    import scipy.optimize as so
    from casfsi import System
    from casfsi.case import load_case
    from casfsi.commands.static import _pulsation
    from casfsi.continuation.equilibria import EquilibriumProblem
    system = System.from_case(load_case("plate-pulsatile"))
    p = system.params({k: 0.0 for k in system.param_names if _pulsation(k)})
    p = system.params({"flow.U": 0.0}, base=p)
    x0 = np.zeros(system.n_states)
    assert np.max(np.abs(system.f(0.0, x0, p))) == 0.0  # the flat plate is an equilibrium
    pr = EquilibriumProblem(system, "flow.U", p=p)
    s = settings(ds=0.3, ds_max=3.0, ds_min=1e-8, lam_min=0.0, lam_max=12.0)
    br = continue_branch(pr, x0, 0.0, s)
    bps = br.of_kind("BP")
    assert len(bps) >= 1 and all(b.status == "located" for b in bps)
    iu = system.param_index("flow.U")

    U_bp = bps[0].point.lam

    def det(U):  # det ∂f/∂x at the flat plate (numpy slogdet), scaled near the root
        q = p.copy()
        q[iu] = U
        sign, logdet = np.linalg.slogdet(system.dfdx(0.0, x0, q))
        return sign * math.exp(logdet - ref)

    ref = np.linalg.slogdet(system.dfdx(0.0, x0, pr.params(U_bp - 0.05)))[1]
    root = so.brentq(det, U_bp - 0.05, U_bp + 0.05, xtol=1e-13)
    # divergence speed: location 1e-10 in arclength (|τ_U| = 1 on the flat branch) vs brentq
    # at 1e-13 on an independent dense determinant; assert 1e-8 relative
    assert U_bp == pytest.approx(root, rel=1e-8)
    new = switch_branch(br, bps[0], s)
    assert new.status == "left_range", new.message
    for pt in new.points:  # equilibria of the compiled system, off the flat state
        assert np.max(np.abs(system.f(0.0, pt.u, pr.params(pt.lam)))) < 1e-8
    assert np.max(np.abs(new.points[-1].u)) > 1e-4


def test_permutation_parity_against_inversion_count():
    """The LU determinant sign uses the permutation parity; check it against inversions."""
    from casfsi.continuation.bordered import perm_parity as _perm_parity

    def by_inversions(p):
        return (-1) ** sum(p[i] > p[j] for i in range(len(p)) for j in range(i + 1, len(p)))

    rng = np.random.default_rng(7)
    for n in (1, 2, 3, 6, 11):
        for _ in range(30):
            p = rng.permutation(n)
            assert _perm_parity(p) == by_inversions(p)


@pytest.mark.slow
def test_plate_switch_with_unit_weights_matches_the_thickness_scaled_run():
    # coordinates in m (deflections ~h = 2 mm), U in m/s: with unit weights the new branch
    # U − U_BP ∝ (w/h)² bends within ~1e-6 of arclength, below ds_min; switching must work
    # anyway and give the branch found with weights 1/h² (the coordinates in thicknesses)
    from casfsi import System
    from casfsi.case import load_case
    from casfsi.commands.static import _pulsation
    from casfsi.continuation.equilibria import EquilibriumProblem, find_equilibrium
    case = load_case("plate-pulsatile")
    system = System.from_case(case)
    p = system.params({k: 0.0 for k in system.param_names if _pulsation(k)})
    p = system.params({"flow.U": 0.0}, base=p)
    x0 = np.zeros(system.n_states)
    s = ContinuationSettings(lam_min=0.0, lam_max=20.0, max_steps=400)
    divergences = _flat_plate_divergence_speeds(system, p, 12.0)
    runs = {}
    w_h = np.full(system.n_states, 1 / case.structure.h ** 2)
    for name, w in (("unit", None), ("scaled", w_h)):
        pr = EquilibriumProblem(system, "flow.U", p=p, weights=w)
        br = continue_branch(pr, x0, 0.0, s)
        bps = br.of_kind("BP")
        # the first two divergence speeds: zeros of the flat plate's dense determinant
        # (numpy), independent of the continuation; location 1e-10 in arclength, assert 1e-8
        np.testing.assert_allclose([b.lam for b in bps[:2]], divergences[:2], rtol=1e-8)
        for ib in (0, 1):
            for ds in ((0.5, 0.01, 0.001) if name == "unit" else (0.01,)):
                steps = 40 if name == "unit" else 300  # the reference covers U up to 20
                new = switch_branch(br, bps[ib], dataclasses.replace(
                    s, ds=ds, ds_max=max(ds, 0.1), max_steps=steps))
                assert new.status in ("left_range", "max_steps") and len(new.points) > 5, \
                    (name, ib, ds, new.message)
                runs[name, ib, ds] = new
    for (name, ib, ds), new in runs.items():
        ref = runs["scaled", ib, 0.01]
        ref_lam = ref.lam
        assert np.max(np.abs(new.points[-1].u)) > 0.3 * case.structure.h  # off the flat plate
        compared = 0
        for pt in new.points[1:]:
            # the same branch: Newton at the point's U from the nearest point of the scaled
            # run, moved along its tangent, converges back to it (both to newton_tol 1e-10;
            # assert 1e-9 m)
            k = int(np.argmin(np.abs(ref_lam - pt.lam)))
            t = ref.points[k].tangent
            if abs(ref_lam[k] - pt.lam) > 0.2 or abs(t[-1]) < 1e-3:
                continue
            guess = ref.points[k].u + (pt.lam - ref_lam[k]) * t[:-1] / t[-1]
            eq = find_equilibrium(system, guess, p=system.params({"flow.U": pt.lam}, base=p))
            assert eq.success
            np.testing.assert_allclose(eq.x, pt.u, atol=1e-9)
            compared += 1
        assert compared >= min(5, len(new.points) - 1), (name, ib, ds)


def _flat_plate_divergence_speeds(system, p, U_max, dU=0.01):
    """Zeros in (0, U_max] m/s of det ∂f/∂x at the flat plate (numpy slogdet, scanned at dU
    and refined by brentq to 1e-13 m/s): the speeds where a real eigenvalue crosses 0."""
    import scipy.optimize as so
    iu = system.param_index("flow.U")
    x0 = np.zeros(system.n_states)

    def jac(U):
        q = np.array(p, float)
        q[iu] = U
        return system.dfdx(0.0, x0, q)

    ref = np.linalg.slogdet(jac(0.0))[1]

    def det(U):
        sign, logdet = np.linalg.slogdet(jac(U))
        return sign * math.exp(logdet - ref)

    grid = np.arange(0.0, U_max + dU / 2, dU)
    d = np.array([det(U) for U in grid])
    return [so.brentq(det, grid[i], grid[i + 1], xtol=1e-13)
            for i in np.flatnonzero(d[:-1] * d[1:] < 0)]


def test_lp_bp_location_computes_stability_only_at_the_located_point(monkeypatch):
    # the core's LP/BP tests (tangent λ-component, det sign) need no eigenvalues at the Brent
    # trial points: the branch must be identical to one evaluating every trial point fully
    pr = problems.symmetric_chain(n=20)
    calls = {"n": 0}
    stability = type(pr).stability

    def counted(self, u, lam, F_u):
        calls["n"] += 1
        return stability(self, u, lam, F_u)

    monkeypatch.setattr(type(pr), "stability", counted)
    s = settings(ds=0.1, ds_max=0.3, max_steps=60, lam_min=-4.0, lam_max=4.0)
    evaluate, complete = stepper.Stepper.evaluate, stepper.Stepper.complete
    counts = {"made": 0, "full": 0, "completed": 0}

    def counted_evaluate(self, z, t, fac, it, partial=False):
        counts["made" if partial else "full"] += 1
        return evaluate(self, z, t, fac, it, partial)

    def counted_complete(self, st):  # also called by every full evaluate
        counts["completed"] += st.partial
        return complete(self, st)

    monkeypatch.setattr(stepper.Stepper, "evaluate", counted_evaluate)
    monkeypatch.setattr(stepper.Stepper, "complete", counted_complete)
    lazy = continue_branch(pr, np.zeros(20), 0.0, s)
    n_lazy, calls["n"], lazy_counts = calls["n"], 0, dict(counts)
    monkeypatch.setattr(stepper.Stepper, "evaluate",
                        lambda self, z, t, fac, it, partial=False: evaluate(self, z, t, fac, it))
    full = continue_branch(pr, np.zeros(20), 0.0, s)
    n_full = calls["n"]
    assert len(lazy.special) >= 4 and lazy.status == full.status
    assert len(lazy.points) == len(full.points)
    for a, b in zip(lazy.points, full.points):  # bit for bit
        assert np.array_equal(a.z, b.z) and np.array_equal(a.tangent, b.tangent)
        assert a.tests == b.tests
        assert np.array_equal(a.stability.values, b.stability.values)
    assert [(x.kind, x.index, x.lam, x.status) for x in lazy.special] == \
        [(x.kind, x.index, x.lam, x.status) for x in full.special]
    # the eigen-solves saved are the trial points never completed (each LP/BP location has
    # several, the located one is completed); the rest of the run is unchanged
    n_loc = sum(x.kind in (PointKind.LP, PointKind.BP) for x in lazy.special)
    trials_completed = lazy_counts["completed"] - lazy_counts["full"]
    assert n_full - n_lazy == lazy_counts["made"] - trials_completed >= 2 * n_loc


# ------------------------------------------- every change of the unstable count explained
def _two_real_crossings_system(pair_re):
    """x' = f(x, λ) with the trivial branch x = 0 and the closed-form eigenvalues of ∂f/∂x
    there: λ − 1 and λ − 1.01 (real, through 0 at the BPs λ = 1 and 1.01) and the pair
    pair_re(λ) ± 2i. Between the two real crossings their sum passes 0 (a neutral saddle):
    the HB test changes sign there without a Hopf point."""
    from casfsi import System
    x, lam = ca.SX.sym("x", 4), ca.SX.sym("lam")
    r = x[2] ** 2 + x[3] ** 2
    a = pair_re(lam)
    f = ca.vertcat((lam - 1.0) * x[0] - x[0] ** 3, (lam - 1.01) * x[1] - x[1] ** 3,
                   a * x[2] + 2.0 * x[3] - x[2] * r, -2.0 * x[2] + a * x[3] - x[3] * r)
    return System.from_expr(f, x, lam, param_names=["lam"], defaults=[0.5], compile=False)


def _direct_unstable_count(system, lam):
    """Eigenvalues with Re > 0 of ∂f/∂x at x = 0, by numpy (not the continuation's)."""
    J = np.asarray(system.dfdx(0.0, np.zeros(system.n_states), [lam]), float)
    return int(np.sum(np.linalg.eigvals(J).real > 1e-9))


def _assert_every_count_change_explained(branch, system):
    # between consecutive points, the direct count changes by the sum of the located events
    # there (BP 1, HB 2: each located point sits between its neighbours in the point list)
    special_at = {sp_.index: sp_.kind for sp_ in branch.special}
    counts = [_direct_unstable_count(system, pt.lam) for pt in branch.points]
    plain = [i for i in range(len(branch.points)) if i not in special_at]
    for i, j in zip(plain, plain[1:]):
        located = sum(2 if special_at[k] is PointKind.HB else 1 for k in range(i + 1, j))
        assert abs(counts[j] - counts[i]) == located, (branch.points[i].lam, branch.points[j].lam)


def test_two_real_crossings_beside_a_stable_pair_are_both_located():
    # one step of 0.3 straddles λ = 1 and 1.01: the BP determinant keeps its sign (two flips),
    # the HB test flips at the neutral saddle λ = 1.005 and the problem rejects it; the count
    # 0 -> 2 must not be read as explained by that rejected candidate (issue: the plate's two
    # divergences at U ≈ 17.6 m/s were missed so)
    from casfsi.continuation.equilibria import EquilibriumProblem
    system = _two_real_crossings_system(lambda lam: -0.3 + 0 * lam)
    br = continue_branch(EquilibriumProblem(system, "lam"), np.zeros(4), 0.5,
                         settings(ds=0.3, ds_max=0.3, lam_min=0.5, lam_max=1.6))
    assert br.status == "left_range", br.message
    assert [sp_.kind for sp_ in br.special] == [PointKind.BP, PointKind.BP]
    # closed form; location 1e-10 in arclength, |τ_λ| = 1 on the trivial branch
    np.testing.assert_allclose(lams(br, "BP"), [1.0, 1.01], atol=1e-9)
    _assert_every_count_change_explained(br, system)
    assert not any("more than the detected events explain" in w for w in br.warnings)


def test_two_real_crossings_and_a_hopf_point_in_one_step():
    # the pair (λ − 1.05) ± 2i crosses too: BPs at 1 and 1.01, HB at 1.05 with ω = 2 rad/s
    from casfsi.continuation.equilibria import EquilibriumProblem
    system = _two_real_crossings_system(lambda lam: lam - 1.05)
    br = continue_branch(EquilibriumProblem(system, "lam"), np.zeros(4), 0.5,
                         settings(ds=0.3, ds_max=0.3, lam_min=0.5, lam_max=1.6))
    assert br.status == "left_range", br.message
    assert [sp_.kind for sp_ in br.special] == [PointKind.BP, PointKind.BP, PointKind.HB]
    np.testing.assert_allclose([sp_.point.lam for sp_ in br.special], [1.0, 1.01, 1.05],
                               atol=1e-9)
    assert br.of_kind("HB")[0].data["omega"] == pytest.approx(2.0, abs=1e-9)
    _assert_every_count_change_explained(br, system)


def test_unresolved_count_change_is_a_branch_warning():
    # ds_min too large to refine the step (the refinement stops at max(4·ds_min, 1e-3·|ds|)):
    # the change 0 -> 2 is kept, reported as a warning naming the values and the remedy
    from casfsi.continuation.equilibria import EquilibriumProblem
    system = _two_real_crossings_system(lambda lam: -0.3 + 0 * lam)
    br = continue_branch(EquilibriumProblem(system, "lam"), np.zeros(4), 0.5,
                         settings(ds=0.3, ds_max=0.3, ds_min=0.1, lam_min=0.5, lam_max=1.6))
    assert br.of_kind("BP") == []
    msg = [w for w in br.warnings if "more than the detected events explain" in w]
    assert len(msg) == 1 and "changed from 0 to 2" in msg[0] and "ds_min" in msg[0], br.warnings
