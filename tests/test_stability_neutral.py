"""Neutral Floquet multipliers: |μ| − 1 within the accuracy estimate is not instability.

Independent facts: at a fold (LP) of forced periodic orbits one multiplier is exactly +1 and
the other multipliers of the stable/saddle pair stay inside; the rule itself on hand-made
multiplier sets (a fold with μ = 1 + 1e-12 is neutral, μ = 1.001 is unstable).
"""
import casadi as ca
import numpy as np
import pytest

from casfsi import System
from casfsi.continuation import ContinuationSettings, floquet
from casfsi.continuation.periodic import frequency_response


@pytest.mark.parametrize("autonomous", [False, True])
def test_rule_on_hand_made_multipliers(autonomous):
    triv = [1.0 + 1e-13] if autonomous else []         # trivial multiplier (closest to 1)
    st = floquet.classify(np.array(triv + [-1.0 - 1e-12, 0.5]), autonomous, tol=1e-6)
    assert st.stable and st.n_unstable == 0
    assert any("neutral" in w and "1.0e-12" in w for w in st.warnings)
    st = floquet.classify(np.array(triv + [1.001, 0.5]), autonomous, tol=1e-6)
    assert st.n_unstable == 1 and not any("neutral" in w for w in st.warnings)
    st = floquet.classify(np.array(triv + [1.0 - 1e-12, -1.0 - 1e-13]), autonomous, tol=1e-6)
    assert st.stable and sum("neutral" in w for w in st.warnings) == 1   # only |μ| > 1 noted


def test_autonomous_accuracy_is_at_least_the_trivial_offset():
    # trivial μ off by 1e-4 (under-resolved): a PD-like −1 − 5e-5 is within that accuracy
    st = floquet.classify(np.array([1.0 - 1e-4, -1.0 - 5e-5, 0.2]), True, tol=1e-6)
    assert st.stable and any("trivial" in w for w in st.warnings)
    assert any("neutral" in w for w in st.warnings)
    st = floquet.classify(np.array([1.0 - 1e-4, -1.0 - 5e-4, 0.2]), True, tol=1e-6)
    assert st.n_unstable == 1


def test_duffing_folds_are_neutral_not_unstable():
    x, t = ca.SX.sym("x", 2), ca.SX.sym("t")
    p = ca.SX.sym("p", 4)
    zeta, alpha, F, Om = ca.vertsplit(p)
    f = ca.vertcat(x[1], -2 * zeta * x[1] - x[0] - alpha * x[0] ** 3 + F * ca.cos(Om * t))
    s = System.from_expr(f, x, p, t, param_names=["zeta", "alpha", "F", "Omega"],
                         defaults=[0.05, 1.0, 0.3, 0.6], forcing_parameter="Omega",
                         compile=False)
    fr = frequency_response(s, 0.6, 2.0, amplitude_param="F", ntst=40, ncol=4, compile=False,
                            settings=ContinuationSettings(ds=0.01, ds_max=0.05, max_steps=2000))
    lps = [sp for sp in fr.branch.special if sp.kind.name == "LP"]
    assert len(lps) == 2                                   # hardening response: two folds
    for sp in lps:
        mod = np.sort(np.abs(sp.point.stability.values))
        assert mod[-1] == pytest.approx(1.0, abs=1e-6)      # the fold multiplier μ = +1
        assert mod[0] < 0.9                                 # the other one damped
        assert sp.point.stability.n_unstable == 0 and sp.point.stability.stable
