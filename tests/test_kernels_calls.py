"""Kernels that call the System's compiled Functions instead of inlining the model
(:func:`casfsi.continuation.collocation_kernels.interval_functions_mx`,
:func:`casfsi.continuation.curves_periodic._second_derivative_calls`), each against an
independent computation:

* on small forced and autonomous models, the interval residual/Jacobian and the curve
  kernels' second derivatives (one and two pairs) against the inlined SX kernels (AD of the
  scalar graph: ``jtimes`` and ``gradient``), for the model written in SX and in MX;
* on a pulse-wave MX System (dacron-pulsewave, reduced basis, c0 = 3.6 m/s), the curve
  kernel's r_p, g_x, g_p against central differences of the collocation residual and
  Jacobian kernels;
* compiled: the kernel of an SX System above the inlining size is generated as C that calls
  the System's library (linked to it), and gives the inlined kernel's Jacobian and residual.
"""
import warnings
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from casfsi import System
from casfsi.continuation import collocation_kernels as ck
from casfsi.continuation.collocation import PeriodicProblem
from casfsi.continuation.curves_periodic import _second_derivative_function
from casfsi.model.codegen import linked_libraries


def _duffing(S, name, compile=False):
    """x'' + 2ζx' + x + αx³ + εx²x' = F cos Ωt (forced; parameters ζ, α, F, Ω, ε)."""
    x, t, p = S.sym("x", 2), S.sym("t"), S.sym("p", 5)
    z, a, F, Om, e = p[0], p[1], p[2], p[3], p[4]
    f = ca.vertcat(x[1], -2 * z * x[1] - x[0] - a * x[0] ** 3 + F * ca.cos(Om * t)
                   + e * x[0] ** 2 * x[1])
    return System.from_expr(f, x, p, t, param_names=["zeta", "alpha", "F", "Omega", "eps"],
                            defaults=[0.05, 1.0, 0.3, 2.0, 0.1], labels=["x", "v"],
                            forcing_parameter="Omega", name=name, compile=compile)


def _vdp(S, name):
    """x'' − μ(1 − x²)x' + x − b x³ = 0 (autonomous; parameters μ, b)."""
    x, t, p = S.sym("x", 2), S.sym("t"), S.sym("p", 2)
    f = ca.vertcat(x[1], p[0] * (1 - x[0] ** 2) * x[1] - x[0] + p[1] * x[0] ** 3)
    return System.from_expr(f, x, p, t, param_names=["mu", "b"], defaults=[1.0, 0.1],
                            labels=["x", "v"], name=name, compile=False)


def _dense(outs):
    return [np.asarray(ca.DM(o).full()) for o in outs]


@pytest.mark.parametrize("make, param", [(_duffing, "F"), (_vdp, "mu")])
@pytest.mark.parametrize("S", [ca.SX, ca.MX])
def test_calls_kernels_equal_the_inlined_sx_kernels(make, param, S):
    sx = make(ca.SX, f"{make.__name__}_sx")
    model = sx if S is ca.SX else make(ca.MX, f"{make.__name__}_mx")
    ref_prob = PeriodicProblem(sx, param, 5, 4, compile=False)
    prob = PeriodicProblem(model, param, 5, 4, compile=False)
    rng = np.random.default_rng(11)
    n = model.n_states
    args = [rng.normal(size=5 * n), 0.3, 0.2, 2.5,
            np.asarray(model.defaults) + 0.1 * rng.normal(size=model.n_params)]
    ri, ji = ck.interval_functions(sx, ref_prob.basis, inline=True)
    ro, jo = ck.interval_functions(model, prob.basis, inline=False)
    for a, b in zip(_dense(ji(*args)), _dense(jo(*args))):
        # the same chain rule, evaluated in another order: rounding; assert 1e-12
        np.testing.assert_allclose(b, a, rtol=0, atol=1e-12 * max(1.0, np.max(np.abs(a))))
    np.testing.assert_allclose(_dense([ro(*args)])[0], _dense([ri(*args)])[0], atol=1e-13)
    for pairs in (1, 2):
        fi = _second_derivative_function(ref_prob, pairs, inline=True)
        fo = _second_derivative_function(prob, pairs, inline=False)
        extra = []
        for _ in range(pairs):
            extra += [rng.normal(size=5 * n), rng.normal(), rng.normal(size=4 * n)]
        got, want = _dense(fo(*args, *extra)), _dense(fi(*args, *extra))
        assert np.max(np.abs(want[1])) > 0.1      # the second derivatives are not trivial
        for a, b in zip(want, got):
            np.testing.assert_allclose(b, a, rtol=0, atol=1e-12 * max(1.0, np.max(np.abs(a))))


def _pulse_wave_system():
    """dacron-pulsewave with pulse-wave propagation (c0 = 3.6 m/s), MX backend, 5 dof."""
    from casfsi.case import load_case
    from casfsi.model.lagrange import system_from_case
    ov = {"basis.w": [{"m": [1, 2], "n": [0]}, {"m": [1], "n": [2], "family": "c"}],
          "basis.u": [{"m": [1], "n": [0]}],
          "basis.v": [{"m": [1], "n": [2], "family": "c"}], "flow.wave_speed": 3.6}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return system_from_case(load_case("dacron-pulsewave", ov), compile=False,
                                backend="mx")


def test_pulse_wave_curve_kernel_against_central_differences():
    """r_p, g_x and g_p of the pulse-wave System's curve kernel (calls of its Functions, no AD
    through the model) against central differences of the collocation kernels: r_p of the
    residual in p, g = ∇(wᵀ ∂r/∂x_b v) of the interval Jacobian in x_b and p (forced: T =
    2π/Ω moves with Ω in both)."""
    s = _pulse_wave_system()
    assert ck.is_mx(s) and s.origin.model.pulse_wave
    prob = PeriodicProblem(s, "damping.zeta", 4, 3, compile=False)
    io = prob.iomega
    _, jac = ck.interval_functions(s, prob.basis)
    fun = _second_derivative_function(prob, 1)
    n, m = s.n_states, prob.ncol
    rng = np.random.default_rng(3)
    h_s = s.state_scale
    xb = h_s * rng.normal(size=(m + 1) * n)
    v, w = rng.normal(size=(m + 1) * n), rng.normal(size=m * n)
    p0 = np.asarray(s.defaults, float)
    tau0, h = 0.25, 0.25

    def kernel(x, p):
        r, J, _, _ = jac(x, tau0, h, 2 * np.pi / p[io], p)
        return np.asarray(r).ravel(), np.asarray(ca.DM(J).full())

    def scalar(x, p):
        return float(w @ (kernel(x, p)[1] @ v))

    rp, gx, gp, gT = _dense(fun(xb, tau0, h, 0.0, p0, v, 0.0, w))
    assert float(gT.item()) == 0.0                            # forced: T is not an unknown
    ex = 1e-6 * h_s
    fd_x = np.array([(scalar(xb + ex * e, p0) - scalar(xb - ex * e, p0)) / (2 * ex)
                     for e in np.eye(xb.size)])
    # central differences, step 1e-6 relative: truncation and rounding ~1e-7 of the scale
    np.testing.assert_allclose(gx.ravel(), fd_x, rtol=0, atol=2e-6 * np.max(np.abs(fd_x)))
    for i in [io, s.param_index("damping.zeta"), s.param_index("flow.U")]:
        dp = 1e-6 * max(1.0, abs(p0[i]))
        e = np.zeros_like(p0)
        e[i] = dp
        fd = (scalar(xb, p0 + e) - scalar(xb, p0 - e)) / (2 * dp)
        assert gp.ravel()[i] == pytest.approx(fd, rel=2e-6, abs=2e-6 * np.max(np.abs(fd_x)))
        r_plus, r_minus = kernel(xb, p0 + e)[0], kernel(xb, p0 - e)[0]
        fd_r = (r_plus - r_minus) / (2 * dp)
        # truncation ~1e-6 relative, and the rounding of r (|r|·eps/dp)
        tol = 2e-6 * np.max(np.abs(fd_r)) + 10 * np.finfo(float).eps * \
            np.max(np.abs(r_plus)) / dp
        np.testing.assert_allclose(rp[:, i], fd_r, rtol=0, atol=tol)


def test_compiled_calls_kernel_links_the_system_library(monkeypatch, tmp_path):
    """Above the inlining size the kernel is C calling the System's compiled Functions: its
    library links the System's (the ``lin`` point function of an SX System), and it
    reproduces the inlined kernel."""
    monkeypatch.setenv("CASFSI_CACHE", str(tmp_path))
    s = _duffing(ca.SX, "duffing_calls_linked", compile=True)
    if not s.compiled:
        pytest.skip("no C compiler")
    inl = PeriodicProblem(s, "F", ntst=6, ncol=3)
    monkeypatch.setattr(ck, "INLINE_MAX_INSTRUCTIONS", 0)
    calls = PeriodicProblem(s, "F", ntst=6, ncol=3)
    assert calls._jac_fun.is_a("External", True)
    res_mem, jac_mem = ck.interval_functions(s, calls.basis)
    libs = linked_libraries(jac_mem)       # the System's compiled point linearisation
    assert libs and all(Path(lib).name.startswith("duffing_calls_linked_lin_") for lib in libs)
    rng = np.random.default_rng(4)
    u = 0.3 * rng.normal(size=inl.n)
    J1, l1 = inl.jacobian(u, 0.4)
    J2, l2 = calls.jacobian(u, 0.4)
    np.testing.assert_allclose(J2.toarray(), J1.toarray(), rtol=0, atol=1e-12)
    np.testing.assert_allclose(l2, l1, rtol=0, atol=1e-12)
    inl._cache = calls._cache = None
    np.testing.assert_allclose(calls.residual(u, 0.4), inl.residual(u, 0.4), atol=1e-13)
