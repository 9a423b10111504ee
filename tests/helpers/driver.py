"""The simulated driver in-process with a client that records what it publishes."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from helpers.ros import (
    wait_for,
)


@dataclass
class DriverCell:
    """A driver node and a client node recording everything the driver publishes.

    Attributes
    ----------
    tips : list of (int, ndarray (4, 3))
        (header stamp [ns], tip positions [µm]) per /tip_poses sample.
    objects : list of (int, ndarray (3,), ndarray (4,))
        (stamp [ns], object position [µm], quaternion [x, y, z, w]) per /object_pose.
    joints, statuses : list
        /joint_states and /execution_status messages.
    """

    ros: Any
    driver: Any
    execute: Any
    cancel: Any
    tips: list = field(default_factory=list)
    objects: list = field(default_factory=list)
    joints: list = field(default_factory=list)
    statuses: list = field(default_factory=list)

    def wait_for(
        self, condition: Callable[[], bool], timeout: float = 10.0, message: str = "condition"
    ) -> None:
        wait_for(condition, timeout, executor=self.ros.executor, message=message)

    def status_of(self, plan_id: str, state: int) -> list:
        return [s for s in self.statuses if s.plan_id == plan_id and s.state == state]

    def wait_state(self, plan_id: str, state: int, timeout: float = 10.0) -> Any:
        self.wait_for(lambda: self.status_of(plan_id, state), timeout, f"{plan_id!r} state {state}")
        return self.status_of(plan_id, state)[0]

    def spin_ticks(self, n: int) -> None:
        """Spin until ``n`` more tip samples arrived."""
        target = len(self.tips) + n
        self.wait_for(lambda: len(self.tips) >= target, 5.0, f"{n} more ticks")
