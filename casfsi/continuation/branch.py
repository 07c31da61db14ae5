"""Continuation results: points, special points and branches, with lossless save/load.

A :class:`Branch` is data: the table of :class:`BranchPoint` (each enough to restart a run),
the located :class:`SpecialPoint` (kind, bracket, status, eigen-data), the settings, a
description of the problem, the system hash, a status and a message. ``save``/``load`` write
and read a ``.npz`` file (arrays) with a JSON header (structure), and round-trip exactly;
``summary()`` gives the JSON schema of ``docs/architecture.md``.
"""
from __future__ import annotations

import dataclasses
import enum
import json
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..atomic import atomic_write
from .problem import rebuild_problem
from .settings import ContinuationSettings, Corrector, PointKind


STATUSES = ("done", "left_range", "max_steps", "min_step", "no_convergence", "adapt_failed",
            "stopped_at", "checkpoint")  # "checkpoint": saved by a run still in progress


@dataclass(frozen=True)
class Stability:
    """Linear stability of one point.

    Attributes
    ----------
    values : complex ndarray, eigenvalues (1/s) or Floquet multipliers (dimensionless)
    kind : ``"eigenvalues"`` or ``"multipliers"``
    n_unstable : number of eigenvalues with Re > 0 (multipliers with |μ| > 1 beyond the
        accuracy estimate: ||μ| − 1| within it counts as neutral, see ``floquet.classify``)
    stable : True when ``n_unstable == 0``
    warnings : doubtful checks (e.g. a Floquet self-check failing), never silently dropped
    """
    values: np.ndarray
    kind: str
    n_unstable: int
    stable: bool
    warnings: tuple = ()

    def __post_init__(self):
        if self.kind not in ("eigenvalues", "multipliers"):
            raise ValueError(f"Stability.kind must be 'eigenvalues' or 'multipliers', "
                             f"got {self.kind!r}")
        object.__setattr__(self, "values", np.asarray(self.values, dtype=complex).reshape(-1))
        object.__setattr__(self, "warnings", tuple(self.warnings))


@dataclass
class BranchPoint:
    """One converged point of a branch; ``u``, ``lam`` and ``tangent`` restart a run.

    Attributes
    ----------
    u : ndarray (n,), unknowns (equilibrium state, or collocation vector)
    lam : float, continuation parameter value
    tangent : ndarray (n+1,), unit tangent (u-part then λ-part) in the run's orientation
    params : dict name -> value, the full parameter vector at this point
    record : dict from ``problem.record`` ('amplitude', 'max', 'min', 'norm', ...)
    stability : Stability or None
    tests : dict PointKind -> float, test-function values (sign changes mark events)
    iterations : corrector iterations used to reach the point
    """
    u: np.ndarray
    lam: float
    tangent: np.ndarray
    params: dict = field(default_factory=dict)
    record: dict = field(default_factory=dict)
    stability: Stability | None = None
    tests: dict = field(default_factory=dict)
    iterations: int = 0

    @property
    def z(self) -> np.ndarray:
        """The extended vector (u, λ)."""
        return np.append(self.u, self.lam)


@dataclass
class SpecialPoint:
    """A located (or approximately located) special point.

    Attributes
    ----------
    kind : PointKind
    index : index of ``point`` in ``Branch.points``
    point : BranchPoint at the special point
    interval : (λ_a, λ_b), the bracket of accepted points between which the test changed sign
    status : ``"located"`` (to ``locate_tol``) or ``"approximate"`` (see ``data["message"]``)
    data : extra data, e.g. ``"omega"`` (Hopf angular frequency, rad/s), ``"eigenvector"``,
        ``"null_vectors"`` (BP), ``"iterations"``
    """
    kind: PointKind
    index: int
    point: BranchPoint
    interval: tuple
    status: str = "located"
    data: dict = field(default_factory=dict)

    @property
    def lam(self) -> float:
        """Continuation parameter value at the special point."""
        return self.point.lam


@dataclass
class Branch:
    """A computed branch.

    Attributes
    ----------
    points : list of BranchPoint, in continuation order (located special points included)
    special : list of SpecialPoint, in continuation order
    settings : the ContinuationSettings of the run
    problem_description : dict describing the problem (class, parameter, sizes, ...), from
        ``problem.describe()``
    system_hash : hash of the System the branch was computed for
    status : one of ``STATUSES``
    message : human-readable reason for the status, naming the remedy on failure
    param : name of the continuation parameter
    param_names, labels : names of the System's parameters and states
    timing : dict build_s, wall_s, cpu_s, steps, cpu_per_step_s
    warnings : list of str collected during the run
    problem : the live ContinuationProblem that computed the branch (needed to restart or
        switch); not saved, None after :meth:`load`
    """
    points: list
    special: list
    settings: Any
    problem_description: dict
    system_hash: str
    status: str
    message: str = ""
    param: str = ""
    param_names: tuple = ()
    labels: tuple = ()
    timing: dict = field(default_factory=dict)
    warnings: list = field(default_factory=list)
    problem: Any = field(default=None, repr=False, compare=False)

    # ------------------------------------------------------------------ access
    def __len__(self):
        return len(self.points)

    def __repr__(self):
        sp = ", ".join(f"{s.kind.value}@{s.point.lam:.6g}" for s in self.special[:8])
        more = ", ..." if len(self.special) > 8 else ""
        rng = f"{self.points[0].lam:.6g} -> {self.points[-1].lam:.6g}" if self.points else "empty"
        return (f"Branch({self.param}: {rng}, {len(self.points)} points, status={self.status!r}, "
                f"special=[{sp}{more}])")

    @property
    def lam(self) -> np.ndarray:
        """Continuation parameter values of all points."""
        return np.array([p.lam for p in self.points])

    @property
    def stable(self) -> np.ndarray:
        """Stability flags (True stable) of all points (False where unknown)."""
        return np.array([bool(p.stability.stable) if p.stability is not None else False
                         for p in self.points])

    def of_kind(self, kind) -> list:
        """Special points of ``kind`` (PointKind or its value, e.g. ``"HB"``)."""
        kind = PointKind(kind) if not isinstance(kind, PointKind) else kind
        return [sp for sp in self.special if sp.kind is kind]

    def y(self, name: str = "norm") -> np.ndarray:
        """A quantity along the branch, one value per point.

        ``name``: ``"norm"``; an amplitude label (``"x"``, max |x| over a period); ``"max:x"``
        or ``"min:x"``; a parameter name (``"Omega"``, the continuation parameter or any
        other, from ``point.params``); or another scalar of the record (e.g. ``"period"``,
        s). Values absent at a point are NaN.
        """
        if name == "norm":
            return np.array([p.record.get("norm", np.nan) for p in self.points], dtype=float)
        if ":" not in name and self.points and name not in self.points[0].record.get(
                "amplitude", {}):
            if name in self._param_names() or name == self.param:
                return np.array([p.lam if name == self.param else p.params.get(name, np.nan)
                                 for p in self.points], dtype=float)
            if any(_is_number(p.record.get(name)) for p in self.points):
                return np.array([p.record.get(name, np.nan) if _is_number(p.record.get(name))
                                 else np.nan for p in self.points], dtype=float)
        prefix, _, label = name.partition(":") if ":" in name else ("amplitude", "", name)
        vals = []
        for p in self.points:
            table = p.record.get(prefix, {})
            if not isinstance(table, dict) or label not in table:
                raise ValueError(f"unknown quantity {name!r}; valid: 'norm', "
                                 f"{sorted(p.record.get('amplitude', {}))} (or 'max:<label>', "
                                 f"'min:<label>'), a parameter {list(self._param_names())}")
            vals.append(table[label])
        return np.array(vals, dtype=float)

    def _param_names(self) -> tuple:
        """Parameter names: the System's, then any other found in ``point.params``."""
        names = list(self.param_names)
        for p in self.points:
            names += [k for k in p.params if k not in names]
        return tuple(names)

    # ------------------------------------------------------------------ results API
    def table(self) -> np.ndarray:
        """The branch as a numpy structured array, one row per point.

        Columns: every parameter (one per name, from ``point.params``; the continuation
        parameter included); then what the points record: ``"norm"``, one column
        ``"amplitude:<label>"``, ``"max:<label>"``, ``"min:<label>"`` per state (same names as
        :meth:`y`), other scalars (``"period"`` in s for orbits, ...); then ``"stable"``
        (bool, False where unknown), ``"n_unstable"`` (int, −1 where unknown) and
        ``"special"`` (the special-point kind at that row, e.g. ``"LP"``, ``""`` if none;
        several at one row joined by ``"+"``). Missing values are NaN.
        """
        cols: dict = {}
        for name in self._param_names():
            cols[name] = self.y(name)
        for key in self._record_columns():
            if key in cols:
                continue
            prefix, _, label = key.partition(":")
            if label:
                cols[key] = np.array([_number(p.record.get(prefix, {}).get(label))
                                      for p in self.points], dtype=float)
            else:
                cols[key] = np.array([_number(p.record.get(key)) for p in self.points],
                                     dtype=float)
        kinds = [[] for _ in self.points]
        for sp in self.special:
            if 0 <= sp.index < len(kinds):
                kinds[sp.index].append(sp.kind.value)
        special = np.array(["+".join(k) for k in kinds], dtype=str)
        if special.dtype.itemsize == 0 or special.size == 0:
            special = special.astype("U1")
        n_unstable = np.array([p.stability.n_unstable if p.stability is not None else -1
                               for p in self.points], dtype=int)
        dtype = [(k, float) for k in cols] + [("stable", bool), ("n_unstable", int),
                                              ("special", special.dtype)]
        out = np.zeros(len(self.points), dtype=dtype)
        for k, v in cols.items():
            out[k] = v
        out["stable"], out["n_unstable"], out["special"] = self.stable, n_unstable, special
        return out

    def _record_columns(self) -> list:
        """Column names of the record: ``"key:label"`` for per-state tables, ``"key"`` for
        numeric scalars, in first-seen order over the points."""
        cols: list = []
        for p in self.points:
            for key, val in p.record.items():
                if isinstance(val, dict):
                    cols += [f"{key}:{lab}" for lab, v in val.items()
                             if _is_number(v) and f"{key}:{lab}" not in cols]
                elif _is_number(val) and key not in cols:
                    cols.append(key)
        return cols

    def to_dataframe(self):
        """The :meth:`table` as a pandas DataFrame (needs the optional extra ``pandas``:
        ``pip install casfsi[pandas]``)."""
        try:
            import pandas as pd
        except ImportError:
            raise ImportError("Branch.to_dataframe needs pandas, the optional extra 'pandas' "
                              "of casfsi: pip install 'casfsi[pandas]' (or use "
                              "Branch.table(), a numpy structured array)") from None
        return pd.DataFrame(self.table())

    def orbit(self, i, n: int | None = None):
        """Time series of the periodic orbit of point ``i`` on a fine grid of one period.

        Evaluates the collocation polynomial of the live :class:`PeriodicProblem`
        (``branch.problem``, or the orbit of a two-parameter curve's problem; after
        :meth:`load` give ``system=`` to restore it).

        Parameters
        ----------
        i : int (index into ``points``, negative from the end) or a SpecialPoint
        n : number of samples, t = 0 and t = T included (default 10·ntst·ncol + 1)

        Returns
        -------
        (t, x): t (n,) in s from 0 to the period T = k·2π/Ω (forced) or the unknown T
        (autonomous); x (n, n_states) in the states' units, x[-1] = x[0] up to the
        collocation error.

        With mesh adaptation (``adapt_every`` > 0) the problem's current mesh is used: points
        computed before the last remesh are then interpolated on the wrong mesh.
        """
        problem = self.problem
        if problem is None:
            raise ValueError("Branch.orbit: this branch has no live problem (loaded from "
                             "disk?): load it with Branch.load(path, system=...)")
        pt = i.point if isinstance(i, SpecialPoint) else self.points[int(i)]
        curve = hasattr(problem, "orbit_u") and hasattr(problem, "orbit")  # 2-parameter curve
        orbit = problem.orbit if curve else problem
        if not hasattr(orbit, "evaluate_orbit"):
            raise ValueError(f"Branch.orbit: the branch's problem "
                             f"({type(problem).__name__}) is not a periodic-orbit problem")
        u = np.asarray(problem.orbit_u(pt) if curve else pt.u, float)
        if u.size != orbit.n:
            raise ValueError(f"Branch.orbit: point has {u.size} orbit unknowns, the problem "
                             f"{orbit.n} (another discretisation)")
        if orbit.forced:
            om = float(pt.params.get(orbit.system.forcing_parameter, np.nan))
            if not np.isfinite(om) or om == 0.0:
                raise ValueError(f"Branch.orbit: {orbit.system.forcing_parameter} = {om} at "
                                 f"point {i}: no finite forcing period")
            period = orbit.k * 2.0 * np.pi / abs(om)
        else:
            period = float(u[-1])
        n = 10 * orbit.ntst * orbit.ncol + 1 if n is None else int(n)
        if n < 2:
            raise ValueError(f"Branch.orbit: n must be >= 2, got {n}")
        tau = np.linspace(0.0, 1.0, n)
        return tau * period, orbit.evaluate_orbit(u, tau)

    # ------------------------------------------------------------------ summary
    def summary(self) -> dict:
        """JSON-ready summary (schema of docs/architecture.md; NaN/inf become None)."""
        pts = self.points
        params = {name: [p.params.get(name) for p in pts] for name in self.param_names}
        labels = list(pts[0].record.get("amplitude", {})) if pts else []
        amplitude = {lab: [p.record.get("amplitude", {}).get(lab) for p in pts]
                     for lab in labels}
        out = {
            "param": self.param,
            "status": self.status,
            "message": self.message,
            "n_points": len(pts),
            "system_hash": self.system_hash,
            "problem": self.problem_description,
            "timing": dict(self.timing),
            "special_points": [_special_summary(sp) for sp in self.special],
            "branch": {
                "params": params,
                "amplitude": amplitude,
                "norm": [p.record.get("norm") for p in pts],
                "stable": [bool(s) for s in self.stable],
                "n_unstable": [p.stability.n_unstable if p.stability is not None else None
                               for p in pts],
            },
            "warnings": list(self.warnings),
        }
        return json_clean(out)

    # ------------------------------------------------------------------ save / load
    def save(self, path) -> Path:
        """Write the branch to ``path`` (``.npz``: arrays + a JSON header), atomically (an
        interrupted save leaves the previous file); lossless."""
        path = Path(path)
        if path.suffix != ".npz":
            path = path.with_name(path.name + ".npz")
        arrays: dict = {}
        header = encode(self, arrays)
        header = np.array(json.dumps(header))
        return atomic_write(path, lambda tmp: np.savez(tmp, __header__=header, **arrays),
                            suffix=".tmp.npz")

    @classmethod
    def load(cls, path, system=None, **problem_kwargs) -> "Branch":
        """Read a branch written by :meth:`save`.

        With ``system`` (the System the branch was computed for; its hash is checked) the live
        problem is rebuilt from ``problem_description`` (a PeriodicProblem on the saved mesh,
        or an EquilibriumProblem), so that the loaded branch can be resumed, switched from and
        its orbits evaluated (:meth:`orbit`). ``problem_kwargs`` go to the problem's
        constructor (e.g. ``compile=False``, ``floquet_method=``: options not saved).
        """
        try:
            with np.load(Path(path), allow_pickle=False) as data:
                if "__header__" not in data.files:
                    raise ValueError(f"{path}: not a saved Branch (no JSON header)")
                header = json.loads(str(data["__header__"]))
                arrays = {k: data[k] for k in data.files if k != "__header__"}
        except (zipfile.BadZipFile, EOFError) as err:   # truncated or overwritten file
            raise ValueError(f"{path}: not a readable .npz ({type(err).__name__}: {err})") \
                from None
        branch = decode(header, arrays)
        if not isinstance(branch, Branch):
            raise ValueError(f"{path}: not a saved Branch")
        # a special point's point is the branch point at its index (one object, as when run)
        branch.special = [dataclasses.replace(sp, point=branch.points[sp.index])
                          if 0 <= sp.index < len(branch.points) else sp
                          for sp in branch.special]
        if system is not None:
            branch.problem = _rebuild_problem(branch, system, path, problem_kwargs)
        return branch


def _rebuild_problem(branch: Branch, system, path, kwargs: dict):
    """The live problem of a loaded branch, from its ``problem_description``."""
    have = str(getattr(system, "hash", ""))
    if branch.system_hash and have and have != branch.system_hash:
        raise ValueError(f"{path}: system= {getattr(system, 'name', '')!r} is not the system "
                         f"the branch was computed for (hash {have[:12]} != "
                         f"{branch.system_hash[:12]})")
    return rebuild_problem(system, branch.problem_description or {}, where=f"{path}: ",
                           **kwargs)


def _is_number(v) -> bool:
    return isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, bool)


def _number(v) -> float:
    return float(v) if _is_number(v) else np.nan


# ---------------------------------------------------------------------- summary helpers
def _special_summary(sp: SpecialPoint) -> dict:
    pt = sp.point
    out = {"kind": sp.kind.value, "index": sp.index, "status": sp.status,
           "interval": list(sp.interval), "params": dict(pt.params),
           "amplitude": dict(pt.record.get("amplitude", {})), "norm": pt.record.get("norm")}
    if pt.stability is not None:
        vals = [[float(v.real), float(v.imag)] for v in pt.stability.values]
        out[pt.stability.kind] = vals
    if "omega" in sp.data:
        out["omega"] = float(sp.data["omega"])
    if "message" in sp.data:
        out["message"] = str(sp.data["message"])
    return out


def json_clean(obj):
    """Recursively replace NaN/inf by None and numpy scalars by Python numbers, enums by their
    values (keys too), complex numbers by [re, im]; other objects are returned as they are.
    The one cleaner, :func:`casfsi.jsonutil.to_jsonable` with ``strict=False``."""
    from ..jsonutil import to_jsonable
    return to_jsonable(obj, strict=False)


# ---------------------------------------------------------------------- lossless codec
# Arrays go to the npz file under keys "a<k>"; the JSON header keeps the structure with
# tagged objects. JSON floats are written with repr, so they round-trip exactly.
_DATACLASSES = {"BranchPoint": BranchPoint, "SpecialPoint": SpecialPoint, "Branch": Branch,
                "Stability": Stability, "ContinuationSettings": ContinuationSettings}


def encode(obj, arrays: dict):
    """The JSON-ready structure of ``obj`` (arrays stored in ``arrays`` under "a<k>" keys,
    enums, tuples, frozensets, dicts and the branch dataclasses tagged); :func:`decode`
    rebuilds ``obj`` exactly."""
    if isinstance(obj, np.ndarray):
        key = f"a{len(arrays)}"
        arrays[key] = obj
        return {"__array__": key}
    if isinstance(obj, enum.Enum):
        return {"__enum__": type(obj).__name__, "value": obj.value}
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        name = type(obj).__name__
        fields = {f.name: encode(getattr(obj, f.name), arrays) for f in dataclasses.fields(obj)
                  if not (isinstance(obj, Branch) and f.name == "problem")}  # live object
        return {"__dataclass__": name, "module": type(obj).__module__, "fields": fields}
    if isinstance(obj, dict):
        return {"__dict__": [[encode(k, arrays), encode(v, arrays)] for k, v in obj.items()]}
    if isinstance(obj, tuple):
        return {"__tuple__": [encode(v, arrays) for v in obj]}
    if isinstance(obj, (frozenset, set)):
        items = sorted(obj, key=lambda v: str(getattr(v, "value", v)))
        return {"__frozenset__": [encode(v, arrays) for v in items]}
    if isinstance(obj, list):
        return [encode(v, arrays) for v in obj]
    if isinstance(obj, (np.bool_, bool)):
        return bool(obj)
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        return {"__float__": repr(float(obj))} if not np.isfinite(obj) else float(obj)
    if isinstance(obj, (complex, np.complexfloating)):
        return {"__complex__": [encode(float(obj.real), arrays), encode(float(obj.imag), arrays)]}
    if obj is None or isinstance(obj, (str, int)):
        return obj
    raise TypeError(f"Branch.save: cannot store {type(obj).__name__} ({obj!r:.60})")


def decode(obj, arrays: dict):
    """The object :func:`encode` turned into ``obj`` (with its ``arrays``)."""
    if isinstance(obj, list):
        return [decode(v, arrays) for v in obj]
    if not isinstance(obj, dict):
        return obj
    if "__array__" in obj:
        return arrays[obj["__array__"]]
    if "__float__" in obj:
        return float(obj["__float__"])
    if "__complex__" in obj:
        re, im = (decode(v, arrays) for v in obj["__complex__"])
        return complex(re, im)
    if "__enum__" in obj:
        return _enum_class(obj["__enum__"])(obj["value"])
    if "__tuple__" in obj:
        return tuple(decode(v, arrays) for v in obj["__tuple__"])
    if "__frozenset__" in obj:
        return frozenset(decode(v, arrays) for v in obj["__frozenset__"])
    if "__dict__" in obj:
        return {decode(k, arrays): decode(v, arrays) for k, v in obj["__dict__"]}
    if "__dataclass__" in obj:
        cls = _dataclass_class(obj["__dataclass__"])
        fields = {k: decode(v, arrays) for k, v in obj["fields"].items()}
        return cls(**fields)
    raise ValueError(f"Branch.load: unknown tagged object {list(obj)}")


_ENUMS = {"PointKind": PointKind, "Corrector": Corrector}


def _enum_class(name: str):
    return _ENUMS[name]


def _dataclass_class(name: str):
    return _DATACLASSES[name]
