"""The plate study's stability chart from the continued PD curves (issue 13 item 4).

The flip curve of the trivial orbit in (Ω, χ) at Ū = 0.95 U_div on the quick 13-dof basis,
continued from the PD points of the frequency response at χ = 0.03, is checked against an
independent computation: the monodromy matrix of the linearized equations at q = 0 integrated
by scipy (DOP853, rtol 1e-11) has a multiplier −1 at the curve's points, none outside the unit
circle just below the tongue's tip, and the curve passes through the pointwise chart
(Brent on |μ| = 1 per χ level) to 1e-8 in Ω/ω11.
"""
import math

import numpy as np
import pytest
import scipy.integrate

from casfsi.continuation import ContinuationSettings
from casfsi.continuation.periodic import frequency_response
from casfsi.analysis import modes as md
from studies import _plate_parts as parts
from studies import plate_pulsatile as study

U_DIV = 7.164684      # m/s, the quick basis's divergence (galerkin; tested in test_study_plate)
CHI = 0.03


@pytest.fixture(scope="module")
def chart():
    case, system = study.build(quick=True)
    st = study.QUICK
    U = 0.95 * U_DIV
    base = {"flow.U": U, "flow.ratio": CHI}
    N = system.n_states // 2
    w1 = float(md.natural_modes(system, np.zeros(N), system.params(base), flow="mean").omega[0])
    red = study.condensed_system(case)
    sett = ContinuationSettings(ds=0.02, ds_max=st.ds_max, max_steps=st.max_steps,
                                detect={"PD"})
    fr = frequency_response(red, 2.4 * w1, 1.5 * w1, amplitude_param="flow.ratio",
                            amplitude=CHI, ntst=st.ntst, ncol=st.ncol, settings=sett,
                            params=red.params(dict(base, **{"flow.Omega": 2.4 * w1})))
    pds = fr.branch.of_kind("PD")
    curves = parts.pd_curves(fr.branch, fr.problem, pds, CHI, 0.04, ds=0.005, ds_max=0.02)
    curves["tip"] = parts.tongue_tip(curves["bottom"])
    return {"system": system, "red": red, "U": U, "w1": w1, "fr": fr, "pds": pds,
            "curves": curves, "base": base, "st": st}


def _monodromy_w(s, p, Om):
    """Monodromy over 2π/Ω of the linearized equations at q = 0 (w block of the full System's
    Jacobian; u, v decouple linearly at q = 0), scipy DOP853."""
    N = s.n_states // 2
    W = [i for i, lab in enumerate(s.labels[:N]) if lab.startswith("w")]
    idx = W + [N + i for i in W]
    m = len(idx)

    def rhs(t, y):
        return (s.dfdx(t, np.zeros(2 * N), p)[np.ix_(idx, idx)] @ y.reshape(m, m)).ravel()

    sol = scipy.integrate.solve_ivp(rhs, (0, 2 * math.pi / Om), np.eye(m).ravel(),
                                    method="DOP853", rtol=1e-11, atol=1e-13)
    return np.linalg.eigvals(sol.y[:, -1].reshape(m, m))


def test_pd_curve_runs_round_the_tip_and_up(chart):
    c = chart["curves"]
    assert len(chart["pds"]) == 2
    bottom = c["bottom"]
    # from the lower PD down round the tip and back up to the upper PD at χ = 0.03
    assert bottom.status == "left_range"
    om = [p.params["flow.Omega"] for p in bottom.points]
    np.testing.assert_allclose(sorted([om[0], om[-1]]),
                               sorted(s.point.lam for s in chart["pds"]), rtol=1e-8)
    for name in ("top_lower", "top_upper"):
        assert c[name].status == "left_range"
        assert abs(c[name].points[-1].params["flow.ratio"] - 0.04) < 1e-9
    tip = c["tip"]
    assert 0.02 < tip["chi"] < CHI
    assert 1.9 * chart["w1"] < tip["Omega"] < 2.0 * chart["w1"]   # damping: tip below 2ω1


def test_pd_curve_points_have_scipy_multiplier_minus_one(chart):
    s, c = chart["system"], chart["curves"]
    for name, k in (("bottom", 10), ("bottom", -10), ("top_upper", -1)):
        pt = c[name].points[k]
        Om, chi = pt.params["flow.Omega"], pt.params["flow.ratio"]
        mu = _monodromy_w(s, s.params({"flow.U": chart["U"], "flow.ratio": chi,
                                       "flow.Omega": Om}), Om)
        # collocation multiplier error at ntst = 30 ~1e-7 (test_study_plate): assert 1e-4
        assert np.min(np.abs(mu + 1)) < 1e-4, (name, k, mu)


def test_below_the_tip_the_trivial_orbit_is_stable(chart):
    s, tip = chart["system"], chart["curves"]["tip"]
    for chi in (0.98 * tip["chi"],):
        mu = _monodromy_w(s, s.params({"flow.U": chart["U"], "flow.ratio": chi,
                                       "flow.Omega": tip["Omega"]}), tip["Omega"])
        assert np.max(np.abs(mu)) < 1.0
    mu = _monodromy_w(s, s.params({"flow.U": chart["U"], "flow.ratio": 1.02 * tip["chi"],
                                   "flow.Omega": tip["Omega"]}), tip["Omega"])
    assert np.max(np.abs(mu)) > 1.0


def test_pd_curve_passes_through_the_pointwise_chart(chart):
    """Brent on |μ| = 1 of the trivial orbit (no continuation) at χ levels above the tip."""
    red, w1, st = chart["red"], chart["w1"], chart["st"]
    p = red.params(dict(chart["base"], **{"flow.Omega": 2 * w1}))
    rows = study.stability_chart(red, p, w1, (0.03, 0.04), st.ntst, st.ncol)
    for row in rows:
        for side in ("lower", "upper"):
            om = parts.pd_curve_at(chart["curves"], row["chi"], side)
            assert abs(om - row[side]) / 15.456 < 1e-8
