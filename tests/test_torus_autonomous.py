"""Invariant tori of an AUTONOMOUS system from a TR point, through a Poincaré section
(casfsi.continuation.torus.continue_torus dispatching to the return map).

Test system (4 states, parameter μ): the Hopf cycle r' = r(μ − r²), φ' = ω in (x, y) times a
planar Neimark–Sacker block z' = (σ + iω₃) z − |z|² z, σ = μ − μ_c, in (z1, z2) = (Re z, Im z).
The cycle r = √μ has period T = 2π/ω and the Floquet multipliers e^{−2μT}, e^{(σ ± iω₃)T}:
a TR point at μ = μ_c with angle ω₃T. Closed forms for μ > μ_c: the torus r = √μ, |z| = √σ,
seen on the section y = 0 (x > 0) as the circle x = √μ, |z| = √σ; return time T = 2π/ω;
rotation number ω₃/ω turns per return; normal multipliers e^{−2μT} (cycle radius) and
e^{−2σT} (|z|), so the torus is attracting. Independent checks: these closed forms, and a
brute-force scipy (DOP853) integration whose section crossings give the rotation number.
A second system adds a 1:3-resonant coupling: its torus ends phase locked (slow test) or, with
too few harmonics, with lost smoothness; the rotation number is checked against first-order
averaging.
"""
import dataclasses

import casadi as ca
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from casfsi import System
from casfsi.continuation.branch import PointKind
from casfsi.continuation.collocation import PeriodicProblem, newton
from casfsi.continuation.core import ContinuationSettings, continue_branch
from casfsi.continuation.torus import TorusBranch, continue_torus

OM, OM3, MU_C, MU_END = 1.0, 0.37, 0.25, 0.29
T_RET = 2 * np.pi / OM


def hopf_times_ns():
    s, p = ca.SX.sym("s", 4), ca.SX.sym("p", 1)
    mu = p[0]
    x, y, z1, z2 = (s[i] for i in range(4))
    g = mu - (x ** 2 + y ** 2)
    sig, q = mu - MU_C, z1 ** 2 + z2 ** 2
    f = ca.vertcat(g * x - OM * y, OM * x + g * y,
                   (sig - q) * z1 - OM3 * z2, (sig - q) * z2 + OM3 * z1)
    return System.from_expr(f, s, p, param_names=["mu"], defaults=[0.2],
                            labels=["x", "y", "z1", "z2"], name="hopf_times_ns", compile=False)


def rhs(t, s, mu):
    x, y, z1, z2 = s
    g, sig, q = mu - x * x - y * y, mu - MU_C, z1 * z1 + z2 * z2
    return [g * x - OM * y, OM * x + g * y, (sig - q) * z1 - OM3 * z2, (sig - q) * z2 + OM3 * z1]


@pytest.fixture(scope="module")
def branch():
    system = hopf_times_ns()
    mu0 = 0.2
    prob = PeriodicProblem(system, "mu", ntst=10, ncol=4, params=[mu0])
    tau = np.linspace(0.0, 1.0, 100)
    X = np.zeros((tau.size, 4))
    X[:, 0], X[:, 1] = np.sqrt(mu0) * np.cos(2 * np.pi * tau), np.sqrt(mu0) * np.sin(2 * np.pi * tau)
    u0 = prob.from_samples(tau, X, T_RET)
    prob.set_reference(u0)
    u0, ok, _ = newton(prob, u0, mu0)
    assert ok
    st = ContinuationSettings(ds=0.01, ds_max=0.02, max_steps=50, lam_min=0.1, lam_max=0.32)
    br = continue_branch(prob, u0, mu0, st)
    tr = br.of_kind("TR")
    assert len(tr) == 1 and abs(tr[0].lam - MU_C) < 1e-9
    return system, br, tr[0]


@pytest.fixture(scope="module")
def tori(branch):
    system, br, tr = branch
    eps = 2e-3
    st = ContinuationSettings(ds=eps, ds_min=1e-7, ds_max=0.03, max_steps=40, newton_tol=1e-9,
                              newton_max_iter=12, lam_min=0.1, lam_max=MU_END)
    return continue_torus(br, tr, st, harmonics=3, amplitude0=eps, amplitude_label="z1",
                          stability_iterations=600)


def test_start_at_the_tr_point(branch, tori):
    _, br, tr = branch
    assert abs(tori.start["rotation_number"] - OM3 / OM) < 1e-8
    assert abs(tori.start["return_time"] - T_RET) < 1e-8
    assert abs(tori.start["rotation_number"] - tr.data["theta"] / (2 * np.pi)) < 1e-6


def test_torus_matches_the_closed_form(tori):
    assert tori.status == "left_range", tori.message
    assert len(tori) >= 5 and abs(tori.lam[-1] - MU_END) < 1e-9
    for t in tori.tori[1:]:
        mu = t.lam
        sig = mu - MU_C
        assert sig > 0                                          # supercritical side
        assert abs(t.amplitude - np.sqrt(sig)) < 1e-7           # |z| = √σ
        assert abs(t.rotation_number - OM3 / OM) < 1e-6         # turns per return
        assert abs(t.return_time - T_RET) < 1e-7
        P = t.points(32)
        assert np.max(np.abs(P[:, 0] - np.sqrt(mu))) < 1e-7     # on the cycle r = √μ
        assert np.max(np.abs(P[:, 1])) < 1e-9                   # on the section y = 0
        mults = np.sort(t.normal_multipliers)
        ref = np.sort([np.exp(-2 * mu * T_RET), np.exp(-2 * sig * T_RET)])
        assert np.allclose(mults, ref, rtol=1e-6), (mults, ref)
        assert t.stable


def test_rotation_number_against_brute_force_returns(tori):
    t = tori.tori[-1]
    x0 = t.points(1)[0]

    def section(tt, s, mu):
        return s[1]
    section.direction = 1.0
    sol = solve_ivp(rhs, (0.0, 60 * T_RET + 1.0), x0, method="DOP853", rtol=1e-12,
                    atol=1e-13, events=section, args=(t.lam,))
    hits = sol.y_events[0]
    hits = hits[hits[:, 0] > 0]
    assert len(hits) >= 59
    ang = np.unwrap(np.arctan2(hits[:, 3], hits[:, 2]))
    rho_bf = np.mean(np.diff(ang)) / (2 * np.pi)
    assert abs(rho_bf - t.rotation_number) < 1e-6
    # the crossings stay on the computed circle
    Pts = np.vstack([x0, hits[1:]])
    assert np.max(np.abs(np.hypot(Pts[:, 2], Pts[:, 3]) - t.amplitude)) < 1e-7


def test_save_load_roundtrip(tori, tmp_path):
    path = tori.save(tmp_path / "auto_torus.json")
    back = TorusBranch.load(path)
    assert np.array_equal(back.lam, tori.lam)
    assert back.tori[-1].return_time == tori.tori[-1].return_time


def test_torus_from_a_real_multiplier_crossing_is_refused(branch):
    _, br, tr = branch
    fake = dataclasses.replace(tr, kind=PointKind.PD)
    with pytest.raises(ValueError, match="real-multiplier crossing, not a TR"):
        continue_torus(br, fake)


def test_switch_dispatches_to_the_autonomous_torus(branch):
    from casfsi.continuation import switch
    _, br, tr = branch
    st = ContinuationSettings(ds=2e-3, ds_min=1e-7, ds_max=0.03, max_steps=3, newton_tol=1e-9,
                              lam_min=0.1, lam_max=MU_END)
    tb = switch(br, tr, settings=st, harmonics=2, amplitude0=2e-3, amplitude_label="z1",
                stability_iterations=200)
    assert isinstance(tb, TorusBranch) and len(tb) == 4, tb.message
    sig = tb.lam[-1] - MU_C
    assert abs(tb.amplitude[-1] - np.sqrt(sig)) < 1e-7


# ---------------------------------------------------------------------- the 1:3 resonance
BETA, OM30 = 0.5, 0.337


def near_one_third():
    """The same product with ω₃(μ) = 0.337 − (μ − μ_c)/2 and the 1:3-resonant coupling
    β (x + iy) z̄² (x + iy = √μ e^{iφ} on the cycle): in the phase ψ of z relative to φ/3,
    averaging gives ψ' = Δ − β√μ R sin 3ψ (Δ = ω₃ − 1/3, R = |z|), so the rotation number is
    ρ = 1/3 + sign(Δ)·√(Δ² − (β√μ R)²) outside the 1:3 tongue |Δ| < β√μ R, inside which the
    circle carries period-3 points and is no longer conjugate to a rotation."""
    s, p = ca.SX.sym("s", 4), ca.SX.sym("p", 1)
    mu = p[0]
    x, y, z1, z2 = (s[i] for i in range(4))
    g = mu - (x ** 2 + y ** 2)
    sig, q = mu - MU_C, z1 ** 2 + z2 ** 2
    om3 = OM30 - 0.5 * (mu - MU_C)
    a, b = z1 ** 2 - z2 ** 2, -2 * z1 * z2                  # z̄²
    f = ca.vertcat(g * x - OM * y, OM * x + g * y,
                   (sig - q) * z1 - om3 * z2 + BETA * (x * a - y * b),
                   (sig - q) * z2 + om3 * z1 + BETA * (x * b + y * a))
    return System.from_expr(f, s, p, param_names=["mu"], defaults=[0.2],
                            labels=["x", "y", "z1", "z2"], name="near_one_third", compile=False)


@pytest.fixture(scope="module")
def resonant_branch():
    system = near_one_third()
    mu0 = 0.2
    prob = PeriodicProblem(system, "mu", ntst=10, ncol=4, params=[mu0])
    tau = np.linspace(0.0, 1.0, 100)
    X = np.zeros((tau.size, 4))
    X[:, 0], X[:, 1] = np.sqrt(mu0) * np.cos(2 * np.pi * tau), np.sqrt(mu0) * np.sin(2 * np.pi * tau)
    u0 = prob.from_samples(tau, X, T_RET)
    prob.set_reference(u0)
    u0, ok, _ = newton(prob, u0, mu0)
    assert ok
    br = continue_branch(prob, u0, mu0, ContinuationSettings(ds=0.01, ds_max=0.02, max_steps=50,
                                                             lam_min=0.1, lam_max=0.32))
    tr = br.of_kind("TR")
    assert len(tr) == 1 and abs(tr[0].lam - MU_C) < 1e-9
    return br, tr[0]


def _resonant_settings():
    return ContinuationSettings(ds=2e-3, ds_min=1e-6, ds_max=0.01, max_steps=80,
                                newton_tol=1e-9, newton_max_iter=12, lam_min=0.1, lam_max=0.32)


@pytest.mark.slow
def test_torus_running_into_the_1_3_tongue_is_phase_locked(resonant_branch):
    br, tr = resonant_branch
    tb = continue_torus(br, tr, _resonant_settings(), harmonics=12, amplitude0=2e-3,
                        amplitude_label="z1")
    assert tb.status == "phase_locked", (tb.status, tb.message)
    assert "1:3" in tb.message and "period ≈ 3 return times" in tb.message
    assert len(tb) >= 4 and np.all([t.tail <= 1e-4 for t in tb.tori]) and np.all(tb.stable)
    # ρ falls towards 1/3 as the circle grows, as the averaged phase equation says
    drho = tb.rotation_number - 1 / 3
    assert drho[-1] < 0.5 * drho[0]
    for t in tb.tori:
        P = t.points(64)
        R = float(np.mean(np.hypot(P[:, 2], P[:, 3])))
        if R <= 5e-3:       # leading-order averaging: error O(R²)
            D = OM30 - 0.5 * (t.lam - MU_C) - 1 / 3
            pred = np.sqrt(D * D - (BETA * np.sqrt(t.lam) * R) ** 2)
            assert abs((t.rotation_number - 1 / 3) - pred) < 1e-4, (t.lam, R)


def test_lost_smoothness_is_a_status_of_autonomous_tori(resonant_branch):
    br, tr = resonant_branch
    tb = continue_torus(br, tr, _resonant_settings(), harmonics=4, amplitude0=2e-3,
                        amplitude_label="z1", stability_iterations=100, max_denominator=2)
    assert tb.status == "lost_smoothness", (tb.status, tb.message)
    assert "raise harmonics (now 4)" in tb.message
    assert len(tb) >= 1 and np.all([t.tail <= 1e-4 for t in tb.tori])


def test_summary_is_json_with_return_times(tori):
    import json
    entry = json.loads(json.dumps(tori.summary(), allow_nan=False))
    assert entry["return_time"] == pytest.approx([T_RET] * len(tori), abs=1e-7)
    assert entry["rotation_number"][-1] == pytest.approx(OM3 / OM, abs=1e-6)
    assert entry["params"]["mu"][-1] == pytest.approx(MU_END, abs=1e-9)


def test_plot_autonomous_torus_overlays_section_crossings_on_the_circle(branch, tori, tmp_path):
    # brute force: CVODES from a point of the last circle, 5 returns of transient, then 40
    # returns; each crossing of the section refined in time. They lie on the computed circle
    # (Torus.distance, Newton in θ) and on the closed-form torus |z| = √σ, x = √μ, y = 0.
    import matplotlib
    matplotlib.use("Agg")
    from casfsi.torus_plots import plot_torus, section_points
    system = branch[0]
    t = tori.tori[-1]
    sec = tori.start["section"]
    P = section_points(system, t, sec, returns=40, transient=5)
    assert len(P) >= 39
    normal = np.asarray(sec["normal"])
    assert np.max(np.abs((P - np.asarray(sec["x0"])) @ normal)) < 1e-10
    dist = t.distance(P)
    assert np.max(dist) < 1e-8, np.max(dist)      # measured 1.8e-10
    sig = t.lam - MU_C
    assert np.max(np.abs(np.hypot(P[:, 2], P[:, 3]) - np.sqrt(sig))) < 1e-8
    assert np.max(np.abs(P[:, 0] - np.sqrt(t.lam))) < 1e-8
    ax = plot_torus(tori, "z1", "z2", indices=[len(tori) - 1], system=system, periods=40,
                    transient=5, units="dimensionless")
    assert "Poincaré section" in ax.get_title()
    dots = ax.lines[1]
    Q = np.column_stack([dots.get_xdata(), dots.get_ydata()])
    np.testing.assert_allclose(Q, P[:, 2:4], atol=1e-12)
    ax.figure.savefig(tmp_path / "torus_autonomous.png")
