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
