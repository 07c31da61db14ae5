"""Novozhilov circular cylindrical shell: strains, energy densities, end springs, pre-load, û.

docs/physics.md §1.1–1.7. Everything here is a *density*: a plain CasADi expression of a mapping
``fields`` {field-value name: ca.SX} plus constants, independent of how the densities are
integrated over the modal basis.

Note for engineer "model" (casfsi/model/energy.py, assembly.py) — what this module provides:

- field-value names (``FIELDS``): "u", "u_x", "u_th", "v", "v_x", "v_th", "w", "w_x", "w_th",
  "w_xx", "w_xth", "w_thth", "u_dot", "v_dot", "w_dot"; imperfection "w0", "w0_x", "w0_th";
  end terms also use "u_A" (the n != 0 part of u at that end, û included). A missing name is
  read as 0.
- energy terms: frozen dataclasses with ``role`` (:class:`casfsi.model.energy.Role`) and
  either ``expr(fields, p) -> ca.SX``, the integrand **per dx dθ** over [0, L] x [0, 2π] (the
  R of dA = R dx dθ included), or ``modal(basis, p)`` (end springs and penalty: θ-integrals
  at x = 0, L, computed exactly from ``basis.field_terms``, û included). ``fields`` lists the
  names read; ``parameters(case)`` declares the numbers read from ``p`` and from the case
  (:mod:`casfsi.physics.parameters`; absent names take the default stored in the term).
- ``shell_energy_terms(case)`` -> list of terms (strain, kinetic, springs / penalty, pre-load);
  :func:`casfsi.physics.shell_model.shell_model_parts` assembles basis, all terms and û.
- û (§1.7), two exact forms:
  (a) ``axial_correction_modes`` + ``axial_correction_amplitudes``: û as auxiliary u modes
      g_e(x) Θ_k(θ) (g_e = g0 or gL, Θ_k = cos kθ or sin kθ) whose amplitudes a(q) are the
      θ-Fourier coefficients of -½Λ_e(θ) (quadratic in q, plus linear with w0). The energies
      are then of degree ≤ 4 in (q, a) — the scalable form used by ``shell_model_parts``;
  (b) ``axial_correction_terms(basis)``: û as quadratic field terms (degree ≤ 8 in q; small
      bases only, the second method of the tests).
  û is not in T_S (§1.4).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar, Mapping

import casadi as ca
import numpy as np

from ..model.energy import Role
from .declare import DIMENSIONLESS, IMPERFECTION, Parameter, extension_terms, read

#: field-value names read by the shell densities (docs/physics.md §1.1–1.5)
FIELDS = ("u", "u_x", "u_th", "v", "v_x", "v_th", "w", "w_x", "w_th",
          "w_xx", "w_xth", "w_thth", "u_dot", "v_dot", "w_dot")
#: imperfection field values (stress-free radial imperfection w0, docs/physics.md §1.1)
IMPERFECTION_FIELDS = ("w0", "w0_x", "w0_th")
#: preload variants (docs/physics.md §1.6)
PRELOAD_FORMS = ("prestress", "full", "w-only")


def _f(fields: Mapping, name: str):
    """Field value ``name`` or 0 when absent."""
    return fields.get(name, 0.0)


# ---------------------------------------------------------------------------- strains
def membrane_strains(fields: Mapping, R: float, bare_w0_terms: bool = True):
    """Green-Lagrange middle-surface strains with stress-free imperfection (docs/physics.md §1.1).

    Parameters
    ----------
    fields : mapping of field-value names to ca.SX (or floats); missing names are 0
    R : float
        mean radius, m.
    bare_w0_terms : bool
        keep the bare-w0/R terms (in braces in §1.1; ``imperfection.bare_w0_terms``).

    Returns
    -------
    (e_x0, e_th0, g_xth0) : dimensionless strains ε_x0, ε_θ0, γ_xθ0.

    >>> membrane_strains({"u_x": 0.01}, 1.0)[0]
    0.01005
    """
    u_x, u_th = _f(fields, "u_x"), _f(fields, "u_th")
    v, v_x, v_th = _f(fields, "v"), _f(fields, "v_x"), _f(fields, "v_th")
    w, w_x, w_th = _f(fields, "w"), _f(fields, "w_x"), _f(fields, "w_th")
    w0, w0_x, w0_th = _f(fields, "w0"), _f(fields, "w0_x"), _f(fields, "w0_th")
    b = 1.0 if bare_w0_terms else 0.0
    a = v_th + w          # R (ε_θ0 linear part)
    c = w_th - v          # R (rotation about x)
    e_x0 = u_x + 0.5 * (u_x**2 + v_x**2 + w_x**2) + w_x * w0_x
    e_th0 = (a / R + 0.5 * ((u_th / R)**2 + (a / R)**2 + (c / R)**2)
             + c * w0_th / R**2 + b * a * w0 / R**2)
    g_xth0 = (u_th / R + v_x + u_x * u_th / R + v_x * a / R + w_x * c / R
              + w_x * w0_th / R + w0_x * c / R + b * v_x * w0 / R)
    return e_x0, e_th0, g_xth0


def curvatures(fields: Mapping, R: float):
    """Novozhilov/Love changes of curvature and twist, linear (docs/physics.md §1.2).

    Returns
    -------
    (k_x, k_th, k_xth) : 1/m.
    """
    v, v_x, v_th = _f(fields, "v"), _f(fields, "v_x"), _f(fields, "v_th")
    w_xx, w_xth, w_thth = _f(fields, "w_xx"), _f(fields, "w_xth"), _f(fields, "w_thth")
    del v
    k_x = -w_xx
    k_th = (v_th - w_thth) / R**2
    k_xth = -2.0 * w_xth / R + 2.0 * v_x / R
    return k_x, k_th, k_xth


def _quad_form(a, Q, b):
    """aᵀ Q b for 3-vectors and Q = (Q11, Q12, Q22, Q66) (plane stress, no 16/26 terms)."""
    Q11, Q12, Q22, Q66 = Q
    return (Q11 * a[0] * b[0] + Q12 * (a[0] * b[1] + a[1] * b[0]) + Q22 * a[1] * b[1]
            + Q66 * a[2] * b[2])


def strain_energy_density(fields: Mapping, R: float, h: float, Q, thickness_coupling=True,
                          bare_w0_terms=True):
    """Strain energy per unit middle-surface area, thickness-integrated (physics.md §1.3), J/m².

    ½[h ε0ᵀQε0 + (h³/(6R)) ε0ᵀQκ + (h³/12) κᵀQκ]

    Parameters
    ----------
    fields : mapping of field values (see ``FIELDS``)
    R : float — mean radius, m.
    h : float — thickness, m.
    Q : (Q11, Q12, Q22, Q66) — plane-stress stiffnesses, Pa.
    thickness_coupling : bool — keep the (1 + z/R) coupling term h³/(6R) ε0ᵀQκ.
    bare_w0_terms : bool — see :func:`membrane_strains`.
    """
    eps0 = membrane_strains(fields, R, bare_w0_terms)
    kap = curvatures(fields, R)
    out = h * _quad_form(eps0, Q, eps0) + h**3 / 12.0 * _quad_form(kap, Q, kap)
    if thickness_coupling:
        out = out + h**3 / (6.0 * R) * _quad_form(eps0, Q, kap)
    return 0.5 * out


def kinetic_density(fields: Mapping, rho: float, h: float):
    """Kinetic energy per unit area, rotary inertia neglected (docs/physics.md §1.4), J/m².

    ½ ρ_S h (u̇² + v̇² + ẇ²); the û correction is not included (§1.4).
    """
    return 0.5 * rho * h * (_f(fields, "u_dot")**2 + _f(fields, "v_dot")**2
                            + _f(fields, "w_dot")**2)


def preload_density(fields: Mapping, Nx, form: str = "prestress"):
    """Energy of the uniform axial pre-load N_x^s per unit area (docs/physics.md §1.6), J/m².

    form "prestress": N_x^s [ε_x0 - u,x] = N_x^s [½(u,x² + v,x² + w,x²) + w,x w0,x];
    "full": N_x^s ε_x0; "w-only": ½ N_x^s w,x². u (and u,x) include û.

    Parameters
    ----------
    Nx : float or ca.SX — pre-load per unit length, N/m.
    """
    u_x, v_x = _f(fields, "u_x"), _f(fields, "v_x")
    w_x, w0_x = _f(fields, "w_x"), _f(fields, "w0_x")
    if form == "w-only":
        return 0.5 * Nx * w_x**2
    nonlinear = 0.5 * (u_x**2 + v_x**2 + w_x**2) + w_x * w0_x
    if form == "prestress":
        return Nx * nonlinear
    if form == "full":
        return Nx * (u_x + nonlinear)
    raise ValueError(f"structure.preload_form: must be one of {PRELOAD_FORMS}, got {form!r}")


def end_spring_density(fields: Mapping, k_a: float, k_r: float):
    """End-spring energy per unit end-circle length at one end (docs/physics.md §1.5), J/m.

    ½ [k_a u_A² + k_r w,x²], u_A = n != 0 part of u (û included), w,x the slope (w0 excluded).

    Parameters
    ----------
    k_a : float — axial spring, N/m².
    k_r : float — rotational spring, N/rad.
    """
    return 0.5 * (k_a * _f(fields, "u_A")**2 + k_r * _f(fields, "w_x")**2)


def end_penalty_density(fields: Mapping, k_pen: float):
    """Axial end penalty ½ k_pen u² per unit end-circle length, all n (physics.md §1.5), J/m."""
    return 0.5 * k_pen * _f(fields, "u")**2


# ---------------------------------------------------------------------------- terms
@dataclass(frozen=True)
class ShellStrainEnergy:
    """U_S integrand per dx dθ: R · :func:`strain_energy_density` (docs/physics.md §1.3), J/rad/m.

    Attributes
    ----------
    R, h : float — radius and thickness, m.
    Q : (Q11, Q12, Q22, Q66), Pa.
    thickness_coupling, bare_w0_terms : bool.
    material : the case's material (or None): moduli declared as design variables
        (``"material.E_x"``... in ``p``) then enter Q symbolically (:func:`material_Q_of`).
    """
    R: float
    h: float
    Q: tuple
    thickness_coupling: bool = True
    bare_w0_terms: bool = True
    material: object = None
    role: ClassVar[Role] = Role.POTENTIAL
    domain: ClassVar[str] = "surface"
    fields: ClassVar[tuple] = FIELDS[:12] + IMPERFECTION_FIELDS

    @staticmethod
    def parameters(case) -> list:
        """The moduli (designable: :data:`MATERIAL_DESIGN_KEYS`, Pa or -), the thickness,
        length and radius (build-time, m); see :mod:`casfsi.physics.parameters`."""
        m, st = case.material, case.structure
        out = [Parameter(f"material.{k}", DIMENSIONLESS if k.startswith("nu") else "Pa",
                         "designable", getattr(m, k)) for k in MATERIAL_DESIGN_KEYS[m.kind]]
        return out + [
            Parameter("structure.h", "m", "build-time", st.h,
                      reason="the thickness enters the mass matrix (ρ_S h), which the builder "
                             "keeps numeric"),
            Parameter("structure.L", "m", "build-time", st.L,
                      reason="the length enters the modal basis (λ_m = mπ/L) and the mass "
                             "matrix"),
            Parameter("structure.R", "m", "build-time", st.R,
                      reason="the radius enters the fluid's Bessel ratios and the mass matrix")]

    def expr(self, fields, p=None):
        Q = self.Q if self.material is None else material_Q_of(self.material, p)
        return self.R * strain_energy_density(fields, self.R, self.h, Q,
                                              self.thickness_coupling, self.bare_w0_terms)


@dataclass(frozen=True)
class ShellKineticEnergy:
    """T_S integrand per dx dθ: R ½ ρ_S h (u̇² + v̇² + ẇ²) (docs/physics.md §1.4).

    Attributes
    ----------
    R, h : float, m.  rho : float — wall density, kg/m³.
    """
    R: float
    h: float
    rho: float
    role: ClassVar[Role] = Role.KINETIC
    domain: ClassVar[str] = "surface"
    fields: ClassVar[tuple] = ("u_dot", "v_dot", "w_dot")

    @staticmethod
    def parameters(case) -> list:
        """``material.rho`` (kg/m³): build-time (see :mod:`casfsi.physics.parameters`)."""
        return [Parameter("material.rho", "kg/m^3", "build-time", case.material.rho,
                          reason="the wall density enters the mass matrix, which the builder "
                                 "keeps numeric")]

    def expr(self, fields, p=None):
        return self.R * kinetic_density(fields, self.rho, self.h)


@dataclass(frozen=True)
class ShellPreload:
    """U_pre integrand per dx dθ: R · :func:`preload_density` (docs/physics.md §1.6).

    Attributes
    ----------
    R : float, m.  Nx : float — default N_x^s, N/m (runtime parameter
    "structure.preload_Nx").  form : "prestress" | "full" | "w-only".
    """
    R: float
    Nx: float
    form: str = "prestress"
    role: ClassVar[Role] = Role.POTENTIAL
    domain: ClassVar[str] = "surface"
    fields: ClassVar[tuple] = ("u_x", "v_x", "w_x", "w0_x")

    @staticmethod
    def parameters(case) -> list:
        """``structure.preload_Nx`` (N/m, runtime; see :mod:`casfsi.physics.parameters`)."""
        return [Parameter("structure.preload_Nx", "N/m", "runtime",
                          case.structure.preload_Nx)]

    def __post_init__(self):
        if self.form not in PRELOAD_FORMS:
            raise ValueError(f"structure.preload_form: must be one of {PRELOAD_FORMS}, "
                             f"got {self.form!r}")

    def expr(self, fields, p=None):
        Nx = read(p, "structure.preload_Nx", self.Nx)
        return self.R * preload_density(fields, Nx, self.form)


def _end_values(basis, name: str, x_end: float):
    """Field ``name`` at x = x_end as (coef * X(x_end), z-index, θ-profile) triples."""
    out = []
    for t in basis.field_terms(name):
        val = t.coef * float(t.x(x_end, basis.lx))
        if val != 0.0:
            out.append((val, t.index, t.y))
    return out


def _theta_integral(profiles, ly: float) -> float:
    from ..model.quadrature import integrate_product
    return integrate_product(tuple(sorted(profiles, key=lambda pr: pr.terms)), ly)


def end_square_table(basis, name: str, x_end: float, subtract_mean: bool = False) -> dict:
    """Exact ∫₀^{2π} f(x_end, θ)² dθ of field value ``name`` as {z-monomial: value}.

    With ``subtract_mean``, of (f - θ-mean of f)²: ∫f² dθ - (∫f dθ)²/(2π) (the u_A of §1.5).
    Linear, quadratic (û) and constant terms are all kept.
    """
    vals = _end_values(basis, name, x_end)
    table: dict = {}

    def add(idx, v):
        if v != 0.0:
            key = tuple(sorted(idx))
            table[key] = table.get(key, 0.0) + v

    means = [(c * _theta_integral((y,), basis.ly), idx) for c, idx, y in vals]
    for a, (ca_, ia, ya) in enumerate(vals):
        for b, (cb, ib, yb) in enumerate(vals):
            add(ia + ib, ca_ * cb * _theta_integral((ya, yb), basis.ly))
            if subtract_mean:
                add(ia + ib, -means[a][0] * means[b][0] / basis.ly)
    return {k: v for k, v in table.items() if v != 0.0}


@dataclass(frozen=True)
class ShellEndSprings:
    """U_spring at x = x_end: ½ R ∫₀^{2π} [k_a u_A² + k_r w,x²] dθ (docs/physics.md §1.5), J.

    ``modal(basis, p)`` integrates exactly over θ (u includes the û extras of the basis);
    ``expr(fields)`` is the pointwise integrand per dθ.

    Attributes
    ----------
    R : float, m.  k_a : float, N/m².  k_r : float, N/rad.  x_end : float (0 or L), m.
    """
    R: float
    k_a: float
    k_r: float
    x_end: float
    role: ClassVar[Role] = Role.POTENTIAL
    domain: ClassVar[str] = "end"
    fields: ClassVar[tuple] = ("u_A", "w_x")

    @staticmethod
    def parameters(case) -> list:
        """``structure.k_axial`` (N/m²), ``structure.k_rot`` (N/rad): designable, with
        ``ends = "springs"`` (see :mod:`casfsi.physics.parameters`)."""
        st = case.structure
        if st.ends != "springs":
            return []
        return [Parameter("structure.k_axial", "N/m^2", "designable", st.k_axial),
                Parameter("structure.k_rot", "N/rad", "designable", st.k_rot)]

    def expr(self, fields, p=None):
        return self.R * end_spring_density(fields, *self._stiffness(p))

    def _stiffness(self, p):
        """(k_a, k_r): design variables from ``p`` when declared, else the numbers."""
        return read(p, "structure.k_axial", self.k_a), read(p, "structure.k_rot", self.k_r)

    def modal(self, basis, p=None):
        k_a, k_r = self._stiffness(p)
        return [(0.5 * self.R * ca.SX(k_a),
                 end_square_table(basis, "u", self.x_end, subtract_mean=True)),
                (0.5 * self.R * ca.SX(k_r), end_square_table(basis, "w_x", self.x_end))]


@dataclass(frozen=True)
class ShellEndPenalty:
    """Axial end penalty ½ k_pen R ∫ u(x_end, θ)² dθ, all n (docs/physics.md §1.5, "penalty"), J.

    Attributes
    ----------
    R : float, m.  k_pen : float, N/m².  x_end : float (0 or L), m.
    """
    R: float
    k_pen: float
    x_end: float
    role: ClassVar[Role] = Role.POTENTIAL
    domain: ClassVar[str] = "end"
    fields: ClassVar[tuple] = ("u",)

    @staticmethod
    def parameters(case) -> list:
        """``structure.k_penalty`` (N/m²): designable, with ``axial_end = "penalty"`` (see
        :mod:`casfsi.physics.parameters`)."""
        st = case.structure
        if getattr(st, "axial_end", "free") != "penalty":
            return []
        return [Parameter("structure.k_penalty", "N/m^2", "designable", st.k_penalty)]

    def expr(self, fields, p=None):
        k_pen = read(p, "structure.k_penalty", self.k_pen)   # a design variable when declared
        return self.R * end_penalty_density(fields, k_pen)

    def modal(self, basis, p=None):
        tab = end_square_table(basis, "u", self.x_end)
        k_pen = read(p, "structure.k_penalty", self.k_pen)
        return [(0.5 * self.R * ca.SX(k_pen), tab)]


# ---------------------------------------------------------------------------- û (§1.7)
def g0(x, L: float):
    """g0(x) = x - x²/(2L) - L/3 (g0'(0) = 1, g0'(L) = 0, zero mean on [0, L]), m (physics §1.7)."""
    return x - x**2 / (2.0 * L) - L / 3.0


def gL(x, L: float):
    """gL(x) = x²/(2L) - L/6 (gL'(0) = 0, gL'(L) = 1, zero mean on [0, L]), m (physics.md §1.7)."""
    return x**2 / (2.0 * L) - L / 6.0


def g0_poly(L: float) -> tuple:
    """Polynomial coefficients (c0, c1, c2) of g0 in x (ascending powers)."""
    return (-L / 3.0, 1.0, -1.0 / (2.0 * L))


def gL_poly(L: float) -> tuple:
    """Polynomial coefficients (c0, c1, c2) of gL in x (ascending powers)."""
    return (-L / 6.0, 0.0, 1.0 / (2.0 * L))


def end_stretch(end_fields: Mapping):
    """Λ_e = w,x² + v,x² + 2 w,x w0,x at one end (docs/physics.md §1.7); dimensionless.

    ``end_fields`` holds "w_x", "v_x", "w0_x" evaluated at x = x_e (functions of θ).
    """
    w_x, v_x, w0_x = _f(end_fields, "w_x"), _f(end_fields, "v_x"), _f(end_fields, "w0_x")
    return w_x**2 + v_x**2 + 2.0 * w_x * w0_x


def end_stretch_th(end_fields: Mapping):
    """∂Λ_e/∂θ from "w_x", "v_x", "w0_x" and "w_xth", "v_xth", "w0_xth" at x = x_e."""
    w_x, v_x, w0_x = _f(end_fields, "w_x"), _f(end_fields, "v_x"), _f(end_fields, "w0_x")
    w_xth, v_xth = _f(end_fields, "w_xth"), _f(end_fields, "v_xth")
    w0_xth = _f(end_fields, "w0_xth")
    return 2.0 * (w_x * w_xth + v_x * v_xth + w_xth * w0_x + w_x * w0_xth)


def add_axial_correction(fields: Mapping, x, L: float, end0: Mapping, endL: Mapping) -> dict:
    """Fields with û added to u, u,x, u,θ (docs/physics.md §1.7), pointwise form.

    û = -½[g0(x) Λ0(θ) + gL(x) ΛL(θ)]; ``end0``/``endL`` hold the end field values needed by
    :func:`end_stretch` and :func:`end_stretch_th` at the same θ. "u_dot" is left unchanged.
    Used by tests and by quadrature-based integration; the modal form is
    :func:`axial_correction_modes`.
    """
    lam0, lamL = end_stretch(end0), end_stretch(endL)
    lam0_th, lamL_th = end_stretch_th(end0), end_stretch_th(endL)
    dg0 = 1.0 - x / L
    dgL = x / L
    out = dict(fields)
    out["u"] = _f(fields, "u") - 0.5 * (g0(x, L) * lam0 + gL(x, L) * lamL)
    out["u_x"] = _f(fields, "u_x") - 0.5 * (dg0 * lam0 + dgL * lamL)
    out["u_th"] = _f(fields, "u_th") - 0.5 * (g0(x, L) * lam0_th + gL(x, L) * lamL_th)
    return out


def axial_correction_terms(basis) -> tuple:
    """û of docs/physics.md §1.7 as quadratic (and, with w0, linear) field terms of ``u``.

    û = -½[g0(x) Λ0(θ) + gL(x) ΛL(θ)], Λe = [w,x² + v,x² + 2 w,x w0,x](x_e, θ): each product of
    two end values gives one :class:`casfsi.model.basis.FieldTerm` with index (k, l), x-profile
    g_e and θ-profile Θ_k Θ_l. Add them with ``basis.with_field_terms("u", terms)``; all
    u-derived field values then include û exactly (degree up to 8 in q in ε_x0², so this
    form is for small bases; see :func:`axial_correction_modes` for the scalable one).

    Parameters
    ----------
    basis : casfsi.model.basis.ModalBasis of kind "shell" (length L = ``basis.lx``).
    """
    from ..model.basis import FieldTerm
    from ..model.quadrature import Profile
    L = basis.lx
    out = []
    for x_e, coefs in ((0.0, g0_poly(L)), (L, gL_poly(L))):
        gprof = Profile.polynomial(coefs)
        for name in ("w_x", "v_x"):
            vals = [t for t in _end_values(basis, name, x_e) if len(t[1]) == 1]
            for a, (c1, i1, y1) in enumerate(vals):
                for b in range(a, len(vals)):
                    c2, i2, y2 = vals[b]
                    mult = 1.0 if a == b else 2.0
                    out.append(FieldTerm(-0.5 * mult * c1 * c2, tuple(sorted(i1 + i2)), gprof,
                                         y1 * y2))
        w0x = [t for t in _end_values(basis, "w0_x", x_e) if len(t[1]) == 0]
        for c1, i1, y1 in (t for t in _end_values(basis, "w_x", x_e) if len(t[1]) == 1):
            for c0, _, y0 in w0x:
                out.append(FieldTerm(-c1 * c0, i1, gprof, y1 * y0))
    return tuple(t for t in out if t.coef != 0.0 and not t.y.is_zero)


@dataclass(frozen=True)
class CorrectionMode:
    """One û mode g_e(x) Θ(θ): e "0" or "L", Θ = cos kθ (family "c") or sin kθ ("s").

    Its amplitude is -½ times the (cos kθ | sin kθ) Fourier coefficient of Λ_e(θ).
    """
    end: str
    k: int
    family: str

    @property
    def label(self) -> str:
        fam = "" if self.k == 0 else f",{self.family}"
        return f"uhat{self.end},{self.k}{fam}"


def _coord_theta(family, n, is_v=False):
    """(kind, n) of the θ function: Θ_n^f for u, w; Ψ_n^f for v (docs/physics.md §3.1)."""
    if n == 0:
        return ("c", 0)
    if family == "c":
        return ("s", n) if is_v else ("c", n)
    return ("c", n) if is_v else ("s", n)


def _end_slope_terms(coords, L: float, x_end: float):
    """Per-coordinate θ-harmonic of w,x and v,x at x = x_end.

    Returns a list over coordinates of (field, kind, n, factor) with field "w"/"v"/None:
    w,x = Σ factor q Θ, factor = λ cos(λ x_end) = λ (±1).
    """
    out = []
    for c in coords:
        if c.field not in ("w", "v"):
            out.append(None)
            continue
        lam = c.m * np.pi / L
        sign = 1.0 if x_end == 0.0 else (-1.0) ** c.m      # cos(λ_m L) = (-1)^m
        kind, n = _coord_theta(getattr(c, "family", None), c.n, c.field == "v")
        out.append((c.field, kind, n, sign * lam))
    return out


def axial_correction_modes(coords, imperfection=()) -> tuple:
    """The û modes needed for a basis (docs/physics.md §1.7).

    Λ_e(θ) is quadratic in the w and v coordinates (harmonics |n_i ± n_j|) plus, with an
    imperfection, linear (harmonics |n_i ± n0|).

    Parameters
    ----------
    coords : sequence of objects with ``field``, ``m``, ``n``, ``family``.
    imperfection : sequence of objects with ``m``, ``n``, ``family`` (w0 terms).

    Returns
    -------
    tuple of :class:`CorrectionMode`, both ends, harmonics ascending, "c" before "s".
    """
    ns = sorted({c.n for c in coords if c.field in ("w", "v")})
    n0s = sorted({t.n for t in imperfection})
    ks = {abs(a - b) for a in ns for b in ns} | {a + b for a in ns for b in ns}
    ks |= {abs(a - b) for a in ns for b in n0s} | {a + b for a in ns for b in n0s}
    modes = []
    for e in ("0", "L"):
        for k in sorted(ks):
            modes.append(CorrectionMode(e, k, "c"))
            if k > 0:
                modes.append(CorrectionMode(e, k, "s"))
    return tuple(modes)


def _theta_grid(kmax: int):
    """Uniform θ grid exact (trapezoid) for trigonometric polynomials of degree ≤ 2 kmax."""
    nth = 2 * kmax + 2
    return 2.0 * np.pi * np.arange(nth) / nth


def _theta_fun(kind, n, th):
    return np.cos(n * th) if kind == "c" else np.sin(n * th)


def axial_correction_amplitudes(coords, q, L: float, modes, imperfection=()):
    """Amplitudes of the û modes as CasADi expressions of q (docs/physics.md §1.7).

    a(mode) = -½ (1/c_k) ∫₀^{2π} Λ_e(θ) Θ_k(θ) dθ, computed exactly by a uniform θ rule.

    Parameters
    ----------
    coords : coordinates (``field``, ``m``, ``n``, ``family``), in the order of q.
    q : ca.SX (N x 1) — modal coordinates, m.
    L : float — shell length, m.
    modes : from :func:`axial_correction_modes`.
    imperfection : w0 terms with ``m``, ``n``, ``family``, ``amplitude`` (m).

    Returns
    -------
    ca.SX (len(modes) x 1), m.
    """
    nmax = max([c.n for c in coords] + [t.n for t in imperfection] + [1])
    kmax = max([md.k for md in modes] + [0])
    th = _theta_grid(max(2 * nmax, kmax + 2 * nmax))
    nth = th.size
    amps = []
    for e in ("0", "L"):
        x_end = 0.0 if e == "0" else L
        terms = _end_slope_terms(coords, L, x_end)
        Wx = np.zeros((nth, len(coords)))
        Vx = np.zeros((nth, len(coords)))
        for i, t in enumerate(terms):
            if t is None:
                continue
            field, kind, n, fac = t
            (Wx if field == "w" else Vx)[:, i] = fac * _theta_fun(kind, n, th)
        w0x = np.zeros(nth)
        for t in imperfection:
            lam = t.m * np.pi / L
            sign = 1.0 if e == "0" else (-1.0) ** t.m
            kind, n = _coord_theta(getattr(t, "family", "c") or "c", t.n)
            w0x += t.amplitude * lam * sign * _theta_fun(kind, n, th)
        wx = ca.mtimes(ca.DM(Wx), q)
        vx = ca.mtimes(ca.DM(Vx), q)
        lam_e = wx**2 + vx**2 + 2.0 * wx * ca.DM(w0x)
        for md in modes:
            if md.end != e:
                continue
            ck = 2.0 * np.pi if md.k == 0 else np.pi
            wt = _theta_fun(md.family, md.k, th) * (2.0 * np.pi / nth) / ck
            amps.append(-0.5 * ca.dot(ca.DM(wt), lam_e))
    return ca.vertcat(*amps)


# ---------------------------------------------------------------------------- from a case
def material_Q(case) -> tuple:
    """(Q11, Q12, Q22, Q66) in Pa from ``case.material.Q`` (docs/physics.md §2)."""
    Q = tuple(float(v) for v in case.material.Q)
    if len(Q) != 4:
        raise ValueError(f"material.Q: expected (Q11, Q12, Q22, Q66), got {Q}")
    return Q


#: moduli of each material kind that may be declared design variables ("material.<name>")
MATERIAL_DESIGN_KEYS = {"isotropic": ("E", "nu"),
                        "orthotropic": ("E_x", "E_theta", "nu_theta_x", "G")}


def material_Q_of(material, p=None) -> tuple:
    """(Q11, Q12, Q22, Q66), Pa, with the moduli found in ``p`` (``"material.E_x"``, ...: design
    variables, CasADi symbols) replacing the material's numbers; without any, the numbers.

    A Huber G (``G = "huber"``) that is not itself declared follows the symbolic moduli.
    """
    from . import material as _mat
    keys = MATERIAL_DESIGN_KEYS[material.kind]
    if p is None or not any(f"material.{k}" in p for k in keys):
        return tuple(float(v) for v in material.Q)
    v = {k: read(p, f"material.{k}", getattr(material, k)) for k in keys}
    if material.kind == "isotropic":
        return _mat.isotropic_Q(v["E"], v["nu"])
    G = v["G"]
    if "material.G" not in p and material.G_input == "huber":
        G = _mat.huber_G(v["E_x"], v["E_theta"], v["nu_theta_x"])
    return _mat.orthotropic_Q(v["E_x"], v["E_theta"], v["nu_theta_x"], G, material.law)


def uses_axial_correction(case) -> bool:
    """Whether û is on (``structure.axial_correction``; default per §1.7 / schema notes)."""
    s = case.structure
    val = getattr(s, "axial_correction", None)
    if val is None:
        return s.ends == "springs"
    return bool(val)


def shell_energy_terms(case) -> list:
    """Structural energy terms of a shell case (docs/physics.md §1.3–1.6).

    Returns
    -------
    list of terms: ShellStrainEnergy, ShellKineticEnergy, ShellEndSprings at x = 0, L
    (ends "springs") or ShellEndPenalty at x = 0, L (ends "immovable", axial_end "penalty"),
    ShellPreload (always present, so "structure.preload_Nx" stays a runtime parameter).
    """
    s = case.structure
    R, h, L = float(s.R), float(s.h), float(s.L)
    bare = bool(getattr(case.imperfection, "bare_w0_terms", True)) \
        if getattr(case, "imperfection", None) is not None else True
    terms = [
        ShellStrainEnergy(R, h, material_Q(case), bool(getattr(s, "thickness_coupling", True)),
                          bare, case.material),
        ShellKineticEnergy(R, h, float(case.material.rho)),
    ]
    if s.ends == "springs":
        terms += [ShellEndSprings(R, float(s.k_axial), float(s.k_rot), 0.0),
                  ShellEndSprings(R, float(s.k_axial), float(s.k_rot), L)]
    elif s.ends == "immovable":
        if getattr(s, "axial_end", "free") == "penalty":
            terms += [ShellEndPenalty(R, float(s.k_penalty), 0.0),
                      ShellEndPenalty(R, float(s.k_penalty), L)]
    else:
        raise ValueError(f"structure.ends: must be 'springs' or 'immovable', got {s.ends!r}")
    terms.append(ShellPreload(R, float(getattr(s, "preload_Nx", 0.0) or 0.0),
                              getattr(s, "preload_form", "prestress") or "prestress"))
    return terms + extension_terms(case)


def shell_parameters(case) -> list:
    """The parameters the shell terms declare, in the order of the parameter vector for the
    runtime ones (:mod:`casfsi.physics.parameters`)."""
    return ShellPreload.parameters(case) + ShellStrainEnergy.parameters(case) \
        + ShellKineticEnergy.parameters(case) + ShellEndSprings.parameters(case) \
        + ShellEndPenalty.parameters(case) + [IMPERFECTION]
