"""Classification of a steady response from its Poincaré points and Lyapunov exponents.

The two pieces of evidence are used together and both are stored: the period detected on the
section points (:func:`casfsi.dynamics.poincare.detect_period`, k ≤ 16) and the signs of the
exponents (positive / zero / negative within a tolerance that includes their convergence
spread). For an autonomous flow the exponent of the flow direction (the one closest to zero)
is set aside first.

>>> c = classify(np.array([[1.0, 0.0]] * 20), [-0.02, -0.03])
>>> c.kind.value, c.period
('periodic', 1)
"""
from __future__ import annotations

import enum
from dataclasses import dataclass, field

import numpy as np

from .poincare import K_MAX, detect_period, period_distance


class Response(enum.Enum):
    """Kind of steady response."""
    EQUILIBRIUM = "equilibrium"
    PERIODIC = "periodic"
    QUASI_PERIODIC = "quasi-periodic"
    CHAOTIC = "chaotic"
    HYPERCHAOTIC = "hyperchaotic"
    UNKNOWN = "unknown"


@dataclass(frozen=True)
class ClassifySettings:
    """Thresholds of :func:`classify`.

    Parameters
    ----------
    period_tol : float, relative tolerance of the period detection on the section points
    k_max : int, largest period looked for
    lyap_tol : float, exponents with |λ| ≤ max(lyap_tol, 2 · spread) count as zero, 1/s
    """
    period_tol: float = 1e-5
    k_max: int = K_MAX
    lyap_tol: float = 5e-3

    def __post_init__(self):
        if self.period_tol <= 0:
            raise ValueError(f"period_tol={self.period_tol}: must be > 0")
        if self.k_max < 1:
            raise ValueError(f"k_max={self.k_max}: must be >= 1")
        if self.lyap_tol <= 0:
            raise ValueError(f"lyap_tol={self.lyap_tol}: must be > 0")


@dataclass
class Classification:
    """Kind of response, its period (periodic responses) and the evidence behind it."""
    kind: Response
    period: int | None
    evidence: dict = field(default_factory=dict)

    @property
    def label(self) -> str:
        """Readable label, e.g. ``"period-3"``, ``"chaotic"``."""
        if self.kind is Response.PERIODIC and self.period:
            return f"period-{self.period}"
        return self.kind.value

    def summary(self) -> dict:
        return {"kind": self.kind.value, "label": self.label, "period": self.period,
                "evidence": self.evidence}


def correlation_dimension(points, n_max: int = 2000, q_lo: float = 0.01, q_hi: float = 0.1,
                          n_r: int = 12) -> float:
    """Grassberger–Procaccia correlation dimension of a set of section points.

    Slope of log C(r) against log r, C(r) the fraction of point pairs closer than r, fitted
    over r between the ``q_lo`` and ``q_hi`` quantiles of the pair distances (coordinates
    scaled by their ranges). About 1 for an invariant curve (quasi-periodic section), a
    fractal value between 1 and 2 for a strange attractor of a 2-D map; needs some hundred
    points or more.

    >>> th = 2 * np.pi * np.sqrt(2) * np.arange(1000)
    >>> round(correlation_dimension(np.column_stack([np.cos(th), np.sin(th)])), 1)
    1.0
    """
    from scipy.spatial.distance import pdist
    P = np.asarray(points, dtype=float)
    P = P.reshape(P.shape[0], -1)[-n_max:]
    if P.shape[0] < 50:
        raise ValueError(f"correlation_dimension: {P.shape[0]} points, need >= 50")
    span = np.ptp(P, axis=0)
    P = P[:, span > 0] / span[span > 0]
    d = np.sort(pdist(P))
    d = d[d > 0]
    if d.size < 10:
        return 0.0
    r = np.geomspace(np.quantile(d, q_lo), np.quantile(d, q_hi), n_r)
    C = np.searchsorted(d, r) / d.size
    return float(np.polyfit(np.log(r), np.log(C), 1)[0])


def classify(points, exponents=None, *, forced: bool = True, spread=None,
             settings: ClassifySettings | None = None) -> Classification:
    """Classify a response.

    Parameters
    ----------
    points : array (N, n), Poincaré section points after the transient (may be empty for an
        autonomous flow settling on an equilibrium)
    exponents : array (k,) or None, Lyapunov exponents (1/s), any order
    forced : bool, False for an autonomous flow (one exponent is the flow direction)
    spread : array (k,) or None, convergence spread of the exponents (same order)
    settings : ClassifySettings
    """
    settings = settings or ClassifySettings()
    P = np.asarray(points, dtype=float)
    P = P.reshape(P.shape[0], -1) if P.size else np.zeros((0, 1))
    period = detect_period(P, settings.period_tol, settings.k_max) if P.shape[0] > 2 else None
    ev = {"n_points": int(P.shape[0]), "period_tol": settings.period_tol,
          "k_max": settings.k_max, "detected_period": period}
    if P.shape[0] > 1:
        ev["period_distance"] = {k: period_distance(P, k)
                                 for k in range(1, min(settings.k_max, P.shape[0] - 1) + 1)}
    if period is None and P.shape[0] >= 200:
        ev["correlation_dimension"] = correlation_dimension(P)
    n_pos = n_zero = None
    if exponents is not None:
        lam = np.asarray(exponents, dtype=float).reshape(-1)
        sp = np.zeros_like(lam) if spread is None else np.asarray(spread, float).reshape(-1)
        tol = np.maximum(settings.lyap_tol, 2.0 * np.nan_to_num(sp, nan=0.0))
        keep = np.ones(lam.size, bool)
        if not forced and lam.size:
            flow = int(np.argmin(np.abs(lam)))
            keep[flow] = False
            ev["flow_exponent"] = float(lam[flow])
        lam_k, tol_k = lam[keep], tol[keep]
        n_pos = int(np.sum(lam_k > tol_k))
        n_zero = int(np.sum(np.abs(lam_k) <= tol_k))
        ev.update({"exponents": lam.tolist(), "exponent_tol": tol.tolist(),
                   "n_positive": n_pos, "n_zero": n_zero,
                   "n_negative": int(lam_k.size - n_pos - n_zero)})
    if period is not None:
        if n_pos:
            ev["warning"] = "period detected but a positive exponent: long transient?"
        return Classification(Response.PERIODIC, period, ev)
    if n_pos is None:
        ev["note"] = "no period <= k_max and no exponents: chaos and quasi-periodicity " \
                     "cannot be told apart"
        return Classification(Response.UNKNOWN, None, ev)
    if n_pos >= 2:
        return Classification(Response.HYPERCHAOTIC, None, ev)
    if n_pos == 1:
        return Classification(Response.CHAOTIC, None, ev)
    if n_zero >= 1:
        return Classification(Response.QUASI_PERIODIC, None, ev)
    if not forced and P.shape[0] == 0:
        return Classification(Response.EQUILIBRIUM, None, ev)
    ev["note"] = "all exponents negative but no period <= k_max: long period or slow transient"
    return Classification(Response.UNKNOWN, None, ev)


def classify_response(system, x0, p=None, *, periods: int = 128, transient: float = 300,
                      lyapunov=None, settings: ClassifySettings | None = None,
                      integrator=None):
    """Stroboscopic section plus Lyapunov spectrum of a forced system, then :func:`classify`.

    Returns
    -------
    (Classification, Trajectory of section points, LyapunovResult)
    """
    from .integrate import IntegratorSettings, param_vector
    from .lyapunov import LyapunovSettings, lyapunov_spectrum
    from .poincare import stroboscopic
    if not system.is_forced:
        raise ValueError("classify_response: forced systems only; for autonomous flows use "
                         "hyperplane_section + lyapunov_spectrum + classify(forced=False)")
    ist = integrator or IntegratorSettings(rtol=1e-10, atol=1e-12)
    sec = stroboscopic(system, x0, p, periods=periods, transient=transient, settings=ist)
    ls = lyapunov or LyapunovSettings(transient=0.0, duration=max(200.0, periods))
    # sec.final is at a multiple of T: restarting at t = 0 keeps the forcing phase
    lyap = lyapunov_spectrum(system, sec.final, param_vector(system, p), ls)
    ok = lyap.status == "ok" and np.all(np.isfinite(lyap.exponents))
    c = classify(sec.x, lyap.exponents if ok else None, forced=True,
                 spread=lyap.spread if ok else None, settings=settings)
    if sec.status != "ok" or not ok:
        c.evidence["failure"] = {"section": sec.message, "lyapunov": lyap.message}
    return c, sec, lyap
