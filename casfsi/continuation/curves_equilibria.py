"""Two-parameter fold (LP), Hopf (HB) and symmetry-breaking pitchfork (BP) curves of
equilibria, with CP, BT and GH points.

Same scheme as :mod:`casfsi.continuation.curves` (orbits): the curve of a fold or Hopf point
found on a one-parameter branch in α is continued in (α, β) by the core's predictor–corrector
with λ = β and α an unknown, the bifurcation imposed by a minimally augmented system
(Govaerts, *Numerical methods for bifurcations of dynamical equilibria*, SIAM 2000, §4.3–4.4):

* LP: unknowns (x, α), equations f(x, α, β) = 0 and g = 0 from
  [[f_x, b], [cᵀ, 0]] [v; g] = [0; 1] (g = 0 ⟺ f_x singular);
* HB: unknowns (x, α, κ) with κ = ω² (rad²/s²), A = f_x² + κ I, which has a 2-dimensional
  null space at a Hopf point (eigenvalues ±iω of f_x); the 2×2 bordered system
  [[A, B], [Cᵀ, 0]] [V; G] = [0; I₂] gives G, and two of its entries (chosen at the start as
  the best conditioned pair in (α, κ)) are the two extra equations. κ passes smoothly through 0
  at a Bogdanov–Takens point into the neutral-saddle curve (κ < 0), so BT is a plain sign
  change of κ.

Derivatives are exact: g_z = −wᵀ A_z v with A_z = f_xz (LP) or f_xz f_x + f_x f_xz (HB), from
one compiled CasADi Function, the gradient in (x, p) of a₁ᵀ f_x b₁ + a₂ᵀ f_x b₂ (Jacobian-vector
products of f, AD of the System's right-hand side).

* BP under a declared Z2 symmetry x ↦ Sx (S = diag(±1), the user names the states that change
  sign; f(Sx) = S f(x) is checked): on the fixed subspace Fix(S) = {x_odd = 0} the Jacobian is
  block diagonal, so a symmetry-breaking pitchfork is a fold of the odd block f_x[odd, odd]
  alone. Unknowns (x_even, α), equations f_even(x_even, 0, α, β) = 0 (f_odd vanishes on
  Fix(S) identically) and g = 0 from the LP bordering of the odd block: a regular system where
  the full f_x is singular (Golubitsky, Stewart & Schaeffer, *Singularities and groups in
  bifurcation theory II*, ch. XIII; AUTO's "ISW = −1" restriction to the symmetric subspace).

Codimension-two tests: CP (cusp) ψᵀ f_xx[φ, φ] and BT ψᵀφ on LP curves (φ, ψ the right and
left null vectors, normalised); BT ψᵀφ on BP curves (a double zero eigenvalue of the odd block;
CP is identically zero there by the symmetry, and is not tested);
BT κ and GH (generalized Hopf) the first Lyapunov coefficient ℓ₁ on HB curves (Kuznetsov,
*Elements of applied bifurcation theory*, 3rd ed., eq. (3.20), with f_xx, f_xxx by AD).
"""
from __future__ import annotations

import dataclasses

import casadi as ca
import numpy as np
import scipy.linalg
import scipy.sparse as sp

from .bordering import (best_pair, bordered_solve, check_second_parameter, null_vectors,
                        orthonormal_like)
from .branch import Branch, PointKind, Stability
from .core import ContinuationProblem, ContinuationSettings
from .curves import run_curve
from .curves_symmetric import check_equivariant, odd_states
from .equilibria import EquilibriumProblem

__all__ = ["EquilibriumCurveProblem", "continue_curve", "odd_states"]

CODIM2 = {PointKind.LP: (PointKind.CP, PointKind.BT),
          PointKind.HB: (PointKind.BT, PointKind.GH),
          PointKind.BP: (PointKind.BT,)}


def _kernels(system, t: float):
    """(d2, d3): d2(x, p, a1, b1, a2, b2) -> (f_p, ∇_x s, ∇_p s), s = Σ aᵢᵀ f_x bᵢ;
    d3(x, p, u, v, w) -> (f_xx[u, v], f_xxx[u, v, w])."""
    S = ca.MX if isinstance(system.f_expr, ca.MX) else ca.SX
    n, npar = system.n_states, system.n_params
    x, p = S.sym("x", n), S.sym("p", npar)
    a1, b1, a2, b2, c = (S.sym(k, n) for k in ("a1", "b1", "a2", "b2", "c"))
    f = system.symbolic_functions["rhs"](t, x, p)
    s = ca.dot(a1, ca.jtimes(f, x, b1)) + ca.dot(a2, ca.jtimes(f, x, b2))
    d2 = ca.Function("eqcurve_d2", [x, p, a1, b1, a2, b2],
                     [ca.densify(ca.jacobian(f, p)), ca.densify(ca.gradient(s, x)),
                      ca.densify(ca.gradient(s, p))])
    Bab = ca.jtimes(ca.jtimes(f, x, a1), x, b1)
    Cabc = ca.jtimes(Bab, x, c)
    d3 = ca.Function("eqcurve_d3", [x, p, a1, b1, c], [ca.densify(Bab), ca.densify(Cabc)])
    return d2, d3


class EquilibriumCurveProblem(ContinuationProblem):
    """LP or HB curve of equilibria of ``system`` in (α, β).

    Parameters
    ----------
    problem : EquilibriumProblem of the one-parameter branch (its ``param`` is α)
    kind : PointKind.LP or PointKind.HB
    param2 : str, β (the curve's continuation parameter)
    x0, alpha0 : the starting special point; params : full parameter vector there
    omega0 : HB only, the Hopf angular frequency ω (rad/s) there
    symmetry : BP only, the states that change sign under the Z2 symmetry (labels or
        indices, see :func:`odd_states`); the unknowns are then (x_even, α)
    """

    def __init__(self, problem: EquilibriumProblem, kind, param2: str, x0, alpha0: float,
                 params=None, omega0: float | None = None, symmetry=None):
        kind = PointKind(kind)
        if kind not in CODIM2:
            raise ValueError(f"no two-parameter curve of equilibria from a {kind.value} point "
                             f"(LP, HB; BP with symmetry=)")
        system = problem.system
        check_second_parameter(problem, param2)
        if kind is PointKind.BP and symmetry is None:
            raise ValueError("a BP curve of equilibria needs symmetry=, the states that change "
                             "sign under the Z2 symmetry broken at the pitchfork")
        if kind is PointKind.HB and not omega0:
            raise ValueError("an HB curve needs omega0, the Hopf frequency (rad/s)")
        self.kind, self.system = kind, system
        self.alpha_name, self.param = problem.param, str(param2)
        base = np.array(problem.base_params if params is None else params, float)
        base[problem.iparam] = float(alpha0)
        self.eq = EquilibriumProblem(system, self.alpha_name, problem.t, p=base,
                                     dense_max=problem.dense_max, n_eigs=problem.n_eigs)
        self.ia, self.ib = system.param_index(self.alpha_name), system.param_index(self.param)
        n_states = system.n_states
        odd = odd_states(system, symmetry) if kind is PointKind.BP else np.ones(n_states, bool)
        #: states that are unknowns (the even ones under a symmetry) and the critical block
        self.free = np.flatnonzero(~odd) if kind is PointKind.BP else np.arange(n_states)
        self.crit = np.flatnonzero(odd)
        self.odd = odd if kind is PointKind.BP else None
        self.n_states = n_states
        self.nx = self.free.size             # state unknowns
        self.nc = self.crit.size             # size of the bordered (critical) block
        self.n_orbit = self.nx               # position of α in the unknowns (as for orbits)
        self.hopf = kind is PointKind.HB
        self.n = self.nx + (2 if self.hopf else 1)
        self._d2, self._d3 = _kernels(system, problem.t)
        self._cache = None
        self.B = self.C = None
        self.pair = None
        z0 = np.append(np.asarray(x0, float)[self.free], float(alpha0))
        if self.hopf:
            z0 = np.append(z0, float(omega0) ** 2)
        self.z0 = z0
        self.set_bordering(z0, float(base[self.ib]))

    # ------------------------------------------------------------------ helpers
    def split(self, z):
        z = np.asarray(z, float)
        return z[:self.nx], float(z[self.nx]), (float(z[self.nx + 1]) if self.hopf else None)

    def state(self, z) -> np.ndarray:
        """Full state vector (n_states,) of the unknowns z (odd states 0 on a BP curve)."""
        x = np.zeros(self.n_states)
        x[self.free] = np.asarray(z, float)[:self.nx]
        return x

    def _embed_crit(self, v) -> np.ndarray:
        out = np.zeros(self.n_states)
        out[self.crit] = v
        return out

    def _blocks(self, x, alpha, beta):
        """(F, J, A, F_a) at the full state x: residual and Jacobian on the free states, the
        critical block A of f_x, the α-column on the free states."""
        F = self._at(beta).residual(x, alpha)
        J, F_a = self.eq.jacobian(x, alpha)
        J = sp.csr_matrix(J)
        F_a = np.asarray(F_a, float).ravel()
        if self.odd is None:
            return F, sp.csc_matrix(J), sp.csc_matrix(J), F_a
        Jf = sp.csc_matrix(J[self.free][:, self.free])
        return F[self.free], Jf, sp.csc_matrix(J[self.crit][:, self.crit]), F_a[self.free]

    def full_params(self, alpha, beta):
        p = self.eq.base_params.copy()
        p[self.ia], p[self.ib] = float(alpha), float(beta)
        return p

    def params(self, lam) -> np.ndarray:
        alpha = self._cache["alpha"] if self._cache is not None else self.eq.base_params[self.ia]
        return self.full_params(alpha, lam)

    def _at(self, beta):
        self.eq.base_params[self.ib] = float(beta)
        return self.eq

    def _matrix(self, A, kappa):
        if not self.hopf:
            return sp.csc_matrix(A)
        A = sp.csc_matrix(A)
        return sp.csc_matrix(A @ A + kappa * sp.identity(self.nc, format="csc"))

    def set_bordering(self, z, beta) -> None:
        """Border with the (block) null vectors of A at z: inverse iteration at the start,
        the bordered solve afterwards."""
        x, alpha, kappa = self.split(z)
        _, _, Ac, _ = self._blocks(self.state(z), alpha, beta)
        A = self._matrix(Ac, kappa)
        k = 2 if self.hopf else 1
        if self.B is None:
            V, W = null_vectors(A, k, seed=11)
        else:
            _, V, W = bordered_solve(A, self.B, self.C)
            V, W = orthonormal_like(V, self.C), orthonormal_like(W, self.B)
        self.C, self.B = V, W
        self._cache = None

    # ------------------------------------------------------------------ evaluation
    def _evaluate(self, z, beta):
        z = np.asarray(z, float)
        c = self._cache
        if c is not None and c["beta"] == beta and np.array_equal(c["z"], z):
            return c
        _, alpha, kappa = self.split(z)
        x = self.state(z)
        p = self.full_params(alpha, beta)
        F, J, Ac, F_a = self._blocks(x, alpha, beta)
        G, V, W = bordered_solve(self._matrix(Ac, kappa), self.B, self.C)
        zero = np.zeros(self.n_states)
        e = self._embed_crit
        entries = [(0, 0)] if not self.hopf else [(i, j) for i in range(2) for j in range(2)]
        grads = {}
        f_p = None
        for (i, j) in entries:
            if self.hopf:   # W_iᵀ (A_z A + A A_z) V_j
                args = (e(W[:, i]), e(Ac @ V[:, j]), e(Ac.T @ W[:, i]), e(V[:, j]))
            else:
                args = (e(W[:, 0]), e(V[:, 0]), zero, zero)
            fp, gx, gp = self._d2(x, p, *args)
            f_p = np.asarray(fp) if f_p is None else f_p
            gp = np.asarray(gp).ravel()
            g_k = -float(W[:, i] @ V[:, j]) if self.hopf else None
            grads[(i, j)] = (-np.asarray(gx).ravel()[self.free], -gp[self.ia], -gp[self.ib],
                             g_k)
        if self.hopf and self.pair is None:
            self.pair = best_pair(grads)
        c = {"z": z.copy(), "beta": float(beta), "alpha": alpha, "kappa": kappa, "F": F,
             "J": J, "F_a": F_a, "F_b": f_p[self.free, self.ib].ravel(),
             "G": G, "V": V, "W": W, "grads": grads}
        self._cache = c
        return c

    def _keys(self):
        return [(0, 0)] if not self.hopf else list(self.pair)

    def residual(self, u, lam) -> np.ndarray:
        c = self._evaluate(u, lam)
        return np.concatenate([c["F"], [c["G"][k] for k in self._keys()]])

    def jacobian(self, u, lam):
        c = self._evaluate(u, lam)
        keys = self._keys()
        rows = np.vstack([c["grads"][k][0] for k in keys])
        corner = [[c["grads"][k][1]] + ([c["grads"][k][3]] if self.hopf else []) for k in keys]
        top = [c["J"], sp.csc_matrix(c["F_a"].reshape(-1, 1))]
        if self.hopf:
            top.append(sp.csc_matrix((self.nx, 1)))
        bottom = [sp.csr_matrix(rows)] + [sp.csr_matrix(np.array(corner)[:, i:i + 1])
                                          for i in range(len(corner[0]))]
        Jc = sp.bmat([top, bottom], format="csc")
        return Jc, np.concatenate([c["F_b"], [c["grads"][k][2] for k in keys]])

    def casadi_residual(self):
        raise ValueError("two-parameter curves use the Newton corrector: set "
                         "corrector='newton' in ContinuationSettings")

    def weights(self):
        w = self.eq.weights()
        w = np.ones(self.nx) if w is None else np.asarray(w, float)[self.free]
        return np.concatenate([w, np.ones(self.n - self.nx + 1)])

    def adapt(self, u, lam):
        """Re-border at the accepted point (the curve is unchanged)."""
        self.set_bordering(u, float(lam))
        return None

    # ------------------------------------------------------------------ stability, tests
    def stability(self, u, lam, F_u=None) -> Stability:
        """Eigenvalues of f_x; ``n_unstable`` without the critical ones (0 or ±iω)."""
        _, alpha, kappa = self.split(u)
        st = self._at(lam).stability(self.state(u), alpha)
        ev = np.asarray(st.values, complex)
        if self.hopf:
            om = np.sqrt(abs(kappa))
            i = int(np.argmin(np.abs(ev - 1j * om)))
            j = int(np.argmin(np.abs(ev + 1j * om) + (np.arange(ev.size) == i) * 1e300))
            rest = np.delete(ev, [i, j])
        else:
            rest = np.delete(ev, int(np.argmin(np.abs(ev))))
        n_unstable = int(np.sum(rest.real > 0))
        return dataclasses.replace(st, n_unstable=n_unstable, stable=n_unstable == 0)

    def test_functions(self, u, lam, F_u=None, stab=None) -> dict:
        out = {PointKind.LP: 1.0, PointKind.BP: 1.0, PointKind.HB: 1.0}
        c = self._evaluate(u, lam)
        if self.hopf:
            out[PointKind.BT] = c["kappa"]
            # ℓ₁ is undefined without a Hopf pair (κ ≤ 0, past a BT): no GH test there
            out[PointKind.GH] = self.lyapunov(u, lam) if c["kappa"] > 0 else float("nan")
            return out
        v, w = c["V"][:, 0], c["W"][:, 0]
        nv, nw = np.linalg.norm(v), np.linalg.norm(w)
        out[PointKind.CP] = -float(c["grads"][(0, 0)][0] @ v) / (nw * nv * nv)
        out[PointKind.BT] = float(w @ v) / (nw * nv)
        return out

    def lyapunov(self, u, lam) -> float:
        """First Lyapunov coefficient ℓ₁ at a Hopf point (Kuznetsov eq. (3.20)), 1/s units of
        the normal form ż = iωz + ℓ₁ z|z|² with ⟨p, q⟩ = 1."""
        x, alpha, kappa = self.split(u)
        om = np.sqrt(kappa)
        J = np.asarray(sp.csc_matrix(self._at(lam).jacobian(x, alpha)[0]).toarray())
        vals, vecs = scipy.linalg.eig(J)
        q = vecs[:, int(np.argmin(np.abs(vals - 1j * om)))]
        lv, lvec = scipy.linalg.eig(J.T)
        pv = lvec[:, int(np.argmin(np.abs(lv + 1j * om)))]     # Jᵀ p = −iω p
        q = q / np.linalg.norm(q)
        pv = pv / np.conj(np.vdot(pv, q))                      # ⟨p, q⟩ = p̄ᵀq = 1
        prm = self.full_params(alpha, lam)

        def B(a, b):   # complex bilinear f_xx[a, b] by real parts
            ar, ai, br, bi = a.real, a.imag, b.real, b.imag

            def f(s, t):
                return np.asarray(self._d3(x, prm, s, t, np.zeros(self.nx))[0]).ravel()
            return f(ar, br) - f(ai, bi) + 1j * (f(ar, bi) + f(ai, br))

        def C(a, b, cc):
            def f(s, t, r):
                return np.asarray(self._d3(x, prm, s, t, r)[1]).ravel()
            out = 0
            for sa, pa in ((a.real, 1), (a.imag, 1j)):
                for sb, pb in ((b.real, 1), (b.imag, 1j)):
                    for sc, pc in ((cc.real, 1), (cc.imag, 1j)):
                        out = out + pa * pb * pc * f(sa, sb, sc)
            return out
        qb = np.conj(q)
        a = np.linalg.solve(J, B(q, qb))
        bvec = np.linalg.solve(2j * om * np.eye(self.nx) - J, B(q, q))
        val = np.vdot(pv, C(q, q, qb)) - 2 * np.vdot(pv, B(q, a)) + np.vdot(pv, B(qb, bvec))
        return float(val.real / (2 * om))

    def record(self, u, lam) -> dict:
        _, alpha, kappa = self.split(u)
        rec = self._at(lam).record(self.state(u), alpha)
        rec["curve"] = {"kind": self.kind.value, self.alpha_name: alpha, self.param: float(lam)}
        if self.hopf:
            rec["curve"]["kappa"] = kappa
            rec["curve"]["omega"] = float(np.sqrt(kappa)) if kappa > 0 else 0.0
        return rec

    def special_data(self, kind, point, F_u=None) -> dict:
        x, alpha, kappa = self.split(point.u)
        data = {"params": {self.alpha_name: alpha, self.param: float(point.lam)}}
        if point.stability is not None:
            data["eigenvalues"] = np.asarray(point.stability.values)
        if self.hopf:
            data["kappa"] = kappa
        return data

    def describe(self) -> dict:
        d = self.eq.describe()
        d.update({"class": "EquilibriumCurveProblem", "curve": self.kind.value,
                  "param": self.param, "param1": self.alpha_name, "n": int(self.n)})
        if self.odd is not None:
            d["symmetry"] = [lab for lab, o in zip(self.system.labels, self.odd) if o]
        return d


def continue_curve(branch, special_point, param2: str, to: float | None = None,
                   settings: ContinuationSettings | None = None,
                   problem: EquilibriumProblem | None = None, symmetry=None,
                   checkpoint=None,
                   **_ignored) -> Branch:
    """Continue the LP, HB or (symmetry-breaking) BP curve of equilibria through
    ``special_point`` in (branch.param, param2); the rules of
    :func:`casfsi.continuation.curves.continue_curve` (``to``, settings, ``checkpoint``,
    both parameters in ``point.params``). Special points: CP, BT on LP curves; BT (κ = ω²
    through 0) and GH (ℓ₁ = 0) on HB curves; BT on BP curves (ψᵀφ = 0: a double zero eigenvalue of the odd
    block, the Z2-symmetric Bogdanov–Takens point).

    ``symmetry`` (BP points only, required there): the states that change sign under the Z2
    symmetry x ↦ Sx of the equations (labels or indices, e.g. ``["w2", "v2"]``). The BP point
    must lie on the fixed subspace (those states 0) with the odd block of f_x singular — a
    pitchfork that breaks the declared symmetry; the curve's points carry (x_even, α) in
    ``point.u`` (``branch._problem.state(point.u)`` is the full state, odd states 0).
    """
    sp_ = special_point
    where = f"{sp_.kind.value} point at {getattr(branch, 'param', 'λ')}={sp_.lam:.10g}"
    if sp_.kind not in CODIM2:
        raise ValueError(f"no two-parameter curve of equilibria from the {where} (LP, HB; BP "
                         f"with symmetry=)")
    prob = problem if problem is not None else getattr(branch, "problem", None)
    if not isinstance(prob, EquilibriumProblem):
        raise ValueError(f"the branch of the {where} has no live EquilibriumProblem: pass "
                         f"problem=")
    check_second_parameter(prob, param2, where)
    pt = sp_.point
    params = prob.system.params(pt.params) if pt.params else prob.params(pt.lam)
    if sp_.kind is PointKind.BP:
        if symmetry is None:
            raise ValueError(f"a curve from the {where} needs symmetry=, the states that change "
                             f"sign under the Z2 symmetry the pitchfork breaks")
        _check_symmetry_breaking(prob, pt, params, odd_states(prob.system, symmetry), where)
    elif symmetry is not None:
        raise ValueError(f"symmetry= applies to BP curves only, not to the {where}")
    omega = sp_.data.get("omega") if sp_.kind is PointKind.HB else None
    cp = EquilibriumCurveProblem(prob, sp_.kind, param2, pt.u, pt.lam, params=params,
                                 omega0=omega, symmetry=symmetry)
    return run_curve(cp, cp.z0, float(params[cp.ib]), branch, settings, to, CODIM2[cp.kind],
                     checkpoint=checkpoint)


def _check_symmetry_breaking(prob, pt, params, odd, where, tol: float = 1e-6) -> None:
    """ValueError (one line, naming the point) unless the equations are equivariant, the
    point lies on Fix(S) and the odd block of f_x is singular there (relative smallest
    singular value below ``tol``)."""
    x = np.asarray(pt.u, float)
    check_equivariant(prob.system, odd, x, params, prob.t)
    off = float(np.max(np.abs(x[odd])))
    if off > tol * (1.0 + float(np.max(np.abs(x)))):
        raise ValueError(f"the {where} is off the symmetric subspace of the declared symmetry "
                         f"(max |odd state| = {off:.3g}): not a symmetry-breaking pitchfork")
    J = sp.csr_matrix(prob.jacobian(x, float(pt.lam))[0]).toarray()
    sv = np.linalg.svd(J[np.ix_(odd, odd)], compute_uv=False)
    if sv[-1] > tol * max(1.0, sv[0]):
        raise ValueError(f"the {where} does not break the declared symmetry: the odd block of "
                         f"the Jacobian is regular there (smallest singular value {sv[-1]:.3g})")
