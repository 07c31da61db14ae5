"""Two-parameter LP and PD curves of forced periodic orbits (casfsi.continuation.curves).

Independent references: the folds of separate one-parameter runs at other forcing levels
(Duffing), fold counting on both sides of the cusp of cycles, and the stability boundary of
the linear damped Mathieu equation from a scipy monodromy matrix (solve_ivp, DOP853) and
Brent's method.
"""
import dataclasses

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

from casfsi.continuation.collocation import newton
from casfsi.continuation.core import ContinuationSettings, continue_branch
from casfsi.continuation.curves import continue_curve
from casfsi.continuation.periodic import frequency_response
from studies.benchmarks._common import oscillator

SETTINGS = ContinuationSettings(ds=0.01, ds_max=0.05, max_steps=2000)


@pytest.fixture(scope="module")
def duffing():
    system = oscillator("duffing", F=0.1, Omega=0.5)
    fr = frequency_response(system, 0.5, 2.0, amplitude=0.1, settings=SETTINGS)
    return system, fr


def _folds(system, F, lo, hi, settings=SETTINGS):
    fr = frequency_response(system, lo, hi, amplitude=F, settings=settings)
    return sorted(sp.lam for sp in fr.branch.of_kind("LP"))


def _curve_point_at(curve, beta):
    """The curve point at λ = beta, by Newton on the curve problem from the nearest point."""
    pts = curve.points
    k = int(np.argmin([abs(p.lam - beta) for p in pts]))
    z, ok, _ = newton(curve._problem, pts[k].u, beta, tol=1e-12)
    assert ok
    return float(z[-1])


def test_duffing_lp_curve_passes_through_one_parameter_folds(duffing):
    system, fr = duffing
    lps = fr.branch.of_kind("LP")
    assert len(lps) == 2
    up = continue_curve(fr.branch, lps[0], "F", to=0.2, problem=fr.problem)
    assert up.status == "left_range" and abs(up.points[-1].lam - 0.2) < 1e-12
    # both parameters in every point
    assert all(set(p.params) >= {"Omega", "F"} for p in up.points)
    assert up.points[-1].params["F"] == pytest.approx(0.2, abs=1e-12)
    folds_02 = _folds(system, 0.2, 1.1, 1.7)
    assert len(folds_02) == 2
    assert abs(up.points[-1].params["Omega"] - folds_02[1]) < 1e-8
    folds_015 = _folds(system, 0.15, 1.1, 1.6)
    assert abs(_curve_point_at(up, 0.15) - folds_015[1]) < 1e-8
    # downwards: through the cusp of cycles and back up along the other fold to F = 0.1
    down = continue_curve(fr.branch, lps[0], "F", to=0.0, problem=fr.problem)
    assert down.status == "left_range" and abs(down.points[-1].lam - 0.1) < 1e-12
    assert abs(down.points[-1].params["Omega"] - lps[1].lam) < 1e-8
    cpc = down.of_kind("CPC")
    assert len(cpc) == 1 and cpc[0].status == "located"
    Fc = cpc[0].point.params["F"]
    assert min(p.lam for p in down.points) == pytest.approx(Fc, abs=1e-6)  # F is least there
    assert 0.03 < Fc < 0.07


def _folds_near(system, problem, z_cpc, F, half_width=0.003):
    """Folds of the Ω branch at amplitude F in a window around the cusp, started from the
    cusp orbit (ds_max 1e-3 resolves two folds 1e-8 apart in Ω at |F − F_c| = 1e-6)."""
    om0 = z_cpc[-1] - half_width
    prob = problem.with_mesh(params=system.params({"F": F, "Omega": om0}))
    u, ok, _ = newton(prob, z_cpc[:-1], om0)
    assert ok
    st = ContinuationSettings(ds=1e-4, ds_max=1e-3, max_steps=5000, detect={"LP"},
                              lam_min=om0, lam_max=z_cpc[-1] + half_width)
    br = continue_branch(prob, u, om0, st)
    assert br.status == "left_range"
    return br.of_kind("LP")


@pytest.mark.slow
def test_duffing_cusp_of_cycles_brackets_fold_count(duffing):
    system, fr = duffing
    down = continue_curve(fr.branch, fr.branch.of_kind("LP")[0], "F", to=0.0,
                          problem=fr.problem)
    cpc = down.of_kind("CPC")[0].point
    Fc = cpc.params["F"]
    assert len(_folds_near(system, fr.problem, cpc.u, Fc + 1e-6)) == 2
    assert len(_folds_near(system, fr.problem, cpc.u, Fc - 1e-6)) == 0


def _mathieu_boundary(omega_guess, eps, zeta=0.05):
    """Ω where the damped linear Mathieu equation x'' + 2ζx' + (1 + ε cos Ωt)x = 0 has a
    Floquet multiplier −1: tr M + 1 + det M = 0 (M from solve_ivp), by Brent's method."""
    def f(om):
        T = 2 * np.pi / om

        def rhs(t, y):
            k = 1 + eps * np.cos(om * t)
            return [y[1], -2 * zeta * y[1] - k * y[0], y[3], -2 * zeta * y[3] - k * y[2]]
        y = solve_ivp(rhs, (0, T), [1, 0, 0, 1], method="DOP853", rtol=1e-13,
                      atol=1e-14).y[:, -1]
        M = np.array([[y[0], y[2]], [y[1], y[3]]])
        return np.trace(M) + 1 + np.linalg.det(M)
    return brentq(f, omega_guess - 0.01, omega_guess + 0.01, xtol=1e-14)


def test_mathieu_pd_curve_is_the_linear_mathieu_stability_boundary():
    system = oscillator("mathieu_duffing", F=0.0, Omega=1.4, eps=0.8)
    fr = frequency_response(system, 1.4, 2.6, amplitude=0.0, settings=SETTINGS)
    pds = fr.branch.of_kind("PD")
    assert len(pds) == 2
    # through the tongue's tip: down the left boundary, back up the right one to ε = 0.8
    cv = continue_curve(fr.branch, pds[0], "eps", to=0.1, problem=fr.problem)
    assert cv.status == "left_range"
    assert abs(cv.points[-1].params["Omega"] - pds[1].lam) < 1e-8
    eps = np.array([p.lam for p in cv.points])
    assert 0.15 < eps.min() < 0.25           # the tip ε ≈ 4ζ of the damped tongue
    for p in cv.points[::5] + [cv.points[-1]]:
        om = p.params["Omega"]
        assert abs(om - _mathieu_boundary(om, p.params["eps"])) < 1e-8


def test_curve_bad_input_names_the_point(duffing):
    system, fr = duffing
    lp = fr.branch.of_kind("LP")[0]
    with pytest.raises(ValueError, match=r"param2: unknown parameter 'nope'.*LP point at "
                                         r"Omega=1\.2287"):
        continue_curve(fr.branch, lp, "nope", to=0.2, problem=fr.problem)
    fake = dataclasses.replace(lp, kind=type(lp.kind)("BP"))
    with pytest.raises(ValueError, match=r"no two-parameter curve from the BP point at "
                                         r"Omega=1\.2287"):
        continue_curve(fr.branch, fake, "F", to=0.2, problem=fr.problem)
    with pytest.raises(ValueError, match="branch's own parameter"):
        continue_curve(fr.branch, lp, "Omega", to=0.2, problem=fr.problem)


def _pd_points(system, F, lo, hi, x_rest):
    fr = frequency_response(system, hi, lo, amplitude=F, settings=SETTINGS, x_rest=x_rest)
    return [sp.lam for sp in fr.branch.of_kind("PD")]


def test_twin_well_pd_curve_passes_through_one_parameter_pd_points():
    system = oscillator("twin_well", F=0.1, Omega=1.6)
    fr = frequency_response(system, 1.6, 0.4, amplitude=0.1, settings=SETTINGS,
                            x_rest=[1.0, 0.0])
    pd = fr.branch.of_kind("PD")[0]
    cv = continue_curve(fr.branch, pd, "F", to=0.2, problem=fr.problem)
    assert cv.status == "left_range"
    ref = _pd_points(system, 0.2, 0.4, 1.6, [1.0, 0.0])
    assert abs(cv.points[-1].params["Omega"] - ref[0]) < 1e-8
    ref = _pd_points(system, 0.15, 0.4, 1.6, [1.0, 0.0])
    assert abs(_curve_point_at(cv, 0.15) - ref[0]) < 1e-8


@pytest.fixture(scope="module")
def chain2():
    from studies.benchmarks._common import chain
    system = chain(2, F=0.5, Omega=1.2)
    fr = frequency_response(system, 1.2, 1.8, amplitude=0.5, settings=SETTINGS, ntst=20)
    return system, fr


def test_chain_tr_curve_passes_through_one_parameter_tr_points(chain2):
    system, fr = chain2
    trs = fr.branch.of_kind("TR")
    assert len(trs) == 3
    for F in (0.4, 0.6):
        ref = sorted(sp.lam for sp in frequency_response(
            system, 1.2, 1.8, amplitude=F, settings=SETTINGS, ntst=20).branch.of_kind("TR"))
        for tr in (trs if F < 0.5 else trs[:1]):
            cv = continue_curve(fr.branch, tr, "F", to=F, problem=fr.problem)
            assert cv.status == "left_range" and abs(cv.points[-1].lam - F) < 1e-12
            om = cv.points[-1].params["Omega"]
            assert min(abs(om - r) for r in ref) < 1e-8
    # θ is the angle of the critical pair: CVODES monodromy of the orbit at the last point
    from casfsi.continuation import floquet
    cp = cv._problem
    pt = cv.points[-1]
    x0 = cp.orbit.states(cp.orbit_u(pt))[0]
    p = system.params(pt.params)
    Phi, xT = floquet.monodromy_by_integration(system, x0, p, 2 * np.pi / pt.params["Omega"])
    mu = np.linalg.eigvals(Phi)
    theta = pt.record["curve"]["theta"]
    assert np.min(np.abs(mu - np.exp(1j * theta))) < 1e-7


def test_chain_tr_curve_stops_at_the_1_1_resonance(chain2):
    """R1 on the TR curve in (Ω, k) (κ = cos θ reaches 1): CVODES monodromy there has the
    double multiplier 1 (its mean within 1e-6; the members split like √(error) ~1e-4)."""
    system, fr = chain2
    cv = continue_curve(fr.branch, fr.branch.of_kind("TR")[0], "k", to=0.01,
                        problem=fr.problem)
    assert cv.status == "stopped_at" and "R1" in cv.message
    r1 = cv.of_kind("R1")[0]
    assert r1.status == "located" and abs(r1.data["kappa"] - 1.0) < 1e-10
    assert set(r1.point.params) >= {"Omega", "k"}
    assert r1.data["double_multiplier_error"] < 1e-5
    from casfsi.continuation import floquet
    cp = cv._problem
    pt = r1.point
    x0 = cp.orbit.states(cp.orbit_u(pt))[0]
    Phi, _ = floquet.monodromy_by_integration(system, x0, system.params(pt.params),
                                              2 * np.pi / pt.params["Omega"])
    mu = np.linalg.eigvals(Phi)
    pair = mu[np.argsort(np.abs(mu - 1.0))[:2]]
    assert np.max(np.abs(pair - 1.0)) < 5e-4 and abs(np.mean(pair).real - 1.0) < 1e-6


def test_chain_lp_curve_locates_the_1_1_resonance_exactly(chain2):
    """R1 on the LP curve in (Ω, k): a second multiplier reaches +1 (the pair's sum − 2 is
    the test). CVODES monodromy there: the double multiplier 1 (its mean within 1e-6; the
    members split like √(error) ~1e-4); the TR curve ends at the same R1 (a second method:
    κ = 1 on the Neimark–Sacker system) to 1e-8."""
    from casfsi.continuation import floquet
    system, fr = chain2
    cv = continue_curve(fr.branch, fr.branch.of_kind("LP")[1], "k", to=0.01,
                        problem=fr.problem)
    r1 = [sp for sp in cv.of_kind("R1") if sp.point.params["Omega"] < 1.5]
    assert len(r1) == 1 and r1[0].status == "located"
    pt, cp = r1[0].point, cv._problem
    assert r1[0].data["double_multiplier_error"] < 1e-6
    x0 = cp.orbit.states(cp.orbit_u(pt))[0]
    Phi, _ = floquet.monodromy_by_integration(system, x0, system.params(pt.params),
                                              2 * np.pi / pt.params["Omega"])
    mu = np.linalg.eigvals(Phi)
    pair = mu[np.argsort(np.abs(mu - 1.0))[:2]]
    assert np.max(np.abs(pair - 1.0)) < 5e-4 and abs(np.mean(pair).real - 1.0) < 1e-6
    tr = continue_curve(fr.branch, fr.branch.of_kind("TR")[0], "k", to=0.01,
                        problem=fr.problem).of_kind("R1")[0].point
    assert abs(tr.params["Omega"] - pt.params["Omega"]) < 1e-8
    assert abs(tr.params["k"] - pt.params["k"]) < 1e-8
