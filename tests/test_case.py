"""Case files: loading, coordinates and labels, runtime parameters, overrides, validation."""
import copy
import math
import tomllib
from pathlib import Path

import pytest

from casfsi.case import (Case, CaseError, Coordinate, label, list_cases, load_case,
                         parse_label)
from casfsi.physics import material as mat
from casfsi.physics.friction import FrictionWarning

SHARED_CASES = Path(__file__).resolve().parent / ".." / ".." / "shared" / "spec" / "cases"
PACKAGED = Path(__file__).resolve().parent / ".." / "casfsi" / "cases"
COUNTS = {"plate-pulsatile": 29, "shell-isotropic": 51, "dacron-physiological": 51,
          "dacron-pulsewave": 51, "shell-isotropic-quiescent": 48, "dacron-modal": 22}


def _raw(name):
    with open(PACKAGED / f"{name.replace('-', '_')}.toml", "rb") as fh:
        return tomllib.load(fh)


# ---------------------------------------------------------------- reference cases
def test_packaged_cases_are_the_six_reference_cases():
    assert set(list_cases()) == set(COUNTS)


@pytest.mark.parametrize("name", sorted(COUNTS))
def test_packaged_copy_is_the_reference_file(name):
    """Same TOML content as the canonical file (comments may differ: the packaged copies point
    to docs/physics.md instead of the developers' specification)."""
    shared = SHARED_CASES / f"{name.replace('-', '_')}.toml"
    if not shared.is_file():
        pytest.skip("../shared/spec/cases not available")
    packaged = PACKAGED / shared.name
    assert tomllib.loads(packaged.read_text()) == tomllib.loads(shared.read_text())
    assert load_case(shared) == load_case(name)     # path and name give the same Case


@pytest.mark.parametrize("name, count", sorted(COUNTS.items()))
def test_coordinate_counts(name, count):
    case = load_case(name)
    assert case.basis.size == count                 # docs/physics.md §3.2/§3.3 published counts
    assert case.n_states == 2 * count
    assert sum(len(case.basis.coordinates_of(f)) for f in "uvw") == count
    assert case.name == name


def test_underscore_names_resolve_too():
    assert load_case("plate_pulsatile") == load_case("plate-pulsatile")
    with pytest.raises(CaseError, match="unknown case.*packaged"):
        load_case("no-such-case")


def test_plate_basis_is_the_published_29_dof_set_in_file_order():
    # docs/physics.md §3.2, written there as w11 w12 ... (m, n without separators)
    published = ("w11 w12 w13 w21 w22 w23 w31 w32 w33 u21 u22 u23 u24 u41 u42 u43 u44 u61 u81 "
                 "v12 v14 v16 v18 v22 v24 v32 v34 v42 v44").split()
    labels = load_case("plate-pulsatile").basis.labels
    assert sorted(labels) == sorted(f"{s[0]}{s[1]},{s[2]}" for s in published)
    # order: fields as in the file (w, u, v), group by group, n outer, m fastest
    assert labels[:4] == ("w1,1", "w2,1", "w3,1", "w1,2")
    assert labels[9:14] == ("u2,1", "u4,1", "u2,2", "u4,2", "u2,3")
    assert labels[17:19] == ("u6,1", "u8,1")
    assert labels[19:24] == ("v1,2", "v1,4", "v1,6", "v1,8", "v2,2")


def test_shell_order_and_families():
    c = load_case("shell-isotropic-quiescent").basis
    assert c.labels[:5] == ("u1,2,c", "u3,2,c", "u5,2,c", "u7,2,c", "u1,2,s")
    w = c.coordinates_of("w")
    assert [x.n for x in w].count(0) == 6 and all(x.family is None for x in w if x.n == 0)
    assert c.index("w1,0") == c.labels.index("w1,0")


@pytest.mark.parametrize("name", sorted(COUNTS))
def test_labels_round_trip(name):
    coords = load_case(name).basis.coordinates
    assert all(parse_label(label(c)) == c for c in coords)
    assert len({label(c) for c in coords}) == len(coords)


def test_label_forms():
    assert label(Coordinate("w", 1, 2, "c")) == "w1,2,c"
    assert label(Coordinate("u", 3, 0)) == "u3,0"
    assert parse_label("w1,1") == Coordinate("w", 1, 1, None)
    assert parse_label("v2,4,s") == Coordinate("v", 2, 4, "s")
    for bad in ("x1,1", "w1", "w1,2,q", "w,1,1"):
        with pytest.raises(CaseError, match="label"):
            parse_label(bad)


# ---------------------------------------------------------------- derived inputs
def test_dacron_modal_material_is_reciprocal_with_huber_G():
    m = load_case("dacron-modal").material
    nu_xt = 0.3 * 0.53e6 / 7.15e6
    G = math.sqrt(0.53e6 * 7.15e6) / (2 * (1 + math.sqrt(nu_xt * 0.3)))   # physics.md §2, by hand
    assert m.G == pytest.approx(G, rel=1e-14)
    d = 1 - nu_xt * 0.3
    assert m.Q == pytest.approx((0.53e6 / d, 0.3 * 0.53e6 / d, 7.15e6 / d, G), rel=1e-14)


def test_isotropic_material_Q():
    m = load_case("shell-isotropic").material
    assert m.Q == pytest.approx(mat.isotropic_Q(10.0e6, 0.27), rel=1e-15)
    assert m.Q[0] == pytest.approx(10.0e6 / (1 - 0.27 ** 2), rel=1e-14)


def test_runtime_parameters_of_the_physiological_case():
    p = load_case("dacron-physiological").runtime_parameters()
    assert p["flow.Omega"] == pytest.approx(2 * math.pi, rel=1e-15)      # 60 bpm
    assert p["flow.a_v[1]"] == 0.14994 and p["flow.b_v[8]"] == 0.0003    # 1-based harmonics
    assert p["pressure.b_p[1]"] == 3700.1
    # Moens–Korteweg sqrt(E_t h / (2 rho_F R)) = 11.727 m/s (case comment: 11.7)
    assert p["flow.wave_speed"] == pytest.approx(math.sqrt(12e6 * 0.361e-3 / (2 * 1050 * 0.015)))
    assert p["viscous.friction_factor"] == 0.097
    assert p["structure.preload_Nx"] == 0.0
    assert len(p) == 2 + 16 + 1 + 1 + 16 + 1 + 1 + 1
    assert "flow.wave_speed" not in load_case("shell-isotropic").runtime_parameters()


def test_friction_rule_is_resolved_to_the_published_value():
    c = load_case("shell-isotropic", {"viscous.friction_factor": "mean-peak-average"})
    # docs/physics.md §6: f = 0.068 (3 decimals) from the rest waveform, whose peak is 0.61 m/s
    assert c.flow.peak == pytest.approx(0.61, abs=5e-5)
    assert c.viscous.rule == "mean-peak-average"
    assert c.runtime_parameters()["viscous.friction_factor"] == pytest.approx(0.068, abs=5e-4)


def test_peak_rescaling_of_the_dacron_waveform_gives_the_isotropic_case():
    # physics.md §10: shell-isotropic = stand-in (dacron cases) rescaled to U = 0.07387, peak 0.61
    c = load_case("dacron-physiological", {"flow.U": 0.07387, "flow.U_peak": 0.61})
    ref = load_case("shell-isotropic").flow
    # file values rounded to 5 decimals with s_v to 4 decimals: |error| <= 1.7e-5; assert 2e-5
    assert c.flow.a_v == pytest.approx(ref.a_v, abs=2e-5)
    assert c.flow.b_v == pytest.approx(ref.b_v, abs=2e-5)
    assert c.flow.peak == pytest.approx(0.61, rel=1e-10)
    # overriding a coefficient of a rescaled waveform acts on the reported (rescaled) value
    c2 = c.with_overrides({"flow.a_v[2]": -0.05})
    assert c2.flow.a_v[2 - 1] == -0.05 and c2.flow.a_v[0] == c.flow.a_v[0]


def test_defaults_that_depend_on_other_keys():
    assert load_case("shell-isotropic").structure.axial_correction is True      # springs
    assert load_case("dacron-modal").structure.axial_correction is False        # immovable
    assert load_case("plate-pulsatile").pressure.gradient_load is True          # pulsating
    steady = load_case("plate-pulsatile", {"flow.waveform": "steady", "flow.ratio": None})
    assert steady.pressure.gradient_load is False


# ---------------------------------------------------------------- overrides
def test_runtime_overrides():
    case = load_case("shell-isotropic")
    c = case.with_overrides({"flow.U": 0.2, "flow.a_v[3]": 0.01, "pressure.p_mean": 1.0e4,
                             "damping.zeta[w1,0]": 0.3})
    p = c.runtime_parameters()
    assert (p["flow.U"], p["flow.a_v[3]"], p["pressure.p_mean"]) == (0.2, 0.01, 1.0e4)
    assert p["damping.zeta"] == 0.12 and p["damping.zeta[w1,0]"] == 0.3
    assert c.damping.parameter_name("w1,0") == "damping.zeta[w1,0]"
    assert c.damping.parameter_name("w3,0") == "damping.zeta"
    assert c.damping.zeta_of("w1,0") == 0.3
    assert case.flow.U == 0.07387                                  # the original is unchanged
    c3 = c.with_overrides({"damping.zeta": 0.05})                  # sets the table's default
    assert c3.runtime_parameters()["damping.zeta"] == 0.05
    assert c3.runtime_parameters()["damping.zeta[w1,0]"] == 0.3


def test_omega_override_replaces_bpm_and_build_time_override():
    c = load_case("dacron-physiological", {"flow.Omega": 10.0, "structure.h": 0.5e-3,
                                           "material.law": "reciprocal"})
    assert c.flow.Omega == 10.0 and c.flow.Omega_bpm is None
    assert c.structure.h == 0.5e-3 and c.material.law == "reciprocal"
    assert c.wave_speed == pytest.approx(math.sqrt(12e6 * 0.5e-3 / (2 * 1050 * 0.015)))


@pytest.mark.parametrize("key, value, match", [
    ("flow.a_v[9]", 0.1, r"flow\.a_v\[9\]: harmonic index must be 1\.\.8"),
    ("flow.a_v[0]", 0.1, r"1-based"),
    ("flow.speed", 1.0, r"flow\.speed: unknown key.*valid"),
    ("damping.zeta[w13,0]", 0.1, r"damping\.zeta\.w13,0: not a coordinate"),
    ("structure.h", -0.001, r"structure\.h: must be > 0, got -0\.001"),
    ("flow.U[1]", 1.0, r"indexed overrides"),
    ("flow.U", 0.0, r"^viscous\.friction_factor: .*nonzero flow"),   # with the rule below
])
def test_bad_overrides(key, value, match):
    with pytest.raises(CaseError, match=match):
        load_case("shell-isotropic", {"viscous.friction_factor": "laminar"}).with_overrides(
            {key: value})


# ---------------------------------------------------------------- validation
def _set(raw, key, value):
    *path, last = key.split(".")
    node = raw
    for p in path:
        node = node[p]
    if value is _DEL:
        del node[last]
    else:
        node[last] = value


_DEL = object()

BAD = [  # (case, key, value, expected message start)
    ("plate-pulsatile", "colour", "red", r"^colour: unknown key in top level; valid: \['basis'"),
    ("plate-pulsatile", "structure.L", 1.0, r"^structure\.L: unknown key.*valid: \['a', 'b', 'h'"),
    ("plate-pulsatile", "structure.h", _DEL, r"^structure\.h: missing"),
    ("plate-pulsatile", "structure.h", -0.001, r"^structure\.h: must be > 0, got -0\.001"),
    ("plate-pulsatile", "structure.a", 0.0, r"^structure\.a: must be > 0"),
    ("plate-pulsatile", "structure.b", -1.0, r"^structure\.b: must be > 0"),
    ("plate-pulsatile", "structure.h", "thin", r"^structure\.h: must be a number"),
    ("shell-isotropic", "structure.R", 0.0, r"^structure\.R: must be > 0"),
    ("shell-isotropic", "structure.L", -0.1, r"^structure\.L: must be > 0"),
    ("shell-isotropic", "structure.k_axial", _DEL, r"^structure\.k_axial: missing"),
    ("dacron-modal", "structure.k_rot", 1.0, r"^structure\.k_rot: only with ends = 'springs'"),
    ("dacron-modal", "structure.axial_end", "penalty", r"^structure\.k_penalty: must be > 0"),
    ("shell-isotropic", "structure.axial_end", "sine", r"^structure\.axial_end: only with"),
    ("shell-isotropic", "structure.kind", "beam", r"^structure\.kind: must be one of"),
    ("plate-pulsatile", "material.rho", 0.0, r"^material\.rho: must be > 0"),
    ("plate-pulsatile", "material.E", -1.0, r"^material\.E: must be > 0"),
    ("plate-pulsatile", "material.nu", 0.5, r"^material\.nu: must be in \(-1, 0\.5\)"),
    ("plate-pulsatile", "material.nu", -1.2, r"^material\.nu: must be in"),
    ("plate-pulsatile", "material.law", "reciprocal", r"^material\.law: unknown key"),
    ("dacron-modal", "material.E_x", 0.0, r"^material\.E_x: must be > 0"),
    ("dacron-modal", "material.nu_theta_x", 4.5, r"^material: stiffness not positive definite"),
    ("dacron-modal", "material.law", "voigt", r"^material\.law: must be one of"),
    ("dacron-modal", "material.G", "guess", r"^material\.G: must be a number"),
    ("plate-pulsatile", "fluid.rho", -1.0, r"^fluid\.rho: must be > 0"),
    ("plate-pulsatile", "fluid.H", _DEL, r"^fluid\.H: missing"),
    ("plate-pulsatile", "fluid.kind", "internal", r"^fluid\.kind: 'internal' is for shells"),
    ("plate-pulsatile", "fluid.potential", "panel", r"^fluid\.potential: must be one of"),
    ("shell-isotropic", "fluid.kind", "channel", r"^fluid\.kind: 'channel' is for plates"),
    ("shell-isotropic", "fluid.viscosity", 0.0, r"^fluid\.viscosity: must be > 0"),
    ("plate-pulsatile", "basis.w", [], r"^basis\.w: must be a non-empty list"),
    ("plate-pulsatile", "basis.w", [{"m": [], "n": [1]}], r"^basis\.w: empty m or n"),
    ("plate-pulsatile", "basis.w", [{"m": [1, 1], "n": [1]}], r"^basis\.w: duplicated .*'w1,1'"),
    ("plate-pulsatile", "basis.w", [{"m": [0, 1], "n": [1]}], r"^basis\.w\.m: must be >= 1"),
    ("plate-pulsatile", "basis.w", [{"m": [1], "n": [0]}], r"^basis\.w\.n: must be >= 1"),
    ("plate-pulsatile", "basis.w", [{"m": [1.5], "n": [1]}], r"^basis\.w\.m: must be a list of int"),
    ("plate-pulsatile", "basis.w", [{"m": [1], "n": [1], "family": "c"}],
     r"^basis\.w\.family: unknown key"),
    ("plate-pulsatile", "basis.q", [{"m": [1], "n": [1]}], r"^basis\.q: unknown key"),
    ("shell-isotropic", "basis.w", [{"m": [1], "n": [0], "family": "c"}],
     r"^basis\.w\.family: axisymmetric groups"),
    ("shell-isotropic", "basis.w", [{"m": [1], "n": [2]}], r"^basis\.w\.family: missing"),
    ("shell-isotropic", "basis.w", [{"m": [1], "n": [-2], "family": "c"}],
     r"^basis\.w\.n: must be >= 0"),
    ("shell-isotropic", "basis.w", _DEL, r"^basis\.w: missing or empty"),
    ("shell-isotropic", "flow.b_v", [0.1], r"^flow\.b_v: has 1 entries, flow\.a_v has 8"),
    ("shell-isotropic", "pressure.a_p", [1.0], r"^pressure\.b_p: has 8 entries"),
    ("shell-isotropic", "flow.a_v", _DEL, r"^flow\.a_v: missing"),
    ("shell-isotropic", "flow.waveform", "square", r"^flow\.waveform: must be one of"),
    ("shell-isotropic", "flow.Omega_bpm", 60.0, r"^flow\.Omega: give either"),
    ("shell-isotropic", "flow.ratio", 0.1, r"^flow\.ratio: only with waveform = 'harmonic'"),
    ("plate-pulsatile", "flow.ratio", _DEL, r"^flow\.ratio: missing"),
    ("plate-pulsatile", "flow.wave_speed", 5.0, r"^flow\.wave_speed: pulse-wave .* shells only"),
    ("shell-isotropic", "flow.wave_speed", -3.0, r"^flow\.wave_speed: must be > 0"),
    ("shell-isotropic", "flow.U_peak", 0.05, r"^flow\.U_peak: must exceed flow\.U"),
    ("plate-pulsatile", "pressure.gradient_reference", "outlet",
     r"^pressure\.gradient_reference: must be one of"),
    ("shell-isotropic", "pressure.gradient_load", True, r"^pressure\.gradient_load: unknown key"),
    ("shell-isotropic", "pressure.follower", 1, r"^pressure\.follower: must be true or false"),
    ("shell-isotropic", "damping.zeta", {"w1,0": 0.1}, r"^damping\.zeta\.default: missing"),
    ("shell-isotropic", "damping.zeta", {"default": 0.1, "w2,3,c": 0.2},
     r"^damping\.zeta\.w2,3,c: not a coordinate"),
    ("shell-isotropic", "damping.zeta", {"default": 0.1, "zz": 0.2}, r"^damping\.zeta\.zz: malformed"),
    ("shell-isotropic", "damping.zeta", -0.1, r"^damping\.zeta: must be >= 0"),
    ("shell-isotropic", "damping.zeta", "qlv", r"^damping\.zeta: 'qlv' needs a \[qlv\]"),
    ("shell-isotropic", "damping.omega_ref", "modal", r"^damping\.omega_ref: must be one of"),
    ("shell-isotropic", "viscous.friction_factor", "moody", r"^viscous\.friction_factor: must be"),
    ("shell-isotropic", "viscous.friction_factor", -0.1, r"^viscous\.friction_factor: must be >= 0"),
    ("plate-pulsatile", "viscous", {"friction_factor": 0.1}, r"^viscous: only for shells"),
    ("shell-isotropic", "pulse_wave", {"flux_terms": ["F4"]}, r"^pulse_wave\.flux_terms: must be"),
    ("plate-pulsatile", "pulse_wave", {"io_terms": True}, r"^pulse_wave: only for shells"),
    ("shell-isotropic", "modes", {"flow": "peak"}, r"^modes\.flow: must be one of"),
    ("dacron-modal", "imperfection.w0", [{"m": 124, "n": 2, "amplitude": 1e-4}],
     r"^imperfection\.w0\.family: missing"),
    ("dacron-modal", "imperfection.w0", [{"m": 0, "n": 0, "amplitude": 1e-4}],
     r"^imperfection\.w0\.m: must be >= 1"),
    ("plate-pulsatile", "name", "", r"^name: must be a non-empty string"),
]


@pytest.mark.parametrize("name, key, value, match", BAD,
                         ids=[f"{b[0]}:{b[1]}" for b in BAD])
def test_bad_input_raises_case_error_naming_the_key(name, key, value, match):
    raw = _raw(name)
    Case.from_dict(copy.deepcopy(raw))                    # the unmodified case is valid
    _set(raw, key, value)
    with pytest.raises(CaseError, match=match):
        Case.from_dict(raw)


def test_friction_rule_needs_viscosity():
    raw = _raw("shell-isotropic")
    del raw["fluid"]["viscosity"]
    raw["viscous"]["friction_factor"] = "colebrook"
    with pytest.raises(CaseError, match=r"^fluid\.viscosity: missing"):
        Case.from_dict(raw)


def test_invalid_toml_file(tmp_path):
    p = tmp_path / "bad.toml"
    p.write_text("name = \n")
    with pytest.raises(CaseError, match="invalid TOML"):
        load_case(p)
    with pytest.raises(CaseError, match="file not found"):
        load_case(tmp_path / "missing.toml")


def test_qlv_damping_flux_terms_and_hashing():
    raw = _raw("shell-isotropic")
    raw["damping"]["zeta"] = "qlv"
    raw["qlv"] = {"C": 0.1641e6, "theta": {"tau1": 0.005, "tau2": 300.0, "a": 0.0437},
                  "x": {"tau1": 0.007, "tau2": 400.0, "a": 0.0301}}
    raw["pulse_wave"] = {"flux_terms": True, "outlet": "L"}
    c = Case.from_dict(raw)
    assert c.damping.qlv and c.damping.parameter_name("w1,0") is None
    assert not any(k.startswith("damping.") for k in c.runtime_parameters())
    assert c.pulse_wave.flux_terms == ("F1", "F2", "F3") and c.pulse_wave.outlet == "L"
    base = load_case("shell-isotropic")
    assert c != base and hash(base) == hash(load_case("shell-isotropic"))
    assert len({base, load_case("shell-isotropic"), c}) == 2


def test_every_schema_key_is_accepted_shell():
    # all keys of the case README and of the schema of docs/cases.md (shell side)
    raw = _raw("dacron-modal")
    raw["structure"].update(axial_correction=True, axial_end="penalty", k_penalty=1e6,
                            preload_form="w-only", thickness_coupling=False)
    raw["material"]["law"] = "symmetric-nu"
    raw["basis"]["v"] = [{"m": [1, 2], "n": [2], "family": "s"}]
    raw["imperfection"] = {"w0": [{"m": 1, "n": 2, "amplitude": 1e-5, "family": "s"}],
                           "bare_w0_terms": False}
    raw["fluid"]["viscosity"] = 3.6e-6
    raw["flow"] = {"U": 0.1, "waveform": "fourier", "Omega_bpm": 90.0, "a_v": [0.05],
                   "b_v": [0.05], "wave_speed": 5.0, "U_peak": 0.3, "scale": 2.0}
    raw["pressure"].update(a_p=[100.0], b_p=[50.0], follower=True)
    raw["viscous"] = {"friction_factor": "colebrook", "roughness": 2.1e-9,
                      "pressure_drop_form": "integral", "pressure_drop": False,
                      "wall_traction": False, "traction_acceleration": False}
    raw["damping"] = {"zeta": {"default": 0.02, "w1,0": 0.05}, "omega_ref": "eigen"}
    raw["pulse_wave"] = {"io_terms": False, "load_terms": False, "flux_terms": ["F1", "F3"],
                         "outlet": "L"}
    raw["modes"] = {"flow": "mean"}
    raw["continuation"] = {"ntst": 20, "ds": 0.01}
    raw["qlv"] = {"C": 0.1641e6, "c": {"0,2": 799.2}}
    with pytest.warns(FrictionWarning, match="colebrook: Re = 1611"):   # 2R·0.2/ν, laminar
        c = Case.from_dict(raw)
    s = c.structure
    assert (s.axial_end, s.k_penalty, s.preload_form, s.thickness_coupling) == (
        "penalty", 1e6, "w-only", False)
    assert c.material.law == "symmetric-nu" and c.imperfection.bare_w0_terms is False
    assert c.basis.labels[-2:] == ("v1,2,s", "v2,2,s")
    # U_peak: coefficients × (0.3 − 0.1)/max(0.05 cos + 0.05 sin) = × 0.2/(0.05√2); then × 2
    assert c.flow.a_v[0] == pytest.approx(2 * 0.05 * 0.2 / (0.05 * math.sqrt(2)), rel=1e-9)
    assert c.flow.U == pytest.approx(0.2) and c.flow.peak == pytest.approx(0.6, rel=1e-9)
    assert c.flow.Omega == pytest.approx(3 * math.pi) and c.wave_speed == 5.0
    assert c.pressure.follower and c.viscous.rule == "colebrook"
    assert (c.viscous.pressure_drop_form, c.viscous.pressure_drop, c.viscous.wall_traction,
            c.viscous.traction_acceleration) == ("integral", False, False, False)
    assert c.damping.omega_ref == "eigen" and c.damping.zeta_of("w1,0") == 0.05
    assert c.pulse_wave == type(c.pulse_wave)(False, False, ("F1", "F3"), "L")
    assert c.modes.flow == "mean" and c.continuation["ntst"] == 20 and c.qlv["C"] == 0.1641e6


def test_every_schema_key_is_accepted_plate():
    raw = _raw("plate-pulsatile")
    raw["fluid"].update(potential="exact", viscosity=1e-6, gyroscopic_form="projected")
    raw["pressure"] = {"p_mean": 10.0, "a_p": [1.0], "b_p": [0.0], "gradient_load": False,
                       "gradient_reference": "mid", "follower": True}
    raw["imperfection"] = {"w0": [{"m": 1, "n": 1, "amplitude": 1e-4}]}
    raw["modes"] = {"flow": "mean"}
    c = Case.from_dict(raw)
    assert (c.fluid.potential, c.fluid.viscosity, c.fluid.gyroscopic_form) == (
        "exact", 1e-6, "projected")
    assert (c.pressure.gradient_load, c.pressure.gradient_reference) == (False, "mid")
    assert c.imperfection.w0[0].amplitude == 1e-4 and c.imperfection.w0[0].family is None
    assert list(c.runtime_parameters())[-3:] == ["pressure.a_p[1]", "pressure.b_p[1]",
                                                 "damping.zeta"]
