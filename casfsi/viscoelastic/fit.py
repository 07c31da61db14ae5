"""Fitting the QLV model of woven Dacron to uniaxial tests (physics.md §11.5, published procedure).

Step 1 (hyperelastic): C and the monomials c_ij from extension curves (strain, stress) of both
directions together, min Σ_x (σ̃_xx(ε_i) − σ_i)² + Σ_θ (σ̃_θθ(ε_i) − σ_i)² with the free-direction
condition. Step 2 (relaxation): for each strip the c_ij multiplied by a common factor k (C fixed)
and k, a, τ1, τ2 fitted to the whole ramp-and-hold history, f = Σ (σ(t_i) − R_i)²; the directions
agree when their k coincide within the confidence intervals; :func:`fit_relaxation_common_k`
fits one k for both directions at once (the "iterate until both give the same k" of the
reference, done as one joint least-squares problem).

Least squares by :func:`scipy.optimize.least_squares` (trust-region reflective) with bounds in
transformed variables: log C, log τ1, log(τ2/τ1) (so 0 < τ1 < τ2), a, k > 0 and the published
sign conditions c1 = c(0,2) > 0, c4 = c(3,0) > 0, c12 = c(1,1) < 0 as bounds. Confidence
intervals: linearized, cov = s² (JᵀJ)⁻¹ with s² = 2·cost/(n − p) and J the Jacobian of the
residuals (finite differences) in the fit variables, mapped to the parameters by the delta method;
95 % intervals with Student's t, symmetric in log p for the positive parameters (C, k, a, τ1, τ2). Identifiability: a parameter is reported as not identifiable when
the scaled Jacobian is rank deficient along it (relative singular value < 1e-8) or its relative
standard error exceeds 50 %.

Data: :class:`UniaxialData` from a CSV (columns time s, strain, stress Pa) per direction.
"""
from __future__ import annotations

import csv
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import scipy.optimize
import scipy.stats

from .histories import RampHold, uniaxial_stress_history
from .hyperelastic import DIRECTIONS, ExponentialLaw, monomial_key
from .relaxation import ReducedRelaxation

RANK_TOL = 1e-8            # relative singular value below which a direction is unidentified
REL_SE_LIMIT = 0.5         # relative standard error above which a parameter is flagged
SIGN_BOUNDS = {"0,2": (0.0, np.inf), "3,0": (0.0, np.inf), "1,1": (-np.inf, 0.0)}


@dataclass(frozen=True)
class UniaxialData:
    """One uniaxial test: direction "x" or "theta"; time (s), Green strain, stress (Pa) arrays."""

    direction: str
    time: np.ndarray
    strain: np.ndarray
    stress: np.ndarray
    source: str = ""

    def __post_init__(self):
        if self.direction not in DIRECTIONS:
            raise ValueError(f"direction: must be 'x' or 'theta', got {self.direction!r}")
        arrs = [np.asarray(getattr(self, k), float) for k in ("time", "strain", "stress")]
        if len({a.shape for a in arrs}) != 1 or arrs[0].ndim != 1 or arrs[0].size < 2:
            raise ValueError(f"{self.source or 'data'}: time, strain, stress must be 1-D arrays "
                             f"of one length >= 2, got shapes {[a.shape for a in arrs]}")
        for k, a in zip(("time", "strain", "stress"), arrs):
            if not np.all(np.isfinite(a)):
                raise ValueError(f"{self.source or 'data'}: non-finite {k} values")
            object.__setattr__(self, k, a)
        if np.any(np.diff(arrs[0]) < 0):
            raise ValueError(f"{self.source or 'data'}: time must be non-decreasing")

    @classmethod
    def from_csv(cls, path, direction: str) -> "UniaxialData":
        """Read a CSV of rows ``time, strain, stress`` (s, –, Pa); a header line is skipped."""
        rows = []
        with open(path, newline="") as fh:
            for k, row in enumerate(csv.reader(fh)):
                if not row or row[0].lstrip().startswith("#"):
                    continue
                try:
                    vals = [float(v) for v in row[:3]]
                except ValueError:
                    if k == 0:
                        continue            # header
                    raise ValueError(f"{path}:{k + 1}: expected 3 numbers (time, strain, "
                                     f"stress), got {row!r}") from None
                if len(vals) != 3:
                    raise ValueError(f"{path}:{k + 1}: expected 3 columns, got {row!r}")
                rows.append(vals)
        if not rows:
            raise ValueError(f"{path}: no data rows")
        a = np.array(rows)
        return cls(direction, a[:, 0], a[:, 1], a[:, 2], source=str(path))

    def to_csv(self, path) -> Path:
        path = Path(path)
        np.savetxt(path, np.column_stack([self.time, self.strain, self.stress]), delimiter=",",
                   header="time_s,strain,stress_Pa", comments="")
        return path


@dataclass
class FitResult:
    """Estimates with linearized 95 % confidence intervals and an identifiability report."""

    names: list
    values: np.ndarray
    stderr: np.ndarray
    ci95: np.ndarray                        # (p, 2)
    identifiable: dict                      # name -> bool
    notes: list = field(default_factory=list)
    rms: float = math.nan                   # Pa
    n_data: int = 0
    success: bool = True
    message: str = ""
    rms_by_direction: dict = field(default_factory=dict)      # Pa

    def value(self, name):
        return float(self.values[self.names.index(name)])

    def summary(self) -> dict:
        return {"parameters": {n: {"value": float(v), "stderr": float(s),
                                   "ci95": [float(lo), float(hi)],
                                   "identifiable": bool(self.identifiable[n])}
                               for n, v, s, (lo, hi) in zip(self.names, self.values,
                                                            self.stderr, self.ci95)},
                "rms_Pa": self.rms, "rms_by_direction_Pa": dict(self.rms_by_direction),
                "n_data": self.n_data, "success": self.success,
                "message": self.message, "notes": list(self.notes)}


# ---------------------------------------------------------------------- generic machinery
@dataclass(frozen=True)
class _Var:
    """A fitted variable y with parameter value p = to_param(y) and dp/dy."""

    name: str
    kind: str            # "lin" or "log"

    def to_param(self, y):
        return math.exp(y) if self.kind == "log" else y

    def from_param(self, p):
        return math.log(p) if self.kind == "log" else p

    def dp_dy(self, y):
        return math.exp(y) if self.kind == "log" else 1.0


def _least_squares(residual, y0, lower, upper, names, params_of, jac_params, positive):
    """Solve, then build the covariance of the parameters (delta method).

    params_of(y) -> parameter vector; jac_params(y) -> d params/d y (p × p); positive[i]:
    parameter i is fitted through a logarithm, its 95 % interval is p·exp(±t·se/p)
    (the symmetric interval of log p), others p ± t·se.
    """
    lower, upper = np.asarray(lower, float), np.asarray(upper, float)
    pad = 1e-9 * (1.0 + np.abs(np.asarray(y0, float)))
    y0 = np.minimum(np.maximum(np.asarray(y0, float), lower + pad), upper - pad)
    sol = scipy.optimize.least_squares(residual, y0, bounds=(lower, upper), x_scale="jac",
                                       method="trf", diff_step=1e-7, xtol=1e-12, ftol=1e-12,
                                       gtol=1e-12, max_nfev=400)
    res = _intervals(sol.jac, sol.cost, sol.x, names, params_of, jac_params, positive)
    res.success, res.message = bool(sol.success), str(sol.message)
    return res


def _intervals(J, cost, y, names, params_of, jac_params, positive) -> FitResult:
    """Linearized 95 % intervals and the identifiability report at fit variables ``y``.

    J : Jacobian of the residuals in the fit variables (n × p); cost : ½ Σ residual².
    """
    n, p = J.shape
    dof = max(n - p, 1)
    s2 = 2.0 * cost / dof
    scale = np.linalg.norm(J, axis=0)
    scale[scale == 0.0] = 1.0
    U, sv, Vt = np.linalg.svd(J / scale, full_matrices=False)
    rel = sv / sv[0] if sv[0] > 0 else np.zeros_like(sv)
    keep = rel > RANK_TOL
    inv = (Vt[keep].T / sv[keep] ** 2) @ Vt[keep]
    cov_y = s2 * inv / np.outer(scale, scale)
    D = jac_params(y)
    cov_p = D @ cov_y @ D.T
    values = params_of(y)
    se = np.sqrt(np.maximum(np.diag(cov_p), 0.0))
    tq = scipy.stats.t.ppf(0.975, dof)
    ci = np.column_stack([values - tq * se, values + tq * se])
    for i in np.nonzero(np.asarray(positive, bool))[0]:
        f = math.exp(min(tq * se[i] / values[i], 700.0))
        ci[i] = (values[i] / f, values[i] * f)
    ident, notes = {}, []
    null = Vt[~keep]
    for v in null:      # unresolved direction of the (scaled) fit variables
        comb = " + ".join(f"{c:.3g}·δ{nm}" for c, nm in zip(v, names) if abs(c) > 0.1)
        notes.append(f"the data do not constrain the combination {comb} (scaled fit variables)")
    for i, nm in enumerate(names):
        in_null = bool(null.size) and np.max(np.abs(null[:, i])) > 0.1
        rse = se[i] / abs(values[i]) if values[i] != 0 else math.inf
        ident[nm] = (not in_null) and rse <= REL_SE_LIMIT
        if in_null:
            se[i], ci[i] = math.inf, (-math.inf, math.inf)
            notes.append(f"{nm}: not identifiable from these data (the Jacobian is rank "
                         f"deficient along it; relative singular value < {RANK_TOL:g})")
        elif rse > REL_SE_LIMIT:
            notes.append(f"{nm}: not identifiable from these data (relative standard error "
                         f"{rse:.2g} > {REL_SE_LIMIT:g}; 95 % CI [{ci[i, 0]:.4g}, "
                         f"{ci[i, 1]:.4g}])")
    for i in range(p):
        for j in range(i + 1, p):
            if se[i] > 0 and se[j] > 0:
                rho = cov_p[i, j] / (se[i] * se[j])
                if abs(rho) > 0.99:
                    notes.append(f"{names[i]} and {names[j]} are strongly correlated "
                                 f"(ρ = {rho:.3f}): the data determine a combination of them")
    return FitResult(names=list(names), values=values, stderr=se, ci95=ci, identifiable=ident,
                     notes=notes, rms=float(math.sqrt(2.0 * cost / n)), n_data=n)


# ---------------------------------------------------------------------- step 1
def fit_hyperelastic(data, initial: ExponentialLaw, free=("0,2", "1,1", "3,0"),
                     fit_C: bool = True):
    """Step 1: C and the monomials ``free`` from extension curves of both directions together.

    data : UniaxialData (any number, both directions; time unused) — stress σ̃_dir(ε).
    initial : starting law (its other monomials stay fixed). Bounds: C > 0 (log variable) and
    the published signs c(0,2) > 0, c(3,0) > 0, c(1,1) < 0.
    Returns (fitted ExponentialLaw, FitResult with names "C" and the monomial keys).
    """
    data = list(data)
    if not data:
        raise ValueError("data: need at least one extension curve")
    free = [monomial_key(tuple(int(v) for v in k.split(","))) for k in free]
    variables = ([_Var("C", "log")] if fit_C else []) + [_Var(k, "lin") for k in free]
    scale = np.concatenate([d.stress for d in data])
    weight = 1.0 / max(np.max(np.abs(scale)), 1e-300)

    def law_of(y):
        vals = {v.name: v.to_param(yi) for v, yi in zip(variables, y)}
        c = dict(initial.c)
        c.update({k: vals[k] for k in free})
        return ExponentialLaw(vals.get("C", initial.C), c)

    def residual(y):
        law = law_of(y)
        out = []
        for d in data:
            try:
                model = law.uniaxial(d.direction, d.strain)["stress"]
            except ValueError:
                model = np.full(d.strain.shape, 1e3 / weight)
            out.append((model - d.stress) * weight)
        return np.concatenate(out)

    y0 = [v.from_param(initial.C if v.name == "C" else initial.c.get(v.name, 0.0))
          for v in variables]
    lower = [-np.inf if v.kind == "log" else SIGN_BOUNDS.get(v.name, (-np.inf, np.inf))[0]
             for v in variables]
    upper = [np.inf if v.kind == "log" else SIGN_BOUNDS.get(v.name, (-np.inf, np.inf))[1]
             for v in variables]
    res = _least_squares(residual, y0, lower, upper, [v.name for v in variables],
                         lambda y: np.array([v.to_param(yi) for v, yi in zip(variables, y)]),
                         lambda y: np.diag([v.dp_dy(yi) for v, yi in zip(variables, y)]),
                         [v.kind == "log" for v in variables])
    res.rms /= weight
    law = law_of([v.from_param(p) for v, p in zip(variables, res.values)])
    res.notes.append(_convexity_note(law, data))
    return law, res


def _convexity_note(law, data):
    pts = []
    for d in data:
        f = law.uniaxial(d.direction, d.strain)["free"]
        pts.append((d.strain, f) if d.direction == "x" else (f, d.strain))
    ex = np.concatenate([p[0] for p in pts])
    et = np.concatenate([p[1] for p in pts])
    rep = law.convexity(ex, et)
    failed = [k for k, v in {**rep["quadratic_part"], **rep["sign_conditions"]}.items() if not v]
    return (f"convexity: Hessian of W positive semi-definite at {100 * rep['convex_fraction']:.0f} % "
            f"of the data points (min eigenvalue {rep['min_eigenvalue']:.3g} Pa); conditions "
            f"failed: {failed or 'none'}")


# ---------------------------------------------------------------------- step 2
REL_NAMES = ("a", "tau1", "tau2")


def _rel_vars(prefix=""):
    return [_Var(prefix + "a", "log"), _Var(prefix + "tau1", "log"),
            _Var(prefix + "tau2/tau1", "log")]


def _relaxation_of(y3):
    a, tau1, ratio = math.exp(y3[0]), math.exp(y3[1]), math.exp(y3[2])
    return ReducedRelaxation(a=a, tau1=tau1, tau2=tau1 * ratio)


def _rel_params(y3):
    a, tau1, ratio = math.exp(y3[0]), math.exp(y3[1]), math.exp(y3[2])
    return [a, tau1, tau1 * ratio], np.array([[a, 0, 0], [0, tau1, 0],
                                              [0, tau1 * ratio, tau1 * ratio]])


def _rel_y0(rel: ReducedRelaxation):
    return [math.log(rel.a), math.log(rel.tau1), math.log(rel.tau2 / rel.tau1)]


def fit_relaxation_common_k(tests, law: ExponentialLaw, initial: dict, k0: float = 1.0):
    """Step 2 for one or both directions with one common k (C fixed, every c_ij × k).

    tests : {direction: (UniaxialData, RampHold)}; initial : {direction: ReducedRelaxation}.
    Residuals are scaled by each test's peak stress (equal weight per test). Returns
    (k, {direction: ReducedRelaxation}, FitResult with names "k", "<dir>.a", "<dir>.tau1",
    "<dir>.tau2").
    """
    dirs = [d for d in DIRECTIONS if d in tests]
    if not dirs:
        raise ValueError("tests: need a ramp-and-hold test of 'x' and/or 'theta'")
    weights = {d: 1.0 / np.max(np.abs(tests[d][0].stress)) for d in dirs}

    def errors(y):          # model − data per test, Pa
        k = math.exp(y[0])
        out = {}
        for i, d in enumerate(dirs):
            data, hist = tests[d]
            rel = _relaxation_of(y[1 + 3 * i: 4 + 3 * i])
            out[d] = uniaxial_stress_history(law.scaled(k), d, rel, hist, data.time) - data.stress
        return out

    def residual(y):
        e = errors(y)
        return np.concatenate([e[d] * weights[d] for d in dirs])

    y0 = [math.log(k0)] + sum((_rel_y0(initial[d]) for d in dirs), [])
    names = ["k"] + [f"{d}.{n}" for d in dirs for n in REL_NAMES]

    def params_of(y):
        return np.array([math.exp(y[0])] + sum((_rel_params(y[1 + 3 * i: 4 + 3 * i])[0]
                                                 for i in range(len(dirs))), []))

    def jac_params(y):
        D = np.zeros((len(y), len(y)))
        D[0, 0] = math.exp(y[0])
        for i in range(len(dirs)):
            D[1 + 3 * i: 4 + 3 * i, 1 + 3 * i: 4 + 3 * i] = _rel_params(y[1 + 3 * i: 4 + 3 * i])[1]
        return D

    lower = [-np.inf] + [-np.inf, -np.inf, 1e-6] * len(dirs)       # log(τ2/τ1) > 0
    res = _least_squares(residual, y0, lower, [np.inf] * len(y0), names, params_of, jac_params,
                         [True] * len(y0))
    k = res.value("k")
    y_hat = [math.log(k)] + sum((_rel_y0(ReducedRelaxation(
        a=res.value(f"{d}.a"), tau1=res.value(f"{d}.tau1"), tau2=res.value(f"{d}.tau2")))
        for d in dirs), [])
    err = errors(y_hat)
    res.rms = float(np.sqrt(np.mean(np.concatenate(list(err.values())) ** 2)))
    res.rms_by_direction = {d: float(np.sqrt(np.mean(err[d] ** 2))) for d in dirs}
    rels = {d: ReducedRelaxation(a=res.value(f"{d}.a"), tau1=res.value(f"{d}.tau1"),
                                 tau2=res.value(f"{d}.tau2")) for d in dirs}
    return k, rels, res


def fit_relaxation(data: UniaxialData, history: RampHold, law: ExponentialLaw,
                   initial: ReducedRelaxation, k0: float = 1.0):
    """Step 2 for one strip: k, a, τ1, τ2 from its ramp-and-hold history (docs/physics.md §11.5)."""
    return fit_relaxation_common_k({data.direction: (data, history)}, law,
                                   {data.direction: initial}, k0)


def joint_intervals(extension, relaxation_tests, law: ExponentialLaw, k: float, rels: dict,
                    free=("0,2", "1,1", "3,0")) -> FitResult:
    """Intervals of all parameters from all data at once, at the two-step estimate.

    The step-2 intervals hold the step-1 law fixed; here C, the monomials ``free``, k and a, τ1,
    τ2 of each direction are linearized together over the extension and ramp-and-hold data,
    each test's residuals divided by its own rms (its noise estimate), so the uncertainty of
    the elastic law reaches k and the relaxation parameters. Jacobian by central differences
    in the fit variables (log C, c_ij, log k, log a, log τ1, log(τ2/τ1)). Names "C", the monomial
    keys, "k", "<dir>.a", "<dir>.tau1", "<dir>.tau2".
    """
    dirs = [d for d in DIRECTIONS if d in relaxation_tests]
    free = list(free)
    nf = 1 + len(free)

    def split(y):
        c = dict(law.c)
        c.update({key: y[1 + i] for i, key in enumerate(free)})
        elastic = ExponentialLaw(math.exp(y[0]), c)
        kk = math.exp(y[nf])
        rel = {d: _relaxation_of(y[nf + 1 + 3 * i: nf + 4 + 3 * i]) for i, d in enumerate(dirs)}
        return elastic, kk, rel

    def blocks(y):
        elastic, kk, rel = split(y)
        out = [elastic.uniaxial(d.direction, d.strain)["stress"] - d.stress for d in extension]
        out += [uniaxial_stress_history(elastic.scaled(kk), d, rel[d], relaxation_tests[d][1],
                                        relaxation_tests[d][0].time) - relaxation_tests[d][0].stress
                for d in dirs]
        return out

    y_hat = np.array([math.log(law.C)] + [law.c.get(key, 0.0) for key in free] + [math.log(k)]
                     + sum((_rel_y0(rels[d]) for d in dirs), []))
    noise = [max(float(np.sqrt(np.mean(b ** 2))), 1e-300) for b in blocks(y_hat)]

    def residual(y):
        return np.concatenate([b / s_ for b, s_ in zip(blocks(y), noise)])

    r0 = residual(y_hat)
    J = np.empty((r0.size, y_hat.size))
    for j in range(y_hat.size):
        h = 1e-6 * max(1.0, abs(y_hat[j]))
        yp, ym = y_hat.copy(), y_hat.copy()
        yp[j] += h
        ym[j] -= h
        J[:, j] = (residual(yp) - residual(ym)) / (2 * h)
    names = ["C"] + free + ["k"] + [f"{d}.{n}" for d in dirs for n in REL_NAMES]
    lin = {1 + i for i in range(len(free))}

    def params_of(y):
        vals = [math.exp(y[0])] + list(y[1:nf]) + [math.exp(y[nf])]
        for i in range(len(dirs)):
            vals += _rel_params(y[nf + 1 + 3 * i: nf + 4 + 3 * i])[0]
        return np.array(vals)

    def jac_params(y):
        D = np.eye(y.size)
        D[0, 0], D[nf, nf] = math.exp(y[0]), math.exp(y[nf])
        for i in range(len(dirs)):
            sl = slice(nf + 1 + 3 * i, nf + 4 + 3 * i)
            D[sl, sl] = _rel_params(y[sl])[1]
        return D

    res = _intervals(J, 0.5 * float(r0 @ r0), y_hat, names, params_of, jac_params,
                     [j not in lin for j in range(y_hat.size)])
    res.message = "joint linearization at the two-step estimate"
    return res


def two_step_fit(extension, relaxation_tests, initial_law: ExponentialLaw, initial_rel: dict):
    """The published two-step procedure (docs/physics.md §11.5); returns a dict of results.

    extension : UniaxialData of both directions (step 1); relaxation_tests : {direction:
    (UniaxialData, RampHold)}; initial_rel : {direction: ReducedRelaxation}.
    Keys: "law" (step 1), "step1" (FitResult), "per_direction" {d: (k, rel, FitResult)},
    "k_agree" (the per-direction k within each other's 95 % intervals), "common"
    (k, rels, FitResult of the joint fit with one k), "joint" (:func:`joint_intervals` at
    the common-k estimate: all parameters' intervals with the step-1 uncertainty included).
    """
    law, step1 = fit_hyperelastic(extension, initial_law)
    per = {}
    for d, (data, hist) in relaxation_tests.items():
        k, rels, res = fit_relaxation(data, hist, law, initial_rel[d])
        per[d] = (k, rels[d], res)
    ks = [(v[0], v[2].ci95[0]) for v in per.values()]
    agree = all(lo <= k2 <= hi for _, (lo, hi) in ks for k2, _ in ks)
    common = fit_relaxation_common_k(relaxation_tests, law, initial_rel,
                                     k0=float(np.mean([k for k, _ in ks])))
    joint = joint_intervals(extension, relaxation_tests, law, common[0], common[1])
    return {"law": law, "step1": step1, "per_direction": per, "k_agree": agree,
            "common": common, "joint": joint}


# ---------------------------------------------------------------------- synthetic data
PUBLISHED_RAMPS = {"theta": RampHold(rate=0.01869, t0=1.841), "x": RampHold(rate=0.06187, t0=5.688)}
"""Ramp-and-hold inputs of the reference (docs/physics.md §11.5): γ (1/s), t0 (s)."""
PUBLISHED_EXTENSION_RATES = {"theta": 1.246e-4, "x": 1.547e-4}
"""Low-rate extension tests of the reference (docs/physics.md §11.5), 1/s."""


def ramp_hold_times(history: RampHold, hold: float = 1000.0, n_ramp: int = 40,
                    n_hold: int = 80) -> np.ndarray:
    """Sampling of a ramp-and-hold test: n_ramp uniform on (0, t0], n_hold log-spaced on the
    hold from t0 + 1 ms to t0 + hold (s)."""
    return np.concatenate([np.linspace(history.t0 / n_ramp, history.t0, n_ramp),
                           history.t0 + np.geomspace(1e-3, hold, n_hold)])


def synthetic_extension(law: ExponentialLaw, direction: str, max_strain: float,
                        noise: float = 0.01, n: int = 60, rng=None) -> UniaxialData:
    """Elastic extension curve σ̃_dir(ε) at the published low rate, with additive Gaussian noise
    of standard deviation ``noise`` × (peak stress)."""
    rng = np.random.default_rng(rng)
    eps = np.linspace(max_strain / n, max_strain, n)
    sig = law.uniaxial(direction, eps)["stress"]
    sig = sig + noise * np.max(np.abs(sig)) * rng.standard_normal(n)
    return UniaxialData(direction, eps / PUBLISHED_EXTENSION_RATES[direction], eps, sig,
                        source=f"synthetic extension {direction}")


def synthetic_relaxation(law: ExponentialLaw, direction: str, rel: ReducedRelaxation,
                         history: RampHold, noise: float = 0.01, hold: float = 1000.0,
                         rng=None) -> UniaxialData:
    """QLV ramp-and-hold history (docs/physics.md §11.4) with additive Gaussian noise of standard
    deviation ``noise`` × (peak stress); sampled by :func:`ramp_hold_times`."""
    rng = np.random.default_rng(rng)
    t = ramp_hold_times(history, hold)
    sig = uniaxial_stress_history(law, direction, rel, history, t)
    sig = sig + noise * np.max(np.abs(sig)) * rng.standard_normal(t.size)
    return UniaxialData(direction, t, history.strain(t), sig,
                        source=f"synthetic ramp-and-hold {direction}")
