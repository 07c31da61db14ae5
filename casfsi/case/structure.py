"""Case sections of the solid: coordinates and labels, structure, material, basis, imperfection."""
from __future__ import annotations

import re
from dataclasses import dataclass, field

from ..model.basis import coordinate_label
from ..physics import material as material_laws
from .validation import FAMILIES, FIELDS, Table, fail, is_number, nonneg, one_of, positive


# ====================================================================== coordinates, labels
@dataclass(frozen=True)
class Coordinate:
    """One generalized coordinate: field ``"u"|"v"|"w"``, wave numbers m, n, shell family.

    ``family`` is ``"c"`` (driven) or ``"s"`` (companion) for shell coordinates with n ≥ 1,
    None for n = 0 and for all plate coordinates.
    """

    field: str
    m: int
    n: int
    family: str | None = None

    def __post_init__(self):
        one_of("coordinate.field", self.field, FIELDS)
        if self.family is not None:
            one_of("coordinate.family", self.family, FAMILIES)

    @property
    def label(self) -> str:
        return label(self)


_LABEL_RE = re.compile(r"^\s*([uvw])\s*(\d+)\s*,\s*(\d+)\s*(?:,\s*([cs])\s*)?$")


def label(coord: Coordinate) -> str:
    """Label of a coordinate: ``"w1,2,c"``, ``"u3,0"``, plates ``"w1,1"`` (docs/physics.md §0).

    >>> label(Coordinate("w", 1, 2, "c")), label(Coordinate("u", 3, 0))
    ('w1,2,c', 'u3,0')
    """
    return coordinate_label(coord.field, coord.m, coord.n, coord.family)


def parse_label(s: str) -> Coordinate:
    """Inverse of :func:`label`; CaseError for a malformed label.

    >>> parse_label("v2,4,s")
    Coordinate(field='v', m=2, n=4, family='s')
    """
    match = _LABEL_RE.match(str(s))
    if not match:
        fail("label", f"malformed coordinate label {s!r} (expected e.g. 'w1,2,c', 'u3,0', 'w1,1')")
    f, m, n, fam = match.groups()
    return Coordinate(f, int(m), int(n), fam)


# ====================================================================== structure
@dataclass(frozen=True)
class PlateStructure:
    """Von Kármán plate bay [0, a] × [0, b], periodically simply supported (docs/physics.md §1.8).

    a : bay length along the flow, m; b : bay width, m; h : thickness, m; k_f : Winkler
    foundation stiffness, Pa/m (None: no foundation; :mod:`casfsi.physics.foundation`).
    """

    a: float
    b: float
    h: float
    kind: str = "plate"
    k_f: float | None = None

    def __post_init__(self):
        for k in ("a", "b", "h"):
            positive(f"structure.{k}", getattr(self, k))
        if self.k_f is not None:
            nonneg("structure.k_f", self.k_f)


@dataclass(frozen=True)
class ShellStructure:
    """Circular cylindrical shell (Novozhilov), docs/physics.md §1.

    L : length, m; R : mean radius, m; h : thickness, m; ends : "springs" | "immovable";
    k_axial : axial end springs, N/m²; k_rot : rotational end springs, N/rad (springs only);
    axial_correction : nonlinear axial term û (§1.7); axial_end : "free" | "penalty" | "sine"
    (immovable only, §1.5); k_penalty : end penalty on u, N/m² (penalty only);
    preload_Nx : axial pre-load, N/m (runtime); preload_form : "prestress" | "full" | "w-only"
    (§1.6); thickness_coupling : the h³/(6R) ε0ᵀQκ term of §1.3.
    """

    L: float
    R: float
    h: float
    ends: str
    k_axial: float = 0.0
    k_rot: float = 0.0
    axial_correction: bool = True
    axial_end: str = "free"
    k_penalty: float = 0.0
    preload_Nx: float = 0.0
    preload_form: str = "prestress"
    thickness_coupling: bool = True
    kind: str = "shell"

    def __post_init__(self):
        for k in ("L", "R", "h"):
            positive(f"structure.{k}", getattr(self, k))
        one_of("structure.ends", self.ends, ("springs", "immovable"))
        nonneg("structure.k_axial", self.k_axial)
        nonneg("structure.k_rot", self.k_rot)
        one_of("structure.axial_end", self.axial_end, ("free", "penalty", "sine"))
        if self.ends == "springs" and self.axial_end != "free":
            fail("structure.axial_end", "only with ends = 'immovable'")
        if self.axial_end == "penalty":
            positive("structure.k_penalty", self.k_penalty)
        one_of("structure.preload_form", self.preload_form, ("prestress", "full", "w-only"))


#: Largest wave number m or n of a basis or imperfection term: the quadrature of the energies
#: needs points in proportion to it (the packaged cases stay below 600; 10^30, accepted
#: before, would never build).
MAX_WAVE_NUMBER = 10_000
_PLATE_KEYS = ("kind", "a", "b", "h", "k_f")
_SHELL_KEYS = ("kind", "L", "R", "h", "ends", "k_axial", "k_rot", "axial_correction",
               "axial_end", "k_penalty", "preload_Nx", "preload_form", "thickness_coupling")


def parse_structure(data):
    kind = Table(data, "structure", _PLATE_KEYS + _SHELL_KEYS).string("kind", ("plate", "shell"))
    if kind == "plate":
        t = Table(data, "structure", _PLATE_KEYS)
        return PlateStructure(a=t.number("a"), b=t.number("b"), h=t.number("h"),
                              k_f=t.number("k_f") if t.has("k_f") else None)
    t = Table(data, "structure", _SHELL_KEYS)
    ends = t.string("ends", ("springs", "immovable"))
    springs = ends == "springs"
    for k in ("k_axial", "k_rot"):
        if springs and not t.has(k):
            fail(t.key(k), "missing (required with ends = 'springs')")
        if not springs and t.has(k):
            fail(t.key(k), "only with ends = 'springs'")
    axial_end = t.string("axial_end", ("free", "penalty", "sine"), "free")
    if t.has("k_penalty") and axial_end != "penalty":
        fail(t.key("k_penalty"), "only with axial_end = 'penalty'")
    return ShellStructure(
        L=t.number("L"), R=t.number("R"), h=t.number("h"), ends=ends,
        k_axial=t.number("k_axial", 0.0), k_rot=t.number("k_rot", 0.0),
        axial_correction=t.boolean("axial_correction", springs), axial_end=axial_end,
        k_penalty=t.number("k_penalty", 0.0), preload_Nx=t.number("preload_Nx", 0.0),
        preload_form=t.string("preload_form", ("prestress", "full", "w-only"), "prestress"),
        thickness_coupling=t.boolean("thickness_coupling", True))


# ====================================================================== material
@dataclass(frozen=True)
class IsotropicMaterial:
    """Isotropic wall: E (Pa), nu (−), rho (kg/m³); ``Q`` = (Q11, Q12, Q22, Q66) in Pa (§2)."""

    E: float
    nu: float
    rho: float
    kind: str = "isotropic"

    def __post_init__(self):
        positive("material.E", self.E)
        if not -1.0 < self.nu < 0.5:
            fail("material.nu", f"must be in (-1, 0.5), got {self.nu!r}")
        positive("material.rho", self.rho)

    @property
    def Q(self) -> tuple[float, float, float, float]:
        return material_laws.isotropic_Q(self.E, self.nu)

    @property
    def hoop_modulus(self) -> float:
        """Circumferential Young's modulus (E), Pa, for the Moens–Korteweg speed."""
        return self.E


@dataclass(frozen=True)
class OrthotropicMaterial:
    """Orthotropic wall with axes (x, θ), docs/physics.md §2.

    E_x, E_theta : Pa; nu_theta_x : contraction along x under stress along θ (−);
    G : shear modulus, Pa (resolved; ``G_input`` keeps the file's number or ``"huber"``);
    law : "reciprocal" | "symmetric-nu"; rho : kg/m³. ``Q`` = (Q11, Q12, Q22, Q66), Pa.
    """

    E_x: float
    E_theta: float
    nu_theta_x: float
    G: float
    rho: float
    law: str = "reciprocal"
    G_input: float | str | None = None
    kind: str = "orthotropic"

    def __post_init__(self):
        positive("material.E_x", self.E_x)
        positive("material.E_theta", self.E_theta)
        positive("material.G", self.G)
        positive("material.rho", self.rho)
        one_of("material.law", self.law, material_laws.LAWS)
        try:
            material_laws.check_positive_definite(self.Q)
        except ValueError as err:
            fail("material", f"{err} (law {self.law!r}, nu_theta_x = {self.nu_theta_x}, "
                              f"nu_x_theta = {self.nu_x_theta:.4g})")

    @property
    def nu_x_theta(self) -> float:
        return material_laws.nu_x_theta(self.E_x, self.E_theta, self.nu_theta_x)

    @property
    def Q(self) -> tuple[float, float, float, float]:
        return material_laws.orthotropic_Q(self.E_x, self.E_theta, self.nu_theta_x, self.G, self.law)

    @property
    def hoop_modulus(self) -> float:
        """Circumferential Young's modulus E_θ, Pa, for the Moens–Korteweg speed."""
        return self.E_theta


def parse_material(data):
    iso = ("kind", "E", "nu", "rho")
    ortho = ("kind", "E_x", "E_theta", "nu_theta_x", "G", "law", "rho")
    kind = Table(data, "material", tuple(set(iso + ortho))).string(
        "kind", ("isotropic", "orthotropic"))
    if kind == "isotropic":
        t = Table(data, "material", iso)
        return IsotropicMaterial(E=t.number("E"), nu=t.number("nu"), rho=t.number("rho"))
    t = Table(data, "material", ortho)
    E_x, E_theta, nu = t.number("E_x"), t.number("E_theta"), t.number("nu_theta_x")
    G_in = t.raw("G")
    if G_in == "huber":
        positive("material.E_x", E_x)
        positive("material.E_theta", E_theta)
        try:
            G = material_laws.huber_G(E_x, E_theta, nu)
        except ValueError as err:
            fail("material.G", str(err))
    elif is_number(G_in):
        G = float(G_in)
    else:
        fail("material.G", f"must be a number (Pa) or 'huber', got {G_in!r}")
    return OrthotropicMaterial(E_x=E_x, E_theta=E_theta, nu_theta_x=nu, G=G,
                               rho=t.number("rho"),
                               law=t.string("law", material_laws.LAWS, "reciprocal"), G_input=G_in)


# ====================================================================== basis
@dataclass(frozen=True)
class BasisGroup:
    """One case-file group: field, m list, n list, family (None for plates and n = 0)."""

    field: str
    m: tuple[int, ...]
    n: tuple[int, ...]
    family: str | None = None

    def coordinates(self) -> tuple[Coordinate, ...]:
        """The group's coordinates: n outer, m fastest (the order of the file within a group)."""
        return tuple(Coordinate(self.field, m, n, self.family if n > 0 else None)
                     for n in self.n for m in self.m)


@dataclass(frozen=True)
class Basis:
    """Modal basis (docs/physics.md §3): groups in file order; ``coordinates`` in the state order.

    Order: fields in file order, groups in file order, within a group n outer and m fastest.
    """

    kind: str
    groups: tuple[BasisGroup, ...]
    coordinates: tuple[Coordinate, ...] = field(init=False)

    def __post_init__(self):
        for g in self.groups:
            self._check_group(g)
        coords = tuple(c for g in self.groups for c in g.coordinates())
        object.__setattr__(self, "coordinates", coords)
        if not any(c.field == "w" for c in coords):
            fail("basis.w", "missing or empty (the basis needs w coordinates)")
        seen = set()
        for c in coords:
            if c in seen:
                fail(f"basis.{c.field}", f"duplicated coordinate {label(c)!r}")
            seen.add(c)

    def _check_group(self, g: BasisGroup):
        key = f"basis.{g.field}"
        if not g.m or not g.n:
            fail(key, f"empty m or n list in group {{m = {list(g.m)}, n = {list(g.n)}}}")
        for m in g.m:
            if m <= 0:
                fail(f"{key}.m", f"must be >= 1, got {m}")
        for k, values in (("m", g.m), ("n", g.n)):
            big = [v for v in values if v > MAX_WAVE_NUMBER]
            if big:
                fail(f"{key}.{k}", f"must be <= {MAX_WAVE_NUMBER} (a wave number), got "
                                   f"{big[0]:.4g}")
        plate = self.kind == "plate"
        for n in g.n:
            if n < 0 or (plate and n == 0):
                fail(f"{key}.n", f"must be >= {1 if plate else 0} for a {self.kind}, got {n}")
        if plate and g.family is not None:
            fail(f"{key}.family", "plates take no family")
        if not plate:
            if g.family is not None and 0 in g.n:
                fail(f"{key}.family", "axisymmetric groups (n = 0) take no family")
            if g.family is None and any(n > 0 for n in g.n):
                fail(f"{key}.family", "missing for n >= 1 (must be 'c' or 's')")

    @property
    def labels(self) -> tuple[str, ...]:
        return tuple(label(c) for c in self.coordinates)

    @property
    def size(self) -> int:
        return len(self.coordinates)

    def coordinates_of(self, field_name: str) -> tuple[Coordinate, ...]:
        """The coordinates of one field (``"u"``, ``"v"`` or ``"w"``), in state order."""
        one_of("field", field_name, FIELDS)
        return tuple(c for c in self.coordinates if c.field == field_name)

    def index(self, lab: str | Coordinate) -> int:
        """Position of a coordinate (label or Coordinate) in ``coordinates``."""
        c = lab if isinstance(lab, Coordinate) else parse_label(lab)
        try:
            return self.coordinates.index(c)
        except ValueError:
            fail("label", f"{label(c)!r} is not a coordinate of the basis; "
                           f"valid: {list(self.labels)}")


def _int_list(key, v):
    if not isinstance(v, list) or not all(isinstance(x, int) and not isinstance(x, bool)
                                          for x in v):
        fail(key, f"must be a list of integers, got {v!r}")
    return tuple(v)


def parse_basis(data, kind):
    t = Table(data, "basis", FIELDS)
    groups = []
    for f in t.data:
        raw = t.data[f]
        if not isinstance(raw, list) or not raw:
            fail(f"basis.{f}", f"must be a non-empty list of groups, got {raw!r}")
        for g in raw:
            valid = ("m", "n") if kind == "plate" else ("m", "n", "family")
            gt = Table(g, f"basis.{f}", valid)
            fam = gt.raw("family", None)
            if fam is not None:
                one_of(f"basis.{f}.family", fam, FAMILIES)
            groups.append(BasisGroup(f, _int_list(gt.key("m"), gt.raw("m")),
                                     _int_list(gt.key("n"), gt.raw("n")), fam))
    return Basis(kind, tuple(groups))


# ====================================================================== imperfection
@dataclass(frozen=True)
class ImperfectionTerm:
    """A stress-free radial imperfection term A sin(mπx/L) Θ_n (shell) or A sin sin (plate).

    m, n : wave numbers; amplitude : A, m; family : "c"/"s" for shells with n ≥ 1.
    """

    m: int
    n: int
    amplitude: float
    family: str | None = None


@dataclass(frozen=True)
class Imperfection:
    """w0 terms and the bare-w0/R switch of docs/physics.md §1.1."""

    w0: tuple[ImperfectionTerm, ...] = ()
    bare_w0_terms: bool = True


def parse_imperfection(data, kind):
    t = Table(data, "imperfection", ("w0", "bare_w0_terms"))
    terms = t.raw("w0", [])
    if not isinstance(terms, list):
        fail("imperfection.w0", f"must be a list of tables, got {terms!r}")
    out = []
    for term in terms:
        valid = ("m", "n", "amplitude") if kind == "plate" else ("m", "n", "amplitude", "family")
        tt = Table(term, "imperfection.w0", valid)
        m, n = tt.raw("m"), tt.raw("n")
        for k, v in (("m", m), ("n", n)):
            if not isinstance(v, int) or isinstance(v, bool):
                fail(f"imperfection.w0.{k}", f"must be an integer, got {v!r}")
        fam = tt.raw("family", None)
        if m <= 0:
            fail("imperfection.w0.m", f"must be >= 1, got {m}")
        for k, v in (("m", m), ("n", n)):
            if v > MAX_WAVE_NUMBER:
                fail(f"imperfection.w0.{k}", f"must be <= {MAX_WAVE_NUMBER} (a wave number), "
                                             f"got {v:.4g}")
        if n < 0 or (kind == "plate" and n == 0):
            fail("imperfection.w0.n", f"must be >= {1 if kind == 'plate' else 0}, got {n}")
        if kind == "shell":
            if n == 0 and fam is not None:
                fail("imperfection.w0.family", "axisymmetric terms (n = 0) take no family")
            if n > 0:
                if fam is None:
                    fail("imperfection.w0.family", "missing for n >= 1 (must be 'c' or 's')")
                one_of("imperfection.w0.family", fam, FAMILIES)
        out.append(ImperfectionTerm(m, n, tt.number("amplitude"), fam))
    return Imperfection(tuple(out), t.boolean("bare_w0_terms", True))
