"""The four XYZ stages of the driver (no ROS): joint coordinates, checks, home positions.

A stage is described by the cell's one probe record, :class:`probe_common.probes.Probe`
(its axis, travel box, speed and acceleration limits, retract distance; the planner reads
the same records' cone geometry), so planner and driver cannot disagree about a probe.

Joint coordinates: each probe sits on an XYZ stage whose three prismatic axes are parallel
to the world x, y, z axes and read the world coordinates of the tip, so the 12 joint
positions are the four tips flattened (``probe1_x, probe1_y, probe1_z, ..., probe4_z``).
Units: µm.
"""

from __future__ import annotations

import math

import numpy as np

from probe_common.probes import N_PROBES, Probe
from probe_common.validators import checked_array
from probe_driver.errors import DriverConfigError

__all__ = [
    "AXIS_NAMES",
    "DEFAULT_HOME_DISTANCE",
    "JOINT_NAMES",
    "N_JOINTS",
    "check_stages",
    "default_home_tips",
    "home_tips_world",
]

N_JOINTS = 3 * N_PROBES
AXIS_NAMES = ("x", "y", "z")
#: The 12 prismatic joints, in ``/joint_states`` order (``probe1_x`` ... ``probe4_z``).
JOINT_NAMES = tuple(f"probe{k + 1}_{axis}" for k in range(N_PROBES) for axis in AXIS_NAMES)


def check_stages(stages) -> tuple[Probe, ...]:
    """Check that ``stages`` are four :class:`~probe_common.probes.Probe` with ids 1..4 in order."""
    stages = tuple(stages)
    ids = [s.id for s in stages]
    if ids != list(range(1, N_PROBES + 1)):
        raise DriverConfigError(f"the driver needs probes 1..4 in order, got ids {ids}")
    return stages


def home_tips_world(stages, center_world, distance: float) -> np.ndarray:
    """Home (start-up) tip positions: ``center + distance · axis_k``, checked in the stages.

    Parameters
    ----------
    stages : sequence of Probe, length 4
    center_world : array_like, shape (3,)
        Where objects are expected, world frame [µm].
    distance : float
        Stand-off of every home tip from ``center_world`` along its own axis [µm].

    Returns
    -------
    ndarray, shape (4, 3)
        Home tips, world frame [µm].
    """
    stages = check_stages(stages)
    center = checked_array(center_world, (3,), "home_center_um", error=DriverConfigError)
    if not (math.isfinite(distance) and distance > 0 and np.all(np.isfinite(center))):
        raise DriverConfigError(f"home_distance_um must be finite and > 0, got {distance!r}")
    tips = center + distance * np.array([s.axis_world for s in stages])
    for s, tip in zip(stages, tips, strict=True):
        if np.any(tip < s.stage_min) or np.any(tip > s.stage_max):
            raise DriverConfigError(
                f"probe {s.id} home {tip.tolist()} µm lies outside its stage "
                f"[{s.stage_min.tolist()}, {s.stage_max.tolist()}]"
            )
    return tips


#: The default stand-off of the home tips from the origin [µm] (the simulator's shipped
#: ``home_distance``; tests/unit/test_joint_trajectory.py keeps the two equal).
DEFAULT_HOME_DISTANCE = 1000.0


def default_home_tips(stages) -> np.ndarray:
    """The default home tips of ``stages``, shape (4, 3), world [µm]: ``DEFAULT_HOME_DISTANCE``
    from the origin along each axis (where a driver started with its defaults holds the
    probes: what a plan's joint trajectory starts from when nothing else is known)."""
    return home_tips_world(stages, (0.0, 0.0, 0.0), DEFAULT_HOME_DISTANCE)
