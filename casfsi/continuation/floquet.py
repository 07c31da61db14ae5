"""Floquet multipliers of periodic orbits from the collocation Jacobian.

Condensation
    On mesh interval j the linearised collocation equations read
    ``A0_j x_j + [A_I,j  A_1,j] [y_j; x_{j+1}] = 0`` (y: the interior node values). Eliminating
    y_j (one batched dense solve over all intervals) gives the transfer matrix
    ``x_{j+1} = M_j x_j`` of the discretised variational equation; the monodromy matrix is
    ``M = M_{NTST-1} ··· M_1 M_0`` and its eigenvalues are the Floquet multipliers.

Stable path
    Forming the product loses the small multipliers when the M_j grow or shrink strongly
    (stiff or strongly damped orbits). ``method="pencil"`` avoids the product: the multipliers
    are the finite eigenvalues of the block-cyclic pencil
    ``M_j x_j − x_{j+1} = 0 (j < NTST−1),  M_{NTST−1} x_{NTST−1} = μ x_0``
    of size NTST·n, solved by QZ (``scipy.linalg.eig(A, B)``); it has exactly n finite
    eigenvalues. ``method="auto"`` uses the product and switches to the pencil when the
    product's first-order rounding estimate (:func:`product_error`) exceeds ``ERROR_LIMIT``
    while a multiplier is near the unit circle (and NTST·n ≤ ``PENCIL_MAX``), recording why in the warnings.

Self-checks
    Autonomous orbits have a trivial multiplier 1; a distance |μ−1| above the tolerance is a
    warning on the point (``Stability.warnings``), never a silent switch-off. For forced orbits
    :func:`monodromy_by_integration` integrates the variational equations with CVODES as an
    independent check.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca
import numpy as np
import scipy.linalg

try:  # the continuation core defines these (engineer "core")
    from .branch import PointKind, Stability
except ImportError:  # pragma: no cover - stand-ins while core.py/branch.py are written
    import enum

    class PointKind(str, enum.Enum):
        LP = "LP"
        BP = "BP"
        HB = "HB"
        PD = "PD"
        TR = "TR"

    @dataclass(frozen=True)
    class Stability:
        values: np.ndarray
        kind: str
        n_unstable: int
        stable: bool
        warnings: tuple = field(default_factory=tuple)

#: estimated rounding error of the product (:func:`product_error`) above which "auto" uses the
#: block-cyclic pencil, when some multiplier is near the unit circle (a decision at stake)
ERROR_LIMIT = 1e-8
#: largest pencil size NTST·n that "auto" solves densely (QZ costs O((NTST·n)³))
PENCIL_MAX = 800


def transfer_matrices(blocks: np.ndarray, n: int) -> np.ndarray:
    """Condensed transfer matrices M_j (ntst, n, n) from interval Jacobians.

    Parameters
    ----------
    blocks : array (ntst, ncol*n, (ncol+1)*n), ∂R_j/∂(x_j, interior, x_{j+1})
    n : int, number of states
    """
    blocks = np.asarray(blocks, float)
    if blocks.ndim != 3 or blocks.shape[2] != blocks.shape[1] + n:
        raise ValueError(f"blocks must be (ntst, ncol*n, (ncol+1)*n) with n={n}, "
                         f"got {blocks.shape}")
    Y = np.linalg.solve(blocks[:, :, n:], -blocks[:, :, :n])
    return Y[:, -n:, :]


def monodromy(M: np.ndarray) -> np.ndarray:
    """Product M_{N-1} ··· M_0 of transfer matrices (ntst, n, n)."""
    out = M[0]
    for Mj in M[1:]:
        out = Mj @ out
    return out


def pencil_multipliers(M: np.ndarray) -> np.ndarray:
    """Multipliers as the n finite eigenvalues of the block-cyclic pencil (QZ, no product)."""
    N, n, _ = M.shape
    A = np.zeros((N * n, N * n))
    B = np.zeros((N * n, N * n))
    for j in range(N - 1):
        A[j * n:(j + 1) * n, j * n:(j + 1) * n] = M[j]
        A[j * n:(j + 1) * n, (j + 1) * n:(j + 2) * n] = -np.eye(n)
    A[(N - 1) * n:, (N - 1) * n:] = M[N - 1]
    B[(N - 1) * n:, :n] = np.eye(n)
    ab = scipy.linalg.eig(A, B, right=False, homogeneous_eigvals=True)
    alpha, beta = ab[0], ab[1]
    with np.errstate(invalid="ignore", divide="ignore"):
        scale = np.nan_to_num(np.abs(beta) / np.hypot(np.abs(alpha), np.abs(beta)))
    keep = np.argsort(-scale)[:n]
    if np.any(scale[keep] <= 1e-13):
        raise np.linalg.LinAlgError("block-cyclic pencil: fewer than n finite eigenvalues")
    return alpha[keep] / beta[keep]


def multipliers(blocks: np.ndarray, n: int, method: str = "auto"):
    """Floquet multipliers from interval Jacobians (condensed here by :func:`transfer_matrices`;
    see :func:`multipliers_from_transfer`).

    Returns
    -------
    mu : complex array (n,), sorted by decreasing modulus
    info : dict with "method" used, "error_bound" of the product and "warnings" (list of str)
    """
    _check_method(method)
    return multipliers_from_transfer(transfer_matrices(blocks, n), method)


def _check_method(method):
    if method not in ("auto", "product", "pencil"):
        raise ValueError(f"method must be 'auto', 'product' or 'pencil', got {method!r}")


def multipliers_from_transfer(M: np.ndarray, method: str = "auto"):
    """Floquet multipliers from the transfer matrices M_j (ntst, n, n) of a condensation.

    "product": eigenvalues of the monodromy product, with its rounding estimate
    (:func:`product_error`, the product formed once for both); "pencil": the block-cyclic QZ;
    "auto": the product, the pencil when the estimate exceeds ``ERROR_LIMIT`` near the unit
    circle. Returns (mu sorted by decreasing modulus, info) as :func:`multipliers`.
    """
    _check_method(method)
    n = M.shape[1]
    info = {"method": method, "warnings": []}
    mon = None
    if method in ("auto", "product"):
        info["method"] = "product"
        # rounding in the product, to first order: ε Σ_j ‖M_{N-1}…M_{j+1}‖ ‖M_j‖ ‖M_{j-1}…M_0‖;
        # it matters only when a multiplier near the unit circle is within reach of it
        mon, err = _monodromy_and_error(M)
        info["error_bound"] = float(err)
        if method == "auto" and err > ERROR_LIMIT:
            mu_p = np.linalg.eigvals(mon)
            near = np.any(np.abs(np.abs(mu_p) - 1.0) < max(0.1, 1e3 * err))
            if near and M.shape[0] * n <= PENCIL_MAX:
                info["method"] = "pencil"
                info["note"] = f"monodromy product error bound {err:.1e}: used the pencil"
            elif near:
                info["warnings"].append(f"monodromy product error bound {err:.1e} near the "
                                        f"unit circle (pencil too large): multipliers doubtful")
    if info["method"] == "pencil":
        try:
            mu = pencil_multipliers(M)
        except np.linalg.LinAlgError as exc:
            info["method"] = "product"
            info["warnings"].append(f"{exc}: used the product")
            mu = np.linalg.eigvals(mon if mon is not None else monodromy(M))
    else:
        mu = np.linalg.eigvals(mon)
    mu = np.asarray(mu, complex)
    return mu[np.argsort(-np.abs(mu), kind="stable")], info


def product_error(M: np.ndarray) -> float:
    """First-order rounding error estimate of the product M_{N-1}···M_0 (absolute, 2-norm).

    ε Σ_j ‖Q_{j+1}‖ ‖M_j‖ ‖P_{j-1}‖ with P_j = M_j···M_0 and Q_j = M_{N-1}···M_j: realistic
    (measured within a factor 100 of the pencil-vs-product difference on twin-well orbits),
    unlike the bound ε ∏‖M_j‖, which overestimates by up to 1e15 on long unstable orbits.
    """
    return _monodromy_and_error(M)[1]


def _monodromy_and_error(M: np.ndarray):
    """(monodromy, :func:`product_error`) from one pass: the last partial product P_N is the
    monodromy (bit for bit :func:`monodromy`: the same products in the same order)."""
    N, n, _ = M.shape
    P = np.empty((N + 1, n, n))
    Q = np.empty((N + 1, n, n))
    P[0] = Q[N] = np.eye(n)
    for j in range(N):
        P[j + 1] = M[j] @ P[j]
        Q[N - 1 - j] = Q[N - j] @ M[N - 1 - j]
    if n <= 32:
        # small n: the three sets by one batched power iteration (each matrix's iteration is
        # independent of the others: the same numbers as three calls, a third of the numpy
        # calls; 0.50 vs 0.77 ms at NTST 20, n = 18); for large n the copy costs more
        norms = spectral_norms(np.concatenate([Q[1:], M, P[:-1]])).reshape(3, N)
        terms = norms[0] * norms[1] * norms[2]
    else:
        terms = spectral_norms(Q[1:]) * spectral_norms(M) * spectral_norms(P[:-1])
    return P[N].copy(), float(np.finfo(float).eps * np.sum(terms))


def spectral_norms(M: np.ndarray, iterations: int = 8) -> np.ndarray:
    """Estimates of ‖M_j‖_2 (ntst,) by batched power iteration on M_jᵀ M_j (from below)."""
    v = np.ones(M.shape[:2] + (1,)) / np.sqrt(M.shape[2])
    est = np.zeros(M.shape[0])
    for _ in range(iterations):
        w = M @ v
        est = np.linalg.norm(w, axis=(1, 2))
        v = np.swapaxes(M, 1, 2) @ w
        v /= np.maximum(np.linalg.norm(v, axis=(1, 2), keepdims=True), 1e-300)
    return np.maximum(est, np.linalg.norm(M, axis=(1, 2)) / np.sqrt(M.shape[2]))


def sparse_monodromy(C_R, C_0: np.ndarray, n: int):
    """Monodromy from the sparse collocation equations (large sparse systems).

    With x_0 as the input, the collocation equations ``C_0 x_0 + C_R y = 0`` (y: all other
    node values, ordered interval by interval) are a block-lower-bidiagonal sparse system;
    one sparse LU (SuperLU, minimum-degree ordering on AᵀA+A, threshold pivoting 0.1) and n
    right-hand sides give every node of the fundamental solution, the last n rows being M.
    Equivalent to the condensation product, without forming the dense interval blocks.

    Returns
    -------
    M : array (n, n), the monodromy;  Y : array (len(y), n), all nodes of Φ(τ) (for
    eigenfunctions)
    """
    import scipy.sparse.linalg as spla
    lu = spla.splu(C_R.tocsc(), permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.1)
    Y = lu.solve(-np.asarray(C_0, float))
    return Y[-n:, :], Y


def blockwise_monodromy(data: np.ndarray, row: np.ndarray, colind: np.ndarray,
                        n: int) -> np.ndarray:
    """Monodromy by interval-wise sparse condensation (large systems with sparse ∂f/∂x).

    Interval j's Jacobian (CSC nonzeros ``data[j]`` in the block pattern ``row``/``colind``,
    columns x_j, interior nodes, x_{j+1}) is split into A0 (x_j columns) and AR (the rest);
    one sparse LU of AR per interval (SuperLU, minimum degree on AᵀA+A, threshold pivoting
    0.1) propagates the fundamental matrix, Φ_{j+1} = last n rows of −AR⁻¹ A0 Φ_j. The same
    arithmetic as the dense condensation, without fill between intervals (about 2× faster
    than one global sparse solve for the N = 25–50 chains).
    """
    import scipy.sparse as sp_
    import scipy.sparse.linalg as spla
    data = np.asarray(data, float)
    nr = row.max() + 1 if row.size else 0
    nb = colind.size - 1
    k0 = int(colind[n])
    indptr0 = colind[:n + 1]
    indptrR = colind[n:] - k0
    X = np.eye(n)
    for dj in data:
        A0 = sp_.csc_matrix((dj[:k0], row[:k0], indptr0), shape=(nr, n))
        AR = sp_.csc_matrix((dj[k0:], row[k0:], indptrR), shape=(nr, nb - n))
        lu = spla.splu(AR, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.1)
        X = lu.solve(-(A0 @ X))[-n:]
    return X


def trivial_index(mu: np.ndarray) -> int:
    """Index of the multiplier closest to 1 (the trivial one of autonomous orbits)."""
    return int(np.argmin(np.abs(np.asarray(mu) - 1.0)))


def nontrivial(mu: np.ndarray, autonomous: bool) -> np.ndarray:
    """Multipliers without the trivial one (autonomous) or all of them (forced)."""
    mu = np.asarray(mu, complex)
    return np.delete(mu, trivial_index(mu)) if autonomous else mu


def classify(mu, autonomous: bool, tol: float = 1e-6, info: dict | None = None) -> Stability:
    """Stability record: multipliers, count outside the unit circle, self-check warnings.

    An autonomous orbit whose multiplier closest to 1 is farther than ``tol`` gets a warning
    (refine the mesh); the count excludes that trivial multiplier. A multiplier with
    ||μ| − 1| within the accuracy estimate (``tol``; for autonomous orbits at least the
    trivial multiplier's offset from 1) is neutral — at a fold, PD or torus point it is on the
    unit circle by definition — and is not counted unstable; when that decides the count
    (|μ| > 1 by less than the estimate) the record says so in its warnings.
    """
    mu = np.asarray(mu, complex)
    warns = list((info or {}).get("warnings", []))
    accuracy = float(tol)
    if autonomous:
        d = abs(mu[trivial_index(mu)] - 1.0)
        accuracy = max(accuracy, d)
        if d > tol:
            warns.append(f"trivial Floquet multiplier off by {d:.2e} > {tol:.0e}: "
                         f"increase ntst")
    rest = nontrivial(mu, autonomous)
    excess = np.abs(rest) - 1.0
    neutral = (excess > 0.0) & (excess <= accuracy)
    if np.any(neutral):
        warns.append(f"{int(np.sum(neutral))} multiplier(s) with |μ| − 1 = "
                     f"{', '.join(f'{e:.1e}' for e in excess[neutral])} within the accuracy "
                     f"estimate {accuracy:.1e}: counted as neutral (on the unit circle), "
                     f"not unstable")
    n_unstable = int(np.sum(excess > accuracy))
    return Stability(values=mu, kind="multipliers", n_unstable=n_unstable,
                     stable=n_unstable == 0, warnings=tuple(warns))


def _signed_min(terms: np.ndarray) -> float:
    """sign(∏ terms) · min |terms| (continuous, zero exactly when a term is)."""
    terms = np.real_if_close(np.asarray(terms), tol=1e6).real if np.iscomplexobj(terms) \
        else np.asarray(terms, float)
    if terms.size == 0:
        return 1.0
    sign = -1.0 if np.sum(terms < 0) % 2 else 1.0
    return float(sign * np.min(np.abs(terms)))


def _real_mask(mu):
    return np.abs(mu.imag) <= 1e-12 * np.maximum(1.0, np.abs(mu))


def pd_test(mu, autonomous: bool) -> float:
    """Period-doubling test: sign(∏_real (μ+1)) · min_real |μ+1| (zero at μ = −1).

    Complex pairs contribute |μ+1|² > 0 to ∏(μ+1), so only real multipliers count.
    """
    rest = nontrivial(mu, autonomous)
    real = rest[_real_mask(rest)].real
    return _signed_min(real + 1.0) if real.size else 1.0


def fold_test(mu, autonomous: bool) -> float:
    """Multiplier through +1 (fold or branch point): sign(∏_real (μ−1)) · min |μ−1|."""
    rest = nontrivial(mu, autonomous)
    real = rest[_real_mask(rest)].real
    return _signed_min(real - 1.0) if real.size else 1.0


def tr_test(mu, autonomous: bool) -> float:
    """Torus (Neimark-Sacker) test from ∏_{i<j} (μ_i μ_j − 1) over non-trivial multipliers.

    The product is real: factors of non-conjugate complex pairs come in conjugate pairs, so
    the sign comes from the conjugate pairs (|μ|² − 1) and the real-real pairs (μ_i μ_j − 1).
    It is continuous when a complex pair collides on the real axis and vanishes when a complex
    pair crosses |μ| = 1 — and also at a neutral saddle μ_i μ_j = 1 (real), which
    :func:`is_torus` tells apart.
    """
    rest = nontrivial(mu, autonomous)
    real = _real_mask(rest)
    terms = []
    upper = rest[(~real) & (rest.imag > 0)]
    terms.extend(np.abs(upper) ** 2 - 1.0)
    r = rest[real].real
    if r.size > 1:
        iu = np.triu_indices(r.size, 1)
        terms.extend(r[iu[0]] * r[iu[1]] - 1.0)
    return _signed_min(np.array(terms)) if terms else 1.0


def is_torus(mu, autonomous: bool, tol: float = 1e-4) -> bool:
    """True when a complex pair (not ±1) lies on the unit circle within ``tol``."""
    rest = nontrivial(mu, autonomous)
    cpx = rest[(~_real_mask(rest)) & (np.abs(rest.imag) > tol)]
    return bool(cpx.size and np.min(np.abs(np.abs(cpx) - 1.0)) < tol)


def bifurcation_tests(mu, autonomous: bool) -> dict:
    """{PointKind.PD: ..., PointKind.TR: ...} for detection by sign change."""
    return {PointKind.PD: pd_test(mu, autonomous), PointKind.TR: tr_test(mu, autonomous)}


def monodromy_by_integration(system, x0, p, T: float, t0: float = 0.0, tol: float = 1e-12):
    """Monodromy matrix Φ(t0+T, t0) from the variational equations integrated with CVODES.

    Parameters
    ----------
    system : System
    x0 : array (n,), state on the orbit at time ``t0``
    p : array, full parameter vector
    T : float, period (s)
    t0 : float, start time (s)
    tol : float, CVODES relative and absolute tolerance

    Returns
    -------
    Phi : array (n, n);  x(t0+T) : array (n,) (equals x0 on a periodic orbit)

    >>> # Phi, xT = monodromy_by_integration(sys, u_orbit0, sys.defaults, 2*np.pi/1.2)
    """
    n = system.n_states
    S = ca.MX if isinstance(system.f_expr, ca.MX) else ca.SX  # MX: rhs, jac_x stay calls
    x = S.sym("x", n)
    Phi = S.sym("Phi", n, n)
    t = S.sym("t")
    pp = S.sym("p", system.n_params)
    f = system.symbolic_functions["rhs"](t, x, pp)
    J = system.symbolic_functions["jac_x"](t, x, pp)
    ode = ca.vertcat(f, ca.vec(ca.mtimes(J, Phi)))
    # time is shifted so that the integrator runs over s ∈ [0, T] with t = t0 + s
    s = S.sym("s")
    ode = ca.substitute(ode, t, t0 + s)
    dae = {"x": ca.vertcat(x, ca.vec(Phi)), "p": pp, "t": s, "ode": ode}
    opts = {"abstol": tol, "reltol": tol, "max_num_steps": 200000}
    F = ca.integrator("variational", "cvodes", dae, 0.0, float(T), opts)
    z0 = np.concatenate([np.asarray(x0, float), np.eye(n).ravel(order="F")])
    from ..dynamics.integrate import call_interruptible   # Ctrl-C: KeyboardInterrupt
    zT = np.asarray(call_interruptible(F, x0=z0, p=np.asarray(p, float))["xf"]).ravel()
    return zT[n:].reshape(n, n, order="F"), zT[:n]


def eigenfunction(blocks, n: int, target: complex, Y=None) -> tuple[np.ndarray, complex]:
    """Floquet eigenfunction at all collocation nodes for the multiplier closest to ``target``.

    The eigenvector v_0 of the monodromy is propagated through the condensed interval solves
    (interior nodes and next mesh value from the previous mesh value), so that the returned
    nodes satisfy the linearised collocation equations and v(1) = μ v(0). ``Y`` (ntst,
    ncol*n, n), the interval solves −B_j⁻¹ A0_j of a condensation, replaces the solve from
    ``blocks`` (then None).

    Returns
    -------
    nodes : array (ntst*ncol+1, n), real part of the eigenfunction, max |·| = 1
    mu : the multiplier used
    """
    if Y is None:  # else the condensed −B_j⁻¹ A0_j (ntst, ncol*n, n) of a condensation
        blocks = np.asarray(blocks, float)
        Y = np.linalg.solve(blocks[:, :, n:], -blocks[:, :, :n])    # (ntst, ncol*n, n)
    M = Y[:, -n:, :]
    w, V = np.linalg.eig(monodromy(M))
    i = int(np.argmin(np.abs(w - target)))
    v = V[:, i]
    if abs(w[i].imag) < 1e-12 * max(1.0, abs(w[i])):  # real multiplier: real eigenvector
        v = np.real(v * np.exp(-1j * np.angle(v[np.argmax(np.abs(v))])))
    out = [v]
    for Yj in Y:
        seg = (Yj @ out[-1]).reshape(-1, n)
        out.extend(list(seg))
    nodes = np.real(np.array(out))
    return nodes / np.max(np.abs(nodes)), complex(w[i])
