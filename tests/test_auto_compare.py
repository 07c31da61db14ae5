"""studies.benchmarks.auto_compare against AUTO-07p itself (optional extra ``peers``: bifpy
and gfortran; skipped cleanly without them).

The independent source is AUTO-07p: its own collocation, Newton and test functions, run on
the equations casfsi exports. The two-mass chain at F = 0.5 between Ω = 1.2 and 1.8 has two
folds and three torus points; both tools must find the same ones. Measured: LP to 7e-11, TR
to 7e-8 (AUTO locates TR to its EPSS = 1e-6 relative; casfsi to its event tolerance).
"""
from __future__ import annotations

import pytest


def test_auto07p_and_casfsi_find_the_same_folds_and_torus_points(tmp_path):
    pytest.importorskip("bifpy")
    from studies.benchmarks import auto_compare as ac
    reason = ac.auto_unavailable()
    if reason is not None:
        pytest.skip(reason)
    rec = ac.compare_case("chain2", ntst=20, ncol=4, ds=0.01, ds_max=0.05, nmx=2000,
                          eps=1e-8, keep=tmp_path, log=lambda *_: None)
    assert rec["auto"]["status"] == "ok" and rec["auto"]["steps"] > 10
    kinds = sorted(sp["kind"] for sp in rec["auto"]["special_points"])
    assert kinds == ["LP", "LP", "TR", "TR", "TR"]
    assert sorted(sp["kind"] for sp in rec["casfsi"]["special_points"]) == kinds
    for pair in rec["special_points"]:
        tol = 1e-8 if pair["kind"] == "LP" else 1e-6
        assert pair["difference"] < tol, pair
    # both ran over the same range: AUTO stops at RL1 (one step beyond), casfsi at Ω = 1.8
    assert rec["casfsi"]["omega_end"] == pytest.approx(1.8, abs=1e-9)
    assert rec["auto"]["omega_end"] >= 1.8 - 1e-9
