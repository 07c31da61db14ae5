"""Checkpointed, resumable continuation: a branch computed in chunks, saved after each.

:func:`continue_checkpointed` runs :func:`casfsi.continuation.core.continue_branch` in chunks
of ``every`` steps; after each chunk the whole branch is saved (atomically, by
:meth:`casfsi.continuation.branch.Branch.save`) with status ``"checkpoint"``, and the next chunk
restarts from its last point with the step the uninterrupted run would take
(:func:`casfsi.continuation.core.next_step_size`). A run interrupted (Ctrl-C, a kill) and
resumed from its checkpoint therefore gives the branch of the uninterrupted run. The commands
``static`` and ``frc`` expose it as ``--checkpoint PATH`` / ``--resume PATH``; reading and
checking a checkpoint given on the command line (errors naming ``--resume``) stays in
:mod:`casfsi.commands.static`.
"""
from __future__ import annotations

import dataclasses

from .core import continue_branch, next_step_size, resume_branch

__all__ = ["continue_checkpointed"]


def continue_checkpointed(problem, x0, lam0, settings, *, checkpoint=None, every=10,
                          resume=None, first=None):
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
    Chunk restarts cost one extra point evaluation per ``every`` steps; a closed loop is
    detected within one chunk only.
    """
    plain = dataclasses.replace(settings, checkpoint=None)
    branch, total = resume, None
    if branch is not None:
        if branch.status != "checkpoint":
            return branch
        total = int(branch.timing.get("steps") or 0)
    else:
        branch = first if first is not None else continue_branch(
            problem, x0, lam0, dataclasses.replace(plain, max_steps=min(every,
                                                                       settings.max_steps)))
        total = int(branch.timing.get("steps") or 0)
    while branch.status == "max_steps" or branch.status == "checkpoint":
        if total >= settings.max_steps:
            branch.status, branch.message = "max_steps", f"reached max_steps={settings.max_steps}"
            break
        if checkpoint is not None and branch.status == "max_steps":
            _save_as(branch, checkpoint, "checkpoint",
                     f"checkpoint after {total} steps (run in progress)", total)
        ds = next_step_size(branch, problem, settings)
        new = resume_branch(branch, settings=dataclasses.replace(plain, ds=ds), problem=problem,
                            max_steps=min(every, settings.max_steps - total))
        total += int(new.timing.get("steps") or 0)
        branch = new
    branch.settings = settings
    branch.timing = {**branch.timing, "steps": total}
    if checkpoint is not None:
        branch.save(checkpoint)
    return branch


def _save_as(branch, path, status, message, steps):
    """Save a copy of ``branch`` with ``status``, ``message`` and ``steps`` to ``path``."""
    saved = dataclasses.replace(branch, status=status, message=message,
                                timing={**branch.timing, "steps": steps})
    saved.save(path)
