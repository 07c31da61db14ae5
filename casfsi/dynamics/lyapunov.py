"""Lyapunov spectrum by Benettin's method, and monodromy matrices, on any System.

The variational system x' = f, Φ' = f_x Φ (Φ: n × k tangent vectors) is built symbolically
with CasADi, compiled with its exact Jacobian and integrated by CVODES between
re-orthonormalisations (numpy QR, diagonal of R made positive). The exponents are the time
averages of log R_ii, in 1/s.

>>> from casfsi.dynamics.examples import lorenz
>>> res = lyapunov_spectrum(lorenz(), [1, 1, 20], settings=LyapunovSettings(
...     transient=10, duration=20, interval=0.5))
>>> res.exponents.shape
(3,)
"""
from __future__ import annotations

import json
import sys
import time
from dataclasses import asdict, dataclass, field, replace

import numpy as np

from .integrate import IntegrationError, IntegratorSettings, Method, integrator_for, param_vector
from .integrate import simulate
from ..continuation.newton import dense_solver, joint_evaluation, newton_solve
from ..jsonutil import to_jsonable

#: Default integrator of the variational equations: smooth, usually non-stiff, tight tolerances.
VARIATIONAL_DEFAULT = IntegratorSettings(method=Method.ADAMS, rtol=1e-9, atol=1e-11)


@dataclass(frozen=True)
class LyapunovSettings:
    """Settings of :func:`lyapunov_spectrum`.

    Parameters
    ----------
    n_exponents : int or None, number k of largest exponents (None: all n)
    transient : float, discarded before averaging: forcing periods (forced) or s
    duration : float, averaging length: forcing periods (forced) or s
    interval : float or None, time between re-orthonormalisations, s (default: the forcing
        period, or 0.5 s for autonomous systems)
    integrator : IntegratorSettings of the variational equations
    progress_every : int, print a progress line every this many intervals (0: every tenth
        of the run when ``progress=True``, else never)
    """
    n_exponents: int | None = None
    transient: float = 100.0
    duration: float = 1000.0
    interval: float | None = None
    integrator: IntegratorSettings = VARIATIONAL_DEFAULT
    progress_every: int = 0

    def __post_init__(self):
        if self.n_exponents is not None and self.n_exponents < 1:
            raise ValueError(f"n_exponents={self.n_exponents}: must be >= 1")
        if self.transient < 0:
            raise ValueError(f"transient={self.transient}: must be >= 0")
        if self.duration <= 0:
            raise ValueError(f"duration={self.duration}: must be > 0")
        if self.interval is not None and self.interval <= 0:
            raise ValueError(f"interval={self.interval}: must be > 0")
        if self.progress_every < 0:
            raise ValueError(f"progress_every={self.progress_every}: must be >= 0")


@dataclass
class LyapunovResult:
    """Lyapunov exponents with their convergence history.

    Attributes
    ----------
    exponents : np.ndarray (k,), descending, 1/s
    times : np.ndarray (m,), averaging time at each re-orthonormalisation, s
    history : np.ndarray (m, k), running estimates at ``times``
    final : np.ndarray (n,), final state (restart point)
    spread : np.ndarray (k,), max − min of the running estimates over the last 20 % of the
        run (a convergence indicator, 1/s)
    kaplan_yorke : float, Kaplan–Yorke dimension of the exponents (of the flow, with the
        time direction added for forced systems)
    params, settings, stats, timing, status, message, case, labels, forced
    """
    exponents: np.ndarray
    times: np.ndarray
    history: np.ndarray
    final: np.ndarray
    spread: np.ndarray
    kaplan_yorke: float
    params: dict
    settings: dict = field(default_factory=dict)
    stats: dict = field(default_factory=dict)
    timing: dict = field(default_factory=dict)
    status: str = "ok"
    message: str = ""
    case: str = ""
    labels: tuple = ()
    forced: bool = False

    def summary(self) -> dict:
        return {"case": self.case, "parameters": dict(self.params), "n_states": len(self.labels),
                "timing": dict(self.timing), "status": self.status, "message": self.message,
                "exponents": self.exponents.tolist(), "spread": self.spread.tolist(),
                "kaplan_yorke": self.kaplan_yorke, "sum": float(np.sum(self.exponents)),
                "averaging_time": float(self.times[-1]) if self.times.size else 0.0,
                "forced": self.forced, "settings": to_jsonable(self.settings, keep_nonfinite=True),
                "stats": dict(self.stats), "final_state": self.final.tolist()}

    def save(self, path):
        """Write the summary plus history as JSON (``path``)."""
        d = self.summary()
        d["times"], d["history"] = self.times.tolist(), self.history.tolist()
        with open(path, "w") as fh:
            json.dump(d, fh)


def kaplan_yorke(exponents, forced: bool = False) -> float:
    """Kaplan–Yorke dimension j + Σ_{i≤j} λ_i / |λ_{j+1}|; ``forced`` adds the zero exponent
    of the time direction (the flow on the extended phase space).

    >>> round(kaplan_yorke([0.906, 0.0, -14.572]), 4)
    2.0622
    """
    lam = np.sort(np.asarray(exponents, float))[::-1]
    if forced:
        lam = np.sort(np.append(lam, 0.0))[::-1]
    c = np.cumsum(lam)
    if c[0] < 0:
        return 0.0
    j = int(np.max(np.flatnonzero(c >= 0)))
    if j + 1 >= lam.size:
        return float(lam.size)
    return float(j + 1 + c[j] / abs(lam[j + 1]))


def lyapunov_spectrum(system, x0, p=None, settings: LyapunovSettings | None = None, *,
                      progress: bool = False, seed: int = 0) -> LyapunovResult:
    """k largest Lyapunov exponents of the attractor reached from ``x0`` (Benettin, QR).

    Parameters
    ----------
    system : casfsi.System
    x0 : array (n,), initial state at t = 0
    p : parameters (array, dict of overrides, None: defaults)
    settings : LyapunovSettings
    seed : seed of the random initial tangent vectors (orthonormalised)

    Returns
    -------
    LyapunovResult; on a CVODES failure ``status="failed"`` and the estimates so far.
    """
    settings = settings or LyapunovSettings()
    p = param_vector(system, p)
    n = system.n_states
    k = settings.n_exponents or n
    if k > n:
        raise ValueError(f"n_exponents={k} > n_states={n}")
    wall0, cpu0 = time.perf_counter(), time.process_time()
    forced = system.is_forced
    T = system.period(p) if forced else 1.0
    tau = settings.interval or (T if forced else 0.5)
    t_trans = settings.transient * T
    t_avg = settings.duration * T
    m = max(1, int(round(t_avg / tau)))
    ist = settings.integrator
    x = np.asarray(x0, float).reshape(-1)
    stats = {}
    if t_trans > 0:
        tr = simulate(system, x, p, duration=t_trans, dt=min(tau, t_trans), settings=ist) \
            if not forced else simulate(system, x, p, periods=settings.transient,
                                        samples_per_period=1, settings=ist)
        if not tr.ok:
            return _failed(system, p, settings, "transient: " + tr.message, x, forced, k)
        x, stats = tr.final, dict(tr.stats)
    integ = integrator_for(system, ist, n_var=k)
    every = settings.progress_every or (max(1, m // 10) if progress else 0)
    rng = np.random.default_rng(seed)
    Q = np.linalg.qr(rng.standard_normal((n, k)))[0]
    sums = np.zeros(k)
    hist = np.zeros((m, k))
    times = np.zeros(m)
    t = t_trans
    status, message = "ok", ""
    done = 0
    for i in range(m):
        y0 = np.concatenate([x, Q.reshape(-1, order="F")])
        try:
            y, st = integ.advance(y0, p, t, tau)
        except IntegrationError as err:
            status, message = "failed", f"t = {t:.6g}: {err}"
            break
        for key, v in st.items():
            stats[key] = stats.get(key, 0) + v
        y = y[0]
        x = y[:n]
        Q, R = np.linalg.qr(y[n:].reshape(n, k, order="F"))
        d = np.diag(R)
        sgn = np.where(d < 0, -1.0, 1.0)
        Q = Q * sgn
        sums += np.log(np.abs(d))
        t += tau
        done = i + 1
        times[i] = done * tau
        hist[i] = sums / times[i]
        if every and done % every == 0:
            print(f"  lyapunov: t = {times[i]:.6g}/{m * tau:.6g}, "
                  f"exponents {np.array2string(hist[i], precision=4)}", file=sys.stderr,
                  flush=True)
    hist, times = hist[:done], times[:done]
    lam = hist[-1] if done else np.full(k, np.nan)
    tail = hist[int(0.8 * done):] if done else hist
    spread = (tail.max(axis=0) - tail.min(axis=0)) if tail.size else np.full(k, np.nan)
    return LyapunovResult(
        exponents=lam, times=times, history=hist, final=x, spread=spread,
        kaplan_yorke=kaplan_yorke(lam, forced) if done and k == n else float("nan"),
        params=dict(zip(system.param_names, map(float, p))),
        settings={**to_jsonable(asdict(replace(settings, integrator=None)), keep_nonfinite=True),
                  "integrator": ist.as_dict(), "interval_s": tau},
        stats=stats, timing={"build_s": float(system.build_s + integ.build_s),
                             "wall_s": time.perf_counter() - wall0,
                             "cpu_s": time.process_time() - cpu0,
                             "steps": int(stats.get("steps", 0)),
                             "cpu_per_step_s": (time.process_time() - cpu0)
                             / max(1, int(stats.get("steps", 0)))},
        status=status, message=message, case=system.meta.get("case", system.name),
        labels=system.labels, forced=forced)


def _failed(system, p, settings, message, x, forced, k):
    return LyapunovResult(exponents=np.full(k, np.nan), times=np.zeros(0),
                          history=np.zeros((0, k)), final=np.asarray(x), spread=np.full(k, np.nan),
                          kaplan_yorke=float("nan"),
                          params=dict(zip(system.param_names, map(float, p))),
                          status="failed", message=message,
                          case=system.meta.get("case", system.name), labels=system.labels,
                          forced=forced)


def monodromy(system, x0, p=None, t0: float = 0.0, T: float | None = None,
              settings: IntegratorSettings | None = None):
    """State after one period and the monodromy matrix ∂x(t0+T)/∂x0 (variational equations).

    Parameters
    ----------
    T : float or None, period, s (default: the forcing period 2π/Ω)

    Returns
    -------
    xT : np.ndarray (n,), M : np.ndarray (n, n)
    """
    p = param_vector(system, p)
    T = system.period(p) if T is None else float(T)
    n = system.n_states
    integ = integrator_for(system, settings or IntegratorSettings(rtol=1e-10, atol=1e-12),
                           n_var=n)
    y0 = np.concatenate([np.asarray(x0, float).reshape(-1), np.eye(n).reshape(-1, order="F")])
    y = integ.advance(y0, p, t0, T)[0][0]
    return y[:n], y[n:].reshape(n, n, order="F")


@dataclass
class ShootingResult:
    """A periodic orbit (period ``periods`` × T) found by single shooting, with its Floquet
    multipliers; ``converged=False`` and ``message`` when Newton or CVODES failed."""
    x0: np.ndarray
    multipliers: np.ndarray
    converged: bool
    iterations: int
    residual: float
    message: str = ""


def periodic_orbit_shooting(system, x0, p=None, *, periods: int = 1, tol: float = 1e-8,
                            max_iter: int = 20,
                            settings: IntegratorSettings | None = None) -> ShootingResult:
    """Forced periodic orbit of period k·T by Newton on x(kT; x0) − x0 = 0 (single shooting).

    The Newton matrix M − I and the Floquet multipliers (eigenvalues of the monodromy M over
    k·T) come from the variational equations; an independent check of collocation and
    continuation. Newton is the package's :func:`~casfsi.continuation.newton.newton_solve`
    (residual test on the relative defect, at most ``max_iter`` defects); on failure the
    result keeps the last iterate whose defect was computed, with that defect and multipliers.

    Parameters
    ----------
    x0 : array (n,), initial guess of the state at t = 0
    periods : int, k (k = 2 for a period-doubled orbit, ...)
    tol : float, convergence on |x(kT) − x0|_∞ relative to max(1, |x0|_∞); keep it above
        the integration accuracy (default integrator: rtol 1e-10, so 1e-8)
    """
    if periods < 1:
        raise ValueError(f"periods={periods}: must be >= 1")
    p = param_vector(system, p)
    T = periods * system.period(p)
    n = system.n_states
    last = {"x": np.asarray(x0, float).reshape(-1).copy(), "res": np.inf, "evaluations": 0,
            "mu": np.full(n, np.nan, dtype=complex)}

    def evaluate(x):         # x(kT; x) − x and M − I from one variational integration
        last["evaluations"] += 1
        xT, M = monodromy(system, x, p, T=T, settings=settings)
        r = xT - x
        last.update(x=x, mu=np.linalg.eigvals(M), res=_relative_defect(r, x))
        return r, M - np.eye(n)

    residual, factorize = joint_evaluation(evaluate, dense_solver)
    try:                     # max_iter defects (the last one tested, not stepped from)
        sol = newton_solve(residual, factorize, last["x"], tol=tol, max_iter=max_iter - 1,
                           residual_norm=_relative_defect,
                           jacobian_name="M - I (multiplier 1)")
    except IntegrationError as err:
        return ShootingResult(last["x"], last["mu"], False, last["evaluations"], last["res"],
                              f"CVODES: {err}")
    message = sol.message
    if message.startswith("Newton did not converge"):   # it counts updates, we count defects
        message = f"no convergence in {max_iter} iterations"
    return ShootingResult(sol.z, last["mu"], sol.converged, last["evaluations"], last["res"],
                          message)


def _relative_defect(r, x) -> float:
    """|r|_∞ / max(1, |x|_∞): the shooting defect relative to the state."""
    return float(np.max(np.abs(r)) / max(1.0, np.max(np.abs(x))))
