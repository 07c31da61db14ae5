"""Atomic file creation: readers see the old file or the complete new one, never a partial one.

:func:`atomic_write` is the one mechanism behind the checkpoint and cache writers (continuation
branches, sweep items, compiled libraries and their integrity records): the content is written
to a temporary file in the target's folder, which is then renamed over the target with
``os.replace`` (atomic on one file system). An interrupted or failed write (Ctrl-C, a full
disk, an exception in ``write``) leaves the previous file untouched and removes the temporary.
It also writes the JSON summaries of the commands (``casfsi.commands.common.write_json``,
which adds the checks of the target and keeps its permissions) and the ``.npz`` files of
:class:`casfsi.dynamics.trajectory.Trajectory` and :class:`casfsi.dynamics.poincare.Diagram`.
"""
from __future__ import annotations

import os
import tempfile
from pathlib import Path
from typing import Callable


def atomic_write(path, write: Callable[[Path], None], *, suffix: str = ".tmp") -> Path:
    """Create ``path`` atomically from ``write(tmp)``, which fills the temporary file ``tmp``.

    Parameters
    ----------
    path : target file; its folder must exist
    write : callable receiving the temporary path (in the same folder, ending in ``suffix``)
    suffix : ending of the temporary name (``".tmp.npz"`` for ``np.savez``, which would
        otherwise append ``.npz``)

    >>> import tempfile, pathlib
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> atomic_write(d / "a.txt", lambda tmp: tmp.write_text("ok")).read_text()
    'ok'
    """
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=suffix, dir=path.parent)
    os.close(fd)
    try:
        write(Path(tmp))
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    return path


def atomic_write_text(path, text: str) -> Path:
    """Create the text file ``path`` (UTF-8) atomically."""
    return atomic_write(path, lambda tmp: tmp.write_text(text, encoding="utf-8"))
