"""Design against resonance (casfsi.optimize.resonance) on the forced Duffing oscillator.

x'' + 2ζx' + x + x³ = 0.1 cos Ωt. "The peak of the frequency response" is the maximum over the
whole response curve of the max-over-period amplitude of x. The NLP (peak orbit with Ω free,
first-order peak conditions, ζ a design variable) must give the ζ at which the peak equals the
bound found by a bracketing root search over independent continuation runs (each peak
located by Brent on Ω over Newton re-solves); the exact gradients must equal central
differences of independent re-solves.
"""
import numpy as np
import pytest

from casfsi.continuation.collocation import newton
from casfsi.continuation.core import ContinuationSettings
from casfsi.dynamics.examples import duffing
from casfsi.optimize.resonance import (ResonanceDesign, dense_amplitude, design_by_bisection,
                                       peak_by_continuation)

SETTINGS = ContinuationSettings(ds=0.02, ds_max=0.05, max_steps=4000, detect=frozenset())
BOUND = 0.6


@pytest.fixture(scope="module")
def system():
    return duffing(zeta=0.05, F=0.1)


@pytest.fixture(scope="module")
def peak_design(system):
    rd = ResonanceDesign(system, {"zeta": (0.01, 0.3)}, "x", peak=(1.0, 2.0), ntst=40)
    rd.start(amplitude_param="F")
    return rd


@pytest.fixture(scope="module")
def zeta_by_bisection(system):
    """(ζ, runs): the damping at which the peak equals BOUND, by Brent's method over
    independent continuation runs (each peak by Brent on Ω), not by the NLP."""
    zeta_bis, runs, _ = design_by_bisection(system, "zeta", (0.05, 0.12), BOUND, (0.9, 1.6),
                                            "x", settings=SETTINGS)
    return zeta_bis, runs


def test_peak_design_matches_bisection_over_continuation_runs(system, peak_design,
                                                              zeta_by_bisection):
    res = peak_design.solve(("minimize", "zeta"), max_amplitude=BOUND, print_level=0)
    assert res.success, res.message
    zeta_nlp = res.design["zeta"]
    (peak,) = res.amplitudes
    assert peak["amplitude"] == pytest.approx(BOUND, rel=1e-9)   # the bound is active
    zeta_bis, runs = zeta_by_bisection
    assert abs(zeta_nlp - zeta_bis) <= 1e-6 * zeta_bis
    w_bis = [w for z, w, a in runs if abs(z - zeta_bis) < 1e-9][0]
    assert peak["omega"] == pytest.approx(w_bis, rel=1e-6)
    assert len(res.history["zeta"]) == res.iterations + 1         # one entry per iterate
    assert res.history["zeta"][0] == pytest.approx(0.05)


def test_peak_gradient_matches_independent_re_solves(system, peak_design):
    (a,), ((g,),) = peak_design.amplitude_gradient()
    w0, a0 = peak_by_continuation(system, system.params(None), (0.9, 1.6), "x",
                                  settings=SETTINGS)
    assert a == pytest.approx(a0, rel=1e-9)
    h = 1e-5
    ap = peak_by_continuation(system, system.params({"zeta": 0.05 + h}), (0.9, 1.6), "x",
                              settings=SETTINGS)[1]
    am = peak_by_continuation(system, system.params({"zeta": 0.05 - h}), (0.9, 1.6), "x",
                              settings=SETTINGS)[1]
    assert g == pytest.approx((ap - am) / (2 * h), rel=1e-6)
    assert g < 0.0


def _offset_duffing():
    """x'' + 2ζx' + αx + x³ = 0.2 + 0.1 cos Ωt (orbits not symmetric about 0)."""
    import casadi as ca
    from casfsi import System
    x, p, t = ca.SX.sym("x", 2), ca.SX.sym("p", 3), ca.SX.sym("t")
    f = ca.vertcat(x[1], -2 * p[0] * x[1] - p[1] * x[0] - x[0] ** 3 + 0.2
                   + 0.1 * ca.cos(p[2] * t))
    return System.from_expr(f, x, p, t, param_names=["zeta", "alpha", "Omega"],
                            defaults=[0.05, 1.0, 1.0], labels=["x", "xd"],
                            forcing_parameter="Omega", name="offset_duffing")


@pytest.mark.parametrize("measure", ["max", "half-range"])
def test_band_orbit_gradients_match_independent_re_solves(system, measure):
    """Two design variables (ζ, α), band orbits at fixed Ω: d(node amplitude)/dd vs FD of
    Newton re-solves with the compiled kernels (max |x| or (max x − min x)/2; a static
    force 0.2 makes the two differ)."""
    sysb = _offset_duffing()
    rd = ResonanceDesign(sysb, ["zeta", "alpha"], "x", omegas=[0.9, 1.1], ntst=30,
                         measure=measure)
    rd.start(x_rest=np.zeros(2))
    amps, grads = rd.amplitude_gradient()
    a = rd.prob.states(rd.orbits[0].u)[:, 0]
    assert np.max(a) > 0.1 - np.min(a)            # asymmetric: the measures differ
    for k, orb in enumerate(rd.orbits):
        for j, name in enumerate(("zeta", "alpha")):
            h = 1e-6
            vals = []
            for sgn in (1, -1):
                p = sysb.params({name: sysb.defaults[sysb.param_index(name)] + sgn * h})
                prob = rd.prob.with_mesh(params=p)
                u, ok, _ = newton(prob, orb.u, orb.omega, tol=1e-13)
                assert ok
                x = prob.states(u)[:, 0]
                vals.append(np.max(np.abs(x)) if measure == "max"
                            else 0.5 * (np.max(x) - np.min(x)))
            assert grads[k, j] == pytest.approx((vals[0] - vals[1]) / (2 * h), rel=1e-6)


def test_minimize_largest_band_amplitude_ends_on_the_bound(system):
    """min over α ∈ [1, 1.5] of the largest amplitude at Ω = 0.9, 1.0 (below resonance: a
    stiffer oscillator responds less): the optimum is the upper bound, its amplitude the
    re-solved one there."""
    rd = ResonanceDesign(system, {"alpha": (1.0, 1.5)}, "x", omegas=[0.9, 1.0], ntst=30)
    rd.start(x_rest=np.zeros(2))
    res = rd.solve("amplitude", print_level=0)
    assert res.success, res.message
    assert res.design["alpha"] == pytest.approx(1.5, abs=1e-7)
    prob = rd.prob.with_mesh(params=system.params({"alpha": 1.5}))
    u, ok, _ = newton(prob, res.orbits[1], 1.0, tol=1e-12)
    a_re = np.max(np.abs(prob.states(u)[:, 0]))
    assert res.objective * max(res.amplitudes_start) == pytest.approx(a_re, rel=1e-7)
    assert res.amplitudes[1]["amplitude"] >= res.amplitudes[1]["amplitude_nodes"] - 1e-12
    assert dense_amplitude(prob, np.array([1.0, 0.0]), u) == pytest.approx(
        res.amplitudes[1]["amplitude"], rel=1e-8)


def test_warm_start_from_a_saved_frequency_response(system, tmp_path, zeta_by_bisection):
    """Orbits taken from a saved continuation branch (same mesh) give the design of the
    bracketing search over independent continuation runs."""
    from casfsi.continuation.branch import Branch
    from casfsi.continuation.periodic import frequency_response
    fr = frequency_response(system, 1.0, 1.5, amplitude_param="F", ntst=40, settings=SETTINGS)
    path = fr.branch.save(tmp_path / "frc.npz")
    rd = ResonanceDesign(system, {"zeta": (0.01, 0.3)}, "x", peak=(1.0, 1.5), ntst=40)
    rd.start(branch=Branch.load(path))
    res = rd.solve(("minimize", "zeta"), max_amplitude=BOUND, print_level=0)
    assert res.success
    # the NLP's tolerances and the peak location by Brent on Ω bound the agreement with the
    # bracketing search: 1e-6 relative, as for the cold start
    assert res.design["zeta"] == pytest.approx(zeta_by_bisection[0], rel=1e-6)
    bad = ResonanceDesign(system, ["zeta"], "x", omegas=[1.2], ntst=30)
    with pytest.raises(ValueError, match="same ntst"):
        bad.start(branch=Branch.load(path))


def test_stiffness_design_matches_bisection(system):
    """The linear stiffness α that brings the peak down to the bound (the peak moves to
    higher Ω with α): NLP vs bracketing search over continuation runs."""
    rd = ResonanceDesign(system, {"alpha": (1.0, 5.0)}, "x", peak=(1.0, 2.5), ntst=40)
    rd.start(amplitude_param="F")
    res = rd.solve(("minimize", "alpha"), max_amplitude=BOUND, print_level=0)
    assert res.success, res.message
    alpha_bis, _, _ = design_by_bisection(system, "alpha", (1.5, 4.0), BOUND, (1.0, 2.5), "x",
                                          settings=SETTINGS)
    assert abs(res.design["alpha"] - alpha_bis) <= 1e-6 * alpha_bis
