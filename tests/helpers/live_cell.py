"""The live cell across processes: planner, driver, camera, executive (and a recorder) as OS
processes, with an action client in the test process (what ``ros2 action send_goal`` does).
Used by the e2e tests of the closed loop and of its faults (fixture ``live_cell``,
tests/e2e/conftest.py).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from helpers.plans import CAM_GOAL
from helpers.ros import RosTestContext
from probe_tools.processes import NodeProcess as ChildProcess

#: The cell's node modules (console scripts' mains).
CELL_MODULES = {
    "planner": "probe_planner.node",
    "driver": "probe_driver_sim.node",
    "vision": "probe_driver_sim.vision_node",
    "executive": "probe_executive.node",
}

#: The line each node logs once it serves.
CELL_READY = {
    "planner": "serving ",
    "driver": "ready:",
    "vision": "ready:",
    "executive": "ready:",
}


@dataclass
class LiveCell:
    """Nodes of a cell as processes in one namespace, and a ``/reorient`` client.

    Attributes
    ----------
    ros : RosTestContext
    start : callable
        The :func:`python_process` starter.
    namespace : str
        A fresh one per cell (``/t<uuid>``): nodes of an earlier test never answer.
    cache_dir : Path
        The planner's graph cache.
    time_scale : float
        The driver's; every other node runs on its sim clock.
    """

    ros: RosTestContext
    start: Callable[..., ChildProcess]
    namespace: str
    cache_dir: Path
    time_scale: float = 5.0
    procs: dict[str, ChildProcess] = field(default_factory=dict)

    def __post_init__(self) -> None:
        from probe_msgs.action import Reorient
        from rclpy.action import ActionClient

        from probe_common.ros import interfaces

        self.node = self.ros.create_node("live_cell_client", namespace=self.namespace)
        self.client = ActionClient(self.node, Reorient, interfaces.REORIENT_ACTION)

    def topic(self, name: str) -> str:
        """``name`` in the cell's namespace."""
        return f"{self.namespace}/{name}"

    def run(self, name: str, wait: bool = True, **params: object) -> ChildProcess:
        """Start node ``name`` (a key of :data:`CELL_MODULES`) with ``params``."""
        from probe_tools.processes import node_args

        # The driver is the cell's clock (time_scale != 1: /clock); the others follow it.
        base: dict[str, object] = (
            {"time_scale": self.time_scale} if name == "driver" else {"use_sim_time": "true"}
        )
        if name == "planner":
            # The cam's graph (577 k nodes) is built before the node serves (2 min on a
            # loaded 2-core machine, longer than a goal waits for /plan), once per run.
            # A search of 10 s (the default limit) can take longer on such a machine.
            base.update(cache_dir=self.cache_dir, preload="['cam']", default_time_limit=120.0)
        args = node_args(CELL_MODULES[name], namespace=self.namespace, params={**base, **params})
        proc = self.start(args)
        self.procs[name] = proc
        if wait:
            proc.wait_for_output(CELL_READY[name], 600 if name == "planner" else 120)
        return proc

    def record(self, path: Path, topics: Sequence[str]) -> ChildProcess:
        """Start ``probe-recorder`` on the cell's ``topics`` (relative names)."""
        from probe_cell.recorder import CELL_TOPICS, LIVE_TOPICS

        known = {**CELL_TOPICS, **LIVE_TOPICS}
        items = [f"{self.topic(t)}:{known['/' + t]}" for t in topics]
        proc = self.start(["-m", "probe_cell.recorder", "--output", str(path), "--topics", *items])
        self.procs["recorder"] = proc
        proc.wait_for_output("recording", 60)
        # "recording" says the recorder subscribed, not that the cell's publishers have
        # discovered it: an event published in between (a goal's first) is never recorded.
        # The cell's nodes discover it about when this process does.
        for t in topics:
            topic = self.topic(t)
            self.ros.wait_for(
                lambda topic=topic: self.node.count_subscribers(topic) >= 1,
                30,
                f"the recorder's subscription to {topic} discovered",
            )
        return proc

    def logs(self) -> str:
        """The tails of every process's log, for assertion messages."""
        return "\n".join(f"--- {k}\n{p.output()[-2500:]}" for k, p in self.procs.items())

    def goal(self, goal_orientation: Sequence[float] = CAM_GOAL, **fields: Any) -> Any:
        """A Reorient goal (``object_name`` cam, from the identity, 1° unless given)."""
        import math

        from geometry_msgs.msg import Quaternion
        from probe_msgs.action import Reorient

        x, y, z, w = goal_orientation
        values = {
            "object_name": "cam",
            "start_orientation": Quaternion(w=1.0),
            "goal_orientation": Quaternion(x=x, y=y, z=z, w=w),
            "tolerance": math.radians(1.0),
            **fields,
        }
        return Reorient.Goal(**values)

    def handshake(self) -> None:
        """Wait for the action server and match its services both ways
        (:func:`action_handshake`)."""
        self.ros.wait_for(self.client.server_is_ready, 120, "the /reorient action server")
        action_handshake(self.client, self.ros)

    def send(self, goal: Any, feedback: list | None = None) -> Any:
        """Send ``goal``; return its goal handle (accepted or not)."""
        sent = self.client.send_goal_async(
            goal,
            feedback_callback=None if feedback is None else (lambda m: feedback.append(m.feedback)),
        )
        self.ros.wait_for(sent.done, 60, "the goal answered")
        return sent.result()

    def result(self, handle: Any, timeout: float = 300) -> Any:
        """Wait for an accepted goal's result; return ``(status, result)``."""
        future = handle.get_result_async()
        self.ros.wait_for(future.done, timeout, "the /reorient result")
        return future.result().status, future.result().result

    def reorient(self, goal: Any, timeout: float = 300, feedback: list | None = None) -> Any:
        """Send ``goal`` and wait for its result: ``(status, result)``."""
        handle = self.send(goal, feedback)
        assert handle.accepted, self.logs()
        return self.result(handle, timeout)


def action_handshake(client: Any, ros: RosTestContext, object_name: str = "cam") -> None:
    """Match the ``/reorient`` action's goal and result services both ways.

    A goal request sent just after discovery can lose its response (rmw: "failed to send
    response (timeout)"); resending the real goal could then run it twice. So a goal the
    executive ends at once (a zero goal quaternion: accepted, then aborted with its
    reason, no motion) is resent until one is answered, and its result awaited. The
    server takes goal requests in order, so any handshake goal sent earlier (its answer
    lost) has already ended by then.
    """
    import math

    from geometry_msgs.msg import Quaternion
    from probe_msgs.action import Reorient

    bad = Reorient.Goal(
        object_name=object_name,
        start_orientation=Quaternion(w=1.0),
        goal_orientation=Quaternion(w=0.0),
        tolerance=math.radians(1.0),
    )
    sends: list = []
    for _ in range(15):
        sends.append(client.send_goal_async(bad))
        deadline = time.monotonic() + 2.0
        while not any(s.done() for s in sends) and time.monotonic() < deadline:
            ros.executor.spin_once(timeout_sec=0.05)
        if any(s.done() for s in sends):
            break
    answered = [s.result() for s in sends if s.done()]
    assert answered, "the /reorient action never answered a goal request"
    for handle in answered:
        if handle.accepted:
            result = handle.get_result_async()
            ros.wait_for(result.done, 30, "the handshake goal's result")
            assert not result.result().result.success
