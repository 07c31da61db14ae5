"""Identification: design variables fitted to measured natural frequencies (issue 8, item 2).

One IPOPT problem (exact derivatives by CasADi's AD) whose unknowns are the design variables
d, the loaded static state q* and, per measured mode j, the mode shape φ_j and λ_j = ω_j²::

    min  ½ Σ_j ((√λ_j − ω_j^meas) / σ_j)²  + ½ μ Σ_k ((d_k − d_k⁰)/s_k)²
    s.t. ∇Π(q*; d) = 0                        static state under the mean loads (physics.md §8.1)
         (K_T(q*; d) − λ_j M) φ_j = 0         K_T = ∇²Π(q*; d), M with the added mass (§8.2)
         φ_j[dom_j] = 1                       normalization at the dominant coordinate

**Mode matching by dominant coordinate**: measured mode j names a coordinate (``"w2,0"``; for
shells n ≥ 1 the family may be left out, ``"w1,2"``); the start is the model mode at the start
design whose dominant label (physics §8.3) is that coordinate, and the normalization φ_j[dom_j] = 1
keeps following it. Measured modes whose coordinate is not in the basis are skipped and
listed. At the solution the static state is recomputed by continuation and the modes by the
eigensolver (``casfsi.analysis.modes``), an independent check that reports the matched dominant
labels and the difference to the NLP's frequencies.

**Confidence intervals and identifiability**: r_j = (ω_j − ω_j^meas)/σ_j, J = ∂r/∂d exact
(eigenvalue sensitivities through the static state: dλ/dd = φᵀ(∂K/∂d + ∂K/∂q dq*/dd)φ / φᵀMφ,
dq*/dd = −K_T⁻¹ ∂∇Π/∂d). Covariance (JᵀJ)⁻¹ with σ_j the stated measurement uncertainty
(``sigma_hz`` per mode or ``sigma_rel``; without either, σ_j = 1 % of the measured frequency
is assumed and said so); 95 % intervals ±1.96 σ_d. The singular values of J·diag(s) (s the
design scales) give the rank and condition; directions with singular value below 1e-6 of the
largest are the combinations the data cannot identify, and a parameter is reported
*unidentified* when its share of such a direction exceeds 10 % (e.g. G from axisymmetric
modes, which do not depend on it; or 4 unknowns from 3 frequencies): no interval (std = inf,
null in JSON); along such directions only the weak pull to the start (μ) holds the value, to
about IPOPT's tolerance / μ (G moved 3.6 % in the modal-test fit). The intervals of the others
are those of the identified subspace (pseudo-inverse); parameters at a bound and parameters
whose 95 % interval is wider than their value are flagged.

Data files (TOML or JSON)::

    sigma_rel = 0.01                      # optional, relative std of the frequencies
    [[mode]]
    label = "w1,0"                        # or m = 1, n = 0 (w coordinate)
    f_hz = 36.48
    zeta = 0.0479                         # optional (reported, not fitted)
    sigma_hz = 0.2                        # optional
"""
from __future__ import annotations

import json
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import casadi as ca
import numpy as np

from ..case import CaseError
from .nlp import NLPBuilder, SolveOutcome
from .modematch import dominant_index, label_matches, match_mode
from .static import StaticBlocks
from .variables import as_design

#: assumed relative uncertainty of a measured frequency when the data state none
DEFAULT_SIGMA_REL = 0.01
#: relative singular value below which a direction of the design space is not identified
NULL_TOL = 1e-6


# ---------------------------------------------------------------------------- data
@dataclass(frozen=True)
class MeasuredMode:
    """One measured mode: dominant coordinate label, frequency (Hz), optional damping ratio
    and frequency uncertainty (Hz)."""
    label: str
    f_hz: float
    zeta: float | None = None
    sigma_hz: float | None = None

    @property
    def omega(self) -> float:
        return 2.0 * math.pi * self.f_hz


@dataclass(frozen=True)
class ModalData:
    """Measured modes and the relative uncertainty (None: not stated)."""
    modes: tuple
    sigma_rel: float | None = None
    source: str | None = None

    def sigma(self, mode: MeasuredMode) -> tuple[float, bool]:
        """(σ of ω in rad/s, assumed?) of one mode."""
        if mode.sigma_hz is not None:
            return 2 * math.pi * mode.sigma_hz, False
        if self.sigma_rel is not None:
            return self.sigma_rel * mode.omega, False
        return DEFAULT_SIGMA_REL * mode.omega, True


def load_modal_data(path_or_dict) -> ModalData:
    """Measured modes from a TOML/JSON file or a mapping (see the module docstring).

    Raises CaseError naming the entry (``data.mode[2].f_hz: ...``) for bad input.
    """
    src = None
    if isinstance(path_or_dict, (str, Path)):
        src = str(path_or_dict)
        p = Path(path_or_dict)
        if not p.is_file():
            raise CaseError(f"data: file not found: {src!r}")
        text = p.read_bytes()
        try:
            raw = json.loads(text) if p.suffix == ".json" else tomllib.loads(text.decode())
        except (ValueError, tomllib.TOMLDecodeError) as err:
            raise CaseError(f"data: {src}: cannot parse: {err}") from None
    else:
        raw = dict(path_or_dict)
    unknown = sorted(set(raw) - {"mode", "modes", "sigma_rel", "description", "case"})
    if unknown:
        raise CaseError(f"data: unknown keys {unknown}; valid: mode, sigma_rel, description")
    entries = raw.get("mode", raw.get("modes", []))
    if not isinstance(entries, list) or not entries:
        raise CaseError("data.mode: need a non-empty list of measured modes")
    modes = [_mode(e, k) for k, e in enumerate(entries, start=1)]
    sr = raw.get("sigma_rel")
    if sr is not None and not (isinstance(sr, (int, float)) and sr > 0):
        raise CaseError(f"data.sigma_rel: must be a number > 0, got {sr!r}")
    return ModalData(tuple(modes), None if sr is None else float(sr), src)


def _mode(e, k) -> MeasuredMode:
    key = f"data.mode[{k}]"
    if not isinstance(e, dict):
        raise CaseError(f"{key}: must be a table, got {e!r}")
    bad = sorted(set(e) - {"label", "m", "n", "family", "f_hz", "zeta", "sigma_hz"})
    if bad:
        raise CaseError(f"{key}: unknown keys {bad}")
    if "label" in e:
        label = str(e["label"])
    elif "m" in e and "n" in e:
        label = f"w{int(e['m'])},{int(e['n'])}" + (f",{e['family']}" if "family" in e else "")
    else:
        raise CaseError(f"{key}: give label = 'w1,0' or m, n")
    f = e.get("f_hz")
    if not isinstance(f, (int, float)) or not f > 0:
        raise CaseError(f"{key}.f_hz: must be a frequency > 0 Hz, got {f!r}")
    for opt in ("zeta", "sigma_hz"):
        v = e.get(opt)
        if v is not None and not (isinstance(v, (int, float)) and v >= 0):
            raise CaseError(f"{key}.{opt}: must be a number >= 0, got {v!r}")
    return MeasuredMode(label, float(f), e.get("zeta"), e.get("sigma_hz"))


def model_modal_data(system, labels, p=None, sigma_rel=None) -> ModalData:
    """Frequencies computed by the model itself (static state, modes) for ``labels``: exact
    data for recovery tests."""
    from ..analysis.modes import natural_modes, static_state
    st = static_state(system, p)
    md = natural_modes(system, st.q, p)
    out = []
    for lab in labels:
        j = match_mode(md, lab)
        if j is None:
            raise ValueError(f"no model mode dominated by {lab!r}")
        out.append(MeasuredMode(lab, float(md.omega[j] / (2 * math.pi))))
    return ModalData(tuple(out), sigma_rel)


# ---------------------------------------------------------------------------- the problem
@dataclass
class IdentificationResult(SolveOutcome):
    """Result of :meth:`Identification.solve` (JSON: :meth:`summary`)."""
    design: dict = None
    design_start: dict = None
    frequencies: list = None
    confidence: dict = None
    identifiability: dict = None
    check: dict = None
    skipped: list = None
    sigma_assumed: bool = False
    regularization: float = 0.0
    q: np.ndarray = field(default=None, repr=False)

    def summary(self) -> dict:
        out = {k: getattr(self, k) for k in (
            "design", "design_start", "frequencies", "confidence", "identifiability", "check",
            "skipped", "sigma_assumed", "regularization")}
        return {**out, **self.outcome()}


class Identification:
    """Fit design variables of a case System to measured natural frequencies (module doc).

    Parameters
    ----------
    system : System of a case (``system_from_case(case, design=...)``), quiescent modes
    data : ModalData (or a path / mapping for :func:`load_modal_data`)
    design : design variables (default ``system.design``)
    p : base parameter vector (default the System defaults: the start design)
    regularization : μ ≥ 0: weight of ½ Σ((d − d⁰)/s)² against the data term. Directions the
        data do not determine (G from axisymmetric modes, more unknowns than data) would
        otherwise drift freely; μ selects the fit nearest to the start there. The bias it
        adds to determined directions is about μ·cond(J)²·|d⁰ − d|/s (1e-9 relative for the
        default 1e-10 and the recovery tests).
    """

    def __init__(self, system, data, design=None, p=None, regularization: float = 1e-10):
        self.system = system
        self.data = data if isinstance(data, ModalData) else load_modal_data(data)
        self.design = as_design(system, design)
        if not self.design:
            raise ValueError("no design variables to identify: declare some ([design], "
                             "--design NAME)")
        self.p0 = system.params(None, base=p)
        self.idesign = [system.param_index(dv.name) for dv in self.design]
        self.mu = float(regularization)
        if self.mu < 0:
            raise ValueError(f"regularization must be >= 0, got {regularization}")
        self.blocks = StaticBlocks(system)
        self.static, self.M, self.N = self.blocks.static, self.blocks.M, self.blocks.N

    def _params(self, d):
        """MX parameter vector of the System with design values d."""
        p = ca.MX(ca.DM(self.p0))
        for k, i in enumerate(self.idesign):
            p[i] = d[k]
        return p

    def start(self):
        """Static state and modes at the start design; the matched modes (index, dominant)."""
        st, md = self.blocks.state(self.p0)
        matched, skipped = [], []
        labels = self.system.labels[:self.N]
        for mm in self.data.modes:
            j = match_mode(md, mm.label)
            if j is None:
                why = ("not a coordinate of the basis" if not any(
                    label_matches(mm.label, lab) for lab in labels)
                    else "no model mode is dominated by it")
                skipped.append({"label": mm.label, "f_hz": mm.f_hz, "reason": why})
                continue
            matched.append((mm, j, dominant_index(md, j, mm.label)))
        if not matched:
            raise ValueError("no measured mode matches a model mode (labels "
                             f"{[m.label for m in self.data.modes]})")
        self._st, self._md, self.matched, self.skipped = st, md, matched, skipped
        return matched

    # ------------------------------------------------------------------ the NLP
    def solve(self, tol: float = 1e-12, max_iter: int = 200, print_level: int | None = None,
              check: bool = True) -> IdentificationResult:
        if not hasattr(self, "matched"):
            self.start()
        st, md = self._st, self._md
        nlp = NLPBuilder()
        sc = np.array([dv.scale for dv in self.design])
        d0 = self.p0[self.idesign]
        dt = nlp.variable("design", len(sc), d0 / sc, [dv.lower / dv.scale for dv in self.design],
                          [dv.upper / dv.scale for dv in self.design])
        d = dt * ca.DM(sc)
        q, K = self.blocks.add_static(nlp, "static", self._params(d), st.q, md.K)
        resid, sig_assumed = [], False
        for k, (mm, j, dom) in enumerate(self.matched):
            lam = self.blocks.add_mode(nlp, str(k), K, md.vectors[:, j], md.omega[j] ** 2, dom,
                                       md.K)
            s, assumed = self.data.sigma(mm)
            sig_assumed |= assumed
            resid.append((ca.sqrt(lam) - mm.omega) / s)
        r = ca.vertcat(*resid)
        f = 0.5 * ca.sumsqr(r)
        if self.mu > 0:
            f = f + 0.5 * self.mu * ca.sumsqr(dt - ca.DM(d0 / sc))
        res = nlp.solve(f, record=("design",), tol=tol, max_iter=max_iter,
                        print_level=print_level)
        dval = nlp.value(res.x, "design") * sc
        qval = nlp.value(res.x, "static") * self.blocks.q_scale(st.q)
        lam = np.array([nlp.value(res.x, f"lambda_{k}")[0] * md.omega[j] ** 2
                        for k, (mm, j, dom) in enumerate(self.matched)])
        phis = [nlp.value(res.x, f"phi_{k}") for k in range(len(self.matched))]
        names = [dv.name for dv in self.design]
        p_fit = self.p0.copy()
        p_fit[self.idesign] = dval
        J, omega = self.residual_jacobian(qval, p_fit, phis, lam)
        conf, ident = self._confidence(J, dval, sc, names)
        om_start = np.array([md.omega[j] for _, j, _ in self.matched])
        freqs = [{"label": mm.label, "measured_hz": mm.f_hz, "start_hz": om_start[k] / (2 * math.pi),
                  "fitted_hz": math.sqrt(lam[k]) / (2 * math.pi),
                  "relative_error": (math.sqrt(lam[k]) - mm.omega) / mm.omega,
                  "sigma_hz": self.data.sigma(mm)[0] / (2 * math.pi), "zeta_measured": mm.zeta}
                 for k, (mm, j, dom) in enumerate(self.matched)]
        chk = self.check(p_fit, lam, qval) if check else {}
        message = res.message
        if chk and not chk["ok"]:
            message = (message + " " if message else "") + (
                "the NLP's static state or frequencies are not those reached by continuation "
                f"from the unloaded state at the fitted design ({chk.get('message') or chk}): "
                "the fit sits on another equilibrium; tighten the design bounds")
        if chk.get("mixed_modes_hz"):
            message = (message + " " if message else "") + (
                f"at the fit several modes are dominated by the same coordinate "
                f"{chk['mixed_modes_hz']} (Hz): mode matching by dominant coordinate is "
                f"ambiguous there; each fitted mode was followed continuously from the start")
        return IdentificationResult(
            **SolveOutcome.of(res, names, sc, message), design=dict(zip(names, map(float, dval))),
            design_start=dict(zip(names, map(float, d0))), frequencies=freqs, confidence=conf,
            identifiability=ident, check=chk, skipped=self.skipped, sigma_assumed=sig_assumed,
            regularization=self.mu, q=qval)

    # ------------------------------------------------------------------ sensitivities
    def frequency_sensitivities(self, q, p, phis, lam):
        """(ω (m,), dω/dd (m, n_design)) at static state q, parameters p, modes φ_j, λ_j:
        eigenvalue sensitivities through the static state (exact, AD)."""
        pa = np.concatenate([p, [1.0, 0.0]])
        st = self.static
        K = -st.dfdx(0.0, q, pa)
        g_p = -st.dfdp(0.0, q, pa)[:, self.idesign]            # ∂∇Π/∂d
        dq = -np.linalg.solve(K, g_p)                          # dq*/dd
        qs, ps, ph = ca.MX.sym("q", self.N), ca.MX.sym("p", pa.size), ca.MX.sym("phi", self.N)
        quad = ca.dot(ph, ca.mtimes(-st.symbolic_functions["jac_x"](0.0, qs, ps), ph))
        fn = ca.Function("phiKphi", [qs, ps, ph], [ca.gradient(quad, qs), ca.gradient(quad, ps)])
        om, dom = [], []
        for phi, lj in zip(phis, lam):
            gq, gp = (np.asarray(v).ravel() for v in fn(q, pa, phi))
            dlam = (gp[self.idesign] + gq @ dq) / float(phi @ self.M @ phi)
            w = math.sqrt(lj)
            om.append(w)
            dom.append(dlam / (2.0 * w))
        return np.array(om), np.array(dom)

    def residual_jacobian(self, q, p, phis, lam):
        """J = ∂r/∂d (m × n_design), r_j = (ω_j − ω_j^meas)/σ_j, and ω (m,)."""
        om, dom = self.frequency_sensitivities(q, p, phis, lam)
        sig = np.array([self.data.sigma(mm)[0] for mm, _, _ in self.matched])
        return dom / sig[:, None], om

    def _confidence(self, J, d, sc, names):
        Js = J * sc[None, :]
        U, s, Vt = np.linalg.svd(Js, full_matrices=True)
        n = len(names)
        sv = np.zeros(n)
        sv[:s.size] = s
        smax = float(sv.max()) if sv.size else 0.0
        null = [k for k in range(n) if sv[k] <= NULL_TOL * smax]
        rank = n - len(null)
        Vn = Vt[null, :] if null else np.zeros((0, n))
        share = np.sum(Vn ** 2, axis=0) if null else np.zeros(n)
        unident = [names[k] for k in range(n) if share[k] > 0.1]
        # covariance of the scaled variables: pseudo-inverse on the identified subspace
        inv = np.array([0.0 if k in null else 1.0 / sv[k] ** 2 for k in range(n)])
        cov = (Vt.T * inv[None, :]) @ Vt * np.outer(sc, sc)
        sd = np.sqrt(np.maximum(np.diag(cov), 0.0))
        conf = {}
        for k, nm in enumerate(names):
            dv = self.design[k]
            tol = 1e-6 * dv.scale
            sdk = float(sd[k]) if nm not in unident else math.inf   # no interval along a null
            conf[nm] = {"value": float(d[k]), "std": sdk,
                        "ci95": [float(d[k] - 1.96 * sdk), float(d[k] + 1.96 * sdk)],
                        "identified": nm not in unident,
                        "poorly_determined": bool(1.96 * sd[k] > abs(d[k])),
                        "at_bound": bool(d[k] - dv.lower <= tol or dv.upper - d[k] <= tol)}
        cond = float(smax / sv[rank - 1]) if rank > 0 else math.inf
        ident = {"n_data": int(J.shape[0]), "n_unknowns": n, "rank": int(rank),
                 "singular_values": sv.tolist(), "condition": cond,
                 "unidentified": unident,
                 "null_directions": [{nm: float(v) for nm, v in zip(names, Vn[i])}
                                     for i in range(Vn.shape[0])],
                 "poorly_determined": [nm for nm in names if conf[nm]["poorly_determined"]],
                 "at_bound": [nm for nm in names if conf[nm]["at_bound"]],
                 "note": _note(unident, conf)}
        return conf, ident

    # ------------------------------------------------------------------ independent check
    def check(self, p, lam, q) -> dict:
        """Independent check at the fitted design: static state by continuation from the
        unloaded state and modes by the eigensolver (``casfsi.analysis.modes``).

        Reports the static-state difference to the NLP's q*, per fitted mode the nearest
        eigenfrequency and its dominant label, and the labels dominating several modes at
        the fit (mixed modes: there matching by dominant coordinate is ambiguous, and the NLP
        has followed each mode continuously from the start through φ[dom] = 1).
        ``ok``: same static state (1e-6) and every fitted ω an eigenfrequency (1e-6).
        """
        from ..analysis.modes import dominant, natural_modes, static_state
        st = static_state(self.system, p, static=self.static)
        if st.status != "converged":
            return {"ok": False, "message": f"static state at the fit: {st.message}"}
        md = natural_modes(self.system, st.q, p, static=self.static)
        doms = [dominant(md.vectors[:, j], md.M, md.labels)[0] for j in range(len(md.omega))]
        dq = float(np.max(np.abs(st.q - q)) / max(np.max(np.abs(st.q)), 1e-300))
        near, diffs, mixed = [], [], {}
        for k, (mm, _, _) in enumerate(self.matched):
            w = math.sqrt(lam[k])
            j = int(np.argmin(np.abs(md.omega - w)))
            near.append(doms[j])
            diffs.append(abs(md.omega[j] - w) / w)
            same = [float(md.omega[i] / (2 * math.pi)) for i, lab in enumerate(doms)
                    if label_matches(mm.label, lab)]
            if len(same) > 1:
                mixed[mm.label] = same
        ok = dq <= 1e-6 and max(diffs) <= 1e-6
        out = {"ok": bool(ok), "static_relative_difference": dq,
               "max_relative_difference": float(max(diffs)), "dominant": near,
               "method": "static state by continuation + eigh (casfsi.analysis.modes)"}
        if mixed:
            out["mixed_modes_hz"] = mixed
        return out


def _note(unident, conf) -> str:
    poor = [nm for nm, c in conf.items() if c["poorly_determined"] and nm not in unident]
    bound = [nm for nm, c in conf.items() if c["at_bound"]]
    parts = []
    if unident:
        parts.append(f"the data cannot identify {unident} (they move along the null "
                     f"directions without changing the fit; the weak pull to the start keeps "
                     f"them near it only to about IPOPT's tolerance / μ; no interval)")
    if poor:
        parts.append(f"{poor} poorly determined (95 % interval wider than the value)")
    if bound:
        parts.append(f"{bound} at a bound: the fit wants to leave the box; the intervals "
                     f"(linearized, unbounded) do not apply there")
    return "; ".join(parts) if parts else "all design variables identified"


def identify(system, data, design=None, **kw) -> IdentificationResult:
    """Convenience: :class:`Identification` (start, solve) in one call."""
    solve_kw = {k: kw.pop(k) for k in ("tol", "max_iter", "print_level", "check") if k in kw}
    idf = Identification(system, data, design, **kw)
    idf.start()
    return idf.solve(**solve_kw)
