"""The compile cache is not trusted by file name: damaged or foreign libraries are rebuilt.

Each test builds a tiny model (a Duffing oscillator, whose right-hand side is written here in
closed form), damages its cached library in one way, and builds it again: the damage must be
detected before the library is loaded (no crash, no dlopen traceback), reported with a one-line
warning, the library rebuilt, and ``System.f`` must equal the closed form.
"""
import json
import os
import subprocess
import sys
import warnings
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from casfsi.model import codegen
from casfsi.system import System

ROOT = Path(__file__).resolve().parents[1]


def duffing(k3=1.0):
    """x'' + 0.1 x' + x + k3 x³ = F cos(Ω t)."""
    x, p, t = ca.SX.sym("x", 2), ca.SX.sym("p", 2), ca.SX.sym("t")
    f = ca.vertcat(x[1], -0.1 * x[1] - x[0] - k3 * x[0] ** 3 + p[0] * ca.cos(p[1] * t))
    return System.from_expr(f, x, p, t, param_names=["F", "Omega"], defaults=[0.3, 1.2],
                            labels=["q", "qd"], forcing_parameter="Omega", name="duffing")


def duffing_f(t, x, F=0.3, Omega=1.2, k3=1.0):
    return np.array([x[1], -0.1 * x[1] - x[0] - k3 * x[0] ** 3 + F * np.cos(Omega * t)])


POINT = (0.7, np.array([0.9, -0.4]))


@pytest.fixture
def cache(tmp_path, monkeypatch):
    monkeypatch.setenv("CASFSI_CACHE", str(tmp_path))
    monkeypatch.delenv("CASFSI_NO_COMPILE", raising=False)
    if codegen.find_compiler() is None:
        pytest.skip("no C compiler: the compile cache is not used")
    return tmp_path


def rebuilt_ok(cache, lib, match):
    """Build again: a rebuild warning matching ``match``, a library whose record verifies, and
    the closed-form right-hand side."""
    with pytest.warns(RuntimeWarning, match=match):
        s = duffing()
    assert s.compiled and s.library == lib
    assert codegen._check_cached(lib, lib.stem.split("_")[-1], list(s.symbolic_functions
                                                                        .values())) is None
    np.testing.assert_allclose(s.f(*POINT), duffing_f(*POINT), rtol=1e-14)
    with warnings.catch_warnings():
        warnings.simplefilter("error")   # the next build is a clean cache hit
        assert duffing().f(*POINT) == pytest.approx(duffing_f(*POINT), rel=1e-14)
    return s


def test_record_written_and_verified(cache):
    s = duffing()
    rec = json.loads(codegen.record_path(s.library).read_text())
    assert rec["size"] == s.library.stat().st_size
    assert [f["name"] for f in rec["functions"]] == ["rhs", "jac_x", "jac_p"]
    assert rec["functions"][0]["in"] == [[1, 1, 1], [2, 1, 2], [2, 1, 2]]
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        b = duffing()
    assert b.library == s.library and b.compiled
    np.testing.assert_allclose(b.f(*POINT), duffing_f(*POINT), rtol=1e-14)


def test_truncated_library_is_rebuilt_in_a_fresh_process(cache):
    """A truncated library crashed every later run with SIGBUS: the child process must exit 0
    with the right value."""
    lib = duffing().library
    data = lib.read_bytes()
    lib.write_bytes(data[: len(data) // 2])
    code = ("import warnings, numpy as np; warnings.simplefilter('always');"
            "import tests.test_cache_integrity as t; s = t.duffing();"
            "print(repr(s.f(*t.POINT).tolist()))")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         env={**__import__("os").environ, "CASFSI_CACHE": str(cache)},
                         timeout=300)
    assert res.returncode == 0, res.stderr[-2000:]
    assert "rejected (size" in res.stderr
    got = np.array(eval(res.stdout.strip().splitlines()[-1]))
    np.testing.assert_allclose(got, duffing_f(*POINT), rtol=1e-14)
    assert lib.read_bytes() != data[: len(data) // 2]


def test_empty_library_is_rebuilt(cache):
    lib = duffing().library
    lib.write_bytes(b"")
    rebuilt_ok(cache, lib, "rejected \\(size 0 B")


def test_garbage_library_is_rebuilt(cache):
    lib = duffing().library
    n = lib.stat().st_size
    lib.write_bytes(np.random.default_rng(0).bytes(n))   # same size, wrong bytes
    rebuilt_ok(cache, lib, "SHA-256 of the library differs")


def test_foreign_library_copied_over_the_name_is_rebuilt(cache):
    """The issue's case: another model's library under this model's name."""
    lib = duffing().library
    x, p, t = ca.SX.sym("x", 2), ca.SX.sym("p", 2), ca.SX.sym("t")
    foreign = System.from_expr(ca.vertcat(x[1], -x[0] + p[0] * ca.sin(p[1] * t)), x, p, t,
                               param_names=["F", "Omega"], defaults=[0.3, 1.2], name="duffing")
    assert foreign.library != lib
    lib.write_bytes(foreign.library.read_bytes())
    rebuilt_ok(cache, lib, "rejected")


def test_forged_record_is_caught_by_the_probe(cache):
    """A foreign library with a record forged to match it passes the byte checks; the probe
    evaluation against the symbolic function catches it (the library is loaded once, it has
    the same function names and sizes, so this is safe), and the library is rebuilt."""
    lib = duffing().library
    x, p, t = ca.SX.sym("x", 2), ca.SX.sym("p", 2), ca.SX.sym("t")
    foreign = System.from_expr(ca.vertcat(x[1], -x[0] + p[0] * ca.sin(p[1] * t)), x, p, t,
                               param_names=["F", "Omega"], defaults=[0.3, 1.2], name="forged")
    lib.write_bytes(foreign.library.read_bytes())
    rec_path = codegen.record_path(lib)
    rec = json.loads(rec_path.read_text())
    rec["size"], rec["sha256"] = lib.stat().st_size, codegen._file_sha256(lib)
    rec["hmac"] = codegen._sign(rec)     # even with this user's key
    rec_path.write_text(json.dumps(rec))
    rebuilt_ok(cache, lib, "rhs: output 0 differs from the symbolic Function")


def test_record_forged_without_the_users_key_is_refused_before_loading(cache, monkeypatch):
    """Someone else's library with a matching record (digest recomputed, not signed with
    this user's key) is never dlopened: ca.external must not be called."""
    lib = duffing().library
    x, p, t = ca.SX.sym("x", 2), ca.SX.sym("p", 2), ca.SX.sym("t")
    foreign = System.from_expr(ca.vertcat(x[1], -x[0] + p[0] * ca.sin(p[1] * t)), x, p, t,
                               param_names=["F", "Omega"], defaults=[0.3, 1.2], name="other")
    lib.write_bytes(foreign.library.read_bytes())
    rec_path = codegen.record_path(lib)
    rec = json.loads(rec_path.read_text())
    rec["size"], rec["sha256"] = lib.stat().st_size, codegen._file_sha256(lib)
    rec["hmac"] = "0" * 64
    rec_path.write_text(json.dumps(rec))
    loaded = []
    real = ca.external
    monkeypatch.setattr(codegen.ca, "external", lambda n, path: loaded.append(
        codegen._file_sha256(Path(path))) or real(n, path))
    s = rebuilt_ok(cache, lib, "not signed with this user's cache key")
    assert codegen._file_sha256(lib) not in (rec["sha256"],) and rec["sha256"] not in loaded
    assert s.compiled


def test_cache_key_is_private_and_replaced_when_not(cache):
    key = cache / ".casfsi-cache-key"
    duffing()
    assert key.stat().st_mode & 0o777 == 0o600
    first = key.read_bytes()
    key.chmod(0o644)            # readable by others: no longer a secret
    with pytest.warns(RuntimeWarning, match="not signed"):
        duffing()
    assert key.read_bytes() != first and key.stat().st_mode & 0o777 == 0o600


def test_missing_or_damaged_record_is_rebuilt(cache):
    lib = duffing().library
    rec = codegen.record_path(lib)
    rec.unlink()
    rebuilt_ok(cache, lib, "no integrity record")
    rec.write_text("{not json")
    rebuilt_ok(cache, lib, "unreadable integrity record")


def test_branch_save_is_atomic(tmp_path, monkeypatch):
    """A checkpoint save interrupted mid-write (Ctrl-C inside np.savez) leaves the previous
    checkpoint intact and loadable, and no temporary file behind."""
    import problems
    from casfsi.continuation import Branch, ContinuationSettings, continue_branch
    pr = problems.diagonal_pitchfork(c=(0.5, 1.0))
    br = continue_branch(pr, np.zeros(2), 0.0,
                         ContinuationSettings(ds=0.05, ds_max=0.1, max_steps=20, lam_max=1.5))
    path = br.save(tmp_path / "ck.npz")
    before = path.read_bytes()
    real = np.savez

    def interrupted(file, **arrays):
        real(file, **arrays)
        with open(file, "r+b") as fh:   # half written when the interrupt arrives
            fh.truncate(len(before) // 3)
        raise KeyboardInterrupt

    monkeypatch.setattr(np, "savez", interrupted)
    with pytest.raises(KeyboardInterrupt):
        br.save(path)
    assert path.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == ["ck.npz"]
    assert len(Branch.load(path).points) == len(br.points)


def test_cache_path_that_is_a_file_is_a_clean_error(tmp_path, monkeypatch, capsys):
    """CASFSI_CACHE naming a regular file used to end in a FileExistsError traceback from the
    first build; now one line, exit status 2, before anything is built."""
    from casfsi.cli import main
    (tmp_path / "cfile").write_text("x")
    monkeypatch.setenv("CASFSI_CACHE", str(tmp_path / "cfile"))
    rc = main(["simulate", "example:duffing", "--periods", "1"])
    err = capsys.readouterr().err
    assert rc == 2 and "Traceback" not in err
    assert err.strip().splitlines() == [err.strip()]
    assert "CASFSI_CACHE=" in err and "not a directory" in err
    assert (tmp_path / "cfile").read_text() == "x"


def test_library_path_occupied_by_a_folder_is_one_line_not_a_traceback(cache):
    """A folder where the cached library goes cannot be replaced by the build: the run (a
    fresh process: the example is built once per process) fails with one line naming the
    path, exit 1, where it used to end in an IsADirectoryError traceback (the fix inside the
    cache -- build beside it and warn -- belongs to casfsi.model.codegen)."""
    def run():
        return subprocess.run([sys.executable, "-m", "casfsi.cli", "simulate", "example:duffing",
                               "--periods", "1"], capture_output=True, text=True, timeout=600,
                              env=dict(os.environ, PYTHONPATH=str(ROOT), CASFSI_CACHE=str(cache)))
    assert run().returncode == 0
    (lib,) = [p for p in cache.glob("duffing_*.so") if "_dyn_" not in p.name]
    lib.unlink()
    lib.mkdir()
    r = run()
    assert "Traceback" not in r.stderr and r.returncode == 1, r.stderr[-2000:]
    line = [ln for ln in r.stderr.splitlines() if ln.startswith("casfsi: failed:")]
    assert len(line) == 1 and "IsADirectoryError" in line[0] and lib.name in line[0]
