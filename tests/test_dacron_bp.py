"""BP threshold of claim 3 (studies._dacron_bp) without propagation, on the 16-dof claim basis.

Independent reference: the CVODES monodromy matrix of the variational equations
(casfsi.continuation.floquet.monodromy_by_integration, tol 1e-12) of the collocation orbit,
at the located one-parameter BP and at the BP-curve point of largest ζ: the antisymmetric
(n = 2) block must have a multiplier at +1 there, with an eigenvector entirely in the n = 2
states, and the axisymmetric block none; the same for orbits computed by CVODES alone (no
collocation) at two more curve points. Second method for the threshold: one-parameter Ω runs
(determinant test of the full collocation Jacobian, no symmetry declared) at ζ_BP ∓ (ζ_BP − ζ_start)/2:
two n = 2 BPs, at the Ω where the curve crosses that ζ, with a real multiplier above +1
between them below; none above.
"""
import numpy as np
import pytest

pytestmark = pytest.mark.slow      # 146 s wall at load 5-11 (Ω runs, BP curve, four CVODES monodromies)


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
    # the orbit is in Fix(S) up to the round-off of the collocation Newton (states ~0.7)
    assert r["equivariant"] and r["start_orbit_odd_max"] < 1e-14
    bp = r["bp"]
    assert bp["n2_share"] > 0.99
    # the located point may leave Fix(S) only by round-off of the singular corrector
    assert bp["located_odd_max"] < 1e-5 * bp["located_even_max"]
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


def test_cvodes_alone_orbits_on_the_curve_have_the_odd_multiplier_plus_one(infinite):
    checks = infinite["cvodes_alone_checks"]
    assert {c["side"] for c in checks} == {"left", "right"}    # both sides of the tip
    for c in checks:
        assert c["odd_grown_per_chunk"] < 1e-10                 # stays in Fix(S)
        assert c["periodicity_defect"] < 1e-6                   # CVODES reached the orbit
        assert c["odd_distance_to_1"] < 1e-5                    # on the BP curve: μ_odd = +1
        assert c["even_distance_to_1"] > 1e-2
        assert c["eigenvector_n2_share"] > 0.999


def test_one_parameter_runs_bracket_the_bp_threshold(infinite):
    br = infinite["bracket"]
    zbp, w = infinite["curve"]["zeta_bp"], infinite["curve"]["Omega_tip_over_omega10"]
    assert br["zeta_below"] < zbp < br["zeta_above"]
    below, above = br["below"], br["above"]
    assert len(below["n2_bps"]) == 2 and all(d["n2_share"] > 0.99 for d in below["n2_bps"])
    # the pair sits where the two-parameter curve crosses ζ_below (Ω/ω1,0, to 2e-3)
    got = sorted(d["Omega_over_omega10"] for d in below["n2_bps"])
    want = sorted(br["curve_Omega_over_omega10_at_below"])
    assert np.allclose(got, want, atol=2e-3)
    assert got[0] < w < got[1]
    # a real multiplier above +1 only between the two BPs (inside the tongue)
    unst = below["mu_above_1_Omega_over_omega10"]
    assert unst and all(got[0] - 1e-9 <= x <= got[1] + 1e-9 for x in unst)
    assert above["n2_bps"] == [] and above["mu_above_1_Omega_over_omega10"] == []
    assert br["confirmed"]


def test_claim_rows_fit_the_claim_record(infinite):
    from studies._dacron_bp import claim_rows
    from studies.claims import claim_record
    rows, sps, text = claim_rows({"results": {"infinite": infinite}})
    rec = claim_record(3, "contradicted", text, rows, sps)
    assert rec["rows"][0]["casfsi"] == infinite["curve"]["zeta_bp"]
    assert sps[0]["kind"] == "BP" and abs(sps[0]["ratio"] - infinite["curve"]
                                          ["Omega_tip_over_omega10"]) < 1e-12
