"""Messages ↔ the simulator's own records: disturbance events, camera measurements.

The plan, the state and the status every driver publishes are :mod:`probe_driver.conversions`.
"""

from __future__ import annotations

import json

from builtin_interfaces.msg import Time
from geometry_msgs.msg import PoseWithCovarianceStamped
from std_msgs.msg import String

from probe_common.ros.geometry_conversions import pose_msg_from_pose
from probe_common.stamps import ns_from_stamp
from probe_driver_sim.disturbances import DisturbanceEvent


def disturbance_msg_from_event(event: DisturbanceEvent, stamp: Time) -> String:
    """:class:`DisturbanceEvent` → std_msgs/String holding one JSON object
    (``kind``, ``probe``, ``step`` (1-based), ``angle_deg``, ``axis_object``, ``lost``,
    ``message``, ``stamp_ns``)."""
    doc = event.to_dict()
    doc["stamp_ns"] = ns_from_stamp(stamp)
    return String(data=json.dumps(doc))


def measured_msg_from_measurement(measurement, header) -> PoseWithCovarianceStamped:
    """:class:`~probe_driver_sim.vision.Measurement` [µm] → PoseWithCovarianceStamped [m]."""
    msg = PoseWithCovarianceStamped()
    msg.header = header
    msg.pose.pose = pose_msg_from_pose(measurement.position, measurement.orientation)
    msg.pose.covariance = [float(v) for v in measurement.covariance.ravel()]
    return msg
