"""What the default (non-slow) run must cover, each against brute-force time integration:

* a fold (LP) of a forced orbit located by collocation is where CVODES sees the jump: just on
  the existing side of each fold of the Duffing frequency response the stable orbit persists,
  just beyond it the trajectory started there leaves for the other stable branch;
* the torus (TR) points of a frequency response are counted, not only checked for |μ| = 1:
  their number and brackets equal the complex-pair crossings of the unit circle seen by the
  Floquet multipliers of CVODES variational equations at every point of the branch;
* one full shell build (the 48-dof shell-isotropic-quiescent case, 96 states, compiled) with
  its collocation orbit at the heart rate against a CVODES integration of the same System.
"""
import resource

import numpy as np
import pytest

from casfsi.continuation.collocation import PeriodicProblem, newton
from casfsi.continuation.core import ContinuationSettings
from casfsi.continuation.floquet import monodromy_by_integration
from casfsi.continuation.periodic import frequency_response, orbit_from_rest
from casfsi.dynamics import IntegratorSettings, simulate
from casfsi.dynamics.examples import duffing
from casfsi.dynamics.poincare import stroboscopic
from studies.benchmarks._common import chain


def _cpu_s() -> float:
    """CPU time of this process and its finished children (gcc), s."""
    own, kids = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(
        resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + kids.ru_utime + kids.ru_stime


# ---------------------------------------------------------------------------- fold vs CVODES
@pytest.fixture(scope="module")
def duffing_response():
    """Hardening Duffing x'' + 0.1x' + x + x³ = 0.3 cos Ωt, Ω from 0.5 to 2.5 rad/s: the
    resonance bends right, two folds (jump down at the upper one, jump up at the lower)."""
    s = duffing(compile=False, zeta=0.05, F=0.3)
    fr = frequency_response(s, 0.5, 2.5, ntst=24, compile=False,
                            settings=ContinuationSettings(ds=0.05, ds_max=0.2, max_steps=400,
                                                          detect={"LP"}))
    return s, fr


def _orbit_near(prob, points, Om):
    """Collocation orbit at Ω = Om started from the nearest point of ``points``."""
    k = int(np.argmin([abs(p.lam - Om) for p in points]))
    u, ok, _ = newton(prob, points[k].u, Om, tol=1e-12)
    assert ok
    return prob.states(u)[0]  # x(t = 0)


@pytest.mark.parametrize("which", ["upper", "lower"])
def test_fold_is_where_cvodes_jumps(duffing_response, which):
    s, fr = duffing_response
    br, prob = fr.branch, fr.problem
    assert br.status == "left_range"
    folds = br.of_kind("LP")
    assert len(folds) == 2 and all(f.status == "located" for f in folds)
    hi, lo = sorted(folds, key=lambda f: -f.lam)
    upper_part, lower_part = br.points[:hi.index], br.points[lo.index + 1:]
    # upper fold: the large orbit exists below it; lower fold: the small one exists above it
    fold, here, there, sign = (hi, upper_part, lower_part, 1) if which == "upper" else \
        (lo, lower_part, upper_part, -1)
    d = 0.01 * fold.lam  # 1 % either side of the collocation fold
    om_in, om_out = fold.lam - sign * d, fold.lam + sign * d
    x_in, x_other = _orbit_near(prob, here, om_in), _orbit_near(prob, there, om_out)
    ist = IntegratorSettings(rtol=1e-10, atol=1e-12)
    p = np.array(s.defaults, float)
    io = s.param_index("Omega")
    p[io] = om_in
    stay = stroboscopic(s, x_in, p, periods=3, transient=100, settings=ist)
    p[io] = om_out
    jump = stroboscopic(s, x_in, p, periods=3, transient=300, settings=ist)
    amp = np.max(np.abs(x_in))
    # inside: CVODES stays on the collocation orbit (measured 1e-7 of the amplitude, ntst 24)
    assert np.max(np.abs(stay.x - x_in)) < 1e-5 * amp
    # beyond: the branch is gone, CVODES lands on the other stable branch (measured 1e-8)
    assert np.max(np.abs(jump.x - x_other)) < 1e-5 * amp
    assert np.max(np.abs(x_other - x_in)) > 0.3 * amp  # a jump, not a drift


# ---------------------------------------------------------------------------- TR count
def _cvodes_crossings(system, branch, problem):
    """Steps of ``branch`` across which a complex pair of CVODES Floquet multipliers crosses
    the unit circle: [(λ_a, λ_b)] (the unstable count changes by 2, all of it complex)."""
    def counts(pt):
        u = problem.states(pt.u)[0]
        Phi, _ = monodromy_by_integration(system, u, problem.params(pt.lam),
                                          problem.period(pt.u, pt.lam), tol=1e-11)
        mu = np.linalg.eigvals(Phi)
        out = np.abs(mu) > 1.0
        cpx = np.abs(mu.imag) > 1e-7
        return int(np.sum(out & cpx)), int(np.sum(out))
    special = {sp.index for sp in branch.special}
    pts = [pt for i, pt in enumerate(branch.points) if i not in special]
    c = [counts(pt) for pt in pts]
    steps = []
    for (a, ca), (b, cb) in zip(zip(pts, c), zip(pts[1:], c[1:])):
        d_cpx, d_all = cb[0] - ca[0], cb[1] - ca[1]
        if abs(d_cpx) == 2 and d_all == d_cpx:
            steps.append((min(a.lam, b.lam), max(a.lam, b.lam)))
    return steps


def test_torus_points_counted_against_cvodes_multipliers():
    """Two-mass Duffing chain (ζ = 0.05, α = 1, k = 0.5, F = 0.5), Ω from 1 to 2 rad/s."""
    system = chain(2, F=0.5, Omega=1.0)
    fr = frequency_response(system, 1.0, 2.0, amplitude=0.5, ntst=20, ncol=4,
                            settings=ContinuationSettings(ds=0.01, ds_max=0.05, max_steps=2000,
                                                          newton_tol=1e-10))
    br = fr.branch
    assert br.status == "left_range"
    trs = br.of_kind("TR")
    crossings = _cvodes_crossings(system, br, fr.problem)
    assert len(trs) >= 2  # the supercritical 1.3588 and the subcritical 1.7286 at least
    assert len(trs) == len(crossings), ([t.lam for t in trs], crossings)
    for tr, (a, b) in zip(sorted(trs, key=lambda t: t.lam), sorted(crossings)):
        assert a - 1e-9 <= tr.lam <= b + 1e-9


# ---------------------------------------------------------------------------- full shell
def test_full_shell_build_collocation_against_cvodes(tmp_path, monkeypatch):
    """shell-isotropic-quiescent (48 dof, 96 states, the MX backend, compiled to C in a fresh
    cache) at the heart rate 5.65 rad/s with 8 pressure harmonics: the collocation orbit
    (ntst 24, condensed linear algebra) from the static state, against CVODES from its first
    state over one period."""
    monkeypatch.setenv("CASFSI_CACHE", str(tmp_path / "cache"))
    from casfsi.case import load_case
    from casfsi.analysis.modes import static_state
    from casfsi.system import System
    cpu0 = _cpu_s()
    case = load_case("shell-isotropic-quiescent")
    s = System.from_case(case)
    assert s.n_states == 96 and s.is_forced
    p = np.array(s.defaults, float)
    pz = p.copy()
    for i, name in enumerate(s.param_names):
        if name.startswith(("pressure.a_p", "pressure.b_p", "flow.a_v", "flow.b_v")):
            pz[i] = 0.0
    st = static_state(s, pz)
    assert st.status == "converged", st.message
    x_rest = np.concatenate([st.q, np.zeros(s.n_states - st.q.size)])
    Om = float(p[s.param_index("flow.Omega")])
    prob = PeriodicProblem(s, "flow.Omega", 24, 4, params=p)
    assert prob.condensed
    u, ok, _ = newton(prob, orbit_from_rest(prob, x_rest), Om, max_iter=30)
    assert ok
    h, N = case.structure.h, s.n_states // 2
    tr = simulate(s, prob.states(u)[0], p, periods=1, samples_per_period=32,
                  settings=IntegratorSettings(rtol=1e-9, atol=1e-12 * h / 1e-3))
    assert tr.ok, tr.status
    Xc = prob.evaluate_orbit(u, np.linspace(0.0, 1.0, 33))
    q_max = np.max(np.abs(Xc[:, :N]))
    assert q_max > 1e-3 * h  # a real response to the pulsatile pressure
    # ntst 24 against CVODES rtol 1e-9: measured 1.5e-5 of the largest coordinate
    assert np.max(np.abs(tr.x[:, :N] - Xc[:, :N])) < 1e-4 * q_max
    print(f"full shell: {_cpu_s() - cpu0:.1f} s CPU (build, static state, collocation, "
          f"CVODES)")
