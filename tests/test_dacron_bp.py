"""BP threshold of claim 3 (studies._dacron_bp) without propagation, on the 16-dof claim basis.

Independent reference: the CVODES monodromy matrix of the variational equations
(casfsi.continuation.floquet.monodromy_by_integration, tol 1e-12) of the collocation orbit,
at the located one-parameter BP and at the BP-curve point of largest ζ: the antisymmetric
(n = 2) block must have a multiplier at +1 there, with an eigenvector entirely in the n = 2
states, and the axisymmetric block none.
"""
import numpy as np
import pytest

pytestmark = pytest.mark.slow      # ≈ 3-5 min CPU (Ω run, BP curve, two CVODES monodromies)


@pytest.fixture(scope="module")
def infinite(tmp_path_factory):
    from studies._dacron_bp import BPSettings, bp_threshold
    from studies.dacron_pulsewave import Models
    bs = BPSettings()
    case = next(c for c in bs.cases if c.c0 == "infinite")
    return bp_threshold(Models(False), case, bs, tmp_path_factory.mktemp("bp_runs"))


def test_symmetry_declaration_is_the_n2_sign_change():
    from studies._dacron_bp import odd_state_labels

    class Fake:
        labels = ["w1,0", "w1,2,c", "u1,0", "v1,2,c", "w1,0_dot", "w1,2,c_dot", "u1,0_dot",
                  "v1,2,c_dot"]
    assert odd_state_labels(Fake()) == ["w1,2,c", "v1,2,c", "w1,2,c_dot", "v1,2,c_dot"]


def test_located_bp_is_an_antisymmetric_multiplier_plus_one_by_cvodes(infinite):
    r = infinite
    assert r["equivariant"] and r["start_orbit_odd_max"] == 0.0   # the orbit is in Fix(S)
    bp = r["bp"]
    assert bp["n2_share"] > 0.99
    chk = bp["cvodes_check"]
    assert chk["periodicity_defect"] < 1e-6          # the collocation orbit is the orbit
    assert chk["block_coupling"] < 1e-8              # n = 0 and n = 2 blocks decouple on it
    assert chk["odd_distance_to_1"] < 1e-5           # the BP: odd multiplier +1
    assert chk["even_distance_to_1"] > 1e-2          # not a fold of the symmetric orbit
    assert chk["eigenvector_n2_share"] > 0.999


def test_bp_curve_turns_and_its_tip_keeps_the_multiplier(infinite):
    cur = infinite["curve"]
    assert cur["turned"]
    ze = np.array(cur["params"]["damping.zeta"])
    assert cur["zeta_bp"] >= ze.max() - 1e-12 and cur["zeta_bp"] > infinite["zeta_start"]
    assert cur["max_point"]["odd_max"] == 0.0
    chk = infinite["cvodes_check"]
    assert chk["periodicity_defect"] < 1e-6
    assert chk["odd_distance_to_1"] < 1e-5
    assert chk["eigenvector_n2_share"] > 0.999
    assert abs(chk["zeta"] - cur["zeta_bp"]) < 0.05 * cur["zeta_bp"]
