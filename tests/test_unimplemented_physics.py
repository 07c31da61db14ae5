"""No silent omission: input combinations the model builder does not represent fail loudly
(the always-empty ``unimplemented_physics`` list was removed: every input the schema accepts is
modelled, pulse-wave propagation by casfsi.physics.pulse_wave, docs/physics.md §7)."""
import pytest

from casfsi import load_case


def test_unsupported_wave_combinations_fail_loudly():
    from casfsi.model.lagrange import model_from_case
    small = {"basis.w": [{"m": [1, 2], "n": [0]}], "basis.u": [{"m": [1], "n": [0]}],
             "basis.v": [{"m": [1], "n": [2], "family": "c"}]}
    with pytest.raises(NotImplementedError, match="flux_terms"):
        model_from_case(load_case("dacron-pulsewave", dict(small, **{
            "pulse_wave.flux_terms": True, "pulse_wave.outlet": "L"})))
