"""One planning query (:class:`PlanRequest`): start and goal, checked at construction.

Quaternions ``[x, y, z, w]`` object→world (the cell's one strictness policy,
:func:`probe_common.rotations.checked_quaternion`), positions world frame [µm].
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from probe_common.rotations import checked_quaternion
from probe_planner.core.errors import InvalidRequestError
from probe_planner.core.plan import Grasp, checked_vec3

__all__ = ["GOAL_SYMMETRY_MODES", "PlanRequest"]

#: Values of ``PlanRequest.goal_symmetry``.
GOAL_SYMMETRY_MODES = ("none", "auto")


@dataclass(frozen=True)
class PlanRequest:
    """One planning query.

    Attributes
    ----------
    start_orientation, goal_orientation : tuple of 4 float
        Unit quaternions ``[x, y, z, w]``, object→world.
    start_position, goal_position : tuple of 3 float
        Object position c, world frame [µm].
    start_grasp : tuple of 4 int or None
        Contact id per probe (0 = idle) currently holding the object, or None to let the
        planner choose.
    time_limit : float or None
        Search time limit [s].
    regrasp : bool
        ``start_grasp`` is the grasp in hand: when it is not eligible at the start
        orientation (a slip turned the part under the probes), the plan begins with finger
        gaits from it to an eligible grasp there — the probe that lost its access (or
        collides) detaches while the idle one attaches, after one good probe has moved
        first if needed — and goes on from that grasp. False: an ineligible start grasp is
        refused (``INELIGIBLE_GRASP``).
    goal_tolerance : float
        The plan may end anywhere within this geodesic angle of the goal [rad]; 0 (the
        default) is exact.
    goal_symmetry : str
        ``"none"`` (the default here): the goal orientation as given; ``"auto"``: any
        orientation equivalent to it under the part's rotational symmetry (detected
        geometrically, :mod:`probe_planner.core.symmetry`), the cheapest one.
    """

    start_orientation: tuple[float, float, float, float]
    goal_orientation: tuple[float, float, float, float]
    start_position: tuple[float, float, float] = (0.0, 0.0, 0.0)
    goal_position: tuple[float, float, float] = (0.0, 0.0, 0.0)
    start_grasp: tuple[int, int, int, int] | None = None
    time_limit: float | None = None
    regrasp: bool = False
    goal_tolerance: float = 0.0
    goal_symmetry: str = "none"

    def __post_init__(self) -> None:
        object.__setattr__(
            self, "start_orientation", checked_quaternion(self.start_orientation, "start")
        )
        object.__setattr__(
            self, "goal_orientation", checked_quaternion(self.goal_orientation, "goal")
        )
        object.__setattr__(
            self, "start_position", checked_vec3(self.start_position, "start position")
        )
        object.__setattr__(self, "goal_position", checked_vec3(self.goal_position, "goal position"))
        if self.start_grasp is not None:
            object.__setattr__(self, "start_grasp", Grasp(tuple(self.start_grasp)).contacts)
        if self.time_limit is not None and not (
            math.isfinite(self.time_limit) and self.time_limit > 0
        ):
            raise InvalidRequestError(f"time_limit must be > 0 s, got {self.time_limit!r}")
        tol = self.goal_tolerance
        if (
            isinstance(tol, bool)
            or not isinstance(tol, (int, float))
            or not (math.isfinite(tol) and 0.0 <= tol < math.pi)
        ):
            raise InvalidRequestError(
                f"goal_tolerance must be an angle in [0, π) rad, got {self.goal_tolerance!r}"
            )
        object.__setattr__(self, "goal_tolerance", float(tol))
        if self.goal_symmetry not in GOAL_SYMMETRY_MODES:
            raise InvalidRequestError(
                f"goal_symmetry must be one of {', '.join(GOAL_SYMMETRY_MODES)}, "
                f"got {self.goal_symmetry!r}"
            )
