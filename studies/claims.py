"""The thesis's bifurcation claims as checkable results: one record per claim, one format.

Every study that tests a claim of the reference work (``python -m studies.<study> --claim N
[--quick] --json PATH``) writes the record built by :func:`claim_record`::

    {"claim": N,
     "verdict": "confirmed" | "not confirmed" | "contradicted",
     "explanation": "...",
     "rows": [{"quantity", "reference", "casfsi", "casfsi_converged", "note"}, ...],
     "special_points": [{"kind", "params", "ratio"}, ...],
     ...}

``verdict``: *confirmed* — casfsi finds what the reference reports, within the accuracy the
row states; *not confirmed* — the finding is not reproduced, or not yet computed on the basis
the claim needs (the explanation says which); *contradicted* — casfsi computes a different
result with the reference's own inputs (the explanation says what was computed instead).
``rows``: one quantity per row, side by side: the reference's value (a number or a text as
published), casfsi on the reference basis, casfsi on a converged basis (None when not run),
and a note (units, normalization, which ω the ratio uses). ``special_points``: every special
point located for the claim: its kind (LP, BP, PD, TR, ...), its parameters (dotted names,
SI units) and ``ratio`` = Ω over the reference frequency the thesis uses for that claim
(None when the point has no Ω). Extra keys (timing, settings, files) are allowed.
"""
from __future__ import annotations

import argparse
import math

__all__ = ["VERDICTS", "add_claim_arguments", "claim_record", "claim_row", "special_point"]

#: the three verdicts a claim can get
VERDICTS = ("confirmed", "not confirmed", "contradicted")


def _number_or_text(value):
    """A JSON-safe row value: finite float, int, text, or None (NaN/inf -> None)."""
    if value is None or isinstance(value, (str, bool)):
        return value
    try:
        v = float(value)
    except (TypeError, ValueError):
        return str(value)
    return v if math.isfinite(v) else None


def claim_row(quantity: str, reference, casfsi, casfsi_converged=None, note: str = "") -> dict:
    """One side-by-side row: ``{"quantity", "reference", "casfsi", "casfsi_converged",
    "note"}`` (numbers as floats, NaN/inf as None; texts kept)."""
    if not quantity:
        raise ValueError("claim_row: quantity must be a non-empty text")
    return {"quantity": str(quantity), "reference": _number_or_text(reference),
            "casfsi": _number_or_text(casfsi),
            "casfsi_converged": _number_or_text(casfsi_converged), "note": str(note)}


def special_point(kind: str, params: dict, reference_omega: float | None,
                  omega_key: str = "flow.Omega") -> dict:
    """``{"kind", "params", "ratio"}`` of a located point; ``ratio`` = params[omega_key] /
    reference_omega (both rad/s), None when either is missing."""
    params = {str(k): float(v) for k, v in dict(params).items()}
    om = params.get(omega_key)
    ratio = (om / reference_omega if om is not None and reference_omega
             and math.isfinite(reference_omega) else None)
    return {"kind": str(kind), "params": params, "ratio": ratio}


def claim_record(claim: int, verdict: str, explanation: str, rows: list,
                 special_points: list = (), **extra) -> dict:
    """The claim's JSON record (see the module docstring); checks the verdict and the rows."""
    if verdict not in VERDICTS:
        raise ValueError(f"claim {claim}: verdict must be one of {VERDICTS}, got {verdict!r}")
    if not explanation:
        raise ValueError(f"claim {claim}: an explanation is required")
    keys = {"quantity", "reference", "casfsi", "casfsi_converged", "note"}
    for row in rows:
        if set(row) != keys:
            raise ValueError(f"claim {claim}: row keys must be {sorted(keys)}, got {sorted(row)}")
    for sp in special_points:
        if set(sp) != {"kind", "params", "ratio"}:
            raise ValueError(f"claim {claim}: special point keys must be kind, params, ratio")
    out = {"claim": int(claim), "verdict": verdict, "explanation": str(explanation),
           "rows": list(rows), "special_points": list(special_points)}
    out.update(extra)
    return out


def add_claim_arguments(ap: argparse.ArgumentParser, claims: tuple[int, ...]) -> None:
    """``--claim N`` (one of ``claims``) on a study's command line; with it the study runs
    only that claim (``--quick``: on the smallest basis that still shows the finding)."""
    ap.add_argument("--claim", type=int, choices=claims, default=None, metavar="N",
                    help=f"check the thesis's claim N ({', '.join(map(str, claims))}) and write "
                         "its verdict record (claim, verdict, explanation, rows, "
                         "special_points) to --json")
