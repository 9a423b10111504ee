"""Recording, replay and review of the four-probe cell.

Pure modules (no rclpy, no message packages): :mod:`probe_cell.schemas`,
:mod:`probe_cell.mcap_io`, :mod:`probe_cell.review`. ROS modules: :mod:`probe_cell.recorder`,
:mod:`probe_cell.replay`.
"""
