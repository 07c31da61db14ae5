"""One entry point for everything that starts from a special point: :func:`switch`.

=========================  ==========================================================
special point (branch)     what ``switch`` follows
=========================  ==========================================================
BP (equilibria or orbits)  the other branch through it (:func:`core.switch_branch`)
PD (orbits)                the period-doubled branch (:func:`periodic.switch_period_doubling`)
TR (orbits)                the bifurcating torus (``casfsi.continuation.torus.continue_torus``)
HB (equilibria)            the branch of periodic orbits born there
LP, PD, TR + ``param2``    the two-parameter curve of orbits (:func:`curves.continue_curve`)
LP, HB + ``param2``        the two-parameter curve of equilibria (``curves_equilibria``)
BP + param2 + symmetry     the pitchfork curve breaking a declared Z2 symmetry (equilibria:
                           ``curves_equilibria``; orbits: ``curves_symmetric``)
=========================  ==========================================================

A switched branch inherits the parent's parameter bounds unless ``settings`` gives its own
(:func:`periodic.inherit_bounds`); a two-parameter curve is bounded in ``param2`` by ``to``.
Every one of them can be checkpointed and resumed (``checkpoint=``, a
:class:`casfsi.continuation.checkpoint.Checkpointing`): the problem of the new branch is built
again from the special point and the saved chunks are continued.
"""
from __future__ import annotations

import importlib

from .branch import PointKind
from .core import switch_branch

__all__ = ["switch"]


def _where(branch, sp) -> str:
    return f"{sp.kind.value} point at {getattr(branch, 'param', 'λ') or 'λ'}={sp.lam:.10g}"


def _family(branch, problem) -> str:
    """'periodic' or 'equilibria': the kind of problem that computed ``branch``."""
    from .collocation import PeriodicProblem
    from .periodic import live_problem
    live = problem if problem is not None else live_problem(branch)
    if live is None:
        live = getattr(branch, "problem", None)
    if isinstance(live, PeriodicProblem):
        return "periodic"
    cls = type(live).__name__ if live is not None else \
        (getattr(branch, "problem_description", None) or {}).get("class", "")
    return "periodic" if cls == "PeriodicProblem" else "equilibria"


def _optional(module: str, name: str, what: str):
    """``casfsi.continuation.<module>.<name>``, or NotImplementedError naming it."""
    try:
        mod = importlib.import_module(f"{__package__}.{module}")
    except ImportError:
        mod = None
    fun = getattr(mod, name, None)
    if fun is None:
        raise NotImplementedError(f"{what} needs casfsi.continuation.{module}.{name}, which is "
                                  f"not available in this version")
    return fun


def switch(branch, special_point, param2: str | None = None, *, to: float | None = None,
           settings=None, problem=None, checkpoint=None, **kwargs):
    """Follow what starts at ``special_point`` of ``branch``; returns a Branch.

    Parameters
    ----------
    branch : Branch holding ``special_point``
    special_point : SpecialPoint (BP, PD, TR, HB; LP/PD/TR/HB with ``param2``)
    param2 : str or None, second parameter: continue the two-parameter curve of the point
        (LP, PD, TR of orbits; LP, HB of equilibria; BP of either with ``symmetry=``, the
        states that change sign under the Z2 symmetry the pitchfork breaks) in
        (branch.param, param2)
    to : float or None, with ``param2``: stop when param2 reaches this value
    settings : ContinuationSettings or None (default: the parent's); the parent's λ bounds are
        kept unless these give their own
    problem : the live problem of ``branch`` (default: the one kept on the branch)
    checkpoint : :class:`casfsi.continuation.checkpoint.Checkpointing` or None: the new
        branch (curve, torus) is saved in chunks of ``checkpoint.every`` steps to
        ``checkpoint.path`` and continued from ``checkpoint.resume`` when that exists (the
        result is that of the uninterrupted checkpointed run, bit for bit)
    kwargs : passed on (e.g. ``amplitude=`` of the PD/HB start, ``ntst=`` for HB)

    Raises ValueError (one line, naming the point) when nothing starts from the point in the
    way asked, NotImplementedError naming the missing function for tori and equilibrium curves
    when those modules are not present.
    """
    from .periodic import inherit_bounds, live_problem, switch_period_doubling
    sp_ = special_point
    kind = sp_.kind
    family = _family(branch, problem)
    if param2 is not None:
        if family == "periodic":
            from .curves import continue_curve
            return continue_curve(branch, sp_, param2, to=to, settings=settings,
                                  problem=problem, checkpoint=checkpoint,
                                  symmetry=kwargs.get("symmetry"))
        if kind in (PointKind.LP, PointKind.HB, PointKind.BP):  # BP: with symmetry=
            fun = _optional("curves_equilibria", "continue_curve",
                            f"the two-parameter {kind.value} curve of equilibria")
            return fun(branch, sp_, param2, to=to, settings=settings, problem=problem,
                       checkpoint=checkpoint, **kwargs)
        raise ValueError(f"no two-parameter curve from the {_where(branch, sp_)} of an "
                         f"equilibrium branch (LP, HB; BP with symmetry=)")
    if kind is PointKind.BP:
        settings = inherit_bounds(branch, settings)
        live = problem if problem is not None else (live_problem(branch) or branch.problem)
        return _switch_bp(branch, sp_, settings, live, checkpoint)
    if kind is PointKind.PD and family == "periodic":
        return switch_period_doubling(branch, sp_, settings, problem=problem,
                                      checkpoint=checkpoint, **kwargs)
    if kind is PointKind.TR and family == "periodic":
        if not (sp_.data or {}).get("theta"):
            raise ValueError(f"no torus from the {_where(branch, sp_)}: no complex multiplier "
                             f"pair on the unit circle (a real-multiplier crossing)")
        fun = _optional("torus", "continue_torus", "torus continuation from a TR point")
        if problem is not None:  # the torus needs only the System (its own stroboscopic map)
            kwargs.setdefault("system", problem.system)
        return fun(branch, sp_, settings=settings, checkpoint=checkpoint, **kwargs)
    if kind is PointKind.HB and family == "equilibria":
        return _periodic_from_hopf(branch, sp_, inherit_bounds(branch, settings), problem,
                                   checkpoint=checkpoint, **kwargs)
    hint = "give param2= for its two-parameter curve" if kind in (
        PointKind.LP, PointKind.PD, PointKind.TR, PointKind.HB) else "nothing starts there"
    what = "a periodic-orbit" if family == "periodic" else "an equilibrium"
    raise ValueError(f"no branch switching at the {_where(branch, sp_)} of {what} branch "
                     f"({hint})")


def _switch_bp(branch, bp, settings, problem, checkpoint):
    """``core.switch_branch`` at a BP; checkpointed: its first chunk of
    ``checkpoint.every`` steps, then :func:`checkpoint.continue_checkpointed`."""
    if checkpoint is None:
        return switch_branch(branch, bp, settings, problem=problem)
    import dataclasses

    from .checkpoint import continue_checkpointed
    resume = checkpoint.load(problem)
    first = None if resume is not None else switch_branch(
        branch, bp, dataclasses.replace(settings, checkpoint=None, max_steps=min(
            checkpoint.every, settings.max_steps)), problem=problem)
    return continue_checkpointed(problem, None, None, settings, checkpoint=checkpoint.path,
                                 every=checkpoint.every, resume=resume, first=first)


def _periodic_from_hopf(branch, hb, settings, problem=None, amplitude: float = 1e-3,
                        ntst: int = 40, ncol: int = 4, checkpoint=None, **kwargs):
    """The branch of periodic orbits born at a Hopf point of an equilibrium branch."""
    from .periodic import hopf_start_from_point
    live = problem if problem is not None else getattr(branch, "problem", None)
    if live is None:
        raise ValueError(f"the branch of the {_where(branch, hb)} has no live problem (loaded "
                         f"from file?): pass problem=")
    prob, u0, lam, tangent = hopf_start_from_point(live.system, hb, amplitude,
                                                   param=branch.param, ntst=ntst, ncol=ncol,
                                                   **kwargs)
    from .checkpoint import run_checkpointed
    new = run_checkpointed(checkpoint, prob, u0, lam, settings, tangent=tangent)
    new._problem = prob
    return new
