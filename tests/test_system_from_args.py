"""``casfsi.commands.common.system_from_args``: the one way the commands build the System named
on the command line (issue 18: four helpers with different return shapes before). Checked
against what the arguments say: the example's parameter given by --set, the case's value by
--set, the design variables named by --design, and the errors the commands print."""
import argparse

import numpy as np
import pytest

from casfsi.case import CaseError
from casfsi.commands.common import CommandError, EXAMPLES, example_name, system_from_args


def _args(**kw):
    base = {"case": None, "set": None, "case_set": None, "inplane": "dynamic"}
    base.update(kw)
    return argparse.Namespace(**base)


def test_an_example_with_set_values():
    case, system, p = system_from_args(_args(case="example:duffing", set=["F=0.25"]),
                                       examples=True)
    assert case is None and system.name == "duffing"
    assert p[system.param_index("F")] == 0.25
    # the other parameters keep the example's defaults (duffing(): ζ = 0.05, Ω = 1.2)
    assert p[system.param_index("zeta")] == 0.05 and p[system.param_index("Omega")] == 1.2


def test_example_errors_are_the_commands_messages():
    with pytest.raises(CommandError, match=r"unknown example 'nope'; valid: \['lorenz'"):
        system_from_args(_args(case="example:nope"), examples=True)
    with pytest.raises(CommandError, match="--case-set: example:ueda is not built from a case"):
        system_from_args(_args(case="example:ueda", case_set=["a=1"]), examples=True)
    with pytest.raises(CommandError, match="--inplane quasi-static: example:ueda has no in-plane"):
        system_from_args(_args(case="example:ueda", inplane="quasi-static"), examples=True)
    with pytest.raises(CommandError, match=r"--set: .*'nope'"):
        system_from_args(_args(case="example:ueda", set=["nope=1"]), examples=True)
    # without examples=True an example is no case (static, modes): the case loader says so
    with pytest.raises(CaseError, match="unknown case 'example:duffing'"):
        system_from_args(_args(case="example:duffing"))
    assert example_name(_args(case="plate-pulsatile")) is None
    assert set(EXAMPLES) >= {"lorenz", "ueda", "duffing", "van_der_pol", "chain"}


def test_a_case_with_set_and_case_set():
    args = _args(case="plate-pulsatile", set=["flow.U=2.5"],
                 case_set=["pressure.gradient_load=false"])
    case, system, p = system_from_args(args)
    assert case.name == "plate-pulsatile" and case.pressure.gradient_load is False
    assert p[system.param_index("flow.U")] == 2.5
    assert args._system is system               # remembered for the summary's "units"
    # a pulse-wave shell (a 3-dof basis) is refused: its wave loads are not condensed
    small = [f'basis.{f}=[{{m=[1], n=[2], family="c"}}]' for f in "uvw"]
    with pytest.raises(CommandError, match="--inplane quasi-static: inplane='quasi-static' is "
                                           "implemented for plates and for shells without"):
        system_from_args(_args(case="dacron-pulsewave", inplane="quasi-static", case_set=small))


def test_design_variables():
    args = _args(case="plate-pulsatile")
    _, system, p = system_from_args(args, design={"material.E": {}})
    assert [d.name for d in system.design] == ["material.E"]
    # the design variable is a parameter with the case's value (steel plate, E = 206 GPa)
    assert p[system.param_index("material.E")] == 206e9
    assert not hasattr(args, "_system")         # the design summaries keep the case's units
    with pytest.raises(CaseError, match="design: no design variables; give --design NAME"):
        system_from_args(_args(case="plate-pulsatile"), design=None)
    np.testing.assert_array_equal(p, system.defaults)   # no --set: the defaults
