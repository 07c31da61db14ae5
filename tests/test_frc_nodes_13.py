"""``casfsi frc --nodes radau``: Radau IIA collocation from the CLI (issue 13 item 6: the
L-stable nodes that give strongly damped fast modes multipliers near 0, tested on the stiff
embedded chain in tests/test_stiff_tr.py, reachable without writing Python).

Reference: the closed-form steady state of the damped linear oscillator
x'' + 2ζω₀x' + ω₀²x = F cos Ωt (example:linear_oscillator: ζ = 0.1, ω₀ = 2 rad/s, F = 0.5),
amplitude F/√((ω₀² − Ω²)² + (2ζω₀Ω)²), and its Floquet multipliers exp((−ζω₀ ± iω₀√(1−ζ²))T).
"""
import json

import numpy as np
import pytest

from casfsi.cli import main
from casfsi.continuation.branch import Branch

ZETA, W0, F = 0.1, 2.0, 0.5
ARGV = ["frc", "example:linear_oscillator", "--param", "Omega", "--from", "1.0", "--to", "3.0",
        "--ntst", "20", "--max-steps", "200", "--quiet"]


def _state_at_zero(om):
    """(x, x') at t = 0 of the steady state Re[F e^{iΩt} / D], D = ω₀² − Ω² + 2iζω₀Ω."""
    resp = F / (W0 ** 2 - om ** 2 + 2j * ZETA * W0 * om)
    return np.stack([resp.real, (1j * om * resp).real], axis=-1)


def test_radau_nodes_from_the_cli_give_the_closed_form_response(tmp_path):
    path, ck = tmp_path / "frc.json", tmp_path / "frc.npz"
    assert main(ARGV + ["--nodes", "radau", "--json", str(path), "--checkpoint", str(ck)]) == 0
    js = json.loads(path.read_text())
    assert "nodes=radau" in js["method"] and js["status"] == "left_range"
    om = np.array(js["branch"]["params"]["Omega"])
    assert om.size > 10 and om[-1] == pytest.approx(3.0, abs=1e-12)
    br = Branch.load(ck)
    assert br.problem_description["nodes"] == "radau"
    # the orbit's first node is t = 0: the closed-form steady state there, at every point
    lam = np.array([pt.lam for pt in br.points])
    np.testing.assert_allclose(lam, om, rtol=0, atol=1e-14)
    X0 = np.array([pt.u[:2] for pt in br.points])
    np.testing.assert_allclose(X0, _state_at_zero(lam), rtol=0, atol=1e-8)  # 2.5e-9 (order 7)
    # multipliers of the linear oscillator (no fast modes here): closed form to 1e-8
    pt = br.points[len(br.points) // 2]
    T = 2 * np.pi / pt.lam
    ref = np.exp((-ZETA * W0 + np.array([1j, -1j]) * W0 * np.sqrt(1 - ZETA ** 2)) * T)
    mu = np.asarray(pt.stability.values)
    assert np.max(np.min(np.abs(mu[:, None] - ref[None, :]), axis=1)) < 1e-8


def test_resume_with_other_nodes_is_a_one_line_error(tmp_path, capsys):
    ck = tmp_path / "frc.npz"
    assert main(ARGV + ["--nodes", "radau", "--checkpoint", str(ck)]) == 0
    capsys.readouterr()
    code = main(ARGV + ["--resume", str(ck)])
    err = capsys.readouterr().err.strip()
    assert code == 2 and "\n" not in err and "--nodes equispaced" in err and "radau" in err
