"""Helpers shared by the study modules: progress output, saving figures, JSON and branches as
computed, special-point summaries (docs/architecture.md JSON)."""
from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np


def pyplot():
    """matplotlib.pyplot on the non-interactive Agg backend."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def save_figure(fig, path: Path, files: list, log=print, formats=()) -> Path:
    """Lay out, save (PNG at ``path``, 300 dpi, plus one file per extra format in ``formats``,
    e.g. ("svg", "pdf"), beside it, vector), close and record a figure in ``files``; ``log``
    the paths (``log=None``: silent). The writer is :func:`casfsi.plotting.save_figure`
    (labels of nearby special points kept apart). Returns the PNG path."""
    from casfsi.plotting import save_figure as write_figure
    path = Path(path)
    written = write_figure(fig, path, formats=formats)
    files.extend(str(p) for p in written)
    pyplot().close(fig)
    if log:
        log(f"  figure {path}" + (f" (+ {', '.join(formats)})" if formats else ""))
    return path


def study_parser(doc: str, *, quick: str, out_dir, outputs: str,
                 model_default: str | None = None) -> argparse.ArgumentParser:
    """The command line every study shares: ``--quick`` (help ``quick``), ``--model`` (only
    when ``model_default`` names the study's default case), ``--json PATH`` and ``--out-dir``
    (default ``out_dir``, help "folder for ``outputs``"); the study adds its own options."""
    ap = argparse.ArgumentParser(description=doc.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help=quick)
    if model_default is not None:
        ap.add_argument("--model", default=None, metavar="NAME_OR_PATH",
                        help=f"case name or file (default {model_default})")
    ap.add_argument("--json", default=None, metavar="PATH", help="write the summary here")
    ap.add_argument("--out-dir", default=str(out_dir), metavar="DIR",
                    help=f"folder for {outputs}")
    return ap


def write_summary(summary: dict, json_path, out_dir, name: str, log=print) -> Path:
    """Write a study's summary to ``json_path`` or ``out_dir/<name>.json`` (folder created;
    atomic, numpy-safe: :func:`casfsi.atomic.write_json`); ``log`` the path."""
    from casfsi.atomic import write_json
    path = Path(json_path or Path(out_dir) / f"{name}.json")
    path.parent.mkdir(parents=True, exist_ok=True)
    write_json(path, summary)
    log(f"summary written to {path}")
    return path


def parse_formats(text: str) -> tuple:
    """Figure file types from a ``--formats`` value: "png, .svg,pdf" -> ("png", "svg", "pdf")
    (spaces and leading dots dropped, empty entries ignored)."""
    return tuple(f.strip().lstrip(".") for f in text.split(",") if f.strip())


def save_json(obj, path: Path, files: list, log=print) -> Path:
    """Write ``obj`` as JSON (numpy-safe, atomic), record it in ``files``, ``log`` the path."""
    from casfsi.atomic import write_json
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    write_json(path, obj)
    files.append(str(path))
    log(f"  saved {path}")
    return path


def make_logger(prefix: str):
    """A ``log(msg)`` printing ``[prefix] msg`` at once (progress of long runs)."""
    def log(msg: str) -> None:
        print(f"[{prefix}] {msg}", flush=True)
    return log


def save_branch(branch, out_dir: Path, name: str, files: list, log=None) -> Path:
    """``Branch.save`` to ``out_dir/name.npz`` (again after adding derived records), recorded."""
    path = branch.save(Path(out_dir) / f"{name}.npz")
    if str(path) not in files:
        files.append(str(path))
    if log:
        log(f"  saved {path}")
    return path


def leading(values, n: int = 8, key="modulus") -> list:
    """The n values of largest modulus (``key="modulus"``, multipliers) or real part
    (``key="real"``, eigenvalues) as [re, im] pairs."""
    vals = np.asarray(values)
    order = np.argsort(-np.abs(vals) if key == "modulus" else -vals.real)[:n]
    return [[float(v.real), float(v.imag)] for v in vals[order]]


def special_summary(sp, branch_name: str, extra: dict | None = None) -> dict:
    """JSON entry of a special point (docs/architecture.md): kind, index, branch, status, params,
    amplitude, the leading multipliers or eigenvalues, and ``extra``."""
    pt = sp.point
    d = {"kind": sp.kind.value, "index": int(sp.index), "branch": branch_name,
         "status": sp.status, "params": dict(pt.params),
         "amplitude": dict(pt.record.get("amplitude", {}))}
    if pt.stability is not None:
        mult = pt.stability.kind == "multipliers"
        d["multipliers" if mult else "eigenvalues"] = leading(
            pt.stability.values, key="modulus" if mult else "real")
    if extra:
        d.update(extra)
    return d



# ---------------------------------------------------------------------- stage cache (--resume)
def add_resume_argument(ap) -> None:
    """``--resume``: reuse the stages an interrupted run with the same settings stored."""
    ap.add_argument("--resume", action="store_true",
                    help="reuse the stages finished by an earlier (interrupted) run with the "
                         "same settings, stored in OUT_DIR/stages; the others are computed")


class StudyStages:
    """The finished sections of a study, stored in ``out_dir/stages`` after each one
    (:class:`casfsi.stages.StageCache`, keyed by a hash of ``settings``) with the files they
    wrote; with ``resume`` the stored sections of the same settings are reused (their files
    listed again) and only the others computed."""

    def __init__(self, out_dir, settings, resume: bool = False, log=print):
        from casfsi.stages import StageCache
        self.cache = StageCache(Path(out_dir) / "stages", settings, resume=resume, log=log)

    def run(self, name: str, compute, files: list):
        """``compute()`` (a section writing its files into ``files``), or its stored result."""
        n0 = len(files)

        def section():
            result = compute()
            return {"result": result, "files": list(files[n0:])}
        out = self.cache.run(name, section)
        if name in self.cache.loaded:
            files.extend(out["files"])
        return out["result"]
