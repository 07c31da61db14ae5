"""Two-parameter continuation of codimension-one bifurcations of forced periodic orbits.

A fold (LP, a Floquet multiplier +1) or a flip (PD, multiplier −1) of a forced periodic orbit
found on a one-parameter branch (parameter α, e.g. Ω) is continued in two parameters (α, β)
by the same pseudo-arclength predictor–corrector (:func:`casfsi.continuation.core.
continue_branch`), with β as the continuation parameter λ and α as one more unknown.

Minimally augmented system (Govaerts, *Numerical methods for bifurcations of dynamical
equilibria*, SIAM 2000, ch. 4; the form used by MatCont for cycles). The unknowns are the
collocation vector u of the orbit and α; the equations are the collocation equations
F(u, α, β) = 0 of :class:`~casfsi.continuation.collocation.PeriodicProblem` and one scalar
test function g(u, α, β) = 0 from the bordered solve

    [[A, b], [cᵀ, 0]] [v; g] = [0; 1],       [[A, b], [cᵀ, 0]]ᵀ [w; g'] = [0; 1],

where A is the collocation Jacobian F_u with the periodicity condition x(T) − x(0) = 0 (LP)
or the anti-periodic condition x(T) + x(0) = 0 (PD); A is singular exactly when a multiplier
is +1 (resp. −1). b, c are the left/right null vectors at the previous point. The gradient of
g is exact, g_z = −wᵀ A_z v, from a compiled CasADi Function per mesh interval: the gradient
of the scalar wᵀ(∂r/∂x_b) v (a Jacobian-vector product of the interval residual r, itself AD
of the same interval graph as :class:`PeriodicProblem`'s kernel) with respect to the interval
nodes and the full parameter vector (the period T = k·2π/Ω depends on Ω inside the graph, so
derivatives in Ω include dT/dΩ). No finite differences.

Codimension-two test functions on the curves (sign changes located by the core):

* LP curve: CPC (cusp of cycles) c = wᵀ F_uu[v, v] / (‖w‖ ‖v‖²), the quadratic normal-form
  coefficient of the fold; LPPD (another multiplier at −1) and LPNS (a complex pair on the unit
  circle) from the multipliers without the one at +1.
* PD curve: LPPD (a multiplier at +1) and PDNS (a complex pair on the unit circle) from the
  multipliers without the one at −1.

The curve's own fold in β (the core's LP test) and the core's BP test are switched off: they
are not bifurcations of the orbit. Points of the curve carry both parameters in
``point.params``; ``point.u`` is (u, α) and ``point.lam`` is β.
"""
from __future__ import annotations

import dataclasses
import math

import casadi as ca
import numpy as np
import scipy.sparse as sp
from scipy.sparse.linalg import splu

from ..model.codegen import compile_functions
from . import floquet
from .branch import Branch, PointKind, Stability
from .collocation import PeriodicProblem, is_mx
from .core import ContinuationProblem, ContinuationSettings, continue_branch

__all__ = ["PeriodicCurveProblem", "continue_curve", "curve_start", "CURVE_KINDS"]

#: kinds of one-parameter special points from which a two-parameter curve of orbits starts
CURVE_KINDS = (PointKind.LP, PointKind.PD)
#: codimension-two kinds detected on each curve kind
CODIM2 = {PointKind.LP: (PointKind.CPC, PointKind.LPPD, PointKind.LPNS),
          PointKind.PD: (PointKind.LPPD, PointKind.PDNS)}


# ---------------------------------------------------------------------------- compiled kernel
def _second_derivative_function(prob: PeriodicProblem) -> ca.Function:
    """Per-interval Function (xb, tau0, h, p, v, w) -> (r_p, g_x, g_p).

    r_p = ∂r/∂p (nr × n_params, T = k·2π/Ω inside for forced orbits), g_x, g_p the gradients
    of the scalar wᵀ (∂r/∂x_b) v with respect to the interval nodes x_b and to p.
    """
    system, basis = prob.system, prob.basis
    S = ca.MX if is_mx(system) else ca.SX
    n, m = system.n_states, basis.ncol
    nb, nr = (m + 1) * n, m * n
    xb, v = S.sym("xb", nb), S.sym("v", nb)
    w = S.sym("w", nr)
    tau0, h = S.sym("tau0"), S.sym("h")
    p = S.sym("p", system.n_params)
    if not prob.forced:
        raise ValueError("two-parameter curves of autonomous orbits are not implemented "
                         "(forced systems only)")
    T = prob.k * 2 * np.pi / ca.fabs(p[prob.iomega])
    r = prob._res_sym(xb, tau0, h, T, p)
    s = ca.dot(w, ca.jtimes(r, xb, v))
    outs = [ca.densify(ca.jacobian(r, p)), ca.densify(ca.gradient(s, xb)),
            ca.densify(ca.gradient(s, p))]
    return ca.Function("curve_d2", [xb, tau0, h, p, v, w], outs,
                       ["xb", "tau0", "h", "p", "v", "w"], ["rp", "gx", "gp"])


# ---------------------------------------------------------------------------- the problem
class PeriodicCurveProblem(ContinuationProblem):
    """LP or PD curve of a forced periodic orbit in two parameters (α, β).

    Parameters
    ----------
    problem : PeriodicProblem of the one-parameter branch (its ``param`` is α)
    kind : PointKind.LP or PointKind.PD
    param2 : str, the second parameter β (the continuation parameter λ of the curve)
    u0 : array (problem.n,), orbit at the starting special point
    alpha0 : float, α there
    params : full parameter vector there (default ``problem.base_params`` with α = alpha0)

    Unknowns: (u, α), n = problem.n + 1; λ = β. Arclength weights: the orbit's (L2 in τ),
    1 for α and β.
    """

    def __init__(self, problem: PeriodicProblem, kind, param2: str, u0, alpha0: float,
                 params=None):
        kind = PointKind(kind)
        if kind not in CURVE_KINDS:
            raise ValueError(f"no two-parameter curve of orbits from a {kind.value} point "
                             f"(valid: {[k.value for k in CURVE_KINDS]})")
        if not problem.forced:
            raise ValueError("two-parameter curves of autonomous orbits are not implemented "
                             "(forced systems only)")
        system = problem.system
        if param2 not in system.param_names:
            raise ValueError(f"param2: unknown parameter {param2!r}; valid: "
                             f"{list(system.param_names)}")
        if param2 == problem.param:
            raise ValueError(f"param2={param2!r} is the branch's own parameter; choose another")
        self.kind = kind
        self.system = system
        self.alpha_name = problem.param
        self.param = str(param2)
        base = np.array(problem.base_params if params is None else params, float)
        base[problem.iparam] = float(alpha0)
        self.orbit = problem.with_mesh(params=base)
        self.orbit.mesh = problem.mesh.copy()
        self.ia = system.param_index(self.alpha_name)
        self.ib = system.param_index(self.param)
        self.nX, self.nx = self.orbit.nX, self.orbit.nx
        self.n_orbit = self.orbit.n
        self.n = self.n_orbit + 1
        fun = _second_derivative_function(self.orbit)
        built = compile_functions([fun], prefix=f"curve_{_c_name(system.name)}_m"
                                                f"{self.orbit.ncol}",
                                  compile=self.orbit._compile)
        self.build_s = built.build_s
        N = self.orbit.ntst
        self._d2 = built.functions["curve_d2"].map(N, [False, False, False, True, False, False],
                                                   [False, False, True])
        m, nx = self.orbit.ncol, self.nx
        self._blk = (np.arange(N)[:, None] * m * nx + np.arange((m + 1) * nx)[None, :])
        # periodicity rows: +1 at x_0, −1 at x_N; the PD matrix flips the x_N entries
        flip = np.arange(nx)
        self._antiperiodic = sp.csc_matrix((np.full(nx, 2.0), (flip, self.nX - nx + flip)),
                                           shape=(self.n_orbit, self.n_orbit))
        self._cache = None
        self.b = self.c = None
        self.set_bordering(np.asarray(u0, float), float(alpha0), float(base[self.ib]))

    # ------------------------------------------------------------------ parameters
    def full_params(self, alpha, beta) -> np.ndarray:
        """Full parameter vector of the System at (α, β)."""
        p = self.orbit.base_params.copy()
        p[self.ia], p[self.ib] = float(alpha), float(beta)
        return p

    def params(self, lam) -> np.ndarray:
        """Parameters at β = lam with α at its last evaluated value (the core's point table;
        :func:`continue_curve` writes each point's own α into ``point.params``)."""
        alpha = self._cache["alpha"] if self._cache is not None else \
            self.orbit.base_params[self.ia]
        return self.full_params(alpha, lam)

    def _orbit_at(self, beta):
        """The orbit problem with β set (its Jacobian cache dropped when β changes)."""
        bp = self.orbit.base_params
        if bp[self.ib] != beta:
            bp[self.ib] = beta
            self.orbit._cache = None
        return self.orbit

    # ------------------------------------------------------------------ bordered test
    def _matrix(self, F_u):
        return F_u + self._antiperiodic if self.kind is PointKind.PD else F_u

    def set_bordering(self, u, alpha, beta) -> None:
        """Border with the right/left null vectors of A at (u, α, β) (inverse iteration)."""
        prob = self._orbit_at(beta)
        F_u, _ = prob.jacobian(u, alpha)
        A = sp.csc_matrix(self._matrix(F_u))
        if self.b is None:
            try:
                lu = splu(A)
            except RuntimeError:  # exactly singular: a tiny shift keeps inverse iteration
                lu = splu(A + 1e-12 * abs(A).max() * sp.identity(A.shape[0], format="csc"))
            rng = np.random.default_rng(7)
            v, w = rng.standard_normal(A.shape[0]), rng.standard_normal(A.shape[0])
            for _ in range(3):
                v = lu.solve(v)
                v /= np.linalg.norm(v)
                w = lu.solve(w, trans="T")
                w /= np.linalg.norm(w)
        else:
            _, v, w, _ = self._bordered(A)
            v, w = v / np.linalg.norm(v), w / np.linalg.norm(w)
        self.c, self.b = v, w
        self._cache = None

    def _bordered(self, A):
        n = A.shape[0]
        M = sp.bmat([[A, sp.csc_matrix(self.b.reshape(n, 1))],
                     [sp.csc_matrix(self.c.reshape(1, n)), None]], format="csc")
        lu = splu(M)
        e = np.zeros(n + 1)
        e[-1] = 1.0
        vg = lu.solve(e)
        wg = lu.solve(e, trans="T")
        return float(vg[-1]), vg[:n], wg[:n], lu

    # ------------------------------------------------------------------ evaluation
    def _evaluate(self, z_u, beta):
        z_u = np.asarray(z_u, float)
        c = self._cache
        if c is not None and c["beta"] == beta and np.array_equal(c["z"], z_u):
            return c
        u, alpha = z_u[:-1], float(z_u[-1])
        prob = self._orbit_at(beta)
        F = prob.residual(u, alpha)
        F_u, F_a = prob.jacobian(u, alpha)
        A = sp.csc_matrix(self._matrix(F_u))
        g, v, w, _ = self._bordered(A)
        nx = self.nx
        X = u[:self.nX]
        N, m = self.orbit.ntst, self.orbit.ncol
        W = w[nx:].reshape(N, m * nx)
        rp, gx, gp = self._d2(X[self._blk].T, self.orbit.mesh[:-1], np.diff(self.orbit.mesh),
                              self.full_params(alpha, beta), v[:self.nX][self._blk].T, W.T)
        rp = np.asarray(rp)                       # (nr, N * n_params), interval-major
        gx = np.asarray(gx)                       # (nb, N)
        gp = np.asarray(gp).ravel()               # (n_params,)
        npar = self.system.n_params
        F_b = np.zeros(self.n_orbit)
        F_b[nx:] = rp.reshape(m * nx, N, npar)[:, :, self.ib].T.ravel()
        g_u = np.zeros(self.n_orbit)
        np.add.at(g_u, self._blk.ravel(), gx.T.ravel())
        c = {"z": z_u.copy(), "beta": float(beta), "alpha": alpha, "F": F, "F_u": F_u,
             "F_a": np.asarray(F_a, float), "F_b": F_b, "g": g, "v": v, "w": w,
             "g_u": -g_u, "g_a": -float(gp[self.ia]), "g_b": -float(gp[self.ib])}
        self._cache = c
        return c

    def residual(self, u, lam) -> np.ndarray:
        """(F(u, α, β), g(u, α, β)), shape (n,)."""
        c = self._evaluate(u, lam)
        return np.append(c["F"], c["g"])

    def jacobian(self, u, lam):
        """[[F_u, F_α], [g_u, g_α]] (csc) and the λ-column (F_β, g_β)."""
        c = self._evaluate(u, lam)
        J = sp.bmat([[c["F_u"], sp.csc_matrix(c["F_a"].reshape(-1, 1))],
                     [sp.csr_matrix(c["g_u"].reshape(1, -1)), sp.csr_matrix([[c["g_a"]]])]],
                    format="csc")
        return J, np.append(c["F_b"], c["g_b"])

    def casadi_residual(self):
        raise ValueError("two-parameter curves use the Newton corrector: set "
                         "corrector='newton' in ContinuationSettings")

    def weights(self):
        """The orbit's arclength weights (L2 in τ), then 1 for α and 1 for β."""
        return np.concatenate([self.orbit.weights()[:-1], [1.0, 1.0]])

    def adapt(self, u, lam):
        """Re-border with the null vectors at the accepted point (the curve is unchanged)."""
        self.set_bordering(u[:-1], float(u[-1]), float(lam))
        return None

    # ------------------------------------------------------------------ stability, tests
    def stability(self, u, lam, F_u=None) -> Stability:
        """Floquet stability of the orbit at the curve point."""
        return self._orbit_at(lam).stability(u[:-1], float(u[-1]))

    def test_functions(self, u, lam, F_u=None, stab=None) -> dict:
        """Codimension-two tests of the curve; the core's LP and BP tests switched off."""
        if stab is None:
            stab = self.stability(u, lam)
        mu = np.asarray(stab.values, complex)
        out = {PointKind.LP: 1.0, PointKind.BP: 1.0}
        if self.kind is PointKind.LP:
            rest = floquet.nontrivial(mu, autonomous=True)   # without the multiplier at +1
            c = self._evaluate(u, lam)
            v, w = c["v"], c["w"]
            coef = -float(c["g_u"] @ v) / (np.linalg.norm(w) * np.linalg.norm(v) ** 2)
            out[PointKind.CPC] = coef
            out[PointKind.LPPD] = floquet.pd_test(rest, False)
            out[PointKind.LPNS] = floquet.tr_test(rest, False)
        else:
            rest = np.delete(mu, int(np.argmin(np.abs(mu + 1.0))))  # without the one at −1
            out[PointKind.LPPD] = floquet.fold_test(rest, False)
            out[PointKind.PDNS] = floquet.tr_test(rest, False)
        return out

    def record(self, u, lam) -> dict:
        """The orbit's record plus both parameters (``alpha``, ``beta`` by name)."""
        rec = self._orbit_at(lam).record(u[:-1], float(u[-1]))
        rec["curve"] = {"kind": self.kind.value, self.alpha_name: float(u[-1]),
                        self.param: float(lam)}
        return rec

    def special_data(self, kind, point, F_u=None) -> dict | None:
        """Multipliers, both parameters; a PDNS/LPNS test zero without a complex pair on the
        unit circle (a neutral saddle) is rejected (None)."""
        u, lam = point.u, point.lam
        stab = point.stability if point.stability is not None else self.stability(u, lam)
        mu = np.asarray(stab.values, complex)
        data = {"multipliers": mu, "params": {self.alpha_name: float(u[-1]),
                                              self.param: float(lam)}}
        if kind in (PointKind.LPNS, PointKind.PDNS):
            if not floquet.is_torus(mu, False, tol=1e-3):
                return None
            cpx = mu[mu.imag > 1e-8]
            m = cpx[np.argmin(np.abs(np.abs(cpx) - 1.0))]
            data.update(multiplier=m, theta=float(np.angle(m)))
        return data

    def describe(self) -> dict:
        d = self.orbit.describe()
        d.update({"class": "PeriodicCurveProblem", "curve": self.kind.value,
                  "param": self.param, "param1": self.alpha_name, "n": int(self.n)})
        return d

    # ------------------------------------------------------------------ access
    def orbit_u(self, point) -> np.ndarray:
        """The orbit's collocation vector of a curve point."""
        return np.asarray(point.u, float)[:-1]


def _c_name(s: str) -> str:
    return "".join(ch if ch.isalnum() else "_" for ch in s)


# ---------------------------------------------------------------------------- driver
def curve_start(branch, special_point, param2: str, problem: PeriodicProblem | None = None):
    """(PeriodicCurveProblem, z0 = (u, α), β0) at a located LP or PD point of ``branch``.

    Raises ValueError (one line, naming the point) for a point of another kind, an unknown
    ``param2`` or a branch without a live PeriodicProblem.
    """
    from .periodic import live_problem
    sp_ = special_point
    where = f"{sp_.kind.value} point at {getattr(branch, 'param', 'λ')}={sp_.lam:.10g}"
    if sp_.kind not in CURVE_KINDS:
        raise ValueError(f"no two-parameter curve from the {where}: curves of orbits start at "
                         f"{'/'.join(k.value for k in CURVE_KINDS)} points")
    prob = problem if problem is not None else live_problem(branch)
    if prob is None:
        raise ValueError(f"the branch of the {where} has no live PeriodicProblem (loaded from "
                         f"file?): pass problem=")
    if param2 not in prob.system.param_names:
        raise ValueError(f"param2: unknown parameter {param2!r} for the curve from the {where}; "
                         f"valid: {list(prob.system.param_names)}")
    pt = sp_.point
    params = prob.system.params(pt.params) if pt.params else prob.params(pt.lam)
    cp = PeriodicCurveProblem(prob, sp_.kind, param2, pt.u, pt.lam, params=params)
    return cp, np.append(pt.u, pt.lam), float(params[cp.ib])


def continue_curve(branch, special_point, param2: str, to: float | None = None,
                   settings: ContinuationSettings | None = None,
                   problem: PeriodicProblem | None = None) -> Branch:
    """Continue the LP or PD curve through ``special_point`` in (branch.param, param2).

    Parameters
    ----------
    branch : Branch of periodic orbits (one parameter α) holding ``special_point``
    special_point : located SpecialPoint of kind LP or PD
    param2 : str, the second parameter β (the curve's continuation parameter)
    to : float or None, run until β reaches ``to`` (either direction: β then stays in
        [min(β0, to), max(β0, to)], the last point exactly on the bound); None: β unbounded
        unless ``settings`` bounds it
    settings : ContinuationSettings (default: the branch's, with its λ bounds dropped — they
        bounded α, not β — and ``detect`` extended by the codimension-two kinds)
    problem : the branch's PeriodicProblem (default: the live one)

    Returns
    -------
    Branch in β with points (u, α) and both parameters in ``point.params``; special points of
    kinds CPC, LPPD, LPNS (LP curve) or LPPD, PDNS (PD curve). Its ``curve`` attribute is
    ``{"kind", "params": (α, β), "start": {α: .., β: ..}}``.
    """
    cp, z0, beta0 = curve_start(branch, special_point, param2, problem)
    s = settings if settings is not None else branch.settings
    detect = frozenset(s.detect) | frozenset(CODIM2[cp.kind])
    kw = dict(detect=detect, corrector="newton")
    if settings is None:
        kw.update(lam_min=-math.inf, lam_max=math.inf, stop_at=frozenset(), checkpoint=None)
    if to is not None:
        to = float(to)
        if to == beta0:
            raise ValueError(f"--to2/to={to:g} equals the starting {param2}={beta0:g}")
        kw.update(lam_min=min(beta0, to), lam_max=max(beta0, to), direction=1 if to > beta0
                  else -1, ds=abs(s.ds))
    s = dataclasses.replace(s, **kw)
    curve = continue_branch(cp, z0, beta0, s)
    for pt in curve.points:
        pt.params[cp.alpha_name] = float(pt.u[-1])
        pt.params[cp.param] = float(pt.lam)
    curve.curve = {"kind": cp.kind.value, "params": (cp.alpha_name, cp.param),
                   "start": {cp.alpha_name: float(z0[-1]), cp.param: beta0}}
    curve._problem = cp
    return curve
