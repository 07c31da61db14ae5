"""Modal bases and the vocabulary of field values (docs/physics.md §3).

Every displacement field is a sum over generalized coordinates, ``u(x, y, t) = Σ_k q_k(t)
X_k(x) Y_k(y)`` with X, Y :class:`~casfsi.model.quadrature.Profile` (sines and cosines, exact
integrals). Energy densities (``casfsi.model.energy``) are written in terms of **field values**,
named by this grammar::

    <base>[_dot][_<derivatives>]

* ``base``: ``u``, ``v``, ``w`` (displacements, m), ``w0`` (the stress-free imperfection, a
  field with fixed coefficients), ``x`` (the axial coordinate itself, m: for loads varying along
  x such as the pressure gradient of docs/physics.md §5.1).
* ``_dot``: the velocity (q̇ replaces q), e.g. ``w_dot``; the axial correction û is excluded
  from velocities (docs/physics.md §1.4).
* a final ``_A``: only the terms with nonzero wave number along the second axis (``u_A``, the
  n != 0 part of u at a shell end, docs/physics.md §1.5).
* weighted fields registered by :meth:`ModalBasis.with_weighted_field` (``psi``, the fluid
  field of docs/physics.md §4.1) take the same suffixes.
* derivatives: a string of ``x`` and the second-axis letter, ``y`` for plates, ``th`` for shells
  (∂/∂θ, not divided by R; physics.md §0), e.g. ``w_xx``, ``w_xy``, ``w_xth``, ``w_thth``, ``u_th``.

The module constants :data:`PLATE_FIELDS` and :data:`SHELL_FIELDS` list the usual ones; any
name of the grammar works.

Each field value is a list of :class:`FieldTerm` ``coef * Π z[index] * X(x) * Y(y)`` where
``z = (q_0..q_{N-1}, q̇_0..q̇_{N-1})``: a term is linear in z (one index), constant (no index:
``w0``, ``x``) or quadratic (two indices: the axial correction û of docs/physics.md §1.7, added by
:meth:`ModalBasis.with_field_terms` with x-polynomial profiles). All go through the same exact
integration.

>>> b = plate_basis(1.0, 1.0, [("w", 1, 1)])
>>> b.labels
('w1,1',)
>>> [t.index for t in b.field_terms("w_xx")]
[(0,)]
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace
from math import pi

import numpy as np

from .quadrature import Profile

#: Field values of the von Kármán plate, channel flow and plate loads (physics §1.8, §4.2, §5.1).
PLATE_FIELDS = ("u", "u_x", "u_y", "v", "v_x", "v_y", "w", "w_x", "w_y", "w_xx", "w_xy", "w_yy",
                "u_dot", "v_dot", "w_dot", "w0", "w0_x", "w0_y", "x")
#: Field values of the Novozhilov shell (physics.md §1.1-1.7); ``_th`` is ∂/∂θ (not divided by R).
SHELL_FIELDS = ("u", "u_x", "u_th", "v", "v_x", "v_th", "w", "w_x", "w_th", "w_xx", "w_xth",
                "w_thth", "u_dot", "v_dot", "w_dot", "w0", "w0_x", "w0_th", "x")


@dataclass(frozen=True)
class FieldTerm:
    """One term ``coef * Π_i z[index_i] * X(x) * Y(y)`` of a field value.

    Attributes
    ----------
    coef : float, numeric factor (units of the field per unit of the coordinates)
    index : tuple of int, indices into z = (q, q̇): () constant, (k,) linear, (k, l) quadratic
    x, y : Profile, functions of the axial and of the second coordinate
    """
    coef: float
    index: tuple
    x: Profile
    y: Profile


@dataclass(frozen=True)
class Shape:
    """Modal function of one coordinate: field ``u``/``v``/``w``, profiles X(x), Y(y)."""
    field: str
    x: Profile
    y: Profile


@dataclass(frozen=True)
class ModalBasis:
    """Modal basis over the domain [0, lx] × [0, ly].

    Attributes
    ----------
    kind : "plate" (second axis y, ly = b) or "shell" (second axis θ, ly = 2π)
    lx, ly : float, axis lengths (m; rad for θ)
    labels : tuple of str, coordinate labels in order (docs/physics.md §0)
    shapes : tuple of Shape, one per coordinate
    imperfection : tuple of (amplitude m, Shape), the fixed field w0 (docs/physics.md §1.1, §1.8)
    extra : tuple of (base field, FieldTerm), additional (e.g. quadratic) displacement terms
        such as û of docs/physics.md §1.7; not part of the velocities
    aux : tuple of Shape, *auxiliary* coordinates a_j (z index 2N + j): displacement terms
        a_j X_j(x) Y_j(y) whose amplitudes are given functions a_j(q) (the û modes of the
        shell, docs/physics.md §1.7); position fields only, never velocities
    weighted : tuple of (name, source field, weights): a field ``name`` = Σ_k weights[k] q_k
        φ_k over the coordinates of ``source`` (the fluid field ψ of docs/physics.md §4.1)
    waves : tuple of (field, m, n, family) per coordinate (for modal closed forms)
    """
    kind: str
    lx: float
    ly: float
    labels: tuple
    shapes: tuple
    imperfection: tuple = ()
    extra: tuple = ()
    aux: tuple = ()
    weighted: tuple = ()
    waves: tuple = ()
    _cache: dict = field(default_factory=dict, compare=False, hash=False, repr=False)

    def __post_init__(self):
        if self.kind not in ("plate", "shell"):
            raise ValueError(f"ModalBasis.kind must be 'plate' or 'shell', got {self.kind!r}")
        if len(self.labels) != len(self.shapes):
            raise ValueError(f"{len(self.labels)} labels for {len(self.shapes)} shapes")
        if len(set(self.labels)) != len(self.labels):
            raise ValueError(f"duplicate coordinate labels in {self.labels}")

    @property
    def n(self) -> int:
        """Number of generalized coordinates N."""
        return len(self.shapes)

    @property
    def axis2(self) -> str:
        """Letter of the second axis in field names: ``y`` (plate) or ``th`` (shell)."""
        return "y" if self.kind == "plate" else "th"

    def with_field_terms(self, base: str, terms) -> "ModalBasis":
        """Copy with extra displacement terms added to ``base`` (``u``, ``v`` or ``w``).

        The terms (FieldTerm, z indices < N) enter every derived field value (``u_x``,
        ``u_th`` ...) by exact differentiation of their profiles, but not the velocities.
        """
        if base not in ("u", "v", "w"):
            raise ValueError(f"with_field_terms: base must be u, v or w, got {base!r}")
        terms = tuple(terms)
        for t in terms:
            if any(i >= self.n for i in t.index):
                raise ValueError(f"with_field_terms: index {t.index} is not a coordinate (N={self.n})")
        return replace(self, extra=self.extra + tuple((base, t) for t in terms), _cache={})

    def with_auxiliary(self, shapes) -> "ModalBasis":
        """Copy with auxiliary coordinates (Shapes, field ``u``/``v``/``w``) appended; their
        z indices are 2N, 2N+1, ... (the caller supplies a(q) when building expressions)."""
        return replace(self, aux=self.aux + tuple(shapes), _cache={})

    def with_weighted_field(self, name: str, source: str, weights) -> "ModalBasis":
        """Copy with field ``name`` = Σ_k weights[k] q_k φ_k (k over coordinates of
        ``source``), its velocity ``name_dot`` and derivatives (e.g. ψ of docs/physics.md §4.1)."""
        w = tuple(float(v) for v in weights)
        if len(w) != self.n:
            raise ValueError(f"with_weighted_field: {len(w)} weights for N={self.n}")
        return replace(self, weighted=self.weighted + ((name, source, w),), _cache={})

    @property
    def bases(self) -> tuple:
        """Valid base names of field values."""
        return ("u", "v", "w", "w0", "x") + tuple(nm for nm, _, _ in self.weighted)

    def field_terms(self, name: str) -> tuple:
        """The FieldTerms of field value ``name`` (grammar in the module docstring)."""
        if name not in self._cache:
            self._cache[name] = self._build_terms(name)
        return self._cache[name]

    def _build_terms(self, name):
        base, dot, nx, ny, asym = parse_field(name, self.axis2, self.bases, full=True)
        n = self.n
        out = []

        def add(coef, index, xp, yp):
            xp, yp = xp.derivative(self.lx, nx), yp.derivative(self.ly, ny)
            if asym:   # the part with nonzero wave number along the second axis
                yp = Profile.from_terms(t for t in yp.terms if t[3] != 0)
            if coef != 0.0 and not xp.is_zero and not yp.is_zero:
                out.append(FieldTerm(float(coef), tuple(index), xp, yp))

        if base == "x":
            if dot:
                return ()
            add(1.0, (), Profile.polynomial([0.0, 1.0]), Profile.polynomial([1.0]))
        elif base == "w0":
            if dot:
                return ()
            for amp, shp in self.imperfection:
                add(amp, (), shp.x, shp.y)
        elif base in self.bases[5:]:
            _, source, weights = next(wt for wt in self.weighted if wt[0] == base)
            for k, shp in enumerate(self.shapes):
                if shp.field == source and weights[k] != 0.0:
                    add(weights[k], (k + n,) if dot else (k,), shp.x, shp.y)
        else:
            for k, shp in enumerate(self.shapes):
                if shp.field == base:
                    add(1.0, (k + n,) if dot else (k,), shp.x, shp.y)
            if not dot:
                for b, t in self.extra:
                    if b == base:
                        add(t.coef, t.index, t.x, t.y)
                for j, shp in enumerate(self.aux):
                    if shp.field == base:
                        add(1.0, (2 * n + j,), shp.x, shp.y)
        return tuple(out)

    def shape_matrix(self, name: str, x, y) -> np.ndarray:
        """Values of the linear terms of field ``name`` at points: (n_points, N) array.

        Row i, column k is the contribution of q_k (or q̇_k for ``_dot``) at (x[i], y[i]).
        Constant and quadratic terms are ignored (use for observables of w, u, v).
        """
        x, y = np.atleast_1d(np.asarray(x, float)), np.atleast_1d(np.asarray(y, float))
        out = np.zeros((x.size, self.n))
        for t in self.field_terms(name):
            if len(t.index) == 1:
                out[:, t.index[0] % self.n] += t.coef * t.x(x, self.lx) * t.y(y, self.ly)
        return out

    def index(self, label: str) -> int:
        """Position of coordinate ``label``; ValueError listing the valid labels."""
        try:
            return self.labels.index(label)
        except ValueError:
            raise ValueError(f"unknown coordinate {label!r}; valid: {list(self.labels)}") from None

    def field_of(self, k: int) -> str:
        return self.shapes[k].field


def parse_field(name: str, axis2: str, bases=("u", "v", "w", "w0", "x"), full=False) -> tuple:
    """Split a field name into (base, is_velocity, x-derivative order, axis2-derivative order).

    A final ``_A`` token selects the part with nonzero wave number along the second axis
    (``u_A``: the n != 0 part of u, docs/physics.md §1.5); ``full=True`` also returns that flag.

    >>> parse_field("w_xth", "th")
    ('w', False, 1, 1)
    >>> parse_field("u_dot", "y")
    ('u', True, 0, 0)
    """
    parts = name.split("_")
    base, rest = parts[0], parts[1:]
    if base not in bases:
        raise ValueError(f"field {name!r}: base must be one of {', '.join(bases)}")
    asym = bool(rest) and rest[-1] == "A"
    if asym:
        rest = rest[:-1]
    dot = bool(rest) and rest[0] == "dot"
    if dot:
        rest = rest[1:]
    if len(rest) > 1:
        raise ValueError(f"field {name!r}: expected <base>[_dot][_<derivatives>][_A]")
    nx = ny = 0
    s = rest[0] if rest else ""
    while s:
        if s.startswith(axis2):
            ny, s = ny + 1, s[len(axis2):]
        elif s.startswith("x"):
            nx, s = nx + 1, s[1:]
        else:
            raise ValueError(f"field {name!r}: derivative letters must be 'x' or {axis2!r}")
    return (base, dot, nx, ny, asym) if full else (base, dot, nx, ny)


def coordinate_label(field_name: str, m: int, n: int, family: str | None = None) -> str:
    """Label of a coordinate (docs/physics.md §0): ``w1,2,c``, ``u3,0``, plates ``w1,1``.

    The one label format of the package (``casfsi.case.label`` formats through it).
    """
    base = f"{field_name}{m},{n}"
    return f"{base},{family}" if family else base


def plate_basis(a: float, b: float, coords, imperfection=()) -> ModalBasis:
    """Plate basis of docs/physics.md §3.2: u, v, w all ∝ sin(mπx/a) sin(nπy/b).

    Parameters
    ----------
    a, b : float, bay length along the flow and width, m
    coords : iterable of (field, m, n) or objects with ``field, m, n`` attributes
    imperfection : iterable of (m, n, amplitude m) or objects with ``m, n, amplitude``
    """
    labels, shapes, waves = [], [], []
    for c in coords:
        fld, m, n = _fmn(c)
        labels.append(coordinate_label(fld, m, n))
        shapes.append(Shape(fld, Profile.trig("s", m), Profile.trig("s", n)))
        waves.append((fld, m, n, None))
    imp = tuple((float(amp), Shape("w", Profile.trig("s", m), Profile.trig("s", n)))
                for m, n, amp, _ in map(_imperfection_term, imperfection))
    return ModalBasis("plate", float(a), float(b), tuple(labels), tuple(shapes), imp,
                      waves=tuple(waves))


def shell_basis(length: float, coords, imperfection=(), u_axial: str = "cos") -> ModalBasis:
    """Shell basis of docs/physics.md §3.1 on [0, L] × [0, 2π].

    u: C_m(x) Θ_n(θ) (C_m = cos λ_m x, or sin with ``u_axial="sin"``), v: sin λ_m x Ψ_n(θ),
    w: sin λ_m x Θ_n(θ); family c: Θ = cos nθ, Ψ = sin nθ; family s: Θ = sin nθ, Ψ = cos nθ;
    n = 0: Θ = Ψ = 1. The imperfection w0 = Σ A sin λ_m x Θ_n(θ) (family c unless given).

    Parameters
    ----------
    length : float, shell length L, m
    coords : iterable of (field, m, n, family) or objects with these attributes
    imperfection : iterable of (m, n, amplitude m[, family]) or objects with these attributes
    u_axial : "cos" (reference) or "sin" (``structure.axial_end = "sine"``)
    """
    if u_axial not in ("cos", "sin"):
        raise ValueError(f"u_axial must be 'cos' or 'sin', got {u_axial!r}")
    labels, shapes, waves = [], [], []
    for c in coords:
        fld, m, n = _fmn(c)
        fam = getattr(c, "family", None) if not isinstance(c, tuple) else (c[3] if len(c) > 3 else None)
        fam = fam or "c"
        labels.append(coordinate_label(fld, m, n, fam if n else None))
        waves.append((fld, m, n, fam if n else None))
        theta = _theta(n, fam, fld == "v")
        xkind = ("c" if u_axial == "cos" else "s") if fld == "u" else "s"
        shapes.append(Shape(fld, Profile.trig(xkind, m), theta))
    imp = tuple((float(amp), Shape("w", Profile.trig("s", m), _theta(n, fam or "c", False)))
                for m, n, amp, fam in map(_imperfection_term, imperfection))
    return ModalBasis("shell", float(length), 2.0 * pi, tuple(labels), tuple(shapes), imp,
                      waves=tuple(waves))


def _theta(n, family, is_v):
    if n == 0:
        return Profile.polynomial([1.0])
    if family not in ("c", "s"):
        raise ValueError(f"family must be 'c' or 's', got {family!r}")
    use_cos = (family == "c") != is_v
    return Profile.trig("c" if use_cos else "s", 2 * n)  # J = 2n on [0, 2π]


def _fmn(c):
    if isinstance(c, tuple):
        fld, m, n = c[0], int(c[1]), int(c[2])
    else:
        fld, m, n = c.field, int(c.m), int(c.n)
    if fld not in ("u", "v", "w"):
        raise ValueError(f"coordinate field must be u, v or w, got {fld!r}")
    if m < 0 or n < 0:
        raise ValueError(f"coordinate {fld}{m},{n}: wave numbers must be >= 0")
    return fld, m, n


def _imperfection_term(t):
    if isinstance(t, tuple):
        return int(t[0]), int(t[1]), float(t[2]), (t[3] if len(t) > 3 else None)
    if isinstance(t, dict):
        return int(t["m"]), int(t["n"]), float(t["amplitude"]), t.get("family")
    return int(t.m), int(t.n), float(t.amplitude), getattr(t, "family", None)
