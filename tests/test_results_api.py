"""Results API of Branch: table / to_dataframe, y(parameter), orbit(i), load(path, system=).

Independent checks: the orbit against scipy's solve_ivp of the Duffing ODE started at the
orbit's x(0); the table's extrema against the branch record computed by the problem's
polished extrema (a second evaluation path: the table reads record fields, the check
recomputes the maximum from the orbit's fine samples).
"""
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from casfsi.continuation.branch import Branch
from casfsi.continuation.core import ContinuationSettings
from casfsi.continuation.periodic import frequency_response
from studies.benchmarks._common import oscillator

ZETA, ALPHA, F = 0.05, 1.0, 0.1


def _duffing_rhs(Omega):
    def rhs(t, y):
        x, v = y
        return [v, -2 * ZETA * v - x - ALPHA * x ** 3 + F * np.cos(Omega * t)]
    return rhs


@pytest.fixture(scope="module")
def duffing():
    system = oscillator("duffing", zeta=ZETA, alpha=ALPHA, F=F, Omega=0.8, compile=False)
    st = ContinuationSettings(ds=0.05, ds_max=0.05, max_steps=60)
    fr = frequency_response(system, 0.8, 1.4, ntst=40, ncol=4, settings=st)
    assert fr.branch is not None and len(fr.branch) > 10
    return system, fr.branch


def test_table_columns_match_record_and_parameters(duffing):
    system, br = duffing
    tab = br.table()
    assert len(tab) == len(br.points)
    for name in system.param_names:
        assert name in tab.dtype.names
    np.testing.assert_array_equal(tab["Omega"], br.lam)
    np.testing.assert_array_equal(tab["F"], np.full(len(br), F))
    np.testing.assert_array_equal(tab["max:x"], [p.record["max"]["x"] for p in br.points])
    np.testing.assert_array_equal(tab["min:v"], [p.record["min"]["v"] for p in br.points])
    np.testing.assert_array_equal(tab["norm"], br.y("norm"))
    np.testing.assert_array_equal(tab["stable"], br.stable)
    np.testing.assert_array_equal(tab["period"], 2 * np.pi / br.lam)
    # the max of x from the orbit's fine samples (independent of the polished extrema)
    for i in (0, len(br) // 2, -1):
        _, x = br.orbit(i, n=4001)
        assert abs(x[:, 0].max() - tab["max:x"][i]) < 1e-6
    # special kinds on their rows, "" elsewhere
    assert set(tab["special"][[sp.index for sp in br.special]]) == \
        {sp.kind.value for sp in br.special}
    assert sum(1 for k in tab["special"] if k) == len({sp.index for sp in br.special})
    assert "LP" in set(tab["special"])          # the hardening folds near Ω ≈ 1.16, 1.23
    # y() accepts parameters
    np.testing.assert_array_equal(br.y("Omega"), br.lam)
    np.testing.assert_array_equal(br.y("zeta"), np.full(len(br), ZETA))
    with pytest.raises(ValueError, match="unknown quantity 'nope'"):
        br.y("nope")


def test_to_dataframe_or_import_error_naming_the_extra(duffing):
    _, br = duffing
    try:
        import pandas  # noqa: F401
    except ImportError:
        with pytest.raises(ImportError, match=r"casfsi\[pandas\]"):
            br.to_dataframe()
        return
    df = br.to_dataframe()
    np.testing.assert_array_equal(df["max:x"].to_numpy(), br.table()["max:x"])
    assert list(df.columns) == list(br.table().dtype.names)


def test_orbit_solves_the_ode_and_is_periodic(duffing):
    _, br = duffing
    for i in (3, len(br) // 2):
        Omega = br.points[i].lam
        t, x = br.orbit(i)
        T = 2 * np.pi / Omega
        assert t[0] == 0.0 and abs(t[-1] - T) < 1e-12
        np.testing.assert_allclose(x[-1], x[0], atol=1e-10)
        sol = solve_ivp(_duffing_rhs(Omega), (0.0, T), x[0], t_eval=t, method="DOP853",
                        rtol=1e-12, atol=1e-13)
        assert sol.success
        assert np.max(np.abs(sol.y.T - x)) < 1e-6


def test_load_with_system_restores_the_live_problem(duffing, tmp_path):
    system, br = duffing
    path = br.save(tmp_path / "duffing.npz")
    bare = Branch.load(path)
    with pytest.raises(ValueError, match="system="):
        bare.orbit(0)
    loaded = Branch.load(path, system=system, compile=False)
    i = len(br) // 2
    t0, x0 = br.orbit(i)
    t1, x1 = loaded.orbit(i)
    np.testing.assert_array_equal(t0, t1)
    np.testing.assert_array_equal(x0, x1)
    np.testing.assert_array_equal(loaded.problem.mesh, br.problem.mesh)
    # the rebuilt problem is live: the saved point solves its equations
    pt = loaded.points[i]
    assert np.max(np.abs(loaded.problem.residual(pt.u, pt.lam))) < 1e-8
    other = oscillator("twin_well", compile=False)  # another right-hand side
    with pytest.raises(ValueError, match="not the system"):
        Branch.load(path, system=other)


def test_loaded_branch_resumes_with_the_rebuilt_problem(duffing, tmp_path):
    from casfsi.continuation.core import resume_branch
    system, br = duffing
    loaded = Branch.load(br.save(tmp_path / "d.npz"), system=system, compile=False)
    i = 10
    new = resume_branch(loaded, i, max_steps=3)
    assert new.status == "max_steps" and len(new) == i + 4
    for j in range(i, len(new)):      # every new point is a periodic orbit of the ODE
        pt = new.points[j]
        t, x = new.orbit(j)
        sol = solve_ivp(_duffing_rhs(pt.lam), (0.0, t[-1]), x[0], method="DOP853",
                        rtol=1e-12, atol=1e-13)
        assert np.max(np.abs(sol.y[:, -1] - x[0])) < 1e-6


def _monodromy(Omega, F_, x0):
    """Monodromy matrix of the Duffing ODE over one forcing period, by scipy (variational
    equations), started at x0."""
    def rhs(t, y):
        x, v = y[:2]
        Phi = y[2:].reshape(2, 2)
        J = np.array([[0.0, 1.0], [-1.0 - 3 * ALPHA * x ** 2, -2 * ZETA]])
        return np.concatenate([[v, -2 * ZETA * v - x - ALPHA * x ** 3 + F_ * np.cos(Omega * t)],
                               (J @ Phi).ravel()])
    y0 = np.concatenate([x0, np.eye(2).ravel()])
    sol = solve_ivp(rhs, (0.0, 2 * np.pi / Omega), y0, method="DOP853", rtol=1e-12, atol=1e-13)
    return sol.y[:2, -1], sol.y[2:, -1].reshape(2, 2)


def test_loaded_branch_switches_to_the_fold_curve(duffing, tmp_path):
    from casfsi.continuation.switching import switch
    system, br = duffing
    loaded = Branch.load(br.save(tmp_path / "d.npz"), system=system, compile=False)
    lp = loaded.of_kind("LP")[0]
    curve = switch(loaded, lp, "F", to=0.05,
                   settings=ContinuationSettings(ds=0.01, ds_max=0.02, max_steps=6))
    assert curve.status == "max_steps" and len(curve) == 7
    tab = curve.table()
    assert tab["F"][-1] < 0.095 and np.all(np.diff(tab["Omega"]) < 0)  # folds move with F
    for j in (3, 6):
        Om, F_ = tab["Omega"][j], tab["F"][j]
        t, x = curve.orbit(j)
        assert abs(t[-1] - 2 * np.pi / Om) < 1e-12
        xT, M = _monodromy(Om, F_, x[0])
        assert np.max(np.abs(xT - x[0])) < 1e-6                # a periodic orbit of the ODE
        mu = np.linalg.eigvals(M)
        assert np.min(np.abs(mu - 1.0)) < 1e-5                  # ... at a fold: a multiplier 1


def test_equilibrium_branch_table_and_load(tmp_path):
    """x' = λ + x²: equilibria x = ±√(−λ), the fold at λ = 0; x < 0 stable (f' = 2x)."""
    import casadi as ca
    from casfsi import System
    from casfsi.continuation.core import continue_branch
    from casfsi.continuation.equilibria import EquilibriumProblem
    x, lam = ca.SX.sym("x"), ca.SX.sym("lam")
    s = System.from_expr(lam + x ** 2, x, lam, param_names=["lam"], defaults=[-1.0],
                         compile=False)
    br = continue_branch(EquilibriumProblem(s, "lam"), [-1.0], -1.0,
                         ContinuationSettings(ds=0.05, lam_min=-1.5, max_steps=80))
    tab = br.table()
    xs = tab[f"max:{s.labels[0]}"]
    np.testing.assert_allclose(xs ** 2, -tab["lam"], atol=1e-9)     # on x² = −λ
    off = np.abs(xs) > 1e-6                                         # the fold is neutral
    np.testing.assert_array_equal(tab["stable"][off], xs[off] < 0)
    np.testing.assert_array_equal(tab["n_unstable"][off], (xs[off] > 0).astype(int))
    assert list(tab["special"][tab["special"] != ""]) == ["LP"]
    assert abs(tab["lam"][tab["special"] == "LP"][0]) < 1e-9
    loaded = Branch.load(br.save(tmp_path / "eq.npz"), system=s)
    assert type(loaded.problem).__name__ == "EquilibriumProblem"
    pt = loaded.points[5]
    assert abs(loaded.problem.residual(pt.u, pt.lam)[0]) < 1e-10
    with pytest.raises(ValueError, match="not a periodic-orbit problem"):
        loaded.orbit(0)
