"""Shell strains (docs/physics.md §1.1, §1.7) against the metric of the deformed middle surface.

The reference is built here independently: the Cartesian position of the deformed surface
r = (x+u) e_x + (R+w) e_r + v e_θ with explicit smooth displacement functions, differentiated
by CasADi; the strains are (a_xx − 1)/2, (a_θθ − R²)/(2R²), a_xθ/R of its metric.
"""
import casadi as ca
import numpy as np
import pytest

from casfsi.physics import shell

R = 0.0157


def _metric_strains(u, v, w, x, th):
    """Green strains of r(x, θ) from its metric, all CasADi expressions of (x, θ)."""
    r = ca.vertcat(x + u, (R + w) * ca.cos(th) - v * ca.sin(th),
                   (R + w) * ca.sin(th) + v * ca.cos(th))
    rx, rt = ca.jacobian(r, x), ca.jacobian(r, th)
    axx, att, axt = ca.dot(rx, rx), ca.dot(rt, rt), ca.dot(rx, rt)
    return (axx - 1.0) / 2.0, (att - R**2) / (2.0 * R**2), axt / R


def _displacements(x, th, seed):
    """Arbitrary smooth displacement fields (m), not in the modal basis on purpose."""
    rng = np.random.default_rng(seed)
    c = rng.uniform(-1.0, 1.0, 12) * 2e-3
    u = c[0] * ca.cos(3 * x / 0.1) * ca.cos(2 * th) + c[1] * x * ca.sin(th) + c[2] * x**2 / 0.1
    v = c[3] * ca.sin(5 * x / 0.1) * ca.sin(2 * th) + c[4] * ca.cos(3 * th) * x / 0.1
    w = c[5] * ca.sin(7 * x / 0.1) * ca.cos(2 * th) + c[6] * ca.sin(x / 0.1) + c[7] * th**2
    w0 = c[8] * ca.sin(9 * x / 0.1) * ca.cos(4 * th) + c[9] * ca.sin(2 * x / 0.1)
    return u, v, w, w0


def _field_values(u, v, w, w0, x, th):
    d = lambda f, s: ca.jacobian(f, s)  # noqa: E731
    return {"u": u, "u_x": d(u, x), "u_th": d(u, th), "v": v, "v_x": d(v, x),
            "v_th": d(v, th), "w": w, "w_x": d(w, x), "w_th": d(w, th),
            "w0": w0, "w0_x": d(w0, x), "w0_th": d(w0, th)}


@pytest.mark.parametrize("with_w0", [False, True])
def test_strains_equal_metric_strains(with_w0):
    x, th = ca.SX.sym("x"), ca.SX.sym("th")
    u, v, w, w0 = _displacements(x, th, seed=3)
    if not with_w0:
        w0 = ca.SX(0)
    f = _field_values(u, v, w, w0, x, th)
    mine = ca.vertcat(*shell.membrane_strains(f, R, bare_w0_terms=True))
    # stress-free imperfection: strain(u, v, w + w0) − strain(0, 0, w0)
    zero = ca.SX(0)
    ref = ca.vertcat(*_metric_strains(u, v, w + w0, x, th)) - \
        ca.vertcat(*_metric_strains(zero, zero, w0, x, th))
    fn = ca.Function("d", [x, th], [mine - ref, ref])
    rng = np.random.default_rng(0)
    for xv, tv in zip(rng.uniform(0, 0.13, 20), rng.uniform(0, 2 * np.pi, 20)):
        diff, refv = (np.array(a).ravel() for a in fn(xv, tv))
        # exact algebraic identity: only rounding of O(1e-3) strains remains
        assert np.max(np.abs(diff)) <= 1e-14 + 1e-12 * np.max(np.abs(refv))
        assert np.max(np.abs(refv)) > 1e-4   # the check is not trivially on zero strains


def test_bare_terms_switch_removes_only_w0_over_R_terms():
    """Without the bare-w0/R terms the strains differ from the metric ones by exactly
    (v,θ + w) w0/R² in ε_θ0 and v,x w0/R in γ_xθ0 (docs/physics.md §1.1, braces)."""
    x, th = ca.SX.sym("x"), ca.SX.sym("th")
    u, v, w, w0 = _displacements(x, th, seed=5)
    f = _field_values(u, v, w, w0, x, th)
    on = ca.vertcat(*shell.membrane_strains(f, R, True))
    off = ca.vertcat(*shell.membrane_strains(f, R, False))
    bare = ca.vertcat(0, (f["v_th"] + w) * w0 / R**2, f["v_x"] * w0 / R)
    fn = ca.Function("d", [x, th], [on - off - bare])
    for xv, tv in [(0.01, 0.3), (0.07, 2.0), (0.12, 5.5)]:
        # identity; strains here are O(0.1), so double rounding is ~1e-16 absolute
        assert np.max(np.abs(np.array(fn(xv, tv)))) < 1e-14


def test_w0_alone_gives_zero_strain():
    """q = 0 with an imperfection: the stress-free state (docs/physics.md §1.1)."""
    f = {"w0": 1e-3, "w0_x": 0.4, "w0_th": -2e-3}
    assert all(float(e) == 0.0 for e in shell.membrane_strains(f, R))


# ---------------------------------------------------------------------------- û (§1.7)
def _end_fields(rng):
    return {"w_x": rng.normal() * 0.05, "v_x": rng.normal() * 0.03, "w0_x": rng.normal() * 0.1,
            "w_xth": rng.normal() * 0.05, "v_xth": rng.normal() * 0.05,
            "w0_xth": rng.normal() * 0.1}


@pytest.mark.parametrize("x_end", ["0", "L"])
def test_axial_correction_end_strain_is_lambda_squared_over_8(x_end):
    """At an end of the cos basis u,x = 0 and v = w = 0, so with û: ε_x0 = Λ_e²/8."""
    Lg = 0.126
    rng = np.random.default_rng(11)
    e0, eL = _end_fields(rng), _end_fields(rng)
    here = e0 if x_end == "0" else eL
    x = 0.0 if x_end == "0" else Lg
    fields = {"u_x": 0.0, "v_x": here["v_x"], "w_x": here["w_x"], "w0_x": here["w0_x"]}
    f = shell.add_axial_correction(fields, x, Lg, e0, eL)
    e_x0 = float(shell.membrane_strains(f, R)[0])
    lam = here["w_x"]**2 + here["v_x"]**2 + 2 * here["w_x"] * here["w0_x"]
    # algebraic identity; values O(1e-3): relative rounding 1e-12
    assert e_x0 == pytest.approx(lam**2 / 8.0, rel=1e-12)


def test_axial_correction_end_strain_scales_as_q4_without_w0():
    """With w0,x = 0 at the ends, ε_x0(x_e) ∝ |q|⁴: doubling q multiplies it by 16."""
    Lg = 0.126
    rng = np.random.default_rng(2)
    e0, eL = _end_fields(rng), _end_fields(rng)
    for d in (e0, eL):
        d["w0_x"] = d["w0_xth"] = 0.0

    def eps(s):
        a = {k: s * v for k, v in e0.items()}
        b = {k: s * v for k, v in eL.items()}
        f = shell.add_axial_correction({"v_x": a["v_x"], "w_x": a["w_x"]}, 0.0, Lg, a, b)
        return float(shell.membrane_strains(f, R)[0])

    assert eps(2.0) / eps(1.0) == pytest.approx(16.0, rel=1e-12)   # exact quartic
    assert eps(1e-3) / eps(1.0) == pytest.approx(1e-12, rel=1e-6)


def test_g_functions_properties():
    Lg = 0.14
    xs, ws = np.polynomial.legendre.leggauss(5)
    xs = 0.5 * Lg * (xs + 1)
    ws = 0.5 * Lg * ws
    for g in (shell.g0, shell.gL):
        assert abs(np.dot(ws, g(xs, Lg))) < 1e-17       # zero mean (Gauss exact for quadratics)
    eps = 1e-7
    d = lambda g, x: (g(x + eps, Lg) - g(x - eps, Lg)) / (2 * eps)  # noqa: E731
    # central differences of a quadratic are exact up to rounding (~1e-9 here)
    assert d(shell.g0, 0.0) == pytest.approx(1.0, abs=1e-8)
    assert d(shell.g0, Lg) == pytest.approx(0.0, abs=1e-8)
    assert d(shell.gL, 0.0) == pytest.approx(0.0, abs=1e-8)
    assert d(shell.gL, Lg) == pytest.approx(1.0, abs=1e-8)
