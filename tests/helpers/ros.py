"""ROS test helpers: a private rclpy context, waits on conditions, the /plan handshake,
a planner node in its own process (docs/testing.md "Rules for tests that talk over DDS")."""

from __future__ import annotations

import contextlib
import signal
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from helpers.imports import require_module
from helpers.tiers import REPO_ROOT
from probe_tools.processes import NodeProcess


@dataclass
class RosTestContext:
    """A private rclpy context with a single-threaded executor bound to it.

    Attributes
    ----------
    rclpy : module
        The rclpy module.
    context : rclpy.context.Context
        The private context (initialised).
    executor : rclpy.executors.SingleThreadedExecutor
        Executor bound to ``context``; nodes made with :meth:`create_node` are added to it.
    nodes : list of rclpy.node.Node
        Nodes made with :meth:`create_node`, destroyed at teardown.
    """

    rclpy: Any
    context: Any
    executor: Any
    nodes: list[Any] = field(default_factory=list)

    def create_node(self, name: str, **kwargs: Any) -> Any:
        """Create a node in the private context and add it to the executor.

        Parameters
        ----------
        name : str
            Node name.
        **kwargs
            Passed to ``rclpy.node.Node``.

        Returns
        -------
        rclpy.node.Node
            The node; destroyed at teardown.
        """
        from rclpy.node import Node

        node = Node(name, context=self.context, **kwargs)
        self.nodes.append(node)
        self.executor.add_node(node)
        return node

    def wait_for(
        self, condition: Callable[[], bool], timeout: float, message: str = "condition"
    ) -> None:
        """Spin the executor until ``condition()`` is true.

        Parameters
        ----------
        condition : callable returning bool
            Checked after every spin.
        timeout : float
            Time limit [s].
        message : str
            What is awaited, for the failure message.

        Raises
        ------
        TimeoutError
            When ``condition()`` is still false after ``timeout`` seconds.
        """
        wait_for(condition, timeout, executor=self.executor, message=message)

    def call(self, client: Any, request: Any, *, attempts: int, timeout: float) -> Any | None:
        """:func:`call_with_resend` on this context's executor."""
        return call_with_resend(
            client, request, executor=self.executor, attempts=attempts, timeout=timeout
        )


def call_with_resend(
    client: Any, request: Any, *, executor: Any, attempts: int, timeout: float
) -> Any | None:
    """Call a service, resending after ``timeout`` [s], up to ``attempts`` times.

    For idempotent services only. ``service_is_ready`` can be true before DDS has
    matched every endpoint of the pair (after a restart the dead server's endpoints
    even linger until their lease ends), and a request or reply sent in that window is
    lost; resending is what a real client does too.

    Returns
    -------
    The response, or None if no attempt got one.
    """
    for _attempt in range(attempts):
        future = client.call_async(request)
        try:
            wait_for(future.done, timeout, executor=executor, message="the service response")
        except TimeoutError:
            client.remove_pending_request(future)
            continue
        return future.result()
    return None


def plan_service_handshake(client: Any, *, executor: Any, timeout: float = 60.0) -> None:
    """Wait until ``/plan`` answers, with a request that fails at once (unknown object).

    After one reply both directions of the service are matched, so the caller's next
    request, which may plan for a minute and must not be resent (``execute=True``), is
    not lost in the window described in :func:`call_with_resend`.

    Raises
    ------
    TimeoutError
        When no reply came within ``timeout`` [s] (requests resent every 2 s).
    """
    from probe_msgs.srv import Plan

    request = Plan.Request(object_name="no-such-object-handshake")
    attempts = max(1, int(timeout / 2.0))
    reply = call_with_resend(client, request, executor=executor, attempts=attempts, timeout=2.0)
    if reply is None:
        raise TimeoutError(f"/plan did not answer a handshake request within {timeout:.0f} s")
    assert not reply.success, "the handshake's unknown object was planned for"


def wait_for(
    condition: Callable[[], bool],
    timeout: float,
    *,
    executor: Any | None = None,
    message: str = "condition",
    period: float = 0.05,
) -> None:
    """Wait until ``condition()`` is true, spinning ``executor`` meanwhile.

    Parameters
    ----------
    condition : callable returning bool
        Checked after every spin (or poll).
    timeout : float
        Time limit [s].
    executor : rclpy executor, optional
        Spun with ``spin_once(timeout_sec=period)`` while waiting, so callbacks run and the
        wait ends as soon as work arrives. Without one, the condition is polled every
        ``period`` seconds (for conditions on processes or files).
    message : str
        What is awaited, for the failure message.
    period : float
        Longest pause between two checks [s].

    Raises
    ------
    TimeoutError
        When ``condition()`` is still false after ``timeout`` seconds.
    """
    deadline = time.monotonic() + timeout
    while not condition():
        remaining = deadline - time.monotonic()
        if remaining <= 0:
            raise TimeoutError(f"timed out after {timeout:.1f} s waiting for {message}")
        if executor is not None:
            executor.spin_once(timeout_sec=min(period, remaining))
        else:
            time.sleep(min(period, remaining))


@dataclass
class PlannerProcess:
    """A ``probe-planner`` node in its own process and a ``/plan`` client in this one.

    Attributes
    ----------
    process : NodeProcess
    executor : rclpy executor
        Spins the client's node (private context).
    client : rclpy client of ``probe_msgs/srv/Plan``
    call_timeout : float
        Default wait for one response [s].
    """

    process: NodeProcess
    executor: Any
    client: Any
    call_timeout: float = 60.0

    @property
    def popen(self) -> Any:
        return self.process.popen

    def output(self) -> str:
        """The node's log so far."""
        return self.process.output()

    def alive(self) -> bool:
        return self.process.alive()

    def call(self, request: Any, timeout: float | None = None) -> Any:
        """Send ``request`` once and wait for its response."""
        future = self.client.call_async(request)
        limit = self.call_timeout if timeout is None else timeout
        wait_for(future.done, limit, executor=self.executor, message="the /plan response")
        return future.result()


@contextlib.contextmanager
def planner_process(
    params: dict[str, str],
    log_path: Path,
    *,
    namespace: str,
    client_name: str,
    ready_timeout: float = 60.0,
    cls: type[PlannerProcess] = PlannerProcess,
    **fields: Any,
) -> Iterator[PlannerProcess]:
    """Start the planner node (``params`` as ``-p name:=value``) under ``namespace``, wait
    until ``/plan`` answers (:func:`plan_service_handshake`) and yield ``cls(...)``; on exit
    the client's context is shut down and the node stopped with SIGINT.

    ``fields`` go to ``cls`` (a subclass may carry a test module's own choices).
    """
    rclpy = require_module("rclpy")
    require_module("probe_msgs.srv")
    from probe_msgs.srv import Plan
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor

    from probe_tools.processes import node_args, start_process

    process = start_process(
        node_args("probe_planner.node", namespace=namespace, params=params),
        log_path,
        cwd=REPO_ROOT,
    )
    context = Context()
    rclpy.init(context=context)
    executor = SingleThreadedExecutor(context=context)
    node = rclpy.create_node(client_name, context=context, namespace=namespace)
    executor.add_node(node)
    try:
        from probe_common.ros import interfaces

        plan_client = node.create_client(Plan, interfaces.PLAN_SERVICE)
        planner = cls(process, executor, plan_client, **fields)
        wait_for(
            lambda: planner.client.service_is_ready() or not planner.alive(),
            ready_timeout,
            executor=executor,
            message="the planner's /plan service",
        )
        assert planner.alive(), planner.output()
        plan_service_handshake(planner.client, executor=executor)
        yield planner
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=context)
        process.stop(signal.SIGINT, timeout=10)
