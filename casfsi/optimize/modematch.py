"""Modes matched to coordinate labels: which mode of a modal analysis a measured mode
(named by its dominant coordinate, e.g. ``"w1,0"``) is, used by identification
(:mod:`casfsi.optimize.identify`) and the frequency constraint of design
(:class:`casfsi.optimize.static.MinFrequency`).
"""
from __future__ import annotations

__all__ = ["label_matches", "dominant_index", "match_mode"]


def label_matches(label, dominant) -> bool:
    """Whether the coordinate label ``dominant`` is ``label``, or (a two-index ``label`` such
    as ``"w1,0"``) one of its three-index coordinates ``"w1,0,k"``."""
    return dominant == label or (label.count(",") == 1 and dominant.rsplit(",", 1)[0] == label
                                 and dominant.count(",") == 2)


def dominant_index(md, j, label) -> int:
    """Index of the coordinate matching ``label`` with the largest |φ| in mode j."""
    idx = [i for i, lab in enumerate(md.labels) if label_matches(label, lab)]
    return max(idx, key=lambda i: abs(md.vectors[i, j]))


def match_mode(md, label):
    """Index of the mode of ``md`` (a modal analysis: omega, vectors, M, labels) whose
    dominant coordinate is ``label`` (largest participation of it when several), or None."""
    from ..analysis.modes import dominant
    best, bw = None, -1.0
    for j in range(len(md.omega)):
        lab, part = dominant(md.vectors[:, j], md.M, md.labels)
        if label_matches(label, lab) and part.get(lab, 0.0) > bw:
            best, bw = j, part.get(lab, 0.0)
    return best
