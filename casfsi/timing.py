"""Timing of a block of work: wall time, this process's CPU time and its children's.

:class:`Stopwatch` is the one stopwatch of the commands, studies and benchmarks. The C compiler
of a build runs as a child process, invisible to ``time.process_time``; ``child_cpu_s``
counts it (children that finished inside the block), so ``total_cpu_s`` is the honest cost of a
build.
"""
from __future__ import annotations

import os
import time

__all__ = ["Stopwatch"]


class Stopwatch:
    """Wall and CPU time of a block: ``with Stopwatch() as sw: ...; sw.wall_s, sw.cpu_s``.

    ``cpu_s`` is this process's CPU time (s); ``child_cpu_s`` the CPU time (s) of the child
    processes that finished inside the block; ``total_cpu_s`` their sum.

    >>> with Stopwatch() as sw:
    ...     _ = sum(range(1000))
    >>> sw.wall_s >= 0 and sw.total_cpu_s >= sw.cpu_s
    True
    """

    @staticmethod
    def _children() -> float:
        t = os.times()
        return t.children_user + t.children_system

    def __enter__(self):
        self._w, self._c, self._k = time.perf_counter(), time.process_time(), self._children()
        return self

    def __exit__(self, *exc):
        self.wall_s = time.perf_counter() - self._w
        self.cpu_s = time.process_time() - self._c
        self.child_cpu_s = self._children() - self._k
        self.total_cpu_s = self.cpu_s + self.child_cpu_s
        return False
