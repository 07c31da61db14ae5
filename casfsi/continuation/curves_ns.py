"""Neimark–Sacker curves of forced and autonomous orbits in the real κ = cos θ formulation.

The critical multipliers e^{±iθ} of a Neimark–Sacker (TR) point are the roots of
μ² − 2κμ + 1 = 0, κ = cos θ. With the linearised collocation equations C on two copies v, w
of the orbit's mesh (w(0) = v(T): w continues v over a second period),

    w(0) − v(T) = 0,   C v = 0,   w(T) − 2κ w(0) + v(0) = 0,   C w = 0

has a solution exactly when (M² − 2κM + I) v(0) = 0, M the monodromy matrix: the matrix A(κ)
of this system has a 2-dimensional null space at a TR point (real and imaginary parts of the
eigenvector), so it is bordered by two columns and rows, [[A, B], [Cᵀ, 0]] [V; G] = [0; I₂],
and two entries of the 2×2 G (the best-conditioned pair in (α, κ) at the start) are the two
extra equations (Govaerts 2000, §4.4; the form MatCont uses for cycles). Unlike the angle θ,
κ passes smoothly through ±1 at the strong resonances R1, R2 (into the neutral-saddle curve
κ > 1 or κ < −1), so R1–R4 are plain sign changes of κ − 1, κ + 1, κ + 1/2, κ, located
exactly. Derivatives are exact: the collocation rows of both copies use the compiled kernel
of :mod:`casfsi.continuation.curves` with two pairs.
"""
from __future__ import annotations

import math

import numpy as np
import scipy.sparse as sp

from . import floquet
from .bordering import best_pair, bordered_solve, null_vectors, orthonormal_like
from .branch import PointKind
from .curves_periodic import PeriodicCurveProblem, cached_evaluation, fold_test

#: κ = cos θ at the strong resonances 1:1, 1:2, 1:3, 1:4
RESONANCES_KAPPA = {PointKind.R1: 1.0, PointKind.R2: -1.0, PointKind.R3: -0.5,
                    PointKind.R4: 0.0}


class NeimarkSackerCurveProblem(PeriodicCurveProblem):
    """TR curve of an orbit in (α, β): unknowns (u, α, κ = cos θ), λ = β (autonomous: u ends
    with T; A uses the collocation rows on the node columns only, the trivial multiplier 1
    solving μ² − 2κμ + 1 = 0 only at κ = 1, the R1 end)."""

    def __init__(self, problem, param2: str, u0, alpha0: float, params=None,
                 theta0: float | None = None):
        self._pair = None
        self._kappa0 = math.cos(float(theta0))
        super().__init__(problem, PointKind.TR, param2, u0, alpha0, params=params,
                         theta0=theta0)
        self.z0 = np.concatenate([np.asarray(u0, float), [float(alpha0), self._kappa0]])

    # unknowns (u, α, κ): split() of the base class returns κ in the θ slot
    def theta(self, kappa) -> float:
        return float(np.arccos(np.clip(kappa, -1.0, 1.0)))

    def _matrix(self, F_u, kappa):
        nX, nx = self.nX, self.nx
        Fu = sp.csr_matrix(self._node_block(F_u))
        C = Fu[nx:, :]
        eye = sp.identity(nx, format="csr")

        def at(cols0, block):   # an nx × nX block with ``block`` at columns cols0..cols0+nx
            return sp.hstack([sp.csr_matrix((nx, cols0)), block,
                              sp.csr_matrix((nx, nX - cols0 - nx))])
        r1 = sp.hstack([-at(nX - nx, eye), at(0, eye)])
        r3 = sp.hstack([at(0, eye), at(nX - nx, eye) - 2.0 * kappa * at(0, eye)])
        zc = sp.csr_matrix(C.shape)
        return sp.csc_matrix(sp.vstack([r1, sp.hstack([C, zc]), r3, sp.hstack([zc, C])]))

    def set_bordering(self, z_u, beta) -> None:
        u, alpha, kappa = self.split(z_u)   # at the start (b unset) the slot holds θ0
        F_u, _ = self._orbit_at(beta).jacobian(u, alpha)
        A = self._matrix(F_u, self._kappa0 if self.b is None else kappa)
        if self.b is None:
            V, W = null_vectors(A, 2, seed=5)
        else:
            _, V, W = bordered_solve(A, self.b, self.c)
            V, W = orthonormal_like(V, self.c), orthonormal_like(W, self.b)
        self.c, self.b = V, W
        self._cache = None

    @cached_evaluation
    def _evaluate(self, z_u, beta):
        u, alpha, prob, F, F_u, F_a = self._orbit_linearisation(z_u, beta)
        kappa = self.split(z_u)[2]
        G, V, W = bordered_solve(self._matrix(F_u, kappa), self.b, self.c)
        X = u[:self.nX]
        nX, nx = self.nX, self.nx
        grads, rp = {}, None
        for i in range(2):
            for j in range(2):
                pairs = [(V[:nX, j], W[:nX, i]), (V[nX:, j], W[nX:, i])]
                rp_, gu, gp = self._d2_eval(X, alpha, beta, pairs, prob.period(u, alpha))
                rp = rp_ if rp is None else rp
                g_k = 2.0 * float(W[nX:nX + nx, i] @ V[nX:nX + nx, j])
                grads[(i, j)] = (-gu, -float(gp[self.ia]), -float(gp[self.ib]), g_k)
        if self._pair is None:
            self._pair = best_pair(grads)
        F_b = np.zeros(self.n_orbit)
        F_b[nx:nX] = rp[:, :, self.ib].ravel()
        c = {"z": z_u.copy(), "beta": float(beta), "alpha": alpha, "theta": kappa, "F": F,
             "F_u": F_u, "F_a": np.asarray(F_a, float), "F_b": F_b, "G": G, "V": V, "W": W,
             "grads": grads}
        self._cache = c
        return c

    def residual(self, u, lam) -> np.ndarray:
        c = self._evaluate(u, lam)
        return np.concatenate([c["F"], [c["G"][k] for k in self._pair]])

    def jacobian(self, u, lam):
        c = self._evaluate(u, lam)
        keys = self._pair
        rows = np.vstack([c["grads"][k][0] for k in keys])
        ga = np.array([[c["grads"][k][1]] for k in keys])
        gk = np.array([[c["grads"][k][3]] for k in keys])
        J = sp.bmat([[c["F_u"], sp.csc_matrix(c["F_a"].reshape(-1, 1)),
                      sp.csc_matrix((self.n_orbit, 1))],
                     [sp.csr_matrix(rows), sp.csr_matrix(ga), sp.csr_matrix(gk)]], format="csc")
        return J, np.concatenate([c["F_b"], [c["grads"][k][2] for k in keys]])

    def _noncritical(self, mu, kappa):
        if kappa is None:
            return mu
        if abs(kappa) <= 1.0:
            return super()._noncritical(mu, self.theta(kappa))
        r = kappa + math.copysign(math.sqrt(kappa * kappa - 1.0), kappa)  # μ and 1/μ, real
        i = int(np.argmin(np.abs(mu - r)))
        j = int(np.argmin(np.abs(mu - 1.0 / r) + (np.arange(mu.size) == i) * 1e300))
        return np.delete(mu, [i, j])

    def test_functions(self, u, lam, F_u=None, stab=None) -> dict:
        if stab is None:
            stab = self.stability(u, lam)
        kappa = self.split(u)[2]
        rest = self._noncritical(np.asarray(stab.values, complex), kappa)
        aut = not self.forced
        out = {PointKind.LP: 1.0, PointKind.BP: 1.0,
               PointKind.LPNS: fold_test(rest, aut),
               PointKind.PDNS: floquet.pd_test(rest, aut)}
        for kind, k0 in RESONANCES_KAPPA.items():
            out[kind] = kappa - k0
        return out

    def record(self, u, lam) -> dict:
        orbit, alpha, kappa = self.split(u)
        rec = self._orbit_at(lam).record(orbit, alpha)
        rec["curve"] = {"kind": "TR", self.alpha_name: alpha, self.param: float(lam),
                        "kappa": kappa, "theta": self.theta(kappa) if abs(kappa) <= 1 else None}
        return rec

    def special_data(self, kind, point, F_u=None) -> dict:
        orbit, alpha, kappa = self.split(point.u)
        stab = point.stability if point.stability is not None else \
            self.stability(point.u, point.lam)
        mu = np.asarray(stab.values, complex)
        data = {"multipliers": mu, "kappa": kappa, "theta": self.theta(kappa),
                "params": {self.alpha_name: alpha, self.param: float(point.lam)}}
        if kind in (PointKind.R1, PointKind.R2):
            target = 1.0 if kind is PointKind.R1 else -1.0
            data["double_multiplier_error"] = float(np.sort(np.abs(mu - target))[1])
        return data

