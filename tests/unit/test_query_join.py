"""The query join's common grasps (``planner._common_rows``) against one ``intersect1d``
per pair, the brute-force definition, on both of its paths (membership table, binary
search) and with arrays shared between pairs as the planner passes them."""

import numpy as np
import pytest

from probe_planner.core import planner as planner_mod


def _reference(rows_from, rows_to):
    pair, row = [np.zeros(0, np.int64)], [np.zeros(0, np.int64)]
    for e, (a, b) in enumerate(zip(rows_from, rows_to, strict=True)):
        common = np.intersect1d(a, b, assume_unique=True)
        pair.append(np.full(len(common), e, dtype=np.int64))
        row.append(common.astype(np.int64))
    return np.concatenate(pair), np.concatenate(row)


def _rows(rng, G, n):
    return np.sort(rng.choice(G, size=n, replace=False)).astype(np.int64)


@pytest.mark.parametrize("mask_entries", [planner_mod._MASK_ENTRIES, 0])
@pytest.mark.parametrize("seed", range(6))
def test_common_rows_equal_intersect_per_pair(monkeypatch, seed, mask_entries):
    monkeypatch.setattr(planner_mod, "_MASK_ENTRIES", mask_entries)
    rng = np.random.default_rng(seed)
    G = int(rng.integers(1, 400))
    layers = [_rows(rng, G, int(rng.integers(0, G + 1))) for _ in range(int(rng.integers(1, 5)))]
    P = int(rng.integers(1, 30))
    # One side repeats a few arrays (layers), the other has its own per pair (samples);
    # either side may be the repeated one.
    shared = [layers[int(rng.integers(len(layers)))] for _ in range(P)]
    own = [_rows(rng, G, int(rng.integers(0, G + 1))) for _ in range(P)]
    for rows_from, rows_to in ((shared, own), (own, shared), (own, own[::-1])):
        pair, row = planner_mod._common_rows(rows_from, rows_to, G)
        ref_pair, ref_row = _reference(rows_from, rows_to)
        assert pair.dtype == row.dtype == np.int64
        np.testing.assert_array_equal(pair, ref_pair)
        np.testing.assert_array_equal(row, ref_row)


def test_common_rows_empty():
    pair, row = planner_mod._common_rows([], [], 10)
    assert len(pair) == len(row) == 0
    empty = np.zeros(0, np.int64)
    pair, row = planner_mod._common_rows([empty, np.arange(3)], [np.arange(5), empty], 10)
    assert len(pair) == len(row) == 0
