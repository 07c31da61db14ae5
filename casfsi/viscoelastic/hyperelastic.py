"""Anisotropic exponential strain energy of woven Dacron, its uniaxial tests (physics §11.2, §11.5).

W = C [exp(Q) − 1],  Q = Σ c_ij ε_xx^i ε_θθ^j over the seven monomials of the general law
(Yeoman et al.): (2,0), (0,2) quadratic, (1,1) the product, (3,0), (0,3), (2,1), (1,2) cubic.
Green strains ε (dimensionless), C in Pa, W in J/m³ (= Pa), second Piola–Kirchhoff stresses
σ̃_xx = ∂W/∂ε_xx, σ̃_θθ = ∂W/∂ε_θθ in Pa (plane stress, no shear), by CasADi AD.
The reference law (docs/physics.md §11.2) keeps c1 → (0,2), c12 → (1,1), c4 → (3,0) [convention].

Uniaxial tests: in the axial test ("x") σ̃_θθ = 0 fixes ε_θθ(ε_xx); in the circumferential test
("theta") σ̃_xx = 0 fixes ε_xx(ε_θθ). Both are solved by Newton's method along the loading path,
starting at 0 and keeping the stable root (∂σ̃_free/∂ε_free > 0, a local minimum of W in the
free strain) continuous from 0, so any W works (for the reference law the closed forms are
ε_θθ = −c12 ε_xx/(2c1) and ε_xx = √(−c12 ε_θθ/(3c4))).
"""
from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

MONOMIALS = ((2, 0), (0, 2), (1, 1), (3, 0), (0, 3), (2, 1), (1, 2))
"""Exponents (i, j) of ε_xx^i ε_θθ^j in Q, in the order of the coefficient vector."""
DIRECTIONS = ("x", "theta")
TABLE_6_1 = {"C": 0.1641e6, "c": {"0,2": 630.0, "1,1": -45.0, "3,0": 15.0}}
"""Hyperelastic law from the low-rate extension tests (physics.md §11.6, Table 6.1; C in Pa)."""
TABLE_6_2 = {"C": 0.1641e6, "c": {"0,2": 799.2, "1,1": -54.15, "3,0": 25.21}}
"""Instantaneous response from the relaxation tests (docs/physics.md §11.6, Table 6.2; C in Pa)."""


def monomial_key(ij) -> str:
    """"i,j" key of a monomial (the case-file spelling, e.g. "0,2")."""
    return f"{ij[0]},{ij[1]}"


def parse_monomial(key) -> tuple[int, int]:
    """The exponents (i, j) of the monomial key ``"i,j"`` of the law's ``c`` table; ValueError
    naming ``c`` for a malformed key or one not among the seven monomials."""
    valid = [monomial_key(m) for m in MONOMIALS]
    try:
        i, j = (int(s) for s in str(key).split(","))
    except ValueError:
        raise ValueError(f"c: monomial key must be 'i,j', one of {valid}, got {key!r}") from None
    if (i, j) not in MONOMIALS:
        raise ValueError(f"c: monomial {key!r} is not one of the seven of the law, {valid}")
    return i, j


@dataclass(frozen=True)
class ExponentialLaw:
    """W = C [exp(Σ c_ij ε_xx^i ε_θθ^j) − 1] (docs/physics.md §11.2).

    C : Pa (> 0); c : {"i,j": value} for any of the seven :data:`MONOMIALS` (missing → 0).
    """

    C: float
    c: dict = field(default_factory=dict, hash=False)

    def __post_init__(self):
        if not (isinstance(self.C, (int, float)) and math.isfinite(self.C) and self.C > 0):
            raise ValueError(f"C: must be a number > 0 (Pa), got {self.C!r}")
        clean = {}
        for k, v in dict(self.c).items():
            ij = parse_monomial(k)
            if not (isinstance(v, (int, float, np.floating)) and math.isfinite(v)):
                raise ValueError(f"c.{k}: must be a finite number, got {v!r}")
            clean[monomial_key(ij)] = float(v)
        object.__setattr__(self, "c", clean)
        object.__setattr__(self, "_coef", np.array([clean.get(monomial_key(m), 0.0)
                                                    for m in MONOMIALS]))

    @classmethod
    def from_mapping(cls, m) -> "ExponentialLaw":
        return cls(C=float(m["C"]), c=dict(m.get("c", {})))

    @property
    def coefficients(self) -> np.ndarray:
        """The seven c_ij in the order of :data:`MONOMIALS`."""
        return self._coef.copy()

    def scaled(self, k: float) -> "ExponentialLaw":
        """The law with every c_ij multiplied by k (C fixed; the fit's step 2, physics.md §11.5)."""
        return ExponentialLaw(self.C, {key: k * v for key, v in self.c.items()})

    # ------------------------------------------------------------------ evaluation
    def energy(self, e_xx, e_tt):
        """W(ε_xx, ε_θθ), Pa (arrays broadcast)."""
        return self._eval(e_xx, e_tt)[0]

    def stresses(self, e_xx, e_tt):
        """(σ̃_xx, σ̃_θθ), Pa: the gradient of W."""
        out = self._eval(e_xx, e_tt)
        return out[1], out[2]

    def tangent(self, e_xx, e_tt):
        """Hessian of W, (∂σ̃_xx/∂ε_xx, ∂σ̃_xx/∂ε_θθ, ∂σ̃_θθ/∂ε_θθ), Pa."""
        out = self._eval(e_xx, e_tt)
        return out[3], out[4], out[5]

    def _eval(self, e_xx, e_tt):
        ex, et = np.broadcast_arrays(np.asarray(e_xx, float), np.asarray(e_tt, float))
        shape = ex.shape
        F = _law_function().map(max(ex.size, 1))
        res = F(ex.reshape(1, -1), et.reshape(1, -1), self.C, self._coef)
        return [np.asarray(r.full()).reshape(shape) for r in res]

    # ------------------------------------------------------------------ uniaxial tests
    def uniaxial(self, direction: str, strain):
        """Uniaxial test in ``direction`` ("x" or "theta"), free stress zero (physics.md §11.5).

        strain : the loaded Green strain(s) ε_dir ≥ 0 (any order).
        Returns dict of arrays: ``free`` (the free-direction strain), ``stress`` σ̃_dir (Pa),
        ``tangent`` dσ̃_dir/dε_dir along the path (Pa; total derivative; NaN where the free
        direction is singular, ∂σ̃_free/∂ε_free = 0, e.g. at 0 in the circumferential test of
        the reference law, where the tangent is infinite), ``free_stress``
        (the residual σ̃_free, ≈ 0).
        """
        s = np.atleast_1d(np.asarray(strain, float))
        if direction not in DIRECTIONS:
            raise ValueError(f"direction: must be 'x' or 'theta', got {direction!r}")
        if np.any(~np.isfinite(s)) or np.any(s < 0):
            raise ValueError(f"strain: must be finite and >= 0, got {s[(s < 0) | ~np.isfinite(s)][:3]}")
        free = self.free_strain(direction, s)
        ex, et = (s, free) if direction == "x" else (free, s)
        S = self.stresses(ex, et)
        Kxx, Kxt, Ktt = self.tangent(ex, et)
        if direction == "x":
            load, fr, k_ll, k_lf, k_ff = S[0], S[1], Kxx, Kxt, Ktt
        else:
            load, fr, k_ll, k_lf, k_ff = S[1], S[0], Ktt, Kxt, Kxx
        with np.errstate(divide="ignore", invalid="ignore"):
            tan = np.where(k_ff > 0.0, k_ll - k_lf ** 2 / np.where(k_ff > 0.0, k_ff, 1.0),
                           np.nan)
        return {"free": free, "stress": load, "tangent": tan, "free_stress": fr}

    def free_strain(self, direction: str, strain, tol: float = 1e-13, max_iter: int = 50):
        """Free-direction strain of the uniaxial test: σ̃_free = 0, stable root continuous from 0.

        Newton along a coarse path 0 → max(strain) (≤ 1e-2 in strain, ≥ 40 steps), each solve
        started from the extrapolation of the previous two roots; at a singular start (a double
        root at 0, as in the circumferential test of the reference law) also from ±(step), and
        the stable root (∂σ̃_free/∂ε_free > 0) nearest the extrapolation is kept. The requested
        strains are then solved together by Newton from the coarse path's interpolation (any
        that fail, or leave the coarse branch, sequentially). Raises ValueError when no stable
        root is found (the law has no uniaxial state there).
        """
        s = np.atleast_1d(np.asarray(strain, float))
        smax = float(np.max(s)) if s.size else 0.0
        if smax == 0.0:
            return np.zeros(s.shape)
        n = max(int(math.ceil(smax / 1e-2)), 40)
        path = np.linspace(0.0, smax, n + 1)
        roots = np.empty(path.size)
        prev2 = prev = 0.0
        for k, load in enumerate(path):
            guess = 2.0 * prev - prev2 if k >= 2 else prev
            step = path[k] - path[k - 1] if k else path[1]
            roots[k] = self._free_root(direction, load, guess, step, tol, max_iter)
            prev2, prev = prev, roots[k]
        out = self._newton_free_vector(direction, s, np.interp(s, path, roots), tol, max_iter)
        spread = np.max(np.abs(np.diff(roots))) if roots.size > 1 else 0.0
        for i in np.nonzero(~np.isfinite(out) | (np.abs(out - np.interp(s, path, roots))
                                                  > 2.0 * spread + 1e-12))[0]:
            k = int(np.searchsorted(path, s[i]))
            out[i] = self._free_root(direction, s[i], roots[max(k - 1, 0)],
                                     max(abs(s[i] - path[max(k - 1, 0)]), 1e-6), tol, max_iter)
        return out

    def _newton_free_vector(self, direction, loads, x, tol, max_iter):
        """Newton for all loads at once from guesses x; NaN where it fails or is unstable."""
        f = _free_function().map(loads.size)
        which = 0 if direction == "x" else 1
        x = x.copy()
        done = loads == 0.0
        x[done] = 0.0
        cc = self._coef
        for _ in range(max_iter):
            r, d = (np.asarray(v.full()).ravel() for v in f(loads[None, :], x[None, :], self.C,
                                                              cc, which))
            step = np.where(d > 0.0, -r / np.where(d > 0.0, d, 1.0), np.nan)
            step[done] = 0.0
            x = x + step
            if np.all(np.abs(step[np.isfinite(step)]) <= tol * np.maximum(1.0, np.abs(x[np.isfinite(step)]))):
                break
        r, d = (np.asarray(v.full()).ravel() for v in f(loads[None, :], x[None, :], self.C, cc,
                                                          which))
        bad = ~done & ((d <= 0.0) | (np.abs(r) > 1e-8 * self.C * (1 + np.abs(loads))))
        x[bad] = np.nan
        return x

    def _free_root(self, direction, load, guess, step, tol, max_iter):
        starts = [guess, guess + step, guess - step]
        found = []
        for x0 in starts:
            r = self._newton_free(direction, load, x0, tol, max_iter)
            if r is not None:
                found.append(r)
                if r == guess or abs(r - guess) <= 10 * step:
                    break
        if not found:
            raise ValueError(f"uniaxial {direction}: no stable free-direction strain at "
                             f"strain {load:g} (σ̃_free = 0 has no root with positive "
                             f"stiffness near {guess:g})")
        return min(found, key=lambda r: abs(r - guess))

    def _newton_free(self, direction, load, x, tol, max_iter):
        f = _free_function()
        for _ in range(max_iter):
            r, d = (float(v) for v in f(load, x, self.C, self._coef,
                                         0 if direction == "x" else 1))
            if d <= 0.0 or not math.isfinite(d):
                return None
            dx = -r / d
            x += dx
            if abs(dx) <= tol * max(1.0, abs(x)) or r == 0.0:
                r, d = (float(v) for v in f(load, x, self.C, self._coef,
                                             0 if direction == "x" else 1))
                return x if d > 0.0 and abs(r) <= 1e-8 * self.C * (1 + abs(load)) else None
        return None

    # ------------------------------------------------------------------ convexity
    def convexity(self, e_xx, e_tt) -> dict:
        """Convexity checks of W (docs/physics.md §11.2; Holzapfel-type conditions).

        ``quadratic_part``: the necessary conditions for W convex at ε = 0, c20 ≥ 0, c02 ≥ 0,
        4 c20 c02 − c11² ≥ 0 (each True/False); ``sign_conditions``: the published
        admissibility c1 = c02 > 0, c4 = c30 > 0, c12 = c11 < 0; ``min_eigenvalue`` (Pa) of the
        Hessian of W over the given strain points and ``convex_fraction`` of points where it
        is ≥ 0.
        """
        c = dict(zip(MONOMIALS, self.coefficients))
        Kxx, Kxt, Ktt = self.tangent(e_xx, e_tt)
        tr, det = Kxx + Ktt, Kxx * Ktt - Kxt ** 2
        lam_min = 0.5 * (tr - np.sqrt(np.maximum(tr ** 2 - 4 * det, 0.0)))
        return {
            "quadratic_part": {"c20 >= 0": bool(c[(2, 0)] >= 0), "c02 >= 0": bool(c[(0, 2)] >= 0),
                               "4 c20 c02 - c11^2 >= 0":
                                   bool(4 * c[(2, 0)] * c[(0, 2)] - c[(1, 1)] ** 2 >= 0)},
            "sign_conditions": {"c1 > 0": bool(c[(0, 2)] > 0), "c4 > 0": bool(c[(3, 0)] > 0),
                                "c12 < 0": bool(c[(1, 1)] < 0)},
            "min_eigenvalue": float(np.min(lam_min)),
            "convex_fraction": float(np.mean(lam_min >= 0.0)),
        }


@functools.lru_cache(maxsize=None)
def _law_function() -> ca.Function:
    """CasADi Function (e_xx, e_tt, C, c[7]) -> (W, σ̃_xx, σ̃_θθ, K_xx, K_xθ, K_θθ)."""
    ex, et, C = ca.SX.sym("e_xx"), ca.SX.sym("e_tt"), ca.SX.sym("C")
    c = ca.SX.sym("c", len(MONOMIALS))
    Q = sum(c[k] * ex ** i * et ** j for k, (i, j) in enumerate(MONOMIALS))
    W = C * (ca.exp(Q) - 1.0)
    e = ca.vertcat(ex, et)
    S = ca.gradient(W, e)
    K = ca.jacobian(S, e)
    return ca.Function("dacron_law", [ex, et, C, c], [W, S[0], S[1], K[0, 0], K[0, 1], K[1, 1]],
                       ["e_xx", "e_tt", "C", "c"], ["W", "S_xx", "S_tt", "K_xx", "K_xt", "K_tt"])


@functools.lru_cache(maxsize=None)
def _free_function() -> ca.Function:
    """(load, free, C, c, which) -> (σ̃_free, ∂σ̃_free/∂ε_free); which 0: axial test, 1: circ."""
    load, free, C, which = ca.SX.sym("load"), ca.SX.sym("free"), ca.SX.sym("C"), ca.SX.sym("w")
    c = ca.SX.sym("c", len(MONOMIALS))
    F = _law_function()
    ax = F(load, free, C, c)      # axial test: ε_xx = load, free = ε_θθ -> σ̃_θθ, K_θθ
    ci = F(free, load, C, c)      # circumferential: ε_θθ = load, free = ε_xx -> σ̃_xx, K_xx
    r = ca.if_else(which == 0, ax[2], ci[1])
    d = ca.if_else(which == 0, ax[5], ci[3])
    return ca.Function("free_residual", [load, free, C, c, which], [r, d])
