"""Helpers shared by the ``casfsi`` subcommands: the common options
(:func:`add_model_arguments`, :func:`add_verbosity_arguments`, :func:`apply_set_parameters`),
case and system from the arguments (:func:`system_from_args`: ``example:NAME``, ``--set``,
``--case-set``, ``--inplane``, design variables), argument types
that validate values at parse time (:func:`positive_int`,
:func:`positive_float`, :func:`output_file`, :func:`figure_file`, :func:`output_dir`), JSON
summaries written before figures (:func:`draw_figure`)."""
from __future__ import annotations

import argparse
import math
import os
import stat
from pathlib import Path
from typing import Iterable

from .. import verbosity
from ..atomic import write_json as atomic_write_json
from ..case import Case, CaseError, load_case
from ..timing import Stopwatch  # noqa: F401  (re-exported: the commands' stopwatch)
from ..jsonutil import to_jsonable  # noqa: F401  (re-exported: the commands' JSON cleaner)
from ..verbosity import summary_line  # noqa: F401  (re-exported: shown even with --quiet)


class CommandError(Exception):
    """A user error on the command line; ``casfsi`` prints it without a traceback (exit 2).

    ``summary``: what was computed before the error showed (e.g. the branch when the BP
    asked for by --switch-index does not exist), written to ``--json`` all the same.
    """

    def __init__(self, message: str, summary: dict | None = None):
        super().__init__(message)
        self.summary = summary


class CommandFailed(Exception):
    """The command ran but failed; ``casfsi`` writes ``summary`` to ``--json`` (if given),
    prints the message and exits with status 1."""

    def __init__(self, message: str, summary: dict | None = None):
        super().__init__(message)
        self.summary = summary


# ---------------------------------------------------------------- argument values
def _number(text, kind):
    try:
        v = kind(text)
    except (TypeError, ValueError):
        raise argparse.ArgumentTypeError(
            f"must be {'an integer' if kind is int else 'a number'}, got {text!r}") from None
    if kind is float and not math.isfinite(v):
        raise argparse.ArgumentTypeError(f"must be finite, got {text!r}")
    return v


def int_range(lo: int, hi: int | None = None):
    """argparse type factory: an integer in [lo, hi] (hi None: no upper bound).

    >>> int_range(2, 7)("4")
    4
    """
    def convert(text) -> int:
        v = _number(text, int)
        if v < lo or (hi is not None and v > hi):
            raise argparse.ArgumentTypeError(
                f"must be an integer {'>= ' + str(lo) if hi is None else f'in {lo}..{hi}'}, "
                f"got {text!r}")
        return v
    convert.__name__ = f"int_range({lo}, {hi})"
    return convert


positive_int = int_range(1)
positive_int.__doc__ = "argparse type: an integer >= 1 (``--max-steps``, ``--n``...)."


def positive_float(text) -> float:
    """argparse type: a finite number > 0 (``--ds``, ``--ds-max``...)."""
    v = _number(text, float)
    if not v > 0.0:
        raise argparse.ArgumentTypeError(f"must be a number > 0, got {text!r}")
    return v


def finite_float(text) -> float:
    """argparse type: a finite number (``--from``, ``--to``...); rejects nan and inf."""
    return _number(text, float)


def nonneg_float(text) -> float:
    """argparse type: a finite number >= 0 (``--transient``...)."""
    v = _number(text, float)
    if not v >= 0.0:
        raise argparse.ArgumentTypeError(f"must be a number >= 0, got {text!r}")
    return v


#: Suffixes matplotlib writes (``--plot`` must name one: without it matplotlib appends .png).
FIGURE_SUFFIXES = (".png", ".pdf", ".svg", ".svgz", ".eps", ".ps", ".jpg", ".jpeg", ".tif",
                   ".tiff", ".webp", ".pgf")


def check_output_file(path, option: str = "--json", suffixes=None) -> Path:
    """Check an output file before any computation; returns ``Path(path)``.

    The target (a symlink is followed to the file it names) must be a regular file or absent
    -- a directory, device, FIFO or socket is never replaced -- with a suffix among
    ``suffixes`` when given; its folder is created when missing. Raises CommandError naming
    ``option`` otherwise.
    """
    if not str(path).strip():
        raise CommandError(f"{option or 'path'}: empty path")
    if str(path).endswith(("/", os.sep)):
        raise CommandError(f"{_where(option, path)}: names a folder; give a file name, e.g. "
                           f"{path}result{suffixes[0] if suffixes else '.json'}")
    p = Path(path)
    target = Path(os.path.realpath(p))
    if os.path.lexists(target):
        mode = os.stat(target).st_mode
        if stat.S_ISDIR(mode):
            raise CommandError(f"{_where(option, path)}: is a directory; give a file name, e.g. "
                               f"{p / ('result' + (suffixes[0] if suffixes else '.json'))}")
        if not stat.S_ISREG(mode):
            raise CommandError(f"{_where(option, path)}: exists and is not a regular file (device, "
                               f"FIFO or socket): it is never replaced; choose another path")
        if not os.access(target, os.W_OK):
            raise CommandError(f"{_where(option, path)}: the file is not writable")
    if suffixes and p.suffix.lower() not in suffixes:
        raise CommandError(f"{_where(option, path)}: the file name must end in one of "
                           f"{', '.join(suffixes)}")
    _ensure_dir(target.parent, option, path)
    return p


def check_output_dir(path, option: str = "--out") -> Path:
    """Check (and create) an output directory before any computation: an existing path must
    be a directory, a missing one is created. Raises CommandError naming ``option``."""
    if not str(path).strip():
        raise CommandError(f"{option or 'path'}: empty path")
    p = Path(path)
    if os.path.lexists(p) and not p.is_dir():
        raise CommandError(f"{_where(option, path)}: exists and is not a directory")
    _ensure_dir(p, option, path)
    return p


def _where(option, path) -> str:
    return f"{option} {path}" if option else str(path)


def _ensure_dir(folder: Path, option, path):
    anc = folder
    while not os.path.lexists(anc) and anc != anc.parent:
        anc = anc.parent
    if not anc.is_dir():
        raise CommandError(f"{_where(option, path)}: {anc} is not a directory")
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise CommandError(f"{_where(option, path)}: cannot create the folder {folder}: "
                           f"{err.strerror}") from None
    if not os.access(folder, os.W_OK | os.X_OK):
        raise CommandError(f"{_where(option, path)}: the folder {folder} is not writable")


def _arg_type(check, name, **kw):
    """An argparse type running ``check(text, option="", **kw)`` (argparse names the option)."""
    def convert(text):
        try:
            return str(check(text, option="", **kw))
        except CommandError as err:
            raise argparse.ArgumentTypeError(str(err)) from None
    convert.__name__ = name
    return convert


def finite_state(x, option: str = "--x0"):
    """``x`` (the initial state of a dynamics command) when every entry is finite; a NaN or
    inf start is bad input (CommandError naming ``option``), not an integration failure."""
    import numpy as np
    x = np.asarray(x, dtype=float)
    bad = np.flatnonzero(~np.isfinite(x))
    if bad.size:
        raise CommandError(f"{option}: the initial state must be finite; entries "
                           f"{bad.tolist()} are {x[bad].tolist()}")
    return x


def output_file(suffixes=None):
    """argparse type factory: an output file checked by :func:`check_output_file`."""
    return _arg_type(check_output_file, "output_file", suffixes=suffixes)


figure_file = _arg_type(check_output_file, "figure_file", suffixes=FIGURE_SUFFIXES)
figure_file.__doc__ = "argparse type: a figure file (``--plot``) with a matplotlib suffix."
output_dir = _arg_type(check_output_dir, "output_dir")
output_dir.__doc__ = "argparse type: an output directory checked by :func:`check_output_dir`."


# ---------------------------------------------------------------- common options
INPLANE_CHOICES = ("dynamic", "quasi-static")


def add_verbosity_arguments(parser):
    """``--quiet`` / ``--verbose`` (exclusive), stored as ``args.verbosity``
    (:mod:`casfsi.verbosity` levels; default normal)."""
    group = parser.add_mutually_exclusive_group()
    group.add_argument("--quiet", "-q", dest="verbosity", action="store_const",
                       const=verbosity.QUIET, default=verbosity.NORMAL,
                       help="print only the summary line and errors")
    group.add_argument("--verbose", "-v", dest="verbosity", action="store_const",
                       const=verbosity.VERBOSE,
                       help="also print progress and the solvers' logs (IPOPT's iterations)")


def add_model_arguments(parser):
    """``--case-set KEY=VALUE`` and ``--inplane dynamic|quasi-static``: how the model of the
    case is built (commands that build one; an option the command defines itself is kept)."""
    if "--case-set" not in parser._option_string_actions:
        parser.add_argument("--case-set", action="append", metavar="KEY=VALUE", default=None,
                            help="override any dotted key of the case file before the model "
                                 "is built, VALUE a TOML literal (e.g. "
                                 "pressure.gradient_load=false); repeatable")
    if "--inplane" not in parser._option_string_actions:
        parser.add_argument("--inplane", choices=INPLANE_CHOICES, default="dynamic",
                            help="in-plane coordinates u, v: 'dynamic' (with inertia, "
                                 "the default; their fast modes are under-resolved by "
                                 "collocation) or 'quasi-static' (condensed, w coordinates "
                                 "only: exactly for plates, by Newton's root of dΠ/du = 0 for "
                                 "shells without pulse waves)")


def apply_set_parameters(args, spec) -> None:
    """``--set`` of a command without a CASE: ``spec`` (its module's ``SET_PARAMETERS``) is a
    mapping ``{name: argument dest}`` or a callable ``spec(args)`` returning one; each
    ``--set NAME=VALUE`` sets that argument (as its own option would). ``spec == "run"``:
    the command applies ``--set`` itself. ``None``: the command has no runtime parameters,
    any ``--set`` is a :class:`CommandError` saying so. Commands with a CASE: nothing here
    (the case's runtime parameters, :func:`load_case_from_args`)."""
    items = getattr(args, "set", None)
    if hasattr(args, "case") or not items or spec == "run":
        return
    values = parse_set(items)
    names = dict(spec(args) if callable(spec) else (spec or {}))
    for name, value in values.items():
        if name not in names:
            valid = sorted(names) if names else "none (it has no runtime parameters)"
            raise CommandError(f"--set {name}: not a parameter of this command; valid: {valid}")
        dest = names[name]
        given = getattr(args, dest, None)
        if given is not None and given != value:
            raise CommandError(f"--set {name}={value:g} and --{dest.replace('_', '-')} "
                               f"{given:g} disagree: give one")
        setattr(args, dest, value)


#: ContinuationSettings fields with a command-line option in every continuation command
#: (static, frc, diagram): ``--ds-min`` sets ``ds_min`` etc. The failure messages of the
#: continuation name these fields as remedies ("lower ds_min, raise newton_max_iter").
CORRECTOR_OPTIONS = {"ds_min": "--ds-min", "newton_max_iter": "--newton-max-iter",
                     "max_angle": "--max-angle", "newton_tol": "--newton-tol",
                     "locate_tol": "--locate-tol", "locate_max_iter": "--locate-max-iter"}


def add_corrector_arguments(parser):
    """``--ds-min``, ``--newton-max-iter``, ``--max-angle``, ``--newton-tol``,
    ``--locate-tol``, ``--locate-max-iter`` (the continuation's step, corrector and event
    location controls named by its failure messages); each
    default is the command's (given in ``--help``). An option the command defines itself
    is kept."""
    from ..continuation.core import ContinuationSettings as S
    helps = {  # field: (type, help); the default is the settings' own
        "ds_min": (positive_float, "smallest arclength step: the run stops with status "
                                   "min_step below it (default {:g}; static: 1e-9 × the range)"),
        "newton_max_iter": (positive_int, "corrector iterations before a step is refused and "
                                          "halved (default {})"),
        "max_angle": (positive_float, "largest angle between consecutive tangents, rad: a "
                                      "larger turn refuses the step (default {:g})"),
        "newton_tol": (positive_float, "corrector tolerance on the residual and the last step "
                                       "(default {:g})"),
        "locate_tol": (positive_float, "arclength tolerance of the location of special points "
                                       "(default {:g})"),
        "locate_max_iter": (positive_int, "iterations of a special point's location before it "
                                          "is marked approximate (default {})")}
    have = parser._option_string_actions
    for field, option in CORRECTOR_OPTIONS.items():
        if option not in have:
            kind, text = helps[field]
            parser.add_argument(option, type=kind, default=None,
                                help=text.format(getattr(S, field)))


def corrector_settings(args) -> dict:
    """The :data:`CORRECTOR_OPTIONS` given on the command line, as ContinuationSettings
    keywords (those not given are left out: the command's defaults apply)."""
    return {field: getattr(args, field) for field in CORRECTOR_OPTIONS
            if getattr(args, field, None) is not None}


def show_progress(args, default: bool = True) -> bool:
    """Whether a command shows progress: never with ``--quiet``, always with ``--verbose``
    (or its own ``--progress``), else ``default``."""
    level = getattr(args, "verbosity", verbosity.NORMAL)
    if level <= verbosity.QUIET:
        return False
    return bool(default or level >= verbosity.VERBOSE or getattr(args, "progress", False))


def continuation_settings(**kw):
    """``ContinuationSettings(**kw)``; its ValueError becomes a CommandError (exit 2)."""
    from ..continuation.core import ContinuationSettings
    try:
        return ContinuationSettings(**kw)
    except ValueError as err:
        shown = ", ".join(f"{k}={v:g}" for k, v in kw.items()
                          if k in ("ds", "ds_min", "ds_max", "max_steps"))
        raise CommandError(f"continuation settings ({shown}): {err}") from None


def check_parameter(system, name: str, option: str = "--param") -> None:
    """One-line CommandError unless ``name`` is a parameter of ``system`` (``option``: the
    command-line option that gave it)."""
    if name not in system.param_names:
        raise CommandError(f"{option} {name}: not a parameter; valid: "
                           f"{list(system.param_names)}")


def check_scheduler(args) -> None:
    """``--scheduler dask`` needs the ``distributed`` package and ``--address``."""
    if getattr(args, "scheduler", None) != "dask":
        return
    import importlib.util
    if importlib.util.find_spec("distributed") is None:
        raise CommandError("--scheduler dask: the dask.distributed package is not installed "
                           "(pip install 'dask[distributed]'); use --scheduler process")
    if not getattr(args, "address", None):
        raise CommandError("--scheduler dask: give the scheduler's --address HOST:PORT "
                           "(or use --scheduler process for local workers)")


def parse_set(items: Iterable[str] | None) -> dict[str, float]:
    """Parse repeated ``--set NAME=VALUE`` items into ``{name: float}`` (last one wins).

    >>> parse_set(["flow.U=0.2", "damping.zeta[w1,0] = 0.05"])
    {'flow.U': 0.2, 'damping.zeta[w1,0]': 0.05}
    """
    out: dict[str, float] = {}
    for item in items or ():
        name, sep, value = str(item).partition("=")
        name, value = name.strip(), value.strip()
        if not sep or not name or not value:
            raise CommandError(f"--set {item!r}: expected NAME=VALUE, e.g. flow.U=0.2")
        try:
            out[name] = float(value)
        except ValueError:
            raise CommandError(f"--set {name}: VALUE must be a number, got {value!r}") from None
    return out


def check_set_names(case: Case, values: dict[str, float]) -> None:
    """CaseError for a name that is not a runtime parameter of ``case`` (listing the valid)."""
    valid = case.runtime_parameters()
    for name in values:
        if name not in valid:
            raise CaseError(f"--set {name}: not a runtime parameter of case {case.name!r}; "
                            f"valid: {list(valid)}")


def parse_case_set(items) -> dict:
    """``--case-set KEY=VALUE`` items as case overrides, VALUE a TOML literal.

    >>> parse_case_set(["pressure.gradient_load=false", "structure.h=0.001"])
    {'pressure.gradient_load': False, 'structure.h': 0.001}
    """
    import tomllib
    out = {}
    for item in items or ():
        key, sep, value = str(item).partition("=")
        key, value = key.strip(), value.strip()
        if not sep or not key or not value:
            raise CommandError(f"--case-set {item!r}: expected KEY=VALUE, e.g. "
                               f"pressure.gradient_load=false")
        try:
            out[key] = tomllib.loads(f"v = {value}")["v"]
        except tomllib.TOMLDecodeError:
            raise CommandError(f"--case-set {key}: VALUE must be a TOML value (true, false, "
                               f"a number, a quoted string, a list), got {value!r}") from None
    return out


def load_case_from_args(args) -> Case:
    """The case named by ``args.case`` with the ``--case-set`` overrides (any key of the
    case file) and the ``--set`` overrides (runtime parameters) applied, validated."""
    case_arg = getattr(args, "case", None)
    if case_arg is None:
        raise CommandError("a CASE (file or packaged name) is required")
    case = load_case(case_arg)
    overrides = parse_case_set(getattr(args, "case_set", None))
    if overrides:
        case = case.with_overrides(overrides)
    values = parse_set(getattr(args, "set", None))
    check_set_names(case, values)
    return case.with_overrides(values)


def check_no_model_options(args, what: str) -> None:
    """CommandError when ``--case-set`` or a non-default ``--inplane`` is given for a
    system that is not built from a case file (``what``, e.g. ``example:duffing``)."""
    if getattr(args, "case_set", None):
        raise CommandError(f"--case-set: {what} is not built from a case file; --case-set "
                           f"applies to cases (use --set on its parameters)")
    if getattr(args, "inplane", "dynamic") not in (None, "dynamic"):
        raise CommandError(f"--inplane {args.inplane}: {what} has no in-plane coordinates "
                           f"(the option is for plate and shell cases)")


#: The reference systems of :mod:`casfsi.dynamics.examples` a command that takes
#: ``system_from_args(args, examples=True)`` accepts as CASE ``example:NAME``.
EXAMPLES = ("lorenz", "ueda", "duffing", "linear_oscillator", "van_der_pol", "chain",
            "z2_parametric")


def example_name(args) -> str | None:
    """NAME when CASE is ``example:NAME``, else None. A NAME not in :data:`EXAMPLES`, or
    ``--case-set`` / a non-default ``--inplane`` with an example, is a CommandError."""
    name = str(getattr(args, "case", ""))
    if not name.startswith("example:"):
        return None
    ex = name.split(":", 1)[1]
    if ex not in EXAMPLES:
        raise CommandError(f"unknown example {ex!r}; valid: {list(EXAMPLES)}")
    check_no_model_options(args, name)
    return ex


def system_from_args(args, *, examples: bool = False, design=False):
    """``(case, system, p)``: the System named on the command line, the one way every command
    builds it, and its parameter vector with the ``--set`` values.

    - CASE ``example:NAME`` (commands calling with ``examples=True``): the reference System
      NAME of :mod:`casfsi.dynamics.examples` (:func:`example_name`), ``case`` None, ``--set``
      on its parameter names (an unknown one a CommandError);
    - a case (file or packaged name): the case with ``--case-set`` (any key) and ``--set``
      (runtime parameters, validated) applied (:func:`load_case_from_args`), its System by
      ``casfsi.System.from_case`` with ``--inplane`` (one the case does not support is a
      CommandError; other build errors, NotImplementedError/ImportError when the model of the
      case is not available, propagate);
    - ``design`` (the design commands; False: none): the design variables kept symbolic,
      names or a mapping name -> bounds, None for the case's ``[design]`` table; a System
      without any is a CaseError.

    A case's System without design variables is remembered for the ``"units"`` of the JSON
    summary (:mod:`._units`); the summaries of examples and design Systems keep theirs (none;
    the case's declared parameters, build-time ones included).
    """
    if examples:
        ex = example_name(args)
        if ex is not None:
            return (None, *_example_system(ex, args))
    case = load_case_from_args(args)
    from ..system import System  # late import: the model builder is optional
    inplane = getattr(args, "inplane", None) or "dynamic"
    kw = {} if inplane == "dynamic" and design is False else {"inplane": inplane}
    if design is not False:
        kw["design"] = design
    try:
        system = System.from_case(case, **kw)
    except (ValueError, NotImplementedError) as exc:
        if inplane == "dynamic":
            raise
        raise CommandError(f"--inplane {inplane}: {exc}") from exc
    if design is False:
        from ._units import remember; remember(args, system)  # noqa: E702  (units of the JSON)
    elif not system.design:
        raise CaseError("design: no design variables; give --design NAME or a [design] table")
    values = {k: v for k, v in parse_set(getattr(args, "set", None)).items()
              if k in system.param_names}
    return case, system, system.params(values)


def _example_system(ex: str, args):
    """(system, p) of the example ``ex`` with the ``--set`` values."""
    from ..dynamics.examples import SystemSpec
    system = SystemSpec(f"casfsi.dynamics.examples:{ex}").build()
    try:
        p = system.params(parse_set(getattr(args, "set", None)))
    except ValueError as err:
        raise CommandError(f"--set: {err}") from None
    return system, p


def timing(build_s: float | None = None, wall_s: float | None = None,
           cpu_s: float | None = None, steps: int | None = None) -> dict:
    """The ``timing`` block of a summary; ``cpu_per_step_s`` from cpu_s and steps."""
    per = cpu_s / steps if (cpu_s is not None and steps) else None
    return {"build_s": build_s, "wall_s": wall_s, "cpu_s": cpu_s, "steps": steps,
            "cpu_per_step_s": per}


def write_json(path, summary: dict) -> Path:
    """Write ``summary`` as JSON with :func:`casfsi.atomic.write_json` (numpy-safe, strict:
    NaN/inf written as null, atomic, the target's permissions kept), after
    :func:`check_output_file` (a directory, device, FIFO or socket target is a CommandError
    naming ``--json``; a symlink is followed and the file it names replaced). Returns the
    path."""
    path = Path(path)
    check_output_file(path, "--json")
    return atomic_write_json(path, summary)


def draw_figure(args, summary: dict, draw) -> None:
    """Draw the ``--plot`` figure once the results are safe.

    Writes ``summary`` to ``--json`` first (when given; ``cli`` writes it again at the end,
    with the ``"plot"`` key), then calls ``draw(path)``. A figure that cannot be drawn or
    written is ``CommandFailed`` (exit 1) with the summary kept, never a lost result.
    """
    path = getattr(args, "plot", None)
    if not path:
        return
    if getattr(args, "json", None):
        write_json(args.json, summary)
    try:
        draw(path)
    except Exception as err:  # the results are written: report the figure, keep them
        raise CommandFailed(f"--plot {path}: the figure could not be written "
                            f"({type(err).__name__}: {err}); the results are kept"
                            + (f" in {args.json}" if getattr(args, "json", None) else ""),
                            summary) from err
    summary["plot"] = str(path)


def plot_after_json(args, plot):
    """A ``plot(summary, path, title)`` callback that draws through :func:`draw_figure`
    (summary written first), for helpers that take the figure function and call it."""
    return lambda summary, path, title: draw_figure(args, summary,
                                                    lambda p: plot(summary, p, title))
