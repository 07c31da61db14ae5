"""Show a case: coordinates (labels), runtime parameters, sizes and the model's build time.

``casfsi info CASE`` loads a case file or a packaged case by name (``casfsi info
plate-pulsatile``), prints its coordinates and runtime parameters (value and unit, as the physics declares them)
and, when the model builder
is available, builds the System and reports its size and build time (exit status 1 if the
build fails). ``--inplane quasi-static`` builds the plate or shell System with the in-plane
inertia neglected (u, v condensed, ``System.from_case(case, inplane=...)``; a case it does not
apply to, e.g. a pulse-wave shell, is reported as not available, with the reason). ``casfsi info --list``
lists the packaged cases. ``--plot PATH`` draws the flow
speed and the transmural pressure over one pulsation period.
"""
from __future__ import annotations

import math

from ..case import Case, CaseError, list_cases, load_case
from ..physics.parameters import parameter_units
from .common import (CommandError, CommandFailed, Stopwatch, draw_figure, load_case_from_args,
                     system_from_args, timing)

CASE_ARGUMENT = "optional"


def add_arguments(parser):
    parser.add_argument("--list", action="store_true", help="list the packaged cases")
    parser.add_argument("--no-build", action="store_true",
                        help="do not build the System (case information only)")
    parser.add_argument("--inplane", choices=("dynamic", "quasi-static"), default="dynamic",
                        help="in-plane inertia of plates and shells: dynamic (default) or "
                             "quasi-static (u, v condensed; the System is on w, w_dot)")


def run(args) -> dict:
    if args.list:
        return _list()
    if args.case is None:
        raise CommandError("info: give a CASE (file or packaged name) or --list")
    case = load_case_from_args(args)
    _print_case(case)
    model = {"available": False, "reason": "not built (--no-build)"}
    build_s = None
    if not args.no_build:
        model, build_s = _build(case, args)
    summary = case.summary()
    summary.update(n_states=model.get("n_states", case.n_states), model=model,
                   timing=timing(build_s=build_s))
    draw_figure(args, summary, lambda path: _plot(case, path))
    if "error" in model:
        raise CommandFailed(f"building the model of {case.name!r} failed: {model['error']}",
                            summary)
    return summary


def _list() -> dict:
    cases = []
    for name in list_cases():
        c = load_case(name)
        cases.append({"name": name, "coordinates": c.n_coordinates, "description": c.description})
        print(f"{name:28s} {c.n_coordinates:3d} dof  {c.description}")
    return {"cases": cases}


def _print_case(case: Case):
    print(f"case {case.name}: {case.description}")
    if case.source:
        print(f"  file: {case.source}")
    s = case.structure
    geom = (f"a = {s.a} m, b = {s.b} m" if s.kind == "plate"
            else f"L = {s.L} m, R = {s.R} m, ends = {s.ends}")
    print(f"  structure: {s.kind}, {geom}, h = {s.h} m; material {case.material.kind}; "
          f"fluid {case.fluid.kind}")
    counts = ", ".join(f"{f}: {len(case.basis.coordinates_of(f))}" for f in "uvw")
    print(f"  coordinates: {case.n_coordinates} ({counts}); states: {case.n_states}")
    labels = list(case.basis.labels)
    for i in range(0, len(labels), 10):
        print("    " + " ".join(f"{lab:8s}" for lab in labels[i:i + 10]).rstrip())
    params = case.runtime_parameters()
    units = parameter_units(case)
    print(f"  runtime parameters ({len(params)}):")
    for name, value in params.items():
        print(f"    {name:28s} = {value:.6g} {units.get(name, '?')}")


def _not_available(err):
    """The model summary of a model that is not available (the reason printed too)."""
    print(f"  model: not available ({type(err).__name__}: {err})")
    return {"available": False, "reason": f"{type(err).__name__}: {err}"}, None


def _build(case: Case, args):
    """(model summary, build time) of the System of ``args`` (``case`` its loaded case), built
    the one way every command builds it (:func:`.common.system_from_args`, which also
    remembers it for the units of the JSON summary)."""
    inplane = getattr(args, "inplane", None) or "dynamic"
    try:
        with Stopwatch() as sw:
            _, system, _ = system_from_args(args)
    except (NotImplementedError, ImportError) as err:
        return _not_available(err)
    except CommandError as err:   # an --inplane the case's model does not implement
        if not isinstance(err.__cause__, NotImplementedError):
            raise
        return _not_available(err.__cause__)
    except CaseError:  # bad input, a refused build (ResourceLimitError): exit 2 as elsewhere
        raise
    except Exception as err:  # a model-builder bug: keep the case report, then fail
        msg = f"{type(err).__name__}: {err}"
        print(f"  model: build failed ({msg})")
        return {"available": False, "error": msg}, None
    build_s = getattr(system, "build_s", sw.wall_s)
    print(f"  model: {system!r}; built in {sw.wall_s:.2f} s")
    runtime = list(case.runtime_parameters())
    missing = [k for k in runtime if k not in system.param_names]
    extra = [k for k in system.param_names if k not in runtime]
    if missing or extra:
        print(f"  note: model parameters differ from the case's runtime parameters: "
              f"not in the model {missing}, not in the case {extra}")
    return ({"available": True, "n_states": system.n_states, "n_params": system.n_params,
             "param_names": list(system.param_names), "parameters_not_in_model": missing,
             "compiled": bool(getattr(system, "compiled", False)),
             "forcing_parameter": system.forcing_parameter,
             "inplane": system.meta.get("inplane", inplane),
             "hash": getattr(system, "hash", None)}, build_s)


def _plot(case: Case, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    from ..physics import waveforms as wf

    Omega = case.flow.Omega
    T = 2 * math.pi / Omega if Omega > 0 else 1.0
    t = np.linspace(0.0, T, 400)
    mean, a, b = case.flow.coefficients()
    U = wf.fourier(t, mean, a, b, Omega) if a else np.full_like(t, mean)
    pr = case.pressure
    p = wf.fourier(t, pr.p_mean, pr.a_p, pr.b_p, Omega) if pr.a_p else np.full_like(t, pr.p_mean)
    fig, (ax1, ax2) = plt.subplots(2, 1, sharex=True, figsize=(6, 5))
    ax1.plot(t, U)
    ax1.set_ylabel("U (m/s)")
    ax2.plot(t, p / 1e3)
    ax2.set_ylabel("p (kPa)")
    ax2.set_xlabel("t (s)")
    ax1.set_title(f"{case.name}: one pulsation period")
    fig.tight_layout()
    fig.savefig(path, dpi=300)
    plt.close(fig)
