"""Sweeps: serial, process pool and Dask give identical results; checkpoints resume."""
import os
import subprocess
import sys
import uuid
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from casfsi.dynamics import DiagramSettings, bifurcation_diagram
from casfsi.dynamics.examples import SystemSpec
from casfsi.dynamics.sweep import DiagramJob, StroboscopicJob, SweepSettings, run_sweep

UEDA = SystemSpec("casfsi.dynamics.examples:ueda")
LINEAR = SystemSpec("casfsi.dynamics.examples:linear_oscillator")


@dataclass(frozen=True)
class CountingJob:
    """Stroboscopic point of the linear oscillator at F = item; logs every call to a file.

    ``CASFSI_TEST_CRASH_AT=i`` makes item i fail: ``CASFSI_TEST_CRASH_MODE=raise`` raises,
    ``exit`` kills the whole process (a hard interruption).
    """
    marker_dir: str

    def __call__(self, item):
        Path(self.marker_dir, f"call_{item}_{uuid.uuid4().hex}").touch()
        if os.environ.get("CASFSI_TEST_CRASH_AT") == str(item):
            if os.environ.get("CASFSI_TEST_CRASH_MODE") == "exit":
                os._exit(3)
            raise RuntimeError(f"simulated crash at item {item}")
        from casfsi.dynamics import stroboscopic
        tr = stroboscopic(LINEAR.build(), [0.0, 0.0], {"F": float(item)}, periods=2,
                          transient=10)
        return tr.x


def calls(marker_dir, items):
    """Number of calls of each item, by item index."""
    out = {}
    for f in Path(marker_dir).glob("call_*"):
        i = items.index(float(f.name.split("_")[1]))
        out[i] = out.get(i, 0) + 1
    return out


def test_serial_pool_and_dask_are_identical():
    distributed = pytest.importorskip("distributed")
    job = StroboscopicJob(UEDA, "B", (2.5, 0.0), periods=16, transient=40)
    values = [5.0, 7.5, 9.5]
    serial = run_sweep(job, values, SweepSettings(scheduler="serial", progress=False))
    pool = run_sweep(job, values, SweepSettings(scheduler="process", workers=2, progress=False))
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False,
                                  dashboard_address=None) as cluster, \
            distributed.Client(cluster) as client:
        dask = run_sweep(job, values, SweepSettings(scheduler="dask", progress=False),
                         client=client)
    for other in (pool, dask):
        assert other.ok and other.computed == [0, 1, 2]
        for a, b in zip(serial.results, other.results):
            # same code, same compiled library, same inputs: bitwise identical
            assert a["value"] == b["value"] and np.array_equal(a["points"], b["points"])
    # chaotic at B = 7.5: the sections differ from one B to the next (not a constant result)
    assert not np.allclose(serial.results[0]["points"], serial.results[1]["points"])


def test_independent_diagrams_in_parallel_equal_serial():
    settings = DiagramSettings(transient=60, record=4)
    job = DiagramJob(LINEAR, "F", (0.0, 0.0), settings)
    up = np.linspace(0.1, 0.3, 3)
    items = [{"values": up}, {"values": up[::-1]}]
    res = run_sweep(job, items, SweepSettings(scheduler="process", workers=2, progress=False))
    s = LINEAR.build()
    from casfsi.dynamics import IntegratorSettings
    ref = bifurcation_diagram(s, "F", up, (0.0, 0.0), settings=settings,
                              integrator=IntegratorSettings(rtol=1e-10, atol=1e-12),
                              progress=False)
    assert res.ok and res.results[1].direction == "down"
    assert all(np.array_equal(a, b) for a, b in zip(res.results[0].points, ref.points))


def test_failed_item_is_recomputed_alone(tmp_path, monkeypatch):
    marks = tmp_path / "marks"
    marks.mkdir()
    job = CountingJob(str(marks))
    items = [0.1, 0.2, 0.3, 0.4, 0.5]
    st = SweepSettings(scheduler="serial", checkpoint_dir=str(tmp_path / "ck"), progress=False)
    monkeypatch.setenv("CASFSI_TEST_CRASH_AT", "0.3")
    monkeypatch.setenv("CASFSI_TEST_CRASH_MODE", "raise")
    first = run_sweep(job, items, st)
    assert list(first.failed) == [2] and "simulated crash" in first.failed[2]
    assert first.computed == [0, 1, 3, 4] and first.results[2] is None
    monkeypatch.delenv("CASFSI_TEST_CRASH_AT")
    second = run_sweep(job, items, st)
    assert second.ok and second.loaded == [0, 1, 3, 4] and second.computed == [2]
    assert calls(marks, items) == {0: 1, 1: 1, 2: 2, 3: 1, 4: 1}
    fresh = run_sweep(job, items, SweepSettings(scheduler="serial", progress=False))
    assert all(np.array_equal(a, b) for a, b in zip(second.results, fresh.results))


def test_killed_sweep_resumes_missing_steps_only(tmp_path):
    marks = tmp_path / "marks"
    marks.mkdir()
    ck = tmp_path / "ck"
    items = [0.1, 0.2, 0.3, 0.4, 0.5]
    script = (
        "import sys; sys.path.insert(0, {tests!r})\n"
        "from test_sweep import CountingJob\n"
        "from casfsi.dynamics.sweep import run_sweep, SweepSettings\n"
        "run_sweep(CountingJob({marks!r}), {items!r}, SweepSettings(scheduler='serial', "
        "checkpoint_dir={ck!r}, progress=False))\n"
    ).format(tests=str(Path(__file__).parent), marks=str(marks), items=items, ck=str(ck))
    env = {**os.environ, "CASFSI_TEST_CRASH_AT": "0.4", "CASFSI_TEST_CRASH_MODE": "exit"}
    proc = subprocess.run([sys.executable, "-c", script], env=env, capture_output=True,
                          text=True, timeout=300)
    assert proc.returncode == 3, proc.stderr  # killed in the middle of item 3
    assert sorted(p.name for p in ck.glob("step_*.npz")) == [
        "step_000000.npz", "step_000001.npz", "step_000002.npz"]
    assert not list(ck.glob(".*"))  # atomic writes leave no partial files
    res = run_sweep(CountingJob(str(marks)), items,
                    SweepSettings(scheduler="serial", checkpoint_dir=str(ck), progress=False))
    assert res.ok and res.loaded == [0, 1, 2] and res.computed == [3, 4]
    assert calls(marks, items) == {0: 1, 1: 1, 2: 1, 3: 2, 4: 1}


def test_checkpoints_of_another_job_are_not_reused(tmp_path):
    marks = tmp_path / "marks"
    marks.mkdir()
    st = SweepSettings(scheduler="serial", checkpoint_dir=str(tmp_path / "ck"), progress=False)
    run_sweep(CountingJob(str(marks)), [0.1, 0.2], st)
    other = tmp_path / "other"
    other.mkdir()
    res = run_sweep(CountingJob(str(other)), [0.1, 0.2], st)  # different job, same directory
    assert res.loaded == [] and res.computed == [0, 1]
    res = run_sweep(CountingJob(str(other)), [0.1, 0.25], st)  # changed item 1
    assert res.loaded == [0] and res.computed == [1]


def test_bad_settings_raise():
    with pytest.raises(ValueError, match="scheduler"):
        SweepSettings(scheduler="mpi")
    with pytest.raises(ValueError, match="workers"):
        SweepSettings(workers=0)
    with pytest.raises(ValueError, match="address"):
        run_sweep(abs, [1], SweepSettings(scheduler="dask", progress=False))


def test_killed_pool_worker_fails_its_item_only(tmp_path, monkeypatch):
    marks = tmp_path / "marks"
    marks.mkdir()
    items = [0.1, 0.2, 0.3]
    monkeypatch.setenv("CASFSI_TEST_CRASH_AT", "0.2")
    monkeypatch.setenv("CASFSI_TEST_CRASH_MODE", "exit")  # the worker process dies
    st = SweepSettings(scheduler="process", workers=1, checkpoint_dir=str(tmp_path / "ck"),
                       progress=False)
    res = run_sweep(CountingJob(str(marks)), items, st)
    assert 1 in res.failed and "worker lost" in res.failed[1]
    monkeypatch.delenv("CASFSI_TEST_CRASH_AT")
    again = run_sweep(CountingJob(str(marks)), items, st)
    assert again.ok and set(again.computed) == set(res.failed)
    assert set(again.loaded) == set(range(3)) - set(res.failed)
