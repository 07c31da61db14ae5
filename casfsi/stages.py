"""Stage cache: the finished stages of a long computation, stored so that a rerun skips them.

A study or a command (``casfsi design``) is a sequence of named stages; ``stages.run(name,
compute)`` returns the stored result of ``name`` when the cache was opened with ``resume``
and holds it for the same settings, else calls ``compute()`` and stores what it returns,
atomically, before going on. An interrupted run (Ctrl-C, a kill) rerun with ``--resume``
therefore recomputes only the stage that was interrupted and those after it; since stages
are deterministic functions of the settings and of the earlier stages (stored exactly), the
result equals that of the uninterrupted run.

Storage, in ``directory`` (no pickle anywhere: a cache folder from elsewhere cannot run code):
``NAME.npz`` holds the result's arrays and a JSON header with the settings' key (the
format of the sweep checkpoints, :class:`casfsi.dynamics.sweep.CheckpointStore`); a
:class:`casfsi.continuation.branch.Branch` result goes to ``NAME.branch.npz``
(:meth:`Branch.save`). A result may hold arrays, numbers (NaN/inf, complex), strings, None,
lists, tuples, dicts and Branches (at any depth: each in its own ``NAME[.K].branch.npz``,
loaded without a live problem); another result is used but not stored (with a message).
The key is a SHA-256 hash of the settings (any JSON-able value: dict, dataclass, list); a
stored stage of other settings is recomputed, with a message saying so.
"""
from __future__ import annotations

import dataclasses
import hashlib
import json
import sys
from pathlib import Path

__all__ = ["StageCache", "settings_key"]


def settings_key(settings) -> str:
    """24 hex digits of SHA-256 of ``settings`` as canonical JSON (dataclasses as dicts,
    enums by value, other objects by ``str``)."""
    def plain(obj):
        if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
            return plain(dataclasses.asdict(obj))
        if isinstance(obj, dict):
            return {str(k): plain(v) for k, v in obj.items()}
        if isinstance(obj, (list, tuple, set, frozenset)):
            items = [plain(v) for v in obj]
            return sorted(items, key=repr) if isinstance(obj, (set, frozenset)) else items
        if hasattr(obj, "value") and hasattr(type(obj), "__members__"):
            return plain(obj.value)
        if hasattr(obj, "tolist"):
            return plain(obj.tolist())
        if obj is None or isinstance(obj, (bool, int, str)):
            return obj
        if isinstance(obj, float):
            return repr(obj)
        return str(obj)
    text = json.dumps(plain(settings), sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:24]


class StageCache:
    """Named stages stored in ``directory`` under the key of ``settings``.

    Parameters
    ----------
    directory : folder of the stage files (created)
    settings : what the stages depend on (study settings, command options): its
        :func:`settings_key` keys every stored stage
    resume : read stored stages (``--resume``); False: compute every stage and store it
        (replacing what is there)
    log : callable taking a message (default: print to stderr)
    """

    def __init__(self, directory, settings, *, resume: bool = False, log=None):
        self.dir = Path(directory)
        self.key = settings_key(settings)
        self.resume = bool(resume)
        self.log = log or (lambda msg: print(msg, file=sys.stderr, flush=True))
        self.loaded: list = []      # names of the stages read from the cache
        self.computed: list = []    # names of the stages computed by this run

    def path(self, name: str) -> Path:
        return self.dir / f"{_safe(name)}.npz"

    def run(self, name: str, compute):
        """The stored result of stage ``name`` (with ``resume``, same settings), else
        ``compute()``, stored before it is returned."""
        hit, result = self._load(name)
        if hit:
            self.loaded.append(name)
            self.log(f"stage {name}: loaded from {self.path(name)} (--resume)")
            return result
        result = compute()
        self._save(name, result)
        self.computed.append(name)
        return result

    # ------------------------------------------------------------------ storage
    def _load(self, name):
        from .dynamics.sweep import CheckpointError, read_checkpoint
        path = self.path(name)
        if not self.resume or not path.exists():
            return False, None
        try:
            header, result = read_checkpoint(path)
        except CheckpointError as err:
            self.log(f"stage {name}: {path} not usable ({err}); recomputed")
            return False, None
        if header.get("key") != _file(path, self.key).key(name):
            self.log(f"stage {name}: {path} was stored for other settings; recomputed (use "
                     f"another folder to keep both)")
            return False, None
        try:
            result = _restore_branches(result, self.dir)
        except Exception as err:    # any damage (zip, npy, JSON, a missing file): recompute
            self.log(f"stage {name}: its branch file is not readable ({type(err).__name__}: "
                     f"{err}); recomputed")
            return False, None
        return True, result

    def _save(self, name, result) -> None:
        self.dir.mkdir(parents=True, exist_ok=True)
        try:
            stored = _store_branches(result, self.dir, _safe(name))
        except TypeError as err:
            self.log(f"stage {name}: not stored ({err}); a resumed run computes it again")
            return
        try:
            _file(self.path(name), self.key).save(0, name, stored)
        except TypeError as err:     # e.g. a live object in the result: computed, not stored
            self.log(f"stage {name}: not stored ({err}); a resumed run computes it again")


def _store_branches(result, directory: Path, stem: str):
    """``result`` with every :class:`Branch` in it (at any depth of dicts, lists, tuples)
    saved to its own file (``STEM.branch.npz`` at the top level, ``STEM.K.branch.npz`` the
    K-th nested one) and replaced by ``{"__branch__": file name}``; the branch files are
    written before the stage file, so a stage file always finds its branches."""
    from .continuation.branch import Branch
    if isinstance(result, Branch):
        result.save(directory / f"{stem}.branch.npz")
        return {"__branch__": f"{stem}.branch.npz"}
    count = [0]

    def store(obj):
        if not isinstance(obj, Branch):
            return _DESCEND
        file = f"{stem}.{count[0]}.branch.npz"
        count[0] += 1
        obj.save(directory / file)
        return {"__branch__": file}
    return _map_tree(result, store)


def _restore_branches(stored, directory: Path):
    """The inverse of :func:`_store_branches`: the markers replaced by the loaded branches
    (without a live problem: :meth:`Branch.load` with ``system=`` rebuilds one)."""
    from .continuation.branch import Branch

    def load(obj):
        if not (isinstance(obj, dict) and set(obj) == {"__branch__"}
                and isinstance(obj["__branch__"], str)):
            return _DESCEND
        file = obj["__branch__"]
        if Path(file).name != file:
            raise ValueError(f"branch file {file!r} outside the stage folder")
        return Branch.load(directory / file)
    return _map_tree(stored, load)


#: returned by the ``visit`` of :func:`_map_tree`: leave this node to the walk
_DESCEND = object()


def _map_tree(obj, visit):
    """``obj`` rebuilt through its dicts, tuples and lists (depth first, in order), each node
    replaced by ``visit(node)`` unless that returns :data:`_DESCEND` (then a container's items
    are mapped, any other node kept)."""
    out = visit(obj)
    if out is not _DESCEND:
        return out
    if isinstance(obj, dict):
        return {k: _map_tree(v, visit) for k, v in obj.items()}
    if isinstance(obj, tuple):
        return tuple(_map_tree(v, visit) for v in obj)
    if isinstance(obj, list):
        return [_map_tree(v, visit) for v in obj]
    return obj


def _safe(name: str) -> str:
    """A file-name form of a stage name (letters, digits, ``-_.``)."""
    out = "".join(ch if ch.isalnum() or ch in "-_." else "_" for ch in str(name))
    if not out or out.startswith("."):
        raise ValueError(f"stage name {name!r}: give letters or digits")
    return out


def _file(path: Path, key: str):
    """The sweep's checkpoint store (validated npz, no pickle) writing the one file ``path``;
    its key of a stage is SHA-256 of the settings' key and the stage name."""
    from .dynamics.sweep import CheckpointStore

    class _StageFile(CheckpointStore):
        def path(self, index: int) -> Path:
            return path

    return _StageFile(path.parent, None, tag=key)
