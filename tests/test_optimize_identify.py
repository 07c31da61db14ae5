"""Identification from natural frequencies (casfsi.optimize.identify, issue 8 item 2).

On the modal-test graft with a small axisymmetric basis: frequencies computed by the model at
known parameters are recovered to 1e-8 (exact data) and within the 95 % intervals (1 % noise,
fixed seed); the exact frequency sensitivities equal central differences of independent
re-solves (Systems rebuilt with the perturbed case number, static state by continuation,
eigensolver); G is reported unidentifiable from axisymmetric modes.
"""
import math

import numpy as np
import pytest

from casfsi.case import CaseError, load_case
from casfsi.model.lagrange import system_from_case
from casfsi.analysis.modes import natural_modes, static_state
from casfsi.optimize.identify import (Identification, MeasuredMode, ModalData,
                                      load_modal_data, model_modal_data)

SMALL = {"basis.w": [{"m": [1, 2, 3, 4, 5], "n": [0]}], "basis.u": [{"m": [1, 2, 3], "n": [0]}]}
LABELS = ["w1,0", "w2,0", "w3,0", "w4,0"]
TRUE = {"material.E_x": 0.6e6, "material.E_theta": 6.5e6, "structure.preload_Nx": 50.0}
BOUNDS = {"material.E_x": (0.1e6, 5e6), "material.E_theta": (1e6, 3e7),
          "structure.preload_Nx": (0.0, 200.0)}


@pytest.fixture(scope="module")
def case():
    c = load_case("dacron-modal", SMALL)
    return c.with_overrides({"material.G": c.material.G})     # G a number: rebuilds keep it


@pytest.fixture(scope="module")
def system(case):
    return system_from_case(case, compile=False, design=BOUNDS)


def _recover(system, data):
    idf = Identification(system, data)
    idf.start()
    return idf.solve(print_level=0)


def test_exact_data_recovered(system):
    data = model_modal_data(system, LABELS, system.params(TRUE))
    res = _recover(system, data)
    assert res.success, res.message
    for k, v in TRUE.items():
        assert res.design[k] == pytest.approx(v, rel=1e-8)
    assert res.identifiability["rank"] == 3 and not res.identifiability["unidentified"]
    assert res.check["ok"] and res.check["max_relative_difference"] < 1e-9
    assert res.check["dominant"] == LABELS
    assert res.history["material.E_x"][0] == pytest.approx(0.53e6)
    assert res.sigma_assumed


def test_noisy_data_within_confidence_intervals(system):
    exact = model_modal_data(system, LABELS, system.params(TRUE))
    noise = np.random.default_rng(20261212).normal(size=len(LABELS)) * 0.01
    data = ModalData(tuple(MeasuredMode(m.label, m.f_hz * (1 + e))
                           for m, e in zip(exact.modes, noise)), sigma_rel=0.01)
    res = _recover(system, data)
    assert res.success, res.message
    assert not res.sigma_assumed
    for k, v in TRUE.items():
        lo, hi = res.confidence[k]["ci95"]
        assert lo <= v <= hi, (k, v, lo, hi)
        assert res.confidence[k]["std"] > 0.0


def test_frequency_sensitivities_match_rebuilt_re_solves(case, system):
    idf = Identification(system, model_modal_data(system, LABELS[:3]))
    idf.start()
    st, md = idf._st, idf._md
    phis = [md.vectors[:, j] for _, j, _ in idf.matched]
    lam = [md.omega[j] ** 2 for _, j, _ in idf.matched]
    om, dom = idf.frequency_sensitivities(st.q, idf.p0, phis, lam)
    for k, dv in enumerate(idf.design):
        value = idf.p0[system.param_index(dv.name)]
        h = 1e-4 * value
        fd = []
        for sgn in (1, -1):
            if dv.build_time:
                s2 = system_from_case(case.with_overrides({dv.name: value + sgn * h}),
                                      compile=False)
                p2 = s2.params(None)
            else:
                s2 = system_from_case(case, compile=False)
                p2 = s2.params({dv.name: value + sgn * h})
            st2 = static_state(s2, p2)
            md2 = natural_modes(s2, st2.q, p2)
            fd.append(np.array([md2.omega[j] for _, j, _ in idf.matched]))
        np.testing.assert_allclose(dom[:, k], (fd[0] - fd[1]) / (2 * h), rtol=1e-5)


def test_shear_modulus_is_reported_unidentifiable(case):
    s = system_from_case(case, compile=False, design=["material.E_theta", "material.G"])
    data = model_modal_data(s, LABELS[:3], s.params({"material.E_theta": 6.8e6}))
    res = _recover(s, data)
    assert res.success
    assert res.identifiability["unidentified"] == ["material.G"]
    assert res.identifiability["rank"] == 1
    assert not res.confidence["material.G"]["identified"]
    assert res.confidence["material.G"]["std"] == math.inf
    assert res.confidence["material.E_theta"]["std"] > 0.0
    assert res.design["material.E_theta"] == pytest.approx(6.8e6, rel=1e-8)
    (null,) = res.identifiability["null_directions"]
    assert abs(null["material.G"]) == 1.0 and null["material.E_theta"] == 0.0


def test_modes_outside_the_basis_are_skipped(system):
    data = ModalData((MeasuredMode("w1,0", 34.0), MeasuredMode("w2,0", 67.0),
                      MeasuredMode("w3,0", 98.0), MeasuredMode("w1,2", 101.22)))
    idf = Identification(system, data)
    idf.start()
    assert [m.label for m, _, _ in idf.matched] == ["w1,0", "w2,0", "w3,0"]
    assert idf.skipped == [{"label": "w1,2", "f_hz": 101.22,
                            "reason": "not a coordinate of the basis"}]


def test_packaged_measurements_and_bad_data(tmp_path):
    import casfsi
    from pathlib import Path
    data = load_modal_data(Path(casfsi.__file__).parent / "data" / "dacron_modal_measured.toml")
    assert [m.f_hz for m in data.modes] == [36.48, 69.74, 94.35, 101.22, 115.79]
    assert data.modes[0].zeta == 0.0479 and data.sigma_rel is None
    assert data.modes[0].omega == pytest.approx(2 * math.pi * 36.48)
    bad = tmp_path / "bad.toml"
    bad.write_text('[[mode]]\nlabel = "w1,0"\nf_hz = -3.0\n')
    with pytest.raises(CaseError, match=r"data\.mode\[1\]\.f_hz"):
        load_modal_data(bad)
    with pytest.raises(CaseError, match=r"data: unknown keys"):
        load_modal_data({"mode": [{"label": "w1,0", "f_hz": 1.0}], "noise": 1})
