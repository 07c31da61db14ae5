"""The first-order system x' = f(t, x, p) that every solver in casfsi works on.

A :class:`System` holds the symbolic right-hand side (CasADi SX in ``t``, ``x``, ``p``), its
compiled evaluation and Jacobians, parameter names and defaults, state labels and the optional
forcing parameter Ω (circular frequency, rad/s, whose period 2π/Ω fixes forced periodic orbits).
Continuation and dynamics know nothing else about a model.
"""
from __future__ import annotations

import hashlib
import time
from dataclasses import dataclass
from typing import Mapping, Sequence

import casadi as ca
import numpy as np

from .model.codegen import compile_functions


@dataclass(frozen=True)
class SystemOrigin:
    """Where a :class:`System` came from: the model objects behind a System built from a case
    (:func:`casfsi.model.from_case.system_from_case`); every field None (``design`` empty) for
    a System built from hand-written expressions.

    Attributes
    ----------
    case : casfsi.case.Case
    basis : casfsi.model.basis.ModalBasis of the full case (also when condensed)
    model : casfsi.model.assembly.Model of the full case
    equations : casfsi.model.equations.Equations
    design : tuple of casfsi.model.variables.DesignVariable kept symbolic
    inplane : casfsi.model.inplane.Condensation (``inplane="quasi-static"``) or None
    """
    case: object = None
    basis: object = None
    model: object = None
    equations: object = None
    design: tuple = ()
    inplane: object = None


class System:
    """Compiled first-order system x' = f(t, x, p).

    Build with :meth:`from_expr` (hand-written CasADi expressions) or :meth:`from_case`
    (a plate or shell case). Both give the same object.

    Attributes
    ----------
    name : str
    t, x, p : ca.SX (or ca.MX for large tabled models) symbols: scalar time, states, parameters
    f_expr : ca.SX or ca.MX, right-hand side
    param_names : tuple of str, parameter names in the order of ``p``
    defaults : np.ndarray, default parameter values
    labels : tuple of str, state labels in the order of ``x``
    forcing_parameter : str or None, the circular forcing frequency Ω (rad/s)
    functions : dict of compiled ca.Function: ``rhs`` (t,x,p)->f, ``jac_x`` ->∂f/∂x (sparse),
        ``jac_p`` -> ∂f/∂p
    compiled : bool, True when C code was compiled and loaded
    build_s : float, seconds spent building (derivatives, C generation, compilation)
    meta : dict, free-form provenance (case name, basis, ...)
    origin : :class:`SystemOrigin`, the case and model objects behind the System (their
        fields are also read as ``system.case``, ``system.basis``, ``system.model``,
        ``system.equations``, ``system.design``, ``system.inplane``)
    state_scale : float > 0, the length that makes the states non-dimensional (m for
        plate/shell cases: the wall thickness h, so x/h are the states in units of h; 1 for
        systems without a length scale): the floor of relative perturbations in continuation
    units : dict name -> unit string (SI; ``"-"`` dimensionless) of parameters, states and
        observables; for a case, from the physics' declaration
        (:func:`casfsi.physics.parameters.case_parameters`): parameters as declared (Ω rad/s,
        U m/s, p Pa, ζ -), states ``"m"`` (modal displacement amplitudes; ``state_scale`` = h
        makes them x/h) and ``"m/s"`` for the velocities ``*_dot``, observables ``w/h@...``
        ``"-"``; names without a known unit are absent (``meta["units"]`` is the same dict)

    >>> import casadi as ca
    >>> x = ca.SX.sym("x", 2); p = ca.SX.sym("p", 1); t = ca.SX.sym("t")
    >>> s = System.from_expr(ca.vertcat(x[1], -p[0] * x[0]), x, p, t, param_names=["k"],
    ...                      defaults=[4.0], labels=["q", "qd"])
    >>> s.f(0.0, [1.0, 0.0]).tolist()
    [0.0, -4.0]
    """

    def __init__(self, f_expr, x, p, t, *, param_names, defaults, labels,
                 forcing_parameter=None, name="system", observables=None, compile=True,
                 meta=None, jac_x=None, origin=None, state_scale=None, units=None):
        self.name = str(name)
        self.t, self.x, self.p, self.f_expr = t, x, p, f_expr
        self.param_names = tuple(param_names)
        self.defaults = np.asarray(defaults, dtype=float).reshape(-1)
        self.labels = tuple(labels)
        self.forcing_parameter = forcing_parameter
        self.meta = dict(meta or {})
        self.origin = SystemOrigin() if origin is None else origin
        if state_scale is None:
            state_scale = self.meta.get("state_scale", 1.0)
        self.state_scale = float(state_scale)
        if not self.state_scale > 0:
            raise ValueError(f"state_scale must be > 0, got {state_scale!r}")
        self._check()
        if jac_x is not None and jac_x.shape != (x.numel(), x.numel()):
            raise ValueError(f"jac_x has shape {jac_x.shape}, expected {(x.numel(), x.numel())}")
        t0 = time.perf_counter()
        self._jac_x_expr = ca.jacobian(f_expr, x) if jac_x is None else jac_x
        self._compile = bool(compile)
        self._point_functions: dict = {}
        funs = [
            ca.Function("rhs", [t, x, p], [f_expr], ["t", "x", "p"], ["f"]),
            ca.Function("jac_x", [t, x, p], [self._jac_x_expr], ["t", "x", "p"], ["J"]),
            ca.Function("jac_p", [t, x, p], [ca.jacobian(f_expr, p)], ["t", "x", "p"], ["Jp"]),
        ]
        self.observables = dict(observables or {})
        if units is None:       # inherited through meta (a derived System): the names it has
            known = set(self.param_names) | set(self.labels) | set(self.observables)
            units = {k: v for k, v in (self.meta.get("units") or {}).items() if k in known}
        self.units = self._checked_units(units)
        self.meta["units"] = self.units
        for oname, expr in self.observables.items():
            funs.append(ca.Function(f"obs_{c_name(oname)}", [t, x, p], [expr], ["t", "x", "p"],
                                    ["y"]))
        self.symbolic_functions = {fn.name(): fn for fn in funs}
        # MX systems: the library carries the Jacobian pattern of rhs, so solvers calling the
        # compiled rhs (CVODES' Newton matrix) see ∂f/∂x sparse instead of dense
        sparse_rhs = ("rhs",) if isinstance(f_expr, ca.MX) else ()
        built = compile_functions(funs, prefix=c_name(self.name), compile=compile,
                                  with_jac_sparsity=sparse_rhs)
        self.functions = built.functions
        self.compiled = built.compiled
        self.library = built.library
        self.build_s = time.perf_counter() - t0
        self.hash = hashlib.sha256(
            "".join(fn.serialize() for fn in funs[:1]).encode()).hexdigest()[:16]

    # ------------------------------------------------------------------ constructors
    @classmethod
    def from_expr(cls, f, x, p=None, t=None, *, param_names: Sequence[str] = (),
                  defaults: Sequence[float] = (), labels: Sequence[str] | None = None,
                  forcing_parameter: str | None = None, name: str = "system",
                  observables: Mapping[str, ca.SX] | None = None, compile: bool = True,
                  meta=None, jac_x=None, origin: SystemOrigin | None = None,
                  state_scale: float | None = None,
                  units: Mapping[str, str] | None = None) -> "System":
        """Build a System from CasADi SX expressions.

        Parameters
        ----------
        f : ca.SX (n,1), right-hand side in ``t``, ``x``, ``p`` (ca.MX accepted, with MX symbols:
            the model builder's large polynomial models)
        x : ca.SX (n,1), state symbols
        p : ca.SX (np,1) or None, parameter symbols (names in ``param_names``)
        t : ca.SX scalar or None, time symbol (s); a fresh symbol when f is autonomous
        param_names, defaults : names and default values of ``p``
        labels : state labels (default ``x0``, ``x1``, ...)
        forcing_parameter : name of the circular forcing frequency Ω, rad/s (forced systems)
        observables : name -> scalar SX in t, x, p (e.g. w(x, θ, t)/h at a point)
        compile : False keeps CasADi's in-memory evaluation (no C compiler needed)
        jac_x : ca.SX (n,n) or None, ∂f/∂x given explicitly (the model builder assembles it
            from its polynomial tables); default: AD of f
        origin : :class:`SystemOrigin` (the model builder's objects), default empty
        state_scale : the length scale of the states (see the class docstring), default
            ``meta["state_scale"]`` or 1
        units : {parameter, state or observable name: unit string} (SI, ``"-"``
            dimensionless), e.g. ``{"k": "N/m", "q": "m", "qd": "m/s"}``; names not given have
            no declared unit
        """
        x = _as_column(x, "x")
        p = ca.SX.sym("p", 0) if p is None else _as_column(p, "p")
        t = ca.SX.sym("t") if t is None else t
        f = ca.SX(f) if not isinstance(f, (ca.SX, ca.MX)) else f   # MX: large tabled models
        if labels is None:
            labels = [f"x{i}" for i in range(x.numel())]
        return cls(f, x, p, t, param_names=param_names, defaults=defaults, labels=labels,
                   forcing_parameter=forcing_parameter, name=name, observables=observables,
                   compile=compile, meta=meta, jac_x=jac_x, origin=origin,
                   state_scale=state_scale, units=units)

    #: the case builder behind :meth:`from_case`, registered by the layer above
    #: (:func:`casfsi.model.from_case.system_from_case`), so that this module imports no model
    _case_builder = None

    @classmethod
    def register_case_builder(cls, builder) -> None:
        """Set the function ``builder(case, **options) -> System`` behind :meth:`from_case`."""
        cls._case_builder = staticmethod(builder)

    @classmethod
    def from_case(cls, case, **overrides) -> "System":
        """Build the System of a plate or shell case (path, case name or ``Case``), see
        :func:`casfsi.model.from_case.system_from_case` for the options."""
        if cls._case_builder is None:
            raise RuntimeError("no case builder registered: import casfsi.model.from_case")
        return cls._case_builder(case, **overrides)

    # ------------------------------------------------------------------ origin
    @property
    def case(self):
        """The Case the System was built from (None for hand-written systems)."""
        return self.origin.case

    @property
    def basis(self):
        """The modal basis of the full case (None for hand-written systems)."""
        return self.origin.basis

    @property
    def model(self):
        """The :class:`~casfsi.model.assembly.Model` of the full case, or None."""
        return self.origin.model

    @property
    def equations(self):
        """The :class:`~casfsi.model.equations.Equations`, or None."""
        return self.origin.equations

    @property
    def design(self) -> tuple:
        """Design variables kept symbolic (:mod:`casfsi.model.variables`), () if none."""
        return self.origin.design

    @property
    def inplane(self):
        """The quasi-static in-plane :class:`~casfsi.model.inplane.Condensation`, or None."""
        return self.origin.inplane

    # ------------------------------------------------------------------ metadata
    @property
    def n_states(self) -> int:
        return int(self.x.numel())

    @property
    def n_params(self) -> int:
        return int(self.p.numel())

    @property
    def is_forced(self) -> bool:
        """True when a forcing parameter Ω is declared (orbits of period 2π/Ω)."""
        return self.forcing_parameter is not None

    def param_index(self, name: str) -> int:
        """Index of parameter ``name`` in ``p``; ValueError listing the valid names."""
        try:
            return self.param_names.index(name)
        except ValueError:
            raise ValueError(f"unknown parameter {name!r}; valid: {list(self.param_names)}") from None

    def state_index(self, label: str) -> int:
        """Index of state ``label``; ValueError listing the valid labels."""
        try:
            return self.labels.index(label)
        except ValueError:
            raise ValueError(f"unknown state {label!r}; valid: {list(self.labels)}") from None

    def params(self, values: Mapping[str, float] | None = None, base=None) -> np.ndarray:
        """Parameter vector: ``base`` (default: the defaults) with named ``values`` replaced."""
        out = np.array(self.defaults if base is None else base, dtype=float)
        for key, val in (values or {}).items():
            out[self.param_index(key)] = float(val)
        return out

    def period(self, p=None) -> float:
        """Forcing period 2π/Ω in s; ValueError for autonomous systems or Ω = 0."""
        if not self.is_forced:
            raise ValueError(f"system {self.name!r} has no forcing parameter")
        p = self.defaults if p is None else np.asarray(p, float)
        omega = float(p[self.param_index(self.forcing_parameter)])
        if omega == 0.0:
            raise ValueError(f"{self.forcing_parameter} = 0: the forcing period is infinite; give "
                             f"it a value in rad/s (CLI: --set {self.forcing_parameter}=VALUE)")
        return 2.0 * np.pi / abs(omega)

    # ------------------------------------------------------------------ derivative functions
    #: the per-point derivative Functions of :meth:`point_function`
    POINT_FUNCTIONS = ("rhs_t", "lin", "d2")

    def point_function(self, name: str) -> ca.Function:
        """A per-point derivative Function of f, compiled on first use and kept.

        ``"rhs_t"``: (t, x, p) -> ∂f/∂t (n × 1, 1/s · the state's unit);
        ``"lin"``: (t, x, p) -> (f, ∂f/∂x, ∂f/∂p, ∂f/∂t), one Function, so that their shared
        subexpressions are evaluated once (∂f/∂x the System's own, as ``jac_x``);
        ``"d2"``: (t, x, p, v, vt, w) -> (∂φ/∂t, ∂φ/∂x, ∂φ/∂p) of the scalar
        φ = wᵀ (∂f/∂x v + ∂f/∂t vt) (v (n,), vt scalar, w (n,)): the second directional
        derivatives of f that the curve kernels need, by one reverse sweep over ∂f/∂x.

        Each is compiled (:func:`~casfsi.model.codegen.compile_functions`, cached on disk by
        content hash) once per System, when the System itself was compiled, else kept in
        memory. The collocation and curve kernels of large models call these and the System's
        ``rhs``, ``jac_x``, ``jac_p`` instead of inlining the model
        (:mod:`casfsi.continuation.collocation_kernels`), so no kernel of a mesh recompiles it.
        """
        cache = self.__dict__.setdefault("_point_functions", {})
        if name in cache:
            return cache[name]
        if name not in self.POINT_FUNCTIONS:
            raise ValueError(f"unknown point function {name!r}; valid: {list(self.POINT_FUNCTIONS)}")
        t, x, p, f = self.t, self.x, self.p, self.f_expr
        J = getattr(self, "_jac_x_expr", None)
        if J is None:
            J = ca.jacobian(f, x)
        S = type(f)
        ft = ca.jacobian(f, t)
        if name == "rhs_t":
            fun = ca.Function("rhs_t", [t, x, p], [ft], ["t", "x", "p"], ["ft"])
        elif name == "lin":
            fun = ca.Function("rhs_lin", [t, x, p], [f, J, ca.jacobian(f, p), ft],
                              ["t", "x", "p"], ["f", "J", "Jp", "ft"])
        else:
            n = self.n_states
            v, w, vt = S.sym("v", n), S.sym("w", n), S.sym("vt")
            phi = ca.dot(w, ca.mtimes(J, v) + ft * vt)
            fun = ca.Function("rhs_d2", [t, x, p, v, vt, w],
                              [ca.densify(ca.gradient(phi, t)), ca.densify(ca.gradient(phi, x)),
                               ca.densify(ca.gradient(phi, p))],
                              ["t", "x", "p", "v", "vt", "w"], ["phi_t", "phi_x", "phi_p"])
        built = compile_functions([fun], prefix=f"{c_name(self.name)}_{name}",
                                  compile=getattr(self, "_compile", True) and self.compiled)
        cache[name] = built.functions[fun.name()]
        return cache[name]

    # ------------------------------------------------------------------ evaluation
    def _p(self, p):
        return self.defaults if p is None else np.asarray(p, dtype=float).reshape(-1)

    def f(self, t, x, p=None) -> np.ndarray:
        """Right-hand side f(t, x, p) as a 1-D array."""
        return np.asarray(self.functions["rhs"](t, x, self._p(p))).reshape(-1)

    def dfdx(self, t, x, p=None) -> np.ndarray:
        """Jacobian ∂f/∂x (dense, n × n)."""
        return np.asarray(ca.DM(self.functions["jac_x"](t, x, self._p(p))).full())

    def dfdp(self, t, x, p=None) -> np.ndarray:
        """Jacobian ∂f/∂p (dense, n × n_params)."""
        return np.asarray(ca.DM(self.functions["jac_p"](t, x, self._p(p))).full())

    def observe(self, name: str, t, x, p=None) -> float:
        """Value of observable ``name`` at (t, x, p)."""
        fn = self.functions.get(f"obs_{c_name(name)}")
        if fn is None:
            raise ValueError(f"unknown observable {name!r}; valid: {list(self.observables)}")
        return float(fn(t, x, self._p(p)))

    def __repr__(self):
        kind = f"forced by {self.forcing_parameter}" if self.is_forced else "autonomous"
        return (f"System({self.name!r}, {self.n_states} states, {self.n_params} parameters, "
                f"{kind}, {'compiled' if self.compiled else 'in-memory'})")

    def _checked_units(self, units) -> dict:
        """{name: unit} with every name a parameter, state or observable (ValueError else)."""
        known = set(self.param_names) | set(self.labels) | set(self.observables or {})
        out = {}
        for name, unit in dict(units or {}).items():
            if name not in known:
                raise ValueError(f"units: {name!r} is not a parameter, state or observable; "
                                 f"valid: {sorted(known)}")
            out[str(name)] = str(unit)
        return out

    def _check(self):
        n = self.x.numel()
        if not self.x.is_symbolic():
            raise ValueError("x must be purely symbolic (ca.SX.sym)")
        if self.f_expr.numel() != n:
            raise ValueError(f"f has {self.f_expr.numel()} entries, x has {n}")
        if len(self.labels) != n:
            raise ValueError(f"{len(self.labels)} labels for {n} states")
        if len(set(self.labels)) != n:
            raise ValueError(f"duplicate state labels in {self.labels}")
        if len(self.param_names) != self.p.numel():
            raise ValueError(f"{len(self.param_names)} parameter names for {self.p.numel()} parameters")
        if self.defaults.size != self.p.numel():
            raise ValueError(f"{self.defaults.size} defaults for {self.p.numel()} parameters")
        if len(set(self.param_names)) != len(self.param_names):
            raise ValueError(f"duplicate parameter names in {self.param_names}")
        if self.forcing_parameter is not None and self.forcing_parameter not in self.param_names:
            raise ValueError(f"forcing_parameter {self.forcing_parameter!r} is not a parameter; "
                             f"valid: {list(self.param_names)}")


def _as_column(v, what):
    if isinstance(v, (list, tuple)):
        v = ca.vertcat(*v)
    if v.size2() != 1:
        v = ca.vec(v)
    return v


def c_name(s: str) -> str:
    """A C-identifier-safe version of ``s``."""
    return "".join(c if c.isalnum() else "_" for c in s)
