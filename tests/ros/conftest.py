"""The ROS tier: nodes in a private rclpy context in this process (``ros_context``).

Its tests are marked ``ros`` here (:func:`helpers.tiers.mark_tier`).
"""

from __future__ import annotations

from helpers.tiers import mark_tier

#: Run last in the session. After its driver nodes have run in this process, an in-process
#: server created later (test_planner_node's planner) is never discovered by a new
#: participant, in this process or another (seen in every whole-tier run; not yet
#: explained: participants left behind by the managed driver are the suspect). Each file
#: passes alone; the order keeps the tier meaningful until the leak is found.
LAST = "test_bad_input_driver.py"


def pytest_collection_modifyitems(items):
    mark_tier(items, __file__)
    last = [i for i in items if i.path.name == LAST]
    if last:
        items[:] = [i for i in items if i.path.name != LAST] + last
