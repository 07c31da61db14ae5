"""docs/quickstart.md runs as written, and its numbers are those of independent checks.

Independent sources: the PD multiplier is −1 by definition of the point; the period-2 orbit
returns after two forcing periods under CVODES (a second method); the folds carry the
multiplier +1.
"""
import re
from pathlib import Path

import numpy as np
import pytest

PAGE = Path(__file__).resolve().parent.parent / "docs" / "quickstart.md"


@pytest.fixture(scope="module")
def ns(tmp_path_factory):
    import os
    code = "\n".join(re.findall(r"```python\n(.*?)```", PAGE.read_text(), flags=re.S))
    assert "frequency_response" in code and "switch_period_doubling" in code
    here = os.getcwd()
    os.chdir(tmp_path_factory.mktemp("quickstart"))
    try:
        namespace = {}
        exec(compile(code, str(PAGE), "exec"), namespace)    # noqa: S102
        namespace["_cwd"] = Path(os.getcwd())
    finally:
        os.chdir(here)
    return namespace


def test_outputs_written(ns):
    assert (ns["_cwd"] / "duffing_frc.png").stat().st_size > 10_000
    assert (ns["_cwd"] / "duffing.npz").is_file()


def test_two_folds_with_multiplier_one(ns):
    folds = ns["folds"]
    assert len(folds) == 2
    for sp in folds:
        assert np.max(np.abs(sp.point.stability.values)) == pytest.approx(1.0, abs=1e-6)


def test_pd_multiplier_is_minus_one(ns):
    mu = ns["mu"]
    assert np.min(np.abs(mu + 1.0)) < 1e-6


def test_period_two_orbit_checked_by_simulation(ns):
    assert ns["period2"].status in ("left_range", "stopped_at", "max_steps", "done")
    x0, traj = ns["x0"], ns["traj"]
    assert traj.status == "ok"
    # CVODES (rtol 1e-8) against collocation (40 intervals × 4, doubled mesh): 1e-5
    assert np.max(np.abs(traj.x[-1] - x0)) < 1e-5 * max(1.0, np.max(np.abs(x0)))
    # and it is a period-2 orbit: after one period it is elsewhere
    half = traj.x[len(traj.x) // 2]
    assert np.max(np.abs(half - x0)) > 1e-3
