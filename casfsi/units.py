"""Display names and units of parameters, states and observables, for axis labels.

:func:`axis_label` turns an identifier into a label with its unit in parentheses::

    "flow.Omega"      -> "Ω (rad/s)"        "flow.U"          -> "U (m/s)"
    "flow.ratio"      -> "χ (–)"            "damping.zeta"    -> "ζ (–)"
    "pressure.p_mean" -> "p̄ (Pa)"           "w1,1"            -> "w1,1 (m)"
    "w1,1/h", "w_1_1/h" -> "w1,1/h (–)"     "w1,1_dot"        -> "ẇ1,1 (m/s)"
    "max:x"           -> "max x (–)"        "norm"            -> "‖x‖ (–)"

Units are SI (the conventions of the case files, ``docs/physics.md``); a quantity divided by
the thickness (``/h``) or by a frequency (``Ω/ω``) is non-dimensional, shown as "–". The
declared units of a System (``System.units``, {name: unit}, when the model declares them)
override the table: pass them as ``units`` (or use :func:`units_of`). Names the table does not
know are shown as they are, with the unit "–" (the example systems of
:mod:`casfsi.dynamics.examples` are non-dimensional in their states and parameters except the
frequencies, rad/s).

>>> axis_label("flow.Omega")
'Ω (rad/s)'
>>> axis_label("max:w1,1")
'max w1,1 (m)'
>>> axis_label("x", {"x": "mm"})
'x (mm)'
"""
from __future__ import annotations

import re
from collections.abc import Mapping

__all__ = ["axis_label", "display_name", "unit_of", "units_of", "PARAMETERS", "DIMENSIONLESS",
           "UNITS"]

#: the unit text of a non-dimensional quantity
DIMENSIONLESS = "–"

#: symbol and SI unit of the known parameters (dotted case names and the examples' names)
PARAMETERS = {
    "flow.U": ("U", "m/s"), "flow.Omega": ("Ω", "rad/s"), "flow.ratio": ("χ", DIMENSIONLESS),
    "flow.wave_speed": ("c", "m/s"), "flow.velocity_scale": ("U/U₀", DIMENSIONLESS),
    "flow.a_v": ("a_v", "m/s"), "flow.b_v": ("b_v", "m/s"),
    "pressure.p_mean": ("p̄", "Pa"), "pressure.a_p": ("a_p", "Pa"),
    "pressure.b_p": ("b_p", "Pa"),
    "damping.zeta": ("ζ", DIMENSIONLESS), "viscous.friction_factor": ("f", DIMENSIONLESS),
    "structure.preload_Nx": ("Nₓ", "N/m"),
    # design variables (casfsi.model.variables)
    "material.E": ("E", "Pa"), "material.nu": ("ν", DIMENSIONLESS),
    "material.E_x": ("Eₓ", "Pa"), "material.E_theta": ("E_θ", "Pa"),
    "material.nu_theta_x": ("ν_θx", DIMENSIONLESS), "material.G": ("G", "Pa"),
    "structure.k_axial": ("k_axial", "N/m²"), "structure.k_rot": ("k_rot", "N/rad"),
    "structure.k_penalty": ("k_penalty", "N/m²"),
    "Omega": ("Ω", "rad/s"), "omega": ("ω", "rad/s"), "omega0": ("ω₀", "rad/s"),
    "zeta": ("ζ", DIMENSIONLESS), "alpha": ("α", DIMENSIONLESS), "beta": ("β", DIMENSIONLESS),
    "sigma": ("σ", DIMENSIONLESS), "rho": ("ρ", DIMENSIONLESS), "mu": ("μ", DIMENSIONLESS),
    "t": ("t", "s"), "time": ("t", "s"),
}

#: {name: unit} of the table (the unit column of :data:`PARAMETERS`)
UNITS = {k: u for k, (_, u) in PARAMETERS.items()}

#: displacement coordinates of the plate and shell models: w1,1, u2,1, v1,2 (m)
_COORD = re.compile(r"^([uvw])_?(\d+)[,_](\d+)$")
_OBS = re.compile(r"^(\w+)/h@(.*)$")
_PREFIX = {"max": "max", "min": "min", "amplitude": "max |{}|", "amp": "max |{}|",
           "mean": "mean", "rms": "rms", "derived": ""}


def units_of(source) -> dict:
    """The {name: unit} declared by ``source``: a System (its ``units``), or a mapping, flat
    ({name: unit}) or grouped one level deep (e.g. a JSON summary's ``"units"``:
    {"parameters": {...}, "states": {...}}); {} when nothing is declared."""
    declared = source if isinstance(source, Mapping) else getattr(source, "units", None)
    if not isinstance(declared, Mapping):
        return {}
    flat = {}
    for key, value in declared.items():
        if isinstance(value, Mapping):
            flat.update({k: v for k, v in value.items() if isinstance(v, str)})
    flat.update({k: v for k, v in declared.items() if isinstance(v, str)})
    return flat


def _coordinate(name: str):
    """(display, unit) of a plate/shell coordinate label or its rate, None otherwise."""
    rate = name.endswith("_dot")
    base = name[:-4] if rate else name
    m = _COORD.match(base)
    if not m:
        return None
    letter, i, j = m.groups()
    shown = f"{letter}{i},{j}"
    if rate:
        shown = {"u": "u̇", "v": "v̇", "w": "ẇ"}[letter] + f"{i},{j}"
    return shown, "m/s" if rate else "m"


def _lookup(name: str, units: dict | None):
    """(display, unit or None) of a bare name: the override, the table, coordinates,
    observables, indexed harmonics ``flow.a_v[2]``."""
    override = (units or {}).get(name)
    if name in PARAMETERS:
        shown, unit = PARAMETERS[name]
        return shown, override or unit
    m = re.match(r"^(.+)\[(.+)\]$", name)
    if m and m.group(1) in PARAMETERS:           # flow.a_v[2], damping.zeta[w1,1]
        shown, unit = PARAMETERS[m.group(1)]
        return f"{shown},{m.group(2)}", override or unit
    if name.endswith("/h"):                      # w1,1/h: divided by the thickness
        inner = _coordinate(name[:-2])
        return (inner[0] if inner else name[:-2]) + "/h", override or DIMENSIONLESS
    m = _OBS.match(name)
    if m:                                        # w/h@x=0.5,y=0.5
        return f"{m.group(1)}/h at {m.group(2)}", override or DIMENSIONLESS
    coord = _coordinate(name)
    if coord:
        return coord[0], override or coord[1]
    return name, override


def display_name(name: str, units: dict | None = None) -> str:
    """The symbol shown for ``name`` ("flow.Omega" -> "Ω"), without the unit."""
    return _split(name, units)[0]


def unit_of(name: str, units: dict | None = None) -> str:
    """The unit of ``name`` ("flow.U" -> "m/s"); "–" for non-dimensional or unknown names."""
    return _split(name, units)[1]


def _split(name: str, units: dict | None):
    name = str(name).strip()
    if name == "norm":
        return "‖x‖", (units or {}).get("norm") or DIMENSIONLESS
    kind, sep, rest = name.partition(":")
    if sep and kind in _PREFIX:
        shown, unit = _lookup(rest, units)
        pattern = _PREFIX[kind]
        if "{}" in pattern:
            shown = pattern.format(shown)
        elif pattern:
            shown = f"{pattern} {shown}"
        return shown, unit or DIMENSIONLESS
    shown, unit = _lookup(name, units)
    return shown, unit or DIMENSIONLESS


def axis_label(name: str, units: dict | None = None) -> str:
    """``"Ω (rad/s)"``-style label of a parameter, state or observable name.

    ``name``: a parameter ("flow.Omega", "Omega"), a state label ("w1,1", "w1,1_dot",
    "x"), a state divided by the thickness ("w1,1/h"), an observable ("w/h@x=0.5,y=0.5"),
    a branch quantity ("norm", "max:x", "min:x", "amplitude:x"); ``units``: {name: unit}
    overriding the table (``System.units``). Non-dimensional and unknown names get "(–)".
    """
    shown, unit = _split(name, units)
    return f"{shown} ({unit})"
