"""Loaded static state and natural frequencies (docs/physics.md §8).

1. **Static state** (§8.1): Π(q) = V − W under the mean loads (U = Ū or 0, U̇ = 0, p = p̄);
   solve ∇Π(q) = 0 by continuation in a load factor s from q = 0 at s = 0 (exact: the
   imperfection is stress-free) to s = 1, the factor scaling ``pressure.p_mean`` and
   ``structure.preload_Nx``; with ``flow="mean"`` a second continuation in a flow factor
   scales Ū from 0 to 1. The continuation is the package's pseudo-arclength machinery
   (:mod:`casfsi.continuation.core` on an :class:`~casfsi.continuation.equilibria.
   EquilibriumProblem` of the *static system* q' = −∇Π(q; s)), stopped at the first fold
   (LP) or branch point (BP) before the target, which is then reported instead of jumping.
2. **Linearization** (§8.2): K_T = ∇²Π(q*) by AD, M = M_S + M_F (from the Hessian of T);
   quiescent: ``scipy.linalg.eigh(K_T, M)``; mean flow: eigenvalues of the undamped state
   matrix [[0, I], [−M⁻¹K_T, −M⁻¹G]], G = ∂(Mq̈)/∂q̇ the gyroscopic matrix.
3. **Reporting** (§8.3): ω (rad/s), f (Hz), dominant label (largest |φ_i|√M_ii, w
   coordinates preferred), participation ((|φ_i|√M_ii)² normalized), the static coordinates
   and w/h at x = a/4, a/2, 3a/4 (plates at y = b/2; shells at θ = 0).

Systems built with ``inplane="quasi-static"`` (plates) work the same way on their w
coordinates: the static system is −∇Π_red(w), Π_red(w) = Π(w, y*(w))
(:func:`casfsi.model.inplane.condensed_potential`), so the static states are those of the
full model and K_T is the Schur complement of the full one.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import casadi as ca
import numpy as np
import scipy.linalg

from ..model.from_case import case_signals
from ..model.inplane import condensed_potential
from ..model.mx_backend import potential_derivatives_mx
from ..model.potential import potential_derivatives

LOAD = "modes.load_factor"
FLOW = "modes.flow_factor"


@dataclass(frozen=True)
class StaticState:
    """Result of :func:`static_state`.

    Attributes
    ----------
    q : np.ndarray (N,), coordinates at the reached load, m
    load_factor, flow_factor : float, reached factors (1.0 when the target was reached)
    status : "converged" | "fold" | "branch_point" | "failed"
    message : str
    residual : float, ‖∇Π(q)‖ at the returned point (N)
    method : str, how the state was computed
    steps : int, continuation steps
    """
    q: np.ndarray
    load_factor: float
    flow_factor: float
    status: str
    message: str
    residual: float
    method: str
    steps: int = 0


@dataclass(frozen=True)
class Modes:
    """Natural modes at a static state: ascending ω (rad/s), vectors φ (columns), the data
    of :func:`modes_summary`; ``eigenvalues`` (complex, 1/s) with mean flow."""
    omega: np.ndarray
    vectors: np.ndarray
    M: np.ndarray
    K: np.ndarray
    eigenvalues: np.ndarray | None = None
    diverged: bool = False
    labels: tuple = field(default=())


# ------------------------------------------------------------------ the static system
def _n(system) -> int:
    """Coordinates of the System (the kept ones when in-plane coordinates are condensed)."""
    return system.n_states // 2


def static_system(system, compile: bool = False):
    """The System q' = −∇Π(q; s, s_U) with parameters the system's plus the load factor
    ``modes.load_factor`` and the flow factor ``modes.flow_factor`` (mean loads, §8.1)."""
    from ..system import System
    model, case = system.model, system.case
    cond = system.inplane
    N, npar = _n(system), len(model.param_names)
    mx = system.meta.get("backend", "sx") == "mx"
    if mx:                       # MX inputs must be single symbols
        q, pall = ca.MX.sym("q", N), ca.MX.sym("p", npar + 2)
        p, s, su = pall[:npar], pall[npar], pall[npar + 1]
    else:
        q = ca.SX.sym("q", N)
        p = ca.vertcat(*[ca.SX.sym(nm) for nm in model.param_names])
        s, su = ca.SX.sym(LOAD), ca.SX.sym(FLOW)
        pall = ca.vertcat(p, s, su)
    peff = []
    for i, nm in enumerate(model.param_names):
        if nm in ("pressure.p_mean", "structure.preload_Nx"):
            peff.append(s * p[i])
        elif nm == "flow.U":
            peff.append(su * p[i])
        else:
            peff.append(p[i])
    peff = ca.vertcat(*peff)
    P = {nm: peff[i] for i, nm in enumerate(model.param_names)}
    X = ca.MX if mx else ca.SX
    sig = case_signals(case, X(0.0), P, mean=True)
    if cond is None:
        derivs = potential_derivatives_mx if mx else potential_derivatives
        _, grad, hess = derivs(model, q, peff, sig)
    else:
        _, grad, hess, _ = condensed_potential(model, cond, q, peff, sig,
                                               backend="mx" if mx else "sx")
    names = list(model.param_names) + [LOAD, FLOW]
    defaults = list(system.defaults) + [1.0, 1.0]
    return System.from_expr(-grad, q, pall, X.sym("t"), param_names=names,
                            defaults=defaults, labels=list(system.labels[:N]),
                            name=f"{system.name}_static", compile=compile, jac_x=-hess)


def static_state(system, p=None, flow: str | None = None, ds: float = 0.1,
                 tol: float = 1e-10, static=None) -> StaticState:
    """Loaded static state of physics.md §8.1 by continuation from q = 0 (see module docstring).

    Parameters
    ----------
    system : System from :func:`casfsi.model.from_case.system_from_case`
    p : parameter vector (default the system defaults)
    flow : "quiescent" | "mean" (default ``case.modes.flow``)
    ds : initial continuation step in the factor
    tol : Newton tolerance on the residual (relative to the load scale)
    """
    from ..continuation.core import ContinuationSettings, continue_branch
    from ..continuation.equilibria import EquilibriumProblem
    flow = flow or system.case.modes.flow
    if flow not in ("quiescent", "mean"):
        raise ValueError(f"flow must be 'quiescent' or 'mean', got {flow!r}")
    st = static or static_system(system)
    base = np.concatenate([system.params(None, base=p), [1.0, 0.0]])
    q = np.zeros(_n(system))
    steps, method = 0, "pseudo-arclength continuation (casfsi.continuation.core)"
    stages = [(LOAD, base)]
    if flow == "mean":
        stages.append((FLOW, None))
    for k, (param, pb) in enumerate(stages):
        pb = base.copy() if pb is None else pb
        if param == LOAD:
            pb[-2], pb[-1] = 0.0, 0.0
        else:
            pb[-2], pb[-1] = 1.0, 0.0
        # residual scale: the load of this stage; a stage without load at q (pre-load or flow,
        # which act on the stiffness only) is still followed, to detect a BP/LP
        scale = _force_scale(st, q, pb, param) or 1.0
        prob = EquilibriumProblem(st, param, p=pb)
        settings = ContinuationSettings(ds=ds, ds_max=0.25, ds_min=1e-7, max_steps=400,
                                        newton_tol=tol * scale, lam_min=-0.5, lam_max=1.0,
                                        detect={"LP", "BP"}, stop_at={"LP", "BP"})
        br = continue_branch(prob, q, 0.0, settings)
        steps += len(br.points)
        if not br.points:
            return _result(st, q, pb, param, 0.0, "failed", br.message, method, steps)
        for sp in br.special:
            kind = sp.kind.value
            lam = float(sp.point.lam)
            if lam < 1.0 - 1e-9:
                status = "fold" if kind == "LP" else "branch_point"
                return _result(st, np.asarray(sp.point.u), pb, param, lam, status,
                               f"{kind} at {param} = {lam:.6g} before the target 1 "
                               f"(buckling): stopped", method, steps)
        last = br.points[-1]
        qn, ok = _newton(st, np.asarray(last.u), pb, param, 1.0, tol * scale)
        if not ok:
            return _result(st, np.asarray(last.u), pb, param, float(last.lam), "failed",
                           f"Newton at {param} = 1 failed from {last.lam:.6g} "
                           f"({br.status}: {br.message})", method, steps)
        q = qn
        base[-2 if param == LOAD else -1] = 1.0
    return _result(st, q, base, FLOW, base[-1], "converged", "target reached", method, steps,
                   load=1.0)


def _force_scale(st, q, pb, param):
    p1 = pb.copy()
    p1[st.param_index(param)] = 1.0
    return float(np.linalg.norm(st.f(0.0, q, p1) - st.f(0.0, q, pb)))


def _newton(st, q, pb, param, lam, tol, max_iter=30):
    """(q, converged) of the static system at ``param`` = lam by the package's Newton
    (:func:`casfsi.continuation.newton.newton_solve`), converged once ‖∇Π(q)‖₂ ≤ tol (N)."""
    from ..continuation.newton import dense_solver, newton_solve
    p = pb.copy()
    p[st.param_index(param)] = lam
    res = newton_solve(lambda v: st.f(0.0, v, p), lambda v: dense_solver(st.dfdx(0.0, v, p)),
                       q, tol=tol, max_iter=max_iter,
                       residual_norm=lambda F, v: float(np.linalg.norm(F)))
    return res.z, res.converged


def _result(st, q, pb, param, lam, status, msg, method, steps, load=None):
    p = pb.copy()
    p[st.param_index(param)] = lam
    res = float(np.linalg.norm(st.f(0.0, q, p)))
    lf = load if load is not None else (lam if param == LOAD else 1.0)
    ff = p[-1] if param == FLOW else 0.0
    return StaticState(np.asarray(q, float), float(lf), float(ff), status, msg, res, method,
                       steps)


# ------------------------------------------------------------------ linearization
def tangent_stiffness(system, q, p=None, flow_factor=0.0, static=None) -> np.ndarray:
    """K_T = ∇²Π(q) under the mean loads (N × N, N/m), by AD."""
    st = static or static_system(system)
    pv = np.concatenate([system.params(None, base=p), [1.0, flow_factor]])
    return -st.dfdx(0.0, np.asarray(q, float), pv)


def natural_modes(system, q, p=None, flow: str = "quiescent", static=None) -> Modes:
    """Modes at static state q (docs/physics.md §8.2): ``eigh(K_T, M)``; with mean flow the undamped
    gyroscopic state matrix (ω = positive imaginary parts; divergence flagged)."""
    eqs = system.equations
    M = eqs.M
    K = tangent_stiffness(system, q, p, 1.0 if flow == "mean" else 0.0, static)
    K = 0.5 * (K + K.T)
    labels = tuple(system.labels[:_n(system)])
    if flow == "quiescent":
        lam, phi = scipy.linalg.eigh(K, M)
        omega = np.sign(lam) * np.sqrt(np.abs(lam))
        return Modes(omega, phi, M, K, labels=labels, diverged=bool(np.any(lam < 0)))
    G = gyroscopic_matrix(system, q, p)
    N = M.shape[0]
    Minv = eqs.Minv
    A = np.block([[np.zeros((N, N)), np.eye(N)], [-Minv @ K, -Minv @ G]])
    vals, vecs = scipy.linalg.eig(A)
    order = np.argsort(np.abs(vals.imag) + 1e-300 * np.abs(vals.real))
    vals, vecs = vals[order], vecs[:, order]
    keep = [i for i, v in enumerate(vals) if v.imag > 1e-9 * max(1.0, abs(v))]
    omega = np.array([vals[i].imag for i in keep])
    phi = np.real_if_close(vecs[:N, keep])
    return Modes(omega, np.abs(phi), M, K, eigenvalues=vals, labels=labels,
                 diverged=bool(np.any(vals.real > 1e-9 * np.max(np.abs(vals)))))


#: runtime parameters set to 0 for the mean-flow linearization: damping, and the flow harmonics
#: (so that U(x, t) = Ū at t = 0, not Ū + Σ a_v,n; with pulse waves also ΔU = 0)
MEAN_FLOW_ZEROED = ("damping.zeta", "flow.a_v[", "flow.b_v[", "flow.ratio")


def gyroscopic_matrix(system, q, p=None) -> np.ndarray:
    """G = −M ∂q̈/∂q̇ at (q, q̇ = 0) under the MEAN flow, damping removed: M q̈ + G q̇ + ... (N × N).

    The Jacobian is taken at t = 0 with the parameters of :data:`MEAN_FLOW_ZEROED` set to 0,
    so a Fourier waveform contributes its mean Ū only (physics.md §8.2: modes about the mean state).
    """
    N = _n(system)
    pv = system.params({k: 0.0 for k in system.param_names if k.startswith(MEAN_FLOW_ZEROED)},
                       base=p)
    x = np.concatenate([np.asarray(q, float), np.zeros(N)])
    J = system.dfdx(0.0, x, pv)
    return -system.equations.M @ J[N:, N:]


# ------------------------------------------------------------------ reporting
def dominant(phi, M, labels, prefer="w", threshold=0.1):
    """(label, participation dict) of one mode vector (docs/physics.md §8.3)."""
    wts = np.abs(phi) * np.sqrt(np.diag(M))
    part = wts ** 2 / np.sum(wts ** 2)
    k = int(np.argmax(wts))
    ws = [i for i, lab in enumerate(labels) if lab.startswith(prefer)]
    if ws:
        kw = max(ws, key=lambda i: wts[i])
        if wts[kw] >= threshold * wts[k]:
            k = kw
    order = np.argsort(-part)
    return labels[k], {labels[i]: float(part[i]) for i in order if part[i] >= 1e-4}


def static_summary(system, st: StaticState) -> dict:
    """The ``"static"`` block of the JSON summary (docs/architecture.md, docs/physics.md §8.3)."""
    basis, case = system.model.basis, system.case
    h = case.structure.h
    labels = system.labels[:_n(system)]
    cond = system.inplane
    cols = list(range(basis.n)) if cond is None else list(cond.W)   # w of the kept coordinates
    out = {"status": st.status, "message": st.message, "method": st.method,
           "load_factor": st.load_factor, "flow_factor": st.flow_factor,
           "residual": st.residual, "steps": st.steps,
           "coordinates": {lab: float(v) for lab, v in zip(labels, st.q)},
           "coordinates_over_h": {lab: float(v / h) for lab, v in zip(labels, st.q)}}
    L = basis.lx
    y0 = 0.5 * basis.ly if basis.kind == "plate" else 0.0
    ax = basis.axis2
    pts = {f"x={f * L:g},{ax}={y0:g}": float(basis.shape_matrix("w", f * L, y0)[0][cols] @ st.q / h)
           for f in (0.25, 0.5, 0.75)}
    out["w_over_h_at"] = pts
    xs = np.linspace(0.0, L, 81)
    ys = np.linspace(0.0, basis.ly, 41)
    X, Y = np.meshgrid(xs, ys, indexing="ij")
    wgrid = basis.shape_matrix("w", X.ravel(), Y.ravel())[:, cols] @ st.q / h
    out["max_w_over_h"] = float(np.max(np.abs(wgrid))) if wgrid.size else 0.0
    return out


def modes_summary(system, modes: Modes, n_modes: int | None = None) -> list:
    """The ``"modes"`` list: [{"omega", "f_hz", "dominant", "participation"}], ascending ω."""
    out = []
    k = len(modes.omega) if n_modes is None else min(n_modes, len(modes.omega))
    for i in range(k):
        lab, part = dominant(modes.vectors[:, i], modes.M, modes.labels)
        out.append({"omega": float(modes.omega[i]), "f_hz": float(modes.omega[i] / (2 * math.pi)),
                    "dominant": lab, "participation": part})
    return out


def run_modes(system, p=None, flow=None, n_modes=None) -> dict:
    """Static state, then modes; the JSON-ready summary pieces ("static", "modes")."""
    t0 = time.perf_counter()
    flow = flow or system.case.modes.flow
    st_sys = static_system(system)
    st = static_state(system, p, flow, static=st_sys)
    out = {"static": static_summary(system, st), "flow": flow}
    if st.status != "converged":
        out["modes"] = []
        out["message"] = f"static state not reached: {st.message}; no frequencies computed"
    else:
        md = natural_modes(system, st.q, p, flow, static=st_sys)
        out["modes"] = modes_summary(system, md, n_modes)
        out["diverged"] = md.diverged
        if md.eigenvalues is not None:
            out["eigenvalues"] = [[float(v.real), float(v.imag)] for v in md.eigenvalues]
    out["wall_s"] = time.perf_counter() - t0
    return out
