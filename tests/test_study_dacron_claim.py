"""studies/dacron_pulsewave --claim 3: what the claim run confirms, against second methods.

* ``simulated_orbit`` on a Radau-node collocation problem (the L-stable nodes the 51-dof model
  needs for its stiff in-plane modes; it refused them before): the CVODES orbit sampled at the
  Radau node times solves the collocation equations — Newton from it moves it by no more than
  the discretization error (CVODES and collocation are independent routes to the same orbit).
* c0 = 3.6 m/s, ζ = 0.1 (the reference's "periodic and axisymmetric over the whole range"): on
  the claim basis (n = 0 and n = 2 coordinates) the orbit at the resonance is stable with every
  Floquet multiplier inside the unit circle, by CVODES monodromy (variational equations,
  :func:`casfsi.continuation.floquet.monodromy_by_integration`), and an n = 2 perturbation of
  the orbit decays under a direct CVODES integration.
"""
import math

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
def test_slow_wave_orbit_at_resonance_is_stable_and_axisymmetric():
    """c0 = 3.6 m/s, ζ = 0.1, Ω = ω1,0 on the claim basis (16 dof with the n = 2 group): the
    CVODES monodromy of the steady orbit has every multiplier inside the unit circle, its
    n = 0 → n = 2 block vanishes (the axisymmetric orbit cannot feed the n = 2 modes at
    linear order) and the n = 2 block alone is contracting: the response stays periodic and
    axisymmetric (the reference's statement for c0 = 3.6 m/s)."""
    from casfsi.continuation.floquet import monodromy_by_integration
    from casfsi.dynamics import IntegratorSettings, simulate
    s = study.Models(quick=False).system(3.6, study.CLAIM_BASIS)
    p = s.params({"damping.zeta": 0.1})
    w10 = study.static_and_frequencies(s)["omega_10"]
    pp = s.params({"flow.Omega": w10}, base=p)
    x0 = study.seeded_static_start(s, p)
    tr = simulate(s, x0, pp, periods=1, samples_per_period=1, transient=60,
                  settings=IntegratorSettings(rtol=1e-10, atol=1e-13))
    T = 2 * math.pi / w10
    xs = np.asarray(tr.x[0], float)
    Phi, xT = monodromy_by_integration(s, xs, pp, T, t0=float(tr.t[0]), tol=1e-10)
    h = s.case.structure.h
    assert np.max(np.abs(xT - xs)[:s.n_states // 2]) < 1e-6 * h     # on the periodic orbit
    asym = study.asymmetric_labels(s)
    assert np.max(np.abs(xs[asym])) < 1e-7 * h                      # the n = 2 seed decayed
    assert np.max(np.abs(Phi[np.ix_(asym, ~asym)])) < 1e-8 * np.max(np.abs(Phi))
    mu = np.linalg.eigvals(Phi)
    mu2 = np.linalg.eigvals(Phi[np.ix_(asym, asym)])
    assert np.max(np.abs(mu)) < 0.95 and np.max(np.abs(mu2)) < 0.95
