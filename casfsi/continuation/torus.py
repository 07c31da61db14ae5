"""Quasi-periodic tori born at a Neimark–Sacker (TR) point of a periodic-orbit branch (forced
systems: the stroboscopic map; autonomous systems: a Poincaré return map, see below).

A forced system ẋ = f(t, x, p) with period T = 2π/Ω has the stroboscopic (period) map
P: x(0) ↦ x(kT) (k = ``period_multiple`` of the orbit branch, 1 usually). At a TR point of a
branch of T-periodic orbits, P has a fixed point x* with multipliers μ = e^{±2πiρ0}; the
bifurcating 2-torus of the flow is an invariant circle of P, followed here in the branch's
continuation parameter λ (Ω on a frequency response).

Method, and why
---------------
The circle is u(θ) = c0 + Σ_{k=1..K} (a_k cos kθ + b_k sin kθ), θ ∈ [0, 2π), collocated at the
N = 2K+1 points θ_j = 2πj/N, with the invariance equation

    P(u(θ_j)) = u(θ_j + 2πρ),   j = 0..N−1,

ρ the rotation number (turns per k forcing periods) as an unknown, closed by the phase
condition Σ_j ⟨u_ref'(θ_j), u(θ_j) − u_ref(θ_j)⟩ = 0 (u_ref the previous circle: fixes the
origin of θ). Unknowns: the n(2K+1) Fourier coefficients and ρ; λ is the continuation
parameter. This Fourier/stroboscopic-map formulation (rather than the torus PDE collocated in
two angles) because

* a forced system's flow between stroboscopic instants is computed exactly by CVODES, so the
  only discretization is the circle itself, and for an analytic circle the error decays
  exponentially with K: a dozen harmonics give 1e-8; the size of the last harmonics measures
  that error as the branch goes (the loss-of-smoothness stop);
* the unknowns are n(2K+1) + 1 (≈ 100 for a 4-state model) instead of n·N_θ·N_t for the
  two-angle PDE, and the Jacobian is dense but small; stiff structural modes are handled by
  the integrator (BDF), not by the torus mesh;
* ρ appears explicitly, so phase locking shows up as the failure of the conjugacy to a rigid
  rotation (no convergence with ρ near p/q), which is exactly what it is.

The map and its exact Jacobian come from the project's CVODES integrator
(:func:`casfsi.dynamics.integrate.integrator_for` with variational equations, the same one
:func:`casfsi.dynamics.lyapunov.monodromy` uses) applied to the system rescaled to unit time
and augmented by λ as a constant state (dx/dσ = T(λ) f(σT(λ), x, p(λ)), dλ/dσ = 0), so that
the variational equations give ∂P/∂x and ∂P/∂λ together, with no finite differences; the N
collocation points are mapped in one call (``integrator.map(N)``).

Continuation uses the project's one predictor–corrector
(:func:`casfsi.continuation.core.continue_branch`) through :class:`TorusProblem`, a
:class:`~casfsi.continuation.core.ContinuationProblem` whose ``adapt`` hook moves the phase
reference to the accepted circle (as autonomous orbits do) and ends the run with the status
``lost_smoothness`` when the Fourier tail grows; Newton corrector only (the map is a CVODES
call, not a symbolic graph for IPOPT).

Start: at the TR point the circle x* + ε(Re v cos θ − Im v sin θ) (v the Floquet
eigenvector of μ = e^{2πiρ0}) is corrected with λ free on the hyperplane that fixes its
first-harmonic amplitude along v (the branch tangent there), so neither the side of the
bifurcation nor the normal-form coefficient is needed: a supercritical torus appears on the
side where the orbit is unstable, with amplitude ∝ √|λ − λ_TR|.

Stability of a circle: the normal Lyapunov multipliers of the linearized map along the
circle, i.e. of the cocycle DP(u(θ)) over θ ↦ θ + 2πρ restricted to the quotient by the
invariant tangent direction u'(θ) (QR iteration along the rotation, DP interpolated
trigonometrically from the N collocation points). The circle is stable when all n − 1 normal
multipliers have modulus < 1. The exponents are weighted Birkhoff averages along the
rotation (``stability_iterations`` steps), which converge faster than any power of
1/iterations for a smooth circle; close to the TR point the radial multiplier is
1 − O(|λ − λ_TR|), so the stability of the very first circles (|λ − λ_TR| ≲ 1e-8) rests on
the last digits of that average.

Autonomous systems
------------------
An autonomous orbit has no stroboscopic instant; its 2-torus is cut by the Poincaré section
Σ = {⟨ν, x − x0⟩ = 0} through the TR orbit's point x0 = x(0), normal ν = f(x0)/|f(x0)|, and is
an invariant circle of the return map P(x) = φ_{τ(x)}(x) (:class:`ReturnMap`: the flow rescaled
to unit time with the return time τ and λ as constant states, so CVODES gives ∂φ/∂x,
∂φ/∂τ = f and ∂φ/∂λ exactly). :class:`AutonomousTorusProblem` keeps the circle in the n state
coordinates with one unknown return time τ_j per collocation point and the N section
equations ⟨ν, u(θ_j) − x0⟩ = 0 (a degree-K trigonometric polynomial vanishing at 2K+1 points:
the whole circle lies on Σ) — the circle in n − 1 section coordinates without a chart. The
rotation number is in turns per return (θ/2π of the NS multiplier pair at the start), the
normal multipliers (n − 2) are those of DP restricted to Σ, (I − f νᵀ/⟨ν, f⟩) DX in an
orthonormal basis of ν⊥. The section is fixed for the whole branch: it must stay transverse
to the flow along the torus (true near the TR point; a branch that wanders far may need a new
start).
"""
from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass, field
from fractions import Fraction
from pathlib import Path

import numpy as np
import scipy.sparse as sp

from .branch import PointKind, Stability, json_clean as _json_clean
from .core import ContinuationProblem, ContinuationSettings, Corrector
from .torus_maps import (ReturnMap, StroboscopicMap, circle, fixed_point,
                         fourier_basis, max_deviation, section_fixed_point, tail_ratio,
                         vector_field)

__all__ = ["Torus", "TorusBranch", "TorusProblem", "StroboscopicMap", "ReturnMap",
           "AutonomousTorusProblem", "continue_torus",
           "torus_summary", "fourier_basis", "TORUS_STATUSES"]

#: statuses of a TorusBranch (those of a Branch that apply, plus the two torus ends)
TORUS_STATUSES = ("done", "left_range", "max_steps", "min_step", "lost_smoothness",
                  "phase_locked", "no_convergence")



# ====================================================================== the problem
class _TorusEnd(ValueError):
    """Raised by TorusProblem.adapt to end the run with a torus status."""

    def __init__(self, status: str, message: str):
        super().__init__(message)
        self.status = status


class TorusProblem(ContinuationProblem):
    """Invariant circle of the stroboscopic map as a ContinuationProblem in λ.

    Unknowns u = [c0, a1, b1, ..., aK, bK, ρ] (coefficients of all n states per harmonic,
    ``coefficients(u)`` gives the (n, 2K+1) array); residual: the n(2K+1) invariance
    equations at θ_j (point by point), then the phase condition.
    """

    def __init__(self, strobe: StroboscopicMap, harmonics: int, *, smooth_tol: float = 1e-4,
                 stability_iterations: int = 2000, amplitude_label: str | None = None):
        if int(harmonics) < 1:
            raise ValueError(f"harmonics must be >= 1, got {harmonics}")
        self.map = strobe
        self.system = strobe.system
        self.param = strobe.param
        self.K = int(harmonics)
        self.N = 2 * self.K + 1
        self.nx = strobe.n
        self.n = self.nx * self.N + 1
        self.smooth_tol = float(smooth_tol)
        self.stability_iterations = int(stability_iterations)
        labels = list(self.system.labels)
        self.amplitude_label = amplitude_label or labels[0]
        self.iamp = self.system.state_index(self.amplitude_label)
        self.theta = 2 * np.pi * np.arange(self.N) / self.N
        self.B = fourier_basis(self.theta, self.K)          # (N coef, N points)
        self._Binv = np.linalg.inv(self.B.T)                # point values -> coefficients
        self._ref = None
        self._g = None
        self._cache = None

    # ------------------------------------------------------------------ layout
    def coefficients(self, u) -> np.ndarray:
        """Fourier coefficients (n, 2K+1) of u."""
        return np.asarray(u, float)[:-1].reshape(self.N, self.nx).T

    def pack(self, C, rho) -> np.ndarray:
        return np.append(np.asarray(C, float).T.ravel(), float(rho))

    def _circle_part(self, u) -> np.ndarray:
        """The coefficient entries of u (those the phase condition acts on)."""
        return np.asarray(u, float)[:self.nx * self.N]

    def set_reference(self, u):
        """Phase condition reference: the circle of u (its θ-derivative at the θ_j).

        The phase condition is the last residual entry, so a cached evaluation is brought up
        to date with the new reference (its map values, which do not depend on it, are
        kept): residual and Jacobian at the cached point are those of the new reference."""
        C = self.coefficients(u)
        self._ref = self._circle_part(u).copy()
        dU = C @ fourier_basis(self.theta, self.K, derivative=True)     # (n, N)
        # g·c = Σ_j ⟨u_ref'(θ_j), u(θ_j)⟩, as a functional of the coefficient vector
        g = np.einsum("aj,mj->ma", dU, self.B).ravel()
        self._g = g / max(np.linalg.norm(g), 1e-300)
        c = self._cache
        if c is not None:
            c["r"] = c["r"].copy()
            c["r"][-1] = self._g @ (self._circle_part(c["u"]) - self._ref)

    def params(self, lam) -> np.ndarray:
        p = self.map.params.copy()
        p[self.map.iparam] = float(lam)
        return p

    # ------------------------------------------------------------------ evaluation
    def _evaluate(self, u, lam):
        c = self._cache
        if c is not None and c["lam"] == lam and np.array_equal(c["u"], u):
            return c
        from ..dynamics.integrate import IntegrationError
        u = np.asarray(u, float)
        if self._g is None:
            self.set_reference(u)
        C, rho = self.coefficients(u), float(u[-1])
        X = C @ self.B
        try:
            Y, DX, Dl = self.map(X, lam)
        except IntegrationError as err:
            Y, DX, Dl = np.full_like(X, np.nan), None, None
            msg = str(err)
        else:
            msg = ""
        Bs = fourier_basis(self.theta + 2 * np.pi * rho, self.K)
        dBs = 2 * np.pi * fourier_basis(self.theta + 2 * np.pi * rho, self.K, derivative=True)
        r = np.append((Y - C @ Bs).T.ravel(), self._g @ (self._circle_part(u) - self._ref))
        c = {"u": u.copy(), "lam": float(lam), "r": r, "DX": DX, "Dl": Dl, "C": C,
             "rho": rho, "Bs": Bs, "dBs": dBs, "message": msg}
        self._cache = c
        return c

    def residual(self, u, lam) -> np.ndarray:
        return self._evaluate(u, lam)["r"].copy()

    def jacobian(self, u, lam):
        c = self._evaluate(u, lam)
        nx, N = self.nx, self.N
        if c["DX"] is None:
            raise np.linalg.LinAlgError(f"CVODES failed: {c['message']}")
        # row (j, a), column (m, b): ∂[P(u(θ_j))]_a/∂C[b, m] = DX_j[a, b] B[m, j]
        A = np.einsum("jab,mj->jamb", c["DX"], self.B).reshape(nx * N, nx * N)
        A -= np.kron(c["Bs"].T, np.eye(nx))
        col_rho = -(c["C"] @ c["dBs"]).T.ravel()
        Fu = np.zeros((self.n, self.n))
        Fu[:-1, :-1] = A
        Fu[:-1, -1] = col_rho
        Fu[-1, :-1] = self._g
        Flam = np.append(c["Dl"].T.ravel(), 0.0)
        return sp.csc_matrix(Fu), Flam

    def casadi_residual(self):
        raise NotImplementedError("TorusProblem: the map is a CVODES call; use the Newton "
                                  "corrector (corrector='newton')")

    def weights(self):
        """Arclength weights: the (θ-mean of the) squared circle, |c0|² + ½Σ(|a_k|² + |b_k|²),
        ρ and λ weighted 1."""
        w = np.full(self.N, 0.5)
        w[0] = 1.0
        return np.concatenate([np.repeat(w, self.nx), [1.0, 1.0]])

    # ------------------------------------------------------------------ per point
    def stability(self, u, lam, F_u=None) -> Stability:
        c = self._evaluate(u, lam)
        if c["DX"] is None:
            return Stability(np.full(self.nx - 1, np.nan), "multipliers", 0, False,
                             (f"CVODES failed: {c['message']}",))
        mu = normal_multipliers(c["C"], c["rho"], c["DX"], self.stability_iterations)
        n_un = int(np.sum(mu > 1.0))
        return Stability(mu.astype(complex), "multipliers", n_un, n_un == 0,
                         ("normal Lyapunov multipliers of the invariant circle (moduli), "
                          f"{self.stability_iterations} iterations",))

    def test_functions(self, u, lam, F_u=None, stab=None) -> dict:
        return {}

    def record(self, u, lam) -> dict:
        C = self.coefficients(u)
        th = np.linspace(0.0, 2 * np.pi, 8 * self.N, endpoint=False)
        U = circle(C, th)
        amp = max_deviation(C)
        rho = float(u[-1]) % 1.0
        return {"amplitude": {lab: float(a) for lab, a in zip(self.system.labels, amp)},
                "max": {lab: float(v) for lab, v in zip(self.system.labels, U.max(axis=0))},
                "min": {lab: float(v) for lab, v in zip(self.system.labels, U.min(axis=0))},
                "norm": float(np.sqrt(np.mean(np.sum((U - C[:, 0]) ** 2, axis=1)))),
                "rotation_number": min(rho, 1.0 - rho), "rho_unknown": float(u[-1]),
                "tail": tail_ratio(C), "harmonics": self.K}

    def adapt(self, u, lam):
        """Move the phase reference to the accepted circle; stop on a growing Fourier tail."""
        tail = tail_ratio(self.coefficients(u))
        if tail > self.smooth_tol:
            raise _TorusEnd("lost_smoothness",
                            f"Fourier tail |last harmonic|/|first| = {tail:.2e} > smooth_tol="
                            f"{self.smooth_tol:g} at {self.param}={lam:.10g}: the circle is "
                            f"losing smoothness (or resolution): raise harmonics (now "
                            f"{self.K}) or smooth_tol")
        self.set_reference(u)
        return None

    def describe(self) -> dict:
        return {"class": "TorusProblem", "param": self.param, "n": int(self.n),
                "harmonics": self.K, "period_multiple": self.map.k,
                "smooth_tol": self.smooth_tol, "amplitude_label": self.amplitude_label,
                "base_params": self.map.params.tolist()}


def normal_multipliers(C, rho: float, DX, iterations: int = 2000) -> np.ndarray:
    """Normal Lyapunov multipliers (moduli, descending, n − 1 of them) of the circle C.

    The cocycle DP(u(θ)) over θ ↦ θ + 2πρ (DP interpolated trigonometrically from its values
    DX (N, n, n) at θ_j = 2πj/N) on the quotient by the invariant tangent u'(θ): at every step
    the tangent of the image point is projected out and the remaining n − 1 directions
    re-orthonormalised (QR); the multipliers are exp of the weighted Birkhoff average of
    log |R_ii| over ``iterations`` steps after a warm-up of a quarter of them. The ordering of
    the QR columns is kept along the orbit, so the i-th average converges to the i-th normal
    exponent once the frame has aligned with the invariant splitting (fast when the normal
    multipliers are well separated; two of equal modulus, a complex pair, share their mean).
    """
    C = np.asarray(C, float)
    n, N = C.shape
    K = (N - 1) // 2
    if n < 2:
        return np.zeros(0)
    theta_j = 2 * np.pi * np.arange(N) / N
    Dc = np.linalg.solve(fourier_basis(theta_j, K).T, np.asarray(DX).reshape(N, n * n))
    warm = max(1, iterations // 4)
    M = warm + int(iterations)
    th = 2 * np.pi * rho * np.arange(M + 1)
    DP = (fourier_basis(th, K).T @ Dc).reshape(M + 1, n, n)
    tng = (C @ fourier_basis(th, K, derivative=True)).T
    tng /= np.linalg.norm(tng, axis=1, keepdims=True)
    W = np.linalg.qr(np.column_stack([tng[0], np.eye(n)]))[0][:, 1:n]
    logs = np.zeros((M, n - 1))
    for i in range(M):
        V = DP[i] @ W
        V -= np.outer(tng[i + 1], tng[i + 1] @ V)
        W, R = np.linalg.qr(V)
        logs[i] = np.log(np.abs(np.diag(R)))
    # weighted Birkhoff average (Das, Saiki, Sander & Yorke 2017): on a quasi-periodic orbit
    # with a smooth observable it converges faster than any power of 1/iterations
    s = (np.arange(iterations) + 0.5) / iterations
    w = np.exp(-1.0 / (s * (1.0 - s)))
    lyap = (w / w.sum()) @ logs[warm:]
    return np.sort(np.exp(lyap))[::-1]


class AutonomousTorusProblem(TorusProblem):
    """Invariant circle of the Poincaré return map of an autonomous flow, as a
    ContinuationProblem in λ.

    The circle u(θ) is kept in the n state coordinates (same Fourier layout as
    :class:`TorusProblem`) and constrained to the section Σ; each collocation point carries its
    own return time τ_j. Unknowns u = [c0, a1, b1, ..., aK, bK, τ_0..τ_{N−1}, ρ]; residual:
    the n·N invariance equations φ_{τ_j}(u(θ_j)) = u(θ_j + 2πρ), the N section equations
    ⟨ν, u(θ_j) − x0⟩ = 0 (a trigonometric polynomial of degree K vanishing at 2K+1 points: the
    whole circle, hence also every image, lies on Σ, which fixes the τ_j), then the phase
    condition. Equivalent to a circle in n − 1 section coordinates, without a chart.
    """

    def __init__(self, rmap: ReturnMap, harmonics: int, **kwargs):
        super().__init__(rmap, harmonics, **kwargs)
        self.nc = self.nx * self.N
        self.n = self.nc + self.N + 1

    def coefficients(self, u) -> np.ndarray:
        return np.asarray(u, float)[:self.nc].reshape(self.N, self.nx).T

    def return_times(self, u) -> np.ndarray:
        """τ_j (time units of the system) of the N collocation points."""
        return np.asarray(u, float)[self.nc:self.nc + self.N].copy()

    def pack(self, C, tau, rho) -> np.ndarray:
        tau = np.broadcast_to(np.asarray(tau, float), (self.N,))
        return np.concatenate([np.asarray(C, float).T.ravel(), tau, [float(rho)]])

    def _evaluate(self, u, lam):
        c = self._cache
        if c is not None and c["lam"] == lam and np.array_equal(c["u"], u):
            return c
        from ..dynamics.integrate import IntegrationError
        u = np.asarray(u, float)
        if self._g is None:
            self.set_reference(u)
        C, tau, rho = self.coefficients(u), self.return_times(u), float(u[-1])
        X = C @ self.B
        try:
            Y, DX, Dt, Dl = self.map(X, tau, lam)
        except IntegrationError as err:
            Y, DX, Dt, Dl = np.full_like(X, np.nan), None, None, None
            msg = str(err)
        else:
            msg = ""
        Bs = fourier_basis(self.theta + 2 * np.pi * rho, self.K)
        dBs = 2 * np.pi * fourier_basis(self.theta + 2 * np.pi * rho, self.K, derivative=True)
        r = np.concatenate([(Y - C @ Bs).T.ravel(), self.map.section_value(X),
                            [self._g @ (self._circle_part(u) - self._ref)]])
        c = {"u": u.copy(), "lam": float(lam), "r": r, "DX": DX, "Dt": Dt, "Dl": Dl, "C": C,
             "rho": rho, "Bs": Bs, "dBs": dBs, "message": msg, "tau": tau}
        self._cache = c
        return c

    def jacobian(self, u, lam):
        c = self._evaluate(u, lam)
        nx, N, nc = self.nx, self.N, self.nc
        if c["DX"] is None:
            raise np.linalg.LinAlgError(f"CVODES failed: {c['message']}")
        A = np.einsum("jab,mj->jamb", c["DX"], self.B).reshape(nc, nc)
        A -= np.kron(c["Bs"].T, np.eye(nx))
        Fu = np.zeros((self.n, self.n))
        Fu[:nc, :nc] = A
        for j in range(N):          # ∂φ/∂τ_j = f(Y_j), on the rows of point j
            Fu[j * nx:(j + 1) * nx, nc + j] = c["Dt"][:, j]
        Fu[:nc, -1] = -(c["C"] @ c["dBs"]).T.ravel()
        Fu[nc:nc + N, :nc] = np.kron(self.B.T, self.map.normal[None, :])
        Fu[-1, :nc] = self._g
        Flam = np.concatenate([c["Dl"].T.ravel(), np.zeros(N + 1)])
        return sp.csc_matrix(Fu), Flam

    def weights(self):
        """Arclength weights: the circle as in :class:`TorusProblem`, the mean return time,
        ρ and λ weighted 1."""
        w = np.full(self.N, 0.5)
        w[0] = 1.0
        return np.concatenate([np.repeat(w, self.nx), np.full(self.N, 1.0 / self.N),
                               [1.0, 1.0]])

    def stability(self, u, lam, F_u=None) -> Stability:
        """Normal multipliers of the circle under the return map (n − 2 of them: the section
        has n − 1 dimensions, one of them the circle's tangent)."""
        c = self._evaluate(u, lam)
        if c["DX"] is None:
            return Stability(np.full(max(self.nx - 2, 0), np.nan), "multipliers", 0, False,
                             (f"CVODES failed: {c['message']}",))
        E = self.map.basis
        Csec = E.T @ c["C"]          # the circle in section coordinates (origin shift is moot)
        DPs = self.map.section_jacobian(c["DX"], c["Dt"])
        mu = normal_multipliers(Csec, c["rho"], DPs, self.stability_iterations)
        n_un = int(np.sum(mu > 1.0))
        return Stability(mu.astype(complex), "multipliers", n_un, n_un == 0,
                         ("normal Lyapunov multipliers of the invariant circle of the return "
                          f"map (moduli), {self.stability_iterations} iterations",))

    def record(self, u, lam) -> dict:
        rec = super().record(u, lam)
        tau = self.return_times(u)
        rec["return_time"] = float(np.mean(tau))
        rec["return_time_range"] = [float(tau.min()), float(tau.max())]
        return rec

    def describe(self) -> dict:
        d = super().describe()
        d.update({"class": "AutonomousTorusProblem", "section_x0": self.map.x0.tolist(),
                  "section_normal": self.map.normal.tolist()})
        return d


# ====================================================================== results
@dataclass
class Torus:
    """One invariant circle of the stroboscopic map (one 2-torus of the flow).

    Attributes
    ----------
    Omega : float, forcing frequency Ω (rad per unit time of the system, period 2π/Ω)
    params : dict, full parameter vector
    coefficients : array (n, 2K+1), [c0, a1, b1, ..., aK, bK] per state (state units): the
        circle u(θ) of states at the stroboscopic instants t = 0 mod kT
    rotation_number : float in [0, 0.5], turns per k forcing periods (k = period_multiple)
    amplitude : float, max over θ of |u_i(θ) − c0_i| for i = the amplitude label (its units)
    stable : bool, all normal multipliers inside the unit circle
    normal_multipliers : array (n−1,), moduli (per k forcing periods)
    tail : float, |last harmonic| / |first harmonic|
    lam : float, value of the continuation parameter
    return_time : float, autonomous tori: mean return time to the Poincaré section (time
        units of the system; NaN for forced tori, whose Omega is NaN for autonomous ones)
    """
    Omega: float
    params: dict
    coefficients: np.ndarray
    rotation_number: float
    amplitude: float
    stable: bool
    normal_multipliers: np.ndarray = field(default_factory=lambda: np.zeros(0))
    tail: float = float("nan")
    lam: float = float("nan")
    return_time: float = float("nan")

    def points(self, n_points: int = 64) -> np.ndarray:
        """The circle at ``n_points`` equally spaced θ: states (n_points, n)."""
        return circle(self.coefficients,
                      np.linspace(0.0, 2 * np.pi, int(n_points), endpoint=False))

    def distance(self, x, refine: int = 16) -> np.ndarray:
        """Euclidean distance of states x (m, n) to the circle (sampling, then Newton in θ)."""
        x = np.atleast_2d(np.asarray(x, float))
        C = self.coefficients
        K = (C.shape[1] - 1) // 2
        th = np.linspace(0.0, 2 * np.pi, refine * (2 * K + 1), endpoint=False)
        U = circle(C, th)
        t = th[np.argmin(((x[:, None, :] - U[None]) ** 2).sum(-1), axis=1)]
        for _ in range(8):  # minimise |x − u(θ)|² in θ
            u = circle(C, t)
            d1 = (C @ fourier_basis(t, K, derivative=True)).T
            d2 = -(C[:, 1:] @ (fourier_basis(t, K)[1:] * np.repeat(np.arange(1, K + 1), 2)[:, None]
                               ** 2)).T
            r = u - x
            g, h = np.sum(r * d1, 1), np.sum(d1 * d1 + r * d2, 1)
            t = t - np.where(h > 0, g / np.where(h > 0, h, 1.0), 0.0)
        return np.linalg.norm(circle(C, t) - x, axis=1)


@dataclass
class TorusBranch:
    """A continued family of invariant circles.

    Attributes
    ----------
    tori : list of Torus, in continuation order
    status : one of ``TORUS_STATUSES``; message : the reason, naming an option that helps
    start : dict of the TR point: kind, param, lam, Omega, params, multiplier [re, im],
        rotation_number, x0 (state at t = 0)
    param : continuation parameter; labels : state labels; amplitude_label
    harmonics : K; period_multiple : k
    special_points : list of dicts (kind, index, params) located on the torus branch (folds)
    timing, warnings, settings (dict)
    branch : the underlying Branch of the run (not saved; None after load)
    """
    tori: list
    status: str
    message: str
    start: dict
    param: str = "Omega"
    labels: tuple = ()
    amplitude_label: str = ""
    harmonics: int = 0
    period_multiple: int = 1
    special_points: list = field(default_factory=list)
    timing: dict = field(default_factory=dict)
    warnings: list = field(default_factory=list)
    settings: dict = field(default_factory=dict)
    branch: object = field(default=None, repr=False, compare=False)

    def __len__(self):
        return len(self.tori)

    @property
    def rotation_number(self) -> np.ndarray:
        """Rotation numbers (turns per k forcing periods, in [0, 0.5])."""
        return np.array([t.rotation_number for t in self.tori])

    @property
    def Omega(self) -> np.ndarray:
        return np.array([t.Omega for t in self.tori])

    @property
    def lam(self) -> np.ndarray:
        return np.array([t.lam for t in self.tori])

    @property
    def amplitude(self) -> np.ndarray:
        return np.array([t.amplitude for t in self.tori])

    @property
    def stable(self) -> np.ndarray:
        return np.array([bool(t.stable) for t in self.tori])

    def summary(self) -> dict:
        """One entry of the benchmark JSON ``"tori"`` list (see :func:`torus_summary`)."""
        return torus_summary(self)

    def save(self, path) -> Path:
        """Write the branch as JSON (exact floats), atomically; returns the path."""
        from ..atomic import atomic_write_text
        path = Path(path)
        if path.suffix != ".json":
            path = path.with_name(path.name + ".json")
        d = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)
             if f.name not in ("tori", "branch")}
        d["tori"] = [{f.name: getattr(t, f.name) for f in dataclasses.fields(t)}
                     for t in self.tori]
        d["format"] = "casfsi.TorusBranch/1"
        return atomic_write_text(path, json.dumps(_finite_safe(d), indent=1))

    @classmethod
    def load(cls, path) -> "TorusBranch":
        """Read a branch written by :meth:`save`."""
        with open(path) as fh:
            d = json.load(fh)
        if d.pop("format", None) != "casfsi.TorusBranch/1":
            raise ValueError(f"{path}: not a saved TorusBranch")
        d = _finite_restore(d)
        tori = [Torus(**{**t, "coefficients": np.asarray(t["coefficients"], float),
                         "normal_multipliers": np.asarray(t["normal_multipliers"], float)})
                for t in d.pop("tori")]
        d["labels"] = tuple(d.get("labels", ()))
        return cls(tori=tori, **d)


def _finite_safe(obj):
    """JSON-ready copy: arrays and numpy scalars as Python values, non-finite floats as tagged
    strings (plain JSON has no inf/nan)."""
    if isinstance(obj, dict):
        return {k: _finite_safe(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_finite_safe(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _finite_safe(obj.tolist())
    if isinstance(obj, np.generic):
        obj = obj.item()
    if isinstance(obj, float) and not np.isfinite(obj):
        return {"__float__": repr(obj)}
    return obj


def _finite_restore(obj):
    if isinstance(obj, dict):
        if set(obj) == {"__float__"}:
            return float(obj["__float__"])
        return {k: _finite_restore(v) for k, v in obj.items()}
    if isinstance(obj, list):
        return [_finite_restore(v) for v in obj]
    return obj


def torus_summary(torus_branch: TorusBranch, n_points: int = 64) -> dict:
    """One entry of the benchmark ``"tori"`` list.

    ``{"start": {"Omega", ...}, "params": {"Omega": [...], <param>: [...]}, "rotation_number":
    [...] (turns per forcing period, [0, 0.5]), "amplitude": [...] (max_θ |u_i − c0_i| of
    ``amplitude_label``), "stable": [...], "status", "message", "circles": [{"Omega",
    "points": [[state...], ...]}]}``; circles: ``n_points`` states at t = 0 mod T on the
    first, middle and last circle; ``"return_time"``: mean return time to the Poincaré section
    per circle (time units of the system) for autonomous tori, null for forced ones (as is
    ``"Omega"`` for autonomous tori).
    """
    tb = torus_branch
    tori = tb.tori
    params = {"Omega": [t.Omega for t in tori]}
    if tb.param != "Omega":
        params[tb.param] = [t.lam for t in tori]
    picks = sorted({0, len(tori) // 2, len(tori) - 1}) if tori else []
    out = {"start": dict(tb.start), "params": params,
           "rotation_number": [t.rotation_number for t in tori],
           "amplitude": [t.amplitude for t in tori],
           "stable": [bool(t.stable) for t in tori],
           "status": tb.status, "message": tb.message,
           "circles": [{"Omega": tori[i].Omega, "index": i,
                        "points": tori[i].points(n_points).tolist()} for i in picks],
           "amplitude_label": tb.amplitude_label, "harmonics": tb.harmonics,
           "period_multiple": tb.period_multiple,
           "normal_multipliers": [list(t.normal_multipliers) for t in tori],
           "tail": [t.tail for t in tori],
           "return_time": [t.return_time for t in tori],
           "special_points": list(tb.special_points), "timing": dict(tb.timing),
           "warnings": list(tb.warnings)}
    return _json_clean(out)


# ====================================================================== entry point
def continue_torus(branch, special_point, settings: ContinuationSettings | None = None, *,
                   harmonics: int = 12, amplitude0: float | None = None,
                   smooth_tol: float = 1e-4, max_denominator: int = 8,
                   locking_tol: float = 1e-3, stability_iterations: int = 2000,
                   amplitude_label: str | None = None, integrator=None,
                   system=None, checkpoint=None) -> TorusBranch:
    """Continue the invariant circle (quasi-periodic torus) born at a TR point.

    Parameters
    ----------
    branch : Branch of periodic orbits (a PeriodicProblem run) holding ``special_point``:
        forced (invariant circle of the stroboscopic map) or autonomous (invariant circle of the
        Poincaré return map to the hyperplane through the orbit's x(0) normal to the flow;
        rotation number in turns per return, ``Torus.return_time``; Ω is NaN)
    special_point : its SpecialPoint of kind TR (a complex pair e^{±2πiρ0} on the unit circle)
    settings : ContinuationSettings of the torus run in the branch's parameter; default: the
        parent's λ bounds and max_steps 100, ds = ``amplitude0``, ds_max = 50·amplitude0,
        newton_tol 1e-8 (the map's CVODES accuracy, rtol 1e-11, bounds it). Arclength is
        measured in the RMS of the circle (state units) plus ρ and λ. Only the Newton
        corrector applies; events: folds (LP) of the torus branch.
    harmonics : K, the circle has 2K+1 Fourier coefficients per state (and 2K+1 mapped points)
    amplitude0 : first-harmonic amplitude of the first circle along the Floquet eigenvector,
        state units (default 1e-3 × max |x| of the orbit at the TR point)
    smooth_tol : stop with ``"lost_smoothness"`` when |last harmonic|/|first| exceeds it
        (measured: the circle's error is about that ratio times the amplitude)
    max_denominator, locking_tol : a Newton/step failure or a growing Fourier tail with ρ
        within ``locking_tol`` of p/q, q ≤ ``max_denominator``, ends with ``"phase_locked"``
        (the torus runs into the p:q resonance)
    stability_iterations : iterations of the normal-multiplier estimate per circle
    amplitude_label : state whose amplitude is recorded (default the first state)
    integrator : IntegratorSettings of the map (default BDF, rtol 1e-11, atol 1e-13)
    system : the System, when ``branch`` was loaded from disk (``branch.problem`` is None)
    checkpoint : :class:`casfsi.continuation.checkpoint.Checkpointing` or None: save the
        circles' run in chunks, resume it (the torus problem is rebuilt from the TR point)

    Returns
    -------
    TorusBranch with status ``done``, ``left_range``, ``max_steps``, ``min_step``,
    ``lost_smoothness``, ``phase_locked`` or ``no_convergence``.
    """
    kind = getattr(special_point, "kind", None)
    lam_tr = float(special_point.point.lam)
    where = f"{branch.param}={lam_tr:.10g} (special point index {special_point.index})"
    if kind is not PointKind.TR:
        name = getattr(kind, "value", kind)
        raise ValueError(f"continue_torus: the {name} point at {where} is a real-multiplier "
                         f"crossing, not a TR (Neimark-Sacker) point: no torus bifurcates there")
    problem = getattr(branch, "problem", None)
    system = system if system is not None else getattr(problem, "system", None)
    if system is None:
        raise ValueError("continue_torus: branch.problem is None (branch loaded from disk): "
                         "pass system=")
    if not system.is_forced:
        return _continue_autonomous_torus(
            branch, special_point, system, settings, harmonics=harmonics,
            amplitude0=amplitude0, smooth_tol=smooth_tol, max_denominator=max_denominator,
            locking_tol=locking_tol, stability_iterations=stability_iterations,
            amplitude_label=amplitude_label, integrator=integrator, checkpoint=checkpoint)
    pt = special_point.point
    params = system.params(pt.params)
    k = int((branch.problem_description or {}).get("period_multiple", 1))
    strobe = StroboscopicMap(system, branch.param, params, k, integrator)
    n = system.n_states
    x_star, M = fixed_point(strobe, np.asarray(pt.u, float)[:n], lam_tr)
    mu, v = _ns_pair(M, special_point, where, "stroboscopic map")
    rho0 = float(np.angle(mu)) / (2 * np.pi)
    amp_scale = max(np.max(np.abs(list(pt.record.get("amplitude", {}).values()) or [0.0])),
                    np.max(np.abs(x_star)), 1e-300)
    eps = float(amplitude0) if amplitude0 is not None else 1e-3 * amp_scale
    if not eps > 0:
        raise ValueError(f"amplitude0 must be > 0, got {amplitude0}")
    tp = TorusProblem(strobe, harmonics, smooth_tol=smooth_tol,
                      stability_iterations=stability_iterations, amplitude_label=amplitude_label)
    C0 = np.zeros((n, tp.N))
    C0[:, 0], C0[:, 1], C0[:, 2] = x_star, eps * v.real, -eps * v.imag
    u0 = tp.pack(C0, rho0)
    dC = np.zeros_like(C0)
    dC[:, 1], dC[:, 2] = v.real, -v.imag
    tangent = np.append(tp.pack(dC, 0.0), 0.0)
    tp.set_reference(u0)
    settings = _torus_settings(branch, settings, eps)
    from .checkpoint import run_checkpointed
    run = run_checkpointed(checkpoint, tp, u0, lam_tr, settings, tangent=tangent)
    start = {"kind": "TR", "param": branch.param, "lam": lam_tr,
             "Omega": float(params[system.param_index(system.forcing_parameter)]),
             "params": dict(pt.params), "multiplier": [float(mu.real), float(mu.imag)],
             "rotation_number": min(rho0 % 1.0, 1 - rho0 % 1.0), "x0": x_star.tolist(),
             "amplitude0": eps}
    return _torus_branch(tp, run, start, settings, max_denominator, locking_tol)


def _ns_pair(M, special_point, where: str, what: str):
    """The multiplier e^{2πiρ0} (Im > 0) of ``M`` closest to the TR point's recorded one (else
    the complex one closest to the unit circle) and its eigenvector, scaled to a real basis of
    the eigenplane along its principal axes with max-norm 1."""
    mu_all, vecs = np.linalg.eig(M)
    target = special_point.data.get("multiplier")
    cand = np.flatnonzero(mu_all.imag > 1e-6)
    if cand.size == 0:
        raise ValueError(f"continue_torus: the TR point at {where} has no complex multiplier "
                         f"pair on the {what} (multipliers {np.round(mu_all, 6)})")
    score = np.abs(mu_all[cand] - complex(target)) if target is not None else \
        np.abs(np.abs(mu_all[cand]) - 1.0)
    i = cand[np.argmin(score)]
    mu, v = mu_all[i], vecs[:, i]
    th = np.linspace(0, 2 * np.pi, 256, endpoint=False)
    ring = np.real(np.exp(1j * th)[:, None] * v[None, :])
    v = v * np.exp(1j * th[np.argmax(np.linalg.norm(ring, axis=1))])
    v = v / np.max(np.abs(np.real(np.exp(1j * th)[:, None] * v[None, :])))
    return mu, v


def _continue_autonomous_torus(branch, special_point, system, settings, *, harmonics,
                               amplitude0, smooth_tol, max_denominator, locking_tol,
                               stability_iterations, amplitude_label, integrator,
                               checkpoint=None):
    """continue_torus for autonomous orbits: the invariant circle of the Poincaré return map to
    the hyperplane through the TR orbit's point x(0), normal to the flow there."""
    pt = special_point.point
    lam_tr = float(pt.lam)
    where = f"{branch.param}={lam_tr:.10g} (special point index {special_point.index})"
    params = system.params(pt.params)
    n = system.n_states
    u_orbit = np.asarray(pt.u, float)
    x_orb, T_orb = u_orbit[:n].copy(), float(u_orbit[-1])
    if not T_orb > 0:
        raise ValueError(f"continue_torus: the orbit at {where} has no positive period "
                         f"(last unknown {T_orb!r}): not an autonomous periodic branch")
    fx = vector_field(system, x_orb, params)
    rmap = ReturnMap(system, branch.param, params, x_orb, fx, integrator)
    x_star, T_star, M = section_fixed_point(rmap, x_orb, T_orb, lam_tr)
    mu, w = _ns_pair(M, special_point, where, "Poincaré return map")
    v = rmap.basis @ w          # the eigenvector in state coordinates (in the section)
    v = v / np.max(np.abs(np.real(np.exp(1j * np.linspace(0, 2 * np.pi, 256))[:, None]
                                  * v[None, :])))
    rho0 = float(np.angle(mu)) / (2 * np.pi)
    amp_scale = max(np.max(np.abs(list(pt.record.get("amplitude", {}).values()) or [0.0])),
                    np.max(np.abs(x_star)), 1e-300)
    eps = float(amplitude0) if amplitude0 is not None else 1e-3 * amp_scale
    if not eps > 0:
        raise ValueError(f"amplitude0 must be > 0, got {amplitude0}")
    tp = AutonomousTorusProblem(rmap, harmonics, smooth_tol=smooth_tol,
                                stability_iterations=stability_iterations,
                                amplitude_label=amplitude_label)
    C0 = np.zeros((n, tp.N))
    C0[:, 0], C0[:, 1], C0[:, 2] = x_star, eps * v.real, -eps * v.imag
    u0 = tp.pack(C0, T_star, rho0)
    dC = np.zeros_like(C0)
    dC[:, 1], dC[:, 2] = v.real, -v.imag
    tangent = np.append(tp.pack(dC, 0.0, 0.0), 0.0)
    tp.set_reference(u0)
    settings = _torus_settings(branch, settings, eps)
    from .checkpoint import run_checkpointed
    run = run_checkpointed(checkpoint, tp, u0, lam_tr, settings, tangent=tangent)
    start = {"kind": "TR", "param": branch.param, "lam": lam_tr, "Omega": math.nan,
             "params": dict(pt.params), "multiplier": [float(mu.real), float(mu.imag)],
             "rotation_number": min(rho0 % 1.0, 1 - rho0 % 1.0), "x0": x_star.tolist(),
             "amplitude0": eps, "return_time": T_star,
             "section": {"x0": rmap.x0.tolist(), "normal": rmap.normal.tolist()}}
    return _torus_branch(tp, run, start, settings, max_denominator, locking_tol)


def _torus_settings(branch, settings, eps) -> ContinuationSettings:
    if settings is None:
        parent = getattr(branch, "settings", None)
        lo = getattr(parent, "lam_min", -math.inf)
        hi = getattr(parent, "lam_max", math.inf)
        settings = ContinuationSettings(ds=eps, ds_min=1e-4 * eps, ds_max=50 * eps,
                                        max_steps=100, newton_tol=1e-8, newton_max_iter=12,
                                        lam_min=lo, lam_max=hi, locate_tol=1e-8)
    if not isinstance(settings, ContinuationSettings):
        raise ValueError(f"settings must be a ContinuationSettings, got "
                         f"{type(settings).__name__}")
    return dataclasses.replace(settings, corrector=Corrector.NEWTON,
                               detect=frozenset({PointKind.LP}), stop_at=frozenset(),
                               checkpoint=None)


def _resonance(rho: float, max_denominator: int, tol: float):
    """The fraction p/q (q ≤ max_denominator) within ``tol`` of ρ, or None."""
    frac = Fraction(float(rho)).limit_denominator(int(max_denominator))
    return frac if abs(float(rho) - float(frac)) < tol else None


def _capital(text: str) -> str:
    return text[:1].upper() + text[1:]

def _ratio(frac) -> str:
    return f"{frac.numerator}:{frac.denominator}"


def _settings_dict(settings) -> dict:
    out = {}
    for f in dataclasses.fields(settings):
        v = getattr(settings, f.name)
        if isinstance(v, frozenset):
            v = sorted(getattr(k, "value", k) for k in v)
        out[f.name] = v
    return _json_clean(out)


def _torus_branch(tp: TorusProblem, run, start, settings, max_denominator, locking_tol):
    system = tp.system
    omega_name = system.forcing_parameter if system.is_forced else None
    tori = []
    for p in run.points:
        C = tp.coefficients(p.u)
        rec = p.record
        mu = np.real(p.stability.values) if p.stability is not None else np.zeros(0)
        omega = float(p.params[omega_name]) if omega_name else math.nan
        tori.append(Torus(Omega=omega, params=dict(p.params),
                          coefficients=C, rotation_number=float(rec["rotation_number"]),
                          amplitude=float(rec["amplitude"][tp.amplitude_label]),
                          stable=bool(p.stability.stable) if p.stability is not None else False,
                          normal_multipliers=mu, tail=float(rec["tail"]), lam=float(p.lam),
                          return_time=float(rec.get("return_time", math.nan))))
    status, message = run.status, run.message
    end = tori[-1] if tori else None
    locked = _resonance(end.rotation_number, max_denominator, locking_tol) if end else None
    autonomous = isinstance(tp, AutonomousTorusProblem)

    def _locked_orbits(q):
        if autonomous:
            return (f"continue the locked orbits as an autonomous PeriodicProblem (period ≈ "
                    f"{q} return times, {q * end.return_time:.6g})")
        return f"continue the locked orbits with PeriodicProblem(period_multiple={q})"

    if status == "adapt_failed" and "smooth_tol" in message:
        status = "lost_smoothness"
        message = message.split("_TorusEnd: ", 1)[-1]
        if len(tori) > 1:  # the last point is past the tolerance: not kept
            tori = tori[:-1]
            message += f"; last kept circle at {tp.param}={tori[-1].lam:.10g}"
        if locked is not None:
            status = "phase_locked"
            message = (f"rotation number {end.rotation_number:.6f} ≈ {locked} with a growing "
                       f"Fourier tail: the torus runs into the {_ratio(locked)} resonance "
                       f"(phase locking: the circle stops being conjugate to a rotation). "
                       f"{message}. {_capital(_locked_orbits(locked.denominator))}; "
                       f"lower locking_tol or max_denominator to report this as "
                       f"lost_smoothness")
    elif status in ("min_step", "no_convergence") and locked is not None:
        status = "phase_locked"
        message = (f"rotation number {end.rotation_number:.6f} ≈ {locked} at "
                   f"{tp.param}={end.lam:.10g} and the corrector fails: phase locking (the "
                   f"{_ratio(locked)} resonance tongue; the circle is no longer conjugate to a "
                   f"rotation); {_locked_orbits(locked.denominator)}, or lower "
                   f"locking_tol or max_denominator to report it as {run.status} "
                   f"[{run.message}]")
    elif status == "no_convergence" and not tori:
        message = (f"the first circle (amplitude0={start['amplitude0']:.3g} along the Floquet "
                   f"eigenvector) did not converge: lower amplitude0, or raise harmonics or "
                   f"newton_max_iter [{run.message}]")
    elif status not in TORUS_STATUSES:
        message = f"{status}: {message}"
        status = "no_convergence"
    special = [{"kind": s.kind.value, "index": int(s.index), "status": s.status,
                "params": dict(s.point.params)} for s in run.special
               if s.index < len(tori)]
    return TorusBranch(tori=tori, status=status, message=message, start=start,
                       param=tp.param, labels=tuple(system.labels),
                       amplitude_label=tp.amplitude_label, harmonics=tp.K,
                       period_multiple=tp.map.k, special_points=special,
                       timing=dict(run.timing), warnings=list(run.warnings),
                       settings=_settings_dict(settings), branch=run)
