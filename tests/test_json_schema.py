"""Every command's JSON summary against its documented schema (docs/json.md, generated from
casfsi/commands/schema.py): each command is run cheaply through :func:`casfsi.cli.main` and
its ``--json`` output validated; the page is checked to be the schema's rendering; the
validator is checked to reject what the schema excludes."""
from __future__ import annotations

import json
from pathlib import Path

import pytest

from casfsi.cli import discover_commands, main
from casfsi.commands import schema as S

DOC = Path(__file__).resolve().parents[1] / "docs" / "json.md"
DUFFING = ["example:duffing", "--param", "Omega", "--from", "0.5", "--to", "2", "--ntst", "20"]

#: summary name → argv (cheap runs: reference systems, --no-build, few steps)
RUNS = {
    "info": ["info", "plate-pulsatile", "--no-build"],
    "info --list": ["info", "--list"],
    "modes": ["modes", "plate-pulsatile", "--n", "3"],
    "static": ["static", "plate-pulsatile", "--param", "flow.U", "--to", "5", "--max-steps", "4"],
    "frc": ["frc", *DUFFING, "--max-steps", "60", "--switch", "PD", "--curve", "PD",
            "--param2", "F", "--to2", "0.2"],
    "diagram": ["diagram", *DUFFING, "--depth", "1", "--max-steps", "20"],
    "simulate": ["simulate", "example:duffing", "--periods", "2"],
    "poincare": ["poincare", "example:linear_oscillator", "--param", "F", "--from", "0.1",
                 "--to", "0.2", "--steps", "2", "--transient", "10", "--record", "4",
                 "--scheduler", "serial"],
    "lyapunov": ["lyapunov", "example:ueda", "--transient", "10", "--duration", "20"],
    "lyapunov --param": ["lyapunov", "example:ueda", "--param", "B", "--from", "7.5", "--to",
                         "8", "--steps", "2", "--transient", "5", "--duration", "10",
                         "--section-points", "8", "--scheduler", "serial"],
    "qlv tan-delta": ["qlv", "tan-delta", "--published", "x", "--omega", "1", "10"],
    "qlv relax": ["qlv", "relax", "--published", "theta", "--t", "0", "1"],
    "waveform stand-in": ["waveform", "stand-in", "--variant", "rest"],
    "waveform fit": ["waveform", "fit", "uta_inlet_flow", "--radius", "0.015",
                     "--windkessel", "1e7,1e8,1e-9"],
    "study --list": ["study", "--list"],
    "identify": ["identify", "dacron-modal", "--data", "dacron_modal_measured",
                 "--case-set", "basis.w=[{m=[1,2,3,4,5],n=[0]}]",
                 "--case-set", "basis.u=[{m=[1,2,3],n=[0]}]",
                 "--design", "material.E_theta=1e6:3e7"],
}


def _run(argv, path: Path) -> dict:
    code = main(argv + ["--json", str(path), "--quiet"])
    assert code == 0, argv
    return json.loads(path.read_text())


def test_every_command_has_a_schema():
    modules, _ = discover_commands()
    covered = {name.split()[0] for name in S.SCHEMAS}
    assert set(modules) <= covered, set(modules) - covered


def test_the_page_is_the_schemas_rendering():
    assert DOC.read_text().strip() == S.markdown().strip(), \
        "docs/json.md is stale: regenerate it from casfsi.commands.schema.markdown()"


@pytest.mark.parametrize("name", sorted(RUNS))
def test_summary_matches_its_schema(name, tmp_path):
    summary = _run(RUNS[name], tmp_path / "out.json")
    problems = S.validate(summary, S.SCHEMAS[name])
    assert not problems, problems
    if name == "frc":   # the run reaches the first fold: a special point is validated too
        assert [sp["kind"] for sp in summary["special_points"]][:1] == ["LP"]


def test_frc_switch_summary_line_reports_the_switched_branch(capsys):
    assert main(["frc", *DUFFING, "--max-steps", "12", "--switch", "PD", "--quiet"]) == 0
    (line,) = capsys.readouterr().out.strip().splitlines()
    assert line.endswith("; switched at PD: no PD point on the branch")


def test_switched_text_names_points_and_status():
    from casfsi.commands.frc import switched_text

    class P:
        lam = 1.25

    class B:
        param, points, status = "Omega", [P()] * 41, "min_step"
    assert switched_text("PD", B()) == "; switched at PD (Omega=1.25): 41 points, status min_step"
    assert switched_text(None, None) == ""


def test_chart_summary_matches_its_schema(tmp_path):
    """chart draws the curves of an frc --curve file: a hand-written one (a straight line
    in (Omega, F)) is enough to exercise its summary."""
    src = tmp_path / "curves.json"
    src.write_text(json.dumps({"curves": [{
        "kind": "LP", "start": {"Omega": 1.0, "F": 0.1},
        "params": {"Omega": [1.0, 1.1, 1.2], "F": [0.1, 0.2, 0.3]},
        "special_points": [], "status": "left_range", "message": "done"}]}))
    summary = _run(["chart", str(src), "--plot", str(tmp_path / "c.png")], tmp_path / "c.json")
    assert not S.validate(summary, S.SCHEMAS["chart"]), S.validate(summary, S.SCHEMAS["chart"])
    assert summary["curves"] == [{"kind": "LP", "status": "left_range", "points": 3}]


def test_codegen_summary_matches_its_schema(tmp_path):
    summary = _run(["codegen", "plate-pulsatile", "--inplane", "quasi-static", "--out",
                    str(tmp_path / "gen")], tmp_path / "g.json")
    assert not S.validate(summary, S.SCHEMAS["codegen"])
    assert all(Path(p).exists() for p in summary["files"].values())


def test_units_is_an_optional_name_to_unit_mapping():
    base = {"omega": [1.0], "tan_delta": [0.1], "storage": [1.0], "G_inf": 0.9}
    schema = S.SCHEMAS["qlv tan-delta"]
    assert S.validate(base, schema) == []
    assert S.validate({**base, "units": {"omega": "rad/s"}}, schema) == []
    assert S.validate({**base, "units": {"omega": 1}}, schema)


def test_the_validator_rejects_what_the_schema_excludes():
    schema = S.SCHEMAS["qlv relax"]
    good = {"t": [0.0, 1.0], "G": [1.0, 0.9], "G_inf": 0.8,
            "parameters": {"a": 0.02, "tau1": 0.05, "tau2": 100}}
    assert S.validate(good, schema) == []
    assert S.validate({k: v for k, v in good.items() if k != "G"}, schema) == \
        ["summary: missing key 'G'"]
    assert S.validate({**good, "G_inf": "0.8"}, schema)[0].startswith("G_inf: expected number")
    assert S.validate({**good, "t": [0.0, None]}, schema)[0].startswith("t[1]:")
    assert S.validate({**good, "G_inf": True}, schema)          # a bool is not a number
    assert S.validate({**good, "warnings": [1]}, schema)        # the common keys are checked
    assert S.validate({**good, "extra": {"any": "thing"}}, schema) == []  # extra keys allowed
