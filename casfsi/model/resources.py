"""Resource guard: the size of a model build estimated from its basis and energies, before
building, and a refusal when it would not fit in memory.

:func:`estimate_build` reads what the integration engine (:mod:`casfsi.model.energy`) would
enumerate, without enumerating it: for every energy term its monomials in the field values
(step 1 of the engine, cheap: a few small CasADi derivatives) and for every monomial the
number of field-term products, P = Π_fields C(n + e - 1, e) (n field terms, exponent e) — the
basis sizes enter only through these counts. The fraction of products that survive the
selection rules is estimated by sampling (``samples`` products per monomial, fixed seed,
weighted so that the estimate of the number of surviving sorted products is unbiased). The
distinct z-monomials of a monomial are its surviving products divided by the products per
z-monomial (P over the number of z-monomials its fields can form: w_x² w_y² reaches each
q_a q_b q_c q_d by up to 6 products, w_x⁴ by one); monomials of the same role and degree
land on largely the same z-monomials (w_x⁴, w_y⁴, w_x² w_y² ...), so one count of the terms
is the sum over roles and degrees of the largest such count. That count is low for shells,
whose monomials range over different coordinates (u_x w_x², w_x⁴, v_θ w_θ² ...) and land on
different z-monomials (0.81 of the real count at ×1, 0.59 at ×3, and falling); the second count
keys the largest by role, degree *and* the coordinate sets of the monomial's fields, which
over-counts (a shell's monomials still share many z-monomials) by a factor that stays at
:data:`COORDINATE_OVERLAP` = 3.7 (measured 3.76 and 3.68 at ×1, ×2; at ×3 the estimate is
then 1.01 of the real count). The terms T are the larger of the first count and the second
over 3.7 (for plates the first: their w-only monomials share one coordinate set).

**Memory model** (bytes above the interpreter's own), with the engine's arrays:

    M = max over monomials [16 · Σ_fields C(n + e - 1, e)   (combinations int16 + counts)
                            + 130 · min(P, 2^18)            (work arrays of one chunk)
                            + (16 d + 8) · S]               (kept z-index rows, values)
        + 700 · T                                           (tables)

with d the degree of the monomial and S its surviving products; the 700 bytes per term cover
the Python tables (a tuple key and a float per term and coefficient group) and the engine's
per-term temporaries.

**Calibration** (x86-64 Linux, Python 3.11, numpy 2; ``model_from_case``; the peak RSS above
the RSS before the build in a fresh process; plates: plate-pulsatile with w m, n = 1..N and
its u, v basis, "uvw" with u, v, w all 11×11; shells: shell-isotropic-quiescent with every
m-list F times as long, odd m, e.g. [1, 3, 5, 7] → [1, 3, ..., 15] at ×2):

===============  =====  =========  =========  =========  ========  =======
case             dof    terms      T est.     peak RSS   M est.    RSS / M
===============  =====  =========  =========  =========  ========  =======
plate 6×6        56     10,025     14,392     35 MiB     45 MiB    0.78
plate 10×10      120    219,855    241,763    296 MiB    276 MiB   1.07
plate 11×11      141    396,304    406,819    513 MiB    473 MiB   1.08
plate uvw 11×11  363    500,049    654,618    509 MiB    640 MiB   0.80
shell ×1         48     83,363     88,996     50 MiB     96 MiB    0.52
shell ×2         96     529,850    543,500    214 MiB    414 MiB   0.52
shell ×3         144    1,661,345  1,674,637  769 MiB    1212 MiB  0.63
===============  =====  =========  =========  =========  ========  =======

So the estimate is within a factor 2 of the measured peak at these sizes (0.52–1.08) and the
shells' ratio no longer grows with the basis (with the first term count alone it was 1.03 at
×3: an underestimate); the shells' terms are estimated to 1–7 %, their per-term bytes are
about 480 against the plates' 700 (the per-term constant is the plates'), so the shells'
estimate is conservative. The estimate takes 0.05–0.2 s for the plates,
0.3–1.4 s for the shells (the 1-D integrals it computes are cached for the build). It covers
the integration, which is the build's peak: ``system_from_case(compile=False)`` peaked at the
same RSS (8×8: 0.169 GiB against 0.162; 10×10: 0.349 against 0.367). ``tests/test_resources.py``
checks the estimate against ``tracemalloc`` at two small sizes.

**The C compiler** (``compile=True``; a separate process that starts while the model is held,
so its peak adds to the integration's: :attr:`BuildEstimate.total_bytes`). CasADi's SX code is
one C statement per instruction (≈ 24 B) in a few huge functions, on which gcc's optimiser is
superlinear; MX code is mostly index data, cheap per byte. Measured (peak RSS of the waited-for
children, ``getrusage(RUSAGE_CHILDREN).ru_maxrss``: gcc and its cc1; their CPU time; fresh
compile cache; gcc 12, load 6–10 on 2 cores) against :func:`estimate_compile` from the measured
instructions (SX) or C size (MX):

=============  ====  =======  =========  =====  ==========  =======  ========  =======
model          code  terms    instr.     C      gcc RSS     est.     gcc CPU   est.
=============  ====  =======  =========  =====  ==========  =======  ========  =======
plate 3×3      SX    373      7,528      184 kB   98 MiB      94      1.2 s     1.2 s
plate 4×4      SX    1,127    26,190     588 kB  149 MiB     149      5.2 s     6.0 s
plate 5×5      SX    3,615    85,435     2.1 MB  511 MiB     513     45.6 s    46 s
plate 6×6      SX    10,025   237,240    5.7 MB  866 MiB     882     64 s      66 s
plate 3×3      MX    373      —          140 kB   99 MiB      97      1.0 s     1.1 s
plate 5×5      MX    3,615    —          570 kB  113 MiB     103      2.8 s     1.3 s
shell ×1       MX    83,363   —          6.1 MB  186 MiB     182      4.2 s     4.3 s
=============  ====  =======  =========  =====  ==========  =======  ========  =======

(the -O2/-O1 coefficients are fitted to these points; the 6×6 plate, compiled at -O1, is the
only -O1 point: its exponents are assumed). Before the build the instructions and the C size are
not known: :func:`compile_from_terms` takes the backend ``System.from_case`` picks by default
(MX above ``MX_ABOVE_TERMS`` terms), 23 SX instructions per term (measured 20–24) or 100 kB +
240 B per term of MX C (measured with the pair-product and Hessian tables: 51-dof
shell-isotropic 23.5 MB for 99,083 terms, 237 B; shell-isotropic-quiescent ×4 616 MB for
2,556,948 terms, 241 B, gcc -O2 5.3 GiB peak and 160 s CPU; the 73 B of the table above
predate the Hessian tables),
from the estimated terms; the term
estimate's error (1.0–1.4 × the real count, above) carries over, superlinearly for SX. Above
``codegen.MAX_INSTRUCTIONS`` codegen does not compile (CasADi's virtual machine): no compiler
cost.

**Time.** The integration's CPU time is estimated as 0.3 s + 0.8 µs per field-term product
(measured: shell ×2 15 s, estimated 21; shell ×3 84 s, estimated 87; plates 5×5, 6×6 0.5,
1.1 s wall, estimated 0.4, 0.8), the compiler's as above;
a build estimated above :data:`LONG_BUILD_S` (60 s) prints both estimates before it starts
(:func:`check_build`, standard error, not at the quiet level; every build at the verbose
level), e.g. for the shell ×3 ``[casfsi] model 'shell-isotropic-quiescent': estimated build:
integration ≈ 1.2 GB, 1 min 27 s CPU (1.08e+08 field-term products, ≈ 1.67e+06 terms); C
compiler (MX, -O2; none if cached) ≈ 5.7 GB, 3 min 42 s CPU; memory limit 21.7 GB (available
memory)``.

**The limit** (:func:`resolve_memory_limit`): an explicit ``memory_limit`` (bytes, or a string
such as ``"32G"``), else the environment variable ``CASFSI_MEMORY_LIMIT`` (same forms), else the
available memory (``MemAvailable`` of /proc/meminfo, or ``os.sysconf`` free pages). Above it
:func:`check_build` raises :class:`ResourceLimitError` (a :class:`~casfsi.case.CaseError`:
the command line reports it as ``casfsi: error: ...``, exit status 2) naming the estimate and
the limit.

>>> parse_memory("32G"), parse_memory("1.5GiB"), parse_memory("512M"), parse_memory(1000)
(34359738368, 1610612736, 536870912, 1000)
"""
from __future__ import annotations

import dataclasses
import math
import os
import re
import sys
from dataclasses import dataclass

import numpy as np

from ..case import CaseError
from .energy import (CHUNK, combinations_with_replacement, density_monomials,
                     multinomial_counts, row_values)
from .terms import is_direct, term_basis, term_role

#: above this many potential terms, ``backend="auto"`` chooses the MX tensor backend
#: (:func:`casfsi.model.from_case.system_from_case`); the estimate follows the same choice
MX_ABOVE_TERMS = 20000

#: environment variable raising (or lowering) the memory limit of a build, e.g. "32G"
ENV_VAR = "CASFSI_MEMORY_LIMIT"

#: bytes per stored combination (int16 indices up to 4 per row + a float64 count, rounded)
BYTES_PER_COMBINATION = 16
#: bytes of work arrays per enumerated product in a chunk (measured with tracemalloc)
BYTES_PER_CHUNK_ROW = 130
#: bytes per estimated polynomial term through the rest of the build (calibrated, see above)
BYTES_PER_TERM = 700
#: the second term count (largest per role, degree and coordinate sets of the fields, summed)
#: over-counts the distinct z-monomials of a shell by this factor (measured 3.7 on the
#: shell refined ×1 and ×2, confirmed at ×3: 0.99), see the module docstring
COORDINATE_OVERLAP = 3.7


#: integration time per enumerated field-term product, s, and its fixed part (calibrated,
#: CPU time, see the module docstring)
SECONDS_PER_PRODUCT = 0.8e-6
SECONDS_BASE = 0.3
#: the C compiler (gcc, a separate process) on CasADi's straight-line SX code of N
#: elementary instructions: peak RSS = GCC_BASE_BYTES + GCC_SX_BYTES[level] · (N / 1e5)^β,
#: CPU time = GCC_SX_BASE_SECONDS + GCC_SX_SECONDS[level] · (N / 1e5)^γ at the level codegen
#: uses (-O2 up to codegen.O1_ABOVE_INSTRUCTIONS, then -O1); β, γ: GCC_SX_EXPONENTS
#: (calibrated, see the module docstring)
GCC_BASE_BYTES = 85 * 2 ** 20
GCC_SX_BYTES = {"-O2": 550 * 2 ** 20, "-O1": 200 * 2 ** 20}
GCC_SX_SECONDS = {"-O2": 60.0, "-O1": 18.0}
GCC_SX_EXPONENTS = {"-O2": (1.6, 1.8), "-O1": (1.6, 1.5)}
GCC_SX_BASE_SECONDS = 0.6
#: the C compiler on MX code (mostly index data): bytes and seconds per byte of C
GCC_MX_BYTES_PER_C_BYTE = 15.0
GCC_MX_BASE_BYTES = 95 * 2 ** 20
GCC_MX_SECONDS_PER_C_BYTE = 0.55e-6
GCC_MX_BASE_SECONDS = 1.0
#: before the build, from the estimated polynomial terms T: SX instructions ≈ 23 T (rhs and
#: both Jacobians), MX C ≈ 100 kB + 240 B · T (measured, see the module docstring)
SX_INSTRUCTIONS_PER_TERM = 23.0
MX_C_BYTES_PER_TERM = 240.0
MX_C_BASE_BYTES = 100_000
#: builds estimated to take longer than this (CPU s, integration and compiler) print their
#: estimate first (the default plate, 29 dof, is estimated at 10 s: the superlinear compiler
#: estimate on its 4× overestimated terms; measured 1.4 s)
LONG_BUILD_S = 60.0


class ResourceLimitError(CaseError):
    """A build refused before it started: its estimated memory exceeds the limit."""


@dataclass(frozen=True)
class CompileEstimate:
    """Estimated cost of compiling a System's C code (the C compiler, a separate process).

    Attributes
    ----------
    backend : "sx" (straight-line code, one statement per instruction) or "mx"
    instructions : SX instructions (``Function.n_instructions()``, summed; 0 for MX)
    c_bytes : size of the generated C, bytes (estimated for SX: 24 B per instruction)
    flags : optimisation level codegen uses ("-O2", "-O1"; "" when it does not compile)
    bytes : peak RSS of the compiler, bytes
    seconds : CPU time of the compiler, s
    """
    backend: str
    instructions: int
    c_bytes: int
    flags: str
    bytes: int
    seconds: float


@dataclass(frozen=True)
class BuildEstimate:
    """Estimated size of a model build (see the module docstring).

    Attributes
    ----------
    products : field-term products the integration enumerates (all monomials)
    largest : products of the largest monomial
    terms : estimated polynomial terms (all roles)
    bytes : estimated peak memory of the integration, bytes above the interpreter's
    seconds : estimated CPU time of the integration, s
    compile : estimated C compile of the System built from it (default backend), or None
    """
    products: int
    largest: int
    terms: int
    bytes: int
    seconds: float = 0.0
    compile: CompileEstimate | None = None

    @property
    def total_bytes(self) -> int:
        """Peak memory with the C compiler running (it starts while the model is held):
        the integration's estimate plus the compiler's."""
        return self.bytes + (self.compile.bytes if self.compile else 0)

    @property
    def total_seconds(self) -> float:
        return self.seconds + (self.compile.seconds if self.compile else 0.0)


def parse_memory(value) -> int:
    """Bytes from an int or a string ``"32G"``, ``"32GB"``, ``"32GiB"``, ``"512M"``, ``"1e9"``
    (K, M, G, T are powers of 1024)."""
    if isinstance(value, (int, np.integer)) and not isinstance(value, bool):
        out = int(value)
    elif isinstance(value, float) and math.isfinite(value):
        out = int(value)
    elif isinstance(value, str):
        m = re.fullmatch(r"\s*([0-9]*\.?[0-9]+(?:[eE][+-]?[0-9]+)?)\s*([kKmMgGtT]?)(?:i?[bB])?\s*",
                         value)
        if not m:
            raise ValueError(f"memory limit: expected bytes or a size such as '32G', "
                             f"got {value!r}")
        scale = 1024 ** " KMGT".index(m.group(2).upper() or " ")
        out = int(float(m.group(1)) * scale)
    else:
        raise ValueError(f"memory limit: expected bytes or a size such as '32G', got {value!r}")
    if out <= 0:
        raise ValueError(f"memory limit: must be positive, got {value!r}")
    return out


def available_memory() -> int | None:
    """Memory available to a new allocation, bytes (MemAvailable; None when unknown)."""
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    try:
        return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (ValueError, OSError, AttributeError):
        return None


def resolve_memory_limit(explicit=None) -> tuple[int | None, str]:
    """(limit in bytes or None, where it comes from): ``explicit``, else ``CASFSI_MEMORY_LIMIT``,
    else the available memory."""
    if explicit is not None:
        return parse_memory(explicit), "memory_limit"
    env = os.environ.get(ENV_VAR)
    if env:
        try:
            return parse_memory(env), ENV_VAR
        except ValueError as err:
            raise CaseError(f"{ENV_VAR}={env!r}: {err}") from None
    return available_memory(), "available memory"


def _fmt(nbytes: float) -> str:
    for unit, scale in (("TB", 2 ** 40), ("GB", 2 ** 30), ("MB", 2 ** 20)):
        if nbytes >= scale:
            return f"{nbytes / scale:.1f} {unit}"
    return f"{nbytes / 2 ** 10:.0f} kB"


# ----------------------------------------------------------------------------- estimate
def estimate_build(basis, terms, params, max_degree: int = 8, samples: int = 4096,
                   seed: int = 0) -> BuildEstimate:
    """Estimate the products, terms and peak memory of integrating ``terms`` over ``basis``
    (the arguments of :func:`casfsi.model.assembly.build_model`; ``params`` the mapping of SX
    the terms read). Nothing is integrated (see the module docstring)."""
    rng = np.random.default_rng(seed)
    by_space: dict = {}
    by_coords: dict = {}
    products = largest = 0
    n_terms = 0.0
    peak_monomial = 0.0
    n = basis.n
    for term in terms:
        if is_direct(term):
            continue
        if hasattr(term, "modal") or not hasattr(term, "expr"):
            n_terms += n * (n + 1) / 2         # a closed-form modal table: one quadratic form
            continue
        dom = getattr(term, "domain", "surface")
        tb = term_basis(term, basis)
        coefs, arrays = density_monomials(term.expr, tb, params, max_degree,
                                          type(term).__name__)
        x_end = float(term.x_end) if dom == "end" else None
        role = term_role(term)
        zsets = [_zset_key(fa) for fa in arrays]
        for mono in coefs:
            p, stored, surv = _monomial_size(mono, arrays, tb, x_end, samples, rng)
            products += p
            largest = max(largest, p)
            expo: dict = {}
            for i in mono:
                expo[zsets[i]] = expo.get(zsets[i], 0) + 1
            space = math.prod(math.comb(size + e - 1, e) for (_, size), e in expo.items())
            distinct = surv / max(p / max(space, 1), 1.0)   # products per z-monomial
            key = (role, len(mono))
            by_space[key] = max(by_space.get(key, 0.0), distinct)
            key = (role, len(mono), tuple(sorted((z[0], e) for z, e in expo.items())))
            by_coords[key] = max(by_coords.get(key, 0.0), distinct)
            peak_monomial = max(peak_monomial,
                                BYTES_PER_COMBINATION * stored
                                + BYTES_PER_CHUNK_ROW * min(p, _chunk())
                                + (16 * len(mono) + 8) * surv)
    n_terms += max(sum(by_space.values()), sum(by_coords.values()) / COORDINATE_OVERLAP)
    nbytes = peak_monomial + BYTES_PER_TERM * n_terms
    return BuildEstimate(int(products), int(largest), int(round(n_terms)), int(nbytes),
                         SECONDS_BASE + SECONDS_PER_PRODUCT * products,
                         compile_from_terms(n_terms))


# ----------------------------------------------------------------------------- compiler
def _codegen_limits() -> tuple[int, int]:
    from .codegen import MAX_INSTRUCTIONS, O1_ABOVE_INSTRUCTIONS
    return O1_ABOVE_INSTRUCTIONS, MAX_INSTRUCTIONS


def estimate_compile(instructions: int = 0, c_bytes: int | None = None,
                     backend: str = "sx") -> CompileEstimate:
    """Peak RSS and CPU time of compiling generated C (see the module docstring).

    ``backend="sx"``: from the SX ``instructions`` (the flags codegen picks: -O2, -O1 above
    ``codegen.O1_ABOVE_INSTRUCTIONS``, no compile above ``codegen.MAX_INSTRUCTIONS``: zero
    cost, CasADi's virtual machine is used); ``"mx"``: from ``c_bytes``, the C file size."""
    if backend == "mx":
        c = int(c_bytes or 0)
        return CompileEstimate("mx", 0, c, "-O2",
                               int(GCC_MX_BASE_BYTES + GCC_MX_BYTES_PER_C_BYTE * c),
                               GCC_MX_BASE_SECONDS + GCC_MX_SECONDS_PER_C_BYTE * c)
    if backend != "sx":
        raise ValueError(f"estimate_compile: backend must be 'sx' or 'mx', got {backend!r}")
    n = int(instructions)
    o1_above, most = _codegen_limits()
    c = int(c_bytes if c_bytes is not None else 24 * n)
    if n > most:
        return CompileEstimate("sx", n, c, "", 0, 0.0)
    level = "-O1" if n > o1_above else "-O2"
    beta, gamma = GCC_SX_EXPONENTS[level]
    x = n / 1e5
    return CompileEstimate("sx", n, c, level,
                           int(GCC_BASE_BYTES + GCC_SX_BYTES[level] * x ** beta),
                           GCC_SX_BASE_SECONDS + GCC_SX_SECONDS[level] * x ** gamma)


def compile_from_terms(terms: float) -> CompileEstimate:
    """The compile estimate before the build, from the estimated polynomial terms: the
    backend ``System.from_case`` picks by default (MX above ``MX_ABOVE_TERMS`` terms), its
    instructions or C size from the measured ratios (module docstring)."""
    if terms > MX_ABOVE_TERMS:
        return estimate_compile(c_bytes=int(MX_C_BASE_BYTES + MX_C_BYTES_PER_TERM * terms),
                                backend="mx")
    return estimate_compile(int(SX_INSTRUCTIONS_PER_TERM * terms), backend="sx")


def compiler_expected() -> bool:
    """A C compiler will run for a compiled build (one is found, ``CASFSI_NO_COMPILE``
    unset); a cached library skips it, which the estimate does not know."""
    from .codegen import find_compiler
    return find_compiler() is not None


def _zset_key(fa) -> tuple:
    """(the z indices a field's terms carry, their number): fields over the same coordinates
    (w_x, w_y, w_xy ...) share the key."""
    rows = np.unique(fa.idx, axis=0)
    return rows.tobytes(), rows.shape[0]


def _chunk() -> int:
    return CHUNK


def _monomial_size(mono, arrays, basis, x_end, samples, rng):
    """(products P, stored combinations Σ C(n+e-1, e), estimated surviving products S)."""
    groups = [(i, mono.count(i)) for i in sorted(set(mono))]
    sizes = [math.comb(arrays[i].n + e - 1, e) for i, e in groups]
    p = math.prod(sizes)
    if p == 0:
        return 0, 0, 0.0
    if p <= samples:                     # small: the exact count of surviving products
        fields, combos = [], []
        for i, e in groups:
            combos.append(combinations_with_replacement(arrays[i].n, e))
            fields += [arrays[i]] * e
        sel = np.unravel_index(np.arange(p), sizes)
        cols = np.concatenate([c[s] for c, s in zip(combos, sel)], axis=1)
        rows, _ = row_values(cols, fields, np.ones(p), basis.lx, basis.ly, x_end)
        return p, sum(sizes), 0.0 if rows is None else float(rows.size)
    # uniform ordered tuples, sorted per field: a sorted product c is drawn with probability
    # Π_fields mult(c_f) / n_f^e_f, so Σ_c [c survives] = Π n^e · E[survives / Π mult]
    cols, weight, fields = [], np.ones(samples), []
    ordered = 1.0
    for i, e in groups:
        n = arrays[i].n
        draw = np.sort(rng.integers(0, n, size=(samples, e)), axis=1)
        weight /= multinomial_counts(draw)
        ordered *= float(n) ** e
        cols.append(draw)
        fields += [arrays[i]] * e
    cols = np.concatenate(cols, axis=1)
    rows, _ = row_values(cols, fields, np.ones(samples), basis.lx, basis.ly, x_end)
    alive = 0.0 if rows is None else float(weight[rows].sum())
    return p, sum(sizes), ordered * alive / samples


# ----------------------------------------------------------------------------- guard
def check_build(basis, terms, params, memory_limit=None, what: str = "model",
                max_degree: int = 8, compile: bool | None = None, log=None) -> BuildEstimate:
    """Estimate the build (:func:`estimate_build`) and raise :class:`ResourceLimitError` when
    it exceeds the limit (:func:`resolve_memory_limit`); returns the estimate otherwise.

    The memory compared is the integration's plus, when the C compiler is expected to run
    (``compile``; None: :func:`compiler_expected`), the compiler's (it runs while the model
    is held). A build that goes ahead and is estimated to take more than :data:`LONG_BUILD_S`
    (or any build at the verbose level) prints its estimate first, to standard error
    (``log``: another callable), except at the quiet level; a refused one prints only the
    refusal (one line)."""
    limit, source = resolve_memory_limit(memory_limit)
    est = estimate_build(basis, terms, params, max_degree)
    if compile is None:
        compile = compiler_expected()
    if not compile:
        est = dataclasses.replace(est, compile=None)
    if limit is not None and est.total_bytes > limit:
        cc = est.compile
        part = (f"; of it the C compiler ≈ {_fmt(cc.bytes)}: CASFSI_NO_COMPILE=1 skips it, "
                f"slower evaluation" if cc is not None and cc.bytes else "")
        raise ResourceLimitError(
            f"{what}: the build needs an estimated {_fmt(est.total_bytes)} "
            f"({est.products:.2e} field-term products, ≈ {est.terms:.2e} polynomial terms"
            f"{part}) but the memory limit is {_fmt(limit)} ({source}); use a smaller basis or "
            f"raise the limit with memory_limit=BYTES or {ENV_VAR}=64G")
    _report(est, what, limit, source, log)
    return est


def describe(est: BuildEstimate) -> str:
    """One line: the estimated memory and CPU time of a build and of its C compile."""
    text = (f"integration ≈ {_fmt(est.bytes)}, {_fmt_s(est.seconds)} "
            f"({est.products:.2e} field-term products, ≈ {est.terms:.2e} terms)")
    cc = est.compile
    if cc is not None:
        if cc.flags:
            text += (f"; C compiler ({cc.backend.upper()}, {cc.flags}; none if cached) ≈ "
                     f"{_fmt(cc.bytes)}, {_fmt_s(cc.seconds)}")
        else:
            text += "; not compiled (too large: CasADi's virtual machine)"
    return text


def _fmt_s(seconds: float) -> str:
    from ..progress import format_duration
    return f"{format_duration(seconds)} CPU"


def _report(est: BuildEstimate, what: str, limit, source: str, log) -> None:
    """Print the estimate of a long build (or any at the verbose level) before it starts."""
    from .. import verbosity
    if verbosity.is_quiet():
        return
    if est.total_seconds < LONG_BUILD_S and not verbosity.is_verbose():
        return
    line = (f"[casfsi] {what}: estimated build: {describe(est)}; memory limit "
            + (f"{_fmt(limit)} ({source})" if limit is not None else "unknown"))
    if log is not None:
        log(line)
    else:
        print(line, file=sys.stderr, flush=True)
