"""Small reference systems for the dynamics toolkit, benchmarks and tests.

Each factory is a plain module-level function returning a :class:`casfsi.System`, so that a
:class:`SystemSpec` naming it can be pickled and rebuilt in another process (from the compile
cache). Time in s, circular frequencies in rad/s; all models are nondimensional.
"""
from __future__ import annotations

import importlib
from dataclasses import dataclass, field
from functools import lru_cache

import casadi as ca

from ..system import System


def lorenz(compile: bool = True) -> System:
    """Lorenz system x' = σ(y − x), y' = x(ρ − z) − y, z' = xy − βz (autonomous).

    Defaults σ = 10, ρ = 28, β = 8/3 (the classical chaotic attractor).

    >>> lorenz().f(0.0, [1.0, 1.0, 1.0]).tolist()
    [0.0, 26.0, -1.6666666666666665]
    """
    x = ca.SX.sym("x", 3)
    p = ca.SX.sym("p", 3)
    sigma, rho, beta = p[0], p[1], p[2]
    f = ca.vertcat(sigma * (x[1] - x[0]), x[0] * (rho - x[2]) - x[1], x[0] * x[1] - beta * x[2])
    return System.from_expr(f, x, p, param_names=["sigma", "rho", "beta"],
                            defaults=[10.0, 28.0, 8.0 / 3.0], labels=["x", "y", "z"],
                            name="lorenz", compile=compile)


def duffing(compile: bool = True, *, zeta: float = 0.05, alpha: float = 1.0, beta: float = 1.0,
            F: float = 0.1, Omega: float = 1.2) -> System:
    """Forced Duffing oscillator x'' + 2ζx' + αx + βx³ = F cos(Ωt).

    Parameters ``zeta, alpha, beta, F, Omega`` (Ω in rad/s). The twin-well oscillator is
    α = −1, β = 1; the Ueda oscillator is α = 0, β = 1, 2ζ = k, Ω = 1.

    >>> duffing().period() == 2 * 3.141592653589793 / 1.2
    True
    """
    x = ca.SX.sym("x", 2)
    p = ca.SX.sym("p", 5)
    t = ca.SX.sym("t")
    z, a, b, F_, Om = (p[i] for i in range(5))
    f = ca.vertcat(x[1], -2 * z * x[1] - a * x[0] - b * x[0] ** 3 + F_ * ca.cos(Om * t))
    energy = 0.5 * x[1] ** 2 + 0.5 * a * x[0] ** 2 + 0.25 * b * x[0] ** 4
    return System.from_expr(f, x, p, t, param_names=["zeta", "alpha", "beta", "F", "Omega"],
                            defaults=[zeta, alpha, beta, F, Omega], labels=["x", "xd"],
                            forcing_parameter="Omega", name="duffing",
                            observables={"energy": energy}, compile=compile)


def ueda(compile: bool = True, *, k: float = 0.05, B: float = 7.5) -> System:
    """Ueda oscillator x'' + k x' + x³ = B cos t (Ω = 1 rad/s), parameters ``k, B, Omega``.

    Chaotic at k = 0.05, B = 7.5 (Ueda's "Japanese attractor").
    """
    x = ca.SX.sym("x", 2)
    p = ca.SX.sym("p", 3)
    t = ca.SX.sym("t")
    f = ca.vertcat(x[1], -p[0] * x[1] - x[0] ** 3 + p[1] * ca.cos(p[2] * t))
    return System.from_expr(f, x, p, t, param_names=["k", "B", "Omega"], defaults=[k, B, 1.0],
                            labels=["x", "xd"], forcing_parameter="Omega", name="ueda",
                            compile=compile)


def linear_oscillator(compile: bool = True, *, zeta: float = 0.1, omega0: float = 2.0,
                      F: float = 0.5, Omega: float = 1.3) -> System:
    """Damped linear oscillator x'' + 2ζω₀x' + ω₀²x = F cos(Ωt) (closed-form solution)."""
    x = ca.SX.sym("x", 2)
    p = ca.SX.sym("p", 4)
    t = ca.SX.sym("t")
    z, w0, F_, Om = (p[i] for i in range(4))
    f = ca.vertcat(x[1], -2 * z * w0 * x[1] - w0 ** 2 * x[0] + F_ * ca.cos(Om * t))
    return System.from_expr(f, x, p, t, param_names=["zeta", "omega0", "F", "Omega"],
                            defaults=[zeta, omega0, F, Omega],
                            labels=["x", "xd"], forcing_parameter="Omega", name="linear_osc",
                            compile=compile)


def chain(n_masses: int = 50, compile: bool = True, *, zeta: float = 0.05, F: float = 0.1,
          k: float = 0.5, Omega: float = 1.0) -> System:
    """Chain of Duffing masses, forced at the first one.

    x_i'' + 2ζx_i' + x_i + x_i³ + k Σ_{j=i±1} (x_i − x_j) = F cos(Ωt) δ_{i1}, free ends.
    States ``q1..qN`` then ``qd1..qdN``; parameters ``zeta, F, k, Omega``.
    """
    if n_masses < 1:
        raise ValueError(f"n_masses must be >= 1, got {n_masses}")
    n = int(n_masses)
    q = ca.SX.sym("q", n)
    qd = ca.SX.sym("qd", n)
    p = ca.SX.sym("p", 4)
    t = ca.SX.sym("t")
    z, F_, kc, Om = (p[i] for i in range(4))
    acc = []
    for i in range(n):
        coupling = 0
        for j in (i - 1, i + 1):
            if 0 <= j < n:
                coupling += q[i] - q[j]
        force = F_ * ca.cos(Om * t) if i == 0 else 0
        acc.append(-2 * z * qd[i] - q[i] - q[i] ** 3 - kc * coupling + force)
    f = ca.vertcat(qd, *acc)
    labels = [f"q{i + 1}" for i in range(n)] + [f"qd{i + 1}" for i in range(n)]
    return System.from_expr(f, ca.vertcat(q, qd), p, t, param_names=["zeta", "F", "k", "Omega"],
                            defaults=[zeta, F, k, Omega], labels=labels,
                            forcing_parameter="Omega", name=f"chain{n}", compile=compile)


@dataclass(frozen=True)
class SystemSpec:
    """A picklable description of a System: ``"module:function"`` plus keyword arguments.

    Workers of a sweep rebuild the System from it (cheap: the C library is cached by content
    hash), instead of receiving the compiled object.

    >>> SystemSpec("casfsi.dynamics.examples:lorenz").build().n_states
    3
    """
    factory: str
    kwargs: tuple = field(default_factory=tuple)

    def __post_init__(self):
        if ":" not in self.factory:
            raise ValueError(f"factory must be 'module:function', got {self.factory!r}")
        kw = self.kwargs.items() if isinstance(self.kwargs, dict) else self.kwargs
        object.__setattr__(self, "kwargs", tuple(sorted((str(k), v) for k, v in kw)))

    def build(self) -> System:
        """The System (cached per process)."""
        return _build_spec(self)


@lru_cache(maxsize=16)
def _build_spec(spec: SystemSpec) -> System:
    module, func = spec.factory.split(":")
    fn = getattr(importlib.import_module(module), func)
    return fn(**dict(spec.kwargs))


def van_der_pol(compile: bool = True, *, mu: float = 0.2, F: float = 0.1,
                Omega: float = 1.6180339887498949) -> System:
    """Forced van der Pol oscillator x'' − μ(1 − x²)x' + x = F cos(Ωt).

    Weakly forced far from resonance (default Ω = golden ratio) the limit cycle and the
    forcing do not lock: the response is quasi-periodic (a 2-torus, a closed invariant curve
    on the stroboscopic section, largest Lyapunov exponent 0).
    """
    x = ca.SX.sym("x", 2)
    p = ca.SX.sym("p", 3)
    t = ca.SX.sym("t")
    f = ca.vertcat(x[1], p[0] * (1 - x[0] ** 2) * x[1] - x[0] + p[1] * ca.cos(p[2] * t))
    return System.from_expr(f, x, p, t, param_names=["mu", "F", "Omega"],
                            defaults=[mu, F, Omega], labels=["x", "xd"],
                            forcing_parameter="Omega", name="van_der_pol", compile=compile)


def z2_parametric(compile: bool = True, *, zeta1: float = 0.05, gamma: float = 1.0,
                  zeta: float = 0.02, kappa: float = 0.5, F: float = 2.0,
                  Omega: float = 0.85) -> System:
    """A forced Duffing oscillator pumping a second one: Z2-symmetric parametric resonance.

    x'' + 2ζ₁x' + 4x + κx³ = F cos(Ωt),  y'' + 2ζy' + (1 + γx)y + y³ = 0,

    states ``x, v, y, w`` (w = y'), parameters ``zeta1, gamma, zeta, kappa, F, Omega``
    (Ω in rad/s). The equations are equivariant under (y, w) ↦ (−y, −w) (declare
    ``symmetry=["y", "w"]``): on the fixed subspace y ≡ 0 the y equation linearizes to a damped
    Mathieu equation pumped by the Duffing response x(t), whose +1 instability tongue near
    Ω = 1 rad/s is bounded by symmetry-breaking pitchforks (BP) of the symmetric orbit
    (at F = 2 two BPs in Ω ∈ (0.85, 1.1)).
    """
    s = ca.SX.sym("s", 4)
    p = ca.SX.sym("p", 6)
    t = ca.SX.sym("t")
    x, v, y, w = (s[i] for i in range(4))
    z1, g, z, k, F_, Om = (p[i] for i in range(6))
    f = ca.vertcat(v, -2 * z1 * v - 4 * x - k * x ** 3 + F_ * ca.cos(Om * t),
                   w, -2 * z * w - (1 + g * x) * y - y ** 3)
    return System.from_expr(f, s, p, t,
                            param_names=["zeta1", "gamma", "zeta", "kappa", "F", "Omega"],
                            defaults=[zeta1, gamma, zeta, kappa, F, Omega],
                            labels=["x", "v", "y", "w"], forcing_parameter="Omega",
                            name="z2_parametric", compile=compile)
