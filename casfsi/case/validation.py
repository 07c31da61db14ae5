"""Case validation primitives: the errors, the warnings and the table reader every section uses.

Bad input raises :class:`CaseError` naming the dotted key and the reason; unknown keys are
rejected with the list of valid ones (:class:`Table`).
"""
from __future__ import annotations

import math
from typing import Mapping


class CaseError(ValueError):
    """Invalid case input; the message starts with the dotted key (``"structure.h: ..."``)."""


class CaseWarning(UserWarning):
    """A valid but physically implausible case input (see :func:`plausibility_warnings`);
    the message starts with the dotted key and says which range it leaves."""


MISSING = object()
FIELDS = ("u", "v", "w")
FAMILIES = ("c", "s")
COEFF_KEYS = ("flow.a_v", "flow.b_v", "pressure.a_p", "pressure.b_p")


# ====================================================================== small validators
def fail(key: str, reason: str):
    raise CaseError(f"{key}: {reason}")


def positive(key, value):
    if not (is_number(value) and value > 0.0):
        fail(key, f"must be > 0, got {value!r}")
    if not math.isfinite(value):
        fail(key, f"must be finite, got {value!r}")


def nonneg(key, value):
    if not (is_number(value) and value >= 0.0):
        fail(key, f"must be >= 0, got {value!r}")
    if not math.isfinite(value):
        fail(key, f"must be finite, got {value!r}")


def freeze_floats(obj, *names):
    """Store the sequences ``names`` of a frozen dataclass as tuples of float."""
    for name in names:
        object.__setattr__(obj, name, tuple(float(v) for v in getattr(obj, name)))


def one_of(key, value, choices):
    if value not in choices:
        fail(key, f"must be one of {list(choices)}, got {value!r}")


def is_number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


class Table:
    """A TOML table being read: typed getters; unknown keys rejected listing the valid ones."""

    def __init__(self, data, path: str, valid):
        if not isinstance(data, Mapping):
            fail(path, f"must be a table, got {type(data).__name__}")
        self.data, self.path = data, path
        unknown = [k for k in data if k not in valid]
        if unknown:
            where = path or "top level"
            raise CaseError(f"{join_key(path, unknown[0])}: unknown key in {where}; "
                            f"valid: {sorted(valid)}")

    def key(self, k):
        return join_key(self.path, k)

    def has(self, k):
        return k in self.data

    def raw(self, k, default=MISSING):
        if k in self.data:
            return self.data[k]
        if default is MISSING:
            fail(self.key(k), "missing (required)")
        return default

    def number(self, k, default=MISSING):
        if k not in self.data:
            return self.raw(k, default)
        v = self.data[k]
        if not is_number(v):
            fail(self.key(k), f"must be a number, got {v!r}")
        v = float(v)
        if not math.isfinite(v):
            fail(self.key(k), f"must be finite, got {v!r}")
        return v

    def string(self, k, choices, default=MISSING):
        v = self.raw(k, default)
        one_of(self.key(k), v, choices)
        return v

    def boolean(self, k, default=MISSING):
        v = self.raw(k, default)
        if not isinstance(v, bool):
            fail(self.key(k), f"must be true or false, got {v!r}")
        return v

    def numbers(self, k):
        v = self.raw(k, [])
        if not isinstance(v, (list, tuple)) or not all(is_number(x) for x in v):
            fail(self.key(k), f"must be a list of numbers, got {v!r}")
        if not all(math.isfinite(x) for x in v):
            fail(self.key(k), f"must be finite, got {v!r}")
        return tuple(float(x) for x in v)


def join_key(path, k):
    return f"{path}.{k}" if path else str(k)
