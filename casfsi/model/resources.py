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
land on largely the same z-monomials (w_x⁴, w_y⁴, w_x² w_y² ...), so the terms T are
estimated as the sum over roles and degrees of the largest such count.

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
its u, v basis, "uvw" with u, v, w all 11×11; shells: shell-isotropic-quiescent with the
m-lists refined ×F):

===============  =====  =========  =======  =========  =======  =======
case             dof    terms      T est.   peak RSS   M est.   RSS / M
===============  =====  =========  =======  =========  =======  =======
plate 6×6        56     10,025     14,392   35 MiB     45 MiB   0.78
plate 10×10      120    219,855    241,763  296 MiB    276 MiB  1.07
plate 11×11      141    396,304    406,819  513 MiB    473 MiB  1.08
plate uvw 11×11  363    500,049    654,618  509 MiB    640 MiB  0.80
shell ×1         48     83,363     67,734   50 MiB     82 MiB   0.61
shell ×2         84     363,183    222,113  155 MiB    194 MiB  0.80
shell ×3         132    1,288,431  746,506  566 MiB    577 MiB  0.98
===============  =====  =========  =======  =========  =======  =======

So the estimate is within a factor 1.7 of the measured peak at these sizes (0.61–1.08); the
shells' terms are underestimated by a factor growing with the basis (1.2 at ×1, 1.7 at ×3),
which the per-term bytes absorb up to ×3. The estimate takes 0.05–0.2 s for the plates,
0.3–1.4 s for the shells (the 1-D integrals it computes are cached for the build). It covers
the integration, which is the build's peak: ``system_from_case(compile=False)`` peaked at the
same RSS (8×8: 0.169 GiB against 0.162; 10×10: 0.349 against 0.367). Not included: the C
compiler of ``compile=True``, a separate process (0.85 GB for the 6×6 plate's SX code, 0.40 GB
for the 8×8 plate's MX code). ``tests/test_resources.py`` checks the estimate against
``tracemalloc`` at two small sizes.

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

import math
import os
import re
from dataclasses import dataclass

import numpy as np

from ..case import CaseError
from .energy import (CHUNK, combinations_with_replacement, density_monomials,
                     multinomial_counts, row_values)
from .terms import is_direct, term_basis, term_role

#: environment variable raising (or lowering) the memory limit of a build, e.g. "32G"
ENV_VAR = "CASFSI_MEMORY_LIMIT"

#: bytes per stored combination (int16 indices up to 4 per row + a float64 count, rounded)
BYTES_PER_COMBINATION = 16
#: bytes of work arrays per enumerated product in a chunk (measured with tracemalloc)
BYTES_PER_CHUNK_ROW = 130
#: bytes per estimated polynomial term through the rest of the build (calibrated, see above)
BYTES_PER_TERM = 700


class ResourceLimitError(CaseError):
    """A build refused before it started: its estimated memory exceeds the limit."""


@dataclass(frozen=True)
class BuildEstimate:
    """Estimated size of a model build (see the module docstring).

    Attributes
    ----------
    products : field-term products the integration enumerates (all monomials)
    largest : products of the largest monomial
    terms : estimated polynomial terms (all roles)
    bytes : estimated peak memory of the build, bytes above the interpreter's
    """
    products: int
    largest: int
    terms: int
    bytes: int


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
            peak_monomial = max(peak_monomial,
                                BYTES_PER_COMBINATION * stored
                                + BYTES_PER_CHUNK_ROW * min(p, _chunk())
                                + (16 * len(mono) + 8) * surv)
    n_terms += sum(by_space.values())
    nbytes = peak_monomial + BYTES_PER_TERM * n_terms
    return BuildEstimate(int(products), int(largest), int(round(n_terms)), int(nbytes))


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
                max_degree: int = 8) -> BuildEstimate:
    """Estimate the build (:func:`estimate_build`) and raise :class:`ResourceLimitError` when
    it exceeds the limit (:func:`resolve_memory_limit`); returns the estimate otherwise."""
    limit, source = resolve_memory_limit(memory_limit)
    est = estimate_build(basis, terms, params, max_degree)
    if limit is not None and est.bytes > limit:
        raise ResourceLimitError(
            f"{what}: the build needs an estimated {_fmt(est.bytes)} "
            f"({est.products:.2e} field-term products, ≈ {est.terms:.2e} polynomial terms) "
            f"but the memory limit is {_fmt(limit)} ({source}); use a smaller basis or raise "
            f"the limit with memory_limit=BYTES or {ENV_VAR}=64G")
    return est
