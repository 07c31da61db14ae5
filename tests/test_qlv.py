"""QLV of woven Dacron (physics §11): relaxation, dynamic moduli, elastic law, histories, damping.

Checks against closed forms written here (E1 integrals, the explicit stresses of physics §11.2 and free
strains), a numerical Fourier transform of G (scipy quad, QAWO), an independent scipy quad of
the first (un-integrated) form of the hereditary law, and the damping of a built System.
"""
import copy
import math

import numpy as np
import pytest
import scipy.integrate as si
from scipy.special import exp1

from casfsi.case import Case, CaseError, load_case
from casfsi.viscoelastic.hyperelastic import TABLE_6_2, ExponentialLaw
from casfsi.viscoelastic.histories import (RampHold, elastic_path, hereditary_stress,
                                           uniaxial_stress_history)
from casfsi.viscoelastic.relaxation import ReducedRelaxation

PUB = {"theta": (0.005, 300.0, 0.0437), "x": (0.007, 400.0, 0.0301)}      # Table 6.3
RAMP = {"theta": (0.01869, 1.841), "x": (0.06187, 5.688)}                   # γ 1/s, t0 s
C, C1, C12, C4 = 0.1641e6, 799.2, -54.15, 25.21                            # Table 6.2


def rel(direction):
    tau1, tau2, a = PUB[direction]
    return ReducedRelaxation(a=a, tau1=tau1, tau2=tau2)


# ---------------------------------------------------------------- relaxation function
@pytest.mark.parametrize("d", ["theta", "x"])
def test_G_limits_monotone_and_derivative(d):
    tau1, tau2, a = PUB[d]
    G = rel(d)
    assert G.G(0.0) == 1.0
    t = np.geomspace(1e-6, 1e5, 400)
    g = G.G(t)
    assert np.all(np.diff(g) <= 0) and g[0] == pytest.approx(1.0, abs=1e-4)
    assert np.all(np.diff(g[t < 5e3]) < 0)           # strictly, until G − G∞ ~ roundoff
    G_inf = 1.0 / (1.0 + a * math.log(tau2 / tau1))
    assert G.G_inf == pytest.approx(G_inf, rel=1e-15)
    assert G.G(1e5) == pytest.approx(G_inf, rel=1e-12)           # E1(250) ~ 1e-111
    # dG/dt against a central difference of G
    tt = np.array([1e-4, 0.01, 1.0, 100.0])
    h = 1e-6 * tt
    fd = (G.G(tt + h) - G.G(tt - h)) / (2 * h)
    assert np.allclose(G.dG(tt), fd, rtol=1e-6)
    assert G.dG(0.0) == pytest.approx(a * (1 / tau2 - 1 / tau1) / (1 + a * math.log(tau2 / tau1)))


@pytest.mark.parametrize("d", ["theta", "x"])
def test_dynamic_moduli_against_numerical_fourier_transform(d):
    # G* = G(∞) + iω ∫₀^∞ (G − G(∞)) e^{−iωt} dt:
    # G' = G∞ + ω ∫ (G − G∞) sin ωt dt, G'' = ω ∫ (G − G∞) cos ωt dt  (docs/physics.md §11.6 checks)
    tau1, tau2, a = PUB[d]
    G = rel(d)
    N = 1 + a * math.log(tau2 / tau1)

    def excess(t):      # G − G∞ = a [E1(t/τ2) − E1(t/τ1)] / N, written here
        return a * ((exp1(t / tau2) - exp1(t / tau1)) if t > 0 else math.log(tau2 / tau1)) / N

    edges = np.concatenate([[0.0], np.geomspace(tau1 / 100, 60 * tau2, 120)])
    for w in (0.5, 10.0, 100.0):
        Is = sum(si.quad(excess, lo, hi, weight="sin", wvar=w, epsabs=1e-14, epsrel=1e-12,
                         limit=200)[0] for lo, hi in zip(edges[:-1], edges[1:]))
        Ic = sum(si.quad(excess, lo, hi, weight="cos", wvar=w, epsabs=1e-14, epsrel=1e-12,
                         limit=200)[0] for lo, hi in zip(edges[:-1], edges[1:]))
        Gp, Gpp = 1 / N + w * Is, w * Ic
        assert G.storage(w) == pytest.approx(Gp, abs=1e-7)
        assert G.loss(w) == pytest.approx(Gpp, abs=1e-7)
        assert G.tan_delta(w) == pytest.approx(Gpp / Gp, abs=1e-6)
    assert G.storage(0.0) == pytest.approx(1 / N) and G.storage(1e9) == pytest.approx(1, abs=1e-6)


def test_relaxation_rejects_bad_parameters():
    with pytest.raises(ValueError, match="tau1, tau2"):
        ReducedRelaxation(a=0.1, tau1=2.0, tau2=1.0)
    with pytest.raises(ValueError, match="a: must be >= 0"):
        ReducedRelaxation(a=-0.1, tau1=1.0, tau2=2.0)
    with pytest.raises(ValueError, match="omega"):
        rel("x").tan_delta(-1.0)


# ---------------------------------------------------------------- elastic law
LAW = ExponentialLaw.from_mapping(TABLE_6_2)


def spec_stresses(ex, et):
    Q = C1 * et ** 2 + C12 * ex * et + C4 * ex ** 3
    return C * (C12 * et + 3 * C4 * ex ** 2) * np.exp(Q), C * (2 * C1 * et + C12 * ex) * np.exp(Q)


def test_stresses_by_AD_match_the_printed_equations():
    ex, et = np.array([0.0, 0.1, 0.3, -0.02]), np.array([0.0, 0.02, -0.01, 0.03])
    sx, st = LAW.stresses(ex, et)
    rx, rt = spec_stresses(ex, et)
    assert np.allclose(sx, rx, rtol=1e-13, atol=1e-9) and np.allclose(st, rt, rtol=1e-13)
    # the general law: all seven monomials, against a central difference of W
    full = ExponentialLaw(1e5, {"2,0": 3.0, "0,2": 50.0, "1,1": -4.0, "3,0": 7.0, "0,3": 20.0,
                                "2,1": -6.0, "1,2": 9.0})
    e = (0.07, 0.05)
    h = 1e-6
    fx = (full.energy(e[0] + h, e[1]) - full.energy(e[0] - h, e[1])) / (2 * h)
    ft = (full.energy(e[0], e[1] + h) - full.energy(e[0], e[1] - h)) / (2 * h)
    assert np.allclose(full.stresses(*e), (fx, ft), rtol=1e-8)
    with pytest.raises(ValueError, match="not one of the seven"):
        ExponentialLaw(1e5, {"4,0": 1.0})


def test_free_direction_strains_match_closed_forms():
    s = np.linspace(0.0, 0.35, 15)
    ax = LAW.uniaxial("x", s)
    assert np.allclose(ax["free"], -C12 * s / (2 * C1), rtol=1e-10, atol=1e-14)
    assert np.max(np.abs(ax["free_stress"])) < 1e-6
    st = np.linspace(0.0, 0.035, 15)
    ci = LAW.uniaxial("theta", st)
    assert np.allclose(ci["free"], np.sqrt(-C12 * st / (3 * C4)), rtol=1e-9, atol=1e-12)
    assert np.allclose(ci["stress"], spec_stresses(ci["free"], st)[1], rtol=1e-9)
    # the total tangent along the axial path against a difference of the path stress
    h = 1e-7
    e = np.array([0.1, 0.3])
    fd = (LAW.uniaxial("x", e + h)["stress"] - LAW.uniaxial("x", e - h)["stress"]) / (2 * h)
    assert np.allclose(LAW.uniaxial("x", e)["tangent"], fd, rtol=1e-6)


def test_convexity_report_of_the_reference_law():
    # Q has no ε_xx² term and c12 ≠ 0: the quadratic part is indefinite, W is not convex at 0
    rep = LAW.convexity([0.0, 0.3], [0.0, 0.01])
    assert rep["quadratic_part"]["4 c20 c02 - c11^2 >= 0"] is False
    assert all(rep["sign_conditions"].values())
    # Hessian at 0: C [[0, c12], [c12, 2 c1]] → min eigenvalue C (c1 − √(c1² + c12²))
    lam0 = C * (C1 - math.sqrt(C1 ** 2 + C12 ** 2))
    assert LAW.convexity([0.0], [0.0])["min_eigenvalue"] == pytest.approx(lam0, rel=1e-10)
    assert rep["convex_fraction"] == 0.5


# ---------------------------------------------------------------- histories
def linear_ramp_closed_form(G, E, gamma, t0, t):
    # σ = E γ ∫_{t−min(t,t0)}^{t} G(s) ds,  ∫₀^s E1(u/τ) du = s E1(s/τ) + τ(1 − e^{−s/τ})
    def I(s, tau):
        return s * exp1(s / tau) + tau * (1 - math.exp(-s / tau)) if s > 0 else 0.0

    def F(s):
        return s + G.a * (I(s, G.tau2) - I(s, G.tau1))
    return E * gamma * (F(t) - F(t - min(t, t0))) / G.norm


@pytest.mark.parametrize("d", ["theta", "x"])
def test_linear_ramp_and_hold_closed_form(d):
    G, (gamma, t0) = rel(d), RAMP[d]
    t = np.array([0.3 * t0, t0, t0 + 1e-4, t0 + 0.01, t0 + 1.0, 100.0, 2000.0])
    num = hereditary_stress(t, RampHold(gamma, t0), lambda e: 2e6 * np.asarray(e), G)
    ref = [linear_ramp_closed_form(G, 2e6, gamma, t0, ti) for ti in t]
    assert np.allclose(num, ref, rtol=1e-10)


def test_nonlinear_ramp_against_quadrature_of_the_first_form():
    # axial test: σ = γ ∫₀^{min(t,t0)} G(t − τ) σ̃'(γτ) dτ, σ̃' from the closed forms of physics §11.5
    G, (gamma, t0) = rel("x"), RAMP["x"]
    k = -C12 / (2 * C1)                       # ε_θθ = k ε_xx on the axial path

    def dsig(e):                               # d/dε of C (c12 k ε + 3 c4 ε²) e^{Q(ε)}
        Q = (C1 * k ** 2 + C12 * k) * e ** 2 + C4 * e ** 3
        dQ = 2 * (C1 * k ** 2 + C12 * k) * e + 3 * C4 * e ** 2
        return C * ((C12 * k + 6 * C4 * e) + (C12 * k * e + 3 * C4 * e ** 2) * dQ) * math.exp(Q)

    t = np.array([0.5 * t0, t0, t0 + 0.003, t0 + 0.05, 50.0, 800.0])
    num = uniaxial_stress_history(LAW, "x", G, RampHold(gamma, t0), t)
    for ti, si_ in zip(t, num):
        up = min(ti, t0)
        pts = [p for p in (up - 1e-3, up - 1e-2, up - 0.1, up - 1.0) if p > 0]
        ref = gamma * si.quad(lambda tau: G.G(ti - tau) * dsig(gamma * tau), 0.0, up,
                              points=pts, limit=400, epsabs=0, epsrel=1e-11)[0]
        assert si_ == pytest.approx(ref, rel=2e-8)


def test_constant_G_and_step_strain():
    law_path = elastic_path(LAW, "theta", 0.04)
    h = RampHold(0.01869, 1.841)
    t = np.array([0.5, 1.841, 10.0])
    const = ReducedRelaxation(a=0.0, tau1=0.005, tau2=300.0)         # G ≡ 1
    assert np.allclose(hereditary_stress(t, h, law_path, const), law_path(h.strain(t)),
                       rtol=1e-14)
    # a very fast ramp (t0 = 1e-6 s) is a step: σ(t) ≈ σ̃(ε0) G(t − t0/2) for t ≫ t0
    G, eps0 = rel("theta"), 0.03
    step = RampHold(eps0 / 1e-6, 1e-6)
    tt = np.array([0.01, 1.0, 100.0])
    got = hereditary_stress(tt, step, law_path, G)
    assert np.allclose(got, law_path(eps0) * G.G(tt - 0.5e-6), rtol=1e-6)   # O(t0 |dG/dt|)


def test_free_strain_newton_matches_the_elastic_path_spline():
    e = np.array([1e-6, 0.003, 0.02, 0.0399])
    spline = elastic_path(LAW, "theta", 0.04)
    assert np.allclose(spline(e), LAW.uniaxial("theta", e)["stress"], rtol=1e-7)


# ---------------------------------------------------------------- case section and damping
QLV_SECTION = {"C": 0.1641e6, "c": {"0,2": 799.2, "1,1": -54.15, "3,0": 25.21},
               "theta": {"tau1": 0.005, "tau2": 300.0, "a": 0.0437, "t0": 1.841,
                         "rate": 0.01869},
               "x": {"tau1": 0.007, "tau2": 400.0, "a": 0.0301}}


def small_dacron(section=QLV_SECTION, **damping):
    raw = copy.deepcopy(load_case("dacron-modal").raw)
    raw["basis"] = {"w": [{"m": [1, 2, 3], "n": [0]}], "u": [{"m": [1, 2], "n": [0]}]}
    raw.pop("imperfection", None)
    raw["damping"] = {"zeta": "qlv", **damping}
    raw["qlv"] = copy.deepcopy(section)
    return Case.from_dict(raw)


@pytest.mark.parametrize("path, value, match", [
    (("theta", "tau2"), 0.001, r"^qlv\.theta\.tau2: must be > tau1"),
    (("x", "a"), -1.0, r"^qlv\.x\.a: must be >= 0"),
    (("x", "tau1"), "fast", r"^qlv\.x\.tau1: must be a finite number"),
    (("theta", "speed"), 1.0, r"^qlv\.theta\.speed: unknown key"),
    (("c", "4,0"), 1.0, r"^qlv\.c\.4,0: monomial '4,0' is not one of the seven"),
    (("C",), -5.0, r"^qlv\.C: must be > 0"),
    (("theta", "rate"), 0.0, r"^qlv\.theta\.rate: must be > 0"),
])
def test_qlv_section_errors_name_the_key(path, value, match):
    sec = copy.deepcopy(QLV_SECTION)
    node = sec
    for k in path[:-1]:
        node = node[k]
    node[path[-1]] = value
    with pytest.raises(CaseError, match=match):
        small_dacron(sec)


def test_qlv_damping_needs_both_directions():
    sec = {k: v for k, v in QLV_SECTION.items() if k != "x"}
    with pytest.raises(CaseError, match=r"^qlv\.x: missing"):
        small_dacron(sec)


@pytest.mark.parametrize("omega_ref", ["diagonal", "eigen"])
def test_qlv_modal_damping_of_a_built_system(omega_ref):
    from casfsi.system import System
    case = small_dacron(omega_ref=omega_ref)
    s = System.from_case(case, compile=False)
    eq = s.equations
    M, K = np.asarray(eq.M), np.asarray(eq.K0)
    if omega_ref == "diagonal":          # ω_j = √(K_jj/M_jj) from the System's own matrices
        omega = np.sqrt(np.diag(K) / np.diag(M))
        assert np.allclose(eq.omegas, omega, rtol=1e-12)
    omega = np.asarray(eq.omegas)
    n = len(omega)
    J = np.asarray(s.dfdx(0.0, np.zeros(2 * n), s.defaults))
    Mi = np.linalg.inv(M)
    # damping block of ∂q̈/∂q̇ at rest without flow: −diag(2 ζ_j ω_j)
    zeta = -np.diag(J[n:, n:]) / (2 * omega)
    labels = s.meta["basis"]
    for j, lab in enumerate(labels):
        tau1, tau2, a = PUB["x" if lab.startswith("u") else "theta"]
        w = omega[j]
        tan_d = a * (math.atan(w * tau2) - math.atan(w * tau1)) / (
            1 + 0.5 * a * math.log((1 + (w * tau2) ** 2) / (1 + (w * tau1) ** 2)))
        assert zeta[j] == pytest.approx(0.5 * tan_d, rel=1e-10), lab
        assert s.meta["qlv_zeta"][lab] == pytest.approx(0.5 * tan_d, rel=1e-12)
    assert np.allclose(J[n:, n:] - np.diag(np.diag(J[n:, n:])), 0.0) and Mi.shape == (n, n)
    assert not any(k.startswith("damping") for k in s.param_names)


# ---------------------------------------------------------------- fitting (docs/physics.md §11.5)
from casfsi.viscoelastic import fit as F                     # noqa: E402
from casfsi.viscoelastic.hyperelastic import TABLE_6_1      # noqa: E402

START_LAW = ExponentialLaw(0.1e6, {"0,2": 400.0, "1,1": -20.0, "3,0": 8.0})
K_TRUE = 1.082


@pytest.fixture(scope="module")
def two_step():
    """Synthetic data from Tables 6.1 (extension) and 6.1 × 1.082, 6.3 (ramp-and-hold), 1 % noise."""
    law = ExponentialLaw.from_mapping(TABLE_6_1)
    rng = np.random.default_rng(1)
    ext = [F.synthetic_extension(law, d, F.PUBLISHED_RAMPS[d].max_strain(1e9), rng=rng)
           for d in ("x", "theta")]
    tests = {d: (F.synthetic_relaxation(law.scaled(K_TRUE), d, rel(d), F.PUBLISHED_RAMPS[d],
                                        rng=rng), F.PUBLISHED_RAMPS[d]) for d in ("x", "theta")}
    start = {d: ReducedRelaxation(0.02, 0.05, 100.0) for d in ("x", "theta")}
    out = F.two_step_fit(ext, tests, START_LAW, start)
    out["peaks"] = {d: float(np.max(tests[d][0].stress)) for d in tests}
    return out


def test_two_step_fit_recovers_the_published_parameters(two_step):
    s1 = two_step["step1"]
    for name, true in (("C", C), ("0,2", 630.0), ("1,1", -45.0), ("3,0", 15.0)):
        lo, hi = s1.ci95[s1.names.index(name)]
        assert lo <= true <= hi and s1.identifiable[name], name
    k, rels, res = two_step["common"]
    truth = {"k": K_TRUE}
    for d in ("x", "theta"):
        truth.update({f"{d}.tau1": PUB[d][0], f"{d}.tau2": PUB[d][1], f"{d}.a": PUB[d][2]})
    for name, true in truth.items():
        lo, hi = res.ci95[res.names.index(name)]
        assert lo <= true <= hi, (name, lo, true, hi)
    assert two_step["k_agree"]
    # τ1 (5–7 ms) only acts in the first milliseconds of the ramp: reported, not hidden
    assert not res.identifiable["x.tau1"] and not res.identifiable["theta.tau1"]
    assert any("x.tau1: not identifiable" in n for n in res.notes)
    assert all(res.identifiable[n] for n in ("k", "x.a", "theta.a", "x.tau2", "theta.tau2"))
    # residuals at the noise level, 1 % of each test's peak stress (120 samples: ± 15 %)
    for d in ("x", "theta"):
        assert 0.008 < res.rms_by_direction[d] / two_step["peaks"][d] < 0.012


def test_joint_intervals_include_the_step1_uncertainty(two_step):
    joint, common = two_step["joint"], two_step["common"][2]
    assert joint.names[:5] == ["C", "0,2", "1,1", "3,0", "k"]
    for name in common.names:       # same estimates as the two-step fit
        assert joint.value(name) == pytest.approx(common.value(name), rel=1e-12)
    # holding the elastic law fixed understates the uncertainty of k
    i, j = joint.names.index("k"), common.names.index("k")
    assert joint.stderr[i] > 1.2 * common.stderr[j]
    truth = {"C": C, "0,2": 630.0, "1,1": -45.0, "3,0": 15.0, "k": K_TRUE}
    for name, true in truth.items():
        lo, hi = joint.ci95[joint.names.index(name)]
        assert lo <= true <= hi, name


def test_axial_data_alone_do_not_separate_c1_and_c12():
    # on the axial path ε_θθ = −c12 ε_xx/(2c1): σ̃_xx depends on c1, c12 only through c12²/c1
    law = ExponentialLaw.from_mapping(TABLE_6_1)
    data = [F.synthetic_extension(law, "x", 0.35, rng=3)]
    fitted, res = F.fit_hyperelastic(data, START_LAW)
    assert not res.identifiable["0,2"] and not res.identifiable["1,1"]
    assert math.isinf(res.stderr[res.names.index("0,2")])
    assert res.identifiable["3,0"] and any("do not constrain" in n for n in res.notes)
    c = fitted.c
    assert c["1,1"] ** 2 / c["0,2"] == pytest.approx(45.0 ** 2 / 630.0, rel=0.05)


def test_csv_round_trip_and_errors(tmp_path):
    d = F.synthetic_extension(ExponentialLaw.from_mapping(TABLE_6_1), "theta", 0.03, rng=0)
    back = F.UniaxialData.from_csv(d.to_csv(tmp_path / "t.csv"), "theta")
    assert np.allclose(back.stress, d.stress, rtol=1e-15) and np.allclose(back.time, d.time)
    bad = tmp_path / "bad.csv"
    bad.write_text("time,strain,stress\n0,0,0\n1,0.1,oops\n")
    with pytest.raises(ValueError, match=r"bad\.csv:3: expected 3 numbers"):
        F.UniaxialData.from_csv(bad, "theta")
    with pytest.raises(ValueError, match="direction"):
        F.UniaxialData.from_csv(tmp_path / "t.csv", "z")


# ---------------------------------------------------------------- CLI
def _tan_delta_closed(a, tau1, tau2, w):
    return a * (math.atan(w * tau2) - math.atan(w * tau1)) / (
        1 + 0.5 * a * math.log((1 + (w * tau2) ** 2) / (1 + (w * tau1) ** 2)))


def test_cli_tan_delta_json(tmp_path):
    import json
    from casfsi.cli import main
    path = tmp_path / "td.json"
    assert main(["qlv", "tan-delta", "--a", "0.0437", "--tau1", "0.005", "--tau2", "300",
                 "--omega", "10", "6.28", "--json", str(path), "--plot",
                 str(tmp_path / "td.png")]) == 0
    out = json.loads(path.read_text())
    assert set(out) == {"omega", "tan_delta", "storage", "G_inf"}
    assert out["omega"] == [10.0, 6.28]
    for w, td, st in zip(out["omega"], out["tan_delta"], out["storage"]):
        assert td == pytest.approx(_tan_delta_closed(0.0437, 0.005, 300.0, w), rel=1e-12)
        N = 1 + 0.0437 * math.log(300 / 0.005)
        assert st == pytest.approx((1 + 0.5 * 0.0437 * math.log(
            (1 + (w * 300) ** 2) / (1 + (w * 0.005) ** 2))) / N, rel=1e-12)
    assert out["G_inf"] == pytest.approx(1 / N, rel=1e-14)
    assert (tmp_path / "td.png").stat().st_size > 10_000


def test_cli_relax_and_bad_input(tmp_path, capsys):
    import json
    from casfsi.cli import main
    path = tmp_path / "r.json"
    assert main(["qlv", "relax", "--published", "x", "--t", "0", "400", "--json",
                 str(path)]) == 0
    out = json.loads(path.read_text())
    tau1, tau2, a = PUB["x"]
    N = 1 + a * math.log(tau2 / tau1)
    assert out["G"][0] == 1.0
    assert out["G"][1] == pytest.approx((1 + a * (exp1(1.0) - exp1(400 / tau1))) / N, rel=1e-13)
    assert main(["qlv", "tan-delta", "--a", "0.1", "--tau1", "3", "--tau2", "1",
                 "--omega", "1"]) == 2
    assert "tau1 < tau2" in capsys.readouterr().err
    assert main(["qlv", "fit"]) == 2


@pytest.mark.slow
def test_cli_fit_synthetic(tmp_path):
    import json
    from casfsi.cli import main
    js = tmp_path / "fit.json"
    assert main(["qlv", "fit", "--synthetic", str(tmp_path / "data"), "--json", str(js),
                 "--plot", str(tmp_path / "fit.png")]) == 0
    out = json.loads(js.read_text())
    k = out["common_k"]["parameters"]["k"]
    assert k["ci95"][0] <= 1.082 <= k["ci95"][1]
    kj = out["joint"]["parameters"]["k"]
    assert kj["value"] == pytest.approx(k["value"], rel=1e-12) and kj["stderr"] > k["stderr"]
    assert (tmp_path / "fit_relaxation.png").exists() and (tmp_path / "data" / "relaxation_x.csv").exists()


def test_free_strain_of_the_general_law_against_the_quadratic_root():
    # with all seven monomials ∂Q/∂ε_θθ = 0 is quadratic in ε_θθ:
    # 3 c03 e² + (2 c02 + 2 c12 x) e + (c11 x + c21 x²) = 0; the root continuous from 0
    c = {"2,0": 3.0, "0,2": 600.0, "1,1": -40.0, "3,0": 15.0, "0,3": 900.0, "2,1": 30.0,
         "1,2": -80.0}
    law = ExponentialLaw(1.6e5, c)
    x = np.linspace(0.0, 0.3, 7)
    A, B, Cq = 3 * c["0,3"], 2 * c["0,2"] + 2 * c["1,2"] * x, c["1,1"] * x + c["2,1"] * x ** 2
    root = (-B + np.sqrt(B ** 2 - 4 * A * Cq)) / (2 * A)        # → 0 as x → 0
    got = law.uniaxial("x", x)
    assert np.allclose(got["free"], root, rtol=1e-10, atol=1e-15)
    assert np.max(np.abs(got["free_stress"])) < 1e-6
