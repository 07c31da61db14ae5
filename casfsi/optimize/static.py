"""Static state, natural modes and compliance as NLP blocks (casfsi.optimize).

The loaded static state q* (physics.md §8.1) and the quiescent modes (§8.2) of a case System enter
the identification and design NLPs as unknowns with equality constraints, built from the
static system q' = −∇Π(q; p, s, s_U) of :func:`casfsi.analysis.modes.static_system` (load factor
s = 1, flow factor 0: quiescent mean loads):

* :meth:`StaticBlocks.add_static`: q* with ∇Π(q*; p) = 0, returns q*, K_T(q*; p);
* :meth:`StaticBlocks.add_mode`: φ, λ with (K_T − λM)φ = 0, φ[dom] = 1, returns λ;
* :class:`Compliance`: the incremental radial compliance at a point,
  C = (1/R) ∂w(x, 0)/∂p̄ at q* (z = ∂q*/∂p̄ solves K_T z = −∂∇Π/∂p̄), as a window
  constraint, reported in % per 100 mmHg (diametral distension per 100 mmHg pressure rise);
* :class:`MinFrequency`: the mode dominated by a coordinate above a frequency.

Rows are scaled by the start's diagonal stiffness, unknowns by the start's magnitudes.
"""
from __future__ import annotations

import math

import casadi as ca
import numpy as np

MMHG = 133.322387415                      # Pa
PER_100_MMHG = 100.0 * 100.0 * MMHG      # (1/Pa) -> % per 100 mmHg


class StaticBlocks:
    """Static-state and mode blocks of a case System (see the module docstring)."""

    def __init__(self, system):
        from ..analysis.modes import static_system
        if system.case.modes.flow != "quiescent":
            raise ValueError("static blocks use quiescent mean loads (modes.flow = 'quiescent')")
        self.system = system
        self.static = static_system(system)
        self.M = np.asarray(system.equations.M, float)
        self.N = self.M.shape[0]
        self.h = float(system.case.structure.h)

    def p_all(self, p):
        """Static-system parameters (MX or array): the System's, load factor 1, flow 0."""
        if isinstance(p, ca.MX):
            return ca.vertcat(p, 1.0, 0.0)
        return np.concatenate([np.asarray(p, float), [1.0, 0.0]])

    def state(self, p):
        """(StaticState, Modes) at the numeric parameters p (continuation from rest)."""
        from ..analysis.modes import natural_modes, static_state
        st = static_state(self.system, p, static=self.static)
        if st.status != "converged":
            raise RuntimeError(f"static state not reached: {st.message}")
        return st, natural_modes(self.system, st.q, p, static=self.static)

    def add_static(self, nlp, name, p, q0, K0):
        """Unknown q* (start q0) with ∇Π(q*; p) = 0; returns (q* MX, K_T MX)."""
        sf = self.static.symbolic_functions
        qs = self.q_scale(q0)
        q = nlp.variable(name, self.N, q0 / qs) * ca.DM(qs)
        pa = self.p_all(p)
        g, K = -sf["rhs"](0.0, q, pa), -sf["jac_x"](0.0, q, pa)
        nlp.constrain(name, g / ca.DM(np.abs(np.diag(K0)) * qs + 1e-300))
        return q, K

    def q_scale(self, q0) -> np.ndarray:
        """Scale of the static unknowns: |q0|, at least 1e-6 h (m)."""
        return np.maximum(np.abs(q0), 1e-6 * self.h)

    def add_mode(self, nlp, name, K, phi0, lam0, dom, K0):
        """Unknowns φ (start phi0, φ[dom] = 1) and λ = ω² (start lam0); returns λ (MX)."""
        phi = nlp.variable(f"phi_{name}", self.N, phi0 / phi0[dom])
        lam = nlp.variable(f"lambda_{name}", 1, 1.0, 1e-6) * lam0
        rs = np.abs(np.diag(K0)) + lam0 * np.abs(np.diag(self.M))
        nlp.constrain(f"eigen_{name}", ca.mtimes(K - lam * ca.DM(self.M), phi) / ca.DM(rs))
        nlp.constrain(f"normalization_{name}", phi[dom] - 1.0)
        return lam

    def w_row(self, x: float) -> np.ndarray:
        """Shape row of w at (x, θ = 0) over the coordinates (m per unit q)."""
        return np.asarray(self.system.basis.shape_matrix("w", x, 0.0))[0][:self.N]


class Compliance:
    """Compliance window lower <= C <= upper (% per 100 mmHg) at x (default L/2).

    C = 100 · (100 mmHg) · ∂w(x, 0)/∂p̄ / R at the loaded static state: the incremental
    diametral distension per 100 mmHg (∂D/D = ∂w/R).
    """

    def __init__(self, system, lower=None, upper=None, x=None):
        self.blocks = StaticBlocks(system)
        s = system.case.structure
        self.x = 0.5 * float(s.L) if x is None else float(x)
        self.R = float(s.R)
        self.lower = -math.inf if lower is None else float(lower)
        self.upper = math.inf if upper is None else float(upper)
        self.iparam = system.param_index("pressure.p_mean")

    def value(self, p) -> float:
        """C (% per 100 mmHg) at numeric parameters p, by continuation and a linear solve."""
        st, md = self.blocks.state(p)
        return self._value(st.q, md.K, p)

    def _value(self, q, K, p):
        gp = -self.blocks.static.dfdp(0.0, q, self.blocks.p_all(p))[:, self.iparam]
        z = -np.linalg.solve(K, gp)
        return float(PER_100_MMHG * self.blocks.w_row(self.x) @ z / self.R)

    def add_to(self, nlp, params_of):
        """Unknowns q*, z = ∂q*/∂p̄ and the window constraint, at the NLP's design."""
        p = params_of()
        st, md = self.start_state
        q, K = self.blocks.add_static(nlp, "compliance_static", p, st.q, md.K)
        sf = self.blocks.static.symbolic_functions
        gp = -sf["jac_p"](0.0, q, self.blocks.p_all(p))[:, self.iparam]
        z0 = -np.linalg.solve(md.K, -self.blocks.static.dfdp(
            0.0, st.q, self.blocks.p_all(self.start_params))[:, self.iparam])
        zs = np.maximum(np.abs(z0), 1e-12 * np.max(np.abs(z0)))
        z = nlp.variable("compliance_dq_dp", self.blocks.N, z0 / zs) * ca.DM(zs)
        nlp.constrain("compliance_sensitivity", (ca.mtimes(K, z) + gp)
                      / ca.DM(np.abs(np.diag(md.K)) * zs))
        C = PER_100_MMHG * ca.dot(ca.DM(self.blocks.w_row(self.x)), z) / self.R
        nlp.constrain("compliance_percent_per_100mmHg", C, self.lower, self.upper)
        return C

    def prepare(self, p):
        """Start static state and modes at the numeric start parameters p."""
        self.start_params = np.asarray(p, float)
        self.start_state = self.blocks.state(p)
        return self


class MinFrequency:
    """The mode dominated by ``label`` stays above ``f_hz`` (Hz)."""

    def __init__(self, system, label: str, f_hz: float):
        self.blocks = StaticBlocks(system)
        self.label, self.f_hz = str(label), float(f_hz)

    def prepare(self, p):
        from .modematch import dominant_index, match_mode
        self.start_params = np.asarray(p, float)
        st, md = self.blocks.state(p)
        j = match_mode(md, self.label)
        if j is None:
            raise ValueError(f"min_frequency: no mode dominated by {self.label!r}")
        self.start = (st, md, j, dominant_index(md, j, self.label))
        return self

    def add_to(self, nlp, params_of):
        st, md, j, dom = self.start
        p = params_of()
        q, K = self.blocks.add_static(nlp, f"static_{self.label}", p, st.q, md.K)
        lam = self.blocks.add_mode(nlp, f"min_{self.label}", K, md.vectors[:, j],
                                   md.omega[j] ** 2, dom, md.K)
        nlp.constrain(f"min_frequency_{self.label}", lam / md.omega[j] ** 2,
                      (2 * math.pi * self.f_hz) ** 2 / md.omega[j] ** 2, math.inf)
        return lam
