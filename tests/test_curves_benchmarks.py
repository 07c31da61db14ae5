"""The benchmarks' --curve KIND --param2 NAME --to2 VALUE options and their "curves" JSON."""
import json

import numpy as np
import pytest

from studies.benchmarks import chain, duffing, mathieu_duffing, twin_well
from test_curves_periodic import _mathieu_boundary

CURVE_KEYS = {"kind", "start", "params", "special_points", "status", "message"}


def run_cli(module, tmp_path, *argv):
    path = tmp_path / "out.json"
    module.main([*argv, "--quiet", "--json", str(path)])
    return json.loads(path.read_text())


def test_duffing_lp_curve_json_closes_on_the_other_fold(tmp_path):
    out = run_cli(duffing, tmp_path, "--curve", "LP", "--param2", "F", "--to2", "0.0")
    assert len(out["curves"]) == 1
    c = out["curves"][0]
    assert set(c) == CURVE_KEYS and c["kind"] == "LP" and c["status"] == "left_range"
    lps = sorted(sp["Omega"] for sp in out["special_points"] if sp["kind"] == "LP")
    assert c["start"] == {"Omega": pytest.approx(lps[1], abs=1e-12), "F": 0.1}
    om, F = np.array(c["params"]["Omega"]), np.array(c["params"]["F"])
    assert om.size == F.size > 5
    # down through the cusp and back to F = 0.1 on the other fold of the one-parameter run
    assert F[-1] == pytest.approx(0.1, abs=1e-12) and abs(om[-1] - lps[0]) < 1e-8
    assert [sp["kind"] for sp in c["special_points"]] == ["CPC"]
    assert set(c["special_points"][0]["params"]) == {"Omega", "F"}
    assert out["timing"]["curve"]["steps"] > 0


def test_mathieu_pd_curve_json_matches_the_mathieu_boundary(tmp_path):
    out = run_cli(mathieu_duffing, tmp_path, "--omega-from", "1.4", "--switch-steps", "5",
                  "--curve", "PD", "--param2", "eps", "--to2", "0.5")
    c = out["curves"][0]
    assert c["status"] == "left_range"
    om, eps = c["params"]["Omega"][-1], c["params"]["eps"][-1]
    assert eps == pytest.approx(0.5, abs=1e-12)
    assert abs(om - _mathieu_boundary(om, eps)) < 1e-8


def test_curve_options_errors_and_missing_start(tmp_path, capsys):
    with pytest.raises(SystemExit):
        twin_well.main(["--curve", "PD", "--param2", "nope", "--to2", "1", "--quiet"])
    assert "--param2: unknown parameter 'nope'" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        chain.main(["--curve", "TR", "--quiet"])
    assert "go together" in capsys.readouterr().err
    out = run_cli(twin_well, tmp_path, "--levels", "0", "--curve", "TR", "--param2", "F",
                  "--to2", "0.2")
    assert out["curves"] == [{"kind": "TR", "start": None, "params": {"Omega": [], "F": []},
                              "special_points": [], "status": "no_start",
                              "message": "no TR point on the Omega branch"}]
    out = run_cli(twin_well, tmp_path, "--levels", "0")
    assert out["curves"] == []


def test_twin_well_pd_curve_json_passes_the_pd_of_a_second_run(tmp_path):
    # the PD curve from F = 0.1 to 0.2 ends at the first PD of a separate one-parameter run
    # of the benchmark at F = 0.2 (issue 13 acceptance: PD curves through one-parameter PDs)
    out = run_cli(twin_well, tmp_path, "--levels", "0", "--curve", "PD", "--param2", "F",
                  "--to2", "0.2")
    c = out["curves"][0]
    assert set(c) == CURVE_KEYS and c["kind"] == "PD" and c["status"] == "left_range"
    assert c["params"]["F"][-1] == pytest.approx(0.2, abs=1e-12)
    ref = run_cli(twin_well, tmp_path, "--levels", "0", "--F", "0.2")
    pd = [sp["Omega"] for sp in ref["special_points"] if sp["kind"] == "PD"]
    assert pd and abs(c["params"]["Omega"][-1] - pd[0]) < 1e-8


def test_chain_tr_curve_json_passes_the_tr_of_a_second_run(tmp_path):
    # two-mass chain: the TR curve from the first TR at F = 0.5 down to F = 0.4 ends on a TR
    # point of a separate one-parameter run of the benchmark at F = 0.4
    rng = ["--N", "2", "--omega-from", "1.2", "--omega-to", "1.8"]
    out = run_cli(chain, tmp_path, *rng, "--F", "0.5", "--curve", "TR", "--param2", "F",
                  "--to2", "0.4")
    c = out["curves"][0]
    assert set(c) == CURVE_KEYS and c["kind"] == "TR" and c["status"] == "left_range"
    assert c["params"]["F"][-1] == pytest.approx(0.4, abs=1e-12)
    assert set(c["start"]) == {"Omega", "F"} and c["start"]["F"] == 0.5
    ref = run_cli(chain, tmp_path, *rng, "--F", "0.4")
    tr = [sp["Omega"] for sp in ref["special_points"] if sp["kind"] == "TR"]
    assert tr and min(abs(c["params"]["Omega"][-1] - om) for om in tr) < 1e-8
