"""studies/qlv_dacron: the QLV study checked against closed forms and an independent eigensolve.

One quick run is shared by the module. Relaxation and dynamic moduli against the formulas of
physics §11.3/§11.5 written here; the fit against the known truth of its synthetic data; the modal
damping against a quadratic eigenproblem assembled here from the System's M and K with
ζ_j = ½ tan δ(ω_j) computed here.
"""
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import scipy.linalg
from scipy.special import exp1

from studies import qlv_dacron as study

PUB = {"theta": (0.005, 300.0, 0.0437), "x": (0.007, 400.0, 0.0301)}


def tan_delta(d, w):
    tau1, tau2, a = PUB[d]
    return a * (math.atan(w * tau2) - math.atan(w * tau1)) / (
        1 + 0.5 * a * math.log((1 + (w * tau2) ** 2) / (1 + (w * tau1) ** 2)))


def storage(d, w):
    tau1, tau2, a = PUB[d]
    return (1 + 0.5 * a * math.log((1 + (w * tau2) ** 2) / (1 + (w * tau1) ** 2))) / (
        1 + a * math.log(tau2 / tau1))


@pytest.fixture(scope="module")
def out(tmp_path_factory):
    d = tmp_path_factory.mktemp("qlv_dacron")
    summary = study.run(quick=True, out_dir=d)
    summary["_dir"] = d
    return summary


def test_summary_and_files(out):
    for key in ("case", "parameters", "n_states", "timing", "relaxation", "dynamic_moduli",
                "fit", "damping", "findings", "files"):
        assert key in out
    assert out["case"] == "dacron-modal" and out["n_states"] == 44
    json.dumps({k: v for k, v in out.items() if k != "_dir"})
    names = {Path(f).name for f in out["files"]}
    assert names >= {"relaxation.png", "dynamic_moduli.png", "fit_extension.png",
                     "fit_relaxation.png", "modal_damping.png", "relaxation_x.csv",
                     "damping.json"}
    assert all(Path(f).stat().st_size > 0 for f in out["files"])


def _finding(findings, start):
    """("confirmed" or "not_confirmed", text) of the one finding beginning with ``start``."""
    hits = [(side, t) for side in ("confirmed", "not_confirmed") for t in findings[side]
            if t.startswith(start)]
    assert len(hits) == 1, (start, findings)
    return hits[0]


def test_findings_are_filed_by_the_numbers(out):
    """Each finding sits on the side its numbers put it, recomputed here from the summary's
    data (not from the study's own verdicts), and moves when the numbers change."""
    import copy
    fit, dm, d = out["fit"], out["dynamic_moduli"], out["damping"]
    lo, hi = fit["common_k"]["k"]["ci95"]
    k_ok = lo <= 1.082 <= hi and fit["k_agree"]
    side, _ = _finding(out["findings"], "the two-step procedure recovers")
    assert side == ("confirmed" if k_ok else "not_confirmed")
    axial_lower = all(dm["x"]["band"][w]["tan_delta"] < dm["theta"]["band"][w]["tan_delta"]
                      for w in dm["x"]["band"])
    side, _ = _finding(out["findings"], "damping is direction dependent")
    assert side == ("confirmed" if axial_lower else "not_confirmed")
    zq = [0.5 * tan_delta("theta", 2 * math.pi * c["f_measured_hz"]) for c in d["comparison"]]
    zm = [c["zeta_measured"] for c in d["comparison"]]
    side, _ = _finding(out["findings"], "the QLV ζ")
    assert side == ("confirmed" if zq[-1] < zq[0] and zm[-1] < zm[0] else "not_confirmed")
    # the same summary with the two directions' k disagreeing, or an interval missing the
    # truth: the k finding is no longer confirmed
    for change in ({"k_agree": False}, {"ci": [2.0, 3.0]}):
        s = copy.deepcopy({k: v for k, v in out.items() if k != "_dir"})
        if "k_agree" in change:
            s["fit"]["k_agree"] = False
        else:
            s["fit"]["common_k"]["k"]["ci95"] = change["ci"]
        side, text = _finding(study.findings(s), "the two-step procedure recovers")
        assert side == "not_confirmed", text


def test_relaxation_and_moduli_closed_forms(out):
    for d, (tau1, tau2, a) in PUB.items():
        N = 1 + a * math.log(tau2 / tau1)
        r = out["relaxation"][d]
        assert r["G_inf"] == pytest.approx(1 / N, rel=1e-14)
        assert r["G_at"]["1"] == pytest.approx((1 + a * (exp1(1 / tau2) - exp1(1 / tau1))) / N,
                                               rel=1e-13)
        m = out["dynamic_moduli"][d]
        assert m["tan_delta"] == pytest.approx(tan_delta(d, 10.0), rel=1e-12)
        assert m["storage"] == pytest.approx(storage(d, 10.0), rel=1e-12)
        # the reported maximum of tan δ: derivative of the closed form vanishes there
        w = m["tan_delta_peak"]["omega"]
        h = 1e-4 * w
        slope = (tan_delta(d, w + h) - tan_delta(d, w - h)) / (2 * h) * w
        assert abs(slope) < 1e-7 and m["tan_delta_peak"]["tan_delta"] == pytest.approx(
            tan_delta(d, w), rel=1e-12)
    # circumferential damps more than axial over the physiological band
    for w in ("6.28", "18.8"):
        assert (out["dynamic_moduli"]["theta"]["band"][w]["tan_delta"]
                > out["dynamic_moduli"]["x"]["band"][w]["tan_delta"])


def test_fit_recovers_the_truth_of_the_synthetic_data(out):
    f = out["fit"]
    for table in (f["step1"], f["common_k"]):
        for name, row in table.items():
            if isinstance(row, dict) and "covered" in row and row["true"] is not None:
                assert row["covered"], (name, row)
    assert f["common_k"]["k"]["ci95"][0] <= 1.082 <= f["common_k"]["k"]["ci95"][1]
    assert not f["common_k"]["theta.tau1"]["identifiable"]
    assert f["common_k"]["theta.a"]["identifiable"] and f["common_k"]["x.tau2"]["identifiable"]
    assert f["k_agree"]


def test_qlv_damping_of_dacron_modal(out):
    from casfsi.system import System
    d = out["damping"]
    assert d["static"]["status"] == "converged"
    # coordinate ratios: ½ tan δ at the coordinate's ω_ref, θ for w, x for u
    for c in d["coordinates"]:
        direction = "x" if c["label"].startswith("u") else "theta"
        assert c["zeta"] == pytest.approx(0.5 * tan_delta(direction, c["omega_ref"]), rel=1e-12)
    # unloaded damped modes against a quadratic eigenproblem assembled here
    s = System.from_case(study.qlv_case("eigen"), compile=False)
    M, K = np.asarray(s.equations.M), np.asarray(s.equations.K0)
    w_ref = np.asarray(s.equations.omegas)
    zeta = [0.5 * tan_delta("x" if lab.startswith("u") else "theta", w)
            for lab, w in zip(s.labels, w_ref)]
    C = M @ np.diag(2 * np.asarray(zeta) * w_ref)
    n = M.shape[0]
    A = np.block([[np.zeros((n, n)), np.eye(n)],
                  [-np.linalg.solve(M, K), -np.linalg.solve(M, C)]])
    lam = scipy.linalg.eigvals(A)
    lam = lam[lam.imag > 0]
    lam = lam[np.argsort(np.abs(lam))]
    for row, l_ in zip(d["modes_unloaded"], lam):
        assert row["f_hz"] == pytest.approx(abs(l_) / (2 * math.pi), rel=1e-8)
        assert row["zeta"] == pytest.approx(-l_.real / abs(l_), rel=1e-6)
    # the loaded damped modes against a route of the test's own: static state by scipy's
    # hybrid root over a 10-step load ramp, eigenvalues of the first-order Jacobian there by
    # scipy, labelled by the largest mass-weighted displacement of the eigenvector
    lam_l, lab_l = _loaded_damped_modes(s)
    for c in d["comparison"][:3]:
        assert c["in_model"]
        i = int(np.argmin(np.abs(np.abs(lam_l) / (2 * math.pi) - c["model_f_hz"])))
        assert lab_l[i] == "w" + c["mode"][1:-1]
        # the same eigenvalue of states converged to ~1e-10 of the loads: 1e-8, ζ 1e-6
        assert c["model_f_hz"] == pytest.approx(abs(lam_l[i]) / (2 * math.pi), rel=1e-8)
        assert c["model_zeta"] == pytest.approx(-lam_l[i].real / abs(lam_l[i]), rel=1e-6)
        # the model is within 10 % of the measured frequency (modal_validation: −3.4, −0.7,
        # +7.1 % for (1,0), (2,0), (3,0)); material loss alone, ½ tan δ_θ at the measured
        # frequency (closed form here), is less than half the measured modal damping
        assert abs(c["model_f_hz"] / c["f_measured_hz"] - 1) < 0.1
        z_qlv = 0.5 * tan_delta("theta", 2 * math.pi * c["f_measured_hz"])
        assert c["zeta_qlv_at_measured_f"] == pytest.approx(z_qlv, rel=1e-12)
        assert c["model_zeta"] < c["zeta_measured"] / 2 and z_qlv < c["zeta_measured"] / 2


def _loaded_damped_modes(system):
    """Eigenvalues (Im > 0) at the static state of ``system`` under its loads, by scipy
    (root of the first-order f over a 10-step ramp of pressure and pre-load from the unloaded
    tube), and the label of each eigenvector's largest mass-weighted displacement."""
    import scipy.optimize as so
    n = system.n_states // 2
    p_full = system.params(None)
    loads = [system.param_index(k) for k in ("pressure.p_mean", "structure.preload_Nx")]
    x = np.zeros(system.n_states)
    for sv in np.linspace(0.1, 1.0, 10):
        p = p_full.copy()
        p[loads] *= sv
        x = so.root(lambda y: np.asarray(system.f(0.0, y, p)).ravel(), x,
                    jac=lambda y: np.asarray(system.dfdx(0.0, y, p)), method="hybr",
                    options={"xtol": 1e-14}).x
    x[n:] = 0.0
    assert np.max(np.abs(np.asarray(system.f(0.0, x, p_full)))) < 1e-9  # m/s²
    lam, vec = scipy.linalg.eig(np.asarray(system.dfdx(0.0, x, p_full)))
    keep = lam.imag > 0
    m = np.sqrt(np.diag(np.asarray(system.equations.M)))
    labels = [system.labels[int(np.argmax(m * np.abs(v[:n])))] for v in vec[:, keep].T]
    return lam[keep], labels


@pytest.mark.slow
def test_cli_quick(tmp_path):
    js = tmp_path / "s.json"
    r = subprocess.run([sys.executable, "-m", "casfsi.cli", "study", "qlv_dacron", "--quick",
                        "--out-dir", str(tmp_path), "--json", str(js)],
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    assert json.loads(js.read_text())["study"] == "qlv_dacron"
