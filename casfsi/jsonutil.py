"""The one JSON cleaner: Python and numpy objects turned into plain JSON types.

:func:`to_jsonable` serves the JSON summaries of the commands (strict JSON: NaN and ±inf
written as ``null``) and the JSON metadata of the library's ``.npz`` and ``.json`` files
(``keep_nonfinite=True``: NaN and ±inf stay floats, which ``json`` writes as ``NaN`` /
``Infinity`` and reads back, so a saved setting such as ``max_step = inf`` round-trips).
"""
from __future__ import annotations

import dataclasses
import enum
import math
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["to_jsonable"]


def to_jsonable(obj: Any, *, keep_nonfinite: bool = False, strict: bool = True):
    """Convert numpy scalars/arrays, complex numbers ([re, im]), enums (their value), paths,
    dataclasses, objects with a ``summary()`` method, tuples and sets into JSON types.

    Dict keys become ``str(key)`` (an enum key its value's text: ``PointKind.LP`` -> "LP").
    Non-finite floats become None, unless ``keep_nonfinite`` (then they stay floats: lossless
    with ``json.dumps``' default ``allow_nan=True``). Any other type is a TypeError naming
    it, unless ``strict=False`` (then it is returned as it is, for the caller's own encoder:
    :func:`casfsi.continuation.branch.json_clean`).

    >>> to_jsonable({"a": np.float64(1.5), "z": 1 + 2j, "v": np.arange(2), "x": float("nan")})
    {'a': 1.5, 'z': [1.0, 2.0], 'v': [0, 1], 'x': None}
    >>> to_jsonable({"max_step": np.inf}, keep_nonfinite=True)
    {'max_step': inf}
    """
    def clean(o):
        if isinstance(o, dict):
            return {str(k.value if isinstance(k, enum.Enum) else k): clean(v)
                    for k, v in o.items()}
        if isinstance(o, (list, tuple, set, frozenset)):
            return [clean(v) for v in o]
        if isinstance(o, np.ndarray):
            return clean(o.tolist())
        if isinstance(o, enum.Enum):
            return clean(o.value)
        if isinstance(o, (bool, np.bool_)):
            return bool(o)
        if isinstance(o, (int, np.integer)):
            return int(o)
        if isinstance(o, (float, np.floating)):
            f = float(o)
            return f if keep_nonfinite or math.isfinite(f) else None
        if isinstance(o, (complex, np.complexfloating)):
            return [clean(o.real), clean(o.imag)]
        if isinstance(o, Path):
            return str(o)
        if dataclasses.is_dataclass(o) and not isinstance(o, type):
            return clean(dataclasses.asdict(o))
        if hasattr(o, "summary") and callable(o.summary):
            return clean(o.summary())
        if o is None or isinstance(o, str):
            return o
        if not strict:
            return o
        raise TypeError(f"cannot write {type(o).__name__} to JSON")

    return clean(obj)
