"""Static state by continuation and natural modes (docs/physics.md §8) on the 29-dof plate case."""
import json
import math

import numpy as np
import pytest

from casfsi.model.lagrange import system_from_case
from casfsi.analysis.modes import (natural_modes, run_modes, static_state, static_system,
                                tangent_stiffness)

H, RHO, E, NU, RHO_F, HC = 0.002, 7850.0, 206e9, 0.3, 1000.0, 0.5
D = E * H ** 3 / (12 * (1 - NU ** 2))


@pytest.fixture(scope="module")
def plate():
    return system_from_case("plate-pulsatile", compile=False)


@pytest.fixture(scope="module")
def static(plate):
    return static_system(plate)


def test_unloaded_modes_are_the_linear_closed_forms(plate, static):
    st = static_state(plate, static=static)
    assert st.status == "converged" and np.all(st.q == 0.0)
    md = natural_modes(plate, st.q, static=static)
    ref = []
    for m in (1, 2, 3):
        for n in (1, 2, 3):
            mu = math.pi * math.hypot(m, n)
            g = 1.0 / (math.tanh(mu * HC) * mu)
            ref.append(mu ** 2 * math.sqrt(D / (RHO * H)) / math.sqrt(1 + RHO_F * g / (RHO * H)))
    # the 9 w modes are the lowest (in-plane modes are far stiffer); eigh: 1e-10
    np.testing.assert_allclose(md.omega[:9], np.sort(ref), rtol=1e-10)


@pytest.fixture(scope="module")
def pressurized(plate, static):
    p = plate.params({"pressure.p_mean": 1500.0})
    return p, static_state(plate, p, static=static), static_state(plate, p, ds=0.02, static=static)


def test_pressurized_state_converged_and_step_independent(pressurized):
    p, a, b = pressurized
    assert a.status == "converged" and a.residual <= 1e-9 * 1500.0
    # Newton to 1e-10 of the load scale at s = 1 from either path: same root to ~1e-12
    np.testing.assert_allclose(a.q, b.q, rtol=1e-8, atol=1e-12 * np.abs(a.q).max())
    assert np.abs(a.q).max() > 0.5 * H          # truly nonlinear (|w| ~ h)


def test_pressure_loads_only_odd_odd_modes_by_symmetry(plate, pressurized):
    _, a, _ = pressurized
    labels = plate.model.basis.labels
    w = {lab: q for lab, q in zip(labels, a.q) if lab.startswith("w")}
    scale = max(abs(v) for v in w.values())
    for lab, v in w.items():
        m, n = map(int, lab[1:].split(","))
        if m % 2 == 0 or n % 2 == 0:
            assert abs(v) <= 1e-12 * scale, lab


def test_tangent_stiffness_vs_finite_differences(plate, static, pressurized):
    p, a, _ = pressurized
    K = tangent_stiffness(plate, a.q, p, static=static)
    pv = np.concatenate([p, [1.0, 0.0]])
    h = 1e-7 * H
    Kfd = np.column_stack([-(static.f(0, a.q + h * e, pv) - static.f(0, a.q - h * e, pv)) / (2 * h)
                           for e in np.eye(len(a.q))])
    # central differences of a quartic polynomial: truncation ~h² |∂³|, rounding ~1e-16/h;
    # observed ~1e-9 relative to max|K|; assert 1e-6
    np.testing.assert_allclose(K, Kfd, atol=1e-6 * np.abs(K).max())
    np.testing.assert_allclose(K, K.T, atol=1e-10 * np.abs(K).max())


def test_divergence_reported_as_branch_point(plate, static):
    """With the mean flow above divergence, the continuation in Ū stops at the BP located
    where K_s + U² K1 is singular (computed here by a generalized eigenproblem)."""
    N = plate.model.n
    K0 = tangent_stiffness(plate, np.zeros(N), plate.params({"flow.U": 0.0}), 1.0, static)
    K1 = tangent_stiffness(plate, np.zeros(N), plate.params({"flow.U": 1.0}), 1.0, static) - K0
    mu = np.linalg.eigvals(np.linalg.solve(K0, -K1)).real
    U_div = 1.0 / math.sqrt(mu.max())
    p = plate.params({"flow.U": 10.0})
    st = static_state(plate, p, flow="mean", static=static)
    assert st.status == "branch_point"
    # BP located by the core to locate_tol in arclength: 1e-6 relative is ample
    assert st.flow_factor * 10.0 == pytest.approx(U_div, rel=1e-6)


def test_mean_flow_spectrum_is_hamiltonian(plate, static):
    """Undamped gyroscopic spectrum below divergence: ±λ, ±λ̄ pairs, purely imaginary."""
    p = plate.params({"flow.U": 3.0})
    st = static_state(plate, p, flow="mean", static=static)
    md = natural_modes(plate, st.q, p, flow="mean", static=static)
    ev = md.eigenvalues
    assert np.abs(ev.real).max() <= 1e-7 * np.abs(ev).max()
    np.testing.assert_allclose(np.sort(ev.imag), np.sort(-ev.imag), rtol=1e-9,
                               atol=1e-9 * np.abs(ev).max())
    assert not md.diverged


def test_modes_command_json(tmp_path):
    from casfsi.cli import main
    out = tmp_path / "m.json"
    assert main(["modes", "plate-pulsatile", "--set", "pressure.p_mean=800", "--n", "4",
                 "--json", str(out)]) == 0
    js = json.loads(out.read_text())
    assert js["case"] == "plate-pulsatile" and len(js["modes"]) == 4
    assert js["static"]["status"] == "converged" and js["parameters"]["pressure.p_mean"] == 800
    om = [m["omega"] for m in js["modes"]]
    assert om == sorted(om) and js["modes"][0]["dominant"] == "w1,1"
    assert js["modes"][0]["f_hz"] == pytest.approx(om[0] / (2 * math.pi), rel=1e-15)
    assert js["static"]["max_w_over_h"] > 0


def test_convergence_first_level_is_the_case_result(plate, static):
    from casfsi.analysis.convergence import convergence_study, refine_case, refine_m_list
    assert refine_m_list([2, 4, 6], 2) == [2, 4, 6, 8, 10, 12]
    assert refine_m_list([1, 3, 5, 7, 9, 11], 1.5) == [1, 3, 5, 7, 9, 11, 13, 15]
    from casfsi.case import load_case
    case = load_case("plate-pulsatile")
    finer = refine_case(case, 2, fields=("w",))
    assert finer.n_coordinates == 29 + 9
    r = convergence_study(case, factors=(1,), fields=("w",), n_modes=3)
    direct = run_modes(plate, n_modes=3)
    assert r["levels"][0]["lowest"] == [m["omega"] for m in direct["modes"]]


def test_mean_flow_modes_see_the_mean_velocity_not_u_at_t0():
    """A Fourier waveform with U(0) = Ū + 0.5 m/s gives the mean-flow modes of Ū itself.

    The gyroscopic matrix is taken at t = 0; without zeroing the harmonics it would see
    U(0) ≠ Ū (a 0.03 % shift on the Dacron graft, larger here). Reference: the same case with
    the harmonics removed, and the closed-form antisymmetry of G (docs/physics.md §4.2).
    """
    from casfsi.case import load_case
    from casfsi.analysis.modes import gyroscopic_matrix
    base = {"flow.waveform": "fourier", "flow.ratio": None, "flow.U": 4.0}
    case = load_case("plate-pulsatile")
    wavy = system_from_case(case.with_overrides({**base, "flow.a_v": [0.5], "flow.b_v": [0.2]}),
                            compile=False)
    flat = system_from_case(case.with_overrides({**base, "flow.a_v": [0.0], "flow.b_v": [0.0]}),
                            compile=False)
    q = np.zeros(flat.n_states // 2)
    G_w, G_f = gyroscopic_matrix(wavy, q), gyroscopic_matrix(flat, q)
    assert np.max(np.abs(G_f)) > 0
    np.testing.assert_allclose(G_w, G_f, rtol=0, atol=1e-12 * np.max(np.abs(G_f)))
    np.testing.assert_allclose(G_f, -G_f.T, atol=1e-12 * np.max(np.abs(G_f)))
    m_w = natural_modes(wavy, q, flow="mean")
    m_f = natural_modes(flat, q, flow="mean")
    np.testing.assert_allclose(m_w.omega, m_f.omega, rtol=1e-10)
