"""``casfsi static``: the plate's equilibrium branch in U, thickness-scaled weights, --switch BP.

Checked against a dense determinant computed here (numpy slogdet of ∂f/∂x at the flat plate)
and against the physics of the buckled branch (deflections of the order of the thickness).
"""
import json
import math

import numpy as np
import pytest
import scipy.optimize as so

from casfsi import System, cli
from casfsi.case import load_case
from casfsi.commands.static import _pulsation


@pytest.fixture(scope="module")
def plate_run(tmp_path_factory):
    path = tmp_path_factory.mktemp("static") / "static.json"
    rc = cli.main(["static", "plate-pulsatile", "--param", "flow.U", "--to", "12",
                   "--set", "flow.U=0", "--switch", "BP", "--json", str(path)])
    return rc, json.loads(path.read_text())


def _divergence_speed(U_guess):
    """Root of det ∂f/∂x at the flat plate near U_guess (numpy, independent of the core)."""
    system = System.from_case(load_case("plate-pulsatile"))
    p = system.params({k: 0.0 for k in system.param_names if _pulsation(k)})
    iu = system.param_index("flow.U")
    x0 = np.zeros(system.n_states)

    def det(U):
        q = p.copy()
        q[iu] = U
        sign, logdet = np.linalg.slogdet(system.dfdx(0.0, x0, q))
        return sign * math.exp(logdet - ref)

    q = p.copy()
    q[iu] = U_guess - 0.05
    ref = np.linalg.slogdet(system.dfdx(0.0, x0, q))[1]
    return so.brentq(det, U_guess - 0.05, U_guess + 0.05, xtol=1e-13)


def test_static_weights_and_branch_points(plate_run):
    rc, js = plate_run
    assert rc == 0
    h = load_case("plate-pulsatile").structure.h
    assert js["weights"] == {"states": "1/h^2", "h_m": h}
    assert js["status"] == "left_range"
    bps = [sp["params"]["flow.U"] for sp in js["special_points"] if sp["kind"] == "BP"]
    assert len(bps) == 2
    # BP located to locate_tol 1e-10 in arclength (|τ_U| = 1 on the flat branch) vs brentq at
    # 1e-13 on the dense determinant; assert 1e-8 relative
    assert bps[0] == pytest.approx(_divergence_speed(7.1647), rel=1e-8)
    assert bps[1] == pytest.approx(_divergence_speed(9.636), rel=1e-8)


def test_static_switch_follows_the_buckled_branch(plate_run):
    _, js = plate_run
    sw = js["switched"]
    h = load_case("plate-pulsatile").structure.h
    U_bp = [sp["params"]["flow.U"] for sp in js["special_points"] if sp["kind"] == "BP"][0]
    assert sw["from"] == {"kind": "BP", "index": 1, "flow.U": U_bp}
    assert sw["status"] == "left_range", sw["message"]
    U = np.array(sw["branch"]["params"]["flow.U"])
    norm = np.array(sw["branch"]["norm"])
    assert U[0] == U_bp and norm[0] == 0.0  # point 0 is the BP on the flat plate
    assert U[-1] == pytest.approx(12.0, abs=1e-9)  # to the bound of the range
    # the buckled plate: off the flat state from the first step on, deflections ~ thickness
    assert np.all(norm[1:] > 0) and 0.3 * h < norm[-1] < 10 * h
    assert js["timing"]["steps"] == len(js["branch"]["norm"]) + len(norm)


def test_static_switch_index_out_of_range_is_a_user_error(capsys):
    rc = cli.main(["static", "plate-pulsatile", "--param", "flow.U", "--to", "5",
                   "--set", "flow.U=0", "--switch", "BP"])
    err = capsys.readouterr().err
    assert rc == 2 and "--switch-index 1: the branch has 0 BP point(s)" in err


def test_static_locates_every_divergence_to_30_m_s(tmp_path, capsys):
    # up to 30 m/s four real eigenvalues of the flat plate cross 0; the third and fourth only
    # 0.05 m/s apart, in one step of the run (the determinant keeps its sign across the two),
    # beside the HB test's sign change at the neutral saddle between them (rejected). All four
    # must be located; the references are the zeros of the dense determinant (numpy) found by
    # a scan at 0.01 m/s and brentq, and the unstable count by numpy eigenvalues.
    path = tmp_path / "static30.json"
    rc = cli.main(["static", "plate-pulsatile", "--param", "flow.U", "--to", "30",
                   "--set", "flow.U=0", "--json", str(path)])
    out = capsys.readouterr().out
    js = json.loads(path.read_text())
    assert rc == 0 and js["status"] == "left_range", js["message"]
    system = System.from_case(load_case("plate-pulsatile"))
    p = system.params({k: 0.0 for k in system.param_names if _pulsation(k)})
    iu = system.param_index("flow.U")
    x0 = np.zeros(system.n_states)

    def jac(U):
        q = p.copy()
        q[iu] = U
        return system.dfdx(0.0, x0, q)

    ref = np.linalg.slogdet(jac(0.0))[1]

    def det(U):
        sign, logdet = np.linalg.slogdet(jac(U))
        return sign * math.exp(logdet - ref)

    grid = np.linspace(0.0, 30.0, 3001)
    d = np.array([det(U) for U in grid])
    roots = [so.brentq(det, grid[i], grid[i + 1], xtol=1e-13)
             for i in np.flatnonzero(d[:-1] * d[1:] < 0)]
    assert len(roots) == 4
    bps = [sp["params"]["flow.U"] for sp in js["special_points"] if sp["kind"] == "BP"]
    np.testing.assert_allclose(bps, roots, rtol=1e-8)
    assert [sp["kind"] for sp in js["special_points"]] == ["BP"] * 4
    # the stored unstable counts are numpy's at every point, and 0, 1, 2, 3, 4 between the BPs
    U = np.array(js["branch"]["params"]["flow.U"])
    eigs = [np.linalg.eigvals(jac(u)) for u in U]
    direct = [int(np.sum(ev.real > 1e-9 * max(1.0, np.abs(ev).max()))) for ev in eigs]
    assert js["branch"]["n_unstable"] == direct
    assert direct[-1] == 4
    # the rejected Hopf candidates are reported, in the JSON and on stdout
    assert js["warnings"] and all(f"WARNING: {w}" in out for w in js["warnings"])
