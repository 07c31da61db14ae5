"""Invariant tori from a Neimark–Sacker point (casfsi.continuation.torus).

System: the two-mass Duffing chain of the benchmarks (ζ = 0.05, α = 1, k = 0.5, F = 0.5),
whose frequency response has a supercritical TR point at Ω ≈ 1.3588 (the orbit loses
stability for Ω above it, the torus exists there and is attracting). Independent references:
the collocation branch (TR location and Floquet angle), brute-force CVODES simulation of the
stroboscopic points (rotation number by a weighted Birkhoff average of their angle, distance
to the computed circle), a closed-form linear cocycle for the normal multipliers.
"""
import json

import numpy as np
import pytest

from casfsi.continuation.core import ContinuationSettings
from casfsi.continuation.periodic import frequency_response
from casfsi.continuation.torus import (TORUS_STATUSES, TorusBranch, continue_torus,
                                       fourier_basis, normal_multipliers, torus_summary)
from casfsi.dynamics.integrate import IntegratorSettings
from casfsi.dynamics.poincare import stroboscopic
from studies.benchmarks._common import chain

OMEGA_END = 1.3657  # the torus branch is stopped here (circle amplitude ≈ 0.15 in x1)


@pytest.fixture(scope="module")
def response():
    system = chain(2, F=0.5, Omega=1.0)
    fr = frequency_response(system, 1.0, 2.0, amplitude=0.5, ntst=20, ncol=4,
                            settings=ContinuationSettings(ds=0.01, ds_max=0.05, max_steps=2000,
                                                          newton_tol=1e-10))
    tr = min(fr.branch.of_kind("TR"), key=lambda s: abs(s.lam - 1.3588))
    return system, fr.branch, tr


@pytest.fixture(scope="module")
def tori(response):
    system, branch, tr = response
    eps = 5e-4
    settings = ContinuationSettings(ds=eps, ds_min=1e-7, ds_max=0.05, max_steps=40,
                                    newton_tol=1e-8, newton_max_iter=12,
                                    lam_min=1.0, lam_max=OMEGA_END)
    return continue_torus(branch, tr, settings, harmonics=8, amplitude0=eps)


def test_tr_point_is_supercritical_start(response, tori):
    system, branch, tr = response
    assert abs(tr.lam - 1.3588) < 1e-3
    # the orbit is stable below and unstable above the TR point (collocation multipliers)
    below, above = branch.points[tr.index - 1], branch.points[tr.index + 1]
    assert below.lam < tr.lam < above.lam
    assert below.stability.stable and not above.stability.stable
    # the torus exists on the unstable side and is attracting (supercritical)
    assert tori.status == "left_range", tori.message
    assert np.all(tori.Omega >= tr.lam - 1e-9)
    assert abs(tori.Omega[-1] - OMEGA_END) < 1e-9
    far = tori.amplitude > 1e-2
    assert np.all(tori.stable[far])
    # rotation number at the start = Floquet angle of the collocation TR point / 2π
    assert abs(tori.start["rotation_number"] - tr.data["theta"] / (2 * np.pi)) < 1e-6
    assert abs(tori.rotation_number[0] - tr.data["theta"] / (2 * np.pi)) < 1e-5


def test_amplitude_grows_like_square_root(response, tori):
    _, _, tr = response
    delta = tori.Omega - tr.lam
    amp = tori.amplitude
    near = (amp > 1e-3) & (amp < 3e-2)
    assert near.sum() >= 4
    slope = np.polyfit(np.log(delta[near]), np.log(amp[near]), 1)[0]
    assert abs(slope - 0.5) < 0.05, slope


def _birkhoff_rotation(points) -> float:
    """Rotation number (turns per period, folded to [0, 0.5]) of stroboscopic points around
    their mean, in their principal plane, by the weighted Birkhoff average of the angle
    increments (Das, Saiki, Sander & Yorke 2017)."""
    z = (points - points.mean(0)) @ np.linalg.svd(points - points.mean(0),
                                                  full_matrices=False)[2][:2].T
    d = np.diff(np.unwrap(np.arctan2(z[:, 1], z[:, 0])))
    s = (np.arange(d.size) + 0.5) / d.size
    w = np.exp(-1.0 / (s * (1.0 - s)))
    r = abs(w @ d / w.sum()) / (2 * np.pi) % 1.0
    return min(r, 1.0 - r)


def test_circle_and_rotation_number_match_brute_force(response, tori):
    system, _, _ = response
    torus = tori.tori[int(np.argmin(np.abs(tori.amplitude - 0.1)))]
    assert 0.05 < torus.amplitude < 0.2 and torus.stable
    x0 = torus.points(8)[3] + 1e-3  # off the circle: it must attract the trajectory
    sim = stroboscopic(system, x0, torus.params, periods=500, transient=250,
                       settings=IntegratorSettings(rtol=1e-11, atol=1e-13))
    assert sim.ok
    assert np.max(torus.distance(sim.x)) < 1e-6
    assert abs(_birkhoff_rotation(sim.x) - torus.rotation_number) < 1e-5


def test_torus_from_real_multiplier_crossing_is_refused(response):
    _, branch, _ = response
    lp = branch.of_kind("LP")[0]
    with pytest.raises(ValueError) as err:
        continue_torus(branch, lp)
    msg = str(err.value)
    assert "\n" not in msg and "LP" in msg and f"Omega={lp.lam:.10g}" in msg


def test_save_load_round_trip_and_summary_schema(tori, tmp_path):
    path = tori.save(tmp_path / "torus")
    back = TorusBranch.load(path)
    assert back.status == tori.status and back.message == tori.message
    assert np.array_equal(back.rotation_number, tori.rotation_number)
    for a, b in zip(back.tori, tori.tori):
        assert np.array_equal(a.coefficients, b.coefficients)
        assert np.array_equal(a.normal_multipliers, b.normal_multipliers)
        assert a.params == b.params and a.stable == b.stable
    assert back.summary() == tori.summary()
    entry = json.loads(json.dumps(torus_summary(tori)))
    for key in ("start", "params", "rotation_number", "amplitude", "stable", "status",
                "message", "circles"):
        assert key in entry
    assert "Omega" in entry["start"] and len(entry["params"]["Omega"]) == len(tori)
    assert all(0.0 <= r <= 0.5 for r in entry["rotation_number"])
    assert len(entry["circles"]) == 3
    for c in entry["circles"]:
        assert set(c) >= {"Omega", "points"} and len(c["points"][0]) == 4


def test_lost_smoothness_is_a_status(response):
    _, branch, tr = response
    settings = ContinuationSettings(ds=5e-3, ds_min=1e-6, ds_max=0.05, max_steps=30,
                                    newton_tol=1e-8, lam_max=1.40)
    out = continue_torus(branch, tr, settings, harmonics=3, amplitude0=5e-3, smooth_tol=1e-3)
    assert out.status == "lost_smoothness", (out.status, out.message)
    assert "harmonics" in out.message and out.status in TORUS_STATUSES
    assert len(out) >= 2 and np.all([t.tail <= 1e-3 for t in out.tori])
    assert out.Omega[-1] < 1.40


def test_normal_multipliers_of_a_linear_cocycle():
    """Closed form: the unit circle in the (x, y) plane mapped by
    DP(θ) = R(2πρ)(t tᵀ + r n nᵀ) ⊕ a (t, n tangent and radial at θ): normal multipliers r, a."""
    K, rho, r, a = 3, 0.2317, 0.8, 0.55
    N = 2 * K + 1
    C = np.zeros((3, N))
    C[0, 1], C[1, 2] = 1.0, 1.0   # u(θ) = (cos θ, sin θ, 0)
    th = 2 * np.pi * np.arange(N) / N
    c, s = np.cos(2 * np.pi * rho), np.sin(2 * np.pi * rho)
    R = np.array([[c, -s], [s, c]])
    DX = np.zeros((N, 3, 3))
    for j, t in enumerate(th):
        tn, nr = np.array([-np.sin(t), np.cos(t)]), np.array([np.cos(t), np.sin(t)])
        DX[j, :2, :2] = R @ (np.outer(tn, tn) + r * np.outer(nr, nr))
        DX[j, 2, 2] = a
    mu = normal_multipliers(C, rho, DX, iterations=400)
    assert np.allclose(mu, [r, a], atol=1e-10)
    assert fourier_basis(th, K).shape == (N, N)


def test_plot_torus_projection_with_stroboscopic_points(response, tori, tmp_path):
    import matplotlib
    matplotlib.use("Agg")
    from casfsi.torus_plots import plot_torus, plot_torus_branch
    system, _, _ = response
    ax = plot_torus(tori, "x1", "v1", indices=[len(tori) - 1], system=system, periods=40,
                    transient=20, units="dimensionless")
    assert ax.get_xlabel() == "x1 (dimensionless)" and ax.get_ylabel() == "v1 (dimensionless)"
    line, dots = ax.lines[0], ax.lines[1]
    assert line.get_linestyle() == "-"  # the last circle is stable
    # the dots (simulated) lie on the drawn circle's projection
    P = np.column_stack([dots.get_xdata(), dots.get_ydata()])
    C = np.column_stack([line.get_xdata(), line.get_ydata()])
    assert np.max(np.min(np.linalg.norm(P[:, None] - C[None], axis=2), axis=1)) < 5e-3
    ax.figure.savefig(tmp_path / "torus.png")
    axes = plot_torus_branch(tori, units="dimensionless")
    assert "rotation number" in axes[1].get_ylabel()


def _forced_van_der_pol():
    import casadi as ca
    from casfsi import System
    x, v, t = ca.SX.sym("x"), ca.SX.sym("v"), ca.SX.sym("t")
    p = ca.SX.sym("p", 3)
    f = ca.vertcat(v, p[0] * (1 - x ** 2) * v - x + p[1] * ca.cos(p[2] * t))
    return System.from_expr(f, ca.vertcat(x, v), p, t, param_names=["mu", "F", "Omega"],
                            defaults=[0.2, 0.5, 1.0], labels=["x", "v"],
                            forcing_parameter="Omega", name="vdp_forced")


@pytest.mark.slow
def test_torus_running_into_the_1_2_resonance_is_phase_locked():
    """Forced van der Pol x'' − 0.2(1 − x²)x' + x = 0.5 cos Ωt: the torus born at the upper
    entrainment boundary (TR, Ω ≈ 1.1545) has ρ rising to 1/2 as Ω → 2 (free oscillation at
    about half the forcing frequency); there the circle's conjugacy to a rotation breaks down.
    Independent check: the brute-force stroboscopic points at the last Ω have the computed
    rotation number to 1e-4 (from the slow drift of their even iterates)."""
    system = _forced_van_der_pol()
    fr = frequency_response(system, 0.6, 2.0, amplitude=0.5, ntst=20, ncol=4,
                            settings=ContinuationSettings(ds=0.01, ds_max=0.05, max_steps=800,
                                                          newton_tol=1e-10))
    tr = max(fr.branch.of_kind("TR"), key=lambda s: s.lam)
    assert abs(tr.lam - 1.1545) < 1e-3
    settings = ContinuationSettings(ds=1e-3, ds_min=1e-7, ds_max=0.02, max_steps=300,
                                    newton_tol=1e-8, newton_max_iter=12, lam_max=2.05)
    tb = continue_torus(fr.branch, tr, settings, harmonics=10)
    assert tb.status == "phase_locked", (tb.status, tb.message)
    assert "1:2" in tb.message and "period_multiple=2" in tb.message
    last = tb.tori[-1]
    assert abs(last.rotation_number - 0.5) < 1e-3 and 1.98 < last.Omega < 2.0
    sim = stroboscopic(system, last.points(4)[0], last.params, periods=400, transient=400,
                       settings=IntegratorSettings(rtol=1e-11, atol=1e-13))
    z = sim.x - sim.x.mean(0)
    z = z @ np.linalg.svd(z, full_matrices=False)[2][:2].T
    even = z[::2]
    turns2 = np.diff(np.unwrap(np.arctan2(even[:, 1], even[:, 0]))).mean() / (2 * np.pi)
    assert abs(0.5 - abs(turns2) / 2 - last.rotation_number) < 1e-4
    # the last circle is at the edge of smoothness: its error is of the order tail × amplitude
    assert np.max(last.distance(sim.x)) < 10 * last.tail * last.amplitude


def test_subcritical_torus_is_unstable_and_repels_trajectories(response):
    """TR at Ω ≈ 1.7286: the orbit is stable above it and the torus grows into that side
    (subcritical), so it must be a saddle. Independent check of its leading normal
    multiplier: the growth per period of the distance of a CVODES trajectory started 1e-6 off
    the circle."""
    system, branch, _ = response
    tr = min(branch.of_kind("TR"), key=lambda s: abs(s.lam - 1.7286))
    below, above = branch.points[tr.index - 1], branch.points[tr.index + 1]
    assert not below.stability.stable and above.stability.stable
    settings = ContinuationSettings(ds=2e-3, ds_min=1e-7, ds_max=0.05, max_steps=11,
                                    newton_tol=1e-8, newton_max_iter=12)
    tb = continue_torus(branch, tr, settings, harmonics=6, amplitude0=2e-3)
    assert tb.status == "max_steps" and np.all(tb.Omega > tr.lam)
    torus = tb.tori[-1]
    assert not torus.stable and torus.normal_multipliers[0] > 1.0
    start = torus.points(8)[0]
    sim = stroboscopic(system, start + 1e-6, torus.params, periods=300, transient=0,
                       settings=IntegratorSettings(rtol=1e-11, atol=1e-13))
    d = torus.distance(sim.x)
    # past the decay of the stable normal directions (|μ| ≈ 0.7), the distance grows by the
    # radial normal multiplier per period
    k = np.arange(d.size)
    growth = np.exp(np.polyfit(k[60:], np.log(d[60:]), 1)[0])
    assert d[-1] > 50 * d[60]
    assert abs(growth - torus.normal_multipliers[0]) < 2e-3


def test_torus_from_a_branch_loaded_from_disk(response, tori, tmp_path):
    from casfsi.continuation import Branch
    system, branch, tr = response
    loaded = Branch.load(branch.save(tmp_path / "frc"))
    sp = next(s for s in loaded.special if s.kind is tr.kind and s.index == tr.index)
    with pytest.raises(ValueError, match="system="):
        continue_torus(loaded, sp)
    settings = ContinuationSettings(ds=5e-4, ds_min=1e-7, ds_max=0.05, max_steps=1,
                                    newton_tol=1e-8, newton_max_iter=12)
    again = continue_torus(loaded, sp, settings, harmonics=8, amplitude0=5e-4, system=system)
    assert again.status == "max_steps" and len(again) == 2
    # the same first circle as from the live branch
    assert np.allclose(again.tori[0].coefficients, tori.tori[0].coefficients, atol=1e-9)


@pytest.mark.slow
def test_chain_benchmark_torus_option_writes_the_tori_key(tmp_path):
    from studies.benchmarks import chain as bench
    out = bench.main(["--N", "2", "--F", "0.5", "--omega-from", "1.0", "--omega-to", "2.0",
                      "--torus", "--torus-steps", "2", "--torus-harmonics", "6", "--quiet",
                      "--json", str(tmp_path / "chain2.json")])
    data = json.loads((tmp_path / "chain2.json").read_text())
    n_tr = sum(sp["kind"] == "TR" for sp in out["special_points"])
    assert n_tr == 5 and len(data["tori"]) == n_tr
    for entry, sp in zip(data["tori"], [s for s in out["special_points"] if s["kind"] == "TR"]):
        assert entry["start"]["Omega"] == pytest.approx(sp["Omega"], abs=1e-12)
        assert len(entry["params"]["Omega"]) == len(entry["rotation_number"]) == 3
        assert entry["status"] == "max_steps" and entry["circles"]
        assert all(abs(r - entry["start"]["rotation_number"]) < 1e-3
                   for r in entry["rotation_number"])


def test_switch_at_a_tr_point_gives_the_torus_of_continue_torus(response, tori):
    """casfsi.continuation.switch dispatches a TR point to the real torus continuation (not a
    stand-in): with the same settings its first circles equal those of continue_torus."""
    from casfsi.continuation import switch
    system, branch, tr = response
    eps = 5e-4
    settings = ContinuationSettings(ds=eps, ds_min=1e-7, ds_max=0.05, max_steps=3,
                                    newton_tol=1e-8, newton_max_iter=12,
                                    lam_min=1.0, lam_max=OMEGA_END)
    tb = switch(branch, tr, settings=settings, harmonics=8, amplitude0=eps, system=system)
    n = min(len(tb), 3)
    assert n >= 2
    np.testing.assert_allclose(tb.Omega[:n], tori.Omega[:n], rtol=0, atol=1e-10)
    np.testing.assert_allclose(tb.rotation_number[:n], tori.rotation_number[:n], atol=1e-10)
