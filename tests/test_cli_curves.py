"""``casfsi frc example:NAME --curve KIND --param2 NAME --to2 VALUE`` and ``--torus``.

Light reference systems of :mod:`casfsi.dynamics.examples` (forced Duffing, forced van der
Pol), run through :func:`casfsi.cli.main`; the numbers are checked against independent
sources: the second fold of the one-parameter run, and a brute-force scipy integration.
"""
import json

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from casfsi.cli import main

DUFFING = ["frc", "example:duffing", "--param", "Omega", "--from", "0.5", "--to", "2",
           "--ntst", "20"]


def _run(argv, tmp_path, name="out.json"):
    path = tmp_path / name
    code = main(argv + ["--json", str(path)])
    return code, (json.loads(path.read_text()) if path.exists() else None)


def test_lp_curve_of_duffing_joins_the_two_folds(tmp_path):
    """x'' + 0.1x' + x + x³ = F cos Ωt, F = 0.1: the fold curve from the upper fold (first LP
    on the Ω branch) runs down in F through the cusp of cycles and back up to F = 0.1, where
    it must land on the other fold of the same one-parameter run (an independent located
    point) to 1e-8."""
    code, out = _run(DUFFING + ["--curve", "LP", "--param2", "F", "--to2", "0.05"], tmp_path)
    assert code == 0
    (c,) = out["curves"]
    assert set(c) == {"kind", "start", "params", "special_points", "status", "message"}
    assert c["kind"] == "LP" and set(c["params"]) == {"Omega", "F"}
    lps = sorted(sp["params"]["Omega"] for sp in out["special_points"] if sp["kind"] == "LP")
    assert len(lps) == 2
    assert c["start"]["Omega"] == pytest.approx(lps[1], abs=1e-12)
    assert c["start"]["F"] == pytest.approx(0.1, abs=1e-12)
    om, F = np.array(c["params"]["Omega"]), np.array(c["params"]["F"])
    assert len(om) == len(F) > 5
    assert F.min() >= 0.05 - 1e-12 and F.min() < 0.06
    assert abs(F[-1] - 0.1) < 1e-10 and abs(om[-1] - lps[0]) < 1e-8
    cpc = [sp for sp in c["special_points"] if sp["kind"] == "CPC"]
    assert len(cpc) == 1 and set(cpc[0]["params"]) == {"Omega", "F"}
    assert lps[0] > cpc[0]["params"]["Omega"] > 1.0 and 0.05 < cpc[0]["params"]["F"] < 0.1


def test_curve_without_such_point_is_a_no_start_entry(tmp_path):
    code, out = _run(DUFFING + ["--curve", "PD", "--param2", "F", "--to2", "0.2"], tmp_path)
    assert code == 0
    (c,) = out["curves"]
    assert c["status"] == "no_start" and "PD" in c["message"] and c["special_points"] == []


@pytest.mark.parametrize("extra, words", [
    (["--curve", "LP", "--param2", "nope", "--to2", "0.2"], ["--param2", "nope", "valid"]),
    (["--curve", "LP", "--param2", "F"], ["--curve", "--to2"]),
    (["--curve", "BP", "--param2", "F", "--to2", "0.2"], ["--curve BP", "--symmetry", "'xd'"]),
    (["--curve", "HB", "--param2", "F", "--to2", "0.2"], ["--curve", "invalid choice"]),
])
def test_bad_curve_options_are_one_line_errors(tmp_path, capsys, extra, words):
    code = main(DUFFING + extra)
    err = capsys.readouterr().err.strip()
    assert code == 2 and "\n" not in err
    for w in words:
        assert w in err


def _vdp(t, z, mu, F, Om):
    x, v = z
    return [v, mu * (1 - x * x) * v - x + F * np.cos(Om * t)]


def test_torus_from_the_tr_point_of_forced_van_der_pol(tmp_path):
    """x'' − 0.2(1 − x²)x' + x = 0.5 cos Ωt: the entrainment boundary TR at Ω ≈ 1.1545
    (as the library's torus tests find). The last circle is checked against a brute-force
    scipy integration (LSODA-independent of CVODES): stroboscopic iterates started on it stay
    on it (distance to the 64-point polygon < 1 % of its radius) and turn by the reported
    rotation number per forcing period (mean over 400 periods, ±1.5e-3 turns)."""
    code, out = _run(["frc", "example:van_der_pol", "--set", "F=0.5", "--param", "Omega",
                      "--from", "1.0", "--to", "1.3", "--ntst", "20", "--torus",
                      "--torus-steps", "6"], tmp_path)
    assert code == 0
    (tr,) = [sp for sp in out["special_points"] if sp["kind"] == "TR"]
    assert abs(tr["params"]["Omega"] - 1.1545) < 1e-3
    (t,) = out["tori"]
    assert t["start"]["Omega"] == pytest.approx(tr["params"]["Omega"], abs=1e-12)
    n = len(t["params"]["Omega"])
    assert n > 2 and len(t["rotation_number"]) == len(t["amplitude"]) == len(t["stable"]) == n
    assert t["status"] in ("max_steps", "left_range") and t["message"]
    assert len(t["circles"]) == 3
    rho = t["rotation_number"][-1]
    assert 0.0 <= rho <= 0.5
    last = t["circles"][-1]
    assert last["Omega"] == pytest.approx(t["params"]["Omega"][-1], abs=1e-12)
    ring = np.array(last["points"])
    centre = ring.mean(axis=0)
    radius = np.linalg.norm(ring - centre, axis=1).mean()
    Om = last["Omega"]
    T = 2 * np.pi / Om
    periods = 400
    sol = solve_ivp(_vdp, (0.0, periods * T), ring[0], args=(0.2, 0.5, Om), method="DOP853",
                    rtol=1e-11, atol=1e-13, t_eval=T * np.arange(periods + 1))
    pts = sol.y.T
    # distance of each iterate to the polygon of the computed circle
    a, b = ring, np.roll(ring, -1, axis=0)
    ab = b - a
    s = np.clip(np.einsum("ksd,sd->ks", pts[:, None, :] - a[None], ab)
                / np.einsum("sd,sd->s", ab, ab), 0.0, 1.0)
    dist = np.linalg.norm(pts[:, None, :] - (a[None] + s[..., None] * ab[None]), axis=2).min(1)
    assert dist.max() < 1e-2 * radius
    ang = np.unwrap(np.arctan2(pts[:, 1] - centre[1], pts[:, 0] - centre[0]))
    turns = abs(ang[-1] - ang[0]) / (2 * np.pi) / periods
    turns = min(turns % 1.0, 1.0 - turns % 1.0)
    assert abs(turns - rho) < 1.5e-3


def test_tr_curve_of_van_der_pol_passes_through_a_second_run(tmp_path):
    """The Neimark–Sacker curve from the TR point at F = 0.5, continued in (Ω, F) down to
    F = 0.3, ends on the TR point that a separate one-parameter run at F = 0.3 locates
    (independent Newton/location), to 1e-8."""
    vdp = ["frc", "example:van_der_pol", "--param", "Omega", "--from", "1.05", "--to", "1.2",
           "--ntst", "20"]
    code, out = _run(vdp + ["--set", "F=0.5", "--curve", "TR", "--param2", "F",
                            "--to2", "0.3"], tmp_path, "curve.json")
    assert code == 0
    (c,) = out["curves"]
    assert c["kind"] == "TR" and c["status"] == "left_range"
    assert c["start"]["F"] == pytest.approx(0.5, abs=1e-12)
    assert abs(c["params"]["F"][-1] - 0.3) < 1e-9
    code, single = _run(vdp + ["--set", "F=0.3"], tmp_path, "single.json")
    assert code == 0
    (tr,) = [sp for sp in single["special_points"] if sp["kind"] == "TR"]
    assert abs(c["params"]["Omega"][-1] - tr["params"]["Omega"]) < 1e-8
