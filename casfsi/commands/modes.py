"""Static state under the mean loads, then the natural frequencies (docs/physics.md §8).

``casfsi modes CASE [--set NAME=VALUE ...] [--flow quiescent|mean] [--n N]``: the nonlinear
static equilibrium under the case's mean loads is reached by pseudo-arclength continuation in
a load factor from the unloaded state q = 0 (stopping, and reporting, at a fold or branch point
before the full load), K_T by AD at q*, then the generalized eigenproblem K_T φ = ω² M φ with
the fluid added mass (or the gyroscopic state matrix with ``--flow mean``). The summary adds
``"modes": [{"omega", "f_hz", "dominant", "participation"}]`` (ω in rad/s, ascending) and
``"static": {"coordinates", "coordinates_over_h", "max_w_over_h", ...}``.
"""
from __future__ import annotations

from ..verbosity import summary_line
from .common import Stopwatch, draw_figure, positive_int, system_from_args, timing


def add_arguments(parser):
    parser.add_argument("--flow", choices=("quiescent", "mean"), default=None,
                        help="flow in the static state and modes (default: the case's "
                             "modes.flow)")
    parser.add_argument("--n", type=positive_int, default=12,
                        help="number of modes to report, >= 1 (12)")


def run(args) -> dict:
    from ..analysis.modes import run_modes
    with Stopwatch() as sw_build:
        case, system, p = system_from_args(args)
    with Stopwatch() as sw:
        res = run_modes(system, p, args.flow, args.n)
    _print(res)
    out = {"case": case.name,
            "parameters": dict(zip(system.param_names, map(float, p))),
            "n_states": system.n_states, "basis": list(system.labels[:system.n_states // 2]),
            "timing": timing(build_s=system.meta.get("build_s", sw_build.wall_s),
                             wall_s=sw.wall_s, cpu_s=sw.cpu_s, steps=res["static"]["steps"]),
            "special_points": [], **res}
    draw_figure(args, out, lambda path: _plot(res, path, case.name))
    return out


def _print(res):
    st = res["static"]
    print(f"static state: {st['status']} ({st['message']}); max |w|/h = {st['max_w_over_h']:.4g}; "
          f"{st['method']}")
    for k, m in enumerate(res["modes"], start=1):
        print(f"  mode {k:2d}: omega = {m['omega']:12.5g} rad/s  f = {m['f_hz']:10.5g} Hz  "
              f"dominant {m['dominant']}")
    if res.get("message"):
        print(res["message"])
    f = [m["f_hz"] for m in res["modes"]]
    summary_line(f"modes: {len(f)} modes" + (f", f = {min(f):.5g} .. {max(f):.5g} Hz" if f else "")
                 + f"; static state {st['status']}")


def _plot(res, path, name):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(6, 3.5))
    f = [m["f_hz"] for m in res["modes"]]
    ax.bar(range(1, len(f) + 1), f)
    ax.set_xticks(range(1, len(f) + 1), [m["dominant"] for m in res["modes"]], rotation=60)
    ax.set_xlabel("mode (dominant coordinate)")
    ax.set_ylabel("f (Hz)")
    ax.set_title(f"{name}: natural frequencies")
    from ..plotting import save_figure
    save_figure(fig, path)
    plt.close(fig)
