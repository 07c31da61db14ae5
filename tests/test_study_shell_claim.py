"""studies/_shell_claim (issue 15, claims 1 and 2): the claim record of the shell frequency
response under all eight pressure harmonics, on the quick claim-1 basis (15 dof, driven
family) over a short Ω range, against computations made here without the claim's code path:

- ω*(1,2) of the basis from the eigenvalues of the System's own Jacobian at the static state
  (numpy), against the value the record normalizes with;
- the Floquet multipliers of a computed orbit from an independent CVODES monodromy
  (``studies.shell_pulsatile.cvodes_multipliers``) against the collocation ones in the record;
- the axisymmetric orbit has no n = 2 content (θ-rotation symmetry), and the n = 2 share of
  the CVODES eigenvectors of the n = 0 multipliers is 0.

Neither claim is confirmed at ζ = 0.12 (docs/studies/shell_pulsatile.md), so the tests check
the plumbing and the physics numbers, not a special point.
"""
import json
import math

import numpy as np
import pytest

from studies import _shell_claim as sc
from studies import shell_pulsatile as study
from studies.claims import VERDICTS

SETTINGS = sc.ClaimSettings(ratio_from=0.60, ratio_to=0.61, ntst=24, ds_max=0.004,
                            max_steps=3, branch_steps=2, start_periods=8, max_checks=1)


@pytest.fixture(scope="module")
def rec(tmp_path_factory):
    d = tmp_path_factory.mktemp("shell_claim")
    return sc.run_claim(1, quick=True, out_dir=d, settings=SETTINGS)


def test_record_schema(rec):
    assert rec["claim"] == 1 and rec["verdict"] in VERDICTS and rec["explanation"]
    assert rec["n_dof"] == 15 and rec["case"] == "shell-isotropic-quiescent"
    for row in rec["rows"]:
        assert set(row) == {"quantity", "reference", "casfsi", "casfsi_converged", "note"}
    json.dumps(rec)
    assert math.isclose(rec["omega_ref_rad_s"], 2 * math.pi * 69.899, rel_tol=1e-12)


def test_omega12_against_jacobian_eigenvalues(rec):
    """ω*(1,2) of the basis: the imaginary parts of the eigenvalues of ∂f/∂x at the static state
    (damping off), the one whose eigenvector is the n = 2 coordinate."""
    case, system = sc.build_claim(1, quick=True)
    p = study.pulsation_off(system, system.defaults)
    p[system.param_index("damping.zeta")] = 0.0
    _, x = study.static_rest(system, p)
    lam, V = np.linalg.eig(np.asarray(system.dfdx(0.0, x, p)))
    N = system.n_states // 2
    n2 = sc._n2_positions(system)
    cand = [abs(l.imag) for l, v in zip(lam, V.T) if l.imag > 1
            and np.linalg.norm(v[:N][n2]) > 0.9 * np.linalg.norm(v[:N])]
    assert math.isclose(min(cand), rec["frequency_response"]["omega12_basis"], rel_tol=1e-6)


def test_multipliers_against_cvodes(rec):
    """The largest collocation multiplier of the first orbit against CVODES."""
    from casfsi.continuation.branch import Branch
    case, system = sc.build_claim(1, quick=True)
    fr = rec["frequency_response"]
    pts = fr["period1"]["points"]
    assert len(pts) >= 2 and all(p["n2_over_h"] < 1e-10 for p in pts)   # axisymmetric
    br = Branch.load(fr["files"]["period1"], system)
    pt = br.points[0]
    mu = study.cvodes_multipliers(br.problem, pt.u, pt.lam)
    mu_c = np.asarray(pt.stability.values)
    assert abs(np.max(np.abs(mu)) - pts[0]["max_abs_multiplier"]) < 2e-3
    assert abs(np.max(np.abs(mu_c)) - np.max(np.abs(mu))) < 2e-3
    # damped: well inside the unit circle at ζ = 0.12 (the w1,0 value e^{-2πζω/Ω} is ≈ 0.3)
    assert np.max(np.abs(mu)) < 0.6


def test_critical_vector_share_is_zero_for_the_axisymmetric_mode(rec):
    """At ζ = 0.12 and Ω = 0.6 ω*(1,2) the multiplier pair nearest the unit circle is w1,0's
    (e^{-2πζω*(1,0)/Ω} ≈ 0.45 against ≈ 0.28 for w1,2): the monodromy matrix of the
    axisymmetric orbit is block diagonal (n = 0 | n = 2), so its eigenvector has no n = 2 part."""
    from casfsi.continuation.branch import Branch
    case, system = sc.build_claim(1, quick=True)
    br = Branch.load(rec["frequency_response"]["files"]["period1"], system)
    pt = br.points[0]
    d = sc.critical_mode(br.problem, pt, "TR", sc._n2_positions(system))
    mu = complex(*d["critical_cvodes"])
    w10 = rec["frequency_response"]["omegas"]["w1,0"]
    assert abs(abs(mu) - math.exp(-2 * math.pi * 0.12 * w10 / pt.lam)) < 0.05
    assert d["n2_share"] < 1e-8
    assert d["distance_to_collocation"] < 2e-3


def test_point_check_against_cvodes():
    """The fixed-Ω check used on the 51-dof basis (Newton from the constant static state, no
    simulation), on the quick basis at Ω = 0.6 ω*(1,2): its largest collocation multiplier
    against the CVODES monodromy one and against the linear decay of w1,0 over one period,
    e^{-2πζω*(1,0)/Ω} (ζ = 0.12), which it is up to the nonlinear coupling."""
    (d,) = sc.point_checks(1, [0.6], quick=True, ntst=24, cvodes=True)
    assert d["converged"] and d["n2_over_h"] < 1e-10
    assert abs(d["max_abs_multiplier"] - d["cvodes_max_abs"]) < 2e-3
    case, system = sc.build_claim(1, quick=True)
    w10 = sc.natural_frequencies(system, system.defaults)["w1,0"]
    assert abs(d["max_abs_multiplier"] - math.exp(-2 * math.pi * 0.12 * w10 / d["Omega"])) < 0.05


def test_refined_level_of_the_reference_lists_gives_the_published_frequencies():
    """The refinement machinery of the converged basis (:func:`sc.basis_convergence`): the level
    (11, 7, 7) — the 48-dof case's m-lists, driven family, without the n = 4 in-plane group —
    has the thesis's pressurized frequencies 44.02 (w1,0), 69.90 (w1,2), 101.39 (w3,2),
    124.11 Hz (w3,0) to their printed digits (the n = 4 block does not couple linearly to
    n = 0, 2 about the axisymmetric static state); the coarser level (5, 5, 5) is the quick
    basis, whose ω*(1,2) is checked against the Jacobian eigenvalues above. The moves are the
    relative differences of the two."""
    d = sc.basis_convergence(1, levels=[(5, 5, 5), (11, 7, 7)])
    lv = d["levels"]
    assert [x["n_dof"] for x in lv] == [15, 24]
    f = lv[1]["f_Hz"]
    for lab, ref in (("w1,0", 44.02), ("w1,2,c", 69.90), ("w3,2,c", 101.39), ("w3,0", 124.11)):
        assert abs(f[lab] - ref) < 0.006, (lab, f[lab])
    for lab, mv in d["moves"].items():
        assert math.isclose(mv, f[lab] / lv[0]["f_Hz"][lab] - 1, rel_tol=1e-12)
    assert d["max_move"] > 0.02          # the quick basis is several % off (w3,2: 106.8 Hz)


def test_record_on_the_converged_basis_fills_the_converged_column(rec):
    """Plumbing: the same frequency response marked as computed on the converged basis puts
    its values in casfsi_converged (casfsi left empty) and adds the frequency-convergence
    row; the JSON shape of issue 15 is kept."""
    fr = dict(rec["frequency_response"], converged=True)
    n = rec["n_dof"]
    bconv = {"levels": [{"level": [1, 1, 1], "n_dof": 3, "f_Hz": {"w1,0": 1.0}},
                        {"level": [3, 3, 3], "n_dof": n, "f_Hz": {"w1,0": 1.001}}],
             "moves": {"w1,0": 0.001}, "max_move": 0.001}
    r2 = sc._record(1, fr, False, None, bconv)
    assert set(r2) == {"claim", "verdict", "explanation", "rows", "special_points"}
    for row, row0 in zip(r2["rows"], rec["rows"]):
        assert set(row) == {"quantity", "reference", "casfsi", "casfsi_converged", "note"}
        assert row["casfsi"] is None and row["casfsi_converged"] == row0["casfsi"]
    assert "+0.10 %" in r2["rows"][-1]["note"] and r2["rows"][-1]["casfsi"] is None


def test_crossings_of_a_fixed_omega_sweep_interpolate_linearly():
    """sc.crossings on multipliers linear in the ratio: μ_neg = −0.8 − 2(r − 0.30) crosses −1
    at r = 0.40 exactly, μ_pos = 1.2 − 4(r − 0.30) crosses +1 at r = 0.35 (closed form);
    a point without a real multiplier of that sign (None) counts as |μ| = 0, and the
    multiplier tracked is the real one of that sign of largest modulus (sc._real_largest)."""
    rows = [{"ratio": r, "mu_neg": -0.8 - 2 * (r - 0.30), "mu_pos": 1.2 - 4 * (r - 0.30)}
            for r in (0.30, 0.33, 0.36, 0.42)]
    got = {c["kind"]: c for c in sc.crossings(rows)}
    assert set(got) == {"PD", "BP"}
    rows.append({"ratio": 0.45, "mu_neg": None, "mu_pos": None})     # PD back below 1
    assert [c["kind"] for c in sc.crossings(rows)] == ["BP", "PD", "PD"]
    assert math.isclose(got["PD"]["ratio"], 0.40, abs_tol=1e-12)
    assert got["PD"]["between"] == [0.36, 0.42]
    assert math.isclose(got["BP"]["ratio"], 0.35, abs_tol=1e-12)
    assert sc._real_largest(np.array([0.5, 3e-9, 0.2 + 0.5j]), -1.0) is None
    assert sc._real_largest(np.array([-0.5, -2.7, -1e-4, 0.9]), -1.0) == -2.7


def test_crossings_see_a_second_real_multiplier():
    """Two negative real multipliers among the stored leading ones: the first beyond −1 all
    along, the second −0.76 → −1.34 between 0.605 and 0.610 (linear: −1 at 0.605 + 0.005 ·
    0.24/0.58); a positive real 0.77 → 0.66 does not cross."""
    rows = [{"ratio": 0.605, "mu_neg": -16.2, "mu_pos": 0.77,
             "collocation_leading": [[-16.2, 0], [-0.76, 0], [0.77, 0], [0.2, 0.1]]},
            {"ratio": 0.610, "mu_neg": -22.9, "mu_pos": 0.66,
             "collocation_leading": [[-22.9, 0], [-1.34, 0], [0.66, 0], [0.2, 0.1]]}]
    (c,) = sc.crossings(rows)
    assert c["kind"] == "PD" and math.isclose(c["ratio"], 0.605 + 0.005 * 0.24 / 0.58,
                                              rel_tol=1e-12)
