"""Fold–flip (LPPD), fold–Neimark–Sacker (LPNS) and flip–Neimark–Sacker (PDNS) points on
two-parameter LP and PD curves of forced orbits (casfsi.continuation.curves).

The test system is a forced Duffing oscillator (ζ = 0.05) with two linear blocks of known
monodromy, decoupled from it and from each other, so every codimension-two point has an
independent reference:

* flip block y' = [(σ₁+σ₂)/2 I + (σ₁−σ₂)/2 P(Ωt) + (Ω/2) J] y, P(s) = [[cos s, sin s],
  [sin s, −cos s]], J the rotation generator: y(t) = R(Ωt/2) diag(e^{σ₁t}, e^{σ₂t}) y(0), so
  its multipliers are −e^{σ₁T}, −e^{σ₂T} (T = 2π/Ω): a flip exactly on the line
  σ₁ = (Ω − 1.19) + 0.8 (F − 0.1) = 0;
* Neimark–Sacker block z' = (σ₃ I + ω J) z, multipliers e^{σ₃T ± iωT}: on the unit circle
  exactly on the line σ₃ = F − 0.097 = 0.

So PDNS is the intersection of two lines (closed form), LPNS lies at F = 0.097 on the fold
curve of the Duffing oscillator alone, and LPPD on the line σ₁ = 0 at a fold of the Duffing
oscillator alone (one-parameter runs of a separate Duffing system on a finer mesh, and CVODES
monodromy matrices of the located orbits).
"""
import casadi as ca
import numpy as np
import pytest

from casfsi import System
from casfsi.continuation import floquet
from casfsi.continuation.core import ContinuationSettings
from casfsi.continuation.curves import continue_curve
from casfsi.continuation.periodic import frequency_response
from studies.benchmarks._common import oscillator

SETTINGS = ContinuationSettings(ds=0.01, ds_max=0.05, max_steps=2000)
OM_PD, SLOPE_PD, F_NS, OMEGA_NS, SIGMA2 = 1.19, 0.8, 0.097, 0.37, -0.5


def sigma_flip(omega, F):
    """σ₁ of the flip block: its multiplier −e^{σ₁T} is −1 where this vanishes."""
    return (omega - OM_PD) + SLOPE_PD * (F - 0.1)


def duffing_with_blocks():
    """States (x, v) of x'' + 2ζx' + x + x³ = F cos Ωt, then the flip and NS blocks."""
    s, t, p = ca.SX.sym("s", 6), ca.SX.sym("t"), ca.SX.sym("p", 3)
    zeta, F, om = p[0], p[1], p[2]
    x, v, y1, y2, z1, z2 = (s[i] for i in range(6))
    sig1, sig3 = sigma_flip(om, F), F - F_NS
    a, d = (sig1 + SIGMA2) / 2, (sig1 - SIGMA2) / 2
    c, sn = ca.cos(om * t), ca.sin(om * t)
    f = ca.vertcat(v, -2 * zeta * v - x - x ** 3 + F * c,
                   a * y1 + d * (c * y1 + sn * y2) - om / 2 * y2,
                   a * y2 + d * (sn * y1 - c * y2) + om / 2 * y1,
                   sig3 * z1 - OMEGA_NS * z2, sig3 * z2 + OMEGA_NS * z1)
    return System.from_expr(f, s, p, t, param_names=["zeta", "F", "Omega"],
                            defaults=[0.05, 0.1, 0.5],
                            labels=["x", "v", "y1", "y2", "z1", "z2"],
                            forcing_parameter="Omega", name="duffing_blocks", compile=False)


@pytest.fixture(scope="module")
def blocks():
    system = duffing_with_blocks()
    fr = frequency_response(system, 0.5, 2.0, amplitude=0.1, settings=SETTINGS, ntst=20)
    return system, fr


@pytest.fixture(scope="module")
def lp_curve(blocks):
    system, fr = blocks
    return continue_curve(fr.branch, fr.branch.of_kind("LP")[0], "F", to=0.085,
                          problem=fr.problem)


def _duffing_fold(F):
    """The upper fold Ω of the Duffing oscillator alone at amplitude F (ntst = 40)."""
    duf = oscillator("duffing", F=F, Omega=1.0, compile=False)
    fr = frequency_response(duf, 1.0, 1.3, amplitude=F, settings=SETTINGS, ntst=40)
    return fr.branch.of_kind("LP")[0].lam


def _multipliers(curve, point, system):
    """CVODES monodromy multipliers of the orbit at a curve point (a second method)."""
    cp = curve._problem
    x0 = cp.orbit.states(cp.orbit_u(point))[0]
    Phi, xT = floquet.monodromy_by_integration(system, x0, system.params(point.params),
                                               2 * np.pi / point.params["Omega"])
    assert np.max(np.abs(xT - x0)) < 1e-8      # a periodic orbit of the flow
    return np.linalg.eigvals(Phi)


def test_the_blocks_have_the_closed_form_multipliers(blocks):
    """The test system itself: CVODES multipliers of the blocks equal the closed forms."""
    system, _ = blocks
    om, F = 1.25, 0.09
    p = system.params({"F": F, "Omega": om})
    T = 2 * np.pi / om
    Phi, _ = floquet.monodromy_by_integration(system, np.zeros(6), p, T)
    mu_flip = np.sort(np.linalg.eigvals(Phi[2:4, 2:4]).real)
    ref = np.sort(-np.exp(np.array([sigma_flip(om, F), SIGMA2]) * T))
    assert np.max(np.abs(mu_flip - ref)) < 1e-9
    mu_ns = np.linalg.eigvals(Phi[4:, 4:])
    assert np.max(np.abs(np.abs(mu_ns) - np.exp((F - F_NS) * T))) < 1e-9


def test_lp_curve_locates_lpns_and_lppd(blocks, lp_curve):
    system, _ = blocks
    assert lp_curve.status == "left_range"
    kinds = [sp.kind.value for sp in lp_curve.special]
    assert kinds == ["LPNS", "LPPD"]
    lpns, lppd = lp_curve.special
    assert lpns.status == lppd.status == "located"
    # LPNS: the NS block's closed form F = 0.097, on the Duffing fold there
    F, om = lpns.point.params["F"], lpns.point.params["Omega"]
    assert abs(F - F_NS) < 1e-10
    assert abs(om - _duffing_fold(F)) < 1e-8
    assert abs(abs(lpns.data["multiplier"]) - 1.0) < 1e-9
    assert abs(lpns.data["theta"] - OMEGA_NS * 2 * np.pi / om) < 1e-8
    mu = _multipliers(lp_curve, lpns.point, system)
    assert np.min(np.abs(mu - 1.0)) < 1e-6
    assert np.min(np.abs(mu - np.exp(2j * np.pi * OMEGA_NS / om))) < 1e-6
    # LPPD: on the flip line σ₁ = 0, at the Duffing fold there; multipliers +1 and −1
    F, om = lppd.point.params["F"], lppd.point.params["Omega"]
    assert abs(sigma_flip(om, F)) < 1e-10
    assert abs(om - _duffing_fold(F)) < 1e-8
    assert 0.085 < F < F_NS
    mu = _multipliers(lp_curve, lppd.point, system)
    assert np.min(np.abs(mu - 1.0)) < 1e-6 and np.min(np.abs(mu + 1.0)) < 1e-6


def test_pd_curve_locates_pdns_and_the_same_lppd(blocks, lp_curve):
    """The PD curve (line σ₁ = 0) from the PD point of the large-amplitude orbit: PDNS at the
    closed-form intersection with σ₃ = 0, then LPPD where the orbit folds (the curve turns
    back in F onto the middle orbit and crosses σ₃ = 0 again), the LPPD equal to the LP
    curve's (another bordered system, another test function)."""
    system, fr = blocks
    pd = fr.branch.of_kind("PD")[0]
    cv = continue_curve(fr.branch, pd, "F", to=0.085, problem=fr.problem)
    assert cv.status == "left_range"          # back at F = 0.1 on the middle orbit
    assert [sp.kind.value for sp in cv.special] == ["PDNS", "LPPD", "PDNS"]
    assert all(sp.status == "located" for sp in cv.special)
    om_pdns = OM_PD - SLOPE_PD * (F_NS - 0.1)
    for sp in cv.of_kind("PDNS"):
        assert abs(sp.point.params["F"] - F_NS) < 1e-10
        assert abs(sp.point.params["Omega"] - om_pdns) < 1e-10
    mu = _multipliers(cv, cv.of_kind("PDNS")[0].point, system)
    assert np.min(np.abs(mu + 1.0)) < 1e-6
    assert np.min(np.abs(mu - np.exp(2j * np.pi * OMEGA_NS / om_pdns))) < 1e-6
    a, b = cv.of_kind("LPPD")[0].point.params, lp_curve.of_kind("LPPD")[0].point.params
    assert abs(a["F"] - b["F"]) < 1e-8 and abs(a["Omega"] - b["Omega"]) < 1e-8
