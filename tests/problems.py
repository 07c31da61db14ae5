"""Small shared factory systems with known bifurcations (closed forms in each docstring).

Built in memory (``compile=False``) by default: tiny systems gain nothing from C, and the
tests then need no compiler. Other test modules may import these.
"""
import casadi as ca

from casfsi import System


def _scalar(expr_fn, name, lam0=0.0, extra=(), compile=False):
    x = ca.SX.sym("x")
    names = ["lam", *[e[0] for e in extra]]
    p = ca.SX.sym("p", len(names))
    f = expr_fn(x, p)
    return System.from_expr(f, x, p, param_names=names,
                            defaults=[lam0, *[e[1] for e in extra]], labels=["x"], name=name,
                            compile=compile)


def pitchfork(compile=False):
    """x' = λx − x³: trivial branch x = 0 (stable for λ < 0), BP at λ = 0, x = ±√λ for λ > 0."""
    return _scalar(lambda x, p: p[0] * x - x ** 3, "pitchfork", compile=compile)


def fold(compile=False):
    """x' = λ + x²: equilibria x = ±√(−λ) for λ ≤ 0, LP at (x, λ) = (0, 0)."""
    return _scalar(lambda x, p: p[0] + x ** 2, "fold", compile=compile)


def transcritical(compile=False):
    """x' = λx − x²: branches x = 0 and x = λ crossing at the BP λ = 0 (exchange of stability)."""
    return _scalar(lambda x, p: p[0] * x - x ** 2, "transcritical", compile=compile)


def cubic_fold(compile=False):
    """x' = λ − x + x³/3: λ = x − x³/3, LPs at x = ±1, λ = ±2/3; stable iff |x| < 1."""
    return _scalar(lambda x, p: p[0] - x + x ** 3 / 3, "cubic_fold", compile=compile)


def hopf_normal_form(omega=1.0, compile=False):
    """x' = μx − ωy − x(x²+y²), y' = ωx + μy − y(x²+y²): equilibrium 0, eigenvalues μ ± iω,
    supercritical HB at μ = 0 with angular frequency ω; orbit radius √μ for μ > 0."""
    z = ca.SX.sym("z", 2)
    p = ca.SX.sym("p", 2)
    x, y = z[0], z[1]
    mu, om = p[0], p[1]
    r2 = x ** 2 + y ** 2
    f = ca.vertcat(mu * x - om * y - x * r2, om * x + mu * y - y * r2)
    return System.from_expr(f, z, p, param_names=["mu", "omega"], defaults=[-0.5, omega],
                            labels=["x", "y"], name="hopf_nf", compile=compile)


def brusselator(compile=False):
    """Brusselator x' = a − (b+1)x + x²y, y' = bx − x²y: equilibrium (a, b/a), Hopf at
    b = 1 + a² with ω = a (the trace b − 1 − a² vanishes, det a² > 0)."""
    z = ca.SX.sym("z", 2)
    p = ca.SX.sym("p", 2)
    x, y = z[0], z[1]
    a, b = p[0], p[1]
    f = ca.vertcat(a - (b + 1) * x + x ** 2 * y, b * x - x ** 2 * y)
    return System.from_expr(f, z, p, param_names=["a", "b"], defaults=[1.5, 1.0],
                            labels=["x", "y"], name="brusselator", compile=compile)


# ---------------------------------------------------------------------------------- core tests
# A minimal ContinuationProblem written here (not casfsi.continuation.equilibria), so that the
# core is tested against code it shares nothing with: F(u, λ) from a CasADi expression,
# Jacobians by CasADi AD, eigenvalues of F_u by numpy.
import numpy as np  # noqa: E402
import scipy.sparse as sp  # noqa: E402

from casfsi.continuation.branch import PointKind, Stability  # noqa: E402
from casfsi.continuation.core import ContinuationProblem  # noqa: E402


class AlgebraicProblem(ContinuationProblem):
    """F(u, λ) = 0 with F given by ``expr(u, lam) -> ca.SX`` (n entries).

    Parameters
    ----------
    expr : callable (u: SX (n,), lam: SX) -> SX (n,)
    n : number of unknowns
    hopf : add an HB test function: Re of the complex eigenvalue of F_u closest to the
        imaginary axis, times (-1)^(number of complex pairs with Re > 0)
    weights : arclength weights (n + 1,) or None
    adapt : callable (u, lam) -> new u or None, the adapt hook
    reject : kinds for which special_data returns None (a rejected event)
    """

    def __init__(self, expr, n, name="algebraic", hopf=False, weights=None, adapt=None,
                 reject=()):
        u = ca.SX.sym("u", n)
        lam = ca.SX.sym("lam")
        F = expr(u, lam)
        self._F = ca.Function("F", [u, lam], [F])
        self._Fu = ca.Function("F_u", [u, lam], [ca.jacobian(F, u)])
        self._Fl = ca.Function("F_l", [u, lam], [ca.jacobian(F, lam)])
        self.system = System.from_expr(F, u, lam, param_names=["lam"], defaults=[0.0],
                                       labels=[f"u{i}" for i in range(n)], name=name,
                                       compile=False)
        self.param, self.n = "lam", int(n)
        self._hopf, self._w, self._adapt, self._reject = hopf, weights, adapt, set(reject)

    def residual(self, u, lam):
        return np.asarray(self._F(u, lam)).reshape(-1)

    def jacobian(self, u, lam):
        return (sp.csc_matrix(np.asarray(ca.DM(self._Fu(u, lam)).full())),
                np.asarray(ca.DM(self._Fl(u, lam)).full()).reshape(-1))

    def stability(self, u, lam, F_u):
        vals = np.linalg.eigvals(F_u.toarray())
        k = int(np.sum(vals.real > 1e-9))
        return Stability(vals, "eigenvalues", k, k == 0)

    def test_functions(self, u, lam, F_u, stab):
        if not self._hopf:
            return {}
        up = stab.values[stab.values.imag > 1e-8]
        if up.size == 0:
            return {PointKind.HB: 1.0}
        return {PointKind.HB: float((-1.0) ** int(np.sum(up.real > 0))
                                    * np.min(np.abs(up.real)))}

    def record(self, u, lam):
        labels = self.system.labels
        return {"amplitude": {k: float(abs(v)) for k, v in zip(labels, u)},
                "max": {k: float(v) for k, v in zip(labels, u)},
                "min": {k: float(v) for k, v in zip(labels, u)},
                "norm": float(np.linalg.norm(u))}

    def params(self, lam):
        return np.array([float(lam)])

    def casadi_residual(self):
        return self._F

    def weights(self):
        return self._w

    def adapt(self, u, lam):
        return None if self._adapt is None else self._adapt(u, lam)

    def special_data(self, kind, point, F_u):
        if kind in self._reject:
            return None
        if kind is PointKind.HB:
            vals = np.linalg.eigvals(F_u.toarray())
            return {"omega": float(np.max(vals.imag))}
        return {}


def cubic_fold_2d(**kw):
    """F = (λ − x + x³/3, x − y): branch y = x, λ = x − x³/3; LPs at x = ±1, λ = ±2/3."""
    return AlgebraicProblem(lambda u, lam: ca.vertcat(lam - u[0] + u[0] ** 3 / 3, u[0] - u[1]),
                            2, "cubic_fold_2d", **kw)


def diagonal_pitchfork(c=(0.5, 1.0, 2.0), **kw):
    """F_i = (λ − c_i) u_i − u_i³: trivial branch u = 0 with BPs at λ = c_i (n_unstable =
    #{c_i < λ}); the branch from c_i is u_i = ±√(λ − c_i), other components 0."""
    c = list(c)
    return AlgebraicProblem(lambda u, lam: ca.vertcat(*[(lam - ci) * u[i] - u[i] ** 3
                                                        for i, ci in enumerate(c)]),
                            len(c), "diagonal_pitchfork", **kw)


def transcritical_1d(**kw):
    """F = λx − x²: branches x = 0 and x = λ crossing at the BP λ = 0 (not orthogonally)."""
    return AlgebraicProblem(lambda u, lam: lam * u[0] - u[0] ** 2, 1, "transcritical_1d", **kw)


def circle(**kw):
    """F = x² + λ² − 1: a closed loop with LPs at λ = ±1 (x = 0)."""
    return AlgebraicProblem(lambda u, lam: u[0] ** 2 + lam ** 2 - 1, 1, "circle", **kw)


def hopf_nf_problem(omega=1.0, **kw):
    """Equilibrium 0 of the Hopf normal form: eigenvalues μ ± iω, HB at μ = 0."""
    def expr(u, mu):
        r2 = u[0] ** 2 + u[1] ** 2
        return ca.vertcat(mu * u[0] - omega * u[1] - u[0] * r2,
                          omega * u[0] + mu * u[1] - u[1] * r2)
    return AlgebraicProblem(expr, 2, "hopf_nf_problem", hopf=True, **kw)


def shifted_hopf(**kw):
    """x' = μ(x−1) − (y−μ) − ..., an equilibrium moving with μ: (x, y) = (1, μ), eigenvalues
    μ ± i, HB at μ = 0 (tests the location on a non-trivial branch)."""
    def expr(u, mu):
        X, Y = u[0] - 1, u[1] - mu
        r2 = X ** 2 + Y ** 2
        return ca.vertcat(mu * X - Y - X * r2, X + mu * Y - Y * r2)
    return AlgebraicProblem(expr, 2, "shifted_hopf", hopf=True, **kw)


class LargeDiagonalPitchfork(ContinuationProblem):
    """F_i = (λ − c_i) u_i − u_i³ for n unknowns with sparse diagonal Jacobian, written in
    numpy (n large: exercises the sparse null-vector path of branch switching). Eigenvalues
    are the diagonal of F_u (exact for a diagonal matrix)."""

    def __init__(self, c):
        self.c = np.asarray(c, float)
        self.n = self.c.size
        self.param = "lam"
        x = ca.SX.sym("x", self.n)
        lam = ca.SX.sym("lam")
        self.system = System.from_expr(x, x, lam, param_names=["lam"], defaults=[0.0],
                                       name="large_diagonal", compile=False)

    def residual(self, u, lam):
        return (lam - self.c) * u - u ** 3

    def jacobian(self, u, lam):
        return sp.diags(lam - self.c - 3 * u ** 2, format="csc"), np.asarray(u, float).copy()

    def stability(self, u, lam, F_u):
        vals = F_u.diagonal().astype(complex)
        k = int(np.sum(vals.real > 1e-9))
        return Stability(vals, "eigenvalues", k, k == 0)

    def test_functions(self, u, lam, F_u, stab):
        return {}

    def record(self, u, lam):
        return {"amplitude": {"u0": float(abs(u[0]))}, "max": {"u0": float(u[0])},
                "min": {"u0": float(u[0])}, "norm": float(np.linalg.norm(u))}

    def params(self, lam):
        return np.array([float(lam)])

    def casadi_residual(self):
        u = ca.SX.sym("u", self.n)
        lam = ca.SX.sym("lam")
        return ca.Function("F", [u, lam], [(lam - ca.DM(self.c)) * u - u ** 3])


def symmetric_chain(n=4, k=2.0, **kw):
    """F_i = k (u_{i-1} − 2u_i + u_{i+1}) + λ − u_i + u_i³/3 (u_{-1} = u_n = 0): symmetric
    under i ↔ n−1−i, so besides folds it has symmetry-breaking pitchforks (BPs with an
    antisymmetric null vector). No closed form: tests compare with an independent solve."""
    def expr(u, lam):
        out = []
        for i in range(n):
            left = u[i - 1] if i > 0 else 0
            right = u[i + 1] if i < n - 1 else 0
            out.append(k * (left - 2 * u[i] + right) + lam - u[i] + u[i] ** 3 / 3)
        return ca.vertcat(*out)
    return AlgebraicProblem(expr, n, "symmetric_chain", **kw)


def mesh_system_case(N, n, ne, growth, seed):
    """A random mesh-point system (the condensed collocation system with its border) and its
    dense matrix S: blocks (A, B, C, E, G, H) of :class:`~casfsi.continuation.condensation.
    MeshSystem`, transfer-like A_j scaled by ``growth``, B_j = I; returns (blocks, S, rng), the
    generator advanced past the blocks (for right-hand sides)."""
    rng = np.random.default_rng(seed)
    A = growth * rng.standard_normal((N, n, n))
    B = np.broadcast_to(np.eye(n), (N, n, n))
    C, E = rng.standard_normal((N, n, ne)), rng.standard_normal((n, ne))
    G, H = rng.standard_normal((ne, N + 1, n)), rng.standard_normal((ne, ne))
    S = np.zeros(((N + 1) * n + ne,) * 2)
    S[:n, :n], S[:n, N * n:(N + 1) * n], S[:n, -ne:] = np.eye(n), -np.eye(n), E
    for j in range(N):
        r = slice((j + 1) * n, (j + 2) * n)
        S[r, j * n:(j + 1) * n], S[r, (j + 1) * n:(j + 2) * n], S[r, -ne:] = A[j], B[j], C[j]
    S[-ne:, :-ne], S[-ne:, -ne:] = G.reshape(ne, -1), H
    return (A, B, C, E, G, H), S, rng
