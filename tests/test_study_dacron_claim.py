"""studies/dacron_pulsewave --claim 3: what the claim run confirms, against second methods.

* ``simulated_orbit`` on a Radau-node collocation problem (the L-stable nodes the 51-dof model
  needs for its stiff in-plane modes; it refused them before): the CVODES orbit sampled at the
  Radau node times solves the collocation equations — Newton from it moves it by no more than
  the discretization error (CVODES and collocation are independent routes to the same orbit).
* c0 = 3.6 m/s, ζ = 0.1 (the reference's "periodic and axisymmetric over the whole range"): on
  the claim basis (n = 0 and n = 2 coordinates), by CVODES alone, an n = 2 perturbation of the
  resonant response decays and the motion repeats after one period (slow: ≈ 4 min wall on the
  loaded 2-core machine, most of it the pulse-wave System build).
* the n ≠ 0 mask of the Floquet-vector shares counts the "_dot" velocity states with their
  coordinates.
"""

import numpy as np
import pytest

from casfsi.continuation import PeriodicProblem
from casfsi.continuation.collocation import newton
from studies import dacron_pulsewave as study


@pytest.fixture(scope="module")
def quick_no_wave():
    """The 6-dof quick basis without propagation (no pulse-wave terms: cheap to build)."""
    return study.Models(quick=True).system(study.INFINITE)


def test_simulated_orbit_accepts_radau_nodes(quick_no_wave):
    s = quick_no_wave
    p = s.params({"damping.zeta": 0.1})
    Om = 200.0                                     # rad/s, below ω1,0 ≈ 226.7 rad/s
    prob = PeriodicProblem(s, "flow.Omega", 16, 4, params=p, nodes="radau")
    tau = prob.node_times()
    assert not np.allclose(np.diff(tau), np.diff(tau)[0])   # Radau nodes are not uniform
    u0 = study.simulated_orbit(prob, s, p, Om, study.static_start(s, p), 1e-10)
    assert u0.size == prob.n
    u, ok, _ = newton(prob, u0.copy(), Om)
    assert ok
    X0, X = u0.reshape(-1, s.n_states), u.reshape(-1, s.n_states)
    scale = np.max(np.abs(X[:, :s.n_states // 2]), axis=0)
    # order-7 Radau IIA on 16 intervals: the collocation orbit within 1e-5 of CVODES
    err = np.max(np.abs(X0[:, :s.n_states // 2] - X[:, :s.n_states // 2]) / scale)
    assert err < 1e-5


@pytest.mark.slow
def test_slow_wave_orbit_at_resonance_is_periodic_and_axisymmetric():
    """c0 = 3.6 m/s, ζ = 0.1, Ω = ω1,0 on the claim basis (16 dof with the n = 2 group), by
    CVODES alone (no collocation): from the static state with 10⁻³ h in every n = 2 w, after
    60 forcing periods the n = 2 coordinates have decayed below 10⁻⁸ h and the motion repeats
    after one more period to 10⁻⁶ h — periodic and axisymmetric, as the reference states for
    c0 = 3.6 m/s (and as the claim's Ω runs find: no special point, all multipliers inside the
    unit circle)."""
    from casfsi.dynamics import IntegratorSettings, simulate
    s = study.Models(quick=False).system(3.6, study.CLAIM_BASIS)
    p = s.params({"damping.zeta": 0.1})
    w10 = study.static_and_frequencies(s)["omega_10"]
    pp = s.params({"flow.Omega": w10}, base=p)
    x0 = study.seeded_static_start(s, p)
    h = s.case.structure.h
    asym = study.asymmetric_labels(s)
    assert np.max(np.abs(x0[asym])) == pytest.approx(1e-3 * h)
    tr = simulate(s, x0, pp, periods=1, samples_per_period=32, transient=60,
                  settings=IntegratorSettings(rtol=1e-9, atol=1e-12))
    X = np.asarray(tr.x, float)
    nq = s.n_states // 2
    assert np.max(np.abs(X[:, asym[:nq].nonzero()[0]])) < 1e-8 * h
    assert np.max(np.abs(X[-1, :nq] - X[0, :nq])) < 1e-6 * h
    i10 = s.state_index("w1,0")
    assert 0.5 * (X[:, i10].max() - X[:, i10].min()) / h > 0.3     # at the resonance


def test_asymmetric_mask_counts_velocities_with_their_coordinates(quick_no_wave):
    s = quick_no_wave            # axisymmetric basis: no state is n ≠ 0, velocities included
    assert not study.asymmetric_labels(s).any()
    assert len(s.labels) == 12 and s.labels[6].endswith("_dot")
