"""probe_planner: in-hand reorientation planning for a four-probe micromanipulation cell.

The planning core lives in :mod:`probe_planner.core` and imports no ROS; the ROS node
and the message conversions live beside it (``node.py``, ``conversions.py``).
"""

__version__ = "0.1.0"
