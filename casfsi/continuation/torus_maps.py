"""The maps whose invariant circles are the tori of :mod:`casfsi.continuation.torus`.

The Fourier circle (:func:`fourier_basis`, :func:`circle`, its smoothness measures), the
stroboscopic map of a forced system (:class:`StroboscopicMap`: x(0) ↦ x(kT), T = 2π/Ω) and
the Poincaré return map of an autonomous one (:class:`ReturnMap`: the flow rescaled to unit
time with the return time τ and λ as constant states), both integrated by CVODES with exact
sensitivities, and the Newton solvers of their fixed points (the TR orbit's point on the map).
The mathematics is in the module docstring of :mod:`casfsi.continuation.torus`.
"""
from __future__ import annotations

import math
import warnings

import casadi as ca
import numpy as np

from .newton import dense_solver, joint_evaluation, newton_solve

__all__ = ["MAP_RTOL", "MAP_ATOL", "fourier_basis", "circle", "tail_ratio", "max_deviation",
           "StroboscopicMap", "ReturnMap", "augmented_system", "augmented_autonomous",
           "vector_field", "section_fixed_point", "fixed_point"]

#: default CVODES settings of the map: its accuracy bounds the attainable Newton tolerance
MAP_RTOL, MAP_ATOL = 1e-11, 1e-13


# ====================================================================== Fourier circle
def fourier_basis(theta, K: int, derivative: bool = False) -> np.ndarray:
    """Rows [1, cos θ, sin θ, ..., cos Kθ, sin Kθ] (or their θ-derivatives) at ``theta``:
    array (2K+1, len(theta))."""
    theta = np.atleast_1d(np.asarray(theta, float))
    k = np.arange(1, K + 1)[:, None]
    c, s = np.cos(k * theta), np.sin(k * theta)
    out = np.empty((2 * K + 1, theta.size))
    if derivative:
        out[0] = 0.0
        out[1::2], out[2::2] = -k * s, k * c
    else:
        out[0] = 1.0
        out[1::2], out[2::2] = c, s
    return out


def circle(C, theta) -> np.ndarray:
    """u(θ) of coefficients C (n, 2K+1) at ``theta``: array (len(theta), n)."""
    C = np.asarray(C, float)
    return (C @ fourier_basis(theta, (C.shape[1] - 1) // 2)).T


def tail_ratio(C) -> float:
    """|last harmonic| / |first harmonic| (Euclidean over states and cos/sin)."""
    first = np.linalg.norm(C[:, 1:3])
    last = np.linalg.norm(C[:, -2:])
    return float(last / first) if first > 0 else math.inf


def max_deviation(C, refine: int = 16, newton_steps: int = 6) -> np.ndarray:
    """max over θ of |u_i(θ) − c0_i| for every state i (n,): sampled at refine·(2K+1) points,
    then Newton on the derivative of the trigonometric polynomial (exact to rounding; the
    sampled maximum alone is short by up to the grid spacing squared)."""
    C = np.asarray(C, float)
    K = (C.shape[1] - 1) // 2
    H = C.copy()
    H[:, 0] = 0.0
    th = np.linspace(0.0, 2 * np.pi, refine * (2 * K + 1), endpoint=False)
    vals = H @ fourier_basis(th, K)                       # (n, M)
    t = th[np.argmax(np.abs(vals), axis=1)]
    k2 = np.repeat(np.arange(1, K + 1), 2) ** 2
    for _ in range(newton_steps):
        d1 = np.einsum("im,mi->i", H, fourier_basis(t, K, derivative=True))
        d2 = -np.einsum("im,mi->i", H[:, 1:], fourier_basis(t, K)[1:] * k2[:, None])
        ok = d2 != 0
        t = np.where(ok, t - d1 / np.where(ok, d2, 1.0), t)
    best = np.abs(np.einsum("im,mi->i", H, fourier_basis(t, K)))
    return np.maximum(best, np.max(np.abs(vals), axis=1))


# ====================================================================== the map
class StroboscopicMap:
    """P: x(0) ↦ x(kT), T = 2π/Ω, with ∂P/∂x and ∂P/∂λ, for many points at once.

    The system is rescaled to unit time σ = t/(kT) and augmented by λ as a constant state,
    then integrated by the project's CVODES :class:`~casfsi.dynamics.integrate.Integrator`
    with n + 1 variational directions (exact ∂P/∂(x, λ)).

    Parameters
    ----------
    system : forced casfsi.System
    param : str, the continuation parameter λ (any parameter; Ω changes T too)
    params : full parameter vector (λ's entry is replaced by the value passed to calls)
    period_multiple : int k (the map over k forcing periods)
    settings : IntegratorSettings (default BDF, rtol 1e-11, atol 1e-13)
    """

    def __init__(self, system, param: str, params, period_multiple: int = 1, settings=None):
        from ..dynamics.integrate import IntegratorSettings, integrator_for
        if not system.is_forced:
            raise ValueError(f"system {system.name!r} is autonomous: the stroboscopic map "
                             f"needs a forcing parameter")
        self.system = system
        self.param, self.iparam = param, system.param_index(param)
        self.params = np.asarray(params, float).copy()
        self.k = int(period_multiple)
        self.n = system.n_states
        self.settings = settings or IntegratorSettings(rtol=MAP_RTOL, atol=MAP_ATOL)
        self.augmented = augmented_system(system, self.iparam, self.k)
        self._integ = integrator_for(self.augmented, self.settings, n_var=self.n + 1)
        self._mapped: dict = {}

    def _function(self, npts: int):
        fn = self._mapped.get(npts)
        if fn is None:
            # one CVODES call per point, all points in one CasADi call
            fn = self._integ._function((1.0,)).map(npts)
            self._mapped[npts] = fn
        return fn

    def __call__(self, X, lam):
        """Map the columns of X (n, N) at λ = ``lam``.

        Returns
        -------
        Y : (n, N) images;  DX : (N, n, n) ∂P/∂x at each point;  Dlam : (n, N) ∂P/∂λ.
        Raises IntegrationError when CVODES fails.
        """
        X = np.asarray(X, float)
        n, npts = X.shape
        Z, Phi = _flow_with_variations(self._function, self.params,
                                       np.vstack([X, np.full((1, npts), float(lam))]))
        return Z[:n], Phi[:, :n, :n].copy(), Phi[:, :n, n].T.copy()


def augmented_system(system, iparam: int, k: int):
    """dx/dσ = T f(σT, x, p(λ)), dλ/dσ = 0 on σ ∈ [0, 1], T = k·2π/|Ω(λ)|: a System of n+1
    states whose unit-time flow is the k-period map with λ carried along."""
    from ..system import System
    sym = ca.MX.sym if isinstance(system.f_expr, ca.MX) else ca.SX.sym
    lam, sigma = sym("lam_state"), sym("sigma")
    p = system.p
    p_sub = ca.vertcat(*[lam if i == iparam else p[i] for i in range(p.numel())])
    om = p_sub[system.param_index(system.forcing_parameter)]
    T = k * 2 * np.pi / ca.fabs(om)
    f = ca.substitute([system.f_expr], [system.t, p], [sigma * T, p_sub])[0]
    x = ca.vertcat(system.x, lam)
    return System.from_expr(ca.vertcat(T * f, 0), x, p, sigma,
                            param_names=list(system.param_names), defaults=system.defaults,
                            labels=list(system.labels) + ["lambda"], forcing_parameter=None,
                            name=f"{system.name}_strobe{k}_{system.param_names[iparam]}",
                            compile=bool(getattr(system, "compiled", True)))


class ReturnMap:
    """Poincaré return map of an autonomous flow to the hyperplane Σ = {x : ⟨ν, x − x0⟩ = 0},
    with its return time τ as an argument: (x, τ, λ) ↦ φ_τ(x; p(λ)) and the exact ∂/∂x,
    ∂/∂τ (= f at the image), ∂/∂λ, for many points at once.

    The system is rescaled to unit time σ = t/τ and augmented by τ and λ as constant states
    (dx/dσ = τ f(x, p(λ)), dτ/dσ = dλ/dσ = 0), integrated by the project's CVODES
    :class:`~casfsi.dynamics.integrate.Integrator` with n + 2 variational directions. The
    section itself (``x0``, ``normal`` ν, unit) is held here; the return time is fixed by the
    caller's section equation (a torus point and its image both on Σ).

    Parameters
    ----------
    system : autonomous casfsi.System
    param : str, the continuation parameter λ
    params : full parameter vector (λ's entry is replaced by the value passed to calls)
    x0, normal : a point of Σ and its normal (state units; normalised here)
    settings : IntegratorSettings (default BDF, rtol 1e-11, atol 1e-13)
    """

    k = 1  # one return per iterate (the TorusBranch's period_multiple)

    def __init__(self, system, param: str, params, x0, normal, settings=None):
        from ..dynamics.integrate import IntegratorSettings, integrator_for
        if system.is_forced:
            raise ValueError(f"system {system.name!r} is forced: use StroboscopicMap")
        self.system = system
        self.param, self.iparam = param, system.param_index(param)
        self.params = np.asarray(params, float).copy()
        self.n = system.n_states
        self.x0 = np.asarray(x0, float).copy()
        nu = np.asarray(normal, float)
        if not np.linalg.norm(nu) > 0:
            raise ValueError("ReturnMap: the section normal is zero (an equilibrium, not an "
                             "orbit point)")
        self.normal = nu / np.linalg.norm(nu)
        # orthonormal basis (n, n−1) of the section's tangent space ν⊥
        self.basis = np.linalg.qr(np.column_stack([self.normal, np.eye(self.n)]))[0][:, 1:self.n]
        self.settings = settings or IntegratorSettings(rtol=MAP_RTOL, atol=MAP_ATOL)
        self.augmented = augmented_autonomous(system, self.iparam)
        self._integ = integrator_for(self.augmented, self.settings, n_var=self.n + 2)
        self._mapped: dict = {}

    _function = StroboscopicMap._function

    def __call__(self, X, tau, lam):
        """Flow the columns of X (n, N) for times ``tau`` (N,) at λ = ``lam``.

        Returns
        -------
        Y : (n, N) images;  DX : (N, n, n) ∂φ/∂x;  Dtau : (n, N) ∂φ/∂τ = f(Y);
        Dlam : (n, N) ∂φ/∂λ. Raises IntegrationError when CVODES fails.
        """
        X = np.asarray(X, float)
        n, npts = X.shape
        heads = np.vstack([X, np.broadcast_to(np.asarray(tau, float), (npts,))[None, :],
                           np.full((1, npts), float(lam))])
        Z, Phi = _flow_with_variations(self._function, self.params, heads)
        return Z[:n], Phi[:, :n, :n].copy(), Phi[:, :n, n].T.copy(), Phi[:, :n, n + 1].T.copy()

    def section_value(self, X) -> np.ndarray:
        """⟨ν, x − x0⟩ of the columns of X (state units)."""
        return self.normal @ (np.asarray(X, float) - self.x0[:, None])

    def section_jacobian(self, DX, Dtau) -> np.ndarray:
        """∂P/∂x of the return map restricted to Σ, in the section basis: (N, n−1, n−1).

        The image moves off Σ by ⟨ν, DX δx⟩, corrected along the flow f(Y) = Dtau (the
        return-time derivative): DP = (I − f νᵀ/⟨ν, f⟩) DX.
        """
        E, nu = self.basis, self.normal
        out = []
        for D, fy in zip(DX, np.asarray(Dtau).T):
            proj = np.eye(self.n) - np.outer(fy, nu) / (nu @ fy)
            out.append(E.T @ proj @ D @ E)
        return np.array(out)


def augmented_autonomous(system, iparam: int):
    """dx/dσ = τ f(x, p(λ)), dτ/dσ = dλ/dσ = 0: a System of n+2 states whose unit-time flow is
    the time-τ flow of ``system`` with τ and λ carried along."""
    from ..system import System
    sym = ca.MX.sym if isinstance(system.f_expr, ca.MX) else ca.SX.sym
    tau, lam, sigma = sym("tau_state"), sym("lam_state"), sym("sigma")
    p = system.p
    p_sub = ca.vertcat(*[lam if i == iparam else p[i] for i in range(p.numel())])
    f = ca.substitute([system.f_expr], [p], [p_sub])[0]
    x = ca.vertcat(system.x, tau, lam)
    return System.from_expr(ca.vertcat(tau * f, 0, 0), x, p, sigma,
                            param_names=list(system.param_names), defaults=system.defaults,
                            labels=list(system.labels) + ["tau", "lambda"],
                            forcing_parameter=None,
                            name=f"{system.name}_return_{system.param_names[iparam]}",
                            compile=bool(getattr(system, "compiled", True)))


def vector_field(system, x, params) -> np.ndarray:
    """f(x, p) of an autonomous system (state units per time unit)."""
    args, vals = [system.x, system.p], [x, params]
    fn = ca.Function("f_at", args, [system.f_expr])
    return np.asarray(fn(*vals), float).ravel()


def section_fixed_point(rmap: ReturnMap, x0, T0, lam, tol: float = 1e-11, max_iter: int = 12):
    """Newton on φ_τ(x) = x, ⟨ν, x − x0⟩ = 0 from the collocation orbit's (x(0), T):
    (x*, τ* = the period, ∂P/∂x of the return map at x* in the section basis).

    :func:`casfsi.continuation.newton.newton_solve` (relative step ≤ ``tol``), each step a
    least-squares solve of the bordered (n+1)² Jacobian; a RuntimeWarning when it does not
    converge in ``max_iter`` steps (the last iterate is used)."""
    n = len(x0)

    def evaluate(z):
        x, tau = z[:n], z[n]
        Y, DX, Dt, _ = rmap(x[:, None], [tau], lam)
        J = np.zeros((n + 1, n + 1))
        J[:n, :n], J[:n, n], J[n, :n] = DX[0] - np.eye(n), Dt[:, 0], rmap.normal
        return np.append(Y[:, 0] - x, rmap.section_value(x[:, None])[0]), J

    z = _map_newton(evaluate, _LeastSquares, np.append(np.asarray(x0, float), float(T0)), tol,
                    max_iter, "the Poincaré return map's fixed point")
    x, tau = z[:n], float(z[n])
    Y, DX, Dt, _ = rmap(x[:, None], [tau], lam)
    return x, tau, rmap.section_jacobian(DX, Dt)[0]


def fixed_point(strobe: StroboscopicMap, x0, lam, tol: float = 1e-11, max_iter: int = 12):
    """Newton on P(x) = x from the collocation orbit's x(0): (x*, ∂P/∂x at x*).

    :func:`casfsi.continuation.newton.newton_solve` (relative step ≤ ``tol``); a
    RuntimeWarning when it does not converge in ``max_iter`` steps (the last iterate is used)."""
    def evaluate(x):
        Y, DX, _ = strobe(x[:, None], lam)
        return Y[:, 0] - x, DX[0] - np.eye(x.size)

    x = _map_newton(evaluate, dense_solver, np.asarray(x0, float), tol, max_iter,
                    "the stroboscopic map's fixed point")
    Y, DX, _ = strobe(x[:, None], lam)
    return x, DX[0]


class _LeastSquares:
    """``solve(b)``: the least-squares solution of A x = b (``numpy.linalg.lstsq``)."""

    def __init__(self, A):
        self.A = A

    def solve(self, b):
        return np.linalg.lstsq(self.A, b, rcond=None)[0]


def _map_newton(evaluate, factor, z0, tol, max_iter, what):
    """The Newton iterate of ``evaluate(z) -> (F, J)`` (one map evaluation per iterate, F and
    J together) from z0, by the step test alone; a RuntimeWarning naming ``what`` when it
    does not converge."""
    residual, factorize = joint_evaluation(evaluate, factor)
    res = newton_solve(residual, factorize, z0, tol=tol, ftol=math.inf, max_iter=max_iter,
                       jacobian_name=f"Jacobian of {what}")
    if not res.converged:
        warnings.warn(f"{what}: {res.message}; the torus starts from the last iterate",
                      RuntimeWarning)
    return res.z


def _flow_with_variations(function_of, params, heads):
    """The mapped flow of N augmented points with their first variations.

    ``heads`` (m, N): each point's state and extra unknowns (time scale, λ), the first m
    entries of the integrated vector; the rest start at the m×m identity (column-major), so
    the images carry ∂z(end)/∂z(0). ``function_of(N)`` is the mapped CasADi integrator,
    called with parameters ``params`` followed by t0 = 0 and the time span h = 1.

    Returns (Z (m(m+1), N) the integrated vectors, Phi (N, m, m) with Phi[j] = ∂z(end)/∂z(0)
    at point j); an IntegrationError when CVODES fails.
    """
    from ..dynamics.integrate import IntegrationError
    m, npts = heads.shape
    Z0 = np.zeros((m * (m + 1), npts))
    Z0[:m] = heads
    Z0[m:] = np.eye(m).reshape(-1, 1, order="F")
    pp = np.concatenate([params, [0.0, 1.0]])
    try:
        Z = np.asarray(function_of(npts)(x0=Z0, p=pp)["xf"])
    except RuntimeError as err:
        raise IntegrationError(str(err).splitlines()[-1][:300]) from None
    return Z, Z[m:].T.reshape(npts, m, m, order="F")
