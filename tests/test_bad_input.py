"""Bad input on the command line (issue 16, items 5-7): every probe ends in its exit status
and one line ``casfsi: error: ...`` (2: bad input) or ``casfsi: failed: ...`` (1: the
computation failed, its summary kept), never a traceback, a lost result or a silent answer.

The CLI runs in-process (``casfsi.cli.main``); the argument checks run before any model is
built, so most probes take milliseconds. The few that must compute first (a finished
simulation, a failed amplitude ramp) use ``example:ueda`` or the condensed plate.
"""
from __future__ import annotations

import json
import os
import stat
import subprocess
import sys
from importlib import resources
from pathlib import Path

import pytest

from casfsi.cli import main

ROOT = Path(__file__).resolve().parents[1]
PLATE = ["plate-pulsatile"]
UEDA = ["simulate", "example:ueda", "--periods", "2", "--samples", "16"]
FRC = ["frc", "plate-pulsatile", "--inplane", "quasi-static", "--case-set",
       "pressure.gradient_load=false", "--set", "flow.U=6.806", "--set", "flow.ratio=0.03",
       "--param", "flow.Omega"]


def packaged(name: str) -> str:
    return resources.files("casfsi").joinpath("cases", f"{name}.toml").read_text()


def case_file(tmp_path, name, *subs, append="", encoding="utf-8") -> str:
    text = packaged(name)
    for old, new in subs:
        assert old in text, old
        text = text.replace(old, new, 1)
    path = tmp_path / "case.toml"
    path.write_bytes((text + append).encode(encoding))
    return str(path)


def cli(argv, capsys):
    rc = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    assert "Traceback" not in err and "Traceback" not in out
    return rc, out, err


def one_line(err: str, prefix: str) -> str:
    """The single line of ``err`` starting with ``prefix`` (other lines: progress, warnings)."""
    lines = [ln for ln in err.splitlines() if ln.startswith(prefix)]
    assert len(lines) == 1, err
    return lines[0]


def assert_error(argv, capsys, *words, code=2):
    rc, out, err = cli(argv, capsys)
    assert rc == code, err
    line = one_line(err, "casfsi: error:" if code == 2 else "casfsi: failed:")
    for w in words:
        assert w in line, line
    return line


@pytest.fixture(autouse=True)
def _in_tmp(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)


# ================================================================ item 5: output paths
def test_json_through_a_symlink_writes_the_target_and_keeps_the_link(tmp_path, capsys):
    (tmp_path / "real.json").write_text("{}")
    os.symlink("real.json", tmp_path / "link.json")
    rc, _, _ = cli(["info", *PLATE, "--no-build", "--json", "link.json"], capsys)
    assert rc == 0 and (tmp_path / "link.json").is_symlink()
    assert json.loads((tmp_path / "real.json").read_text())["case"] == "plate-pulsatile"


def test_json_onto_a_fifo_is_refused_before_the_run(tmp_path, capsys):
    os.mkfifo(tmp_path / "fifo")
    assert_error(["info", *PLATE, "--no-build", "--json", "fifo"], capsys, "--json",
                 "not a regular file")
    assert stat.S_ISFIFO(os.lstat(tmp_path / "fifo").st_mode)


def test_json_onto_a_device_is_refused(tmp_path, capsys):
    if not hasattr(os, "mknod") or os.geteuid() != 0:
        pytest.skip("creating a device node needs root")
    os.mknod(tmp_path / "null", 0o600 | stat.S_IFCHR, os.makedev(1, 3))
    assert_error(["info", *PLATE, "--no-build", "--json", "null"], capsys, "not a regular file")
    assert stat.S_ISCHR(os.lstat(tmp_path / "null").st_mode)


def test_json_onto_a_directory_is_refused_before_the_run(tmp_path, capsys):
    (tmp_path / "adir").mkdir()
    assert_error(["info", *PLATE, "--no-build", "--json", "adir"], capsys, "--json",
                 "is a directory")


def test_outputs_in_a_missing_folder_are_created(tmp_path, capsys):
    rc, _, _ = cli(UEDA + ["--plot", "nodir/x.png", "--out", "nodir2/x.npz", "--json",
                           "deep/s.json"], capsys)
    assert rc == 0
    assert (tmp_path / "nodir/x.png").stat().st_size > 0
    assert (tmp_path / "nodir2/x.npz").stat().st_size > 0
    summary = json.loads((tmp_path / "deep/s.json").read_text())
    assert summary["plot"] == "nodir/x.png" and summary["trajectory_file"].endswith("x.npz")


@pytest.mark.parametrize("option,value", [("--plot", "afile/x.png"), ("--out", "afile/x.npz"),
                                          ("--json", "afile/s.json")])
def test_output_under_a_regular_file_is_refused_before_the_run(tmp_path, capsys, option,
                                                               value):
    (tmp_path / "afile").write_text("x")
    assert_error(UEDA + [option, value], capsys, option, "is not a directory")


def test_out_needs_the_npz_suffix(capsys):
    assert_error(UEDA + ["--out", "traj.dat"], capsys, "--out", ".npz")


def test_results_are_written_before_the_figure(tmp_path, capsys, monkeypatch):
    from casfsi.commands import simulate

    def broken(*args, **kwargs):
        raise RuntimeError("no display")
    monkeypatch.setattr(simulate, "_plot", broken)
    line = assert_error(UEDA + ["--plot", "x.png", "--json", "s.json"], capsys, "--plot x.png",
                        "RuntimeError: no display", "kept", code=1)
    assert "s.json" in line
    summary = json.loads((tmp_path / "s.json").read_text())
    assert summary["signals"] and "plot" not in summary


def test_write_json_keeps_the_permissions_and_refuses_non_regular(tmp_path):
    from casfsi.commands.common import CommandError, write_json
    path = tmp_path / "s.json"
    path.write_text("{}")
    path.chmod(0o640)
    write_json(path, {"a": 1.0})
    assert stat.S_IMODE(path.stat().st_mode) == 0o640 and json.loads(path.read_text()) == {
        "a": 1.0}
    os.mkfifo(tmp_path / "fifo")
    with pytest.raises(CommandError, match="not a regular file"):
        write_json(tmp_path / "fifo", {})


def test_study_checks_its_default_summary_path(tmp_path, capsys):
    (tmp_path / "out").write_text("x")
    assert_error(["study", "convergence", "--out-dir", "out"], capsys, "--out-dir",
                 "not a directory")


# ================================================================ item 6: tracebacks
def test_non_utf8_case_file(tmp_path, capsys):
    path = tmp_path / "case.toml"
    path.write_bytes(packaged("plate_pulsatile").replace("Infinite", "Inf\xe9nite")
                     .encode("latin-1"))
    assert_error(["info", path, "--no-build"], capsys, "case:", "not UTF-8", "line 2",
                 "save it as UTF-8")


@pytest.mark.parametrize("encoding,name", [("utf-16", "UTF-16"), ("utf-32", "UTF-32")])
def test_utf16_and_utf32_case_files(tmp_path, capsys, encoding, name):
    path = case_file(tmp_path, "plate_pulsatile", encoding=encoding)
    assert_error(["info", path, "--no-build"], capsys, f"{name}-encoded", "save it as UTF-8")


def test_utf16_without_bom(tmp_path, capsys):
    path = case_file(tmp_path, "plate_pulsatile", encoding="utf-16-le")
    assert_error(["info", path, "--no-build"], capsys, "not UTF-8", "UTF-16")


def test_utf8_bom_is_accepted(tmp_path, capsys):
    path = tmp_path / "case.toml"
    path.write_bytes(b"\xef\xbb\xbf" + packaged("plate_pulsatile").encode())
    rc, out, _ = cli(["info", path, "--no-build"], capsys)
    assert rc == 0 and "case plate-pulsatile" in out


@pytest.mark.parametrize("digits", [400, 5000])
def test_huge_integer_in_a_case_file(tmp_path, capsys, digits):
    path = case_file(tmp_path, "plate_pulsatile", ("h = 0.002", "h = 1" + "0" * (digits - 1)))
    assert_error(["info", path, "--no-build"], capsys,
                 "structure.h" if digits < 4300 else "invalid TOML")


@pytest.mark.parametrize("extra,words", [
    (["--ds", "1e-9"], ["--ds 1e-09", "must be within [5e-09, 0.5]"]),
    (["--ds", "1e9"], ["--ds 1e+09", "must be within"]),
    (["--ds", "-1"], ["argument --ds", "> 0"]),
    (["--ds", "nan"], ["argument --ds", "finite"]),
    (["--max-steps", "-3"], ["argument --max-steps", ">= 1", "'-3'"]),
    (["--max-steps", "2.5"], ["argument --max-steps", "an integer"]),
    (["--switch-index", "0"], ["argument --switch-index"]),
    (["--to", "inf"], ["argument --to", "finite"]),
])
def test_static_option_values(capsys, extra, words):
    """U from 0 to 5 m/s: the step range is [1e-9, 0.1] × 5."""
    assert_error(["static", *PLATE, "--param", "flow.U", "--to", "5", *extra], capsys, *words)


@pytest.mark.parametrize("extra,words", [
    (["--from", "0", "--to", "5"], ["--from 0", "must stay > 0"]),
    (["--from", "8.3", "--to", "-1"], ["must stay > 0"]),
    (["--from", "8.3", "--to", "5.2", "--ntst", "0"], ["argument --ntst", ">= 2"]),
    (["--from", "8.3", "--to", "5.2", "--ncol", "0"], ["argument --ncol", "2..7"]),
    (["--from", "8.3", "--to", "5.2", "--ncol", "9"], ["argument --ncol", "2..7"]),
    (["--from", "8.3", "--to", "5.2", "--ds-max", "-1"], ["argument --ds-max", "> 0"]),
    (["--from", "8.3", "--to", "5.2", "--ds-max", "1e-9"],
     ["--ds-max 1e-09", "ds_min = 1e-06"]),
    (["--from", "8.3", "--to", "5.2", "--max-steps", "-1"], ["argument --max-steps"]),
])
def test_frc_option_values(capsys, extra, words):
    assert_error(FRC + extra, capsys, *words)


POINCARE = ["poincare", "example:ueda", "--param", "B", "--from", "5", "--to", "6", "--steps",
            "2", "--transient", "2", "--record", "4"]


def test_scheduler_dask_without_the_package(capsys, monkeypatch):
    import importlib.util
    find = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec",
                        lambda name, *a: None if name == "distributed" else find(name, *a))
    assert_error(POINCARE + ["--both", "--scheduler", "dask"], capsys, "--scheduler dask",
                 "not installed")
    assert_error(["lyapunov", "example:ueda", "--scheduler", "dask"], capsys,
                 "--scheduler dask")


def test_scheduler_dask_without_an_address(capsys):
    assert_error(POINCARE + ["--both", "--scheduler", "dask"], capsys, "--address")


@pytest.mark.parametrize("argv", [
    POINCARE + ["--scheduler", "serial", "--checkpoint", "afile"],
    ["lyapunov", "example:ueda", "--checkpoint", "afile"],
    ["codegen", *PLATE, "--out", "afile"],
])
def test_directory_options_pointing_at_a_file(tmp_path, capsys, argv):
    (tmp_path / "afile").write_text("x")
    assert_error(argv, capsys, "afile", "not a directory")
    assert (tmp_path / "afile").read_text() == "x"


@pytest.mark.parametrize("argv,words", [
    (POINCARE[:-2] + ["--record", "0"], ["argument --record"]),
    (POINCARE[:9] + ["1"] + POINCARE[10:], ["argument --steps", ">= 2"]),
    (UEDA[:2] + ["--periods", "-2"], ["argument --periods", "> 0"]),
    (UEDA + ["--transient", "-1"], ["argument --transient", ">= 0"]),
    (["lyapunov", "example:ueda", "--duration", "0"], ["argument --duration"]),
    (["waveform", "fit", "x.txt", "--harmonics", "0"], ["argument --harmonics"]),
    (["lyapunov", "example:ueda", "--exponents", "3"], ["--exponents 3", "2 states"]),
    (["codegen", *PLATE, "--out", "cg", "--name", "../x"], ["argument --name", "C identifier"]),
])
def test_dynamics_option_values(capsys, argv, words):
    assert_error(argv, capsys, *words)


def test_unknown_option_is_one_line(capsys):
    line = assert_error(["info", *PLATE, "--bogus"], capsys, "unrecognized arguments: --bogus")
    assert "--help" in line


def test_no_traceback_in_a_real_process(tmp_path):
    """End to end: a UTF-16 case file in a subprocess gives one line and exit status 2."""
    path = case_file(tmp_path, "plate_pulsatile", encoding="utf-16")
    r = subprocess.run([sys.executable, "-m", "casfsi.cli", "info", path, "--no-build"],
                       capture_output=True, text=True, cwd=tmp_path, timeout=300,
                       env=dict(os.environ, PYTHONPATH=str(ROOT)))
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert r.stderr.strip().splitlines() == [r.stderr.strip()]
    assert r.stderr.startswith("casfsi: error: case:")


# ================================================================ item 7: silent results
def test_infinite_damping_ratio(tmp_path, capsys):
    path = case_file(tmp_path, "plate_pulsatile", ("zeta = 0.05", "zeta = inf"))
    assert_error(["info", path, "--no-build"], capsys, "damping.zeta", "finite")


@pytest.mark.parametrize("n", ["0", "-4"])
def test_modes_n_must_be_positive(capsys, n):
    assert_error(["modes", *PLATE, "--n", n], capsys, "argument --n", ">= 1")


@pytest.mark.parametrize("value", ["adir", "fig.txt"])
def test_plot_needs_a_figure_suffix(tmp_path, capsys, value):
    assert_error(["info", *PLATE, "--no-build", "--plot", value], capsys, "argument --plot",
                 ".png")
    assert not list(tmp_path.iterdir())


@pytest.mark.parametrize("argv", [["codegen", *PLATE, "--out", "cg"], ["study", "--list"]])
def test_plot_is_rejected_by_commands_without_figures(tmp_path, capsys, argv):
    assert_error(argv + ["--plot", "x.png"], capsys, "argument --plot", "draws no figure")
    assert not (tmp_path / "x.png").exists()


def test_static_draws_its_branch(tmp_path, capsys):
    """The plate under mean flow from U = 0 to 2 m/s (far below divergence, 6.8 m/s): a
    stable branch; the figure is written and named in the summary."""
    rc, _, _ = cli(["static", *PLATE, "--param", "flow.U", "--to", "2", "--max-steps", "8",
                    "--plot", "st.png", "--json", "st.json"], capsys)
    assert rc == 0
    assert (tmp_path / "st.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert json.loads((tmp_path / "st.json").read_text())["plot"] == "st.png"


@pytest.mark.parametrize("name,subs,words", [
    ("dacron_modal", [("E_x = 0.53e6", "E_x = 2e5"), ("E_theta = 7.15e6", "E_theta = 2e5")],
     ["material.E_theta = 200000 Pa", "p R/(E h) = 2.76"]),
    ("plate_pulsatile", [("h = 0.002", "h = 2.0")], ["structure.h = 2 m", "× structure.a"]),
    ("dacron_modal", [("amplitude = 0.2515e-3", "amplitude = 10.15")],
     ["imperfection.w0", "700 × the radius"]),
    ("plate_pulsatile", [("E = 206e9", "E = 206")], ["material.E = 206 Pa", "plausible range"]),
    ("plate_pulsatile", [("zeta = 0.05", "zeta = 3.0")], ["damping.zeta = 3", "overdamped"]),
])
def test_implausible_inputs_are_warned_and_listed(tmp_path, capsys, name, subs, words):
    """The hoop strain of the 2e5 Pa graft at 100 mmHg: 13332.2 · 0.0145 / (2e5 · 0.35e-3)
    = 2.76."""
    path = case_file(tmp_path, name, *subs)
    rc, _, err = cli(["info", path, "--no-build", "--json", "w.json"], capsys)
    assert rc == 0
    line = one_line(err, "casfsi: warning:")
    for w in words:
        assert w in line, line
    listed = json.loads((tmp_path / "w.json").read_text())["warnings"]
    assert listed == [line.removeprefix("casfsi: warning: ")]


def test_packaged_cases_are_plausible(capsys):
    from casfsi.case import list_cases, load_case, plausibility_warnings
    for name in list_cases():
        assert plausibility_warnings(load_case(name)) == [], name


def test_continuation_table_unknown_key(tmp_path, capsys):
    path = case_file(tmp_path, "plate_pulsatile", append="\n[continuation]\nntsst = 20\n")
    assert_error(["info", path, "--no-build"], capsys, "continuation.ntsst", "unknown key",
                 "'ntst'", "'ds_max'")


@pytest.mark.parametrize("body,words", [("ntst = 0", ["continuation.ntst", ">= 1"]),
                                        ("ds = -0.1", ["continuation.ds", "> 0"]),
                                        ("max_steps = 2.5", ["continuation.max_steps"])])
def test_continuation_table_values(tmp_path, capsys, body, words):
    path = case_file(tmp_path, "plate_pulsatile", append=f"\n[continuation]\n{body}\n")
    assert_error(["info", path, "--no-build"], capsys, *words)


def test_continuation_table_is_read_by_static(tmp_path, capsys):
    """[continuation] max_steps = 3 is the default of --max-steps: 3 steps, 4 points; an
    explicit --max-steps wins."""
    path = case_file(tmp_path, "plate_pulsatile", append="\n[continuation]\nmax_steps = 3\n")
    rc, out, _ = cli(["static", path, "--param", "flow.U", "--to", "2", "--json", "a.json"],
                     capsys)
    assert rc == 0 and len(json.loads((tmp_path / "a.json").read_text())["branch"]["params"]["flow.U"]) \
        == 4
    rc, out, _ = cli(["static", path, "--param", "flow.U", "--to", "2", "--max-steps", "5",
                      "--json", "b.json"], capsys)
    assert rc == 0 and len(json.loads((tmp_path / "b.json").read_text())["branch"]["params"]["flow.U"]) \
        == 6


def test_frc_ramp_failure_is_a_failed_run_with_its_points_kept(tmp_path, capsys):
    """A step bound of 2e-6 cannot ramp χ from 0 to 0.03 within the ramp's 200 steps: exit 1,
    the 201 ramp points in the JSON (χ rising from 0 by at most 2e-6 per step)."""
    line = assert_error(FRC + ["--from", "8.3", "--to", "5.2", "--ntst", "10", "--ds-max",
                               "2e-6", "--max-steps", "1", "--json", "f.json"], capsys,
                        "amplitude ramp of flow.ratio failed", "points are kept in f.json",
                        code=1)
    assert "201 points" in line
    summary = json.loads((tmp_path / "f.json").read_text())
    assert summary["status"] == "ramp_failed" and summary["ramp"]["status"] == "max_steps"
    chi = summary["ramp"]["branch"]["params"]["flow.ratio"]
    assert len(chi) == 201 and chi[0] == 0.0 and 0 < chi[-1] <= 200 * 2e-6 * (1 + 1e-9)


def test_continuation_settings_errors_become_command_errors():
    from casfsi.commands.common import CommandError, continuation_settings
    with pytest.raises(CommandError, match=r"continuation settings \(ds=1, ds_max=0.1\): "
                                           r"ds_max=0.1 < \|ds\|=1"):
        continuation_settings(ds=1.0, ds_max=0.1)
    assert continuation_settings(ds=0.01, ds_max=0.1).ds == 0.01


def test_a_switch_index_beyond_the_branch_keeps_the_branch(tmp_path, capsys):
    """No BP between U = 0 and 2 m/s (divergence is at 6.8 m/s): --switch-index 1 is a user
    error found after the branch was computed; the branch is in the JSON."""
    assert_error(["static", *PLATE, "--param", "flow.U", "--to", "2", "--max-steps", "5",
                  "--switch", "BP", "--json", "s.json"], capsys,
                 "--switch-index 1: the branch has 0 BP point(s)", "kept")
    summary = json.loads((tmp_path / "s.json").read_text())
    assert summary["switched"]["status"] == "no_point"
    assert summary["branch"]["params"]["flow.U"][0] == 0.0 and len(
        summary["branch"]["params"]["flow.U"]) >= 2


def test_a_static_state_that_fails_is_a_failed_run(tmp_path, capsys, monkeypatch):
    """Non-convergence of the static start is a failure of the computation (exit 1, its
    status in the JSON), not bad input (stand-in result for the static-state solver)."""
    from types import SimpleNamespace

    from casfsi.analysis import modes
    monkeypatch.setattr(modes, "static_state", lambda system, p, **kw: SimpleNamespace(
        status="fold", message="fold at load factor 0.4 (stand-in)", q=None))
    assert_error(["static", *PLATE, "--param", "flow.U", "--to", "2", "--json", "s.json"],
                 capsys, "static state not reached", "fold at load factor 0.4", code=1)
    assert json.loads((tmp_path / "s.json").read_text())["static"]["status"] == "fold"


# ================================================================ re-probe (a16): the gaps found
def test_json_path_ending_in_a_separator_names_a_folder(tmp_path, capsys):
    """``--json newdir/`` used to write a file named ``newdir``."""
    assert_error(["info", *PLATE, "--no-build", "--json", "newdir/"], capsys, "--json", "newdir/",
                 "names a folder", "newdir/result.json")
    assert not (tmp_path / "newdir").exists()


def test_json_onto_the_case_file_is_refused(tmp_path, capsys):
    """``--json case.toml`` used to replace the case file the run read with its summary."""
    path = case_file(tmp_path, "plate_pulsatile")
    before = (tmp_path / "case.toml").read_bytes()
    assert_error(["info", path, "--no-build", "--json", "case.toml"], capsys,
                 "--json case.toml", "is the case file this run reads")
    assert (tmp_path / "case.toml").read_bytes() == before


@pytest.mark.parametrize("argv,words", [
    (UEDA + ["--plot", "s.png", "--json", "s.png"], ["--json s.png and --plot s.png",
                                                     "the same file"]),
    (UEDA + ["--out", "s.npz", "--json", "s.npz"], ["--json s.npz and --out s.npz"]),
    (["static", *PLATE, "--param", "flow.U", "--to", "2", "--checkpoint", "c", "--json",
      "c.npz"], ["--json c.npz and --checkpoint c.npz"]),
])
def test_two_outputs_on_one_file_are_refused(tmp_path, capsys, argv, words):
    """The figure used to overwrite the summary (or the trajectory), each written in turn."""
    assert_error(argv, capsys, *words)
    assert not list(tmp_path.iterdir())


def test_static_checkpoint_onto_a_fifo_is_refused_before_the_run(tmp_path, capsys):
    """``--checkpoint ck`` is saved as ``ck.npz``; a FIFO there used to be replaced by the
    branch after the run."""
    os.mkfifo(tmp_path / "ck.npz")
    assert_error(["static", *PLATE, "--param", "flow.U", "--to", "2", "--checkpoint", "ck"],
                 capsys, "--checkpoint ck.npz", "not a regular file")
    assert stat.S_ISFIFO(os.lstat(tmp_path / "ck.npz").st_mode)


def test_static_checkpoint_naming_a_folder_is_refused(tmp_path, capsys):
    """``--checkpoint adir`` (a folder, as poincare's checkpoint is) used to write adir.npz
    beside it, which ``--resume adir`` could not read."""
    (tmp_path / "adir").mkdir()
    assert_error(["static", *PLATE, "--param", "flow.U", "--to", "2", "--checkpoint", "adir"],
                 capsys, "--checkpoint adir", "is a directory", "adir/branch.npz")
    assert list(tmp_path.iterdir()) == [tmp_path / "adir"]


def test_atomic_write_never_replaces_a_non_regular_file_and_follows_links(tmp_path):
    """The writer under every checkpoint (Branch.save, sweep steps, trajectories)."""
    from casfsi.atomic import atomic_write_text
    os.mkfifo(tmp_path / "fifo")
    (tmp_path / "adir").mkdir()
    with pytest.raises(FileExistsError, match="not a regular file"):
        atomic_write_text(tmp_path / "fifo", "x")
    with pytest.raises(IsADirectoryError):
        atomic_write_text(tmp_path / "adir", "x")
    assert stat.S_ISFIFO(os.lstat(tmp_path / "fifo").st_mode) and (tmp_path / "adir").is_dir()
    (tmp_path / "real.txt").write_text("old")
    os.symlink("real.txt", tmp_path / "link.txt")
    atomic_write_text(tmp_path / "link.txt", "new")
    assert (tmp_path / "link.txt").is_symlink() and (tmp_path / "real.txt").read_text() == "new"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["adir", "fifo", "link.txt", "real.txt"]


@pytest.mark.parametrize("argv,words", [
    (UEDA + ["--duration", "3"], ["--periods 2 --duration 3", "give one"]),
    (UEDA[:2] + ["--duration", "3"], ["--duration", "example:ueda is forced"]),
    (["simulate", "example:lorenz", "--periods", "3"], ["--periods", "autonomous"]),
    (UEDA + ["--x0", "x=nan"], ["--x0", "must be finite", "[nan]"]),
    (POINCARE + ["--x0", "x=inf"], ["--x0", "must be finite"]),
    (["lyapunov", "example:ueda", "--x0", "xd=nan"], ["--x0", "must be finite"]),
    (["lyapunov", "example:ueda", "--checkpoint", "ck"], ["--checkpoint ck", "single",
                                                           "applies to sweeps"]),
    (["lyapunov", "example:ueda", "--workers", "2"], ["--workers 2", "applies to sweeps"]),
    ([a if a != "6" else "5" for a in POINCARE], ["--from 5 --to 5", "the same value"]),
    (POINCARE + ["--section", "x=0"], ["--section x=0", "forced", "stroboscopic"]),
    (POINCARE + ["--coordinate", "zz"], ["--coordinate zz", "not a state", "'xd'"]),
])
def test_dynamics_options_that_were_ignored_or_failed_late(capsys, argv, words):
    """Each used to run: a second duration ignored, a NaN start reported as a CVODES failure
    (exit 1), a one-value sweep, a section or coordinate of a forced run ignored, a single
    Lyapunov run's --checkpoint (no file written) or --workers ignored."""
    assert_error(argv, capsys, *words)


@pytest.mark.parametrize("sub,words", [
    (("m = [1, 2, 3]", "m = [1, 2, " + "9" * 30 + "]"), ["basis.w.m", "<= 10000", "1e+30"]),
    (("n = [1, 2, 3]", "n = [1, 20000]"), ["basis.w.n", "<= 10000"]),
])
def test_wave_numbers_beyond_any_buildable_basis(tmp_path, capsys, sub, words):
    """A 30-digit mode index used to pass --no-build (the build would never end)."""
    path = case_file(tmp_path, "plate_pulsatile", sub)
    assert_error(["info", path, "--no-build"], capsys, *words)


def test_imperfection_wave_number_bound(tmp_path, capsys):
    path = case_file(tmp_path, "dacron_modal", ("m = 124, n = 0", "m = 124000, n = 0"))
    assert_error(["info", path, "--no-build"], capsys, "imperfection.w0.m", "<= 10000")


@pytest.mark.parametrize("how", [["--set", "flow.U=300"], []])
def test_implausible_flow_speed_is_warned(tmp_path, capsys, how):
    """U = 300 m/s with the harmonic ratio 0.01: peak 300 · 1.01 = 303 m/s > 100 m/s."""
    path = PLATE[0] if how else case_file(tmp_path, "plate_pulsatile", ("U = 0.0", "U = 300.0"))
    rc, _, err = cli(["info", path, "--no-build", *how, "--json", "w.json"], capsys)
    assert rc == 0
    line = one_line(err, "casfsi: warning:")
    assert "flow.U = 300 m/s (peak 303 m/s)" in line and "100 m/s" in line
    assert json.loads((tmp_path / "w.json").read_text())["warnings"] == [
        line.removeprefix("casfsi: warning: ")]


def test_an_os_error_during_the_run_is_one_line_exit_1(tmp_path, capsys, monkeypatch):
    """A full disk while a command writes (stand-in: the command raises ENOSPC): one line
    ``casfsi: failed: ...`` naming the file, exit status 1, no traceback."""
    import errno
    from casfsi.commands import simulate

    def full(args):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), "traj.npz")
    monkeypatch.setattr(simulate, "run", full)
    from casfsi.cli import build_parser
    monkeypatch.setattr("casfsi.cli.build_parser", lambda: _patched(build_parser(), full))
    assert_error(UEDA, capsys, "simulate: OSError: traj.npz", "No space left on device", code=1)


def _patched(parser, run):
    for action in parser._subparsers._group_actions:
        action.choices["simulate"].set_defaults(_run=run)
    return parser


@pytest.mark.parametrize("damage", [b"PK\x03\x04garbage", b"", b"not a zip"])
def test_static_resume_of_a_damaged_checkpoint_is_one_line(tmp_path, capsys, damage):
    """A truncated or overwritten checkpoint (a zip header and garbage, empty, text) given to
    ``static --resume`` is a one-line error naming the file (was a zipfile.BadZipFile or
    EOFError traceback from numpy.load)."""
    ck = tmp_path / "ck.npz"
    ck.write_bytes(damage)
    assert_error(["static", *PLATE, "--param", "flow.U", "--to", "5", "--resume", ck], capsys,
                 "ck.npz")
