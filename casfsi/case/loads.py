"""Case sections of the fluid and the loads: fluid, flow, pressure, viscous friction, damping,
pulse wave, modes."""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Mapping

from ..physics import friction
from ..physics import waveforms
from .structure import label, parse_label
from .validation import CaseError, Table, fail, freeze_floats, is_number, nonneg, one_of, positive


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
        one_of("fluid.kind", self.kind, ("none", "channel", "internal"))
        if self.kind != "none":
            if self.rho is None:
                fail("fluid.rho", f"missing (required with kind = {self.kind!r})")
            positive("fluid.rho", self.rho)
        if self.kind == "channel":
            if self.H is None:
                fail("fluid.H", "missing (required with kind = 'channel')")
            positive("fluid.H", self.H)
        if self.viscosity is not None:
            positive("fluid.viscosity", self.viscosity)
        one_of("fluid.potential", self.potential, ("galerkin", "exact"))
        one_of("fluid.gyroscopic_form", self.gyroscopic_form, ("two-sum", "projected"))


def parse_fluid(data, structure_kind):
    keys = {"none": ("kind",),
            "channel": ("kind", "rho", "H", "potential", "viscosity", "gyroscopic_form"),
            "internal": ("kind", "rho", "viscosity")}
    kind = Table(data, "fluid", tuple(set(sum(keys.values(), ())))).string(
        "kind", tuple(keys), "none")
    check_fluid_fits(kind, structure_kind)
    t = Table(data, "fluid", keys[kind])
    return Fluid(kind=kind, rho=t.number("rho", None), H=t.number("H", None),
                 potential=t.string("potential", ("galerkin", "exact"), "galerkin"),
                 viscosity=t.number("viscosity", None),
                 gyroscopic_form=t.string("gyroscopic_form", ("two-sum", "projected"),
                                          "two-sum"))


def check_fluid_fits(fluid_kind, structure_kind):
    if structure_kind == "shell" and fluid_kind == "channel":
        fail("fluid.kind", "'channel' is for plates; shells take 'internal' or 'none'")
    if structure_kind == "plate" and fluid_kind == "internal":
        fail("fluid.kind", "'internal' is for shells; plates take 'channel' or 'none'")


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
        freeze_floats(self, "a_v", "b_v")
        if self.velocity_scale is not None:
            nonneg("flow.velocity_scale", self.velocity_scale)
        one_of("flow.waveform", self.waveform, ("steady", "harmonic", "fourier"))
        nonneg("flow.Omega", self.Omega)
        if len(self.a_v) != len(self.b_v):
            fail("flow.b_v", f"has {len(self.b_v)} entries, flow.a_v has {len(self.a_v)}")
        if self.waveform == "fourier" and not self.a_v:
            fail("flow.a_v", "missing (required with waveform = 'fourier')")
        if self.waveform != "fourier" and self.a_v:
            fail("flow.a_v", "only with waveform = 'fourier'")
        if isinstance(self.wave_speed, str):
            one_of("flow.wave_speed", self.wave_speed, ("moens-korteweg", "infinite"))
        else:
            positive("flow.wave_speed", self.wave_speed)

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
        return mean + waveforms.series_max(a, b, self.Omega)


def parse_flow(data):
    keys = ("U", "waveform", "ratio", "Omega", "Omega_bpm", "a_v", "b_v", "wave_speed",
            "U_peak", "scale", "velocity_scale")
    t = Table(data, "flow", keys)
    waveform = t.string("waveform", ("steady", "harmonic", "fourier"), "steady")
    if t.has("Omega") and t.has("Omega_bpm"):
        fail("flow.Omega", "give either Omega (rad/s) or Omega_bpm, not both")
    bpm = t.number("Omega_bpm", None)
    Omega = bpm * 2.0 * math.pi / 60.0 if bpm is not None else t.number("Omega", 0.0)
    if waveform == "harmonic" and not t.has("ratio"):
        fail("flow.ratio", "missing (required with waveform = 'harmonic')")
    if waveform != "harmonic" and t.has("ratio"):
        fail("flow.ratio", "only with waveform = 'harmonic'")
    for k in ("a_v", "b_v", "U_peak", "scale"):
        if waveform != "fourier" and t.has(k):
            fail(t.key(k), "only with waveform = 'fourier'")
    if waveform == "fourier" and t.has("a_v") != t.has("b_v"):
        fail("flow.b_v" if t.has("a_v") else "flow.a_v", "missing (a_v and b_v go together)")
    U, a, b = t.number("U", 0.0), t.numbers("a_v"), t.numbers("b_v")
    if len(a) != len(b):
        fail("flow.b_v", f"has {len(b)} entries, flow.a_v has {len(a)}")
    U_peak, scale = t.number("U_peak", None), t.number("scale", None)
    if U_peak is not None:
        if U_peak <= U:
            fail("flow.U_peak", f"must exceed flow.U = {U}, got {U_peak}")
        U, a, b = waveforms.rescale_to_peak(U, a, b, U_peak)
    if scale is not None:
        positive("flow.scale", scale)
        U, a, b = waveforms.scale_waveform(U, a, b, scale)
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
        freeze_floats(self, "a_p", "b_p")
        if len(self.a_p) != len(self.b_p):
            fail("pressure.b_p", f"has {len(self.b_p)} entries, pressure.a_p has {len(self.a_p)}")
        one_of("pressure.gradient_reference", self.gradient_reference, ("inlet", "mid"))


def parse_pressure(data, kind, flow: Flow):
    keys = ("p_mean", "a_p", "b_p", "follower")
    if kind == "plate":
        keys += ("gradient_load", "gradient_reference")
    t = Table(data, "pressure", keys)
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
        nonneg("viscous.friction_factor", self.friction_factor)
        if self.rule is not None:
            one_of("viscous.friction_factor", self.rule, friction.RULES)
        nonneg("viscous.roughness", self.roughness)
        one_of("viscous.pressure_drop_form", self.pressure_drop_form, ("pointwise", "integral"))


def parse_viscous(data, structure, fluid: Fluid, flow: Flow):
    keys = ("friction_factor", "roughness", "pressure_drop_form", "pressure_drop",
            "wall_traction", "traction_acceleration")
    t = Table(data, "viscous", keys)
    if structure.kind != "shell" or fluid.kind != "internal":
        fail("viscous", "only for shells with fluid.kind = 'internal'")
    roughness = t.number("roughness", 0.0)
    nonneg("viscous.roughness", roughness)
    f_in, rule = t.raw("friction_factor"), None
    if isinstance(f_in, str):
        one_of("viscous.friction_factor", f_in, friction.RULES)
        rule = f_in
        if fluid.viscosity is None:
            fail("fluid.viscosity", f"missing (required by friction_factor = {rule!r})")
        try:
            f = friction.friction_factor(rule, flow.U, flow.peak, structure.R, fluid.viscosity,
                                          roughness)
        except ValueError as err:
            fail("viscous.friction_factor", str(err))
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
        one_of("damping.omega_ref", self.omega_ref, ("diagonal", "eigen"))
        if not self.qlv:
            nonneg("damping.zeta", self.zeta)
        for lab, z in self.per_label:
            nonneg(f"damping.zeta.{lab}", z)

    def parameter_name(self, lab: str) -> str | None:
        """Runtime-parameter name of ζ for coordinate ``lab`` (None with "qlv")."""
        if self.qlv:
            return None
        return f"damping.zeta[{lab}]" if lab in dict(self.per_label) else "damping.zeta"

    def zeta_of(self, lab: str) -> float | None:
        """ζ of coordinate ``lab`` (None with "qlv")."""
        return dict(self.per_label).get(lab, self.zeta)


def parse_damping(data):
    t = Table(data, "damping", ("zeta", "omega_ref"))
    z = t.raw("zeta", 0.0)
    omega_ref = t.string("omega_ref", ("diagonal", "eigen"), "diagonal")
    if z == "qlv":
        return Damping(zeta=None, qlv=True, omega_ref=omega_ref)
    if isinstance(z, Mapping):
        if "default" not in z:
            fail("damping.zeta.default", "missing (required in a per-label zeta table)")
        per = []
        for k, v in z.items():
            if not is_number(v):
                fail(f"damping.zeta.{k}", f"must be a number, got {v!r}")
            if k != "default":
                try:
                    lab = label(parse_label(k))
                except CaseError as err:
                    fail(f"damping.zeta.{k}", str(err).split(": ", 1)[1])
                per.append((lab, float(v)))
        return Damping(zeta=float(z["default"]), per_label=tuple(per), omega_ref=omega_ref)
    if not is_number(z):
        fail("damping.zeta", f"must be a number, a per-label table or 'qlv', got {z!r}")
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
            one_of("pulse_wave.flux_terms", f, ("F1", "F2", "F3"))
        one_of("pulse_wave.outlet", self.outlet, ("2L", "L"))


def parse_pulse_wave(data, kind):
    t = Table(data, "pulse_wave", ("io_terms", "load_terms", "flux_terms", "outlet"))
    if kind != "shell" and data:
        fail("pulse_wave", "only for shells")
    flux = t.raw("flux_terms", False)
    if flux is True:
        flux = ("F1", "F2", "F3")
    elif flux is False:
        flux = ()
    elif isinstance(flux, list) and all(isinstance(f, str) for f in flux):
        if len(set(flux)) != len(flux):
            fail("pulse_wave.flux_terms", f"duplicated entries in {flux}")
        flux = tuple(flux)
    else:
        fail("pulse_wave.flux_terms", f"must be true, false or a list of 'F1', 'F2', 'F3', "
                                       f"got {flux!r}")
    return PulseWave(io_terms=t.boolean("io_terms", True), load_terms=t.boolean("load_terms", True),
                     flux_terms=flux, outlet=t.string("outlet", ("2L", "L"), "2L"))


@dataclass(frozen=True)
class Modes:
    """Options of the static state and frequencies (physics.md §8): flow "quiescent" | "mean"."""

    flow: str = "quiescent"

    def __post_init__(self):
        one_of("modes.flow", self.flow, ("quiescent", "mean"))
