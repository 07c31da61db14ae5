"""studies/modal_validation: the crimped Dacron graft's modal table and its sensitivities.

One quick run is shared by the module. Its numbers are checked against: the measured values
read here from the case file's comment block, ``casfsi modes`` run separately through the CLI
(with ``--set`` for a sweep point), the static state and frequencies by scipy root and
numpy eigenvalues of the System's first-order Jacobian, the closed 2×2 eigenproblem of each m for the unloaded
perfect tube (written here from the energies of physics §1.3, §1.4, §4.1), and consistency between
the study's own independent routes (sweep slopes vs central differences).
"""
import json
import math
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import scipy.linalg
import scipy.special

from studies import modal_validation as study

ROOT = Path(__file__).parents[1]
# case dacron-modal, written here independently of the case reader
L, R, H = 0.14, 0.0145, 0.35e-3
EX, ETH, NU_THX, RHO, RHO_F = 0.53e6, 7.15e6, 0.3, 1247.0, 1066.7


@pytest.fixture(scope="module")
def out(tmp_path_factory):
    d = tmp_path_factory.mktemp("modal_validation")
    summary = study.run(quick=True, out_dir=d)
    summary["_dir"] = d
    return summary


def _cli_modes(tmp, *sets):
    """``casfsi modes dacron-modal [--set ...]`` in another process: {label: f_hz}, summary."""
    js = Path(tmp) / f"modes_{len(list(Path(tmp).iterdir()))}.json"
    args = [sys.executable, "-m", "casfsi.cli", "modes", "dacron-modal", "--n", "12",
            "--json", str(js)]
    for s in sets:
        args += ["--set", s]
    r = subprocess.run(args, capture_output=True, text=True, cwd=ROOT)
    assert r.returncode == 0, r.stderr
    data = json.loads(js.read_text())
    f = {}
    for m in data["modes"]:
        f.setdefault(m["dominant"], m["f_hz"])
    return f, data


def test_summary_schema_and_files(out):
    for key in ("case", "parameters", "n_states", "timing", "special_points", "branch"):
        assert key in out
    assert set(out["timing"]) >= {"build_s", "wall_s", "cpu_s", "steps", "cpu_per_step_s"}
    assert out["case"] == "dacron-modal" and out["n_states"] == 44
    json.dumps({k: v for k, v in out.items() if k != "_dir"})
    names = {Path(f).name for f in out["files"]}
    assert all(Path(f).exists() for f in out["files"])
    assert names >= {"modal_table.png", "modal_bars.png", "sensitivity_pressure.png",
                     "sensitivity_preload.png", "sensitivity_crimp.png", "sensitivity_basis.png",
                     "sensitivity_G.png", "decomposition.png", "model_variants.png",
                     "modal_table.json", "sweep_pressure.json"}


def test_measured_values_are_those_of_the_case_file(out):
    """The measurements the study uses (casfsi/data/dacron_modal_measured.toml) are those of
    the case file's comment block "(1,0) 36.48, 4.79 ; ..." (docs/physics.md §8.4)."""
    text = (ROOT / "casfsi" / "cases" / "dacron_modal.toml").read_text()
    found = {f"({m},{n})": (float(f), float(z)) for m, n, f, z in
             re.findall(r"\((\d+),(\d+)\)\s+([\d.]+),\s+([\d.]+)", text)}
    assert len(found) == 5
    for row in out["table"]:
        assert (row["f_measured_hz"], row["zeta_measured_percent"]) == found[row["mode"]]
        assert row["error_percent"] == pytest.approx(
            100 * (row["f_model_hz"] - row["f_measured_hz"]) / row["f_measured_hz"], rel=1e-12)


@pytest.fixture(scope="module")
def independent_state():
    """The static state and undamped frequencies by another route than casfsi.analysis.modes:
    scipy's hybrid Powell root of the System's first-order f (velocities 0) with its
    Jacobian, the loads (pressure, pre-load) ramped in 10 equal steps from the unloaded
    tube, then numpy eigenvalues of ∂f/∂x with ζ = 0 (ω = Im λ; each eigenvector labelled by
    its largest displacement coordinate). Returns (labels, state, {label: lowest f Hz})."""
    import scipy.optimize as so
    _, system = study.build()
    n = system.n_states // 2
    p_full = system.params({"damping.zeta": 0.0})
    loads = [system.param_index(k) for k in ("pressure.p_mean", "structure.preload_Nx")]
    x = np.zeros(system.n_states)
    for s in np.linspace(0.1, 1.0, 10):
        p = p_full.copy()
        p[loads] *= s
        x = so.root(lambda y: np.asarray(system.f(0.0, y, p)).ravel(), x,
                    jac=lambda y: np.asarray(system.dfdx(0.0, y, p)), method="hybr",
                    options={"xtol": 1e-14}).x
    acc = np.asarray(system.f(0.0, x, p_full)).ravel()
    assert np.max(np.abs(acc)) < 1e-9  # m/s², against accelerations ~ (2π·35 Hz)² · 1 mm
    ev, vec = np.linalg.eig(np.asarray(system.dfdx(0.0, x, p_full)))
    f = {}
    for k in np.argsort(ev.imag):
        if ev.imag[k] > 0:
            f.setdefault(system.labels[int(np.argmax(np.abs(vec[:n, k])))],
                         ev.imag[k] / (2 * math.pi))
    return system.labels[:n], x[:n], f


def test_modal_table_equals_casfsi_modes_cli(out, tmp_path, independent_state):
    """The n = 0 rows are the frequencies of ``casfsi modes dacron-modal`` (compiled System,
    another process) to rounding, and those of an independent route (scipy root of the
    load ramp, numpy eigenvalues of the first-order Jacobian: same model, other solvers)."""
    f, data = _cli_modes(tmp_path)
    assert data["static"]["max_w_over_h"] == pytest.approx(out["static"]["max_w_over_h"],
                                                           rel=1e-9)
    labels, q, f_eig = independent_state
    # the static state: both Newton-converged to ~1e-10 of the load scale; assert 1e-7 h
    q_study = np.array([out["static"]["coordinates"][lab] for lab in labels])
    np.testing.assert_allclose(q_study, q, rtol=0, atol=1e-7 * H)
    rows = {r["label"]: r for r in out["table"]}
    for lab in ("w1,0", "w2,0", "w3,0"):
        assert rows[lab]["f_model_hz"] == pytest.approx(f[lab], rel=1e-9)
        # K_T φ = ω² M φ (modes) against eig of the first-order Jacobian: rounding, 1e-8
        assert rows[lab]["f_model_hz"] == pytest.approx(f_eig[lab], rel=1e-8)
    u = {x["label"]: x["f_model_hz"] for x in out["unmeasured"]}
    assert u["u1,0"] == pytest.approx(f["u1,0"], rel=1e-9)
    assert [r["label"] for r in out["table"]][:3] == ["w1,0", "w2,0", "w3,0"]


def test_pressure_sweep_point_equals_cli_with_set(out, tmp_path):
    """A sweep point (50 mmHg) against ``casfsi modes --set pressure.p_mean=...``."""
    row = [r for r in out["sensitivity"]["pressure"]["rows"] if r["value"] == 50.0][0]
    f, _ = _cli_modes(tmp_path, f"pressure.p_mean={50.0 * study.MMHG!r}")
    for lab in study.TRACKED:
        assert row["f_hz"][lab] == pytest.approx(f[lab], rel=1e-9)
    # 100 mmHg = 13332.24 Pa against the case's 13332.2 Pa (3e-6 relative, × (p/f) df/dp
    # ≈ 0.08): the sweep's 100 mmHg point is the table to 1e-6
    case_row = [r for r in out["sensitivity"]["pressure"]["rows"] if r["value"] == 100.0][0]
    assert case_row["f_hz"]["w1,0"] == pytest.approx(out["table"][0]["f_model_hz"], rel=1e-6)


def _unloaded_tube_2x2(m):
    """Closed form: the axisymmetric pair (u_m cos λx, w_m sin λx) of the perfect, unloaded,
    fluid-filled tube decouples from the other m (∫ sin λ_m x sin λ_k x = 0; added mass
    diagonal). Energies per coordinate over x ∈ [0, L], θ ∈ [0, 2π]: the factor πRL times
    K = [[h Q11 λ², −h Q12 λ/R − h³ Q11 λ³/(12R)],
         [.,  h Q22/R² + h³ Q11 λ⁴/12 + h³ Q12 λ²/(6R²)]]        (docs/physics.md §1.3, k_x = −w,xx)
    M = ρh [[1, 0], [0, 1]] + [[0, 0], [0, ρ_F I0(λR)/(λ I1(λR))]]      (§1.4, §4.1)
    Returns (f_low, f_high) in Hz and which of them is w-dominated (mass-weighted)."""
    nu_xth = NU_THX * EX / ETH
    dl = 1 - nu_xth * NU_THX
    Q11, Q22, Q12 = EX / dl, ETH / dl, NU_THX * EX / dl
    lam = m * math.pi / L
    K = math.pi * R * L * np.array([
        [H * Q11 * lam ** 2, -H * Q12 * lam / R - H ** 3 * Q11 * lam ** 3 / (12 * R)],
        [-H * Q12 * lam / R - H ** 3 * Q11 * lam ** 3 / (12 * R),
         H * Q22 / R ** 2 + H ** 3 * Q11 * lam ** 4 / 12 + H ** 3 * Q12 * lam ** 2 / (6 * R ** 2)]])
    added = RHO_F * scipy.special.i0(lam * R) / (lam * scipy.special.i1(lam * R))
    M = math.pi * R * L * np.diag([RHO * H, RHO * H + added])
    ev, vec = scipy.linalg.eigh(K, M)
    f = np.sqrt(ev) / (2 * math.pi)
    w_dominant = [abs(vec[1, k]) * math.sqrt(M[1, 1]) > abs(vec[0, k]) * math.sqrt(M[0, 0])
                  for k in range(2)]
    return f, w_dominant


def test_unloaded_perfect_tube_closed_form(out):
    """Stage 1 of the decomposition (no crimp, no pressure, no pre-load) against the closed
    2×2 form of each m: eigh of exact matrices, 1e-9."""
    st = out["decomposition"][0]
    assert st["stage"].startswith("perfect") and st["max_w_over_h"] == 0.0
    for m in (1, 2, 3):
        f, wdom = _unloaded_tube_2x2(m)
        fw = f[wdom.index(True)]
        assert st["f_hz"][f"w{m},0"] == pytest.approx(fw, rel=1e-9)
        if m == 1:
            assert st["f_hz"]["u1,0"] == pytest.approx(f[wdom.index(False)], rel=1e-9)
    # each ingredient raises the w frequencies; pressure is the one that matters (> 5 %)
    f = [s["f_hz"]["w1,0"] for s in out["decomposition"]]
    assert f[0] < f[1] < f[2] < f[3] and f[3] / f[2] > 1.05


def test_shear_modulus_enters_n2_modes_only(out):
    """physics.md §2: n = 0 modes do not depend on G (Q66 multiplies γ_xθ, zero for axisymmetric
    motion), n ≥ 1 modes do, weakly."""
    sp = out["sensitivity"]["shear_modulus"]["spread_percent"]
    for lab in study.TRACKED:
        assert sp[lab] < 1e-7
    for lab in study.N2_TRACKED:
        assert 0.5 < sp[lab] < 10.0
    rows = out["sensitivity"]["shear_modulus"]["rows"]
    g = [r["f_hz"]["w1,2,c"] for r in rows]
    assert all(a < b for a, b in zip(g, g[1:]))      # stiffer in shear, higher


def test_normalized_sensitivity_matches_sweep_slope(out):
    """(p/f) df/dp at 100 mmHg by central differences (±1 %) against the slope of the sweep
    between 90 and 110 mmHg (curvature of f(p) over ±10 %: agree to 2 %)."""
    rows = {r["value"]: r for r in out["sensitivity"]["pressure"]["rows"]}
    for lab in ("w1,0", "w2,0", "w3,0"):
        f90, f100, f110 = (rows[v]["f_hz"][lab] for v in (90.0, 100.0, 110.0))
        slope = (f110 - f90) / 20.0 * 100.0 / f100
        assert out["sensitivity"]["normalized"]["pressure"][lab] == pytest.approx(slope, rel=0.02)
    # the pre-load stiffens the axial mode most (prestress on u,x², docs/physics.md §1.6)
    pre = out["sensitivity"]["normalized"]["preload"]
    assert pre["u1,0"] > 10 * max(pre["w1,0"], pre["w2,0"], pre["w3,0"])


def test_basis_refinement_and_order(out):
    """physics.md §3.4: the first level is the case-file result; the pressurized n = 0 modes move
    < 1e-4 (relative) from 22 to 32 dof. docs/physics.md §8.4: 90–110 mmHg keep the order."""
    rows = out["sensitivity"]["basis"]
    assert [r["n_dof"] for r in rows] == [22, 32]
    assert rows[0]["f_hz"]["w1,0"] == out["table"][0]["f_model_hz"]
    for lab in ("w1,0", "w2,0", "w3,0"):
        assert abs(rows[1]["change_percent"][lab]) < 1e-2       # percent: 1e-4 relative
    assert out["sensitivity"]["pressure"]["order_unchanged_90_110"]
