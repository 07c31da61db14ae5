"""Quasi-linear viscoelasticity of woven Dacron: loss tangent, relaxation, fits (physics.md §11).

``casfsi qlv tan-delta --a A --tau1 T1 --tau2 T2 --omega W [W ...] [--json PATH] [--plot PNG]``
writes ``{"omega", "tan_delta", "storage", "G_inf"}`` (storage: the reduced storage modulus G',
same normalisation as G; ω in rad/s). ``--published theta|x`` takes a, τ1, τ2 of Table 6.3.

``casfsi qlv relax [--a A --tau1 T1 --tau2 T2 | --published DIR] [--t T ...] [--plot PNG]``:
G(t) at the times given (s), G(∞); the figure shows the published functions of both directions
(and the given one).

``casfsi qlv fit --extension-x CSV --extension-theta CSV --relaxation-x CSV
--relaxation-theta CSV [--t0-x S --rate-x G ...] [--plot PREFIX]``: the two-step fit of the
reference (hyperelastic law from the extension curves, then k, a, τ1, τ2 per direction and with
one common k), then the joint intervals of all parameters (step-1 uncertainty included). CSV rows: time (s), Green strain, 2nd Piola–Kirchhoff stress (Pa). Ramp inputs
default to the published t0 and rates. ``--synthetic DIR`` first writes synthetic CSVs from the
published tables (1 % noise) into DIR and fits those. Figures: PREFIX_extension.png,
PREFIX_relaxation.png.
"""
from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from ..viscoelastic.plots import fit_figures
from .common import CommandError, output_file

CASE_ARGUMENT = "none"
DIRECTIONS = ("x", "theta")


def SET_PARAMETERS(args) -> dict:
    """``--set NAME=VALUE`` names of the subcommand (each the same as its option): relax,
    tan-delta: a (-), tau1, tau2 (s); fit: the ramps t0_x, t0_theta (s), rate_x, rate_theta
    (1/s)."""
    if getattr(args, "qlv_command", None) == "fit":
        return {f"{k}_{d}": f"{k}_{d}" for k in ("t0", "rate") for d in DIRECTIONS}
    return {"a": "a", "tau1": "tau1", "tau2": "tau2"}


def add_arguments(parser):
    sub = parser.add_subparsers(dest="qlv_command", metavar="SUBCOMMAND")
    common = argparse.ArgumentParser(add_help=False)
    # also accepted after the subcommand; SUPPRESS keeps a value given before it
    common.add_argument("--json", metavar="PATH", default=argparse.SUPPRESS, type=output_file(),
                        help="write the JSON summary to PATH")
    common.add_argument("--plot", metavar="PATH", default=argparse.SUPPRESS, type=output_file(),
                        help="write the figure(s) to PATH (fit: a PREFIX)")
    common.add_argument("--set", action="append", metavar="NAME=VALUE", default=argparse.SUPPRESS,
                        help="a parameter by name, as its option (relax, tan-delta: a, tau1, "
                             "tau2; fit: t0_x, t0_theta, rate_x, rate_theta); repeatable")
    loud = common.add_mutually_exclusive_group()
    loud.add_argument("--quiet", "-q", dest="verbosity", action="store_const", const=0,
                      default=argparse.SUPPRESS, help="print only the summary line and errors")
    loud.add_argument("--verbose", "-v", dest="verbosity", action="store_const", const=2,
                      default=argparse.SUPPRESS, help="also print progress and solver logs")
    rel = argparse.ArgumentParser(add_help=False)
    rel.add_argument("--a", type=float, help="spectrum amplitude a (-)")
    rel.add_argument("--tau1", type=float, help="short relaxation time τ1 (s)")
    rel.add_argument("--tau2", type=float, help="long relaxation time τ2 (s)")
    rel.add_argument("--published", choices=DIRECTIONS,
                     help="use a, τ1, τ2 of Table 6.3 for this direction")
    p = sub.add_parser("tan-delta", parents=[common, rel], help="loss tangent and storage "
                       "modulus over frequency")
    p.add_argument("--omega", type=float, nargs="+", required=True, metavar="W",
                   help="angular frequencies, rad/s")
    p = sub.add_parser("relax", parents=[common, rel], help="reduced relaxation function G(t)")
    p.add_argument("--t", type=float, nargs="+", default=[0.0, 0.01, 0.1, 1.0, 10.0, 100.0,
                                                          1000.0], metavar="T", help="times, s")
    p = sub.add_parser("fit", parents=[common], help="two-step fit to extension and "
                       "ramp-and-hold data (CSV)")
    for d in DIRECTIONS:
        p.add_argument(f"--extension-{d}", metavar="CSV", help=f"extension curve, {d} test")
        p.add_argument(f"--relaxation-{d}", metavar="CSV", help=f"ramp-and-hold, {d} test")
        p.add_argument(f"--t0-{d}", type=float, help=f"end of the {d} ramp, s (published)")
        p.add_argument(f"--rate-{d}", type=float, help=f"{d} ramp rate, 1/s (published)")
    p.add_argument("--synthetic", metavar="DIR", help="write synthetic CSVs (published "
                   "tables, 1 %% noise) to DIR and fit them")
    p.add_argument("--seed", type=int, default=1, help="noise seed for --synthetic")


def run(args) -> dict:
    cmd = getattr(args, "qlv_command", None)
    if cmd is None:
        raise CommandError("qlv: give a subcommand: fit, relax or tan-delta")
    return {"tan-delta": _tan_delta, "relax": _relax, "fit": _fit}[cmd](args)


def _relaxation(args):
    from ..viscoelastic.relaxation import ReducedRelaxation
    given = [args.a, args.tau1, args.tau2]
    if args.published is not None:
        if any(v is not None for v in given):
            raise CommandError("qlv: give either --published or --a, --tau1, --tau2")
        return ReducedRelaxation.published(args.published)
    if any(v is None for v in given):
        raise CommandError("qlv: give --a, --tau1 and --tau2 (or --published theta|x)")
    try:
        return ReducedRelaxation(a=args.a, tau1=args.tau1, tau2=args.tau2)
    except ValueError as err:
        raise CommandError(f"qlv: {err}") from None


def _tan_delta(args) -> dict:
    G = _relaxation(args)
    w = np.asarray(args.omega, float)
    if np.any(w < 0) or not np.all(np.isfinite(w)):
        raise CommandError(f"qlv tan-delta: --omega must be finite and >= 0, got {args.omega}")
    out = {"omega": w.tolist(), "tan_delta": G.tan_delta(w).tolist(),
           "storage": G.storage(w).tolist(), "G_inf": G.G_inf}
    for wi, td, st in zip(w, out["tan_delta"], out["storage"]):
        print(f"ω = {wi:10.4g} rad/s   tan δ = {td:.6g}   G' = {st:.6g}")
    print(f"G(∞) = {G.G_inf:.6g}")
    if getattr(args, "plot", None):
        from ..viscoelastic.plots import plot_dynamic_moduli
        print(f"figure: {plot_dynamic_moduli({args.published or 'given': G}, args.plot, marks=tuple(w[w > 0]))}")
    return out


def _relax(args) -> dict:
    from ..viscoelastic.relaxation import ReducedRelaxation
    G = _relaxation(args)
    t = np.asarray(args.t, float)
    if np.any(t < 0) or not np.all(np.isfinite(t)):
        raise CommandError(f"qlv relax: --t must be finite and >= 0, got {args.t}")
    g = G.G(t)
    for ti, gi in zip(t, g):
        print(f"t = {ti:10.4g} s   G = {gi:.6g}")
    if getattr(args, "plot", None):
        from ..viscoelastic.plots import plot_relaxation
        curves = {d: ReducedRelaxation.published(d) for d in ("theta", "x")}
        if args.published is None:
            curves["given"] = G
        print(f"figure: {plot_relaxation(curves, args.plot)}")
    return {"t": t.tolist(), "G": g.tolist(), "G_inf": G.G_inf,
            "parameters": {"a": G.a, "tau1": G.tau1, "tau2": G.tau2}}


def _fit(args) -> dict:
    from ..viscoelastic import fit as F
    from ..viscoelastic.hyperelastic import ExponentialLaw
    from ..viscoelastic.relaxation import ReducedRelaxation
    t_start = time.perf_counter()
    if args.synthetic:
        paths = write_synthetic(Path(args.synthetic), seed=args.seed)
        for key, path in paths.items():
            setattr(args, key, str(path))
    ext, tests = [], {}
    for d in DIRECTIONS:
        e, r = getattr(args, f"extension_{d}"), getattr(args, f"relaxation_{d}")
        try:
            if e:
                ext.append(F.UniaxialData.from_csv(e, d))
            if r:
                ramp = F.PUBLISHED_RAMPS[d]
                hist = F.RampHold(rate=getattr(args, f"rate_{d}") or ramp.rate,
                                  t0=getattr(args, f"t0_{d}") or ramp.t0)
                tests[d] = (F.UniaxialData.from_csv(r, d), hist)
        except (OSError, ValueError) as err:
            raise CommandError(f"qlv fit: {err}") from None
    if not ext or not tests:
        raise CommandError("qlv fit: need extension data (--extension-x/--extension-theta) and "
                           "ramp-and-hold data (--relaxation-x/--relaxation-theta), or "
                           "--synthetic DIR")
    start_law = ExponentialLaw(0.1e6, {"0,2": 400.0, "1,1": -20.0, "3,0": 8.0})
    start_rel = {d: ReducedRelaxation(0.02, 0.05, 100.0) for d in tests}
    print("qlv fit: step 1 (hyperelastic law from the extension curves) ...", flush=True)
    law, step1 = F.fit_hyperelastic(ext, start_law)
    _print_fit(step1)
    per = {}
    for d, (data, hist) in tests.items():
        print(f"qlv fit: step 2, {d} (k, a, τ1, τ2) ...", flush=True)
        k, rels, res = F.fit_relaxation(data, hist, law, start_rel[d])
        per[d] = (k, rels[d], res)
        _print_fit(res)
    print("qlv fit: common k for both directions ...", flush=True)
    k, rels, common = F.fit_relaxation_common_k(
        tests, law, {d: per[d][1] for d in tests}, k0=float(np.mean([v[0] for v in per.values()])))
    _print_fit(common)
    print("qlv fit: joint intervals (step-1 uncertainty included) ...", flush=True)
    joint = F.joint_intervals(ext, tests, law, k, rels)
    _print_fit(joint)
    summary = {"law": {"C": law.C, "c": law.c}, "step1": step1.summary(),
               "step2": {d: v[2].summary() for d, v in per.items()},
               "common_k": common.summary(), "joint": joint.summary(), "k": k,
               "relaxation": {d: {"a": r.a, "tau1": r.tau1, "tau2": r.tau2, "G_inf": r.G_inf}
                              for d, r in rels.items()},
               "wall_s": round(time.perf_counter() - t_start, 2)}
    if getattr(args, "plot", None):
        summary["figures"] = [str(p) for p in fit_figures(args.plot, ext, tests, law, k, rels)]
        print("figures: " + ", ".join(summary["figures"]))
    return summary


def _print_fit(res):
    for n, v, (lo, hi), ok in zip(res.names, res.values, res.ci95,
                                  (res.identifiable[n] for n in res.names)):
        print(f"  {n:12s} {v:12.5g}   95 % CI [{lo:.5g}, {hi:.5g}]"
              f"{'' if ok else '   NOT IDENTIFIABLE'}")
    for note in res.notes:
        print(f"  note: {note}")
    print(f"  rms residual {res.rms:.4g} Pa ({res.message})")


def write_synthetic(folder: Path, seed: int = 1, noise: float = 0.01, k: float = 1.082) -> dict:
    """Synthetic CSVs: extension from Table 6.1, ramp-and-hold from Table 6.1 × k and Table
    6.3 (published t0, rates), Gaussian noise ``noise`` × peak; returns {argument: path}."""
    from ..viscoelastic import fit as F
    from ..viscoelastic.hyperelastic import TABLE_6_1, ExponentialLaw
    from ..viscoelastic.relaxation import ReducedRelaxation
    folder.mkdir(parents=True, exist_ok=True)
    law = ExponentialLaw.from_mapping(TABLE_6_1)
    rng = np.random.default_rng(seed)
    out = {}
    for d in DIRECTIONS:
        ramp = F.PUBLISHED_RAMPS[d]
        ext = F.synthetic_extension(law, d, ramp.max_strain(np.inf), noise=noise, rng=rng)
        out[f"extension_{d}"] = ext.to_csv(folder / f"extension_{d}.csv")
    for d in DIRECTIONS:
        ramp = F.PUBLISHED_RAMPS[d]
        rel = F.synthetic_relaxation(law.scaled(k), d, ReducedRelaxation.published(d), ramp,
                                     noise=noise, rng=rng)
        out[f"relaxation_{d}"] = rel.to_csv(folder / f"relaxation_{d}.csv")
    return out
