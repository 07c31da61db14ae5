"""Loading case files: packaged cases by name, paths, the encoding check, TOML parsing."""
from __future__ import annotations

import codecs
import tomllib
from importlib import resources
from pathlib import Path
from typing import Any, Mapping

from .core import Case, case_from_dict
from .validation import fail


def _packaged_dir():
    return resources.files("casfsi").joinpath("cases")


def list_cases() -> tuple[str, ...]:
    """Names of the packaged reference cases (``"plate-pulsatile"``, ...), sorted.

    >>> "plate-pulsatile" in list_cases()
    True
    """
    return tuple(sorted(p.name[:-5].replace("_", "-") for p in _packaged_dir().iterdir()
                        if p.name.endswith(".toml")))


def case_path(path_or_name: str | Path) -> Path:
    """Path of a case: an existing file, or a packaged case by name (``-`` or ``_``)."""
    p = Path(path_or_name)
    if p.is_file():
        return p
    if p.suffix == ".toml" or p.parent != Path("."):
        fail("case", f"file not found: {str(path_or_name)!r}")
    stem = str(path_or_name).replace("-", "_")
    packaged = _packaged_dir().joinpath(f"{stem}.toml")
    if not packaged.is_file():
        fail("case", f"unknown case {str(path_or_name)!r}: not a file nor a packaged case; "
                      f"packaged: {list(list_cases())}")
    return Path(str(packaged))


def load_case(path_or_name: str | Path | Case, overrides: Mapping[str, Any] | None = None) -> Case:
    """Load and validate a case file (path) or a packaged case (name), then apply overrides.

    Parameters
    ----------
    path_or_name : path of a TOML file, packaged name (``"plate-pulsatile"`` or
        ``"plate_pulsatile"``), or a Case (returned with the overrides applied)
    overrides : dotted key -> value, as in :meth:`Case.with_overrides`

    Raises
    ------
    CaseError
        with the dotted key and the reason, for any invalid input.

    >>> load_case("dacron-modal").basis.size
    22
    """
    if isinstance(path_or_name, Case):
        return path_or_name.with_overrides(overrides)
    path = case_path(path_or_name)
    try:
        data = Path(path).read_bytes()
    except OSError as err:
        fail("case", f"{path}: cannot read: {err.strerror}")
    text = _decode(data, path)
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        fail("case", f"{path}: invalid TOML: {err}")
    except (ValueError, RecursionError) as err:  # a >4300-digit integer, nesting too deep
        fail("case", f"{path}: invalid TOML: {type(err).__name__}: {err}")
    return case_from_dict(raw, str(path)).with_overrides(overrides)


_BOMS = ((codecs.BOM_UTF32_LE, "UTF-32"), (codecs.BOM_UTF32_BE, "UTF-32"),
         (codecs.BOM_UTF16_LE, "UTF-16"), (codecs.BOM_UTF16_BE, "UTF-16"))


def _decode(data: bytes, path) -> str:
    """The text of a case file: UTF-8 (a leading UTF-8 byte-order mark is dropped); any other
    encoding is a CaseError saying how to fix it."""
    for bom, name in _BOMS:
        if data.startswith(bom):
            fail("case", f"{path}: the file is {name}-encoded; TOML files are UTF-8: save it "
                          f"as UTF-8")
    if data.startswith(codecs.BOM_UTF8):
        data = data[len(codecs.BOM_UTF8):]
    if b"\x00" in data:
        line = data[:data.index(b"\x00")].count(b"\n") + 1
        fail("case", f"{path}: not UTF-8 text (NUL bytes from line {line}: UTF-16 or UTF-32 "
                      f"without byte-order mark?); TOML files are UTF-8: save it as UTF-8")
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as err:
        line = data[:err.start].count(b"\n") + 1
        fail("case", f"{path}: not UTF-8 text (byte 0x{data[err.start]:02x} on line {line}); "
                      f"TOML files are UTF-8: save it as UTF-8")
