"""Walk (issue 18): add an elastic-foundation term with a runtime stiffness that is also a design
variable, touching only the term's file and the case schema.

Files touched to add the physics: **2** — ``casfsi/physics/foundation.py`` (new: the Winkler
term ½ k_f w², its parameter declaration ``structure.k_f`` in Pa/m, runtime, and its
registration as an extension term) and ``casfsi/case/structure.py`` (the schema key
``structure.k_f`` of a plate, validated ≥ 0). Nothing else: the parameter vector, the runtime
list, ``--set``, the design-variable list and the units derive from the declaration
(casfsi.physics.parameters), and the registry adds the term to every plate model.

Independent check: for the simply supported bay the w modes sin(mπx/a) sin(nπy/b) stay exact
modes and ω² = ω0² + k_f/(ρ h), with the closed-form ω0 = π²(m²/a² + n²/b²) √(D/(ρ h)),
D = E h³/(12(1 − ν²)) (Timoshenko & Woinowsky-Krieger, Theory of Plates and Shells, ch. 8).
"""
import argparse
import math

import numpy as np
import pytest

from casfsi import System
from casfsi.case import load_case

E, NU, RHO, H, A, B = 206e9, 0.3, 7850.0, 0.002, 1.0, 1.0
K_F = 4.0e5          # Pa/m: shifts ω² by k_f/(ρh) = 25.5 (rad/s)² (ω0,11 ≈ 30.6 rad/s)


def _case(k_f=K_F):
    """The packaged steel plate in vacuo (no fluid, steady flow, no damping), w modes only."""
    base = load_case("plate-pulsatile")
    raw = {k: v for k, v in base.raw.items() if k not in ("fluid",)}
    raw["structure"] = dict(raw["structure"], k_f=k_f)
    raw["basis"] = {"w": [{"m": [1, 2, 3], "n": [1, 2]}]}
    raw["flow"] = {"U": 0.0, "waveform": "steady", "Omega": 0.0}
    raw["damping"] = {"zeta": 0.0}
    return type(base).from_dict(raw)


def _omega0(m, n):
    D = E * H ** 3 / (12.0 * (1.0 - NU ** 2))
    return math.pi ** 2 * (m ** 2 / A ** 2 + n ** 2 / B ** 2) * math.sqrt(D / (RHO * H))


def _frequencies(system, p):
    """Linear frequencies (rad/s) at rest: eigenvalues ±iω of ∂f/∂x at x = 0."""
    lam = np.linalg.eigvals(system.dfdx(0.0, np.zeros(system.n_states), p))
    return np.sort(np.abs(lam.imag))[::2]


@pytest.fixture(scope="module")
def system():
    return System.from_case(_case(), compile=False)


def test_frequencies_follow_the_closed_form(system):
    assert "structure.k_f" in system.param_names
    labels = [lab for lab in system.labels if not lab.endswith("_dot")]
    expected = sorted(math.sqrt(_omega0(int(lab[1]), int(lab[3])) ** 2 + K_F / (RHO * H))
                      for lab in labels)
    got = _frequencies(system, system.defaults)
    np.testing.assert_allclose(got, expected, rtol=1e-9)


def test_stiffness_changes_at_runtime_without_rebuild(system):
    """The same compiled System at another k_f (what ``--set structure.k_f=...`` gives)."""
    for k_f in (0.0, 2.5e6):
        got = _frequencies(system, system.params({"structure.k_f": k_f}))
        expected = sorted(math.sqrt(_omega0(m, n) ** 2 + k_f / (RHO * H))
                          for m in (1, 2, 3) for n in (1, 2))
        np.testing.assert_allclose(got, expected, rtol=1e-9)


def test_set_option_reaches_the_parameter_vector(system, monkeypatch):
    """``--set structure.k_f=...`` through the CLI's helper: the value lands in p, the
    System is the one built (the case builder is asked once, the parameter is not a rebuild)."""
    from casfsi.commands import common
    case = _case()
    monkeypatch.setattr(common, "load_case_from_args", lambda a: case)
    monkeypatch.setattr(System, "_case_builder", staticmethod(lambda c, **kw: system))
    args = argparse.Namespace(case="foundation.toml", set=["structure.k_f=1.5e6"])
    _, built, p = common.system_from_args(args)
    assert built is system
    assert p[system.param_index("structure.k_f")] == 1.5e6
    assert system.units["structure.k_f"] == "Pa/m"


def test_design_variable_with_its_unit():
    from casfsi.optimize.variables import design_variables, valid_names
    from casfsi.physics.parameters import parameter_units
    case = _case()
    assert "structure.k_f" in valid_names(case)
    (dv,) = design_variables(case, ["structure.k_f"])
    assert dv.value == K_F and not dv.build_time
    assert parameter_units(case)["structure.k_f"] == "Pa/m"


def test_plates_without_the_key_are_unchanged():
    assert "structure.k_f" not in load_case("plate-pulsatile").runtime_parameters()
    with pytest.raises(Exception, match="structure.k_f"):
        _case(-1.0)
