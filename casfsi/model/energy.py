"""Energy terms and the exact integration engine (docs/architecture.md, "Model builder").

Two kinds of terms, both frozen dataclasses with a ``role`` (:class:`Role`: kinetic, gyroscopic,
potential or work; the Lagrangian is ``L = T + E_G - V + W``, docs/physics.md §0):

* **density terms** implement ``expr(fields, p) -> ca.SX``: the energy per unit area as a
  CasADi expression of field values ``fields["w_x"]`` (vocabulary in :mod:`casfsi.model.basis`)
  and of runtime quantities ``p`` (a mapping of SX: ``p["flow.U"]``, ``p["t"]``, derived
  quantities the physics module puts there). The density must be a polynomial in the field
  values (any degree up to ``max_degree``, default 8); its coefficients may be any expression
  of ``p``. The integral over the domain is ``∫∫ density dx dy`` (shells: include the area
  factor R of ``dx R dθ`` in the density).
* **modal terms** implement ``modal(basis, p) -> iterable of (coef SX, {z-monomial: value})``:
  closed forms given directly on the coordinates (the fluid energies of docs/physics.md §4, Rayleigh
  damping). A z-monomial is a sorted tuple of indices into z = (q_0..q_{N-1}, q̇_0..q̇_{N-1}).

The engine (:func:`integrate`) turns a density into a :class:`Polynomial` in z:

1. monomial coefficients of the density in the field values by AD at zero (exact for
   polynomials; checked: the derivatives of order ``max_degree + 1`` must vanish);
2. each field value is a sum of :class:`~casfsi.model.basis.FieldTerm` (constant, linear or
   quadratic in z, times X(x) Y(y)); each monomial expands into products of such terms, whose
   integrals ∫X...X dx · ∫Y...Y dy are exact (:mod:`casfsi.model.quadrature`: product-to-sum and
   ``∫ s^p cos/sin``); zero integrals (the selection rules) are pruned;
3. the results are accumulated into sparse coefficient tables per *coefficient group*: density
   coefficients that are equal up to a constant factor (e.g. ``U(t)**2``, ``p_s(t)``,
   ``N_x^s``) share one group, so runtime parameters stay symbolic and multiply precomputed
   tables.

**Quadratic field terms (for û, physics.md §1.7).** ``ModalBasis.with_field_terms("u", terms)`` adds
terms with ``index=(k, l)`` and x-polynomial × trig profiles (``Profile.from_terms`` with
``power`` > 0, e.g. g0(x) = x - x²/(2L) - L/3 as ``Profile.polynomial([-L/3, 1, -1/(2L)])``
times the θ-profile). They enter ``u``, ``u_x``, ``u_th`` ... exactly like the linear terms; the
degree in z of the resulting polynomial is the sum of the term degrees (û in ε_x0² gives up to
degree 8), integrated by the same closed forms. The cost grows with the number of products,
not with any quadrature rule.

**Auxiliary coordinates (the alternative the shell uses).** ``ModalBasis.with_auxiliary(shapes)``
adds displacement shapes a_j X_j Y_j with z indices 2N + j; the model supplies a(q) (here the
θ-Fourier coefficients of −½Λ_e, quadratic in q). The energy stays of degree ≤ 4 in
(q, a); :mod:`casfsi.model.potential` applies the chain rule through a(q) explicitly.

>>> import casadi as ca
>>> from casfsi.model.basis import plate_basis
>>> @dataclass(frozen=True)
... class Spring:
...     role = Role.POTENTIAL
...     def expr(self, f, p):
...         return 0.5 * f["w"] ** 2
>>> poly = integrate(Spring(), plate_basis(1.0, 1.0, [("w", 1, 1)]), {})
>>> poly.groups[0].table        # ½ ∫∫ sin² sin² = 1/8
{(0, 0): 0.125}
"""
from __future__ import annotations

import enum
import math
import zlib
from dataclasses import dataclass, field
from typing import Mapping

import casadi as ca
import numpy as np

from .quadrature import integrate_product


class Role(enum.Enum):
    """Place of a term in the Lagrangian L = T + E_G - V + W (docs/physics.md §0)."""
    KINETIC = "kinetic"
    GYROSCOPIC = "gyroscopic"
    POTENTIAL = "potential"
    WORK = "work"

    @property
    def sign(self) -> float:
        return -1.0 if self is Role.POTENTIAL else 1.0


class FieldSymbols(Mapping):
    """Lazy mapping field name -> scalar SX symbol; records which fields a density uses."""

    def __init__(self, valid=None):
        self._syms: dict = {}
        self._valid = valid

    def __getitem__(self, name):
        if name not in self._syms:
            if self._valid is not None:
                self._valid(name)
            self._syms[name] = ca.SX.sym(name)
        return self._syms[name]

    def __iter__(self):
        return iter(self._syms)

    def __len__(self):
        return len(self._syms)


@dataclass
class PolyGroup:
    """``coef(p, t) * Σ_monomial table[monomial] * Π z[monomial]``.

    Attributes
    ----------
    coef : ca.SX scalar (``ca.SX(1)`` for constant groups)
    table : dict sorted z-index tuple -> float
    """
    coef: ca.SX
    table: dict


@dataclass
class Polynomial:
    """A polynomial in z = (q, q̇) as a sum of coefficient groups (see the module docstring)."""
    groups: list = field(default_factory=list)

    def add(self, other: "Polynomial", scale: float = 1.0) -> "Polynomial":
        """Merge ``other`` (times ``scale``) into self, joining proportional groups."""
        for g in other.groups:
            self._accumulate(g.coef, g.table, scale)
        return self

    def add_table(self, coef, table: dict, scale: float = 1.0) -> "Polynomial":
        self._accumulate(ca.SX(coef), table, scale)
        return self

    def _accumulate(self, coef, table, scale):
        if not ca.symvar(coef):   # constant coefficients are folded into the table
            scale, coef = scale * float(ca.evalf(coef)), ca.SX(1.0)
        ratio, target = 1.0, None
        for g in self.groups:
            r = _proportional(coef, g.coef)
            if r is not None:
                ratio, target = r, g
                break
        if target is None:
            target = PolyGroup(coef, {})
            self.groups.append(target)
        tab = target.table
        for mono, val in table.items():
            tab[mono] = tab.get(mono, 0.0) + scale * ratio * val

    @property
    def n_terms(self) -> int:
        """Number of nonzero monomial entries over all groups."""
        return sum(sum(1 for v in g.table.values() if v != 0.0) for g in self.groups)

    def degree(self) -> int:
        return max((len(m) for g in self.groups for m in g.table), default=0)

    def expr(self, z, cache: "MonomialCache | None" = None) -> ca.SX:
        """CasADi expression Σ_g coef_g Σ table · Π z (monomial products shared via ``cache``)."""
        cache = cache or MonomialCache(z)
        total = ca.SX(0)
        for g in self.groups:
            items = [(m, v) for m, v in g.table.items() if v != 0.0]
            if not items:
                continue
            nodes = ca.vertcat(*[cache.node(m) for m, _ in items])
            vals = ca.DM([v for _, v in items]).T
            total = total + g.coef * ca.mtimes(vals, nodes)
        return total

    def evaluate(self, z, coefs=None) -> float:
        """Numerical value at z (numpy) with group coefficients ``coefs`` (default: evaluate
        constant coefficients; raises for symbolic ones)."""
        z = np.asarray(z, float)
        out = 0.0
        for i, g in enumerate(self.groups):
            c = coefs[i] if coefs is not None else _constant(g.coef)
            out += c * sum(v * np.prod(z[list(m)]) for m, v in g.table.items())
        return float(out)


class MonomialCache:
    """Shared SX nodes for products of entries of z (q_i q_j computed once, reused)."""

    def __init__(self, z):
        self.z = z
        self._nodes = {(): ca.SX(1)}

    def node(self, mono: tuple) -> ca.SX:
        if mono not in self._nodes:
            self._nodes[mono] = self.node(mono[:-1]) * self.z[mono[-1]]
        return self._nodes[mono]


# ----------------------------------------------------------------------------- engine
def integrate(term, basis, p: Mapping, max_degree: int = 8) -> Polynomial:
    """Polynomial in z of one term over the basis domain (exact; see the module docstring).

    Parameters
    ----------
    term : density term (``expr``) or modal term (``modal``)
    basis : ModalBasis
    p : mapping name -> SX of the runtime quantities the term reads
    max_degree : largest degree of the density in the field values
    """
    if hasattr(term, "modal"):
        poly = Polynomial()
        for coef, table in term.modal(basis, p):
            poly.add_table(coef, table)
        return poly
    if not hasattr(term, "expr"):
        raise TypeError(f"{type(term).__name__}: an energy term needs expr(fields, p) or "
                        f"modal(basis, p)")
    return integrate_density(term.expr, basis, p, max_degree=max_degree,
                             name=type(term).__name__)


def integrate_density(density, basis, p, max_degree=8, name="density",
                      x_end=None) -> Polynomial:
    """Integrate ``density(fields, p)`` over the basis domain into a Polynomial in z.

    With ``x_end`` (m) the density is integrated along the second axis only, at x = x_end
    (end springs of docs/physics.md §1.5).
    """
    coefs, arrays = density_monomials(density, basis, p, max_degree, name)
    poly = Polynomial()
    for mono, coef in coefs.items():
        table = _integrate_monomial(mono, arrays, basis.lx, basis.ly, x_end)
        if table:
            poly.add_table(coef, table)
    return poly


def density_monomials(density, basis, p, max_degree=8, name="density"):
    """The monomials of ``density(fields, p)`` in the field values and the field terms:
    ``({sorted field-index tuple: SX coefficient}, [field-term arrays, one per field])``
    (step 1 of the engine; also read by :mod:`casfsi.model.resources` to size a build)."""
    from .basis import parse_field
    fields = FieldSymbols(valid=lambda n: parse_field(n, basis.axis2, basis.bases))
    dens = ca.SX(density(fields, p))
    if dens.numel() != 1:
        raise ValueError(f"{name}: the density must be a scalar, got shape {dens.shape}")
    names = list(fields)
    coefs = monomial_coefficients(dens, [fields[n] for n in names], max_degree, name)
    return coefs, [_FieldArrays(basis.field_terms(n)) for n in names]


def monomial_coefficients(expr, syms, max_degree=8, name="density") -> dict:
    """Coefficients of a polynomial SX in ``syms``: {sorted index tuple: SX coefficient}.

    By repeated Jacobians at zero: c_e = ∂^|e| expr / ∂syms^e (0) / Π e_i!.
    Raises ValueError when the expression is not a polynomial of degree <= max_degree.
    """
    v = ca.vertcat(*syms) if syms else ca.SX.zeros(0, 1)
    zero = ca.DM.zeros(v.numel())
    out = {}
    level = {(): expr}
    for order in range(max_degree + 2):
        if order > max_degree:
            if level:
                raise ValueError(f"{name}: not a polynomial of degree <= {max_degree} in the "
                                 f"field values {[str(s) for s in syms]}")
            break
        for mono, e in level.items():
            c = ca.substitute(e, v, zero) if v.numel() else e
            if not c.is_zero():
                mult = math.prod(math.factorial(mono.count(i)) for i in set(mono))
                out[mono] = c / mult
        if not level or v.numel() == 0:
            break
        keys = list(level)
        jac = ca.jacobian(ca.vertcat(*[level[k] for k in keys]), v)
        rows, cols = jac.sparsity().get_triplet()
        nxt = {}
        for r, c in zip(rows, cols):
            k = keys[r]
            if k and c < k[-1]:
                continue  # keep index tuples sorted: each mixed derivative once
            d = jac[r, c]
            if not d.is_zero():
                nxt[k + (c,)] = d
        level = nxt
    return out


class _FieldArrays:
    """The FieldTerms of one field as arrays: coef, z indices (padded with -1), profile ids."""

    def __init__(self, terms):
        self.n = len(terms)
        self.coef = np.array([t.coef for t in terms], float)
        self.idx = np.full((self.n, 2), -1, dtype=np.int64)
        for k, t in enumerate(terms):
            if len(t.index) > 2:
                raise ValueError("field terms may be at most quadratic in z")
            self.idx[k, :len(t.index)] = t.index
        self.xid = np.array([_profile_id(t.x) for t in terms], dtype=np.int64)
        self.yid = np.array([_profile_id(t.y) for t in terms], dtype=np.int64)


_IDS: dict = {}
_PROFILES: list = []


def _profile_id(prof) -> int:
    if prof not in _IDS:
        _IDS[prof] = len(_PROFILES)
        _PROFILES.append(prof)
    return _IDS[prof]


CHUNK = 1 << 18


def _integrate_monomial(mono, arrays, lx, ly, x_end=None) -> dict:
    """Exact ∫∫ Π_{i in mono} field_i over the domain, as {z-monomial: value}
    (``x_end``: ∫ dy at x = x_end instead).

    Vectorized: all products of field terms are enumerated as integer arrays (a field
    repeated e times by its combinations with repetition of e term indices, in lexicographic
    order, with their multinomial counts e!/Π k_j!); the 1-D integrals are computed once per
    distinct sorted tuple of profiles (cached) and zero ones dropped.

    Memory: per distinct field, the combinations as a (C(n + e - 1, e), e) array of the
    smallest integer type that holds a term index (int16 up to 32767 terms) and their counts
    (float64): 16·C(n + 3, 4) bytes for a quartic field of n terms with int16 (n = 100:
    71 MB), instead of the C(n + e - 1, e) × n int64 multiplicity matrix held twice
    (16·n·C(n + 3, 4) bytes: 6.9 GiB at n = 100); the products of the fields are then formed
    in chunks of :data:`CHUNK` rows (≈ 130 bytes of work arrays per row). Rows keep the
    lexicographic order, so the sums, and the results, are those of the full enumeration.
    """
    groups = [(i, mono.count(i)) for i in sorted(set(mono))]
    combos, mults, fields = [], [], []
    for i, e in groups:
        fa = arrays[i]
        if fa.n == 0:
            return {}
        cmb = combinations_with_replacement(fa.n, e)
        mults.append(multinomial_counts(cmb))
        combos.append(cmb)
        fields += [fa] * e
    sizes = [c.shape[0] for c in combos]
    total = math.prod(sizes)
    keys, vals = [], []
    for start in range(0, total, CHUNK):
        if len(combos) == 1:            # one field: the chunk is a slice
            stop = min(total, start + CHUNK)
            cols, mult = combos[0][start:stop], mults[0][start:stop]
        else:
            flat = np.arange(start, min(total, start + CHUNK), dtype=np.int64)
            sel = np.unravel_index(flat, sizes)
            cols = np.concatenate([c[s] for c, s in zip(combos, sel)], axis=1)   # term indices
            mult = np.prod(np.stack([m[s] for m, s in zip(mults, sel)], axis=1), axis=1)
        k, v = _integrate_rows(cols, fields, mult, lx, ly, x_end)
        if k is not None:
            keys.append(k)
            vals.append(v)
    if not keys:
        return {}
    keys, vals = np.concatenate(keys), np.concatenate(vals)
    uk, inv = _unique_rows(keys)
    acc = np.bincount(inv, weights=vals, minlength=uk.shape[0])
    return _as_table(uk, acc)


def _as_table(rows: np.ndarray, acc: np.ndarray) -> dict:
    """{z-monomial: value} from sorted index rows padded with leading -1 (zero values dropped)."""
    keep = acc != 0.0
    rows, acc = rows[keep], acc[keep]
    pad = (rows < 0).sum(axis=1)
    # rows of equal padding as one block each (most padding first: in the lexicographic order
    # of the rows they already are, and the stable sort keeps the order within a block), so the
    # tuples are made by map(tuple, ...) over each block's rows
    order = np.argsort(-pad, kind="stable")
    rows, acc, pad = rows[order], acc[order], pad[order]
    keys: list = []
    bounds = np.flatnonzero(np.diff(pad)) + 1
    for block in np.split(np.arange(pad.size), bounds):
        if block.size:
            k = int(pad[block[0]])
            keys += map(tuple, rows[block[0]:block[-1] + 1, k:].tolist())
    return dict(zip(keys, acc.tolist()))


def _index_dtype(n: int):
    """Smallest signed integer type holding the indices -1 .. n."""
    for dt in (np.int16, np.int32):
        if n < np.iinfo(dt).max:
            return dt
    return np.int64


def combinations_with_replacement(n: int, e: int) -> np.ndarray:
    """All sorted e-tuples of 0..n-1 (combinations with repetition), as an (C(n+e-1, e), e)
    array in lexicographic order (the order of ``itertools.combinations_with_replacement``),
    built column by column without Python tuples.

    >>> combinations_with_replacement(3, 2).tolist()
    [[0, 0], [0, 1], [0, 2], [1, 1], [1, 2], [2, 2]]
    """
    dt = _index_dtype(n)
    rows = np.arange(n, dtype=dt).reshape(-1, 1)
    for _ in range(e - 1):
        last = rows[:, -1].astype(np.int64)
        reps = n - last                                  # next entry runs over last .. n-1
        first = np.cumsum(reps) - reps                   # start of each row's block
        pos = np.arange(int(reps.sum()), dtype=np.int64) - np.repeat(first, reps)
        nxt = (np.repeat(last, reps) + pos).astype(dt)
        rows = np.concatenate([np.repeat(rows, reps, axis=0), nxt[:, None]], axis=1)
    return rows.reshape(-1, max(e, 0))


def multinomial_counts(cmb: np.ndarray) -> np.ndarray:
    """e!/Π_j k_j! for each sorted row of ``cmb`` (k_j: multiplicity of index j in the row).

    Π_j k_j! is the product over the row of the running count of equal neighbours
    (a run of length k contributes 1·2···k = k!), so only the e columns are read.

    >>> multinomial_counts(np.array([[0, 0, 1, 1], [0, 1, 2, 3], [2, 2, 2, 2]])).tolist()
    [6.0, 24.0, 1.0]
    """
    e = cmb.shape[1]
    run = np.ones(cmb.shape[0], dtype=np.int64)
    denom = np.ones(cmb.shape[0], dtype=np.int64)
    for k in range(1, e):
        run = np.where(cmb[:, k] == cmb[:, k - 1], run + 1, 1)
        denom *= run
    return float(math.factorial(e)) / denom.astype(float)


def _integrate_rows(cols, fields, mult, lx, ly, x_end):
    """Sorted z-index rows (padded with -1) and values of the nonzero products in ``cols``."""
    rows, val = row_values(cols, fields, mult, lx, ly, x_end)
    if rows is None:
        return None, None
    d = cols.shape[1]
    cols = cols[rows]
    idx = np.sort(np.concatenate([fields[c].idx[cols[:, c]] for c in range(d)], axis=1), axis=1)
    return idx, val


def row_values(cols, fields, mult, lx, ly, x_end):
    """(positions in ``cols`` of the nonzero products, their values mult · Π coef · ∫X ∫Y),
    or (None, None) when every product vanishes (the selection rules)."""
    d = cols.shape[1]
    coef = mult.copy()
    for c in range(d):
        coef *= fields[c].coef[cols[:, c]]
    yid = np.sort(np.stack([fields[c].yid[cols[:, c]] for c in range(d)], axis=1), axis=1)
    iy = _row_integrals(yid, ly)
    keep = iy != 0.0
    if not np.any(keep):
        return None, None
    rows = np.flatnonzero(keep)
    cols, coef, iy = cols[rows], coef[rows], iy[rows]
    if x_end is None:
        xid = np.sort(np.stack([fields[c].xid[cols[:, c]] for c in range(d)], axis=1), axis=1)
        ix = _row_integrals(xid, lx)
    else:
        ix = np.ones(cols.shape[0])
        for c in range(d):
            ix *= np.array([_point_value(_PROFILES[j], x_end, lx)
                            for j in fields[c].xid])[cols[:, c]]
    val = coef * ix * iy
    keep = val != 0.0
    if not np.any(keep):
        return None, None
    return rows[keep], val[keep]


#: ∫ Π profiles for sorted tuples of profile ids, keyed by (ids, length): the ids hash much
#: faster than the Profile tuples integrate_product caches on (cleared above _ID_CACHE_MAX)
_ID_CACHE: dict = {}
_ID_CACHE_MAX = 1 << 18


def _row_integrals(ids, length) -> np.ndarray:
    """∫ Π profiles[row] for every row of sorted profile ids (distinct rows computed once)."""
    uniq, inv = _unique_rows(ids)
    if len(_ID_CACHE) > _ID_CACHE_MAX:
        _ID_CACHE.clear()
    vals = np.array([_ids_integral(tuple(row), length) for row in uniq.tolist()])
    return vals[inv]


def _ids_integral(ids: tuple, length: float) -> float:
    key = (ids, length)
    val = _ID_CACHE.get(key)
    if val is None:
        val = _ID_CACHE[key] = integrate_product(tuple(_PROFILES[j] for j in ids), length)
    return val


def _unique_rows(rows):
    """np.unique(rows, axis=0, return_inverse=True) through one int64 code per row when the
    mixed-radix code fits (much faster than the structured-array sort)."""
    lo = int(rows.min()) if rows.size else 0
    radix = int(rows.max()) - lo + 1 if rows.size else 1
    ncol = rows.shape[1]
    if rows.size and radix ** ncol < 2 ** 62:
        code = np.zeros(rows.shape[0], dtype=np.int64)
        for c in range(ncol):
            code = code * radix + (rows[:, c] - lo)
        space = radix ** ncol
        if space <= max(4 * rows.shape[0], 1 << 16):
            # small code space (the profile ids of one chunk): a presence table instead of a
            # sort; same distinct rows in the same (ascending) order, same inverse
            present = np.zeros(space, dtype=bool)
            present[code] = True
            ucode = np.flatnonzero(present)
            lookup = np.empty(space, dtype=np.int64)
            lookup[ucode] = np.arange(ucode.size)
            uniq = np.empty((ucode.size, ncol), dtype=rows.dtype)
            rest = ucode
            for c in range(ncol - 1, -1, -1):
                uniq[:, c] = rest % radix + lo
                rest = rest // radix
            return uniq, lookup[code]
        ucode, first, inv = np.unique(code, return_index=True, return_inverse=True)
        return rows[first], inv.reshape(-1)
    uniq, inv = np.unique(rows, axis=0, return_inverse=True)
    return uniq, inv.reshape(-1)


def _key(prof):
    return prof.terms


_POINT: dict = {}


def _point_value(prof, x, length):
    key = (prof, x, length)
    if key not in _POINT:
        _POINT[key] = float(prof(x, length))
    return _POINT[key]


# ----------------------------------------------------------------------------- coefficient groups
_PROBES = 3


def _probe_values(sym) -> np.ndarray:
    """Fixed pseudo-random values of a symbol (by name), used to compare coefficients."""
    seed = zlib.crc32(sym.name().encode())
    return np.random.default_rng(seed).uniform(0.6, 1.7, _PROBES)


def _values(expr) -> np.ndarray:
    syms = ca.symvar(expr)
    if not syms:
        return np.full(_PROBES, float(ca.evalf(expr)))
    fn = ca.Function("probe", syms, [expr])
    vals = [_probe_values(s) for s in syms]
    return np.array([float(fn(*[v[k] for v in vals])) for k in range(_PROBES)])


def _proportional(a, b):
    """a / b when the two coefficients differ by a constant factor (else None)."""
    sa = sorted(s.name() for s in ca.symvar(a))
    sb = sorted(s.name() for s in ca.symvar(b))
    if sa != sb:
        return None
    va, vb = _values(a), _values(b)
    if np.any(vb == 0.0):
        return None
    r = va / vb
    if np.allclose(r, r[0], rtol=1e-12, atol=0.0):
        return float(r[0])
    return None


def _constant(expr) -> float:
    if ca.symvar(expr):
        raise ValueError(f"coefficient {expr} is symbolic: pass coefs to evaluate()")
    return float(ca.evalf(expr))
