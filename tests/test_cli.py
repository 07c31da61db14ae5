"""The casfsi command line: discovery, common options, info, study, JSON output."""
import json
import math
import re
import sys
import types

import numpy as np
import pytest

from casfsi import cli
from casfsi.case import list_cases, load_case
from casfsi.commands.common import CommandError, parse_set, to_jsonable, write_json


def _run(argv, capsys):
    rc = cli.main(argv)
    out, err = capsys.readouterr()
    return rc, out, err


@pytest.mark.parametrize("name", list_cases())
def test_info_on_every_packaged_case(name, tmp_path, capsys):
    path = tmp_path / "info.json"
    rc, out, err = _run(["info", name, "--no-build", "--json", str(path)], capsys)
    assert rc == 0, err
    case = load_case(name)
    summary = json.loads(path.read_text())
    assert summary["case"] == name
    assert summary["n_coordinates"] == case.basis.size
    assert summary["coordinates"] == list(case.basis.labels)
    assert summary["parameters"] == case.runtime_parameters()
    assert summary["n_states"] == 2 * case.basis.size
    assert set(summary["timing"]) == {"build_s", "wall_s", "cpu_s", "steps", "cpu_per_step_s"}
    assert case.basis.labels[-1] in out


def test_info_accepts_a_file_path(tmp_path, capsys):
    src = load_case("dacron-modal").source
    rc, out, _ = _run(["info", src, "--no-build"], capsys)
    assert rc == 0 and "dacron-modal" in out and "w372,0" in out


def test_set_overrides_runtime_parameters(tmp_path, capsys):
    path = tmp_path / "s.json"
    rc, _, err = _run(["info", "shell-isotropic", "--no-build", "--set", "flow.U=0.2",
                       "--set", "flow.a_v[2]=-0.01", "--set", "flow.Omega=7.5",
                       "--json", str(path)], capsys)
    assert rc == 0, err
    p = json.loads(path.read_text())["parameters"]
    assert (p["flow.U"], p["flow.a_v[2]"], p["flow.Omega"]) == (0.2, -0.01, 7.5)
    assert p["flow.a_v[1]"] == 0.13741                            # untouched entries stay


@pytest.mark.parametrize("item, message", [
    ("flow.speed=1", r"--set flow\.speed: not a runtime parameter.*valid: \['flow\.U'"),
    ("structure.h=0.003", r"--set structure\.h: not a runtime parameter"),   # build-time key
    ("flow.U", r"expected NAME=VALUE"),
    ("flow.U=fast", r"VALUE must be a number"),
])
def test_set_rejects_bad_items(item, message, capsys):
    rc, _, err = _run(["info", "plate-pulsatile", "--no-build", "--set", item], capsys)
    assert rc == 2
    assert err.startswith("casfsi: error: ") and "Traceback" not in err
    assert re.search(message, err)


def test_case_errors_are_clean(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    with open(load_case("plate-pulsatile").source) as fh:
        text = fh.read()
    bad.write_text(text.replace("h = 0.002", "h = -0.001"))
    rc, _, err = _run(["info", str(bad), "--no-build"], capsys)
    assert rc == 2
    assert err.strip() == "casfsi: error: structure.h: must be > 0, got -0.001"
    rc, _, err = _run(["info", "no-such-case"], capsys)
    assert rc == 2 and "packaged" in err


def test_info_list(capsys):
    rc, out, _ = _run(["info", "--list"], capsys)
    assert rc == 0
    assert [line.split()[0] for line in out.strip().splitlines()] == list(list_cases())


def test_info_builds_the_model(tmp_path, capsys):
    path = tmp_path / "m.json"
    rc, out, err = _run(["info", "plate-pulsatile", "--json", str(path)], capsys)
    assert rc == 0, err
    s = json.loads(path.read_text())
    # the plate model is part of the package: "not available" here is a regression
    assert s["model"]["available"], s["model"].get("reason")
    assert s["model"]["n_states"] == 58                 # 29 coordinates, first-order form
    assert s["model"]["forcing_parameter"] == "flow.Omega"
    assert s["model"]["param_names"] == list(load_case("plate-pulsatile").runtime_parameters())
    assert s["timing"]["build_s"] >= 0.0


def test_info_plot(tmp_path, capsys):
    path = tmp_path / "w.png"
    rc, _, err = _run(["info", "shell-isotropic", "--no-build", "--plot", str(path)], capsys)
    assert rc == 0, err
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_missing_or_broken_command_modules_do_not_break_the_others(monkeypatch, capsys):
    real = cli.importlib.import_module

    def fake(name, *a):
        if name == "casfsi.commands.study":
            raise RuntimeError("broken on purpose")
        return real(name, *a)

    monkeypatch.setattr(cli.importlib, "import_module", fake)
    monkeypatch.setattr(cli, "COMMANDS", cli.COMMANDS + ("nonexistent",))
    rc, _, err = _run(["study", "anything", "--quick"], capsys)
    assert rc == 2 and "'study' is not available: RuntimeError: broken on purpose" in err
    rc, _, err = _run(["nonexistent"], capsys)
    assert rc == 2 and "not implemented yet" in err
    rc, out, _ = _run(["info", "plate-pulsatile", "--no-build"], capsys)
    assert rc == 0 and "w1,1" in out


def test_study_runs_a_study_module_and_writes_its_json(monkeypatch, tmp_path, capsys):
    calls = {}

    def run(quick=False, out_dir=None):
        calls.update(quick=quick, out_dir=out_dir)
        return {"case": "fake", "value": np.float64(2.5)}

    import studies  # noqa: F401  (part of the repository: a failing import is a regression)
    monkeypatch.setitem(sys.modules, "studies.fake_study",
                        types.SimpleNamespace(run=run, __name__="studies.fake_study"))
    rc, _, err = _run(["study", "fake-study", "--quick", "--out-dir", str(tmp_path)], capsys)
    assert rc == 0, err
    assert calls["quick"] is True and str(calls["out_dir"]) == str(tmp_path)
    assert json.loads((tmp_path / "fake_study.json").read_text()) == {"case": "fake",
                                                                      "value": 2.5}
    rc, _, err = _run(["study", "surely_not_a_study"], capsys)
    assert rc == 2 and "not found" in err


def test_parse_set():
    assert parse_set(["flow.U=0.2", "damping.zeta[w1,0] = 1e-2", "flow.U=0.3"]) == {
        "flow.U": 0.3, "damping.zeta[w1,0]": 0.01}
    with pytest.raises(CommandError, match="NAME=VALUE"):
        parse_set(["=1"])


def test_write_json_is_numpy_safe_strict_and_atomic(tmp_path):
    path = tmp_path / "sub" / "out.json"
    summary = {"a": np.arange(3), "f": np.float32(0.5), "z": np.complex128(1 - 2j),
               "nan": math.nan, "inf": np.inf, "b": np.bool_(True), "t": (1, 2)}
    write_json(path, summary)
    back = json.loads(path.read_text(), parse_constant=lambda c: pytest.fail(f"wrote {c}"))
    assert back == {"a": [0, 1, 2], "f": 0.5, "z": [1.0, -2.0], "nan": None, "inf": None,
                    "b": True, "t": [1, 2]}
    assert [p.name for p in path.parent.iterdir()] == ["out.json"]   # no temporary left
    with pytest.raises(TypeError):
        write_json(path, {"bad": object()})
    assert json.loads(path.read_text()) == back                     # old file intact
    assert to_jsonable({1: 2}) == {"1": 2}


def test_system_from_args_applies_the_set_values():
    import argparse

    from casfsi.commands.common import system_from_args
    args = argparse.Namespace(case="plate-pulsatile", set=["flow.U=3.5", "damping.zeta=0.02"])
    case, system, p = system_from_args(args)
    assert case.flow.U == 3.5
    assert p[system.param_index("flow.U")] == 3.5
    assert p[system.param_index("damping.zeta")] == 0.02
    assert system.n_states == 2 * case.basis.size


def test_info_reports_a_failing_model_build(monkeypatch, tmp_path, capsys):
    from casfsi import system

    def broken(case, **kw):
        raise RuntimeError("model bug")

    monkeypatch.setattr(system.System, "from_case", staticmethod(broken))
    path = tmp_path / "f.json"
    rc, out, err = _run(["info", "plate-pulsatile", "--json", str(path)], capsys)
    assert rc == 1 and "casfsi: failed: building the model" in err
    assert "w1,1" in out                                # the case report came first
    assert json.loads(path.read_text())["model"]["error"] == "RuntimeError: model bug"

    def missing(case, **kw):
        raise NotImplementedError("shells later")

    monkeypatch.setattr(system.System, "from_case", staticmethod(missing))
    rc, out, _ = _run(["info", "plate-pulsatile"], capsys)
    assert rc == 0 and "model: not available (NotImplementedError: shells later)" in out
