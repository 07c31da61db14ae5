"""Stage caches (casfsi.stages.StageCache): ``design --checkpoint/--resume`` and the studies'
``--resume``; Ctrl-C inside IPOPT stops the run.

The reference of every resume test is the same run uninterrupted; the stored stages are
checked to be reused (not recomputed) and a cache of other settings to be recomputed.
"""
import json
import os
import signal
import sys
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from casfsi.cli import main
from casfsi.stages import StageCache

sys.path.insert(0, str(Path(__file__).resolve().parent))
from test_optimize_cli import _graft_case  # noqa: E402

SPEC = ('amplitude = "w/h@x=0.09,th=0"\nobjective = "amplitude"\nomegas_bpm = [130, 200]\n'
        'ntst = 24\n[compliance]\nlower = 3.0\n'
        '[design]\n"material.E_theta" = { lower = 5.0e6, upper = 3.0e7 }\n')


def without_times(obj):
    if isinstance(obj, dict):
        return {k: without_times(v) for k, v in obj.items()
                if k not in ("timing", "wall_s", "cpu_s", "spec")}
    if isinstance(obj, list):
        return [without_times(v) for v in obj]
    return obj


def test_stage_cache_round_trip_reuse_and_other_settings(tmp_path):
    """A stage is computed once, read back exactly (arrays, NaN, tuples, a Branch); with
    other settings or without resume it is computed again, with a message."""
    from casfsi import System
    from casfsi.continuation import ContinuationSettings, EquilibriumProblem, continue_branch
    x, p = ca.SX.sym("x"), ca.SX.sym("lam")
    s = System.from_expr(p + x ** 2, x, p, param_names=["lam"], defaults=[-1.0], compile=False)
    br = continue_branch(EquilibriumProblem(s, "lam"), [-1.0], -1.0,
                         ContinuationSettings(ds=0.05, lam_min=-1.0, lam_max=1.0))
    calls, msgs = [], []

    def data():
        calls.append("data")
        return {"a": np.arange(4.0), "t": (1, float("nan")), "s": "x"}

    def branch():
        calls.append("branch")
        return br

    first = StageCache(tmp_path, {"n": 1}, resume=True, log=msgs.append)
    d1, b1 = first.run("data", data), first.run("fold", branch)
    again = StageCache(tmp_path, {"n": 1}, resume=True, log=msgs.append)
    d2, b2 = again.run("data", data), again.run("fold", branch)
    assert calls == ["data", "branch"] and again.loaded == ["data", "fold"]
    assert np.array_equal(d2["a"], d1["a"]) and d2["t"][0] == 1 and np.isnan(d2["t"][1])
    assert np.array_equal([p.z for p in b2.points], [p.z for p in b1.points])
    assert [sp.kind.value for sp in b2.special] == ["LP"]
    assert abs(b2.special[0].lam) < 1e-10           # the fold of λ + x² = 0 at λ = 0
    other = StageCache(tmp_path, {"n": 2}, resume=True, log=msgs.append)
    other.run("data", data)
    assert calls[-1] == "data" and "other settings" in msgs[-1]
    StageCache(tmp_path, {"n": 1}, resume=False, log=msgs.append).run("data", data)
    assert calls.count("data") == 3


def test_ctrl_c_inside_ipopt_is_a_keyboard_interrupt():
    """A real SIGINT during IPOPT (sent from its iteration callback): IPOPT would stop with
    User_Requested_Stop, a failed result; it must be a KeyboardInterrupt."""
    import casfsi.optimize.nlp as nlp_mod

    class SigintAtThirdIterate(nlp_mod.IterationHistory):
        def eval(self, arg):
            if len(self.f) == 2:
                os.kill(os.getpid(), signal.SIGINT)
            return super().eval(arg)

    nlp = nlp_mod.NLPBuilder()
    x = nlp.variable("x", 2, [-1.2, 1.0])   # 22 IPOPT iterations
    real = nlp_mod.IterationHistory
    nlp_mod.IterationHistory = SigintAtThirdIterate
    try:
        with pytest.raises(KeyboardInterrupt):
            nlp.solve((1 - x[0]) ** 2 + 100 * (x[1] - x[0] ** 2) ** 2, print_level=0)
    finally:
        nlp_mod.IterationHistory = real
    res = nlp.solve((1 - x[0]) ** 2 + 100 * (x[1] - x[0] ** 2) ** 2, print_level=0)
    assert res.success and np.allclose(res.x, [1.0, 1.0], atol=1e-8)   # Rosenbrock's minimum


def test_design_interrupted_in_ipopt_and_resumed_equals_uninterrupted(tmp_path, monkeypatch,
                                                                       capsys):
    """Ctrl-C in IPOPT (after the starting orbits are stored): exit 130, no JSON; --resume
    reuses the starting orbits and ends at the optimum of the uninterrupted run bit for bit
    (IPOPT restarts from the same start and is deterministic); the compliance bound binds
    (3 % per 100 mmHg, as the independent check of test_optimize_cli)."""
    import casfsi.optimize.nlp as nlp_mod
    case = _graft_case(tmp_path)
    spec = tmp_path / "spec.toml"
    spec.write_text(SPEC)
    base = ["design", str(case), "--spec", str(spec)]
    ck = tmp_path / "ck"
    assert main([*base, "--json", str(tmp_path / "r.json")]) == 0
    real = nlp_mod.NLPBuilder.solve

    def interrupted(self, *a, **k):
        raise KeyboardInterrupt

    monkeypatch.setattr(nlp_mod.NLPBuilder, "solve", interrupted)
    args = [*base, "--checkpoint", str(ck), "--json", str(tmp_path / "a.json")]
    assert main(args) == 130 and not (tmp_path / "a.json").exists()
    assert sorted(p.name for p in ck.iterdir()) == ["start.npz"]
    monkeypatch.setattr(nlp_mod.NLPBuilder, "solve", real)
    capsys.readouterr()
    assert main([*args, "--resume", str(ck)]) == 0
    assert "stage start: loaded" in capsys.readouterr().err
    assert sorted(p.name for p in ck.iterdir()) == ["band.npz", "solve.npz", "start.npz"]
    a, r = (json.loads((tmp_path / n).read_text()) for n in ("a.json", "r.json"))
    assert without_times(a) == without_times(r)
    comp = a["design"]["constraints"]["compliance_percent_per_100mmHg"]["value"][0]
    assert comp == pytest.approx(3.0, rel=1e-7)
    # everything stored: a second resume computes nothing and gives the same JSON
    assert main([*args, "--resume", str(ck)]) == 0
    assert without_times(json.loads((tmp_path / "a.json").read_text())) == without_times(r)


def test_design_resume_of_a_missing_folder_is_a_clean_error(tmp_path, capsys):
    spec = tmp_path / "spec.toml"
    spec.write_text(SPEC)
    rc = main(["design", str(_graft_case(tmp_path)), "--spec", str(spec),
               "--resume", str(tmp_path / "nope")])
    assert rc == 2 and "--resume" in capsys.readouterr().err


# ---------------------------------------------------------------------- studies
def _basenames(summary):
    return {**summary, "files": sorted(Path(f).name for f in summary["files"])}


def test_study_interrupted_and_resumed_equals_uninterrupted(tmp_path, monkeypatch):
    """studies.convergence (quick, two steps): Ctrl-C in the second step; the resumed run
    loads the first step (it is not recomputed) and gives the summary of an uninterrupted
    run (a stage of other settings is recomputed: test_stage_cache_round_trip...)."""
    import studies.convergence as conv
    steps = ("plate_frequencies", "plate_divergence")
    ref = conv.run(quick=True, out_dir=tmp_path / "ref", steps=steps)
    real_div = conv.plate_divergence

    def interrupted(*a, **k):
        raise KeyboardInterrupt

    monkeypatch.setattr(conv, "plate_divergence", interrupted)
    with pytest.raises(KeyboardInterrupt):
        conv.run(quick=True, out_dir=tmp_path / "a", steps=steps)
    assert sorted(p.name for p in (tmp_path / "a" / "stages").iterdir()) == \
        ["plate_frequencies.npz"]
    monkeypatch.setattr(conv, "plate_divergence", real_div)

    def must_not_run(*a, **k):
        raise AssertionError("a stored stage was recomputed")

    monkeypatch.setattr(conv, "plate_frequencies", must_not_run)
    out = conv.run(quick=True, out_dir=tmp_path / "a", steps=steps, resume=True)
    assert without_times(_basenames(out)) == without_times(_basenames(ref))


def test_study_command_resume_of_a_study_without_stages_is_a_clean_error(tmp_path, capsys,
                                                                         monkeypatch):
    import types
    plain = types.ModuleType("studies.no_stages")
    plain.run = lambda quick=True, out_dir=None: {}
    monkeypatch.setitem(sys.modules, "studies.no_stages", plain)
    rc = main(["study", "no_stages", "--resume", "--out-dir", str(tmp_path)])
    err = capsys.readouterr().err
    assert rc == 2 and "--resume" in err and "convergence" in err


def _json_without_times(summary):
    """The summary as written to JSON (tuples as lists, NaN as null), file names only, with
    the wall and CPU times dropped (``period_s`` is the forcing period, kept)."""
    from casfsi.jsonutil import to_jsonable
    times = {"timing", "wall_s", "cpu_s", "integration_wall_s", "start_s", "period1_s"}

    def drop(obj):
        if isinstance(obj, dict):
            return {k: drop(v) for k, v in obj.items() if k not in times}
        if isinstance(obj, list):
            return [drop(v) for v in obj]
        return obj
    return drop(json.loads(json.dumps(to_jsonable(_basenames(summary)), allow_nan=False)))


def test_shell_pulsatile_interrupted_and_resumed_equals_uninterrupted(tmp_path, monkeypatch):
    """studies.shell_pulsatile, its lightest part (quick basis, quiescent model, no frequency
    response; shorter time response): Ctrl-C in the time response; the resumed run loads the
    natural frequencies (not recomputed) and writes the summary JSON of an uninterrupted run
    (timings aside); its time response is checked against collocation by the study itself."""
    import dataclasses
    import studies.shell_pulsatile as sp
    st = dataclasses.replace(sp.QUICK, time_samples=32)
    kw = dict(quick=True, settings=st, models=("quiescent",), frc=False)
    ref = sp.run(out_dir=tmp_path / "ref", **kw)
    real_response = sp.time_response

    def interrupted(*a, **k):
        raise KeyboardInterrupt

    monkeypatch.setattr(sp, "time_response", interrupted)
    with pytest.raises(KeyboardInterrupt):
        sp.run(out_dir=tmp_path / "a", **kw)
    assert sorted(p.name for p in (tmp_path / "a" / "stages").iterdir()) == \
        ["frequencies_quiescent.npz"]
    monkeypatch.setattr(sp, "time_response", real_response)

    def must_not_run(*a, **k):
        raise AssertionError("a stored stage was recomputed")

    monkeypatch.setattr(sp, "frequencies", must_not_run)
    out = sp.run(out_dir=tmp_path / "a", resume=True, **kw)
    assert _json_without_times(out) == _json_without_times(ref)
    assert out["frequencies"]["quiescent"]["modes"][0]["label"] == "w1,0"
    resp = out["time_response"]["quiescent"]
    assert resp["collocation"]["converged"] and resp["max_abs_difference_over_h"] < 1e-4
    # everything stored now: a second resume builds no model and computes nothing
    monkeypatch.setattr(sp, "build", must_not_run)
    monkeypatch.setattr(sp, "time_response", must_not_run)
    again = sp.run(out_dir=tmp_path / "a", resume=True, **kw)
    assert _json_without_times(again) == _json_without_times(ref)


@pytest.mark.slow
def test_shell_pulsatile_frequency_response_stage_is_stored_and_reused(tmp_path, monkeypatch):
    """The quick frequency response of studies.shell_pulsatile (~60 s CPU): stored as plain
    data, a resumed run builds no model, computes nothing and writes the same summary JSON;
    the BP multiplier +1 is confirmed by the CVODES monodromy matrix (second method)."""
    import studies.shell_pulsatile as sp
    kw = dict(quick=True, models=(), frc=True)
    ref = sp.run(out_dir=tmp_path, **kw)

    def must_not_run(*a, **k):
        raise AssertionError("a stored stage was recomputed")

    monkeypatch.setattr(sp, "build", must_not_run)
    monkeypatch.setattr(sp, "frequency_response", must_not_run)
    out = sp.run(out_dir=tmp_path, resume=True, **kw)
    assert _json_without_times(out) == _json_without_times(ref)
    checks = out["frequency_response"]["multiplier_checks"]
    assert checks and all(c["max_distance"] < 1e-5 for c in checks)
    assert [s["kind"] for s in out["special_points"]][:1] == ["BP"]
