"""Design against resonance: K collocated periodic orbits and the design variables in one NLP.

The forced periodic orbits of a :class:`~casfsi.System` at forcing frequencies Ω_1..Ω_K are
unknowns of one IPOPT problem together with the design variables d (an optimal-control
problem): each orbit satisfies the collocation equations of
:class:`~casfsi.continuation.collocation.PeriodicProblem` (the same Gauss–Legendre residual
kernels, :meth:`~casfsi.continuation.collocation.PeriodicProblem.residual_expr`, with d and Ω
symbolic). The response measure is a linear functional a(x) = c·x of the state (a state label
such as ``"x"`` or ``"w1,0"``, or a linear observable such as ``"w/h@x=0.09,th=0"``), its
amplitude the max over the period of |a|.

* **Band orbits** (Ω_k fixed): the amplitude is the max of ±a over the collocation nodes, in
  epigraph form (ε ≥ ±a(x_k,node) for every node: smooth constraints). Node maxima
  underestimate the continuous maximum by the mesh error; the reports give both. With
  ``measure="half-range"`` the amplitude is the oscillating part (max a − min a)/2 (the mean
  deflection under the mean load excluded), with two epigraph variables hi_k ≥ a ≥ lo_k.
* **Peak orbit** (Ω free in a range): *the peak of the frequency response* is the maximum of
  the amplitude along the response curve, A* = max_Ω max_t |a(x(t; Ω))| — located exactly by
  first-order conditions inside the NLP: the orbit's time origin is shifted by an unknown σ
  (y(τ) = x(τ + σ), :meth:`~PeriodicProblem.residual_expr`) so that the extremum of a sits at
  τ = 0 (d a/dt(0) = c·f(σT, y(0)) = 0), and A(Ω) = |a(y(0))| is stationary in Ω along the
  branch: with G(y, σ; Ω, d) = 0 the orbit equations and the phase condition, the tangent
  (v, v_σ) solves G_(y,σ) (v, v_σ) = −G_Ω and c·v(0) = 0. A start near the peak (from a
  continuation run) selects the maximum.

Objectives: ``"amplitude"`` (minimize the largest amplitude over all orbits, epigraph ε) or
``("minimize" | "maximize", design name)`` with ``max_amplitude`` a bound on every orbit's
amplitude. Further constraints (compliance window, minimum natural frequency) plug in as
objects with ``add_to(nlp, params_of)`` (see :mod:`casfsi.optimize.static`).

Exact derivatives of the amplitudes with respect to d at fixed d
(:meth:`ResonanceDesign.amplitude_gradient`) follow from the implicit-function theorem on the
same equations; :func:`peak_by_continuation` computes the peak by an independent route
(continuation in Ω, then Brent on Ω over Newton re-solves, the max over the period polished on
the collocation polynomials) for checks and for bisection (:func:`design_by_bisection`).
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import casadi as ca
import numpy as np
import scipy.sparse as sp
from scipy.optimize import brentq, minimize_scalar
from scipy.sparse.linalg import spsolve

from ..continuation.collocation import PeriodicProblem, newton
from ..continuation.newton import joint_evaluation, newton_solve, sparse_lu
from .nlp import NLPBuilder, SolveOutcome
from .variables import as_design


# ---------------------------------------------------------------------------- the response measure
def amplitude_row(system, name: str) -> np.ndarray:
    """c (n_states,) with a(x) = c·x: a state label or a linear observable of the System.

    Raises ValueError for an unknown name or an observable that is not linear in x.
    """
    if name in system.labels:
        c = np.zeros(system.n_states)
        c[system.state_index(name)] = 1.0
        return c
    if name not in system.observables:
        raise ValueError(f"amplitude: {name!r} is neither a state label nor an observable; "
                         f"states {list(system.labels)[:6]}..., observables "
                         f"{list(system.observables)}")
    fn = ca.Function("obs", [system.x], [ca.jacobian(system.observables[name], system.x)])
    c = np.asarray(fn(np.zeros(system.n_states))).ravel()
    x = np.random.default_rng(1).normal(size=system.n_states)
    val = float(ca.Function("o", [system.x], [system.observables[name]])(x))
    if abs(val - c @ x) > 1e-9 * (1.0 + abs(val)):
        raise ValueError(f"amplitude: observable {name!r} is not linear in the state")
    return c


# ---------------------------------------------------------------------------- orbits
@dataclass
class Orbit:
    """One orbit of the NLP: fixed ``omega`` (rad/s) or a peak orbit (omega None, range)."""
    omega: float | None
    u: np.ndarray
    sign: float = 1.0
    sigma: float = 0.0
    omega_range: tuple = (None, None)
    peak_omega: float | None = None

    @property
    def is_peak(self) -> bool:
        return self.omega is None


@dataclass
class DesignResult(SolveOutcome):
    """Result of :meth:`ResonanceDesign.solve` (JSON: :meth:`summary`); ``orbits`` the
    optimized orbits' unknown vectors."""
    design: dict = None
    design_start: dict = None
    amplitudes: list = None
    amplitudes_start: list = None
    objective: float = None
    constraints: dict = None
    orbits: list = field(default_factory=list)

    def summary(self) -> dict:
        out = {k: getattr(self, k) for k in ("design", "design_start", "amplitudes",
                                              "amplitudes_start", "objective", "constraints")}
        return {**out, **self.outcome()}


class ResonanceDesign:
    """Design variables and K collocated forced orbits in one NLP (see the module docstring).

    Parameters
    ----------
    system : forced System (``forcing_parameter`` Ω, rad/s)
    design : design variables (:func:`casfsi.optimize.variables.as_design`: names, a
        mapping name -> bounds, DesignVariable s; default ``system.design``)
    amplitude : state label or linear observable whose max-over-period |·| is the response
    omegas : fixed forcing frequencies Ω_k of the band orbits, rad/s
    peak : None, or (Ω_lo, Ω_hi): add the peak orbit with Ω free in that range
    ntst, ncol : collocation mesh of every orbit (state them: the amplitude converges with
        them; the mesh error is reported by the dense re-evaluation)
    params : base parameter vector or {name: value} (default the System defaults)
    measure : "max" (max over the period of |a|, the JSON amplitude convention) or
        "half-range" ((max a − min a)/2, band orbits only)
    """

    def __init__(self, system, design=None, amplitude: str = "x", *, omegas=(), peak=None,
                 ntst: int = 40, ncol: int = 4, params=None, compile: bool = True,
                 measure: str = "max"):
        if measure not in ("max", "half-range"):
            raise ValueError(f"measure: 'max' or 'half-range', got {measure!r}")
        if measure == "half-range" and peak is not None:
            raise ValueError("measure 'half-range' is for band orbits; the peak orbit uses 'max'")
        self.measure = measure
        if not system.is_forced:
            raise ValueError("ResonanceDesign needs a forced System (forcing_parameter set)")
        self.system = system
        self.design = as_design(system, design)
        if not self.design:
            raise ValueError("no design variables: declare some ([design] table, design=)")
        self.c = amplitude_row(system, amplitude)
        self.amplitude = amplitude
        base = system.params(params) if isinstance(params, dict) else \
            np.array(system.defaults if params is None else params, float)
        self.omega_name = system.forcing_parameter
        self.prob = PeriodicProblem(system, self.omega_name, ntst, ncol, params=base,
                                    compile=compile)
        self.base = self.prob.base_params.copy()
        self.idesign = [system.param_index(dv.name) for dv in self.design]
        self.iomega = system.param_index(self.omega_name)
        self.omegas = [float(w) for w in omegas]
        self.peak = None if peak is None else (float(peak[0]), float(peak[1]))
        self.orbits: list[Orbit] = []
        self.constraints: list = []

    # ------------------------------------------------------------------ parameters
    def design_values(self, params=None) -> np.ndarray:
        p = self.base if params is None else params
        return np.array([p[i] for i in self.idesign])

    def params_with(self, d, omega=None) -> np.ndarray:
        """Numeric parameter vector with design values ``d`` and Ω."""
        p = self.base.copy()
        p[self.idesign] = d
        if omega is not None:
            p[self.iomega] = omega
        return p

    def params_expr(self, d, omega):
        """MX parameter vector with design values d (MX) and Ω (MX or number)."""
        p = ca.MX(ca.DM(self.base))
        for k, i in enumerate(self.idesign):
            p[i] = d[k]
        p[self.iomega] = omega
        return p

    # ------------------------------------------------------------------ starting orbits
    def start(self, branch=None, x_rest=None, amplitude_param: str | None = None,
              settings=None):
        """Starting orbits at the current design: from a continuation ``branch`` of this
        problem's mesh (a frequency response in Ω, warm start), else by a fresh
        :func:`~casfsi.continuation.periodic.frequency_response` over the band when
        ``amplitude_param`` is given, else by Newton from the constant orbit ``x_rest``.
        """
        lo = min(self.omegas + ([self.peak[0]] if self.peak else []))
        hi = max(self.omegas + ([self.peak[1]] if self.peak else []))
        if branch is None and amplitude_param is not None:
            from ..continuation.core import ContinuationSettings
            from ..continuation.periodic import frequency_response
            st = settings or ContinuationSettings(ds=0.01, ds_max=0.02, max_steps=4000,
                                                  detect=frozenset())
            span = hi - lo
            fr = frequency_response(self.system, lo - 0.05 * span, hi + 0.05 * span,
                                    amplitude_param=amplitude_param, ntst=self.prob.ntst,
                                    ncol=self.prob.ncol, settings=st, params=self.base,
                                    x_rest=x_rest)
            branch = fr.branch
        points = []
        if branch is not None:
            points = [(float(pt.lam), np.asarray(pt.u, float)) for pt in branch.points
                      if np.asarray(pt.u).size == self.prob.n]
            if not points:
                raise ValueError("warm start: the branch's orbits do not match this mesh "
                                 f"(n = {self.prob.n}); use the same ntst, ncol")
        self.orbits = [self._orbit_at(w, points, x_rest) for w in self.omegas]
        if self.peak is not None:
            self.orbits.append(self._peak_start(points, x_rest))
        return self.orbits

    def _amp(self, u):
        a = self.prob.states(u) @ self.c
        if self.measure == "half-range":
            return float(0.5 * (np.max(a) - np.min(a)))
        return float(np.max(np.abs(a)))

    def _orbit_at(self, omega, points, x_rest):
        """The largest-amplitude orbit at Ω among the branch points bracketing Ω, corrected."""
        cands = []
        for (l0, u0), (l1, u1) in zip(points[:-1], points[1:]):
            if min(l0, l1) <= omega <= max(l0, l1):
                cands.append(u0 if abs(l0 - omega) <= abs(l1 - omega) else u1)
        if not cands:
            cands = [np.tile(np.zeros(self.prob.nx) if x_rest is None else x_rest,
                             self.prob.nnodes)]
        best = None
        for u0 in cands:
            u, ok, _ = newton(self.prob, u0, omega, tol=1e-10, max_iter=30)
            if ok and (best is None or self._amp(u) > self._amp(best)):
                best = u
        if best is None:
            raise RuntimeError(f"no converged starting orbit at Ω = {omega:g}: give a warm "
                               f"start (a continuation branch over the band)")
        return Orbit(omega, best, sign=1.0)

    def _peak_start(self, points, x_rest):
        """Peak orbit start: Brent on Ω near the largest-amplitude branch point, then the
        orbit shifted so that the extremum of a sits at τ = 0."""
        lo, hi = self.peak
        inside = [(l, u) for l, u in points if lo <= l <= hi]
        if not inside:
            grid = np.linspace(lo, hi, 9)
            inside = [(w, self._orbit_at(w, points, x_rest).u) for w in grid]
        k = int(np.argmax([self._amp(u) for _, u in inside]))
        lam, u = inside[k]
        w_pk, u_pk = locate_peak(self.prob, self.c, u, lam, (lo, hi), points=inside, index=k)
        tau_star, sign = _extremum_time(self.prob, self.c, u_pk)
        shifted = self._shift(u_pk, tau_star)
        return Orbit(None, shifted, sign=sign, sigma=tau_star, omega_range=(lo, hi),
                     peak_omega=w_pk)

    def _shift(self, u, s):
        """Node values of y(τ) = x(τ + s)."""
        X = self.prob.evaluate_orbit(u, np.mod(self.prob.node_times() + s, 1.0))
        X[-1] = X[0]
        return X.ravel()

    # ------------------------------------------------------------------ the NLP
    def _orbit_equations(self, nlp, k, orb, d):
        """Unknowns and constraints of orbit k; returns (node amplitudes ±a, peak a or None)."""
        prob, c = self.prob, ca.DM(self.c)
        scale = np.maximum(np.abs(prob.states(orb.u)).max(axis=0), 1e-12)
        S = np.tile(scale, prob.nnodes)
        ut = nlp.variable(f"orbit{k}", prob.n, orb.u / S)
        u = ut * ca.DM(S)
        if not orb.is_peak:
            p = self.params_expr(d, orb.omega)
            nlp.constrain(f"collocation{k}", prob.residual_expr(u, p) / _res_scale(prob, S))
            a = ca.mtimes(ca.reshape(u, prob.nx, prob.nnodes).T, c)
            return a, None
        lo, hi = orb.omega_range
        om = nlp.variable(f"omega{k}", 1, orb.peak_omega, lo, hi)
        sig = nlp.variable(f"sigma{k}", 1, orb.sigma)
        G = self._peak_G(u, sig, d, om)
        rs = ca.vertcat(_res_scale(prob, S), 1.0)
        nlp.constrain(f"collocation{k}", G / rs)
        # tangent in the scaled unknowns w̃ = (ũ, σ): G_w̃ ṽ + G_Ω = 0, v = S ṽ
        v0, vs0 = self._peak_tangent(orb)
        vt0 = np.append(v0 / S, vs0)
        vscale = max(float(np.max(np.abs(vt0))), 1e-12)
        vt = nlp.variable(f"tangent{k}", prob.n + 1, vt0 / vscale)
        tangent = ca.jtimes(G, ca.vertcat(ut, sig), vt) + ca.jacobian(G, om) / vscale
        nlp.constrain(f"tangent{k}", tangent / rs)
        nlp.constrain(f"stationarity{k}", ca.dot(c, ca.DM(S[:prob.nx]) * vt[:prob.nx])
                      / float(np.max(np.abs(self.c * S[:prob.nx]))))
        return None, orb.sign * ca.dot(c, u[:prob.nx])

    def _peak_G(self, u, sig, d, om):
        """Orbit equations of the shifted orbit and the extremum condition c·f(σT, y(0)) = 0."""
        prob = self.prob
        p = self.params_expr(d, om)
        R = prob.residual_expr(u, p, sig)
        T = 2 * math.pi / om
        f0 = self.system.symbolic_functions["rhs"](sig * T, u[:prob.nx], p)
        return ca.vertcat(R, ca.dot(ca.DM(self.c), f0))

    def _peak_tangent(self, orb, d=None):
        """Numeric tangent (v, v_σ) of the peak orbit family at the stored orbit."""
        u, sig, om, dd = (ca.MX.sym(n, m) for n, m in
                          (("u", self.prob.n), ("s", 1), ("om", 1), ("d", len(self.design))))
        G = self._peak_G(u, sig, dd, om)
        fn = ca.Function("GJ", [u, sig, om, dd],
                         [ca.jacobian(G, ca.vertcat(u, sig)), ca.jacobian(G, om)])
        Jw, Jo = fn(orb.u, orb.sigma, orb.peak_omega,
                    self.design_values() if d is None else d)
        sol = spsolve(sp.csc_matrix(_to_scipy(Jw)), -np.asarray(Jo.full()).ravel())
        return sol[:-1], sol[-1]

    def solve(self, objective="amplitude", *, max_amplitude=None, tol: float = 1e-10,
              max_iter: int = 200, hessian: str = "exact", print_level: int | None = None,
              expand: bool = False) -> DesignResult:
        """Solve the design NLP from the starting orbits (:meth:`start` first).

        objective : "amplitude" (min of the largest amplitude over the orbits) or
            ("minimize" | "maximize", design name)
        max_amplitude : bound on every orbit's amplitude (units of the response measure)
        expand : expand the NLP's MX graph to SX before solving (SX systems only): faster
            iterations, but the expansion itself costs minutes for large meshes (measured on
            the 12-state graft, ntst = 60, K = 3: 320 s to expand, then 35 s in IPOPT, against
            150 s in IPOPT unexpanded at ntst = 80)
        """
        if not self.orbits:
            raise ValueError("no starting orbits: call start() first")
        nlp = NLPBuilder()
        d0 = self.design_values()
        sc = np.array([dv.scale for dv in self.design])
        dt = nlp.variable("design", len(self.design), d0 / sc,
                          [dv.lower / dv.scale for dv in self.design],
                          [dv.upper / dv.scale for dv in self.design])
        d = dt * ca.DM(sc)
        amp_nodes, amp_peaks = [], []
        for k, orb in enumerate(self.orbits):
            a, apk = self._orbit_equations(nlp, k, orb, d)
            (amp_nodes if a is not None else amp_peaks).append(a if a is not None else apk)
        a_ref = max(self._start_amplitudes() or [1.0]) or 1.0
        if objective == "amplitude":
            eps = nlp.variable("epigraph", 1, 1.0, 0.0)
            f = eps
            bound = eps * a_ref
        else:
            kind, name = objective
            if kind not in ("minimize", "maximize") or name not in [dv.name for dv in self.design]:
                raise ValueError(f"objective: 'amplitude' or ('minimize'|'maximize', design "
                                 f"name), got {objective!r}")
            j = [dv.name for dv in self.design].index(name)
            f = dt[j] if kind == "minimize" else -dt[j]
            bound = None
        for k, a in enumerate(amp_nodes):
            if self.measure == "half-range":
                a0 = self.prob.states(self.orbits[k].u) @ self.c
                hi = nlp.variable(f"hi{k}", 1, np.max(a0) / a_ref) * a_ref
                lo = nlp.variable(f"lo{k}", 1, np.min(a0) / a_ref) * a_ref
                nlp.constrain(f"range_hi{k}", (a - hi) / a_ref, -np.inf, 0.0)
                nlp.constrain(f"range_lo{k}", (lo - a) / a_ref, -np.inf, 0.0)
                amp_peaks.append(0.5 * (hi - lo))      # treated like one amplitude below
                continue
            for sgn, nm in ((1.0, "max"), (-1.0, "min")):
                if bound is not None:
                    nlp.constrain(f"epigraph_{nm}{k}", (sgn * a - bound) / a_ref, -np.inf, 0.0)
                if max_amplitude is not None:
                    nlp.constrain(f"amplitude_{nm}{k}", sgn * a / a_ref, -np.inf,
                                  max_amplitude / a_ref)
        for k, a in enumerate(amp_peaks):
            if bound is not None:
                nlp.constrain(f"epigraph_peak{k}", (a - bound) / a_ref, -np.inf, 0.0)
            if max_amplitude is not None:
                nlp.constrain(f"amplitude_peak{k}", a / a_ref, -np.inf, max_amplitude / a_ref)
        for con in self.constraints:
            if getattr(con, "start_params", None) is None or \
                    not np.array_equal(con.start_params, self.base):
                con.prepare(self.base)
            con.add_to(nlp, lambda dd=d: self.params_expr(dd, self.base[self.iomega]))
        start_amps = self._start_amplitudes()
        res = nlp.solve(f, record=("design",), tol=tol, max_iter=max_iter, hessian=hessian,
                        print_level=print_level, options={"expand": bool(expand)})
        return self._result(nlp, res, d0, sc, start_amps)

    def _start_amplitudes(self):
        return [self._amp(o.u) if not o.is_peak else abs(float(self.c @ o.u[:self.prob.nx]))
                for o in self.orbits]

    def _result(self, nlp, res, d0, sc, start_amps) -> DesignResult:
        dval = nlp.value(res.x, "design") * sc
        names = [dv.name for dv in self.design]
        orbits, amps = [], []
        for k, orb in enumerate(self.orbits):
            S = np.tile(np.maximum(np.abs(self.prob.states(orb.u)).max(axis=0), 1e-12),
                        self.prob.nnodes)
            u = nlp.value(res.x, f"orbit{k}") * S
            om = orb.omega if not orb.is_peak else float(nlp.value(res.x, f"omega{k}")[0])
            entry = {"omega": om, "peak": orb.is_peak, "amplitude_nodes": self._amp(u),
                     "amplitude": dense_amplitude(self.prob, self.c, u, self.measure)}
            if orb.is_peak:
                entry["sigma"] = float(nlp.value(res.x, f"sigma{k}")[0])
                entry["amplitude_nodes"] = abs(float(self.c @ u[:self.prob.nx]))
            amps.append(entry)
            orbits.append(u)
        g = nlp.constraint_values(res.g)
        g0 = nlp.constraint_values(res.g_start)
        cons = {k: {"value": v.tolist(), "start": g0[k].tolist()} for k, v in g.items()
                if k.startswith(("compliance_percent", "min_frequency"))}
        feas = max((float(np.max(np.abs(v))) for k, v in g.items()
                    if k.startswith(("collocation", "tangent", "stationarity"))), default=0.0)
        cons["max_equation_residual_scaled"] = feas
        return DesignResult(**SolveOutcome.of(res, names, sc),
                            design=dict(zip(names, map(float, dval))),
                            design_start=dict(zip(names, map(float, d0))), amplitudes=amps,
                            amplitudes_start=start_amps, objective=res.f, constraints=cons,
                            orbits=orbits)

    # ------------------------------------------------------------------ band response
    def band_response(self, d, u, omega, omega_to, settings=None) -> dict:
        """Frequency response at design d by continuation in Ω from the orbit u at ``omega``
        to ``omega_to`` (same mesh): {"omega": [...], "amplitude": [...]} with the amplitude
        of this problem's measure at each branch point (polished on the polynomials)."""
        from ..continuation.core import ContinuationSettings, continue_branch
        prob = self.prob.with_mesh(params=self.params_with(d))
        span = abs(omega_to - omega)
        st = settings or ContinuationSettings(ds=0.02 * span, ds_max=0.05 * span,
                                              max_steps=2000, detect=frozenset(),
                                              lam_min=min(omega, omega_to),
                                              lam_max=max(omega, omega_to),
                                              direction=1 if omega_to >= omega else -1,
                                              lam_weight=1.0 / span ** 2)
        br = continue_branch(prob, np.asarray(u, float), float(omega), st)
        return {"omega": [float(pt.lam) for pt in br.points],
                "amplitude": [dense_amplitude(prob, self.c, pt.u, self.measure)
                              for pt in br.points], "status": br.status}

    # ------------------------------------------------------------------ exact sensitivities
    def amplitude_gradient(self, d=None):
        """(amplitudes, dA/dd) of every orbit at design d (default the base design), exact
        (implicit-function theorem on the orbit equations; band orbits: the node maximum,
        peak orbit: the stationary peak). Orbits are first re-solved at d by Newton from
        :attr:`orbits`. Returns arrays (K,), (K, n_design)."""
        d = self.design_values() if d is None else np.asarray(d, float)
        amps, grads = [], []
        for orb in self.orbits:
            if not orb.is_peak:
                a, g = self._band_gradient(orb, d)
            else:
                a, g = self._peak_gradient(orb, d)
            amps.append(a)
            grads.append(g)
        return np.array(amps), np.array(grads)

    def _band_gradient(self, orb, d):
        prob = self.prob
        u_s, d_s = ca.MX.sym("u", prob.n), ca.MX.sym("d", len(self.design))
        R = prob.residual_expr(u_s, self.params_expr(d_s, orb.omega))
        fn = ca.Function("R", [u_s, d_s], [R, ca.jacobian(R, u_s), ca.jacobian(R, d_s)])
        u = _newton_fn(fn, orb.u, d)
        _, Ju, Jd = fn(u, d)
        du = spsolve(sp.csc_matrix(_to_scipy(Ju)), -np.asarray(Jd.full()))
        du = du.reshape(prob.n, -1)
        a = prob.states(u) @ self.c

        def da(i):
            return self.c @ du[i * prob.nx + np.arange(prob.nx)]
        if self.measure == "half-range":
            i, j = int(np.argmax(a)), int(np.argmin(a))
            return 0.5 * (a[i] - a[j]), 0.5 * (da(i) - da(j))
        i = int(np.argmax(np.abs(a)))
        return abs(a[i]), np.sign(a[i]) * da(i)

    def _peak_gradient(self, orb, d):
        prob = self.prob
        n = prob.n
        u, sig, om = ca.MX.sym("u", n), ca.MX.sym("s"), ca.MX.sym("om")
        v = ca.MX.sym("v", n + 1)
        W = ca.vertcat(u, sig, om, v)        # (y, σ, Ω, v, v_σ)
        d_s = ca.MX.sym("d", len(self.design))
        G = self._peak_G(u, sig, d_s, om)
        H = ca.vertcat(G, ca.jtimes(G, ca.vertcat(u, sig), v) + ca.jacobian(G, om),
                       ca.dot(ca.DM(self.c), v[:prob.nx]))
        fn = ca.Function("H", [W, d_s], [H, ca.jacobian(H, W), ca.jacobian(H, d_s)])
        v0, vs0 = self._peak_tangent(orb)
        W0 = np.concatenate([orb.u, [orb.sigma, orb.peak_omega], v0, [vs0]])
        Wd = _newton_fn(fn, W0, d)
        _, JW, Jd = fn(Wd, d)
        dW = spsolve(sp.csc_matrix(_to_scipy(JW)), -np.asarray(Jd.full())).reshape(W.numel(), -1)
        a = float(self.c @ Wd[:prob.nx])
        return abs(a), np.sign(a) * self.c @ dW[:prob.nx]


# ---------------------------------------------------------------------------- helpers
def _res_scale(prob, S):
    """Row scale of the orbit equations: periodicity rows like the states, collocation rows
    like h·T·f ~ the state scale (dimensionless in τ)."""
    nx = prob.nx
    return ca.DM(np.concatenate([S[:nx], np.tile(S[:nx], prob.ntst * prob.ncol)]))


def _to_scipy(M):
    M = ca.DM(M) if not isinstance(M, ca.DM) else M
    return M.sparse() if hasattr(M, "sparse") else np.asarray(M.full())


def _newton_fn(fn, x0, d, tol=1e-12, max_iter=30):
    """Newton on fn(x, d)[0] = 0 with Jacobian fn(x, d)[1] (one evaluation of fn per iterate),
    the package's :func:`~casfsi.continuation.newton.newton_solve` on the step alone (relative
    step ≤ tol); RuntimeError when it does not converge."""
    def evaluate(x):
        r, J = fn(x, d)[:2]
        return np.asarray(r.full()).ravel(), J

    residual, factorize = joint_evaluation(
        evaluate, lambda J: sparse_lu(sp.csc_matrix(_to_scipy(J))))
    res = newton_solve(residual, factorize, x0, tol=tol, ftol=math.inf, max_iter=max_iter)
    if not res.converged:
        raise RuntimeError(f"Newton re-solve did not converge ({res.message}); the design "
                           f"change is too large for a start at the stored orbit")
    return res.z


def _extremum_time(prob, c, u, sign=None):
    """(τ*, sign) of the extremum of |c·x(τ)| (``sign`` given: of the maximum of sign·c·x),
    from dense samples, then a bounded scalar search on the collocation polynomials."""
    from scipy.optimize import minimize_scalar as _ms
    tau, X = prob.fine_orbit(u, per_interval=16)
    a = X @ c
    i = int(np.argmax(np.abs(a) if sign is None else sign * a))
    s = float(np.sign(a[i])) if sign is None else float(sign)
    dt = 1.0 / (16 * prob.ntst)
    r = _ms(lambda t: -s * float(prob.evaluate_orbit(u, [t])[0] @ c),
            bounds=(tau[i] - dt, tau[i] + dt), method="bounded", options={"xatol": 1e-13})
    return float(np.mod(r.x, 1.0)), s


def dense_amplitude(prob, c, u, measure: str = "max") -> float:
    """max over the period of |c·x(τ)| (or (max − min)/2 for ``measure="half-range"``) on the
    collocation polynomials (polished)."""
    def value(sign=None):
        t, _ = _extremum_time(prob, c, u, sign)
        return float(prob.evaluate_orbit(u, [t])[0] @ c)
    if measure == "half-range":
        return 0.5 * (value(1.0) - value(-1.0))
    return abs(value())


def locate_peak(prob, c, u, lam, bounds, points=None, index=None, xatol=1e-12):
    """(Ω*, u*) maximizing the amplitude of orbits corrected by Newton at fixed Ω (Brent on
    Ω; the amplitude polished on the collocation polynomials). ``points``/``index``: branch
    points around the start (their Ω bracket the search)."""
    lo, hi = bounds
    if points is not None and index is not None:
        lo = max(lo, points[max(index - 1, 0)][0]) if index > 0 else lo
        hi = min(hi, points[min(index + 1, len(points) - 1)][0]) \
            if index < len(points) - 1 else hi
        lo, hi = min(lo, hi), max(lo, hi)
    cache = {"u": np.asarray(u, float)}

    def neg_amp(w):
        uu, ok, _ = newton(prob, cache["u"], w, tol=1e-12, max_iter=30)
        if not ok:
            return 0.0
        cache["u"] = uu
        return -dense_amplitude(prob, c, uu)

    r = minimize_scalar(neg_amp, bounds=(lo, hi), method="bounded",
                        options={"xatol": xatol})
    uu, ok, _ = newton(prob, cache["u"], r.x, tol=1e-12, max_iter=30)
    return float(r.x), uu


def peak_by_continuation(system, params, omega_range, amplitude: str, *, amplitude_param="F",
                         ntst=40, ncol=4, settings=None):
    """The peak of the frequency response by the independent route: continuation in Ω over
    ``omega_range`` from rest (the amplitude parameter ramped), then Brent on Ω around the
    largest-amplitude branch point over Newton re-solves (:func:`locate_peak`).

    Returns (Ω*, A*) with A* = max over the period of |a| at Ω*.
    """
    from ..continuation.core import ContinuationSettings
    from ..continuation.periodic import frequency_response
    lo, hi = omega_range
    st = settings or ContinuationSettings(ds=0.01, ds_max=0.02, max_steps=4000,
                                          detect=frozenset())
    fr = frequency_response(system, lo, hi, amplitude_param=amplitude_param, ntst=ntst,
                            ncol=ncol, settings=st, params=params)
    c = amplitude_row(system, amplitude)
    pts = [(float(pt.lam), np.asarray(pt.u)) for pt in fr.branch.points]
    amps = [dense_amplitude(fr.problem, c, u) for _, u in pts]
    k = int(np.argmax(amps))
    w, u = locate_peak(fr.problem, c, pts[k][1], pts[k][0], (lo, hi), points=pts, index=k)
    return w, dense_amplitude(fr.problem, c, u)


def design_by_bisection(system, name, bracket, bound, omega_range, amplitude, *, params=None,
                        xtol=1e-12, **kw):
    """The value of parameter ``name`` in ``bracket`` at which the peak of the frequency
    response equals ``bound`` (the peak monotone in it), by a bracketing root search
    (Brent's method, bisection-safeguarded) over :func:`peak_by_continuation` runs.

    Returns (value, runs) with runs a list of (value, Ω*, A*).
    """
    base = system.params(params) if isinstance(params, dict) else \
        np.array(system.defaults if params is None else params, float)
    i = system.param_index(name)
    runs = []

    def excess(v):
        p = base.copy()
        p[i] = v
        w, a = peak_by_continuation(system, p, omega_range, amplitude, **kw)
        runs.append((float(v), w, a))
        return a - bound

    t0 = time.perf_counter()
    val = brentq(excess, bracket[0], bracket[1], xtol=xtol, rtol=4 * np.finfo(float).eps)
    return float(val), runs, time.perf_counter() - t0
