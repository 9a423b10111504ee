"""Shared fixtures: DDS isolation, a private rclpy context, helper processes.

DDS isolation: every test run talks on its own ROS domain, over localhost only. The
variables are taken from the environment when set, else derived from the PID of this
pytest process by :mod:`probe_tools.processes` (the harness the load benchmark uses too),
so ``scripts/test.sh`` and a bare ``pytest`` are isolated alike. Child processes started
with :func:`python_process` (or the harness) inherit the same values.

ROS tests skip cleanly when rclpy (or the built ``probe_msgs``) is missing, so the pure-core
tests run anywhere; with ``PROBE_REQUIRE_ROS=1`` (set by ``scripts/test.sh``) a missing ROS
stack is an error instead of a skip.
"""

from __future__ import annotations

import contextlib
import importlib
import os
import signal
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from types import ModuleType
from typing import Any

import pytest

from probe_tools.processes import DDS_VARIABLES, NodeProcess, ProcessGroup, isolate

# The independent plan checker (tests/plan_checker.py) provides the `plan_checker` fixture.
pytest_plugins = ("plan_checker",)

REPO_ROOT = Path(__file__).resolve().parent.parent

#: Test tiers are folders (docs/testing.md); each folder's tests get its markers, so
#: ``-m unit`` or ``scripts/test.sh --unit`` selects by where a test lives.
TIER_MARKERS = {
    "unit": ("unit",),
    "integration": ("integration", "slow"),
    "ros": ("ros",),
    "e2e": ("ros", "e2e", "slow"),
    "packaging": ("packaging", "slow"),
}


def pytest_collection_modifyitems(config, items):
    for item in items:
        tier = Path(str(item.fspath)).parent.name
        for name in TIER_MARKERS.get(tier, ()):
            item.add_marker(name)


# This run's DDS isolation (probe_tools.processes): the pytest process and every child it
# starts use the same domain (from the PID unless set) and discover over localhost only.
isolate()


def pytest_report_header(config):
    return "DDS: " + ", ".join(f"{k}={os.environ.get(k, '')}" for k in DDS_VARIABLES)


def require_module(name: str) -> ModuleType:
    """Import ``name``, or skip the test when it is missing (fail under PROBE_REQUIRE_ROS=1).

    Parameters
    ----------
    name : str
        Dotted module name, e.g. ``"rclpy"`` or ``"probe_msgs.srv"``.

    Returns
    -------
    module
        The imported module.
    """
    if os.environ.get("PROBE_REQUIRE_ROS") == "1":
        return importlib.import_module(name)
    # ImportError too, not only ModuleNotFoundError: a half-installed ROS (a missing shared
    # library) is "no ROS here" as well.
    return pytest.importorskip(
        name, reason=f"{name} is not importable (run scripts/setup.sh)", exc_type=ImportError
    )


@pytest.fixture
def ros_import() -> Callable[[str], ModuleType]:
    """Return :func:`require_module`: ``ros_import("probe_msgs.srv")`` imports or skips."""
    return require_module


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


@pytest.fixture
def ros_context() -> Iterator[RosTestContext]:
    """Yield a :class:`RosTestContext`; shut down its nodes, executor and context after."""
    rclpy = require_module("rclpy")
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor

    context = Context()
    rclpy.init(context=context)
    executor = SingleThreadedExecutor(context=context)
    ros = RosTestContext(rclpy=rclpy, context=context, executor=executor)
    try:
        yield ros
    finally:
        executor.shutdown()
        for node in ros.nodes:
            node.destroy_node()
        rclpy.try_shutdown(context=context)


#: A process started by :func:`python_process` (the harness's :class:`NodeProcess`).
ChildProcess = NodeProcess


@pytest.fixture
def python_process(tmp_path: Path) -> Iterator[Callable[..., ChildProcess]]:
    """Yield ``start(args, env=None, cwd=None)`` that runs ``sys.executable *args``.

    The child gets this run's DDS isolation (:func:`probe_tools.processes.child_env`, plus
    ``env``) and writes stdout and stderr to a log file (read it with ``.output()``; pipes
    could fill and block it). Every child still running at teardown is terminated, then
    killed.
    """
    with ProcessGroup(tmp_path, cwd=REPO_ROOT, stop_timeout=5) as group:

        def start(
            args: Sequence[str],
            env: dict[str, str] | None = None,
            cwd: Path | None = None,
        ) -> ChildProcess:
            return group.start(f"child-{len(group.processes)}", args, extra_env=env, cwd=cwd)

        yield start


# --------------------------------------------------------------------------------------
# The driver's default stages and home tips (pure)


@pytest.fixture(scope="module")
def stages():
    """The driver's four stages from the shipped probe layout."""
    from probe_driver_sim.config import load_stages

    return load_stages()


@pytest.fixture(scope="module")
def home(stages):
    """The driver's home tips, shape (4, 3), world [µm], from the shipped settings."""
    from probe_driver.stages import home_tips_world
    from probe_driver_sim.config import load_driver_settings

    settings = load_driver_settings()
    return home_tips_world(stages, settings.home_center_um, settings.home_distance_um)


# --------------------------------------------------------------------------------------
# The simulated driver in-process, with a client that records what it publishes


def _um(point: Any) -> Any:
    import numpy as np

    return np.array([point.x, point.y, point.z]) * 1e6


def _stamp_ns(header: Any) -> int:
    from probe_common.stamps import ns_from_stamp

    return ns_from_stamp(header.stamp)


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


@pytest.fixture
def driver_cell(ros_context: RosTestContext, ros_import: Callable[[str], ModuleType]):
    """Yield ``make(time_scale, control_rate=100.0) -> DriverCell`` (a fresh driver each)."""
    ros_import("probe_msgs.msg")

    def make(time_scale: float, control_rate: float = 100.0) -> DriverCell:
        import uuid

        import numpy as np
        from geometry_msgs.msg import PoseArray, PoseStamped
        from probe_msgs.msg import ExecutionStatus, ManipulationPlan
        from rclpy.parameter import Parameter
        from sensor_msgs.msg import JointState
        from std_msgs.msg import Empty

        from probe_common.ros import interfaces
        from probe_driver_sim.node import DriverSimNode

        namespace = f"/driver_test_{uuid.uuid4().hex[:8]}"
        driver = DriverSimNode(
            context=ros_context.context,
            namespace=namespace,
            parameter_overrides=[
                Parameter("time_scale", value=float(time_scale)),
                Parameter("control_rate", value=float(control_rate)),
            ],
        )
        ros_context.nodes.append(driver)
        ros_context.executor.add_node(driver)
        client = ros_context.create_node("driver_test_client", namespace=namespace)
        c = DriverCell(
            ros_context,
            driver,
            client.create_publisher(
                ManipulationPlan, interfaces.EXECUTE_TOPIC, interfaces.TOPIC_QOS
            ),
            client.create_publisher(Empty, interfaces.CANCEL_TOPIC, interfaces.TOPIC_QOS),
        )
        client.create_subscription(
            PoseArray,
            interfaces.TIP_POSES_TOPIC,
            lambda m: c.tips.append(
                (_stamp_ns(m.header), np.array([_um(p.position) for p in m.poses]))
            ),
            1000,
        )

        def on_object(m: Any) -> None:
            o = m.pose.orientation
            c.objects.append(
                (_stamp_ns(m.header), _um(m.pose.position), np.array([o.x, o.y, o.z, o.w]))
            )

        client.create_subscription(PoseStamped, interfaces.OBJECT_POSE_TOPIC, on_object, 1000)
        client.create_subscription(JointState, interfaces.JOINT_STATES_TOPIC, c.joints.append, 1000)
        client.create_subscription(
            ExecutionStatus, interfaces.EXECUTION_STATUS_TOPIC, c.statuses.append, 1000
        )
        c.wait_for(
            lambda: (
                c.execute.get_subscription_count() > 0
                and c.cancel.get_subscription_count() > 0
                and bool(c.tips)
                and bool(c.statuses)
            ),
            10.0,
            "discovery",
        )
        return c

    return make


# -- the review page in a real browser -------------------------------------------------------


@dataclass(frozen=True)
class ReviewPageCheck:
    """What a review page showed in headless Chromium (:func:`check_review_page`).

    Attributes
    ----------
    errors : list of str
        Console errors, uncaught exceptions and failed loads.
    requests : list of str
        Every URL the page requested.
    canvas : PIL.Image.Image
        Screenshot of the 3D view's canvas (RGB).
    canvas_after_seek : PIL.Image.Image
        The same after moving the time slider to the end.
    label_boxes : list of (x0, y0, x1, y1)
        The timeline's step labels [CSS px].
    page_png : bytes
        Screenshot of the whole page.
    played : bool
        Pressing play moved the time slider within a few seconds.
    """

    errors: list[str]
    requests: list[str]
    canvas: Any
    canvas_after_seek: Any
    label_boxes: list[tuple[float, float, float, float]]
    page_png: bytes
    played: bool


def check_review_page(page: Path) -> ReviewPageCheck:
    """Open a review page in headless Chromium and collect what a person would see.

    Skips the test (with the reason) where no Chromium is installed; ``scripts/setup.sh``
    installs Debian's where it runs as root.
    """
    import io

    from PIL import Image

    from probe_tools.review_browser import HeadlessChromium, find_chromium

    if find_chromium() is None:
        pytest.skip(
            "no Chromium installed (apt-get install chromium, or scripts/setup.sh as root); "
            "the review page's browser test needs one"
        )
    with HeadlessChromium(width=1400, height=1000, timeout_s=90) as browser:
        browser.open(page, ready="window.reviewReady === true")
        box = browser.evaluate(
            "(() => { const r = document.getElementById('view3d-canvas')"
            ".getBoundingClientRect(); return {x: r.x, y: r.y, width: r.width, "
            "height: r.height}; })()"
        )
        canvas = Image.open(io.BytesIO(browser.screenshot(box))).convert("RGB")
        labels = browser.evaluate(
            "[...document.querySelectorAll('#timeline .step-label')].map((t) => {"
            " const r = t.getBoundingClientRect(); return [r.left, r.top, r.right, r.bottom]; })"
        )
        page_png = browser.full_page_screenshot()
        renders = browser.evaluate("window.reviewState.renders")
        browser.evaluate("window.reviewSeek(1)")
        browser.wait_for(f"window.reviewState.renders > {renders}")
        after = Image.open(io.BytesIO(browser.screenshot(box))).convert("RGB")
        browser.evaluate("window.reviewSeek(0); document.getElementById('play').click()")
        try:
            browser.wait_for("window.reviewState.x > 0.01")
            played = True
        except Exception:
            played = False
        errors = [f"{e.source}: {e.text}" for e in browser.console if e.level == "error"]
        requests = list(browser.requests)
    return ReviewPageCheck(
        errors, requests, canvas, after, [tuple(b) for b in labels], page_png, played
    )


def mesh_colour_share(image: Any) -> float:
    """Share of pixels of the review's brass mesh colour (#c8b27a, lit: red ≥ green, both
    well above blue), to tell the part from the background, probes, grid and ghost."""
    import numpy as np

    rgb = np.asarray(image, dtype=int)
    r, g, b = rgb[..., 0], rgb[..., 1], rgb[..., 2]
    brass = (r >= g) & (r - g < 60) & (g - b > 25) & (r > 60)
    return float(brass.mean())


def boxes_overlap(boxes: Sequence[tuple[float, float, float, float]]) -> list[tuple[int, int]]:
    """Pairs of boxes (x0, y0, x1, y1) that overlap (touching edges do not count)."""
    out = []
    for i, a in enumerate(boxes):
        for j in range(i + 1, len(boxes)):
            b = boxes[j]
            if a[0] < b[2] and b[0] < a[2] and a[1] < b[3] and b[1] < a[3]:
                out.append((i, j))
    return out


# --------------------------------------------------------------------------------------
# A small cam planner and its plans as the driver sees them (closed-loop tests)

#: 120° about a tilted axis (the demo's reorientation; needs finger gaits).
CAM_GOAL = (0.0, 0.5196152, 0.6928203, 0.5)


@pytest.fixture(scope="session")
def cam_planner(tmp_path_factory):
    """A planner on the bundled cam, default parameters (its graph builds in ~7 s)."""
    from probe_common.probes import default_probe_set
    from probe_planner.core.objects import load_bundled
    from probe_planner.core.params import PlannerParams
    from probe_planner.core.planner import Planner

    cache = tmp_path_factory.mktemp("cam-cache")
    return Planner(load_bundled("cam"), default_probe_set(), PlannerParams(), cache_dir=cache)


def driver_plan_of(planner: Any, plan: Any, plan_id: str = "p") -> Any:
    """A core plan as the driver receives it (through the plan message, as on /execute)."""
    require_module("probe_msgs.msg")
    from probe_tools.driver_plans import driver_plan_from_plan

    return driver_plan_from_plan(
        plan,
        plan_id,
        object_radius=planner.obj.radius,
        retract_distances=[p.retract_distance for p in planner.probes],
    )


@pytest.fixture(scope="session")
def cam_driver_plan(cam_planner):
    """The cam's 120° reorientation from home, as a DriverPlan."""
    from probe_planner.core.request import PlanRequest

    plan = cam_planner.plan(PlanRequest(start_orientation=(0, 0, 0, 1), goal_orientation=CAM_GOAL))
    return driver_plan_of(cam_planner, plan, "cam-120")


# --------------------------------------------------------------------------------------
# The live cell across processes: planner, driver, camera, executive (and a recorder) as
# OS processes, with an action client in the test process (what `ros2 action send_goal`
# does). Used by the e2e tests of the closed loop and of its faults.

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


@pytest.fixture(scope="session")
def cell_graph_cache(tmp_path_factory) -> Path:
    """One graph cache for the live-cell tests of a run (the cam's graph is built once)."""
    return tmp_path_factory.mktemp("cell-graphs")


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

        self.node = self.ros.create_node("live_cell_client", namespace=self.namespace)
        self.client = ActionClient(self.node, Reorient, "reorient")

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


@pytest.fixture
def live_cell(ros_context, python_process, cell_graph_cache) -> LiveCell:
    """A :class:`LiveCell` with no node started yet (its ``run`` starts them)."""
    import uuid

    require_module("probe_msgs.action")
    return LiveCell(ros_context, python_process, f"/t{uuid.uuid4().hex[:12]}", cell_graph_cache)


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
