"""Claim 4 of issue 15 (thesis ch. 5), the part casfsi confirms: at ζ = 0.01 the heart-rate
response of the Dacron graft has resonance peaks between 130 and 200 bpm that come from the
superharmonics kΩ = ω*(1,0) of the pressurized w1,0 mode, and they vanish at ζ = 0.05.

Independent source: the peak heart rates of the nonlinear forced response (collocation) are
checked against 60·f*(1,0)/k of the linear eigenproblem about the static state (casfsi.model.
modes), k = 11, 12. The period doubling of the claim is not reproduced (see the study page), so
it is not tested. Quick basis (11 dof), uniform U(t), p(t) (the pulse-wave build takes minutes).
"""
import math

import pytest

from studies import dacron_physiological as d


@pytest.mark.slow
def test_superharmonic_peaks_at_low_damping(tmp_path):
    case, system = d.build(True, None, (("flow.wave_speed", "infinite"),))
    from casfsi.analysis import modes as md
    f10 = next(r["f_hz"] for r in md.run_modes(system, flow="quiescent")["modes"]
               if r["dominant"].startswith("w1,0"))
    wave = d.case_waveform(case)
    h = case.structure.h
    row, n2 = d.w_mid_row(system), d._n2_indices(system)
    peaks = {}
    for zeta in (0.01, 0.05):
        prob, br, _, _ = d._claim4_branch(system, wave, zeta, 170.0, 200.0, 0.25, 30, 4,
                                          tmp_path, "test")
        assert br.status == "left_range"
        assert not [sp for sp in br.special if sp.kind.value == "PD"]
        pts = d._branch_rows(prob, br, row, h, n2)
        peaks[zeta] = [q["bpm"] for q in d._local_peaks(pts, 130.0, 200.0)]
        assert max(q["n2_max_over_h"] for q in pts) < 1e-8      # symmetric orbit
    expected = [60.0 * f10 / k for k in (12, 11)]               # 179.8 and 196.1 bpm
    assert len(peaks[0.01]) == 2
    # each peak sits just below its superharmonic resonance (the resonant harmonic first adds
    # to the quasi-static swing, then, past its phase flip, subtracts): within 5 bpm
    for got, want in zip(sorted(peaks[0.01]), expected):
        assert want - 5.0 < got <= want + 0.5
    assert peaks[0.05] == []                                    # damped away at ζ = 0.05
    assert math.isfinite(f10)
