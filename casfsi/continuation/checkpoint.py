"""Checkpointed, resumable continuation: a branch computed in chunks, saved after each.

:func:`continue_checkpointed` runs :func:`casfsi.continuation.core.continue_branch` in chunks
of ``every`` steps; after each chunk the whole branch is saved (atomically, by
:meth:`casfsi.continuation.branch.Branch.save`) with status ``"checkpoint"``, and the next chunk
restarts from its last point with the step the uninterrupted run would take
(:func:`casfsi.continuation.core.next_step_size`). A run interrupted (Ctrl-C, a kill) and
resumed from its checkpoint therefore gives the branch of the uninterrupted run (with the same
``every``; against an unchunked run the points agree to rounding).

Every continuation of the library that starts from a point of another branch takes
``checkpoint=`` (a :class:`Checkpointing`: path, chunk size, checkpoint to resume) and makes
its one ``continue_branch`` call through :func:`run_checkpointed`: switched branches
(:func:`casfsi.continuation.switch`, ``periodic.switch_period_doubling``, BP, HB), the
two-parameter curves (``curves.continue_curve``, ``curves_equilibria.continue_curve``), tori
(``torus.continue_torus``) and the amplitude ramp (``frequency_response(ramp_checkpoint=)``).
The resumed run builds its problem again from the special point (the curve problem from the
parent point and ``param2``, the torus from the TR point, the doubled orbit from the PD
point); the state a problem carries from one accepted point to the next (:data:`RESTART_STATE`)
is saved with every checkpoint and restored into it, so the result is bit for bit that of the
uninterrupted checkpointed run.

The commands ``static`` and ``frc`` expose this as ``--checkpoint PATH`` / ``--resume PATH``:
the main branch in PATH, the derived runs beside it (:func:`sibling_path`: ``PATH.ramp.npz``,
``PATH.switched.npz``, ``PATH.curve.npz``, ``PATH.torus-N.npz``); ``--resume PATH`` reuses
the finished ones, continues the interrupted one and computes those not begun (a missing
derived file means "not begun"). Reading and checking the main checkpoint given on the command
line (errors naming ``--resume``) stays in :mod:`casfsi.commands.static`. Computations made of
stages rather than one branch (``design``, the studies) use :class:`casfsi.stages.StageCache`.
"""
from __future__ import annotations

import dataclasses
import os
from pathlib import Path

from .core import continue_branch, next_step_size, resume_branch

__all__ = ["Checkpointing", "continue_checkpointed", "run_checkpointed", "sibling_path"]


def sibling_path(path, tag: str) -> str:
    """The checkpoint of a run derived from the one saved in ``path``: ``ck.npz`` →
    ``ck.TAG.npz`` (tags: ``ramp``, ``switched``, ``curve``, ``torus-1``, ...)."""
    p = Path(path)
    stem = p.name[:-4] if p.name.endswith(".npz") else p.name
    return os.fspath(p.with_name(f"{stem}.{tag}.npz"))


@dataclasses.dataclass(frozen=True)
class Checkpointing:
    """Where a continuation saves its chunks and from where it resumes.

    path : str or None, file the branch is saved to every ``every`` steps and at the end
        (None: not saved)
    every : int, steps per chunk
    resume : str, Branch or None, a checkpoint to continue; a path that does not exist means
        "not started yet" (the run starts from its beginning), so that one ``--resume`` can
        name the checkpoints of all the runs of a command, finished, interrupted or not begun
    """
    path: str | None = None
    every: int = 10
    resume: object = None

    def sibling(self, tag: str) -> "Checkpointing":
        """The same checkpointing for a derived run (:func:`sibling_path` of both paths)."""
        return Checkpointing(None if self.path is None else sibling_path(self.path, tag),
                             self.every, None if self.resume is None or not isinstance(
                                 self.resume, (str, os.PathLike))
                             else sibling_path(self.resume, tag))

    def load(self, problem):
        """The branch to resume (``problem`` attached), None when there is none yet.

        Raises ValueError (naming the file) for an unreadable checkpoint or one of another
        run (continuation parameter, System hash or number of unknowns differ)."""
        from .branch import Branch
        saved = self.resume
        if saved is None or (isinstance(saved, (str, os.PathLike)) and not os.path.exists(saved)):
            return None
        where = saved if isinstance(saved, (str, os.PathLike)) else "the resumed branch"
        if not isinstance(saved, Branch):
            try:
                saved = Branch.load(saved)
            except (OSError, KeyError, TypeError, ValueError) as err:
                raise ValueError(f"checkpoint {where}: not readable ({err})") from None
        system = problem.system
        if saved.param != problem.param or saved.system_hash != str(system.hash) \
                or not saved.points or saved.points[0].u.size != problem.n:
            raise ValueError(f"checkpoint {where}: a branch of another run (parameter "
                             f"{saved.param}, System hash {saved.system_hash}, expected "
                             f"{problem.param}, {system.hash}, {problem.n} unknowns)")
        saved.problem = problem
        return saved


def run_checkpointed(checkpointing, problem, u0, lam0, settings, tangent=None):
    """``continue_branch(problem, u0, lam0, settings, tangent=tangent)`` when
    ``checkpointing`` is None, else :func:`continue_checkpointed` with its path, chunk size and
    resumed branch (:meth:`Checkpointing.load`). The one call the library's continuations
    (switched branches, two-parameter curves, tori, the amplitude ramp) make to be resumable."""
    if checkpointing is None:
        return continue_branch(problem, u0, lam0, settings, tangent=tangent)
    return continue_checkpointed(problem, u0, lam0, settings, checkpoint=checkpointing.path,
                                 every=checkpointing.every,
                                 resume=checkpointing.load(problem), tangent=tangent)


def continue_checkpointed(problem, x0, lam0, settings, *, checkpoint=None, every=10,
                          resume=None, first=None, tangent=None):
    """``continue_branch(problem, x0, lam0, settings)``, checkpointed and resumable.

    The run goes in chunks of ``every`` steps: after each, the whole branch is saved to
    ``checkpoint`` (a path, atomically, status ``"checkpoint"``) and the next chunk restarts
    from its last point with the step the run would have taken
    (:func:`casfsi.continuation.core.next_step_size`). ``resume`` (a branch read from such a
    checkpoint, with its ``problem`` attached) skips the chunks already done, so an
    interrupted and resumed run computes exactly what the uninterrupted run with the same
    options computes. A resumed finished branch is returned as it is. ``first``: an already
    computed first chunk (``frc``: the start of its frequency response). The final branch (its
    status, the settings of the run, the steps of all chunks) is saved to ``checkpoint`` too.
    ``tangent``: the first chunk's initial direction (as in ``continue_branch``). The state a
    problem carries from point to point (:data:`RESTART_STATE`: borders of curves, phase
    reference of tori) is saved with each checkpoint and restored into the freshly built
    problem of a resumed run, so that it continues exactly as the uninterrupted one. Chunk
    restarts cost one extra point evaluation per ``every`` steps; a closed loop is detected
    within one chunk only.
    """
    plain = dataclasses.replace(settings, checkpoint=None)
    branch, total = resume, None
    if branch is not None:
        _restore_state(branch, problem)
        if branch.status != "checkpoint":
            return branch
        total = int(branch.timing.get("steps") or 0)
    else:
        branch = first if first is not None else continue_branch(
            problem, x0, lam0, dataclasses.replace(plain, max_steps=min(every,
                                                                       settings.max_steps)),
            tangent=tangent)
        total = int(branch.timing.get("steps") or 0)
    while branch.status == "max_steps" or branch.status == "checkpoint":
        if total >= settings.max_steps:
            branch.status, branch.message = "max_steps", f"reached max_steps={settings.max_steps}"
            break
        if checkpoint is not None and branch.status == "max_steps":
            _save_as(branch, problem, checkpoint, "checkpoint",
                     f"checkpoint after {total} steps (run in progress)", total)
        ds = next_step_size(branch, problem, settings)
        _forget_evaluations(problem)
        new = resume_branch(branch, settings=dataclasses.replace(plain, ds=ds), problem=problem,
                            max_steps=min(every, settings.max_steps - total))
        total += int(new.timing.get("steps") or 0)
        branch = new
    branch.settings = settings
    branch.timing = {**branch.timing, "steps": total}
    if checkpoint is not None:
        _with_state(branch, problem).save(checkpoint)
    return branch


def _save_as(branch, problem, path, status, message, steps):
    """Save a copy of ``branch`` with ``status``, ``message``, ``steps`` and the problem's
    restart state to ``path``."""
    _with_state(branch, problem, status=status, message=message,
                timing={**branch.timing, "steps": steps}).save(path)


#: Attributes in which problems carry state from one accepted point to the next: the borders
#: of two-parameter curves (``b``, ``c``; ``B``, ``C`` for equilibria) and their chosen pair of
#: equations (``_pair``, ``pair``), the phase reference of a torus (``_ref``, ``_g``). They are
#: saved with every checkpoint (in the problem description, key ``"restart_state"``) and
#: restored into the problem a resumed run builds afresh.
RESTART_STATE = ("b", "c", "B", "C", "_pair", "pair", "_ref", "_g")  # B: also a torus basis


def _with_state(branch, problem, **changes):
    """A copy of ``branch`` (``changes`` applied) whose problem description holds the
    problem's :data:`RESTART_STATE`, for saving."""
    state = {name: getattr(problem, name) for name in RESTART_STATE if hasattr(problem, name)}
    desc = {**(branch.problem_description or {}), "restart_state": state}
    return dataclasses.replace(branch, problem_description=desc, **changes)


def _forget_evaluations(problem) -> None:
    """Drop the problem's memo of its last evaluation (``_cache``) at a chunk restart, as a
    resumed run starts without it: a memo keyed by (u, λ) alone can be stale there (a torus'
    residual at the last point was memoized before its phase reference moved to it)."""
    if getattr(problem, "_cache", None) is not None:
        problem._cache = None


def _restore_state(branch, problem) -> None:
    """Move a saved :data:`RESTART_STATE` from ``branch``'s description into ``problem``."""
    desc = dict(branch.problem_description or {})
    state = desc.pop("restart_state", None) or {}
    branch.problem_description = desc
    for name, value in state.items():
        if hasattr(problem, name):
            setattr(problem, name, value)
    _forget_evaluations(problem)
