"""The ROS tier: nodes in a private rclpy context in this process (``ros_context``).

Its tests are marked ``ros`` here (:func:`helpers.tiers.mark_tier`).
"""

from __future__ import annotations

from helpers.tiers import mark_tier


def pytest_collection_modifyitems(items):
    mark_tier(items, __file__)
