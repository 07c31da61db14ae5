"""``casfsi identify`` and ``casfsi design`` (JSON summaries, figures, errors), small bases.

The design run is a graft on a 2-coordinate axisymmetric basis under the 8-harmonic waveforms
at 130 bpm: minimizing the largest w/h amplitude stiffens the hoop modulus until the
compliance window's lower bound is active; the reported compliance must equal the one of an
independent static continuation at the optimum, and its exact value the central difference
of static states at p̄ ± δ.
"""
import json
import math

import numpy as np
import pytest

from casfsi.case import load_case
from casfsi.cli import main
from casfsi.model.lagrange import system_from_case
from casfsi.analysis.modes import static_state
from casfsi.optimize.identify import model_modal_data
from casfsi.optimize.static import PER_100_MMHG, Compliance

IDENT_SET = ["--case-set", "basis.w=[{m=[1,2,3,4,5],n=[0]}]",
             "--case-set", "basis.u=[{m=[1,2,3],n=[0]}]"]
GRAFT_BASIS = '[basis]\nw = [ { m = [1], n = [0] } ]\nu = [ { m = [1], n = [0] } ]\n\n'


def _graft_case(tmp):
    """dacron-physiological with a 2-coordinate axisymmetric basis (v removed) and uniform
    U(t), p(t) (wave_speed infinite), written as a case file."""
    from casfsi.case import case_path
    text = case_path("dacron-physiological").read_text()
    i, j = text.index("[basis]"), text.index("[fluid]")
    text = text[:i] + GRAFT_BASIS + text[j:]
    text = text.replace('wave_speed = "moens-korteweg"', 'wave_speed = "infinite"')
    path = tmp / "graft.toml"
    path.write_text(text)
    return path


def test_identify_cli_recovers_model_data(tmp_path):
    case = load_case("dacron-modal", {"basis.w": [{"m": [1, 2, 3, 4, 5], "n": [0]}],
                                      "basis.u": [{"m": [1, 2, 3], "n": [0]}]})
    s = system_from_case(case, compile=False, design=["material.E_theta"])
    data = model_modal_data(s, ["w1,0", "w2,0"], s.params({"material.E_theta": 6.9e6}))
    path = tmp_path / "data.json"
    path.write_text(json.dumps({"sigma_rel": 0.005, "mode": [
        {"label": m.label, "f_hz": m.f_hz} for m in data.modes] + [
        {"label": "w1,2", "f_hz": 101.22}]}))
    out = tmp_path / "id.json"
    rc = main(["identify", "dacron-modal", "--data", str(path), *IDENT_SET,
               "--design", "material.E_theta=1e6:3e7", "--json", str(out),
               "--plot", str(tmp_path / "id.png")])
    assert rc in (0, None)
    res = json.loads(out.read_text())["identification"]
    assert res["design"]["material.E_theta"] == pytest.approx(6.9e6, rel=1e-8)
    assert res["skipped"][0]["label"] == "w1,2"
    assert res["sigma_assumed"] is False
    assert (tmp_path / "id.png").stat().st_size > 0


def test_identify_cli_bad_design_name(tmp_path, capsys):
    path = tmp_path / "d.toml"
    path.write_text('[[mode]]\nlabel = "w1,0"\nf_hz = 36.0\n')
    rc = main(["identify", "dacron-modal", "--data", str(path), *IDENT_SET,
               "--design", "structure.h"])
    assert rc == 2
    assert "design.structure.h" in capsys.readouterr().err


@pytest.fixture(scope="module")
def graft_run(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("design")
    spec = tmp / "spec.toml"
    spec.write_text('amplitude = "w/h@x=0.09,th=0"\nobjective = "amplitude"\n'
                    'omegas_bpm = [130, 200]\nntst = 24\n[compliance]\nlower = 3.0\n'
                    '[design]\n"material.E_theta" = { lower = 5.0e6, upper = 3.0e7 }\n')
    out = tmp / "design.json"
    rc = main(["design", str(_graft_case(tmp)), "--spec", str(spec),
               "--json", str(out), "--plot", str(tmp / "design.png")])
    assert rc in (0, None)
    return json.loads(out.read_text()), tmp


def test_design_cli_compliance_bound_active(graft_run):
    summary, tmp = graft_run
    res = summary["design"]
    assert res["success"]
    comp = res["constraints"]["compliance_percent_per_100mmHg"]
    assert comp["start"][0] > 3.0
    assert comp["value"][0] == pytest.approx(3.0, rel=1e-7)      # the window binds
    assert res["design"]["material.E_theta"] > res["design_start"]["material.E_theta"]
    assert res["amplitudes"][0]["amplitude"] < res["amplitudes_start"][0]
    assert (tmp / "design.png").stat().st_size > 0
    band = summary["band_response"]
    assert band["start"]["amplitude"][0] == pytest.approx(res["amplitudes_start"][0], rel=1e-3)
    assert band["optimum"]["amplitude"][0] == pytest.approx(res["amplitudes"][0]["amplitude"],
                                                            rel=1e-9)
    assert max(band["optimum"]["omega"]) >= 200 * 2 * math.pi / 60 - 1e-9
    # independent: static continuation at the optimum, compliance by a linear solve
    case = load_case(_graft_case(tmp), {"material.E_theta": res["design"]["material.E_theta"]})
    s = system_from_case(case, compile=False)
    assert Compliance(s).value(s.params(None)) == pytest.approx(3.0, rel=1e-7)


def test_compliance_equals_difference_of_static_states():
    case = load_case("dacron-physiological", {
        "basis.w": [{"m": [1, 3], "n": [0]}], "basis.u": [{"m": [1], "n": [0]}], "basis.v": None,
        "flow.wave_speed": "infinite"})
    s = system_from_case(case, compile=False)
    c = Compliance(s)
    p0 = s.params(None)
    dp = 1.0
    w = []
    for sgn in (1, -1):
        st = static_state(s, s.params({"pressure.p_mean": p0[s.param_index("pressure.p_mean")]
                                       + sgn * dp}))
        w.append(c.blocks.w_row(c.x) @ st.q)
    fd = PER_100_MMHG * (w[0] - w[1]) / (2 * dp) / case.structure.R
    assert c.value(p0) == pytest.approx(fd, rel=1e-6)
    assert 0.5 < c.value(p0) < 20.0          # % per 100 mmHg: a compliant graft


def test_design_spec_errors(tmp_path, capsys):
    spec = tmp_path / "bad.toml"
    spec.write_text('amplitude = "w/h@x=0.09,th=0"\nomegas_bpm = [130]\nobjective = "max"\n')
    rc = main(["design", str(_graft_case(tmp_path)), "--spec", str(spec),
               "--design", "material.E_theta"])
    assert rc == 2
    assert "spec.objective" in capsys.readouterr().err


def test_minimum_frequency_constraint_binds(tmp_path):
    """min E_θ subject to f(w1,0) >= 1.05 × its start value: the optimum is where the mode's
    frequency, recomputed independently (continuation + eigensolver), equals the bound."""
    import math as _m

    from casfsi.analysis.modes import natural_modes
    from casfsi.optimize.modematch import match_mode
    from casfsi.optimize.resonance import ResonanceDesign
    from casfsi.optimize.static import MinFrequency
    case = load_case(_graft_case(tmp_path))
    s = system_from_case(case, compile=False, design={"material.E_theta": (5e6, 3e7)})
    st0 = static_state(s)
    md0 = natural_modes(s, st0.q)
    f0 = md0.omega[match_mode(md0, "w1,0")] / (2 * _m.pi)
    rd = ResonanceDesign(s, None, "w/h@x=0.09,th=0", omegas=[130 * 2 * _m.pi / 60], ntst=16)
    rd.start(x_rest=np.concatenate([st0.q, np.zeros(st0.q.size)]))
    rd.constraints.append(MinFrequency(s, "w1,0", 1.05 * f0))
    res = rd.solve(("minimize", "material.E_theta"), print_level=0)
    assert res.success, res.message
    E = res.design["material.E_theta"]
    assert E > case.material.E_theta
    s2 = system_from_case(load_case(_graft_case(tmp_path), {"material.E_theta": E}),
                          compile=False)
    st = static_state(s2)
    md = natural_modes(s2, st.q)
    assert md.omega[match_mode(md, "w1,0")] / (2 * _m.pi) == pytest.approx(1.05 * f0, rel=1e-7)


def test_non_converged_identification_keeps_the_last_iterate(tmp_path, capsys):
    """IPOPT stopped after 2 iterations: exit status 1, the JSON still written with the last
    iterate, its status and a message saying what to change."""
    path = tmp_path / "d.toml"
    path.write_text('[[mode]]\nlabel = "w1,0"\nf_hz = 36.48\n[[mode]]\nlabel = "w2,0"\n'
                    'f_hz = 69.74\n')
    out = tmp_path / "id.json"
    rc = main(["identify", "dacron-modal", "--data", str(path), *IDENT_SET,
               "--design", "material.E_theta=1e6:3e7", "--max-iter", "2", "--json", str(out)])
    assert rc == 1
    res = json.loads(out.read_text())["identification"]
    assert res["success"] is False and res["status"] == "Maximum_Iterations_Exceeded"
    assert len(res["history"]["material.E_theta"]) == 3
    assert res["design"]["material.E_theta"] == res["history"]["material.E_theta"][-1]
    assert "max_iter" in res["message"] and "last iterate is kept" in res["message"]
