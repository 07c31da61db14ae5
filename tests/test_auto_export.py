"""AUTO-07p export of a forced system: constants that continue the forced orbit in Ω from the
start orbit casfsi writes (``c.NAME`` + ``NAME.dat``).

Independent checks: the PAR index of Ω against AUTO's numbering rule (PAR(11) is the period)
applied to ``system.param_names`` here; the start orbit against a scipy (LSODA/DOP853)
integration of the same ODE from its first row; the oscillator columns against sin/cos Ωt.
AUTO-07p itself (the ``bifpy`` build, optional extra ``peers``) runs the files when installed.
"""
import ast
import math
import re

import casadi as ca
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from casfsi import System
from casfsi.analysis.export import export_auto

ZETA, ALPHA, F, OMEGA = 0.05, 1.0, 0.3, 0.6     # below the hardening resonance: one orbit


def _duffing(n_pad: int = 0):
    """Forced Duffing x'' + 2ζx' + x + αx³ = F cos Ωt; ``n_pad`` unused parameters first, so
    that Ω can sit beyond AUTO's PAR(11)."""
    x, t = ca.SX.sym("x", 2), ca.SX.sym("t")
    p = ca.SX.sym("p", 4 + n_pad)
    zeta, alpha, F_, Om = (p[n_pad + k] for k in range(4))
    f = ca.vertcat(x[1], -2 * zeta * x[1] - x[0] - alpha * x[0] ** 3 + F_ * ca.cos(Om * t))
    names = [f"pad{k}" for k in range(n_pad)] + ["zeta", "alpha", "F", "Omega"]
    return System.from_expr(f, x, p, t, param_names=names,
                            defaults=[0.0] * n_pad + [ZETA, ALPHA, F, OMEGA],
                            labels=["x", "xd"], forcing_parameter="Omega", name="duffing",
                            compile=False)


def parse_constants(text: str) -> dict:
    """AUTO-07p constants file (``KEY = value, KEY = value`` per line, # comments) as a dict."""
    out = {}
    for line in text.splitlines():
        line = line.split("#", 1)[0]
        for key, val in re.findall(r"(\w+)\s*=\s*(\{[^}]*\}|\[[^\]]*\]|'[^']*'|[^,]+)", line):
            out[key] = ast.literal_eval(val.strip())
    return out


def auto_index(names, name):
    """AUTO's PAR number of parameter ``name``: PAR(1..10), then PAR(12...) (11 = period)."""
    i = list(names).index(name) + 1
    return i if i <= 10 else i + 1


@pytest.mark.parametrize("n_pad", [0, 9])
def test_constants_continue_the_forced_orbit_in_omega(tmp_path, n_pad):
    system = _duffing(n_pad)
    files = export_auto(system, tmp_path, "duff", ntst=20, ncol=4, amplitude_param="F",
                        compile=False)
    c = parse_constants(files["constants"].read_text())
    k = auto_index(system.param_names, "Omega")
    assert k == (4 if n_pad == 0 else 14)
    assert c["ICP"] == [k, 11] and c["IPS"] == 2 and c["IRS"] == 0
    assert c["PAR"] == {k: OMEGA, 11: pytest.approx(2 * math.pi / OMEGA, rel=1e-15)}
    assert c["dat"] == "duff.dat" and files["start_orbit"].name == "duff.dat"
    assert c["NDIM"] == 4 and c["NTST"] == 20 and c["NCOL"] == 4 and c["NPAR"] >= k
    assert c["THL"] == {11: 0.0}
    f90 = files["f90"].read_text()
    assert f"PAR({k}) = {OMEGA:.17g}D0" in f90
    assert f"PAR(11) = {2 * math.pi / OMEGA:.17g}D0" in f90


def test_start_orbit_is_a_periodic_solution_of_the_ode(tmp_path):
    system = _duffing()
    files = export_auto(system, tmp_path, "duff", ntst=20, ncol=4, amplitude_param="F",
                        compile=False)
    d = np.loadtxt(files["start_orbit"])
    T = 2 * math.pi / OMEGA
    assert d.shape == (20 * 4 + 1, 1 + 2 + 2)                       # t, x, xd, s, c
    assert d[0, 0] == 0.0 and d[-1, 0] == pytest.approx(T, rel=1e-14)
    np.testing.assert_allclose(d[:, 3], np.sin(OMEGA * d[:, 0]), atol=1e-15)
    np.testing.assert_allclose(d[:, 4], np.cos(OMEGA * d[:, 0]), atol=1e-15)

    def rhs(t, y):
        return [y[1], -2 * ZETA * y[1] - y[0] - ALPHA * y[0] ** 3 + F * math.cos(OMEGA * t)]

    sol = solve_ivp(rhs, (0.0, T), d[0, 1:3], t_eval=d[:, 0], method="DOP853", rtol=1e-11,
                    atol=1e-13)
    amp = np.max(np.abs(d[:, 1]))
    assert amp > 0.2                                    # a real response, F/(1 − Ω²) ≈ 0.47
    # collocation (20 × 4, error ~ h⁴) against the integration: well below 1e-5 of the amplitude
    np.testing.assert_allclose(sol.y.T, d[:, 1:3], atol=1e-5 * amp)
    np.testing.assert_allclose(d[-1, 1:3], d[0, 1:3], atol=1e-12)           # periodic


def test_zero_forcing_frequency_names_the_remedy(tmp_path):
    system = _duffing()
    with pytest.raises(ValueError, match=r"--set Omega=VALUE"):
        export_auto(system, tmp_path, "duff", system.params({"Omega": 0.0}), compile=False)


def test_codegen_takes_the_model_build_options(tmp_path, capsys):
    from casfsi import cli
    js = tmp_path / "cg.json"
    rc = cli.main(["codegen", "plate-pulsatile", "--out", str(tmp_path / "gen"), "--inplane",
                   "quasi-static", "--case-set", "pressure.gradient_load=false",
                   "--json", str(js)])
    assert rc == 0, capsys.readouterr().err
    import json
    s = json.loads(js.read_text())
    assert s["inplane"] == "quasi-static" and s["n_states"] == 18       # 9 w and their rates
    assert cli.main(["codegen", "plate-pulsatile", "--out", str(tmp_path / "g2"), "--auto"]) == 2
    assert "--set flow.Omega=VALUE" in capsys.readouterr().err         # packaged Ω = 0


@pytest.mark.slow     # AUTO calls the model through Python callbacks: ~3 min of CPU
def test_auto07p_continues_the_exported_orbit_through_the_folds(tmp_path):
    """AUTO-07p (bifpy) from casfsi's start orbit and constants finds the two folds of the
    hardening Duffing response that casfsi's own continuation finds."""
    pytest.importorskip("bifpy")
    from bifpy import auto
    from casfsi.continuation import ContinuationSettings
    from casfsi.continuation.periodic import frequency_response
    from casfsi.analysis.export import autonomous_rhs
    system = _duffing()
    files = export_auto(system, tmp_path, "duff", ntst=40, ncol=4, amplitude_param="F",
                        compile=False)
    c = parse_constants(files["constants"].read_text())
    d = np.loadtxt(files["start_orbit"])
    u, p, fu, *_ = autonomous_rhs(system)
    fun = ca.Function("f", [u, p], [fu])
    k = c["ICP"][0]
    pars = system.params({})

    ndim = c["NDIM"]

    def func(state, par):
        q = pars.copy()
        q[system.param_index("Omega")] = par[k - 1]
        return [float(v) for v in np.asarray(fun([state[i] for i in range(ndim)], q)).ravel()]

    tau = (d[:, 0] - d[0, 0]) / (d[-1, 0] - d[0, 0])

    def stpnt(state, par, normalized_time):
        for j in range(d.shape[1] - 1):
            state[j] = float(np.interp(normalized_time, tau, d[:, j + 1]))
        par[k - 1], par[10] = c["PAR"][k], c["PAR"][11]

    settings = dict(ips=c["IPS"], ndim=c["NDIM"], npar=c["NPAR"], nmx=c["NMX"], ntst=c["NTST"],
                    ncol=c["NCOL"], iad=c["IAD"], ilp=c["ILP"], isp=c["ISP"],
                    ds=c["DS"], dsmin=c["DSMIN"], dsmax=c["DSMAX"], rl0=c["RL0"], rl1=c["RL1"],
                    a0=-1e300, a1=1e300, iads=1, itmx=9, itnw=5, nwtn=3, jac=0,
                    epsl=1e-7, epsu=1e-7, epss=1e-5)
    result = auto.run(func, stpnt, settings, icu=c["ICP"], thl=c["THL"])
    folds = sorted(pt.parameters[0] for br in result.branches for pt in br.points
                   if pt.point_type == auto.PointType.FOLD)
    fr = frequency_response(system, OMEGA, 2.0, amplitude_param="F", ntst=40, ncol=4,
                            params=system.params({}), compile=False,
                            settings=ContinuationSettings(ds=0.01, ds_max=0.05, max_steps=2000))
    ours = sorted(sp.lam for sp in fr.branch.special if sp.kind.name == "LP")
    assert len(ours) == 2 and len(folds) == 2
    np.testing.assert_allclose(folds, ours, rtol=1e-4)


def test_codegen_exports_an_example_system(tmp_path, capsys):
    """``codegen example:NAME --auto`` (a System with no case behind it) writes the AUTO files
    and a summary naming the example; the constants continue Ω = PAR(4) of the Duffing
    example's parameter order, with the period 2π/Ω."""
    import json

    from casfsi import cli
    js = tmp_path / "cg.json"
    rc = cli.main(["codegen", "example:duffing", "--auto", "--out", str(tmp_path / "gen"),
                   "--json", str(js)])
    assert rc == 0, capsys.readouterr().err
    s = json.loads(js.read_text())
    assert s["case"] == "example:duffing"
    c = parse_constants((tmp_path / "gen" / "c.duffing").read_text())
    names = list(s["parameters"])
    k = c["ICP"][0]
    assert k == names.index("Omega") + 1
    assert c["PAR"][11] == pytest.approx(2 * np.pi / s["parameters"]["Omega"], rel=1e-14)
