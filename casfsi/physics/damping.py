"""Modal (Rayleigh) damping in state space (docs/physics.md §9).

M⁻¹C = diag(2 ζ_j ω_j), i.e. C = M diag(2 ζ_j ω_j) and the damping force −C q̇ adds
−2 ζ_j ω_j q̇_j to q̈_j. ω_j by ``damping.omega_ref``:

* ``"diagonal"``: ω_j = √(K_jj/M_jj), K the Hessian of V at q = 0 with U = 0, no pressure and
  no pre-load, M with the fluid added mass;
* ``"eigen"``: the eigenfrequency of the linear unloaded quiescent mode assigned to q_j (a
  one-to-one assignment maximizing the mass-weighted participation |φ_ij| √M_ii).
"""
from __future__ import annotations

import numpy as np
import scipy.linalg
from scipy.optimize import linear_sum_assignment


def diagonal_omegas(M, K) -> np.ndarray:
    """ω_j = √(K_jj/M_jj), rad/s; ValueError for a coordinate without positive stiffness."""
    kd, md = np.diag(np.asarray(K, float)), np.diag(np.asarray(M, float))
    bad = np.nonzero((kd <= 0.0) | (md <= 0.0))[0]
    if bad.size:
        raise ValueError(f"modal damping: K_jj <= 0 or M_jj <= 0 for coordinates {bad.tolist()}")
    return np.sqrt(kd / md)


def eigen_omegas(M, K) -> np.ndarray:
    """ω of the linear mode assigned to each coordinate (mass-weighted participation), rad/s."""
    M, K = np.asarray(M, float), np.asarray(K, float)
    lam, phi = scipy.linalg.eigh(K, M)
    if np.any(lam <= 0.0):
        raise ValueError("modal damping 'eigen': the linear unloaded system has ω² <= 0")
    weight = np.abs(phi) * np.sqrt(np.diag(M))[:, None]   # (coordinate, mode)
    rows, cols = linear_sum_assignment(-weight)
    omega = np.empty(M.shape[0])
    omega[rows] = np.sqrt(lam[cols])
    return omega


def reference_omegas(M, K, omega_ref: str = "diagonal") -> np.ndarray:
    """ω_j of docs/physics.md §9 for ``omega_ref`` "diagonal" or "eigen", rad/s."""
    if omega_ref == "diagonal":
        return diagonal_omegas(M, K)
    if omega_ref == "eigen":
        return eigen_omegas(M, K)
    raise ValueError(f"damping.omega_ref: must be 'diagonal' or 'eigen', got {omega_ref!r}")


def damping_acceleration(qd, omegas, zetas):
    """−M⁻¹C q̇ = −2 ζ_j ω_j q̇_j (CasADi; ``zetas`` SX or numbers per coordinate), m/s²."""
    import casadi as ca
    return ca.vertcat(*[-2.0 * zetas[j] * float(omegas[j]) * qd[j] for j in range(len(omegas))])


def damping_parameters(case) -> list:
    """The modal damping ratios of a case (runtime, dimensionless; see
    :mod:`casfsi.physics.parameters`): ``damping.zeta`` and ``damping.zeta[<label>]`` for a
    per-label table; none with ``zeta = "qlv"`` (ζ_j = ½ tan δ(ω_j) are then constants)."""
    from .declare import DIMENSIONLESS, Parameter
    d = case.damping
    if d.qlv:
        return []
    return [Parameter("damping.zeta", DIMENSIONLESS, "runtime", d.zeta)] + [
        Parameter(f"damping.zeta[{lab}]", DIMENSIONLESS, "runtime", z, source="damping.zeta")
        for lab, z in d.per_label]
