"""The packaging tier: colcon, Docker files, the imports of the core and of probe_common,
what modules load in a fresh interpreter.

Its tests are marked ``packaging`` and ``slow`` here (:func:`helpers.tiers.mark_tier`).
"""

from __future__ import annotations

from helpers.tiers import mark_tier


def pytest_collection_modifyitems(items):
    mark_tier(items, __file__)
