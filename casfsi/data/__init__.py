"""Data files packaged with casfsi, resolvable by name from any working directory.

``uta_inlet_flow.dat`` (one period of the upper-thoracic-aorta inflow of the Boileau et al. 2015
benchmark as distributed with openBF, Apache-2.0: time in s, flow rate in m³/s; the stand-in of
docs/physics.md §10), ``standin_waveform.json`` (its fitted coefficients) and
``dacron_modal_measured.toml`` (the measured modes of thesis ch. 7); provenance in
``casfsi/data/README.md``.

>>> data_path("uta_inlet_flow").name
'uta_inlet_flow.dat'
"""
from __future__ import annotations

from importlib import resources
from pathlib import Path

from ..case import CaseError

_SKIP = {"__init__.py", "README.md"}


def _packaged():
    return [p for p in resources.files(__name__).iterdir()
            if p.is_file() and p.name not in _SKIP and not p.name.startswith(".")]


def list_data() -> tuple[str, ...]:
    """Names of the packaged data files (without suffix), sorted."""
    return tuple(sorted(p.name.rsplit(".", 1)[0] for p in _packaged()))


def data_path(path_or_name: str | Path) -> Path:
    """An existing file as given, else the packaged data file of that name (with or without its
    suffix, ``-`` or ``_``). Raises CaseError ``data: ...`` listing the packaged names."""
    p = Path(path_or_name)
    if p.is_file():
        return p
    wanted = p.name.replace("-", "_")
    for f in _packaged():
        if wanted in (f.name, f.name.rsplit(".", 1)[0]):
            return Path(str(f))
    raise CaseError(f"data: {str(path_or_name)!r} is not a file nor packaged data; "
                    f"packaged: {list(list_data())}")
