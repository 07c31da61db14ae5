"""Shared plumbing of the dynamics commands (``simulate``, ``poincare``, ``lyapunov``):
the System, initial state and integrator settings named on the command line.

Besides plate/shell cases, the commands accept the reference systems of
:mod:`casfsi.dynamics.examples` as ``example:NAME`` (``example:ueda``, ``example:lorenz``,
``example:duffing``, ``example:chain``), with ``--set NAME=VALUE`` on their parameter names.
"""
from __future__ import annotations

import numpy as np

from ..dynamics.examples import SystemSpec
from ..dynamics.integrate import IntegratorSettings, Method
from .common import CommandError, load_case_from_args, parse_set
from .common import system_from_args as system_from_case_args

#: Initial states of the example systems (a point in the basin of the usual attractor).
EXAMPLE_X0 = {"lorenz": [1.0, 1.0, 20.0], "ueda": [2.5, 0.0], "duffing": [0.1, 0.0],
              "linear_oscillator": [0.0, 0.0], "van_der_pol": [2.0, 0.0]}
EXAMPLES = ("lorenz", "ueda", "duffing", "linear_oscillator", "van_der_pol", "chain")


def spec_from_args(args) -> SystemSpec:
    """A picklable description of the System named on the command line."""
    name = str(args.case)
    if name.startswith("example:"):
        ex = name.split(":", 1)[1]
        if ex not in EXAMPLES:
            raise CommandError(f"unknown example {ex!r}; valid: {list(EXAMPLES)}")
        return SystemSpec(f"casfsi.dynamics.examples:{ex}")
    load_case_from_args(args)  # validates the case and the --set names
    return SystemSpec("casfsi.dynamics.cli_support:case_system",
                      {"case": name, "overrides": tuple(sorted(parse_set(args.set).items()))})


def system_from_args(args):
    """``(name, system, p, spec)`` for ``example:NAME`` or a case (via :mod:`.common`)."""
    spec = spec_from_args(args)
    name = str(args.case)
    if name.startswith("example:"):
        system = spec.build()
        values = parse_set(getattr(args, "set", None))
        try:
            p = system.params(values)
        except ValueError as err:
            raise CommandError(f"--set: {err}") from None
        return name, system, p, spec
    case, system, p = system_from_case_args(args)
    return case.name, system, p, spec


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


def add_integrator_arguments(parser, rtol=1e-8, atol=1e-10, method="bdf"):
    """``--method``, ``--rtol``, ``--atol`` options."""
    parser.add_argument("--method", choices=[m.value for m in Method], default=method,
                        help=f"CVODES multistep family (default {method}; bdf for stiff "
                             "structural models)")
    parser.add_argument("--rtol", type=float, default=rtol, help=f"relative tolerance "
                                                                  f"(default {rtol:g})")
    parser.add_argument("--atol", type=float, default=atol, help=f"absolute tolerance "
                                                                  f"(default {atol:g})")
    parser.add_argument("--x0", action="append", default=[], metavar="LABEL=VALUE",
                        help="initial state component (repeatable; default: zeros or the "
                             "example's usual start; a purely parametric excitation needs a "
                             "nonzero start to leave the trivial state)")


def integrator_from_args(args) -> IntegratorSettings:
    try:
        return IntegratorSettings(method=args.method, rtol=args.rtol, atol=args.atol)
    except ValueError as err:
        raise CommandError(str(err)) from None
