"""No silent omission: inputs the model builder does not represent are reported; pulse-wave
propagation (docs/physics.md §7) is represented now (casfsi.physics.pulse_wave), so nothing is."""
import pytest

from casfsi import load_case
from casfsi.model.lagrange import unimplemented_physics


@pytest.mark.parametrize("name", ["dacron-pulsewave", "dacron-physiological", "shell-isotropic",
                                  "plate-pulsatile", "dacron-modal"])
def test_no_case_reports_unrepresented_physics(name):
    assert unimplemented_physics(load_case(name)) == []


def test_unsupported_wave_combinations_fail_loudly():
    from casfsi.model.lagrange import model_from_case
    small = {"basis.w": [{"m": [1, 2], "n": [0]}], "basis.u": [{"m": [1], "n": [0]}],
             "basis.v": [{"m": [1], "n": [2], "family": "c"}]}
    with pytest.raises(NotImplementedError, match="flux_terms"):
        model_from_case(load_case("dacron-pulsewave", dict(small, **{
            "pulse_wave.flux_terms": True, "pulse_wave.outlet": "L"})))
