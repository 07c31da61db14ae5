"""Exact integrals of products of modal functions on one axis (docs/physics.md §1.3, §3, §4).

A one-dimensional modal function is a :class:`Profile`: a finite sum of terms
``coef * s**power * trig(J * pi * s / length)`` with ``trig`` = cos or sin and ``J`` an integer
(plates: ``sin(m pi x / a)`` is J = m on [0, a]; shells: ``cos(n theta)`` is J = 2n on
[0, 2 pi]). Polynomial factors ``s**power`` cover the axial correction û of docs/physics.md §1.7
(g0(x) = x - x²/(2L) - L/3, gL(x) = x²/(2L) - L/6) and the explicit coordinate ``x`` of the
pressure-gradient load (docs/physics.md §5.1).

Products are expanded by the product-to-sum rules (``sin a sin b = ½[cos(a-b) - cos(a+b)]`` ...)
and each ``s**p cos/sin(kappa s)`` is integrated over [0, length] in closed form by the
recursion ``C_p = -(p/kappa) S_{p-1}``, ``S_p = -length**p (-1)**J / kappa + (p/kappa) C_{p-1}``
(``S_0 = (1 - (-1)**J)/kappa``, ``C_0 = 0`` for J != 0), exact for any wave number (m = 124,
372 included). No numerical rule is involved, so there is nothing to refine.

>>> import numpy as np
>>> s1 = Profile.trig("s", 1)
>>> round(integrate_product((s1, s1), 2.0), 15)   # ∫_0^2 sin²(pi x/2) dx
1.0
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
import itertools
import math
from math import pi

#: one term of a profile: (coefficient, power of s, kind "c" or "s", J)
Term = tuple


def _normal(coef, power, kind, j):
    """Canonical form of one term: J >= 0, sin(0) dropped. Returns None for a zero term."""
    if j < 0:
        j = -j
        if kind == "s":
            coef = -coef
    if kind == "s" and j == 0:
        return None
    if coef == 0.0:
        return None
    return (power, kind, j), float(coef)


@dataclass(frozen=True)
class Profile:
    """A function of one coordinate s in [0, length]: Σ coef s^power trig(J π s / length).

    Attributes
    ----------
    terms : tuple of (coef, power, kind, J), kind "c" (cos) or "s" (sin), J integer >= 0,
        merged and sorted (the canonical form, so equal profiles compare and hash equal)
    """
    terms: tuple

    @staticmethod
    def from_terms(terms) -> "Profile":
        """Canonical profile from an iterable of (coef, power, kind, J)."""
        acc: dict = {}
        for coef, power, kind, j in terms:
            if kind not in ("c", "s"):
                raise ValueError(f"Profile: kind must be 'c' or 's', got {kind!r}")
            if int(j) != j or int(power) != power or power < 0:
                raise ValueError(f"Profile: J and power must be integers (power >= 0), "
                                 f"got J={j}, power={power}")
            norm = _normal(coef, int(power), kind, int(j))
            if norm is not None:
                acc[norm[0]] = acc.get(norm[0], 0.0) + norm[1]
        return Profile(tuple(sorted((c, p, k, j) for (p, k, j), c in acc.items() if c != 0.0)))

    @staticmethod
    def trig(kind: str, j: int, coef: float = 1.0) -> "Profile":
        """``coef * cos(J π s/length)`` (kind "c") or ``coef * sin(...)`` (kind "s")."""
        return Profile.from_terms([(coef, 0, kind, j)])

    @staticmethod
    def polynomial(coefs) -> "Profile":
        """Σ_p coefs[p] s^p (a profile without oscillation)."""
        return Profile.from_terms([(c, p, "c", 0) for p, c in enumerate(coefs)])

    @property
    def is_zero(self) -> bool:
        return not self.terms

    def scale(self, factor: float) -> "Profile":
        return Profile.from_terms([(c * factor, p, k, j) for c, p, k, j in self.terms])

    def __add__(self, other: "Profile") -> "Profile":
        return Profile.from_terms(self.terms + other.terms)

    def __mul__(self, other: "Profile") -> "Profile":
        return Profile.from_terms(t for a in self.terms for b in other.terms
                                  for t in _multiply_terms(a, b))

    def derivative(self, length: float, order: int = 1) -> "Profile":
        """d^order/ds^order on [0, length] (wave number kappa = J π / length)."""
        prof = self
        for _ in range(order):
            out = []
            for c, p, k, j in prof.terms:
                kap = j * pi / length
                if p > 0:
                    out.append((c * p, p - 1, k, j))
                if j > 0:
                    out.append((c * kap, p, "c", j) if k == "s" else (-c * kap, p, "s", j))
            prof = Profile.from_terms(out)
        return prof

    def __call__(self, s, length: float):
        """Value at s (float or numpy array) on [0, length]."""
        import numpy as np
        s = np.asarray(s, dtype=float)
        val = np.zeros_like(s)
        for c, p, k, j in self.terms:
            arg = j * pi * s / length
            val = val + c * s ** p * (np.cos(arg) if k == "c" else np.sin(arg))
        return val


def _multiply_terms(a, b):
    """Product-to-sum of two terms (coef, power, kind, J)."""
    ca_, pa, ka, ja = a
    cb, pb, kb, jb = b
    c, p = 0.5 * ca_ * cb, pa + pb
    if ka == "c" and kb == "c":   # cos a cos b = ½[cos(a-b) + cos(a+b)]
        return [(c, p, "c", ja - jb), (c, p, "c", ja + jb)]
    if ka == "s" and kb == "s":   # sin a sin b = ½[cos(a-b) - cos(a+b)]
        return [(c, p, "c", ja - jb), (-c, p, "c", ja + jb)]
    if ka == "s":                 # sin a cos b = ½[sin(a+b) + sin(a-b)]
        return [(c, p, "s", ja + jb), (c, p, "s", ja - jb)]
    return [(c, p, "s", ja + jb), (c, p, "s", jb - ja)]   # cos a sin b


@lru_cache(maxsize=None)
def monomial_integral(power: int, kind: str, j: int, length: float) -> float:
    """∫_0^length s^power trig(J π s/length) ds, exact (J integer >= 0).

    >>> round(monomial_integral(0, "s", 1, 3.0), 14) == round(6 / 3.141592653589793, 14)
    True
    """
    if j == 0:
        return 0.0 if kind == "s" else length ** (power + 1) / (power + 1)
    kap = j * pi / length
    sign = -1.0 if j % 2 else 1.0          # cos(J π) = (-1)^J, sin(J π) = 0
    cval, sval = 0.0, (1.0 - sign) / kap   # C_0, S_0
    for q in range(1, power + 1):
        cval, sval = -(q / kap) * sval, -length ** q * sign / kap + (q / kap) * cval
    return cval if kind == "c" else sval


def integrate_profile(prof: Profile, length: float) -> float:
    """∫_0^length prof(s) ds, exact; results below 1e-13 of the sum of the absolute
    contributions are rounding residues of cancelling terms and are returned as 0."""
    parts = [c * monomial_integral(p, k, j, length) for c, p, k, j in prof.terms]
    total = math.fsum(parts)
    if abs(total) <= 1e-13 * sum(abs(v) for v in parts):
        return 0.0
    return total


@lru_cache(maxsize=1 << 20)
def integrate_product(profiles: tuple, length: float) -> float:
    """∫_0^length Π_i profiles[i](s) ds, exact (cached on the tuple of profiles).

    Each product of single terms is integrated through complex exponentials,
    cos a = (e^{ia} + e^{-ia})/2, sin a = (e^{ia} - e^{-ia})/(2i): a sum over the 2^d sign
    patterns of ∫ s^P e^{iKπs/L} ds (K = Σ ±J_k), each from :func:`monomial_integral`.
    Results below 1e-13 of the sum of the absolute contributions are cancellation residues
    and are returned as 0 (exact zeros of the selection rules).
    """
    if not profiles:
        return float(length)
    parts = []
    for combo in itertools.product(*(p.terms for p in profiles)):
        parts.extend(_single_terms_integral(combo, length))
    total = math.fsum(parts)
    if abs(total) <= 1e-13 * sum(abs(v) for v in parts):
        return 0.0
    return total


def _single_terms_integral(terms, length):
    """Contributions (real) of ∫ Π (c s^p trig(J π s/L)) over the sign patterns."""
    coef, power = 1.0, 0
    js, nsin = [], 0
    for c, p, k, j in terms:
        coef *= c
        power += p
        js.append((j, k))
        nsin += k == "s"
    # Π over factors of (e^{iJ} ± e^{-iJ}) / 2 (cos: +, sin: -, with 1/i per sine)
    # patterns s and -s give complex-conjugate terms: enumerate s_1 = +1 and double
    out = []
    for rest in itertools.product((1, -1), repeat=len(js) - 1):
        signs = (1,) + rest
        kk, sgn = 0, 2.0
        for (j, kind), sg in zip(js, signs):
            kk += sg * j
            if kind == "s" and sg < 0:
                sgn = -sgn
        # ∫ s^P e^{i K π s / L} = C_P(|K|) + i sign(K) S_P(|K|)
        c_int = monomial_integral(power, "c", abs(kk), length)
        s_int = monomial_integral(power, "s", abs(kk), length) * (1 if kk >= 0 else -1)
        # multiply by (1/i)^nsin = (-i)^nsin and keep the real part
        r = nsin % 4
        real = (c_int, s_int, -c_int, -s_int)[r]
        out.append(coef * sgn * real / 2 ** len(js))
    return out
