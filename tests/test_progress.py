"""casfsi.progress: plain lines with percentage and ETA; the hooks in continuation,
simulation and sweeps.

The fake task runs at a constant rate on an injected clock, so the ETA has a closed form:
(items left) × (seconds per item).
"""
import io
import re

import numpy as np

from casfsi.continuation.core import ContinuationSettings
from casfsi.continuation.periodic import frequency_response
from casfsi.dynamics.integrate import IntegratorSettings, simulate
from casfsi.dynamics.sweep import SweepSettings, run_sweep
from casfsi.progress import Progress, format_duration
from studies.benchmarks._common import oscillator


class FakeClock:
    def __init__(self):
        self.now = 0.0

    def __call__(self):
        return self.now


def test_plain_lines_every_ten_percent_with_closed_form_eta():
    clock, out = FakeClock(), io.StringIO()
    bar = Progress("fake", 20, unit="items", stream=out, clock=clock, every_s=1e9)
    assert bar._bar is None                         # not a TTY: plain lines
    for done in range(1, 21):
        clock.now = 3.0 * done                      # 3 s per item
        bar.update(done, info="ok")
    bar.close("all done")
    lines = out.getvalue().splitlines()
    assert len(lines) == 11                         # 10 %, 20 %, ..., 100 %, final
    for k, line in enumerate(lines[:10], start=1):
        done = 2 * k
        assert line.startswith(f"[casfsi] fake {10 * k:3d} % | {done}/20 items | ok | ")
        eta = float(re.search(r"ETA ([0-9.]+) s", line).group(1)) if (20 - done) * 3 < 60 \
            else None
        left = (20 - done) * 3.0                   # closed form at a constant rate
        if eta is not None:
            assert abs(eta - left) < 0.05 + 1e-12
        else:
            m, s = map(int, re.search(r"ETA (\d+) min (\d+) s", line).groups())
            assert 60 * m + s == round(left)
    assert lines[-1] == "[casfsi] fake 100 % | all done | 1 min 00 s, finished"


def test_plain_lines_by_time_and_forced():
    clock, out = FakeClock(), io.StringIO()
    bar = Progress("slow", 100, stream=out, clock=clock, every_fraction=None, every_s=10.0)
    for done in range(1, 9):
        clock.now = 4.0 * done                     # lines when 10 s passed since the last
        bar.update(done, force=done == 5)
    lines = out.getvalue().splitlines()
    # t = 12 (> 10 s after 0), 20 (forced), 32 (> 10 s after 20)
    assert [re.search(r"\| (\d+)/100", ln).group(1) for ln in lines] == ["3", "5", "8"]
    # 8 % done in 32 s: ETA 32·0.92/0.08 = 368 s
    assert lines[-1].endswith("ETA 6 min 08 s")


def test_fraction_never_decreases_and_unknown_eta():
    bar = Progress("x", None, stream=io.StringIO(), clock=FakeClock())
    assert bar.eta() is None and format_duration(bar.eta()) == "?"
    bar.update(fraction=0.5)
    bar.update(fraction=0.3)
    assert bar.fraction == 0.5
    assert format_duration(7200 + 125) == "2 h 02 min"


def test_duffing_continuation_writes_progress_to_stderr(capsys):
    system = oscillator("duffing", Omega=0.8, compile=False)
    st = ContinuationSettings(ds=0.05, ds_max=0.05, max_steps=12, progress=True,
                              progress_every=4)
    frequency_response(system, 0.8, 1.4, ntst=20, ncol=4, settings=st)
    err = capsys.readouterr().err
    lines = [ln for ln in err.splitlines() if "Omega=" in ln and "/12 steps" in ln]
    assert [re.search(r"\| (\d+)/12 steps", ln).group(1) for ln in lines] == ["4", "8", "12"]
    for ln in lines:
        assert "% of [0.8, 1.4])" in ln and "ETA " in ln
        lam = float(re.search(r"Omega=([0-9.]+)", ln).group(1))
        pct = float(re.search(r"\((\d+) % of", ln).group(1))
        assert abs(pct - 100 * (lam - 0.8) / 0.6) <= 0.5 + 1e-9
    assert "[casfsi] continuation" in err and "finished" in err


def test_simulate_reports_periods(capsys):
    system = oscillator("duffing", compile=False)
    tr = simulate(system, [0.0, 0.0], periods=20, samples_per_period=16, progress=True,
                  settings=IntegratorSettings(chunk=16))
    assert tr.ok
    err = capsys.readouterr().err
    for k in range(2, 21, 2):
        assert f"| {k}/20 periods |" in err
    assert "ETA " in err and "[casfsi] simulate" in err


def _job(x):
    if x % 3 == 0:
        raise ValueError(f"bad item {x}")
    return x * x


def test_sweep_reports_items_failures_and_eta(capsys):
    res = run_sweep(_job, list(range(1, 11)), SweepSettings(scheduler="serial", progress=True))
    assert sorted(res.failed) == [2, 5, 8]                       # items 3, 6, 9
    err = capsys.readouterr().err
    assert err.count("failed: ValueError: bad item") == 3
    assert "| 10/10 items | 3 failed |" in err
    assert "ETA " in err
    assert "7 computed, 3 failed" in err
    np.testing.assert_array_equal([r for r in res.results if r is not None],
                                  [x * x for x in range(1, 11) if x % 3])


class FakeTqdm:
    """Stands in for tqdm.tqdm (records what the helper drives)."""
    made = []

    def __init__(self, total, desc, file, bar_format, leave):
        self.total, self.desc, self.n, self.postfix = total, desc, 0, ""
        self.written, self.closed = [], False
        FakeTqdm.made.append(self)

    def set_postfix_str(self, s, refresh=True):
        self.postfix = s

    def refresh(self):
        pass

    def write(self, s, file=None):
        self.written.append(s)

    def close(self):
        self.closed = True


def test_bar_mode_drives_tqdm(monkeypatch):
    import casfsi.progress as progress
    monkeypatch.setattr(progress, "_tqdm", lambda: FakeTqdm)
    out = io.StringIO()
    bar = Progress("sweep", 8, unit="items", stream=out, bar=True, clock=FakeClock())
    bar.update(2, info="0 failed")
    bar.write("[casfsi] sweep: item 1 failed: X")
    fake = FakeTqdm.made[-1]
    assert fake.n == 250 and fake.postfix == "2/8 items | 0 failed"   # per mille of the run
    bar.close("8 computed")
    assert fake.closed and fake.written[0].endswith("failed: X")
    assert out.getvalue().splitlines() == ["[casfsi] sweep: 8 computed (0.0 s)"]  # final only
    # not a TTY: plain lines even with tqdm installed
    assert Progress("x", 1, stream=io.StringIO())._bar is None
