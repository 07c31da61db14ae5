"""Packaged data resolve by name from any working directory (casfsi.data.data_path)."""
import numpy as np
from scipy.integrate import trapezoid
import pytest

from casfsi.case import CaseError
from casfsi.data import data_path, list_data
from casfsi.optimize.identify import load_modal_data


def test_names_paths_and_errors(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)                       # not the source root
    assert set(list_data()) >= {"uta_inlet_flow", "dacron_modal_measured", "standin_waveform"}
    p = data_path("uta_inlet_flow")
    assert p.name == "uta_inlet_flow.dat" and p.is_file()
    assert data_path("uta_inlet_flow.dat") == p == data_path("uta-inlet-flow")
    # the source-tree spelling still works elsewhere: its file name is the packaged one
    assert data_path("casfsi/data/dacron_modal_measured.toml").name == "dacron_modal_measured.toml"
    own = tmp_path / "mine.dat"
    own.write_text("0 1\n1 2\n")
    assert data_path("mine.dat") == own.relative_to(tmp_path)     # an existing file wins
    with pytest.raises(CaseError, match="packaged: .*uta_inlet_flow"):
        data_path("no_such_record")


def test_packaged_record_is_one_period_of_aortic_flow():
    t, Q = np.loadtxt(data_path("uta_inlet_flow")).T
    assert t[0] == 0.0 and t[-1] == pytest.approx(0.955, abs=1e-9)     # one period, s
    # mean flow rate = Ū πR² of the stand-in (0.1458 m/s at R = 15 mm), trapezoid over the period
    assert trapezoid(Q, t) / 0.955 == pytest.approx(0.1458 * np.pi * 0.015 ** 2, rel=0.01)


def test_measured_modes_load_by_name(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    data = load_modal_data(data_path("dacron_modal_measured"))
    f = {m.label: m.f_hz for m in data.modes}
    assert f["w1,0"] == 36.48 and f["w2,0"] == 69.74            # thesis ch. 7 (physics §8.4)
