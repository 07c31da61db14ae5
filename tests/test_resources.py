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


def _big_plate_case(tmp_path):
    """The packaged plate case with 25 × 20 w modes (a build the 8 GB limit refuses)."""
    src = str(casfsi.case.case_path("plate-pulsatile"))
    text = open(src).read().replace(
        "w = [ { m = [1, 2, 3], n = [1, 2, 3] } ]",
        f"w = [ {{ m = {list(range(1, 26))}, n = {list(range(1, 21))} }} ]")
    path = tmp_path / "big.toml"
    path.write_text(text)
    return path


def test_cli_reports_the_refusal(tmp_path, monkeypatch, capsys):
    path = _big_plate_case(tmp_path)
    monkeypatch.setenv(resources.ENV_VAR, "8G")
    assert main(["modes", str(path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("casfsi: error: model 'plate-pulsatile'")
    assert "8.0 GB (CASFSI_MEMORY_LIMIT)" in err[0]


def test_info_reports_the_refusal_like_every_command(tmp_path, monkeypatch, capsys):
    """``info`` builds the model too: a refused build is the same one-line exit 2 (it was
    caught as a builder failure, exit 1)."""
    path = _big_plate_case(tmp_path)
    monkeypatch.setenv(resources.ENV_VAR, "8G")
    assert main(["info", str(path)]) == 2
    err = [ln for ln in capsys.readouterr().err.strip().splitlines() if ln.startswith("casfsi:")]
    assert len(err) == 1 and err[0].startswith("casfsi: error: model 'plate-pulsatile'")


# ---------------------------------------------------------------------- the C compiler
_MEASURE = r"""
import json, os, resource, sys
import casfsi
from casfsi.model import codegen
sizes = {}
real = codegen.subprocess.run
def run(cmd, **kw):
    c = [a for a in cmd if str(a).endswith(".c")][0]
    sizes["c_bytes"] = os.path.getsize(os.path.join(kw["cwd"], c))
    return real(cmd, **kw)
codegen.subprocess.run = run
s = casfsi.System.from_case("plate-pulsatile", backend=sys.argv[1])
n = sum(int(f.n_instructions()) for f in s.symbolic_functions.values())
print(json.dumps({"compiled": s.compiled, "instructions": n,
                  "terms": sum(s.model.n_terms().values()),
                  "gcc_maxrss": resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss * 1024,
                  **sizes}))
"""


def _measured_compile(tmp_path, backend):
    """A real compiled build of the 29-dof plate in a fresh process and an empty compile
    cache: the C file's size, the SX instructions and the compiler's peak RSS (getrusage of
    the waited-for children: gcc and its cc1), independent of the estimate."""
    import json
    import os
    import subprocess
    import sys
    from pathlib import Path
    if resources.compiler_expected() is False:
        pytest.skip("no C compiler")
    env = dict(os.environ, CASFSI_CACHE=str(tmp_path / "cache"),
               PYTHONPATH=str(Path(__file__).resolve().parents[1]))
    env.pop("CASFSI_NO_COMPILE", None)
    out = subprocess.run([sys.executable, "-W", "ignore", "-c", _MEASURE, backend], env=env,
                         capture_output=True, text=True, timeout=900, check=True)
    rec = json.loads(out.stdout.strip().splitlines()[-1])
    assert rec["compiled"] and rec["gcc_maxrss"] > 0
    return rec


@pytest.mark.parametrize("backend", ["sx", "mx"])
def test_compiler_memory_estimate_against_a_measured_compile(tmp_path, backend):
    """The compiler's estimated peak RSS within a factor 2 of the measured one, from the
    measured instructions (SX) or C size (MX); before the build, from the estimated terms
    (SX: 23 instructions per term; measured 20 for this plate), within a factor 3. Measured
    at calibration: SX 7528 instructions, 97.5 MiB (estimate 94); MX 140 kB of C, 98.7 MiB
    (97)."""
    rec = _measured_compile(tmp_path, backend)
    est = resources.estimate_compile(rec["instructions"], rec["c_bytes"], backend)
    assert est.flags == "-O2"
    assert 0.5 < rec["gcc_maxrss"] / est.bytes < 2.0, (rec, est)
    if backend == "sx":
        assert 0.3 < rec["instructions"] / (resources.SX_INSTRUCTIONS_PER_TERM
                                            * rec["terms"]) < 3.0
        assert 10 < rec["c_bytes"] / rec["instructions"] < 60   # ≈ 24 B per C statement


def test_compile_estimate_follows_codegens_flags():
    """-O2, then -O1 above codegen.O1_ABOVE_INSTRUCTIONS (cheaper per instruction there),
    nothing above codegen.MAX_INSTRUCTIONS (not compiled)."""
    from casfsi.model import codegen
    lo = resources.estimate_compile(codegen.O1_ABOVE_INSTRUCTIONS)
    hi = resources.estimate_compile(codegen.O1_ABOVE_INSTRUCTIONS + 1)
    assert (lo.flags, hi.flags) == ("-O2", "-O1") and hi.bytes < lo.bytes
    top = resources.estimate_compile(codegen.MAX_INSTRUCTIONS + 1)
    assert top.flags == "" and top.bytes == 0 and top.seconds == 0.0
    # before the build: the default backend for the estimated terms (MX above the threshold)
    from casfsi.model.from_case import MX_ABOVE_TERMS
    assert resources.compile_from_terms(MX_ABOVE_TERMS + 1).backend == "mx"
    assert resources.compile_from_terms(1000).backend == "sx"


def test_refusal_counts_the_compiler_and_names_the_way_around_it(monkeypatch):
    """A limit between the integration's estimate and the estimate with the C compiler:
    refused when the compiler is expected (the message names its share and
    CASFSI_NO_COMPILE), accepted without it; the estimate is printed first when the build is
    long (here: LONG_BUILD_S = 0), never at the quiet level."""
    from casfsi import verbosity
    monkeypatch.delenv(resources.ENV_VAR, raising=False)
    case = _plate(4)
    params = {nm: ca.SX.sym(nm) for nm in case.runtime_parameters()}
    for s in SIGNALS:
        params[s] = ca.SX.sym(f"signal_{s}")
    args = (plate_basis_of_case(case), plate_terms(case), params)
    est = resources.check_build(*args, compile=True)
    assert est.compile is not None and est.total_bytes == est.bytes + est.compile.bytes
    limit = (est.bytes + est.total_bytes) // 2
    with pytest.raises(resources.ResourceLimitError) as err:
        resources.check_build(*args, memory_limit=limit, compile=True, what="model 'p4'")
    msg = str(err.value)
    assert "C compiler" in msg and "CASFSI_NO_COMPILE=1" in msg and "\n" not in msg
    assert resources.check_build(*args, memory_limit=limit, compile=False).compile is None
    lines = []
    monkeypatch.setattr(resources, "LONG_BUILD_S", 0.0)
    resources.check_build(*args, compile=True, what="model 'p4'", log=lines.append)
    assert len(lines) == 1 and "[casfsi] model 'p4': estimated build: integration ≈" in lines[0]
    assert "C compiler (SX, -O2; none if cached)" in lines[0] and "memory limit" in lines[0]
    with verbosity.using(verbosity.QUIET):
        resources.check_build(*args, compile=True, log=lines.append)
    assert len(lines) == 1


def test_shell_term_estimate_against_the_real_count():
    """The shell case (48 dof): estimated terms within 25 % of the terms of the real build
    (measured 1.07; the count by role and degree alone gave 0.81 and fell to 0.59 at ×3),
    estimated memory above the traced peak of the build (measured RSS/estimate 0.52)."""
    from casfsi.physics import shell_model
    case = casfsi.load_case("shell-isotropic-quiescent")
    basis, terms, _ = shell_model.shell_model_parts(case)
    params = {nm: ca.SX.sym(nm) for nm in case.runtime_parameters()}
    for s in SIGNALS:
        params[s] = ca.SX.sym(f"signal_{s}")
    est = resources.estimate_build(basis, terms, params)
    tracemalloc.start()
    try:
        model = model_from_case(case)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    real = sum(model.n_terms().values())
    assert 0.8 < real / est.terms < 1.25, (real, est)
    assert 0.25 < peak / est.bytes < 1.0, (peak, est)
