"""Two-parameter continuation of codimension-one bifurcations of forced periodic orbits.

A fold (LP, a Floquet multiplier +1), a flip (PD, multiplier −1) or a Neimark–Sacker point
(TR, multipliers e^{±iθ}; see :mod:`.curves_ns`) of a forced periodic orbit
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
  circle) from the multipliers without the one at +1; R1 (1:1, a second multiplier +1) from
  the sum of the two multipliers nearest +1.
* PD curve: LPPD (a multiplier at +1), PDNS (a complex pair on the unit circle) from the
  multipliers without the one at −1; R2 (1:2) from the sum of the two nearest −1.
* TR curve (:mod:`.curves_ns`, unknown κ = cos θ, doubled real system): R1–R4 where
  κ = 1, −1, −1/2, 0 (θ = 0, π, 2π/3, π/2); LPNS, PDNS (a real multiplier at ±1). R1 and R2 end
  the run (status "stopped_at": beyond them the curve is a neutral-saddle curve).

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
from .core import ContinuationProblem, ContinuationSettings

__all__ = ["PeriodicCurveProblem", "continue_curve", "curve_start", "CURVE_KINDS"]

#: kinds of one-parameter special points from which a two-parameter curve of orbits starts
CURVE_KINDS = (PointKind.LP, PointKind.PD, PointKind.TR)
#: codimension-two kinds detected on each curve kind
CODIM2 = {PointKind.LP: (PointKind.CPC, PointKind.LPPD, PointKind.LPNS, PointKind.R1),
          PointKind.PD: (PointKind.LPPD, PointKind.PDNS, PointKind.R2),
          PointKind.TR: (PointKind.LPNS, PointKind.PDNS, PointKind.R1, PointKind.R2,
                         PointKind.R3, PointKind.R4)}


# ---------------------------------------------------------------------------- compiled kernel
def _second_derivative_function(prob: PeriodicProblem, pairs: int = 1) -> ca.Function:
    """Per-interval Function (xb, tau0, h, p, v_1, w_1[, v_2, w_2]) -> (r_p, g_x, g_p).

    r_p = ∂r/∂p (nr × n_params, T = k·2π/Ω inside for forced orbits), g_x, g_p the gradients
    of the scalar Σ_k w_kᵀ (∂r/∂x_b) v_k with respect to the interval nodes x_b and to p
    (two pairs: the two copies of the Neimark–Sacker system of :mod:`.curves_ns`).
    """
    system, basis = prob.system, prob.basis
    S = ca.MX if is_mx(system) else ca.SX
    n, m = system.n_states, basis.ncol
    nb, nr = (m + 1) * n, m * n
    xb = S.sym("xb", nb)
    vs = [S.sym(f"v{k}", nb) for k in range(pairs)]
    ws = [S.sym(f"w{k}", nr) for k in range(pairs)]
    tau0, h = S.sym("tau0"), S.sym("h")
    p = S.sym("p", system.n_params)
    if not prob.forced:
        raise ValueError("two-parameter curves of autonomous orbits are not implemented "
                         "(forced systems only)")
    T = prob.k * 2 * np.pi / ca.fabs(p[prob.iomega])
    r = prob._res_sym(xb, tau0, h, T, p)
    s = sum((ca.dot(w, ca.jtimes(r, xb, v)) for v, w in zip(vs, ws)), 0)
    outs = [ca.densify(ca.jacobian(r, p)), ca.densify(ca.gradient(s, xb)),
            ca.densify(ca.gradient(s, p))]
    vw = [a for pair in zip(vs, ws) for a in pair]
    names = [a for k in range(pairs) for a in (f"v{k}", f"w{k}")]
    return ca.Function(f"curve_d2_{pairs}", [xb, tau0, h, p] + vw, outs,
                       ["xb", "tau0", "h", "p"] + names, ["rp", "gx", "gp"])


# ---------------------------------------------------------------------------- the problem
class PeriodicCurveProblem(ContinuationProblem):
    """LP, PD or TR curve of a forced periodic orbit in two parameters (α, β).

    Parameters
    ----------
    problem : PeriodicProblem of the one-parameter branch (its ``param`` is α)
    kind : PointKind.LP, PD or TR
    param2 : str, the second parameter β (the continuation parameter λ of the curve)
    u0 : array (problem.n,), orbit at the starting special point
    alpha0 : float, α there
    params : full parameter vector there (default ``problem.base_params`` with α = alpha0)
    theta0 : float, TR only: angle θ (rad) of the critical multipliers e^{±iθ} there

    Unknowns: (u, α) for LP/PD; λ = β. Arclength weights: the orbit's (L2 in τ), 1 for α and
    β. TR curves are the subclass :class:`~casfsi.continuation.curves_ns.
    NeimarkSackerCurveProblem` (unknowns (u, α, κ = cos θ)), which shares this set-up.
    """

    def __init__(self, problem: PeriodicProblem, kind, param2: str, u0, alpha0: float,
                 params=None, theta0: float | None = None):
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
        if kind is PointKind.TR and theta0 is None:
            raise ValueError("a TR curve needs theta0, the angle of the critical multipliers")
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
        self.ns = kind is PointKind.TR       # two extra unknowns (α, κ), two kernel pairs
        self.n = self.n_orbit + (2 if self.ns else 1)
        pairs = 2 if self.ns else 1
        fun = _second_derivative_function(self.orbit, pairs)
        built = compile_functions([fun], prefix=f"curve_{_c_name(system.name)}_m"
                                                f"{self.orbit.ncol}",
                                  compile=self.orbit._compile)
        self.build_s = built.build_s
        N = self.orbit.ntst
        self._d2 = built.functions[fun.name()].map(
            N, [False, False, False, True] + [False] * (2 * pairs), [False, False, True])
        m, nx = self.orbit.ncol, self.nx
        self._blk = (np.arange(N)[:, None] * m * nx + np.arange((m + 1) * nx)[None, :])
        # periodicity rows: +1 at x_0, −1 at x_N; PD flips the x_N entries
        per = np.arange(nx)
        self._antiperiodic = sp.csc_matrix((np.full(nx, 2.0), (per, self.nX - nx + per)),
                                           shape=(self.n_orbit, self.n_orbit))
        self._cache = None
        self.b = self.c = None
        z0 = np.append(np.asarray(u0, float), float(alpha0))
        if self.ns:
            z0 = np.append(z0, float(theta0))
        self.set_bordering(z0, float(base[self.ib]))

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

    def split(self, z_u):
        """(orbit u, α, κ (TR) or None) of the curve's unknowns."""
        z_u = np.asarray(z_u, float)
        n0 = self.n_orbit
        return z_u[:n0], float(z_u[n0]), (float(z_u[n0 + 1]) if self.ns else None)

    def _orbit_at(self, beta):
        """The orbit problem with β set (its Jacobian cache dropped when β changes)."""
        bp = self.orbit.base_params
        if bp[self.ib] != beta:
            bp[self.ib] = beta
            self.orbit._cache = None
        return self.orbit

    # ------------------------------------------------------------------ bordered test
    def _matrix(self, F_u, extra=None):
        if self.kind is PointKind.PD:
            return sp.csc_matrix(F_u + self._antiperiodic)
        return sp.csc_matrix(F_u)

    def set_bordering(self, z_u, beta) -> None:
        """Border with the right/left null vectors of A at the point (inverse iteration at
        the start, the bordered solve afterwards)."""
        c = self._cache
        if self.b is not None and c is not None and c["beta"] == beta and \
                np.array_equal(c["z"], np.asarray(z_u, float)):
            v, w = c["v"], c["w"]       # the point's own bordered solve (no new LU)
            self.c, self.b = v / np.linalg.norm(v), w / np.linalg.norm(w)
            self._cache = None
            return
        u, alpha, extra = self.split(z_u)
        F_u, _ = self._orbit_at(beta).jacobian(u, alpha)
        A = self._matrix(F_u, extra)
        if self.b is None:
            try:
                lu = splu(A)
            except RuntimeError:  # exactly singular: a tiny shift keeps inverse iteration
                lu = splu(sp.csc_matrix(A + 1e-12 * abs(A).max() *
                                        sp.identity(A.shape[0], format="csc")))
            rng = np.random.default_rng(7)
            v, w = rng.standard_normal(A.shape[0]), rng.standard_normal(A.shape[0])
            for _ in range(3):
                v = lu.solve(v)
                v /= np.linalg.norm(v)
                w = lu.solve(w, trans="T")
                w /= np.linalg.norm(w)
        else:
            _, v, w = self._bordered(A)
            v, w = v / np.linalg.norm(v), w / np.linalg.norm(w)
        self.c, self.b = v, w
        self._cache = None

    def _bordered(self, A):
        """g, v, w of [[A, b], [cᵀ, 0]] [v; g] = e and its transpose."""
        n = A.shape[0]
        M = sp.bmat([[A, sp.csc_matrix(self.b.reshape(n, 1))],
                     [sp.csc_matrix(self.c.reshape(1, n)), None]], format="csc")
        # the ordering and pivoting of the core's bordered LU (faster on collocation matrices)
        lu = splu(M, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.1)
        e = np.zeros(n + 1)
        e[-1] = 1.0
        vg = lu.solve(e)
        wg = lu.solve(e, trans="T")
        return vg[-1], vg[:n], wg[:n]

    # ------------------------------------------------------------------ evaluation
    def _d2_eval(self, X, alpha, beta, pairs):
        """Kernel over all intervals for real pairs [(v, w_coll), ...]:
        (∂r/∂p stacked (N, nr, n_params), Σ g_x assembled (n_orbit,), Σ g_p (n_params,))."""
        N, m, nx = self.orbit.ntst, self.orbit.ncol, self.nx
        args = [X[self._blk].T, self.orbit.mesh[:-1], np.diff(self.orbit.mesh),
                self.full_params(alpha, beta)]
        for v, w in pairs:
            args += [v[:self.nX][self._blk].T, w[nx:].reshape(N, m * nx).T]
        rp, gx, gp = self._d2(*args)
        npar = self.system.n_params
        rp = np.asarray(rp).reshape(m * nx, N, npar).transpose(1, 0, 2)
        g_u = np.zeros(self.n_orbit)
        np.add.at(g_u, self._blk.ravel(), np.asarray(gx).T.ravel())
        return rp, g_u, np.asarray(gp).ravel()

    def _evaluate(self, z_u, beta):
        z_u = np.asarray(z_u, float)
        c = self._cache
        if c is not None and c["beta"] == beta and np.array_equal(c["z"], z_u):
            return c
        u, alpha, _ = self.split(z_u)
        prob = self._orbit_at(beta)
        F = prob.residual(u, alpha)
        F_u, F_a = prob.jacobian(u, alpha)
        g, v, w = self._bordered(self._matrix(F_u))
        X = u[:self.nX]
        c = {"z": z_u.copy(), "beta": float(beta), "alpha": alpha, "F": F,
             "F_u": F_u, "F_a": np.asarray(F_a, float), "g": g, "v": v, "w": w}
        rp, gu, gp = self._d2_eval(X, alpha, beta, [(v, w)])
        c.update(g_u=-gu, g_a=-float(gp[self.ia]), g_b=-float(gp[self.ib]))
        F_b = np.zeros(self.n_orbit)
        F_b[self.nx:] = rp[:, :, self.ib].ravel()
        c["F_b"] = F_b
        self._cache = c
        return c

    def residual(self, u, lam) -> np.ndarray:
        """(F(u, α, β), g), shape (n,)."""
        c = self._evaluate(u, lam)
        return np.append(c["F"], c["g"])

    def jacobian(self, u, lam):
        """[[F_u, F_α], [g_u, g_α]] (csc) and the λ-column (F_β, g_β)."""
        c = self._evaluate(u, lam)
        F_a = sp.csc_matrix(c["F_a"].reshape(-1, 1))
        J = sp.bmat([[c["F_u"], F_a],
                     [sp.csr_matrix(c["g_u"].reshape(1, -1)), sp.csr_matrix([[c["g_a"]]])]],
                    format="csc")
        return J, np.append(c["F_b"], c["g_b"])

    def casadi_residual(self):
        raise ValueError("two-parameter curves use the Newton corrector: set "
                         "corrector='newton' in ContinuationSettings")

    def weights(self):
        """The orbit's arclength weights (L2 in τ), then 1 for α (θ) and β."""
        return np.concatenate([self.orbit.weights()[:-1], np.ones(self.n - self.n_orbit + 1)])

    def adapt(self, u, lam):
        """Re-border with the null vectors at the accepted point (the curve is unchanged)."""
        self.set_bordering(u, float(lam))
        return None

    # ------------------------------------------------------------------ stability, tests
    def stability(self, u, lam, F_u=None) -> Stability:
        """Floquet stability of the orbit at the curve point; ``n_unstable`` counts the
        multipliers outside the unit circle other than the critical ones (+1, −1 or the
        pair e^{±iθ}, on the circle by construction: counting them would flicker)."""
        orbit, alpha, theta = self.split(u)
        stab = self._orbit_at(lam).stability(orbit, alpha)
        mu = np.asarray(stab.values, complex)
        rest = self._noncritical(mu, theta)
        n_unstable = int(np.sum(np.abs(rest) > 1.0))
        return dataclasses.replace(stab, n_unstable=n_unstable, stable=n_unstable == 0)

    def _noncritical(self, mu, theta):
        """Multipliers without the critical one(s) of the curve."""
        if self.kind is PointKind.LP:
            return np.delete(mu, int(np.argmin(np.abs(mu - 1.0))))
        if self.kind is PointKind.PD:
            return np.delete(mu, int(np.argmin(np.abs(mu + 1.0))))
        target = np.exp(1j * theta)
        i = int(np.argmin(np.abs(mu - target)))
        j = int(np.argmin(np.abs(mu - np.conj(target)) + (np.arange(mu.size) == i) * 1e300))
        return np.delete(mu, [i, j])

    def test_functions(self, u, lam, F_u=None, stab=None) -> dict:
        """Codimension-two tests of the curve; the core's LP and BP tests switched off."""
        if stab is None:
            stab = self.stability(u, lam)
        mu = np.asarray(stab.values, complex)
        out = {PointKind.LP: 1.0, PointKind.BP: 1.0}
        rest = self._noncritical(mu, self.split(u)[2])
        if self.kind is PointKind.LP:
            c = self._evaluate(u, lam)
            v, w = c["v"], c["w"]
            out[PointKind.CPC] = -float(c["g_u"] @ v) / (np.linalg.norm(w) *
                                                         np.linalg.norm(v) ** 2)
            out[PointKind.LPPD] = floquet.pd_test(rest, False)
            out[PointKind.LPNS] = floquet.tr_test(rest, False)
            out[PointKind.R1] = _cluster_test(mu, 1.0)   # a second multiplier +1
        else:
            out[PointKind.LPPD] = floquet.fold_test(rest, False)
            out[PointKind.PDNS] = floquet.tr_test(rest, False)
            out[PointKind.R2] = _cluster_test(mu, -1.0)  # a second multiplier −1
        return out

    def record(self, u, lam) -> dict:
        """The orbit's record plus the curve's parameters."""
        orbit, alpha, _ = self.split(u)
        rec = self._orbit_at(lam).record(orbit, alpha)
        rec["curve"] = {"kind": self.kind.value, self.alpha_name: alpha, self.param: float(lam)}
        return rec

    def special_data(self, kind, point, F_u=None) -> dict | None:
        """Multipliers, both parameters; an LPNS/PDNS test zero without a complex pair on the
        unit circle (a neutral saddle), or an R1/R2 test jump, is rejected (None)."""
        u, lam = point.u, point.lam
        orbit, alpha, theta = self.split(u)
        stab = point.stability if point.stability is not None else self.stability(u, lam)
        mu = np.asarray(stab.values, complex)
        data = {"multipliers": mu, "params": {self.alpha_name: alpha, self.param: float(lam)}}
        if kind in (PointKind.R1, PointKind.R2):
            target = 1.0 if kind is PointKind.R1 else -1.0
            d = np.sort(np.abs(mu - target))[:2]
            if d[1] > 1e-3:   # the nearest pair changed members (a jump), not a resonance
                return None
            data["double_multiplier_error"] = float(d[1])
        elif kind in (PointKind.LPNS, PointKind.PDNS):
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

    def orbit_u(self, point) -> np.ndarray:
        """The orbit's collocation vector of a curve point."""
        return self.split(point.u)[0]


def _cluster_test(mu, target: float) -> float:
    """Re(μ_a + μ_b) − 2·target for the two multipliers nearest ``target`` (±1): zero when a
    second multiplier reaches it (1:1 on an LP curve, 1:2 on a PD curve). The sum of a nearly
    double pair is well conditioned where each member is not (errors ~ √eps)."""
    idx = np.argsort(np.abs(mu - target))[:2]
    return float(np.real(np.sum(mu[idx])) - 2 * target)


def _c_name(s: str) -> str:
    return "".join(ch if ch.isalnum() else "_" for ch in s)


# ---------------------------------------------------------------------------- driver
def curve_start(branch, special_point, param2: str, problem: PeriodicProblem | None = None):
    """(PeriodicCurveProblem, z0 = (u, α[, θ]), β0) at a located LP, PD or TR point.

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
    theta = None
    if sp_.kind is PointKind.TR:
        theta = sp_.data.get("theta")
        if theta is None:
            raise ValueError(f"the {where} has no complex multiplier pair on the unit circle "
                             f"(no 'theta' in its data): no Neimark-Sacker curve from it")
    if theta is not None:
        from .curves_ns import NeimarkSackerCurveProblem
        cp = NeimarkSackerCurveProblem(prob, param2, pt.u, pt.lam, params=params,
                                       theta0=abs(float(theta)))
        return cp, cp.z0, float(params[cp.ib])
    cp = PeriodicCurveProblem(prob, sp_.kind, param2, pt.u, pt.lam, params=params)
    return cp, np.append(pt.u, pt.lam), float(params[cp.ib])


def continue_curve(branch, special_point, param2: str, to: float | None = None,
                   settings: ContinuationSettings | None = None,
                   problem: PeriodicProblem | None = None, checkpoint=None) -> Branch:
    """Continue the LP, PD or TR curve through ``special_point`` in (branch.param, param2).

    Parameters
    ----------
    branch : Branch of periodic orbits (one parameter α) holding ``special_point``
    special_point : located SpecialPoint of kind LP, PD or TR
    param2 : str, the second parameter β (the curve's continuation parameter)
    to : float or None, run until β reaches ``to`` (either direction: β then stays in
        [min(β0, to), max(β0, to)], the last point exactly on the bound); None: β unbounded
        unless ``settings`` bounds it
    settings : ContinuationSettings (default: the branch's, with its λ bounds dropped — they
        bounded α, not β — and ``detect`` extended by the codimension-two kinds)
    problem : the branch's PeriodicProblem (default: the live one)
    checkpoint : :class:`casfsi.continuation.checkpoint.Checkpointing` or None: save the
        curve in chunks, resume it (the curve problem is rebuilt from the special point)

    Returns
    -------
    Branch in β with points (u, α) (TR: (u, α, κ = cos θ)) and both parameters in
    ``point.params``; special points of kinds CPC, LPPD, LPNS, R1 (LP curve), LPPD, PDNS, R2
    (PD curve), LPNS, PDNS, R1-R4 (TR curve, where θ = 0, π, 2π/3, π/2; it stops at R1, R2, status
    "stopped_at": there the multiplier pair becomes real and the curve continues as a
    neutral-saddle curve, not a torus bifurcation). Its ``curve`` attribute is
    ``{"kind", "params": (α, β), "start": {α: .., β: ..}}``.
    """
    cp, z0, beta0 = curve_start(branch, special_point, param2, problem)
    stop = {PointKind.R1, PointKind.R2} if cp.kind is PointKind.TR else set()
    return run_curve(cp, z0, beta0, branch, settings, to, CODIM2[cp.kind], stop, checkpoint)


def run_curve(cp, z0, beta0, branch, settings, to, codim2, stop=(), checkpoint=None) -> Branch:
    """Run a curve problem ``cp`` (unknowns z0, λ = β0) with the settings rules of
    :func:`continue_curve`; point params get α = z0-component ``cp.n_orbit``."""
    param2 = cp.param
    s = settings if settings is not None else branch.settings
    detect = frozenset(s.detect) | frozenset(codim2)
    kw = dict(detect=detect, corrector="newton")
    if settings is None:
        kw.update(lam_min=-math.inf, lam_max=math.inf, stop_at=frozenset(), checkpoint=None)
    if stop:
        kw["stop_at"] = frozenset(kw.get("stop_at", s.stop_at)) | frozenset(stop)
    if to is not None:
        to = float(to)
        if to == beta0:
            raise ValueError(f"--to2/to={to:g} equals the starting {param2}={beta0:g}")
        kw.update(lam_min=min(beta0, to), lam_max=max(beta0, to), direction=1 if to > beta0
                  else -1, ds=abs(s.ds))
    s = dataclasses.replace(s, **kw)
    from .checkpoint import run_checkpointed
    curve = run_checkpointed(checkpoint, cp, z0, beta0, s)
    for pt in curve.points:
        pt.params[cp.alpha_name] = float(pt.u[cp.n_orbit])
        pt.params[cp.param] = float(pt.lam)
    curve.curve = {"kind": cp.kind.value, "params": (cp.alpha_name, cp.param),
                   "start": {cp.alpha_name: float(z0[cp.n_orbit]), cp.param: beta0}}
    curve._problem = cp
    return curve
