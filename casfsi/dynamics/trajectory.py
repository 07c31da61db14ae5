"""Trajectory: a sampled solution x(t) with its provenance, saved as ``.npz``."""
from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..atomic import atomic_write
from ..jsonutil import to_jsonable


@dataclass
class Trajectory:
    """Samples x(t_i) of one integration, with everything needed to reproduce or restart it.

    Attributes
    ----------
    t : np.ndarray (N,), sample times, s
    x : np.ndarray (N, n), states at ``t``
    labels : tuple of str, state labels (columns of ``x``)
    params : dict name -> value, the parameters used
    settings : dict, the integrator settings (method, tolerances, ...)
    tolerances : dict, ``{"rtol", "atol"}`` requested from CVODES
    stats : dict, solver statistics (``steps``, ``rhs_evals``, ``jac_evals``, ...)
    timing : dict, ``{"build_s", "wall_s", "cpu_s"}``
    case : str, system or case name
    status : str, ``"ok"`` or ``"failed"`` (then ``x`` holds the samples reached)
    message : str, solver message on failure
    meta : dict, free-form (e.g. ``{"period": T}`` for stroboscopic samples)

    >>> tr = Trajectory(np.array([0.0, 1.0]), np.zeros((2, 1)), ("q",), {"k": 1.0})
    >>> tr.final.tolist(), tr.n_states
    ([0.0], 1)
    """
    t: np.ndarray
    x: np.ndarray
    labels: tuple
    params: dict
    settings: dict = field(default_factory=dict)
    tolerances: dict = field(default_factory=dict)
    stats: dict = field(default_factory=dict)
    timing: dict = field(default_factory=dict)
    case: str = ""
    status: str = "ok"
    message: str = ""
    meta: dict = field(default_factory=dict)

    def __post_init__(self):
        self.t = np.asarray(self.t, dtype=float).reshape(-1)
        self.labels = tuple(self.labels)
        self.x = np.asarray(self.x, dtype=float).reshape(self.t.size, len(self.labels)) \
            if self.t.size or np.size(self.x) == 0 else np.asarray(self.x, dtype=float)
        if self.x.shape[1] != len(self.labels):
            raise ValueError(f"x has {self.x.shape[1]} columns, {len(self.labels)} labels")

    # ------------------------------------------------------------------ access
    @property
    def n_states(self) -> int:
        return len(self.labels)

    @property
    def ok(self) -> bool:
        return self.status == "ok"

    @property
    def final(self) -> np.ndarray:
        """Last state reached (restart point)."""
        return self.x[-1].copy()

    def __getitem__(self, label: str) -> np.ndarray:
        """Time history of state ``label``."""
        try:
            return self.x[:, self.labels.index(label)]
        except ValueError:
            raise KeyError(f"unknown state {label!r}; valid: {list(self.labels)}") from None

    def after(self, t_min: float) -> "Trajectory":
        """A copy holding only the samples with t >= ``t_min`` (discard a transient)."""
        keep = self.t >= t_min
        out = Trajectory(**{**self.__dict__})
        out.t, out.x = self.t[keep].copy(), self.x[keep].copy()
        return out

    # ------------------------------------------------------------------ I/O
    def summary(self) -> dict:
        """JSON summary (casfsi schema: case, parameters, n_states, timing, ...)."""
        steps = int(self.stats.get("steps", 0))
        timing = dict(self.timing)
        timing.setdefault("steps", steps)
        if steps and "cpu_s" in timing:
            timing.setdefault("cpu_per_step_s", timing["cpu_s"] / steps)
        amp = {lab: float(np.max(np.abs(self.x[:, i]))) if self.t.size else float("nan")
               for i, lab in enumerate(self.labels)}
        return {
            "case": self.case,
            "parameters": {k: float(v) for k, v in self.params.items()},
            "n_states": self.n_states,
            "timing": timing,
            "status": self.status,
            "message": self.message,
            "n_samples": int(self.t.size),
            "t_span": [float(self.t[0]), float(self.t[-1])] if self.t.size else [],
            "tolerances": dict(self.tolerances),
            "stats": {k: v for k, v in self.stats.items() if isinstance(v, (int, float, str))},
            "amplitude": amp,
            "final_state": dict(zip(self.labels, map(float, self.final))) if self.t.size else {},
            "meta": to_jsonable(self.meta, keep_nonfinite=True),
        }

    def save(self, path) -> Path:
        """Write ``path`` (``.npz``; arrays plus JSON metadata), atomically."""
        path = Path(path)
        if path.suffix != ".npz":
            path = path.with_suffix(".npz")
        meta = {k: to_jsonable(v, keep_nonfinite=True) for k, v in self.__dict__.items()
                if k not in ("t", "x")}
        atomic_write(path, lambda tmp: np.savez(tmp, t=self.t, x=self.x,
                                                meta=np.array(json.dumps(meta))),
                     suffix=".tmp.npz")
        return path

    @classmethod
    def load(cls, path) -> "Trajectory":
        """Read a file written by :meth:`save`."""
        with np.load(path, allow_pickle=False) as data:
            meta = json.loads(str(data["meta"]))
            return cls(t=data["t"], x=data["x"], **meta)

