"""The units block of every command's JSON summary (``"units": {name: unit}``).

One place: :func:`casfsi.commands.common.system_from_args` remembers the System it built on
``args`` (:func:`remember`), and the command line adds :func:`units_of_args` to every summary
that has no ``"units"`` of its own. The units come from the System (``System.units``: the
physics' declaration for a case, :func:`casfsi.physics.parameters.case_parameters`); a command
that built no System through that helper but has a case gets the case's units (parameters as
declared, coordinates ``"m"``, velocities ``"m/s"``; the case as named, without --case-set). SI strings, ``"-"`` dimensionless.
"""
from __future__ import annotations


def remember(args, system) -> None:
    """Keep ``system`` on ``args`` for :func:`units_of_args`."""
    try:
        args._system = system
    except AttributeError:      # an args object that takes no attributes: nothing to keep
        pass


def system_units(system) -> dict:
    """{parameter, state, observable name: unit} of a System (``System.units``)."""
    return dict(getattr(system, "units", None) or {})


def case_units(case) -> dict:
    """{name: unit} of a case without building its System: the declared parameters, the
    coordinates (``"m"``) and their velocities ``"<label>_dot"`` (``"m/s"``)."""
    from ..physics.parameters import parameter_units
    out = parameter_units(case)
    labels = list(case.basis.labels)
    out.update({lab: "m" for lab in labels})
    out.update({f"{lab}_dot": "m/s" for lab in labels})
    return out


def units_of_args(args) -> dict | None:
    """The units of the System a command built (:func:`remember`), else of its case (when
    ``args.case`` names one that loads), else None."""
    system = getattr(args, "_system", None)
    if system is not None:
        return system_units(system)
    name = getattr(args, "case", None)
    if not isinstance(name, str) or name.startswith("example:"):
        return None
    try:
        from ..case import load_case
        return case_units(load_case(name))
    except Exception:           # no loadable case (the command reported its own error)
        return None


def add_units(summary, args):
    """``summary`` with ``"units"`` set from :func:`units_of_args` unless it has one."""
    if isinstance(summary, dict) and "units" not in summary:
        units = units_of_args(args)
        if units is not None:
            summary["units"] = units
    return summary
