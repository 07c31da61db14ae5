"""Stability charts (:mod:`casfsi.charts`, ``casfsi chart``) on the Mathieu–Duffing tongue.

x'' + 2ζx' + (1 + ε cos Ωt) x + x³ = 0, ζ = 0.05: the trivial orbit x = 0 loses stability
by period doubling inside the principal parametric-resonance tongue around Ω = 2. The PD
curve continued from the first PD point of the Ω run at ε = 0.8 goes down to the tongue's
tip and back up to the second PD point; the chart fills its inside. Independent source: the
monodromy matrix of the linear Mathieu equation (the variational equation of x = 0)
integrated by scipy, max |μ| > 1 meaning unstable.
"""
import json

import matplotlib
import numpy as np
import pytest
from scipy.integrate import solve_ivp

matplotlib.use("Agg")

from casfsi.charts import (curve_record, samples_from_branch, stability_chart,  # noqa: E402
                           unstable_region)
from casfsi.cli import main  # noqa: E402

ZETA = 0.05


@pytest.fixture(scope="module")
def tongue():
    from casfsi.continuation import continue_curve
    from casfsi.continuation.core import ContinuationSettings
    from casfsi.continuation.periodic import frequency_response
    from studies.benchmarks._common import oscillator
    system = oscillator("mathieu_duffing", zeta=ZETA, F=0.0, eps=0.8, Omega=1.5)
    st = ContinuationSettings(ds=0.01, ds_max=0.05, max_steps=400, newton_tol=1e-10)
    fr = frequency_response(system, 1.5, 2.6, amplitude=0.0, ntst=20, ncol=4, settings=st)
    pds = fr.branch.of_kind("PD")
    assert len(pds) == 2
    cv = continue_curve(fr.branch, pds[0], "eps", to=0.1, settings=st, problem=fr.problem)
    return fr.branch, pds, curve_record(cv), cv


def mathieu_max_multiplier(Om, eps, zeta=ZETA):
    """max |μ| of the monodromy of x'' + 2ζx' + (1 + ε cos Ωt) x = 0 (scipy DOP853)."""
    def f(t, z):
        x, v = z[:2], z[2:]
        return np.concatenate([v, -2 * zeta * v - (1 + eps * np.cos(Om * t)) * x])
    sol = solve_ivp(f, (0.0, 2 * np.pi / Om), [1.0, 0.0, 0.0, 1.0], method="DOP853",
                    rtol=1e-11, atol=1e-13)
    M = sol.y[:, -1].reshape(2, 2).T
    return np.max(np.abs(np.linalg.eigvals(M)))


def test_pd_curve_closes_the_tongue(tongue):
    branch, pds, c, _ = tongue
    assert c["kind"] == "PD" and c["status"] == "left_range"
    om, eps = np.array(c["params"]["Omega"]), np.array(c["params"]["eps"])
    # back at ε = 0.8 on the other PD point of the one-parameter run
    assert abs(eps[-1] - 0.8) < 1e-10 and abs(om[-1] - pds[1].lam) < 1e-8
    # the tip: first-order Mathieu theory gives ε_c = 4ζ = 0.2 at Ω = 2
    tip = np.argmin(eps)
    assert abs(eps[tip] - 4 * ZETA) < 5e-3 and abs(om[tip] - 2.0) < 2e-2
    # every curve point is a multiplier −1 crossing of the linear Mathieu equation
    for k in range(0, len(om), 3):
        assert abs(mathieu_max_multiplier(om[k], eps[k]) - 1.0) < 1e-8


def test_filled_region_matches_scipy_monodromy(tongue):
    branch, pds, c, _ = tongue
    chart = stability_chart([c], samples=samples_from_branch(branch, "Omega", "eps"))
    region = chart.region
    assert region is not None and region.unstable.any()
    assert chart.ax.collections, "no filled region drawn"
    assert chart.ax.get_xlabel() == "Ω (rad/s)" and chart.ax.get_ylabel() == "eps (–)"
    assert "PD curve" in [t.get_text() for t in chart.ax.get_legend().get_texts()]
    # a point known unstable (inside the tongue) and stable ones (below the tip, outside)
    assert mathieu_max_multiplier(2.0, 0.5) > 1.0 and region.contains(2.0, 0.5)
    for om, eps in ((2.0, 0.15), (1.7, 0.3), (2.3, 0.3)):
        assert mathieu_max_multiplier(om, eps) < 1.0 and not region.contains(om, eps)
    # random points away from the curve: the fill agrees with the monodromy everywhere
    rng = np.random.default_rng(3)
    om_c, eps_c = np.array(c["params"]["Omega"]), np.array(c["params"]["eps"])
    checked = 0
    for om, eps in zip(rng.uniform(om_c.min(), om_c.max(), 60),
                       rng.uniform(eps_c.min(), eps_c.max(), 60)):
        if np.min(np.hypot((om_c - om) / 0.05, (eps_c - eps) / 0.03)) < 1.0:
            continue  # within a few raster cells of the boundary
        checked += 1
        assert region.contains(om, eps) == (mathieu_max_multiplier(om, eps) > 1.0), (om, eps)
    assert checked > 20


def test_region_without_samples_is_not_claimed(tongue):
    _, _, c, _ = tongue
    region = unstable_region([c], [], "Omega", "eps")
    assert not region.unstable.any()
    with pytest.raises(ValueError, match="no curve"):
        stability_chart([{"kind": "PD", "status": "no_start", "params": {"Omega": [],
                                                                         "eps": []}}])


def test_chart_cli_writes_png_with_units(tongue, tmp_path, capsys):
    branch, _, c, _ = tongue
    summary = {"curves": [c], "parameters": {"eps": 0.8},
               "branch": {"params": {"Omega": [p.lam for p in branch.points]},
                          "stable": [bool(p.stability.stable) for p in branch.points]}}
    src = tmp_path / "md.json"
    src.write_text(json.dumps(summary))
    png, out = tmp_path / "chart.png", tmp_path / "chart.json"
    code = main(["chart", str(src), "--plot", str(png), "--json", str(out),
                 "--units", "eps=1"])
    assert code == 0
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    res = json.loads(out.read_text())
    assert res["filled"] and res["xlabel"] == "Ω (rad/s)" and res["ylabel"] == "eps (1)"
    assert res["curves"] == [{"kind": "PD", "status": "left_range",
                              "points": len(c["params"]["Omega"])}]
    # bad input: one line naming the file / the option
    bad = tmp_path / "nocurves.json"
    bad.write_text(json.dumps({"branch": {}}))
    assert main(["chart", str(bad), "--plot", str(png)]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "nocurves.json" in err and "curves" in err
    assert main(["chart", str(src), "--plot", str(png), "--y", "zeta"]) == 2
    assert "--y zeta" in capsys.readouterr().err


def test_chart_cli_reads_saved_branches(tongue, tmp_path):
    """The curve and the one-parameter branch saved with Branch.save (.npz) give the same
    record and the same filled chart as the JSON route."""
    branch, _, c, cv = tongue
    from casfsi.charts import curve_record
    from casfsi.continuation import Branch
    curve_file, branch_file = cv.save(tmp_path / "pd_curve.npz"), branch.save(tmp_path / "b.npz")
    loaded = curve_record(Branch.load(curve_file))
    assert loaded["kind"] == "PD" and loaded["params"] == c["params"]
    assert loaded["start"] == pytest.approx(c["start"], abs=1e-12)
    out = tmp_path / "chart.json"
    assert main(["chart", str(curve_file), str(branch_file), "--plot",
                 str(tmp_path / "c.png"), "--json", str(out)]) == 0
    res = json.loads(out.read_text())
    assert res["filled"] and res["samples"] == len(branch.points)
    assert res["x"] == "Omega" and res["y"] == "eps"
