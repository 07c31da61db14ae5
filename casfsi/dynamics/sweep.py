"""Parameter sweeps that scale out: serial, local process pool, or a Dask cluster; checkpointed.

A sweep maps a picklable *job* (any callable ``job(item) -> result``; use a frozen dataclass
holding a :class:`casfsi.dynamics.examples.SystemSpec`, never a compiled System) over a list
of items. Each finished item is written to its own checkpoint file (atomically: temporary
file, then ``os.replace``; a data file, ``.npz`` with a JSON header, never a pickle), named by
its index and keyed by a hash of the job and the item; a restarted sweep loads the matching
checkpoints and recomputes only the missing items. Ctrl-C stops the sweep (the
KeyboardInterrupt propagates, pool workers are terminated): the finished items are kept, an
interrupted one is never stored. Pool workers die with their parent (``PR_SET_PDEATHSIG`` on
Linux, a parent-watching thread elsewhere), so a killed sweep leaves no process behind.
Results are identical whatever the scheduler: every job is deterministic and runs the same
code on its own rebuilt System.

Brute-force diagrams are sequential in the parameter (each step restarts from the previous
one), so they are parallelised across independent runs: the up and down sweeps, or one
diagram per damping value (:class:`DiagramJob`).

>>> res = run_sweep(abs, [-1, 2, -3], SweepSettings(scheduler="serial", progress=False))
>>> res.results
[1, 2, 3]
"""
from __future__ import annotations

import enum
import hashlib
import os
import pickle
import sys
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field

import numpy as np

from .checkpoint_store import (CHECKPOINT_FORMAT, CHECKPOINT_VERSION,  # noqa: F401
                               CheckpointError, CheckpointStore, read_checkpoint)


class Scheduler(enum.Enum):
    SERIAL = "serial"
    PROCESS = "process"
    DASK = "dask"


@dataclass(frozen=True)
class SweepSettings:
    """How a sweep runs.

    Parameters
    ----------
    scheduler : Scheduler or "serial" / "process" (default) / "dask"
    workers : int or None, processes of the local pool (default: ``os.cpu_count()``)
    address : str or None, Dask scheduler address (``"tcp://host:8786"``); None with
        ``scheduler="dask"`` requires a ``client=`` argument to :func:`run_sweep`. Use
        workers with one thread each (``--nthreads 1``): the Systems and integrators of a
        process are shared, and CVODES statistics are per integrator
    checkpoint_dir : str or None, directory of the per-item checkpoint files
    progress : bool, items done of those to compute, failures and ETA on stderr
        (:class:`casfsi.progress.Progress`; a failed item's message always gets a line)
    tag : str, part of the checkpoint key (default: the pickled job)
    """
    scheduler: Scheduler = Scheduler.PROCESS
    workers: int | None = None
    address: str | None = None
    checkpoint_dir: str | None = None
    progress: bool = True
    tag: str | None = None

    def __post_init__(self):
        if not isinstance(self.scheduler, Scheduler):
            try:
                object.__setattr__(self, "scheduler", Scheduler(str(self.scheduler).lower()))
            except ValueError:
                raise ValueError(f"scheduler={self.scheduler!r}; valid: "
                                 f"{[s.value for s in Scheduler]}") from None
        if self.workers is not None and self.workers < 1:
            raise ValueError(f"workers={self.workers}: must be >= 1")


@dataclass
class SweepResult:
    """Results in item order (None where an item failed) with the bookkeeping.

    Attributes
    ----------
    results : list, job results in the order of the items
    computed : list of int, items computed in this run
    loaded : list of int, items loaded from checkpoints
    failed : dict index -> error message
    timing : dict, wall_s
    """
    results: list
    computed: list = field(default_factory=list)
    loaded: list = field(default_factory=list)
    failed: dict = field(default_factory=dict)
    timing: dict = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        return not self.failed


def run_sweep(job, items, settings: SweepSettings | None = None, *, client=None) -> SweepResult:
    """Evaluate ``job(item)`` for every item (serial, process pool or Dask), checkpointed.

    Parameters
    ----------
    job : picklable callable (module-level function or dataclass instance)
    items : sequence of picklable job arguments
    settings : SweepSettings
    client : optional ``distributed.Client`` (Dask scheduler), instead of ``settings.address``

    A job raising an exception marks its item failed (message in ``failed``); the others go
    on. Rerunning the same sweep with the same checkpoint directory recomputes only the
    items without a checkpoint.
    """
    settings = settings or SweepSettings()
    items = list(items)
    wall0 = time.perf_counter()
    store = CheckpointStore(settings.checkpoint_dir, job, settings.tag) \
        if settings.checkpoint_dir else None
    results = [None] * len(items)
    loaded, todo = [], []
    for i, item in enumerate(items):
        if store is not None:
            hit, res = store.load(i, item)
            if hit:
                results[i] = res
                loaded.append(i)
                continue
        todo.append(i)
    if settings.progress and loaded:
        print(f"  sweep: {len(loaded)} of {len(items)} items loaded from "
              f"{settings.checkpoint_dir}", file=sys.stderr, flush=True)
    out = SweepResult(results, [], loaded, {}, {})
    bar = None
    if settings.progress and todo:
        from ..progress import Progress
        bar = Progress("sweep", len(todo), unit="items")

    def finish(i, res, err):
        if err is not None:
            out.failed[i] = err
        else:
            results[i] = res
            out.computed.append(i)
            if store is not None:
                store.save(i, items[i], res)
        if bar is not None:
            if err:
                bar.write(f"[casfsi] sweep: item {i} failed: {err}")
            bar.update(len(out.computed) + len(out.failed),
                       info=f"{len(out.failed)} failed")

    if todo:
        runner = {Scheduler.SERIAL: _run_serial, Scheduler.PROCESS: _run_pool,
                  Scheduler.DASK: _run_dask}[settings.scheduler]
        try:
            runner(job, items, todo, settings, finish, client)
        finally:
            if bar is not None:
                bar.close(f"{len(out.computed)} computed, {len(out.failed)} failed")
    out.computed.sort()
    out.timing = {"wall_s": time.perf_counter() - wall0}
    return out


def _call(job, item):
    """Run one job, returning (result, None) or (None, error message)."""
    try:
        return job(item), None
    except Exception as err:  # reported in the SweepResult, not raised
        return None, f"{type(err).__name__}: {err}"


def _result(fut):
    """(result, error) of a future; a lost worker (killed process) is a failed item."""
    try:
        return fut.result()
    except Exception as err:
        return None, f"worker lost: {type(err).__name__}: {err}"


def _run_serial(job, items, todo, settings, finish, client):
    for i in todo:
        finish(i, *_call(job, items[i]))


def _run_pool(job, items, todo, settings, finish, client):
    import multiprocessing as mp
    workers = min(settings.workers or os.cpu_count() or 1, len(todo))
    # spawn: workers start clean (no forked CasADi/threads) and rebuild Systems from the cache
    pool = ProcessPoolExecutor(max_workers=workers, mp_context=mp.get_context("spawn"),
                               initializer=_die_with_parent, initargs=(os.getpid(),))
    try:
        futs = {pool.submit(_call, job, items[i]): i for i in todo}
        for fut in as_completed(futs):
            finish(futs[fut], *_result(fut))
    except BaseException:   # Ctrl-C (or a failing checkpoint write): stop the workers now
        _terminate(pool)
        raise
    pool.shutdown(wait=True)


def _terminate(pool) -> None:
    """Cancel the pending items and kill the pool's workers (they hold no results worth
    waiting for: finished items are already stored)."""
    procs = list((getattr(pool, "_processes", None) or {}).values())
    pool.shutdown(wait=False, cancel_futures=True)
    for proc in procs:
        if proc.is_alive():
            proc.terminate()
    for proc in procs:
        proc.join(timeout=5)


def _die_with_parent(parent_pid: int) -> None:
    """Pool worker initializer: end this worker when the parent process dies (even by
    SIGKILL, which runs no clean-up in the parent). Linux: ``prctl(PR_SET_PDEATHSIG,
    SIGKILL)``; elsewhere a daemon thread polling the parent's pid every second."""
    import signal
    import threading
    if sys.platform.startswith("linux"):
        try:
            import ctypes
            libc = ctypes.CDLL(None, use_errno=True)
            PR_SET_PDEATHSIG = 1
            if libc.prctl(PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0) == 0:
                if os.getppid() != parent_pid:   # the parent died before prctl took effect
                    os._exit(1)
                return
        except (OSError, AttributeError):
            pass

    def watch():
        while True:
            if os.getppid() != parent_pid:
                os._exit(1)
            time.sleep(1.0)
    threading.Thread(target=watch, name="casfsi-parent-watch", daemon=True).start()


def _run_dask(job, items, todo, settings, finish, client):
    try:
        from distributed import Client, as_completed as dask_completed
    except ImportError as err:  # optional extra
        raise ImportError("scheduler='dask' needs dask[distributed]: pip install "
                          "'casfsi[dask]'") from err
    own = client is None
    if own:
        if settings.address is None:
            raise ValueError("scheduler='dask' needs settings.address or client=")
        client = Client(settings.address)
    try:
        futs = client.map(_call, [job] * len(todo), [items[i] for i in todo], pure=False)
        index = {f.key: i for f, i in zip(futs, todo)}
        for fut in dask_completed(futs):
            finish(index[fut.key], *_result(fut))
    finally:
        if own:
            client.close()


# ---------------------------------------------------------------------- ready-made jobs
@dataclass(frozen=True)
class StroboscopicJob:
    """Job: stroboscopic section at one parameter value (item: the value).

    Independent runs (each from ``x0``), suitable for a fully parallel sweep.
    """
    system: object  # SystemSpec
    param: str
    x0: tuple
    periods: int = 64
    transient: float = 200.0
    rtol: float = 1e-10
    atol: float = 1e-12

    def __call__(self, value):
        from .integrate import IntegratorSettings
        from .poincare import detect_period, stroboscopic
        s = self.system.build()
        tr = stroboscopic(s, np.asarray(self.x0, float), {self.param: float(value)},
                          periods=self.periods, transient=self.transient,
                          settings=IntegratorSettings(rtol=self.rtol, atol=self.atol))
        return {"value": float(value), "points": tr.x, "period": detect_period(tr.x, 1e-5),
                "status": tr.status}


@dataclass(frozen=True)
class DiagramJob:
    """Job: one brute-force diagram (item: a dict with "values" and optional "params", "x0").

    Items are independent runs, e.g. ``[{"values": up}, {"values": up[::-1]}]`` for the
    upward and downward sweeps, or one item per damping value.
    """
    system: object  # SystemSpec
    param: str
    x0: tuple
    settings: object = None  # DiagramSettings
    rtol: float = 1e-10
    atol: float = 1e-12
    checkpoint_dir: str | None = None  # per-step checkpoints of each diagram (resume inside)

    def __call__(self, item):
        from .integrate import IntegratorSettings
        from .poincare import bifurcation_diagram
        s = self.system.build()
        p = s.params(item.get("params", {}))
        ck = None
        if self.checkpoint_dir:
            tag = hashlib.sha256(pickle.dumps((np.asarray(item["values"]).tolist(),
                                               sorted(item.get("params", {}).items())),
                                              protocol=4)).hexdigest()[:12]
            ck = os.path.join(self.checkpoint_dir, f"diagram_{tag}")
        return bifurcation_diagram(s, self.param, item["values"], item.get("x0", self.x0), p,
                                   self.settings, IntegratorSettings(rtol=self.rtol,
                                                                     atol=self.atol),
                                   progress=False, checkpoint_dir=ck)


@dataclass(frozen=True)
class LyapunovJob:
    """Job: Lyapunov spectrum and classification at one parameter value (item: the value).

    Independent runs from ``x0`` (forced systems): stroboscopic section of ``periods``
    points after ``transient`` periods, exponents averaged over ``duration`` periods.
    ``params``: other parameter values, as sorted ``(name, value)`` pairs.
    """
    system: object  # SystemSpec
    param: str
    x0: tuple
    periods: int = 128
    transient: float = 300.0
    duration: float = 300.0
    params: tuple = ()
    rtol: float = 1e-10
    atol: float = 1e-12

    def __call__(self, value):
        from .classify import classify_response
        from .integrate import IntegratorSettings
        from .lyapunov import LyapunovSettings
        s = self.system.build()
        p = s.params({**dict(self.params), self.param: float(value)})
        ist = IntegratorSettings(rtol=self.rtol, atol=self.atol)
        c, sec, ly = classify_response(s, np.asarray(self.x0, float), p,
                                       periods=self.periods, transient=self.transient,
                                       lyapunov=LyapunovSettings(transient=0.0,
                                                                 duration=self.duration,
                                                                 integrator=ist),
                                       integrator=ist)
        return {"value": float(value), "kind": c.kind.value, "label": c.label,
                "period": c.period, "exponents": ly.exponents, "spread": ly.spread,
                "kaplan_yorke": ly.kaplan_yorke, "points": sec.x, "status": ly.status}
