"""The unit tier: its markers (the cam planner and its plan are the root conftest's)."""

from __future__ import annotations

from helpers.tiers import mark_tier


def pytest_collection_modifyitems(items):
    mark_tier(items, __file__)
