"""The resource guard of the model build (casfsi.model.resources).

Independent sources: the memory a real build takes (``tracemalloc`` around
``model_from_case``), the term count of the real build, byte arithmetic for the size strings,
and for the refusal the fact that nothing is integrated (the engine is replaced by a function
that fails when called).
"""
import math
import tracemalloc

import casadi as ca
import pytest

import casfsi
from casfsi.cli import main
from casfsi.model import energy, resources
from casfsi.model.lagrange import SIGNALS, model_from_case, system_from_case
from casfsi.physics.plate import plate_basis_of_case, plate_terms

#: 500 w modes (m = 1..25, n = 1..20): the case that took all 23 GB and was killed
W500 = {"basis.w": [{"m": list(range(1, 26)), "n": list(range(1, 21))}]}


def _plate(n):
    return casfsi.load_case("plate-pulsatile", {"basis.w": [{"m": list(range(1, n + 1)),
                                                              "n": list(range(1, n + 1))}]})


def _estimate(case):
    params = {nm: ca.SX.sym(nm) for nm in case.runtime_parameters()}
    for s in SIGNALS:
        params[s] = ca.SX.sym(f"signal_{s}")
    return resources.estimate_build(plate_basis_of_case(case), plate_terms(case), params)


def test_parse_memory():
    assert resources.parse_memory("32G") == 32 * 2 ** 30
    assert resources.parse_memory("32GB") == resources.parse_memory("32GiB") == 32 * 2 ** 30
    assert resources.parse_memory("512m") == 512 * 2 ** 20
    assert resources.parse_memory("1.5T") == int(1.5 * 2 ** 40)
    assert resources.parse_memory("1e9") == 10 ** 9
    assert resources.parse_memory(4096) == 4096
    for bad in ("lots", "-3G", "0", "", True, None, float("inf")):
        with pytest.raises(ValueError, match="memory limit"):
            resources.parse_memory(bad)


def test_limit_precedence(monkeypatch):
    monkeypatch.delenv(resources.ENV_VAR, raising=False)
    limit, source = resources.resolve_memory_limit()
    assert source == "available memory" and limit > 0
    monkeypatch.setenv(resources.ENV_VAR, "3G")
    assert resources.resolve_memory_limit() == (3 * 2 ** 30, resources.ENV_VAR)
    assert resources.resolve_memory_limit("5G") == (5 * 2 ** 30, "memory_limit")
    monkeypatch.setenv(resources.ENV_VAR, "plenty")
    with pytest.raises(casfsi.case.CaseError, match="CASFSI_MEMORY_LIMIT='plenty'"):
        resources.resolve_memory_limit()


@pytest.mark.parametrize("n", [5, 6])
def test_estimate_within_a_factor_of_the_measured_build(n):
    """Estimated memory within a factor 2 of the traced peak of the real build (measured
    0.77 and 0.76 at 5×5 and 6×6), estimated terms within a factor 2.5 of the real count
    (measured 0.58, 0.70)."""
    case = _plate(n)
    est = _estimate(case)
    tracemalloc.start()
    try:
        model = model_from_case(case)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert 0.5 < peak / est.bytes < 2.0, (peak, est)
    terms = sum(model.n_terms().values())
    assert 0.4 < terms / est.terms < 2.5, (terms, est)
    # the products of the largest monomial: (w_x w_y)² over n² modes, C(n² + 1, 2)²
    assert est.largest == math.comb(n * n + 1, 2) ** 2


def test_500_modes_refused_without_building(monkeypatch):
    def no_build(*args, **kw):
        raise AssertionError("the engine ran: the guard must refuse before integrating")

    monkeypatch.setattr(energy, "_integrate_monomial", no_build)
    monkeypatch.delenv(resources.ENV_VAR, raising=False)
    with pytest.raises(resources.ResourceLimitError) as err:
        system_from_case("plate-pulsatile", overrides=W500, compile=False, memory_limit="16G")
    msg = str(err.value)
    assert "\n" not in msg
    assert "plate-pulsatile" in msg and "16.0 GB (memory_limit)" in msg
    est = float(msg.split("estimated ")[1].split(" GB")[0])
    assert est > 16.0
    monkeypatch.setenv(resources.ENV_VAR, "20G")
    with pytest.raises(resources.ResourceLimitError, match=r"20\.0 GB \(CASFSI_MEMORY_LIMIT\)"):
        model_from_case(casfsi.load_case("plate-pulsatile", W500))
    # a raised limit lets the build go ahead: the guard passes and the engine is reached
    with pytest.raises(AssertionError, match="the engine ran"):
        model_from_case(casfsi.load_case("plate-pulsatile", W500), memory_limit="1000T")


def test_small_build_passes_the_default_guard_and_a_tiny_limit_refuses_it(monkeypatch):
    monkeypatch.delenv(resources.ENV_VAR, raising=False)
    system = system_from_case("plate-pulsatile", compile=False)
    assert system.model.n == 29
    with pytest.raises(resources.ResourceLimitError, match="1 kB"):
        system_from_case("plate-pulsatile", compile=False, memory_limit=1024)


def test_cli_reports_the_refusal(tmp_path, monkeypatch, capsys):
    src = str(casfsi.case.case_path("plate-pulsatile"))
    text = open(src).read().replace(
        "w = [ { m = [1, 2, 3], n = [1, 2, 3] } ]",
        f"w = [ {{ m = {list(range(1, 26))}, n = {list(range(1, 21))} }} ]")
    path = tmp_path / "big.toml"
    path.write_text(text)
    monkeypatch.setenv(resources.ENV_VAR, "8G")
    assert main(["modes", str(path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("casfsi: error: model 'plate-pulsatile'")
    assert "8.0 GB (CASFSI_MEMORY_LIMIT)" in err[0]
