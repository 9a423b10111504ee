"""Analyses above the planner: reach over orientation pairs, ranking probe layouts for a part.

They use the planning core (:class:`~probe_planner.core.planner.Planner`) and, like it,
import no ROS; the command lines that run them are :mod:`probe_planner.cli`.
"""
