"""The MX backend of the model builder: the potential and the expression terms as table data.

For large models (the 51-dof shell: 2.2 M scalar operations unrolled in SX) the coefficient
tables stay data: Π, ∇Π, ∇²Π are evaluated by gathers, elementwise products and constant
sparse scatter matrices (C loops over stored indices, compiles in seconds), with the same
numbers as :mod:`casfsi.model.potential`. Selected by ``equations(backend="mx")``.

Degree ≤ 4 (plates, shells): Π and ∇Π through pair products (:func:`_pair_form`), ∇²Π as
one contraction of its own coefficient tables with (1, y, y_k y_l) (:func:`_hessian_form`),
so ∂f/∂x costs about 2–3 f (forming J_wᵀ Q̃ J_w from the pair form cost 1.7 ms). The chain
rule through quadratic auxiliary amplitudes a(q) uses constant tables
(:func:`_aux_chain_tables`: J_a as one sparse product with q, Σ_k ∂Π/∂a_k ∇²a_k as one
product) and one N × K × N product (51-dof shell, compiled, CPU per call at load 13–16:
∂f/∂x 0.86 → 0.73 ms, f 0.29 ms: 2.5× f, was 3.0×).
"""
from __future__ import annotations

import casadi as ca
import numpy as np

from .assembly import Model, as_type
from .energy import Role
from .terms import SIGNALS


def direct_terms_mx(model: Model, x, t, p, signals):
    """(F, ∂F/∂q, ∂F/∂q̇) in MX of the expression terms (``modal_expr``, any role) and the
    force terms, at the state symbol x = (q, q̇), time t and parameters p (MX).

    Terms with ``mx_parts(coords, P)`` give their Lagrangian as time-dependent matrices and
    loads, assembled here explicitly (their tables stay DM × MX products: C loops over data,
    and df/dp is a product again instead of a replicated graph):
    ``("B", rows, cols, b)``: E_G = Σ b_r q̇_rows q_cols; ``("K", rows, cols, k)``:
    V = ½ Σ k_r q_rows q_cols; ``("Q", rows, Q)``: W = Σ Q_r y_rows, y = (q, a(q)) with the
    auxiliary amplitudes a(q). Then, with Ḃ = ∂B/∂t,
    F = −(B − Bᵀ) q̇ − Ḃ q − K q + Q_q + J_aᵀ Q_a,
    ∂F/∂q = −Ḃ − K + Σ_k Q_a,k ∇²a_k,  ∂F/∂q̇ = −(B − Bᵀ).
    Other expression terms and the force terms go through MX AD of the same Lagrange
    expression as :func:`equations`.
    """
    N, K = model.n, len(model.basis.aux)
    q, qd = x[:N], x[N:]
    P = {nm: p[i] for i, nm in enumerate(model.param_names)}
    P.update({s: as_type(ca.MX, signals.get(s, 0.0)) for s in SIGNALS})
    B, Bd, Km = ca.MX(N, N), ca.MX(N, N), ca.MX(N, N)
    Qy = ca.MX(N + K, 1)        # structural zero: J_a below only when a load acts on a
    Ld = ca.MX(0)
    for role, term in model.direct:
        if not hasattr(term, "mx_parts"):
            Ld = Ld + role.sign * term.modal_expr(model.coords, q, qd, P)
            continue
        for part in term.mx_parts(model.coords, P):
            if part[0] == "Q":
                _, rows, vals = part
                Qy = Qy + _sparse_mx(N + K, 1, rows, [0] * len(rows), vals)
                continue
            kind, rows, cols, vals = part
            if kind == "B":
                B = B + _sparse_mx(N, N, rows, cols, vals)
                Bd = Bd + _sparse_mx(N, N, rows, cols, ca.jacobian(vals, t))
            else:
                Km = Km + _sparse_mx(N, N, rows, cols, vals)
    F = -ca.mtimes(B - B.T, qd) - ca.mtimes(Bd + Km, q) + Qy[:N]
    Jq, Jqd = -(Bd + Km), -(B - B.T)
    if K and Qy[N:].nnz():
        qs = ca.SX.sym("q", N)
        a_sx = model.aux(qs)
        Ja = ca.Function("Ja", [qs], [ca.jacobian(a_sx, qs)])(q)
        F = F + ca.mtimes(Ja.T, Qy[N:])
        for k in range(K):
            Hk = ca.sparsify(ca.DM(ca.evalf(ca.hessian(a_sx[k], qs)[0])))
            if Hk.nnz():
                Jq = Jq + Qy[N + k] * Hk
    if ca.depends_on(Ld, x) or model.forces:
        dL = ca.jacobian(Ld, x).T
        g = dL[N:]
        Fa = dL[:N] - ca.mtimes(ca.jacobian(g, x)[:, :N], qd) - ca.jacobian(g, t)
        for term in model.forces:
            Fa = Fa + term.force(model.coords, q, qd, P)
        J = ca.jacobian(Fa, x)
        F, Jq, Jqd = F + Fa, Jq + J[:, :N], Jqd + J[:, N:]
    return F, Jq, Jqd


def _sparse_mx(nrow, ncol, rows, cols, vals):
    """MX matrix with entries vals[r] at (rows[r], cols[r]) (distinct positions; the values
    are reordered into the column-major nonzero order of the sparsity)."""
    order = sorted(range(len(rows)), key=lambda r: (cols[r], rows[r]))
    sp = ca.Sparsity.triplet(nrow, ncol, [rows[r] for r in order], [cols[r] for r in order])
    return ca.MX(sp, vals[order])


def potential_derivatives_mx(model: Model, q, p, signals, roles=(Role.POTENTIAL, Role.WORK),
                             x=None):
    """MX version of :func:`potential_derivatives` for large models (same formulas).

    Each group's table of degree d is an index array I (n_d × d) and coefficients c:
    Π = Σ c ∘ Π_t z[I_t]; ∇Π = Σ_r S_r (c ∘ Π_{t≠r} z[I_t]); ∇²Π = Σ_{r<s} S_rs (c ∘
    Π_{t∉{r,s}} z[I_t]) with S_r, S_rs constant sparse scatter matrices (their C is a loop over
    stored indices, not unrolled code). Group coefficients (SX in the placeholders) are
    evaluated through a small SX Function called on the MX parameters and signals.
    ``x``: the MX symbol q is a slice of (needed for J_a = ∂a/∂q; default q itself).
    """
    N, K = model.n, len(model.basis.aux)
    aq = model.aux(q) if K else ca.MX.zeros(0, 1)
    y = ca.vertcat(q, aq)
    ny = N + K
    groups = [(r, g) for r in roles if r in model.polys for g in model.polys[r].groups]
    ph = [model.params[k] for k in model.param_names] + [model.params[s] for s in SIGNALS]
    coef_fun = ca.Function("coefs", [ca.vertcat(*ph)],
                           [ca.vertcat(*[ca.densify(ca.SX(g.coef)) for _, g in groups])])
    vals = [p[i] for i in range(len(model.param_names))] + \
        [as_type(ca.MX, signals.get(s, 0.0)) for s in SIGNALS]
    coefs = coef_fun(ca.vertcat(*vals))
    tables = []
    for k, (r, g) in enumerate(groups):
        by_deg: dict = {}
        for mono, v in g.table.items():
            if v == 0.0:
                continue
            if any(N <= i < 2 * N for i in mono):
                raise ValueError("potential/work terms must not depend on velocities")
            by_deg.setdefault(len(mono), []).append(([i if i < N else i - N for i in mono],
                                                     -r.sign * v))
        tables.append((coefs[k], by_deg))
    if max((d for _, bd in tables for d in bd), default=0) <= 4:
        Pi, grad = _pair_form(tables, y, ny)
        Hy, g_euler = _hessian_form(tables, y, ny)
    else:
        Pi, grad, Hy = _gather_form(tables, y, ny)
        g_euler = grad
    if K == 0:
        return Pi, grad, Hy
    # ∂Π/∂a in the Hessian from the Hessian's own tables (Euler: ∇Π_d = ∇²Π_d y/(d − 1)),
    # so ∂f/∂x does not evaluate the gradient's pair products as well
    ga = g_euler[N:]
    Hqq, Hqa, Haa = Hy[:N, :N], Hy[:N, N:], Hy[N:, N:]
    Ja, Hsum = _aux_chain_tables(model, q, N, K, ga)
    # H_qq + H_qa J_a + J_aᵀ H_aq + J_aᵀ H_aa J_a = H_qq + J_aᵀ G + Gᵀ J_a with
    # G = H_aq + ½ H_aa J_a (H_aa symmetric): one N × K × N product instead of three
    G = Hqa.T + 0.5 * ca.mtimes(Haa, Ja)
    JG = ca.mtimes(Ja.T, G)
    hess = Hqq + JG + JG.T + Hsum
    # ∇_q Π = ∇_q Π|_a + J_aᵀ ∇_a Π as one reverse-mode product (f does not form J_a: as K
    # reverse sweeps it cost 2K dense N × 34 products, ~15 % of the 51-dof shell's f)
    sym = q if x is None else x
    gq_a = ca.jtimes(aq, sym, grad[N:], True)
    return Pi, grad[:N] + (gq_a if x is None else gq_a[:N]), hess


def _aux_chain_tables(model, q, N, K, ga):
    """(J_a, Σ_k ga_k ∇²a_k) of quadratic auxiliary amplitudes a(q) as constant tables.

    a(q) is at most quadratic (checked): J_a(q) = J_a(0) + [∇²a_k q]ᵀ_k exactly, so its
    nonzeros are one constant sparse matrix-vector product with q (MX AD of a(q) had built
    the Jacobian through a sweep per direction), and Σ_k ga_k ∇²a_k is one more (nonzeros of
    the union of the ∇²a_k by K) product with ga, instead of K scaled sparse additions."""
    qs = ca.SX.sym("q", N)
    a_sx = model.aux(qs)
    jac = ca.jacobian(a_sx, qs)
    Ja0 = np.array(ca.evalf(ca.substitute(jac, qs, ca.DM.zeros(N))).full())
    Hks = []
    for k in range(K):
        Hk = ca.hessian(a_sx[k], qs)[0]
        if ca.symvar(Hk):
            raise ValueError("auxiliary amplitudes a(q) must be at most quadratic in q")
        Hks.append(np.array(ca.evalf(Hk).full()))
    Hst = np.array(Hks).reshape(K, N, N)              # Hst[k, j, i] = ∂²a_k/∂q_j∂q_i
    # J_a[k, j] = Ja0[k, j] + Σ_i Hst[k, j, i] q_i: nonzero where Ja0 or a row of Hst is
    nzJ = (Ja0 != 0.0) | np.any(Hst != 0.0, axis=2)
    jj, kk = np.nonzero(nzJ.T)                        # column-major nonzero order (j, then k)
    spJ = ca.Sparsity.triplet(K, N, kk.tolist(), jj.tolist())
    rows, cols, vals = [], [], []
    for r, (k, j) in enumerate(zip(kk, jj)):
        (ii,) = np.nonzero(Hst[k, j])
        rows += [r] * ii.size
        cols += ii.tolist()
        vals += Hst[k, j, ii].tolist()
    T = _csc(kk.size, N, np.array(rows, dtype=np.int64), np.array(cols, dtype=np.int64),
             np.array(vals, dtype=float))
    Ja = ca.MX(spJ, ca.mtimes(T, q) + ca.DM(Ja0[kk, jj]))
    nzH = np.any(Hst != 0.0, axis=0)
    hj, hi = np.nonzero(nzH.T)                        # column-major: column hj, row hi
    spH = ca.Sparsity.triplet(N, N, hi.tolist(), hj.tolist())
    if not hj.size:
        return Ja, ca.MX(N, N)
    hr, hk = np.nonzero(Hst[:, hi, hj].T)             # nonzero r of spH, amplitude k
    Hs = _csc(hj.size, K, hr, hk, Hst[hk, hi[hr], hj[hr]])
    return Ja, ca.MX(spH, ca.mtimes(Hs, ga))


def _pair_form(tables, y, ny):
    """Π and ∇Π of polynomials of degree ≤ 4 in y through pair products w_p = y_i y_j:
    Π = c0 + lᵀy + bᵀw + wᵀCy + ½wᵀQ̃w (Q̃ symmetric), so ∂Π/∂w = b + Cy + Q̃w =: g_w and
    ∇Π = l + Cᵀw + J_wᵀ g_w, with J_w = ∂w/∂y (two entries per row). Costs ~ the number of
    polynomial terms. (∇²Π: :func:`_hessian_form`.)"""
    pair_id: dict = {}

    def pid(i, j):
        key = (i, j) if i <= j else (j, i)
        if key not in pair_id:
            pair_id[key] = len(pair_id)
        return pair_id[key]

    data = []
    for cg, by_deg in tables:
        c0, lin, bw, C, Q = 0.0, {}, {}, {}, {}
        for d, items in by_deg.items():
            for idx, v in items:
                if d == 0:
                    c0 += v
                elif d == 1:
                    lin[idx[0]] = lin.get(idx[0], 0.0) + v
                elif d == 2:
                    k = pid(idx[0], idx[1])
                    bw[k] = bw.get(k, 0.0) + v
                elif d == 3:
                    k = (pid(idx[0], idx[1]), idx[2])
                    C[k] = C.get(k, 0.0) + v
                else:
                    k = (pid(idx[0], idx[1]), pid(idx[2], idx[3]))
                    Q[k] = Q.get(k, 0.0) + v
        data.append((cg, c0, lin, bw, C, Q))
    npair = len(pair_id)
    pairs = sorted(pair_id, key=pair_id.get)
    if npair:
        w = y[[i for i, _ in pairs]] * y[[j for _, j in pairs]]
        ent = []                       # (row p, col, source index, factor) of J_w
        for p_, (i, j) in enumerate(pairs):
            ent += [(p_, i, i, 2.0)] if i == j else [(p_, i, j, 1.0), (p_, j, i, 1.0)]
        ent.sort(key=lambda e: (e[1], e[0]))                 # column-major nonzero order
        spJ = ca.Sparsity.triplet(npair, ny, [e[0] for e in ent], [e[1] for e in ent])
        Jw = ca.MX(spJ, y[[e[2] for e in ent]] * ca.DM([e[3] for e in ent]))
    Pi, grad = ca.MX(0), ca.MX.zeros(ny)
    gw_all = ca.MX.zeros(npair) if npair else None   # Σ_groups c_g g_w: one J_wᵀ product
    for cg, c0, lin, bw, C, Q in data:
        gPi = ca.MX(c0)
        gy = ca.MX.zeros(ny)
        if lin:
            lv = _summed(ny, 1, list(lin), [0] * len(lin), list(lin.values()))
            gPi += ca.dot(lv, y)
            gy += lv
        if npair and (bw or C or Q):
            gw = ca.MX.zeros(npair)
            if bw:
                bv = _summed(npair, 1, list(bw), [0] * len(bw), list(bw.values()))
                gPi += ca.dot(bv, w)
                gw += bv
            if C:
                Cm = _summed(npair, ny, [k[0] for k in C], [k[1] for k in C], list(C.values()))
                Cy = ca.mtimes(Cm, y)
                gPi += ca.dot(w, Cy)
                gw += Cy
                gy += ca.mtimes(Cm.T, w)
            if Q:
                keys = list(Q)
                Qt = _summed(npair, npair, [k[0] for k in keys] + [k[1] for k in keys],
                             [k[1] for k in keys] + [k[0] for k in keys],
                             list(Q.values()) * 2)
                Qw = ca.mtimes(Qt, w)
                gPi += 0.5 * ca.dot(w, Qw)
                gw += Qw
            gw_all = gw_all + cg * gw
        Pi, grad = Pi + cg * gPi, grad + cg * gy
    if npair:
        grad = grad + ca.mtimes(Jw.T, gw_all)
    return Pi, grad


def _hessian_form(tables, y, ny):
    """∇²Π of polynomials of degree ≤ 4 in y as one table contraction, and the gradient
    g_E = Σ_d ∇²Π_d y/(d − 1) + l (= ∇Π, Euler's theorem for each degree d) from it.

    With ∇²Π = L + Lᵀ (L lower triangular, half the diagonal), each monomial c y_i1 ... y_id
    (i1 ≤ ... ≤ id) adds, for every pair of positions r < s, c × (the other factors) to
    L[i_s, i_r]: a constant (d = 2), y_k (d = 3) or a pair product v_p = y_k y_l (d = 4).
    So the nonzeros of L are h = h₂ + A₃ y + A₄ v with constant sparse A₃, A₄: one sparse
    matrix-vector product over ≤ 6 entries per quartic term, instead of forming J_wᵀ Q̃ J_w
    (two sparse matrix-matrix products) from the pair form of Π.
    """
    lkeys, parts = [], []          # per group: {degree: (L key, column, value)}, linear terms
    for cg, by_deg in tables:
        cols = {}
        lin = np.zeros(ny)
        for d, items in by_deg.items():
            if d == 0 or not items:
                continue
            I = np.array([idx for idx, _ in items], dtype=np.int64).reshape(-1, d)
            I.sort(axis=1)
            v = np.array([val for _, val in items], dtype=float)
            if d == 1:
                np.add.at(lin, I[:, 0], v)
                continue
            rows, other = [], []
            for r_ in range(d):
                for s_ in range(r_ + 1, d):
                    rest = [t_ for t_ in range(d) if t_ not in (r_, s_)]
                    rows.append(I[:, s_] * ny + I[:, r_])
                    if d == 3:
                        other.append(I[:, rest[0]])
                    elif d == 4:
                        other.append(I[:, rest[0]] * ny + I[:, rest[1]])
            key = np.concatenate(rows)
            col = np.concatenate(other) if other else np.zeros(key.size, dtype=np.int64)
            cols[d] = (key, col, np.tile(v, len(rows)))
            lkeys.append(key)
        parts.append((cg, cols, lin))
    keys = np.unique(np.concatenate(lkeys)) if lkeys else np.zeros(0, dtype=np.int64)
    order = np.lexsort((keys // ny, keys % ny))      # column-major order: (column, row)
    nL = keys.size
    cm_pos = np.empty(nL, dtype=np.int64)            # keys[i] is nonzero cm_pos[i] of L
    cm_pos[order] = np.arange(nL)
    lk = keys[order]
    spL = ca.Sparsity.triplet(ny, ny, (lk // ny).tolist(), (lk % ny).tolist())
    pkeys = [cols[4][1] for _, cols, _ in parts if 4 in cols]
    pk = np.unique(np.concatenate(pkeys)) if pkeys else np.zeros(0, dtype=np.int64)
    v_pairs = y[(pk // ny).tolist()] * y[(pk % ny).tolist()] if pk.size else None
    h, hE, lin_all = ca.MX.zeros(nL), ca.MX.zeros(nL), ca.MX.zeros(ny)
    for cg, cols, lin in parts:
        gh, ghE = ca.MX.zeros(nL), ca.MX.zeros(nL)
        for d, (key, col, val) in sorted(cols.items()):
            rows = cm_pos[np.searchsorted(keys, key)]
            if d == 2:
                c2 = np.zeros(nL)
                np.add.at(c2, rows, val)
                term = ca.MX(ca.DM(c2))
                gh, ghE = gh + term, ghE + term
                continue
            if d == 3:
                A, arg = _csc(nL, ny, rows, col, val), y
            else:
                A, arg = _csc(nL, pk.size, rows, np.searchsorted(pk, col), val), v_pairs
            term = ca.mtimes(A, arg)
            gh, ghE = gh + term, ghE + term / (d - 1)
        h, hE = h + cg * gh, hE + cg * ghE
        if np.any(lin):
            lin_all = lin_all + cg * ca.DM(lin)
    L, LE = ca.MX(spL, h), ca.MX(spL, hE)
    return L + L.T, ca.mtimes(LE, y) + ca.mtimes(LE.T, y) + lin_all


def _csc(nrow, ncol, rows, cols, vals) -> ca.DM:
    """Sparse DM (nrow × ncol) from triplets, duplicates summed (scipy's CSC assembly)."""
    from scipy.sparse import coo_matrix
    A = coo_matrix((vals, (rows, cols)), shape=(nrow, ncol)).tocsc()
    A.sum_duplicates()
    A.sort_indices()
    sp = ca.Sparsity(nrow, ncol, A.indptr.tolist(), A.indices.tolist())
    return ca.DM(sp, A.data.tolist())


def _gather_form(tables, y, ny):
    """Π, ∇Π, ∇²Π by gathers and scatters per monomial position (any degree)."""
    pairs = {}
    for _, by_deg in tables:
        for d, items in by_deg.items():
            for idx, _ in items:
                for a_ in range(d):
                    for b_ in range(a_ + 1, d):
                        i, j = idx[a_], idx[b_]
                        pairs[(i, j)] = pairs[(j, i)] = None
    keys = sorted(pairs, key=lambda ij: (ij[1], ij[0]))          # column-major
    hsp = ca.Sparsity.triplet(ny, ny, [i for i, _ in keys], [j for _, j in keys])
    pos = {}
    rows_, cols_ = hsp.get_triplet()
    for kk, (i, j) in enumerate(zip(rows_, cols_)):
        pos[(i, j)] = kk
    Pi, grad, hnz = ca.MX(0), ca.MX.zeros(ny), ca.MX.zeros(hsp.nnz())
    for cg, by_deg in tables:
        gpi, ggr, ghz = ca.MX(0), ca.MX.zeros(ny), ca.MX.zeros(hsp.nnz())
        for d, items in sorted(by_deg.items()):
            I = np.array([idx for idx, _ in items], dtype=np.int64).reshape(-1, d)
            c = ca.DM(np.array([v for _, v in items]))
            n_d = I.shape[0]
            if d == 0:
                gpi += ca.sum1(c)
                continue
            cv = np.array([v for _, v in items])
            zI = [y[I[:, t].tolist()] for t in range(d)]
            pre = [None] * (d + 1)           # pre[t] = z_I0 ... z_I(t-1), suf[t] = z_It ... z_I(d-1)
            suf = [None] * (d + 1)
            for t in range(d):
                pre[t + 1] = zI[t] if pre[t] is None else pre[t] * zI[t]
            for t in range(d - 1, -1, -1):
                suf[t] = zI[t] if suf[t + 1] is None else zI[t] * suf[t + 1]
            gpi += ca.dot(c, pre[d])
            # gradient: the coefficients sit in the scatter matrices (one pass less)
            cols = list(range(n_d))
            for r_ in range(d):
                parts = [v for v in (pre[r_], suf[r_ + 1]) if v is not None]
                ex = _prod(parts) if parts else ca.MX.ones(n_d)
                S = ca.DM(ca.Sparsity.triplet(ny, n_d, I[:, r_].tolist(), cols), cv)
                ggr += ca.mtimes(S, ex)
            for r_ in range(d):
                for s_ in range(r_ + 1, d):
                    rr = np.empty(2 * n_d, dtype=np.int64)
                    rr[0::2] = [pos[(int(a_), int(b_))] for a_, b_ in zip(I[:, r_], I[:, s_])]
                    rr[1::2] = [pos[(int(b_), int(a_))] for a_, b_ in zip(I[:, r_], I[:, s_])]
                    cc = np.repeat(np.arange(n_d), 2)
                    S = _summed(hsp.nnz(), n_d, rr.tolist(), cc.tolist(), np.repeat(cv, 2).tolist())
                    others = [zI[t] for t in range(d) if t not in (r_, s_)]
                    ghz += ca.mtimes(S, _prod(others) if others else ca.MX.ones(n_d))
        Pi, grad, hnz = Pi + cg * gpi, grad + cg * ggr, hnz + cg * ghz
    return Pi, grad, ca.MX(hsp, hnz)


def _prod(vs):
    out = vs[0] if vs else ca.MX(1)
    for v in vs[1:]:
        out = out * v
    return out


def _summed(nrow, ncol, rows, cols, vals) -> ca.DM:
    """Sparse DM with duplicate (row, col) entries summed."""
    acc: dict = {}
    for r, c, v in zip(rows, cols, vals):
        acc[(r, c)] = acc.get((r, c), 0.0) + v
    keys = sorted(acc, key=lambda rc: (rc[1], rc[0]))
    return ca.DM(ca.Sparsity.triplet(nrow, ncol, [r for r, _ in keys], [c for _, c in keys]),
                 [acc[k] for k in keys])


def rest_stiffness_mx(model: Model, signals_fn) -> np.ndarray:
    """:func:`rest_stiffness` through the MX backend (all parameters and t 0)."""
    N = model.n
    xz, pz, tz = ca.MX.sym("x", N), ca.MX.sym("p", len(model.param_names)), ca.MX.sym("t")
    P = {nm: pz[i] for i, nm in enumerate(model.param_names)}
    _, _, H = potential_derivatives_mx(model, xz, pz, signals_fn(tz, P), x=xz)
    return np.array(ca.Function("K0", [xz, pz, tz], [H])(
        np.zeros(N), model.rest_parameters(), 0.0).full())
