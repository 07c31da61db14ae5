"""Claim 5 of the plate study (thesis ch. 2): the sub-harmonic response at Ω/ω11 = 3.82 appears
with ω11 read as the first frequency of the plate pre-stressed at 915 Pa, not with the
fluid-loaded ω11 of the study page.

Smallest basis that shows it: the 13-dof set (w11 w21 w31, u, v condensed). The study's brute
force (CVODES BDF) is checked against an independent integrator (scipy DOP853 on the same
equations) and an FFT by numpy: the Ω/2 line of w1,1 is large (> 0.1 h) at Ω = 3.82 × the
pre-stressed ω11 (≈ 2ω of the pre-stressed w2,1 mode: principal parametric resonance) and
absent (< 1e-4 h) at Ω = 3.82 × the fluid-loaded ω11, where the response is period 1.
"""
import math

import numpy as np
import pytest
import scipy.integrate

import casfsi
from studies import _plate_claim as pc

H = 0.002


@pytest.fixture(scope="module")
def readings():
    return pc.omega11_readings(quick=True)


def _red(zeta):
    case = pc._case(True, **{"damping.zeta": zeta})
    return casfsi.System.from_case(case, inplane="quasi-static")


def _omega_half_line(red, Om, p_s, transient=300, periods=24):
    """|w1,1| line at Ω/2 (in h) after ``transient`` periods, scipy DOP853 + numpy FFT."""
    x0 = pc.parts.pressure_state(red, p_s, pc.U_IR, H)
    for i in pc.parts.w_indices(red):
        x0[i] += 0.01 * H
    p = red.params({"flow.U": pc.U_IR, "flow.ratio": pc.CHI_IR, "flow.Omega": Om,
                    "pressure.p_mean": p_s})
    T = 2 * math.pi / Om
    t_rec = transient * T + T * np.arange(periods * 32) / 32
    sol = scipy.integrate.solve_ivp(lambda t, x: red.f(t, x, p), (0, t_rec[-1]), x0,
                                    method="DOP853", rtol=1e-8, atol=1e-12, t_eval=t_rec)
    assert sol.success
    y = sol.y[red.state_index("w1,1")] / H
    spec = np.abs(np.fft.rfft(y - y.mean())) * 2 / y.size
    return float(spec[periods // 2])          # bin k = periods/2 is the frequency Ω/2


def test_omega11_readings(readings):
    r = readings["readings"]
    assert abs(r["in vacuo"]["omega11"] - 61.1994) < 1e-3           # closed form, rad/s
    assert abs(r["fluid-loaded"]["omega11"] - 15.4564) < 1e-3       # with the added mass
    # pre-stressed by 915 Pa: the static state w1,1 ≈ −1.97 h and a 4× stiffer first mode
    assert 60 < r["pre-stressed at 915 Pa"]["omega11"] < 68
    spec = readings["spectra"]["915 Pa"]
    assert abs(spec["w11_static_over_h"] + 1.974) < 0.01
    # and w2,1 near 2ω1 there: the condition of the sub-harmonic of order 1/2 at Ω ≈ 4ω1
    assert abs(spec["omega"][1] / spec["omega"][0] - 2) < 0.05


@pytest.mark.slow      # scipy DOP853 over 324 periods: ≈ 25 s CPU
def test_subharmonic_with_prestressed_omega11(readings):
    r = readings["readings"]["pre-stressed at 915 Pa"]
    Om = 3.82 * r["omega11"]
    red = _red(pc.ZETA_PRESSURIZED)
    res = pc.response_period(red, pc.U_IR, Om, pc.CHI_IR, pc.P_S, H)
    assert res["period"] != 1 and res["line_half_over_h"] > 0.1
    assert _omega_half_line(red, Om, pc.P_S) > 0.1            # scipy: the same Ω/2 line


@pytest.mark.slow      # scipy DOP853 over 324 periods: ≈ 25 s CPU
def test_no_subharmonic_with_fluid_loaded_omega11(readings):
    r = readings["readings"]["fluid-loaded"]
    Om = 3.82 * r["omega11"]
    red = _red(pc.ZETA)
    res = pc.response_period(red, pc.U_IR, Om, pc.CHI_IR, 0.0, H)
    assert res["period"] == 1 and res["line_half_over_h"] < 1e-4
    assert _omega_half_line(red, Om, 0.0) < 1e-4
