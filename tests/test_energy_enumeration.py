"""The enumeration of field-term products in the exact integration engine
(casfsi.model.energy._integrate_monomial): combinations with repetition, their multinomial
counts, and the memory they take.

Independent sources: ``itertools.combinations_with_replacement`` (order and content), the
multinomial coefficient e!/Π k_j! from ``math.factorial`` over the counted multiplicities,
the multinomial theorem (Σ of the counts over all combinations = n^e), and for memory the
size of the C(n+3, 4) × n multiplicity matrix the engine no longer builds.
"""
import itertools
import math
import tracemalloc
from collections import Counter

import numpy as np
import pytest

import casfsi
from casfsi.model import energy as en
from casfsi.physics.plate import plate_basis_of_case


@pytest.mark.parametrize("n,e", [(1, 1), (1, 4), (3, 2), (7, 3), (12, 4), (5, 5)])
def test_combinations_match_itertools_in_order(n, e):
    got = en.combinations_with_replacement(n, e)
    ref = list(itertools.combinations_with_replacement(range(n), e))
    assert got.shape == (math.comb(n + e - 1, e), e)
    assert [tuple(r) for r in got.tolist()] == ref


@pytest.mark.parametrize("n,e", [(4, 1), (6, 2), (9, 3), (11, 4)])
def test_multinomial_counts(n, e):
    cmb = en.combinations_with_replacement(n, e)
    got = en.multinomial_counts(cmb)
    ref = [math.factorial(e) / math.prod(math.factorial(k) for k in Counter(r).values())
           for r in cmb.tolist()]
    assert got.tolist() == ref
    # multinomial theorem: the counts of all sorted tuples add up to the n^e ordered ones
    assert got.sum() == n ** e


def test_index_type_is_small():
    assert en.combinations_with_replacement(100, 4).dtype == np.int16
    assert en._index_dtype(40000) == np.int32


def test_quartic_monomial_memory_is_linear_in_the_combinations():
    """∫∫ w_x⁴ over a 7×7 w basis (C(52, 4) = 270,725 combinations): the traced peak stays
    below 1/4 of the 16·n·C(n+3, 4) bytes = 202 MiB the multiplicity matrix took (measured:
    34 MiB, against 213 MiB before), and the result matches a trapezoid-rule evaluation of
    the integrals times the number of orderings of each z-monomial."""
    case = casfsi.load_case("plate-pulsatile", {"basis.w": [{"m": list(range(1, 8)),
                                                              "n": list(range(1, 8))}]})
    basis = plate_basis_of_case(case)
    fa = en._FieldArrays(basis.field_terms("w_x"))
    n = fa.n
    assert n == 49
    tracemalloc.start()
    try:
        out = en._integrate_monomial((0, 0, 0, 0), [fa], basis.lx, basis.ly)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    old_bytes = 16 * n * math.comb(n + 3, 4)
    assert peak < old_bytes / 4, (peak, old_bytes)
    # brute force on a sample of z-monomials: in ∫∫ (Σ_k q_k X_k Y_k)⁴ the coefficient of
    # q_a q_b q_c q_d is (number of distinct orderings of a, b, c, d) · ∫ ΠX dx · ∫ ΠY dy
    by_z = {t.index: t for t in basis.field_terms("w_x")}
    s = np.linspace(0.0, basis.lx, 4001)
    y = np.linspace(0.0, basis.ly, 4001)
    keys = list(out)
    for key in [keys[i] for i in np.random.default_rng(3).choice(len(keys), 6, replace=False)]:
        fx, fy = np.ones_like(s), np.ones_like(y)
        for z in key:
            term = by_z[(z,)]
            fx = fx * term.coef * term.x(s, basis.lx)
            fy = fy * term.y(y, basis.ly)
        orderings = len(set(itertools.permutations(key)))
        ref = orderings * np.trapezoid(fx, s) * np.trapezoid(fy, y)
        assert out[key] == pytest.approx(ref, rel=1e-6)
