"""The integration engine's row helpers (casfsi.model.energy) against plain references: the
distinct rows and inverse of ``_unique_rows`` (presence-table path for small code spaces,
sort path otherwise) against ``numpy.unique(axis=0)``, and the table of ``_as_table`` (order
included) against a row-by-row dictionary."""
from __future__ import annotations

import numpy as np
import pytest

from casfsi.model.energy import _as_table, _unique_rows


@pytest.mark.parametrize("d, hi, n", [(1, 5, 300), (2, 9, 4000), (4, 7, 5000), (4, 400, 3000),
                                      (6, 5, 2000)])
def test_unique_rows_and_table_equal_plain_references(d, hi, n):
    rng = np.random.default_rng(d * 1000 + hi)
    rows = np.sort(rng.integers(-1, hi, size=(n, d)), axis=1).astype(np.int16)
    uniq, inv = _unique_rows(rows)
    ref_u, ref_i = np.unique(rows, axis=0, return_inverse=True)
    assert uniq.dtype == rows.dtype
    np.testing.assert_array_equal(uniq, ref_u)
    np.testing.assert_array_equal(inv, ref_i.reshape(-1))
    vals = rng.normal(size=n) * (rng.random(n) < 0.8)
    acc = np.bincount(inv, weights=vals, minlength=uniq.shape[0])
    ref = {}
    for r, a in zip(ref_u.tolist(), acc.tolist()):
        if a != 0.0:
            ref[tuple(i for i in r if i >= 0)] = a
    assert list(_as_table(uniq, acc).items()) == list(ref.items())
