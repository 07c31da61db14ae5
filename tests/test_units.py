"""Units end to end (issue 17, item 3): System.units from the physics' declaration, from_expr's
units=, ``casfsi info`` and the ``"units"`` block of the JSON summaries.

Expected units are the SI units of the quantities (Ω is a circular frequency, rad/s; U a
speed, m/s; p a pressure, Pa; ζ a ratio; modal amplitudes are displacements, m), not the
code's own output."""
import json

import casadi as ca
import pytest

from casfsi import System
from casfsi.case import load_case


def test_from_expr_units_are_kept_and_checked():
    x, p = ca.SX.sym("x", 2), ca.SX.sym("p", 1)
    s = System.from_expr(ca.vertcat(x[1], -p[0] * x[0]), x, p, param_names=["k"],
                         defaults=[4.0], labels=["q", "qd"], compile=False,
                         units={"k": "1/s^2", "q": "m", "qd": "m/s"})
    assert s.units == {"k": "1/s^2", "q": "m", "qd": "m/s"}
    with pytest.raises(ValueError, match="'speed' is not a parameter"):
        System.from_expr(x, x, labels=["q", "qd"], compile=False, units={"speed": "m/s"})


def test_case_system_units_from_the_declaration():
    case = load_case("plate-pulsatile", {"basis.u": None, "basis.v": None,
                                         "basis.w": [{"m": [1], "n": [1]}]})
    s = System.from_case(case, compile=False)
    assert {k: s.units[k] for k in ("flow.U", "flow.Omega", "pressure.p_mean",
                                    "damping.zeta", "flow.ratio")} == \
        {"flow.U": "m/s", "flow.Omega": "rad/s", "pressure.p_mean": "Pa",
         "damping.zeta": "-", "flow.ratio": "-"}
    assert s.units["w1,1"] == "m" and s.units["w1,1_dot"] == "m/s"
    assert all(s.units[o] == "-" for o in s.observables)          # w/h
    assert set(s.units) == set(s.param_names) | set(s.labels) | set(s.observables)
    assert s.state_scale == case.structure.h


def test_shell_springs_declare_their_stiffnesses():
    from casfsi.physics.parameters import case_parameters
    decl = {p.name: p for p in case_parameters(load_case("shell-isotropic"))}
    assert (decl["structure.k_axial"].kind, decl["structure.k_axial"].unit) == \
        ("designable", "N/m^2")
    assert decl["structure.k_rot"].unit == "N/rad"
    assert decl["structure.preload_Nx"].unit == "N/m"


def test_info_prints_units_and_json_has_them(tmp_path, capsys):
    from casfsi.cli import main
    out = tmp_path / "info.json"
    assert main(["info", "plate-pulsatile", "--no-build", "--json", str(out)]) == 0
    text = capsys.readouterr().out
    line = next(ln for ln in text.splitlines() if ln.strip().startswith("flow.Omega"))
    assert line.rstrip().endswith("rad/s")
    units = json.loads(out.read_text())["units"]
    assert units["flow.U"] == "m/s" and units["pressure.p_mean"] == "Pa"
    assert units["w1,1"] == "m"


def test_summary_units_come_from_the_built_system():
    import argparse

    from casfsi.commands._units import add_units, remember
    x = ca.SX.sym("x", 1)
    s = System.from_expr(-x, x, labels=["y"], compile=False, units={"y": "Pa"})
    args = argparse.Namespace(case=None)
    remember(args, s)
    assert add_units({}, args)["units"] == {"y": "Pa"}
    assert add_units({"units": "kept"}, args)["units"] == "kept"
