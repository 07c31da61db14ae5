"""``System.from_case(shell, inplane="quasi-static")``: the Novozhilov shell on (w, ẇ) with u, v
at the root y*(w, t) of ∂Π/∂y = 0 (Newton in the graph, casfsi.model.inplane), against the full
51-dof ``shell-isotropic`` System.

References outside the condensation: the full System's own static equilibrium (Newton on all
51 coordinates, written here), the full model's eigenvalues (its Jacobian at rest, with the
in-plane mass block scaled in numpy here), central differences of the condensed f.
"""
import numpy as np
import pytest
import scipy.linalg

import casfsi
from casfsi.model.inplane import SHELL_NEWTON_STEPS

CASE = "shell-isotropic"


@pytest.fixture(scope="module")
def pair():
    full = casfsi.System.from_case(CASE, compile=False)
    red = casfsi.System.from_case(CASE, inplane="quasi-static", compile=False)
    return full, red


def _static_params(s, **values):
    """Default parameters with every harmonic of U(t) and p_m(t) zero (a static load)."""
    harm = {nm: 0.0 for nm in s.param_names
            if nm.startswith(("pressure.a_p[", "pressure.b_p[", "flow.a_v[", "flow.b_v["))}
    harm.update(values)
    return s.params(harm)


def _newton(s, q0, p, iters=30):
    """Plain Newton on the accelerations f(0, (q, 0), p)[N:] = M⁻¹ F(q) = 0 (written here)."""
    N = s.n_states // 2
    q = np.array(q0, float)
    for _ in range(iters):
        x = np.r_[q, np.zeros(N)]
        dq = np.linalg.solve(s.dfdx(0.0, x, p)[N:, :N], s.f(0.0, x, p)[N:])
        q = q - dq
        if np.max(np.abs(dq)) < 1e-15 * max(1.0, np.max(np.abs(q)) / s.state_scale) * s.state_scale:
            break
    return q


def test_shell_condensed_system_and_its_labels(pair):
    full, red = pair
    c = red.inplane
    assert c.newton_steps == SHELL_NEWTON_STEPS > 0
    assert red.n_states == 34 and full.n_states == 102            # 17 w of 51 coordinates
    assert red.meta["inplane"] == "quasi-static" and red.meta["kind"] == "shell"
    assert red.labels[:17] == tuple(lab for lab in full.labels[:51] if lab[0] == "w")
    assert red.meta["condensed"] == [lab for lab in full.labels[:51] if lab[0] in "uv"]
    Y = list(c.Y)
    # K_yy: the (u, v) block of the full rest stiffness
    np.testing.assert_allclose(c.K_yy, full.equations.K0[np.ix_(Y, Y)], rtol=0,
                               atol=1e-12 * np.max(np.abs(c.K_yy)))


def test_static_equilibrium_equals_the_full_systems(pair):
    """Mean pressure 11.9 kPa and mean flow (harmonics off): the condensed equilibrium (w by
    Newton on the reduced System, y* lifted) equals the full System's equilibrium found by
    Newton on all 51 coordinates from rest, to 1e-9 (w up to 2.6 h, y up to 1.9 h)."""
    full, red = pair
    c = red.inplane
    p = _static_params(red)
    N, n = full.n_states // 2, red.n_states // 2
    qf = _newton(full, np.zeros(N), p)
    assert np.max(np.abs(full.f(0.0, np.r_[qf, np.zeros(N)], p))) < 1e-6   # m/s², converged
    wr = _newton(red, np.zeros(n), p)
    xl = c.lift(0.0, np.r_[wr, np.zeros(n)], p)
    scale = np.max(np.abs(qf))
    assert scale > 2 * full.state_scale                          # a nonlinear state: w ≈ 2.6 h
    np.testing.assert_allclose(xl[:N], qf, rtol=0, atol=1e-9 * scale)
    assert np.max(np.abs(xl[N:])) == 0.0                          # static: ẏ* = 0
    assert c.residual(0.0, np.r_[wr, np.zeros(n)], p) < 1e-13


def test_low_frequencies_approach_the_full_ones_as_inplane_inertia_vanishes(pair):
    """At rest (no load, U = 0, ζ = 0): ω of the condensed System against the full model's
    eigenproblem K φ = ω² M(ε) φ with the in-plane mass M_yy scaled by ε (numpy, here). At
    ε = 1 the lowest five w frequencies differ by the neglected in-plane inertia; as ε → 0 the
    difference falls ∝ ε to rounding — the condensation is exactly the ε = 0 limit."""
    full, red = pair
    c = red.inplane
    W, Y = list(c.W), list(c.Y)
    p = _static_params(red, **{"pressure.p_mean": 0.0, "flow.U": 0.0, "damping.zeta": 0.0})
    N, n = full.n_states // 2, red.n_states // 2
    M = full.equations.M
    K = -M @ full.dfdx(0.0, np.zeros(2 * N), p)[N:, :N]
    assert np.max(np.abs(M[np.ix_(W, Y)])) == 0.0                 # no w–y mass coupling
    Mr = red.equations.M
    Kr = -Mr @ red.dfdx(0.0, np.zeros(2 * n), p)[n:, :n]
    om_r = np.sqrt(scipy.linalg.eigh(0.5 * (Kr + Kr.T), Mr, eigvals_only=True))

    def om_full(eps):
        Me = M.copy()
        Me[np.ix_(Y, Y)] *= eps
        return np.sqrt(scipy.linalg.eigh(0.5 * (K + K.T), Me, eigvals_only=True))

    om1 = om_full(1.0)
    wy = np.sqrt(scipy.linalg.eigh(K[np.ix_(Y, Y)], M[np.ix_(Y, Y)], eigvals_only=True))
    # measured: ω_y,min = 2229 rad/s (w held at 0) = 25 ω1 (87.6 rad/s), 4.3 ω5 (514 rad/s)
    assert wy[0] > 20 * om_r[0]
    d = {eps: np.abs(om_full(eps)[:5] / om_r[:5] - 1) for eps in (1.0, 1e-2, 1e-4)}
    # ε = 1, measured: 7.3e-3, 7.9e-3, 5.3e-4, 7.8e-3, 5.0e-4 (the in-plane inertia the
    # condensation neglects; n = 2 modes, whose v is largest, most)
    assert np.all(d[1.0] < 1e-2) and np.max(d[1.0]) > 1e-3
    # ∝ ε: measured d(1e-2)/d(1) = 1.01e-2, d(1e-4)/d(1) = 1.0e-4 (rounding of the ill-
    # conditioned M(ε) below that)
    np.testing.assert_allclose(d[1e-2], 1e-2 * d[1.0], rtol=0.05)
    assert np.all(d[1e-4] < 1.2e-4 * d[1.0] + 1e-9)
    assert om1[0] <= om_r[0] * (1 + 1e-12)       # in-plane inertia only lowers ω (Rayleigh)


def test_condensed_jacobian_and_inplane_velocity_by_differences(pair):
    """∂f/∂x of the condensed System (Schur complement at y*) and ẏ* = (∂y*/∂w) ẇ + ∂y*/∂t
    (implicit-function derivative through the Newton root) against central differences, at the
    static state moved by ±0.5 h and with a pulsating pressure (t enters y* through p_m(t))."""
    _, red = pair
    c = red.inplane
    p = red.defaults
    n = red.n_states // 2
    h = red.state_scale
    wr = _newton(red, np.zeros(n), _static_params(red))
    rng = np.random.default_rng(3)
    x = np.r_[wr + 0.5 * h * rng.normal(size=n), 0.01 * rng.normal(size=n)]
    t = 0.2
    J = red.dfdx(t, x, p)
    d = 1e-6 * h
    cols = [(red.f(t, x + d * e, p) - red.f(t, x - d * e, p)) / (2 * d)
            for e in np.eye(2 * n)[:n]]
    Jc = np.array(cols).T
    np.testing.assert_allclose(J[:, :n], Jc, rtol=0, atol=1e-6 * np.max(np.abs(J[:, :n])))
    y, yd = c.inplane(t, x, p)
    dt = 1e-6
    yp = c.inplane(t + dt, x + dt * np.r_[x[n:], np.zeros(n)], p)[0]
    ym = c.inplane(t - dt, x - dt * np.r_[x[n:], np.zeros(n)], p)[0]
    np.testing.assert_allclose(yd, (yp - ym) / (2 * dt), rtol=0, atol=1e-6 * np.max(np.abs(yd)))
    assert c.residual(t, x, p) < 1e-13


def test_pulse_wave_shell_is_refused_with_the_reason():
    """The pulse-wave loads (physics §7) are expression/force terms: not condensed, refused."""
    small = {"basis.u": [{"m": [1], "n": [2], "family": "c"}],
             "basis.v": [{"m": [1], "n": [2], "family": "c"}],
             "basis.w": [{"m": [1], "n": [2], "family": "c"}, {"m": [1], "n": [0]}]}
    with pytest.raises(NotImplementedError, match="pulse-wave"):
        casfsi.System.from_case("dacron-pulsewave", inplane="quasi-static", compile=False,
                                overrides=small)
