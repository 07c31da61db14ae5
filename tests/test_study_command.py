"""`casfsi study NAME`: the quick run by default, the complete reproduction with --full."""
import sys
import types

import pytest

from casfsi import cli


@pytest.fixture
def fake_study(monkeypatch):
    calls = []
    pytest.importorskip("studies")

    def run(quick=False, out_dir=None):
        calls.append(quick)
        return {"case": "fake"}
    monkeypatch.setitem(sys.modules, "studies.fake_study",
                        types.SimpleNamespace(run=run, __name__="studies.fake_study"))
    return calls


@pytest.mark.parametrize("flags, quick", [([], True), (["--quick"], True), (["--full"], False)])
def test_default_is_quick_and_full_is_complete(fake_study, tmp_path, capsys, flags, quick):
    assert cli.main(["study", "fake-study", "--out-dir", str(tmp_path)] + flags) == 0
    assert fake_study == [quick]
    out = capsys.readouterr().out
    assert ("quick run" in out and "--full" in out) if quick else "complete reproduction" in out


def test_quick_and_full_exclude_each_other(fake_study, capsys):
    # a usage error: exit 2 with argparse's one-line reason, and the study is not run
    assert cli.main(["study", "fake-study", "--quick", "--full"]) == 2
    assert "not allowed with" in capsys.readouterr().err and fake_study == []
