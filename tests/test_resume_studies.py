"""``--resume`` of studies plate_pulsatile, dacron_pulsewave and dacron_physiological.

The reference of every test is the same run uninterrupted (a second method would be a second
study: the sections' numbers are checked by each study's own test module). What is checked
here: a stored section is reused (the function computing it is replaced by one that raises),
its files are listed again, every section is stored (no "not stored" message), a resumed run
after an interrupt (Ctrl-C raised inside a section, or SIGKILL of the process) writes the
summary JSON of the uninterrupted run (timings aside), and a run that finds every section
stored builds no System.
"""
import dataclasses
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from types import SimpleNamespace

import casadi as ca
import numpy as np
import pytest

import casfsi
from casfsi.stages import StageCache

ROOT = Path(__file__).resolve().parents[1]
TIMES = {"timing", "wall_s", "cpu_s", "integration_wall_s", "start_s", "period1_s", "build_s",
         "sweep_wall_s"}


def comparable(summary):
    """The summary as written to JSON (tuples as lists, NaN as null), file names only, wall
    and CPU times dropped."""
    from casfsi.jsonutil import to_jsonable
    summary = {**summary, "files": sorted(Path(f).name for f in summary.get("files", []))}

    def drop(obj):
        if isinstance(obj, dict):
            return {k: drop(v) for k, v in obj.items() if k not in TIMES}
        if isinstance(obj, list):
            return [drop(v) for v in obj]
        return obj
    return drop(json.loads(json.dumps(to_jsonable(summary), allow_nan=False)))


def must_not_run(*a, **k):
    raise AssertionError("a stored stage was recomputed")


def interrupted(*a, **k):
    raise KeyboardInterrupt


def stage_files(out_dir):
    return sorted(p.name for p in (Path(out_dir) / "stages").iterdir()
                  if not p.name.endswith(".branch.npz"))


def _fold_branch():
    """λ + x² = 0 continued through its fold at λ = 0 (a small real Branch)."""
    from casfsi import System
    from casfsi.continuation import ContinuationSettings, EquilibriumProblem, continue_branch
    x, p = ca.SX.sym("x"), ca.SX.sym("lam")
    s = System.from_expr(p + x ** 2, x, p, param_names=["lam"], defaults=[-1.0], compile=False)
    return continue_branch(EquilibriumProblem(s, "lam"), [-1.0], -1.0,
                           ContinuationSettings(ds=0.05, lam_min=-1.0, lam_max=1.0))


def test_stage_cache_stores_branches_at_any_depth(tmp_path):
    """Branches inside dicts, lists and tuples are stored as their own files and read back
    exactly (points, the fold at λ = 0 of λ + x² = 0); a live object makes the stage
    unstored (computed again), with a message."""
    br = _fold_branch()
    msgs, calls = [], []

    def section():
        calls.append(1)
        return {"a": {"b": br}, "rows": [("x", br, 2.5)], "n": np.arange(3)}

    StageCache(tmp_path, {"k": 1}, resume=True, log=msgs.append).run("s", section)
    got = StageCache(tmp_path, {"k": 1}, resume=True, log=msgs.append).run("s", section)
    assert calls == [1]
    for b in (got["a"]["b"], got["rows"][0][1]):
        assert np.array_equal([p.z for p in b.points], [p.z for p in br.points])
        assert [sp.kind.value for sp in b.special] == ["LP"] and abs(b.special[0].lam) < 1e-10
    assert got["rows"][0][0] == "x" and got["rows"][0][2] == 2.5 and isinstance(got["rows"][0],
                                                                                tuple)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.0.branch.npz", "s.1.branch.npz",
                                                          "s.npz"]
    live = StageCache(tmp_path / "live", {"k": 1}, resume=True, log=msgs.append)
    live.run("t", lambda: {"f": lambda: 0})
    assert "not stored" in msgs[-1] and not (tmp_path / "live" / "t.npz").exists()


# ---------------------------------------------------------------------- dacron_physiological
def _physiological_settings():
    import studies.dacron_physiological as dp
    return dataclasses.replace(dp.QUICK, sweep=False, record_periods=2, samples_per_period=64)


def test_dacron_physiological_interrupted_and_resumed_equals_uninterrupted(tmp_path,
                                                                           monkeypatch):
    """Steps 1-2 of the quick study (uniform flow, 11 dof): Ctrl-C in the rest/exercise
    responses; the resumed run loads the frequencies (not recomputed) and gives the summary
    of an uninterrupted run; a second resume builds no System."""
    import studies.dacron_physiological as dp
    kw = dict(quick=True, settings=_physiological_settings())
    ref = dp.run(out_dir=tmp_path / "ref", **kw)
    assert stage_files(tmp_path / "ref") == ["frequencies.npz", "model.npz",
                                             "rest_and_exercise.npz"]
    real = dp.rest_and_exercise
    monkeypatch.setattr(dp, "rest_and_exercise", interrupted)
    with pytest.raises(KeyboardInterrupt):
        dp.run(out_dir=tmp_path / "a", **kw)
    assert stage_files(tmp_path / "a") == ["frequencies.npz", "model.npz"]
    monkeypatch.setattr(dp, "rest_and_exercise", real)
    monkeypatch.setattr(dp, "frequencies", must_not_run)
    out = dp.run(out_dir=tmp_path / "a", resume=True, **kw)
    assert comparable(out) == comparable(ref)
    assert {"response_time.png", "response_rest.npz"} <= set(comparable(out)["files"])
    monkeypatch.setattr(dp, "build", must_not_run)
    monkeypatch.setattr(dp, "rest_and_exercise", must_not_run)
    again = dp.run(out_dir=tmp_path / "a", resume=True, **kw)
    assert comparable(again) == comparable(ref)


def test_dacron_physiological_sweep_stages_reused_and_scheduler_not_in_the_key(tmp_path,
                                                                                monkeypatch):
    """The sweep and asymmetric-search sections (the sweep replaced by a cheap stand-in with
    the sweep's record layout, float ζ keys included) are stored and reused; a resumed run on
    another scheduler reuses them too (the scheduler is not part of the key)."""
    import studies.dacron_physiological as dp
    calls = []
    pts = [{"bpm": b, "w_max": 0.1 * b / 60, "w_min": -0.1, "w_pp": 0.1 * b / 60 + 0.1}
           for b in (60.0, 120.0, 180.0)]

    def sweep(quick, model, st, omega1, out_dir, files, client=None):
        calls.append("sweep")
        br = {"zeta": 0.01, "status": "ok", "points": pts, "special": [],
              "file": str(out_dir / "branch_zeta0.01.npz"), "wall_s": 1.0,
              "summary": {"branch": {"params": {"flow.Omega": [1.0, 2.0]}}}, "peak": pts[-1]}
        return {"branches": {0.01: br}, "checks": [], "failed": {}, "loaded": [],
                "wall_s": 1.0}

    monkeypatch.setattr(dp, "heart_rate_sweep", sweep)
    st = dataclasses.replace(_physiological_settings(), sweep=True, zetas=(0.01,))
    ref = dp.run(quick=True, out_dir=tmp_path, settings=st)
    assert calls == ["sweep"] and "asymmetric.npz" in stage_files(tmp_path)
    monkeypatch.setattr(dp, "heart_rate_sweep", must_not_run)
    monkeypatch.setattr(dp, "asymmetric_search", must_not_run)
    monkeypatch.setattr(dp, "build", must_not_run)
    other = dataclasses.replace(st, scheduler="serial", workers=None)
    out = dp.run(quick=True, out_dir=tmp_path, settings=other, resume=True)
    a, r = comparable(out), comparable(ref)
    assert a.pop("settings") == dict(r.pop("settings"), scheduler="serial", workers=None)
    assert a == r
    assert list(out["heart_rate_response"]) == ["0.01"]
    # the exercise flow effect: the stand-in's pp at 180 bpm, interpolated by the study
    assert out["exercise_flow_effect"]["rest_waveform_pp"] == pytest.approx(0.4)


def test_dacron_physiological_killed_and_resumed_from_the_command_line(tmp_path):
    """SIGKILL of ``python -m studies.dacron_physiological --quick --no-sweep`` once its
    frequencies are stored; ``--resume`` completes it and writes the JSON of an uninterrupted
    run of the same command (timings aside)."""
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    base = [sys.executable, "-m", "studies.dacron_physiological", "--quick", "--no-sweep"]
    ref = tmp_path / "ref.json"
    subprocess.run([*base, "--out-dir", str(tmp_path / "r"), "--json", str(ref)], env=env,
                   check=True, capture_output=True, timeout=900)
    d = tmp_path / "k"
    proc = subprocess.Popen([*base, "--out-dir", str(d), "--json", str(tmp_path / "k.json")],
                            env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        t_end = time.monotonic() + 900
        while not (d / "stages" / "frequencies.npz").exists() and proc.poll() is None \
                and time.monotonic() < t_end:
            time.sleep(0.05)
        proc.send_signal(signal.SIGKILL)
    finally:
        proc.wait(timeout=60)
    if (d / "stages" / "rest_and_exercise.npz").exists():
        pytest.skip("the run finished its responses before the kill (machine too fast)")
    assert proc.returncode == -signal.SIGKILL and not (tmp_path / "k.json").exists()
    res = subprocess.run([*base, "--out-dir", str(d), "--json", str(tmp_path / "k.json"),
                          "--resume"], env=env, check=True, capture_output=True, text=True,
                         timeout=900)
    assert "stage frequencies: loaded" in res.stdout
    a, r = (json.loads(p.read_text()) for p in (tmp_path / "k.json", ref))
    assert comparable(a) == comparable(r)


# ---------------------------------------------------------------------- dacron_pulsewave
def test_dacron_pulsewave_interrupted_and_resumed_equals_uninterrupted(tmp_path, monkeypatch):
    """The quick study reduced to c0 = Moens–Korteweg, one ζ and the near-ω1,0 window, no
    Poincaré diagrams, no ablation: Ctrl-C in the cross-check; the resumed run loads the
    frequency responses (branches included, not recomputed; their figures drawn from the
    stored data are listed again) and gives the summary of an uninterrupted run; a second
    resume builds no System."""
    import studies.dacron_pulsewave as pw
    st = dataclasses.replace(pw.QUICK, wave_speeds=(pw.MOENS_KORTEWEG,), zetas=(0.1,),
                             window_2=(1.8, 1.9), poincare_points=0, ablation=False,
                             max_steps=40)
    kw = dict(quick=True, settings=st)
    ref = pw.run(out_dir=tmp_path / "ref", **kw)
    assert stage_files(tmp_path / "ref") == [
        "crosscheck.npz", "damping.npz", "frequencies.npz", "frequency_responses.npz",
        "models.npz", "time_responses.npz"]
    real = pw.crosscheck
    monkeypatch.setattr(pw, "crosscheck", interrupted)
    with pytest.raises(KeyboardInterrupt):
        pw.run(out_dir=tmp_path / "a", **kw)
    monkeypatch.setattr(pw, "crosscheck", real)
    monkeypatch.setattr(pw, "frequency_responses", must_not_run)
    monkeypatch.setattr(pw, "static_and_frequencies", must_not_run)
    out = pw.run(out_dir=tmp_path / "a", resume=True, **kw)
    assert comparable(out) == comparable(ref)
    assert "frequency_response_near_w10.png" in comparable(out)["files"]
    assert out["branch"]["params"]["flow.Omega"]          # the main branch, from its file
    monkeypatch.setattr(pw.casfsi.System, "from_case", must_not_run)
    monkeypatch.setattr(pw, "crosscheck", must_not_run)
    again = pw.run(out_dir=tmp_path / "a", resume=True, **kw)
    assert comparable(again) == comparable(ref)


# ---------------------------------------------------------------------- plate_pulsatile
def _plate_stand_ins(pp, calls):
    """Cheap stand-ins of the plate study's heavy sections, with the layout of their records
    (branches and live objects included), counting their calls."""
    def counted(name, fun):
        def wrapper(*a, **k):
            calls.append(name)
            return fun(*a, **k)
        return wrapper

    def other(case, st, out_dir, files):
        br = _fold_branch()
        return {"potential": "exact", "U_div": None, "single_mode": 1.5, "status": br.status,
                "buckled_end": None, "_stat": {"U_div": None, "trivial": br, "buckled": None},
                "_system": object(), "_case": case}

    def imperfect(case, system, stat, st, out_dir, files):
        assert stat["other_potential"]["_system"] is not None
        return {"galerkin": {"p_s=20": {"p_s": 20.0, "_primary": stat["trivial"]}}}

    def pulsatile(case, system, U_div, w11, st, out_dir, files):
        br = _fold_branch()
        return {"U_mean": 0.95 * U_div, "U_ratio": 0.95, "chi": st.chi, "omega_range": [1, 2],
                "ramp": br, "period1": br, "pd_omegas": [1.2],
                "period2": [("pulsatile_period2_pd1", br, object(), 1.2)],
                "red": object(), "problem1": SimpleNamespace(base_params=np.zeros(3)),
                "omega1_mean_flow": 1.0,
                "reduced_states": 6, "period2_summary": [{"name": "pulsatile_period2_pd1"}]}

    def internal(case, omega11, st, out_dir, files):
        return {"galerkin, 1.27": {"status": "ok", "peak": 0.5, "_traj": object()}}

    return {"divergence_other_potential": counted("other", other),
            "imperfect_step": counted("imperfect", imperfect),
            "pulsatile": counted("pulsatile", pulsatile),
            "cross_check": counted("cross_check", lambda *a: {"status": "ok", "Omega": 1.2}),
            "internal_resonance_step": counted("internal", internal)}


def test_plate_pulsatile_interrupted_and_resumed_equals_uninterrupted(tmp_path, monkeypatch):
    """The quick plate study with its real steps 1 and 2 (frequencies, steady-flow
    divergence and buckled branch) and cheap stand-ins of the later sections: Ctrl-C in the
    internal-resonance section; the resumed run loads every earlier section (nothing
    recomputed, branches from their files) and gives the summary of an uninterrupted run
    (same divergence speed, special points and branch summaries); a second resume builds no
    System."""
    import studies.plate_pulsatile as pp
    calls = []
    for name, fun in _plate_stand_ins(pp, calls).items():
        monkeypatch.setattr(pp, name, fun)
    st = dataclasses.replace(pp.QUICK, frc_U=(), slow_chis=(), poincare_points=0)
    kw = dict(quick=True, settings=st)
    ref = pp.run(out_dir=tmp_path / "ref", **kw)
    assert calls == ["other", "imperfect", "pulsatile", "cross_check", "internal"]
    assert stage_files(tmp_path / "ref") == [
        "cross_check.npz", "first_mode.npz", "frequencies.npz", "imperfect_bifurcation.npz",
        "internal_resonance.npz", "model.npz", "other_potential.npz", "pulsatile.npz",
        "slow_pulsation.npz", "static_stability.npz"]
    assert ref["divergence"]["U_div"] > 0 and any(
        s["kind"] == "BP" and s["branch"] == "static_trivial" for s in ref["special_points"])
    stand_in = pp.internal_resonance_step
    monkeypatch.setattr(pp, "internal_resonance_step", interrupted)
    with pytest.raises(KeyboardInterrupt):
        pp.run(out_dir=tmp_path / "a", **kw)
    monkeypatch.setattr(pp, "internal_resonance_step", stand_in)
    del calls[:]
    for name in ("quiescent_frequencies", "static_stability"):
        monkeypatch.setattr(pp, name, must_not_run)
    out = pp.run(out_dir=tmp_path / "a", resume=True, **kw)
    assert calls == ["internal"]
    assert comparable(out) == comparable(ref)
    assert "static_divergence.png" in comparable(out)["files"]
    monkeypatch.setattr(casfsi.System, "from_case", must_not_run)
    monkeypatch.setattr(pp, "internal_resonance_step", must_not_run)
    again = pp.run(out_dir=tmp_path / "a", resume=True, **kw)
    assert comparable(again) == comparable(ref) and calls == ["internal"]


def test_plate_claim5_sections_stored_and_reused(tmp_path, monkeypatch):
    """``--claim 5``: the ω11 readings (real, 13 dof) and the softening and sub-harmonic runs
    (cheap stand-ins with their record layout: a Branch, a live problem, its special points)
    are stored in OUT_DIR/claim5/stages; a resumed claim run computes none of them, restores
    the special points from the stored branch (the fold LP of λ + x² = 0) and writes the same
    record."""
    import studies._plate_claim as pc
    br = _fold_branch()
    soft = {"chi": 0.01, "gradient_reference": "inlet", "zeta": 0.01, "omega1": 3.0,
            "w11_static_over_h": -0.5, "peak": {"A_over_h": 0.2, "Omega_over_omega1": 0.9},
            "first_fold_over_omega1": 0.95, "bends_left": True, "within_predeformation": True,
            "softening": True, "special": [{"kind": "LP", "Omega_over_omega1": 0.95}],
            "status": "ok", "cpu_s": 1.0, "_branch": br, "_problem": object(),
            "_special": list(br.special)}
    sub = {"reading": "fluid-loaded", "ratio": 1.27, "Omega": 19.6, "p_s": 0.0, "zeta": 0.05,
           "gradient_reference": "inlet", "period": 1, "A_over_h": 0.1, "status": "ok",
           "line_half_over_h": 0.0, "line_third_over_h": 0.0, "subharmonic": False,
           "condition": {"kind": "primary", "mode": 1, "detuning": 0.1}, "cpu_s": 1.0}
    monkeypatch.setattr(pc, "softening", lambda quick: [dict(soft)])
    monkeypatch.setattr(pc, "subharmonic", lambda quick, readings: [dict(sub)])
    ref = pc.claim5(quick=True, out_dir=tmp_path)
    assert stage_files(tmp_path / "claim5") == [
        "readings.npz", "softening.npz", "subharmonic.npz"]
    for name in ("softening", "subharmonic", "omega11_readings"):
        monkeypatch.setattr(pc, name, must_not_run)
    out = pc.claim5(quick=True, out_dir=tmp_path, resume=True)
    assert comparable(out) == comparable(ref)
    assert [s["kind"] for s in out["special_points"]] == ["LP"]
    assert abs(out["special_points"][0]["params"]["lam"]) < 1e-10


def test_dacron_physiological_claim4_sections_stored_and_reused(tmp_path, monkeypatch):
    """``--claim 4 --quick``: the continuations (cheap stand-ins with a real Branch: the
    fold of λ + x² = 0) and the CVODES checks (stand-in) are stored in
    OUT_DIR/claim4/stages; a resumed claim run computes none of them and writes the same
    record, its special point (LP) from the stored branch."""
    import studies.dacron_physiological as dp
    br = _fold_branch()
    rows = [{"bpm": b, "w_pp": 0.1 + 0.01 * (b == 180.0), "w_max": 0.1, "w_min": 0.0,
             "n2_max_over_h": 0.0, "max_abs_multiplier": 0.9} for b in (120.0, 180.0, 200.0)]
    monkeypatch.setattr(dp, "_claim4_branch", lambda *a: (None, br, 1.0, 1.0))
    monkeypatch.setattr(dp, "_branch_rows", lambda *a: [dict(r) for r in rows])
    monkeypatch.setattr(dp, "_claim4_checks", lambda *a: [
        {"bpm": 192.0, "period": 1, "w_pp": 0.1, "asym_growth_per_period": None,
         "asym_final_over_h": 1e-12, "wall_s": 1.0, "cpu_s": 1.0}])
    kw = dict(quick=True, out_dir=tmp_path, overrides=dp.QUICK.case_overrides)
    ref = dp.run_claim4(**kw)
    assert stage_files(tmp_path / "claim4") == ["checks.npz", "coarse_0.01.npz",
                                                "coarse_0.05.npz", "fine.npz"]
    for name in ("_claim4_branch", "_branch_rows", "_claim4_checks", "_claim4_pd_branch"):
        monkeypatch.setattr(dp, name, must_not_run)
    out = dp.run_claim4(resume=True, **kw)
    assert comparable(out) == comparable(ref)
    assert "LP" in [s["kind"] for s in out["special_points"]]


def test_plate_pulsatile_steps_4_5_resumed_on_rebuilt_problems(tmp_path, monkeypatch):
    """The real quick steps 3-5 (the Ω continuation with its period-2 branches, the CVODES
    cross-check and three-point stroboscopic sweeps, which Newton-correct period-2 orbits on
    their live problems): Ctrl-C in the cross-check; the resumed run loads step 3 and runs
    steps 4 and 5 on the problems rebuilt from the stored branches, with the summary of the
    uninterrupted run (amplitudes and section values included: the rebuilt problem is the
    same discretisation); the integration meets the continuation (its own check)."""
    import studies.plate_pulsatile as pp
    calls = []
    stand = _plate_stand_ins(pp, calls)
    for name in ("divergence_other_potential", "imperfect_step", "internal_resonance_step"):
        monkeypatch.setattr(pp, name, stand[name])
    st = dataclasses.replace(pp.QUICK, frc_U=(), slow_chis=(), poincare_points=3,
                             chart_chis=(), scan_U_ratios=(0.95,),
                             scan_chis=(0.03,))
    kw = dict(quick=True, settings=st)
    ref = pp.run(out_dir=tmp_path / "ref", **kw)
    assert ref["cross_check"].get("relative_difference") is not None
    real = pp.cross_check
    monkeypatch.setattr(pp, "cross_check", interrupted)
    with pytest.raises(KeyboardInterrupt):
        pp.run(out_dir=tmp_path / "a", **kw)
    monkeypatch.setattr(pp, "cross_check", real)
    monkeypatch.setattr(pp, "pulsatile", must_not_run)
    out = pp.run(out_dir=tmp_path / "a", resume=True, **kw)
    assert comparable(out) == comparable(ref)
    assert abs(out["cross_check"]["relative_difference"]) < 1e-3
    assert len(out["poincare"]["sweeps"]["up"]) == 3 and out["poincare"]["n_compared"] >= 1
