"""Condensed linear algebra of the collocation matrix (:mod:`.collocation`).

:class:`Condensation` eliminates the interior nodes of every mesh interval by a dense LU of
its block (a second-order fast path for mechanical models), which also gives the Floquet
transfer matrices (:meth:`Condensation.transfer`); :class:`MeshSystem` solves the remaining
block-bidiagonal mesh-point system with its borders; :class:`CondensedLU` puts both together
as the solver of the bordered Newton matrix [[F_u, F_λ], [rowᵀ]] with det sign and log|det|
for the continuation core.
"""
from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import scipy
import scipy.linalg
from scipy.sparse.linalg import splu

from .bordered import bordered_matrix

if TYPE_CHECKING:  # annotations only (collocation imports this module)
    from .collocation import PeriodicProblem
    from .collocation_kernels import CollocationBasis

__all__ = ["Condensation", "MeshSystem", "SparseMeshSystem", "CondensedLU"]


# ---------------------------------------------------------------------------- condensation
#: scipy.linalg's LU and triangular solves take stacks of matrices from SciPy 1.15 on (one
#: Python call instead of one per interval here; SciPy 1.17 still loops over the stack
#: inside, ~30 µs a matrix, which is why small blocks go through numpy's stacked LAPACK);
#: older versions loop here
_BATCHED_LINALG = tuple(int(v) for v in scipy.__version__.split(".")[:2]) >= (1, 15)


def _stacked(fun, *arrays, **kw):
    """``fun`` over a stack of matrices (leading axis): one batched call, or a loop."""
    if _BATCHED_LINALG:
        return fun(*arrays, **kw)
    out = [fun(*args, **kw) for args in zip(*arrays)]
    if isinstance(out[0], tuple):
        return tuple(np.stack(parts) for parts in zip(*out))
    return np.stack(out)


#: matrices up to this size are solved by numpy's batched ``solve`` instead of scipy's
#: triangular solves: scipy's getrs/trtrs cost ~1 ms a call when the BLAS threads wake up on a
#: loaded machine (measured 20× on a 2-state continuation), numpy's stacked gesv ~10 µs
SMALL_BLOCK = 64


def _np_solve(A, b):
    """numpy's stacked solve of A (K, m, m) with b (K, m) or (K, m, k)."""
    if b.ndim == A.ndim - 1:
        return np.linalg.solve(A, b[..., None])[..., 0]
    return np.linalg.solve(A, b)


def _tri_solve(T, b, lower: bool, unit_diagonal: bool = False):
    """Stacked triangular solves T_j⁻¹ b_j (T with its diagonal stored, as scipy's LU gives).

    Above ``SMALL_BLOCK``: BLAS ``dtrsm`` per matrix (what ``scipy.linalg.solve_triangular`` calls,
    the same results, without its per-matrix argument checks: 30 % less at n = 96)."""
    if T.shape[-1] <= SMALL_BLOCK:
        return _np_solve(T, b)
    vec = b.ndim == T.ndim - 1
    B = b[..., None] if vec else b
    trsm = scipy.linalg.blas.dtrsm
    out = np.stack([trsm(1.0, Tj, Bj, lower=int(lower), diag=int(unit_diagonal))
                    for Tj, Bj in zip(T, B)]) if len(T) else np.zeros(B.shape)
    return out[..., 0] if vec else out


def _lu_solve_stacked(lu, piv, b):
    """B_j⁻¹ b_j from stacked LU factors (lu (K, m, m), piv (K, m)), b (K, m) or (K, m, k)."""
    if _BATCHED_LINALG:
        return scipy.linalg.lu_solve((lu, piv), b, check_finite=False)
    return np.stack([scipy.linalg.lu_solve((a, p), bj, check_finite=False)
                     for a, p, bj in zip(lu, piv, b)])


class _SecondOrder:
    """B_j⁻¹ for first-order forms of second-order systems, x = (q, v) with q' = v exactly.

    The q rows of an interval block are then D1 ⊗ I (on q_1..q_m) and −hT L1 ⊗ I (on v_1..v_m)
    (D1, L1: the basis columns of the nodes 1..m), so q = (D1⁻¹ ⊗ I) r_q + hT (K ⊗ I) v with
    K = D1⁻¹ L1, and only the v rows need an LU: S_v = B_vv + hT B_vq (K ⊗ I), half the size
    (an eighth of the LU work). det B_j = det(D1)^(n/2) · det S_v (the q/v reordering is the
    same on rows and columns). Used when every block has that pattern to 1e-12.
    """

    @staticmethod
    def detect(blocks, n, basis):
        """The elimination of ``blocks`` when every q row has the kinematic pattern to 1e-12
        (relative to 1 + max|q rows|), else None; hT is read from the block."""
        N, nr, nb = blocks.shape
        m = basis.ncol
        if n % 2 or nr != m * n:
            return None
        nq = n // 2
        Bq = blocks.reshape(N, m, n, m + 1, n)[:, :, :nq]         # q rows (N, m, nq, m+1, n)
        k = int(np.argmax(np.abs(basis.L[0])))   # L[0, 0] = 0 for nodes="radau"
        hT = -Bq[:, 0, 0, k, nq] / basis.L[0, k]
        # Bq − E without forming E: a copy whose two "diagonals" (q_i and v_i columns of row
        # q_i) get the pattern subtracted through strided views
        X = np.array(Bq)
        s = X.strides
        for off, val in ((0, np.broadcast_to(basis.D[None], (N, m, m + 1))),
                         (nq, -(hT[:, None, None] * basis.L[None]))):
            diag = np.lib.stride_tricks.as_strided(
                X[..., off:], shape=(N, m, m + 1, nq), strides=(s[0], s[1], s[3], s[2] + s[4]))
            diag -= val[..., None]
        if not np.max(np.abs(X)) <= 1e-12 * (1.0 + np.max(np.abs(Bq))):
            return None
        return _SecondOrder(blocks, n, basis, hT)

    def __init__(self, blocks, n, basis, hT):
        N = blocks.shape[0]
        m, nq = basis.ncol, n // 2
        self.m, self.nq, self.hT = m, nq, hT
        D1, L1 = basis.D[:, 1:], basis.L[:, 1:]
        self.Dinv = np.linalg.inv(D1)
        self.K = self.Dinv @ L1
        # the q rows of the x_j columns are D[:, 0] ⊗ [I 0] − hT L[:, 0] ⊗ [0 I] (detected),
        # so (D1⁻¹ ⊗ I) of them is α ⊗ [I 0] − hT β ⊗ [0 I]
        self.alpha, self.beta = self.Dinv @ basis.D[:, 0], self.Dinv @ basis.L[:, 0]
        B = blocks[:, :, n:].reshape(N, m, n, m, n)              # rows (c, i), cols (k, i')
        self.Bvq = np.ascontiguousarray(B[:, :, nq:, :, :nq]).reshape(N, m * nq, m * nq)
        Bvv = B[:, :, nq:, :, nq:].reshape(N, m * nq, m * nq)
        # Bvq (K ⊗ I): (rows, a, i) times K over a, as one matmul over the (a) axis
        BK = np.swapaxes(np.swapaxes(self.Bvq.reshape(N, m * nq, m, nq), 2, 3) @ self.K, 2, 3)
        Sv = Bvv + hT[:, None, None] * BK.reshape(N, m * nq, m * nq)
        sd, ld = np.linalg.slogdet(D1)
        self._Sv = None          # S_v⁻¹ (small blocks)
        if m * nq <= SMALL_BLOCK:
            # small: numpy's stacked LAPACK (one C loop over the intervals; scipy's stacked
            # lu_factor/lu_solve loop in Python, ~30 µs a matrix): det from slogdet's getrf,
            # solves as products with S_v⁻¹ (one stacked getrf/getri, instead of a gesv
            # factorization per solve: 3-4 solves per Newton iteration)
            sj, lj = np.linalg.slogdet(Sv)
            if not np.all(np.isfinite(lj)) or np.any(sj == 0):
                raise np.linalg.LinAlgError("singular interval block of the collocation "
                                            "Jacobian")
            self.sign = float(np.prod(sj)) * float(sd) ** (N * nq)
            self.logdet = float(np.sum(lj)) + N * nq * float(ld)
            self._Sv = np.linalg.inv(Sv)
            return
        lu, piv = _stacked(scipy.linalg.lu_factor, Sv, check_finite=False)
        d = np.diagonal(lu, axis1=1, axis2=2)
        if not np.all(np.isfinite(d)) or np.any(d == 0):
            raise np.linalg.LinAlgError("singular interval block of the collocation Jacobian")
        swaps = np.count_nonzero(piv != np.arange(piv.shape[1])[None, :])
        self.sign = float(np.prod(np.sign(d))) * (-1.0 if swaps % 2 else 1.0) * \
            float(sd) ** (N * nq)
        self.logdet = float(np.sum(np.log(np.abs(d)))) + N * nq * float(ld)
        self.lu, self.piv = lu, piv

    def solve(self, b):
        vec = b.ndim == 2
        N = b.shape[0]
        m, nq = self.m, self.nq
        r = b.reshape(N, m, 2 * nq, -1)
        rq, rv = r[:, :, :nq], r[:, :, nq:]
        Dq = (self.Dinv @ rq.reshape(N, m, -1)).reshape(N, m, nq, -1)     # (D1⁻¹ ⊗ I) r_q
        y = rv.reshape(N, m * nq, -1) - self.Bvq @ Dq.reshape(N, m * nq, -1)
        return self._finish(Dq, y, vec)

    def _finish(self, Dq, y, vec):
        """q, v from (D1⁻¹ ⊗ I) r_q and the reduced right-hand side y of the v rows."""
        N, m, nq = Dq.shape[0], self.m, self.nq
        v = (self._Sv @ y if self._Sv is not None else
             _lu_solve_stacked(self.lu, self.piv, y)).reshape(N, m, nq, -1)
        Kv = (self.K @ v.reshape(N, m, -1)).reshape(v.shape)
        q = Dq + self.hT[:, None, None, None] * Kv
        out = np.concatenate([q, v], axis=2).reshape(N, m * 2 * nq, -1)
        return out[..., 0] if vec else out

    def solve_first(self, A0):
        """B_j⁻¹ A0_j for the x_j columns A0 (N, m·n, n), whose q rows have the detected
        pattern: (D1⁻¹ ⊗ I) of them is α ⊗ [I 0] − hT β ⊗ [0 I], so Bvq times it is two
        contractions over the nodes instead of a (m·n/2)² × n product per interval."""
        N, m, nq = A0.shape[0], self.m, self.nq
        n = 2 * nq
        rv = A0.reshape(N, m, n, n)[:, :, nq:].reshape(N, m * nq, n)
        Dq = np.zeros((N, m, nq, n))
        eye = np.eye(nq)
        Dq[..., :nq] = self.alpha[None, :, None, None] * eye
        Dq[..., nq:] = -(self.hT[:, None] * self.beta[None, :])[:, :, None, None] * eye
        Bvq = self.Bvq.reshape(N, m * nq, m, nq)
        y = rv.copy()
        y[:, :, :nq] -= np.einsum("nrai,a->nri", Bvq, self.alpha)
        y[:, :, nq:] += self.hT[:, None, None] * np.einsum("nrai,a->nri", Bvq, self.beta)
        return self._finish(Dq, y, False)


class Condensation:
    """The interval blocks of one Jacobian evaluation with their interior unknowns eliminated.

    Interval j's linearised collocation equations (m·n rows, m = ncol) read
    ``A0_j x_j + B_j w_j + E_j e = b_j`` with w_j = (y_j, x_{j+1}) the interior nodes and the
    next mesh value, e the extra unknowns (T, λ). One LAPACK LU per interval (``getrf``, partial
    pivoting; the intervals are independent) gives V_j = B_j⁻¹ A0_j, so that

        w_j = B_j⁻¹ b_j − V_j x_j − B_j⁻¹ E_j e,

    and the transfer matrices of the discretised variational equation, x_{j+1} = M_j x_j with
    M_j = −(last n rows of V_j), the same as :func:`floquet.transfer_matrices` (the same LU).
    The bordered Jacobian reduces to the mesh-point system (:class:`CondensedLU`).

    Attributes
    ----------
    lu, piv : stacked LU factors of the B_j (:func:`scipy.linalg.lu_factor`; blocks above
        ``SMALL_BLOCK`` rows only: smaller ones are kept and solved by numpy's stacked gesv,
        their det from its stacked ``slogdet``)
    V : array (ntst, m·n, n), B_j⁻¹ A0_j
    sign, logdet : sign and log|·| of ∏_j det B_j

    ``second_order``: None (detect the kinematic pattern q' = v on the dense blocks,
    :class:`_SecondOrder`), False (the full block LU), or the per-interval h·T of a pattern
    the caller has checked itself (:meth:`PeriodicProblem._second_order_hT`, on the sparse
    nonzeros; the same test as the detection).
    """

    def __init__(self, blocks: np.ndarray, n: int, basis: "CollocationBasis | None" = None,
                 second_order=None):
        blocks = np.asarray(blocks, float)
        self.n = int(n)
        self._B = self._so = None
        if basis is not None and blocks.shape[1] > SMALL_BLOCK:
            if second_order is None:
                self._so = _SecondOrder.detect(blocks, n, basis)
            elif second_order is not False:  # hT of the pattern, checked by the caller
                self._so = _SecondOrder(blocks, n, basis, np.asarray(second_order, float))
        if self._so is not None:
            self.sign, self.logdet = self._so.sign, self._so.logdet
        elif blocks.shape[1] <= SMALL_BLOCK:
            # small blocks: numpy's stacked LAPACK, as in :class:`_SecondOrder` (B⁻¹ kept)
            B = np.ascontiguousarray(blocks[:, :, n:])
            sj, lj = np.linalg.slogdet(B)
            if not np.all(np.isfinite(lj)) or np.any(sj == 0):
                raise np.linalg.LinAlgError("singular interval block of the collocation "
                                            "Jacobian")
            self.sign = float(np.prod(sj))
            self.logdet = float(np.sum(lj))
            self._B = np.linalg.inv(B)
        else:
            lu, piv = _stacked(scipy.linalg.lu_factor, np.ascontiguousarray(blocks[:, :, n:]),
                               check_finite=False)
            d = np.diagonal(lu, axis1=1, axis2=2)
            if not np.all(np.isfinite(d)) or np.any(d == 0):
                raise np.linalg.LinAlgError("singular interval block of the collocation "
                                            "Jacobian")
            swaps = np.count_nonzero(piv != np.arange(piv.shape[1])[None, :])
            self.sign = float(np.prod(np.sign(d))) * (-1.0 if swaps % 2 else 1.0)
            self.logdet = float(np.sum(np.log(np.abs(d))))
            self.lu, self.piv = lu, piv
        self.V = self._so.solve_first(blocks[:, :, :n]) if self._so is not None else \
            self.solve_intervals(blocks[:, :, :n])

    @property
    def second_order(self) -> bool:
        """True when the blocks were eliminated with the kinematic rows q' = v (halved LU)."""
        return self._so is not None

    def solve_intervals(self, b: np.ndarray) -> np.ndarray:
        """B_j⁻¹ b_j for every interval: b (ntst, m·n) or (ntst, m·n, k)."""
        if self._so is not None:
            return self._so.solve(b)
        if self._B is not None:                                   # B⁻¹ (small blocks)
            return self._B @ b if b.ndim == 3 else (self._B @ b[..., None])[..., 0]
        return _lu_solve_stacked(self.lu, self.piv, b)

    def transfer(self) -> np.ndarray:
        """Transfer matrices M_j (ntst, n, n), x_{j+1} = M_j x_j."""
        return -self.V[:, -self.n:, :]


def _parity(p: np.ndarray) -> np.ndarray:
    """±1, the signs of the permutations in the rows of ``p`` (K, m) (inversion count)."""
    inv = np.sum(np.triu(p[:, :, None] > p[:, None, :], 1), axis=(1, 2))
    return np.where(inv % 2, -1.0, 1.0)


class MeshSystem:
    """The mesh-point system of the condensation, by pairwise block elimination.

    Rows ``A_j x_j + B_j x_{j+1} + C_j e = β_j`` (j < NTST; n×n blocks), the periodicity
    ``x_0 − x_NTST + E e = b`` and ``len(e)`` dense rows ``Σ_k G_k x_k + H e = b_e``. Each level
    pairs consecutive rows and eliminates their shared mesh value by an LU with partial
    pivoting of the stacked 2n×n column (AUTO-07p's local pivoting: stable where a product of
    transfer matrices, single shooting, is not), halving the rows until one row in (x_0,
    x_NTST) is left; that, the periodicity and the dense rows form a (2n + len(e)) square
    system, LU-factorised. det S = ∏ (pivot-block det · row-permutation sign) · det(last); each
    eliminated row group and mesh value are a matched pair, so no other sign enters.
    """

    def __init__(self, A, B, C, E, G, H):
        N, n, _ = A.shape
        self.n, self.N, self.ne = n, N, H.shape[0]
        G, H = np.array(G, float), np.array(H, float)
        nodes = np.arange(N + 1)
        sign, logdet = 1.0, 0.0
        self.levels = []
        while A.shape[0] > 1:
            K = A.shape[0]
            P = K // 2
            lft, rgt = slice(0, 2 * P, 2), slice(1, 2 * P, 2)
            perm, L, U = _stacked(scipy.linalg.lu, np.concatenate([B[lft], A[rgt]], axis=1),
                                  p_indices=True)
            d = np.diagonal(U, axis1=1, axis2=2)
            if not np.all(np.isfinite(d)) or np.any(d == 0):
                raise np.linalg.LinAlgError("singular mesh-point system")
            sign *= float(np.prod(np.sign(d)) * np.prod(_parity(perm)))
            logdet += float(np.sum(np.log(np.abs(d))))
            q = np.argsort(perm, axis=1)                       # L U = rows q of the stack
            Z = np.zeros_like(A[lft])
            other = np.concatenate([np.concatenate([A[lft], Z], axis=1),
                                    np.concatenate([Z, B[rgt]], axis=1),
                                    np.concatenate([C[lft], C[rgt]], axis=1)], axis=2)
            other = np.take_along_axis(other, q[:, :, None], axis=1)
            L1, L2 = L[:, :n], L[:, n:]
            top = _tri_solve(L1, other[:, :n], lower=True, unit_diagonal=True)
            bot = other[:, n:] - L2 @ top
            left, mid, right = nodes[0:2 * P:2], nodes[1:2 * P:2], nodes[2:2 * P + 1:2]
            # the dense rows lose x_mid: G_mid U⁻¹ times the pivot rows
            Zm = np.swapaxes(_tri_solve(np.swapaxes(U, 1, 2), np.moveaxis(G[:, mid], 0, 2),
                                        lower=True), 1, 2)
            # Zm (P, ne, n); top rows: U x_mid + T_l x_left + T_r x_right + T_e e
            G[:, left] -= np.einsum("pen,pnk->epk", Zm, top[:, :, :n])
            G[:, right] -= np.einsum("pen,pnk->epk", Zm, top[:, :, n:2 * n])
            H -= np.einsum("pen,pnk->ek", Zm, top[:, :, 2 * n:])
            G[:, mid] = 0.0
            self.levels.append({"q": q, "L1": L1, "L2": L2, "U": U, "top": top, "Zm": Zm,
                                "left": left, "mid": mid, "right": right, "K": K})
            if K % 2:  # the last row waits for the next level
                A, B, C = (np.concatenate([bot[:, :, sl], X[-1:]], axis=0) for sl, X in
                           ((slice(0, n), A), (slice(n, 2 * n), B), (slice(2 * n, None), C)))
                nodes = np.append(nodes[0:K + 1:2], nodes[K])
            else:
                A, B, C = bot[:, :, :n], bot[:, :, n:2 * n], bot[:, :, 2 * n:]
                nodes = nodes[0:K + 1:2]
        self._finish(A, B, C, E, G, H, nodes, sign, logdet)

    def _finish(self, A, B, C, E, G, H, nodes, sign, logdet):
        """LU of the last system: rows (periodicity, the last row, dense rows) in (x_0, x_N, e)."""
        n, ne = self.n, self.ne
        eye = np.eye(n)
        F = np.block([[eye, -eye, E], [A[0], B[0], C[0]], [G[:, 0], G[:, -1], H]])
        self.lu = scipy.linalg.lu_factor(F, check_finite=False)
        d = np.diagonal(self.lu[0])
        if not np.all(np.isfinite(d)) or np.any(d == 0):
            raise np.linalg.LinAlgError("singular mesh-point system")
        piv = self.lu[1]
        self.sign = sign * float(np.prod(np.sign(d))) * (
            -1.0 if np.count_nonzero(piv != np.arange(piv.size)) % 2 else 1.0)
        self.logdet = logdet + float(np.sum(np.log(np.abs(d))))

    def solve(self, b_per, beta, b_e):
        """(x (N+1, n, k), e (ne, k)) for right-hand sides b_per (n, k), β (N, n, k), b_e."""
        n, N = self.n, self.N
        b_e = np.array(b_e, float)
        tops = []
        for lev in self.levels:
            P = lev["q"].shape[0]
            K = lev["K"]
            r = np.concatenate([beta[0:2 * P:2], beta[1:2 * P:2]], axis=1)
            r = np.take_along_axis(r, lev["q"][:, :, None], axis=1)
            top = _tri_solve(lev["L1"], r[:, :n], lower=True, unit_diagonal=True)
            bot = r[:, n:] - lev["L2"] @ top
            b_e -= np.einsum("pen,pnk->ek", lev["Zm"], top)
            tops.append(top)
            beta = np.concatenate([bot, beta[-1:]], axis=0) if K % 2 else bot
        sol = scipy.linalg.lu_solve(self.lu, np.concatenate([b_per, beta[0], b_e]),
                                    check_finite=False)
        k = sol.shape[1]
        x = np.zeros((N + 1, n, k))
        x[0], x[N], e = sol[:n], sol[n:2 * n], sol[2 * n:]
        for lev, top in zip(reversed(self.levels), reversed(tops)):
            T = lev["top"]
            rhs = top - T[:, :, :n] @ x[lev["left"]] - T[:, :, n:2 * n] @ x[lev["right"]] \
                - np.einsum("pne,ek->pnk", T[:, :, 2 * n:], e)
            x[lev["mid"]] = _tri_solve(lev["U"], rhs, lower=False)
        return x, e


#: ``CondensedLU`` solves the mesh-point system by one sparse LU (:class:`SparseMeshSystem`)
#: up to this many states, by the pairwise block elimination (:class:`MeshSystem`) above: for
#: small blocks the ~40 stacked numpy calls per elimination level cost more than SuperLU's
#: whole factorisation (18-state plate, NTST 20: 379 unknowns)
SPARSE_MESH_MAX_STATES = 32

_MESH_PATTERNS: dict = {}


def _mesh_pattern(N: int, n: int, ne: int):
    """(permutation of the data vector to CSC order, indices, indptr) of the mesh-point
    system's structure (:class:`SparseMeshSystem`), built once per (NTST, n, len(e))."""
    key = (N, n, ne)
    if key not in _MESH_PATTERNS:
        import scipy.sparse as sp
        nX = (N + 1) * n
        eye = np.arange(n)
        j = np.arange(N)
        rr, cc = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")        # an n×n block
        re_, ce = np.meshgrid(np.arange(n), np.arange(ne), indexing="ij")      # an n×ne block
        r0 = n + j[:, None, None] * n
        rows = [eye, eye, re_.ravel(),                                        # periodicity
                (r0 + rr).ravel(), (r0[:, :, 0] + eye).ravel(), (r0 + re_).ravel(),
                np.repeat(nX + np.arange(ne), nX), np.repeat(nX + np.arange(ne), ne)]
        cols = [eye, N * n + eye, nX + ce.ravel(),
                (j[:, None, None] * n + cc).ravel(), ((j[:, None] + 1) * n + eye).ravel(),
                (nX + ce[None] + 0 * j[:, None, None]).ravel(),
                np.tile(np.arange(nX), ne), np.tile(nX + np.arange(ne), ne)]
        rows, cols = np.concatenate(rows), np.concatenate(cols)
        size = nX + ne
        tagged = sp.csc_matrix((np.arange(1, rows.size + 1, dtype=float), (rows, cols)),
                               shape=(size, size))
        tagged.sort_indices()
        if tagged.nnz != rows.size:
            raise AssertionError("mesh-point pattern has duplicate entries")
        _MESH_PATTERNS[key] = (tagged.data.astype(np.int64) - 1, tagged.indices.copy(),
                               tagged.indptr.copy())
    return _MESH_PATTERNS[key]


class SparseMeshSystem:
    """The mesh-point system of :class:`MeshSystem` (same blocks, same ``solve``), factorised
    by one sparse LU with partial pivoting (SuperLU in the natural column order, mesh point by
    mesh point, pivot threshold 1: the row of largest magnitude in each column) of the assembled
    (NTST+1)·n + len(e) square matrix; det sign from U's diagonal and the parities of the row
    and column permutations, as the global sparse LU of :func:`.bordered.factorize`. For small
    n (see ``SPARSE_MESH_MAX_STATES``), where the elimination's cost is numpy call overhead."""

    def __init__(self, A, B, C, E, G, H):
        import scipy.sparse as sp
        from .bordered import perm_parity
        N, n, _ = A.shape
        ne = H.shape[0]
        self.n, self.N, self.ne = n, N, ne
        perm, indices, indptr = _mesh_pattern(N, n, ne)
        eye = np.ones(n)
        data = np.concatenate([eye, -eye, np.asarray(E, float).ravel(),
                               np.asarray(A, float).ravel(),
                               np.broadcast_to(np.diagonal(B, axis1=1, axis2=2), (N, n)).ravel(),
                               np.asarray(C, float).ravel(), np.asarray(G, float).ravel(),
                               np.asarray(H, float).ravel()])
        if not np.all(B == np.eye(n)[None]):
            raise ValueError("SparseMeshSystem: B_j must be identities (the condensed system)")
        size = (N + 1) * n + ne
        S = sp.csc_matrix((data[perm], indices, indptr), shape=(size, size))
        try:
            self.lu = splu(S, permc_spec="NATURAL", diag_pivot_thresh=1.0)
        except RuntimeError as err:
            raise np.linalg.LinAlgError(f"singular mesh-point system ({err})") from None
        d = self.lu.U.diagonal()
        if not np.all(np.isfinite(d)) or np.any(d == 0):
            raise np.linalg.LinAlgError("singular mesh-point system")
        self.sign = float(np.prod(np.sign(d))) * perm_parity(self.lu.perm_r) * \
            perm_parity(self.lu.perm_c)
        self.logdet = float(np.sum(np.log(np.abs(d))))

    def solve(self, b_per, beta, b_e):
        """(x (N+1, n, k), e (ne, k)), as :meth:`MeshSystem.solve`."""
        n, N = self.n, self.N
        k = b_per.shape[1]
        rhs = np.concatenate([b_per, beta.reshape(N * n, k), np.asarray(b_e, float)])
        sol = self.lu.solve(np.asfortranarray(rhs))
        return sol[:(N + 1) * n].reshape(N + 1, n, k), sol[(N + 1) * n:]


class CondensedLU:
    """Solver of the bordered collocation matrix [[F_u, F_λ], [rowᵀ]] by condensation.

    With the interval unknowns w_j eliminated (:class:`Condensation`), what is left is the
    mesh-point system S in (x_0, ..., x_NTST, e) (e = (T, λ) or λ): the periodicity rows,
    ``x_{j+1} + V_j' x_j + U_j' e = β_j'`` (primes: the last n rows, U_j = B_j⁻¹ E_j,
    β_j = B_j⁻¹ b_j) and the phase and border rows with their interior-node terms substituted.
    S ((NTST+1)·n + len(e) unknowns, n×n blocks) is solved by :class:`MeshSystem`, or for
    n ≤ ``SPARSE_MESH_MAX_STATES`` by one sparse LU (:class:`SparseMeshSystem`). det of the
    bordered matrix = ∏_j det B_j · det S (the eliminated rows and columns are matched groups
    of equal size, so the symmetric reordering does not change the sign). ``solve(b,
    trans="T")`` (rare: left null vectors at branch points) factorises the full bordered matrix
    on first use.
    """

    def __init__(self, problem: "PeriodicProblem", cond: Condensation, F_u, F_lam, row):
        pr = problem
        n, N, m = pr.nx, pr.ntst, pr.ncol
        self.problem, self.cond = pr, cond
        self.F_u, self.F_lam, self.row = F_u, np.asarray(F_lam, float), np.asarray(row, float)
        nX, nF = pr.nX, pr.n
        ne = nF + 1 - nX                      # extra unknowns: (T, λ) or λ
        self.ne = ne
        # extra columns of the bordered matrix over the F rows: T column (autonomous), F_λ
        E = self.F_lam.reshape(-1, 1)
        if not pr.forced:
            E = np.hstack([F_u[:, nX:].toarray(), E])
        r0 = n + N * m * n                    # periodicity and collocation rows
        E_per, E_coll = E[:n], E[n:r0].reshape(N, m * n, ne)
        # extra rows: phase (autonomous) and the border row, split into X and e parts
        Xrows = [self.row[:nX]]
        Hrows = [self.row[nX:]]
        if not pr.forced:
            ph = F_u[nF - 1, :].toarray().ravel()
            Xrows.insert(0, ph[:nX])
            Hrows.insert(0, np.append(ph[nX:], E[nF - 1, -1]))
        G, H = np.array(Xrows), np.array(Hrows)   # (ne, nX), (ne, ne)
        Gn = G.reshape(ne, pr.nnodes, n)
        self.Gy = Gn[:, :-1].reshape(ne, N, m, n)[:, :, 1:].reshape(ne, N, (m - 1) * n)
        Gx = np.concatenate([Gn[:, :-1].reshape(ne, N, m, n)[:, :, 0], Gn[:, -1:]], axis=1)
        V = cond.V
        self.U = cond.solve_intervals(E_coll)              # (N, m n, ne)
        ny = (m - 1) * n
        Gx[:, :N] -= np.einsum("ejk,jkn->ejn", self.Gy, V[:, :ny, :])
        He = H - np.einsum("ejk,jkf->ef", self.Gy, self.U[:, :ny, :])
        # the mesh-point system: rows (periodicity, R_0', ..., R_{N-1}', extra rows),
        # columns (x_0, ..., x_N, e)
        mesh_cls = SparseMeshSystem if n <= SPARSE_MESH_MAX_STATES else MeshSystem
        self.mesh = mesh_cls(V[:, -n:, :], np.broadcast_to(np.eye(n), (N, n, n)),
                             self.U[:, -n:, :], E_per, Gx, He)
        self.sign = cond.sign * self.mesh.sign
        self.logdet = cond.logdet + self.mesh.logdet
        self._full = None

    def solve(self, b, trans: str = "N") -> np.ndarray:
        """Solution of the bordered system (trans "N") or of its transpose ("T")."""
        b = np.asarray(b, float)
        if trans != "N":
            if self._full is None:
                self._full = splu(bordered_matrix(self.F_u, self.F_lam, self.row),
                                  permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.1)
            return self._full.solve(b, trans=trans)
        pr, cond, ne = self.problem, self.cond, self.ne
        n, N, m = pr.nx, pr.ntst, pr.ncol
        vec = b.ndim == 1
        B = b.reshape(b.shape[0], -1)
        k = B.shape[1]
        r0 = n + N * m * n
        beta = cond.solve_intervals(B[n:r0].reshape(N, m * n, k))       # (N, m n, k)
        ny = (m - 1) * n
        x, e = self.mesh.solve(B[:n], beta[:, -n:, :],
                               B[r0:] - np.einsum("ejk,jkl->el", self.Gy, beta[:, :ny, :]))
        w = beta - np.einsum("jrn,jnl->jrl", cond.V, x[:N]) \
            - np.einsum("jre,el->jrl", self.U, e)
        nodes = np.concatenate([x[:N, None], w[:, :ny].reshape(N, m - 1, n, k)], axis=1)
        out = np.concatenate([nodes.reshape(N * m * n, k), x[N], e])
        return out[:, 0] if vec else out

