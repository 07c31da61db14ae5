"""Collocation basis and the compiled interval kernels of :mod:`.collocation`.

:class:`CollocationBasis` holds the nodes, collocation points, quadrature weights and the
Lagrange value/derivative matrices of one interval (equispaced or Gauss-Lobatto nodes with
Gauss-Legendre points, or Radau IIA); :func:`interval_functions` builds the CasADi residual
and Jacobian of one mesh interval (small SX models: inlined and differentiated; MX models and
SX models above :data:`INLINE_MAX_INSTRUCTIONS`: calls of the System's compiled Functions
with the chain rule written out, :func:`interval_functions_mx`);
:class:`Kernels` maps them over all intervals through zero-copy buffers.
"""
from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

__all__ = ["CollocationBasis", "radau_points", "is_mx", "interval_functions",
           "interval_functions_mx", "point_linearisation", "linearisation_function", "Kernels",
           "INLINE_MAX_INSTRUCTIONS"]


# ---------------------------------------------------------------------------- basis
@dataclass(frozen=True)
class CollocationBasis:
    """Lagrange basis on one mesh interval, ζ ∈ [0, 1].

    Attributes
    ----------
    ncol : int, number of Gauss-Legendre collocation points (polynomial degree)
    nodes : np.ndarray (ncol+1,), interpolation nodes ζ_k (0 and 1 included)
    z : np.ndarray (ncol,), Gauss-Legendre points on [0, 1]
    w : np.ndarray (ncol,), Gauss-Legendre weights on [0, 1] (sum 1)
    L : np.ndarray (ncol, ncol+1), L_k(z_c)
    D : np.ndarray (ncol, ncol+1), L_k'(z_c) (derivative in ζ)
    dm : np.ndarray (ncol+1,), the constant ncol-th derivative of L_k

    >>> b = CollocationBasis.make(3)
    >>> round(float(b.w.sum()), 12)
    1.0
    """

    ncol: int
    nodes: np.ndarray
    z: np.ndarray
    w: np.ndarray
    L: np.ndarray
    D: np.ndarray
    dm: np.ndarray

    @staticmethod
    def make(ncol: int, nodes: str = "equispaced") -> "CollocationBasis":
        """Basis of degree ``ncol`` with ``nodes`` "equispaced" (AUTO-07p), "lobatto" (both
        collocated at the Gauss–Legendre points) or "radau" (Radau IIA: interpolation at 0
        and the ncol right Radau points, collocated at those points; see :func:`radau_points`).
        """
        if not 2 <= int(ncol) <= 7:
            raise ValueError(f"ncol must be in 2..7, got {ncol}")
        m = int(ncol)
        if nodes == "equispaced":
            zeta = np.linspace(0.0, 1.0, m + 1)
        elif nodes == "lobatto":
            inner = np.polynomial.legendre.Legendre.basis(m).deriv().roots()
            zeta = np.concatenate([[0.0], 0.5 * (np.sort(inner.real) + 1.0), [1.0]])
        elif nodes == "radau":
            zeta = np.concatenate([[0.0], radau_points(m)[0]])
        else:
            raise ValueError(f"nodes must be 'equispaced', 'lobatto' or 'radau', got {nodes!r}")
        if nodes == "radau":
            z, w = radau_points(m)
        else:
            xg, wg = np.polynomial.legendre.leggauss(m)
            z, w = 0.5 * (xg + 1.0), 0.5 * wg
        polys = [_lagrange_poly(zeta, k) for k in range(m + 1)]
        L = np.array([[np.polyval(pk, zc) for pk in polys] for zc in z])
        D = np.array([[np.polyval(np.polyder(pk), zc) for pk in polys] for zc in z])
        dm = np.array([np.polyder(pk, m)[0] for pk in polys])
        return CollocationBasis(m, zeta, z, w, L, D, dm)

    def values(self, zeta) -> np.ndarray:
        """Lagrange basis values at points ``zeta`` (array (len(zeta), ncol+1))."""
        zeta = np.atleast_1d(np.asarray(zeta, float))
        out = np.ones((zeta.size, self.ncol + 1))
        for k in range(self.ncol + 1):
            for l in range(self.ncol + 1):
                if l != k:
                    out[:, k] *= (zeta - self.nodes[l]) / (self.nodes[k] - self.nodes[l])
        return out


def radau_points(m: int):
    """Right Radau points and weights on [0, 1]: the m roots of P_m(2ζ−1) − P_{m−1}(2ζ−1)
    (ζ = 1 included) and the quadrature weights exact to degree 2m − 2.

    Collocation at these points is the Radau IIA method: order 2m − 1 at the mesh points
    (Gauss: 2m), stability function the (m−1, m) Padé approximant of exp, R(z) → 0 as
    z → −∞ (L-stable; Gauss: the (m, m) approximant, |R| → 1), so that a strongly damped fast
    mode under-resolved by the mesh (|λ|·h·T ≫ 1) gets a multiplier near 0, as exp(λT).
    """
    leg = np.polynomial.legendre.Legendre
    z = 0.5 * (np.sort((leg.basis(m) - leg.basis(m - 1)).roots().real) + 1.0)
    z[-1] = 1.0
    V = np.vander(z, m, increasing=True).T                  # rows: moments ζ^k, k < m
    w = np.linalg.solve(V, 1.0 / np.arange(1, m + 1))
    return z, w


def _lagrange_poly(nodes, k):
    """Coefficients (np.polyval order) of the k-th Lagrange polynomial on ``nodes``."""
    others = np.delete(nodes, k)
    return np.poly(others) / np.prod(nodes[k] - others)


# ---------------------------------------------------------------------------- compiled kernels
def is_mx(system) -> bool:
    """True when the System's right-hand side is an MX graph (large tabled models)."""
    return isinstance(system.f_expr, ca.MX)


#: An SX System's kernel is inlined (the model expanded into scalar C and differentiated, the
#: fastest code for small models) while it has at most this many instructions (summed over its
#: Functions); above, and for every MX System, the kernel calls the System's compiled
#: Functions instead (:func:`interval_functions_mx`), so that no kernel recompiles the model.
#: gcc -O2 compiles CasADi's straight-line C at ≈ 3000 instructions per CPU second (25-mass
#: chain: 26k instructions, 8.8 s; plate 9 w modes: 159k, at -O1): 10k keeps an inlined kernel
#: at about 3 s.
INLINE_MAX_INSTRUCTIONS = 10_000


def _instructions(functions) -> int:
    return sum(int(f.n_instructions()) for f in functions)


def interval_functions(system, basis: CollocationBasis, inline: bool | None = None):
    """CasADi Functions of one interval: residual and (residual, ∂/∂xb, ∂/∂T, ∂/∂p).

    SX systems: the right-hand side is inlined and the interval Jacobian is taken by AD of
    the scalar graph (fastest C for small models) while the two have at most
    :data:`INLINE_MAX_INSTRUCTIONS` instructions. MX systems and larger SX ones:
    :func:`interval_functions_mx` (calls of the compiled model). ``inline`` True/False forces
    one form (SX systems).
    """
    if is_mx(system) or inline is False:
        return interval_functions_mx(system, basis)
    n, m = system.n_states, basis.ncol
    xb = ca.SX.sym("xb", (m + 1) * n)
    tau0, h, T = ca.SX.sym("tau0"), ca.SX.sym("h"), ca.SX.sym("T")
    p = ca.SX.sym("p", system.n_params)
    X = ca.reshape(xb, n, m + 1)
    rhs = system.symbolic_functions["rhs"]
    rows = []
    for c in range(m):
        xc = ca.mtimes(X, ca.DM(basis.L[c]))
        dxc = ca.mtimes(X, ca.DM(basis.D[c]))
        tc = T * (tau0 + h * basis.z[c])
        rows.append(dxc - h * T * rhs(tc, xc, p))
    r = ca.vertcat(*rows)
    args, names = [xb, tau0, h, T, p], ["xb", "tau0", "h", "T", "p"]
    res = ca.Function("coll_res", args, [r], names, ["r"])
    jac = ca.Function("coll_jac", args,
                      [r, ca.jacobian(r, xb), ca.densify(ca.jacobian(r, T)),
                       ca.densify(ca.jacobian(r, p))], names, ["r", "J", "JT", "Jp"])
    if inline is None and _instructions([res, jac]) > INLINE_MAX_INSTRUCTIONS:
        return interval_functions_mx(system, basis)
    return res, jac


def point_linearisation(system):
    """``point(t, x, p) -> (f, ∂f/∂x, ∂f/∂p, ∂f/∂t)`` as calls of the System's compiled
    Functions: one call of its ``lin`` point function (SX systems, and MX systems whose ∂f/∂x
    expression :func:`linearisation_function` accepts: shared subexpressions evaluated once,
    one call instead of four — 25-mass chain: 1.7 µs per call of a compiled Function), else
    the System's ``rhs``, ``jac_x``, ``jac_p`` and its ``rhs_t`` point function
    (:meth:`casfsi.system.System.point_function`)."""
    if not is_mx(system) or linearisation_function(system) is not None:
        lin = system.point_function("lin")

        def point(tc, xc, p):
            return lin(tc, xc, p)
        return point
    fs = system.functions
    rhs, jac_x, jac_p = fs["rhs"], fs["jac_x"], fs["jac_p"]
    rhs_t = system.point_function("rhs_t")

    def point(tc, xc, p):
        return rhs(tc, xc, p), jac_x(tc, xc, p), jac_p(tc, xc, p), rhs_t(tc, xc, p)
    return point


def interval_functions_mx(system, basis: CollocationBasis):
    """The interval Functions as calls of the System's Functions (MX systems and SX systems
    whose inlined kernel is large, see :func:`interval_functions`).

    With r_c = Σ_k D_ck x_k − h T f(t_c, x_c, p), t_c = T (τ_0 + h z_c), x_c = Σ_k L_ck x_k
    (chain rule written out, no AD through the model):

        ∂r_c/∂x_k = D_ck I − h T L_ck ∂f/∂x(t_c, x_c, p)        (the System's ``jac_x``)
        ∂r_c/∂T   = −h f − h T (τ_0 + h z_c) ∂f/∂t               (``rhs_t``)
        ∂r_c/∂p   = −h T ∂f/∂p                                   (the System's ``jac_p``)

    The Jacobian Function calls the System's *compiled* Functions (:func:`point_linearisation`:
    one ``lin`` Function of the point evaluating f, ∂f/∂x, ∂f/∂p, ∂f/∂t with their common
    subexpressions once — 48-dof shell 1.70 ms per point against 2.54 ms for four calls — or
    the four) and assembles the block from ∂f/∂x on the pattern P = (∂f/∂x ∪ I): per point two
    outer products (nnz(P) × (ncol+1)), then one gather into the block's CSC order. Its C
    (:func:`casfsi.model.codegen.compile_functions`, linked to the libraries of the Functions
    it calls) holds only these few operations: < 1 s of gcc whatever the model. The residual
    Function calls the System's in-memory ``rhs`` (differentiable, for the IPOPT corrector and
    :meth:`~casfsi.continuation.collocation.PeriodicProblem.residual_expr`); its C has one
    copy of ``rhs``.
    """
    n, m = system.n_states, basis.ncol
    point = point_linearisation(system)
    rhs_sym = system.symbolic_functions["rhs"]
    P = system.symbolic_functions["jac_x"].sparsity_out(0) + ca.Sparsity.diag(n)
    block, perm, eye_nz = _block_layout(P, m)
    xb = ca.MX.sym("xb", (m + 1) * n)
    tau0, h, T = ca.MX.sym("tau0"), ca.MX.sym("h"), ca.MX.sym("T")
    p = ca.MX.sym("p", system.n_params)
    X = ca.reshape(xb, n, m + 1)
    rows, rows_sym, Z, jT, jp = [], [], [], [], []
    for c in range(m):
        xc = ca.mtimes(X, ca.DM(basis.L[c]))
        dxc = ca.mtimes(X, ca.DM(basis.D[c]))
        sc = tau0 + h * basis.z[c]
        tc = T * sc
        fc, Jc, Jpc, ftc = point(tc, xc, p)
        hT = h * T
        rows.append(dxc - hT * fc)
        rows_sym.append(dxc - hT * rhs_sym(tc, xc, p))
        # [D_c0 I ... D_cm I] − hT [L_c0 J ... L_cm J], on the pattern P = J ∪ I per block:
        # the nonzeros (nnz(P) × (m+1)) as two outer products
        Jnz = ca.project(Jc, P).nz[:]
        Z.append(ca.mtimes(ca.DM(eye_nz), ca.DM(basis.D[c]).T)
                 - hT * ca.mtimes(Jnz, ca.DM(basis.L[c]).T))
        jT.append(-h * fc - hT * sc * ftc)
        jp.append(-hT * Jpc)
    Jblock = ca.MX(block, ca.vec(ca.horzcat(*Z))[perm])   # one gather into CSC order
    args, names = [xb, tau0, h, T, p], ["xb", "tau0", "h", "T", "p"]
    res = ca.Function("coll_res", args, [ca.vertcat(*rows_sym)], names, ["r"])
    jac = ca.Function("coll_jac", args,
                      [ca.vertcat(*rows), Jblock, ca.densify(ca.vertcat(*jT)),
                       ca.densify(ca.vertcat(*jp))], names, ["r", "J", "JT", "Jp"])
    return res, jac


def _block_layout(P: ca.Sparsity, m: int):
    """The interval Jacobian's pattern (m·n × (m+1)·n, block (c, k) = P) and the permutation
    that takes the stacked nonzeros Z (column-major over c, then k, then P's nonzeros) to its
    CSC order; and the indicator of P's diagonal nonzeros (the identity on P)."""
    n, nnz = P.size1(), P.nnz()
    colind = np.array(P.colind())
    prow = np.array(P.row())
    rows, cols, perm = [], [], []
    for k in range(m + 1):
        for j in range(n):
            span = np.arange(colind[j], colind[j + 1])
            for c in range(m):
                rows.append(c * n + prow[span])
                cols.append(np.full(span.size, k * n + j))
                perm.append(c * (m + 1) * nnz + k * nnz + span)
    rows, cols, perm = (np.concatenate(a) for a in (rows, cols, perm))
    block = ca.Sparsity.triplet(m * n, (m + 1) * n, rows.tolist(), cols.tolist())
    # triplet() sorts into CSC order: (column, row) lexicographic, the order built above
    assert np.array_equal(np.array(block.row()), rows)
    pcols = np.repeat(np.arange(n), np.diff(colind))
    eye_nz = (prow == pcols).astype(float).reshape(-1, 1)
    return block, perm.tolist(), eye_nz


def _jac_x_expression(system):
    """The MX expression of the System's ∂f/∂x in (t, x, p), or None when not at hand.

    A System built from a case (:func:`casfsi.model.from_case.system_from_case`) was given
    ∂f/∂x assembled by the model builder (``origin.equations.J``); other Systems keep theirs
    inside the ``jac_x`` Function only. The expression is checked against that Function
    (sparsity and a probe evaluation) by :func:`linearisation_function`.
    """
    equations = system.origin.equations
    J = None if equations is None else equations.J
    return J if isinstance(J, ca.MX) else None


def linearisation_function(system, jac_x_expr=None):
    """One Function (t, x, p) -> (f, ∂f/∂x, ∂f/∂p, ∂f/∂t) of an MX System, or None.

    Built from the System's expressions (``f_expr`` and its ∂f/∂x expression, see
    :func:`_jac_x_expression`), so that CasADi evaluates the subexpressions they share once;
    None when that ∂f/∂x expression is not at hand or does not reproduce the System's
    ``jac_x`` Function (same sparsity, equal values to 1e-12 relative at a probe point): the
    interval kernel then calls the System's Functions one by one.
    """
    J = _jac_x_expression(system) if jac_x_expr is None else jac_x_expr
    if J is None:
        return None
    ref = system.symbolic_functions["jac_x"]
    t, x, p, f = system.t, system.x, system.p, system.f_expr
    try:
        if J.sparsity() != ref.sparsity_out(0):
            return None
        lin = ca.Function("rhs_lin", [t, x, p],
                          [f, J, ca.jacobian(f, p), ca.jacobian(f, t)],
                          ["t", "x", "p"], ["f", "J", "Jp", "ft"])
    except RuntimeError:  # J in other symbols than the System's (t, x, p)
        return None
    rng = np.random.default_rng(0)
    t0 = float(rng.uniform(0.1, 1.0))
    x0 = rng.uniform(-1e-3, 1e-3, system.n_states)
    p0 = np.asarray(system.defaults, float)
    want = np.asarray(ca.DM(ref(t0, x0, p0)).full())
    got = np.asarray(ca.DM(lin(t0, x0, p0)[1]).full())
    if not np.all(np.isfinite(got)) or \
            np.max(np.abs(got - want)) > 1e-12 * (1.0 + np.max(np.abs(want))):
        return None
    return lin


class Kernels:
    """Mapped, compiled interval functions with preallocated zero-copy buffers."""

    def __init__(self, jac_fun, res_fun, ntst, n, m, n_params, threads: int = 1):
        self.ntst, self.nb, self.nr = ntst, (m + 1) * n, m * n
        if threads > 1:  # CasADi thread map: T and p repeated per interval
            self.map_jac = jac_fun.map(ntst, "thread", int(threads))
            self.map_res = res_fun.map(ntst, "thread", int(threads))
            self.T, self.p = np.zeros(ntst), np.zeros((ntst, n_params))
        else:
            rj = [False, False, False, True, True]
            self.map_jac = jac_fun.map(ntst, rj, [False, False, False, False])
            self.map_res = res_fun.map(ntst, rj, [False])
            self.T, self.p = np.zeros(1), np.zeros(n_params)
        self.sp_block = jac_fun.sparsity_out(1)
        self.nnz_block = self.sp_block.nnz()
        self.xb = np.zeros((ntst, self.nb))
        self.tau0 = np.zeros(ntst)
        self.h = np.zeros(ntst)
        self.r = np.zeros((ntst, self.nr))
        self.J = np.zeros(ntst * self.nnz_block)
        self.JT = np.zeros((ntst, self.nr))
        self.Jp = np.zeros((ntst, n_params, self.nr))  # column-major (nr, np) per interval
        self._jac = self._bind(self.map_jac, [self.r, self.J, self.JT, self.Jp])
        self._res = self._bind(self.map_res, [self.r])

    def _bind(self, fun, outs):
        buf, ev = fun.buffer()
        for i, a in enumerate([self.xb, self.tau0, self.h, self.T, self.p]):
            buf.set_arg(i, memoryview(a))
        for i, a in enumerate(outs):
            buf.set_res(i, memoryview(a))
        return buf, ev

    def set_inputs(self, blocks, tau0, h, T, p):
        np.copyto(self.xb, blocks)
        np.copyto(self.tau0, tau0)
        np.copyto(self.h, h)
        self.T[:] = T
        self.p[...] = p

    def residual(self):
        self._res[1]()
        return self.r

    def jacobian(self):
        self._jac[1]()
        return self.r, self.J, self.JT, self.Jp

