"""Atomic file creation: readers see the old file or the complete new one, never a partial one.

:func:`atomic_write` is the one mechanism behind the checkpoint and cache writers (continuation
branches, sweep items, compiled libraries and their integrity records): the content is written
to a temporary file in the target's folder, which is then renamed over the target with
``os.replace`` (atomic on one file system). An interrupted or failed write (Ctrl-C, a full
disk, an exception in ``write``) leaves the previous file untouched and removes the temporary.
It also writes JSON files (:func:`write_json`: numpy-safe, strict, the target's permissions
kept; the commands' ``casfsi.commands.common.write_json`` adds the checks of the target the
command line reports as errors) and the ``.npz`` files of
:class:`casfsi.dynamics.trajectory.Trajectory` and :class:`casfsi.dynamics.poincare.Diagram`.
"""
from __future__ import annotations

import json
import os
import stat
import tempfile
from pathlib import Path
from typing import Callable


def atomic_write(path, write: Callable[[Path], None], *, suffix: str = ".tmp") -> Path:
    """Create ``path`` atomically from ``write(tmp)``, which fills the temporary file ``tmp``.

    A symlink is followed and the file it names is replaced (the link stays); a target that
    is a directory, device, FIFO or socket is never replaced (``IsADirectoryError`` /
    ``FileExistsError``, before ``write`` runs).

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
    path = _regular_target(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=suffix, dir=path.parent)
    os.close(fd)
    try:
        write(Path(tmp))
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    return path


def _regular_target(path) -> Path:
    """The file an atomic write replaces: ``path`` with symlinks resolved; an existing
    directory, device, FIFO or socket there is an error (never replaced)."""
    target = Path(os.path.realpath(path))
    if target.is_dir():
        raise IsADirectoryError(f"{path}: is a directory; not replaced")
    if os.path.lexists(target) and not stat.S_ISREG(os.stat(target).st_mode):
        raise FileExistsError(f"{path}: exists and is not a regular file (device, FIFO or "
                              f"socket); not replaced")
    return target


def atomic_write_text(path, text: str) -> Path:
    """Create the text file ``path`` (UTF-8) atomically."""
    return atomic_write(path, lambda tmp: tmp.write_text(text, encoding="utf-8"))


def write_json(path, obj) -> Path:
    """Write ``obj`` as JSON (numpy-safe by :func:`casfsi.jsonutil.to_jsonable`, strict:
    NaN/inf written as null, indent 2) atomically; returns ``path``.

    A symlink is followed and the file it names is replaced (the link stays); a target that is
    a directory, device, FIFO or socket is never replaced (``IsADirectoryError`` /
    ``FileExistsError``). A replaced file keeps its permissions; a new one gets 0o666 minus the
    umask, as ``open`` would. The folder must exist."""
    from .jsonutil import to_jsonable
    target = _regular_target(path)
    text = json.dumps(to_jsonable(obj), indent=2, allow_nan=False)
    mode = (stat.S_IMODE(os.stat(target).st_mode) if target.exists()
            else 0o666 & ~_umask())

    def write(tmp: Path) -> None:
        with open(tmp, "w") as fh:
            fh.write(text + "\n")
        os.chmod(tmp, mode)

    atomic_write(target, write)
    return Path(path)


def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask
