"""Strong resonances R2, R3, R4 on a Neimark–Sacker (TR) curve of a forced orbit (issue 13).

The test system is a forced linear oscillator x'' + 2ζx' + x = F cos Ωt beside a decoupled
linear block of closed-form monodromy:

    y' = [(Ω/2) J + R(Ωt/2) B R(Ωt/2)ᵀ] y,   B = [[σ, 1], [q, σ]],

J the rotation generator, R(s) = exp(sJ). Then y(t) = R(Ωt/2) e^{Bt} y(0), so the monodromy
is R(π) e^{BT} = −e^{BT} (T = 2π/Ω) with the multipliers −e^{(σ ± √q) T}. With

    σ = F − F0 − c (Ω − Ω0),   q = −a (Ω − Ω2),

the pair is on the unit circle exactly on the line σ = 0 (the TR curve in (Ω, F)), where for
Ω > Ω2 the multipliers are e^{±iθ}, θ = π − φ(Ω), φ = √(a (Ω − Ω2)) T. So, in closed form:
R2 (θ = π, a double −1 with a Jordan block, q = 0) at Ω = Ω2, and R3 (θ = 2π/3) and R4
(θ = π/2) where φ = π/3 and π/2, the smaller root of r Ω² − a Ω + a Ω2 = 0, r = (φ/2π)².
At each located point the CVODES monodromy of the orbit is the second reference.
"""
import casadi as ca
import numpy as np
import pytest

from casfsi import System
from casfsi.continuation import floquet
from casfsi.continuation.core import ContinuationSettings
from casfsi.continuation.curves import continue_curve
from casfsi.continuation.periodic import frequency_response

SETTINGS = ContinuationSettings(ds=0.01, ds_max=0.05, max_steps=2000)
F0, OM0, C, A, OM2, ZETA = 0.1, 0.95, 0.5, 0.3, 0.8, 0.1


def _F_on_curve(omega):
    """F on the TR line σ = 0 (closed form)."""
    return F0 + C * (omega - OM0)


def _omega_at(phi):
    """Ω > Ω2 on the TR line where φ(Ω) = √(a (Ω − Ω2)) 2π/Ω equals ``phi`` (smaller root)."""
    r = (phi / (2 * np.pi)) ** 2
    return (A - np.sqrt(A * A - 4 * r * A * OM2)) / (2 * r)


def oscillator_with_resonant_block():
    s, t, p = ca.SX.sym("s", 4), ca.SX.sym("t"), ca.SX.sym("p", 3)
    zeta, F, om = p[0], p[1], p[2]
    sig = F - F0 - C * (om - OM0)
    q = -A * (om - OM2)
    c, sn = ca.cos(om * t / 2), ca.sin(om * t / 2)
    R = ca.vertcat(ca.horzcat(c, -sn), ca.horzcat(sn, c))
    J = ca.DM([[0, -1], [1, 0]])
    B = ca.vertcat(ca.horzcat(sig, 1), ca.horzcat(q, sig))
    Ay = om / 2 * J + R @ B @ R.T
    y = s[2:4]
    f = ca.vertcat(s[1], -2 * zeta * s[1] - s[0] + F * ca.cos(om * t), Ay @ y)
    return System.from_expr(f, s, p, t, param_names=["zeta", "F", "Omega"],
                            defaults=[ZETA, F0, 1.5], labels=["x", "v", "y1", "y2"],
                            forcing_parameter="Omega", name="resonant_block", compile=False)


@pytest.fixture(scope="module")
def run():
    system = oscillator_with_resonant_block()
    # from Ω = 1.5 down (σ < 0 during the amplitude ramp): one TR at Ω0, where σ = 0
    fr = frequency_response(system, 1.5, 0.85, amplitude=F0, settings=SETTINGS, ntst=20)
    return system, fr


def _multipliers(curve, point, system):
    cp = curve._problem
    x0 = cp.orbit.states(cp.orbit_u(point))[0]
    Phi, xT = floquet.monodromy_by_integration(system, x0, system.params(point.params),
                                               2 * np.pi / point.params["Omega"])
    assert np.max(np.abs(xT - x0)) < 1e-8
    return np.linalg.eigvals(Phi)


def test_the_block_has_the_closed_form_multipliers(run):
    system, _ = run
    for om, F in ((1.1, 0.12), (0.7, 0.05)):
        T = 2 * np.pi / om
        Phi, _ = floquet.monodromy_by_integration(system, np.zeros(4),
                                                  system.params({"F": F, "Omega": om}), T)
        sig, q = F - F0 - C * (om - OM0), -A * (om - OM2)
        ref = -np.exp((sig + np.array([1, -1]) * np.sqrt(complex(q))) * T)
        mu = np.linalg.eigvals(Phi[2:, 2:])
        assert np.max(np.min(np.abs(mu[:, None] - ref[None, :]), axis=1)) < 1e-9


def test_one_parameter_tr_point_at_the_closed_form(run):
    _, fr = run
    trs = fr.branch.of_kind("TR")
    assert len(trs) == 1 and trs[0].lam == pytest.approx(OM0, abs=1e-8)


def test_tr_curve_up_in_F_passes_r4(run):
    system, fr = run
    cv = continue_curve(fr.branch, fr.branch.of_kind("TR")[0], "F", to=0.2,
                        problem=fr.problem)
    assert cv.status == "left_range", cv.message
    for p in cv.points:
        assert abs(p.params["F"] - _F_on_curve(p.params["Omega"])) < 1e-9
    assert [sp.kind.value for sp in cv.special] == ["R4"]
    r4 = cv.special[0]
    om = r4.point.params["Omega"]
    assert r4.status == "located"
    assert abs(om - _omega_at(np.pi / 2)) < 1e-8
    assert abs(r4.point.params["F"] - _F_on_curve(_omega_at(np.pi / 2))) < 1e-8
    assert abs(r4.data["theta"] - np.pi / 2) < 1e-9
    mu = _multipliers(cv, r4.point, system)
    assert np.min(np.abs(mu - 1j)) < 1e-6 and np.min(np.abs(mu + 1j)) < 1e-6


def test_tr_curve_down_in_F_passes_r3_and_stops_at_r2(run):
    system, fr = run
    cv = continue_curve(fr.branch, fr.branch.of_kind("TR")[0], "F", to=0.0,
                        problem=fr.problem)
    assert cv.status == "stopped_at" and "R2" in cv.message, cv.message
    assert [sp.kind.value for sp in cv.special] == ["R3", "R2"]
    r3, r2 = cv.special
    assert r3.status == r2.status == "located"
    om3 = _omega_at(np.pi / 3)
    assert abs(r3.point.params["Omega"] - om3) < 1e-8
    assert abs(r3.point.params["F"] - _F_on_curve(om3)) < 1e-8
    assert abs(r3.data["theta"] - 2 * np.pi / 3) < 1e-9
    mu = _multipliers(cv, r3.point, system)
    assert np.min(np.abs(mu - np.exp(2j * np.pi / 3))) < 1e-6
    # R2: q = 0, a double −1 (Jordan block: the CVODES pair splits like √(error))
    assert abs(r2.point.params["Omega"] - OM2) < 1e-8
    assert abs(r2.point.params["F"] - _F_on_curve(OM2)) < 1e-8
    assert abs(r2.data["kappa"] + 1.0) < 1e-10
    assert r2.data["double_multiplier_error"] < 1e-5
    mu = _multipliers(cv, r2.point, system)
    pair = mu[np.argsort(np.abs(mu + 1.0))[:2]]
    assert np.max(np.abs(pair + 1.0)) < 5e-4 and abs(np.mean(pair).real + 1.0) < 1e-6
