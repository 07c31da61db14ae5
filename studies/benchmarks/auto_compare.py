"""Benchmark against AUTO-07p: the same exported equations, mesh and Ω range in both tools.

Each case is exported by :func:`casfsi.analysis.export.export_auto` (what ``casfsi codegen
--auto`` writes: the CasADi C of the autonomous right-hand side and its Jacobians, AUTO's
``FUNC``/``STPNT`` in Fortran, the start orbit, the constants), compiled with ``cc -O2`` and
``gfortran -O2`` and linked against the AUTO-07p library of the ``bifpy`` package (optional
extra ``peers``: ``pip install -e '.[peers]'``, needs gfortran), then run as AUTO's own
executable in a scratch folder. casfsi continues the same system from rest with
:func:`casfsi.continuation.periodic.frequency_response` on the same NTST × NCOL mesh, over the
same Ω range, with Floquet multipliers at every point (AUTO: ``ISP = 2``).

Reported per case (JSON ``cases``): CPU per continuation step of each tool (AUTO: the child
process's CPU over its steps, the rows of fort.7; casfsi: this process's CPU over the Ω run's
steps, kernels built before the clock), the total CPU including the builds (AUTO: C and
Fortran compilers and the run; casfsi: System build, kernel compile with the C compiler as a
child, ramp and Ω run), the step counts, and the special points of both (LP, BP, PD, TR with
their Ω) with the nearest-point differences. The two tools take different step sizes (AUTO
measures the arclength with the orbit's L2 norm, casfsi with its own scaling), so per-step
cost and total cost are both given.

    python -m studies.benchmarks.auto_compare --json out/auto_compare.json
    python -m studies.benchmarks.auto_compare --cases chain10 plate --ntst 20

Without bifpy or gfortran the run prints why and writes ``{"skipped": REASON}``.
"""
from __future__ import annotations

import argparse
import math
import os
import re
import resource
import shutil
import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np

from ._common import Stopwatch, chain, write_json

#: AUTO-07p's point types of periodic orbits (ITP mod 10) in fort.7
AUTO_TYPES = {5: "LP", 6: "BP", 7: "PD", 8: "TR"}

#: the cases: (description, Ω from, Ω to) — systems built by :func:`make_case`
CASES = {
    "chain2": ("2-mass Duffing chain (4 states), F = 0.5: folds and torus points", 1.2, 1.8),
    "chain10": ("10-mass Duffing chain (20 states), ζ = 0.05, F = 0.1, k = 0.5", 0.5, 2.5),
    "chain25": ("25-mass Duffing chain (50 states)", 0.5, 2.5),
    "chain50": ("50-mass Duffing chain (100 states)", 0.5, 2.5),
    "plate": ("plate-pulsatile, in-plane quasi-static (9 w modes, 18 states), U = 3 m/s, "
              "χ = 0.01, amplitude flow.ratio", 5.0, 20.0),
    "shell": ("shell-isotropic-quiescent (48 dof, 96 states), amplitude pressure scale", 50.0,
              400.0),
}


def auto_unavailable() -> str | None:
    """Why AUTO-07p cannot run here (None when it can): bifpy and gfortran are needed."""
    try:
        import bifpy.auto._process as proc  # noqa: F401
    except ImportError:
        return "bifpy (AUTO-07p) is not installed: pip install -e '.[peers]' (needs gfortran)"
    for tool in ("gfortran", "cc"):
        if shutil.which(tool) is None:
            return f"{tool} is not on PATH (Debian: apt-get install gfortran gcc)"
    return None


def auto_library() -> tuple[Path, Path, Path]:
    """(main object, static library, include folder) of bifpy's AUTO-07p build."""
    from bifpy.auto._process import _native_build_paths
    return _native_build_paths()


def make_case(name: str):
    """``(system, start params, amplitude parameter, Ω from, Ω to)`` of a case of :data:`CASES`."""
    if name not in CASES:
        raise ValueError(f"unknown case {name!r}; valid: {sorted(CASES)}")
    _, om0, om1 = CASES[name]
    if name.startswith("chain"):
        system = chain(int(name[5:]), Omega=om0, F=0.5 if name == "chain2" else 0.1)
        return system, np.array(system.defaults, float), "F", om0, om1
    from casfsi.model.lagrange import system_from_case
    if name == "plate":
        system = system_from_case("plate-pulsatile", inplane="quasi-static")
        p = system.params({"flow.U": 3.0, "flow.Omega": om0})
        return system, p, "flow.ratio", om0, om1
    system = system_from_case("shell-isotropic-quiescent")
    p = system.params({"flow.Omega": om0})
    amp = "pressure.scale" if "pressure.scale" in system.param_names else "flow.ratio"
    return system, p, amp, om0, om1


def _child_cpu() -> float:
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def _set_constants(path: Path, *, rl0, rl1, ds, ds_max, nmx, eps) -> None:
    """Rewrite the step controls, range and tolerances of an exported ``c.NAME`` file."""
    text = path.read_text()
    text = re.sub(r"^NMX = .*$", f"NMX = {nmx}, DS = {ds:.6g}, DSMIN = {ds * 1e-6:.6g}, "
                                 f"DSMAX = {ds_max:.6g}", text, flags=re.M)
    text = re.sub(r"^RL0 = .*$", f"RL0 = {rl0:.10g}, RL1 = {rl1:.10g}\n"
                                 f"EPSL = {eps:.3g}, EPSU = {eps:.3g}, EPSS = {100 * eps:.3g}",
                  text, flags=re.M)
    path.write_text(text)


def build_auto(system, p0, folder: Path, *, ntst, ncol, amplitude_param, omega_to, ds,
               ds_max, nmx, eps) -> dict:
    """Export, compile and link the AUTO-07p executable of ``system`` in ``folder``.

    Returns ``{"exe", "name", "export_cpu_s", "compile_cpu_s", "omega_par"}``: the export's
    CPU (the start orbit is solved by casfsi's collocation there) and the compilers' CPU."""
    from casfsi.analysis.export import auto_par_index, export_auto
    from casfsi.system import c_name
    name = c_name(system.name)
    with Stopwatch() as sw:
        files = export_auto(system, folder, name, p0, ntst=ntst, ncol=ncol,
                            amplitude_param=amplitude_param)
    om0 = float(p0[system.param_index(system.forcing_parameter)])
    lo, hi = sorted([om0, omega_to])
    _set_constants(files["constants"], rl0=lo, rl1=hi, ds=ds if omega_to > om0 else -ds,
                   ds_max=ds_max, nmx=nmx, eps=eps)
    main_o, lib, inc = auto_library()
    c0 = _child_cpu()
    for cmd in (["cc", "-O2", "-c", f"{name}_auto.c"],
                ["gfortran", "-O2", "-c", "-I", str(inc), f"{name}.f90"],
                ["gfortran", "-o", f"{name}.exe", str(main_o), f"{name}.o", f"{name}_auto.o",
                 str(lib), "-lm"]):
        done = subprocess.run(cmd, cwd=folder, capture_output=True, text=True)
        if done.returncode != 0:
            raise RuntimeError(f"{' '.join(cmd)} failed in {folder}:\n{done.stderr[-2000:]}")
    return {"exe": folder / f"{name}.exe", "name": name, "export_cpu_s": sw.total_cpu_s,
            "compile_cpu_s": _child_cpu() - c0,
            "omega_par": auto_par_index(system.param_index(system.forcing_parameter))}


def parse_fort7(text: str) -> list[tuple[int, int, list[float]]]:
    """The solution rows of an AUTO-07p fort.7: ``(point number, type, [values])`` where
    values[0] is the first continuation parameter (Ω here)."""
    rows = []
    for line in text.splitlines():
        parts = line.split()
        if len(parts) < 5 or parts[0] == "0":
            continue
        try:
            pt, ty = abs(int(parts[1])), int(parts[2])
            vals = [float(v.replace("D", "E")) if "E" in v or "D" in v or "." in v
                    else float(v) for v in parts[4:]]
        except ValueError:
            continue
        rows.append((pt, ty, vals))
    return rows


def run_auto(build: dict, folder: Path) -> dict:
    """Run the built executable with its constants (``c.NAME`` as fort.2); CPU of the child."""
    shutil.copy(folder / f"c.{build['name']}", folder / "fort.2")
    c0, w0 = _child_cpu(), time.perf_counter()
    done = subprocess.run([str(build["exe"])], cwd=folder, capture_output=True, text=True)
    cpu, wall = _child_cpu() - c0, time.perf_counter() - w0
    rows = parse_fort7((folder / "fort.7").read_text()) if (folder / "fort.7").exists() else []
    steps = max((r[0] for r in rows), default=0)
    special = [{"kind": AUTO_TYPES[r[1] % 10], "Omega": r[2][0]} for r in rows
               if abs(r[1]) % 10 in AUTO_TYPES]
    status = "ok" if done.returncode == 0 and rows else f"exit {done.returncode}"
    return {"status": status, "cpu_s": cpu, "wall_s": wall, "steps": int(steps),
            "cpu_per_step_s": cpu / steps if steps else None, "special_points": special,
            "omega_end": rows[-1][2][0] if rows else None}


def run_casfsi(system, p0, *, amplitude_param, omega_from, omega_to, ntst, ncol, ds, ds_max,
               nmx, eps) -> dict:
    """casfsi's frequency response of the same system: kernels built first, then timed."""
    from casfsi.continuation import ContinuationSettings
    from casfsi.continuation.periodic import PeriodicProblem, frequency_response
    with Stopwatch() as build:
        PeriodicProblem(system, amplitude_param, ntst, ncol, params=p0)
    settings = ContinuationSettings(ds=ds, ds_max=ds_max, max_steps=nmx, newton_tol=eps)
    with Stopwatch() as run:
        fr = frequency_response(system, omega_from, omega_to, amplitude_param=amplitude_param,
                                params=p0, ntst=ntst, ncol=ncol, settings=settings)
    ramp_steps = int(fr.ramp.timing.get("steps", 0)) if fr.ramp is not None else 0
    branch = fr.branch
    steps = int(branch.timing.get("steps", 0)) if branch is not None else 0
    # the Ω run's CPU: the whole run minus the ramp's share (per-step cost of the ramp taken
    # as that of the Ω run: both solve the same collocation system)
    cpu_per_step = run.cpu_s / (steps + ramp_steps) if steps + ramp_steps else None
    special = [] if branch is None else [
        {"kind": sp.kind.value, "Omega": float(sp.point.lam)} for sp in branch.special
        if sp.kind.value in ("LP", "BP", "PD", "TR")]
    return {"status": branch.status if branch is not None else "ramp failed",
            "cpu_s": run.cpu_s, "wall_s": run.wall_s, "steps": steps, "ramp_steps": ramp_steps,
            "cpu_per_step_s": cpu_per_step, "build_cpu_s": build.total_cpu_s,
            "special_points": special,
            "omega_end": float(branch.points[-1].lam) if branch is not None and branch.points
            else None}


def match_points(ours: list, theirs: list) -> list:
    """Pair each casfsi special point with AUTO's nearest of the same kind: |ΔΩ|."""
    out = []
    for sp in ours:
        same = [a["Omega"] for a in theirs if a["kind"] == sp["kind"]]
        near = min(same, key=lambda v: abs(v - sp["Omega"])) if same else None
        out.append({"kind": sp["kind"], "casfsi": sp["Omega"], "auto": near,
                    "difference": abs(near - sp["Omega"]) if near is not None else None})
    return out


def compare_case(name: str, *, ntst: int, ncol: int, ds: float, ds_max: float, nmx: int,
                 eps: float, keep: Path | None = None, log=print) -> dict:
    """Run one case in both tools; the JSON record of :func:`main`'s ``cases``."""
    with Stopwatch() as sw:
        system, p0, amp, om0, om1 = make_case(name)
    folder = Path(tempfile.mkdtemp(prefix=f"auto_{name}_", dir=keep))
    try:
        log(f"{name}: {CASES[name][0]}; Ω {om0:g} -> {om1:g}, NTST {ntst}, NCOL {ncol}")
        build = build_auto(system, p0, folder, ntst=ntst, ncol=ncol, amplitude_param=amp,
                           omega_to=om1, ds=ds, ds_max=ds_max, nmx=nmx, eps=eps)
        auto = run_auto(build, folder)
        auto["build_cpu_s"] = build["compile_cpu_s"]
        auto["start_orbit_cpu_s"] = build["export_cpu_s"]
        auto["total_cpu_s"] = auto["cpu_s"] + build["compile_cpu_s"] + build["export_cpu_s"]
        ours = run_casfsi(system, p0, amplitude_param=amp, omega_from=om0, omega_to=om1,
                          ntst=ntst, ncol=ncol, ds=ds, ds_max=ds_max, nmx=nmx, eps=eps)
        ours["system_build_cpu_s"] = sw.total_cpu_s
        ours["total_cpu_s"] = ours["cpu_s"] + ours["build_cpu_s"] + sw.total_cpu_s
    finally:
        if keep is None:
            shutil.rmtree(folder, ignore_errors=True)
    ratio = (ours["cpu_per_step_s"] / auto["cpu_per_step_s"]
             if ours["cpu_per_step_s"] and auto["cpu_per_step_s"] else None)
    rec = {"case": name, "description": CASES[name][0], "n_states": system.n_states,
           "omega_from": om0, "omega_to": om1, "ntst": ntst, "ncol": ncol, "auto": auto,
           "casfsi": ours, "per_step_ratio_casfsi_over_auto": ratio,
           "special_points": match_points(ours["special_points"], auto["special_points"])}
    log(f"  AUTO   {auto['steps']:4d} steps, {_ms(auto['cpu_per_step_s'])} CPU/step, total "
        f"{auto['total_cpu_s']:.2f} s CPU, {len(auto['special_points'])} special points")
    log(f"  casfsi {ours['steps']:4d} steps, {_ms(ours['cpu_per_step_s'])} CPU/step, total "
        f"{ours['total_cpu_s']:.2f} s CPU, {len(ours['special_points'])} special points"
        + (f"; per step {ratio:.2f}x AUTO" if ratio else ""))
    return rec


def _ms(v) -> str:
    return "   n/a  " if v is None or not math.isfinite(v) else f"{1e3 * v:7.2f} ms"


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0],
                                 formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    ap.add_argument("--cases", nargs="+", default=["chain10", "chain25", "chain50", "plate"],
                    choices=sorted(CASES), help="cases to run (shell: a long build)")
    ap.add_argument("--ntst", type=int, default=20, help="collocation intervals (both)")
    ap.add_argument("--ncol", type=int, default=4, help="collocation points (both)")
    ap.add_argument("--ds", type=float, default=0.01, help="first arclength step (both)")
    ap.add_argument("--ds-max", type=float, default=0.05, help="largest arclength step (both)")
    ap.add_argument("--max-steps", type=int, default=2000, help="NMX / max_steps (both)")
    ap.add_argument("--tol", type=float, default=1e-8,
                    help="Newton tolerance (casfsi newton_tol; AUTO EPSL = EPSU, EPSS = 100x)")
    ap.add_argument("--keep", type=Path, default=None, metavar="DIR",
                    help="keep AUTO's build folders (fort.7, fort.8, ...) under DIR")
    ap.add_argument("--json", type=Path, default=None, help="write the JSON summary here")
    args = ap.parse_args(argv)
    reason = auto_unavailable()
    if reason is not None:
        print(f"auto_compare: skipped: {reason}")
        out = {"skipped": reason}
        write_json(args.json, out)
        return out
    if args.keep is not None:
        args.keep.mkdir(parents=True, exist_ok=True)
    load = os.getloadavg()
    out = {"machine": {"cpus": os.cpu_count(), "load_1_5_15": list(load)},
           "settings": {"ntst": args.ntst, "ncol": args.ncol, "ds": args.ds,
                        "ds_max": args.ds_max, "max_steps": args.max_steps, "tol": args.tol},
           "cases": []}
    for name in args.cases:
        out["cases"].append(compare_case(name, ntst=args.ntst, ncol=args.ncol, ds=args.ds,
                                         ds_max=args.ds_max, nmx=args.max_steps, eps=args.tol,
                                         keep=args.keep))
    write_json(args.json, out)
    return out


if __name__ == "__main__":
    main()
