"""The unit tier: its markers.

No unit test builds a planner: the cam planner and its plan (the root conftest's) serve
the integration and e2e tiers.
"""

from __future__ import annotations

from helpers.tiers import mark_tier


def pytest_collection_modifyitems(items):
    mark_tier(items, __file__)
