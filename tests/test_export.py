"""Standalone C export: compiled with cc, called through ctypes, equal to the System."""
import ctypes
import math
import shutil
import subprocess

import numpy as np
import pytest

from casfsi.analysis.export import auto_par_index, export_auto, export_c
from casfsi.model.lagrange import system_from_case

pytestmark = pytest.mark.skipif(shutil.which("cc") is None, reason="needs a C compiler")


@pytest.fixture(scope="module")
def plate():
    return system_from_case("plate-pulsatile", compile=False)


def _build(tmp, src, lib):
    subprocess.run(["cc", "-O1", "-fPIC", "-shared", str(src), "-o", str(tmp / lib), "-lm"],
                   check=True, capture_output=True)
    return ctypes.CDLL(str(tmp / lib))


def _call(lib, fname, args, n_out):
    """Call a CasADi-generated function through its C API (work sizes from <fname>_work)."""
    LL = ctypes.c_longlong
    sz = [LL() for _ in range(4)]
    getattr(lib, f"{fname}_work")(*[ctypes.byref(s) for s in sz])
    bufs = [np.ascontiguousarray(a, dtype=float) for a in args]
    arg = (ctypes.c_void_p * max(sz[0].value, len(bufs)))(*[b.ctypes.data for b in bufs])
    out = np.zeros(n_out)
    res = (ctypes.c_void_p * max(sz[1].value, 1))(out.ctypes.data)
    iw = (LL * max(sz[2].value, 1))()
    w = (ctypes.c_double * max(sz[3].value, 1))()
    assert getattr(lib, fname)(arg, res, iw, w, 0) == 0
    return out


def _sparsity(lib, fname):
    fn = getattr(lib, f"{fname}_sparsity_out")
    fn.restype = ctypes.POINTER(ctypes.c_longlong)
    sp = fn(0)
    nrow, ncol = sp[0], sp[1]
    colind = [sp[2 + k] for k in range(ncol + 1)]
    rows = [sp[2 + ncol + 1 + k] for k in range(colind[-1])]
    return nrow, ncol, colind, rows


def test_c_export_matches_system(plate, tmp_path):
    files = export_c(plate, tmp_path, "plate")
    header = files["model_h"].read_text()
    assert "PLATE_N_STATES 58" in header and "flow.Omega" in header and "w1,1_dot" in header
    lib = _build(tmp_path, files["c"], "libplate.so")
    rng = np.random.default_rng(7)
    p = plate.params({"flow.U": 5.0, "flow.Omega": 12.0, "pressure.p_mean": 300.0})
    nrow, ncol, colind, rows = _sparsity(lib, "jac_x")
    for _ in range(3):
        t, x = rng.uniform(0, 1), rng.normal(size=58) * 2e-3
        f = _call(lib, "rhs", [np.array([t]), x, p], 58)
        # the same expression graph compiled by cc: rounding differences only
        np.testing.assert_allclose(f, plate.f(t, x, p), rtol=1e-12, atol=1e-12 * np.abs(f).max())
        nz = _call(lib, "jac_x", [np.array([t]), x, p], len(rows))
        J = np.zeros((nrow, ncol))
        for c in range(ncol):
            for k in range(colind[c], colind[c + 1]):
                J[rows[k], c] = nz[k]
        Jref = plate.dfdx(t, x, p)
        np.testing.assert_allclose(J, Jref, rtol=1e-12, atol=1e-12 * np.abs(Jref).max())


def test_auto_wrapper_is_the_autonomous_system(plate, tmp_path):
    """casfsi_auto_func(u, PAR) on the oscillator orbit equals f(t, x, p) at t = atan2(s,c)/Ω."""
    files = export_auto(plate, tmp_path, "plate", start_orbit=False)   # wrapper only
    f90 = files["f90"].read_text()
    for sub in ("SUBROUTINE FUNC", "SUBROUTINE STPNT", "SUBROUTINE BCND", "SUBROUTINE ICND",
                "SUBROUTINE FOPT", "SUBROUTINE PVLS", "BIND(C, NAME='casfsi_auto_func')"):
        assert sub in f90
    lib = _build(tmp_path, files["auto_c"], "libauto.so")
    p = plate.params({"flow.U": 5.0, "flow.Omega": 12.0})
    par = np.zeros(40)
    for i, v in enumerate(p):
        par[auto_par_index(i) - 1] = v
    t = 0.37
    x = np.random.default_rng(8).normal(size=58) * 1e-3
    u = np.concatenate([x, [math.sin(12.0 * t), math.cos(12.0 * t)]])
    f = np.zeros(60)
    dfdu = np.zeros(60 * 60)
    dfdp = np.zeros(60 * len(p))
    ijac = ctypes.c_int(1)
    ptr = lambda a: a.ctypes.data_as(ctypes.POINTER(ctypes.c_double))
    lib.casfsi_auto_func(ptr(u), ptr(par), ctypes.byref(ijac), ptr(f), ptr(dfdu), ptr(dfdp))
    ref = plate.f(t, x, p)
    np.testing.assert_allclose(f[:58], ref, rtol=1e-10, atol=1e-12 * np.abs(ref).max())
    # on the unit circle the oscillator is s' = Ω c, c' = −Ω s
    np.testing.assert_allclose(f[58:], [12.0 * u[59], -12.0 * u[58]], rtol=1e-12, atol=1e-14)
    J = dfdu.reshape(60, 60, order="F")
    Jref = plate.dfdx(t, x, p)
    np.testing.assert_allclose(J[:58, :58], Jref, rtol=1e-10, atol=1e-10 * np.abs(Jref).max())


def test_codegen_refuses_huge_functions_and_falls_back(tmp_path, monkeypatch):
    """Above MAX_INSTRUCTIONS the Functions are not compiled (gcc memory), but still work."""
    import casadi as ca

    import casfsi.model.codegen as cg
    monkeypatch.setenv("CASFSI_CACHE", str(tmp_path))
    monkeypatch.setattr(cg, "MAX_INSTRUCTIONS", 3)
    x = ca.SX.sym("x")
    f = ca.Function("too_big", [x], [x ** 3 + 2 * x + 1])
    with pytest.warns(RuntimeWarning, match="not compiling"):
        built = cg.compile_functions([f])
    assert not built.compiled and float(built.functions["too_big"](2.0)) == 13.0
    assert not list(tmp_path.glob("*.so"))


def test_autonomous_jacobians_vs_central_differences(plate):
    """The chain-rule Jacobians of the AUTO form (oscillator, t = atan2(s, c)/Ω) vs FD."""
    import casadi as ca

    from casfsi.analysis.export import autonomous_rhs
    u, p, fu, _, dfdu, dfdp = autonomous_rhs(plate)
    fn = ca.Function("a", [u, p], [fu, dfdu, dfdp])
    pv = plate.params({"flow.U": 5.0, "flow.Omega": 12.0})
    t = 0.37
    u0 = np.concatenate([np.random.default_rng(3).normal(size=58) * 1e-3,
                         [0.9 * math.sin(12 * t), 0.9 * math.cos(12 * t)]])   # off the circle too
    f0, Ju, Jp = (np.array(v.full()) for v in fn(u0, pv))
    h = 1e-5     # |f| ~ 1e4: rounding ~1e-16*1e4/h and truncation ~h^2 |f'''| both << 1e-6
    fd_u = np.column_stack([(np.array(fn(u0 + h * e, pv)[0]) - np.array(fn(u0 - h * e, pv)[0]))
                            .ravel() / (2 * h) for e in np.eye(60)[58:]])
    fd_p = np.column_stack([(np.array(fn(u0, pv + hp * e)[0]) - np.array(fn(u0, pv - hp * e)[0]))
                            .ravel() / (2 * hp) for e, hp in zip(np.eye(len(pv)),
                                                                  1e-4 * np.maximum(np.abs(pv), 1))])
    # central differences (parameter steps 1e-4 relative: f is at most quadratic in U, linear
    # in p_mean, ζ, χ, smooth in Ω); assert 1e-6 of the largest entry
    np.testing.assert_allclose(Ju[:, 58:], fd_u, atol=1e-6 * np.abs(fd_u).max())
    np.testing.assert_allclose(Jp, fd_p, atol=1e-6 * np.abs(fd_p).max())
