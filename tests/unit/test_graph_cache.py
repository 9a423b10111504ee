"""The graph cache's key is pinned: existing cache files stay valid across refactors.

``graph-<key[:24]>.npz`` names a cache file, so a change in how the key is computed
(meta JSON, array bytes, ``CACHE_VERSION``) silently orphans every cache on disk. A change
of the key must be deliberate: bump ``CACHE_VERSION`` and the value below together.
"""

from __future__ import annotations

import numpy as np

from probe_planner.core.cell_spec import CACHE_VERSION, CellSpec
from probe_planner.core.params import PlannerParams


def _spec(params: PlannerParams) -> CellSpec:
    rng = np.random.default_rng(0)
    return CellSpec(
        points_object=rng.normal(size=(30, 3)),
        normals_object=rng.normal(size=(30, 3)),
        axes_world=np.eye(4, 3),
        half_angles=np.full(4, 0.2),
        params=params,
        torque_scale=123.4,
        object_digest="digest",
    )


def test_cache_key_bytes_are_unchanged():
    assert CACHE_VERSION == 2
    key = _spec(PlannerParams()).cache_key()
    assert key == "e89f539ea1a8e5d99882ea9c03ff8fbb6ab821c3137c8936169c90db64dc92cd"


def test_cache_key_is_a_sha256_hex_digest_of_every_input():
    key = _spec(PlannerParams()).cache_key()
    assert len(key) == 64 and int(key, 16) >= 0
    assert _spec(PlannerParams(adhesion=False)).cache_key() != key
