"""Checkpoint files of sweeps and brute-force diagrams: one ``.npz`` data file per item.

:class:`CheckpointStore` writes each finished item atomically to ``step_NNNNNN.npz`` (arrays
plus a JSON header, keyed by a hash of the job and the item) and loads the matching ones on a
restart; never a pickle. Used by :func:`casfsi.dynamics.sweep.run_sweep` and
:func:`casfsi.dynamics.poincare.bifurcation_diagram` (which registers its ``Diagram``).
"""
from __future__ import annotations

import dataclasses
import hashlib
import json
import pickle
import warnings
from pathlib import Path

import numpy as np

from ..atomic import atomic_write

__all__ = ["CHECKPOINT_FORMAT", "CHECKPOINT_VERSION", "CheckpointError", "CheckpointStore",
           "read_checkpoint", "register_result_class"]


#: Identifies a sweep checkpoint file (``step_NNNNNN.npz``) and the version of its layout.
CHECKPOINT_FORMAT = "casfsi-sweep-checkpoint"
CHECKPOINT_VERSION = 1


class CheckpointError(ValueError):
    """A checkpoint file that is not a valid casfsi sweep checkpoint (it is not used)."""


class CheckpointStore:
    """One data file per finished item in ``directory``, keyed by (job, item) hash.

    Each file ``step_NNNNNN.npz`` holds the arrays of the result and a JSON header (format,
    version, key, index and the result's structure); it is read with ``allow_pickle=False``,
    so a file from an untrusted (shared) folder can never run code: the header is validated,
    and a file with another key, a damaged or unknown layout is recomputed. Results may hold
    arrays, numbers (NaN/inf and complex included), strings, None, lists, tuples, dicts and
    :class:`casfsi.dynamics.poincare.Diagram`. Pickle checkpoints of older casfsi versions
    (``step_NNNNNN.pkl``) are refused with a warning (not loaded) and recomputed.
    """

    def __init__(self, directory, job, tag=None):
        self.dir = Path(directory)
        self.dir.mkdir(parents=True, exist_ok=True)
        # pickle.dumps only serialises our own job for the key: nothing is ever unpickled
        self._job = tag.encode() if tag is not None else pickle.dumps(job, protocol=4)
        self._refused_pickles = False

    def key(self, item) -> str:
        return hashlib.sha256(self._job + pickle.dumps(item, protocol=4)).hexdigest()[:24]

    def path(self, index: int) -> Path:
        return self.dir / f"step_{index:06d}.npz"

    def load(self, index: int, item):
        """(True, result) when a valid checkpoint of this (job, item) exists, else (False, None)
        (a damaged or foreign file gets a one-line warning and is recomputed)."""
        path = self.path(index)
        if not path.exists():
            self._refuse_pickle(index)
            return False, None
        try:
            header, result = read_checkpoint(path)
        except CheckpointError as err:
            warnings.warn(f"casfsi: checkpoint {path} ignored ({err}); recomputing",
                          RuntimeWarning, stacklevel=2)
            return False, None
        if header["key"] != self.key(item) or header["index"] != index:
            return False, None
        return True, result

    def _refuse_pickle(self, index: int) -> None:
        old = self.dir / f"step_{index:06d}.pkl"
        if old.exists() and not self._refused_pickles:
            self._refused_pickles = True
            warnings.warn(f"casfsi: {self.dir} holds pickle checkpoints of an older casfsi "
                          f"(e.g. {old.name}): not loaded (unpickling can run arbitrary code); "
                          f"the items are recomputed and stored as .npz", RuntimeWarning,
                          stacklevel=3)

    def save(self, index: int, item, result) -> None:
        arrays: dict = {}
        header = {"format": CHECKPOINT_FORMAT, "version": CHECKPOINT_VERSION,
                  "key": self.key(item), "index": int(index),
                  "result": _encode(result, arrays)}
        text = np.array(json.dumps(header, allow_nan=False))
        atomic_write(self.path(index), lambda tmp: np.savez(tmp, __header__=text, **arrays),
                     suffix=".tmp.npz")


def read_checkpoint(path) -> tuple[dict, object]:
    """(header, result) of a checkpoint file; :class:`CheckpointError` when it is not a valid
    one. Never unpickles (``allow_pickle=False``)."""
    try:
        with np.load(path, allow_pickle=False) as data:
            if "__header__" not in data.files:
                raise CheckpointError("no JSON header")
            header = json.loads(str(data["__header__"]))
            arrays = {k: data[k] for k in data.files if k != "__header__"}
    except CheckpointError:
        raise
    except Exception as err:   # zip, npy or JSON damage, object arrays refused, ...
        raise CheckpointError(f"unreadable: {type(err).__name__}: {err}") from None
    if not isinstance(header, dict) or header.get("format") != CHECKPOINT_FORMAT:
        raise CheckpointError("not a casfsi sweep checkpoint")
    if header.get("version") != CHECKPOINT_VERSION:
        raise CheckpointError(f"layout version {header.get('version')!r}, expected "
                              f"{CHECKPOINT_VERSION}")
    if not isinstance(header.get("key"), str) or not isinstance(header.get("index"), int):
        raise CheckpointError("header without key or index")
    return header, _decode(header.get("result"), arrays)


# Arrays go to the npz file under keys "a<k>"; the JSON header keeps the structure with tagged
# objects (JSON floats round-trip exactly; NaN/inf are tagged strings).
def _encode(obj, arrays: dict):
    if isinstance(obj, np.ndarray):
        if obj.dtype.hasobject:
            raise TypeError("checkpoint: object arrays cannot be stored")
        key = f"a{len(arrays)}"
        arrays[key] = obj
        return {"__array__": key}
    if isinstance(obj, _dataclasses()):
        return {"__dataclass__": type(obj).__name__,
                "fields": {f.name: _encode(getattr(obj, f.name), arrays)
                           for f in dataclasses.fields(obj)}}
    if isinstance(obj, dict):
        return {"__dict__": [[_encode(k, arrays), _encode(v, arrays)] for k, v in obj.items()]}
    if isinstance(obj, tuple):
        return {"__tuple__": [_encode(v, arrays) for v in obj]}
    if isinstance(obj, list):
        return [_encode(v, arrays) for v in obj]
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (int, np.integer)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        return float(obj) if np.isfinite(obj) else {"__float__": repr(float(obj))}
    if isinstance(obj, (complex, np.complexfloating)):
        return {"__complex__": [_encode(float(obj.real), arrays),
                                _encode(float(obj.imag), arrays)]}
    if obj is None or isinstance(obj, str):
        return obj
    raise TypeError(f"checkpoint: cannot store {type(obj).__name__} ({obj!r:.60})")


def _decode(obj, arrays: dict):
    if isinstance(obj, list):
        return [_decode(v, arrays) for v in obj]
    if obj is None or isinstance(obj, (bool, int, float, str)):
        return obj
    if not isinstance(obj, dict) or len(obj) not in (1, 2):
        raise CheckpointError(f"unexpected {type(obj).__name__} in the header")
    tag, value = next(iter(obj.items()))
    try:
        if tag == "__array__":
            return arrays[value]
        if tag == "__float__":
            if value not in ("nan", "inf", "-inf"):
                raise ValueError(value)
            return float(value)
        if tag == "__complex__":
            re, im = (_decode(v, arrays) for v in value)
            return complex(re, im)
        if tag == "__tuple__":
            return tuple(_decode(v, arrays) for v in value)
        if tag == "__dict__":
            return {_decode(k, arrays): _decode(v, arrays) for k, v in value}
        if tag == "__dataclass__":
            cls = _RESULT_CLASSES[value]
            fields = {str(k): _decode(v, arrays) for k, v in obj["fields"].items()}
            return cls(**fields)
    except CheckpointError:
        raise
    except Exception as err:
        raise CheckpointError(f"bad {tag} entry: {type(err).__name__}: {err}") from None
    raise CheckpointError(f"unknown tag {tag!r} in the header")


#: The result classes a checkpoint may hold (data only: rebuilt from their fields), by name;
#: a module whose results are checkpointed registers them (:func:`register_result_class`).
_RESULT_CLASSES: dict = {}


def register_result_class(cls: type) -> type:
    """Let checkpoints hold instances of the dataclass ``cls`` (e.g. the brute-force
    :class:`casfsi.dynamics.poincare.Diagram`); returns ``cls`` (usable as a decorator)."""
    if not dataclasses.is_dataclass(cls):
        raise TypeError(f"register_result_class: {cls!r} is not a dataclass")
    _RESULT_CLASSES[cls.__name__] = cls
    return cls


def _dataclasses() -> tuple:
    """The registered result classes."""
    return tuple(_RESULT_CLASSES.values())
