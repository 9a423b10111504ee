"""The integration tier: no ROS, real graphs (the planner on the bundled parts, the CLIs,
the benchmarks' quick modes).

Its tests are marked ``integration`` and ``slow`` here (:func:`helpers.tiers.mark_tier`).
"""

from __future__ import annotations

from helpers.tiers import mark_tier


def pytest_collection_modifyitems(items):
    mark_tier(items, __file__)
