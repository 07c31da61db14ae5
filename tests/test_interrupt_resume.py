"""Interrupts stop the run and store nothing interrupted; killed runs resume to the same result.

Real signals where it matters: SIGINT is sent to a running ``casfsi`` subprocess (after its
first checkpoints appear) or, in-process, to this process from a timer thread while CVODES is
integrating. The reference of every resume test is the same command run uninterrupted.
"""
import glob
import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from casfsi.dynamics.sweep import CheckpointStore, SweepSettings, read_checkpoint, run_sweep

ROOT = Path(__file__).resolve().parents[1]


def cli(*args, cwd, **popen):
    """Start ``python -m casfsi.cli ARGS`` with Python's own SIGINT handler installed (a
    background process may inherit SIGINT ignored)."""
    return subprocess.Popen([sys.executable, "-m", "casfsi.cli", *map(str, args)], cwd=cwd,
                            env={**os.environ, "PYTHONPATH": str(ROOT)}, text=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
                            **popen)


def interrupt_when(proc, pattern, timeout=300.0):
    """Send SIGINT to ``proc`` as soon as a file matching ``pattern`` exists; (rc, stderr)."""
    t_end = time.monotonic() + timeout
    while not glob.glob(pattern):
        if proc.poll() is not None:
            out, err = proc.communicate()
            pytest.fail(f"finished (rc {proc.returncode}) before {pattern} appeared:\n{err}")
        if time.monotonic() > t_end:
            proc.kill()
            pytest.fail(f"{pattern} did not appear within {timeout} s")
        time.sleep(0.02)
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=timeout)
    return proc.returncode, err


def finish(proc, timeout=600.0):
    out, err = proc.communicate(timeout=timeout)
    assert proc.returncode == 0, err[-3000:]
    return out, err


def sigint_after(seconds):
    """Deliver a real SIGINT to this process after ``seconds`` (from a timer thread)."""
    timer = threading.Timer(seconds, os.kill, (os.getpid(), signal.SIGINT))
    timer.start()
    return timer


# ---------------------------------------------------------------------- Ctrl-C in CVODES
@pytest.fixture(scope="module")
def ueda():
    from casfsi.dynamics.examples import ueda
    return ueda()


def test_ctrl_c_inside_cvodes_raises_keyboard_interrupt(ueda):
    """CasADi turned the interrupt into ``CV_RHSFUNC_FAIL`` (status "failed"): it must be a
    KeyboardInterrupt, and the previous SIGINT handler must be back afterwards."""
    from casfsi.dynamics.integrate import IntegratorSettings, integrate
    T = ueda.period()
    long_run = IntegratorSettings(max_num_steps=10 ** 9)
    before = signal.getsignal(signal.SIGINT)
    timer = sigint_after(0.5)
    try:
        with pytest.raises(KeyboardInterrupt):   # 10⁶ periods in one CVODES call
            integrate(ueda, [1.0, 0.0], [0.0, 1e6 * T], settings=long_run)
    finally:
        timer.cancel()
    assert signal.getsignal(signal.SIGINT) is before
    tr = integrate(ueda, [1.0, 0.0], [0.0, T], settings=long_run)   # still usable
    assert tr.ok


class InterruptingJob:
    """Sweep job: item < 0 integrates for ever and gets a real SIGINT after 0.5 s."""

    def __call__(self, item):
        from casfsi.dynamics.examples import ueda
        from casfsi.dynamics.integrate import IntegratorSettings, integrate
        s = ueda()
        if item < 0:
            timer = sigint_after(0.5)
            try:
                integrate(s, [1.0, 0.0], [0.0, 1e6 * s.period()],
                          settings=IntegratorSettings(max_num_steps=10 ** 9))
            finally:
                timer.cancel()
        return {"value": float(item), "x": integrate(s, [item, 0.0], [0.0, s.period()]).final}


def test_interrupted_sweep_item_is_not_stored(tmp_path):
    """Ctrl-C stops the sweep (no "failed" item, no further items), keeps the finished item
    and never writes the interrupted one; the rerun computes only what is missing."""
    st = SweepSettings(scheduler="serial", checkpoint_dir=str(tmp_path), progress=False)
    with pytest.raises(KeyboardInterrupt):
        run_sweep(InterruptingJob(), [0.5, -1.0, 0.7], st)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["step_000000.npz"]
    store = CheckpointStore(tmp_path, InterruptingJob())
    assert store.load(1, -1.0) == (False, None)


# ---------------------------------------------------------------------- sweep checkpoints
def test_pickle_checkpoints_are_refused_not_loaded(tmp_path):
    """An old (or planted) pickle file is never unpickled: its payload would create a file."""
    import pickle
    marker = tmp_path / "pwned"

    class Payload:
        def __reduce__(self):
            return (open, (str(marker), "w"))

    (tmp_path / "step_000000.pkl").write_bytes(pickle.dumps({"key": "x", "result": Payload()}))
    st = SweepSettings(scheduler="serial", checkpoint_dir=str(tmp_path), progress=False)
    with pytest.warns(RuntimeWarning, match="pickle checkpoints .* not loaded"):
        res = run_sweep(abs, [-2.0], st)
    assert not marker.exists()
    assert res.computed == [0] and res.results == [2.0]


def test_damaged_or_forged_checkpoints_are_recomputed(tmp_path):
    st = SweepSettings(scheduler="serial", checkpoint_dir=str(tmp_path), progress=False)
    assert run_sweep(abs, [-2.0, -3.0, -4.0], st).computed == [0, 1, 2]
    (tmp_path / "step_000000.npz").write_bytes(b"garbage")
    np.savez(tmp_path / "step_000001.npz", __header__=np.array(json.dumps(
        {"format": "casfsi-sweep-checkpoint", "version": 1,
         "key": CheckpointStore(tmp_path, abs).key(-3.0), "index": 1,
         "result": {"__eval__": "__import__('os')"}})))
    np.savez(tmp_path / "step_000002.npz", obj=np.array([{"a": 1}], dtype=object),
             allow_pickle=True)
    with pytest.warns(RuntimeWarning, match="ignored"):
        res = run_sweep(abs, [-2.0, -3.0, -4.0], st)
    assert res.computed == [0, 1, 2] and res.results == [2.0, 3.0, 4.0]


def test_checkpoint_round_trip_is_exact(tmp_path):
    from casfsi.dynamics.poincare import Diagram
    d = Diagram(param="B", values=np.array([5.0, 6.0]), points=[np.ones((2, 2)), np.zeros((0, 2))],
                finals=np.arange(4.0).reshape(2, 2), periods=[1, None], status=["ok", "failed"],
                labels=("x", "v"), params={"B": 5.0, "k": 0.05},
                settings={"tol": float("nan"), "n": 3, "z": 1 + 2j}, timing={"wall_s": 1.5},
                case="ueda", times=[np.array([0.1, 0.2]), np.zeros(0)])
    store = CheckpointStore(tmp_path, "job")
    store.save(0, 7, (d, [np.inf, -0.0], {"k": (1, "a")}))
    hit, (back, lst, dct) = store.load(0, 7)
    assert hit and lst[0] == np.inf and np.signbit(lst[1]) and dct == {"k": (1, "a")}
    for f in ("values", "finals"):
        assert np.array_equal(getattr(back, f), getattr(d, f))
    assert all(np.array_equal(a, b) for a, b in zip(back.points, d.points))
    assert back.periods == d.periods and back.labels == d.labels and back.case == "ueda"
    assert np.isnan(back.settings["tol"]) and back.settings["z"] == 1 + 2j
    assert store.load(0, 8) == (False, None)   # another item: not this checkpoint


# ---------------------------------------------------------------------- orphaned workers
def test_pool_workers_die_with_a_killed_parent(tmp_path):
    """SIGKILL of the parent (no clean-up runs there) must not leave workers running."""
    script = ("import time; from casfsi.dynamics.sweep import run_sweep, SweepSettings\n"
              "run_sweep(time.sleep, [120, 120], SweepSettings(scheduler='process', workers=2,"
              " progress=False))\n")
    parent = subprocess.Popen([sys.executable, "-c", script], cwd=ROOT,
                              env={**os.environ, "PYTHONPATH": str(ROOT)})

    def children():
        out = []
        for stat in glob.glob("/proc/[0-9]*/stat"):
            try:
                fields = Path(stat).read_text().rsplit(")", 1)[1].split()
                cmd = Path(stat).with_name("cmdline").read_bytes()
            except OSError:
                continue
            if int(fields[1]) == parent.pid and b"spawn_main" in cmd:
                out.append(int(Path(stat).parent.name))
        return out

    t_end = time.monotonic() + 120
    while len(children()) < 2 and time.monotonic() < t_end and parent.poll() is None:
        time.sleep(0.2)
    workers = children()
    assert len(workers) == 2
    time.sleep(1.0)   # the workers have run their initializer and started sleeping
    parent.kill()
    parent.wait()
    t_end = time.monotonic() + 20
    alive = workers
    while alive and time.monotonic() < t_end:
        time.sleep(0.2)
        alive = [pid for pid in workers if _alive(pid)]
    for pid in alive:
        os.kill(pid, signal.SIGKILL)
    assert not alive, "pool workers survived their parent"


def _alive(pid):
    try:
        with open(f"/proc/{pid}/stat") as fh:
            return fh.read().split(")")[-1].split()[0] != "Z"
    except FileNotFoundError:
        return False


# ---------------------------------------------------------------------- poincare
POINCARE = ("poincare", "example:ueda", "--param", "B", "--from", "5", "--to", "12",
            "--steps", "8", "--transient", "60", "--record", "16", "--scheduler", "serial",
            "--rtol", "1e-8", "--atol", "1e-10")


def diagram_of(ck):
    """The finished diagram stored by the sweep in checkpoint folder ``ck``."""
    header, result = read_checkpoint(Path(ck, "step_000000.npz"))
    return result


def test_poincare_interrupted_and_resumed_equals_uninterrupted(tmp_path):
    ck, ref = tmp_path / "ck", tmp_path / "ref"
    proc = cli(*POINCARE, "--checkpoint", ck, "--json", tmp_path / "a.json", cwd=tmp_path)
    rc, err = interrupt_when(proc, str(ck / "diagram_*" / "step_000001.npz"))
    assert rc == 130, err[-3000:]
    assert "interrupted" in err and not (tmp_path / "a.json").exists()
    steps = sorted(ck.glob("diagram_*/step_*.npz"))
    assert 2 <= len(steps) < 8 and not (ck / "step_000000.npz").exists()
    for path in steps:     # only finished steps were stored, none as a failure
        _, (pts, t, x, per, status) = read_checkpoint(path)
        assert status == "ok" and pts.shape[0] >= 16 and np.all(np.isfinite(pts))
    finish(cli(*POINCARE, "--checkpoint", ck, "--json", tmp_path / "a.json", cwd=tmp_path))
    finish(cli(*POINCARE, "--checkpoint", ref, "--json", tmp_path / "b.json", cwd=tmp_path))
    a, b = diagram_of(ck), diagram_of(ref)
    assert a.timing["loaded_steps"] == len(steps) and b.timing["loaded_steps"] == 0
    assert a.status == b.status == ["ok"] * 8 and a.periods == b.periods
    assert all(np.array_equal(p, q) for p, q in zip(a.points, b.points))
    assert np.array_equal(a.finals, b.finals)
    sa, sb = (json.loads((tmp_path / n).read_text()) for n in ("a.json", "b.json"))
    assert sa["sweeps"][0]["periods"] == sb["sweeps"][0]["periods"]


# ---------------------------------------------------------------------- static and frc
STATIC = ("static", "plate-pulsatile", "--param", "flow.U", "--to", "12", "--set", "flow.U=0",
          "--checkpoint-every", "3")


def branch_arrays(path):
    from casfsi.continuation.branch import Branch
    b = Branch.load(path)
    return b, np.array([pt.z for pt in b.points]), [(sp.kind.value, sp.lam) for sp in b.special]


def without_timing(summary):
    return {k: v for k, v in summary.items() if k != "timing"}


def test_static_interrupted_and_resumed_equals_uninterrupted(tmp_path, monkeypatch, capsys):
    """Ctrl-C in the middle of a chunk (simulated: KeyboardInterrupt from the 27th stability
    evaluation): exit 130, the checkpoint holds only the finished chunks; --resume gives the
    branch and JSON of the uninterrupted run bit for bit, and its special points agree with
    a plain run (no checkpoints) to 1e-12."""
    from casfsi import cli
    from casfsi.continuation.equilibria import EquilibriumProblem
    ck, ref = tmp_path / "ck.npz", tmp_path / "ref.npz"
    assert cli.main([*STATIC, "--checkpoint", str(ref), "--json", str(tmp_path / "ref.json")]) \
        == 0
    assert cli.main([*STATIC[:-2], "--json", str(tmp_path / "plain.json")]) == 0
    real, calls = EquilibriumProblem.stability, []

    def interrupted(self, *a, **k):
        calls.append(1)
        if len(calls) == 27:
            raise KeyboardInterrupt
        return real(self, *a, **k)

    monkeypatch.setattr(EquilibriumProblem, "stability", interrupted)
    rc = cli.main([*STATIC, "--checkpoint", str(ck), "--json", str(tmp_path / "a.json")])
    assert rc == 130 and not (tmp_path / "a.json").exists()
    saved, z_saved, _ = branch_arrays(ck)
    assert saved.status == "checkpoint" and saved.timing["steps"] == 9
    monkeypatch.setattr(EquilibriumProblem, "stability", real)
    assert cli.main([*STATIC, "--resume", str(ck), "--checkpoint", str(ck),
                     "--json", str(tmp_path / "a.json")]) == 0
    (b, z, sp), (b_ref, z_ref, sp_ref) = branch_arrays(ck), branch_arrays(ref)
    assert b.status == b_ref.status == "left_range" and sp == sp_ref
    assert np.array_equal(z[:len(z_saved)], z_saved) and np.array_equal(z, z_ref)
    a, r, plain = (json.loads((tmp_path / f"{n}.json").read_text())
                   for n in ("a", "ref", "plain"))
    assert without_timing(a) == without_timing(r)
    lam = [s["params"]["flow.U"] for s in a["special_points"]]
    lam_plain = [s["params"]["flow.U"] for s in plain["special_points"]]
    np.testing.assert_allclose(lam, lam_plain, rtol=1e-12)


def test_resume_of_another_run_is_a_clean_error(tmp_path):
    from casfsi import cli
    ck = tmp_path / "ck.npz"
    assert cli.main([*STATIC, "--checkpoint", str(ck)]) == 0
    args = ["static", "plate-pulsatile", "--param", "pressure.p_mean",
            "--to", "100", "--resume", str(ck)]
    assert cli.main(args) == 2
    (tmp_path / "bad.npz").write_bytes(b"not a zip")
    assert cli.main([*STATIC, "--resume", str(tmp_path / "bad.npz")]) == 2


FRC = ("frc", "plate-pulsatile", "--inplane", "quasi-static", "--case-set",
       "pressure.gradient_load=false", "--set", "flow.U=6.806", "--set", "flow.ratio=0.03",
       "--param", "flow.Omega", "--from", "8.3", "--to", "6.6", "--ntst", "40",
       "--checkpoint-every", "3")


def test_frc_killed_by_sigint_and_resumed_equals_uninterrupted(tmp_path):
    """A real SIGINT once the first checkpoint exists: exit 130, the checkpoint keeps the
    finished chunks (status "checkpoint"); the resumed run reproduces the uninterrupted
    run's branch bit for bit (PD at Ω = 7.309 rad/s included)."""
    ck, ref = tmp_path / "ck.npz", tmp_path / "ref.npz"
    proc = cli(*FRC, "--checkpoint", ck, "--json", tmp_path / "a.json", cwd=tmp_path)
    rc, err = interrupt_when(proc, str(ck))
    assert rc == 130, err[-3000:]
    assert not (tmp_path / "a.json").exists()
    saved, z_saved, _ = branch_arrays(ck)
    assert saved.status == "checkpoint"
    finish(cli(*FRC, "--checkpoint", ck, "--resume", ck, "--json", tmp_path / "a.json",
               cwd=tmp_path))
    finish(cli(*FRC, "--checkpoint", ref, "--json", tmp_path / "r.json", cwd=tmp_path))
    (b, z, sp), (b_ref, z_ref, sp_ref) = branch_arrays(ck), branch_arrays(ref)
    assert b.status == b_ref.status == "left_range"
    assert np.array_equal(z[:len(z_saved)], z_saved) and np.array_equal(z, z_ref)
    assert sp == sp_ref and any(k == "PD" and abs(lam - 7.3092) < 1e-3 for k, lam in sp)
    a, r = (json.loads((tmp_path / n).read_text()) for n in ("a.json", "r.json"))
    assert a["special_points"] == r["special_points"] and a["branch"] == r["branch"]


# ---------------------------------------------------------------------- Ctrl-C in the
# ---------------------------------------------------------------------- continuation's CVODES
@pytest.mark.parametrize("where", ["orbit_from_simulation", "monodromy_by_integration"])
def test_ctrl_c_in_the_continuations_cvodes_calls_is_an_interrupt(ueda, where):
    """The CVODES calls of the periodic-orbit start and of the monodromy check: Ctrl-C is a
    KeyboardInterrupt (CasADi made it a RuntimeError 'rhs failed'), the handler restored."""
    from casfsi.continuation.collocation import PeriodicProblem
    from casfsi.continuation.floquet import monodromy_by_integration
    from casfsi.continuation.periodic import orbit_from_simulation
    before = signal.getsignal(signal.SIGINT)
    timer = sigint_after(0.3)
    try:
        with pytest.raises(KeyboardInterrupt):
            if where == "orbit_from_simulation":
                prob = PeriodicProblem(ueda, "B", 10, 3, compile=False)
                orbit_from_simulation(prob, 7.5, [1.0, 0.0], periods=10 ** 5, tol=1e-13)
            else:
                monodromy_by_integration(ueda, [1.0, 0.0], ueda.defaults, 1e6 * ueda.period(),
                                         tol=1e-13)
    finally:
        timer.cancel()
    assert signal.getsignal(signal.SIGINT) is before


# ---------------------------------------------------------------------- damaged stage files
@pytest.mark.parametrize("damage", [b"PK\x03\x04garbage", b"", b"not a zip"])
def test_damaged_branch_file_of_a_stored_stage_is_recomputed(tmp_path, damage):
    """A stage whose branch file was truncated or overwritten (a zip header and garbage used
    to escape as zipfile.BadZipFile, a traceback of ``--resume``) is computed again, with a
    message; the recomputed branch of λ + x² = 0 has its fold at λ = 0 (closed form)."""
    import casadi as ca

    from casfsi import System
    from casfsi.continuation import ContinuationSettings, EquilibriumProblem, continue_branch
    from casfsi.stages import StageCache
    x, p = ca.SX.sym("x"), ca.SX.sym("lam")
    s = System.from_expr(p + x ** 2, x, p, param_names=["lam"], defaults=[-1.0], compile=False)

    def stage():
        calls.append(1)
        return {"b": continue_branch(EquilibriumProblem(s, "lam"), [-1.0], -1.0,
                                     ContinuationSettings(ds=0.05, lam_min=-1.0, lam_max=1.0))}
    calls, msgs = [], []
    StageCache(tmp_path, {"k": 1}, resume=True, log=msgs.append).run("s", stage)
    (stored,) = tmp_path.glob("s.*branch.npz")
    stored.write_bytes(damage)
    got = StageCache(tmp_path, {"k": 1}, resume=True, log=msgs.append).run("s", stage)
    assert calls == [1, 1] and "not readable" in msgs[-1] and "recomputed" in msgs[-1]
    assert [sp.kind.value for sp in got["b"].special] == ["LP"]
    assert abs(got["b"].special[0].lam) < 1e-10
