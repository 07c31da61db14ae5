"""One CLI (issue 17, item 2): every command's ``--help`` shows the common options, and
``--quiet`` / ``--verbose`` / ``--set`` do what they promise.

The expectations come from each command module's declared contract (``CASE_ARGUMENT``,
``FIGURE``, ``MODEL``; see :mod:`casfsi.commands`), read independently of the cli code that
adds the options: the help text argparse prints is parsed here.
"""
from __future__ import annotations

import contextlib
import io
import json
import re

import pytest

from casfsi import verbosity
from casfsi.cli import build_parser, discover_commands, main

MODULES, _ = discover_commands()
#: commands that build a model of a case (must take --case-set and --inplane)
MODEL_COMMANDS = {"info", "modes", "static", "frc", "simulate", "poincare", "lyapunov",
                  "codegen", "diagram", "design", "identify"}


def _help(name: str) -> str:
    out = io.StringIO()
    with contextlib.redirect_stdout(out), pytest.raises(SystemExit) as exc:
        build_parser().parse_args([name, "--help"])
    assert exc.value.code == 0
    return out.getvalue()


def _help_options(text: str) -> set[str]:
    return set(re.findall(r"(?<![\w-])--[a-z][a-z0-9-]*", text))


def test_every_known_command_is_available():
    assert set(MODULES) >= MODEL_COMMANDS | {"study", "qlv", "waveform", "chart"}


@pytest.mark.parametrize("name", sorted(MODULES))
def test_help_shows_the_common_options(name):
    mod = MODULES[name]
    opts = _help_options(_help(name))
    expected = {"--json", "--quiet", "--verbose", "--set"}
    if getattr(mod, "FIGURE", True):
        expected.add("--plot")
    if name in MODEL_COMMANDS:
        expected |= {"--case-set", "--inplane"}
    missing = expected - opts
    assert not missing, f"casfsi {name} --help lacks {sorted(missing)}"
    if not getattr(mod, "FIGURE", True):  # --plot is refused, not offered
        assert "--plot" not in opts


@pytest.mark.parametrize("name", sorted(MODEL_COMMANDS & set(MODULES)))
def test_model_commands_declare_a_model(name):
    """--case-set/--inplane follow the module's MODEL (default: a command with a CASE)."""
    mod = MODULES[name]
    assert getattr(mod, "MODEL", getattr(mod, "CASE_ARGUMENT", "required") != "none")


@pytest.mark.parametrize("name", ["static", "frc", "diagram"])
def test_continuation_commands_share_their_step_and_corrector_options(name):
    opts = _help_options(_help(name))
    assert {"--from", "--to", "--max-steps", "--ds", "--ds-max", "--ds-min",
            "--newton-max-iter", "--max-angle", "--newton-tol"} <= opts


@pytest.mark.parametrize("name", ["simulate", "poincare", "lyapunov"])
def test_one_set_of_integrator_defaults_stated_in_help(name):
    from casfsi.commands._dynamics_args import INTEGRATOR_DEFAULTS as d
    text = " ".join(_help(name).split())
    assert f"default {d['method']}" in text
    assert f"default {d['rtol']:g}" in text and f"default {d['atol']:g}" in text
    args = build_parser().parse_args([name, "example:duffing", "--param", "F", "--from", "0.1",
                                      "--to", "0.2", "--steps", "2"]
                                     if name == "poincare" else [name, "example:duffing"])
    assert (args.method, args.rtol, args.atol) == (d["method"], d["rtol"], d["atol"])


def test_sweep_steps_say_they_are_not_continuation_steps():
    for name in ("poincare", "lyapunov"):
        assert "not continuation steps" in " ".join(_help(name).split())


def test_quiet_prints_only_the_summary_line(capsys):
    assert main(["info", "plate-pulsatile", "--no-build", "--quiet"]) == 0
    out = capsys.readouterr().out.strip().splitlines()
    # one line: the command's own summary line, else cli's fallback "info: status done"
    assert len(out) == 1 and "plate-pulsatile" in out[0] or out == ["info: status done"]
    assert main(["info", "plate-pulsatile", "--no-build"]) == 0
    assert len(capsys.readouterr().out.strip().splitlines()) > 5   # the case report


def test_quiet_keeps_the_commands_own_summary_line(capsys):
    assert main(["waveform", "stand-in", "-q"]) == 0
    out = capsys.readouterr().out.strip().splitlines()
    assert len(out) == 1 and out[0].startswith("stand-in: U_mean = ")


def test_quiet_and_verbose_exclude_each_other(capsys):
    assert main(["waveform", "stand-in", "--quiet", "--verbose"]) == 2
    assert "not allowed with argument" in capsys.readouterr().err


def _tiny_nlp():
    from casfsi.optimize.nlp import NLPBuilder
    b = NLPBuilder()
    x = b.variable("x", 1, 3.0)
    b.constrain("c", x[0] - 1.0, lower=-10.0, upper=10.0)
    return b, (x[0] - 2.0) ** 2


@pytest.mark.parametrize("level, shown", [(verbosity.QUIET, False), (verbosity.NORMAL, False),
                                          (verbosity.VERBOSE, True)])
def test_ipopt_log_only_when_verbose(capfd, level, shown):
    """IPOPT writes its iteration table from C++: read the file descriptor (capfd)."""
    b, f = _tiny_nlp()
    with verbosity.using(level):
        res = b.solve(f, tol=1e-10)
    # min (x-2)^2 on -9 <= x <= 11: x = 2, the closed form
    assert res.x[0] == pytest.approx(2.0, abs=1e-6)
    text = capfd.readouterr().out
    assert ("iter" in text and "objective" in text) == shown, text[:300]


def test_continuation_ipopt_corrector_follows_the_same_setting(capfd):
    import dataclasses
    from casfsi.continuation.core import ContinuationSettings, continue_branch
    from casfsi.continuation.equilibria import EquilibriumProblem
    from problems import cubic_fold
    pr = EquilibriumProblem(cubic_fold(), "lam")
    s = ContinuationSettings(ds=0.05, ds_max=0.1, max_steps=3, corrector="ipopt")
    for level, shown in ((verbosity.NORMAL, False), (verbosity.VERBOSE, True)):
        with verbosity.using(level):
            br = continue_branch(pr, [-2.0], -2.0 + 8.0 / 3.0, dataclasses.replace(s))
        # on the curve λ = x − x³/3 (closed form) at every point
        for pt in br.points:
            x = float(pt.u[0])
            assert pt.lam == pytest.approx(x - x ** 3 / 3, abs=1e-8)
        assert ("iter" in capfd.readouterr().out) == shown


def test_set_on_commands_without_a_case(tmp_path, capsys):
    # qlv: --set a/tau1/tau2 is the same as --a/--tau1/--tau2
    j1, j2 = tmp_path / "a.json", tmp_path / "b.json"
    assert main(["qlv", "relax", "--set", "a=0.02", "--set", "tau1=0.05", "--set", "tau2=100",
                 "--t", "1", "--json", str(j1)]) == 0
    assert main(["qlv", "relax", "--a", "0.02", "--tau1", "0.05", "--tau2", "100", "--t", "1",
                 "--json", str(j2)]) == 0
    g1, g2 = json.loads(j1.read_text()), json.loads(j2.read_text())
    assert g1["G"] == g2["G"]
    assert g1["parameters"] == {"a": 0.02, "tau1": 0.05, "tau2": 100.0}
    capsys.readouterr()
    # a name the command does not have: one line naming the valid ones
    assert main(["qlv", "relax", "--set", "b=1", "--t", "1"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "--set b" in err and "'tau1'" in err
    # no runtime parameters at all: said so, never ignored
    assert main(["waveform", "stand-in", "--set", "x=1"]) == 2
    err = capsys.readouterr().err
    assert "--set x" in err and "no runtime parameters" in err
    assert main(["chart", str(j1), "--set", "x=1"]) == 2
    assert "no runtime parameters" in capsys.readouterr().err


def test_set_and_its_option_must_agree(capsys):
    assert main(["qlv", "relax", "--a", "0.03", "--set", "a=0.02", "--tau1", "0.05",
                 "--tau2", "100"]) == 2
    assert "disagree" in capsys.readouterr().err


def test_study_set_reaches_the_studys_case(monkeypatch, tmp_path, capsys):
    import sys
    import types
    seen = {}
    mod = types.ModuleType("studies.fake_case_study")
    mod.CASE = "plate-pulsatile"

    def run(quick=True, out_dir=None, model=None):
        seen["model"] = model
        return {"status": "ok"}
    mod.run = run
    monkeypatch.setitem(sys.modules, "studies.fake_case_study", mod)
    assert main(["study", "fake_case_study", "--set", "flow.U=0.25", "--out-dir",
                 str(tmp_path)]) == 0
    assert seen["model"].runtime_parameters()["flow.U"] == 0.25
    # a study whose run() takes no case: a one-line error, nothing run
    mod2 = types.ModuleType("studies.fake_fixed_study")
    mod2.run = lambda quick=True, out_dir=None: seen.setdefault("ran", True)
    monkeypatch.setitem(sys.modules, "studies.fake_fixed_study", mod2)
    capsys.readouterr()
    assert main(["study", "fake_fixed_study", "--set", "flow.U=0.25", "--out-dir",
                 str(tmp_path)]) == 2
    assert "fixes its own cases" in capsys.readouterr().err and "ran" not in seen


def test_case_set_and_inplane_reach_the_model(capsys):
    from casfsi.cli import build_parser as bp
    from casfsi.commands.common import load_case_from_args
    args = bp().parse_args(["modes", "plate-pulsatile", "--case-set", "structure.h=0.002",
                            "--set", "flow.U=0.1", "--inplane", "quasi-static"])
    case = load_case_from_args(args)
    assert float(case.structure.h) == 0.002 and case.runtime_parameters()["flow.U"] == 0.1
    assert args.inplane == "quasi-static"
    # example systems have no case file: --case-set is refused, not ignored
    assert main(["simulate", "example:duffing", "--periods", "1", "--case-set",
                 "structure.h=0.002"]) == 2
    assert "--case-set" in capsys.readouterr().err


def test_static_from_is_the_start_value():
    from casfsi.cli import build_parser as bp
    args = bp().parse_args(["static", "plate-pulsatile", "--param", "flow.U", "--from", "1",
                            "--to", "2"])
    assert (args.lam_from, args.to) == (1.0, 2.0)


def test_progress_follows_the_verbosity():
    import argparse
    from casfsi.commands.common import show_progress
    ns = lambda level, progress=False: argparse.Namespace(verbosity=level, progress=progress)
    # continuation (default off): --verbose or --progress; simulations (default on): not quiet
    assert [show_progress(ns(v), default=False) for v in (0, 1, 2)] == [False, False, True]
    assert show_progress(ns(1, progress=True), default=False)
    assert [show_progress(ns(v)) for v in (0, 1, 2)] == [False, True, True]
    assert not show_progress(ns(0, progress=True))


def test_inplane_the_case_cannot_take_is_a_one_line_error(capsys):
    small = [f'basis.{f}=[{{m=[1], n=[2], family="c"}}]' for f in "uvw"]
    assert main(["modes", "dacron-pulsewave", "--inplane", "quasi-static"]
                + [a for kv in small for a in ("--case-set", kv)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "--inplane quasi-static" in err and "pulse-wave" in err
