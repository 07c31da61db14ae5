"""Progress of long runs with an ETA: one helper for continuation, simulation and sweeps.

:class:`Progress` shows a ``tqdm`` bar when the stream is a terminal and tqdm is installed
(the optional extra ``progress``), and otherwise writes plain lines (logs, pipes, notebooks
without tqdm), at most one per ``every_fraction`` of the run (10 %) or per ``every_s``
seconds (10 s), plus the lines the caller forces and a final one::

    [casfsi] continuation  35 % | step 70/200 | Omega=1.05 (42 % of [0.8, 1.4]) | 3.2 s, ETA 6.0 s

The ETA is the elapsed wall time times (1 − f)/f, f the fraction done (the caller's estimate:
steps of max_steps, λ through its range, periods, items). Lines go to ``sys.stderr`` (looked
up at each write, so redirections apply) unless a stream is given.
"""
from __future__ import annotations

import sys
import time


def format_duration(seconds: float | None) -> str:
    """``"4.2 s"``, ``"3 min 05 s"``, ``"1 h 02 min"``; ``"?"`` when unknown."""
    if seconds is None or seconds != seconds or seconds < 0:
        return "?"
    if seconds < 60:
        return f"{seconds:.1f} s"
    m, s = divmod(int(round(seconds)), 60)
    if m < 60:
        return f"{m} min {s:02d} s"
    h, m = divmod(m, 60)
    return f"{h} h {m:02d} min"


def _tqdm():
    try:
        from tqdm import tqdm
    except ImportError:
        return None
    return tqdm


class Progress:
    """Progress of one run.

    Parameters
    ----------
    label : str, what runs (``"continuation"``, ``"simulate"``, ``"sweep"``)
    total : float or None, the amount of work (steps, periods, items); the fraction done is
        ``done/total`` unless :meth:`update` is given ``fraction=``; it never decreases
    unit : str, unit of ``total`` in the lines (``"periods"``, ``"items"``)
    stream : file or None (``sys.stderr`` at each write)
    clock : callable returning seconds (default ``time.perf_counter``; tests inject one)
    every_fraction, every_s : plain mode: a line when the fraction passes the next multiple
        of ``every_fraction`` (None: never), or ``every_s`` seconds after the previous line
    bar : True/False to force or refuse the tqdm bar; None: a bar when the stream is a TTY
        and tqdm is installed
    """

    def __init__(self, label: str, total: float | None = None, *, unit: str = "",
                 stream=None, clock=time.perf_counter, every_fraction: float | None = 0.1,
                 every_s: float = 10.0, bar: bool | None = None):
        self.label, self.total, self.unit = label, total, unit
        self._stream, self._clock = stream, clock
        self.every_fraction = float("inf") if every_fraction is None else float(every_fraction)
        self.every_s = float(every_s)
        self.start = self._last = clock()
        self._next_fraction = self.every_fraction
        self.fraction = 0.0
        self.lines = 0
        tqdm = _tqdm() if bar is None or bar else None
        if bar is None:
            isatty = getattr(self.stream, "isatty", None)
            bar = tqdm is not None and callable(isatty) and bool(isatty())
        self._bar = None
        if bar and tqdm is not None:
            self._bar = tqdm(total=1000, desc=f"[casfsi] {label}", file=self.stream,
                             bar_format="{desc} {percentage:3.0f}%|{bar}| {elapsed}<{remaining}"
                                        " {postfix}", leave=True)

    @property
    def stream(self):
        return self._stream if self._stream is not None else sys.stderr

    def elapsed(self) -> float:
        """Wall time since the start, s."""
        return self._clock() - self.start

    def eta(self, fraction: float | None = None) -> float | None:
        """Remaining time, s, from the rate so far (None before any progress)."""
        f = self.fraction if fraction is None else fraction
        if not f or f <= 0:
            return None
        return self.elapsed() * max(0.0, 1.0 - f) / f

    def update(self, done: float | None = None, *, fraction: float | None = None,
               info: str = "", force: bool = False) -> None:
        """Report ``done`` units of ``total`` (or the ``fraction`` in [0, 1]), with ``info``
        appended; ``force`` writes a plain line now."""
        if fraction is None and done is not None and self.total:
            fraction = done / self.total
        if fraction is not None:   # never decreases (λ turning back at a fold)
            self.fraction = min(1.0, max(self.fraction, float(fraction)))
        head = self._head(done)
        if self._bar is not None:
            self._bar.n = round(1000 * self.fraction)
            self._bar.set_postfix_str(" | ".join(s for s in (head, info) if s), refresh=False)
            self._bar.refresh()
            return
        now = self._clock()
        due = force or now - self._last >= self.every_s or \
            self.fraction >= self._next_fraction - 1e-12
        if due:
            self._line(head, info, f"ETA {format_duration(self.eta())}")
            self._last = now
        while self._next_fraction <= self.fraction + 1e-12:
            self._next_fraction += self.every_fraction

    def write(self, text: str) -> None:
        """A message line (above the bar in tqdm mode)."""
        if self._bar is not None:
            self._bar.write(text, file=self.stream)
        else:
            print(text, file=self.stream, flush=True)

    def close(self, info: str = "") -> None:
        """The final line: elapsed time and ``info`` (e.g. the status)."""
        if self._bar is not None:
            self._bar.close()
            self._bar = None
            if info:
                self.write(f"[casfsi] {self.label}: {info} ({format_duration(self.elapsed())})")
            return
        self._line("", info, "finished")

    def _head(self, done) -> str:
        if done is None or self.total is None:
            return ""
        d = f"{done:g}" if isinstance(done, float) else str(done)
        return f"{d}/{self.total:g} {self.unit}".rstrip()

    def _line(self, head: str, info: str, tail: str) -> None:
        parts = [f"[casfsi] {self.label} {100 * self.fraction:3.0f} %"]
        parts += [s for s in (head, info) if s]
        parts.append(f"{format_duration(self.elapsed())}, {tail}")
        print(" | ".join(parts), file=self.stream, flush=True)
        self.lines += 1

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        if self._bar is not None:
            self._bar.close()
            self._bar = None
        return False
