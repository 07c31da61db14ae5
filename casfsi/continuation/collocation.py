"""Periodic orbits as a boundary-value problem discretised by orthogonal collocation.

The orbit x(t), t ∈ [0, T], is written in scaled time τ = t/T ∈ [0, 1] and approximated on a
mesh 0 = τ_0 < τ_1 < ... < τ_NTST = 1 by a continuous piecewise polynomial of degree NCOL: on
interval j its values at NCOL+1 nodes ζ_k (equispaced as in AUTO-07p, or Gauss-Lobatto) are
unknowns, the end nodes shared with the neighbours. The ODE dx/dτ = T f(Tτ, x, p) is imposed at
the NCOL Gauss-Legendre points of each interval (multiplied by h_j):

    Σ_k L_k'(z_c) x_{j,k} − h_j T f(T (τ_j + h_j z_c), Σ_k L_k(z_c) x_{j,k}, p) = 0,

with the periodicity x_NTST = x_0. Unknowns are ordered ``[x_{0,0}, x_{0,1}, ..., x_{0,NCOL-1},
x_{1,0}, ..., x_{NTST-1,NCOL-1}, x_NTST]`` (states fastest), so that interval j reads the
contiguous slice ``u[j*NCOL*n : (j*NCOL+NCOL+1)*n]``.

* Forced systems (``system.forcing_parameter`` Ω): the period is fixed, T = k 2π/Ω for the
  period multiple k (k = 2 after a period doubling); no phase condition. When the continuation
  parameter is Ω itself, T varies with λ and ∂R/∂λ includes ∂R/∂T · dT/dΩ = −T/Ω ∂R/∂T.
* Autonomous systems: T is the last unknown and an integral phase condition
  ∫_0^1 <x(τ) − x_ref(τ), x_ref'(τ)> dτ = 0 against a reference orbit (the previous point)
  closes the system.

The residual and its sparse Jacobian over one interval are CasADi Functions compiled to C by
:func:`casfsi.model.codegen.compile_functions` (cached by content hash) and evaluated over all
intervals in one ``Function.map`` call through zero-copy buffers; the global sparse Jacobian is
assembled by a precomputed permutation of the nonzeros (no Python loop per nonzero).

For SX systems the interval functions inline the right-hand side and take the Jacobian by AD
of the scalar graph (fastest C for small models). For MX systems (the shell models, built by
the MX backend of :mod:`casfsi.model.lagrange`) they are MX graphs that *call* the System's
``rhs``, ``jac_x`` and ``jac_p`` Functions at each collocation point, with the chain rule
written out (:func:`.collocation_kernels.interval_functions_mx`), so the generated C calls them instead of
expanding the polynomial into scalar code.

The basis and kernels live in :mod:`.collocation_kernels`, the condensed linear algebra (and
the Floquet transfer matrices from it) in :mod:`.condensation`, the Newton corrections of one
orbit at fixed λ (:func:`newton`, :func:`newton_bordered`) in :mod:`.orbit_newton`; their
public names are re-exported here.
"""
from __future__ import annotations

import weakref

import casadi as ca
import numpy as np
import scipy.sparse as sp

from ..model.codegen import compile_functions
from . import floquet
from .bordered import Factor
from .branch import PointKind, Stability  # noqa: F401
from .collocation_kernels import (CollocationBasis, Kernels, interval_functions, is_mx,  # noqa: F401
                                  radau_points)
from .condensation import Condensation, CondensedLU, MeshSystem  # noqa: F401
from .condensation import SMALL_BLOCK as _SMALL_BLOCK
from .orbit_newton import newton, newton_bordered
from .problem import ContinuationProblem
from ..system import c_name as _c_name

__all__ = ["PeriodicProblem", "newton", "newton_bordered", "CollocationBasis", "radau_points",
           "is_mx", "Condensation", "MeshSystem", "CondensedLU", "STIFF_RATIO_WARN",
           "CONDENSE_MIN_STATES", "FLOQUET_REUSE_STEP"]


#: Warn when max|eig(∂f/∂x)|·h·T exceeds this (the collocation stability function of a mode
#: departs from exp(hTλ) once |hTλ| is of order one; 4 leaves margin for ncol = 4).
STIFF_RATIO_WARN = 4.0
#: ``linear_solver="auto"`` condenses the interval blocks (:class:`CondensedLU`) from this many
#: states on when ∂f/∂x is dense (more than a quarter of its entries structurally nonzero);
#: measured on the 18-state plate (dense ∂f/∂x, NTST 20, single-threaded BLAS, load 13 on 2
#: cores): one bordered factorisation 3.4 ms condensed (small blocks by numpy's stacked LAPACK,
#: the mesh-point system by one sparse LU) against 12 ms for the global sparse LU, the whole
#: frequency response 24 against 35 ms CPU per step; below 16 states not measured (the global
#: sparse LU kept)
CONDENSE_MIN_STATES = 16
#: ``floquet_from="auto"`` reads the multipliers from the corrector's last condensation when the
#: last Newton update ‖δz‖∞ ≤ this · (1 + ‖z‖∞) (measured on the 48-dof shell at NTST 40: updates
#: of 1e-15 relative, multipliers equal to 1e-13 to those at the converged point)
FLOQUET_REUSE_STEP = 1e-12
#: largest number of Jacobian nonzeros (all intervals) scattered into the dense condensation
#: buffer through one precomputed flat index (8M: 32 MB of int32)
_FLAT_SCATTER_MAX = 2 ** 23


#: the interval kernels built for a System, per (ncol, nodes, compile): the problems of one
#: System (the ramp and the Ω run of a frequency response, the re-solves of special points on
#: a halved or doubled mesh, ``with_mesh``) share them instead of re-deriving the interval
#: Jacobian and re-hashing its C for the compile cache (1.4 s per special point measured on the
#: 18-state plate); the kernels do not depend on ntst or the mesh (mapped over the intervals)
_KERNELS: "weakref.WeakKeyDictionary" = weakref.WeakKeyDictionary()


def _interval_kernels(system, basis, ncol, nodes, compile):
    """(in-memory residual Function, compiled set of coll_res/coll_jac, build time s of this
    call: 0 when shared) of ``system``, built once per System and (ncol, nodes, compile)."""
    try:
        per_system = _KERNELS.setdefault(system, {})
    except TypeError:  # a System that cannot be weakly referenced: no sharing
        per_system = {}
    key = (int(ncol), str(nodes), bool(compile))
    if key not in per_system:
        res, jac = interval_functions(system, basis)
        built = compile_functions([res, jac], prefix=f"coll_{_c_name(system.name)}_m{ncol}",
                                  compile=compile)
        per_system[key] = (res, built)
        return res, built, float(built.build_s)
    res, built = per_system[key]
    return res, built, 0.0


# ---------------------------------------------------------------------------- the problem
class PeriodicProblem(ContinuationProblem):
    """Periodic orbits of a :class:`~casfsi.System` by orthogonal collocation.

    Parameters
    ----------
    system : System, forced (``forcing_parameter`` set: period k·2π/Ω) or autonomous
    param : str, continuation parameter λ (any parameter, e.g. "Omega", "F")
    ntst : int, number of mesh intervals (default 40)
    ncol : int, collocation points per interval, 2..7 (default 4)
    period_multiple : int, k, forced orbits of period k·2π/Ω (k = 2 after a period doubling)
    params : array or dict, base parameter vector (λ is replaced by the continuation value)
    nodes : "equispaced" (AUTO-07p) or "lobatto", interpolation nodes per interval with
        Gauss–Legendre collocation (order 2·ncol, A- but not L-stable); or "radau", Radau IIA
        collocation (order 2·ncol − 1, L-stable: for models with stiff damped modes that the
        mesh does not resolve, |λ|·h·T ≫ 1, whose Gauss multipliers are spurious, near the
        unit circle; see :func:`radau_points`)
    mesh : array (ntst+1,) of increasing τ from 0 to 1, or None for a uniform mesh
    compile : bool, compile the interval kernels to C (default True)
    floquet_method : "auto", "product", "pencil" or "sparse" (see :meth:`multipliers`)
    floquet_tol : float, tolerance of the Floquet self-checks (|μ_trivial − 1|)
    adapt_every : int, re-distribute the mesh every this many calls of :meth:`adapt` (0: never)
    linear_solver : "auto", "sparse" or "condensed": the Newton matrix by one global sparse LU,
        or by condensation of the interval blocks (:class:`Condensation`, :class:`CondensedLU`;
        the Floquet transfer matrices then come from the same factors); "auto" condenses
        dense models from ``CONDENSE_MIN_STATES`` states on
    floquet_from : "auto" (default), "point" or "corrector": the multipliers from the
        Jacobian at the converged point, or from the condensation of the corrector's last
        Newton iterate (as AUTO-07p: one Jacobian and one condensation less per step; the
        multipliers then of a point one Newton step away); "auto" uses the corrector's when
        that last Newton update is at most ``FLOQUET_REUSE_STEP`` relative (the multipliers
        then the point's to rounding), else the point's
    refine_multipliers : "auto", "doubled" or "halved": how special points estimate the
        multipliers' discretisation error (:meth:`special_data`)
    threads : int, threads of the CasADi map over the intervals (1: serial; the CPU time is
        the same, the wall time shorter on idle cores)

    Notes
    -----
    Equations are ordered periodicity x_0 − x_NTST (first, so that with the interval blocks
    the Jacobian has a strong block diagonal), the collocation equations interval by
    interval, then the phase condition. Unknowns ``u`` are the node values
    (``(ntst*ncol+1)*n_states``), then T for autonomous systems; ``n`` is their count
    (λ excluded).

    >>> import casadi as ca
    >>> from casfsi import System
    >>> x, t, p = ca.SX.sym("x", 2), ca.SX.sym("t"), ca.SX.sym("p")
    >>> s = System.from_expr(ca.vertcat(x[1], -0.2 * x[1] - x[0] + ca.cos(p * t)), x, p, t,
    ...                      param_names=["Omega"], defaults=[2.0], forcing_parameter="Omega",
    ...                      compile=False)
    >>> prob = PeriodicProblem(s, "Omega", ntst=10, compile=False)
    >>> u, ok, _ = newton(prob, np.zeros(prob.n), 2.0)
    >>> round(prob.record(u, 2.0)["amplitude"]["x0"], 5)  # 1/√((1 − 2²)² + (0.2·2)²)
    0.33041
    """

    def __init__(self, system, param: str, ntst: int = 40, ncol: int = 4, *,
                 period_multiple: int = 1, params=None, nodes: str = "equispaced", mesh=None,
                 compile: bool = True, floquet_method: str = "auto", floquet_tol: float = 1e-6,
                 adapt_every: int = 0, linear_solver: str = "auto",
                 floquet_from: str = "auto", refine_multipliers: str = "auto",
                 threads: int = 1):
        if int(ntst) < 2:
            raise ValueError(f"ntst must be >= 2, got {ntst}")
        if int(period_multiple) < 1:
            raise ValueError(f"period_multiple must be >= 1, got {period_multiple}")
        if linear_solver not in ("auto", "sparse", "condensed"):
            raise ValueError(f"linear_solver must be 'auto', 'sparse' or 'condensed', got "
                             f"{linear_solver!r}")
        if floquet_from not in ("auto", "point", "corrector"):
            raise ValueError(f"floquet_from must be 'auto', 'point' or 'corrector', got "
                             f"{floquet_from!r}")
        if int(threads) < 1:
            raise ValueError(f"threads must be >= 1, got {threads}")
        if refine_multipliers not in ("auto", "doubled", "halved"):
            raise ValueError(f"refine_multipliers must be 'auto', 'doubled' or 'halved', got "
                             f"{refine_multipliers!r}")
        if floquet_method not in ("auto", "product", "pencil", "sparse"):
            raise ValueError(f"floquet_method must be 'auto', 'product', 'pencil' or 'sparse', "
                             f"got {floquet_method!r}")
        self.system = system
        self.param = str(param)
        self.iparam = system.param_index(param)
        self.ntst, self.ncol = int(ntst), int(ncol)
        self.k = int(period_multiple)
        self.nodes = nodes
        self.basis = CollocationBasis.make(ncol, nodes)
        self.forced = system.is_forced
        self.iomega = system.param_index(system.forcing_parameter) if self.forced else None
        if isinstance(params, dict):
            params = system.params(params)
        self.base_params = np.array(system.defaults if params is None else params, float)
        if self.base_params.size != system.n_params:
            raise ValueError(f"params has {self.base_params.size} entries, system has "
                             f"{system.n_params}")
        self.nx = system.n_states
        self.nnodes = self.ntst * self.ncol + 1
        self.nX = self.nnodes * self.nx
        self.n = self.nX + (0 if self.forced else 1)
        self.floquet_method = floquet_method
        self.linear_solver, self.floquet_from = linear_solver, floquet_from
        self.refine_multipliers = refine_multipliers
        self.floquet_tol = float(floquet_tol)
        self.adapt_every = int(adapt_every)
        self._adapt_calls = 0
        self.mesh = self._check_mesh(mesh)
        self._compile = compile
        res, built, self.build_s = _interval_kernels(system, self.basis, ncol, nodes, compile)
        self._res_sym = res  # in-memory graph: differentiable for the IPOPT corrector
        self._res_fun, self._jac_fun = built.functions["coll_res"], built.functions["coll_jac"]
        self.threads = int(threads)
        self._kernels = Kernels(self._jac_fun, self._res_fun, self.ntst, self.nx, self.ncol,
                                 system.n_params, self.threads)
        self._index_maps()
        self._cache = None
        self._ref = None  # autonomous: reference orbit blocks for the phase condition
        self._g = None

    # ------------------------------------------------------------------ mesh and layout
    def _check_mesh(self, mesh):
        if mesh is None:
            return np.linspace(0.0, 1.0, self.ntst + 1)
        mesh = np.asarray(mesh, float)
        if mesh.shape != (self.ntst + 1,) or mesh[0] != 0.0 or mesh[-1] != 1.0 \
                or np.any(np.diff(mesh) <= 0):
            raise ValueError(f"mesh must be increasing from 0 to 1 with ntst+1 = {self.ntst + 1}"
                             f" points")
        return mesh

    @property
    def h(self) -> np.ndarray:
        """Mesh interval lengths in τ (ntst,)."""
        return np.diff(self.mesh)

    def node_times(self) -> np.ndarray:
        """Scaled times τ of all nodes (nnodes,)."""
        tau = (self.mesh[:-1, None] + self.h[:, None] * self.basis.nodes[None, :-1]).ravel()
        return np.append(tau, 1.0)

    def _blocks(self, X):
        """Overlapping interval blocks (ntst, (ncol+1)*nx) of the node vector X (view)."""
        step = X.strides[0]
        return np.lib.stride_tricks.as_strided(
            X, shape=(self.ntst, (self.ncol + 1) * self.nx),
            strides=(self.ncol * self.nx * step, step), writeable=False)

    def _index_maps(self):
        """Global (row, col) of every Jacobian nonzero and the permutation to CSC order."""
        kern, nx, m, N = self._kernels, self.nx, self.ncol, self.ntst
        spb = kern.sp_block
        colind = np.array(spb.colind())
        brow = np.array(spb.row(), dtype=np.int64)
        bcol = np.repeat(np.arange(spb.size2()), np.diff(colind))
        off = np.arange(N)[:, None] * (m * nx)
        rows = [(brow[None, :] + off).ravel() + nx]
        cols = [(bcol[None, :] + off).ravel()]
        r0 = N * m * nx
        eye = np.arange(nx)
        rows += [eye, eye]                    # x_0 − x_N = 0 (first rows: a strong diagonal)
        cols += [eye, self.nX - nx + eye]
        if not self.forced:
            rows.append(nx + np.arange(r0))   # ∂R/∂T column
            cols.append(np.full(r0, self.nX))
            rows.append(np.full(self.nX, self.n - 1))  # phase row (dense over X)
            cols.append(np.arange(self.nX))
        rows, cols = np.concatenate(rows), np.concatenate(cols)
        tagged = sp.csc_matrix((np.arange(1, rows.size + 1, dtype=float), (rows, cols)),
                               shape=(self.n, self.n))
        tagged.sort_indices()
        self._perm = tagged.data.astype(np.int64) - 1
        self._csc_indices = tagged.indices.copy()
        self._csc_indptr = tagged.indptr.copy()
        self._per_data = np.concatenate([np.ones(nx), -np.ones(nx)])
        # dense scatter of one block's nonzeros, for Floquet condensation
        self._block_flat = brow * spb.size2() + bcol
        self._brow, self._bcolind = brow, colind
        self._dense_buf = self._buf_flat = None
        self._so_pattern = self._second_order_pattern(brow, bcol)
        # sparse collocation equations split into the x_0 columns (C_0) and the rest (C_R)
        crow = (brow[None, :] + off).ravel()
        ccol = (bcol[None, :] + off).ravel()
        right = ccol >= nx
        self._c0_sel = np.flatnonzero(~right)
        self._c0_flat = crow[~right] * nx + ccol[~right]
        tagged = sp.csc_matrix((np.arange(1, right.sum() + 1, dtype=float),
                                (crow[right], ccol[right] - nx)), shape=(r0, self.nX - nx))
        tagged.sort_indices()
        self._cr_perm = np.flatnonzero(right)[tagged.data.astype(np.int64) - 1]
        self._cr_indices, self._cr_indptr = tagged.indices.copy(), tagged.indptr.copy()
        # the sparse path pays off for large systems with a sparse ∂f/∂x
        jx = self.system.functions["jac_x"].sparsity_out(0)
        self.sparse_floquet = nx >= 30 and jx.nnz() <= 0.25 * nx * nx
        # condensation pays off for dense ∂f/∂x of some size (dense LU per interval); sparse
        # models keep the global sparse LU, which exploits their sparsity
        self.condensed = self.linear_solver == "condensed" or (
            self.linear_solver == "auto" and nx >= CONDENSE_MIN_STATES
            and jx.nnz() > 0.25 * nx * nx)

    # ------------------------------------------------------------------ parameters
    def params(self, lam) -> np.ndarray:
        """Full parameter vector with λ = ``lam``."""
        p = self.base_params.copy()
        p[self.iparam] = float(lam)
        return p

    def period(self, u, lam) -> float:
        """Period T (s): k·2π/Ω for forced orbits, the unknown T for autonomous ones."""
        if self.forced:
            om = self.params(lam)[self.iomega]
            if om == 0.0:
                raise ValueError(f"{self.system.forcing_parameter} = 0: infinite period")
            return self.k * 2.0 * np.pi / abs(om)
        return float(u[-1])

    def _dT_dlam(self, u, lam) -> float:
        if self.forced and self.iparam == self.iomega:
            return -self.period(u, lam) / float(lam)
        return 0.0

    # ------------------------------------------------------------------ evaluation
    def _set(self, u, lam):
        u = np.asarray(u, float)
        if u.shape != (self.n,):
            raise ValueError(f"u must have shape ({self.n},), got {u.shape}")
        X = np.ascontiguousarray(u[:self.nX])
        self._kernels.set_inputs(self._blocks(X), self.mesh[:-1], self.h, self.period(u, lam),
                                 self.params(lam))
        return u, X

    #: the Jacobian kernel gives the residual too (cached): the corrector evaluates the
    #: Jacobian first and reads the residual from it (:meth:`Stepper._correct_newton`)
    residual_from_jacobian = True

    def residual(self, u, lam) -> np.ndarray:
        """Collocation residual (n,): collocation equations, periodicity, phase condition.

        At the point of the cached Jacobian evaluation the residual is the one the Jacobian
        kernel computed with it (the same expression)."""
        c = self._cache
        if c is not None and c["lam"] == lam and np.array_equal(c["u"], u):
            u, X = c["u"], c["u"][:self.nX]
            r = c["r"]
        else:
            u, X = self._set(u, lam)
            r = self._kernels.residual()
        out = [X[:self.nx] - X[-self.nx:], r.ravel()]
        if not self.forced:
            out.append([self._phase(X)])
        return np.concatenate(out)

    def _evaluate(self, u, lam):
        """Jacobian data at (u, lam), cached for stability/test functions at the same point."""
        c = self._cache
        if c is not None and c["lam"] == lam and np.array_equal(c["u"], u):
            return c
        u, X = self._set(u, lam)
        r, J, JT, Jp = self._kernels.jacobian()
        c = {"u": u.copy(), "lam": float(lam), "r": r.copy(), "J": J.copy(),
             "JT": JT.copy(), "Jp_lam": Jp[:, self.iparam, :].copy()}
        self._cache = c
        return c

    def jacobian(self, u, lam):
        """Sparse F_u (csc, n × n) and dense F_λ (n,) at (u, lam)."""
        c = self._evaluate(u, lam)
        parts = [c["J"], self._per_data]
        if not self.forced:
            parts += [c["JT"].ravel(), self._phase_grad()]
        data = np.concatenate(parts)[self._perm]
        Fu = sp.csc_matrix((data, self._csc_indices, self._csc_indptr), shape=(self.n, self.n))
        Flam = np.zeros(self.n)
        ncoll = self.ntst * self.ncol * self.nx
        Flam[self.nx:self.nx + ncoll] = (c["Jp_lam"] + c["JT"] * self._dT_dlam(u, lam)).ravel()
        if self.condensed:
            # the continuation core factorises the bordered matrix through this hook (a weak
            # reference back to Fu: no reference cycle keeps the condensation alive)
            ref = weakref.ref(Fu)
            Fu.factor_bordered = lambda F_lam, row, _c=c: self.factor_bordered(
                ref(), F_lam, row, _c)
            Fu.condensation = lambda _c=c: self._condensation(_c)
            Fu.evaluated_at = (c["u"], c["lam"])
        return Fu, Flam

    @staticmethod
    def _near_evaluation(at, u, lam, rel) -> bool:
        """True when (u, λ) is within ``rel`` · (1 + ‖(u, λ)‖∞) of the evaluation point ``at``."""
        u_at, lam_at = at
        u = np.asarray(u, float)
        if u.shape != u_at.shape:
            return False
        scale = 1.0 + max(float(np.max(np.abs(u))) if u.size else 0.0, abs(float(lam)))
        step = max(float(np.max(np.abs(u - u_at))) if u.size else 0.0, abs(float(lam) - lam_at))
        return step <= rel * scale

    def _condensation(self, c) -> Condensation:
        """The condensed interval blocks of the evaluation ``c`` (computed once, cached in c).

        The dense blocks are scattered into one buffer kept by the problem (the condensation
        keeps no reference to them; the structural zeros stay zero), and the kinematic pattern
        of second-order models is checked on the nonzeros (:meth:`_second_order_hT`)."""
        if "condensation" not in c:
            if self._dense_buf is None:
                nr, nb = self.ncol * self.nx, (self.ncol + 1) * self.nx
                self._dense_buf = np.zeros((self.ntst, nr * nb))
                # one flat index over all intervals: a 1-D scatter is ~2x faster than the
                # row-broadcast one (measured 7.9 vs 18 ms on a 48-dof shell's 40 blocks);
                # kept only up to _FLAT_SCATTER_MAX entries (int32, 4 bytes each)
                size = self.ntst * self._block_flat.size
                self._buf_flat = None if size > _FLAT_SCATTER_MAX else (
                    np.arange(self.ntst, dtype=np.int64)[:, None] * (nr * nb)
                    + self._block_flat[None, :]).ravel().astype(
                        np.int32 if self.ntst * nr * nb < 2 ** 31 else np.int64)
            buf = self._dense_buf
            if self._buf_flat is not None:
                buf.reshape(-1)[self._buf_flat] = c["J"]
            else:
                buf[:, self._block_flat] = c["J"].reshape(self.ntst, -1)
            blocks = buf.reshape(self.ntst, self.ncol * self.nx, -1)
            c["condensation"] = Condensation(blocks, self.nx, self.basis,
                                             second_order=self._second_order_hT(c))
        return c["condensation"]

    def _second_order_pattern(self, brow, bcol):
        """Where the kinematic rows q' = v of a second-order model (x = (q, v), n/2 each) put
        their entries in a block, for :meth:`_second_order_hT` (None: no such test applies)."""
        n, m = self.nx, self.ncol
        if n % 2 or m * n <= _SMALL_BLOCK:
            return None
        nq = n // 2
        c, i = brow // n, brow % n
        k, ic = bcol // n, bcol % n
        sel = np.flatnonzero(i < nq)
        c, i, k, ic = c[sel], i[sel], k[sel], ic[sel]
        L, D = self.basis.L, self.basis.D
        on_q, on_v = ic == i, ic == nq + i
        val_d = np.where(on_q, D[c, k], 0.0)            # expected: D_ck on q_i,
        val_l = np.where(on_v, L[c, k], 0.0)            # −hT L_ck on v_i, 0 elsewhere
        # pattern entries that are not structural nonzeros (their dense value is 0)
        have = set(zip(brow[sel].tolist(), bcol[sel].tolist()))
        miss_d, miss_l = [0.0], [0.0]
        for cc in range(m):
            for ii in range(nq):
                for kk in range(m + 1):
                    if (cc * n + ii, kk * n + ii) not in have:
                        miss_d.append(abs(D[cc, kk]))
                    if (cc * n + ii, kk * n + nq + ii) not in have:
                        miss_l.append(abs(L[cc, kk]))
        kh = int(np.argmax(np.abs(L[0])))              # hT from row q_0 of c = 0, column v_0
        at = np.flatnonzero((c == 0) & (i == 0) & (k == kh) & (ic == nq))
        return {"sel": sel, "on_d": ~on_v, "val_d": val_d, "val_l": val_l,
                "miss_d": max(miss_d), "miss_l": max(miss_l),
                "hT_at": int(sel[at[0]]) if at.size else None, "L0k": L[0, kh]}

    def _second_order_hT(self, c):
        """hT per interval when every block of the evaluation ``c`` has the kinematic pattern
        to 1e-12 (relative to 1 + max|q rows|), else False: the test of
        :meth:`Condensation`'s detection on the dense blocks, done on the nonzeros."""
        pat = self._so_pattern
        if pat is None:
            return False
        J = c["J"].reshape(self.ntst, -1)
        hT = -(J[:, pat["hT_at"]] if pat["hT_at"] is not None else np.zeros(self.ntst)) \
            / pat["L0k"]
        Jq = J[:, pat["sel"]]
        E = np.where(pat["on_d"][None, :], pat["val_d"][None, :],
                     -(hT[:, None] * pat["val_l"][None, :]))
        dev = max(float(np.max(np.abs(Jq - E))) if Jq.size else 0.0, pat["miss_d"],
                  float(np.max(np.abs(hT))) * pat["miss_l"])
        scale = 1.0 + (float(np.max(np.abs(Jq))) if Jq.size else 0.0)
        return hT if dev <= 1e-12 * scale else False

    def factor_bordered(self, F_u, F_lam, row, c=None):
        """Factorisation of [[F_u, F_λ], [rowᵀ]] as the continuation core's ``Factor``
        (``lu.solve``, det sign and log|det|), by condensation of the interval blocks of the
        evaluation ``c`` behind ``F_u`` (:class:`CondensedLU`)."""
        if c is None:
            c = self._cache
        lu = CondensedLU(self, self._condensation(c), F_u, F_lam, row)
        return Factor(lu, F_u, lu.F_lam, lu.sign, lu.logdet)

    def blocks(self, u, lam) -> np.ndarray:
        """Dense interval Jacobians ∂R_j/∂x_block, array (ntst, ncol*n, (ncol+1)*n)."""
        return self._dense_blocks(self._evaluate(u, lam))

    def _dense_blocks(self, c) -> np.ndarray:
        nr, nb = self.ncol * self.nx, (self.ncol + 1) * self.nx
        dense = np.zeros((self.ntst, nr * nb))
        dense[:, self._block_flat] = c["J"].reshape(self.ntst, -1)
        return dense.reshape(self.ntst, nr, nb)

    def casadi_residual(self) -> ca.Function:
        """The residual as a CasADi Function (u, lam) -> F (MX graph over the kernels)."""
        u, lam = ca.MX.sym("u", self.n), ca.MX.sym("lam")
        p = ca.MX(ca.DM(self.base_params))
        p[self.iparam] = lam
        return ca.Function("periodic_residual", [u, lam], [self.residual_expr(u, p)],
                           ["u", "lam"], ["F"])

    def residual_expr(self, u, p, shift=0.0):
        """The residual as an MX expression of unknowns ``u`` (n,) and the full parameter
        vector ``p`` (MX, e.g. with design variables and Ω free), differentiable.

        ``shift`` σ (MX or number) shifts the time origin of the forcing: the orbit solved for
        is y(τ) = x(τ + σ) (forced systems; used to put an extremum at τ = 0)."""
        X = u[:self.nX]
        if self.forced:
            T = self.k * 2 * np.pi / ca.fabs(p[self.iomega])
        else:
            T = u[-1]
        idx = np.arange((self.ncol + 1) * self.nx)[:, None] + \
            np.arange(self.ntst)[None, :] * self.ncol * self.nx
        Xb = ca.reshape(X[idx.T.ravel().tolist()], (self.ncol + 1) * self.nx, self.ntst)
        R = self._res_sym.map(self.ntst, [False, False, False, True, True], [False])(
            Xb, ca.DM(self.mesh[:-1]).T + shift, ca.DM(self.h).T, T, p)
        out = [X[:self.nx] - X[-self.nx:], ca.vec(R)]
        if not self.forced:
            g = ca.DM(self._phase_grad())
            out.append(ca.dot(g, X - ca.DM(self._ref_X())))
        return ca.vertcat(*out)

    # ------------------------------------------------------------------ phase condition
    def set_reference(self, u):
        """Reference orbit of the integral phase condition (autonomous systems)."""
        if self.forced:
            return
        X = np.asarray(u, float)[:self.nX].reshape(self.nnodes, self.nx)
        self._ref = X.copy()
        B = self._blocks(np.ascontiguousarray(self._ref.ravel())).reshape(
            self.ntst, self.ncol + 1, self.nx)
        dref = np.einsum("ck,jki->jci", self.basis.D, B) / self.h[:, None, None]
        W = self.basis.w[None, :, None] * self.h[:, None, None] * dref
        G = np.einsum("ck,jci->jki", self.basis.L, W)       # (ntst, ncol+1, nx)
        g = np.zeros((self.nnodes, self.nx))
        idx = np.arange(self.ntst)[:, None] * self.ncol + np.arange(self.ncol + 1)[None, :]
        np.add.at(g, idx, G)
        self._g = g.ravel()

    def _ref_X(self):
        if self._ref is None:
            raise ValueError("autonomous orbit: call set_reference(u) (or a start_* helper) "
                             "before solving")
        return self._ref.ravel()

    def _phase_grad(self):
        if self._g is None:
            self._ref_X()
        return self._g

    def _phase(self, X):
        return float(self._phase_grad() @ (X - self._ref_X()))

    # ------------------------------------------------------------------ orbit access
    def states(self, u) -> np.ndarray:
        """Node values as an array (nnodes, n_states)."""
        return np.asarray(u, float)[:self.nX].reshape(self.nnodes, self.nx)

    def evaluate_orbit(self, u, tau) -> np.ndarray:
        """The piecewise polynomial orbit at scaled times ``tau`` ∈ [0, 1] (len(tau), nx)."""
        tau = np.mod(np.atleast_1d(np.asarray(tau, float)), 1.0 + 1e-15)
        j = np.clip(np.searchsorted(self.mesh, tau, side="right") - 1, 0, self.ntst - 1)
        zeta = (tau - self.mesh[j]) / self.h[j]
        Lv = self.basis.values(zeta)                        # (len, ncol+1)
        S = self.states(u)
        idx = j[:, None] * self.ncol + np.arange(self.ncol + 1)[None, :]
        return np.einsum("pk,pki->pi", Lv, S[idx])

    def fine_orbit(self, u, per_interval: int = 8):
        """Orbit sampled ``per_interval`` times per mesh interval: (tau, X)."""
        zeta = np.arange(per_interval) / per_interval
        tau = (self.mesh[:-1, None] + self.h[:, None] * zeta[None, :]).ravel()
        return tau, self.evaluate_orbit(u, tau)

    def from_samples(self, tau, X, T=None) -> np.ndarray:
        """Unknown vector u from an orbit sampled at scaled times ``tau`` (periodic spline fit).

        Parameters
        ----------
        tau : array (m,), increasing scaled times in [0, 1) (one period)
        X : array (m, nx), state samples
        T : float, period (s), required for autonomous systems
        """
        from scipy.interpolate import CubicSpline
        tau = np.asarray(tau, float)
        X = np.asarray(X, float).reshape(tau.size, self.nx)
        if tau[-1] < 1.0:
            tau, X = np.append(tau, 1.0), np.vstack([X, X[:1]])
        spline = CubicSpline(tau, X, bc_type="periodic", axis=0)
        nodes = spline(self.node_times())
        nodes[-1] = nodes[0]
        u = nodes.ravel()
        if not self.forced:
            if T is None:
                raise ValueError("autonomous orbit: the period T is required")
            u = np.append(u, float(T))
        return u

    def harmonic_guess(self, lam, amplitude, mean=None, phase: float = 0.0) -> np.ndarray:
        """u for x_i(t) = mean_i + a_i cos(2π τ − phase), velocities not implied (a guess).

        Parameters
        ----------
        lam : float, continuation parameter value
        amplitude : dict label -> amplitude a_i, or array (nx,)
        mean : array (nx,) or None, constant part
        phase : float, phase lag (rad)
        """
        a = np.zeros(self.nx)
        if isinstance(amplitude, dict):
            for lab, val in amplitude.items():
                a[self.system.state_index(lab)] = val
        else:
            a[:] = amplitude
        mean = np.zeros(self.nx) if mean is None else np.asarray(mean, float)
        tau = self.node_times()
        X = mean[None, :] + a[None, :] * np.cos(2 * np.pi * tau - phase)[:, None]
        u = X.ravel()
        if not self.forced:
            raise ValueError("harmonic_guess needs a period: use from_samples for autonomous "
                             "systems")
        return u

    # ------------------------------------------------------------------ results
    def extrema(self, u):
        """Max and min of each state over the period (polished on the local polynomials).

        The orbit is sampled 8 times per interval; from the best sample, three Newton steps
        on the derivative of that interval's polynomial (all states at once) find the
        extremum to rounding.
        """
        per = 8
        tau, X = self.fine_orbit(u, per_interval=per)
        S = self.states(u)
        V = np.vander(self.basis.nodes, self.ncol + 1)          # np.polyval order
        out = []
        for sign in (1.0, -1.0):
            ib = np.argmax(sign * X, axis=0)                    # best sample per state
            j = ib // per
            zeta = (ib % per) / per
            idx = j[:, None] * self.ncol + np.arange(self.ncol + 1)[None, :]
            vals = S[idx, np.arange(self.nx)[:, None]]          # (nx, ncol+1)
            C = np.linalg.solve(V, vals.T).T                    # coefficients per state
            d1 = C[:, :-1] * np.arange(self.ncol, 0, -1)[None, :]
            d2 = d1[:, :-1] * np.arange(self.ncol - 1, 0, -1)[None, :]
            z = zeta.copy()
            for _ in range(3):
                g, hh = _horner(d1, z), _horner(d2, z)
                ok = sign * hh < 0                              # a genuine local maximum
                z = np.where(ok, np.clip(z - g / np.where(ok, hh, 1.0), 0.0, 1.0), z)
            polished = _horner(C, z)
            best = sign * np.maximum(sign * polished, sign * X[ib, np.arange(self.nx)])
            out.append(best)
        return out[0], out[1]

    def record(self, u, lam) -> dict:
        """Amplitudes (max |x_i| over the period, per label), max, min, L2 norm, period."""
        xmax, xmin = self.extrema(u)
        amp = np.maximum(np.abs(xmax), np.abs(xmin))
        tau, X = self.fine_orbit(u, per_interval=4)
        dtau = np.diff(np.append(tau, 1.0))
        l2 = float(np.sqrt(np.sum(dtau[:, None] * X ** 2)))
        return {"amplitude": {lab: float(a) for lab, a in zip(self.system.labels, amp)},
                "max": {lab: float(v) for lab, v in zip(self.system.labels, xmax)},
                "min": {lab: float(v) for lab, v in zip(self.system.labels, xmin)},
                "norm": l2, "period": self.period(u, lam), "ntst": self.ntst,
                "ncol": self.ncol, "period_multiple": self.k}

    def weights(self):
        """Arclength weights (n+1,): nodal quadrature weights in τ for the orbit, so that the
        orbit part of the norm is the L2 norm ∫_0^1 |x|² dτ (as in AUTO-07p); T and λ get 1."""
        tau = self.node_times()
        wn = np.zeros(self.nnodes)
        d = np.diff(tau)
        wn[:-1] += 0.5 * d
        wn[1:] += 0.5 * d
        w = np.repeat(wn, self.nx)
        extra = [1.0] if self.forced else [1.0, 1.0]
        return np.concatenate([w, extra])

    def describe(self) -> dict:
        """JSON-ready description of the discretisation."""
        return {"class": "PeriodicProblem", "param": self.param, "n": int(self.n),
                "ntst": self.ntst, "ncol": self.ncol, "nodes": self.nodes,
                "period_multiple": self.k, "forced": self.forced,
                "mesh": self.mesh.tolist(), "base_params": self.base_params.tolist()}

    def special_data(self, kind, point, F_u=None) -> dict:
        """Multipliers with their accuracy; PD eigenfunction; TR angle.

        Each special point carries ``multipliers`` and ``multiplier_error``, an estimate of
        their discretisation error, by ``refine_multipliers``:

        * "doubled": the orbit re-solved with 2·ntst intervals (``multipliers_refined``),
          ``multiplier_error`` = max |Δμ|;
        * "halved": the orbit re-solved on every other mesh point (``multipliers_coarse``, a
          quarter of the doubled mesh's cost), ``multiplier_error`` = max |Δμ| / (2^(ncol+1)
          − 1) (Richardson with the stage order ncol+1, not the superconvergent 2·ncol:
          measured on a Duffing orbit at ntst 16 and 20 it is 7 to 22 times the error
          against CVODES, where 2·ncol underestimates before the asymptotic range); when that
          estimate exceeds 1e-6, or the halved mesh fails, the doubled mesh decides;
        * "auto" (default): "halved" for condensed (large dense) problems, where the doubled
          mesh costs most, "doubled" otherwise.

        ``multiplier_error_mesh`` says which ("doubled" or "halved"). A doubtful value adds a
        warning (never a silent drop). A TR test zero without a complex pair on the unit
        circle (a neutral saddle) is rejected (None).
        """
        u, lam = point.u, point.lam
        stab = point.stability if point.stability is not None else self.stability(u, lam)
        mu = np.asarray(stab.values)
        data = {"multipliers": mu, "warnings": list(stab.warnings)}
        tangent = getattr(point, "tangent", None)
        how = self.refine_multipliers
        if how == "auto":
            how = "halved" if self.condensed else "doubled"
        if how == "halved":
            try:
                mu_c = self.coarse_multipliers(u, lam, tangent=tangent)
                diff = float(np.max([np.min(np.abs(mu_c - m)) for m in mu]))
                err = diff / (2.0 ** (self.ncol + 1) - 1.0)
                data.update(multipliers_coarse=mu_c, multiplier_error=err,
                            multiplier_error_mesh="halved")
                if err > 1e-6:
                    how = "doubled"
            except (RuntimeError, np.linalg.LinAlgError, ValueError) as exc:
                data["warnings"].append(f"halved-mesh multipliers failed ({exc}): used the "
                                        f"doubled mesh")
                how = "doubled"
        if how == "doubled":
            try:
                mu2 = self.refined_multipliers(u, lam, tangent=tangent)
                err = float(np.max([np.min(np.abs(mu2 - m)) for m in mu]))
                data.update(multipliers_refined=mu2, multiplier_error=err,
                            multiplier_error_mesh="doubled")
                if err > 1e-6:
                    data["warnings"].append(f"multipliers change by {err:.1e} on a doubled "
                                            f"mesh: increase ntst")
            except (RuntimeError, np.linalg.LinAlgError, ValueError) as exc:
                data["warnings"].append(f"refined multipliers failed: {exc}")
        if kind is PointKind.PD:
            if self.condensed:
                cond = self._condensation(self._evaluate(u, lam))
                phi, m = floquet.eigenfunction(None, self.nx, -1.0, Y=-cond.V)
            else:
                phi, m = floquet.eigenfunction(self.blocks(u, lam), self.nx, -1.0)
            data.update(eigenvector=phi.ravel(), multiplier=m)
        elif kind is PointKind.TR:
            cpx = floquet.nontrivial(mu, not self.forced)
            cpx = cpx[cpx.imag > 1e-8]
            if cpx.size:
                m = cpx[np.argmin(np.abs(np.abs(cpx) - 1.0))]
                data.update(multiplier=m, theta=float(np.angle(m)))
            if not floquet.is_torus(mu, not self.forced, tol=1e-3):
                return None  # a neutral saddle (real μ_i μ_j = 1): no torus bifurcation
        return data

    def refined_multipliers(self, u, lam, factor: int = 2, tangent=None) -> np.ndarray:
        """Multipliers of the orbit re-solved on a mesh refined ``factor`` times.

        With the branch ``tangent`` (n+1,) the refined point is solved on the hyperplane
        normal to it (regular at folds); otherwise at fixed λ.
        """
        mesh = np.interp(np.linspace(0, self.ntst, factor * self.ntst + 1),
                         np.arange(self.ntst + 1), self.mesh)
        return self._resolved_multipliers(u, lam, mesh, tangent)

    def coarse_multipliers(self, u, lam, tangent=None) -> np.ndarray:
        """Multipliers of the orbit re-solved on every other mesh point (ntst/2 intervals,
        rounded up; the nodes of the coarse intervals are nodes of the fine ones for
        equispaced nodes), as :meth:`refined_multipliers`."""
        mesh = self.mesh[::2] if self.ntst % 2 == 0 else np.append(self.mesh[::2], 1.0)
        if mesh.size < 3:
            raise ValueError(f"ntst = {self.ntst} is too small to halve")
        return self._resolved_multipliers(u, lam, mesh, tangent)

    def _resolved_multipliers(self, u, lam, mesh, tangent=None) -> np.ndarray:
        """Multipliers of the orbit (u, λ) re-solved on ``mesh`` (same ncol and options)."""
        fine = PeriodicProblem(self.system, self.param, mesh.size - 1, self.ncol,
                               period_multiple=self.k, params=self.base_params,
                               nodes=self.nodes, compile=self._compile,
                               floquet_method=self.floquet_method,
                               linear_solver=self.linear_solver, floquet_from=self.floquet_from,
                               threads=self.threads)
        fine.mesh = np.asarray(mesh, float)
        uf = self.transfer(u, fine)
        if not self.forced:
            fine.set_reference(uf)
        if tangent is None:
            uf, ok, _ = newton(fine, uf, lam, tol=1e-11)
        else:
            tangent = np.asarray(tangent, float)
            tu = self.transfer(tangent[:-1], fine)
            if not self.forced:
                tu[-1] = tangent[-2]
            uf, lam, ok = newton_bordered(fine, uf, lam, np.append(tu, tangent[-1]))
        if not ok:
            raise RuntimeError("Newton failed on the refined mesh")
        mu, _ = fine.multipliers(uf, lam)
        return mu

    # ------------------------------------------------------------------ stability
    def collocation_split(self, u, lam):
        """Sparse collocation Jacobian split as (C_0 dense (ncoll, nx), C_R csc): the x_0
        columns and all the others (see :func:`floquet.sparse_monodromy`)."""
        c = self._evaluate(u, lam)
        ncoll = self.ntst * self.ncol * self.nx
        C0 = np.zeros(ncoll * self.nx)
        C0[self._c0_flat] = c["J"][self._c0_sel]
        CR = sp.csc_matrix((c["J"][self._cr_perm], self._cr_indices, self._cr_indptr),
                           shape=(ncoll, self.nX - self.nx))
        return C0.reshape(ncoll, self.nx), CR

    def multipliers(self, u, lam, method=None, condensation=None):
        """Floquet multipliers (all n_states, trivial one included) and diagnostics.

        ``method``: "auto" (default: the sparse global solve for large systems with sparse
        ∂f/∂x, else the dense condensation product with the pencil fallback), "product",
        "pencil" or "sparse". With the condensed linear algebra the transfer matrices are
        those of the Newton matrix's condensation at (u, λ) (or of ``condensation``), not a
        second solve.
        """
        method = method or self.floquet_method
        if method == "sparse" or (method == "auto" and self.sparse_floquet):
            c = self._evaluate(u, lam)
            mon = floquet.blockwise_monodromy(c["J"].reshape(self.ntst, -1), self._brow,
                                              self._bcolind, self.nx)
            mu = np.linalg.eigvals(mon)
            mu = mu[np.argsort(-np.abs(mu), kind="stable")]
            return mu, {"method": "sparse", "warnings": []}
        if self.condensed or condensation is not None:
            if condensation is None:
                condensation = self._condensation(self._evaluate(u, lam))
            return floquet.multipliers_from_transfer(condensation.transfer(), method)
        return floquet.multipliers(self.blocks(u, lam), self.nx, method=method)

    def stability(self, u, lam, F_u=None):
        """Floquet stability: multipliers, number outside the unit circle, warnings.

        Adds a warning when the mesh under-resolves the fastest modes (see
        :meth:`stiffness_ratio`): their multipliers are then unreliable. With
        ``floquet_from="corrector"`` and a condensed ``F_u`` from the corrector (the continuation
        core passes the one of its last Newton iteration), the multipliers are read from that
        condensation, as AUTO-07p does: no Jacobian or condensation at the converged point,
        the multipliers then of the last Newton iterate (off by the last Newton step);
        ``"auto"`` does so only when that step is below ``FLOQUET_REUSE_STEP`` (relative).
        """
        cond = None
        if self.floquet_from != "point" and hasattr(F_u, "condensation"):
            if self.floquet_from == "corrector" or self._near_evaluation(
                    F_u.evaluated_at, u, lam, FLOQUET_REUSE_STEP):
                cond = F_u.condensation()
        mu, info = self.multipliers(u, lam, condensation=cond)
        ratio = self.stiffness_ratio(u, lam)
        if ratio > STIFF_RATIO_WARN:
            info = dict(info, warnings=list(info.get("warnings", [])) + [
                self._stiff_warning(ratio)])
        return floquet.classify(mu, autonomous=not self.forced, tol=self.floquet_tol, info=info)

    def _stiff_warning(self, ratio: float) -> str:
        head = (f"mesh under-resolves the fastest modes: max|eig(df/dx)|·h·T = {ratio:.1e} > "
                f"{STIFF_RATIO_WARN:g}; ")
        if self.nodes == "radau":
            return head + ("Radau IIA collocation damps them (their multipliers near 0, right "
                           "for damped modes, but an instability of those modes would be "
                           "missed): refine ntst to resolve them")
        return head + ("Gauss collocation is not L-stable, so multipliers of strongly damped "
                       "fast modes come out near the unit circle instead of near 0 (false "
                       "PD/TR/instability possible): use nodes=\"radau\" (L-stable), refine "
                       "ntst, or condense the fast coordinates (e.g. in-plane inertia)")

    def stiffness_ratio(self, u, lam) -> float:
        """max |eigenvalue of ∂f/∂x| at τ = 0 times the largest mesh step h·T (dimensionless).

        Gauss–Legendre collocation maps a mode of eigenvalue λ over one mesh interval by a
        rational function R(hTλ) with |R| → 1 as |hTλ| → ∞; the discrete multipliers of modes
        with |hTλ| ≫ 1 are therefore wrong. The eigenvalues are taken at the first mesh point.
        """
        x0 = self.states(u)[0]
        J = self.system.dfdx(0.0, x0, self.params(lam))
        if J.shape[0] <= 400:
            rho = float(np.max(np.abs(np.linalg.eigvals(J)))) if J.size else 0.0
        else:
            from scipy.sparse.linalg import eigs
            rho = float(np.abs(eigs(sp.csr_matrix(J), k=1, which="LM",
                                    return_eigenvectors=False)[0]))
        return rho * float(np.max(self.h)) * self.period(u, lam)

    def test_functions(self, u, lam, F_u=None, stab=None) -> dict:
        """PD and TR test functions from the Floquet multipliers (BP/LP: see core)."""
        if stab is None:
            stab = self.stability(u, lam, F_u)
        return floquet.bifurcation_tests(np.asarray(stab.values), autonomous=not self.forced)

    # ------------------------------------------------------------------ mesh adaptation
    def adapt(self, u, lam):
        """Redistribute the mesh (every ``adapt_every`` calls); new u or None if unchanged.

        Also refreshes the phase-condition reference of autonomous orbits to ``u``.
        """
        new = None
        self._adapt_calls += 1
        if self.adapt_every and self._adapt_calls % self.adapt_every == 0:
            mesh = self.equidistributed_mesh(u)
            if np.max(np.abs(mesh - self.mesh)) > 0.05 * np.min(self.h):
                new = self.remesh(u, mesh)
        if not self.forced:
            self.set_reference(u if new is None else new)
        return new

    def error_density(self, u) -> np.ndarray:
        """Per-interval estimate of |x^(ncol+1)|^(1/(ncol+1)) (AUTO-07p style), (ntst,)."""
        m = self.ncol
        B = self._blocks(np.ascontiguousarray(self.states(u).ravel())).reshape(
            self.ntst, m + 1, self.nx)
        dm = np.einsum("k,jki->ji", self.basis.dm, B) / self.h[:, None] ** m  # x^(m) per interval
        hmid = 0.5 * (self.h + np.roll(self.h, 1))
        dd = (dm - np.roll(dm, 1, axis=0)) / hmid[:, None]     # x^(m+1) at mesh point j
        dd_next = np.roll(dd, -1, axis=0)
        e = 0.5 * (np.linalg.norm(dd, axis=1) + np.linalg.norm(dd_next, axis=1))
        return e ** (1.0 / (m + 1))

    def equidistributed_mesh(self, u) -> np.ndarray:
        """Mesh that equidistributes ∫ |x^(ncol+1)|^(1/(ncol+1)) dτ (floored at 5 % of mean)."""
        e = self.error_density(u)
        e = np.maximum(e, 0.05 * max(e.mean(), 1e-300)) if e.max() > 0 else np.ones_like(e)
        cum = np.concatenate([[0.0], np.cumsum(e * self.h)])
        cum /= cum[-1]
        mesh = np.interp(np.linspace(0.0, 1.0, self.ntst + 1), cum, self.mesh)
        mesh[0], mesh[-1] = 0.0, 1.0
        return mesh

    def remesh(self, u, mesh) -> np.ndarray:
        """Move to ``mesh`` (same ntst), interpolating ``u``; returns the new u."""
        mesh = self._check_mesh(mesh)
        tau_new = (mesh[:-1, None] + np.diff(mesh)[:, None] * self.basis.nodes[None, :-1]).ravel()
        Xn = np.vstack([self.evaluate_orbit(u, tau_new), self.states(u)[-1:]])
        self.mesh = mesh
        self._cache = None
        out = Xn.ravel()
        if not self.forced:
            out = np.append(out, u[-1])
            if self._ref is not None:
                self.set_reference(out)
        return out

    def with_mesh(self, ntst=None, ncol=None, period_multiple=None, param=None, params=None):
        """A new problem of the same system with other discretisation or parameter."""
        return PeriodicProblem(self.system, param or self.param, ntst or self.ntst,
                               ncol or self.ncol, period_multiple=period_multiple or self.k,
                               params=self.base_params if params is None else params,
                               nodes=self.nodes, compile=self._compile,
                               floquet_method=self.floquet_method, floquet_tol=self.floquet_tol,
                               adapt_every=self.adapt_every, linear_solver=self.linear_solver,
                               floquet_from=self.floquet_from,
                               refine_multipliers=self.refine_multipliers, threads=self.threads)

    def transfer(self, u, other: "PeriodicProblem", repeat: int = 1) -> np.ndarray:
        """u interpolated onto ``other``'s mesh (the orbit traversed ``repeat`` times)."""
        tau = np.mod(other.node_times() * repeat, 1.0)
        X = self.evaluate_orbit(u, tau)
        X[-1] = X[0]
        out = X.ravel()
        if not other.forced:
            out = np.append(out, u[-1] * repeat)
        return out

    @classmethod
    def from_description(cls, system, desc: dict, **kwargs) -> "PeriodicProblem":
        """The problem that :meth:`describe` gave ``desc`` (to rebuild a loaded branch)."""
        return cls(system, desc["param"], int(desc["ntst"]), int(desc["ncol"]),
                   period_multiple=int(desc.get("period_multiple", 1)),
                   params=np.asarray(desc["base_params"], float),
                   nodes=desc.get("nodes", "equispaced"),
                   mesh=np.asarray(desc["mesh"], float), **kwargs)

    def __repr__(self):
        kind = f"forced, period {self.k}·2π/Ω" if self.forced else "autonomous"
        return (f"PeriodicProblem({self.system.name!r}, param={self.param!r}, ntst={self.ntst},"
                f" ncol={self.ncol}, {kind}, n={self.n})")


def _horner(C, z):
    """Row-wise polynomial values: C (m, d+1) in np.polyval order at z (m,)."""
    out = np.zeros_like(z)
    for k in range(C.shape[1]):
        out = out * z + C[:, k]
    return out
