"""studies/dacron_physiological: the quick run (11 dof, uniform U(t), p(t)) against independent
computations.

One quick run is shared by the module. Checked without the study's code path: the
pressurized frequencies against the eigenvalues of a finite-difference Jacobian of the compiled
right-hand side; the mid-length shape row against sin(mπ/2); the waveforms' peaks against dense
sampling; the spectrum against an explicit Fourier projection; the collocation amplitudes
against CVODES; the low-heart-rate response against the quasi-static response (static states
at the extreme pressures of the pulse).
"""
import json
import math
from pathlib import Path

import numpy as np
import pytest

from casfsi.case import parse_label
from casfsi.analysis import modes as md
from casfsi.physics import waveforms as wf
from studies import dacron_physiological as study

H = 0.361e-3          # wall thickness of the case, m


@pytest.fixture(scope="module")
def out(tmp_path_factory):
    d = tmp_path_factory.mktemp("dacron_physiological")
    summary = study.run(quick=True, out_dir=d)
    summary["_dir"] = d
    return summary


@pytest.fixture(scope="module")
def built():
    return study.cached_build(True, None, study.QUICK.case_overrides)


def test_summary_schema_and_files(out):
    for key in ("case", "parameters", "n_states", "timing", "special_points", "branch"):
        assert key in out
    assert out["case"] == "dacron-physiological" and out["n_states"] == 22
    assert set(out["timing"]) >= {"build_s", "wall_s", "cpu_s", "steps", "cpu_per_step_s"}
    json.dumps({k: v for k, v in out.items() if k != "_dir"})
    names = {Path(f).name for f in out["files"]}
    assert names >= {"response_time.png", "response_spectra.png", "heart_rate_response.png",
                     "poincare_map.png", "response_rest.npz", "response_exercise.npz",
                     "branch_zeta0.01.npz", "branch_zeta0.05.npz"}
    assert all(Path(f).exists() for f in out["files"])
    assert out["sweep_failed"] == {}
    # the model the numbers come from is stated
    assert out["model"].startswith("uniform U(t), p(t) (flow.wave_speed = 'infinite')")


def test_mid_length_row_is_sin_m_pi_over_2(built):
    _, system = built
    row = study.w_mid_row(system)
    for i, lab in enumerate(system.labels[:system.n_states // 2]):
        c = parse_label(lab)
        expected = math.sin(c.m * math.pi / 2) if c.field == "w" else 0.0
        assert row[i] == pytest.approx(expected, abs=1e-14)
    assert not np.any(row[system.n_states // 2:])


def test_pressurized_frequencies_from_a_finite_difference_jacobian(out, built):
    # second method: central differences of the compiled rhs at the study's static state,
    # undamped and without flow; −∂(q̈)/∂q = M⁻¹K, its eigenvalues ω²
    _, system = built
    N = system.n_states // 2
    q = np.array([out["frequencies"]["static"]["coordinates"][lab]
                  for lab in system.labels[:N]])
    p = system.params({"damping.zeta": 0.0, "flow.U": 0.0, **{
        f"flow.{k}[{n}]": 0.0 for k in ("a_v", "b_v") for n in range(1, 9)}, **{
        f"pressure.{k}[{n}]": 0.0 for k in ("a_p", "b_p") for n in range(1, 9)}})
    x = np.r_[q, np.zeros(N)]
    A = np.zeros((N, N))
    step = 1e-6 * H
    for j in range(N):
        e = np.zeros(2 * N)
        e[j] = step
        A[:, j] = (np.asarray(system.f(0.0, x + e, p)).ravel()[N:]
                   - np.asarray(system.f(0.0, x - e, p)).ravel()[N:]) / (2 * step)
    w = np.sort(np.sqrt(np.abs(np.linalg.eigvals(-A).real))) / (2 * np.pi)
    f_study = np.sort([r["f_hz"] for r in out["frequencies"]["modes"]])
    # the static state is converged to ~1e-10; central differences of a polynomial rhs with
    # step 1e-6 h: truncation ~(step/h)² relative, rounding ~1e-16 x/step -> ~1e-6 relative
    np.testing.assert_allclose(f_study, w[:f_study.size], rtol=1e-5)


def test_rest_and_exercise_waveforms_and_responses(out):
    rest, ex = out["responses"]["rest"], out["responses"]["exercise"]
    t = np.arange(200000) / 200000
    stand = wf.stand_in()
    U = wf.fourier(t, stand["U_mean"], stand["a_v"], stand["b_v"], 2 * np.pi)
    assert rest["U_peak"] == pytest.approx(U.max(), abs=1e-8)           # case = stand-in
    assert ex["U_peak"] == pytest.approx(2.31, rel=1e-9)                # physics.md §10 exercise
    assert ex["U_mean"] == pytest.approx(stand["U_mean"] * 2.31 / U.max(), rel=1e-7)
    assert (rest["bpm"], ex["bpm"]) == (60.0, 180.0)
    for r in (rest, ex):
        assert r["period"] == 1                                          # settled, period 1
        assert 0.5 < r["w_pp"] < 3.0 and r["w_min"] > 0.0                # inflated, pulsating
        assert r["asym_final"] < 1e-6 * study.QUICK.perturbation / 1e-3  # seed decayed


def test_spectrum_against_an_explicit_projection(out):
    # the recorded periods are re-read from the saved trajectory; the amplitude of harmonic k
    # is |(2/M) Σ w_j e^{−ikΩt_j}| over an integer number of periods (rectangular window)
    from casfsi.dynamics import Trajectory
    rest = out["responses"]["rest"]
    tr = Trajectory.load(Path(out["_dir"]) / "response_rest.npz")
    _, system = study.cached_build(True, None, study.QUICK.case_overrides)
    w = tr.x @ study.w_mid_row(system) / H
    start = rest["transient_periods"] * rest["samples_per_period"]
    tt, ww = tr.t[start:-1], w[start:-1]
    Om = study.bpm_to_omega(rest["bpm"])
    by_label = {h["label"]: h["amplitude_over_h"] for h in rest["harmonics"]}
    for k, lab in ((1, "Ω"), (2, "2Ω"), (3, "3Ω"), (5, "5Ω")):
        amp = abs(2.0 / tt.size * np.sum((ww - ww.mean()) * np.exp(-1j * k * Om * tt)))
        assert by_label[lab] == pytest.approx(amp, rel=1e-9)


def test_collocation_agrees_with_cvodes(out):
    checks = out["checks"]
    assert {(c["zeta"], c["bpm"]) for c in checks} == {(0.01, 120.0), (0.01, 200.0),
                                                       (0.05, 120.0), (0.05, 200.0)}
    for c in checks:
        # two methods for one periodic orbit: collocation (ntst 30, ncol 4, interpolated
        # between continuation points) and CVODES after e^-8 of the free decay
        assert c["collocation"] is not None
        assert c["w_pp"] == pytest.approx(c["collocation"]["w_pp"], rel=2e-3)
        assert c["w_max"] == pytest.approx(c["collocation"]["w_max"], abs=3e-3)


def test_low_heart_rate_response_is_quasi_static(out, built):
    # independent estimate: static states at the extreme transmural pressures of the pulse
    # (mean flow, no pulsation); at 55 bpm the 8th harmonic is at 7.3 Hz against ω1/2π ≈ 36 Hz,
    # a dynamic amplification ≲ 4 % on the smallest harmonics, ≲ 1 % on the pulse as a whole
    case, system = built
    pr = case.pressure
    pmin, _, pmax, _ = wf.series_extrema(pr.a_p, pr.b_p, 1.0)
    zero = {f"{f}[{n}]": 0.0 for f in ("flow.a_v", "flow.b_v", "pressure.a_p", "pressure.b_p")
            for n in range(1, 9)}
    row = study.w_mid_row(system)[:system.n_states // 2]
    w = []
    for dp in (pmin, pmax):
        p = system.params(dict(zero, **{"pressure.p_mean": pr.p_mean + dp}))
        st = md.static_state(system, p, flow="quiescent")
        assert st.status == "converged"
        w.append(float(row @ st.q) / H)
    for z, br in out["heart_rate_response"].items():
        first = min(br["points"], key=lambda q: q["bpm"])
        assert first["bpm"] == pytest.approx(55.0, abs=1e-9)
        assert first["w_min"] == pytest.approx(w[0], rel=0.02)
        assert first["w_max"] == pytest.approx(w[1], rel=0.02)


def test_heart_rate_response_and_no_asymmetric_vibration(out):
    hr = out["heart_rate_response"]
    assert set(hr) == {"0.01", "0.05"}
    for z, br in hr.items():
        bpms = [q["bpm"] for q in br["points"]]
        assert min(bpms) == pytest.approx(55.0) and max(bpms) == pytest.approx(200.0)
        assert br["status"] in ("done", "left_range")
    # no harmonic of the pulse reaches a natural frequency below 200 bpm: the response hardly
    # depends on the damping (peaks within 1 %)
    pk = [hr[z]["peak"]["w_pp"] for z in ("0.01", "0.05")]
    assert pk[0] == pytest.approx(pk[1], rel=0.01)
    assert all(not m["resonance_bpm"] for m in out["frequencies"]["modes"])
    # asymmetric seeds decay everywhere (growth factor < 1), the Poincaré map is a fixed point
    asym = out["asymmetric"]
    assert asym["asymmetric"] == [] and asym["period_doubling"] == []
    assert all(c["asym_first_period_ratio"] < 0.5 for c in asym["checks"])
    assert asym["poincare"]["period"] == 1 and asym["poincare"]["spread_over_h"] < 1e-4
