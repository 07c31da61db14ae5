"""Every command of the README runs as written (from a fresh folder, not the source root).

The README's code blocks (fenced and indented) are parsed here; each ``casfsi ...`` line is run
in-process through ``casfsi.cli.main`` in an empty temporary folder, with a bounded time, and
must exit 0. The Python block is executed. The set-up section must hold exactly two commands:
install + the flagship study, install + the test suite. Commands are run by default; the few
heavy ones (minutes of CPU) are marked slow, each with its reason (run with ``--full``), so no
command is left out unnoticed: a new README command runs by default.
"""
import re
import shlex
import signal
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
README = ROOT / "README.md"
#: README command (as written, without its comment) -> why it is heavy (run with --full)
HEAVY = {
    "casfsi study plate_pulsatile": "the flagship study's quick run: ~100 s CPU",
    "casfsi identify dacron-modal --data dacron_modal_measured --design "
    "material.E_theta=1e6:3e7": "IPOPT identification with continuation checks: ~1-5 min",
    "casfsi modes dacron-modal": "22-dof crimped graft, 372 half-waves: ~1 min first build",
}
TIME_LIMIT_S = {"light": 600, "heavy": 1800}


def code_blocks(text: str) -> list[list[str]]:
    """Lines of each code block: fenced (```) or indented by 4 spaces after a blank line."""
    blocks, cur, fenced, prev_blank = [], None, False, True
    for line in text.splitlines():
        if line.startswith("```"):
            if fenced:
                blocks.append(cur)
                cur, fenced = None, False
            else:
                cur, fenced = [], True
            continue
        if fenced:
            cur.append(line)
        elif line.startswith("    ") and (cur is not None or prev_blank):
            cur = [] if cur is None else cur
            cur.append(line[4:])
        elif cur is not None and line.strip():
            blocks.append(cur)
            cur = None
        if not fenced and not line.strip() and cur is not None:
            cur.append("")
        prev_blank = not line.strip()
    if cur:
        blocks.append(cur)
    return [b for b in blocks if any(s.strip() for s in b)]


def _strip_comment(line: str) -> str:
    return re.split(r"\s{2,}#", line, maxsplit=1)[0].strip()


def shell_lines() -> list[str]:
    return [_strip_comment(s) for b in code_blocks(README.read_text())
            if not any("import " in s for s in b) for s in b if s.strip()]


def casfsi_commands() -> list[str]:
    cmds = []
    for line in shell_lines():
        for part in line.split("&&"):
            part = part.strip()
            if part.startswith("casfsi "):
                cmds.append(part)
    return cmds


def test_readme_has_exactly_two_setup_commands():
    setup = [s for s in shell_lines() if "pip install" in s]
    assert setup == ["python3 -m pip install -e . && casfsi study plate_pulsatile",
                     "python3 -m pip install -e '.[test]' && python3 -m pytest"]


def test_the_commands_are_found_and_heavy_ones_are_in_the_readme():
    cmds = casfsi_commands()
    assert len(cmds) >= 10 and "casfsi study plate_pulsatile" in cmds
    assert set(HEAVY) <= set(cmds), "HEAVY lists a command the README no longer has"


class _Timeout(Exception):
    pass


def _run_bounded(argv, seconds):
    """casfsi.cli.main(argv) with SIGALRM after ``seconds`` (the bounded time)."""
    from casfsi import cli

    def alarm(*_):
        raise _Timeout(f"{' '.join(argv)}: more than {seconds} s")
    old = signal.signal(signal.SIGALRM, alarm)
    signal.alarm(seconds)
    try:
        return cli.main(argv)
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)


def _params():
    out = []
    for cmd in casfsi_commands():
        marks = [pytest.mark.slow] if cmd in HEAVY else []
        out.append(pytest.param(cmd, marks=marks, id=cmd[7:60]))
    return out


@pytest.mark.parametrize("command", _params())
def test_readme_command_runs_as_written(command, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)                       # a fresh folder: no source tree around
    monkeypatch.syspath_prepend(str(ROOT))            # `studies` as installed by pip -e
    argv = shlex.split(command)[1:]
    rc = _run_bounded(argv, TIME_LIMIT_S["heavy" if command in HEAVY else "light"])
    out, err = capsys.readouterr()
    assert rc == 0, f"{command}: exit {rc}\n{err[-2000:]}"
    if argv[0] == "study" and len(argv) > 1 and not argv[1].startswith("-"):
        assert "quick run" in out                     # the default run is the quick form
        assert (tmp_path / "out" / "studies" / f"{argv[1]}.json").is_file()


def test_readme_python_block_runs(tmp_path, monkeypatch):
    blocks = [b for b in code_blocks(README.read_text()) if any("import " in s for s in b)]
    assert blocks, "the README has a Python example"
    monkeypatch.chdir(tmp_path)
    for b in blocks:
        ns = {}
        exec(compile("\n".join(b), "README.md", "exec"), ns)     # noqa: S102
        if "duffing" in ns:
            sys_ = ns["duffing"]
            assert sys_.forcing_parameter == "Omega" and sys_.n_states == 2
        if "plate" in ns:
            assert ns["plate"].n_states == 58
