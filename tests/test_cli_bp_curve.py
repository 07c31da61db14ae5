"""``casfsi frc example:z2_parametric --curve BP --symmetry y,w``: the pitchfork curve of a
symmetric periodic orbit through the command line.

x'' + 0.1x' + 4x + 0.5x³ = F cos Ωt, y'' + 0.04y' + (1 + x)y + y³ = 0 is equivariant under
(y, w) ↦ (−y, −w). Independent reference: the symmetric orbit (y ≡ 0) by scipy shooting
(solve_ivp DOP853 + fsolve) at each (Ω, F) of the JSON curve, and the monodromy matrix of the
odd block y'' + 0.04y' + (1 + x(t))y = 0 along it, whose multiplier nearest +1 must be +1.
"""
import json

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.optimize import fsolve

from casfsi.cli import main
from casfsi.commands import schema as S

ODE = dict(method="DOP853", rtol=1e-13, atol=1e-14)
Z1, GAMMA, ZETA, KAPPA = 0.05, 1.0, 0.02, 0.5          # the example's defaults
Z2 = ["frc", "example:z2_parametric", "--param", "Omega", "--from", "0.85", "--to", "1.1",
      "--ntst", "30", "--ds-max", "0.02"]


def _even_orbit(Om, F):
    """x(0), v(0) of the T-periodic Duffing response (the y ≡ 0 orbit) by shooting."""
    T = 2 * np.pi / Om

    def rhs(t, s):
        return [s[1], -2 * Z1 * s[1] - 4 * s[0] - KAPPA * s[0] ** 3 + F * np.cos(Om * t)]

    def res(s0):
        return solve_ivp(rhs, (0, T), s0, **ODE).y[:, -1] - s0
    return fsolve(res, [F / (4 - Om ** 2), 0.0], xtol=1e-13)


def _odd_multipliers(Om, F):
    """Floquet multipliers of the odd block (y, w) along the symmetric orbit at (Ω, F)."""
    T = 2 * np.pi / Om

    def rhs(t, s):
        x, v, y1, w1, y2, w2 = s
        k = 1 + GAMMA * x
        return [v, -2 * Z1 * v - 4 * x - KAPPA * x ** 3 + F * np.cos(Om * t),
                w1, -2 * ZETA * w1 - k * y1, w2, -2 * ZETA * w2 - k * y2]
    y = solve_ivp(rhs, (0, T), [*_even_orbit(Om, F), 1, 0, 0, 1], **ODE).y[:, -1]
    return np.linalg.eigvals(np.array([[y[2], y[4]], [y[3], y[5]]]))


@pytest.fixture(scope="module")
def bp_run(tmp_path_factory):
    path = tmp_path_factory.mktemp("bp") / "bp.json"
    code = main(Z2 + ["--curve", "BP", "--param2", "F", "--to2", "1.0", "--symmetry", "y,w",
                      "--json", str(path), "--quiet"])
    return code, json.loads(path.read_text())


def test_bp_curve_keeps_the_odd_multiplier_at_plus_one(bp_run):
    code, out = bp_run
    assert code == 0
    assert not S.validate(out, S.SCHEMAS["frc"])
    bps = sorted(sp["params"]["Omega"] for sp in out["special_points"] if sp["kind"] == "BP")
    assert len(bps) == 2
    (c,) = out["curves"]
    assert c["kind"] == "BP" and c["symmetry"] == ["y", "w"]
    assert c["start"] == {"Omega": pytest.approx(bps[0], abs=1e-12), "F": 2.0}
    om, F = np.array(c["params"]["Omega"]), np.array(c["params"]["F"])
    # round the tip of the +1 tongue and back up to F = 2 on its other boundary, which is the
    # second BP of the one-parameter run (located independently)
    assert c["status"] == "left_range" and 1.0 < F.min() < 1.5
    assert abs(F[-1] - 2.0) < 1e-10 and abs(om[-1] - bps[1]) < 1e-8
    worst = 0.0
    for k in sorted({*range(0, len(om), 12), int(np.argmin(F)), len(om) - 1}):
        mu = _odd_multipliers(om[k], F[k])
        worst = max(worst, float(np.min(np.abs(mu - 1.0))))
    assert worst < 1e-7     # measured 7.6e-11 (ntst 30, ncol 4, 11 points)


@pytest.mark.parametrize("extra, words", [
    (["--curve", "BP", "--param2", "F", "--to2", "1"], ["--curve BP", "--symmetry", "'y'"]),
    (["--curve", "BP", "--param2", "F", "--to2", "1", "--symmetry", "y,q"],
     ["--symmetry", "q", "valid", "'w'"]),
    (["--curve", "LP", "--param2", "F", "--to2", "1", "--symmetry", "y,w"],
     ["--symmetry", "--curve BP only"]),
    (["--curve", "BP", "--param2", "F", "--to2", "1", "--symmetry", "x,v,y,w"],
     ["--symmetry", "every state"]),
])
def test_bad_symmetry_options_are_one_line_errors(capsys, extra, words):
    code = main(Z2 + extra)
    err = capsys.readouterr().err.strip()
    assert code == 2 and "\n" not in err and err.startswith("casfsi: error:")
    for w in words:
        assert w in err
