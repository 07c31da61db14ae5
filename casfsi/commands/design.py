"""Design against resonance: K collocated periodic orbits and the design variables in one NLP.

``casfsi design CASE --spec FILE [--design NAME[=LO:HI[:START]] ...] [--warm BRANCH.npz]``:
the forced periodic orbits at the band frequencies of the spec (and optionally the peak orbit
with Ω free) are unknowns of one IPOPT problem with the design variables
(:mod:`casfsi.optimize.resonance`); objective "amplitude" (the largest max-over-period
amplitude of the spec's response measure over the orbits) or "minimize:NAME"; constraints
``max_amplitude``, a compliance window (% per 100 mmHg) and a minimum natural frequency.
Starting orbits: ``--warm`` (a saved frequency-response Branch on the same mesh), else a
frequency response ramping ``amplitude_param``, else Newton from the loaded static state.
The summary adds ``"design"``: design values (start, optimum), amplitudes per orbit before
and after (node maximum and the polished maximum on the collocation polynomials),
constraint values, IPOPT status and history, and ``"band_response"``: the frequency response
over the band (continuation in Ω between the band orbits) at the start and the optimized
design (spec ``band_response = false`` skips it). ``--plot``: the response over the band
before/after and the design-variable history.

**Checkpoints.** ``--checkpoint DIR`` stores each finished stage of the run in DIR
(:class:`casfsi.stages.StageCache`: ``start.npz``, the starting orbits; ``solve.npz``, the
IPOPT result; ``band.npz``, the band responses), keyed by a hash of the spec, the options and
the model; after Ctrl-C or a kill, the same command with ``--resume DIR`` reuses the stored
stages and computes the rest. IPOPT itself restarts from the stored starting orbits (its
iterate, barrier parameter and filter are not saved), so a run interrupted inside IPOPT
repeats its iterations; IPOPT being deterministic, the optimum is that of the uninterrupted
run bit for bit.
"""
from __future__ import annotations

from ..verbosity import summary_line
from .common import Stopwatch, plot_after_json


def add_arguments(parser):
    from ._design_args import add_design_arguments
    parser.add_argument("--spec", required=True, metavar="FILE",
                        help="design specification (TOML/JSON, see casfsi.commands._design_args)")
    parser.add_argument("--warm", metavar="BRANCH", default=None,
                        help="warm start: a saved frequency-response Branch (.npz)")
    parser.add_argument("--checkpoint", metavar="DIR", default=None,
                        help="store each finished stage (starting orbits, IPOPT result, band "
                             "responses) in DIR")
    parser.add_argument("--resume", metavar="DIR", default=None,
                        help="reuse the stages stored by --checkpoint DIR (same spec and "
                             "options) and compute the rest")
    add_design_arguments(parser)


def run(args) -> dict:
    import dataclasses

    from ._design_args import command_summary, load_design_spec, parse_design, plot_design
    from .common import system_from_args
    from ..optimize.resonance import DesignResult, Orbit, ResonanceDesign
    from ..optimize.static import Compliance, MinFrequency
    spec = load_design_spec(args.spec)
    with Stopwatch() as sw_build:     # --design wins over the spec's [design] table
        case, system, p = system_from_args(args, design=parse_design(args.design)
                                           or spec["design"])
    stages = _stages(args, spec, system, p)
    with Stopwatch() as sw:
        rd = ResonanceDesign(system, None, spec["amplitude"], omegas=spec["omegas"],
                             peak=spec["peak"], ntst=spec["ntst"],
                             ncol=spec["ncol"], params=p, measure=spec["measure"])
        rd.orbits = [Orbit(**o) for o in stages.run("start", lambda: [
            dataclasses.asdict(o) for o in _start(args, spec, rd, system, p)])]
        if spec["compliance"]:
            c = spec["compliance"]
            rd.constraints.append(Compliance(system, c.get("lower"), c.get("upper"), c.get("x")))
        if spec["min_frequency"]:
            m = spec["min_frequency"]
            rd.constraints.append(MinFrequency(system, m["label"], m["f_hz"]))
        kw = {"tol": args.tol} if args.tol else {}
        res = DesignResult(**stages.run("solve", lambda: dataclasses.asdict(rd.solve(
            spec["objective"], max_amplitude=spec["max_amplitude"], max_iter=args.max_iter,
            expand=spec["expand"], **kw))))
        band = stages.run("band", lambda: _band_responses(rd, res)) \
            if spec["band_response"] else None
    _print(res)
    return command_summary(case, system, p, sw_build, sw, res, "design",
                           {"amplitude": spec["amplitude"], "spec": str(args.spec),
                            "band_response": band},
                           plot_after_json(args, plot_design), args.plot, "design against resonance")


def _start(args, spec, rd, system, p):
    """The starting orbits (``ResonanceDesign.start``): from ``--warm``, a frequency response
    ramping ``amplitude_param`` or Newton from the static state."""
    import numpy as np
    branch = None
    if args.warm:
        from ..continuation.branch import Branch
        branch = Branch.load(args.warm)
    x_rest = None
    if branch is None and spec["amplitude_param"] is None:
        from ..analysis.modes import static_state
        st = static_state(system, p)
        x_rest = np.concatenate([st.q, np.zeros(st.q.size)])
    return rd.start(branch=branch, x_rest=x_rest, amplitude_param=spec["amplitude_param"])


def _stages(args, spec, system, p):
    """The run's :class:`casfsi.stages.StageCache` (``--checkpoint``/``--resume`` DIR; a
    cache in memory only without them), keyed by the spec, the options and the model."""
    import os

    from ..stages import StageCache
    from .common import CommandError
    if args.resume and args.checkpoint and os.path.abspath(args.resume) != \
            os.path.abspath(args.checkpoint):
        raise CommandError(f"--resume {args.resume} --checkpoint {args.checkpoint}: give the "
                           f"same folder (the stages are continued in place)")
    if args.resume and not os.path.isdir(args.resume):
        raise CommandError(f"--resume {args.resume}: no such folder of stored stages (a run "
                           f"interrupted before its first stage: rerun without --resume)")
    folder = args.resume or args.checkpoint
    key = {"spec": spec, "system": str(system.hash), "params": [float(v) for v in p],
           "max_iter": args.max_iter, "tol": args.tol, "warm": args.warm}
    if folder is None:
        return _NoStages()
    return StageCache(folder, key, resume=bool(args.resume))


class _NoStages:
    """Stages computed in turn, nothing stored (no --checkpoint)."""

    @staticmethod
    def run(name, compute):
        return compute()


def _band_responses(rd, res):
    """Frequency responses over the band (continuation in Ω from the lowest band orbit to
    the highest band frequency) at the start and at the optimized design; None with fewer
    than two band orbits."""
    band = [(k, o) for k, o in enumerate(rd.orbits) if not o.is_peak]
    if len(band) < 2:
        return None
    lo = min(band, key=lambda ko: ko[1].omega)
    hi = max(o.omega for _, o in band)
    names = [dv.name for dv in rd.design]
    d_opt = [res.design[n] for n in names]
    return {"start": rd.band_response(rd.design_values(), lo[1].u, lo[1].omega, hi),
            "optimum": rd.band_response(d_opt, res.orbits[lo[0]], lo[1].omega, hi)}


def _print(res):
    summary_line(f"IPOPT: {res.status} after {res.iterations} iterations ({res.wall_s:.2f} s)")
    for name, v in res.design.items():
        print(f"  {name:24s} {v:.6g}  (start {res.design_start[name]:.6g})")
    for a, a0 in zip(res.amplitudes, res.amplitudes_start):
        kind = "peak" if a["peak"] else "band"
        print(f"  {kind} Ω = {a['omega']:.6g} rad/s: amplitude {a0:.6g} -> {a['amplitude']:.6g}")
    for k, v in res.constraints.items():
        print(f"  {k}: {v}")
    if res.message:
        print(res.message)
