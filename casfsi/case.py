"""Case files: load, validate and name the inputs of one physical system.

A case file (TOML in UTF-8, schema in ``docs/cases.md``, physics in ``docs/physics.md``; the
packaged files in ``casfsi/cases/`` show every section, and docs/architecture.md, *Cases*, the
contract) becomes a :class:`Case`, a tree of frozen dataclasses validated at construction. Bad
input raises :class:`CaseError` naming the dotted key and the reason (``"structure.h: must be
> 0, got -0.001"``); unknown keys are rejected with the list of valid ones. Valid but physically
implausible inputs emit a :class:`CaseWarning` (:func:`plausibility_warnings`). Reading is the
only place where the file's strings are interpreted.

Coordinates are :class:`Coordinate` ``(field, m, n, family)``; :func:`label` and
:func:`parse_label` are the only label functions of the package (``"w1,2,c"``, ``"u3,0"``,
plates ``"w1,1"``).

>>> case = load_case("plate-pulsatile")
>>> len(case.basis.coordinates), label(case.basis.coordinates[0])
(29, 'w1,1')
>>> case.with_overrides({"flow.U": 0.2}).flow.U
0.2
"""
from __future__ import annotations

import codecs
import copy
import math
import re
import tomllib
import warnings
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any, Mapping

from .physics import friction as _friction
from .physics import material as _material
from .physics import waveforms as _waveforms

__all__ = ["CaseError", "CaseWarning", "Case", "Coordinate", "BasisGroup", "Basis", "PlateStructure",
           "ShellStructure", "IsotropicMaterial", "OrthotropicMaterial", "ImperfectionTerm",
           "Imperfection", "Fluid", "Flow", "Pressure", "Viscous", "Damping", "PulseWave",
           "Modes", "load_case", "list_cases", "label", "parse_label", "plausibility_warnings"]


class CaseError(ValueError):
    """Invalid case input; the message starts with the dotted key (``"structure.h: ..."``)."""


class CaseWarning(UserWarning):
    """A valid but physically implausible case input (see :func:`plausibility_warnings`);
    the message starts with the dotted key and says which range it leaves."""


_MISSING = object()
FIELDS = ("u", "v", "w")
FAMILIES = ("c", "s")
COEFF_KEYS = ("flow.a_v", "flow.b_v", "pressure.a_p", "pressure.b_p")


# ====================================================================== small validators
def _fail(key: str, reason: str):
    raise CaseError(f"{key}: {reason}")


def _positive(key, value):
    if not (_is_number(value) and value > 0.0):
        _fail(key, f"must be > 0, got {value!r}")
    if not math.isfinite(value):
        _fail(key, f"must be finite, got {value!r}")


def _nonneg(key, value):
    if not (_is_number(value) and value >= 0.0):
        _fail(key, f"must be >= 0, got {value!r}")
    if not math.isfinite(value):
        _fail(key, f"must be finite, got {value!r}")


def _freeze_floats(obj, *names):
    """Store the sequences ``names`` of a frozen dataclass as tuples of float."""
    for name in names:
        object.__setattr__(obj, name, tuple(float(v) for v in getattr(obj, name)))


def _one_of(key, value, choices):
    if value not in choices:
        _fail(key, f"must be one of {list(choices)}, got {value!r}")


def _is_number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


class _Table:
    """A TOML table being read: typed getters; unknown keys rejected listing the valid ones."""

    def __init__(self, data, path: str, valid):
        if not isinstance(data, Mapping):
            _fail(path, f"must be a table, got {type(data).__name__}")
        self.data, self.path = data, path
        unknown = [k for k in data if k not in valid]
        if unknown:
            where = path or "top level"
            raise CaseError(f"{_join(path, unknown[0])}: unknown key in {where}; "
                            f"valid: {sorted(valid)}")

    def key(self, k):
        return _join(self.path, k)

    def has(self, k):
        return k in self.data

    def raw(self, k, default=_MISSING):
        if k in self.data:
            return self.data[k]
        if default is _MISSING:
            _fail(self.key(k), "missing (required)")
        return default

    def number(self, k, default=_MISSING):
        if k not in self.data:
            return self.raw(k, default)
        v = self.data[k]
        if not _is_number(v):
            _fail(self.key(k), f"must be a number, got {v!r}")
        v = float(v)
        if not math.isfinite(v):
            _fail(self.key(k), f"must be finite, got {v!r}")
        return v

    def string(self, k, choices, default=_MISSING):
        v = self.raw(k, default)
        _one_of(self.key(k), v, choices)
        return v

    def boolean(self, k, default=_MISSING):
        v = self.raw(k, default)
        if not isinstance(v, bool):
            _fail(self.key(k), f"must be true or false, got {v!r}")
        return v

    def numbers(self, k):
        v = self.raw(k, [])
        if not isinstance(v, (list, tuple)) or not all(_is_number(x) for x in v):
            _fail(self.key(k), f"must be a list of numbers, got {v!r}")
        if not all(math.isfinite(x) for x in v):
            _fail(self.key(k), f"must be finite, got {v!r}")
        return tuple(float(x) for x in v)


def _join(path, k):
    return f"{path}.{k}" if path else str(k)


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
        _one_of("coordinate.field", self.field, FIELDS)
        if self.family is not None:
            _one_of("coordinate.family", self.family, FAMILIES)

    @property
    def label(self) -> str:
        return label(self)


_LABEL_RE = re.compile(r"^\s*([uvw])\s*(\d+)\s*,\s*(\d+)\s*(?:,\s*([cs])\s*)?$")


def label(coord: Coordinate) -> str:
    """Label of a coordinate: ``"w1,2,c"``, ``"u3,0"``, plates ``"w1,1"`` (docs/physics.md §0).

    >>> label(Coordinate("w", 1, 2, "c")), label(Coordinate("u", 3, 0))
    ('w1,2,c', 'u3,0')
    """
    base = f"{coord.field}{coord.m},{coord.n}"
    return f"{base},{coord.family}" if coord.family else base


def parse_label(s: str) -> Coordinate:
    """Inverse of :func:`label`; CaseError for a malformed label.

    >>> parse_label("v2,4,s")
    Coordinate(field='v', m=2, n=4, family='s')
    """
    match = _LABEL_RE.match(str(s))
    if not match:
        _fail("label", f"malformed coordinate label {s!r} (expected e.g. 'w1,2,c', 'u3,0', 'w1,1')")
    f, m, n, fam = match.groups()
    return Coordinate(f, int(m), int(n), fam)


# ====================================================================== structure
@dataclass(frozen=True)
class PlateStructure:
    """Von Kármán plate bay [0, a] × [0, b], periodically simply supported (docs/physics.md §1.8).

    a : bay length along the flow, m; b : bay width, m; h : thickness, m.
    """

    a: float
    b: float
    h: float
    kind: str = "plate"

    def __post_init__(self):
        for k in ("a", "b", "h"):
            _positive(f"structure.{k}", getattr(self, k))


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
            _positive(f"structure.{k}", getattr(self, k))
        _one_of("structure.ends", self.ends, ("springs", "immovable"))
        _nonneg("structure.k_axial", self.k_axial)
        _nonneg("structure.k_rot", self.k_rot)
        _one_of("structure.axial_end", self.axial_end, ("free", "penalty", "sine"))
        if self.ends == "springs" and self.axial_end != "free":
            _fail("structure.axial_end", "only with ends = 'immovable'")
        if self.axial_end == "penalty":
            _positive("structure.k_penalty", self.k_penalty)
        _one_of("structure.preload_form", self.preload_form, ("prestress", "full", "w-only"))


_PLATE_KEYS = ("kind", "a", "b", "h")
_SHELL_KEYS = ("kind", "L", "R", "h", "ends", "k_axial", "k_rot", "axial_correction",
               "axial_end", "k_penalty", "preload_Nx", "preload_form", "thickness_coupling")


def _parse_structure(data):
    kind = _Table(data, "structure", _PLATE_KEYS + _SHELL_KEYS).string("kind", ("plate", "shell"))
    if kind == "plate":
        t = _Table(data, "structure", _PLATE_KEYS)
        return PlateStructure(a=t.number("a"), b=t.number("b"), h=t.number("h"))
    t = _Table(data, "structure", _SHELL_KEYS)
    ends = t.string("ends", ("springs", "immovable"))
    springs = ends == "springs"
    for k in ("k_axial", "k_rot"):
        if springs and not t.has(k):
            _fail(t.key(k), "missing (required with ends = 'springs')")
        if not springs and t.has(k):
            _fail(t.key(k), "only with ends = 'springs'")
    axial_end = t.string("axial_end", ("free", "penalty", "sine"), "free")
    if t.has("k_penalty") and axial_end != "penalty":
        _fail(t.key("k_penalty"), "only with axial_end = 'penalty'")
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
        _positive("material.E", self.E)
        if not -1.0 < self.nu < 0.5:
            _fail("material.nu", f"must be in (-1, 0.5), got {self.nu!r}")
        _positive("material.rho", self.rho)

    @property
    def Q(self) -> tuple[float, float, float, float]:
        return _material.isotropic_Q(self.E, self.nu)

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
        _positive("material.E_x", self.E_x)
        _positive("material.E_theta", self.E_theta)
        _positive("material.G", self.G)
        _positive("material.rho", self.rho)
        _one_of("material.law", self.law, _material.LAWS)
        try:
            _material.check_positive_definite(self.Q)
        except ValueError as err:
            _fail("material", f"{err} (law {self.law!r}, nu_theta_x = {self.nu_theta_x}, "
                              f"nu_x_theta = {self.nu_x_theta:.4g})")

    @property
    def nu_x_theta(self) -> float:
        return _material.nu_x_theta(self.E_x, self.E_theta, self.nu_theta_x)

    @property
    def Q(self) -> tuple[float, float, float, float]:
        return _material.orthotropic_Q(self.E_x, self.E_theta, self.nu_theta_x, self.G, self.law)

    @property
    def hoop_modulus(self) -> float:
        """Circumferential Young's modulus E_θ, Pa, for the Moens–Korteweg speed."""
        return self.E_theta


def _parse_material(data):
    iso = ("kind", "E", "nu", "rho")
    ortho = ("kind", "E_x", "E_theta", "nu_theta_x", "G", "law", "rho")
    kind = _Table(data, "material", tuple(set(iso + ortho))).string(
        "kind", ("isotropic", "orthotropic"))
    if kind == "isotropic":
        t = _Table(data, "material", iso)
        return IsotropicMaterial(E=t.number("E"), nu=t.number("nu"), rho=t.number("rho"))
    t = _Table(data, "material", ortho)
    E_x, E_theta, nu = t.number("E_x"), t.number("E_theta"), t.number("nu_theta_x")
    G_in = t.raw("G")
    if G_in == "huber":
        _positive("material.E_x", E_x)
        _positive("material.E_theta", E_theta)
        try:
            G = _material.huber_G(E_x, E_theta, nu)
        except ValueError as err:
            _fail("material.G", str(err))
    elif _is_number(G_in):
        G = float(G_in)
    else:
        _fail("material.G", f"must be a number (Pa) or 'huber', got {G_in!r}")
    return OrthotropicMaterial(E_x=E_x, E_theta=E_theta, nu_theta_x=nu, G=G,
                               rho=t.number("rho"),
                               law=t.string("law", _material.LAWS, "reciprocal"), G_input=G_in)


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
            _fail("basis.w", "missing or empty (the basis needs w coordinates)")
        seen = set()
        for c in coords:
            if c in seen:
                _fail(f"basis.{c.field}", f"duplicated coordinate {label(c)!r}")
            seen.add(c)

    def _check_group(self, g: BasisGroup):
        key = f"basis.{g.field}"
        if not g.m or not g.n:
            _fail(key, f"empty m or n list in group {{m = {list(g.m)}, n = {list(g.n)}}}")
        for m in g.m:
            if m <= 0:
                _fail(f"{key}.m", f"must be >= 1, got {m}")
        plate = self.kind == "plate"
        for n in g.n:
            if n < 0 or (plate and n == 0):
                _fail(f"{key}.n", f"must be >= {1 if plate else 0} for a {self.kind}, got {n}")
        if plate and g.family is not None:
            _fail(f"{key}.family", "plates take no family")
        if not plate:
            if g.family is not None and 0 in g.n:
                _fail(f"{key}.family", "axisymmetric groups (n = 0) take no family")
            if g.family is None and any(n > 0 for n in g.n):
                _fail(f"{key}.family", "missing for n >= 1 (must be 'c' or 's')")

    @property
    def labels(self) -> tuple[str, ...]:
        return tuple(label(c) for c in self.coordinates)

    @property
    def size(self) -> int:
        return len(self.coordinates)

    def coordinates_of(self, field_name: str) -> tuple[Coordinate, ...]:
        """The coordinates of one field (``"u"``, ``"v"`` or ``"w"``), in state order."""
        _one_of("field", field_name, FIELDS)
        return tuple(c for c in self.coordinates if c.field == field_name)

    def index(self, lab: str | Coordinate) -> int:
        """Position of a coordinate (label or Coordinate) in ``coordinates``."""
        c = lab if isinstance(lab, Coordinate) else parse_label(lab)
        try:
            return self.coordinates.index(c)
        except ValueError:
            _fail("label", f"{label(c)!r} is not a coordinate of the basis; "
                           f"valid: {list(self.labels)}")


def _int_list(key, v):
    if not isinstance(v, list) or not all(isinstance(x, int) and not isinstance(x, bool)
                                          for x in v):
        _fail(key, f"must be a list of integers, got {v!r}")
    return tuple(v)


def _parse_basis(data, kind):
    t = _Table(data, "basis", FIELDS)
    groups = []
    for f in t.data:
        raw = t.data[f]
        if not isinstance(raw, list) or not raw:
            _fail(f"basis.{f}", f"must be a non-empty list of groups, got {raw!r}")
        for g in raw:
            valid = ("m", "n") if kind == "plate" else ("m", "n", "family")
            gt = _Table(g, f"basis.{f}", valid)
            fam = gt.raw("family", None)
            if fam is not None:
                _one_of(f"basis.{f}.family", fam, FAMILIES)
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


def _parse_imperfection(data, kind):
    t = _Table(data, "imperfection", ("w0", "bare_w0_terms"))
    terms = t.raw("w0", [])
    if not isinstance(terms, list):
        _fail("imperfection.w0", f"must be a list of tables, got {terms!r}")
    out = []
    for term in terms:
        valid = ("m", "n", "amplitude") if kind == "plate" else ("m", "n", "amplitude", "family")
        tt = _Table(term, "imperfection.w0", valid)
        m, n = tt.raw("m"), tt.raw("n")
        for k, v in (("m", m), ("n", n)):
            if not isinstance(v, int) or isinstance(v, bool):
                _fail(f"imperfection.w0.{k}", f"must be an integer, got {v!r}")
        fam = tt.raw("family", None)
        if m <= 0:
            _fail("imperfection.w0.m", f"must be >= 1, got {m}")
        if n < 0 or (kind == "plate" and n == 0):
            _fail("imperfection.w0.n", f"must be >= {1 if kind == 'plate' else 0}, got {n}")
        if kind == "shell":
            if n == 0 and fam is not None:
                _fail("imperfection.w0.family", "axisymmetric terms (n = 0) take no family")
            if n > 0:
                if fam is None:
                    _fail("imperfection.w0.family", "missing for n >= 1 (must be 'c' or 's')")
                _one_of("imperfection.w0.family", fam, FAMILIES)
        out.append(ImperfectionTerm(m, n, tt.number("amplitude"), fam))
    return Imperfection(tuple(out), t.boolean("bare_w0_terms", True))


# ====================================================================== fluid, flow, pressure
@dataclass(frozen=True)
class Fluid:
    """Fluid: kind "none" | "channel" (plates) | "internal" (shells), docs/physics.md §4.

    rho : density, kg/m³; H : channel height, m; potential : "galerkin" | "exact" (channel);
    viscosity : kinematic viscosity, m²/s (or None); gyroscopic_form : "two-sum" |
    "projected" (channel).
    """

    kind: str = "none"
    rho: float | None = None
    H: float | None = None
    potential: str = "galerkin"
    viscosity: float | None = None
    gyroscopic_form: str = "two-sum"

    def __post_init__(self):
        _one_of("fluid.kind", self.kind, ("none", "channel", "internal"))
        if self.kind != "none":
            if self.rho is None:
                _fail("fluid.rho", f"missing (required with kind = {self.kind!r})")
            _positive("fluid.rho", self.rho)
        if self.kind == "channel":
            if self.H is None:
                _fail("fluid.H", "missing (required with kind = 'channel')")
            _positive("fluid.H", self.H)
        if self.viscosity is not None:
            _positive("fluid.viscosity", self.viscosity)
        _one_of("fluid.potential", self.potential, ("galerkin", "exact"))
        _one_of("fluid.gyroscopic_form", self.gyroscopic_form, ("two-sum", "projected"))


def _parse_fluid(data, structure_kind):
    keys = {"none": ("kind",),
            "channel": ("kind", "rho", "H", "potential", "viscosity", "gyroscopic_form"),
            "internal": ("kind", "rho", "viscosity")}
    kind = _Table(data, "fluid", tuple(set(sum(keys.values(), ())))).string(
        "kind", tuple(keys), "none")
    _check_fluid_fits(kind, structure_kind)
    t = _Table(data, "fluid", keys[kind])
    return Fluid(kind=kind, rho=t.number("rho", None), H=t.number("H", None),
                 potential=t.string("potential", ("galerkin", "exact"), "galerkin"),
                 viscosity=t.number("viscosity", None),
                 gyroscopic_form=t.string("gyroscopic_form", ("two-sum", "projected"),
                                          "two-sum"))


def _check_fluid_fits(fluid_kind, structure_kind):
    if structure_kind == "shell" and fluid_kind == "channel":
        _fail("fluid.kind", "'channel' is for plates; shells take 'internal' or 'none'")
    if structure_kind == "plate" and fluid_kind == "internal":
        _fail("fluid.kind", "'internal' is for shells; plates take 'channel' or 'none'")


@dataclass(frozen=True)
class Flow:
    """Mean flow and its pulsation (docs/physics.md §5.1, §7.1, §10).

    U : mean speed Ū, m/s; waveform : "steady" | "harmonic" (U = Ū(1 + ratio sin Ωt)) |
    "fourier"; ratio : χ (harmonic); Omega : pulsation circular frequency, rad/s (from
    ``Omega`` or ``Omega_bpm``; 0 when neither is given); a_v, b_v : cosine/sine coefficients
    of U(t) − Ū, m/s, **after** the optional rescalings; wave_speed : c0 in m/s,
    "moens-korteweg" or "infinite"; U_peak : rescale a_v, b_v to this peak, m/s; scale :
    factor on Ū, a_v, b_v (applied after U_peak); Omega_bpm : the file's value, if given.
    """

    U: float = 0.0
    waveform: str = "steady"
    ratio: float = 0.0
    Omega: float = 0.0
    a_v: tuple[float, ...] = ()
    b_v: tuple[float, ...] = ()
    wave_speed: float | str = "infinite"
    U_peak: float | None = None
    scale: float | None = None
    Omega_bpm: float | None = None
    velocity_scale: float | None = None

    def __post_init__(self):
        _freeze_floats(self, "a_v", "b_v")
        if self.velocity_scale is not None:
            _nonneg("flow.velocity_scale", self.velocity_scale)
        _one_of("flow.waveform", self.waveform, ("steady", "harmonic", "fourier"))
        _nonneg("flow.Omega", self.Omega)
        if len(self.a_v) != len(self.b_v):
            _fail("flow.b_v", f"has {len(self.b_v)} entries, flow.a_v has {len(self.a_v)}")
        if self.waveform == "fourier" and not self.a_v:
            _fail("flow.a_v", "missing (required with waveform = 'fourier')")
        if self.waveform != "fourier" and self.a_v:
            _fail("flow.a_v", "only with waveform = 'fourier'")
        if isinstance(self.wave_speed, str):
            _one_of("flow.wave_speed", self.wave_speed, ("moens-korteweg", "infinite"))
        else:
            _positive("flow.wave_speed", self.wave_speed)

    @property
    def pulsates(self) -> bool:
        """True for the harmonic and Fourier waveforms."""
        return self.waveform != "steady"

    def coefficients(self) -> tuple[float, tuple[float, ...], tuple[float, ...]]:
        """(Ū, a, b) of U(t) as a Fourier series (harmonic: b_1 = Ū χ; steady: empty)."""
        if self.waveform == "harmonic":
            return self.U, (0.0,), (self.U * self.ratio,)
        return self.U, self.a_v, self.b_v

    @property
    def peak(self) -> float:
        """Maximum of U(t) over a period, m/s."""
        mean, a, b = self.coefficients()
        return mean + _waveforms.series_max(a, b, self.Omega)


def _parse_flow(data):
    keys = ("U", "waveform", "ratio", "Omega", "Omega_bpm", "a_v", "b_v", "wave_speed",
            "U_peak", "scale", "velocity_scale")
    t = _Table(data, "flow", keys)
    waveform = t.string("waveform", ("steady", "harmonic", "fourier"), "steady")
    if t.has("Omega") and t.has("Omega_bpm"):
        _fail("flow.Omega", "give either Omega (rad/s) or Omega_bpm, not both")
    bpm = t.number("Omega_bpm", None)
    Omega = bpm * 2.0 * math.pi / 60.0 if bpm is not None else t.number("Omega", 0.0)
    if waveform == "harmonic" and not t.has("ratio"):
        _fail("flow.ratio", "missing (required with waveform = 'harmonic')")
    if waveform != "harmonic" and t.has("ratio"):
        _fail("flow.ratio", "only with waveform = 'harmonic'")
    for k in ("a_v", "b_v", "U_peak", "scale"):
        if waveform != "fourier" and t.has(k):
            _fail(t.key(k), "only with waveform = 'fourier'")
    if waveform == "fourier" and t.has("a_v") != t.has("b_v"):
        _fail("flow.b_v" if t.has("a_v") else "flow.a_v", "missing (a_v and b_v go together)")
    U, a, b = t.number("U", 0.0), t.numbers("a_v"), t.numbers("b_v")
    if len(a) != len(b):
        _fail("flow.b_v", f"has {len(b)} entries, flow.a_v has {len(a)}")
    U_peak, scale = t.number("U_peak", None), t.number("scale", None)
    if U_peak is not None:
        if U_peak <= U:
            _fail("flow.U_peak", f"must exceed flow.U = {U}, got {U_peak}")
        U, a, b = _waveforms.rescale_to_peak(U, a, b, U_peak)
    if scale is not None:
        _positive("flow.scale", scale)
        U, a, b = _waveforms.scale_waveform(U, a, b, scale)
    ws = t.raw("wave_speed", "infinite")
    if not isinstance(ws, str):
        ws = t.number("wave_speed")
    return Flow(U=U, waveform=waveform, ratio=t.number("ratio", 0.0), Omega=Omega, a_v=a, b_v=b,
                wave_speed=ws, U_peak=U_peak, scale=scale, Omega_bpm=bpm,
                velocity_scale=t.number("velocity_scale", None))


@dataclass(frozen=True)
class Pressure:
    """Transmural pressure (physics.md §5): p_mean, a_p, b_p in Pa; plates: gradient_load (W_II of
    §5.1) and gradient_reference "inlet" | "mid"; follower work switch (§5.3)."""

    p_mean: float = 0.0
    a_p: tuple[float, ...] = ()
    b_p: tuple[float, ...] = ()
    gradient_load: bool = False
    gradient_reference: str = "inlet"
    follower: bool = False

    def __post_init__(self):
        _freeze_floats(self, "a_p", "b_p")
        if len(self.a_p) != len(self.b_p):
            _fail("pressure.b_p", f"has {len(self.b_p)} entries, pressure.a_p has {len(self.a_p)}")
        _one_of("pressure.gradient_reference", self.gradient_reference, ("inlet", "mid"))


def _parse_pressure(data, kind, flow: Flow):
    keys = ("p_mean", "a_p", "b_p", "follower")
    if kind == "plate":
        keys += ("gradient_load", "gradient_reference")
    t = _Table(data, "pressure", keys)
    return Pressure(p_mean=t.number("p_mean", 0.0), a_p=t.numbers("a_p"), b_p=t.numbers("b_p"),
                    gradient_load=t.boolean("gradient_load", kind == "plate" and flow.pulsates),
                    gradient_reference=t.string("gradient_reference", ("inlet", "mid"), "inlet"),
                    follower=t.boolean("follower", False))


# ====================================================================== viscous, damping, ...
@dataclass(frozen=True)
class Viscous:
    """Hybrid viscous model of docs/physics.md §6 (shells).

    friction_factor : Darcy f, resolved to a number (runtime parameter); rule : the file's rule
    name when f came from one (None for a number); roughness : δ, m; pressure_drop_form :
    "pointwise" | "integral"; pressure_drop, wall_traction, traction_acceleration : switches.
    """

    friction_factor: float
    rule: str | None = None
    roughness: float = 0.0
    pressure_drop_form: str = "pointwise"
    pressure_drop: bool = True
    wall_traction: bool = True
    traction_acceleration: bool = True

    def __post_init__(self):
        _nonneg("viscous.friction_factor", self.friction_factor)
        if self.rule is not None:
            _one_of("viscous.friction_factor", self.rule, _friction.RULES)
        _nonneg("viscous.roughness", self.roughness)
        _one_of("viscous.pressure_drop_form", self.pressure_drop_form, ("pointwise", "integral"))


def _parse_viscous(data, structure, fluid: Fluid, flow: Flow):
    keys = ("friction_factor", "roughness", "pressure_drop_form", "pressure_drop",
            "wall_traction", "traction_acceleration")
    t = _Table(data, "viscous", keys)
    if structure.kind != "shell" or fluid.kind != "internal":
        _fail("viscous", "only for shells with fluid.kind = 'internal'")
    roughness = t.number("roughness", 0.0)
    _nonneg("viscous.roughness", roughness)
    f_in, rule = t.raw("friction_factor"), None
    if isinstance(f_in, str):
        _one_of("viscous.friction_factor", f_in, _friction.RULES)
        rule = f_in
        if fluid.viscosity is None:
            _fail("fluid.viscosity", f"missing (required by friction_factor = {rule!r})")
        try:
            f = _friction.friction_factor(rule, flow.U, flow.peak, structure.R, fluid.viscosity,
                                          roughness)
        except ValueError as err:
            _fail("viscous.friction_factor", str(err))
    else:
        f = t.number("friction_factor")
    return Viscous(friction_factor=f, rule=rule, roughness=roughness,
                   pressure_drop_form=t.string("pressure_drop_form", ("pointwise", "integral"),
                                               "pointwise"),
                   pressure_drop=t.boolean("pressure_drop", True),
                   wall_traction=t.boolean("wall_traction", True),
                   traction_acceleration=t.boolean("traction_acceleration", True))


@dataclass(frozen=True)
class Damping:
    """Modal damping (docs/physics.md §9).

    zeta : ratio for every coordinate (the default when ``per_label`` is given; None with
    "qlv"); per_label : ((label, ζ), ...) overrides; qlv : ζ_j = ½ tan δ(ω_j) from ``[qlv]``;
    omega_ref : "diagonal" | "eigen".
    """

    zeta: float | None = 0.0
    per_label: tuple[tuple[str, float], ...] = ()
    qlv: bool = False
    omega_ref: str = "diagonal"

    def __post_init__(self):
        _one_of("damping.omega_ref", self.omega_ref, ("diagonal", "eigen"))
        if not self.qlv:
            _nonneg("damping.zeta", self.zeta)
        for lab, z in self.per_label:
            _nonneg(f"damping.zeta.{lab}", z)

    def parameter_name(self, lab: str) -> str | None:
        """Runtime-parameter name of ζ for coordinate ``lab`` (None with "qlv")."""
        if self.qlv:
            return None
        return f"damping.zeta[{lab}]" if lab in dict(self.per_label) else "damping.zeta"

    def zeta_of(self, lab: str) -> float | None:
        """ζ of coordinate ``lab`` (None with "qlv")."""
        return dict(self.per_label).get(lab, self.zeta)


def _parse_damping(data):
    t = _Table(data, "damping", ("zeta", "omega_ref"))
    z = t.raw("zeta", 0.0)
    omega_ref = t.string("omega_ref", ("diagonal", "eigen"), "diagonal")
    if z == "qlv":
        return Damping(zeta=None, qlv=True, omega_ref=omega_ref)
    if isinstance(z, Mapping):
        if "default" not in z:
            _fail("damping.zeta.default", "missing (required in a per-label zeta table)")
        per = []
        for k, v in z.items():
            if not _is_number(v):
                _fail(f"damping.zeta.{k}", f"must be a number, got {v!r}")
            if k != "default":
                try:
                    lab = label(parse_label(k))
                except CaseError as err:
                    _fail(f"damping.zeta.{k}", str(err).split(": ", 1)[1])
                per.append((lab, float(v)))
        return Damping(zeta=float(z["default"]), per_label=tuple(per), omega_ref=omega_ref)
    if not _is_number(z):
        _fail("damping.zeta", f"must be a number, a per-label table or 'qlv', got {z!r}")
    return Damping(zeta=float(z), omega_ref=omega_ref)


@dataclass(frozen=True)
class PulseWave:
    """Pulse-wave options (docs/physics.md §7): io_terms, load_terms, flux_terms (enabled subset of
    ("F1", "F2", "F3")), outlet "2L" | "L"."""

    io_terms: bool = True
    load_terms: bool = True
    flux_terms: tuple[str, ...] = ()
    outlet: str = "2L"

    def __post_init__(self):
        for f in self.flux_terms:
            _one_of("pulse_wave.flux_terms", f, ("F1", "F2", "F3"))
        _one_of("pulse_wave.outlet", self.outlet, ("2L", "L"))


def _parse_pulse_wave(data, kind):
    t = _Table(data, "pulse_wave", ("io_terms", "load_terms", "flux_terms", "outlet"))
    if kind != "shell" and data:
        _fail("pulse_wave", "only for shells")
    flux = t.raw("flux_terms", False)
    if flux is True:
        flux = ("F1", "F2", "F3")
    elif flux is False:
        flux = ()
    elif isinstance(flux, list) and all(isinstance(f, str) for f in flux):
        if len(set(flux)) != len(flux):
            _fail("pulse_wave.flux_terms", f"duplicated entries in {flux}")
        flux = tuple(flux)
    else:
        _fail("pulse_wave.flux_terms", f"must be true, false or a list of 'F1', 'F2', 'F3', "
                                       f"got {flux!r}")
    return PulseWave(io_terms=t.boolean("io_terms", True), load_terms=t.boolean("load_terms", True),
                     flux_terms=flux, outlet=t.string("outlet", ("2L", "L"), "2L"))


@dataclass(frozen=True)
class Modes:
    """Options of the static state and frequencies (physics.md §8): flow "quiescent" | "mean"."""

    flow: str = "quiescent"

    def __post_init__(self):
        _one_of("modes.flow", self.flow, ("quiescent", "mean"))


# ====================================================================== the case
_TOP_KEYS = ("name", "description", "structure", "material", "basis", "imperfection", "fluid",
             "flow", "pressure", "viscous", "damping", "pulse_wave", "modes", "continuation",
             "qlv", "design")


@dataclass(frozen=True)
class Case:
    """One validated case (see the module docstring and the case README).

    Attributes mirror the file's sections; ``viscous`` and ``qlv`` are None when absent;
    ``continuation`` and ``qlv`` are free-form dicts (``qlv``: C, monomials c, per-direction
    tau1, tau2, a, t0, rate; read by the viscoelastic code); ``design`` is the free-form
    ``[design]`` table (symbolic design variables with bounds, validated by
    :func:`casfsi.optimize.variables.design_variables`), or None. ``source`` is the file path (or
    None); ``raw`` the parsed TOML mapping the case was built from (used by
    :meth:`with_overrides`). Cases compare equal when their physics inputs are equal
    (``continuation``, ``source`` and ``raw`` are ignored) and are hashable.
    """

    name: str
    description: str
    structure: PlateStructure | ShellStructure
    material: IsotropicMaterial | OrthotropicMaterial
    basis: Basis
    imperfection: Imperfection = Imperfection()
    fluid: Fluid = Fluid()
    flow: Flow = Flow()
    pressure: Pressure = Pressure()
    viscous: Viscous | None = None
    damping: Damping = Damping()
    pulse_wave: PulseWave = PulseWave()
    modes: Modes = Modes()
    continuation: dict = field(default_factory=dict, compare=False)
    qlv: dict | None = field(default=None, hash=False)
    design: dict | None = field(default=None, hash=False)
    source: str | None = field(default=None, compare=False)
    raw: dict = field(default_factory=dict, compare=False, repr=False)

    def __post_init__(self):
        if not isinstance(self.name, str) or not self.name.strip():
            _fail("name", f"must be a non-empty string, got {self.name!r}")
        kind = self.structure.kind
        if self.basis.kind != kind:
            _fail("basis", f"built for a {self.basis.kind}, structure is a {kind}")
        _check_fluid_fits(self.fluid.kind, kind)
        if self.fluid.kind == "none" and (self.flow.U != 0.0 or self.flow.pulsates):
            _fail("flow.U" if self.flow.U != 0.0 else "flow.waveform",
                  "a flow needs a fluid (fluid.kind = 'none')")
        ws = self.flow.wave_speed
        if ws != "infinite" and kind != "shell":
            _fail("flow.wave_speed", "pulse-wave propagation is for shells only; use 'infinite'")
        if ws == "moens-korteweg" and self.fluid.kind != "internal":
            _fail("flow.wave_speed", "'moens-korteweg' needs fluid.kind = 'internal'")
        if self.damping.qlv and self.qlv is None:
            _fail("damping.zeta", "'qlv' needs a [qlv] section")
        for lab, _ in self.damping.per_label:
            c = parse_label(lab)
            if c not in self.basis.coordinates:
                _fail(f"damping.zeta.{lab}", f"not a coordinate of the basis; "
                                             f"valid: {list(self.basis.labels)}")

    @classmethod
    def from_dict(cls, data: Mapping, source: str | None = None) -> "Case":
        """Validate a parsed case mapping (the TOML tables as dicts) into a Case."""
        return _case_from_dict(data, source)

    # ------------------------------------------------------------------ derived values
    @property
    def n_coordinates(self) -> int:
        return self.basis.size

    @property
    def n_states(self) -> int:
        """Size of the first-order state (q, q̇)."""
        return 2 * self.basis.size

    @property
    def wave_speed(self) -> float:
        """Pulse-wave speed c0, m/s (math.inf for "infinite"; Moens–Korteweg resolved)."""
        ws = self.flow.wave_speed
        if ws == "infinite":
            return math.inf
        if ws == "moens-korteweg":
            return _material.moens_korteweg(self.material.hoop_modulus, self.structure.h,
                                            self.fluid.rho, self.structure.R)
        return float(ws)

    # ------------------------------------------------------------------ parameters
    def runtime_parameters(self) -> dict[str, float]:
        """The runtime parameters with their values, in a fixed order (insertion order).

        Names are the dotted case keys: ``flow.U``, ``flow.Omega`` (rad/s, also when the file
        gave ``Omega_bpm``), ``flow.ratio`` (harmonic), ``flow.a_v[k]``, ``flow.b_v[k]``,
        ``flow.wave_speed`` (finite speeds only, Moens–Korteweg resolved, m/s),
        ``flow.velocity_scale`` (when the file gives it: a factor on the whole U(x, t), Ū and
        the harmonics, for continuation in the flow level),
        ``pressure.p_mean``, ``pressure.a_p[k]``, ``pressure.b_p[k]``, ``damping.zeta``
        (the default with a per-label table) and ``damping.zeta[<label>]``,
        ``viscous.friction_factor`` (resolved number) and, for shells,
        ``structure.preload_Nx``. Harmonic indices k are **1-based**, as in the formula
        y = ȳ + Σ_{k≥1} a_k cos kΩt + b_k sin kΩt. Flow coefficients are the values after the
        file's rescalings (U_peak, scale); those, the rule inputs (roughness, viscosity) and
        all switches are build-time inputs, not parameters.

        >>> list(load_case("plate-pulsatile").runtime_parameters())
        ['flow.U', 'flow.Omega', 'flow.ratio', 'pressure.p_mean', 'damping.zeta']
        """
        out: dict[str, float] = {"flow.U": self.flow.U, "flow.Omega": self.flow.Omega}
        if self.flow.waveform == "harmonic":
            out["flow.ratio"] = self.flow.ratio
        _indexed(out, "flow.a_v", self.flow.a_v)
        _indexed(out, "flow.b_v", self.flow.b_v)
        if self.flow.wave_speed != "infinite":
            out["flow.wave_speed"] = self.wave_speed
        if self.flow.velocity_scale is not None:
            out["flow.velocity_scale"] = self.flow.velocity_scale
        out["pressure.p_mean"] = self.pressure.p_mean
        _indexed(out, "pressure.a_p", self.pressure.a_p)
        _indexed(out, "pressure.b_p", self.pressure.b_p)
        if not self.damping.qlv:
            out["damping.zeta"] = self.damping.zeta
            for lab, z in self.damping.per_label:
                out[f"damping.zeta[{lab}]"] = z
        if self.viscous is not None:
            out["viscous.friction_factor"] = self.viscous.friction_factor
        if self.structure.kind == "shell":
            out["structure.preload_Nx"] = self.structure.preload_Nx
        return {k: float(v) for k, v in out.items()}

    def with_overrides(self, overrides: Mapping[str, Any] | None) -> "Case":
        """A new Case with dotted keys replaced (the CLI's ``--set``).

        Keys are runtime-parameter names (see :meth:`runtime_parameters`, e.g. ``flow.U``,
        ``flow.a_v[2]``, ``damping.zeta[w1,0]``) or any dotted key of the file
        (``structure.h``, ``material.law``, ``basis.w``, ``flow.a_v`` as a whole list...).
        Overriding a build-time key (geometry, material, basis, switches) is allowed but means
        the model must be rebuilt. Rules: ``flow.Omega`` replaces a file's ``Omega_bpm`` (and
        vice versa); ``damping.zeta`` on a per-label table sets its default; a number for
        ``viscous.friction_factor`` replaces a rule; overriding ``flow.U``, ``flow.a_v*`` or
        ``flow.b_v*`` of a rescaled waveform (U_peak, scale) first freezes the rescaled values,
        so the override acts on the values :meth:`runtime_parameters` reports. A value of None
        removes the key (its default applies).

        >>> c = load_case("shell-isotropic").with_overrides({"flow.a_v[1]": 0.1})
        >>> c.flow.a_v[0]
        0.1
        """
        if not overrides:
            return self
        raw = copy.deepcopy(self.raw)
        for key, value in overrides.items():
            _apply_override(raw, self, str(key), value)
        return _case_from_dict(raw, self.source)

    def summary(self) -> dict:
        """A JSON-ready description: name, kind, sizes, labels, runtime parameters."""
        return {"case": self.name, "description": self.description,
                "structure": self.structure.kind, "material": self.material.kind,
                "fluid": self.fluid.kind, "n_coordinates": self.n_coordinates,
                "n_states": self.n_states,
                "coordinates": list(self.basis.labels),
                "parameters": self.runtime_parameters()}


def _indexed(out, name, values):
    for k, v in enumerate(values, start=1):
        out[f"{name}[{k}]"] = v


_INDEX_RE = re.compile(r"^([A-Za-z_][\w.]*)\[([^\]]+)\]$")


def _apply_override(raw: dict, case: Case, key: str, value):
    """Set one dotted key (runtime name or file key) in the raw mapping ``raw``."""
    base = key.split("[", 1)[0]
    flow = raw.get("flow", {})
    if base in ("flow.U", "flow.a_v", "flow.b_v") and ("U_peak" in flow or "scale" in flow):
        flow.update(U=case.flow.U, a_v=list(case.flow.a_v), b_v=list(case.flow.b_v))
        flow.pop("U_peak", None)
        flow.pop("scale", None)
    match = _INDEX_RE.match(key)
    if match:
        name, idx = match.groups()
        section, sub = name.split(".", 1) if "." in name else ("", name)
        if name in COEFF_KEYS:
            lst = raw.get(section, {}).get(sub, [])
            try:
                k = int(idx)
            except ValueError:
                k = 0
            if not 1 <= k <= len(lst):
                _fail(key, f"harmonic index must be 1..{len(lst)} (1-based), got {idx!r}")
            lst[k - 1] = value
            return
        if name == "damping.zeta":
            damp = raw.setdefault("damping", {})
            z = damp.get("zeta", 0.0)
            if not isinstance(z, dict):
                z = {"default": z}
            z[label(parse_label(idx))] = value
            damp["zeta"] = z
            return
        _fail(key, "indexed overrides exist only for "
                   f"{list(COEFF_KEYS) + ['damping.zeta']}")
    parts = key.split(".")
    if not all(parts):
        _fail(key or "''", "malformed dotted key")
    node = raw
    for p in parts[:-1]:
        nxt = node.setdefault(p, {})
        if not isinstance(nxt, dict):
            _fail(key, f"{p!r} is not a table")
        node = nxt
    last = parts[-1]
    if key == "flow.Omega":
        node.pop("Omega_bpm", None)
    elif key == "flow.Omega_bpm":
        node.pop("Omega", None)
    elif key == "damping.zeta" and isinstance(node.get("zeta"), dict) and _is_number(value):
        node["zeta"]["default"] = value
        return
    if value is None:
        node.pop(last, None)
    else:
        node[last] = value


# ====================================================================== loading
def _case_from_dict(raw: Mapping, source: str | None = None) -> Case:
    _check_numbers(raw)
    t = _Table(raw, "", _TOP_KEYS)
    name = t.raw("name")
    description = t.raw("description", "")
    if not isinstance(description, str):
        _fail("description", f"must be a string, got {description!r}")
    structure = _parse_structure(t.raw("structure"))
    kind = structure.kind
    if not isinstance(raw.get("flow", {}), Mapping):
        _fail("flow", "must be a table")
    fluid = _parse_fluid(t.raw("fluid", {}), kind)
    flow = _parse_flow(t.raw("flow", {}))
    viscous = (_parse_viscous(t.raw("viscous"), structure, fluid, flow)
               if t.has("viscous") else None)
    for k in ("continuation", "qlv", "design"):
        if t.has(k) and not isinstance(raw[k], Mapping):
            _fail(k, "must be a table")
    case = Case(
        name=name, description=description, structure=structure,
        material=_parse_material(t.raw("material")),
        basis=_parse_basis(t.raw("basis"), kind),
        imperfection=_parse_imperfection(t.raw("imperfection", {}), kind),
        fluid=fluid, flow=flow, pressure=_parse_pressure(t.raw("pressure", {}), kind, flow),
        viscous=viscous, damping=_parse_damping(t.raw("damping", {})),
        pulse_wave=_parse_pulse_wave(t.raw("pulse_wave", {}), kind),
        modes=Modes(flow=_Table(t.raw("modes", {}), "modes", ("flow",)).string(
            "flow", ("quiescent", "mean"), "quiescent")),
        continuation=_parse_continuation(t.raw("continuation", {})),
        qlv=_parse_qlv(raw["qlv"], raw.get("damping", {})) if t.has("qlv") else None,
        design=copy.deepcopy(dict(raw["design"])) if t.has("design") else None,
        source=source, raw=copy.deepcopy(dict(raw)))
    for message in plausibility_warnings(case):
        warnings.warn(message, CaseWarning, stacklevel=3)
    return case


def _check_numbers(node, path: str = ""):
    """CaseError for an integer no float can hold (a 400-digit number), naming its key."""
    if isinstance(node, Mapping):
        for k, v in node.items():
            _check_numbers(v, _join(path, k))
    elif isinstance(node, (list, tuple)):
        for v in node:
            _check_numbers(v, path)
    elif isinstance(node, int) and not isinstance(node, bool):
        try:
            float(node)
        except OverflowError:
            _fail(path or "case", f"number out of range ({node.bit_length()}-bit integer; "
                                  f"the largest is about 1.8e308)")


# ====================================================================== plausibility
#: Physically plausible ranges (SI) outside which a valid case gets a :class:`CaseWarning`.
PLAUSIBLE = {
    "modulus": (1e4, 1.2e12, "Pa", "from soft tissue and gels to diamond"),
    "wall_density": (10.0, 2.3e4, "kg/m³", "from foams to osmium"),
    "fluid_density": (0.05, 2.3e4, "kg/m³", "from gases to liquid metals"),
    "viscosity": (1e-8, 1.0, "m²/s", "kinematic, from liquid metals to syrups"),
}
THIN_RATIO = 0.1       #: h / (smallest in-plane length or R) above which thin theory fails
IMPERFECTION_H = 10.0  #: |w0 amplitude| / h above which moderate-rotation theory fails
HOOP_STRAIN = 0.2      #: p̄ R / (E_θ h) above which the small-strain wall theory fails
ZETA_MAX = 1.0         #: modal damping ratio above which a mode is overdamped


def plausibility_warnings(case: Case) -> list[str]:
    """Messages for the inputs of ``case`` outside physically plausible ranges.

    Each starts with the dotted key, gives the value and the range it leaves: moduli and
    densities against :data:`PLAUSIBLE`; thin-wall theory (h ≤ 0.1 × the bay size, or × R
    and L); imperfection amplitudes ≤ 10 h (the theory is of moderate rotations about w0 of
    the order of h); the hoop strain p̄ R/(E_θ h) of a pressurised shell ≤ 0.2 (small
    strains); modal damping ratios ζ ≤ 1.

    >>> plausibility_warnings(load_case("dacron-modal"))
    []
    """
    out = []

    def check(key, value, what):
        lo, hi, unit, span = PLAUSIBLE[what]
        if value is not None and not lo <= abs(value) <= hi:
            out.append(f"{key} = {value:g} {unit} is outside the plausible range "
                       f"[{lo:g}, {hi:g}] {unit} ({span})")

    mat, st = case.material, case.structure
    moduli = (("E", mat.E),) if mat.kind == "isotropic" else (
        ("E_x", mat.E_x), ("E_theta", mat.E_theta), ("G", mat.G))
    for k, v in moduli:
        check(f"material.{k}", v, "modulus")
    check("material.rho", mat.rho, "wall_density")
    if case.fluid.kind != "none":
        check("fluid.rho", case.fluid.rho, "fluid_density")
        check("fluid.viscosity", case.fluid.viscosity, "viscosity")
    sizes = (("a", st.a), ("b", st.b)) if st.kind == "plate" else (("R", st.R), ("L", st.L))
    k, v = min(sizes, key=lambda kv: kv[1])
    if st.h > THIN_RATIO * v:
        out.append(f"structure.h = {st.h:g} m is {st.h / v:.3g} × structure.{k} = {v:g} m: "
                   f"thin-{st.kind} theory needs h <= {THIN_RATIO:g} {k}")
    for term in case.imperfection.w0:
        A = abs(term.amplitude)
        if A > IMPERFECTION_H * st.h:
            ref = (f"{A / st.R:.3g} × the radius" if st.kind == "shell"
                   else f"{A / min(st.a, st.b):.3g} × the bay size")
            out.append(f"imperfection.w0 (m = {term.m}, n = {term.n}): amplitude {A:g} m is "
                       f"{A / st.h:.3g} h and {ref}: the theory (moderate rotations about "
                       f"w0) needs amplitudes <= {IMPERFECTION_H:g} h")
    if st.kind == "shell" and case.pressure.p_mean:
        strain = abs(case.pressure.p_mean) * st.R / (mat.hoop_modulus * st.h)
        key = "material.E" if mat.kind == "isotropic" else "material.E_theta"
        if strain > HOOP_STRAIN:
            out.append(f"{key} = {mat.hoop_modulus:g} Pa: the mean pressure "
                       f"{case.pressure.p_mean:g} Pa stretches the hoop by p R/(E h) = "
                       f"{strain:.3g} > {HOOP_STRAIN:g}, beyond the small-strain wall theory")
    zetas = [] if case.damping.qlv else [("damping.zeta", case.damping.zeta)] + [
        (f"damping.zeta.{lab}", z) for lab, z in case.damping.per_label]
    for k, z in zetas:
        if z is not None and z > ZETA_MAX:
            out.append(f"{k} = {z:g} > {ZETA_MAX:g}: overdamped modes (wall damping ratios "
                       f"are typically below 0.3)")
    return out


#: Keys of ``[continuation]``: defaults of the ``casfsi static`` (ds, max_steps) and
#: ``casfsi frc`` (ntst, ncol, ds_max, max_steps) options of the same names.
CONTINUATION_KEYS = {"ntst": int, "ncol": int, "ds": float, "ds_max": float, "max_steps": int}


def _parse_continuation(data) -> dict:
    """Validate ``[continuation]``: only :data:`CONTINUATION_KEYS`, integers >= 1 or finite
    numbers > 0 (a key nobody reads is an error, not a silently ignored hint)."""
    t = _Table(data, "continuation", tuple(CONTINUATION_KEYS))
    out = {}
    for k, kind in CONTINUATION_KEYS.items():
        if not t.has(k):
            continue
        v = t.raw(k)
        if kind is int:
            if not isinstance(v, int) or isinstance(v, bool) or v < 1:
                _fail(t.key(k), f"must be an integer >= 1, got {v!r}")
            out[k] = int(v)
        else:
            out[k] = t.number(k)
            _positive(t.key(k), out[k])
    return out


def _parse_qlv(data, damping) -> dict:
    """Validate ``[qlv]`` (physics.md §11, Schema notes; keys C, c, [qlv.theta], [qlv.x] with tau1,
    tau2, a, t0, rate); both directions are required with ``damping.zeta = "qlv"``. The
    section stays a dict (read by :mod:`casfsi.viscoelastic.parameters`)."""
    from .viscoelastic.parameters import QLVParameters
    need = isinstance(damping, Mapping) and damping.get("zeta") == "qlv"
    try:
        QLVParameters.from_section(data, need_directions=need)
    except ValueError as err:
        key, _, msg = str(err).partition(": ")
        _fail(key, msg)
    return copy.deepcopy(dict(data))


def _packaged_dir():
    return resources.files("casfsi").joinpath("cases")


def list_cases() -> tuple[str, ...]:
    """Names of the packaged reference cases (``"plate-pulsatile"``, ...), sorted.

    >>> "plate-pulsatile" in list_cases()
    True
    """
    return tuple(sorted(p.name[:-5].replace("_", "-") for p in _packaged_dir().iterdir()
                        if p.name.endswith(".toml")))


def case_path(path_or_name: str | Path) -> Path:
    """Path of a case: an existing file, or a packaged case by name (``-`` or ``_``)."""
    p = Path(path_or_name)
    if p.is_file():
        return p
    if p.suffix == ".toml" or p.parent != Path("."):
        _fail("case", f"file not found: {str(path_or_name)!r}")
    stem = str(path_or_name).replace("-", "_")
    packaged = _packaged_dir().joinpath(f"{stem}.toml")
    if not packaged.is_file():
        _fail("case", f"unknown case {str(path_or_name)!r}: not a file nor a packaged case; "
                      f"packaged: {list(list_cases())}")
    return Path(str(packaged))


def load_case(path_or_name: str | Path | Case, overrides: Mapping[str, Any] | None = None) -> Case:
    """Load and validate a case file (path) or a packaged case (name), then apply overrides.

    Parameters
    ----------
    path_or_name : path of a TOML file, packaged name (``"plate-pulsatile"`` or
        ``"plate_pulsatile"``), or a Case (returned with the overrides applied)
    overrides : dotted key -> value, as in :meth:`Case.with_overrides`

    Raises
    ------
    CaseError
        with the dotted key and the reason, for any invalid input.

    >>> load_case("dacron-modal").basis.size
    22
    """
    if isinstance(path_or_name, Case):
        return path_or_name.with_overrides(overrides)
    path = case_path(path_or_name)
    try:
        data = Path(path).read_bytes()
    except OSError as err:
        _fail("case", f"{path}: cannot read: {err.strerror}")
    text = _decode(data, path)
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        _fail("case", f"{path}: invalid TOML: {err}")
    except (ValueError, RecursionError) as err:  # a >4300-digit integer, nesting too deep
        _fail("case", f"{path}: invalid TOML: {type(err).__name__}: {err}")
    return _case_from_dict(raw, str(path)).with_overrides(overrides)


_BOMS = ((codecs.BOM_UTF32_LE, "UTF-32"), (codecs.BOM_UTF32_BE, "UTF-32"),
         (codecs.BOM_UTF16_LE, "UTF-16"), (codecs.BOM_UTF16_BE, "UTF-16"))


def _decode(data: bytes, path) -> str:
    """The text of a case file: UTF-8 (a leading UTF-8 byte-order mark is dropped); any other
    encoding is a CaseError saying how to fix it."""
    for bom, name in _BOMS:
        if data.startswith(bom):
            _fail("case", f"{path}: the file is {name}-encoded; TOML files are UTF-8: save it "
                          f"as UTF-8")
    if data.startswith(codecs.BOM_UTF8):
        data = data[len(codecs.BOM_UTF8):]
    if b"\x00" in data:
        line = data[:data.index(b"\x00")].count(b"\n") + 1
        _fail("case", f"{path}: not UTF-8 text (NUL bytes from line {line}: UTF-16 or UTF-32 "
                      f"without byte-order mark?); TOML files are UTF-8: save it as UTF-8")
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as err:
        line = data[:err.start].count(b"\n") + 1
        _fail("case", f"{path}: not UTF-8 text (byte 0x{data[err.start]:02x} on line {line}); "
                      f"TOML files are UTF-8: save it as UTF-8")
