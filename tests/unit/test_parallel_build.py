"""The cold build on several threads (probe_planner.core.parallel): the chunk map, the
stability table the same bits on one or several threads, and the staged force-closure
quality equal to the one-pass computation. (The cam's whole graph on 1 and on 3 threads:
tests/integration/test_chunked_build.py.)"""

from __future__ import annotations

import numpy as np
import pytest

from probe_planner.core import parallel, stability, stability_tables
from probe_planner.core.errors import ConfigError


def test_map_chunks_keeps_the_order_and_raises_the_first_error(monkeypatch):
    assert parallel.map_chunks(lambda x: x * x, range(20), workers=3) == [x * x for x in range(20)]
    assert parallel.map_chunks(lambda x: x, [], workers=2) == []

    def boom(x):
        if x == 5:
            raise ValueError("chunk 5")
        return x

    with pytest.raises(ValueError, match="chunk 5"):
        parallel.map_chunks(boom, range(10), workers=2)


def test_workers_from_the_environment(monkeypatch):
    monkeypatch.setenv(parallel.WORKERS_ENV, "3")
    assert parallel.build_workers() == 3
    monkeypatch.delenv(parallel.WORKERS_ENV)
    assert parallel.build_workers() >= 1
    for bad in ("0", "-1", "two"):
        monkeypatch.setenv(parallel.WORKERS_ENV, bad)
        with pytest.raises(ConfigError, match=parallel.WORKERS_ENV):
            parallel.build_workers()


def _contacts(seed: int, n: int):
    """Contacts on a sphere with a flat patch (force-closure triples and plenty of others)."""
    rng = np.random.default_rng(seed)
    normals = rng.normal(size=(n, 3))
    normals[: n // 4] = [0.0, 0.0, 1.0]  # coplanar contacts with one normal
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    points = 50.0 * normals + rng.normal(scale=2.0, size=(n, 3))
    return points, normals


@pytest.mark.parametrize("seed", range(3))
def test_staged_quality_equals_all_candidates_at_once(seed):
    points, normals = _contacts(seed, 16)
    mu, f_max, sides, L = 0.5, 1.0, 4, 50.0
    table = stability_tables.stability_table(points, normals, mu, f_max, sides, L)
    # One pass over every candidate, no pre-filter, no stages: the definition of ε.
    p, n, e = stability._prepare_triples(points[table.triples], normals[table.triples], mu, sides)
    _, hp, hn = stability.normalised_candidates(p, e, n, L, full=True)
    eps = f_max * np.minimum(hp.min(axis=1), hn.min(axis=1))
    expected = np.where(eps > stability.FC_TOL * f_max, eps, 0.0)
    assert 0 < table.is_fc.sum() < len(table.triples)
    np.testing.assert_array_equal(table.quality, expected)
    np.testing.assert_array_equal(table.is_fc, expected > 0)


def test_stability_table_is_the_same_on_one_or_several_workers(monkeypatch):
    points, normals = _contacts(7, 24)
    monkeypatch.setattr(stability, "TRIPLE_CHUNK", 64)  # several chunks
    tables = []
    for workers in ("1", "2", "3"):
        monkeypatch.setenv(parallel.WORKERS_ENV, workers)
        tables.append(stability_tables.stability_table(points, normals, 0.5, 1.0, 4, 50.0))
    for t in tables[1:]:
        np.testing.assert_array_equal(t.quality, tables[0].quality)
        np.testing.assert_array_equal(t.is_fc, tables[0].is_fc)
