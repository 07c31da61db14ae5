"""The mechanisms that make a condensed collocation step cheaper, each against an independent
computation of the same quantity.

* the kinematic-pattern test of :meth:`PeriodicProblem._second_order_hT` on the Jacobian
  nonzeros against :meth:`_SecondOrder.detect` on the dense blocks, and the structured
  B_j⁻¹A0_j of the second-order elimination against the full-block LU;
* the one-Function linearisation of an MX System's point (f, ∂f/∂x, ∂f/∂p, ∂f/∂t) against the
  separate calls of the System's Functions;
* the residual read from the Jacobian kernel against the residual kernel, and the corrector's
  kernel calls (one Jacobian kernel per Newton iteration, no residual kernel);
* ``floquet_from="auto"``: the multipliers of a continuation point from the corrector's
  condensation against those of a fresh dense per-interval solve at the converged point.
"""
import types

import casadi as ca
import numpy as np
import pytest

from casfsi import System
from casfsi.continuation import core, floquet, stepper as stepper_mod
from casfsi.continuation.collocation import PeriodicProblem, newton
from casfsi.continuation.collocation_kernels import linearisation_function
from casfsi.continuation.condensation import Condensation, _SecondOrder
from casfsi.system import SystemOrigin
from studies.benchmarks._common import chain


@pytest.fixture(scope="module")
def chain20():
    """20-mass Duffing chain (40 states, blocks of 160 rows: the second-order path)."""
    return chain(20, F=0.3, compile=False)


def test_sparse_pattern_test_equals_the_dense_detection(chain20):
    prob = PeriodicProblem(chain20, "Omega", ntst=6, ncol=4, linear_solver="condensed",
                           compile=False)
    u = 0.05 * np.cos(np.arange(prob.n))
    c = prob._evaluate(u, 1.1)
    hT = prob._second_order_hT(c)
    dense = _SecondOrder.detect(prob.blocks(u, 1.1), prob.nx, prob.basis)
    assert dense is not None and hT is not False
    np.testing.assert_array_equal(hT, dense.hT)
    # h·T of each interval: the mesh step times the period 2π/Ω
    np.testing.assert_allclose(hT, prob.h * 2 * np.pi / 1.1, rtol=1e-14)
    # one q-row entry off the pattern: both tests refuse
    bad = dict(c, J=c["J"].copy())
    k = prob._so_pattern["sel"][3]
    bad["J"].reshape(prob.ntst, -1)[2, k] += 1e-6
    assert prob._second_order_hT(bad) is False
    assert _SecondOrder.detect(prob._dense_blocks(bad), prob.nx, prob.basis) is None


def test_problem_condensation_equals_the_full_block_lu(chain20):
    """The problem's condensation (pattern on the nonzeros, structured first columns, the
    reused dense buffer) against the plain per-interval LU of the dense blocks."""
    prob = PeriodicProblem(chain20, "Omega", ntst=6, ncol=4, linear_solver="condensed",
                           compile=False)
    for seed in (0, 1):  # twice: the buffer reused
        u = 0.05 * np.cos(np.arange(prob.n) + seed)
        c = prob._evaluate(u, 1.1)
        cond = prob._condensation(c)
        blocks = prob.blocks(u, 1.1)
        full = Condensation(blocks, prob.nx)
        assert cond.second_order and not full.second_order
        np.testing.assert_allclose(cond.V, full.V, atol=1e-12 * np.max(np.abs(full.V)))
        # independent: the transfer matrices by numpy's dense solve of each block
        np.testing.assert_allclose(cond.transfer(),
                                   floquet.transfer_matrices(blocks, prob.nx),
                                   atol=1e-12 * np.max(np.abs(full.V)))
        assert cond.sign == full.sign
        assert cond.logdet == pytest.approx(full.logdet, rel=1e-12)


def _duffing_mx(with_jacobian_expression: bool, jac_scale: float = 1.0):
    """Duffing x'' + 2ζx' + x + αx³ = F cos Ωt in MX; optionally with its ∂f/∂x expression
    at hand as a case System has it (``origin.equations.J``)."""
    x, t, p = ca.MX.sym("x", 2), ca.MX.sym("t"), ca.MX.sym("p", 5)
    z, a, F, Om = p[0], p[1], p[2], p[3]
    f = ca.vertcat(x[1], -2 * z * x[1] - x[0] - a * x[0] ** 3 + F * ca.cos(Om * t))
    J = ca.jacobian(f, x)
    origin = SystemOrigin(equations=types.SimpleNamespace(J=jac_scale * J)) \
        if with_jacobian_expression else None
    return System.from_expr(f, x, p, t, param_names=["zeta", "alpha", "F", "Omega", "eps"],
                            defaults=[0.05, 1.0, 0.3, 2.0, 0.0], labels=["x", "v"],
                            forcing_parameter="Omega", name="duffing_mx_lin", compile=False,
                            jac_x=J, origin=origin)


def _calls(fun):
    return {fun.instruction_MX(k).which_function().name()
            for k in range(fun.n_instructions()) if fun.instruction_id(k) == ca.OP_CALL}


def test_one_function_linearisation_equals_the_separate_calls():
    joint, apart = _duffing_mx(True), _duffing_mx(False)
    assert linearisation_function(joint) is not None and linearisation_function(apart) is None
    pj = PeriodicProblem(joint, "Omega", ntst=8, ncol=4, compile=False)
    pa = PeriodicProblem(apart, "Omega", ntst=8, ncol=4, compile=False)
    assert "rhs_lin" in _calls(pj._jac_fun) and "jac_x" not in _calls(pj._jac_fun)
    assert {"rhs", "jac_x", "jac_p", "rhs_t"} <= _calls(pa._jac_fun)
    rng = np.random.default_rng(5)
    u = 0.3 * rng.normal(size=pj.n)
    Fj, lj = pj.jacobian(u, 1.7)
    Fa, la = pa.jacobian(u, 1.7)
    # the same expressions evaluated in one graph or in four: rounding; assert 1e-12
    np.testing.assert_allclose(Fj.toarray(), Fa.toarray(), atol=1e-12)
    np.testing.assert_allclose(lj, la, atol=1e-12)   # ∂/∂Ω: ∂f/∂p and ∂f/∂t through T(Ω)
    np.testing.assert_allclose(pj.residual(u, 1.7), pa.residual(u, 1.7), atol=1e-12)
    # a ∂f/∂x expression that is not the System's: refused by the probe
    assert linearisation_function(_duffing_mx(True, jac_scale=1.5)) is None


def test_residual_from_the_jacobian_kernel_and_one_kernel_call_per_iteration(chain20):
    prob = PeriodicProblem(chain20, "Omega", ntst=6, ncol=4, linear_solver="condensed",
                           compile=False)
    u = 0.02 * np.sin(np.arange(prob.n))
    r_kernel = prob.residual(u, 1.1)      # no cached evaluation: the residual kernel
    prob._evaluate(u, 1.1)
    np.testing.assert_allclose(prob.residual(u, 1.1), r_kernel, rtol=0, atol=1e-15)
    calls = {"jacobian": 0, "residual": 0}
    kern = prob._kernels
    for name in calls:
        orig = getattr(kern, name)

        def counted(_orig=orig, _name=name):
            calls[_name] += 1
            return _orig()
        setattr(kern, name, counted)
    st = stepper_mod.Stepper(prob, core.ContinuationSettings(ds=0.01, progress=False))
    z0 = np.append(np.zeros(prob.n), 1.1)
    row = np.zeros(prob.n + 1)
    row[-1] = 1.0
    z, fac, it, msg = st.correct(z0, row, 0.0, z0)
    assert z is not None, msg
    assert calls["residual"] == 0 and calls["jacobian"] == it + 1
    # the corrector's solution solves the collocation equations (residual kernel, fresh)
    prob._cache = None
    assert np.max(np.abs(prob.residual(z[:-1], 1.1))) < 1e-10


def test_auto_multipliers_from_the_corrector_equal_those_at_the_point(chain20):
    # the product of the condensation's transfer matrices (the chain's sparse ∂f/∂x would
    # otherwise take the sparse global route, which does not use the condensation)
    prob = PeriodicProblem(chain20, "Omega", ntst=10, ncol=4, linear_solver="condensed",
                           floquet_method="product", compile=False)
    assert prob.floquet_from == "auto"
    u, ok, _ = newton(prob, np.zeros(prob.n), 1.1)
    assert ok
    st = stepper_mod.Stepper(prob, core.ContinuationSettings(ds=0.01, progress=False))
    a, msg = stepper_mod.initial_state(st, u, 1.1, None, 1)
    assert a is not None, msg
    used = []
    orig = prob._condensation

    def spy(c):
        used.append(c["u"])
        return orig(c)
    prob._condensation = spy
    evaluations = []
    kern_jac = prob._kernels.jacobian

    def counted():
        evaluations.append(1)
        return kern_jac()
    prob._kernels.jacobian = counted
    for _ in range(2):
        evaluations.clear()
        b, msg = st.step(a, 0.01)
        assert b is not None, msg
        n = prob.n
        assert len(evaluations) == b.iterations + 1   # the corrector's only
        # the multipliers came from the corrector's (last) condensation, no new one
        assert np.array_equal(used[-1], b.factor.F_u.evaluated_at[0])
        assert not np.array_equal(used[-1], b.z[:n])
        # independent: numpy's dense per-interval solve of the blocks at the converged point
        mu_pt, _ = floquet.multipliers(prob.blocks(b.z[:n], b.z[n]), prob.nx)
        np.testing.assert_allclose(np.sort_complex(np.asarray(b.stability.values)),
                                   np.sort_complex(mu_pt), atol=1e-10)
        a = b
    # "point" always evaluates at the converged point
    prob.floquet_from = "point"
    b, _ = st.step(a, 0.01)
    assert np.array_equal(used[-1], b.z[:prob.n])
