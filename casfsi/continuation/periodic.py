"""Starting orbits, branch switching for periodic orbits and the frequency-response driver.

Starting orbits: from rest (forced systems at zero forcing amplitude), from a harmonic guess,
from a simulation (CVODES, last period sampled), from a Hopf point of an equilibrium branch
(small circle along the critical eigenvector, period 2π/ω), and from a switched branch.
Switching: at a period doubling (PD) onto the period-doubled branch on a doubled mesh (the
orbit traversed twice plus the PD eigenfunction, with period multiple 2k for forced systems)
and at a branch point (BP) through :func:`casfsi.continuation.core.switch_branch`.
"""
from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass

import casadi as ca
import numpy as np

from . import floquet
from .branch import PointKind
from .collocation import PeriodicProblem, is_mx
from .core import ContinuationSettings, continue_branch, switch_branch


# ---------------------------------------------------------------------------- starting orbits
def orbit_from_rest(problem: PeriodicProblem, x_rest=None) -> np.ndarray:
    """Constant orbit x(τ) = x_rest (the unforced rest state; zeros by default)."""
    x_rest = np.zeros(problem.nx) if x_rest is None else np.asarray(x_rest, float)
    if x_rest.shape != (problem.nx,):
        raise ValueError(f"x_rest must have {problem.nx} entries, got {x_rest.shape}")
    u = np.tile(x_rest, problem.nnodes)
    return u if problem.forced else np.append(u, 1.0)


def orbit_from_simulation(problem: PeriodicProblem, lam, x0, periods: int = 100,
                          T: float | None = None, tol: float = 1e-10) -> np.ndarray:
    """u from a CVODES simulation: ``periods`` periods from x0, the last one sampled.

    Parameters
    ----------
    problem : PeriodicProblem
    lam : float, continuation parameter value
    x0 : array (nx,), initial state at t = 0
    periods : int, number of periods integrated (transient + the sampled one)
    T : float, period (s); required for autonomous systems, k·2π/Ω for forced ones
    tol : float, CVODES tolerances
    """
    if int(periods) < 1:
        raise ValueError(f"periods must be >= 1, got {periods}")
    sys_ = problem.system
    T = problem.period(np.zeros(problem.n), lam) if problem.forced else T
    if T is None or not T > 0:
        raise ValueError("autonomous orbit: give the period T > 0")
    S = ca.MX if is_mx(sys_) else ca.SX  # MX systems: the rhs stays a call node
    x, t = S.sym("x", sys_.n_states), S.sym("t")
    p = S.sym("p", sys_.n_params)
    ode = sys_.symbolic_functions["rhs"](t, x, p)
    dae = {"x": x, "p": p, "t": t, "ode": ode}
    tau = np.append(problem.node_times()[:-1], 1.0)
    grid = [(periods - 1) * T + T * s for s in tau]
    t_start = (periods - 1) * T
    opts = {"abstol": tol, "reltol": tol, "max_num_steps": 10 ** 6}
    x_start = np.asarray(x0, float)
    from ..dynamics.integrate import call_interruptible   # Ctrl-C: KeyboardInterrupt
    if periods > 1:
        F0 = ca.integrator("transient", "cvodes", dae, 0.0, t_start, opts)
        x_start = np.asarray(call_interruptible(F0, x0=x_start, p=problem.params(lam))["xf"]
                             ).ravel()
    F1 = ca.integrator("sample", "cvodes", dae, t_start, grid[1:], opts)
    xs = np.asarray(call_interruptible(F1, x0=x_start, p=problem.params(lam))["xf"]).T
    X = np.vstack([x_start, xs])
    X[-1] = X[0]
    u = X.ravel()
    if not problem.forced:
        u = np.append(u, T)
        problem.set_reference(u)
    return u


def start_from_hopf(system, param: str, lam: float, x_eq, omega: float, eigenvector,
                    amplitude: float = 1e-3, ntst: int = 40, ncol: int = 4, **kwargs):
    """Start the periodic branch emanating from a Hopf point of an equilibrium branch.

    The start is the equilibrium as a constant orbit plus a small circle
    ``amplitude · Re(e^{2πiτ} v)`` (v the critical eigenvector, max |v| = 1), period 2π/ω; the
    phase-condition reference is the circle, and the tangent is the circle with dλ = 0, so the
    first correction fixes the orbit's size and solves for λ.

    Returns
    -------
    problem : PeriodicProblem, u0 : array, lam : float, tangent : array (n+1,)
    """
    if not omega > 0:
        raise ValueError(f"omega must be > 0 rad/s, got {omega}")
    if system.is_forced:
        raise ValueError("start_from_hopf needs an autonomous system")
    prob = PeriodicProblem(system, param, ntst, ncol, **kwargs)
    v = np.asarray(eigenvector, complex).reshape(-1)
    v = v / v[np.argmax(np.abs(v))]
    tau = prob.node_times()
    circle = np.real(np.exp(2j * np.pi * tau)[:, None] * v[None, :])
    x_eq = np.asarray(x_eq, float).reshape(-1)[:prob.nx]
    T = 2 * np.pi / omega
    u0 = np.append((x_eq[None, :] + amplitude * circle).ravel(), T)
    prob.set_reference(u0)
    tangent = np.append(np.append(circle.ravel(), 0.0), 0.0)
    return prob, u0, float(lam), tangent


def hopf_start_from_point(system, hb, amplitude: float = 1e-3, param: str | None = None,
                          ntst: int = 40, ncol: int = 4, **kwargs):
    """:func:`start_from_hopf` from an HB SpecialPoint (``data["omega"]``, ``["eigenvector"]``)."""
    if hb.kind is not PointKind.HB:
        raise ValueError(f"need an HB special point, got {hb.kind.value}")
    pt = hb.point
    param = param or getattr(getattr(hb, "problem", None), "param", None)
    if param is None:
        raise ValueError("give param= (the continuation parameter of the equilibrium branch)")
    return start_from_hopf(system, param, pt.lam, pt.u, hb.data["omega"], hb.data["eigenvector"],
                           amplitude, ntst, ncol, **kwargs)


# ---------------------------------------------------------------------------- switching
def doubled_problem(problem: PeriodicProblem) -> PeriodicProblem:
    """The same problem on the doubled period (mesh repeated twice, period multiple 2k)."""
    mesh = np.concatenate([0.5 * problem.mesh[:-1], 0.5 + 0.5 * problem.mesh])
    new = PeriodicProblem(problem.system, problem.param, 2 * problem.ntst, problem.ncol,
                          period_multiple=2 * problem.k if problem.forced else problem.k,
                          params=problem.base_params, nodes=problem.nodes, mesh=mesh,
                          compile=problem._compile, floquet_method=problem.floquet_method,
                          floquet_tol=problem.floquet_tol, adapt_every=problem.adapt_every)
    return new


#: Default size of the period-2 starting perturbation relative to the orbit's scale
#: max(‖x‖_∞, state scale) (see :func:`period_doubled_start`).
PD_RELATIVE_AMPLITUDE = 0.01


def state_scale(system) -> float:
    """Natural size of the state variables, the floor of relative perturbations.

    ``system.meta["state_scale"]`` when set; for a System built from a plate or shell case,
    the wall thickness ``case.structure.h`` (m: the coordinates are displacement amplitudes,
    and h is the scale of the nonlinearity); otherwise 1 (dimensionless systems).
    """
    val = system.meta.get("state_scale") if isinstance(system.meta, dict) else None
    if val is None:
        val = system.state_scale        # System.state_scale: h (m) for plate/shell cases
    val = 1.0 if val is None else float(val)
    if not val > 0:
        raise ValueError(f"state scale must be > 0, got {val}")
    return val


def period_doubled_start(problem: PeriodicProblem, u, lam, eigenvector=None,
                         amplitude: float | None = None,
                         relative: float = PD_RELATIVE_AMPLITUDE):
    """Start of the period-doubled branch at a PD point (u, λ) of ``problem``.

    Returns (problem2, u0, tangent): the doubled problem, the orbit traversed twice plus
    δ times the doubled PD eigenfunction ψ (ψ = φ on the first period, −φ on the second,
    max |ψ| = 1), and the tangent (ψ, 0).

    Parameters
    ----------
    amplitude : float or None, δ in state units; None (default): δ = ``relative`` ·
        max(‖x‖_∞, :func:`state_scale`), with ‖x‖_∞ the largest node value of the orbit, so
        that the start scales with the orbit (and with the wall thickness h for a trivial
        orbit of a plate or shell case: δ = 0.01 h by default; for systems without a state
        scale this is the former rule 0.01·max(1, ‖x‖_∞))
    relative : float, the fraction used when ``amplitude`` is None (default 0.01)
    """
    if amplitude is None:
        if not relative > 0:
            raise ValueError(f"relative must be > 0, got {relative}")
    elif not amplitude > 0:
        raise ValueError(f"amplitude must be > 0 (state units), got {amplitude}")
    if eigenvector is None:
        eigenvector, _ = floquet.eigenfunction(problem.blocks(u, lam), problem.nx, -1.0)
    phi = np.asarray(eigenvector, float).reshape(problem.nnodes, problem.nx)
    X = problem.states(u)
    prob2 = doubled_problem(problem)
    X2 = np.vstack([X[:-1], X])
    psi = np.vstack([phi[:-1], -phi])
    psi[-1] = psi[0]  # exact periodicity of the doubled eigenfunction
    psi = psi / np.max(np.abs(psi))
    if amplitude is None:
        amplitude = relative * max(float(np.max(np.abs(X))), state_scale(problem.system))
    u0 = (X2 + amplitude * psi).ravel()
    t_u = psi.ravel()
    if not problem.forced:
        u0 = np.append(u0, 2.0 * u[-1])
        prob2.set_reference(np.append(X2.ravel(), 2.0 * u[-1]))
        t_u = np.append(t_u, 0.0)
    return prob2, u0, np.append(t_u, 0.0)


def switch_period_doubling(branch, special_point, settings: ContinuationSettings | None = None,
                           amplitude: float | None = None, problem: PeriodicProblem | None = None,
                           relative: float = PD_RELATIVE_AMPLITUDE, checkpoint=None):
    """Follow the period-doubled branch from a PD special point; returns the new Branch.

    The start is the PD orbit traversed twice plus a perturbation along the doubled PD
    eigenfunction of size ``amplitude`` (state units) or, by default, ``relative`` times
    max(‖orbit‖_∞, :func:`state_scale`) (see :func:`period_doubled_start`). ``checkpoint``:
    a :class:`casfsi.continuation.checkpoint.Checkpointing` (chunks saved, resumable).
    """
    if special_point.kind is not PointKind.PD:
        raise ValueError(f"switch_period_doubling needs a PD point, got "
                         f"{special_point.kind.value}")
    problem = _live_problem(branch, problem)
    settings = inherit_bounds(branch, settings)
    pt = special_point.point
    ev = special_point.data.get("eigenvector")
    prob2, u0, tangent = period_doubled_start(problem, pt.u, pt.lam, ev, amplitude, relative)
    settings = dataclasses.replace(settings, ds=abs(settings.ds), direction=1)
    from .checkpoint import run_checkpointed
    return run_checkpointed(checkpoint, prob2, u0, pt.lam, settings, tangent=tangent)


def inherit_bounds(branch, settings: ContinuationSettings | None) -> ContinuationSettings:
    """Settings of a branch switched from ``branch``: ``settings`` (default the parent's),
    with the parent's parameter bounds [lam_min, lam_max] unless ``settings`` gives its own
    (at least one finite bound). Without this a switched run with fresh settings ran
    unbounded (e.g. 242 points and 36 PDs instead of one period-2 branch in the Ω range)."""
    parent = getattr(branch, "settings", None)
    if settings is None:
        return parent if parent is not None else ContinuationSettings()
    if parent is not None and math.isinf(settings.lam_min) and math.isinf(settings.lam_max):
        return dataclasses.replace(settings, lam_min=parent.lam_min, lam_max=parent.lam_max)
    return settings


def live_problem(branch) -> PeriodicProblem | None:
    """The PeriodicProblem that computed ``branch`` (None after ``Branch.load``)."""
    live = getattr(branch, "problem", None)
    return live if isinstance(live, PeriodicProblem) else None


def _live_problem(branch, problem):
    """The problem object that computed ``branch`` (or ``problem`` when given)."""
    if problem is not None:
        return problem
    live = live_problem(branch)
    if live is None:
        raise ValueError("this branch has no live PeriodicProblem (loaded from file?): "
                         "pass problem=")
    return live


def switch(branch, special_point, settings=None, **kwargs):
    """Follow the branch emanating from a PD (period doubling) or BP special point."""
    if special_point.kind is PointKind.PD:
        return switch_period_doubling(branch, special_point, settings, **kwargs)
    if special_point.kind is PointKind.BP:
        settings = inherit_bounds(branch, settings)
        new = switch_branch(branch, special_point, settings,
                            problem=_live_problem(branch, kwargs.get("problem")))
        return new
    raise ValueError(f"no branch switching at {special_point.kind.value} points "
                     f"(PD and BP only)")


# ---------------------------------------------------------------------------- frequency response
@dataclass
class FrequencyResponse:
    """Result of :func:`frequency_response`.

    Attributes
    ----------
    ramp : Branch, continuation of the forcing amplitude from 0 at Ω = omega_from
    branch : Branch, continuation in Ω from omega_from towards omega_to
    problem : PeriodicProblem of the Ω branch
    build_s : float, one-time build time of the collocation kernels (s)
    """
    ramp: object
    branch: object
    problem: PeriodicProblem
    build_s: float


def frequency_response(system, omega_from: float, omega_to: float, *, amplitude_param: str = "F",
                       amplitude: float | None = None, x_rest=None, ntst: int = 40,
                       ncol: int = 4, settings: ContinuationSettings | None = None,
                       ramp_settings: ContinuationSettings | None = None, params=None,
                       period_multiple: int = 1, param: str | None = None,
                       ramp_checkpoint=None, **problem_kwargs) -> FrequencyResponse:
    """Frequency response of a forced system, started from rest.

    At Ω = ``omega_from`` the rest state (x_rest, zeros by default) is a periodic orbit for
    zero forcing; the amplitude parameter is continued from 0 to ``amplitude`` (default: its
    value in ``params``/the defaults), then Ω from ``omega_from`` to ``omega_to`` (decreasing
    when omega_from > omega_to). Both runs use the same compiled kernels. With ``param`` any
    other parameter is continued instead of Ω (from ``omega_from`` to ``omega_to``, its
    values), the forcing frequency staying at its value in ``params``.

    Bounds: the Ω run stays in [omega_from, omega_to] intersected with the finite
    ``settings.lam_min``/``lam_max`` the user gave (ValueError when omega_from lies outside
    them); the ramp's bounds are those of the amplitude ([−|A| − 1, A]: the settings' λ
    bounds, which are of Ω, are replaced there, and the ramp branch's warnings say so).
    ``ramp_checkpoint``: a :class:`casfsi.continuation.checkpoint.Checkpointing` of the ramp.
    """
    if not system.is_forced:
        raise ValueError("frequency_response needs a forced system (forcing_parameter set)")
    om = system.forcing_parameter if param is None else param
    if om == amplitude_param:
        raise ValueError(f"the continuation parameter {om!r} is the ramped amplitude")
    base = system.params(params) if isinstance(params, dict) else \
        np.array(system.defaults if params is None else params, float)
    ia = system.param_index(amplitude_param)
    target = float(base[ia] if amplitude is None else amplitude)
    base[system.param_index(om)] = omega_from
    t0 = time.perf_counter()
    ramp_prob = PeriodicProblem(system, amplitude_param, ntst, ncol, params=base,
                                period_multiple=period_multiple, **problem_kwargs)
    build_s = time.perf_counter() - t0
    settings = settings or ContinuationSettings(ds=0.01, ds_max=0.05, max_steps=2000)
    ramp_settings = ramp_settings or dataclasses.replace(
        settings, detect=frozenset(), lam_min=-abs(target) - 1.0, lam_max=target,
        direction=1 if target >= 0 else -1, ds=min(abs(settings.ds), abs(target) / 4 or 0.01),
        stop_at=frozenset(), max_steps=max(200, settings.max_steps))
    if target >= 0:
        ramp_settings = dataclasses.replace(ramp_settings, lam_max=target)
    _run_bounds(settings, omega_from, omega_to, om)  # bad bounds fail before any work
    u0 = orbit_from_rest(ramp_prob, x_rest)
    _warn_if_unstable_rest(system, ramp_prob.states(u0)[0], ramp_prob.params(0.0))
    from .checkpoint import run_checkpointed
    ramp = run_checkpointed(ramp_checkpoint, ramp_prob, u0, 0.0, ramp_settings) \
        if target != 0 else None
    if ramp is not None and (math.isfinite(settings.lam_min) or math.isfinite(settings.lam_max)):
        ramp.warnings.append(f"ramp of {amplitude_param}: the settings' bounds [lam_min, lam_max]"
                             f" = [{settings.lam_min:g}, {settings.lam_max:g}] (of {om}) "
                             f"replaced by [{ramp_settings.lam_min:g}, "
                             f"{ramp_settings.lam_max:g}] (of {amplitude_param})")
    if ramp is not None and ramp.status not in ("left_range",):
        return FrequencyResponse(ramp, None, ramp_prob, build_s)
    u_start = u0 if ramp is None else _point_at(ramp_prob, ramp, target)
    base[ia] = target
    prob = ramp_prob.with_mesh(param=om, params=base)
    prob.mesh = ramp_prob.mesh.copy()
    direction = 1 if omega_to >= omega_from else -1
    lo, hi = _run_bounds(settings, omega_from, omega_to, om)
    s2 = dataclasses.replace(settings, direction=direction, lam_min=lo, lam_max=hi)
    branch = continue_branch(prob, u_start, omega_from, s2)
    return FrequencyResponse(ramp, branch, prob, build_s)


def _warn_if_unstable_rest(system, x_rest, p, max_dense: int = 400):
    """Warn (RuntimeWarning) when the start of a forced response at zero forcing is an unstable
    equilibrium (e.g. the twin well's saddle x = 0 when ``x_rest`` is forgotten): the branch
    would then follow orbits around it without a word. Dense eigenvalues of ∂f/∂x at x_rest
    (``eigen_stability``), systems up to ``max_dense`` states."""
    import warnings

    from .equilibria import eigen_stability
    if system.n_states > max_dense:
        return
    st = eigen_stability(np.linalg.eigvals(np.asarray(system.dfdx(0.0, x_rest, p), float)))
    if st.n_unstable:
        lead = st.values[np.argmax(st.values.real)]
        warnings.warn(f"frequency_response: the rest state x_rest (zero forcing) is an unstable "
                      f"equilibrium ({st.n_unstable} eigenvalue(s) with Re > 0, largest "
                      f"{lead.real:.3g} 1/s): the branch starts from orbits around it; give "
                      f"x_rest= a stable equilibrium (the twin well: x = ±1)", RuntimeWarning,
                      stacklevel=3)


def _run_bounds(settings, omega_from, omega_to, name):
    """[lo, hi] of the frequency run: [omega_from, omega_to] within the user's bounds."""
    lo, hi = sorted([float(omega_from), float(omega_to)])
    lo, hi = max(lo, settings.lam_min), min(hi, settings.lam_max)
    if not settings.lam_min <= omega_from <= settings.lam_max or not lo < hi:
        raise ValueError(f"settings.lam_min/lam_max = [{settings.lam_min:g}, "
                         f"{settings.lam_max:g}] exclude the start {name}={omega_from:g} of "
                         f"the run to {omega_to:g}")
    return lo, hi


def _point_at(problem, ramp, target):
    """u at λ = target at the end of a ramp (the last point overshoots: Newton back)."""
    from .collocation import newton
    last = ramp.points[-1]
    if abs(last.lam - target) < 1e-12:
        return last.u
    u, ok, _ = newton(problem, last.u, target)
    if not ok:
        raise RuntimeError(f"could not correct the ramp end onto {problem.param}={target}")
    return u
