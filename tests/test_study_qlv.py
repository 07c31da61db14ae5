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
    assert out["findings"]["confirmed"] and out["findings"]["not_confirmed"]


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
    # the measured axisymmetric modes are in the model, frequencies within 10 %
    for c in d["comparison"][:3]:
        assert c["in_model"] and abs(c["model_f_hz"] / c["f_measured_hz"] - 1) < 0.1
        assert c["model_zeta"] < c["zeta_measured"] / 2      # material loss alone: too small


@pytest.mark.slow
def test_cli_quick(tmp_path):
    js = tmp_path / "s.json"
    r = subprocess.run([sys.executable, "-m", "casfsi.cli", "study", "qlv_dacron", "--quick",
                        "--out-dir", str(tmp_path), "--json", str(js)],
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    assert json.loads(js.read_text())["study"] == "qlv_dacron"
