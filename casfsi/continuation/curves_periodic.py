"""The LP/PD curve problem of periodic orbits (:class:`PeriodicCurveProblem`), base of the TR
curve problem of :mod:`.curves_ns`; the driver and the full description of the method are in
:mod:`casfsi.continuation.curves`.
"""
from __future__ import annotations

import dataclasses
import functools

import casadi as ca
import numpy as np
import scipy.sparse as sp

from ..model.codegen import compile_functions
from . import floquet
from .bordering import bordered_solve, check_second_parameter, null_vectors
from .branch import PointKind, Stability
from .collocation import PeriodicProblem, is_mx
from .collocation_kernels import INLINE_MAX_INSTRUCTIONS, point_linearisation
from .core import ContinuationProblem
from ..system import c_name as _c_name

__all__ = ["PeriodicCurveProblem", "CURVE_KINDS", "CODIM2", "fold_test", "cluster_test"]

#: kinds of one-parameter special points from which a two-parameter curve of orbits starts
CURVE_KINDS = (PointKind.LP, PointKind.PD, PointKind.TR)
#: codimension-two kinds detected on each curve kind
CODIM2 = {PointKind.LP: (PointKind.CPC, PointKind.LPPD, PointKind.LPNS, PointKind.R1),
          PointKind.PD: (PointKind.LPPD, PointKind.PDNS, PointKind.R2),
          PointKind.TR: (PointKind.LPNS, PointKind.PDNS, PointKind.R1, PointKind.R2,
                         PointKind.R3, PointKind.R4),
          # the symmetry-breaking pitchfork (:mod:`.curves_symmetric`): R1, a second odd
          # multiplier at +1
          PointKind.BP: (PointKind.R1,)}


# ---------------------------------------------------------------------------- compiled kernel
def _kernel_inputs(S, prob: PeriodicProblem, pairs: int):
    """Symbols (of type ``S``, ca.SX or ca.MX) of the curve kernel's inputs: the interval
    nodes xb, per pair v_k, w_k, vT_k, then τ_0, h, the T input, p, and the period T used
    (forced orbits: k·2π/|Ω|, the T input unused)."""
    n, m = prob.system.n_states, prob.basis.ncol
    nb, nr = (m + 1) * n, m * n
    xb = S.sym("xb", nb)
    vs = [S.sym(f"v{k}", nb) for k in range(pairs)]
    ws = [S.sym(f"w{k}", nr) for k in range(pairs)]
    vTs = [S.sym(f"vT{k}") for k in range(pairs)]
    tau0, h, Tsym = S.sym("tau0"), S.sym("h"), S.sym("T")
    p = S.sym("p", prob.system.n_params)
    T = prob.k * 2 * np.pi / ca.fabs(p[prob.iomega]) if prob.forced else Tsym
    return xb, vs, ws, vTs, tau0, h, Tsym, p, T


def _kernel_function(pairs: int, xb, vs, ws, vTs, tau0, h, Tsym, p, outs) -> ca.Function:
    """The curve kernel ``curve_d2_<pairs>`` of inputs (xb, tau0, h, T, p, v_k, vT_k, w_k ...)
    and outputs (rp, gx, gp, gT)."""
    vw = [a for trip in zip(vs, vTs, ws) for a in trip]
    names = [a for k in range(pairs) for a in (f"v{k}", f"vT{k}", f"w{k}")]
    return ca.Function(f"curve_d2_{pairs}", [xb, tau0, h, Tsym, p] + vw, outs,
                       ["xb", "tau0", "h", "T", "p"] + names, ["rp", "gx", "gp", "gT"])


def _second_derivative_function(prob: PeriodicProblem, pairs: int = 1,
                                 inline: bool | None = None) -> ca.Function:
    """Per-interval Function (xb, tau0, h, T, p, v_1, vT_1, w_1[, ...]) -> (r_p, g_x, g_p, g_T).

    r_p = ∂r/∂p (nr × n_params; forced orbits: T = k·2π/Ω inside, the input T unused), g_x,
    g_p, g_T the gradients of the scalar Σ_k w_kᵀ (∂r/∂x_b v_k + ∂r/∂T vT_k) with respect to
    the interval nodes x_b, p and T (autonomous orbits: T is an unknown, vT_k the T-entry of
    v_k in the LP bordering, 0 otherwise; two pairs: the two copies of the Neimark–Sacker
    system of :mod:`.curves_ns`).

    SX systems whose inlined form has at most
    :data:`~.collocation_kernels.INLINE_MAX_INSTRUCTIONS` instructions: AD of the inlined
    interval residual (``jtimes`` and ``gradient``). MX systems and larger SX ones: the chain
    rule written out over calls of the System's compiled Functions,
    :func:`_second_derivative_calls`. ``inline`` True/False forces one form (SX systems).
    """
    system = prob.system
    if is_mx(system) or inline is False:
        return _second_derivative_calls(prob, pairs)
    xb, vs, ws, vTs, tau0, h, Tsym, p, T = _kernel_inputs(ca.SX, prob, pairs)
    r = prob._res_sym(xb, tau0, h, T, p)
    xT = ca.vertcat(xb, Tsym)
    s = sum((ca.dot(w, ca.jtimes(r, xT, ca.vertcat(v, vT))) for v, vT, w in zip(vs, vTs, ws)),
            0)
    outs = [ca.densify(ca.jacobian(r, p)), ca.densify(ca.gradient(s, xb)),
            ca.densify(ca.gradient(s, p)), ca.densify(ca.gradient(s, Tsym))]
    fun = _kernel_function(pairs, xb, vs, ws, vTs, tau0, h, Tsym, p, outs)
    if inline is None and int(fun.n_instructions()) > INLINE_MAX_INSTRUCTIONS:
        return _second_derivative_calls(prob, pairs)
    return fun


def _second_derivative_calls(prob: PeriodicProblem, pairs: int = 1) -> ca.Function:
    """:func:`_second_derivative_function` as an MX graph over calls of the System's compiled
    Functions (no AD through the model: its C holds a few operations per point and calls the
    System's ``lin`` and ``d2`` point functions, compiled once per System,
    :meth:`casfsi.system.System.point_function`).

    Per collocation point c (x_c = Σ_k L_ck x_k, s_c = τ_0 + h z_c, t_c = T s_c, a_c = hT),
    with f, J = ∂f/∂x, f_p, f_t there (:func:`~.collocation_kernels.point_linearisation`) and
    for pair k v_c = Σ_j L_cj v_j, w_c the rows of w at c, ν = s_c vT (autonomous; 0 forced:
    T is not an unknown there), φ_c = w_cᵀ (J v_c + f_t ν) with its gradients
    (φ_t, φ_x, φ_p) from the System's ``d2`` point function, the scalar is

        s = Σ_c [w_cᵀ (Σ_j D_cj v_j) − a_c φ_c − vT h w_cᵀ f]      (vT term: autonomous)

    so that g_x at node j = Σ_c L_cj (−a_c φ_x − vT h Jᵀ w_c),
    g_p = Σ_c (−a_c φ_p − vT h f_pᵀ w_c) and ∂s/∂T = Σ_c (−h φ_c − a_c s_c φ_t − vT h s_c
    f_tᵀ w_c) (g_T for autonomous orbits; forced: T = k·2π/|Ω|, dT/dΩ = −T/Ω, added to
    g_p[Ω] and g_T = 0). r_p = −a_c f_p, forced plus (−h f − a_c s_c f_t) dT/dΩ in the Ω
    column.
    """
    system, basis = prob.system, prob.basis
    n, m = system.n_states, basis.ncol
    npar = system.n_params
    point = point_linearisation(system)
    d2 = system.point_function("d2")
    xb, vs, ws, vTs, tau0, h, Tsym, p, T = _kernel_inputs(ca.MX, prob, pairs)
    forced = prob.forced
    X = ca.reshape(xb, n, m + 1)
    Vs = [ca.reshape(v, n, m + 1) for v in vs]
    hT = h * T
    rp_rows, gx_cols, gp, dsdT = [], [], 0, 0
    for c in range(m):
        Lc = ca.DM(basis.L[c])
        xc = ca.mtimes(X, Lc)
        sc = tau0 + h * basis.z[c]
        tc = T * sc
        fc, Jc, Jpc, ftc = point(tc, xc, p)
        rpc = -hT * ca.densify(Jpc)
        if forced:    # T(Ω): the Ω column gains ∂r_c/∂T · dT/dΩ
            e_omega = np.zeros((1, npar))
            e_omega[0, prob.iomega] = 1.0
            rpc = rpc + ca.mtimes((-h * fc - hT * sc * ftc) * (-T / p[prob.iomega]),
                                  ca.DM(e_omega))
        rp_rows.append(rpc)
        gxc = 0
        for V, w, vT in zip(Vs, ws, vTs):
            wc = w[c * n:(c + 1) * n]
            vc = ca.mtimes(V, Lc)
            nu = 0 if forced else sc * vT
            phi_t, phi_x, phi_p = d2(tc, xc, p, vc, nu, wc)
            phi = ca.dot(wc, ca.mtimes(Jc, vc)) + (0 if forced else ca.dot(wc, ftc) * nu)
            gxc = gxc - hT * phi_x
            gp = gp - hT * phi_p
            dsdT = dsdT - h * phi - hT * sc * phi_t
            if not forced:
                gxc = gxc - vT * h * ca.mtimes(Jc.T, wc)
                gp = gp - vT * h * ca.mtimes(ca.densify(Jpc).T, wc)
                dsdT = dsdT - vT * h * sc * ca.dot(ftc, wc)
        gx_cols.append(ca.mtimes(gxc, Lc.T))          # n × (m+1): column j weighted by L_cj
    gx = ca.vec(sum(gx_cols[1:], gx_cols[0]))
    if forced:
        e_omega = np.zeros(npar)
        e_omega[prob.iomega] = 1.0
        gp = gp + (dsdT * (-T / p[prob.iomega])) * ca.DM(e_omega)
        gT = ca.MX(0)
    else:
        gT = dsdT
    outs = [ca.densify(ca.vertcat(*rp_rows)), ca.densify(gx), ca.densify(gp), ca.densify(gT)]
    return _kernel_function(pairs, xb, vs, ws, vTs, tau0, h, Tsym, p, outs)


# ---------------------------------------------------------------------------- the problem


def cached_evaluation(evaluate):
    """Decorator of a curve problem's ``_evaluate(z_u, β)``: z_u as a float array, and the
    problem's ``_cache`` dict returned without evaluating when it holds that (z_u, β)."""
    @functools.wraps(evaluate)
    def cached(self, z_u, beta):
        z_u = np.asarray(z_u, float)
        c = self._cache
        if c is not None and c["beta"] == beta and np.array_equal(c["z"], z_u):
            return c
        return evaluate(self, z_u, beta)
    return cached


class PeriodicCurveProblem(ContinuationProblem):
    """LP, PD or TR curve of a forced or autonomous periodic orbit in two parameters (α, β).

    Parameters
    ----------
    problem : PeriodicProblem of the one-parameter branch (its ``param`` is α)
    kind : PointKind.LP, PD or TR
    param2 : str, the second parameter β (the continuation parameter λ of the curve)
    u0 : array (problem.n,), orbit at the starting special point
    alpha0 : float, α there
    params : full parameter vector there (default ``problem.base_params`` with α = alpha0)
    theta0 : float, TR only: angle θ (rad) of the critical multipliers e^{±iθ} there

    Unknowns: (u, α) for LP/PD; λ = β (autonomous orbits: u ends with the period T, and the
    orbit's integral phase condition is refreshed at every accepted point). The bordered
    matrix A: LP the orbit's full Jacobian (autonomous: with the T column and the phase row,
    singular exactly at a cyclic fold); PD the collocation rows with anti-periodic boundary
    rows, without T column and phase row (the trivial multiplier is not −1). Arclength
    weights: the orbit's (L2 in τ, 1 for T), 1 for α and β. TR curves are the subclass
    :class:`~casfsi.continuation.curves_ns.NeimarkSackerCurveProblem` (unknowns (u, α,
    κ = cos θ)), which shares this set-up.
    """

    def __init__(self, problem: PeriodicProblem, kind, param2: str, u0, alpha0: float,
                 params=None, theta0: float | None = None):
        kind = PointKind(kind)
        if kind not in self.kinds:
            raise ValueError(f"no two-parameter curve of orbits from a {kind.value} point "
                             f"(valid: {[k.value for k in self.kinds]})")
        system = problem.system
        check_second_parameter(problem, param2)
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
        self.forced = self.orbit.forced
        if not self.forced:
            self.orbit.set_reference(np.asarray(u0, float)[:self.orbit.n])
        self.ia = system.param_index(self.alpha_name)
        self.ib = system.param_index(self.param)
        self.nX, self.nx = self.orbit.nX, self.orbit.nx
        self.n_orbit = self._reduce(np.zeros(self.orbit.n)).size   # α's position in z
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
            N, [False, False, False, True, True] + [False, True, False] * pairs,
            [False, False, True, True])
        m, nx = self.orbit.ncol, self.nx
        self._blk = (np.arange(N)[:, None] * m * nx + np.arange((m + 1) * nx)[None, :])
        # periodicity rows: +1 at x_0, −1 at x_N; PD flips the x_N entries
        per = np.arange(nx)
        self._antiperiodic = sp.csc_matrix((np.full(nx, 2.0), (per, self.nX - nx + per)),
                                           shape=(self.nX, self.nX))
        self._cache = None
        self.b = self.c = None
        z0 = np.append(self._reduce(np.asarray(u0, float)), float(alpha0))
        if self.ns:
            z0 = np.append(z0, float(theta0))
        self.set_bordering(z0, float(base[self.ib]))

    #: kinds of special points this problem continues (the subclasses set their own)
    kinds = CURVE_KINDS

    def _reduce(self, u_full) -> np.ndarray:
        """The orbit unknowns of the curve from a full orbit vector (here all of them; the
        symmetric BP curve of :mod:`.curves_symmetric` keeps the even states)."""
        return u_full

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
            return sp.csc_matrix(self._node_block(F_u) + self._antiperiodic)
        return sp.csc_matrix(F_u)

    def _node_block(self, F_u):
        """Periodicity and collocation rows, node columns (autonomous: without the T column
        and the phase row)."""
        return F_u if self.forced else sp.csc_matrix(F_u)[:self.nX, :self.nX]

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
            v, w = (a[:, 0] for a in null_vectors(A, 1, seed=7))
        else:
            _, v, w = self._bordered(A)
            v, w = v / np.linalg.norm(v), w / np.linalg.norm(w)
        self.c, self.b = v, w
        self._cache = None

    def _bordered(self, A):
        """g, v, w of [[A, b], [cᵀ, 0]] [v; g] = e and its transpose."""
        G, V, W = bordered_solve(A, self.b, self.c)
        return float(G[0, 0]), V[:, 0], W[:, 0]

    # ------------------------------------------------------------------ evaluation
    def _d2_eval(self, X, alpha, beta, pairs, T: float = 0.0):
        """Kernel over all intervals for real pairs [(v, w_coll), ...]:
        (∂r/∂p stacked (N, nr, n_params), Σ g_x assembled (orbit.n,; autonomous: with the
        T-entry), Σ g_p (n_params,)); ``T`` the period (autonomous orbits; unused if forced)."""
        N, m, nx, nX = self.orbit.ntst, self.orbit.ncol, self.nx, self.nX
        args = [X[self._blk].T, self.orbit.mesh[:-1], np.diff(self.orbit.mesh), T,
                self.full_params(alpha, beta)]
        for v, w in pairs:   # v[nX]: the T-entry (autonomous LP); w[nx:nX]: collocation rows
            vT = float(v[nX]) if v.size > nX else 0.0
            args += [v[:nX][self._blk].T, vT, w[nx:nX].reshape(N, m * nx).T]
        rp, gx, gp, gT = self._d2(*args)
        npar = self.system.n_params
        rp = np.asarray(rp).reshape(m * nx, N, npar).transpose(1, 0, 2)
        g_u = np.zeros(self.orbit.n)
        np.add.at(g_u, self._blk.ravel(), np.asarray(gx).T.ravel())
        if not self.forced:
            g_u[nX] = float(gT)
        return rp, g_u, np.asarray(gp).ravel()

    def _orbit_linearisation(self, z_u, beta):
        """(u, α, the orbit problem at β, F, F_u, F_α) of the orbit part of z_u."""
        u, alpha, _ = self.split(z_u)
        prob = self._orbit_at(beta)
        F = prob.residual(u, alpha)
        F_u, F_a = prob.jacobian(u, alpha)
        return u, alpha, prob, F, F_u, F_a

    @cached_evaluation
    def _evaluate(self, z_u, beta):
        u, alpha, prob, F, F_u, F_a = self._orbit_linearisation(z_u, beta)
        g, v, w = self._bordered(self._matrix(F_u))
        X = u[:self.nX]
        c = {"z": z_u.copy(), "beta": float(beta), "alpha": alpha, "F": F,
             "F_u": F_u, "F_a": np.asarray(F_a, float), "g": g, "v": v, "w": w}
        rp, gu, gp = self._d2_eval(X, alpha, beta, [(v, w)], prob.period(u, alpha))
        c.update(g_u=-gu, g_a=-float(gp[self.ia]), g_b=-float(gp[self.ib]))
        F_b = np.zeros(self.n_orbit)
        F_b[self.nx:self.nX] = rp[:, :, self.ib].ravel()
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
        """Re-border with the null vectors at the accepted point (the curve is unchanged);
        autonomous orbits: the phase condition's reference becomes this orbit first."""
        if not self.forced:
            self.orbit.set_reference(self.split(u)[0])
            self._cache = None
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
        rest = floquet.nontrivial(self._noncritical(mu, theta), not self.forced)
        n_unstable = int(np.sum(np.abs(rest) > 1.0))
        return dataclasses.replace(stab, n_unstable=n_unstable, stable=n_unstable == 0)

    def _noncritical(self, mu, theta):
        """Multipliers without the critical one(s) of the curve."""
        if self.kind in (PointKind.LP, PointKind.BP):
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
        aut = not self.forced     # the tests drop the trivial multiplier of autonomous orbits
        if self.kind is PointKind.LP:
            c = self._evaluate(u, lam)
            v, w = c["v"], c["w"]
            out[PointKind.CPC] = -float(c["g_u"] @ v) / (np.linalg.norm(w) *
                                                         np.linalg.norm(v) ** 2)
            out[PointKind.LPPD] = floquet.pd_test(rest, aut)
            out[PointKind.LPNS] = floquet.tr_test(rest, aut)
            # autonomous: +1 is double on the whole curve (trivial, fold): no R1 test (a
            # kind without a test value is never detected by the core)
            if self.forced:
                out[PointKind.R1] = cluster_test(mu, 1.0)   # a second multiplier +1
        else:
            out[PointKind.LPPD] = fold_test(rest, aut)
            out[PointKind.PDNS] = floquet.tr_test(rest, aut)
            out[PointKind.R2] = cluster_test(mu, -1.0)  # a second multiplier −1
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
            if not floquet.is_torus(mu, not self.forced, tol=1e-3):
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


def fold_test(rest, autonomous: bool) -> float:
    """A (non-critical) multiplier through +1: :func:`floquet.fold_test` for forced orbits;
    for autonomous ones the sum of the two multipliers nearest +1 minus 2 (the trivial one and
    the one crossing): they form a Jordan block at the crossing, where each member is only
    accurate to √eps and picking out "the trivial one" fails, but their sum is well
    conditioned (the crossing is then located to ~1e-10 instead of ~1e-7)."""
    if not autonomous:
        return floquet.fold_test(rest, False)
    return cluster_test(rest, 1.0)


def cluster_test(mu, target: float) -> float:
    """Re(μ_a + μ_b) − 2·target for the two multipliers nearest ``target`` (±1): zero when a
    second multiplier reaches it (1:1 on an LP curve, 1:2 on a PD curve). The sum of a nearly
    double pair is well conditioned where each member is not (errors ~ √eps)."""
    idx = np.argsort(np.abs(mu - target))[:2]
    return float(np.real(np.sum(mu[idx])) - 2 * target)

