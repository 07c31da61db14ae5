"""The vector form of the pulse-wave terms (casfsi.physics.pulse_wave, docs/physics.md §7.1):
node values of the travelling series in one evaluation per source, and the û loads as
quadratic forms.

Independent references: the numpy travelling series of casfsi.physics.waveforms (fourier,
fourier_dt: U(x, t) = U(0, t − x/c0), so U,x = −U,t(0, t − x/c0)/c0), hand-written quadratic
amplitudes, and scipy.integrate.quad for a wall-energy entry.
"""
import math

import casadi as ca
import numpy as np
import pytest
from scipy.integrate import quad

from casfsi import load_case
from casfsi.model.lagrange import model_from_case
from casfsi.physics import pulse_wave as pw
from casfsi.physics.waveforms import fourier, fourier_dt

A, B, OM, C0 = [0.15, -0.07], [0.22, 0.19], 225.0, 3.6
SMALL = {"basis.w": [{"m": [1, 2, 3], "n": [0]}, {"m": [1, 2], "n": [2], "family": "c"}],
         "basis.u": [{"m": [1, 2], "n": [0]}, {"m": [1], "n": [2], "family": "c"}],
         "basis.v": [{"m": [1], "n": [2], "family": "c"}]}


def _reference(x, t, c0):
    """(ΔU, ΔU,t, U,x, U,xt) by the numpy series (mean 0: differences only)."""
    tau = t - x / c0
    d = fourier(tau, 0.0, A, B, OM) - fourier(t, 0.0, A, B, OM)
    dt = fourier_dt(tau, A, B, OM) - fourier_dt(t, A, B, OM)
    ux = -fourier_dt(tau, A, B, OM) / c0
    uxt = -fourier_dt(tau, A, B, OM, order=2) / c0
    return d, dt, ux, uxt


@pytest.mark.parametrize("kind", ["float", "SX", "MX"])
def test_node_values_match_the_travelling_series(kind):
    """delta_nodes at 41 nodes in [0, 2L] against the numpy series, to 1e-12 of each field's
    scale, for numbers, SX and MX arguments (MX: a compiled-style graph of vector ops)."""
    x = np.linspace(0.0, 0.36, 41)
    for t in (0.0, 0.0123, 0.4):
        ref = [np.array([_reference(xi, t, C0)[i] for xi in x]) for i in range(4)]
        if kind == "float":
            got = pw.delta_nodes(x, t, C0, A, B, OM)
            got = [np.array(ca.evalf(g)).ravel() for g in got]
        else:
            S = getattr(ca, kind)
            ts, om, c0 = S.sym("t"), S.sym("Om"), S.sym("c0")
            a, b = S.sym("a", 2), S.sym("b", 2)
            out = pw.delta_nodes(x, ts, c0, [a[0], a[1]], [b[0], b[1]], om)
            fn = ca.Function("f", [ts, om, c0, a, b], list(out))
            got = [np.array(v).ravel() for v in fn(t, OM, C0, A, B)]
        for g, r in zip(got, ref):
            assert np.abs(g - r).max() <= 1e-12 * np.abs(r).max()


def test_node_values_are_exactly_zero_without_waves():
    t, om = ca.MX.sym("t"), ca.MX.sym("Om")
    out = pw.delta_nodes(np.linspace(0, 0.36, 9), t, math.inf, A, B, om)
    fn = ca.Function("f", [t, om], list(out))
    for v in fn(0.37, OM):
        assert np.all(np.array(v) == 0.0)


def test_one_evaluation_per_source_and_placeholder_map():
    """The terms of a case share their flow source: one node evaluation per (P, nodes), a
    new one when P or one of its values changes."""
    case = load_case("dacron-pulsewave", SMALL)
    src = pw.WaveSource(case, "flow")
    names = ["flow.U", "flow.a_v[1]", "flow.b_v[1]", "flow.Omega", "flow.wave_speed"]
    P = {k: ca.MX.sym(k) for k in names}
    P.update(t=ca.MX.sym("t"), U=ca.MX.sym("U"))
    x = np.linspace(0.0, 0.18, 5)
    first = src.nodes(x, P)
    assert src.nodes(x, P) is first
    assert src.nodes(x[:3], P) is not first
    P2 = dict(P, t=ca.MX.sym("t2"))
    assert src.nodes(x, P2) is not first
    P["flow.Omega"] = ca.MX.sym("Om2")                 # a value replaced in place
    assert src.nodes(x, P) is not first


def test_aux_quadratic_reproduces_amplitudes_and_their_jacobian_transpose_product():
    """a(q) = ½qᵀH_k q + g_kᵀq + c_k from the tables, and J_aᵀ Q_a = Σ_k Q_a,k (H_k q + g_k),
    for hand-written quadratic amplitudes (with linear parts, as an imperfection gives)."""
    def aux(q):
        return ca.vertcat(q[0] * q[1] + 3.0 * q[2] - 0.5 * q[3] ** 2,
                          q[1] ** 2 - 0.5 * q[0] + 2.0,
                          0.25 * q[2] * q[3])

    tab = pw.aux_quadratic(aux, 4)
    assert tab.n == 4 and tab.H.shape == (len(tab.h_rows), 3) and tab.G.shape == (2, 3)
    assert tab.g_rows == (0, 2)
    rng = np.random.default_rng(11)
    for _ in range(3):
        q, Qa = rng.normal(size=4), rng.normal(size=3)
        Hq = np.zeros((4, 4))
        for r, (i, j) in enumerate(zip(tab.h_rows, tab.h_cols)):
            Hq[i, j] = tab.H[r] @ Qa
        g = np.zeros(4)
        g[list(tab.g_rows)] = tab.G @ Qa
        # independent: the Jacobian of the amplitudes written out by hand
        Ja = np.array([[q[1], q[0], 3.0, -q[3]],
                       [-0.5, 2 * q[1], 0.0, 0.0],
                       [0.0, 0.0, 0.25 * q[3], 0.25 * q[2]]])
        assert np.allclose(Hq @ q + g, Ja.T @ Qa, rtol=1e-14, atol=1e-14)
    assert pw.aux_quadratic(lambda q: ca.vertcat(q[0] ** 3), 1) is None


def test_wall_entry_vs_direct_quadrature():
    """ΔB_kl(t) of the MX parts (table × node column) for one w pair against scipy quad of
    ½ρ_F c_n R (Ĩ_k/λ_k + Ĩ_l/λ_l) λ_l ∫₀^L ΔU(x, t) sin λ_k x cos λ_l x dx (physics.md §7.2)."""
    case = load_case("dacron-pulsewave", dict(SMALL, **{"flow.wave_speed": C0}))
    m = model_from_case(case)
    term = next(t for _, t in m.direct if isinstance(t, pw.TravellingWallFluid))
    tsym = ca.MX.sym("t")
    P = {nm: ca.MX(v) for nm, v in zip(m.param_names, m.defaults)}
    P.update({"flow.Omega": ca.MX(OM), "flow.wave_speed": ca.MX(C0), "t": tsym, "U": ca.MX(0.1)})
    (_, rows, cols, vals), _ = term.mx_parts(m.coords, P)
    fn = ca.Function("b", [tsym], [vals])
    mean, a, b = 0.1458, [0.14994], [0.22103]
    L, R, rho = float(case.structure.L), float(case.structure.R), float(case.fluid.rho)
    from casfsi.physics.shell_fluid import bessel_ratio, c_n
    coords = m.coords
    for t in (0.0, 0.0123):
        got = np.array(fn(t)).ravel()
        for r, (k, l) in enumerate(zip(rows, cols)):
            if coords[k].m == coords[l].m or coords[k].n != 0:
                continue
            lk, ll = coords[k].m * np.pi / L, coords[l].m * np.pi / L
            Ik, Il = bessel_ratio(0, lk, R), bessel_ratio(0, ll, R)
            fac = 0.5 * rho * c_n(0) * R * (Ik / lk + Il / ll) * ll
            dU = lambda x: fourier(t - x / C0, mean, a, b, OM) - fourier(t, mean, a, b, OM)
            ref = fac * quad(lambda x: dU(x) * np.sin(lk * x) * np.cos(ll * x), 0, L,
                             epsrel=1e-12, limit=200)[0]
            assert got[r] == pytest.approx(ref, rel=1e-9)
