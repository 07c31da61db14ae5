"""Physiological waveforms of docs/physics.md §10: resynthesis, rescaling, DFT fit, Windkessel."""
import math
from pathlib import Path

import casadi as ca
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from casfsi.case import load_case
from casfsi.physics import waveforms as wf

#: the openBF aortic inflow record, packaged (casfsi/data/README.md gives its provenance)
DATA = Path(__file__).resolve().parent.parent / "casfsi" / "data" / "uta_inlet_flow.dat"
STAND = wf.stand_in()
OMEGA0 = 2 * math.pi / 0.955
R_STANDIN = 0.015


def _samples():
    d = np.loadtxt(DATA)
    return d[:, 0], d[:, 1]


def test_packaged_stand_in_is_the_spec_table():
    assert STAND["Omega"] == pytest.approx(OMEGA0, rel=1e-15)
    assert len(STAND["a_v"]) == len(STAND["b_p"]) == 8
    assert STAND["a_v"][0] == 0.14994 and STAND["b_p"][7] == -9.7


def test_series_extremes_of_the_stand_in():
    ymin, tmin, ymax, tmax = wf.series_extrema(STAND["a_v"], STAND["b_v"], OMEGA0)
    # docs/physics.md §10, stated to 3 decimals: spans −0.178 to +0.585 m/s, max at t ≈ 0.117 s
    assert ymin == pytest.approx(-0.178, abs=5e-4)
    assert ymax == pytest.approx(0.585, abs=5e-4)
    assert tmax == pytest.approx(0.117, abs=5e-4)
    # second method: brute-force sampling on 2e5 points (spacing 5e-6 s; |y''| ≲ 200 m/s³
    # so the sampled max is low by ≲ 200 * (2.5e-6)^2 / 2 < 1e-9; assert 1e-8)
    t = np.linspace(0.0, 0.955, 200001)
    y = wf.fourier(t, 0.0, STAND["a_v"], STAND["b_v"], OMEGA0)
    assert ymax == pytest.approx(y.max(), abs=1e-8)
    assert ymin == pytest.approx(y.min(), abs=1e-8)


def test_rest_rescaling_factor_and_peak():
    s = wf.peak_scale(0.07387, STAND["a_v"], STAND["b_v"], 0.61)
    assert s == pytest.approx(0.9164, abs=5e-5)        # physics.md §10: s_v = 0.9164 (4 decimals)
    mean, a, b = wf.rescale_to_peak(0.07387, STAND["a_v"], STAND["b_v"], 0.61)
    peak = mean + wf.series_max(a, b, OMEGA0)
    assert peak == pytest.approx(0.61, rel=1e-12)      # exact by construction, up to round-off


def test_shell_isotropic_coefficients_are_stand_in_times_s_v():
    case = load_case("shell-isotropic")
    s = wf.peak_scale(case.flow.U, STAND["a_v"], STAND["b_v"], 0.61)
    # the file rounds to 5 decimals coefficients made with s_v rounded to 4 decimals:
    # |error| <= 5e-6 + 0.23 * 5e-5 ≈ 1.7e-5; assert 2e-5
    np.testing.assert_allclose(case.flow.a_v, s * np.array(STAND["a_v"]), atol=2e-5)
    np.testing.assert_allclose(case.flow.b_v, s * np.array(STAND["b_v"]), atol=2e-5)


def test_dft_of_the_record_gives_the_stand_in_velocity():
    t, Q = _samples()
    mean, a, b = wf.fit_fourier(t, Q / (math.pi * R_STANDIN ** 2), 8, 0.955)
    assert mean == pytest.approx(0.1458, abs=5e-5)      # stated to 4 decimals
    np.testing.assert_allclose(a, STAND["a_v"], atol=5e-6)  # table rounded to 5 decimals
    np.testing.assert_allclose(b, STAND["b_v"], atol=5e-6)


def test_windkessel_from_the_dft_reproduces_the_pressure_table():
    t, Q = _samples()
    fit = wf.stand_in_from_record(t, Q, **STAND["windkessel"])
    pm, ap, bp = fit["p_mean"], np.array(fit["a_p"]), np.array(fit["b_p"])
    assert pm == pytest.approx(12723.0, abs=0.5)        # stated to the pascal
    assert fit["U_mean"] == pytest.approx(0.1458, abs=5e-5)
    amp = np.hypot(STAND["a_p"], STAND["b_p"])
    err = np.hypot(ap - STAND["a_p"], bp - STAND["b_p"])
    assert np.all(err <= 0.005 * amp)                   # physics.md §10: within 0.5 % per harmonic


def test_windkessel_harmonics_match_time_integration():
    # Second method: integrate C dPc/dt = Q − Pc/R2 to the periodic state, P = R1 Q + Pc
    R1, R2, C, Om = 2.0, 3.0, 0.5, 2.0
    qm, aq, bq = 1.0, [0.3, -0.2], [0.1, 0.4]
    pm, ap, bp = wf.windkessel_pressure(qm, aq, bq, Om, R1, R2, C)
    Qt = lambda t: wf.fourier(t, qm, aq, bq, Om)
    T = 2 * math.pi / Om
    # start on the mean state; transient decays as exp(−t/(R2 C)) = exp(−40 T/1.5) ≈ 1e-73
    sol = solve_ivp(lambda t, p: (Qt(t) - p / R2) / C, (0.0, 40 * T), [R2 * qm],
                    rtol=1e-11, atol=1e-12, dense_output=True)
    ts = 39 * T + np.linspace(0, T, 17)[:-1]
    P = R1 * Qt(ts) + sol.sol(ts)[0]
    # rtol 1e-11 integration: agreement ~1e-9; assert 1e-7
    np.testing.assert_allclose(P, wf.fourier(ts, pm, ap, bp, Om), atol=1e-7)


def test_fit_is_exact_for_a_trigonometric_polynomial():
    T, Om = 0.8, 2 * math.pi / 0.8
    t = np.linspace(0.0, T, 41)           # closed record: last sample dropped
    y = wf.fourier(t, 2.0, [0.5, -1.0, 0.25], [0.0, 0.75, -0.3], Om)
    mean, a, b = wf.fit_fourier(t, y, 3, T)
    assert mean == pytest.approx(2.0, abs=1e-13)       # DFT orthogonality: round-off only
    np.testing.assert_allclose(a, [0.5, -1.0, 0.25], atol=1e-13)
    np.testing.assert_allclose(b, [0.0, 0.75, -0.3], atol=1e-13)



def test_fit_recovers_known_coefficients_from_irregular_samples():
    # acceptance (issue 5): a waveform built from known coefficients is returned to 1e-10.
    # Least squares on 60 random times spread over three periods (not uniform, not one
    # period): the residual is zero, so the solution is exact up to conditioning (~1e-14).
    rng = np.random.default_rng(5)
    T = 0.955
    a, b = rng.normal(size=8), rng.normal(size=8)
    t = np.sort(rng.uniform(0.0, 3 * T, 60))
    y = wf.fourier(t, 0.1458, a, b, 2 * math.pi / T)
    mean, af, bf = wf.fit_fourier(t, y, 8, T)
    assert mean == pytest.approx(0.1458, abs=1e-10)
    np.testing.assert_allclose(af, a, atol=1e-10)
    np.testing.assert_allclose(bf, b, atol=1e-10)
    fit = wf.fit_waveform(t, y, T, tol=1e-12)
    assert fit.n_harmonics == 8 and fit.rel_error < 1e-12
    np.testing.assert_allclose(fit.b, b, atol=1e-10)
    # samples at only 3 distinct phases cannot determine 2 harmonics (5 unknowns)
    with pytest.raises(ValueError, match="distinct phases"):
        wf.fit_fourier(np.r_[0.0, 0.1, 0.2, 1.0, 1.1, 1.2], np.zeros(6), 2, 1.0)
    with pytest.raises(ValueError, match="exactly one"):
        wf.fit_waveform(t, y, T, n_harmonics=3, tol=0.1)


def test_tolerance_chooses_the_smallest_n_by_parseval():
    # y = Σ c_n cos(nΩt + φ_n), c = 1, 1/2, 1/4, ...: by Parseval the relative L2 error of
    # the N-term truncation is sqrt(Σ_{n>N} c_n²) / sqrt(Σ c_n²), exactly on 64 uniform samples
    T, Om = 2.0, math.pi
    c = 0.5 ** np.arange(6)
    phi = np.linspace(0.3, 2.0, 6)
    t = np.arange(64) * T / 64
    y = 3.0 + sum(cn * np.cos((n + 1) * Om * t + p) for n, (cn, p) in enumerate(zip(c, phi)))
    expected = [math.sqrt(np.sum(c[n:] ** 2) / np.sum(c ** 2)) for n in range(7)]
    fit = wf.fit_waveform(t, y, T, tol=0.5 * (expected[2] + expected[3]))
    assert fit.n_harmonics == 3
    np.testing.assert_allclose(fit.errors, expected[:4], rtol=1e-12)
    assert fit.rel_error == pytest.approx(expected[3], rel=1e-12)
    np.testing.assert_allclose(np.hypot(fit.a, fit.b), c[:3], rtol=1e-12)
    with pytest.raises(ValueError, match="raise tol"):
        wf.fit_waveform(t, y, T, tol=1e-3, max_harmonics=4)


def test_stand_in_truncation_errors_and_tolerance_n():
    t, Q = _samples()
    U = Q / (math.pi * R_STANDIN ** 2)
    # second method: the error from the numpy FFT of the 99 samples (Parseval)
    c = np.fft.rfft(U[:-1]) / (U.size - 1)
    tail = lambda N: math.sqrt(np.sum(np.abs(c[N + 1:]) ** 2) / np.sum(np.abs(c[1:]) ** 2))
    fit8 = wf.fit_waveform(t, U, 0.955, n_harmonics=8)
    assert fit8.rel_error == pytest.approx(tail(8), rel=1e-10)
    assert fit8.rel_error == pytest.approx(0.07, abs=0.005)     # docs/physics.md §10: "about 7 %"
    np.testing.assert_allclose(fit8.a, 2 * c[1:9].real, atol=1e-12)
    np.testing.assert_allclose(fit8.b, -2 * c[1:9].imag, atol=1e-12)
    # the smallest N with error <= tol, checked against the FFT tail
    for tol in (0.075, 0.05, 0.02):
        fit = wf.fit_waveform(t, U, 0.955, tol=tol)
        N = fit.n_harmonics
        assert tail(N) <= tol < tail(N - 1)
    assert wf.fit_waveform(t, U, 0.955, tol=0.075).n_harmonics == 8
    # pressure: Windkessel of all 49 determined harmonics as the "data", truncated at N = 8
    full = wf.stand_in_from_record(t, Q, n_harmonics=49, **STAND["windkessel"])
    P = wf.fourier(t, full["p_mean"], full["a_p"], full["b_p"], OMEGA0)
    assert wf.fit_waveform(t, P, 0.955, n_harmonics=8).rel_error == pytest.approx(0.05, abs=0.005)


def test_casadi_expressions_match_numpy_and_differentiate():
    t, x = ca.SX.sym("t"), ca.SX.sym("x")
    a, b, Om, c0 = STAND["a_v"], STAND["b_v"], OMEGA0, 11.7
    y = wf.fourier_expr(t, 0.1458, a, b, Om)
    F = ca.Function("F", [t, x], [y, ca.jacobian(y, t), wf.fourier_dt_expr(t, a, b, Om),
                                  wf.travelling_expr(t, x, c0, 0.1458, a, b, Om),
                                  wf.travelling_expr(t, x, math.inf, 0.1458, a, b, Om)])
    for tt, xx in [(0.0, 0.0), (0.117, 0.09), (0.5, 0.18)]:
        v, dv, dv2, trav, inf = (float(o) for o in F(tt, xx))
        assert v == pytest.approx(float(wf.fourier(tt, 0.1458, a, b, Om)), abs=1e-14)
        num_dt = float(wf.fourier_dt(tt, a, b, Om))
        assert dv == pytest.approx(num_dt, abs=1e-12) and dv2 == pytest.approx(num_dt, abs=1e-12)
        # central difference of the numpy series, step 1e-6 s: |y'''| ≲ 1e4 -> error ~1e-8
        fd = (wf.fourier(tt + 1e-6, 0, a, b, Om) - wf.fourier(tt - 1e-6, 0, a, b, Om)) / 2e-6
        assert num_dt == pytest.approx(float(fd), abs=1e-6)
        assert trav == pytest.approx(float(wf.fourier(tt - xx / c0, 0.1458, a, b, Om)), abs=1e-14)
        assert inf == v
    with pytest.raises(ValueError, match="unequal length"):
        wf.fourier_expr(t, 0.0, [1.0, 2.0], [1.0], 1.0)


def test_travelling_derivatives_against_ad_and_the_wave_identity():
    t, x = ca.SX.sym("t"), ca.SX.sym("x")
    a, b, Om, c0, U0 = STAND["a_v"], STAND["b_v"], OMEGA0, 11.7, 0.1458
    U = wf.travelling_expr(t, x, c0, U0, a, b, Om)
    Ux = wf.travelling_expr(t, x, c0, U0, a, b, Om, d_x=1)
    Uxt = wf.travelling_expr(t, x, c0, U0, a, b, Om, d_t=1, d_x=1)
    Ut = wf.travelling_expr(t, x, c0, U0, a, b, Om, d_t=1)
    # second method: CasADi AD of U(x, t)
    F = ca.Function("F", [t, x], [Ux, Uxt, Ut, ca.jacobian(U, x),
                                  ca.jacobian(ca.jacobian(U, x), t), ca.jacobian(U, t)])
    for tt, xx in [(0.0, 0.0), (0.117, 0.09), (0.5, 0.18), (0.9, 0.05)]:
        ux, uxt, ut, ad_x, ad_xt, ad_t = (float(v) for v in F(tt, xx))
        assert ux == pytest.approx(ad_x, abs=1e-12)
        assert uxt == pytest.approx(ad_xt, abs=1e-10)
        assert ut == pytest.approx(ad_t, abs=1e-12)
        assert ux == pytest.approx(-ut / c0, abs=1e-14)        # U = f(t − x/c0)
        # numpy twin
        num_x = float(wf.travelling(tt, xx, c0, U0, a, b, Om, d_x=1))
        num_xt = float(wf.travelling(tt, xx, c0, U0, a, b, Om, 1, 1))
        assert num_x == pytest.approx(ux, abs=1e-13) and num_xt == pytest.approx(uxt, abs=1e-11)
        # third: central differences in x of the numpy form (h = 1e-5 m; |U_xxx| ≲ 10 -> 1e-9)
        h = 1e-5
        fd = (wf.travelling(tt, xx + h, c0, U0, a, b, Om)
              - wf.travelling(tt, xx - h, c0, U0, a, b, Om)) / (2 * h)
        assert float(fd) == pytest.approx(ux, abs=1e-7)
    # vectorized over x, and no propagation: the spatial derivatives vanish
    xs = np.linspace(0.0, 0.18, 5)
    np.testing.assert_allclose(wf.travelling(0.2, xs, c0, U0, a, b, Om),
                               wf.fourier(0.2 - xs / c0, U0, a, b, Om), atol=1e-15)
    assert np.all(wf.travelling(0.2, xs, math.inf, U0, a, b, Om, d_x=1) == 0.0)
    assert float(wf.travelling_expr(0.2, 0.1, math.inf, U0, a, b, Om, d_t=1, d_x=1)) == 0.0
    with pytest.raises(ValueError, match="wave speed"):
        wf.travelling(0.0, 0.0, -1.0, U0, a, b, Om)


def test_rest_and_exercise_variants():
    rest = wf.rest_waveform()
    # target mean and peak, the maximum found independently by dense sampling (spacing 5e-6 s)
    ts = np.arange(191000) * 0.955 / 191000
    U = wf.fourier(ts, rest["U_mean"], rest["a_v"], rest["b_v"], OMEGA0)
    assert U.mean() == pytest.approx(0.07387, abs=1e-12)
    assert U.max() == pytest.approx(0.61, abs=1e-8)
    assert rest["velocity_scale"] == pytest.approx(0.9164, abs=5e-5)
    assert rest["a_p"] == STAND["a_p"] and rest["p_mean"] == STAND["p_mean"]
    # the shell-isotropic case carries this rest waveform (file rounded to 5 decimals)
    case = load_case("shell-isotropic")
    np.testing.assert_allclose(case.flow.a_v, rest["a_v"], atol=2e-5)
    for base in (STAND, rest):
        ex = wf.exercise_waveform(base)
        U = wf.fourier(ts, ex["U_mean"], ex["a_v"], ex["b_v"], OMEGA0)
        assert U.max() == pytest.approx(2.31, abs=1e-7)
        # one factor for mean and coefficients: the shape is kept
        k = ex["velocity_scale"]
        assert ex["U_mean"] == pytest.approx(k * base["U_mean"], rel=1e-14)
        np.testing.assert_allclose(ex["b_v"], k * np.array(base["b_v"]), rtol=1e-14)
    m, a, b = wf.rescale_to_mean_and_peak(STAND["a_v"], STAND["b_v"], 0.3, 1.2)
    U = wf.fourier(ts, m, a, b, OMEGA0)
    assert U.mean() == pytest.approx(0.3, abs=1e-12) and U.max() == pytest.approx(1.2, abs=1e-8)
    # the overrides put the exercise waveform into a case
    dacron = load_case("dacron-physiological")
    ex = wf.exercise_waveform(wf.stand_in())
    assert dacron.with_overrides(wf.flow_overrides(ex)).flow.peak == pytest.approx(2.31, rel=1e-9)


def test_radius_and_exercise_rescalings():
    # equal flow rate: U ∝ 1/R², so the flow rate πR²U is unchanged (R = 15.75 mm)
    m, a, b = wf.rescale_radius(0.1458, STAND["a_v"], STAND["b_v"], 0.01575)
    assert m * 0.01575 ** 2 == pytest.approx(0.1458 * 0.015 ** 2, rel=1e-14)
    assert a[0] * 0.01575 ** 2 == pytest.approx(0.14994 * 0.015 ** 2, rel=1e-14)
    # exercise: mean and coefficients × 2.31 / (series maximum of the full waveform)
    peak = 0.1458 + wf.series_max(STAND["a_v"], STAND["b_v"], OMEGA0)
    m, a, b = wf.scale_waveform(0.1458, STAND["a_v"], STAND["b_v"], 2.31 / peak)
    assert m + wf.series_max(a, b, OMEGA0) == pytest.approx(2.31, rel=1e-12)


def test_cli_waveform_fit_reproduces_the_shipped_coefficients(tmp_path, capsys):
    import json
    from casfsi import cli
    js, png = tmp_path / "fit.json", tmp_path / "fit.png"
    rc = cli.main(["waveform", "fit", str(DATA), "--harmonics", "8", "--radius", "0.015",
                   "--windkessel", "1.1752e7,1.1167e8,1.0163e-8", "--json", str(js),
                   "--plot", str(png)])
    out, err = capsys.readouterr()
    assert rc == 0, err
    s = json.loads(js.read_text())
    assert s["n_harmonics"] == 8 and s["unit"] == "m/s" and s["period"] == 0.955
    np.testing.assert_allclose(s["a"], STAND["a_v"], atol=5e-6)   # table: 5 decimals
    np.testing.assert_allclose(s["b"], STAND["b_v"], atol=5e-6)
    amp = np.hypot(STAND["a_p"], STAND["b_p"])
    err_p = np.hypot(np.subtract(s["pressure"]["a_p"], STAND["a_p"]),
                     np.subtract(s["pressure"]["b_p"], STAND["b_p"]))
    assert np.all(err_p <= 0.005 * amp)
    assert png.stat().st_size > 10_000 and png.read_bytes()[:4] == b"\x89PNG"
    rc = cli.main(["waveform", "fit", str(DATA), "--radius", "0.015", "--tol", "0.075",
                   "--json", str(js)])
    assert rc == 0 and json.loads(js.read_text())["n_harmonics"] == 8
    assert "chosen by tol 0.075" in capsys.readouterr().out


def test_cli_waveform_errors_and_stand_in(tmp_path, capsys):
    import json
    from casfsi import cli
    bad = tmp_path / "three.dat"
    bad.write_text("0 1 2\n1 2 3\n2 3 4\n")
    assert cli.main(["waveform", "fit", str(bad)]) == 2
    assert "two columns" in capsys.readouterr().err
    assert cli.main(["waveform", "fit", str(tmp_path / "none.dat")]) == 2
    assert "not a file nor packaged data" in capsys.readouterr().err
    rec = tmp_path / "rec.dat"
    t = np.arange(20) * 0.05
    np.savetxt(rec, np.c_[t, np.sin(2 * np.pi * t)])   # open record: period must be given
    assert cli.main(["waveform", "fit", str(rec), "--period", "1.0", "--harmonics", "1",
                     "--json", str(tmp_path / "r.json")]) == 0
    s = json.loads((tmp_path / "r.json").read_text())
    assert s["b"] == pytest.approx([1.0], abs=1e-12) and s["mean"] == pytest.approx(0, abs=1e-12)
    assert cli.main(["waveform", "fit", str(rec), "--windkessel", "1,2,3"]) == 2
    js = tmp_path / "ex.json"
    assert cli.main(["waveform", "stand-in", "--variant", "exercise", "--json", str(js)]) == 0
    assert json.loads(js.read_text())["U_peak"] == pytest.approx(2.31, rel=1e-9)


def test_cli_waveform_fit_takes_the_packaged_record_by_name(tmp_path, monkeypatch, capsys):
    """`casfsi waveform fit uta_inlet_flow` from any directory: the packaged openBF record,
    whose 8-harmonic velocity fit is the published stand-in table (physics §10)."""
    import json
    from casfsi import cli
    monkeypatch.chdir(tmp_path)
    js = tmp_path / "fit.json"
    assert cli.main(["waveform", "fit", "uta_inlet_flow", "--harmonics", "8", "--radius",
                     "0.015", "--json", str(js)]) == 0
    s = json.loads(js.read_text())
    np.testing.assert_allclose(s["a"], STAND["a_v"], atol=5e-6)
    assert s["mean"] == pytest.approx(0.1458, abs=5e-5)


def test_cli_waveform_fit_states_the_unit_of_its_mean(tmp_path, capsys):
    """The packaged inflow record is a volumetric flow rate in m^3/s (casfsi/data/README.md):
    the fit's mean is printed and written with that unit, and equals the record's time
    average (trapezoid rule over the period, an independent quadrature) to 1e-3."""
    import json

    from casfsi import cli
    from casfsi.data import data_path
    js = tmp_path / "w.json"
    assert cli.main(["waveform", "fit", "uta_inlet_flow", "--json", str(js)]) == 0
    out = capsys.readouterr().out
    assert "m^3/s" in out.split("mean", 1)[1].split(",")[0]
    s = json.loads(js.read_text())
    assert s["unit"] == "m^3/s"
    t, q = np.loadtxt(data_path("uta_inlet_flow"), unpack=True)
    mean = np.trapezoid(q, t) / (t[-1] - t[0])
    assert s["mean"] == pytest.approx(mean, rel=1e-3)
    assert cli.main(["waveform", "fit", "uta_inlet_flow", "--unit", "ml/s"]) == 0
    assert "ml/s" in capsys.readouterr().out
