"""Equilibria x' = f(t0, x, p) = 0 of a System, as a continuation problem.

:class:`EquilibriumProblem` gives the core the residual f, its sparse Jacobians (the System's
compiled ``jac_x``/``jac_p``), eigenvalue stability and the Hopf test function;
:func:`find_equilibrium` is a damped Newton solve at fixed parameters.

>>> import casadi as ca
>>> from casfsi import System
>>> x = ca.SX.sym("x"); p = ca.SX.sym("lam")
>>> s = System.from_expr(p - x + x**3 / 3, x, p, param_names=["lam"], defaults=[0.0],
...                      compile=False)
>>> find_equilibrium(s, [0.1]).x.tolist()
[0.0]
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca
import numpy as np
import scipy.linalg
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from .branch import BranchPoint, PointKind, Stability
from .newton import joint_evaluation, newton_solve, sparse_lu
from .problem import ContinuationProblem

__all__ = ["EquilibriumProblem", "Equilibrium", "find_equilibrium", "hopf_test",
           "eigen_stability"]


def _sparse(dm) -> sp.csc_matrix:
    """CasADi DM (sparse) -> scipy csc_matrix."""
    return sp.csc_matrix(ca.DM(dm).sparse())


def eigen_stability(values, rel_tol: float = 1e-9) -> Stability:
    """Stability from eigenvalues: unstable ones have Re > rel_tol·max(1, max|λ|).

    >>> eigen_stability([-1.0, 2.0 + 1j, 2.0 - 1j]).n_unstable
    2
    """
    values = np.asarray(values, dtype=complex).reshape(-1)
    scale = max(1.0, float(np.max(np.abs(values)))) if values.size else 1.0
    n_unstable = int(np.sum(values.real > rel_tol * scale))
    return Stability(values=values, kind="eigenvalues", n_unstable=n_unstable,
                     stable=n_unstable == 0)


def hopf_test(values, im_rel_tol: float = 1e-8) -> float:
    """Hopf test: sign(Π (λ_i + λ_j)) · min |λ_i + λ_j| over the real pair sums, 1/s.

    Π_{i<j} (λ_i + λ_j) (the determinant of the bialternate product 2J⊙I) vanishes at a Hopf
    point (a pair ±iω) and at a neutral saddle (real λ_1 = −λ_2); its sign is the product of
    the signs of the *real* pair sums (real-real pairs and 2 Re λ of complex pairs), the other
    sums coming in conjugate pairs. The magnitude min |sum| over those real sums makes the
    value continuous, zero exactly where the product is, and ≈ ±2 Re λ near a Hopf crossing,
    so a secant locates it fast. A real eigenvalue through 0 (LP/BP) and a complex pair
    turning real do not change the sign. Neutral saddles are rejected after location (see
    :meth:`EquilibriumProblem.special_data`). 1.0 when there is no pair sum (n = 1).

    >>> hopf_test([-0.5 + 2j, -0.5 - 2j, -3.0])
    -1.0
    """
    values = np.asarray(values, dtype=complex).reshape(-1)
    scale = max(1.0, float(np.max(np.abs(values)))) if values.size else 1.0
    is_real = np.abs(values.imag) <= im_rel_tol * scale
    real = values[is_real].real
    upper = values[~is_real & (values.imag > 0)]
    iu = np.triu_indices(real.size, k=1)
    sums = np.concatenate([(real[:, None] + real[None, :])[iu], 2.0 * upper.real])
    if sums.size == 0:
        return 1.0
    sign = -1.0 if int(np.sum(sums < 0)) % 2 else 1.0
    return float(sign * np.min(np.abs(sums)))


class EquilibriumProblem(ContinuationProblem):
    """Equilibria of x' = f(t, x, p) in one parameter, time fixed at ``t``.

    Parameters
    ----------
    system : System
    param : str, the continuation parameter (a name in ``system.param_names``)
    t : float, time at which f is evaluated (s); 0 for autonomous systems
    p : array or dict or None, the other parameters (default ``system.defaults``; a dict
        overrides named values)
    dense_max : int, all eigenvalues by dense ``scipy.linalg.eig`` up to this size (O(n³)),
        else the ``n_eigs`` nearest to 0 by shift-invert ARPACK (then stability and the HB
        test see only those: flutter of a high-frequency mode can be missed)
    n_eigs : int, number of eigenvalues for large systems
    weights : array (n,) or (n+1,) or None, arclength weights of the states (and of λ, else 1):
        e.g. 1/scale² to balance states in m against λ in m/s; None: all ones

    >>> import casadi as ca
    >>> from casfsi import System
    >>> from casfsi.continuation.core import ContinuationSettings, continue_branch
    >>> x = ca.SX.sym("x"); lam = ca.SX.sym("lam")
    >>> s = System.from_expr(lam + x**2, x, lam, param_names=["lam"], defaults=[-1.0],
    ...                      compile=False)
    >>> br = continue_branch(EquilibriumProblem(s, "lam"), [-1.0], -1.0,
    ...                      ContinuationSettings(ds=0.05, lam_min=-1.5))
    >>> [sp.kind.value for sp in br.special], abs(br.special[0].point.lam) < 1e-9
    (['LP'], True)
    """

    def __init__(self, system, param: str, t: float = 0.0, p=None, *, dense_max: int = 400,
                 n_eigs: int = 12, weights=None):
        self.system = system
        self.param = str(param)
        self.iparam = system.param_index(self.param)
        self.t = float(t)
        if isinstance(p, dict):
            self.base_params = system.params(p)
        else:
            self.base_params = system.params(None, base=p)
        if self.base_params.size != system.n_params:
            raise ValueError(f"p has {self.base_params.size} values, the system has "
                             f"{system.n_params} parameters")
        self.n = system.n_states
        if int(dense_max) < 0 or int(n_eigs) < 1:
            raise ValueError(f"dense_max must be >= 0 and n_eigs >= 1, got {dense_max}, {n_eigs}")
        self.dense_max, self.n_eigs = int(dense_max), int(n_eigs)
        self._weights = None
        if weights is not None:
            w = np.asarray(weights, float).reshape(-1)
            if w.size not in (self.n, self.n + 1) or np.any(~np.isfinite(w)) or np.any(w <= 0):
                raise ValueError(f"weights: need {self.n} or {self.n + 1} positive finite "
                                 f"values, got {w.size}")
            self._weights = w if w.size == self.n + 1 else np.append(w, 1.0)
        self._rhs = system.functions["rhs"]
        self._jx = system.functions["jac_x"]
        self._jp = system.functions["jac_p"]

    # ------------------------------------------------------------------ the contract
    def params(self, lam) -> np.ndarray:
        p = self.base_params.copy()
        p[self.iparam] = float(lam)
        return p

    def residual(self, u, lam) -> np.ndarray:
        return np.asarray(self._rhs(self.t, u, self.params(lam))).reshape(-1)

    def jacobian(self, u, lam):
        p = self.params(lam)
        F_u = _sparse(self._jx(self.t, u, p))
        F_lam = np.asarray(ca.DM(self._jp(self.t, u, p))[:, self.iparam].full()).reshape(-1)
        return F_u, F_lam

    def eigenvalues(self, F_u) -> tuple[np.ndarray, tuple]:
        """Eigenvalues of F_u and warnings: all (dense LAPACK) if n <= dense_max, else the
        ``n_eigs`` nearest to 0 by shift-invert ARPACK (they carry folds, branch points and
        low-frequency Hopf points; ``which="LR"`` stalls when many modes share a real part).
        """
        vals, _, warn = self._eig(F_u, vectors=False)
        return vals, warn

    def _eig(self, F_u, vectors: bool):
        """(values, vectors or None, warnings) by the rule of :meth:`eigenvalues`."""
        n = self.n
        A = sp.csc_matrix(F_u)
        if n <= self.dense_max or n <= self.n_eigs + 2:
            if _is_symmetric(A):  # real eigenvalues exactly (LAPACK's general eig may split
                # close ones into pairs with |Im| ~ √eps·‖A‖), and 2-3x faster
                if vectors:
                    vals, vecs = scipy.linalg.eigh(A.toarray())
                    return vals.astype(complex), vecs, ()
                return scipy.linalg.eigvalsh(A.toarray()).astype(complex), None, ()
            if vectors:
                vals, vecs = scipy.linalg.eig(A.toarray())
                return vals, vecs, ()
            return scipy.linalg.eigvals(A.toarray()), None, ()
        scale = max(1e-12, float(abs(A).sum(axis=0).max()))
        for sigma in (0.0, 1e-6 * scale, -1e-4 * scale):  # retry off an exact eigenvalue
            try:
                out = spla.eigs(A, k=self.n_eigs, sigma=sigma, which="LM",
                                return_eigenvectors=vectors, maxiter=max(1000, 10 * n))
            except (spla.ArpackNoConvergence, RuntimeError, ValueError):
                continue
            vals, vecs = out if vectors else (out, None)
            return vals, vecs, (f"only the {self.n_eigs} eigenvalues nearest to 0 of {n} "
                                f"(raise dense_max for all)",)
        if vectors:
            vals, vecs = scipy.linalg.eig(A.toarray())
            return vals, vecs, ("ARPACK failed: dense eigenvalues used",)
        return scipy.linalg.eigvals(A.toarray()), None, ("ARPACK failed: dense eigenvalues used",)

    def stability(self, u, lam, F_u=None) -> Stability:
        if F_u is None:
            F_u = self.jacobian(u, lam)[0]
        vals, warn = self.eigenvalues(F_u)
        st = eigen_stability(vals)
        return Stability(st.values, st.kind, st.n_unstable, st.stable, warn)

    def test_functions(self, u, lam, F_u=None, stab=None) -> dict:
        """HB: :func:`hopf_test` of the eigenvalues; +1 when F_u is symmetric (all
        eigenvalues real: no Hopf point; its real pair sums would only mark neutral saddles)."""
        if F_u is None:
            F_u = self.jacobian(u, lam)[0]
        if _is_symmetric(F_u):
            return {PointKind.HB: 1.0}
        if stab is None:
            stab = self.stability(u, lam, F_u)
        return {PointKind.HB: hopf_test(stab.values)}

    def record(self, u, lam) -> dict:
        u = np.asarray(u, float).reshape(-1)
        labels = self.system.labels
        return {"amplitude": {lab: float(abs(v)) for lab, v in zip(labels, u)},
                "max": {lab: float(v) for lab, v in zip(labels, u)},
                "min": {lab: float(v) for lab, v in zip(labels, u)},
                "norm": float(np.linalg.norm(u))}

    def casadi_residual(self) -> ca.Function:
        u = ca.SX.sym("u", self.n)
        lam = ca.SX.sym("lam")
        p = ca.SX(self.base_params)
        p[self.iparam] = lam
        f = self.system.symbolic_functions["rhs"](self.t, u, p)
        return ca.Function("equilibrium_residual", [u, lam], [f], ["u", "lam"], ["F"])

    # ------------------------------------------------------------------ Hopf location
    def locate(self, kind, a, b, settings):
        """Hopf points by Newton on the standard augmented system (see :meth:`hopf_point`),
        started between the accepted points ``a`` and ``b``; other kinds: None (the core's
        location on the test function).

        A sign change of the HB test with the same number of complex pairs at a and b, and
        the same parity of those with Re > 0, is a neutral saddle (a real pair sum through
        0; no pair crossed the imaginary axis): False, rejected without location. On the
        unstable side of a fold of a large system (many real eigenvalues near 0) there are
        many: a 100-unknown chain had 19, each costing a Newton attempt and a Brent location
        before ``special_data`` rejected it.
        """
        if kind is not PointKind.HB:
            return None
        pairs = [_complex_pairs(pt.stability) for pt in (a, b)]
        if None not in pairs and pairs[0][0] == pairs[1][0] \
                and pairs[0][1] % 2 == pairs[1][1] % 2:
            return False
        return self.hopf_point(a, b)

    def _hopf_function(self):
        """ca.Function (y, c) -> (G, dG/dy) of the Hopf system in y = (x, λ, ω, v_r, v_i):
        f(x, λ) = 0, J v_r + ω v_i = 0, J v_i − ω v_r = 0, cᵀv_r = 1, cᵀv_i = 0."""
        if getattr(self, "_hopf_fun", None) is None:
            n = self.n
            y = ca.SX.sym("y", 3 * n + 2)
            c = ca.SX.sym("c", n)
            x, lam, om = y[:n], y[n], y[n + 1]
            vr, vi = y[n + 2:2 * n + 2], y[2 * n + 2:]
            p = ca.SX(self.base_params)
            p[self.iparam] = lam
            f = self.system.symbolic_functions["rhs"](self.t, x, p)
            J = self.system.symbolic_functions["jac_x"](self.t, x, p)
            G = ca.vertcat(f, ca.mtimes(J, vr) + om * vi, ca.mtimes(J, vi) - om * vr,
                           ca.dot(c, vr) - 1, ca.dot(c, vi))
            self._hopf_fun = ca.Function("hopf_system", [y, c], [G, ca.jacobian(G, y)],
                                         ["y", "c"], ["G", "dG"])
        return self._hopf_fun

    def hopf_point(self, a, b, tol: float = 1e-12, max_iter: int = 30):
        """Hopf point between BranchPoints ``a`` and ``b`` (HB test of opposite signs).

        Newton on the (3n+2)-dimensional system f = 0, (J − iω)(v_r + i v_i) = 0 with the
        normalisation cᵀv_r = 1, cᵀv_i = 0 (c from the eigenvector at the secant guess), with
        an exact sparse Jacobian (second derivatives by CasADi AD). Returns a BranchPoint whose
        ``record["hopf"]`` holds ``omega`` (rad/s) and ``eigenvector`` (unit norm, largest
        component real positive), or None when Newton fails or leaves the bracket (the core
        then locates on the test function).
        """
        n = self.n
        ga, gb = a.tests.get(PointKind.HB), b.tests.get(PointKind.HB)
        za, zb = _z(a), _z(b)
        theta = 0.5 if ga is None or gb is None or ga == gb else float(np.clip(ga / (ga - gb), 0, 1))
        z = za + theta * (zb - za)
        vals, vecs, _ = self._eig(self.jacobian(z[:n], z[n])[0], vectors=True)
        scale = max(1.0, float(np.max(np.abs(vals))))
        up = np.flatnonzero(vals.imag > 1e-8 * scale)
        if up.size == 0:
            return None
        k = up[np.argmin(np.abs(vals[up].real))]
        v = _normalise(vecs[:, k])
        c = v.real / float(v.real @ v.real)
        y = np.concatenate([z, [vals[k].imag], v.real / float(c @ v.real), v.imag / float(c @ v.real)])
        fun = self._hopf_function()

        def G_dG(yy):  # one evaluation of the Hopf system per iterate: (G, dG)
            G, dG = fun(yy, c)
            return np.asarray(G).reshape(-1), dG

        residual, factorize = joint_evaluation(G_dG, lambda dG: sparse_lu(_sparse(dG)))
        res = newton_solve(residual, factorize, y, tol=tol, ftol=math.inf,
                           max_iter=max_iter)  # residual O(tol²) by then
        y, converged = res.z, res.converged and bool(np.all(np.isfinite(res.z)))
        lam, om = float(y[n]), float(y[n + 1])
        lo, hi = min(za[n], zb[n]), max(za[n], zb[n])
        slack = 0.1 * (hi - lo) + 1e-12 * (1 + abs(lam))
        near = np.linalg.norm(y[:n + 1] - z) <= 2 * np.linalg.norm(zb - za) + 1e-12
        if not converged or abs(om) <= 1e-8 * scale or not lo - slack <= lam <= hi + slack \
                or not near:
            return None
        x = y[:n]
        vec = _normalise(y[n + 2:2 * n + 2] + 1j * y[2 * n + 2:])
        if om < 0:
            om, vec = -om, np.conj(vec)
        return self._branch_point(x, lam, np.asarray(a.tangent, float),
                                  {"hopf": {"omega": om, "eigenvalue": complex(0.0, om),
                                            "eigenvector": vec, "located_by": "hopf_system"}})

    def _branch_point(self, x, lam, t_ref, extra_record) -> BranchPoint:
        """A BranchPoint at (x, λ) with its tangent oriented like ``t_ref``."""
        n = self.n
        F_u, F_lam = self.jacobian(x, lam)
        A = sp.bmat([[F_u, sp.csc_matrix(F_lam.reshape(n, 1))],
                     [sp.csc_matrix(t_ref[:n].reshape(1, n)), sp.csc_matrix([[t_ref[n]]])]],
                    format="csc")
        rhs = np.zeros(n + 1)
        rhs[n] = 1.0
        t = spla.splu(A).solve(rhs)
        t = t / np.linalg.norm(t)
        t = t if t @ t_ref >= 0 else -t
        stab = self.stability(x, lam, F_u)
        tests = {PointKind.LP: float(t[n]), **self.test_functions(x, lam, F_u, stab)}
        record = {**self.record(x, lam), **extra_record}
        names = self.system.param_names
        return BranchPoint(u=np.array(x, float), lam=float(lam), tangent=t,
                           params={k: float(v) for k, v in zip(names, self.params(lam))},
                           record=record, stability=stab, tests=tests)

    def special_data(self, kind, point, F_u) -> dict | None:
        """HB: angular frequency ω (rad/s) and complex eigenvector of the critical pair (None,
        rejecting the event, when no complex pair is on the imaginary axis: a neutral
        saddle); LP/BP: the eigenvalue closest to 0 and its eigenvector."""
        if kind is PointKind.HB and "hopf" in point.record:
            return dict(point.record["hopf"])
        vals, vecs, _ = self._eig(F_u, vectors=True)
        if kind is PointKind.HB:
            scale = max(1.0, float(np.max(np.abs(vals))))
            up = np.flatnonzero(vals.imag > 1e-8 * scale)
            if up.size == 0:
                return None  # no complex pair: not a Hopf point, the core drops the event
            k = up[np.argmin(np.abs(vals[up].real))]
            real = vals[np.abs(vals.imag) <= 1e-8 * scale].real
            iu = np.triu_indices(real.size, k=1)
            s_real = np.min(np.abs((real[:, None] + real[None, :])[iu]), initial=np.inf)
            s_pair = 2 * abs(vals[k].real)
            if s_pair > s_real or s_pair > 1e-6 * max(1.0, abs(vals[k])):
                return None  # the zero of the test is a neutral saddle (λ_1 = −λ_2 real)
            return {"omega": float(vals[k].imag), "eigenvalue": complex(vals[k]),
                    "eigenvector": _normalise(vecs[:, k])}
        if kind in (PointKind.LP, PointKind.BP):
            k = int(np.argmin(np.abs(vals)))
            return {"eigenvalue": complex(vals[k]), "eigenvector": _normalise(vecs[:, k])}
        return {}

    def weights(self):
        """Arclength weights (n+1,) or None (all ones)."""
        return self._weights

    def describe(self) -> dict:
        return {"class": "EquilibriumProblem", "param": self.param, "n": int(self.n),
                "t": self.t, "p_base": [float(v) for v in self.base_params],
                "system": self.system.name}

    @classmethod
    def from_description(cls, system, desc: dict, **kwargs) -> "EquilibriumProblem":
        """The problem that :meth:`describe` gave ``desc`` (to rebuild a loaded branch)."""
        return cls(system, desc["param"], t=float(desc.get("t", 0.0)),
                   p=np.asarray(desc["p_base"], float), **kwargs)

    def __repr__(self):
        return f"EquilibriumProblem({self.system.name!r}, {self.param!r}, n={self.n})"


def _is_symmetric(F_u) -> bool:
    """F_u equal to its transpose to rounding (1e-14 of its largest entry)."""
    A = sp.csr_matrix(F_u)
    if A.shape[0] != A.shape[1]:
        return False
    D = A - A.T
    big = float(abs(A).max()) if A.nnz else 0.0
    return (float(abs(D).max()) if D.nnz else 0.0) <= 1e-14 * big


def _complex_pairs(stab, im_rel_tol: float = 1e-8):
    """(number of complex pairs, number of them with Re > 0) by the rule of
    :func:`hopf_test`, or None without eigenvalues."""
    if stab is None or stab.kind != "eigenvalues":
        return None
    values = np.asarray(stab.values, dtype=complex)
    if values.size == 0:
        return 0, 0
    scale = max(1.0, float(np.max(np.abs(values))))
    upper = values[values.imag > im_rel_tol * scale]
    return int(upper.size), int(np.sum(upper.real > 0))


def _z(point) -> np.ndarray:
    """(u, λ) of a BranchPoint."""
    return np.append(np.asarray(point.u, float).reshape(-1), float(point.lam))


def _normalise(v) -> np.ndarray:
    """Unit 2-norm, largest component real positive."""
    v = np.asarray(v, dtype=complex)
    k = int(np.argmax(np.abs(v)))
    v = v * (abs(v[k]) / v[k]) if v[k] != 0 else v
    return v / np.linalg.norm(v)


@dataclass(frozen=True)
class Equilibrium:
    """Result of :func:`find_equilibrium`.

    Attributes
    ----------
    x : ndarray, the last iterate (the equilibrium when ``success``)
    p : ndarray, parameter vector used
    success : bool
    message : str, what happened and, on failure, what to try
    iterations : int
    residual : float, ‖f(t, x, p)‖∞ at ``x``
    stability : Stability or None (eigenvalues of ∂f/∂x at ``x``)
    """
    x: np.ndarray
    p: np.ndarray
    success: bool
    message: str
    iterations: int
    residual: float
    stability: Stability | None = None


def find_equilibrium(system, x0, p=None, *, t: float = 0.0, tol: float = 1e-10,
                     max_iter: int = 50) -> Equilibrium:
    """Solve f(t, x, p) = 0 by Newton's method with backtracking on ‖f‖.

    Parameters
    ----------
    system : System
    x0 : array (n,), initial guess
    p : array, dict (named overrides of the defaults) or None (defaults)
    t : float, time (s)
    tol : float, tolerance on ‖f‖∞ and on the Newton step (relative to 1 + ‖x‖∞)
    max_iter : int

    Returns
    -------
    Equilibrium (``success`` False with a message naming the failure and a remedy)
    """
    if not tol > 0 or int(max_iter) < 1:
        raise ValueError(f"tol must be > 0 and max_iter >= 1, got {tol}, {max_iter}")
    pv = system.params(p) if isinstance(p, dict) or p is None else np.asarray(p, float).ravel()
    if pv.size != system.n_params:
        raise ValueError(f"p has {pv.size} values, the system has {system.n_params} parameters")
    x = np.asarray(x0, float).reshape(-1).copy()
    if x.size != system.n_states:
        raise ValueError(f"x0 has {x.size} entries, the system has {system.n_states} states")
    rhs, jx = system.functions["rhs"], system.functions["jac_x"]

    def f_of(v):
        return np.asarray(rhs(t, v, pv)).reshape(-1)

    sol = newton_solve(f_of, lambda v: sparse_lu(_sparse(jx(t, v, pv))), x, tol=tol,
                       max_iter=int(max_iter), backtrack=True, jacobian_name="∂f/∂x")
    x, success, it = sol.z, sol.converged, sol.iterations
    f = f_of(x)
    if success:
        message = f"converged in {it} iterations"
    elif sol.message == "residual is not finite":
        message = "f is not finite at the iterate: try a better x0"
    elif sol.message.startswith("singular"):
        message = ("singular Jacobian ∂f/∂x (a fold or branch point?): start from another "
                   "x0 or use continuation")
    else:
        message = f"no convergence in {max_iter} iterations: try a better x0 or continuation"
    res = float(np.max(np.abs(f))) if np.all(np.isfinite(f)) else float("inf")
    stab = None
    if success:
        J = np.asarray(ca.DM(jx(t, x, pv)).full())
        stab = eigen_stability(scipy.linalg.eigvals(J))
    return Equilibrium(x, pv, success, message, it, res, stab)
