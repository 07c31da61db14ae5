"""The terms read only parameters the physics declares (issue 18: a term's
``p.get(name, default)`` fallback would hide an undeclared or misspelt name, frozen at the
term's own number, deaf to ``--set`` and to design variables).

Every term of each packaged case is evaluated on a parameter map P that records what is asked
of it; checked against the declaration (:func:`casfsi.physics.parameters.case_parameters`, the
independent source): every name asked is declared (or a signal), a fallback taken is the
declared value, and every designable parameter, made symbolic, reaches the terms'
expressions (a design variable no term reads would have a zero gradient, silently).
"""
import casadi as ca
import pytest

from casfsi.case import load_case
from casfsi.model.energy import FieldSymbols
from casfsi.model.terms import SIGNALS, is_direct
from casfsi.physics.parameters import case_parameters

#: Names a term probes with ``name in P`` although the case does not declare them, with the
#: place: a misspelt name would pass the same way. ``pulse_wave.flow_series`` decides
#: "velocity-scaled or not" by ``"flow.velocity_scale" in P`` instead of the declaration's own
#: condition (``case.flow.velocity_scale is not None``). An entry here must still happen.
KNOWN_PROBES = {"flow.velocity_scale": "casfsi/physics/pulse_wave.py: flow_series"}

CASES = ["plate-pulsatile", "dacron-modal", "shell-isotropic-quiescent", "shell-isotropic",
         "dacron-pulsewave", "dacron-physiological"]


class _Asked(dict):
    """A parameter map recording the names asked of it and the fallbacks offered."""

    def __init__(self, d):
        super().__init__(d)
        self.asked, self.offered = set(), {}

    def __getitem__(self, k):
        self.asked.add(k)
        return super().__getitem__(k)

    def __contains__(self, k):
        self.asked.add(k)
        return super().__contains__(k)

    def get(self, k, default=None):
        self.asked.add(k)
        if not super().__contains__(k):
            self.offered[k] = default
        return super().get(k, default)


def _terms(case):
    if case.structure.kind == "plate":
        from casfsi.physics.plate import plate_terms
        return plate_terms(case)
    from casfsi.physics import shell_model
    return shell_model.shell_model_parts(case)[1]


def _evaluate(case, P):
    """The SX expressions of every term of ``case`` on the map P."""
    coords = case.basis.coordinates
    q, qd = ca.SX.sym("q", len(coords)), ca.SX.sym("qd", len(coords))
    out = []
    for term in _terms(case):
        if is_direct(term):
            fn = term.force if getattr(term, "domain", "") == "force" else term.modal_expr
            out.append(ca.SX(fn(coords, q, qd, P)))
        elif hasattr(term, "expr"):
            out.append(ca.SX(term.expr(FieldSymbols(), P)))
    return out


@pytest.mark.parametrize("name", CASES)
def test_terms_read_only_declared_parameters(name):
    case = load_case(name)
    declared = {p.name: p for p in case_parameters(case)}
    runtime = {n: ca.SX.sym(n) for n, p in declared.items() if p.kind == "runtime"}
    P = _Asked({**runtime, **{s: ca.SX.sym(f"signal_{s}") for s in SIGNALS}})
    _evaluate(case, P)
    undeclared = sorted(P.asked - set(declared) - set(SIGNALS) - set(KNOWN_PROBES))
    assert not undeclared, f"{name}: terms read undeclared parameters {undeclared}"
    for k in set(KNOWN_PROBES) & P.asked:
        assert k not in declared or k in P, k      # a probe, answered by the declaration
    # a fallback is taken only for a parameter that is not a symbol: a designable or
    # build-time one, and then it is the declared value (the case's number)
    for k, default in P.offered.items():
        assert declared[k].kind != "runtime", f"{name}: runtime {k} fell back to {default}"
        assert float(default) == pytest.approx(declared[k].value, rel=1e-15), k


@pytest.mark.parametrize("name", CASES)
def test_every_designable_parameter_reaches_the_terms(name):
    case = load_case(name)
    declared = case_parameters(case)
    designable = [p.name for p in declared if p.kind == "designable"]
    syms = {p.name: ca.SX.sym(p.name) for p in declared if p.kind != "build-time"}
    P = _Asked({**syms, **{s: ca.SX.sym(f"signal_{s}") for s in SIGNALS}})
    exprs = _evaluate(case, P)
    total = ca.vertcat(*[ca.vec(e) for e in exprs])
    for nm in designable:
        assert ca.depends_on(total, syms[nm]), f"{name}: no term reads design variable {nm}"


def test_known_probes_still_happen():
    """Fails once the probe is gone (then delete its KNOWN_PROBES entry)."""
    case = load_case("dacron-pulsewave")
    assert case.flow.velocity_scale is None         # the name is not declared here ...
    P = _Asked({**{p.name: ca.SX.sym(p.name) for p in case_parameters(case)
                   if p.kind == "runtime"}, **{s: ca.SX.sym(s) for s in SIGNALS}})
    _evaluate(case, P)
    assert set(KNOWN_PROBES) <= P.asked             # ... and still asked for
