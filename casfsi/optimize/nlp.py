"""Small helpers to assemble and solve IPOPT problems (casfsi.optimize).

:class:`NLPBuilder` collects named blocks of unknowns (MX symbols with bounds and start
values) and constraints with bounds; :meth:`NLPBuilder.solve` calls IPOPT (exact Hessian by
CasADi's AD unless ``hessian="limited-memory"``), prints IPOPT's iteration summary (progress
output) and records the history of selected blocks at every iteration
(:class:`IterationHistory`). The last iterate is returned whatever the exit status, with the
status and a message saying what to change when IPOPT did not converge.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field

import casadi as ca
import numpy as np


@dataclass
class Block:
    """A named slice of the unknowns."""
    name: str
    start: int
    size: int


class IterationHistory(ca.Callback):
    """IPOPT iteration callback recording the unknowns at ``index`` (and the objective)."""

    def __init__(self, nx: int, ng: int, index):
        ca.Callback.__init__(self)
        self.nx, self.ng, self.index = nx, ng, np.asarray(index, dtype=np.int64)
        self.x: list = []
        self.f: list = []
        self.construct("iteration_history", {})

    def get_n_in(self):
        return ca.nlpsol_n_out()

    def get_n_out(self):
        return 1

    def get_name_in(self, i):
        return ca.nlpsol_out(i)

    def get_name_out(self, i):
        return "ret"

    def get_sparsity_in(self, i):
        name = ca.nlpsol_out(i)
        if name == "f":
            return ca.Sparsity.scalar()
        if name in ("x", "lam_x"):
            return ca.Sparsity.dense(self.nx)
        if name in ("g", "lam_g"):
            return ca.Sparsity.dense(self.ng)
        return ca.Sparsity(0, 0)

    def eval(self, arg):
        x = np.asarray(arg[0]).ravel()
        self.x.append(x[self.index].copy())
        self.f.append(float(arg[1]))
        return [0]


@dataclass
class NLPResult:
    """Outcome of :meth:`NLPBuilder.solve`: x (last iterate), f, g, multipliers, IPOPT status,
    success flag, iterations, history of the recorded blocks (array per iteration), wall/CPU
    time (s), and a message (what to change when not converged)."""
    x: np.ndarray
    f: float
    g: np.ndarray
    lam_g: np.ndarray
    lam_x: np.ndarray
    status: str
    success: bool
    iterations: int
    history: np.ndarray
    history_f: np.ndarray
    wall_s: float
    cpu_s: float
    message: str = ""
    g_start: np.ndarray = None


@dataclass
class SolveOutcome:
    """What an IPOPT solve reports, shared by the identification and design results:
    status (IPOPT's return status), success, iterations, history (design-variable values and
    objective per iterate), wall/CPU time (s), message (empty on success)."""
    status: str
    success: bool
    iterations: int
    history: dict
    wall_s: float
    cpu_s: float
    message: str

    @classmethod
    def of(cls, res: NLPResult, names, scales, message=None) -> dict:
        """Keyword arguments of these fields from an :class:`NLPResult` (history unscaled)."""
        hist = {nm: (res.history[:, k] * scales[k]).tolist() if res.history.size else []
                for k, nm in enumerate(names)}
        hist["objective"] = res.history_f.tolist()
        return {"status": res.status, "success": res.success, "iterations": res.iterations,
                "history": hist, "wall_s": res.wall_s, "cpu_s": res.cpu_s,
                "message": res.message if message is None else message}

    def outcome(self) -> dict:
        return {k: getattr(self, k) for k in ("status", "success", "iterations", "history",
                                              "wall_s", "cpu_s", "message")}


@dataclass
class NLPBuilder:
    """Unknowns and constraints of one NLP (MX)."""
    blocks: dict = field(default_factory=dict)
    _x: list = field(default_factory=list)
    _lbx: list = field(default_factory=list)
    _ubx: list = field(default_factory=list)
    _x0: list = field(default_factory=list)
    _g: list = field(default_factory=list)
    _lbg: list = field(default_factory=list)
    _ubg: list = field(default_factory=list)
    _gnames: list = field(default_factory=list)
    n: int = 0

    def variable(self, name: str, size: int, x0, lower=-np.inf, upper=np.inf) -> ca.MX:
        """A block of ``size`` unknowns with start ``x0`` and bounds (scalars or arrays)."""
        if name in self.blocks:
            raise ValueError(f"unknown block {name!r} declared twice")
        v = ca.MX.sym(name, size)
        self.blocks[name] = Block(name, self.n, size)
        self.n += size
        self._x.append(v)
        self._x0.append(np.broadcast_to(np.asarray(x0, float), (size,)).copy())
        self._lbx.append(np.broadcast_to(np.asarray(lower, float), (size,)).copy())
        self._ubx.append(np.broadcast_to(np.asarray(upper, float), (size,)).copy())
        return v

    def constrain(self, name: str, expr, lower=0.0, upper=0.0):
        """Constraint lower <= expr <= upper (equality when equal), named for reports."""
        expr = ca.vec(expr)
        m = expr.numel()
        if m == 0:
            return
        self._g.append(expr)
        self._lbg.append(np.broadcast_to(np.asarray(lower, float), (m,)).copy())
        self._ubg.append(np.broadcast_to(np.asarray(upper, float), (m,)).copy())
        self._gnames.append((name, m))

    def value(self, x, name: str) -> np.ndarray:
        """The block ``name`` of an unknown vector ``x``."""
        b = self.blocks[name]
        return np.asarray(x, float)[b.start:b.start + b.size]

    def constraint_values(self, g) -> dict:
        """{constraint name: values} of a constraint vector."""
        out, k = {}, 0
        for name, m in self._gnames:
            out[name] = np.asarray(g, float)[k:k + m]
            k += m
        return out

    @property
    def x(self) -> ca.MX:
        return ca.vertcat(*self._x)

    @property
    def g(self) -> ca.MX:
        return ca.vertcat(*self._g) if self._g else ca.MX.zeros(0, 1)

    def x0(self) -> np.ndarray:
        return np.concatenate(self._x0)

    def set_start(self, name: str, values):
        """Replace the start values of a block."""
        b = self.blocks[name]
        k = list(self.blocks).index(name)
        self._x0[k] = np.broadcast_to(np.asarray(values, float), (b.size,)).copy()

    def solve(self, objective, *, record=(), tol: float = 1e-10, max_iter: int = 200,
              hessian: str = "exact", print_level: int | None = None,
              options=None) -> NLPResult:
        """IPOPT on min ``objective`` s.t. the constraints; records the blocks ``record``.

        ``print_level``: IPOPT's; None (default) follows :mod:`casfsi.verbosity` (its
        iteration log only at the verbose level, ``casfsi ... --verbose``).

        ``tol``: IPOPT's tol (scaled KKT error) and constr_viol_tol; the last iterate is kept.
        """
        x, g = self.x, self.g
        idx = np.concatenate([np.arange(self.blocks[r].start, self.blocks[r].start
                                        + self.blocks[r].size) for r in record]) \
            if record else np.zeros(0, dtype=np.int64)
        hist = IterationHistory(self.n, g.numel(), idx)
        from .. import verbosity
        opts = {**verbosity.ipopt_options(), "ipopt.tol": tol, "ipopt.constr_viol_tol": tol,
                "ipopt.max_iter": max_iter, "iteration_callback": hist,
                "ipopt.hessian_approximation": hessian}
        if print_level is not None:
            opts["ipopt.print_level"] = int(print_level)
        opts.update(options or {})
        solver = ca.nlpsol("design_nlp", "ipopt", {"x": x, "f": objective, "g": g}, opts)
        g_start = np.asarray(ca.Function("g0", [x], [g])(self.x0())).ravel()
        w0, c0 = time.perf_counter(), time.process_time()
        from ..dynamics.integrate import call_interruptible   # Ctrl-C: KeyboardInterrupt
        sol = call_interruptible(solver, x0=self.x0(), lbx=np.concatenate(self._lbx),
                                 ubx=np.concatenate(self._ubx),
                                 lbg=np.concatenate(self._lbg) if self._lbg else [],
                                 ubg=np.concatenate(self._ubg) if self._ubg else [])
        wall, cpu = time.perf_counter() - w0, time.process_time() - c0
        stats = solver.stats()
        status = str(stats.get("return_status", "unknown"))
        ok = bool(stats.get("success", False))
        msg = "" if ok else (
            f"IPOPT did not converge ({status}); the last iterate is kept. Try a better start "
            f"(a continuation result closer to the optimum), wider or tighter bounds, more "
            f"iterations (max_iter = {max_iter}) or a looser tol ({tol:g})")
        return NLPResult(np.asarray(sol["x"]).ravel(), float(sol["f"]), np.asarray(sol["g"]).ravel(),
                         np.asarray(sol["lam_g"]).ravel(), np.asarray(sol["lam_x"]).ravel(),
                         status, ok, int(stats.get("iter_count", len(hist.x))),
                         np.array(hist.x), np.array(hist.f), wall, cpu, msg, g_start)
