"""The JSON summaries of the ``casfsi`` commands, described once: keys, types, units.

:data:`SCHEMAS` maps each summary (``"frc"``, ``"qlv relax"``, ...) to a :class:`Field`
tree; :func:`validate` checks a summary against it (a list of problems, empty when it
conforms) and :func:`markdown` renders the reference page ``docs/json.md`` (a test checks
the page is this rendering, so the page and the checks cannot drift apart).

Conventions of every summary: extra keys are allowed (a command may add keys; the listed
ones are a contract); numbers that are not finite are written as ``null``; physical values
are SI unless the key says otherwise (``w/h``: per wall thickness; ``Ω`` in rad/s). Keys any
summary may carry: ``"warnings"`` (list of strings), ``"plot"`` (the ``--plot`` path) and
``"units"`` (name → unit of the parameters, states and observables named in the summary).
"""
from __future__ import annotations

from dataclasses import dataclass, field as dc_field

STR, INT, NUM, BOOL, NULL, OBJ, LIST = ("string", "integer", "number", "boolean", "null",
                                        "object", "array")


@dataclass(frozen=True)
class Field:
    """One JSON value.

    type : a JSON type name or a tuple of them (``"number"`` accepts integers)
    doc : what it is; unit : its unit ("" when none or varying, then the doc says)
    required : the key is always present in its object
    items : the Field of the elements of an array
    keys : the known keys of an object (others allowed)
    values : the Field of the values of an object whose keys are names (parameters, states)
    """
    type: str | tuple
    doc: str = ""
    unit: str = ""
    required: bool = True
    items: "Field | None" = None
    keys: dict = dc_field(default_factory=dict)
    values: "Field | None" = None


def F(type, doc="", unit="", required=True, **kw) -> Field:
    return Field(type, doc, unit, required, **kw)


def opt(f: Field) -> Field:
    """``f`` as an optional key."""
    return Field(f.type, f.doc, f.unit, False, f.items, f.keys, f.values)


def arr(item: Field, doc="", unit="", required=True) -> Field:
    return Field(LIST, doc, unit, required, items=item)


def obj(keys: dict, doc="", required=True) -> Field:
    return Field(OBJ, doc, "", required, keys=keys)


def names(value: Field, doc="", required=True) -> Field:
    return Field(OBJ, doc, "", required, values=value)


NUMN = (NUM, NULL)
STRN = (STR, NULL)
INTN = (INT, NULL)

# ---------------------------------------------------------------- shared blocks
COMMON = {
    "warnings": F(LIST, "warnings raised during the run (also printed as casfsi: warning:)",
                  required=False, items=F(STR)),
    "plot": F(STR, "the figure written by --plot", required=False),
    "units": names(F(STR), "name → unit of the parameters, states and observables of the "
                           "summary (e.g. \"flow.Omega\": \"rad/s\", \"w1,1\": \"m\")",
                   required=False),
}
TIMING = obj({
    "build_s": F(NUMN, "model build (and compilation) time", "s"),
    "wall_s": F(NUMN, "wall time of the computation", "s"),
    "cpu_s": F(NUMN, "CPU time of the computation (this process)", "s"),
    "steps": F(INTN, "continuation steps, integrator steps or iterations"),
    "cpu_per_step_s": F(NUMN, "cpu_s / steps", "s"),
}, "where the time went")
PARAMETERS = names(F(NUM), "parameter name → value at the start, in its own unit (see units)")
CASE = F(STR, "packaged case name, case file name, or example:NAME")
N_STATES = F(INT, "states of the first-order System (2 × coordinates)")
STATUS = F(STR, "how the run ended (e.g. left_range, max_steps, min_step, no_convergence)")
MESSAGE = F(STRN, "the explanation of status; a failure names the option that fixes it")
EIG = arr(arr(F(NUM)), "eigenvalues (equilibria) or Floquet multipliers (orbits) as "
                       "[real, imaginary] pairs")
SPECIAL_POINT = obj({
    "kind": F(STR, "LP, BP, HB, PD, TR (or CPC, GH... on curves)"),
    "index": F(INT, "index of the located point in the branch"),
    "status": F(STR, "location status: located, approximate"),
    "interval": arr(F(NUM), "(λ_a, λ_b): the values of the continuation parameter of the "
                            "accepted points between which the test function changed sign"),
    "params": names(F(NUMN), "parameter values at the point"),
    "amplitude": names(F(NUMN), "state label → amplitude (orbits: max |x_i| over a period; "
                                "equilibria: |x_i|), in the state's unit"),
    "norm": F(NUMN, "weighted norm of the solution"),
    "eigenvalues": opt(Field(LIST, "eigenvalues as [re, im] (1/s)", "1/s",
                             items=arr(F(NUM)))),
    "multipliers": opt(Field(LIST, "Floquet multipliers as [re, im] (-)", "",
                             items=arr(F(NUM)))),
    "omega": F(NUM, "Hopf frequency", "rad/s", required=False),
    "message": F(STR, "note of the location", required=False),
    "x0": F(LIST, "frc: the state at t = 0 of the orbit", required=False, items=F(NUM)),
})
BRANCH = obj({
    "params": names(arr(F(NUMN)), "parameter name → its value at each point"),
    "amplitude": names(arr(F(NUMN)), "state label → amplitude at each point (orbits: max |x_i| "
                                     "over a period), in the state's unit"),
    "norm": arr(F(NUMN), "weighted norm at each point"),
    "stable": arr(F(BOOL), "stability at each point (neutral multipliers within their "
                           "accuracy count as stable)"),
    "n_unstable": arr(F(INTN), "unstable eigenvalues / multipliers at each point"),
}, "the points of the branch, one array entry per point")
CONTINUATION = {
    "case": CASE, "parameters": PARAMETERS, "n_states": N_STATES,
    "method": F(STR, "what was computed, in words"),
    "special_points": arr(SPECIAL_POINT, "located special points of the branch"),
    "branch": BRANCH, "status": STATUS, "message": MESSAGE, "timing": TIMING,
}
SWITCHED = obj({"status": STATUS, "message": MESSAGE,
                "special_points": opt(arr(SPECIAL_POINT)), "branch": opt(BRANCH)},
               "--switch: the branch followed from the special point (status no_point when "
               "there was none)", required=False)
CURVE = obj({
    "kind": F(STR, "LP, PD, TR or BP"),
    "start": Field((OBJ, NULL), "the start point: parameter → value (null: status no_start)",
                   required=False, values=F(NUM)),
    "params": names(arr(F(NUMN)), "the two parameters along the curve"),
    "special_points": arr(obj({"kind": F(STR), "params": names(F(NUMN))})),
    "status": STATUS, "message": MESSAGE,
    "symmetry": F(LIST, "--curve BP: the --symmetry labels, the states that change sign under "
                        "the Z2 symmetry the pitchfork breaks", required=False, items=F(STR))})
IPOPT_OUTCOME = {
    "status": F(STR, "IPOPT's return status, e.g. Solve_Succeeded"),
    "success": F(BOOL), "iterations": F(INT, "IPOPT iterations"),
    "design": names(F(NUM), "design variable → value at the solution, in its unit"),
    "design_start": names(F(NUM), "design variable → start value"),
    "wall_s": F(NUM, unit="s"), "cpu_s": F(NUM, unit="s"),
    "message": F(STR, "what to change when not converged")}
INTEGRATOR_STATS = obj({"steps": F(INT), "rhs_evals": F(INT), "jac_evals": F(INT),
                        "error_test_fails": F(INT), "newton_iters": F(INT),
                        "newton_conv_fails": F(INT)}, "CVODES statistics")

# ---------------------------------------------------------------- the commands
SCHEMAS: dict[str, Field] = {
    "info": obj({
        "case": CASE, "description": F(STR), "structure": F(STR, "plate or shell, geometry"),
        "material": F(STR), "fluid": F(STR),
        "n_coordinates": F(INT, "generalized coordinates of the basis"),
        "n_states": N_STATES, "coordinates": arr(F(STR), "coordinate labels, e.g. w1,1"),
        "parameters": names(F(NUM), "runtime parameters (--set names) → case value"),
        "model": obj({"available": F(BOOL, "the System was built"),
                      "reason": F(STR, "why not (--no-build, not implemented)", required=False),
                      "n_states": opt(N_STATES), "n_params": F(INT, required=False),
                      "param_names": opt(arr(F(STR))),
                      "inplane": F(STR, "dynamic or quasi-static", required=False)}),
        "timing": TIMING}),
    "info --list": obj({"cases": arr(obj({"name": F(STR), "coordinates": F(INT),
                                          "description": F(STR)}), "the packaged cases")}),
    "modes": obj({
        "case": CASE, "parameters": PARAMETERS, "n_states": N_STATES,
        "basis": arr(F(STR), "coordinate labels"), "timing": TIMING,
        "static": obj({"status": STATUS, "message": MESSAGE,
                       "max_w_over_h": F(NUMN, "largest |w|/h of the loaded static state"),
                       "coordinates": names(F(NUM), "coordinate → value", required=False)},
                      "the loaded static state the modes are taken about"),
        "flow": F(STR, "quiescent or mean"),
        "modes": arr(obj({"omega": F(NUMN, "circular frequency", "rad/s"),
                          "f_hz": F(NUMN, "frequency", "Hz"),
                          "dominant": F(STR, "coordinate of largest participation")})),
        "diverged": F(BOOL, "the static state lost stability (a frequency reached zero)")}),
    "static": obj({**CONTINUATION,
                   "weights": obj({"states": F(STR), "h_m": F(NUM, "wall thickness", "m")},
                                  "arclength weights of the states"),
                   "switched": SWITCHED}),
    "frc": obj({**CONTINUATION,
                "inplane": F(STR, "dynamic or quasi-static"),
                "resolution": obj({
                    "under_resolved": F(BOOL, "the mesh does not resolve the fastest modes"),
                    "stiffness_ratio": arr(F(NUM), "max|eig(df/dx)|·h·T at the first and "
                                                   "last point (-)"),
                    "threshold": F(NUM, "ratio above which stability is doubtful (-)"),
                    "flagged_points": F(INT), "points": F(INT), "message": MESSAGE}),
                "switched": SWITCHED,
                "curves": opt(arr(CURVE, "--curve: the two-parameter curves")),
                "tori": opt(arr(obj({"status": STATUS, "message": MESSAGE}),
                                "--torus: the torus branches"))}),
    "diagram": obj({
        "case": CASE, "parameters": PARAMETERS, "n_states": N_STATES, "timing": TIMING,
        "param": F(STR, "the continuation parameter"),
        "param_unit": F(STR, "unit of --param"),
        "range": arr(F(NUM), "[--from, --to]"), "depth": F(INT), "kinds": arr(F(STR)),
        "tol": F(NUM), "n_branches": F(INT),
        "branches": arr(obj({"index": F(INT), "parent": F(INTN), "depth": F(INT),
                             "status": STATUS, "message": MESSAGE, "n_points": F(INT)})),
        "special_points": arr(obj({"kind": F(STR), "value": F(NUM, "value of --param"),
                                   "params": names(F(NUMN)), "node": F(INT)})),
        "failures": arr(F(OBJ), "switchings that failed"),
        "status": STATUS}),
    "simulate": obj({
        "case": CASE, "parameters": PARAMETERS, "n_states": N_STATES, "timing": TIMING,
        "status": STATUS, "message": MESSAGE,
        "n_samples": F(INT), "t_span": arr(F(NUM), "first and last sample time", "s"),
        "tolerances": obj({"rtol": F(NUM, "(-)"), "atol": F(NUM, "in the states' units")}),
        "stats": INTEGRATOR_STATS,
        "amplitude": names(F(NUMN), "state → max |x| after the transient, in its unit"),
        "final_state": names(F(NUMN), "state → value at the end, in its unit")}),
    "poincare": obj({
        "case": CASE, "parameters": PARAMETERS, "n_states": N_STATES, "timing": TIMING,
        "param": F(STR, "the swept parameter"),
        "sweeps": arr(obj({"direction": F(STR, "up or down"),
                           "values": arr(F(NUM), "values of param"),
                           "periods": arr(F(INTN), "period (in forcing periods) per value; "
                                                   "null: not periodic")})),
        "failed": names(F(STR), "items that failed → message"),
        "scheduler": F(STR)}),
    "lyapunov": obj({
        "case": CASE, "parameters": PARAMETERS, "n_states": N_STATES, "timing": TIMING,
        "status": STATUS, "message": MESSAGE,
        "exponents": arr(F(NUM), "Lyapunov exponents, largest first", "1/s"),
        "spread": arr(F(NUM), "spread of the running estimates", "1/s"),
        "kaplan_yorke": F(NUMN, "Kaplan–Yorke dimension (-)"),
        "sum": F(NUM, "sum of the exponents (= mean divergence of the flow)", "1/s"),
        "averaging_time": F(NUM, "", "s"), "forced": F(BOOL),
        "classification": F((OBJ, NULL), "kind, label (e.g. period-3, chaotic), period")}),
    "lyapunov --param": obj({
        "case": CASE, "parameters": PARAMETERS, "n_states": N_STATES, "timing": TIMING,
        "param": F(STR),
        "sweep": arr(obj({"value": F(NUM), "label": F(STR), "kind": F(STR),
                          "period": F(INTN), "exponents": arr(F(NUM), unit="1/s"),
                          "kaplan_yorke": F(NUMN)})),
        "failed": names(F(STR)), "scheduler": F(STR)}),
    "codegen": obj({
        "case": CASE, "parameters": PARAMETERS, "n_states": N_STATES,
        "files": names(F(STR), "kind (c, h, model_h, auto_f90, auto_c, ...) → path"),
        "inplane": F(STR), "timing": TIMING, "special_points": arr(F(OBJ))}),
    "chart": obj({
        "files": arr(F(STR), "the input files"), "x": F(STR), "y": F(STR),
        "curves": arr(obj({"kind": F(STR), "status": STATUS, "points": F(INT)})),
        "samples": F(INT, "branch samples coloured by stability"),
        "filled": F(BOOL, "an unstable region was filled"),
        "xlabel": F(STR, "axis label with its unit"), "ylabel": F(STR)}),
    "design": obj({"case": CASE, "parameters": PARAMETERS, "n_states": N_STATES,
                   "timing": TIMING, "special_points": arr(F(OBJ)),
                   "design": obj({**IPOPT_OUTCOME,
                                  "amplitudes": F(LIST, "the amplitude at each design "
                                                        "frequency at the solution (-)"),
                                  "objective": F(NUMN)}, "the IPOPT result")}),
    "identify": obj({"case": CASE, "parameters": PARAMETERS, "n_states": N_STATES,
                     "timing": TIMING, "special_points": arr(F(OBJ)),
                     "identification": obj({
                         **IPOPT_OUTCOME,
                         "frequencies": arr(F(OBJ), "measured and fitted frequencies (Hz) "
                                                    "per mode"),
                         "confidence": F(OBJ, "intervals of the identified values"),
                         "skipped": arr(F(OBJ), "data modes not used, with the reason"),
                         "sigma_assumed": F(BOOL, "the data stated no uncertainty (1 % "
                                                  "assumed)")}, "the IPOPT result")}),
    "qlv tan-delta": obj({
        "omega": arr(F(NUM), unit="rad/s"), "tan_delta": arr(F(NUM), "loss tangent (-)"),
        "storage": arr(F(NUM), "reduced storage modulus G' (-, normalised as G)"),
        "G_inf": F(NUM, "G(∞) (-)")}),
    "qlv relax": obj({
        "t": arr(F(NUM), unit="s"), "G": arr(F(NUM), "reduced relaxation function (-)"),
        "G_inf": F(NUM, "(-)"),
        "parameters": obj({"a": F(NUM, "(-)"), "tau1": F(NUM, unit="s"),
                           "tau2": F(NUM, unit="s")})}),
    "qlv fit": obj({
        "law": F(OBJ, "hyperelastic law: C (Pa), c (-)"), "step1": F(OBJ), "step2": F(OBJ),
        "common_k": F(OBJ), "joint": F(OBJ), "k": F(NUM, "(-)"),
        "relaxation": names(obj({"a": F(NUM), "tau1": F(NUM, unit="s"),
                                 "tau2": F(NUM, unit="s"), "G_inf": F(NUM)})),
        "wall_s": F(NUM, unit="s")}),
    "waveform stand-in": obj({
        "period": F(NUM, unit="s"), "Omega": F(NUM, unit="rad/s"),
        "U_mean": F(NUM, "mean velocity", "m/s"), "U_peak": F(NUM, unit="m/s"),
        "a_v": arr(F(NUM), "velocity Fourier cosine coefficients", "m/s"),
        "b_v": arr(F(NUM), "velocity sine coefficients", "m/s"),
        "p_mean": F(NUM, unit="Pa"), "a_p": arr(F(NUM), unit="Pa"),
        "b_p": arr(F(NUM), unit="Pa"), "variant": F(STR)}),
    "waveform fit": obj({
        "file": F(STR), "quantity": F(STR, "y, or U with --radius"),
        "unit": F(STR, "unit of the fitted quantity (m/s with --radius; \"\" when unknown)"),
        "period": F(NUM, unit="s"), "Omega": F(NUM, unit="rad/s"), "n_harmonics": F(INT),
        "mean": F(NUM, "mean of the quantity, in unit"),
        "a": arr(F(NUM), "cosine coefficients, in unit"),
        "b": arr(F(NUM), "sine coefficients, in unit"),
        "rel_error": F(NUM, "relative L2 truncation error (-)"), "n_samples": F(INT),
        "pressure": opt(obj({"p_mean": F(NUM, unit="Pa"), "a_p": arr(F(NUM), unit="Pa"),
                             "b_p": arr(F(NUM), unit="Pa")}, "--windkessel"))}),
    "study --list": obj({"studies": arr(F(STR), "names of the studies")}),
    "study": obj({"status": F(STR, "the study's status", required=False)},
                 "a study run: the study's own summary (its page in docs/studies/)"),
}


def _types(f: Field) -> tuple:
    return f.type if isinstance(f.type, tuple) else (f.type,)


def _is(value, t: str) -> bool:
    if t == NULL:
        return value is None
    if t == BOOL:
        return isinstance(value, bool)
    if t == INT:
        return isinstance(value, int) and not isinstance(value, bool)
    if t == NUM:
        return isinstance(value, (int, float)) and not isinstance(value, bool)
    return isinstance(value, {STR: str, OBJ: dict, LIST: list}[t])


def validate(value, schema: Field, where: str = "") -> list[str]:
    """Problems of ``value`` against ``schema`` (``where``: the path shown), empty if none.
    At the top level the :data:`COMMON` keys are checked too."""
    if not where:
        keys = {**COMMON, **schema.keys}
        schema = Field(schema.type, schema.doc, schema.unit, True, schema.items, keys,
                       schema.values)
    if not any(_is(value, t) for t in _types(schema)):
        return [f"{where or 'summary'}: expected {'|'.join(_types(schema))}, got "
                f"{type(value).__name__} {str(value)[:40]!r}"]
    out = []
    if isinstance(value, list) and schema.items is not None:
        for i, v in enumerate(value):
            out += validate(v, schema.items, f"{where}[{i}]")
    if isinstance(value, dict):
        for key, sub in schema.keys.items():
            if key in value:
                out += validate(value[key], sub, f"{where}.{key}" if where else key)
            elif sub.required:
                out.append(f"{where or 'summary'}: missing key {key!r}")
        if schema.values is not None:
            for key, v in value.items():
                if key not in schema.keys:
                    out += validate(v, schema.values, f"{where}[{key!r}]")
    return out


def _type_text(f: Field) -> str:
    if f.type == LIST and f.items is not None:
        return f"array of {_type_text(f.items)}"
    if f.type == OBJ and f.values is not None and not f.keys:
        return f"object: name → {_type_text(f.values)}"
    return " or ".join(_types(f))


def _rows(f: Field, prefix: str):
    for key, sub in f.keys.items():
        name = f"{prefix}{key}"
        yield name, sub
        inner = sub.items if sub.type == LIST and sub.items is not None else sub
        if inner.keys:
            yield from _rows(inner, f"{name}{'[]' if inner is not sub else ''}.")


def markdown() -> str:
    """The reference page ``docs/json.md``: one table per summary."""
    head = __doc__.split("\n\n", 2)[2].strip()
    lines = ["# JSON summaries of the commands", "",
             "Every command writes its summary with `--json PATH`. This page is generated "
             "from `casfsi/commands/schema.py` (`python -c \"from casfsi.commands import "
             "schema; print(schema.markdown())\" > docs/json.md`); `tests/test_json_schema.py` "
             "runs the commands and validates their JSON against the same schema.", "",
             " ".join(head.split()), "",
             "Types are JSON types; *number* accepts integers; `a.b` is key `b` of the object "
             "`a`, `a[].b` key `b` of each element of the array `a`.", ""]
    for title, f in [("Keys of every summary", obj(COMMON))] + list(SCHEMAS.items()):
        lines += [f"## {'`casfsi ' + title + '`' if title in SCHEMAS else title}", ""]
        if f.doc:
            lines += [f.doc, ""]
        lines += ["| key | type | unit | required | meaning |", "|---|---|---|---|---|"]
        for name, sub in _rows(f, ""):
            lines.append(f"| `{name}` | {_type_text(sub)} | {sub.unit or ''} | "
                         f"{'yes' if sub.required else 'no'} | {sub.doc} |")
        lines.append("")
    return "\n".join(lines)
