"""Shared plumbing of the dynamics commands (``simulate``, ``poincare``, ``lyapunov``):
the System, initial state and integrator settings named on the command line.

Besides plate/shell cases, the commands accept the reference systems of
:mod:`casfsi.dynamics.examples` as ``example:NAME`` (``example:ueda``, ``example:lorenz``,
``example:duffing``, ``example:chain``), with ``--set NAME=VALUE`` on their parameter names;
the System itself comes from :func:`casfsi.commands.common.system_from_args`
(``examples=True``), the picklable spec of the sweeps from :func:`spec_from_args`.
"""
from __future__ import annotations

import numpy as np

from ..dynamics.examples import SystemSpec
from ..dynamics.integrate import IntegratorSettings, Method
from .common import (CommandError, example_name, load_case_from_args, output_dir,
                     parse_case_set, parse_set, positive_float, positive_int)

#: Initial states of the example systems (a point in the basin of the usual attractor).
EXAMPLE_X0 = {"lorenz": [1.0, 1.0, 20.0], "ueda": [2.5, 0.0], "duffing": [0.1, 0.0],
              "linear_oscillator": [0.0, 0.0], "van_der_pol": [2.0, 0.0]}


def spec_from_args(args) -> SystemSpec:
    """A picklable description of the System named on the command line (the one
    :func:`casfsi.commands.common.system_from_args` builds), for the sweep workers."""
    ex = example_name(args)
    if ex is not None:
        return SystemSpec(f"casfsi.dynamics.examples:{ex}")
    name = str(args.case)
    load_case_from_args(args)  # validates the case, the --case-set and --set names
    kwargs = {"case": name, "overrides": tuple(sorted(parse_set(args.set).items()))}
    # only when given: the spec of a default build hashes as before (sweep items reusable)
    case_set = parse_case_set(getattr(args, "case_set", None))
    if case_set:
        kwargs["case_set"] = tuple(sorted(case_set.items()))
    if getattr(args, "inplane", "dynamic") not in (None, "dynamic"):
        kwargs["inplane"] = args.inplane
    return SystemSpec("casfsi.dynamics.cli_support:case_system", kwargs)


def case_label(args, case) -> str:
    """The ``"case"`` of a dynamics command's summary: the case name, or ``example:NAME``."""
    return case.name if case is not None else str(args.case)


def initial_state(system, items) -> np.ndarray:
    """Initial state: the example's default (else zeros) with ``--x0 LABEL=VALUE`` replaced."""
    base = None
    for ex, x0 in EXAMPLE_X0.items():
        if system.name.startswith(ex[:6]) and len(x0) == system.n_states:
            base = x0
    x = np.array(base if base is not None else np.zeros(system.n_states), dtype=float)
    for item in items or ():
        label, sep, value = str(item).partition("=")
        if not sep:
            raise CommandError(f"--x0 {item!r}: expected LABEL=VALUE")
        try:
            x[system.state_index(label.strip())] = float(value)
        except ValueError as err:
            raise CommandError(f"--x0 {item!r}: {err}") from None
    return x


#: The integrator defaults of every dynamics command (``simulate``, ``poincare``,
#: ``lyapunov``): one set, stated in each ``--help``, the same as the Python API's
#: :class:`IntegratorSettings` (BDF, rtol 1e-8, atol 1e-10: BDF suits the stiff structural
#: models and the examples alike; rtol 1e-9 would cost the README's plate simulation 3×
#: the steps).
INTEGRATOR_DEFAULTS = {"method": IntegratorSettings().method.value,
                       "rtol": IntegratorSettings().rtol, "atol": IntegratorSettings().atol}


def add_sweep_arguments(parser):
    """The sweep options of ``poincare`` and ``lyapunov`` (``--scheduler``, ``--workers``,
    ``--address``, ``--checkpoint DIR``), then the integrator options
    (:func:`add_integrator_arguments`)."""
    parser.add_argument("--scheduler", choices=["process", "serial", "dask"], default="process")
    parser.add_argument("--workers", type=positive_int, default=None, help="local processes")
    parser.add_argument("--address", help="Dask scheduler address (with --scheduler dask)")
    parser.add_argument("--checkpoint", metavar="DIR", type=output_dir,
                        help="checkpoint directory (resume)")
    add_integrator_arguments(parser)


def add_integrator_arguments(parser):
    """``--method``, ``--rtol``, ``--atol`` options, defaults :data:`INTEGRATOR_DEFAULTS`."""
    d = INTEGRATOR_DEFAULTS
    same = "; the same defaults for simulate, poincare and lyapunov"
    parser.add_argument("--method", choices=[m.value for m in Method], default=d["method"],
                        help=f"CVODES multistep family (default {d['method']}{same}; adams "
                             f"for non-stiff systems)")
    parser.add_argument("--rtol", type=positive_float, default=d["rtol"],
                        help=f"relative tolerance (default {d['rtol']:g}{same})")
    parser.add_argument("--atol", type=positive_float, default=d["atol"],
                        help=f"absolute tolerance, in the units of the states (default "
                             f"{d['atol']:g}{same})")
    parser.add_argument("--x0", action="append", default=[], metavar="LABEL=VALUE",
                        help="initial state component (repeatable; default: zeros or the "
                             "example's usual start; a purely parametric excitation needs a "
                             "nonzero start to leave the trivial state)")


def integrator_from_args(args) -> IntegratorSettings:
    try:
        return IntegratorSettings(method=args.method, rtol=args.rtol, atol=args.atol)
    except ValueError as err:
        raise CommandError(str(err)) from None
