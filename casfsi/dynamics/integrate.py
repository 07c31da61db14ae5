"""Time integration of a :class:`casfsi.System` with SUNDIALS CVODES through CasADi.

How it is fast
--------------
The right-hand side is rewritten on a unit interval, ``dx/dσ = h f(t0 + σh, x, p)`` with
σ ∈ [0, 1] and ``t0``, ``h`` appended to the parameters, compiled to C together with its exact
Jacobian (``compile_functions``, cached by content hash) and wrapped in one CasADi ``cvodes``
integrator per number of output samples. One integrator therefore serves every start time,
interval length and forcing frequency: it is built once per (system, settings) and reused, and
each call returns many output samples (a dense grid) from a single CVODES run. Large MX systems
(the shells) are not re-differentiated: their ODE calls the System's compiled ``rhs`` and its
Newton matrix the System's ``jac_x`` (see ``_scaled_ode_mx``); their variational equations
use ``jac_x`` for f_x Φ and a block-diagonal Newton matrix (see ``_scaled_ode_mx_var``).

>>> from casfsi.dynamics.examples import linear_oscillator
>>> s = linear_oscillator()
>>> tr = simulate(s, [0.0, 0.0], periods=2, samples_per_period=8)
>>> tr.x.shape
(17, 2)
"""
from __future__ import annotations

import enum
import signal
import threading
import time
import weakref
from dataclasses import asdict, dataclass

import casadi as ca
import numpy as np

from ..model.codegen import compile_functions
from .trajectory import Trajectory
from ..system import c_name as _c_name


class Method(enum.Enum):
    """Linear multistep family of CVODES: BDF (stiff structural models) or Adams (smooth)."""
    BDF = "bdf"
    ADAMS = "adams"


@dataclass(frozen=True)
class IntegratorSettings:
    """CVODES settings (one immutable object; variants by ``dataclasses.replace``).

    Parameters
    ----------
    method : Method or "bdf"/"adams", multistep family (BDF for stiff models)
    rtol : float, relative local error tolerance
    atol : float, absolute local error tolerance, in the units of the states
    max_num_steps : int, CVODES step limit between two output samples
    linear_solver : str, CasADi linear solver for the Newton systems ("csparse", "qr", ...)
    newton_scheme : str, "direct" (exact Jacobian, factorised) or a Krylov method
    chunk : int, output samples per integrator call (granularity of progress and of the
        samples kept on a failure)
    max_order : int or None, maximum multistep order (None: CVODES default, 5 BDF / 12 Adams).
        Lightly damped structures with fast modes (the shells) run faster with BDF ≤ 3:
        orders 4, 5 are not stable near the imaginary axis and CVODES pays in rejected steps
        (51-dof shell, rtol 1e-8: max_order 3 takes 0.67× the steps and half the CPU)
    nonlinear_solver : "newton" (exact Jacobian) or "functional" (fixed point; non-stiff only)

    >>> IntegratorSettings(rtol=1e-10).method
    <Method.BDF: 'bdf'>
    """
    method: Method = Method.BDF
    rtol: float = 1e-8
    atol: float = 1e-10
    max_num_steps: int = 500_000
    linear_solver: str = "csparse"
    newton_scheme: str = "direct"
    chunk: int = 4096
    max_order: int | None = None
    nonlinear_solver: str = "newton"

    def __post_init__(self):
        if not isinstance(self.method, Method):
            try:
                object.__setattr__(self, "method", Method(str(self.method).lower()))
            except ValueError:
                raise ValueError(f"method={self.method!r}; valid: "
                                 f"{[m.value for m in Method]}") from None
        for name in ("rtol", "atol"):
            val = getattr(self, name)
            if not (0.0 < val < 1.0):
                raise ValueError(f"{name}={val}: must be in (0, 1)")
        if self.max_num_steps < 1:
            raise ValueError(f"max_num_steps={self.max_num_steps}: must be >= 1")
        if self.chunk < 1:
            raise ValueError(f"chunk={self.chunk}: must be >= 1")
        if self.newton_scheme not in ("direct", "gmres", "bcgstab", "tfqmr"):
            raise ValueError(f"newton_scheme={self.newton_scheme!r}; valid: direct, gmres, "
                             "bcgstab, tfqmr")
        if self.nonlinear_solver not in ("newton", "functional"):
            raise ValueError(f"nonlinear_solver={self.nonlinear_solver!r}; valid: newton, "
                             "functional")
        if self.max_order is not None and self.max_order < 1:
            raise ValueError(f"max_order={self.max_order}: must be >= 1")

    def casadi_options(self) -> dict:
        """Options of ``ca.integrator(..., "cvodes", ...)``."""
        opts = {"abstol": self.atol, "reltol": self.rtol, "max_num_steps": self.max_num_steps,
                "linear_multistep_method": self.method.value, "newton_scheme": self.newton_scheme,
                "linear_solver": self.linear_solver, "disable_internal_warnings": True,
                "nonlinear_solver_iteration": self.nonlinear_solver}
        if self.max_order is not None:
            # CasADi 3.8's cvodes reads "max_order" (CVodeSetMaxOrd); its documented
            # "max_multistep_order" has no effect (measured: the same steps for orders 1-5)
            opts["max_multistep_order"] = int(self.max_order)
            opts["max_order"] = float(self.max_order)
        return opts

    def as_dict(self) -> dict:
        d = asdict(self)
        d["method"] = self.method.value
        return d


class IntegrationError(RuntimeError):
    """CVODES failed (step size collapse, too many steps, ...)."""


_STAT_KEYS = {"nsteps": "steps", "nfevals": "rhs_evals", "nlinsetups": "jac_evals",
              "netfails": "error_test_fails", "nniters": "newton_iters",
              "nncfails": "newton_conv_fails"}


class Integrator:
    """CVODES integrator of one System (optionally with variational equations), built once.

    Parameters
    ----------
    system : casfsi.System
    settings : IntegratorSettings
    n_var : int, number of tangent vectors integrated alongside (``Φ' = f_x Φ``, Φ of shape
        n × n_var, stored column-major after x); 0 for the plain system

    Use :func:`integrator_for` to get the shared instance of a (system, settings) pair.
    """

    def __init__(self, system, settings: IntegratorSettings | None = None, n_var: int = 0):
        # no reference to the System itself: the shared cache is keyed weakly on it
        self.system_name = system.name
        self.n_params = system.n_params
        self.settings = settings or IntegratorSettings()
        self.n_var = int(n_var)
        if not 0 <= self.n_var <= system.n_states:
            raise ValueError(f"n_var={n_var}: must be in [0, {system.n_states}]")
        self.n = system.n_states
        self.nx = self.n * (1 + self.n_var)
        t0 = time.perf_counter()
        self._ode = _scaled_ode(system, self.n_var)
        self._custom_jacobian = isinstance(system.f_expr, ca.MX)
        self.build_s = time.perf_counter() - t0
        self._cache: dict = {}

    def _function(self, grid: tuple) -> ca.Function:
        fn = self._cache.get(grid)
        if fn is None:
            t0 = time.perf_counter()
            tau = ca.MX.sym("tau")
            x = ca.MX.sym("x", self.nx)
            p = ca.MX.sym("p", self.n_params + 2)
            dae = {"t": tau, "x": x, "p": p, "ode": self._ode(tau, x, p)}
            # An ODE calling compiled externals has no sparsity information: CasADi forms
            # CVODES' Newton matrix (jacF) from its custom Jacobian with one seed per state,
            # in sweeps of at most GlobalOptions.MaxNumDir (64) directions, each evaluating the
            # Jacobian again; allow all nx directions in one sweep while jacF is built.
            max_dir = ca.GlobalOptions.getMaxNumDir()
            if self._custom_jacobian:
                ca.GlobalOptions.setMaxNumDir(max(max_dir, self.nx))
            try:
                fn = ca.integrator("dyn_cvodes", "cvodes", dae, 0.0, list(grid),
                                   self.settings.casadi_options())
            finally:
                ca.GlobalOptions.setMaxNumDir(max_dir)
            if len(self._cache) > 32:
                self._cache.pop(next(iter(self._cache)))
            self._cache[grid] = fn
            self.build_s += time.perf_counter() - t0
        return fn

    def advance(self, x0, p, t0: float, h: float, n_out: int = 1, grid=None):
        """Integrate from ``(t0, x0)`` over ``h`` s; states at ``t0 + h*σ_k``.

        Parameters
        ----------
        x0 : array (nx,), initial state (with the tangent vectors when ``n_var > 0``)
        p : array (n_params,), parameters
        t0 : float, start time, s
        h : float, interval length, s (> 0)
        n_out : int, number of equally spaced outputs (σ_k = k/n_out, k = 1..n_out)
        grid : optional increasing sequence of σ in (0, 1] replacing the uniform grid

        Returns
        -------
        x : np.ndarray (n_out, nx), states at the output times
        stats : dict, solver counters of this call
        """
        if not h > 0:
            raise ValueError(f"h={h}: interval length must be > 0")
        if grid is None:
            grid = tuple((np.arange(1, n_out + 1) / n_out).tolist())
        else:
            grid = tuple(float(g) for g in grid)
        fn = self._function(grid)
        pp = np.concatenate([np.asarray(p, float).reshape(-1), [float(t0), float(h)]])
        res = call_interruptible(fn, x0=np.asarray(x0, float).reshape(-1), p=pp)
        stats = fn.stats()
        out = {v: int(stats.get(k, 0)) for k, v in _STAT_KEYS.items()}
        return np.asarray(res["xf"]).T.reshape(len(grid), self.nx), out


_INTEGRATORS: "weakref.WeakKeyDictionary" = weakref.WeakKeyDictionary()


def integrator_for(system, settings: IntegratorSettings | None = None,
                   n_var: int = 0) -> Integrator:
    """The shared :class:`Integrator` of ``(system, settings, n_var)`` (built on first use)."""
    settings = settings or IntegratorSettings()
    per_system = _INTEGRATORS.setdefault(system, {})
    key = (settings, int(n_var))
    if key not in per_system:
        per_system[key] = Integrator(system, settings, n_var)
    return per_system[key]


def integrate(system, x0, t_eval, p=None, settings: IntegratorSettings | None = None, *,
              progress: bool = False, meta: dict | None = None) -> Trajectory:
    """Integrate ``system`` from ``x0`` at ``t_eval[0]`` and sample at every ``t_eval``.

    Parameters
    ----------
    system : casfsi.System
    x0 : array (n,), initial state at ``t_eval[0]``
    t_eval : array (N,), strictly increasing output times, s (the first is the start time)
    p : array or dict or None, parameters (dict: names replacing the defaults)
    settings : IntegratorSettings
    progress : progress with ETA on stderr (:class:`casfsi.progress.Progress`), updated after
        each integrator call of ``settings.chunk`` samples; in forcing periods when ``meta``
        has ``"period"`` (s), else in s

    Returns
    -------
    Trajectory, with ``status="failed"`` and the samples reached when CVODES fails.
    """
    settings = settings or IntegratorSettings()
    p = param_vector(system, p)
    t_eval = np.asarray(t_eval, dtype=float).reshape(-1)
    x0 = np.asarray(x0, dtype=float).reshape(-1)
    if x0.size != system.n_states:
        raise ValueError(f"x0 has {x0.size} entries, the system has {system.n_states} states")
    if t_eval.size < 1 or np.any(np.diff(t_eval) <= 0):
        raise ValueError("t_eval must be a non-empty, strictly increasing array of times")
    wall0, cpu0 = time.perf_counter(), time.process_time()
    pre = _INTEGRATORS.get(system, {}).get((settings, 0))
    build0 = pre.build_s if pre is not None else 0.0  # a new integrator: count all its build
    integ = integrator_for(system, settings)
    xs = [x0[None, :]]
    stats = dict.fromkeys(_STAT_KEYS.values(), 0)
    status, message = "ok", ""
    n_int = t_eval.size - 1
    uniform = n_int > 0 and np.allclose(np.diff(t_eval), (t_eval[-1] - t_eval[0]) / n_int,
                                        rtol=1e-12, atol=0.0)
    bar = _progress(t_eval, meta) if progress else None
    i = 0
    while i < n_int:
        j = min(i + settings.chunk, n_int)
        h = t_eval[j] - t_eval[i]
        grid = None if uniform else (t_eval[i + 1:j + 1] - t_eval[i]) / h
        if grid is not None:
            grid[-1] = 1.0
        try:
            xc, st = integ.advance(xs[-1][-1], p, t_eval[i], h, n_out=j - i, grid=grid)
        except IntegrationError as err:
            status, message = "failed", f"t in [{t_eval[i]:.6g}, {t_eval[j]:.6g}]: {err}"
            break
        xs.append(xc)
        for k, v in st.items():
            stats[k] += v
        i = j
        if bar is not None:
            _progress_update(bar, t_eval, i, stats, meta)
    if bar is not None:
        bar.close(status if not message else f"{status}: {message}")
    x = np.vstack(xs)
    timing = {"build_s": float(system.build_s + integ.build_s - build0),
              "wall_s": time.perf_counter() - wall0, "cpu_s": time.process_time() - cpu0}
    return Trajectory(t=t_eval[:x.shape[0]], x=x, labels=system.labels,
                      params=dict(zip(system.param_names, map(float, p))),
                      settings=settings.as_dict(),
                      tolerances={"rtol": settings.rtol, "atol": settings.atol}, stats=stats,
                      timing=timing, case=system.meta.get("case", system.name), status=status,
                      message=message, meta=dict(meta or {}))


def simulate(system, x0=None, p=None, *, periods: float | None = None,
             duration: float | None = None, samples_per_period: int = 64,
             dt: float | None = None, transient: float = 0.0, t0: float = 0.0,
             settings: IntegratorSettings | None = None, progress: bool = False) -> Trajectory:
    """Integrate over a number of forcing periods (or a duration) on a uniform grid.

    Parameters
    ----------
    system : casfsi.System
    x0 : array (n,) or None (zeros), initial state at ``t0``
    p : parameters (array, dict of overrides, or None for the defaults)
    periods : float, length in forcing periods T = 2π/Ω (forced systems)
    duration : float, length in s (autonomous systems, or instead of ``periods``)
    samples_per_period : int, outputs per period (1 gives the stroboscopic section)
    dt : float, output spacing in s (autonomous systems; default duration/1000)
    transient : float, time discarded before recording: periods for forced systems, s
        otherwise; the kept samples start at ``t0 + transient*T`` (phase preserved)
    t0 : float, start time, s

    >>> from casfsi.dynamics.examples import lorenz
    >>> tr = simulate(lorenz(), [1.0, 1.0, 1.0], duration=1.0, dt=0.5)
    >>> tr.t.tolist()
    [0.0, 0.5, 1.0]
    """
    p = param_vector(system, p)
    x0 = np.zeros(system.n_states) if x0 is None else np.asarray(x0, float).reshape(-1)
    settings = settings or IntegratorSettings()
    meta = {}
    if system.is_forced:
        T = system.period(p)
        meta["period"] = T
        if (periods is None) == (duration is None):
            raise ValueError("give exactly one of periods= or duration=")
        if periods is not None:
            if periods <= 0:
                raise ValueError(f"periods={periods}: must be > 0")
            n = max(1, int(round(periods * samples_per_period)))
            t_rec = t0 + T * transient + np.arange(n + 1) * (T / samples_per_period)
        else:
            step = dt if dt is not None else T / samples_per_period
            t_rec = t0 + T * transient + _uniform(duration, step)
        t_trans_end = t0 + T * transient
    else:
        if duration is None or periods is not None:
            raise ValueError(f"system {system.name!r} is autonomous: give duration= (s)")
        step = dt if dt is not None else duration / 1000.0
        t_rec = t0 + transient + _uniform(duration, step)
        t_trans_end = t0 + transient
    if transient < 0:
        raise ValueError(f"transient={transient}: must be >= 0")
    wall0, cpu0 = time.perf_counter(), time.process_time()
    stats_tr = {}
    if transient > 0:
        # one output per period (or per second): keeps each CVODES call short
        n_trans = min(max(1, int(np.ceil(transient))), 100_000)
        tr = integrate(system, x0, np.linspace(t0, t_trans_end, n_trans + 1), p, settings,
                       progress=progress, meta=meta)
        stats_tr = tr.stats
        if not tr.ok:
            tr.message = "transient: " + tr.message
            return tr
        x0 = tr.final
    out = integrate(system, x0, t_rec, p, settings, progress=progress, meta=meta)
    for k, v in stats_tr.items():
        out.stats[k] = out.stats.get(k, 0) + v
    out.stats["transient"] = float(transient)
    out.timing["wall_s"] = time.perf_counter() - wall0
    out.timing["cpu_s"] = time.process_time() - cpu0
    return out


# ---------------------------------------------------------------------- helpers
def _progress(t_eval, meta):
    """Progress of an integration over t_eval: periods (meta["period"], s) or seconds."""
    from ..progress import Progress
    span = float(t_eval[-1] - t_eval[0])
    T = (meta or {}).get("period")
    if T:
        return Progress("simulate", span / T, unit="periods")
    return Progress("integrate", span, unit="s")


def _progress_update(bar, t_eval, i, stats, meta):
    T = (meta or {}).get("period") or 1.0
    bar.update(round(float(t_eval[i] - t_eval[0]) / T, 6), info=f"CVODES steps {stats['steps']}")


def _uniform(duration, step):
    if duration is None or duration <= 0:
        raise ValueError(f"duration={duration}: must be > 0")
    if step <= 0:
        raise ValueError(f"dt={step}: must be > 0")
    n = max(1, int(round(duration / step)))
    return np.linspace(0.0, duration, n + 1)


def param_vector(system, p) -> np.ndarray:
    """The parameter vector (``system.n_params``,) of ``system`` from ``p``: None gives the
    defaults (a copy), a dict ``{name: value}`` overrides them (``system.params``), an array
    is checked for its size (ValueError naming ``p`` otherwise)."""
    if p is None:
        return system.defaults.copy()
    if isinstance(p, dict):
        return system.params(p)
    p = np.asarray(p, dtype=float).reshape(-1)
    if p.size != system.n_params:
        raise ValueError(f"p has {p.size} entries, the system has {system.n_params} parameters")
    return p


def call_interruptible(fn: ca.Function, **inputs) -> dict:
    """``fn(**inputs)`` for a CasADi Function running a solver (CVODES): Ctrl-C raises
    :class:`KeyboardInterrupt`, any other solver failure :class:`IntegrationError`.

    CasADi polls Python's signal handlers during a solve; the KeyboardInterrupt raised there is
    caught by CasADi and turned into a solver failure (``rhs failed: KeyboardInterrupt``,
    ``CV_RHSFUNC_FAIL``), indistinguishable from a numerical one. During the call SIGINT is
    recorded by a handler that then runs the previous one (which raises KeyboardInterrupt and so
    still stops CVODES at once); a failure after a recorded SIGINT is re-raised as the
    interrupt, so that no caller stores an interrupted run as a result; so is a normal return
    after a recorded SIGINT (IPOPT stops with User_Requested_Stop when the KeyboardInterrupt
    is raised in its Python iteration callback). Signals only reach the
    main thread: in other threads the call is plain.
    """
    prev = signal.getsignal(signal.SIGINT) \
        if threading.current_thread() is threading.main_thread() else None
    if not callable(prev):    # a worker thread, or SIGINT ignored / default (no Python handler)
        try:
            return fn(**inputs)
        except RuntimeError as err:
            raise IntegrationError(_short(err)) from None
    received = []

    def record(signum, frame):
        received.append(signum)
        prev(signum, frame)

    signal.signal(signal.SIGINT, record)
    try:
        out = fn(**inputs)
        if received:    # a solver that returns on an exception in a callback (IPOPT:
            raise KeyboardInterrupt   # User_Requested_Stop) must stop the run as well
        return out
    except RuntimeError as err:
        if received:
            raise KeyboardInterrupt from None
        raise IntegrationError(_short(err)) from None
    finally:
        signal.signal(signal.SIGINT, prev)


def _short(err) -> str:
    lines = [ln for ln in str(err).splitlines() if ln.strip()]
    return lines[-1][:300] if lines else "CVODES failure"


#: Variational systems with more states than this get the block-diagonal Newton Jacobian.
EXACT_VARIATIONAL_JACOBIAN_MAX = 120


def _scaled_ode(system, n_var: int) -> ca.Function:
    """Compiled ``(σ, x[, Φ], [p; t0; h]) -> h * [f; f_x Φ]`` with its Jacobian.

    The plain system gets its exact Jacobian. A variational system larger than
    :data:`EXACT_VARIATIONAL_JACOBIAN_MAX` states gets, for the x-derivative, the
    block-diagonal diag(h f_x, ..., h f_x): the omitted block ∂(f_x Φ)/∂x (second
    derivatives) only slows CVODES' Newton iteration down, never changes the solution, and
    generating it costs minutes for ~50-dof structures. Derivatives in t and p stay exact.
    """
    if isinstance(system.f_expr, ca.MX):
        return _scaled_ode_mx(system) if n_var == 0 else _scaled_ode_mx_var(system, n_var)
    t, x, p = system.t, system.x, system.p
    sym = ca.MX.sym if isinstance(system.f_expr, ca.MX) else ca.SX.sym
    tau, t0, h = sym("tau"), sym("t0"), sym("h")
    f = system.f_expr
    states = [x]
    rhs = [f]
    J = ca.jacobian(f, x) if n_var else None
    if n_var:
        phi = sym("Phi", system.n_states, n_var)
        rhs.append(ca.vec(ca.mtimes(J, phi)))
        states.append(ca.vec(phi))
    sub = t0 + tau * h
    rhs = ca.substitute(ca.vertcat(*rhs), t, sub) * h
    name = "dyn_ode" if n_var == 0 else f"dyn_var{n_var}"
    X, P = ca.vertcat(*states), ca.vertcat(p, t0, h)
    ode = ca.Function(name, [tau, X, P], [rhs], ["t", "x", "p"], ["f"])
    if n_var and X.numel() > EXACT_VARIATIONAL_JACOBIAN_MAX:
        out_f = sym("out_f", ca.Sparsity(X.numel(), 1))
        Jh = ca.substitute(J, t, sub) * h
        jac = ca.Function(f"jac_{name}", [tau, X, P, out_f],
                          [ca.jacobian(rhs, tau), ca.diagcat(*([Jh] * (n_var + 1))),
                           ca.jacobian(rhs, P)],
                          ["t", "x", "p", "out_f"], ["jac_f_t", "jac_f_x", "jac_f_p"])
        name_tag = f"{name}_bd"
    else:
        jac = ode.jacobian()
        name_tag = name
    built = compile_functions([ode, jac], prefix=f"{_c_name(system.name)}_{name_tag}",
                              compile=bool(getattr(system, "compiled", True)))
    return built.functions[name]


def _scaled_ode_mx(system) -> ca.Function:
    """``_scaled_ode`` of a plain MX system, calling the System's compiled ``rhs``/``jac_x``.

    Differentiating (and compiling) the substituted MX graph by CasADi's AD gives a Jacobian
    of h f(t0 + σh, x, p) in σ, x and [p; t0; h] costing ~9 ms per call for the 51-dof shell,
    against 1.3 ms for the System's ``jac_x`` (assembled from the polynomial tables); CVODES
    calls it at every Newton matrix update and only uses the x block. Here the ODE is an MX
    Function calling the compiled ``rhs`` with a ``custom_jacobian`` whose x block is
    ``h jac_x(t0 + σh, x, p)``; that Jacobian is inlined, so the integrator's Newton matrix
    function (``jacF``) keeps only the ``jac_x`` call. The σ and [p; t0; h] blocks stay exact
    (∂f/∂t by AD in CasADi's in-memory virtual machine, ``jac_p`` compiled) for anything that
    asks for sensitivities.

    The System's library carries the Jacobian pattern of its compiled ``rhs``
    (``compile_functions(with_jac_sparsity=)``), so jacF has the pattern of ∂f/∂x and CVODES
    factorizes it sparse (102-state shell: 2.8k nonzeros, 0.15 ms per factorization against
    0.74 ms dense). A library without the pattern (the in-memory fallback, or an external
    built elsewhere) gives a dense jacF, seeded with all nx directions in one sweep (see
    ``Integrator._function``): same results, slower factorizations.
    """
    n, n_p = system.n_states, system.n_params
    rhs, jac_x, jac_p = (system.functions[k] for k in ("rhs", "jac_x", "jac_p"))
    f_t = ca.Function("dyn_dfdt", [system.t, system.x, system.p],
                      [ca.jacobian(system.f_expr, system.t)], ["t", "x", "p"], ["f_t"])
    tau, x, P = ca.MX.sym("tau"), ca.MX.sym("x", n), ca.MX.sym("p", n_p + 2)
    p, t0, h = P[:n_p], P[n_p], P[n_p + 1]
    t = t0 + tau * h
    out_f = ca.MX.sym("out_f", ca.Sparsity(n, 1))
    ft = f_t(t, x, p)
    jac = ca.Function("jac_dyn_ode", [tau, x, P, out_f],
                      [h * h * ft, h * jac_x(t, x, p),
                       ca.horzcat(h * jac_p(t, x, p), h * ft, rhs(t, x, p) + h * tau * ft)],
                      ["t", "x", "p", "out_f"], ["jac_f_t", "jac_f_x", "jac_f_p"],
                      {"always_inline": True})
    return ca.Function("dyn_ode", [tau, x, P], [h * rhs(t, x, p)], ["t", "x", "p"], ["f"],
                       {"custom_jacobian": jac, "jac_penalty": 0, "never_inline": True})


def _scaled_ode_mx_var(system, n_var: int) -> ca.Function:
    """``_scaled_ode`` of a variational MX system: ``h [f; vec(jac_x(t, x, p) Φ)]`` calling the
    System's compiled ``rhs`` and ``jac_x`` (one call each per evaluation), t = t0 + σh.

    CasADi AD of the MX graph (f_x by AD, then the Jacobian of f_x Φ: second derivatives) is
    never formed. The custom Jacobian's x block is the block-diagonal Newton matrix
    diag(h jac_x, ..., h jac_x) (n_var + 1 blocks, one ``jac_x`` call) that large SX
    variational systems already get (see :func:`_scaled_ode`): the omitted ∂(f_x Φ)/∂x only
    slows the Newton iteration, never changes the solution. Its pattern is block-diagonal
    with dense n × n blocks (the compiled call carries no sparsity within a block):
    (n_var + 1)·n² nonzeros, no coupling between the blocks for the sparse direct solver.

    The σ and [p; t0; h] blocks are exact in the f rows (as in :func:`_scaled_ode_mx`); in the
    Φ rows they would need second derivatives and are NaN: CVODES' forward integration never
    uses them, and a parametric sensitivity of a variational MX integration shows NaN
    instead of silently wrong numbers.
    """
    n, n_p = system.n_states, system.n_params
    nx = n * (1 + n_var)
    rhs, jac_x, jac_p = (system.functions[k] for k in ("rhs", "jac_x", "jac_p"))
    f_t = ca.Function("dyn_dfdt", [system.t, system.x, system.p],
                      [ca.jacobian(system.f_expr, system.t)], ["t", "x", "p"], ["f_t"])
    tau, X, P = ca.MX.sym("tau"), ca.MX.sym("x", nx), ca.MX.sym("p", n_p + 2)
    x, phi = X[:n], ca.reshape(X[n:], n, n_var)
    p, t0, h = P[:n_p], P[n_p], P[n_p + 1]
    t = t0 + tau * h
    name = f"dyn_var{n_var}"
    out_f = ca.MX.sym("out_f", ca.Sparsity(nx, 1))
    ft = f_t(t, x, p)
    Jh = h * jac_x(t, x, p)
    nan_t = ca.MX(ca.DM.nan(n * n_var, 1))
    nan_p = ca.MX(ca.DM.nan(n * n_var, n_p + 2))
    jac = ca.Function(f"jac_{name}", [tau, X, P, out_f],
                      [ca.vertcat(h * h * ft, nan_t), ca.diagcat(*([Jh] * (n_var + 1))),
                       ca.vertcat(ca.horzcat(h * jac_p(t, x, p), h * ft,
                                             rhs(t, x, p) + h * tau * ft), nan_p)],
                      ["t", "x", "p", "out_f"], ["jac_f_t", "jac_f_x", "jac_f_p"],
                      {"always_inline": True})
    J = jac_x(t, x, p)
    f = h * ca.vertcat(rhs(t, x, p), ca.vec(ca.mtimes(J, phi)))
    return ca.Function(name, [tau, X, P], [f], ["t", "x", "p"], ["f"],
                       {"custom_jacobian": jac, "jac_penalty": 0, "never_inline": True})

