"""Poincaré sections (stroboscopic or hyperplane), period detection, brute-force diagrams.

>>> from casfsi.dynamics.examples import linear_oscillator
>>> tr = stroboscopic(linear_oscillator(), [0.0, 0.0], periods=10, transient=150)
>>> detect_period(tr.x)
1
"""
from __future__ import annotations

import json
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.optimize import brentq

from ..atomic import atomic_write
from .checkpoint_store import CheckpointStore, register_result_class
from .integrate import (IntegrationError, IntegratorSettings, integrator_for, param_vector,
                        simulate)
from ..jsonutil import to_jsonable
from .trajectory import Trajectory

#: Largest period (in forcing periods, or in section returns) that detection looks for.
K_MAX = 16


def stroboscopic(system, x0, p=None, *, periods: int = 100, transient: float = 200,
                 phase: float = 0.0, settings: IntegratorSettings | None = None,
                 progress: bool = False) -> Trajectory:
    """Stroboscopic Poincaré section: states at t = (k + phase) T, T = 2π/Ω.

    Parameters
    ----------
    system : forced casfsi.System
    x0 : array (n,), state at t = 0
    periods : int, number of section points recorded (after the transient)
    transient : float, forcing periods integrated and discarded first
    phase : float in [0, 1), section phase as a fraction of T
    """
    if not system.is_forced:
        raise ValueError(f"system {system.name!r} is autonomous: use hyperplane_section()")
    if not 0.0 <= phase < 1.0:
        raise ValueError(f"phase={phase}: must be in [0, 1)")
    tr = simulate(system, x0, p, periods=int(periods), samples_per_period=1,
                  transient=transient + phase, settings=settings, progress=progress)
    tr.meta.update({"section": "stroboscopic", "phase": phase})
    return tr


@dataclass(frozen=True)
class HyperplaneSection:
    """The section ``normal · x = offset`` crossed in ``direction`` (+1 increasing, −1, 0 both).

    >>> HyperplaneSection.coordinate(["x", "y", "z"], "z", 27.0).normal.tolist()
    [0.0, 0.0, 1.0]
    """
    normal: np.ndarray
    offset: float = 0.0
    direction: int = 1

    def __post_init__(self):
        nrm = np.asarray(self.normal, dtype=float).reshape(-1)
        if not np.any(nrm):
            raise ValueError("normal must be nonzero")
        if self.direction not in (-1, 0, 1):
            raise ValueError(f"direction={self.direction}: must be -1, 0 or +1")
        object.__setattr__(self, "normal", nrm)

    @classmethod
    def coordinate(cls, labels, label: str, value: float = 0.0, direction: int = 1):
        """Section ``x[label] = value``."""
        labels = list(labels)
        if label not in labels:
            raise ValueError(f"unknown state {label!r}; valid: {labels}")
        nrm = np.zeros(len(labels))
        nrm[labels.index(label)] = 1.0
        return cls(nrm, float(value), direction)

    def value(self, x) -> np.ndarray:
        """g(x) = normal · x − offset (rows of ``x``)."""
        return np.asarray(x) @ self.normal - self.offset

    def values(self, system, t, x, p) -> np.ndarray:
        """g at the samples (rows of ``x``); the section interface."""
        return np.atleast_1d(self.value(np.atleast_2d(x)))

    def rate(self, system, t, x, p) -> float:
        """dg/dt along the flow, normal · f(t, x, p)."""
        return float(self.normal @ system.f(t, x, p))

    def __hash__(self):
        return hash((tuple(self.normal), self.offset, self.direction))

    def __eq__(self, other):
        return (isinstance(other, HyperplaneSection) and np.array_equal(self.normal, other.normal)
                and self.offset == other.offset and self.direction == other.direction)


class ScalarSection:
    """The section g(t, x, p) = 0 of any scalar CasADi expression, crossed in ``direction``.

    dg/dt along the flow, g_t + g_x f, is derived symbolically. Build it with
    :meth:`from_expr` from the System's own symbols ``system.t``, ``system.x``, ``system.p``.

    >>> from casfsi.dynamics.examples import duffing
    >>> s = duffing()
    >>> sec = ScalarSection.from_expr(s, s.x[1])  # turning points: x' = 0, increasing
    >>> sec.values(s, [0.0], [[0.3, -0.1]], s.defaults).tolist()
    [-0.1]
    """

    def __init__(self, function, direction: int = 1):
        if direction not in (-1, 0, 1):
            raise ValueError(f"direction={direction}: must be -1, 0 or +1")
        self.function = function
        self.direction = direction

    @classmethod
    def from_expr(cls, system, g, direction: int = 1) -> "ScalarSection":
        import casadi as ca
        g = ca.SX(g) if not isinstance(g, (ca.SX, ca.MX)) else g
        if g.numel() != 1:
            raise ValueError(f"section expression must be scalar, got {g.numel()} entries")
        rate = ca.jacobian(g, system.t) + ca.mtimes(ca.jacobian(g, system.x), system.f_expr)
        fn = ca.Function("section", [system.t, system.x, system.p], [g, rate],
                         ["t", "x", "p"], ["g", "rate"])
        return cls(fn, direction)

    def values(self, system, t, x, p) -> np.ndarray:
        t = np.atleast_1d(np.asarray(t, float))
        x = np.asarray(x, float).reshape(t.size, -1)
        pp = np.repeat(np.asarray(p, float).reshape(-1, 1), t.size, axis=1)
        g = self.function.map(t.size)(t[None, :], x.T, pp)[0]
        return np.asarray(g).reshape(-1)

    def value(self, x):
        raise TypeError("ScalarSection depends on (t, x, p): use values(system, t, x, p)")

    def rate(self, system, t, x, p) -> float:
        return float(self.function(t, x, p)[1])


def maxima_section(system, name: str) -> ScalarSection:
    """Section at the local maxima of a state or an observable y(t, x, p) (e.g. w/h).

    g = dy/dt = y_t + y_x f crossed downwards; the section points of
    :func:`hyperplane_section` are then the states at the maxima of y (a peak diagram).
    """
    import casadi as ca
    if name in system.labels:
        y = system.x[system.labels.index(name)]
    elif name in getattr(system, "observables", {}):
        y = system.observables[name]
    else:
        raise ValueError(f"unknown state or observable {name!r}; states: {list(system.labels)}, "
                         f"observables: {list(getattr(system, 'observables', {}))}")
    dy = ca.jacobian(y, system.t) + ca.mtimes(ca.jacobian(y, system.x), system.f_expr)
    return ScalarSection.from_expr(system, dy, direction=-1)


def section_crossings(system, traj: Trajectory, section, p=None,
                      settings: IntegratorSettings | None = None, tol: float = 1e-13):
    """Refine the crossings of ``section`` found between the samples of ``traj``.

    A sign change of g between two samples brackets a crossing; its time is first estimated
    from the cubic Hermite interpolant (states and f at both samples), then refined by Newton
    steps on g(x(t_i + s)), with x(t_i + s) from a short CVODES re-integration from sample i
    and g' = dg/dt along the flow; brentq on the re-integration when Newton leaves the
    bracket. ``section``: :class:`HyperplaneSection` or :class:`ScalarSection`.

    Returns
    -------
    t : np.ndarray (m,), crossing times, s
    x : np.ndarray (m, n), states on the section
    """
    settings = settings or IntegratorSettings(**{k: v for k, v in traj.settings.items()
                                                  if k in IntegratorSettings.__dataclass_fields__})
    p = param_vector(system, p if p is not None else [traj.params[k] for k in system.param_names])
    integ = integrator_for(system, settings)
    g = section.values(system, traj.t, traj.x, p)
    lo, hi = g[:-1], g[1:]
    up = (lo < 0) & (hi >= 0)
    down = (lo > 0) & (hi <= 0)
    mask = up if section.direction > 0 else down if section.direction < 0 else (up | down)
    ts, xs = [], []
    for i in np.flatnonzero(mask):
        ti, dt = traj.t[i], traj.t[i + 1] - traj.t[i]
        xi = traj.x[i]
        s = _hermite_root(system, p, ti, dt, xi, traj.x[i + 1], g[i], g[i + 1], section)

        def gs(s_):
            if s_ <= 0:
                return float(g[i])
            return float(section.values(system, ti + s_, integ.advance(xi, p, ti, s_)[0][0],
                                        p)[0])

        s_ok = None
        for _ in range(8):
            if not 0 < s <= dt:
                break
            xs_ = integ.advance(xi, p, ti, s)[0][0]
            gv = float(section.values(system, ti + s, xs_, p)[0])
            rate = section.rate(system, ti + s, xs_, p)
            if rate == 0:
                break
            ds = gv / rate
            s -= ds
            if abs(ds) <= tol * max(1.0, abs(ti)):
                s_ok = s
                break
        if s_ok is None or not 0 < s_ok <= dt:
            s_ok = brentq(gs, 0.0, dt, xtol=tol * max(1.0, abs(ti)), rtol=4e-16)
        ts.append(ti + s_ok)
        xs.append(integ.advance(xi, p, ti, s_ok)[0][0])
    n = system.n_states
    return np.asarray(ts), np.asarray(xs).reshape(-1, n)


def _hermite_root(system, p, ti, dt, xa, xb, ga, gb, section):
    """Root in (0, dt] of g along its cubic Hermite interpolant (values and rates)."""
    ga, gb = float(ga), float(gb)
    da = section.rate(system, ti, xa, p) * dt
    db = section.rate(system, ti + dt, xb, p) * dt

    def cubic(u):
        h00, h10 = 2 * u**3 - 3 * u**2 + 1, u**3 - 2 * u**2 + u
        h01, h11 = -2 * u**3 + 3 * u**2, u**3 - u**2
        return h00 * ga + h10 * da + h01 * gb + h11 * db

    try:
        return brentq(cubic, 0.0, 1.0, xtol=1e-14) * dt
    except ValueError:
        return 0.5 * dt


def hyperplane_section(system, x0, section, p=None, *, duration: float,
                       dt: float, transient: float = 0.0, t0: float = 0.0,
                       settings: IntegratorSettings | None = None,
                       progress: bool = False) -> Trajectory:
    """Poincaré section of an (autonomous) flow by a hyperplane.

    Integrates ``transient`` s (discarded), then ``duration`` s on a dense grid of spacing
    ``dt`` (s; small against the return time), then refines each crossing to ~``tol`` in time by :func:`section_crossings`.
    The returned Trajectory holds the section points; ``meta["dense_final"]`` the restart state.

    >>> from casfsi.dynamics.examples import lorenz
    >>> sec = HyperplaneSection.coordinate(["x", "y", "z"], "z", 27.0)
    >>> tr = hyperplane_section(lorenz(), [1, 1, 20], sec, duration=5.0, dt=0.01)
    >>> bool(np.allclose(tr["z"], 27.0, atol=1e-9))
    True
    """
    settings = settings or IntegratorSettings()
    # simulate() counts the transient of forced systems in periods: convert from s
    scale = system.period(param_vector(system, p)) if system.is_forced else 1.0
    dense = simulate(system, x0, p, duration=duration, dt=dt, transient=transient / scale,
                     t0=t0, settings=settings, progress=progress)
    t, x = section_crossings(system, dense, section, p, settings)
    out = Trajectory(t=t, x=x, labels=dense.labels, params=dense.params, settings=dense.settings,
                     tolerances=dense.tolerances, stats=dense.stats, timing=dense.timing,
                     case=dense.case, status=dense.status, message=dense.message,
                     meta={"section": type(section).__name__,
                           "normal": getattr(section, "normal", np.zeros(0)).tolist(),
                           "offset": getattr(section, "offset", None),
                           "direction": section.direction,
                           "dense_final": dense.final.tolist(), "dense_t_end": float(dense.t[-1])})
    return out


def detect_period(points, tol: float = 1e-6, k_max: int = K_MAX, n_check: int | None = None):
    """Smallest k ≤ ``k_max`` with P_{i+k} = P_i on the last samples, or None.

    Parameters
    ----------
    points : array (N, n), successive section points (transient discarded)
    tol : float, tolerance relative to the size of the section set,
        max_i |P_{i+k} − P_i|_∞ ≤ tol · max(1e-12, max |P|)
    k_max : int, largest period tested (16: period-16 detection)
    n_check : int or None, number of differences tested (default: all available, at least
        k_max + 1 are needed for k = k_max to be testable)

    >>> detect_period(np.array([[1.0], [2.0]] * 10))
    2
    """
    P = np.asarray(points, dtype=float)
    if P.ndim == 1:
        P = P[:, None]
    if tol <= 0:
        raise ValueError(f"tol={tol}: must be > 0")
    scale = max(1e-12, float(np.max(np.abs(P)))) if P.size else 1.0
    N = P.shape[0]
    for k in range(1, k_max + 1):
        m = N - k
        if m < max(2, k):
            break
        if n_check is not None:
            m = min(m, max(n_check, k))
        d = np.max(np.abs(P[N - m:] - P[N - m - k:N - k]))
        if d <= tol * scale:
            return k
    return None


def period_distance(points, k: int) -> float:
    """max_i |P_{i+k} − P_i|_∞ relative to max |P| (the evidence behind :func:`detect_period`)."""
    P = np.asarray(points, dtype=float).reshape(len(points), -1)
    if P.shape[0] <= k:
        return float("nan")
    return float(np.max(np.abs(P[k:] - P[:-k])) / max(1e-12, np.max(np.abs(P))))


@dataclass
class SteadyState:
    """Result of :func:`settle`.

    Attributes
    ----------
    converged : bool, a period k <= k_max was detected
    period : int or None, the detected period (forcing periods)
    points : np.ndarray (N, n), the last block of stroboscopic points
    final : np.ndarray (n,), state at the last section time (a multiple of T)
    periods_run : int, forcing periods integrated in total
    t_final : float, time of ``final``, s
    """
    converged: bool
    period: int | None
    points: np.ndarray
    final: np.ndarray
    periods_run: int
    t_final: float


def settle(system, x0, p=None, *, block: int = 48, max_periods: int = 2000,
           tol: float = 1e-5, k_max: int = K_MAX, settings: IntegratorSettings | None = None,
           progress: bool = False) -> SteadyState:
    """Integrate until the stroboscopic samples are periodic (period k <= ``k_max``).

    Blocks of ``block`` periods (>= 2 k_max + 1 so that period 16 is testable) are integrated
    from the previous block's end; each block's section points are tested with
    :func:`detect_period` at tolerance ``tol`` (relative). Stops at the first periodic block
    or after ``max_periods`` (then ``converged=False``: chaotic, quasi-periodic, or a
    transient slower than the budget).
    """
    if not system.is_forced:
        raise ValueError(f"system {system.name!r} is autonomous: settle() needs a forcing period")
    if block < 2 * k_max + 1:
        raise ValueError(f"block={block}: must be >= 2*k_max + 1 = {2 * k_max + 1}")
    settings = settings or IntegratorSettings(rtol=1e-10, atol=1e-12)
    p = param_vector(system, p)
    x = np.asarray(x0, dtype=float).reshape(-1)
    run, t0 = 0, 0.0
    while True:
        tr = simulate(system, x, p, periods=block, samples_per_period=1, t0=t0,
                      settings=settings)
        run += block
        t0 = float(tr.t[-1])
        x = tr.final
        per = detect_period(tr.x, tol, k_max) if tr.ok else None
        if progress:
            print(f"  settle: {run} periods, {'period ' + str(per) if per else 'not periodic'}",
                  file=sys.stderr, flush=True)
        if per is not None or run >= max_periods or not tr.ok:
            return SteadyState(per is not None, per, tr.x, x, run, t0)


# ---------------------------------------------------------------------- brute-force diagrams
@dataclass(frozen=True)
class DiagramSettings:
    """Settings of a brute-force bifurcation diagram of Poincaré sections.

    Parameters
    ----------
    transient : float, forcing periods (or s, autonomous) discarded at each step
    record : int, section points recorded per step (forced: periods)
    perturbation : float, size of the random kick added to each restart state (relative to
        max(1, |x|)), so that an unstable solution is left; seeded, hence reproducible
    seed : int, random seed of the kicks
    period_tol : float, tolerance of :func:`detect_period`
    first_transient : float or None, transient of the first step (default 2 × transient)
    section : HyperplaneSection, ScalarSection or None: section of autonomous systems;
        for forced systems a section replaces the stroboscopic one (e.g.
        :func:`maxima_section`: a diagram of peaks), recorded over ``record`` periods
    samples_per_period : int, dense sampling of forced systems with a section
    dt : float, dense sampling step of autonomous systems, s
    record_time : float, recorded time of autonomous systems, s
    adaptive : bool, forced systems: integrate blocks of ``record`` periods until the block
        is periodic (:func:`settle`), at most ``transient`` periods (+ one block), instead of
        a fixed transient; the last block is the recorded section
    """
    transient: float = 200.0
    record: int = 64
    perturbation: float = 1e-6
    seed: int = 0
    period_tol: float = 1e-6
    first_transient: float | None = None
    section: HyperplaneSection | None = None
    dt: float = 0.01
    record_time: float = 100.0
    adaptive: bool = False
    samples_per_period: int = 32

    def __post_init__(self):
        if self.adaptive and self.record < 2 * K_MAX + 1:
            raise ValueError(f"adaptive diagrams record blocks of >= {2 * K_MAX + 1} points "
                             f"(period-16 detection), got record={self.record}")
        if self.transient < 0:
            raise ValueError(f"transient={self.transient}: must be >= 0")
        if self.record < 1:
            raise ValueError(f"record={self.record}: must be >= 1")
        if self.perturbation < 0:
            raise ValueError(f"perturbation={self.perturbation}: must be >= 0")
        if self.dt <= 0:
            raise ValueError(f"dt={self.dt}: must be > 0")
        if self.samples_per_period < 4:
            raise ValueError(f"samples_per_period={self.samples_per_period}: must be >= 4")


@register_result_class
@dataclass
class Diagram:
    """Brute-force bifurcation diagram: section points at each parameter value.

    Attributes
    ----------
    param : str, swept parameter
    values : np.ndarray (K,), parameter values in the order visited
    points : list of np.ndarray (N_i, n), section points at each value
    finals : np.ndarray (K, n), final state of each step (restart point of the next)
    periods : list of int or None, detected period of each step (None: none ≤ 16)
    status : list of str, "ok" or the failure message
    labels : state labels; params : base parameters; settings : dict; timing : dict
    times : list of np.ndarray (N_i,), times of the section points, s
    """
    param: str
    values: np.ndarray
    points: list
    finals: np.ndarray
    periods: list
    status: list
    labels: tuple
    params: dict
    settings: dict = field(default_factory=dict)
    timing: dict = field(default_factory=dict)
    case: str = ""
    times: list = field(default_factory=list)

    @property
    def direction(self) -> str:
        v = np.asarray(self.values)
        return "up" if v.size < 2 or v[-1] >= v[0] else "down"

    def coordinate(self, label: str):
        """(parameter values repeated, section values) of state ``label``, for a dot plot."""
        i = list(self.labels).index(label)
        pv = np.concatenate([np.full(len(P), v) for v, P in zip(self.values, self.points)])
        xv = np.concatenate([np.asarray(P)[:, i] for P in self.points]) if self.points else []
        return pv, np.asarray(xv)

    def observable(self, system, name: str):
        """(parameter values repeated, observable ``name`` at the section points)."""
        fn = system.functions.get("obs_" + "".join(c if c.isalnum() else "_" for c in name))
        if fn is None:
            raise ValueError(f"unknown observable {name!r}; valid: {list(system.observables)}")
        ip = system.param_index(self.param)
        pv, yv = [], []
        for v, P, t in zip(self.values, self.points, self.times):
            p = system.params(self.params)
            p[ip] = v
            for xi, ti in zip(np.asarray(P), np.asarray(t)):
                pv.append(v)
                yv.append(float(fn(ti, xi, p)))
        return np.asarray(pv), np.asarray(yv)

    def summary(self) -> dict:
        return {"case": self.case, "parameters": dict(self.params), "n_states": len(self.labels),
                "timing": dict(self.timing), "param": self.param, "direction": self.direction,
                "values": np.asarray(self.values).tolist(),
                "periods": [None if k is None else int(k) for k in self.periods],
                "status": list(self.status),
                "settings": to_jsonable(self.settings, keep_nonfinite=True)}

    def save(self, path) -> Path:
        path = Path(path).with_suffix(".npz")
        counts = np.array([len(P) for P in self.points], dtype=int)
        flat = np.vstack(self.points) if self.points else np.zeros((0, len(self.labels)))
        meta = to_jsonable({"param": self.param, "periods": self.periods, "status": self.status,
                            "labels": self.labels, "params": self.params,
                            "settings": self.settings, "timing": self.timing, "case": self.case},
                           keep_nonfinite=True)
        tflat = np.concatenate([np.asarray(t, float) for t in self.times]) if self.times \
            else np.zeros(0)
        atomic_write(path, lambda tmp: np.savez(
            tmp, values=self.values, flat=flat, counts=counts, finals=self.finals, tflat=tflat,
            meta=np.array(json.dumps(meta))), suffix=".tmp.npz")
        return path

    @classmethod
    def load(cls, path) -> "Diagram":
        with np.load(path, allow_pickle=False) as d:
            meta = json.loads(str(d["meta"]))
            cuts = np.cumsum(d["counts"])[:-1]
            pts = np.split(d["flat"], cuts) if d["counts"].size else []
            ts = np.split(d["tflat"], cuts) if d["tflat"].size else []
            return cls(values=d["values"], points=list(pts), finals=d["finals"], times=list(ts),
                       **meta)


def _describe(section):
    """JSON-ready description of a section (None, hyperplane or scalar expression)."""
    if section is None:
        return None
    if isinstance(section, HyperplaneSection):
        return {"kind": "hyperplane", "normal": section.normal.tolist(),
                "offset": section.offset, "direction": section.direction}
    return {"kind": type(section).__name__, "direction": section.direction,
            "function": str(getattr(section, "function", ""))}


def diagram_step(system, x0, p, settings: DiagramSettings, ist: IntegratorSettings,
                 transient: float):
    """One step of a diagram: (section points, their times, final state, period, status)."""
    try:
        if system.is_forced and settings.section is not None:
            T = system.period(p)
            tr = hyperplane_section(system, x0, settings.section, p,
                                    duration=settings.record * T,
                                    dt=T / settings.samples_per_period, transient=transient * T,
                                    settings=ist)
            pts, final = tr.x, np.asarray(tr.meta["dense_final"])
            if not tr.ok:
                return pts, tr.t, final, None, f"failed: {tr.message}"
            return pts, tr.t, final, None, "ok"
        if system.is_forced and settings.adaptive:
            st = settle(system, x0, p, block=settings.record,
                        max_periods=int(np.ceil(transient)) + settings.record,
                        tol=settings.period_tol, settings=ist)
            times = st.t_final + system.period(p) * (np.arange(len(st.points)) -
                                                     (len(st.points) - 1))
            return st.points, times, st.final, st.period, "ok"
        if system.is_forced:
            tr = stroboscopic(system, x0, p, periods=settings.record, transient=transient,
                              settings=ist)
            final = tr.final
        else:
            if settings.section is None:
                raise ValueError("autonomous system: DiagramSettings.section is required")
            tr = hyperplane_section(system, x0, settings.section, p,
                                    duration=settings.record_time, dt=settings.dt,
                                    transient=transient, settings=ist)
            final = np.asarray(tr.meta["dense_final"])
    except IntegrationError as err:
        return np.zeros((0, system.n_states)), np.zeros(0), np.asarray(x0, float), None, \
            f"failed: {err}"
    if not tr.ok:
        return tr.x, tr.t, tr.final, None, f"failed: {tr.message}"
    pts = tr.x  # stroboscopic: x(kT) from the end of the transient on; hyperplane: crossings
    return pts, tr.t, final, detect_period(pts, settings.period_tol), "ok"


def bifurcation_diagram(system, param: str, values, x0, p=None,
                        settings: DiagramSettings | None = None,
                        integrator: IntegratorSettings | None = None, *,
                        progress: bool = True, checkpoint_dir=None) -> Diagram:
    """Brute-force diagram: sweep ``param`` over ``values`` (in the given order).

    Each step restarts from the final state of the previous one plus a small seeded
    perturbation, discards a transient and records the Poincaré section (stroboscopic for
    forced systems, ``settings.section`` otherwise). Give decreasing ``values`` for the
    downward sweep. The steps depend on each other, so one diagram runs serially; run the up
    and down sweeps (or several damping values) in parallel with :mod:`casfsi.dynamics.sweep`.

    ``checkpoint_dir``: each finished step is written there (one file per step, atomic); a
    rerun loads the steps already done (keyed by the system, settings, start state and the
    values up to that step) and goes on from the last one, with the same perturbations, so
    that the result equals an uninterrupted run.
    """
    settings = settings or DiagramSettings()
    ist = integrator or IntegratorSettings()
    values = np.asarray(values, dtype=float).reshape(-1)
    if values.size < 1:
        raise ValueError("values must hold at least one parameter value")
    base = param_vector(system, p)
    ip = system.param_index(param)
    rng = np.random.default_rng(settings.seed)
    x = np.asarray(x0, dtype=float).reshape(-1)
    wall0, cpu0 = time.perf_counter(), time.process_time()
    store = None
    if checkpoint_dir is not None:
        store = CheckpointStore(checkpoint_dir, (system.hash, system.name, param, base.tolist(),
                                                 repr(settings), repr(ist), x.tolist()))
    points, times, finals, periods, status = [], [], [], [], []
    n_loaded = 0
    for k, v in enumerate(values):
        pk = base.copy()
        pk[ip] = v
        kick = rng.standard_normal(x.size) if k > 0 else None  # drawn even when loaded
        item = (k, tuple(values[:k + 1].tolist()))
        hit, saved = store.load(k, item) if store is not None and n_loaded == k else (False, None)
        if hit:
            pts, tk, x, per, st = saved
            n_loaded += 1
        else:
            if kick is not None and settings.perturbation > 0:
                x = x + settings.perturbation * max(1.0, float(np.max(np.abs(x)))) * kick
            trans = settings.transient
            if k == 0:
                trans = settings.first_transient if settings.first_transient is not None \
                    else 2 * settings.transient
            pts, tk, x, per, st = diagram_step(system, x, pk, settings, ist, trans)
            if store is not None:
                store.save(k, item, (pts, tk, x, per, st))
        points.append(pts)
        times.append(np.asarray(tk, float))
        finals.append(x.copy())
        periods.append(per)
        status.append(st)
        if progress:
            print(f"  diagram {param} = {v:.6g} ({k + 1}/{values.size}"
                  f"{', from checkpoint' if hit else ''}): "
                  f"{'period ' + str(per) if per else 'no period <= ' + str(K_MAX)}"
                  f"{'' if st == 'ok' else ', ' + st}", file=sys.stderr, flush=True)
    return Diagram(param=param, values=values, points=points, times=times,
                   finals=np.asarray(finals),
                   periods=periods, status=status, labels=system.labels,
                   params=dict(zip(system.param_names, map(float, base))),
                   settings={"diagram": to_jsonable({**settings.__dict__,
                                                     "section": _describe(settings.section)},
                                                    keep_nonfinite=True),
                             "integrator": ist.as_dict()},
                   timing={"build_s": float(system.build_s), "loaded_steps": n_loaded,
                           "wall_s": time.perf_counter() - wall0,
                           "cpu_s": time.process_time() - cpu0},
                   case=system.meta.get("case", system.name))
