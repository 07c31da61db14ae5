"""studies/convergence: results vs basis size, against closed forms and second routes.

One quick run is shared by the module. The plate frequencies and divergence speeds are checked
against closed forms written here (physics.md §4.2: g_mn, β_pr, the galerkin projection), the shell
levels against the decoupling of n = 2 from other n at an axisymmetric static state and the
physics.md §3.4 claims, the fold against the shape of its own branch and a CVODES integration of the
full System on both sides of it.
"""
import json
import math
from pathlib import Path

import numpy as np
import pytest
import scipy.linalg

import casfsi
from studies import convergence as study

# case plate-pulsatile, written here independently of the case reader
A, B, H, E, NU, RHO = 1.0, 1.0, 0.002, 206e9, 0.3, 7850.0
RHO_F, HC = 1000.0, 0.5
D = E * H ** 3 / (12 * (1 - NU ** 2))


@pytest.fixture(scope="module")
def out(tmp_path_factory):
    d = tmp_path_factory.mktemp("convergence")
    summary = study.run(quick=True, out_dir=d)
    summary["_dir"] = d
    return summary


def g(m, n):
    mu = math.pi * math.hypot(m / A, n / B)
    return 1.0 / (math.tanh(mu * HC) * mu)


def beta(p, r):
    return r * (1 - (-1) ** (p + r)) / (math.pi * (r * r - p * p)) if p != r else 0.0


def test_summary_schema_and_files(out):
    for key in ("case", "parameters", "n_states", "timing", "special_points", "branch"):
        assert key in out
    assert set(out["timing"]) >= {"build_s", "wall_s", "cpu_s", "steps", "cpu_per_step_s"}
    json.dumps({k: v for k, v in out.items() if k != "_dir"})
    assert all(Path(f).exists() for f in out["files"])
    assert {Path(f).name for f in out["files"]} >= {
        "plate_divergence.png", "shell_frequencies.png", "fold_vs_basis.png",
        "plate_divergence.json", "shell_frequencies.json", "folds.json", "fold_29.npz"}
    assert [sp["kind"] for sp in out["special_points"]] == ["LP", "LP"]


def test_plate_frequencies_exact_at_every_truncation(out):
    """Quiescent w modes are uncoupled (diagonal M, K): every basis gives the closed form."""
    for row in out["plate_frequencies"]["rows"]:
        assert row["max_rel_error_closed_form"] < 1e-12
        w_vac = math.pi ** 2 * 2 * math.sqrt(D / (RHO * H))
        w11 = w_vac / math.sqrt(1 + RHO_F * g(1, 1) / (RHO * H))
        assert row["f_hz"]["w1,1"] == pytest.approx(w11 / (2 * math.pi), rel=1e-12)


def _galerkin_pencil_U(M):
    """Closed form: K0 = (ab/4) D diag(μ_p1⁴), V_F = −½ρ_f U² (ab/4) Σ_r g_r1 (2 Σ_p α_p β_pr
    w_p)² (docs/physics.md §4.2, M_Φ = M): U_div² = the smallest eigenvalue of (K0, K1)."""
    mu4 = np.array([(math.pi * math.hypot(p / A, 1 / B)) ** 4 for p in range(1, M + 1)])
    K0 = A * B / 4 * D * np.diag(mu4)
    K1 = np.zeros((M, M))
    for r in range(1, M + 1):
        b = np.array([2 * (p * math.pi / A) * beta(p, r) for p in range(1, M + 1)])
        K1 += RHO_F * A * B / 4 * g(r, 1) * np.outer(b, b)
    if not np.any(K1):
        return None
    lam = scipy.linalg.eigh(K1, K0, eigvals_only=True)     # 1/U²
    return 1.0 / math.sqrt(lam.max())


def test_divergence_speeds_against_closed_forms(out):
    """galerkin: the pencil of the closed-form matrices, M by M (no divergence for M = 1);
    exact: the single-mode root of w1,1 for every M, U² = D μ11⁴/(ρ_f g11 α1²)."""
    dv = out["plate_divergence"]
    for row in dv["galerkin"]["rows"]:
        ref = _galerkin_pencil_U(row["M"])
        if ref is None:
            assert row["U_div"] is None and row["M"] == 1
        else:
            # eigenvalues of exact matrices (two routes): rounding, 1e-9
            assert row["U_div"] == pytest.approx(ref, rel=1e-9)
    U_ex = math.sqrt(D * (2 * math.pi ** 2) ** 2 / (RHO_F * g(1, 1) * math.pi ** 2))
    for row in dv["exact"]["rows"]:
        assert row["U_div"] == pytest.approx(U_ex, rel=1e-9)
    gal = [r["U_div"] for r in dv["galerkin"]["rows"] if r["U_div"] is not None]
    assert all(a > b for a, b in zip(gal, gal[1:]))          # decreasing with M
    # ... to a limit well above the exact speed (docs/physics.md §4.2: does not converge to exact)
    lim = dv["galerkin"]["richardson"]["limit"]
    assert lim < gal[-1] and lim / U_ex > 1.3
    assert dv["case_M3_over_exact"] == pytest.approx(_galerkin_pencil_U(3) / U_ex, rel=1e-9)


def test_shell_levels_first_is_case_and_n2_decouples(out):
    """physics.md §3.4: the first level is the case's m-lists (24 dof of the n = 0 + n = 2 part);
    adding an n = 4 group leaves the n = 2 frequencies unchanged (at the axisymmetric static
    state the quadratic form couples n = 2 only with n = 2: ∫ cos 2θ cos 4θ dθ = 0)."""
    from casfsi.analysis.convergence import frequencies_by_label
    from casfsi.model.lagrange import system_from_case
    from casfsi.analysis.modes import run_modes
    res = out["shell_frequencies"]["cases"]["shell-isotropic-quiescent"]
    assert [lv["n_coordinates"] for lv in res["levels"]] == [24, 43]
    sub = study.n2_part(casfsi.load_case("shell-isotropic-quiescent"))
    raw = sub.raw["basis"]
    grp = {"m": [1], "n": [4], "family": "c"}
    plus = sub.with_overrides({f"basis.{f}": list(raw[f]) + [dict(grp)] for f in ("u", "v", "w")})
    om = frequencies_by_label(run_modes(system_from_case(plus, compile=False), None, None,
                                        None)["modes"])
    for lab in ("w1,2,c", "w3,2,c", "w1,0"):
        # static Newton to 1e-10 relative, eigh: 1e-8
        assert res["table"][lab][0] == pytest.approx(om[lab], rel=1e-8)


def test_shell_truncation_claims_of_spec_3_4(out):
    """n = 2 frequencies move with the truncation much more than the pressurized n = 0 ones;
    k_r = 10² N/rad is practically clamped (10⁴ changes the case level by < 0.1 % for w1,2,c)."""
    res = out["shell_frequencies"]["cases"]["shell-isotropic-quiescent"]
    ch = {lab: abs(v["to_finest"][0]) for lab, v in res["relative_change"].items()}
    assert ch["w1,0"] < 3e-3 and ch["w3,2,c"] > 2e-2 and ch["w5,2,c"] > 5e-2
    big = out["shell_frequencies"]["kr"][0]
    assert big["k_rot"] == 1e4
    for lab in ("w1,2,c", "w3,2,c"):
        a, b = res["table"][lab][0], big["table"][lab][0]
        assert b > a                                          # stiffer end, higher
        assert (b - a) / a < (1e-3 if lab == "w1,2,c" else 3e-3)


def test_fold_is_the_turning_point_of_its_branch(out):
    """The LP is the largest Ω of the branch followed upward from 0.7 ω11 (stopped there) and
    its largest amplitude: the upper fold of a hardening resonance; the 13- and 29-dof folds
    agree to 2 % and the richer in-plane set folds earlier (softer stretching)."""
    rows = {r["set"]: r for r in out["folds"]["rows"]}
    for r in rows.values():
        br = casfsi.continuation.Branch.load(out["_dir"] / f"fold_{r['set']}.npz")
        om = np.array([p.lam for p in br.points]) / r["omega11"]
        assert r["fold"]["Omega_over_omega11"] == pytest.approx(om.max(), rel=1e-9)
        assert r["fold"]["Omega_over_omega11"] > 1.2 and 0.5 < r["fold"]["w11_over_h"] < 2
    f13, f29 = (rows[k]["fold"]["Omega_over_omega11"] for k in ("13", "29"))
    assert f29 < f13 and abs(f13 / f29 - 1) < 0.02


@pytest.mark.slow
def test_fold_against_time_integration(out):
    """CVODES on the full 13-dof System (u, v dynamic) from the continued upper-branch orbit:
    below the fold it stays there (same amplitude), above the fold it jumps down."""
    from casfsi.continuation import PeriodicProblem  # noqa: F401  (Branch needs it loaded)
    from casfsi.dynamics import IntegratorSettings, simulate
    r = [r for r in out["folds"]["rows"] if r["set"] == "13"][0]
    case = study.fold_case("13")
    full = casfsi.System.from_case(case)
    red = casfsi.System.from_case(case, inplane="quasi-static")
    br = casfsi.continuation.Branch.load(out["_dir"] / "fold_13.npz")
    h = case.structure.h
    i = full.state_index("w1,1")
    pts = br.points
    k = min(range(len(pts)), key=lambda j: abs(pts[j].lam - 0.97 * r["fold"]["Omega"]))
    Om, a_cont = pts[k].lam, pts[k].record["amplitude"]["w1,1"]
    # start: the orbit's w state at t = 0 lifted to the full state (in-plane at y*(w))
    x_red = np.asarray(pts[k].u[:red.n_states])
    p_red = red.params({"flow.Omega": Om, "pressure.a_p[1]": 10.0, "flow.U": 0.0})
    x0 = red.inplane.lift(0.0, x_red, p_red)
    ist = IntegratorSettings(rtol=1e-8, atol=1e-12, max_order=2)
    for factor, stays in ((1.0, True), (1.03 * r["fold"]["Omega"] / Om, False)):
        p = full.params({"flow.Omega": Om * factor, "pressure.a_p[1]": 10.0, "flow.U": 0.0})
        # ζ = 0.05: transients decay as exp(−ζω11 t), e-folding in ≈ 3 periods; 60 periods
        tr = simulate(full, x0, p, periods=60, samples_per_period=64, settings=ist)
        w = tr.x[-64:, i]
        amp = float(np.max(np.abs(w)))
        if stays:
            # 60 periods from the orbit itself: settles to the integration tolerance; the
            # max sampled at 64 points per period: (π/64)²/2 ≈ 1.2e-3 relative
            assert amp == pytest.approx(a_cont, rel=3e-3)
        else:
            assert amp < 0.7 * a_cont


def test_frequencies_by_label_prefers_the_mode_the_label_dominates():
    """A u-dominated mode labelled w by the w preference of physics.md §8.3 (w share ≥ 10 % of the
    largest weight) does not take the label from the true w mode above it."""
    from casfsi.analysis.convergence import frequencies_by_label
    modes = [{"omega": 1.0, "dominant": "w1,0", "participation": {"w1,0": 0.99}},
             {"omega": 2.0, "dominant": "w1,2,c", "participation": {"u1,2,c": 0.89,
                                                                     "w1,2,c": 0.05}},
             {"omega": 3.0, "dominant": "w1,2,c", "participation": {"w1,2,c": 0.93}}]
    assert frequencies_by_label(modes) == {"w1,0": 1.0, "w1,2,c": 3.0}
    assert list(frequencies_by_label(modes)) == ["w1,0", "w1,2,c"]
