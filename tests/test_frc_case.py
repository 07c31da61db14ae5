"""casfsi frc: the under-resolution of fast modes is reported, --inplane and --case-set."""
import json

import casadi as ca
import numpy as np
import pytest

from casfsi import System, cli
from casfsi.case import load_case
from casfsi.commands import frc


def forced_pair(omega_fast):
    """a'' + 0.1a' + a = F cos Ωt beside an unforced mode b'' + 2ζω b' + ω² b = 0 (ζ = 0.05):
    the eigenvalues of ∂f/∂x have moduli exactly 1 and ω (|−ζω ± iω√(1−ζ²)| = ω)."""
    x, p, t = ca.SX.sym("x", 4), ca.SX.sym("p", 2), ca.SX.sym("t")
    f = ca.vertcat(x[1], -0.1 * x[1] - x[0] + p[1] * ca.cos(p[0] * t),
                   x[3], -0.1 * omega_fast * x[3] - omega_fast ** 2 * x[2])
    return System.from_expr(f, x, p, t, param_names=["Omega", "F"], defaults=[1.0, 0.1],
                            labels=["a", "ad", "b", "bd"], forcing_parameter="Omega",
                            name=f"pair_{omega_fast:g}", compile=False)


@pytest.mark.parametrize("omega_fast", [1e3, 2.0])
def test_frc_reports_under_resolved_fast_modes(omega_fast, monkeypatch, tmp_path, capsys):
    sys_ = forced_pair(omega_fast)
    monkeypatch.setattr(frc, "response_system", lambda args: (None, sys_, sys_.defaults.copy()))
    path = tmp_path / "frc.json"
    ntst = 10
    rc = cli.main(["frc", "plate-pulsatile", "--param", "Omega", "--from", "1.0", "--to",
                   "1.1", "--amplitude-param", "F", "--ntst", str(ntst), "--max-steps", "4",
                   "--json", str(path)])
    out = capsys.readouterr().out
    assert rc == 0
    summ = json.loads(path.read_text())
    res = summ["resolution"]
    om = summ["branch"]["params"]["Omega"]
    # closed form: max|eig| · h · T = max(ω, 1) · (1/ntst) · 2π/Ω at the first and last point
    # (numpy eig of a 4x4: rounding); assert 1e-10 relative
    expected = [max(omega_fast, 1.0) * 2 * np.pi / (ntst * o) for o in (om[0], om[-1])]
    np.testing.assert_allclose(res["stiffness_ratio"], expected, rtol=1e-10)
    flagged = omega_fast > 100        # 628 > 4 flagged; 1.26 < 4 not
    assert res["under_resolved"] is flagged
    assert (res["flagged_points"] == res["points"] > 0) if flagged else res["flagged_points"] == 0
    assert ("WARNING" in out) is flagged
    assert any("--inplane quasi-static" in w for w in summ["warnings"]) is flagged


def test_case_set_parses_toml_values():
    assert frc.parse_case_set(["pressure.gradient_load = false", "structure.h=2e-3",
                               "flow.waveform='harmonic'"]) == {
        "pressure.gradient_load": False, "structure.h": 0.002, "flow.waveform": "harmonic"}
    with pytest.raises(frc.CommandError, match="TOML value"):
        frc.parse_case_set(["pressure.gradient_load=nope"])
    with pytest.raises(frc.CommandError, match="KEY=VALUE"):
        frc.parse_case_set(["pressure.gradient_load"])


def test_plate_frc_quasi_static_pd_points_are_floquet_crossings(tmp_path, capsys):
    """The documented plate run (module docstring of casfsi.commands.frc): the in-plane
    coordinates condensed, no gradient load, ntst 80. Resolved (no warning); the two PD
    points of the flat orbit are where the monodromy of the linearised System, integrated
    by CVODES (no collocation), has a multiplier −1."""
    from casfsi.continuation.floquet import monodromy_by_integration
    path = tmp_path / "frc.json"
    rc = cli.main(["frc", "plate-pulsatile", "--inplane", "quasi-static", "--case-set",
                   "pressure.gradient_load=false", "--set", "flow.U=6.806", "--set",
                   "flow.ratio=0.03", "--param", "flow.Omega", "--from", "8.3", "--to", "5.2",
                   "--ntst", "80", "--json", str(path)])
    out = capsys.readouterr().out
    assert rc == 0
    summ = json.loads(path.read_text())
    assert summ["inplane"] == "quasi-static" and summ["n_states"] == 18
    assert not summ["resolution"]["under_resolved"] and "WARNING" not in out
    assert summ["resolution"]["stiffness_ratio"][-1] < 4.0
    pds = [sp for sp in summ["special_points"] if sp["kind"] == "PD"]
    assert len(pds) == 2
    assert max(sp["amplitude"]["w1,1"] for sp in pds) < 1e-12   # the flat orbit
    s = System.from_case(load_case("plate-pulsatile", {"pressure.gradient_load": False}),
                         inplane="quasi-static")
    for sp in pds:
        om = sp["params"]["flow.Omega"]
        p = s.params({k: v for k, v in sp["params"].items() if k in s.param_names})
        Phi, _ = monodromy_by_integration(s, np.zeros(s.n_states), p, 2 * np.pi / om,
                                          tol=1e-11)
        mu = np.linalg.eigvals(Phi)
        # PD located by Brent to ~1e-11 in Ω with dμ/dΩ = O(1), collocation error of the
        # slow mode ~(h T ω1)^8 ≈ 1e-13, CVODES at 1e-11: measured |μ + 1| ≈ 1e-12; assert 1e-9
        assert np.min(np.abs(mu + 1.0)) < 1e-9, (om, mu)
