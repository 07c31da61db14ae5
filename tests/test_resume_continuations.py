"""Killed and resumed continuations derived from a main branch give the uninterrupted result.

``frc --checkpoint PATH`` saves the amplitude ramp, the ``--curve``, the ``--torus`` and the
``--switch`` branch beside PATH (``PATH.ramp.npz``, ``PATH.curve.npz``, ...); ``--resume PATH``
reuses what is finished and continues what is not. Each test interrupts a run inside the
derived continuation (KeyboardInterrupt from the n-th stability evaluation, as Ctrl-C raises
it: the command exits 130), resumes it, and compares with the same command run without
interruption (bit for bit) and with an independent value (the other fold of the same
one-parameter run, a plain run without checkpoints).
"""
import json

import numpy as np
import pytest

from casfsi import cli
from casfsi.continuation.branch import Branch

DUFFING = ["frc", "example:duffing", "--param", "Omega", "--from", "0.5", "--to", "2",
           "--ntst", "20", "--checkpoint-every", "4"]
CURVE = ["--curve", "LP", "--param2", "F", "--to2", "0.05"]


def interrupt_at(monkeypatch, cls, n, armed=lambda: True):
    """Make the n-th call of ``cls.stability`` (counted while ``armed()``) raise
    KeyboardInterrupt."""
    real, calls = cls.stability, []

    def stability(self, *a, **k):
        if armed():
            calls.append(1)
            if len(calls) == n:
                raise KeyboardInterrupt
        return real(self, *a, **k)

    monkeypatch.setattr(cls, "stability", stability)
    return lambda: monkeypatch.setattr(cls, "stability", real)


def zs(path):
    b = Branch.load(path)
    return b, np.array([pt.z for pt in b.points]), [(s.kind.value, s.lam) for s in b.special]


def same_branch(a, b):
    (ba, za, sa), (bb, zb, sb) = zs(a), zs(b)
    assert ba.status == bb.status and sa == sb
    assert za.shape == zb.shape and np.array_equal(za, zb)
    return ba


def read(path):
    return json.loads(path.read_text())


def without_timing(obj):
    if isinstance(obj, dict):
        return {k: without_timing(v) for k, v in obj.items() if k not in ("timing", "wall_s",
                                                                         "cpu_s")}
    if isinstance(obj, list):
        return [without_timing(v) for v in obj]
    return obj


@pytest.fixture(scope="module")
def duffing_reference(tmp_path_factory):
    """The uninterrupted ``frc --curve LP --checkpoint`` run of the forced Duffing oscillator."""
    d = tmp_path_factory.mktemp("ref")
    assert cli.main([*DUFFING, *CURVE, "--checkpoint", str(d / "ref.npz"),
                     "--json", str(d / "ref.json")]) == 0
    return d


def test_frc_curve_interrupted_and_resumed_equals_uninterrupted(tmp_path, monkeypatch,
                                                                 duffing_reference):
    """Ctrl-C in the 3rd chunk of the LP curve: exit 130, no JSON, the main branch finished and
    the curve's checkpoint in progress; --resume rebuilds the curve problem from the LP point
    and continues: curve, JSON and checkpoints equal the uninterrupted run's bit for bit, and
    the curve lands on the other fold of the one-parameter run (independent point) to 1e-8."""
    from casfsi.continuation.curves import PeriodicCurveProblem
    ref, ck = duffing_reference, tmp_path / "ck.npz"
    args = [*DUFFING, *CURVE, "--checkpoint", str(ck), "--json", str(tmp_path / "a.json")]
    restore = interrupt_at(monkeypatch, PeriodicCurveProblem, 10)
    assert cli.main(args) == 130 and not (tmp_path / "a.json").exists()
    restore()
    part = Branch.load(tmp_path / "ck.curve.npz")
    assert part.status == "checkpoint" and 4 <= part.timing["steps"] < 20
    assert Branch.load(ck).status == "left_range"
    assert cli.main([*args, "--resume", str(ck)]) == 0
    for tag in ("", ".ramp", ".curve"):
        same_branch(tmp_path / f"ck{tag}.npz", ref / f"ref{tag}.npz")
    a, r = read(tmp_path / "a.json"), read(ref / "ref.json")
    assert without_timing(a) == without_timing(r)
    (c,) = a["curves"]
    lps = sorted(sp["params"]["Omega"] for sp in a["special_points"] if sp["kind"] == "LP")
    assert c["status"] == "left_range" and abs(c["params"]["F"][-1] - 0.1) < 1e-10
    assert abs(c["params"]["Omega"][-1] - lps[0]) < 1e-8
    assert [s["kind"] for s in c["special_points"]] == ["CPC"]


def test_frc_ramp_interrupted_and_resumed_equals_uninterrupted(tmp_path, monkeypatch,
                                                                duffing_reference):
    """Ctrl-C during the amplitude ramp (before the main branch exists): --resume PATH
    continues the ramp from PATH.ramp.npz, then computes the main branch and the curve."""
    from casfsi.continuation.collocation import PeriodicProblem
    ref, ck = duffing_reference, tmp_path / "ck.npz"
    args = [*DUFFING, *CURVE, "--checkpoint", str(ck), "--json", str(tmp_path / "a.json")]
    restore = interrupt_at(monkeypatch, PeriodicProblem, 6)
    assert cli.main(args) == 130
    restore()
    ramp = Branch.load(tmp_path / "ck.ramp.npz")
    assert not ck.exists() and ramp.status == "checkpoint" and ramp.param == "F"
    assert cli.main([*args, "--resume", str(ck)]) == 0
    for tag in ("", ".ramp", ".curve"):
        same_branch(tmp_path / f"ck{tag}.npz", ref / f"ref{tag}.npz")
    assert without_timing(read(tmp_path / "a.json")) == without_timing(read(ref / "ref.json"))
    # against a plain run (no chunks): the same folds to 1e-9
    assert cli.main([*DUFFING, "--json", str(tmp_path / "plain.json")]) == 0
    lp = [s["params"]["Omega"] for s in read(tmp_path / "a.json")["special_points"]]
    lp_plain = [s["params"]["Omega"] for s in read(tmp_path / "plain.json")["special_points"]]
    np.testing.assert_allclose(lp, lp_plain, rtol=1e-9)


def test_resume_with_a_foreign_derived_checkpoint_is_a_clean_error(tmp_path, capsys,
                                                                   duffing_reference):
    import shutil
    ref = duffing_reference
    shutil.copy(ref / "ref.npz", tmp_path / "x.npz")
    shutil.copy(ref / "ref.ramp.npz", tmp_path / "x.curve.npz")   # a branch in F, not a curve
    capsys.readouterr()
    assert cli.main([*DUFFING, *CURVE, "--resume", str(tmp_path / "x.npz")]) == 2
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert "--resume" in err and "x.curve.npz" in err and "another run" in err


def test_static_switched_branch_interrupted_and_resumed(tmp_path, monkeypatch):
    """static --switch BP: Ctrl-C in the switched branch; the resume reuses the finished main
    branch and continues PATH.switched.npz to the branch of the uninterrupted run."""
    import casfsi.continuation.switching as switching
    from casfsi.continuation.equilibria import EquilibriumProblem
    base = ["static", "plate-pulsatile", "--param", "flow.U", "--to", "12", "--set", "flow.U=0",
            "--checkpoint-every", "3", "--switch", "BP"]
    ck, ref = tmp_path / "ck.npz", tmp_path / "ref.npz"
    assert cli.main([*base, "--checkpoint", str(ref), "--json", str(tmp_path / "r.json")]) == 0
    assert cli.main([*base[:-2], "--json", str(tmp_path / "plain.json")]) == 0
    real_switch, started = switching.switch_branch, []

    def switch_branch(*a, **k):
        started.append(1)
        return real_switch(*a, **k)

    monkeypatch.setattr(switching, "switch_branch", switch_branch)
    restore = interrupt_at(monkeypatch, EquilibriumProblem, 8, armed=lambda: bool(started))
    args = [*base, "--checkpoint", str(ck), "--json", str(tmp_path / "a.json")]
    assert cli.main(args) == 130
    restore()
    assert Branch.load(tmp_path / "ck.switched.npz").status == "checkpoint"
    assert cli.main([*args, "--resume", str(ck)]) == 0
    same_branch(ck, ref)
    new = same_branch(tmp_path / "ck.switched.npz", tmp_path / "ref.switched.npz")
    assert new.status == "left_range"
    a, r = read(tmp_path / "a.json"), read(tmp_path / "r.json")
    assert without_timing(a) == without_timing(r)
    bp = [s for s in read(tmp_path / "plain.json")["special_points"] if s["kind"] == "BP"]
    assert a["switched"]["from"]["flow.U"] == pytest.approx(bp[0]["params"]["flow.U"],
                                                            rel=1e-12)


# ---------------------------------------------------------------------- library: PD switch
@pytest.fixture(scope="module")
def mathieu():
    from casfsi.continuation import ContinuationSettings
    from casfsi.continuation.periodic import frequency_response
    from studies.benchmarks._common import oscillator
    system = oscillator("mathieu_duffing", F=0.0, Omega=1.4, eps=0.8)
    st = ContinuationSettings(ds=0.01, ds_max=0.05, max_steps=2000)
    return system, frequency_response(system, 1.4, 2.6, amplitude=0.0, settings=st)


def test_pd_switch_checkpointed_and_resumed(tmp_path, monkeypatch, mathieu):
    """switch(..., checkpoint=Checkpointing(...)) at a PD point: interrupted in its 3rd chunk
    and resumed (the doubled problem rebuilt from the PD point), the period-2 branch equals
    the uninterrupted checkpointed one bit for bit and the plain (unchunked) one to 1e-9."""
    from casfsi.continuation import ContinuationSettings, switch
    from casfsi.continuation.checkpoint import Checkpointing
    from casfsi.continuation.collocation import PeriodicProblem
    system, fr = mathieu
    pd = fr.branch.of_kind("PD")[0]
    st = ContinuationSettings(ds=0.01, ds_max=0.05, max_steps=300)
    ref, ck = tmp_path / "ref.npz", tmp_path / "ck.npz"
    plain = switch(fr.branch, pd, settings=st, problem=fr.problem)
    full = switch(fr.branch, pd, settings=st, problem=fr.problem,
                  checkpoint=Checkpointing(str(ref), 5))
    restore = interrupt_at(monkeypatch, PeriodicProblem, 13)
    with pytest.raises(KeyboardInterrupt):
        switch(fr.branch, pd, settings=st, problem=fr.problem,
               checkpoint=Checkpointing(str(ck), 5))
    restore()
    assert Branch.load(ck).status == "checkpoint"
    again = switch(fr.branch, pd, settings=st, problem=fr.problem,
                   checkpoint=Checkpointing(str(ck), 5, resume=str(ck)))
    same_branch(ck, ref)
    assert again.status == full.status == plain.status == "left_range"
    assert np.array_equal([p.z for p in again.points], [p.z for p in full.points])
    assert again.points[-1].record["period_multiple"] == 2
    ends = [(b.points[-1].lam, [(s.kind.value, s.lam) for s in b.special]) for b in (again, plain)]
    assert ends[0][0] == pytest.approx(ends[1][0], abs=1e-12)
    assert [k for k, _ in ends[0][1]] == [k for k, _ in ends[1][1]]
    np.testing.assert_allclose([v for _, v in ends[0][1]], [v for _, v in ends[1][1]],
                               rtol=1e-9)


# ---------------------------------------------------------------------- torus
VDP = ["frc", "example:van_der_pol", "--set", "F=0.5", "--param", "Omega", "--from", "1.1",
       "--to", "1.2", "--ntst", "20", "--torus", "--torus-steps", "6", "--torus-harmonics", "6",
       "--checkpoint-every", "2"]


@pytest.mark.slow   # about 60 s of wall time on the loaded 2-core machine
@pytest.mark.filterwarnings("ignore:frequency_response. the rest state")
def test_frc_torus_interrupted_and_resumed_equals_uninterrupted(tmp_path, monkeypatch):
    """Ctrl-C in the torus run from the TR point of the forced van der Pol oscillator: the
    resumed run (torus problem rebuilt from the TR point, phase reference restored) gives the
    circles of the uninterrupted run bit for bit."""
    from casfsi.continuation.torus import TorusProblem
    ck, ref = tmp_path / "ck.npz", tmp_path / "ref.npz"
    assert cli.main([*VDP, "--checkpoint", str(ref), "--json", str(tmp_path / "r.json")]) == 0
    args = [*VDP, "--checkpoint", str(ck), "--json", str(tmp_path / "a.json")]
    restore = interrupt_at(monkeypatch, TorusProblem, 4)
    assert cli.main(args) == 130
    restore()
    assert Branch.load(tmp_path / "ck.torus-1.npz").status == "checkpoint"
    assert cli.main([*args, "--resume", str(ck)]) == 0
    torus = same_branch(tmp_path / "ck.torus-1.npz", tmp_path / "ref.torus-1.npz")
    assert len(torus.points) == 7
    a, r = read(tmp_path / "a.json"), read(tmp_path / "r.json")
    assert without_timing(a) == without_timing(r)
    (tr,) = [s for s in a["special_points"] if s["kind"] == "TR"]
    assert abs(tr["params"]["Omega"] - 1.1545) < 2e-4   # the entrainment boundary (test_cli_curves)
    assert len(a["tori"]) == 1
