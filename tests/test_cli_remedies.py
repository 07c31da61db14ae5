"""Every remedy a message names is an option that exists (issue 17: ``frc`` suggested
lowering ds_min and raising newton_max_iter, which no option set).

Two sources are read (the source text, by :mod:`ast`: string literals outside docstrings):

- the commands (``casfsi/commands/*.py``, ``casfsi/cli.py``): every ``--option`` named in
  a message must be an option of that command's parser (helper modules: of some command);
- the library (``casfsi/**`` outside the commands): every name a remedy verb ("lower",
  "raise", "increase", "refine", ...) is applied to must be a ContinuationSettings field or a
  collocation mesh size with a command-line option (``ds_min`` → ``--ds-min``) in each
  continuation command that runs such a computation.
"""
from __future__ import annotations

import ast
import dataclasses
import re
from pathlib import Path

import pytest

from casfsi.cli import build_parser, discover_commands

ROOT = Path(__file__).resolve().parents[1] / "casfsi"
OPTION = re.compile(r"(?<![\w-])--[a-z][a-z0-9]*(?:-[a-z0-9]+)*")
VERBS = r"(?:lower|raise|increase|decrease|reduce|refine|tighten|loosen)"
REMEDY = re.compile(rf"\b{VERBS}\s+((?:the\s+)?[a-z][a-z0-9_]*"
                    rf"(?:\s*(?:,|\band\b|\bor\b)\s*(?!{VERBS}\b)[a-z][a-z0-9_]*)*)")
#: words a remedy verb may be followed by that are not option names ("raise an error")
PROSE = {"the", "a", "an", "it", "its", "them", "this", "that", "and", "or", "to", "of",
         "error", "errors", "exception", "warning", "accuracy", "resolution", "order",
         "check", "design", "limit", "right"}
HELPERS = ("common.py", "_dynamics_args.py", "_design_args.py")


def _subparsers():
    parser = build_parser()
    action = next(a for a in parser._actions if a.dest == "command")
    return action.choices


def _options(sub) -> set[str]:
    """All option strings of a subparser, those of its own subparsers (qlv) included."""
    import argparse
    out = set(sub._option_string_actions)
    for action in sub._actions:
        if isinstance(action, argparse._SubParsersAction):
            for child in action.choices.values():
                out |= _options(child)
    return out


def _named(text: str, subs) -> set[str]:
    """Options of the other commands a message names ("run frc ... with --curve KIND")."""
    words = set(re.findall(r"[a-z]+", text))
    return set().union(*(_options(s) for n, s in subs.items() if n in words))


def _message_strings(path: Path):
    """String literals of ``path`` that can reach a user as a message: not docstrings, not
    the option names and help texts of ``add_argument`` calls."""
    tree = ast.parse(path.read_text())
    skip = set()
    for node in ast.walk(tree):
        if isinstance(node, (ast.Module, ast.FunctionDef, ast.ClassDef, ast.AsyncFunctionDef)):
            body = node.body
            if body and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant):
                skip.add(id(body[0].value))
        if isinstance(node, ast.Call) and getattr(node.func, "attr", None) == "add_argument":
            for sub in ast.walk(node):
                skip.add(id(sub))
    for node in ast.walk(tree):
        if id(node) in skip:
            continue
        if isinstance(node, ast.Constant) and isinstance(node.value, str):
            yield node.lineno, node.value


def _command_files():
    modules, _ = discover_commands()
    return {name: Path(mod.__file__) for name, mod in modules.items()}


def test_the_option_regex_and_the_remedy_regex_read_messages():
    assert OPTION.findall("give --ds-min 1e-9 or --newton-max-iter 20 (not a--b)") == \
        ["--ds-min", "--newton-max-iter"]
    m = REMEDY.search("corrector failed; lower ds_min, raise newton_max_iter or max_angle")
    assert m and REMEDY.findall("lower ds_min, raise newton_max_iter or max_angle") == \
        ["ds_min", "newton_max_iter or max_angle"]


@pytest.mark.parametrize("name", sorted(_command_files()))
def test_options_named_in_a_commands_messages_exist_in_its_parser(name):
    subs = _subparsers()
    own = _options(subs[name])
    path = _command_files()[name]
    missing = [(line, opt) for line, text in _message_strings(path)
               for opt in OPTION.findall(text) if opt not in own | _named(text, subs)]
    assert not missing, f"{path.name}: options named in messages but not in `casfsi {name}`: " \
                        f"{missing}"


@pytest.mark.parametrize("helper", HELPERS + ("../cli.py",))
def test_options_named_in_shared_messages_exist_in_some_command(helper):
    subs = _subparsers()
    every = set().union(*(_options(s) for s in subs.values()))
    path = (ROOT / "commands" / helper).resolve()
    missing = [(line, opt) for line, text in _message_strings(path)
               for opt in OPTION.findall(text) if opt not in every]
    assert not missing, f"{path.name}: options named in messages that no command has: {missing}"


def _library_remedies():
    """``{name: [(file, line)]}``: the names remedy verbs are applied to in the library."""
    found: dict[str, list] = {}
    for path in sorted(ROOT.rglob("*.py")):
        if "commands" in path.parts or path.name == "cli.py":
            continue
        for line, text in _message_strings(path):
            for group in REMEDY.findall(text):
                for word in re.split(r"\s*(?:,|\band\b|\bor\b)\s*", group.removeprefix("the ")):
                    if word and word not in PROSE:
                        found.setdefault(word, []).append((path.name, line))
    return found


def _settings_names() -> set[str]:
    """Names a Python user can set: dataclass fields (class-level annotations) and keyword
    parameters of the functions and methods of casfsi."""
    names = set()
    for path in ROOT.rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ClassDef):
                names |= {s.target.id for s in node.body
                          if isinstance(s, ast.AnnAssign) and isinstance(s.target, ast.Name)}
            elif isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                a = node.args
                names |= {x.arg for x in a.args + a.kwonlyargs}
    return names


def test_remedies_the_library_names_are_options_or_settings_fields():
    """A ContinuationSettings field is an option of static, frc and diagram (the commands
    whose runs print those messages); a mesh size of frc and diagram; any other name is a
    settings field or keyword a Python user sets (torus, eigen solver, waveform fit)."""
    from casfsi.continuation.core import ContinuationSettings
    fields = {f.name for f in dataclasses.fields(ContinuationSettings)}
    mesh = {"ntst", "ncol"}
    settable = _settings_names()
    found = _library_remedies()
    # the known ones are found (the regex reads the messages at all)
    assert {"ds_min", "newton_max_iter", "max_angle", "ds_max", "ntst"} <= set(found), found
    subs = _subparsers()
    bad = {}
    for word, where in found.items():
        option = "--" + word.replace("_", "-")
        if word in fields:        # continuation: static, frc and diagram all set it
            commands = ("static", "frc", "diagram")
        elif word in mesh:        # collocation: the periodic-orbit commands
            commands = ("frc", "diagram")
        elif word in settable:
            continue
        else:
            bad[word] = (where, "no option, settings field or keyword of that name")
            continue
        lacking = [c for c in commands if option not in _options(subs[c])]
        if lacking:
            bad[word] = (where, f"{option} missing in {lacking}")
    assert not bad, bad


def test_a_remedy_option_reaches_the_settings(monkeypatch):
    """--ds-min, --newton-max-iter, --max-angle, --newton-tol set the ContinuationSettings
    fields of those names (frc's branch_settings; static's _settings)."""
    import argparse
    from casfsi.commands.frc import branch_settings
    from casfsi.commands import static
    args = argparse.Namespace(ds=None, ds_max=0.05, max_steps=12, ds_min=1e-8,
                              newton_max_iter=25, max_angle=0.3, newton_tol=1e-9)
    s = branch_settings(args, progress=False)
    assert (s.ds_min, s.newton_max_iter, s.max_angle, s.newton_tol, s.ds, s.max_steps) == \
        (1e-8, 25, 0.3, 1e-9, 0.01, 12)

    class Case:
        continuation = {}
    args = argparse.Namespace(ds=None, ds_max=None, max_steps=None, ds_min=1e-12,
                              newton_max_iter=3, max_angle=None, newton_tol=None, to=2.0,
                              param="flow.U", verbosity=1)
    s = static._settings(args, Case(), 1.0, 1.0)
    assert (s.ds_min, s.newton_max_iter, s.ds_max, s.ds) == (1e-12, 3, 0.1, 0.01)
