"""Frequency responses of the dacron-pulsewave graft near its first axisymmetric resonance for
three wave speeds (3.6 m/s, Moens–Korteweg, infinite) and the flux-terms ablation (physics.md §7.5).

The excitation frequency Ω (``flow.Omega``: the first harmonic of flow and pressure, rad/s) is
continued across the w1,0 resonance (35.76 Hz, ≈ 225 rad/s, mean-flow modes) by orthogonal
collocation; the orbit at the start is the settled CVODES response from the static state
(damping ζ = 0.1 makes transients decay within ~10 periods). Amplitudes are max over a period
of |w1,0|/h and |w2,0|/h (modal coordinates). Special points LP/PD/BP/TR with their Ω.

**Reduced basis (documented truncation, not the 51-dof reference set):** axisymmetric
w (m = 1..6), u (m = 1..4) and one v2 companion (v1,2,c, the schema needs a v group): the
first axisymmetric resonance involves only n = 0 coordinates at linear order; the n = 2
modes are not excited by the axisymmetric loads (docs/physics.md §5.2) and are left out, so their
instabilities are not detected here.

Run: ``python -m studies.pulse_wave_frc [--quick]`` from the repository root; results (JSON,
figure) in ``out/pulse_wave_frc/`` (not committed).
"""
from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from casfsi import load_case
from casfsi.continuation.collocation import PeriodicProblem
from casfsi.continuation.core import ContinuationSettings, continue_branch
from casfsi.continuation.periodic import orbit_from_simulation
from casfsi.model.lagrange import system_from_case
from casfsi.analysis.modes import static_state

#: the reduced basis of the study (see the module docstring)
BASIS = {"basis.w": [{"m": [1, 2, 3, 4, 5, 6], "n": [0]}],
         "basis.u": [{"m": [1, 2, 3, 4], "n": [0]}],
         "basis.v": [{"m": [1], "n": [2], "family": "c"}]}
SPEEDS = (3.6, "moens-korteweg", "infinite")
OUT = Path("out/pulse_wave_frc")


def study_case(wave_speed, flux_terms=False, basis=None):
    """dacron-pulsewave with the study basis, a wave speed and the flux-terms switch."""
    ov = dict(BASIS if basis is None else basis)
    ov["flow.wave_speed"] = wave_speed
    ov["pulse_wave.flux_terms"] = flux_terms
    return load_case("dacron-pulsewave", ov)


def _pulsations(names):
    return [k for k in names if k.startswith(("flow.a_v[", "flow.b_v[", "pressure.a_p[",
                                              "pressure.b_p["))]


def response(case, omega_from=170.0, omega_to=290.0, ntst=30, ncol=4, ds_max=4.0,
             max_steps=300, progress=True, backend="mx"):
    """(branch, summary) of the Ω-continuation of a case (see the module docstring)."""
    t0 = time.perf_counter()
    system = system_from_case(case, compile=True, backend=backend)
    build_s = time.perf_counter() - t0
    pwm = system.meta.get("pulse_wave")
    if pwm and max(omega_from, omega_to) > pwm["Omega_max_at_wave_speed"]:
        raise ValueError(f"Ω up to {max(omega_from, omega_to)} rad/s exceeds the "
                         f"{pwm['Omega_max_at_wave_speed']:.4g} rad/s the x-quadrature "
                         f"integrates exactly at c0 = {pwm['wave_speed']:.4g} m/s")
    p = system.params({"flow.Omega": omega_from})
    p0 = system.params({k: 0.0 for k in _pulsations(system.param_names)}, base=p)
    st = static_state(system, p0)
    if st.status != "converged":
        raise RuntimeError(f"static state: {st.message}")
    x0 = np.concatenate([st.q, np.zeros(st.q.size)])
    prob = PeriodicProblem(system, "flow.Omega", ntst=ntst, ncol=ncol, params=p)
    u0 = orbit_from_simulation(prob, omega_from, x0, periods=25, tol=1e-9)
    settings = ContinuationSettings(ds=1.0, ds_min=1e-4, ds_max=ds_max, max_steps=max_steps,
                                    lam_min=min(omega_from, omega_to),
                                    lam_max=max(omega_from, omega_to),
                                    direction=1 if omega_to > omega_from else -1,
                                    progress=progress, progress_every=10,
                                    newton_tol=1e-9)
    t1 = time.perf_counter()
    br = continue_branch(prob, u0, omega_from, settings)
    h = case.structure.h
    pts = br.points
    rec = {
        "case": case.name, "wave_speed": case.flow.wave_speed,
        "wave_speed_m_s": case.wave_speed, "flux_terms": list(case.pulse_wave.flux_terms),
        "basis": list(system.labels[:system.n_states // 2]), "n_states": system.n_states,
        "ntst": ntst, "ncol": ncol, "build_s": build_s, "backend": backend,
        "continuation_s": time.perf_counter() - t1, "status": br.status, "message": br.message,
        "pulse_wave": system.meta.get("pulse_wave"),
        "static_w_over_h": {lab: float(v / h) for lab, v in
                            zip(system.labels, st.q) if lab.startswith("w")},
        "Omega": [float(pt.lam) for pt in pts],
        "stable": [bool(pt.stability.stable) if pt.stability is not None else None for pt in pts],
        "w1,0/h": [pt.record["amplitude"]["w1,0"] / h for pt in pts],
        "w2,0/h": [pt.record["amplitude"]["w2,0"] / h for pt in pts],
        "special_points": [{"kind": sp.kind.value, "Omega": float(sp.point.lam),
                            "w1,0/h": sp.point.record["amplitude"]["w1,0"] / h,
                            "w2,0/h": sp.point.record["amplitude"]["w2,0"] / h}
                           for sp in br.special],
    }
    for lab in ("w1,0/h", "w2,0/h"):
        k = int(np.argmax(rec[lab]))
        rec[f"peak {lab}"] = {"Omega": rec["Omega"][k], "value": rec[lab][k]}
    return br, rec


def plot(records, path):
    """w1,0 and w2,0 (max over the period, /h) vs Ω: stable solid, unstable dashed,
    special points labelled."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
    for rec in records:
        lab = f"c0 = {rec['wave_speed']}" + (" + flux" if rec["flux_terms"] else "")
        Om = np.array(rec["Omega"])
        stab = np.array([s is not False for s in rec["stable"]])
        for ax, key in zip(axes, ("w1,0/h", "w2,0/h")):
            y = np.array(rec[key])
            line = None
            for mask, ls in ((stab, "-"), (~stab, "--")):
                ym = np.where(mask, y, np.nan)
                if np.any(mask):
                    kw = {"color": line.get_color()} if line is not None else {"label": lab}
                    (line,) = ax.plot(Om, ym, ls, **kw)
            for sp in rec["special_points"]:
                ax.plot(sp["Omega"], sp[key], "o", color=line.get_color(), ms=4)
                ax.annotate(sp["kind"], (sp["Omega"], sp[key]), fontsize=7,
                            textcoords="offset points", xytext=(3, 3))
    for ax, key in zip(axes, ("w1,0", "w2,0")):
        ax.set_xlabel("Ω (rad/s)")
        ax.set_ylabel(f"max |{key}| / h")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="coarser mesh and steps")
    ap.add_argument("--only", default=None, help="run only this wave speed (or 'ablation')")
    ap.add_argument("--range", type=float, nargs=2, default=(170.0, 290.0),
                    metavar=("FROM", "TO"), help="Ω range, rad/s")
    ap.add_argument("--ds-max", type=float, default=None, help="largest arclength step")
    ap.add_argument("--tag", default="", help="suffix of the output file names")
    ap.add_argument("--backend", default="mx", choices=("sx", "mx"),
                    help="model backend (same numbers; MX compiles the §7 tables compactly)")
    from studies._common import StudyStages, add_resume_argument
    add_resume_argument(ap)
    args = ap.parse_args(argv)
    OUT.mkdir(parents=True, exist_ok=True)
    kw = {"ntst": 20, "ds_max": 6.0} if args.quick else {}
    kw.update(omega_from=args.range[0], omega_to=args.range[1])
    if args.ds_max:
        kw["ds_max"] = args.ds_max
    runs = [(c0, False) for c0 in SPEEDS] + [(3.6, True)]
    if args.only:
        runs = [(3.6, True)] if args.only == "ablation" else \
            [(float(args.only) if args.only[0].isdigit() else args.only, False)]
    records = []
    for c0, flux in runs:
        name = f"c0_{c0}{'_flux' if flux else ''}{args.tag}"
        print(f"== {name}", flush=True)
        rec = StudyStages(OUT, {"study": "pulse_wave_frc", "kw": kw, "backend": args.backend},
                          args.resume).run(name, lambda: response(
                              study_case(c0, flux), backend=args.backend, **kw)[1], [])
        (OUT / f"{name}.json").write_text(json.dumps(rec, indent=1))
        print(json.dumps({k: rec[k] for k in ("status", "special_points", "peak w1,0/h",
                                              "peak w2,0/h", "build_s", "continuation_s")}),
              flush=True)
        records.append(rec)
    done = [json.loads(p.read_text()) for p in sorted(OUT.glob(f"c0_*{args.tag}.json"))
            if args.tag or p.stem.count("_") <= 2]
    plot(done, OUT / f"frc{args.tag}.png")


if __name__ == "__main__":
    main()
