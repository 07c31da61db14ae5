"""studies/dacron_pulsewave: the Dacron pulse-wave study against second methods.

One quick run (12-state axisymmetric basis) is shared by the module. Its numbers are checked against
routes that share no code with the study: eigenvalues of the System's own undamped Jacobian at
the static state by numpy (frequencies), scipy Radau integration of the System's right-hand
side over one period from the collocation orbit (frequency-response amplitudes), scipy
integration of the variational equations (Floquet multipliers of the periodic steps of the
Poincaré diagram, against their Lyapunov exponents), and the Moens–Korteweg closed form.
"""
import json
import math
from pathlib import Path

import numpy as np
import pytest
import scipy.integrate

import casfsi
from studies import dacron_pulsewave as study

# case dacron-pulsewave, written here independently of the case file reader
E_THETA, H, RHO_F, R = 12.0e6, 0.361e-3, 1050.0, 0.015
HARMONICS = ("flow.a_v[1]", "flow.b_v[1]", "pressure.a_p[1]", "pressure.b_p[1]")


@pytest.fixture(scope="module")
def out(tmp_path_factory):
    d = tmp_path_factory.mktemp("dacron_pulsewave")
    summary = study.run(quick=True, out_dir=d)
    summary["_dir"] = d
    return summary


@pytest.fixture(scope="module")
def models():
    return study.Models(quick=True)


def test_summary_schema_and_model_provenance(out):
    for key in ("case", "parameters", "n_states", "timing", "special_points", "branch",
                "models", "frequencies", "frequency_responses", "poincare", "ablation"):
        assert key in out
    assert out["case"] == "dacron-pulsewave" and out["n_states"] == 12
    json.dumps({k: v for k, v in out.items() if k != "_dir"})
    assert all(Path(f).exists() for f in out["files"])
    names = {Path(f).name for f in out["files"]}
    assert {"frequency_response_near_w10.png", "frequency_response_near_2w10.png",
            "time_response_physiological.png", "damping_near_w10.png"} <= names
    # every finite c0 ran the pulse-wave model (its model carries the travelling-wave terms:
    # "uniform" would be a regression), the infinite one the no-wave model
    assert out["models"]["infinite"] == "no-wave"
    for c0 in ("3.6 m/s", "Moens-Korteweg"):
        assert out["models"][c0] == "pulse-wave"
    for row in out["frequency_responses"].values():
        assert row["model"] == out["models"][row["c0"]]


def test_moens_korteweg_closed_form(out):
    assert out["moens_korteweg_c0"] == pytest.approx(math.sqrt(E_THETA * H / (2 * RHO_F * R)),
                                                     rel=1e-14)


def test_frequencies_are_eigenvalues_of_the_undamped_jacobian(out, models):
    """Static state: a zero of the System's rhs with the harmonics off (mean loads, mean flow);
    the mean-flow frequencies: positive imaginary parts of eig(∂f/∂x) there with ζ = 0."""
    s = models.system(study.MOENS_KORTEWEG)
    N = s.n_states // 2
    q = np.array([out["frequencies"]["static"]["coordinates_over_h"][lab] * H
                  for lab in s.labels[:N]])
    p = s.params({**{k: 0.0 for k in HARMONICS}, "damping.zeta": 0.0})
    x = np.concatenate([q, np.zeros(N)])
    f = np.asarray(s.f(0.0, x, p)).ravel()
    # the static state is converged to ~1e-14 N; accelerations of its residual: assert 1e-6 of
    # the accelerations of w1,0 at 1 h (ω1,0² h ≈ 18 m/s²)
    assert np.max(np.abs(f[N:])) < 1e-6 * 226.0 ** 2 * H
    lam = np.linalg.eigvals(np.asarray(s.dfdx(0.0, x, p)))
    om = np.sort(lam.imag[lam.imag > 1e-6])
    got = np.sort([m["omega"] for m in out["frequencies"]["modes"]])
    # eig of the same (gyroscopic) matrix by two routes: rounding, 1e-9 relative
    np.testing.assert_allclose(got, om[:got.size], rtol=1e-9)
    # the quick basis lies near the reference 51-dof frequencies of the axisymmetric modes
    f10 = out["frequencies"]["f_10_hz"]
    assert abs(f10 / 35.76 - 1) < 0.02


def _rhs(s, p):
    def f(t, x):
        return np.asarray(s.f(t, x, p)).ravel()

    def jac(t, x):
        return np.asarray(s.dfdx(t, x, p))
    return f, jac


def test_frequency_response_orbit_is_periodic_under_scipy(out, models):
    """The collocation orbit at the w1,0 peak near ω1,0 (c0 = Moens–Korteweg), integrated over
    one period by scipy Radau from its state at t = 0, returns to it, with the same half range."""
    row = out["frequency_responses"]["frc_near_w10_cMK"]
    br = casfsi.continuation.Branch.load(Path(out["_dir"]) / "frc_near_w10_cMK.npz")
    s = models.system(study.MOENS_KORTEWEG)
    Om = row["peak_w1,0"]["Omega"]
    pt = min(br.points, key=lambda q: abs(q.lam - Om))
    x0 = pt.u[:s.n_states]
    p = s.params({"flow.Omega": pt.lam, "damping.zeta": row["zeta"]})
    T = 2 * math.pi / pt.lam
    f, jac = _rhs(s, p)
    t_eval = np.linspace(0.0, T, 513)
    sol = scipy.integrate.solve_ivp(f, (0.0, T), x0, method="Radau", jac=jac, rtol=1e-10,
                                    atol=1e-14, t_eval=t_eval)
    assert sol.success
    i = s.state_index("w1,0")
    # collocation ntst = 30, ncol = 4 against Radau at 1e-10: measured ~1e-6 h; assert 1e-4 h
    assert abs(sol.y[i, -1] - x0[i]) / H < 1e-4
    A = 0.5 * (sol.y[i].max() - sol.y[i].min()) / H
    A_cont = study.half_range(pt.record, "w1,0") / H
    # 513 samples vs the collocation node extremes (121 nodes): sampling (π/121)²/2 ≈ 3e-4
    assert A == pytest.approx(A_cont, rel=2e-3)
    assert A > 1.0      # a resonance of more than a thickness


def test_integration_amplitude_equals_continuation(out):
    """CVODES after the transient at each stable w1,0 peak reproduces the continuation."""
    assert len(out["crosscheck"]) >= 2
    for row in out["crosscheck"]:
        # the continuation side read here from the saved branch (the orbit at that Ω), the
        # difference recomputed here, not taken from the study's "relative_difference"
        br = casfsi.continuation.Branch.load(Path(out["_dir"]) / f"{row['key']}.npz")
        pt = min(br.points, key=lambda q: abs(q.lam - row["Omega"]))
        assert pt.lam == row["Omega"] and pt.stability.stable
        A_cont = study.half_range(pt.record, "w1,0") / H
        # 256 samples per period vs 121 collocation nodes (≈ 3e-4 sampling), ζ = 0.1 transient
        # decayed to e^-70: assert 2e-3 (the scipy check of the orbit itself:
        # test_frequency_response_orbit_is_periodic_under_scipy)
        assert row["amplitude_integration"] == pytest.approx(A_cont, rel=2e-3)


def test_peaks_bracket_the_resonances(out):
    """w1,0 peaks within 10 % of ω1,0 for every c0; the w2,0 peak of the upper window near
    ω2,0 for c0 = MK and ∞ (at 3.6 m/s the travelling pressure, 2.3 wavelengths on the span at
    2ω1,0, hardly loads w2,0: no peak inside the window)."""
    w20 = out["frequencies"]["omega_20"] / out["frequencies"]["omega_10"]
    rows = out["frequency_responses"]
    for key, row in rows.items():
        if "near_w10" in key:
            assert abs(row["peak_w1,0"]["Omega_over_omega10"] - 1) < 0.1
    for c0 in ("cMK", "cinf"):
        row = rows[f"frc_near_2w10_{c0}"]
        assert abs(row["peak_w2,0"]["Omega_over_omega10"] / w20 - 1) < 0.1
    # the slow wave takes most of the resonance away
    for win, lab in (("near_w10", "w1,0"), ("near_2w10", "w2,0")):
        assert rows[f"frc_{win}_c3p6"][f"peak_{lab}"]["amplitude_over_h"] < \
            0.5 * rows[f"frc_{win}_cinf"][f"peak_{lab}"]["amplitude_over_h"]


def test_damping_lowers_the_peaks(out):
    """The w1,0 and w2,0 peaks decrease with ζ (same c0, same window), by less than 1/ζ."""
    rows = out["damping"]
    for wname, lab in (("near_w10", "w1,0"), ("near_2w10", "w2,0")):
        sel = sorted(((r["zeta"], r[f"peak_{lab}"]["amplitude_over_h"])
                      for k, r in rows.items() if wname + "_" in k))
        assert len(sel) >= 2
        z, A = np.array(sel).T
        assert np.all(np.diff(A) < 0)
        if wname == "near_w10":
            # the direct resonance saturates: the amplitude grows less than ∝ 1/ζ (near 2ω1,0
            # it grows faster, the parametric part of the response joining in)
            assert A[0] / A[-1] < z[-1] / z[0]


def _monodromy(s, p, x0, T):
    n = s.n_states
    f, jac = _rhs(s, p)

    def rhs(t, y):
        x, Phi = y[:n], y[n:].reshape(n, n)
        return np.concatenate([f(t, x), (jac(t, x) @ Phi).ravel()])

    y0 = np.concatenate([x0, np.eye(n).ravel()])
    sol = scipy.integrate.solve_ivp(rhs, (0.0, T), y0, method="Radau", rtol=1e-9, atol=1e-12)
    return sol.y[n:, -1].reshape(n, n), sol.y[:n, -1]


def test_lyapunov_exponents_of_periodic_steps_match_floquet(out, models):
    """On a period-1 step of the Poincaré diagram: the step's final state lies on a periodic
    orbit (scipy Radau over one period closes it), the multipliers of its monodromy (scipy
    variational equations) equal the collocation multipliers of the continued orbit at that Ω
    when the diagram sits on it, and the Benettin exponent λ1 has the sign and size of
    ln|μ|max / T."""
    name, res = next(iter(out["poincare"].items()))
    rows = [r for r in res["rows"] if r["kind"] == "periodic" and r["period"] == 1]
    assert rows, "no period-1 step in the quick diagram"
    d = casfsi.dynamics.Diagram.load(Path(out["_dir"]) / f"{name}.npz")
    s = models.system(study.MOENS_KORTEWEG)
    N = s.n_states // 2
    r = rows[0]
    k = int(np.argmin(np.abs(d.values - r["Omega"])))
    p = s.params({"flow.Omega": r["Omega"], "damping.zeta": res["zeta"]})
    T = 2 * math.pi / r["Omega"]
    Phi, xT = _monodromy(s, p, d.finals[k], T)
    # settled only to the diagram's period test (1e-5 relative to the largest section state)
    # after 80 transient periods: measured 1.4e-5 h (u1,0); Radau at 1e-9: assert 1e-4 h
    assert np.max(np.abs(xT[:N] - d.finals[k][:N])) < 1e-4 * H
    mu = np.linalg.eigvals(Phi)
    lam1 = math.log(np.max(np.abs(mu))) / T
    assert lam1 < 0 and all(e < 0 for e in r["exponents"])
    # Benettin over N = lyap_periods periods from the seed-0 tangent vectors Q0 gives the
    # finite-time exponents ln|diag R|/(N T) of Φ^N Q0 = QR (it converges to ln|μ|/T only as
    # ln(C)/t: measured 4.2 against 8.0 1/s after 100 periods). Recomputed here from the
    # scipy monodromy on the periodic orbit: Radau at 1e-9 against CVODES at 1e-8, the
    # state off the orbit by 1e-5 h; measured 2e-7 relative at CVODES' default order 5,
    # 6.8e-6 and 1.0e-5 (two runs) since the shells' BDF order 3 default; assert 3e-5
    N, m = study.QUICK.lyap_periods, len(r["exponents"])
    Q0 = np.linalg.qr(np.random.default_rng(0).standard_normal((s.n_states, m)))[0]
    R = np.linalg.qr(np.linalg.matrix_power(Phi, N) @ Q0)[1]
    np.testing.assert_allclose(r["exponents"], np.log(np.abs(np.diag(R))) / (N * T),
                               rtol=3e-5)
    # the same orbit as the continuation's at this Ω (same ζ, c0): same leading multiplier
    tag = study._tag(res["zeta"])
    br = casfsi.continuation.Branch.load(Path(out["_dir"]) / f"zeta{tag}_frc_near_2w10_cMK.npz")
    pt = min(br.points, key=lambda q: abs(q.lam - r["Omega"]))
    if abs(pt.lam - r["Omega"]) < 1e-3 * r["Omega"]:
        i = s.state_index("w1,0")
        # collocation ntst = 30 vs Radau: measured 1e-6 h; assert 1e-4 h
        assert abs(pt.u[i] - d.finals[k][i]) < 1e-4 * H
        mu_c = np.asarray(pt.stability.values)
        # collocation (ntst = 30) against Radau at 1e-9: measured 1e-5; assert 1e-3
        assert np.max(np.abs(mu_c)) == pytest.approx(np.max(np.abs(mu)), rel=1e-3)


def test_non_periodic_step_is_unstable_in_the_tangent_dynamics(out, models):
    """The quick diagram near 2ω1,0 at ζ = 0.05 has a step that is not periodic (no period
    ≤ 16 on the section); there the tangent dynamics grow (chaotic: the attractor coexists
    with the stable period-1 orbit that the continuation follows at Ω = 2ω1,0). The growth
    is recomputed here, not read from the classification (which calls a step chaotic by
    the sign of the package's λ1): scipy DOP853 on the state and two tangent vectors over
    the same N periods from the step's final state and the same seed-0 vectors."""
    name, res = next(iter(out["poincare"].items()))
    rows = [r for r in res["rows"] if r["period"] is None]
    assert rows
    d = casfsi.dynamics.Diagram.load(Path(out["_dir"]) / f"{name}.npz")
    s = models.system(study.MOENS_KORTEWEG)
    n, N = s.n_states, study.QUICK.lyap_periods
    r = rows[0]
    assert r["kind"] in ("chaotic", "hyperchaotic")
    k = int(np.argmin(np.abs(d.values - r["Omega"])))
    p = s.params({"flow.Omega": r["Omega"], "damping.zeta": res["zeta"]})
    T = 2 * math.pi / r["Omega"]
    m = len(r["exponents"])
    Q0 = np.linalg.qr(np.random.default_rng(0).standard_normal((n, m)))[0]
    f, jac = _rhs(s, p)

    def rhs(t, y):
        x = y[:n]
        return np.concatenate([f(t, x), (jac(t, x) @ y[n:].reshape(n, m)).ravel()])

    sol = scipy.integrate.solve_ivp(rhs, (0.0, N * T), np.concatenate([d.finals[k],
                                                                       Q0.ravel()]),
                                    method="DOP853", rtol=1e-8, atol=1e-12)
    assert sol.success
    R = np.linalg.qr(sol.y[n:, -1].reshape(n, m))[1]
    lam = np.log(np.abs(np.diag(R))) / (N * T)
    assert lam[0] > 1.0   # 1/s: the tangent vectors grow by e^{λ1 N T} ≈ e^5 over 1.4 s
    # the same finite-time exponents: both integrations at 1e-8, errors grown by
    # e^{λ1 t} ≈ 150; measured 6e-7 relative, assert 1e-4
    np.testing.assert_allclose(r["exponents"], lam, rtol=1e-4)


def test_classification_intervals_cover_the_sweep(out):
    """The intervals merge consecutive rows of one label: recomputed here from the rows."""
    w10 = out["frequencies"]["omega_10"]
    for res in out["poincare"].values():
        ivs, rows = res["intervals"], res["rows"]
        assert sum(iv["n"] for iv in ivs) == len(rows)
        start = 0
        for iv in ivs:
            part = rows[start:start + iv["n"]]
            start += iv["n"]
            assert {r["label"] for r in part} == {iv["label"]}
            assert {r["kind"] for r in part} == {iv["kind"]}
            assert iv["max_lambda1"] == max(r["exponents"][0] for r in part)
            assert iv["from"] == pytest.approx(part[0]["Omega"] / w10, rel=1e-12)
            assert iv["to"] == pytest.approx(part[-1]["Omega"] / w10, rel=1e-12)
        # neighbouring intervals differ in label (else they would have been merged)
        assert all(a["label"] != b["label"] for a, b in zip(ivs, ivs[1:]))


def test_ablation_flux_off_is_the_default_model(out):
    """physics.md §7.5 ablation: the flux-off side is the default model (the case has the flux terms
    off, so step 3's branch is reused, not continued twice); the flux-off System, built with
    the explicit override, has the default's static state; the report carries both static
    states, frequencies and special points."""
    abl = out["ablation"]
    assert out["models"]["Moens-Korteweg"] == "pulse-wave"
    assert abl["status"] == "ok"
    main = out["frequency_responses"]["frc_near_w10_cMK"]
    assert set(abl["flux_off"]["frc"]) == {"frc_near_w10_cMK"}
    on = abl["flux_on"]["frc"]["ablation_flux_on_near_w10_cMK"]
    assert on["n_points"] > 3 and on["c0"] == main["c0"]
    assert abl["flux_off"]["static_max_w_over_h"] == pytest.approx(
        out["frequencies"]["static"]["max_w_over_h"], rel=1e-12)
    # at the mean loads U is uniform, every flux term F1-F3 vanishes (Δ(·) = 0): same state
    # and frequencies, to the static solver's tolerance
    assert abs(abl["differences"]["static_max_w_over_h"]) < 1e-8
    for k, v in abl["differences"]["frequencies_hz"].items():
        assert abs(v) < 1e-6 * abl["flux_off"]["frequencies_hz"][k]
    assert "near_w10" in abl["differences"]


def test_settings_reject_an_unknown_poincare_basis():
    with pytest.raises(ValueError, match="poincare_basis"):
        study.StudySettings(poincare_basis="51")


def test_poincare_basis_is_the_twelve_dof_group_with_the_lowest_asymmetric_mode():
    """The full run's diagram basis: 12 coordinates, the n = 2 cos group with w1,2,c, and
    a subset of the case's own basis (no coordinate the frequency responses lack)."""
    full = study.build_case(False).basis
    red = study.build_case(False, extra=study.POINCARE_BASIS).basis
    labels = list(red.labels)
    assert red.size == 12 and "w1,2,c" in labels and "w1,0" in labels
    assert set(labels) <= set(full.labels)
