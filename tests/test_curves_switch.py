"""casfsi.continuation.switch: one entry point for branch switching and two-parameter curves,
and parameter bounds of switched branches and frequency responses."""
import sys
import types

import casadi as ca
import numpy as np
import pytest

from casfsi import System
from casfsi.continuation import ContinuationSettings, PointKind, continue_branch, switch
from casfsi.continuation.periodic import frequency_response
from studies.benchmarks._common import chain, oscillator

SETTINGS = ContinuationSettings(ds=0.01, ds_max=0.05, max_steps=2000)


@pytest.fixture(scope="module")
def mathieu():
    system = oscillator("mathieu_duffing", F=0.0, Omega=1.4, eps=0.8)
    return system, frequency_response(system, 1.4, 2.6, amplitude=0.0, settings=SETTINGS)


def test_pd_switch_inherits_the_parents_bounds(mathieu):
    system, fr = mathieu
    pd = fr.branch.of_kind("PD")[0]
    fresh = ContinuationSettings(ds=0.01, ds_max=0.05, max_steps=300)  # unbounded in λ
    new = switch(fr.branch, pd, settings=fresh, problem=fr.problem)
    lam = np.array([p.lam for p in new.points])
    assert new.status == "left_range", new.message
    assert lam.min() >= 1.4 - 1e-12 and lam.max() <= 2.6 + 1e-12
    assert new.points[-1].record["period_multiple"] == 2
    # own bounds are honoured
    own = ContinuationSettings(ds=0.01, ds_max=0.05, max_steps=300, lam_min=1.5, lam_max=1.7)
    new = switch(fr.branch, pd, settings=own, problem=fr.problem)
    assert max(p.lam for p in new.points) <= 1.7 + 1e-12


def test_switch_with_param2_gives_the_curve(mathieu):
    system, fr = mathieu
    pd = fr.branch.of_kind("PD")[0]
    cv = switch(fr.branch, pd, "eps", to=0.7, problem=fr.problem)
    assert cv.curve["kind"] == "PD" and cv.status == "left_range"
    assert cv.points[-1].params["eps"] == pytest.approx(0.7, abs=1e-12)
    # Ω at ε = 0.7 on the left boundary is lower than at 0.8 (the tongue narrows)
    assert cv.points[-1].params["Omega"] > pd.lam


def test_switch_bad_requests_name_the_point(mathieu):
    system, fr = mathieu
    pd = fr.branch.of_kind("PD")[0]
    with pytest.raises(ValueError, match=r"unknown parameter 'nope'.*PD point at Omega=1\.60"):
        switch(fr.branch, pd, "nope", to=0.5, problem=fr.problem)
    bp = fr.branch.of_kind("BP")
    lp = type(pd)(PointKind.LP, pd.index, pd.point, pd.interval)
    with pytest.raises(ValueError, match=r"no branch switching at the LP point at Omega=1\.60"):
        switch(fr.branch, lp, problem=fr.problem)
    assert bp is not None


def test_torus_switch_dispatches_or_names_the_missing_function(monkeypatch):
    system = chain(2, F=0.5, Omega=1.5)
    fr = frequency_response(system, 1.5, 1.6, amplitude=0.5, settings=SETTINGS, ntst=20)
    tr = fr.branch.of_kind("TR")[0]
    monkeypatch.setitem(sys.modules, "casfsi.continuation.torus", None)  # module absent
    with pytest.raises(NotImplementedError, match="casfsi.continuation.torus.continue_torus"):
        switch(fr.branch, tr, problem=fr.problem)
    calls = []
    fake = types.ModuleType("casfsi.continuation.torus")
    fake.continue_torus = lambda branch, sp, **kw: calls.append((sp.kind, kw)) or "torus"
    monkeypatch.setitem(sys.modules, "casfsi.continuation.torus", fake)
    assert switch(fr.branch, tr, problem=fr.problem) == "torus"
    assert calls[0][0] is PointKind.TR and calls[0][1]["system"] is fr.problem.system
    # a TR candidate without a complex pair is refused, naming the point
    bad = type(tr)(PointKind.TR, tr.index, tr.point, tr.interval, data={})
    with pytest.raises(ValueError, match=r"no torus from the TR point at Omega=1\.55"):
        switch(fr.branch, bad, problem=fr.problem)


def test_switch_at_a_hopf_point_gives_the_periodic_branch():
    from casfsi.continuation.equilibria import EquilibriumProblem
    x, p = ca.SX.sym("x", 2), ca.SX.sym("p", 1)
    mu, r2 = p[0], x[0] ** 2 + x[1] ** 2
    f = ca.vertcat(mu * x[0] - 2 * x[1] - x[0] * r2, 2 * x[0] + mu * x[1] - x[1] * r2)
    s = System.from_expr(f, x, p, param_names=["mu"], defaults=[-0.2], labels=["x", "y"],
                         name="hopf_nf2", compile=False)
    eq = continue_branch(EquilibriumProblem(s, "mu"), [0.0, 0.0], -0.2,
                         ContinuationSettings(ds=0.05, ds_max=0.1, max_steps=50, lam_min=-0.3,
                                              lam_max=0.3))
    hb = eq.of_kind("HB")[0]
    br = switch(eq, hb, settings=ContinuationSettings(ds=0.01, ds_max=0.05, max_steps=100),
                ntst=20)
    assert br.status == "left_range" and abs(br.points[-1].lam - 0.3) < 1e-12  # inherited
    last = br.points[-2]
    # closed form: radius √μ, period 2π/ω = π
    assert last.record["amplitude"]["x"] == pytest.approx(np.sqrt(last.lam), rel=1e-8)
    assert last.u[-1] == pytest.approx(np.pi, rel=1e-8)


def test_frequency_response_honours_user_bounds():
    system = oscillator("duffing", F=0.1, Omega=0.5)
    st = ContinuationSettings(ds=0.01, ds_max=0.05, max_steps=2000, lam_max=1.0)
    fr = frequency_response(system, 0.5, 2.0, amplitude=0.1, settings=st)
    assert fr.branch.status == "left_range"
    assert fr.branch.points[-1].lam == pytest.approx(1.0, abs=1e-12)
    assert any("replaced" in w and "lam_max" in w for w in fr.ramp.warnings)
    with pytest.raises(ValueError, match=r"exclude the start Omega=0\.5"):
        frequency_response(system, 0.5, 2.0, amplitude=0.1,
                           settings=ContinuationSettings(lam_min=0.8))
