"""Pulse-wave propagation in a shell conveying pulsatile flow (docs/physics.md §7).

Travelling waves (§7.1), t referred to the inlet x = 0::

    U(x, t)   = Ū   + Σ_n [a_v,n cos nΩ(t − x/c0) + b_v,n sin nΩ(t − x/c0)]
    p_m(x, t) = p̄_m + Σ_n [a_p,n cos nΩ(t − x/c0) + b_p,n sin nΩ(t − x/c0)]

**Split.** U(x, t) = U(0, t) + ΔU(x, t): the uniform part U(0, t) is the signal ``"U"`` that the
§4–§6 terms already see (closed-form fluid matrices, exact pressure and viscous integrals), and
every term of this module is an *addition* proportional to ΔU (or to U,x, U,xt, which vanish
with ΔU). ΔU is written in difference form,

    cos nΩ(t − x/c0) − cos nΩt = 2 sin(nΩx/2c0) sin nΩ(t − x/2c0)       (and likewise for sin),

so it is exactly 0 for c0 = ∞ and accurate (no cancellation) for c0 → ∞: the §7 model
reduces to the §4–§6 model term by term.

**Quadrature in x** (§7.2): c0 and Ω are runtime parameters, so cos(nΩx/c0) cannot be
tabulated; the x-integrals are Gauss–Legendre sums over two panels [0, L/2], [L/2, L] (the
panel split makes the integral pressure-drop form exact, see :class:`TravellingViscousLoads`)
with U(x_g, t) symbolic in t, Ω, c0 and the harmonics. Mode products up to λ_k + λ_l and U²
harmonics up to 2N: the nodes integrate exactly (to rounding) while the phase of the highest
harmonic N Ω L / c0 stays below ``phase_max`` (default :data:`PHASE_MAX` rad), see
:func:`wave_quadrature`. U|U| (viscous terms, reversing flow) has a kink where U changes sign;
there the rule converges algebraically.

Terms (SX or MX: the MX backend of the model builder evaluates and differentiates them in MX,
so the node tables stay constant matrices in loops; all ``domain = "modal"`` expression terms, ``modal_expr(coords, q, qd, P)``, or
``domain = "force"`` generalized forces ``force(coords, q, qd, P)`` added to the right-hand
side; ``P`` holds the parameter placeholders and the signals ``"t"``, ``"U"`` = U(0, t),
``"U_dot"``, ``"p_m"`` = p_m(0, t)):

- :class:`TravellingWallFluid` — §7.2: E_G = q̇ᵀ B(t) q and V_F = ½ qᵀ K_F(t) q with U(x, t)
  under the integral (additions ΔB, ΔK_F);
- :class:`InletOutletGyroscopic` — §7.3: E_G,io = ½ ρ_F ΔU_io(t) Σ c_n S_kl w_k ẇ_l
  (``pulse_wave.io_terms``);
- :class:`PulseWaveLoads` — §7.4: Q^pw on the n = 0 w coordinates (``pulse_wave.load_terms``);
- :class:`TravellingPressure` — §5.2 with p_m(x, t) (addition Δp_m w);
- :class:`TravellingViscousLoads` — §6 wave case, pointwise or integral pressure drop, τ_x(x, t),
  with U|U| (addition over the uniform-U terms; loads w, u and û of n = 0);
- :class:`FluxPotential` (F1), :class:`FluxForces` (F2, F3) — §7.5 proposal, off by default
  (``pulse_wave.flux_terms``).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import ClassVar

import casadi as ca
import numpy as np

from ..model.energy import Role
from .shell_fluid import bessel_ratio, c_n

#: default bound on the phase N Ω L / c0 (rad) of the highest harmonic over one span that the
#: x-quadrature integrates to rounding (Ω = 225 rad/s, c0 = 3.6 m/s, L = 0.18 m: 11.25 rad)
PHASE_MAX = 30.0
#: Gauss–Legendre nodes in r for the section integrals J_k = ∫₀^R Ĩ_k(r) r dr (n ≥ 1)
RADIAL_NODES = 64


# ------------------------------------------------------------------ travelling waves
def delta_series(x, t, c0, a, b, Omega):
    """ΔU(x, t) = y(x, t) − y(0, t) of a travelling series (docs/physics.md §7.1), difference form.

    Σ_n 2 sin(nΩx/(2c0)) [a_n sin nΩ(t − x/(2c0)) − b_n cos nΩ(t − x/(2c0))]: exactly 0 for
    c0 = ∞ (a float), without cancellation for large c0. Units of a, b; x in m, t in s, c0 in
    m/s, Ω in rad/s; numbers or CasADi expressions.
    """
    out = 0.0
    for k, (an, bn) in enumerate(zip(a, b), start=1):
        half = k * Omega * x / (2.0 * c0)
        ph = k * Omega * t - half
        out = out + 2.0 * ca.sin(half) * (an * ca.sin(ph) - bn * ca.cos(ph))
    return out


def delta_nodes(x, t, c0, a, b, Omega):
    """(ΔU, ΔU,t, U,x, U,xt) of a travelling series at the node column x (m), elementwise.

    ΔU as :func:`delta_series` (difference form), with h_n = nΩx/(2c0), φ_n = nΩt − h_n,
    κ_n = nΩ/(2c0)::

        ΔU,t = Σ_n 2 sin h_n · nΩ [a_n cos φ_n + b_n sin φ_n]
        U,x  = Σ_n 2κ_n [cos h_n (a_n sin φ_n − b_n cos φ_n) − sin h_n (a_n cos φ_n + b_n sin φ_n)]
        U,xt = Σ_n 2κ_n nΩ [cos h_n (a_n cos φ_n + b_n sin φ_n) + sin h_n (a_n sin φ_n − b_n cos φ_n)]

    (U,x = Σ (nΩ/c0)[a_n sin nΩ(t − x/c0) − b_n cos nΩ(t − x/c0)]; all exactly 0 for
    c0 = ∞). x a DM (or numpy) column; t, Ω, c0, a_n, b_n numbers or CasADi scalars: the
    results are columns of the CasADi type of the arguments (MX: loops over the nodes in the
    generated C, not one statement per node). Units: those of a, b per 1, s, m, m s.
    """
    x = ca.DM(np.asarray(x, dtype=float).reshape(-1, 1)) if not isinstance(x, ca.DM) else x
    d = dt = dx = dxt = 0.0
    for k, (an, bn) in enumerate(zip(a, b), start=1):
        w = k * Omega
        kap = w / (2.0 * c0)
        half = kap * x
        ph = w * t - half
        sh, ch, sp, cp = ca.sin(half), ca.cos(half), ca.sin(ph), ca.cos(ph)
        s_ = an * sp - bn * cp                    # a sin φ − b cos φ
        c_ = an * cp + bn * sp                    # a cos φ + b sin φ
        d = d + 2.0 * sh * s_
        dt = dt + 2.0 * sh * (w * c_)
        dx = dx + 2.0 * kap * (ch * s_ - sh * c_)
        dxt = dxt + 2.0 * kap * w * (ch * c_ + sh * s_)
    return d, dt, dx, dxt


def flow_series(case, P):
    """(Ū, [a_v,n], [b_v,n]) of the case's U series from the parameter map P (physics.md §5.1, §10),
    times ``flow.velocity_scale`` when the case declares that runtime parameter (a
    ``velocity_scale`` in its flow, :func:`casfsi.physics.waveforms.signal_parameters`)."""
    fl = case.flow
    s = P["flow.velocity_scale"] if fl.velocity_scale is not None else 1.0
    if fl.waveform == "harmonic":
        return s * P["flow.U"], [0.0], [s * P["flow.U"] * P["flow.ratio"]]
    if fl.waveform == "steady":
        return s * P["flow.U"], [], []
    n = len(fl.a_v)
    return (s * P["flow.U"], [s * P[f"flow.a_v[{k}]"] for k in range(1, n + 1)],
            [s * P[f"flow.b_v[{k}]"] for k in range(1, n + 1)])


def pressure_series(case, P):
    """(p̄_m, [a_p,n], [b_p,n]) of the case's transmural pressure from P (docs/physics.md §5.2)."""
    n = len(case.pressure.a_p)
    return (P["pressure.p_mean"], [P[f"pressure.a_p[{k}]"] for k in range(1, n + 1)],
            [P[f"pressure.b_p[{k}]"] for k in range(1, n + 1)])


@dataclass(frozen=True)
class WaveSource:
    """Where a term reads its travelling series: ``"flow"`` (U) or ``"pressure"`` (p_m).

    ``c0`` is the parameter name of the wave speed (``"flow.wave_speed"``) or math.inf.
    The node values of one placeholder map P are evaluated once and shared by the terms that
    read this source at the same nodes (the §7 terms of a case share one flow source).
    """
    case: object
    which: str = "flow"
    c0: object = "flow.wave_speed"
    _memo: dict = field(default_factory=dict, init=False, repr=False, compare=False)

    def speed(self, P):
        return P[self.c0] if isinstance(self.c0, str) else float(self.c0)

    def nodes(self, xs, P):
        """(ΔU, ΔU,t, U,x, U,xt) at the points xs (m), each a column of len(xs) (SX or MX as
        P; DM zeros without harmonics), units of the series (per s, per m, per m s)."""
        xs = np.asarray(xs, dtype=float).reshape(-1)
        memo = self._memo
        vals = tuple(P.values())
        if memo.get("P") is not P or len(memo["vals"]) != len(vals) or \
                any(u is not v for u, v in zip(memo["vals"], vals)):
            memo.clear()
            memo.update(P=P, vals=vals, out={})
        key = xs.tobytes()
        if key not in memo["out"]:
            memo["out"][key] = self._evaluate(xs, P)
        return memo["out"][key]

    def _evaluate(self, xs, P):
        _, a, b = (flow_series if self.which == "flow" else pressure_series)(self.case, P)
        if not a:
            z = ca.DM.zeros(xs.size)
            return z, z, z, z
        return delta_nodes(ca.DM(xs), P["t"], self.speed(P), a, b, P["flow.Omega"])

    def at(self, xs, P):
        """(ΔU, ΔU,t, U,x, U,xt) at the points xs (m) as lists of scalars (SX, MX or DM)."""
        return tuple([v[i] for i in range(v.numel())] for v in self.nodes(xs, P))


# ------------------------------------------------------------------ quadrature in x
def wave_quadrature(L: float, m_max: int, n_harmonics: int, phase_max: float = PHASE_MAX):
    """Gauss–Legendre nodes and weights on [0, L/2] ∪ [L/2, L] for the §7 x-integrals.

    The integrands are mode products (wave numbers up to 2 m_max π/L) times U² (harmonics up to
    2N, phase 2 N Ω L/c0 ≤ 2 ``phase_max``): total phase Φ = 2 m_max π + 2 phase_max over
    [0, L]; each panel gets ceil(Φ/4) + 8 nodes (a panel of phase φ needs about φ/2 + 8 for
    rounding-level error; measured in tests/test_pulse_wave.py).

    Returns
    -------
    x, w : np.ndarray, nodes (m) and weights (m), ascending x.
    """
    if n_harmonics == 0:
        phase_max = 0.0
    n = int(math.ceil((2.0 * m_max * math.pi + 2.0 * phase_max) / 4.0)) + 8
    s, ws = np.polynomial.legendre.leggauss(n)
    h = 0.25 * L
    x = np.concatenate([h * (s + 1.0), 2 * h + h * (s + 1.0)])
    return x, np.concatenate([h * ws, h * ws])


def _wave_numbers(coords, L):
    return np.array([c.m * np.pi / L for c in coords])


def _same_theta(a, b) -> bool:
    return a.n == b.n and (a.n == 0 or a.family == b.family)


def _w_blocks(coords):
    """Index pairs (k, l) of w coordinates with the same n and family."""
    ws = [i for i, c in enumerate(coords) if c.field == "w"]
    return [(k, l) for k in ws for l in ws if _same_theta(coords[k], coords[l])]


def _axisymmetric(coords, field):
    return [i for i, c in enumerate(coords) if c.field == field and c.n == 0]


def _bilinear(pairs, vals, a, b):
    """Σ_r vals[r] a[k_r] b[l_r] (SX)."""
    return sum((vals[r] * a[k] * b[l] for r, (k, l) in enumerate(pairs)), 0.0)


def _combine(table, coefs):
    """table (n_rows, G) numpy times the column of G node coefficients: list of n_rows."""
    v = ca.mtimes(ca.DM(table), coefs)
    return [v[i] for i in range(table.shape[0])]


# ------------------------------------------------------------------ §7.2 wall energies
def wall_node_matrices(coords, x, w, rho_F: float, L: float, R: float):
    """Per-node matrices of §7.2 (for checks; the terms use :func:`wall_blocks`):
    B = Σ_g U(x_g) B_g, K_F = Σ_g U(x_g)² K_g with

    B_g[k, l] = w_g ½ρ_F c_n R (Ĩ_k/λ_k + Ĩ_l/λ_l) λ_l sin λ_k x_g cos λ_l x_g,
    K_g[k, l] = −w_g ½ρ_F c_n R (Ĩ_k λ_l + Ĩ_l λ_k) cos λ_k x_g cos λ_l x_g

    (same n and family, w only). Returns (pairs, Bg, Kg), Bg and Kg of shape (n_pairs, G), in
    kg/s per m/s and N/m per (m/s)².
    """
    lam = _wave_numbers(coords, L)
    It = np.array([bessel_ratio(c.n, lam[i], R) if c.field == "w" else 0.0
                   for i, c in enumerate(coords)])
    pairs = _w_blocks(coords)
    Bg = np.zeros((len(pairs), x.size))
    Kg = np.zeros((len(pairs), x.size))
    for r, (k, l) in enumerate(pairs):
        f = 0.5 * rho_F * c_n(coords[k].n) * R
        sk, ck, cl = np.sin(lam[k] * x), np.cos(lam[k] * x), np.cos(lam[l] * x)
        Bg[r] = w * f * (It[k] / lam[k] + It[l] / lam[l]) * lam[l] * sk * cl
        Kg[r] = -w * f * (It[k] * lam[l] + It[l] * lam[k]) * ck * cl
    return pairs, Bg, Kg


@dataclass(frozen=True, eq=False)
class WallBlock:
    """The w coordinates of one (n, family) and their wall fields at the x-nodes.

    ``idx`` coordinate indices; ``factor`` ½ ρ_F c_n R (kg/m²); field tables (G, len(idx)):
    ``s`` = sin λ x_g (ẇ, w), ``psi_s`` = (Ĩ/λ) sin λ x_g (ψ̇, ψ), ``cx`` = λ cos λ x_g (w,x),
    ``psi_x`` = Ĩ cos λ x_g (ψ,x), ``c`` = cos λ x_g.
    """
    idx: tuple
    factor: float
    s: np.ndarray
    psi_s: np.ndarray
    cx: np.ndarray
    psi_x: np.ndarray
    c: np.ndarray

    def field(self, table, v):
        """Values at the nodes of Σ_k table[:, k] v[idx[k]] (SX column, G)."""
        return ca.mtimes(ca.DM(table), ca.vertcat(*[v[i] for i in self.idx]))


def wall_blocks(coords, x, rho_F: float, L: float, R: float) -> tuple:
    """One :class:`WallBlock` per (n, family) of the w coordinates (docs/physics.md §4.1, §7.2)."""
    lam = _wave_numbers(coords, L)
    groups: dict = {}
    for i, c in enumerate(coords):
        if c.field == "w":
            groups.setdefault((c.n, c.family if c.n else None), []).append(i)
    out = []
    for (n, _), idx in groups.items():
        lk = lam[idx]
        It = np.array([bessel_ratio(n, v, R) for v in lk])
        S, C = np.sin(np.outer(x, lk)), np.cos(np.outer(x, lk))
        out.append(WallBlock(tuple(idx), 0.5 * rho_F * c_n(n) * R, S, S * (It / lk), C * lk,
                             C * It, C))
    return tuple(out)


@dataclass(frozen=True, eq=False)
class TravellingWallFluid:
    """§7.2 additions: ΔE_G − ΔV_F with U(x, t) = U(0, t) + ΔU(x, t) under the x-integral.

    The wall density of docs/physics.md §4.1 at the Gauss nodes, per (n, family) block:
    ΔE_G = Σ_g w_g ΔU_g ½ρ_F c_n R (ψ̇ w,x + ẇ ψ,x)(x_g),
    ΔV_F = −Σ_g w_g (U_g² − U_0²) ½ρ_F c_n R ψ,x w,x (x_g),
    i.e. E_G = q̇ᵀ B q and K_F of :func:`wall_node_matrices` minus their uniform parts U_0 A1,
    U_0² K1 (U_0 = U(0, t), the signal of the §4 terms). B is not antisymmetric: its symmetric
    part acts only through Ḃ (AD of the Lagrangian, t explicit). Evaluating the density at
    the nodes costs O(G N) instead of O(G N²) for the matrices. Role GYROSCOPIC (a Lagrangian
    term, sign +1), J.
    """
    source: WaveSource
    x: np.ndarray
    w: np.ndarray
    blocks: tuple
    pairs: tuple = ()
    Bg: np.ndarray = None     # (pairs, G) of :func:`wall_node_matrices`, for :meth:`mx_parts`
    Kg: np.ndarray = None
    role: ClassVar[Role] = Role.GYROSCOPIC
    domain: ClassVar[str] = "modal"

    def mx_parts(self, coords, P):
        """("B", rows, cols, ΔB entries) and ("K", rows, cols, ΔK entries) (see
        :func:`casfsi.model.mx_backend.direct_terms_mx`)."""
        dU = self.source.nodes(self.x, P)[0]
        k, l = [r for r, _ in self.pairs], [c for _, c in self.pairs]
        return [("B", k, l, ca.mtimes(ca.DM(self.Bg), dU)),
                ("K", k, l, ca.mtimes(ca.DM(self.Kg), dU * (2.0 * P["U"] + dU)))]

    def modal_expr(self, coords, q, qd, P):
        dU = self.source.nodes(self.x, P)[0]
        U0 = P["U"]
        wg = ca.DM(self.w)
        eg = wg * dU                                   # weights of ΔE_G
        ev = wg * dU * (2.0 * U0 + dU)                 # weights of −ΔV_F
        out = 0.0
        for b in self.blocks:
            psi_d, w_x = b.field(b.psi_s, qd), b.field(b.cx, q)
            w_d, psi_x = b.field(b.s, qd), b.field(b.psi_x, q)
            out += b.factor * (ca.dot(eg, psi_d * w_x + w_d * psi_x) + ca.dot(ev, psi_x * w_x))
        return out


# ------------------------------------------------------------------ §7.3 inlet/outlet
def lommel_matrix(coords, L: float, R: float) -> tuple:
    """S_kl = ∫₀^R Ĩ_k(r) Ĩ_l(r) r dr (m²) for w coordinates of the same n and family (§7.3).

    Lommel: S_kl = R (λ_k Ĩ_l − λ_l Ĩ_k)/(λ_k² − λ_l²) (k ≠ l, Ĩ = Ĩ(R)) and
    S_kk = (R²/2)[(1 + n²/(λR)²) Ĩ_k² − 1] (docs/physics.md §7.3 formulas divided by I_n'(λR)²).
    Returns (pairs, values).
    """
    lam = _wave_numbers(coords, L)
    pairs = _w_blocks(coords)
    vals = []
    for k, l in pairs:
        n = coords[k].n
        Ik, Il = bessel_ratio(n, lam[k], R), bessel_ratio(n, lam[l], R)
        if coords[k].m == coords[l].m:
            vals.append(0.5 * R**2 * ((1.0 + n**2 / (lam[k] * R)**2) * Ik**2 - 1.0))
        else:
            vals.append(R * (lam[k] * Il - lam[l] * Ik) / (lam[k]**2 - lam[l]**2))
    return pairs, np.array(vals)


def section_integrals(coords, L: float, R: float, nodes: int = RADIAL_NODES) -> np.ndarray:
    """J_k = ∫₀^R Ĩ_k(r) r dr (m²) per coordinate (0 for u, v): R/λ for n = 0 (closed form),
    Gauss–Legendre in r with ``nodes`` points for n ≥ 1 (smooth integrand)."""
    lam = _wave_numbers(coords, L)
    s, ws = np.polynomial.legendre.leggauss(nodes)
    r, wr = 0.5 * R * (s + 1.0), 0.5 * R * ws
    out = np.zeros(len(coords))
    for i, c in enumerate(coords):
        if c.field != "w":
            continue
        out[i] = R / lam[i] if c.n == 0 else float(wr @ (bessel_ratio(c.n, lam[i], R, r) * r))
    return out


def _outlet_signs(coords, pairs, outlet):
    """cos λ_k x_o cos λ_l x_o at the outlet section: 1 (x_o = 2L) or (−1)^(m_k+m_l) (x_o = L)."""
    if outlet == "2L":
        return np.ones(len(pairs))
    return np.array([(-1.0) ** (coords[k].m + coords[l].m) for k, l in pairs])


@dataclass(frozen=True, eq=False)
class InletOutletGyroscopic:
    """E_G,io = ½ ρ_F Σ c_n S_kl w_k ẇ_l [s_kl U(x_o, t) − U(0, t)] (docs/physics.md §7.3), J.

    x_o = 2L (default, s_kl = 1: ΔU_io = ΔU(2L, t), zero without waves) or L
    (``pulse_wave.outlet = "L"``, s_kl = (−1)^(m_k+m_l)). Symmetric in (k, l): contributes
    only ½ Ġ_io q, G_io = ρ_F ΔU_io c_n S. Role GYROSCOPIC.
    """
    source: WaveSource
    L: float
    rho_F: float
    outlet: str
    pairs: tuple
    coef: np.ndarray          # ½ ρ_F c_n S_kl per pair
    signs: np.ndarray
    role: ClassVar[Role] = Role.GYROSCOPIC
    domain: ClassVar[str] = "modal"

    def _factors(self, P):
        xo = 2.0 * self.L if self.outlet == "2L" else self.L
        dU = self.source.nodes([xo], P)[0][0]
        U0 = P["U"]
        return [self.coef[r] * (dU if self.signs[r] == 1.0 else self.signs[r] * (U0 + dU) - U0)
                for r in range(len(self.pairs))]

    def mx_parts(self, coords, P):
        """("B", rows = ẇ index, cols = w index, entries)."""
        if not self.pairs:
            return []
        return [("B", [l for _, l in self.pairs], [k for k, _ in self.pairs],
                 ca.vertcat(*self._factors(P)))]

    def modal_expr(self, coords, q, qd, P):
        return sum((f * q[k] * qd[l] for f, (k, l) in zip(self._factors(P), self.pairs)), 0.0)


# ------------------------------------------------------------------ §7.4 loads
@dataclass(frozen=True, eq=False)
class PulseWaveLoads:
    """Q^pw_(m,0) = −ρ_F (2πR/λ_m) ∫ U U,x cos λ_m x dx + ρ_F (2πR/λ_m²) ∫ U,xt sin λ_m x dx
    on the n = 0 w coordinates (physics.md §7.4), as the work W = Σ Q_j q_j (N · m). Role WORK."""
    source: WaveSource
    x: np.ndarray
    rows: tuple               # coordinate indices (n = 0 w)
    Cg: np.ndarray            # −w_g ρ_F (2πR/λ) cos λ x_g, (rows, G)
    Sg: np.ndarray            # w_g ρ_F (2πR/λ²) sin λ x_g
    role: ClassVar[Role] = Role.WORK
    domain: ClassVar[str] = "modal"

    def _loads(self, P):
        dU, _, Ux, Uxt = self.source.nodes(self.x, P)
        U0 = P["U"]
        return ca.mtimes(ca.DM(self.Cg), (U0 + dU) * Ux) + ca.mtimes(ca.DM(self.Sg), Uxt)

    def mx_parts(self, coords, P):
        """("Q", coordinate indices, generalized loads)."""
        return [("Q", list(self.rows), self._loads(P))] if self.rows else []

    def modal_expr(self, coords, q, qd, P):
        Q = self._loads(P) if self.rows else []
        return sum((Q[i] * q[j] for i, j in enumerate(self.rows)), 0.0)


def pulse_wave_load_tables(coords, x, w, rho_F, L, R):
    rows = tuple(_axisymmetric(coords, "w"))
    lam = _wave_numbers(coords, L)
    Cg = np.array([-w * rho_F * 2 * np.pi * R / lam[j] * np.cos(lam[j] * x) for j in rows])
    Sg = np.array([w * rho_F * 2 * np.pi * R / lam[j]**2 * np.sin(lam[j] * x) for j in rows])
    return rows, Cg.reshape(len(rows), x.size), Sg.reshape(len(rows), x.size)


# ------------------------------------------------------------------ §5.2 / §6 with waves
def axisymmetric_shapes(basis, field: str, x: np.ndarray, R: float) -> np.ndarray:
    """R ∫₀^{2π} φ_k(x_g, θ) dθ for every coordinate (columns N..N+K−1: the auxiliary û
    shapes) of ``field``, at the nodes x: (G, N + K) array, m (0 for n ≠ 0 shapes)."""
    from ..model.quadrature import integrate_product
    shapes = list(basis.shapes) + list(basis.aux)
    out = np.zeros((x.size, len(shapes)))
    for k, shp in enumerate(shapes):
        if shp.field != field:
            continue
        ty = integrate_product((shp.y,), basis.ly)
        if ty != 0.0:
            out[:, k] = R * ty * shp.x(x, basis.lx)
    return out


@dataclass(frozen=True, eq=False)
class TravellingPressure:
    """Addition of the travelling transmural pressure: ∫∫ [p_m(x, t) − p_m(0, t)] w R dx dθ
    (docs/physics.md §5.2, §7.1), J. Role WORK."""
    source: WaveSource
    x: np.ndarray
    Wg: np.ndarray            # (N, G): w_g R ∫ φ_k dθ of the w shapes
    role: ClassVar[Role] = Role.WORK
    domain: ClassVar[str] = "modal"

    def mx_parts(self, coords, P):
        """("Q", rows, Δp loads)."""
        rows = [k for k in range(self.Wg.shape[0]) if np.any(self.Wg[k])]
        dp = self.source.nodes(self.x, P)[0]
        return [("Q", rows, ca.mtimes(ca.DM(self.Wg[rows]), dp))] if rows else []

    def modal_expr(self, coords, q, qd, P):
        dp = self.source.nodes(self.x, P)[0]
        loads = _combine(self.Wg, dp)
        return sum((loads[k] * q[k] for k in range(len(loads)) if np.any(self.Wg[k])),
                   0.0)


def _sabs(v):
    return v * ca.fabs(v)


@dataclass(frozen=True, eq=False)
class TravellingViscousLoads:
    """Viscous loads of physics.md §6 with U(x, t) (wave case), addition over the uniform-U term.

    With g(x, t) = f U|U|/(4R) + U,t (pointwise U(x, t)) and g_0 its value with U(0, t):
    pointwise form P = ρ_F g (L/2 − x); integral form P = ρ_F ∫_x^{L/2} g dξ, whose work on a
    shape φ is ρ_F ∫₀^L g(ξ) Φ(ξ) dξ with Φ(ξ) = ∫₀^ξ φ (ξ < L/2), −∫_ξ^L φ (ξ > L/2) — smooth
    on each quadrature panel. τ_x = ρ_F [f U|U|/8 + (R/2) U,t] pointwise. The addition uses
    g − g_0 and τ_x − τ_x,0; u includes û (auxiliary amplitudes ``aux(q)``). J. Role WORK.
    f is the Darcy friction factor (-), the runtime parameter ``P["viscous.friction_factor"]``.
    """
    source: WaveSource
    x: np.ndarray
    R: float
    rho_F: float
    Pw: np.ndarray            # (N + K, G): pressure-drop kernel (w shapes)
    Tu: np.ndarray            # (N + K, G): w_g R ∫ u-shape dθ
    pressure_drop: bool = True
    wall_traction: bool = True
    traction_acceleration: bool = True
    aux: object = None
    aux_tables: AuxQuadratic | None = None   # a(q) as quadratic forms, for :meth:`mx_parts`
    role: ClassVar[Role] = Role.WORK
    domain: ClassVar[str] = "modal"

    def _node_loads(self, P):
        """[(table, node coefficients)] of the pressure drop and the traction."""
        dU, dUt, _, _ = self.source.nodes(self.x, P)
        U0 = P["U"]
        f = P["viscous.friction_factor"]          # runtime: declared with [viscous]
        dss = _sabs(U0 + dU) - _sabs(U0)          # node columns (elementwise)
        out = []
        if self.pressure_drop:
            out.append((self.Pw, self.rho_F * (f * dss / (4.0 * self.R) + dUt)))
        if self.wall_traction:
            acc = 0.5 * self.R if self.traction_acceleration else 0.0
            out.append((self.Tu, self.rho_F * (f * dss / 8.0 + acc * dUt)))
        return out

    def mx_parts(self, coords, P):
        """("Q", rows of q, loads) per load kind; the loads Q_a on the û amplitudes
        a(q) = ½ qᵀH_k q + g_kᵀ q + c_k as their work's quadratic form (:class:`AuxQuadratic`):
        ("K", rows, cols, −Σ_k Q_a,k H_k) and ("Q", rows, Σ_k Q_a,k g_k), so the MX model needs
        no J_a = ∂a/∂q (an unrolled SX Function of N × K entries) for these loads."""
        parts, qa = [], None
        A = self.aux_tables
        for table, coefs in self._node_loads(P):
            nq = table.shape[0] if A is None else A.n
            rows = [k for k in range(nq) if np.any(table[k])]
            if rows:
                parts.append(("Q", rows, ca.mtimes(ca.DM(table[rows]), coefs)))
            if A is not None and np.any(table[nq:]):
                la = ca.mtimes(ca.DM(table[nq:]), coefs)
                qa = la if qa is None else qa + la
        if qa is not None:
            if A.h_rows:
                parts.append(("K", list(A.h_rows), list(A.h_cols), -ca.mtimes(ca.DM(A.H), qa)))
            if A.g_rows:
                parts.append(("Q", list(A.g_rows), ca.mtimes(ca.DM(A.G), qa)))
        return parts

    def modal_expr(self, coords, q, qd, P):
        y = q if self.aux is None else ca.vertcat(q, _aux_values(self.aux, q))
        return sum((_load_work(table, coefs, y) for table, coefs in self._node_loads(P)), 0.0)


@dataclass(frozen=True, eq=False)
class AuxQuadratic:
    """The û amplitudes a(q) (m) as quadratic forms a_k = ½ qᵀH_k q + g_kᵀ q + c_k (docs/physics.md
    §1.7: slopes squared plus the imperfection's linear part), as tables: ``H`` (n_pos, K) with
    H[r, k] = (H_k)[h_rows[r], h_cols[r]] (1/m) on the union of the Hessians' nonzero positions,
    ``G`` (n_g, K) with G[r, k] = (g_k)[g_rows[r]] (-). ``n`` = N, the number of q."""
    n: int
    h_rows: tuple
    h_cols: tuple
    H: np.ndarray
    g_rows: tuple
    G: np.ndarray


def aux_quadratic(aux, n: int) -> AuxQuadratic | None:
    """:class:`AuxQuadratic` of ``aux`` (q -> SX amplitudes) over n coordinates: the exact
    Hessians and gradients at q = 0 of the SX expressions; None when a Hessian depends on q
    (not quadratic: the loads then go through J_a as before)."""
    qs = ca.SX.sym("q", n)
    a = ca.SX(aux(qs))
    hess = [ca.hessian(a[k], qs)[0] for k in range(a.numel())]
    if any(ca.depends_on(h, qs) for h in hess):
        return None
    Hs = [np.array(ca.evalf(h)) for h in hess]
    g = np.array(ca.evalf(ca.substitute(ca.jacobian(a, qs), qs, ca.DM.zeros(n)))).reshape(-1, n)
    pos = sorted({(int(r), int(c)) for h in Hs for r, c in zip(*np.nonzero(h))},
                 key=lambda rc: (rc[1], rc[0]))
    H = np.array([[h[r, c] for h in Hs] for r, c in pos]).reshape(len(pos), len(Hs))
    g_rows = tuple(int(i) for i in np.nonzero(np.any(g != 0.0, axis=0))[0])
    return AuxQuadratic(n, tuple(r for r, _ in pos), tuple(c for _, c in pos), H, g_rows,
                        g[:, list(g_rows)].T.reshape(len(g_rows), len(Hs)))


def _aux_values(aux, q):
    """û amplitudes a(q): SX directly, MX through an SX Function of q."""
    if isinstance(q, ca.MX):
        qs = ca.SX.sym("q", q.numel())
        return ca.Function("aux", [qs], [aux(qs)])(q)
    return aux(q)


def _load_work(table, coefs, y):
    loads = _combine(table, coefs)
    return sum((loads[k] * y[k] for k in range(len(loads)) if np.any(table[k])), 0.0)


def pressure_drop_kernel(basis, x, w, R, form: str) -> np.ndarray:
    """(N + K, G) kernel of the pressure-drop work: w_g (L/2 − x_g) R∫φ dθ (pointwise) or
    w_g Φ(x_g) (integral form, :class:`TravellingViscousLoads`) for the w shapes, m²."""
    L = basis.lx
    if form == "pointwise":
        return (axisymmetric_shapes(basis, "w", x, R) * (w * (0.5 * L - x))[:, None]).T
    if form != "integral":
        raise ValueError(f"viscous.pressure_drop_form: 'pointwise' or 'integral', got {form!r}")
    # Φ(ξ) by Gauss–Legendre on [0, ξ] or [ξ, L] (the shapes are smooth: 32 nodes exact
    # for the polynomial-trigonometric profiles of the basis up to m ≈ 20)
    s, ws = np.polynomial.legendre.leggauss(64)
    out = np.zeros((x.size, basis.n + len(basis.aux)))
    for g, xi in enumerate(x):
        lo, hi, sign = (0.0, xi, 1.0) if xi < 0.5 * L else (xi, L, -1.0)
        xs, wx = lo + 0.5 * (hi - lo) * (s + 1.0), 0.5 * (hi - lo) * ws
        out[g] = sign * w[g] * (wx @ axisymmetric_shapes(basis, "w", xs, R))
    return out.T


# ------------------------------------------------------------------ §7.5 flux terms
def _end_values(source, L, P):
    """(ΔU, Δ(U U,x), Δ(U²)) between x = 2L and x = 0 (docs/physics.md §7.5)."""
    dU, _, Ux, _ = source.nodes([0.0, 2.0 * L], P)
    U0 = P["U"]
    U2 = U0 + dU[1]
    return dU[1], U2 * Ux[1] - U0 * Ux[0], U2**2 - U0**2


@dataclass(frozen=True, eq=False)
class FluxPotential:
    """F1: V_F,io = −½ ρ_F Δ(U U,x) Σ c_n S_kl w_k w_l (physics §7.5, proposal), J; POTENTIAL."""
    source: WaveSource
    L: float
    pairs: tuple
    coef: np.ndarray          # ½ ρ_F c_n S_kl
    role: ClassVar[Role] = Role.POTENTIAL
    domain: ClassVar[str] = "modal"

    def mx_parts(self, coords, P):
        """("K", rows, cols, entries) with V = ½ Σ entries q_k q_l."""
        _, dUUx, _ = _end_values(self.source, self.L, P)
        return [("K", [k for k, _ in self.pairs], [l for _, l in self.pairs],
                 -2.0 * dUUx * ca.DM(self.coef))] if self.pairs else []

    def modal_expr(self, coords, q, qd, P):
        _, dUUx, _ = _end_values(self.source, self.L, P)
        return -dUUx * _bilinear(self.pairs, self.coef, q, q)


@dataclass(frozen=True, eq=False)
class FluxForces:
    """F2 (a, b) and F3 of physics §7.5 (proposal): left-hand-side terms Φ^flux(q, q̇, t), returned
    with the right-hand-side sign (−Φ) by :meth:`force`, N. ``domain = "force"``.

    F2a (w_k): ρ_F Σ_l c_n S_kl [ΔU ẇ_l + Δ(UU,x) w_l] − ρ_F ΔU c_n J_k Σ_i u̇_i;
    F2b (u_i): −½ ρ_F Δ(U²) πR² δ_n0 − ρ_F Σ_k c_n J_k [ΔU ẇ_k + Δ(UU,x) w_k];
    F3 (w_k): ρ_F c_n R Ĩ_k Σ_l λ_l w_l ∫₀^L [U(x)² − U(2L − x)²] cos λ_k x cos λ_l x dx
    (sums within the same n and family; u_i of the cos basis).
    """
    source: WaveSource
    L: float
    R: float
    rho_F: float
    parts: tuple              # subset of ("F2", "F3")
    pairs: tuple              # w-w pairs
    S: np.ndarray             # ρ_F c_n S_kl
    uw: tuple                 # (i_u, k_w, ρ_F c_n J_k) pairs of the same n and family
    u0: tuple                 # u coordinates with n = 0
    x: np.ndarray
    w: np.ndarray
    blocks: tuple             # WallBlock per (n, family), for F3
    role: ClassVar[Role] = Role.WORK
    domain: ClassVar[str] = "force"

    def force(self, coords, q, qd, P):
        N = q.numel()
        phi = [0.0] * N
        if "F2" in self.parts:
            dU, dUUx, dU2 = _end_values(self.source, self.L, P)
            for r, (k, l) in enumerate(self.pairs):
                phi[k] += self.S[r] * (dU * qd[l] + dUUx * q[l])
            for i, k, cJ in self.uw:
                phi[k] -= cJ * dU * qd[i]
                phi[i] -= cJ * (dU * qd[k] + dUUx * q[k])
            for i in self.u0:
                phi[i] -= 0.5 * self.rho_F * dU2 * np.pi * self.R**2
        if "F3" in self.parts:
            dU = self.source.nodes(self.x, P)[0]
            dUr = self.source.nodes(2.0 * self.L - self.x, P)[0]
            U0 = P["U"]
            diff = ca.DM(self.w) * ((dU - dUr) * (2.0 * U0 + dU + dUr))
            for b in self.blocks:          # ρ_F c_n R Ĩ_k Σ_g cos λ_k x_g (w_g diff_g w,x(x_g))
                f3 = ca.mtimes(ca.DM(b.psi_x).T, diff * b.field(b.cx, q)) * (2.0 * b.factor)
                for j, k in enumerate(b.idx):
                    phi[k] += f3[j]
        return -ca.vertcat(*phi)


# ------------------------------------------------------------------ the terms of a case
def has_waves(case) -> bool:
    """True when the case asks for pulse-wave propagation (a finite ``flow.wave_speed``)."""
    return case.structure.kind == "shell" and math.isfinite(case.wave_speed)


def quadrature_of_case(case, phase_max: float = PHASE_MAX):
    """(x, w) of :func:`wave_quadrature` for a case: m_max over its coordinates, N the larger
    number of flow and pressure harmonics."""
    m_max = max(c.m for c in case.basis.coordinates)
    return wave_quadrature(float(case.structure.L), m_max, n_harmonics(case), phase_max)


def n_harmonics(case) -> int:
    """N: the larger number of flow and pressure harmonics of the case."""
    return max(len(case.flow.coefficients()[1]), len(case.pressure.a_p))


def describe(case, phase_max: float = PHASE_MAX) -> dict | None:
    """The ``system.meta["pulse_wave"]`` record: wave speed (m/s), quadrature nodes, the
    phase bound and the largest Ω (rad/s) it covers at that speed; None without waves."""
    if not has_waves(case):
        return None
    x, _ = quadrature_of_case(case, phase_max)
    N, c0, L = n_harmonics(case), case.wave_speed, float(case.structure.L)
    pw = case.pulse_wave
    return {"wave_speed": c0, "x_nodes": int(x.size), "phase_max": phase_max,
            "Omega_max_at_wave_speed": phase_max * c0 / (max(N, 1) * L),
            "io_terms": pw.io_terms, "load_terms": pw.load_terms,
            "flux_terms": list(pw.flux_terms), "outlet": pw.outlet}


def pulse_wave_terms(case, basis, aux=None, phase_max: float = PHASE_MAX) -> list:
    """The §7 terms of a shell case with a finite wave speed ([] otherwise).

    Parameters
    ----------
    case : Case;  basis : its ModalBasis (with the û auxiliary shapes when on)
    aux : callable q -> û amplitudes (SX), or None
    phase_max : see :func:`wave_quadrature`
    """
    if not has_waves(case):
        return []
    s, pw = case.structure, case.pulse_wave
    if getattr(case.pressure, "follower", False):
        raise NotImplementedError("pressure.follower = true with a finite flow.wave_speed: the "
                                  "follower work of a travelling p_m(x, t) is not implemented")
    if pw.flux_terms and pw.outlet != "2L":
        raise NotImplementedError("pulse_wave.flux_terms are formulated for the end sections "
                                  "x = 0, 2L (docs/physics.md §7.5); use pulse_wave.outlet = '2L'")
    coords = tuple(case.basis.coordinates)
    L, R, rho = float(s.L), float(s.R), float(case.fluid.rho)
    x, w = quadrature_of_case(case, phase_max)
    flow, pres = WaveSource(case, "flow"), WaveSource(case, "pressure")
    terms = []
    if case.fluid.kind == "internal":
        pairs, Bg, Kg = wall_node_matrices(coords, x, w, rho, L, R)
        terms.append(TravellingWallFluid(flow, x, w, wall_blocks(coords, x, rho, L, R),
                                         tuple(pairs), Bg, Kg))
        if pw.io_terms:
            sp, Sv = lommel_matrix(coords, L, R)
            coef = np.array([0.5 * rho * c_n(coords[k].n) * v for (k, _), v in zip(sp, Sv)])
            terms.append(InletOutletGyroscopic(flow, L, rho, pw.outlet, tuple(sp), coef,
                                               _outlet_signs(coords, sp, pw.outlet)))
        if pw.load_terms:
            rows, Cg, Sg = pulse_wave_load_tables(coords, x, w, rho, L, R)
            terms.append(PulseWaveLoads(flow, x, rows, Cg, Sg))
        if pw.flux_terms:
            terms += _flux_terms(case, coords, x, w, flow, pw.flux_terms)
    if case.pressure.a_p:
        Wg = (axisymmetric_shapes(basis, "w", x, R) * w[:, None]).T[:basis.n]
        terms.append(TravellingPressure(pres, x, Wg))
    v = case.viscous
    if v is not None and (v.pressure_drop or v.wall_traction):
        Pw = pressure_drop_kernel(basis, x, w, R, v.pressure_drop_form)
        Tu = (axisymmetric_shapes(basis, "u", x, R) * w[:, None]).T
        if aux is None:
            Pw, Tu = Pw[:basis.n], Tu[:basis.n]
        terms.append(TravellingViscousLoads(flow, x, R, rho, Pw, Tu,
                                            v.pressure_drop, v.wall_traction,
                                            v.traction_acceleration, aux,
                                            None if aux is None else aux_quadratic(aux, basis.n)))
    return terms


def _flux_terms(case, coords, x, w, flow, parts):
    L, R, rho = float(case.structure.L), float(case.structure.R), float(case.fluid.rho)
    if case.structure.axial_end == "sine" and "F2" in parts:
        raise NotImplementedError("pulse_wave.flux_terms F2 assume the cos basis of u")
    sp, Sv = lommel_matrix(coords, L, R)
    half = np.array([0.5 * rho * c_n(coords[k].n) * v for (k, _), v in zip(sp, Sv)])
    out = []
    if "F1" in parts:
        out.append(FluxPotential(flow, L, tuple(sp), half))
    rest = tuple(p for p in ("F2", "F3") if p in parts)
    if rest:
        J = section_integrals(coords, L, R)
        uw = tuple((i, k, rho * c_n(coords[k].n) * J[k]) for i, cu in enumerate(coords)
                   if cu.field == "u" for k, ck in enumerate(coords)
                   if ck.field == "w" and _same_theta(cu, ck))
        u0 = tuple(_axisymmetric(coords, "u"))
        out.append(FluxForces(flow, L, R, rho, rest, tuple(sp), 2.0 * half, uw, u0, x, w,
                              wall_blocks(coords, x, rho, L, R)))
    return out


# ------------------------------------------------------------------ heart rate
def bpm(omega):
    """Heart rate in beats per minute of a circular frequency Ω (rad/s): 60 Ω/(2π).

    Ω (``flow.Omega``, rad/s) is the runtime parameter; a continuation "in bpm" is a
    continuation in Ω read on the axis bpm(Ω) (a linear rescaling: same branch, same special
    points).

    >>> round(bpm(2 * math.pi), 12)
    60.0
    """
    return 60.0 * np.asarray(omega, float) / (2.0 * math.pi) if np.ndim(omega) else \
        60.0 * float(omega) / (2.0 * math.pi)


def omega_from_bpm(rate):
    """Ω = 2π·rate/60 rad/s of a heart rate in bpm (for ``--set flow.Omega=...``, ``--from``)."""
    return 2.0 * math.pi * np.asarray(rate, float) / 60.0 if np.ndim(rate) else \
        2.0 * math.pi * float(rate) / 60.0
