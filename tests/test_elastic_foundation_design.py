"""Walk (issue 18), the design half: the Winkler foundation's stiffness ``structure.k_f`` used as
a design variable, with no file touched beyond the walk's two (``casfsi/physics/foundation.py``,
``casfsi/case/structure.py``; see tests/test_walk_elastic_foundation.py for the runtime half).

Files touched for this half: **0** — the design-variable list, the System's symbolic parameter,
its exact ∂f/∂p and the identification NLP (:mod:`casfsi.optimize.identify`) all derive from
the term's one declaration.

Independent checks (simply supported bay, w modes sin(mπx/a) sin(nπy/b), Timoshenko &
Woinowsky-Krieger, *Theory of Plates and Shells*, ch. 8): the foundation adds k_f ∫φ² dA to
each modal stiffness and the mass is ρh ∫φ² dA, so

* ∂f/∂k_f is −q/(ρ h) in the velocity rows and 0 in the displacement rows, at any state
  (the foundation is linear in w, the other terms do not depend on k_f);
* ω² = ω0² + k_f/(ρ h): frequencies written here from that closed form at a "true" k_f
  identify k_f (the NLP starts from the case's value).
"""
import math

import numpy as np
import pytest

from casfsi import System

from test_walk_elastic_foundation import H, K_F, RHO, _case, _omega0

K_TRUE = 1.5e6          # Pa/m, the stiffness the synthetic frequencies are written with


@pytest.fixture(scope="module")
def design_system():
    return System.from_case(_case(), design=["structure.k_f"], compile=False)


def test_design_variable_of_the_system(design_system):
    (dv,) = design_system.design
    assert dv.name == "structure.k_f" and dv.value == K_F and not dv.build_time
    assert design_system.defaults[design_system.param_index("structure.k_f")] == K_F
    assert design_system.units["structure.k_f"] == "Pa/m"


def test_exact_parameter_derivative_is_the_closed_form(design_system):
    s = design_system
    n = s.n_states // 2
    rng = np.random.default_rng(7)
    x = np.concatenate([1e-3 * rng.standard_normal(n), 1e-2 * rng.standard_normal(n)])
    col = s.dfdp(0.0, x, s.defaults)[:, s.param_index("structure.k_f")]
    np.testing.assert_array_equal(col[:n], 0.0)
    # modal mass and stiffness share ∫φ² dA: the ratio is exact to rounding
    np.testing.assert_allclose(col[n:], -x[:n] / (RHO * H), rtol=1e-12, atol=0.0)


def test_stiffness_identified_from_closed_form_frequencies(design_system):
    from casfsi.optimize.identify import Identification
    modes = ((1, 1), (2, 2), (3, 1))       # non-degenerate in the basis m ≤ 3, n ≤ 2 (a = b)
    data = {"sigma_rel": 0.01, "mode": [
        {"label": f"w{m},{n}",
         "f_hz": math.sqrt(_omega0(m, n) ** 2 + K_TRUE / (RHO * H)) / (2.0 * math.pi)}
        for m, n in modes]}
    res = Identification(design_system, data).solve()
    assert res.status == "Solve_Succeeded", res.status
    assert res.check["dominant"] == [f"w{m},{n}" for m, n in modes]
    # the data are exact: IPOPT at tol 1e-12 and the 1e-10 regularization toward the start
    # (bias ~1e-10 relative); measured 2e-13: assert 1e-8
    assert res.design["structure.k_f"] == pytest.approx(K_TRUE, rel=1e-8)
