"""Plausibility warnings: valid but physically implausible case inputs (:class:`CaseWarning`)."""
from __future__ import annotations

#: Physically plausible ranges (SI) outside which a valid case gets a :class:`CaseWarning`.
PLAUSIBLE = {
    "modulus": (1e4, 1.2e12, "Pa", "from soft tissue and gels to diamond"),
    "wall_density": (10.0, 2.3e4, "kg/m³", "from foams to osmium"),
    "fluid_density": (0.05, 2.3e4, "kg/m³", "from gases to liquid metals"),
    "viscosity": (1e-8, 1.0, "m²/s", "kinematic, from liquid metals to syrups"),
}
THIN_RATIO = 0.1       #: h / (smallest in-plane length or R) above which thin theory fails
IMPERFECTION_H = 10.0  #: |w0 amplitude| / h above which moderate-rotation theory fails
HOOP_STRAIN = 0.2      #: p̄ R / (E_θ h) above which the small-strain wall theory fails
ZETA_MAX = 1.0         #: modal damping ratio above which a mode is overdamped
#: Peak flow speed, m/s, above which a case is implausible: vascular flows stay below
#: 2 m/s and liquid piping below about 30 m/s; the fluid models are incompressible (Mach 0.3
#: in air is 100 m/s).
FLOW_SPEED_MAX = 100.0


def plausibility_warnings(case) -> list[str]:
    """Messages for the inputs of ``case`` outside physically plausible ranges.

    Each starts with the dotted key, gives the value and the range it leaves: moduli and
    densities against :data:`PLAUSIBLE`; thin-wall theory (h ≤ 0.1 × the bay size, or × R
    and L); imperfection amplitudes ≤ 10 h (the theory is of moderate rotations about w0 of
    the order of h); the hoop strain p̄ R/(E_θ h) of a pressurised shell ≤ 0.2 (small
    strains); modal damping ratios ζ ≤ 1; peak flow speeds ≤ :data:`FLOW_SPEED_MAX`.

    >>> plausibility_warnings(load_case("dacron-modal"))
    []
    """
    out = []

    def check(key, value, what):
        lo, hi, unit, span = PLAUSIBLE[what]
        if value is not None and not lo <= abs(value) <= hi:
            out.append(f"{key} = {value:g} {unit} is outside the plausible range "
                       f"[{lo:g}, {hi:g}] {unit} ({span})")

    mat, st = case.material, case.structure
    moduli = (("E", mat.E),) if mat.kind == "isotropic" else (
        ("E_x", mat.E_x), ("E_theta", mat.E_theta), ("G", mat.G))
    for k, v in moduli:
        check(f"material.{k}", v, "modulus")
    check("material.rho", mat.rho, "wall_density")
    if case.fluid.kind != "none":
        check("fluid.rho", case.fluid.rho, "fluid_density")
        check("fluid.viscosity", case.fluid.viscosity, "viscosity")
    sizes = (("a", st.a), ("b", st.b)) if st.kind == "plate" else (("R", st.R), ("L", st.L))
    k, v = min(sizes, key=lambda kv: kv[1])
    if st.h > THIN_RATIO * v:
        out.append(f"structure.h = {st.h:g} m is {st.h / v:.3g} × structure.{k} = {v:g} m: "
                   f"thin-{st.kind} theory needs h <= {THIN_RATIO:g} {k}")
    for term in case.imperfection.w0:
        A = abs(term.amplitude)
        if A > IMPERFECTION_H * st.h:
            ref = (f"{A / st.R:.3g} × the radius" if st.kind == "shell"
                   else f"{A / min(st.a, st.b):.3g} × the bay size")
            out.append(f"imperfection.w0 (m = {term.m}, n = {term.n}): amplitude {A:g} m is "
                       f"{A / st.h:.3g} h and {ref}: the theory (moderate rotations about "
                       f"w0) needs amplitudes <= {IMPERFECTION_H:g} h")
    if st.kind == "shell" and case.pressure.p_mean:
        strain = abs(case.pressure.p_mean) * st.R / (mat.hoop_modulus * st.h)
        key = "material.E" if mat.kind == "isotropic" else "material.E_theta"
        if strain > HOOP_STRAIN:
            out.append(f"{key} = {mat.hoop_modulus:g} Pa: the mean pressure "
                       f"{case.pressure.p_mean:g} Pa stretches the hoop by p R/(E h) = "
                       f"{strain:.3g} > {HOOP_STRAIN:g}, beyond the small-strain wall theory")
    if case.fluid.kind != "none":
        import itertools
        import math
        mean, a, b = case.flow.coefficients()     # |U(t)| <= |Ū| + Σ |(a_k, b_k)|
        U = abs(mean) + sum(math.hypot(x, y) for x, y in itertools.zip_longest(a, b, fillvalue=0.0))
        if U > FLOW_SPEED_MAX:
            out.append(f"flow.U = {case.flow.U:g} m/s (peak {U:g} m/s) is above "
                       f"{FLOW_SPEED_MAX:g} m/s: beyond vascular (< 2 m/s) and piping flows, "
                       f"and the fluid models are incompressible")
    zetas = [] if case.damping.qlv else [("damping.zeta", case.damping.zeta)] + [
        (f"damping.zeta.{lab}", z) for lab, z in case.damping.per_label]
    for k, z in zetas:
        if z is not None and z > ZETA_MAX:
            out.append(f"{k} = {z:g} > {ZETA_MAX:g}: overdamped modes (wall damping ratios "
                       f"are typically below 0.3)")
    return out
