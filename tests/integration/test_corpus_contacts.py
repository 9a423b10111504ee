"""Every part of the reach corpus loads as a planner object and hosts contacts.

Each generated part (probe_tools.parts, three seeds) goes through the planner's loader
(probe_planner.core.mesh: closed parts unchanged, scan-like open ones closed) and its
contact sampler (44 candidates, at least 10 kept). The generators themselves (closed,
sized, walled, seeded) are tested in tests/unit/test_parts.py.
"""

from __future__ import annotations

import hashlib
import pathlib

import numpy as np
import pytest

from probe_planner.core.contacts import sample_contacts
from probe_planner.core.mesh import ObjectModel
from probe_tools.parts import OPEN_FAMILIES, corpus, part_object

SEEDS = (0, 1, 2)


@pytest.fixture(scope="module")
def parts_by_seed():
    return {seed: corpus(seed) for seed in SEEDS}


@pytest.mark.parametrize("seed", SEEDS)
def test_planner_objects_host_contacts(parts_by_seed, seed, tmp_path):
    problems = []
    counts = {}
    for part in parts_by_seed[seed]:
        obj = part_object(part, tmp_path)
        assert isinstance(obj, ObjectModel)
        assert obj.name == part.name
        path = pathlib.Path(obj.source)
        assert path == tmp_path / f"{part.name}.ply"
        assert obj.digest == hashlib.sha256(path.read_bytes()).hexdigest()
        if part.family in OPEN_FAMILIES:
            if not (obj.repairs and obj.closed):
                problems.append(f"{part.name}: the loader did not close it: {obj.repairs}")
        elif obj.repairs or len(obj.faces) != len(part.mesh.faces):
            problems.append(f"{part.name}: the loader changed the mesh: {obj.repairs}")
        else:
            np.testing.assert_allclose(obj.extent, part.extent, atol=1e-6)
        contacts = sample_contacts(obj, 44, np.random.default_rng(0))
        counts[part.name] = contacts.n
        if contacts.n < 10:
            problems.append(f"{part.name}: only {contacts.n} contact points")
    assert not problems, "\n".join(problems)
    print(counts)
