"""Case → System: the model, equations and observables of a plate or shell case.

>>> from casfsi.model.from_case import system_from_case       # doctest: +SKIP
>>> s = system_from_case("plate-pulsatile")                   # doctest: +SKIP
>>> s.labels[:2], s.forcing_parameter                         # doctest: +SKIP
(('w1,1', 'w2,1'), 'flow.Omega')

**System conventions.** State labels: the coordinate labels for q (``"w1,1"``) and
``"<label>_dot"`` for q̇. Parameters: the case's runtime parameters (dotted names,
``case.runtime_parameters()``) with the case values as defaults. Forcing parameter
``"flow.Omega"`` when the flow or the pressure pulsates. Observables ``"w/h@x=..,y=.."``
(plates) or ``"w/h@x=..,th=.."`` (shells), see :func:`w_observables`.

**In-plane inertia** (``system_from_case(inplane="quasi-static")``): u, v are condensed to
y*(w, t), for plates exactly the minimiser of the potential, for shells the Newton root of
∂Π/∂y = 0 (:class:`Condensation`,
:func:`condensed_potential`); the System is then on (w, ẇ), labelled by the w coordinates,
and ``system.inplane.lift(t, x, p)`` gives back the full state.

**Signals** (keys of the mapping ``p`` seen by the terms, besides the dotted parameters):
``"U"`` U(t) (m/s), ``"U_dot"`` U̇(t) (m/s²), ``"p_s"`` plate pressure p_s(t) (Pa),
``"p_m"`` shell transmural pressure p_m(t) (Pa), ``"t"`` the time itself (s: the pulse-wave
terms of :mod:`casfsi.physics.pulse_wave` build U(x, t) from it). With a finite wave speed U(t),
p_m(t) are the inlet values U(0, t), p_m(0, t), and the pulse-wave terms add the rest (physics §7).
"""
from __future__ import annotations

import time

import casadi as ca

from ..system import System, SystemOrigin
from .assembly import Model, as_type, build_model
from .energy import Role
from .equations import equations
from .inplane import INPLANE_OPTIONS, inplane_condensation
from .resources import MX_ABOVE_TERMS


def system_from_case(case, *, compile: bool = True, observables=None, name=None,
                     backend: str = "auto", inplane: str = "dynamic", design=None,
                     memory_limit=None, **kw):
    """The :class:`~casfsi.System` of a plate or shell case (path, name or Case).

    Parameters
    ----------
    case : Case, case name or path (``casfsi.case.load_case``)
    compile : False keeps CasADi's in-memory evaluation
    observables : list of (x, y) points for ``w/h`` observables (default: the bay or span
        centre, and x = a/4 or L/4); see :func:`w_observables`
    name : system name (default: the case name)
    backend : "sx", "mx" or "auto" (MX above :data:`MX_ABOVE_TERMS` potential terms or with
        expression/force terms, e.g. the pulse-wave terms), see
        :func:`equations`; both give the same numbers
    inplane : "dynamic" (default: u, v with their inertia) or "quasi-static" (the in-plane
        inertia neglected, u, v condensed to y*(w, t): plates exactly, shells by Newton's
        method in the graph, converged to rounding; shells with pulse-wave terms refused; see
        :class:`Condensation`; the System is on (w, ẇ), its labels those of w, and
        ``system.inplane`` is the :class:`Condensation` with ``lift(t, x, p)`` back to the full
        state; ``meta["inplane"]``, ``meta["condensed"]`` record the choice)
    overrides : dict of case overrides (``load_case(case, overrides)``)
    design : design variables kept symbolic (appended to the parameters, defaults the case
        values): None for the case's ``[design]`` table, or names / a mapping name -> bounds
        (:func:`casfsi.model.variables.design_variables`; ``system.design`` lists them).
        Modal damping keeps the reference ω_j of the nominal design (docs/physics.md §9): a design
        change moves the stiffness, not the damping coefficients.
    memory_limit : bytes (or a size string, "32G") the model build may take; default the
        environment variable ``CASFSI_MEMORY_LIMIT``, else the available memory. A build
        whose estimate exceeds it is refused before it starts
        (:class:`~casfsi.model.resources.ResourceLimitError`, see :mod:`casfsi.model.resources`).

    The case, the model (:class:`Model`), the equations (:class:`Equations`), the basis, the
    design variables and the condensation are the System's declared
    :class:`~casfsi.system.SystemOrigin` (``system.origin``, read as ``system.model``,
    ``system.equations``, ``system.basis`` ...; model and basis are the full case's also when
    condensed); ``system.state_scale`` is the wall thickness h (m).

    **Why quasi-static.** The plate's u, v modes have ω ≈ 3e4–4e5 rad/s against ω₁ ≈ 10 rad/s
    for w: they make the equations stiff, and collocation cannot resolve them (Gauss
    collocation is not L-stable: their Floquet multipliers come out near the unit circle
    instead of ≈ 0). Shells: in Novozhilov's strains (docs/physics.md §1.1) u, v enter
    nonlinearly (v², v w,θ, u,x², the û correction), so the potential is quartic in (u, v) and
    y*(w, t) is the Newton root of ∂Π/∂y = 0 (:class:`Condensation`).
    """
    t0 = time.perf_counter()
    case = as_case(case, kw.pop("overrides", None))
    if kw:
        raise TypeError(f"system_from_case: unknown arguments {sorted(kw)}")
    if inplane not in INPLANE_OPTIONS:
        raise ValueError(f"inplane: must be one of {list(INPLANE_OPTIONS)}, got {inplane!r}")
    from .variables import design_variables
    dvars = design_variables(case, design)
    model = model_from_case(case, dvars, memory_limit=memory_limit)
    cond = None
    if inplane == "quasi-static" and case.structure.kind == "shell":
        cond = inplane_condensation(model, nonlinear=True)     # Newton's y*(w, t), physics §1.1
    elif inplane == "quasi-static":
        from ..physics.plate import plate_terms
        cond = inplane_condensation(model, terms=plate_terms(case))
    t1 = time.perf_counter()
    if backend == "auto":
        nt = sum(p.n_terms for r, p in model.polys.items() if r in (Role.POTENTIAL, Role.WORK))
        # expression/force terms (pulse waves, docs/physics.md §7): their node tables unroll in SX
        # (11-dof graft: 7 MB of C); MX keeps them as matrix products
        backend = "mx" if nt > MX_ABOVE_TERMS or model.direct or model.forces else "sx"
    eqs = equations(model, lambda t, P: case_signals(case, t, P), case_damping(case, model),
                    backend=backend, condense=cond)
    t2 = time.perf_counter()
    x = eqs.x
    f = ca.vertcat(eqs.qd, eqs.qdd)
    qlabels = list(model.basis.labels) if cond is None else list(cond.labels_w)
    labels = qlabels + [f"{lab}_dot" for lab in qlabels]
    h = case.structure.h
    obs = w_observables(model.basis, h, x, default_points(case) if observables is None
                        else observables, coords=None if cond is None else cond.W)
    forced = case.flow.pulsates or bool(case.pressure.a_p)
    meta = {"case": case.name, "kind": case.structure.kind, "basis": qlabels,
            "n_coordinates": len(qlabels), "polynomial_terms": model.n_terms(),
            "integration_s": round(model.build_s, 3), "equations_s": round(t2 - t1, 3),
            "backend": backend, "inplane": inplane}
    if case.structure.kind == "shell":
        # CVODES' BDF order cap when IntegratorSettings.max_order is None (casfsi.dynamics.
        # integrate): the shells' fast, lightly damped in-plane modes sit near the imaginary
        # axis, where BDF 4-5 are not stable; 51-dof shell, rtol 1e-8, 2 periods after a
        # transient: order 3 takes 2038 steps (0.64 s CPU), the default 5 10894 (4.5 s)
        meta["bdf_max_order"] = 3
    if case.damping.qlv:        # ζ_j = ½ tan δ(ω_j), constants of the System (docs/physics.md §9)
        zeta = case_damping(case, model)[1]
        keep = range(model.n) if cond is None else cond.W
        meta["qlv_zeta"] = {model.basis.labels[k]: float(zeta(k, None, eqs.omegas[i]))
                            for i, k in enumerate(keep)}
    if model.pulse_wave:
        meta["pulse_wave"] = model.pulse_wave
    if cond is not None:
        meta["condensed"] = list(cond.labels_y)
        cond.y_fun = ca.Function("inplane", [eqs.t, x, eqs.p],
                                 [eqs.ystar, eqs.ystar_dot, eqs.Pi_red, cond.gy_star],
                                 ["t", "x", "p"], ["y", "y_dot", "Pi", "dPi_dy"])
    sys_ = System.from_expr(f, x, eqs.p, eqs.t, param_names=model.param_names,
                            defaults=model.defaults, labels=labels,
                            forcing_parameter="flow.Omega" if forced else None,
                            name=name or (case.name if cond is None else f"{case.name}_quasistatic"),
                            observables=obs, compile=compile,
                            meta=meta, jac_x=eqs.J, state_scale=h,
                            units=system_units(case, model.param_names, qlabels, obs),
                            origin=SystemOrigin(case=case, basis=model.basis, model=model,
                                                equations=eqs, design=tuple(dvars),
                                                inplane=cond))
    sys_.meta["build_s"] = round(time.perf_counter() - t0, 3)
    if dvars:
        sys_.meta["design"] = [dv.name for dv in dvars]
    return sys_


def system_units(case, param_names, coordinate_labels, observables) -> dict:
    """{name: unit} of a case System: the parameters as the physics declares them
    (:func:`casfsi.physics.parameters.case_parameters`), the coordinates ``"m"`` (modal
    displacement amplitudes), their velocities ``"<label>_dot"`` ``"m/s"``, the observables
    ``w/h@...`` ``"-"`` (displacement over the thickness)."""
    from ..physics.parameters import parameter_units
    declared = parameter_units(case)
    out = {nm: declared[nm] for nm in param_names if nm in declared}
    out.update({lab: "m" for lab in coordinate_labels})
    out.update({f"{lab}_dot": "m/s" for lab in coordinate_labels})
    out.update({name: "-" for name in observables})
    return out


def as_case(case, overrides=None):
    """A :class:`~casfsi.case.Case` from a Case, a case name or a path, with ``overrides``."""
    if isinstance(case, str) or hasattr(case, "__fspath__"):
        from ..case import load_case
        return load_case(str(case), overrides)
    return case.with_overrides(overrides) if overrides else case


def model_from_case(case, design=(), memory_limit=None) -> Model:
    """Integrate the energies of a plate or shell case into a :class:`Model`.

    ``design``: :class:`~casfsi.model.variables.DesignVariable` s; those that are not
    runtime parameters are appended to the parameters (the physics reads them from ``p``).
    ``memory_limit``: see :func:`build_model`.
    """
    params = case.runtime_parameters()
    runtime = set(params)
    for dv in design:
        params.setdefault(dv.name, dv.value)
    names, defaults = tuple(params), [params[k] for k in params]
    kind = case.structure.kind
    if kind == "plate":
        from ..physics.plate import plate_basis_of_case, plate_terms
        model = build_model(plate_basis_of_case(case), plate_terms(case), names, defaults,
                            name=case.name, coords=case.basis.coordinates,
                            memory_limit=memory_limit)
    elif kind == "shell":
        from ..physics import shell_model  # noqa: F401  (provided by the shell physics)
        from ..physics import pulse_wave
        basis, terms, aux = shell_model.shell_model_parts(case)
        model = build_model(basis, terms, names, defaults, name=case.name, aux=aux,
                            coords=case.basis.coordinates, memory_limit=memory_limit)
        model.pulse_wave = pulse_wave.describe(case)
    else:
        raise ValueError(f"structure.kind: must be 'plate' or 'shell', got {kind!r}")
    model.design = tuple(dv.name for dv in design if dv.name not in runtime)
    return model


def case_signals(case, t, P, mean: bool = False) -> dict:
    """Signals U(t), U̇(t), p_s(t) / p_m(t) of a case as expressions of t and parameters P.

    ``mean=True`` gives the mean loads (U = Ū, U̇ = 0, p = p̄; docs/physics.md §8.1).
    Harmonic flow: U = Ū (1 + χ sin Ωt); Fourier: U = Ū + Σ a_k cos kΩt + b_k sin kΩt (§10).
    With a finite wave speed these are the inlet values U(0, t), p_m(0, t) (physics.md §7.1); the
    signal ``"t"`` (0 for the mean loads) lets the pulse-wave terms build U(x, t).
    """
    fl, pr = case.flow, case.pressure
    U_bar, Om = P["flow.U"], P["flow.Omega"]
    if mean or fl.waveform == "steady":
        U = U_bar
    elif fl.waveform == "harmonic":
        U = U_bar * (1.0 + P["flow.ratio"] * ca.sin(Om * t))
    else:
        U = U_bar
        for k in range(1, len(fl.a_v) + 1):
            U = U + P[f"flow.a_v[{k}]"] * ca.cos(k * Om * t) + \
                P[f"flow.b_v[{k}]"] * ca.sin(k * Om * t)
    pm = P["pressure.p_mean"]
    if not mean:
        for k in range(1, len(pr.a_p) + 1):
            pm = pm + P[f"pressure.a_p[{k}]"] * ca.cos(k * Om * t) + \
                P[f"pressure.b_p[{k}]"] * ca.sin(k * Om * t)
    if "flow.velocity_scale" in P:          # runtime factor on the whole U (case.Flow)
        U = P["flow.velocity_scale"] * U
    X = ca.MX if isinstance(t, ca.MX) or isinstance(U_bar, ca.MX) else ca.SX
    U = as_type(X, U)
    U_dot = ca.jacobian(U, t) if not mean and X is type(t) else X(0)
    return {"U": U, "U_dot": U_dot, "p_s": as_type(X, pm), "p_m": as_type(X, pm),
            "t": as_type(X, 0.0 if mean else t)}


def case_damping(case, model):
    """(omega_ref, zeta(j, P, ω_j)) of the case; "qlv": ζ_j = ½ tan δ(ω_j) (physics §9, §11.5)."""
    d = case.damping
    labels = model.basis.labels
    if d.qlv:
        from ..case import parse_label
        from ..viscoelastic.parameters import QLVParameters
        qlv = QLVParameters.from_section(case.qlv, need_directions=True)
        fields = [parse_label(lab).field for lab in labels]
        return d.omega_ref, (lambda j, P, omega: qlv.modal_zeta(fields[j], omega))
    names = [d.parameter_name(lab) for lab in labels]
    return d.omega_ref, (lambda j, P, omega: P[names[j]])


def default_points(case):
    s = case.structure
    if s.kind == "plate":
        return [(0.5 * s.a, 0.5 * s.b), (0.25 * s.a, 0.5 * s.b)]
    return [(0.5 * s.L, 0.0), (0.25 * s.L, 0.0)]


def w_observables(basis, h, x, points, coords=None) -> dict:
    """Observables w/h at points, linear in q: {"w/h@x=0.5,y=0.5": SX}.

    Parameters
    ----------
    basis : ModalBasis;  h : thickness, m;  x : state SX (q first)
    points : iterable of (x, y) (plates, m) or (x, θ) (shells, m and rad)
    coords : positions in the basis of the coordinates q of x (default all)
    """
    out = {}
    ax = basis.axis2
    idx = list(range(basis.n)) if coords is None else list(coords)
    for px, py in points:
        row = basis.shape_matrix("w", px, py)[0][idx] / h
        out[f"w/h@x={px:g},{ax}={py:g}"] = ca.mtimes(ca.DM(row).T, x[:len(idx)])
    return out


System.register_case_builder(system_from_case)
