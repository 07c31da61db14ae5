"""The :class:`Case`: one validated physical system, built from a parsed mapping."""
from __future__ import annotations

import copy
import math
import warnings
from dataclasses import dataclass, field
from typing import Any, Mapping

from ..physics import material as material_laws
from .loads import (Damping, Flow, Fluid, Modes, Pressure, PulseWave, Viscous,
                    check_fluid_fits, parse_damping, parse_flow, parse_fluid, parse_pressure,
                    parse_pulse_wave, parse_viscous)
from .overrides import apply_override
from .plausibility import plausibility_warnings
from .structure import (Basis, Imperfection, IsotropicMaterial, OrthotropicMaterial,
                        PlateStructure, ShellStructure, parse_basis, parse_imperfection,
                        parse_label, parse_material, parse_structure)
from .validation import CaseWarning, Table, fail, join_key, positive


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
    :func:`casfsi.model.variables.design_variables`), or None. ``source`` is the file path (or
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
            fail("name", f"must be a non-empty string, got {self.name!r}")
        kind = self.structure.kind
        if self.basis.kind != kind:
            fail("basis", f"built for a {self.basis.kind}, structure is a {kind}")
        check_fluid_fits(self.fluid.kind, kind)
        if self.fluid.kind == "none" and (self.flow.U != 0.0 or self.flow.pulsates):
            fail("flow.U" if self.flow.U != 0.0 else "flow.waveform",
                  "a flow needs a fluid (fluid.kind = 'none')")
        ws = self.flow.wave_speed
        if ws != "infinite" and kind != "shell":
            fail("flow.wave_speed", "pulse-wave propagation is for shells only; use 'infinite'")
        if ws == "moens-korteweg" and self.fluid.kind != "internal":
            fail("flow.wave_speed", "'moens-korteweg' needs fluid.kind = 'internal'")
        if self.damping.qlv and self.qlv is None:
            fail("damping.zeta", "'qlv' needs a [qlv] section")
        for lab, _ in self.damping.per_label:
            c = parse_label(lab)
            if c not in self.basis.coordinates:
                fail(f"damping.zeta.{lab}", f"not a coordinate of the basis; "
                                             f"valid: {list(self.basis.labels)}")

    @classmethod
    def from_dict(cls, data: Mapping, source: str | None = None) -> "Case":
        """Validate a parsed case mapping (the TOML tables as dicts) into a Case."""
        return case_from_dict(data, source)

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
            return material_laws.moens_korteweg(self.material.hoop_modulus, self.structure.h,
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
        all switches are build-time inputs, not parameters. The list is the physics'
        declaration (:func:`casfsi.physics.parameters.case_parameters`, with units).

        >>> list(load_case("plate-pulsatile").runtime_parameters())
        ['flow.U', 'flow.Omega', 'flow.ratio', 'pressure.p_mean', 'damping.zeta']
        """
        from ..physics.parameters import runtime_parameters
        return runtime_parameters(self)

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
            apply_override(raw, self, str(key), value)
        return case_from_dict(raw, self.source)

    def summary(self) -> dict:
        """A JSON-ready description: name, kind, sizes, labels, runtime parameters."""
        return {"case": self.name, "description": self.description,
                "structure": self.structure.kind, "material": self.material.kind,
                "fluid": self.fluid.kind, "n_coordinates": self.n_coordinates,
                "n_states": self.n_states,
                "coordinates": list(self.basis.labels),
                "parameters": self.runtime_parameters()}


# ====================================================================== loading
def case_from_dict(raw: Mapping, source: str | None = None) -> Case:
    _check_numbers(raw)
    t = Table(raw, "", _TOP_KEYS)
    name = t.raw("name")
    description = t.raw("description", "")
    if not isinstance(description, str):
        fail("description", f"must be a string, got {description!r}")
    structure = parse_structure(t.raw("structure"))
    kind = structure.kind
    if not isinstance(raw.get("flow", {}), Mapping):
        fail("flow", "must be a table")
    fluid = parse_fluid(t.raw("fluid", {}), kind)
    flow = parse_flow(t.raw("flow", {}))
    viscous = (parse_viscous(t.raw("viscous"), structure, fluid, flow)
               if t.has("viscous") else None)
    for k in ("continuation", "qlv", "design"):
        if t.has(k) and not isinstance(raw[k], Mapping):
            fail(k, "must be a table")
    case = Case(
        name=name, description=description, structure=structure,
        material=parse_material(t.raw("material")),
        basis=parse_basis(t.raw("basis"), kind),
        imperfection=parse_imperfection(t.raw("imperfection", {}), kind),
        fluid=fluid, flow=flow, pressure=parse_pressure(t.raw("pressure", {}), kind, flow),
        viscous=viscous, damping=parse_damping(t.raw("damping", {})),
        pulse_wave=parse_pulse_wave(t.raw("pulse_wave", {}), kind),
        modes=Modes(flow=Table(t.raw("modes", {}), "modes", ("flow",)).string(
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
            _check_numbers(v, join_key(path, k))
    elif isinstance(node, (list, tuple)):
        for v in node:
            _check_numbers(v, path)
    elif isinstance(node, int) and not isinstance(node, bool):
        try:
            float(node)
        except OverflowError:
            fail(path or "case", f"number out of range ({node.bit_length()}-bit integer; "
                                  f"the largest is about 1.8e308)")


#: Keys of ``[continuation]``: defaults of the ``casfsi static`` (ds, max_steps) and
#: ``casfsi frc`` (ntst, ncol, ds_max, max_steps) options of the same names.
CONTINUATION_KEYS = {"ntst": int, "ncol": int, "ds": float, "ds_max": float, "max_steps": int}


def _parse_continuation(data) -> dict:
    """Validate ``[continuation]``: only :data:`CONTINUATION_KEYS`, integers >= 1 or finite
    numbers > 0 (a key nobody reads is an error, not a silently ignored hint)."""
    t = Table(data, "continuation", tuple(CONTINUATION_KEYS))
    out = {}
    for k, kind in CONTINUATION_KEYS.items():
        if not t.has(k):
            continue
        v = t.raw(k)
        if kind is int:
            if not isinstance(v, int) or isinstance(v, bool) or v < 1:
                fail(t.key(k), f"must be an integer >= 1, got {v!r}")
            out[k] = int(v)
        else:
            out[k] = t.number(k)
            positive(t.key(k), out[k])
    return out


def _parse_qlv(data, damping) -> dict:
    """Validate ``[qlv]`` (physics.md §11, Schema notes; keys C, c, [qlv.theta], [qlv.x] with tau1,
    tau2, a, t0, rate); both directions are required with ``damping.zeta = "qlv"``. The
    section stays a dict (read by :mod:`casfsi.viscoelastic.parameters`)."""
    from ..viscoelastic.parameters import QLVParameters
    need = isinstance(damping, Mapping) and damping.get("zeta") == "qlv"
    try:
        QLVParameters.from_section(data, need_directions=need)
    except ValueError as err:
        key, _, msg = str(err).partition(": ")
        fail(key, msg)
    return copy.deepcopy(dict(data))
