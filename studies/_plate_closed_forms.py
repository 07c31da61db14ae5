"""Closed forms of the plate in channel flow (docs/physics.md §3–4) and the 13-dof quick set.

Shared by :mod:`studies.plate_pulsatile`, :mod:`studies._plate_claim` and
:mod:`studies.convergence` without importing one study from another. Units SI (m, kg, s, rad/s).
"""
from __future__ import annotations

import math

#: The 13-dof set of physics §3.2 as case overrides (w11 w21 w31; u21 u41 u61 u81; v12 v14 v16 v18
#: v22 v34).
QUICK_BASIS = {"basis.w": [{"m": [1, 2, 3], "n": [1]}],
               "basis.u": [{"m": [2, 4, 6, 8], "n": [1]}],
               "basis.v": [{"m": [1], "n": [2, 4, 6, 8]}, {"m": [2], "n": [2]},
                           {"m": [3], "n": [4]}]}


def plate_constants(case) -> dict:
    """D, ρh, ρ_f, H, a, b of a plate case (SI)."""
    s, m = case.structure, case.material
    D = m.E * s.h ** 3 / (12 * (1 - m.nu ** 2))
    return {"D": D, "rho_h": m.rho * s.h, "rho_f": case.fluid.rho, "H": case.fluid.H,
            "a": s.a, "b": s.b, "h": s.h}


def g_mn(case, m: int, n: int) -> float:
    """coth(μ_mn H)/μ_mn, μ_mn = π√((m/a)² + (n/b)²) (docs/physics.md §4.2), m."""
    c = plate_constants(case)
    mu = math.pi * math.hypot(m / c["a"], n / c["b"])
    return 1.0 / (math.tanh(mu * c["H"]) * mu)


def omega_vacuo(case, m: int, n: int) -> float:
    """In-vacuo ω_mn = π²((m/a)² + (n/b)²)√(D/(ρh)), rad/s."""
    c = plate_constants(case)
    return math.pi ** 2 * ((m / c["a"]) ** 2 + (n / c["b"]) ** 2) * math.sqrt(c["D"] / c["rho_h"])


def omega_water(case, m: int, n: int) -> float:
    """ω_mn with the added mass ρ_f (ab/4) g_mn of the channel (single mode: exact here, the
    quiescent w modes being uncoupled), rad/s."""
    c = plate_constants(case)
    return omega_vacuo(case, m, n) / math.sqrt(1.0 + c["rho_f"] * g_mn(case, m, n) / c["rho_h"])


def divergence_single_mode(case, m: int = 1, n: int = 1) -> dict:
    """Single-mode divergence speed of w_mn: K_p = U² k_f, K_p = (ab/4) D μ⁴ (physics §4.2, §4.3).

    ``galerkin``: k_f = ρ_f (ab/4) Σ_{r ≤ M_Φ} g_rn (2 α_m β_mr)², M_Φ the largest m of w in the
    case, β_pr = r[1 − (−1)^{p+r}]/(π(r² − p²)); ``exact``: k_f = ρ_f (ab/4) g_mn α_m². Both are
    returned (m/s); ``"U"`` is the one of the case's potential.
    """
    c = plate_constants(case)
    a, b = c["a"], c["b"]
    mu = math.pi * math.hypot(m / a, n / b)
    Kp = a * b / 4 * c["D"] * mu ** 4
    alpha = m * math.pi / a
    M_phi = max(co.m for co in case.basis.coordinates if co.field == "w")
    kg = 0.0
    for r in range(1, M_phi + 1):
        if (m + r) % 2 == 1:
            beta = r * (1 - (-1) ** (m + r)) / (math.pi * (r * r - m * m))
            kg += g_mn(case, r, n) * (2 * alpha * beta) ** 2
    kg *= c["rho_f"] * a * b / 4
    ke = c["rho_f"] * a * b / 4 * g_mn(case, m, n) * alpha ** 2
    out = {"mode": f"w{m},{n}", "K_p": Kp,
           "U_galerkin": math.sqrt(Kp / kg) if kg > 0 else math.inf,
           "U_exact": math.sqrt(Kp / ke)}
    out["U"] = out["U_galerkin"] if case.fluid.potential == "galerkin" else out["U_exact"]
    return out
