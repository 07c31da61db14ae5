"""What a continuation run is asked to do: the kinds of special points and the settings.

:class:`PointKind` names the special points (detected, located and stored on a
:class:`~casfsi.continuation.branch.Branch`); :class:`ContinuationSettings` is the frozen,
validated set of step, tolerance, range and detection options of one run of
:func:`casfsi.continuation.core.continue_branch`. This module imports no other module of the
package, so results (:mod:`.branch`) and the algorithm (:mod:`.core`) both build on it.
"""
from __future__ import annotations

import dataclasses
import enum
import math
import os
from dataclasses import dataclass

__all__ = ["PointKind", "Corrector", "ContinuationSettings", "ALL_KINDS"]


class PointKind(enum.Enum):
    """Kinds of special points: fold (limit point), branch point, Hopf, period doubling,
    torus (Neimark-Sacker); and the codimension-two points of two-parameter curves
    (:mod:`casfsi.continuation.curves`): cusp (CP), Bogdanov-Takens (BT), generalized Hopf
    (GH) of equilibria; cusp of cycles (CPC), fold-flip (LPPD), fold-Neimark-Sacker (LPNS),
    flip-Neimark-Sacker (PDNS) and the strong resonances 1:1..1:4 (R1-R4) of orbits."""
    LP = "LP"
    BP = "BP"
    HB = "HB"
    PD = "PD"
    TR = "TR"
    CP = "CP"
    BT = "BT"
    GH = "GH"
    CPC = "CPC"
    LPPD = "LPPD"
    LPNS = "LPNS"
    PDNS = "PDNS"
    R1 = "R1"
    R2 = "R2"
    R3 = "R3"
    R4 = "R4"


class Corrector(enum.Enum):
    """Corrector of the pseudo-arclength step."""
    NEWTON = "newton"
    IPOPT = "ipopt"


ALL_KINDS = frozenset(PointKind)


@dataclass(frozen=True)
class ContinuationSettings:
    """Settings of one continuation run; variants by ``dataclasses.replace``.

    Parameters
    ----------
    ds : float, initial arclength step (units of the weighted (u, λ) norm); its sign times
        ``direction`` gives the initial orientation
    ds_min, ds_max : float, bounds of |ds|; the run stops with ``"min_step"`` below ds_min
    max_steps : int, maximum number of continuation steps
    newton_tol : float, corrector tolerance on ‖F‖∞ and on the last Newton step ‖δz‖∞
        (relative to 1 + ‖z‖∞)
    newton_max_iter : int, corrector iterations before the step is declared failed
    corrector : Corrector (or ``"newton"``/``"ipopt"``)
    max_angle : float, largest accepted angle between consecutive tangents, rad
    direction : +1 (λ increasing at the start) or -1; ignored when a start tangent is given
        (then the sign of ds alone orients)
    lam_min, lam_max : float, the run stops with ``"left_range"`` on leaving [lam_min, lam_max]
        (the last point is located exactly on the bound)
    detect : frozenset of PointKind (or their names) to detect and locate
    locate_tol : float, arclength tolerance of event location
    locate_max_iter : int, iterations of the event location before status ``"approximate"``
    progress : bool, progress on stderr (:mod:`casfsi.progress`: a tqdm bar on a terminal
        with tqdm installed, else one line every ``progress_every`` steps and every 30 s):
        steps, λ as % of [lam_min, lam_max] when finite, ETA
    progress_every : int
    stop_at : frozenset of PointKind, stop the run (status ``"stopped_at"``) at the first
        located point of these kinds
    checkpoint : str or None, path of a ``.npz`` file to which the branch is saved every
        ``checkpoint_every`` steps (status ``"checkpoint"``) and at the end (final status);
        an interrupted run continues with ``resume_branch(Branch.load(path), problem=...)``
    checkpoint_every : int, steps between checkpoints
    lam_weight : float > 0, extra arclength weight of λ (AUTO-07p's THL), multiplying the
        problem's weight of λ: with λ in physical units, (1/Δλ)² makes the steps fractions of
        a parameter range Δλ

    >>> s = ContinuationSettings(ds=0.01, ds_max=0.1, detect={"LP", "HB"})
    >>> sorted(k.value for k in s.detect)
    ['HB', 'LP']
    """
    ds: float = 0.01
    ds_min: float = 1e-6
    ds_max: float = 0.1
    max_steps: int = 200
    newton_tol: float = 1e-10
    newton_max_iter: int = 10
    corrector: Corrector = Corrector.NEWTON
    max_angle: float = 0.5
    direction: int = 1
    lam_min: float = -math.inf
    lam_max: float = math.inf
    detect: frozenset = ALL_KINDS
    locate_tol: float = 1e-10
    locate_max_iter: int = 60
    progress: bool = False
    progress_every: int = 10
    stop_at: frozenset = frozenset()
    checkpoint: str | None = None
    checkpoint_every: int = 50
    lam_weight: float = 1.0

    def __post_init__(self):
        set_ = lambda name, value: object.__setattr__(self, name, value)  # noqa: E731
        if self.checkpoint is not None:
            set_("checkpoint", os.fspath(self.checkpoint))
        set_("corrector", _as_corrector(self.corrector))
        set_("detect", _as_kinds(self.detect, "detect"))
        set_("stop_at", _as_kinds(self.stop_at, "stop_at"))
        for name in ("ds", "ds_min", "ds_max", "newton_tol", "max_angle", "locate_tol",
                     "lam_min", "lam_max", "lam_weight"):
            set_(name, float(getattr(self, name)))
        if not (self.lam_weight > 0 and math.isfinite(self.lam_weight)):
            raise ValueError(f"lam_weight must be finite and > 0, got {self.lam_weight}")
        if self.ds == 0 or not math.isfinite(self.ds):
            raise ValueError(f"ds must be finite and nonzero, got {self.ds}")
        if not self.ds_min > 0:
            raise ValueError(f"ds_min must be > 0, got {self.ds_min}")
        if self.ds_max < abs(self.ds):
            raise ValueError(f"ds_max={self.ds_max:g} < |ds|={abs(self.ds):g}")
        if abs(self.ds) < self.ds_min:
            raise ValueError(f"|ds|={abs(self.ds):g} < ds_min={self.ds_min:g}")
        for name in ("max_steps", "newton_max_iter", "locate_max_iter", "progress_every",
                     "checkpoint_every"):
            val = getattr(self, name)
            if isinstance(val, bool) or int(val) != val or val < 1:
                raise ValueError(f"{name} must be an integer >= 1, got {val!r}")
            set_(name, int(val))
        if not self.newton_tol > 0:
            raise ValueError(f"newton_tol must be > 0, got {self.newton_tol}")
        if not self.locate_tol > 0:
            raise ValueError(f"locate_tol must be > 0, got {self.locate_tol}")
        if not 0 < self.max_angle <= math.pi:
            raise ValueError(f"max_angle must be in (0, pi] rad, got {self.max_angle}")
        if self.direction not in (1, -1):
            raise ValueError(f"direction must be +1 or -1, got {self.direction!r}")
        if not self.lam_min < self.lam_max:
            raise ValueError(f"lam_min={self.lam_min:g} must be < lam_max={self.lam_max:g}")

    @classmethod
    def from_mapping(cls, mapping, ignore=(), **overrides) -> "ContinuationSettings":
        """Settings from a mapping (e.g. a case's ``[continuation]`` table) plus keyword
        overrides; keys that are neither settings nor in ``ignore`` (e.g. ``("ntst", "ncol")``,
        read elsewhere) raise ValueError listing the valid names.

        >>> ContinuationSettings.from_mapping({"ds": 0.02, "ntst": 40}, ignore=("ntst",)).ds
        0.02
        """
        names = [f.name for f in dataclasses.fields(cls)]
        unknown = sorted(set(mapping) - set(names) - set(ignore))
        if unknown:
            raise ValueError(f"unknown continuation settings {unknown}; valid: {names}")
        kw = {k: v for k, v in mapping.items() if k in names}
        kw.update(overrides)
        return cls(**kw)


def _as_corrector(value) -> Corrector:
    if isinstance(value, Corrector):
        return value
    try:
        return Corrector(str(value).lower())
    except ValueError:
        raise ValueError(f"corrector must be one of {[c.value for c in Corrector]}, "
                         f"got {value!r}") from None


def _as_kinds(values, name) -> frozenset:
    if isinstance(values, (str, PointKind)):
        values = [values]
    out = set()
    for v in values:
        try:
            out.add(v if isinstance(v, PointKind) else PointKind(str(v).upper()))
        except ValueError:
            raise ValueError(f"{name}: unknown point kind {v!r}; valid: "
                             f"{[k.value for k in PointKind]}") from None
    return frozenset(out)

