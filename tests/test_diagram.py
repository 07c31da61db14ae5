"""Automatic bifurcation diagrams (casfsi.continuation.diagram, casfsi diagram).

References: the period-doubling cascade of the twin well x'' + 2ζx' − x + x³ = F cos Ωt
(ζ = 0.05, F = 0.1, studies/benchmarks/twin_well.py) computed by hand with
``switch_period_doubling`` (the manual runs), and each PD point checked by an independent
shooting computation (scipy variational equations: a Floquet multiplier −1).
"""
import json

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from casfsi import cli
from casfsi.commands import diagram as diagram_cmd
from casfsi.continuation.core import ContinuationSettings
from casfsi.continuation.diagram import BifurcationDiagram, diagram
from casfsi.continuation.periodic import frequency_response, live_problem, switch_period_doubling
from studies.benchmarks._common import oscillator

NTST = 30
SETTINGS = ContinuationSettings(ds=0.01, ds_max=0.05, max_steps=2000, newton_tol=1e-10)


def _twin_well():
    return oscillator("twin_well", zeta=0.05, F=0.1, Omega=1.6)


def _manual_cascade(system, levels):
    """PD Ω of periods 1, 2, 4, ... by hand: first PD of each branch, then its doubling."""
    fr = frequency_response(system, 1.6, 0.4, amplitude=0.1, x_rest=[1.0, 0.0], ntst=NTST,
                            settings=SETTINGS)
    cur, problem, out = fr.branch, fr.problem, []
    for level in range(levels):
        pd = cur.of_kind("PD")[0]
        out.append(pd.lam)
        if level + 1 < levels:
            cur = switch_period_doubling(cur, pd, None, problem=problem)
            problem = live_problem(cur)
    return out


def _shooting_multipliers(system, params, x0, T):
    """Floquet multipliers of the orbit through x0 over T by the variational equations."""
    n = system.n_states

    def rhs(t, y):
        x = y[:n]
        J = np.asarray(system.dfdx(t, x, params), float)
        return np.concatenate([np.asarray(system.f(t, x, params), float).ravel(),
                               (J @ y[n:].reshape(n, n)).ravel()])
    y0 = np.concatenate([x0, np.eye(n).ravel()])
    sol = solve_ivp(rhs, (0.0, T), y0, method="DOP853", rtol=1e-12, atol=1e-13)
    return np.linalg.eigvals(sol.y[n:, -1].reshape(n, n))


@pytest.fixture(scope="module")
def depth2():
    return diagram(_twin_well(), "Omega", (1.6, 0.4), depth=2, x_rest=[1.0, 0.0],
                   amplitude=0.1, ntst=NTST, settings=SETTINGS)


def _cascade_of(d):
    """First PD Ω of each depth in the diagram (the tree is a chain for the twin well)."""
    out = []
    for node in d.nodes:
        pds = [sp.lam for sp in node.branch.of_kind("PD")
               if node.start is None or abs(sp.lam - node.start.lam) > d.tol]
        if pds:
            out.append((node.depth, pds[0]))
    return [lam for _, lam in sorted(out)]


def test_depth2_reproduces_manual_period_doubling_cascade(depth2):
    d = depth2
    assert [n.depth for n in d.nodes] == [0, 1, 2] and [n.parent for n in d.nodes] == \
        [None, 0, 1]
    pm = [r["period_multiple"] for r in d.summary()["branches"]]
    assert pm == [1, 2, 4]
    manual = _manual_cascade(_twin_well(), 3)
    auto = _cascade_of(d)
    assert len(auto) == 3
    np.testing.assert_allclose(auto, manual, rtol=0, atol=1e-8)
    assert auto[0] > auto[1] > auto[2]          # the cascade accumulates towards lower Ω


def test_cascade_pd_points_have_multiplier_minus_one_by_shooting(depth2):
    system = _twin_well()
    for node in depth2.nodes:
        sp = node.branch.of_kind("PD")[0]
        T = node.branch.problem_description["period_multiple"] * 2 * np.pi / sp.lam
        params = system.params(sp.point.params)
        mu = _shooting_multipliers(system, params, sp.point.u[:system.n_states], T)
        assert np.min(np.abs(mu + 1.0)) < 1e-6


def test_summary_lists_each_special_point_once_and_round_trips(depth2, tmp_path):
    s = depth2.summary()
    pds = [r for r in s["special_points"] if r["kind"] == "PD"]
    vals = sorted(r["value"] for r in pds)
    assert len(vals) == len(set(np.round(vals, 8)))            # no duplicates
    assert {r["period_multiple"] for r in pds} == {1, 2, 4}
    assert s["branches"][1]["from"] == {"kind": "PD", "Omega": pytest.approx(
        depth2.nodes[0].branch.of_kind("PD")[0].lam, abs=0)}
    path = depth2.save(tmp_path / "tw")
    assert path.suffix == ".npz" and sorted(p.name for p in tmp_path.iterdir()) == ["tw.npz"]
    back = BifurcationDiagram.load(path)
    assert back.summary() == s
    for a, b in zip(depth2.nodes, back.nodes):
        np.testing.assert_array_equal(a.branch.lam, b.branch.lam)
        assert b.start is None or b.start.lam == a.start.lam


def test_start_point_redetection_is_merged():
    """A branch's special point at its own start parameter is listed once, on the parent."""
    d = diagram(_twin_well(), "Omega", (1.6, 0.9), depth=0, x_rest=[1.0, 0.0], amplitude=0.1,
                ntst=NTST, settings=SETTINGS)
    root = d.nodes[0]
    pd = root.branch.of_kind("PD")[0]
    from casfsi.continuation.diagram import DiagramNode
    d.nodes.append(DiagramNode(root.branch, 0, pd, 0, 1))      # a child re-detecting the PD
    recs = [r for r in d.summary()["special_points"] if r["kind"] == "PD"]
    assert len(recs) == 1 and recs[0]["node"] == 0 and recs[0]["seen_on"] == [1]


def test_plot_has_one_legend_entry_per_depth(depth2):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    ax = depth2.plot()
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert labels == ["depth 0", "depth 1", "depth 2", "stable", "unstable"]
    # units from casfsi.units: Ω in rad/s, the twin-well states non-dimensional
    assert ax.get_xlabel() == "Ω (rad/s)"
    assert ax.get_ylabel() == "max |x| (–)"
    assert {"PD"} <= {t.get_text() for t in ax.texts}
    plt.close(ax.figure)


def test_bad_input_names_the_argument():
    s = _twin_well()
    with pytest.raises(ValueError, match="param: unknown parameter 'Om'"):
        diagram(s, "Om", (1.6, 0.4))
    with pytest.raises(ValueError, match="depth must be an integer >= 0"):
        diagram(s, "Omega", (1.6, 0.4), depth=-1)
    with pytest.raises(ValueError, match=r"kinds: cannot switch at \['LP'\]"):
        diagram(s, "Omega", (1.6, 0.4), kinds=("PD", "LP"))


def test_cli_diagram_writes_json(monkeypatch, tmp_path, capsys):
    system = _twin_well()
    monkeypatch.setattr(diagram_cmd, "response_system", lambda args: (None, system,
                                                               np.array(system.defaults)))
    monkeypatch.setattr(diagram_cmd, "rest_state", lambda system, p, amp: np.array([1.0, 0.0]))
    path, save = tmp_path / "d.json", tmp_path / "d.npz"
    rc = cli.main(["diagram", "twin-well", "--param", "Omega", "--from", "1.6", "--to", "0.9",
                   "--depth", "1", "--ntst", str(NTST), "--save", str(save),
                   "--plot", str(tmp_path / "d.png"), "--json", str(path)])
    out, err = capsys.readouterr()
    assert rc == 0, err
    summ = json.loads(path.read_text())
    assert summ["n_branches"] == 2 and summ["depth"] == 1 and summ["param"] == "Omega"
    manual = _manual_cascade(system, 1)[0]
    pd = [r for r in summ["special_points"] if r["kind"] == "PD" and r["depth"] == 0]
    assert len(pd) == 1 and abs(pd[0]["value"] - manual) < 1e-8
    assert (tmp_path / "d.png").stat().st_size > 0
    assert BifurcationDiagram.load(save).summary()["special_points"] == summ["special_points"]
    assert "2 branches" in out


def test_cli_rejects_unknown_kind(monkeypatch, capsys):
    system = _twin_well()
    monkeypatch.setattr(diagram_cmd, "response_system", lambda args: (None, system,
                                                               np.array(system.defaults)))
    rc = cli.main(["diagram", "twin-well", "--param", "Omega", "--from", "1.6", "--to", "0.9",
                   "--kinds", "PD,XX"])
    assert rc == 2 and "--kinds PD,XX" in capsys.readouterr().err


@pytest.mark.slow
def test_depth3_reproduces_manual_cascade_point_for_point():
    d = diagram(_twin_well(), "Omega", (1.6, 0.4), depth=3, x_rest=[1.0, 0.0], amplitude=0.1,
                ntst=NTST, settings=SETTINGS)
    assert [n.depth for n in d.nodes] == [0, 1, 2, 3]
    manual = _manual_cascade(_twin_well(), 3)
    np.testing.assert_allclose(_cascade_of(d)[:3], manual, rtol=0, atol=1e-8)


@pytest.mark.slow
def test_tr_points_start_tori_that_save_and_load(tmp_path):
    """kinds=("TR",) on the two-mass chain (F = 0.5): one torus per TR point with a complex
    pair; its first circle's rotation number equals the Floquet angle θ/2π of the TR point
    (collocation multipliers against the CVODES stroboscopic map); the tori round-trip."""
    from studies.benchmarks._common import chain
    tst = ContinuationSettings(ds=5e-4, ds_min=1e-7, ds_max=0.05, max_steps=2, newton_tol=1e-8,
                               newton_max_iter=12)
    d = diagram(chain(2, F=0.5, Omega=1.0), "Omega", (1.0, 1.7), depth=1, kinds=("TR",),
                amplitude=0.5, ntst=20, settings=SETTINGS,
                switch_kwargs={"TR": {"harmonics": 8, "amplitude0": 5e-4, "settings": tst}})
    trs = [sp for sp in d.nodes[0].branch.of_kind("TR") if sp.data.get("theta")]
    tori = [n for n in d.nodes if n.is_torus]
    assert len(trs) >= 2 and len(tori) == len(trs)
    for n in tori:
        assert abs(n.branch.start["rotation_number"] - n.start.data["theta"] / (2 * np.pi)) \
            < 1e-6
    back = BifurcationDiagram.load(d.save(tmp_path / "tori.npz"))
    assert back.summary() == d.summary()
    assert [b.is_torus for b in back.nodes] == [n.is_torus for n in d.nodes]
    np.testing.assert_array_equal(back.nodes[1].branch.rotation_number,
                                  tori[0].branch.rotation_number)


def test_unforced_pitchfork_switches_both_halves():
    """x' = λx − x³, y' = −y: the trivial branch has a BP at λ = 0 (closed form); the diagram
    follows both halves of the other branch, x² = λ, stable, listed once."""
    import casadi as ca

    from casfsi import System
    x, lam = ca.SX.sym("x", 2), ca.SX.sym("lam")
    s = System.from_expr(ca.vertcat(lam * x[0] - x[0] ** 3, -x[1]), x, lam, param_names=["lam"],
                         defaults=[-1.0], compile=False)
    d = diagram(s, "lam", (-1.0, 1.0), depth=1,
                settings=ContinuationSettings(ds=0.05, ds_max=0.1, max_steps=200))
    bp = d.nodes[0].branch.of_kind("BP")
    assert len(bp) == 1 and abs(bp[0].lam) < 1e-9
    assert sorted(n.direction for n in d.nodes[1:]) == [-1, 1]
    signs = set()
    for n in d.nodes[1:]:
        X = np.array([p.u[0] for p in n.branch.points[1:]])
        np.testing.assert_allclose(X ** 2, n.branch.lam[1:], atol=1e-9)
        assert abs(n.branch.lam[-1] - 1.0) < 1e-9 and n.branch.stable[1:].all()
        signs.add(np.sign(X[-1]))
    assert signs == {-1.0, 1.0}
    s_ = d.summary()
    assert [r["kind"] for r in s_["special_points"]] == ["BP"]
    assert [b["family"] for b in s_["branches"]] == ["equilibria"] * 3
