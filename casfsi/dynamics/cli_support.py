"""Picklable System factory of plate/shell cases for the sweep workers of the dynamics commands.

:class:`casfsi.dynamics.examples.SystemSpec` names its factory by the string
``"casfsi.dynamics.cli_support:case_system"``; that string is part of the pickled job whose
hash keys the finished items of a sweep (:mod:`casfsi.dynamics.sweep`), so it stays here to
keep the items of earlier runs reusable. The command-line plumbing (``example:NAME``,
``--x0``, ``--method/--rtol/--atol``) is in ``casfsi/commands/_dynamics_args.py``.
"""
from __future__ import annotations


def case_system(case: str, overrides: tuple = (), case_set: tuple = (),
                inplane: str = "dynamic"):
    """System of a plate/shell case (picklable factory): ``case_set`` overrides of any case
    key (``--case-set``), then the runtime-parameter ``overrides`` (``--set``), built with
    ``inplane`` (``--inplane``)."""
    from ..case import load_case
    from ..system import System
    c = load_case(case)
    if case_set:
        c = c.with_overrides(dict(case_set))
    if overrides:
        c = c.with_overrides(dict(overrides))
    return System.from_case(c) if inplane == "dynamic" else System.from_case(c, inplane=inplane)
