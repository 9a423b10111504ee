"""``probe-bench-load``: load benchmarks of the planner service and the MCAP recorder.

Two benchmarks, each against real nodes in their own OS processes over DDS:

``probe-bench-load planner --clients 8 --requests 100``
    Starts ``probe-planner`` (unless ``--external``), warms it up with one request (the
    graph is built or loaded from the cache), then runs ``clients`` concurrent service
    clients, each sending ``requests`` requests one after the other (closed loop). Every
    request is a seeded random (start, goal) orientation pair on the object. ``NO_PATH``
    is a valid answer; an error is a request without a response within ``--timeout``, any
    other error code, or a plan whose start/goal is not the one asked for (a response
    delivered to the wrong client). Reports latency p50/p95/max as the client sees it
    (send → response, queueing included) and the server's own planning time.

``probe-bench-load recorder --topics 4 --rate 1000 --duration 60``
    Starts ``probe-recorder`` on ``topics`` topics and a publisher process that sends
    sequence-numbered ``geometry_msgs/msg/PoseArray`` messages (4 poses, the size of a
    ``/tip_poses`` sample) on each at ``rate`` Hz for ``duration`` s on absolute deadlines,
    then waits until the recorder's DDS reader has acknowledged every message, stops the
    recorder (SIGTERM, or SIGKILL + ``probe-mcap-recover`` with ``--stop kill``) and reads
    the file back: per topic, lost = published − recorded, plus duplicates and order.

Both print a summary, exit 0 when the run had no error (no loss), 1 otherwise, and can
write a JSON report (``--json PATH``). The processes they start are isolated by
:mod:`probe_tools.processes` (the tests' harness too): unless ``ROS_DOMAIN_ID`` is set, they
talk on a domain of their own (derived from the PID), over localhost, so a benchmark
neither sees nor disturbs other nodes on the host. Results on the development machine are
in docs/robustness.md.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import signal
import struct
import sys
import tempfile
import threading
import time
from collections import Counter
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from probe_common.ros.dds import apply_dds_defaults
from probe_common.ros.interfaces import PLAN_SERVICE, absolute
from probe_tools.processes import DDS_VARIABLES, ProcessGroup, child_env, node_args

__all__ = [
    "PlannerLoadReport",
    "RecorderLoadReport",
    "TopicLoad",
    "main",
    "run_planner_load",
    "run_recorder_load",
    "seq_from_cdr",
]

#: Type of the recorder benchmark's messages (as big as one ``/tip_poses`` sample).
LOAD_TYPE = "geometry_msgs/msg/PoseArray"

Log = Callable[[str], None]


def _print(line: str) -> None:
    print(f"[probe-bench-load] {line}", flush=True)


def _percentiles(values: Sequence[float]) -> dict[str, float]:
    """p50, p95, max and mean of ``values`` [s] (NaN when empty)."""
    if not len(values):
        return dict.fromkeys(("p50", "p95", "max", "mean"), math.nan)
    a = np.asarray(values, dtype=float)
    p50, p95 = np.percentile(a, [50, 95])
    return {"p50": float(p50), "p95": float(p95), "max": float(a.max()), "mean": float(a.mean())}


# -- planner ------------------------------------------------------------------------------


@dataclass(frozen=True)
class PlannerLoadReport:
    """Result of :func:`run_planner_load`.

    Attributes
    ----------
    clients, requests_per_client : int
    sent, responses : int
        Requests sent and responses received.
    outcomes : dict of str to int
        ``"ok"``, ``"NO_PATH"``, other error codes, ``"timeout"``, ``"mismatch"``.
    errors : int
        Responses missing (timeout), error codes other than ``NO_PATH``, and mismatched
        plans (start/goal not the ones requested).
    latency_s, planning_time_s : dict of str to float
        p50/p95/max/mean of the client round trip and of the server's ``planning_time``
        [s], over the answered requests.
    wall_s : float
        Time from the first request sent to the last response [s].
    throughput_hz : float
        Responses per second of wall time.
    concurrency : float
        Sum of round trips / wall time: how many requests were in flight on average
        (> 1 proves the clients overlapped).
    warmup_s : float
        Round trip of the warm-up request (graph built or loaded) [s].
    warmup_from_cache : bool
    server_alive : bool
        The planner process (when started by the benchmark) still runs at the end.
    server_internal_errors : int
        ``unexpected error`` lines in the planner's log.
    load_average : tuple of float
        1-minute load average before and after the run.
    """

    clients: int
    requests_per_client: int
    sent: int
    responses: int
    outcomes: dict[str, int]
    errors: int
    latency_s: dict[str, float]
    planning_time_s: dict[str, float]
    wall_s: float
    throughput_hz: float
    concurrency: float
    warmup_s: float
    warmup_from_cache: bool
    server_alive: bool
    server_internal_errors: int
    load_average: tuple[float, float] = (math.nan, math.nan)

    @property
    def ok(self) -> bool:
        """No error, every response received, the server alive."""
        return (
            self.errors == 0
            and self.responses == self.sent
            and self.server_alive
            and self.server_internal_errors == 0
        )

    def summary(self) -> str:
        lat, plan = self.latency_s, self.planning_time_s
        outcomes = ", ".join(f"{k} {v}" for k, v in sorted(self.outcomes.items()))
        return (
            f"planner: {self.clients} clients x {self.requests_per_client} requests: "
            f"{self.responses}/{self.sent} answered ({outcomes}); errors {self.errors}\n"
            f"  latency p50 {lat['p50'] * 1e3:.1f} ms, p95 {lat['p95'] * 1e3:.1f} ms, "
            f"max {lat['max'] * 1e3:.1f} ms (client round trip, queueing included)\n"
            f"  planning_time p50 {plan['p50'] * 1e3:.1f} ms, p95 {plan['p95'] * 1e3:.1f} ms, "
            f"max {plan['max'] * 1e3:.1f} ms (server)\n"
            f"  wall {self.wall_s:.2f} s, {self.throughput_hz:.1f} responses/s, "
            f"{self.concurrency:.2f} requests in flight on average; warm-up "
            f"{self.warmup_s:.2f} s ({'cache' if self.warmup_from_cache else 'built'}); "
            f"load average {self.load_average[0]:.2f} -> {self.load_average[1]:.2f}"
        )


def _quat_msg(q):
    from geometry_msgs.msg import Quaternion

    return Quaternion(x=float(q[0]), y=float(q[1]), z=float(q[2]), w=float(q[3]))


def _same_orientation(msg, q) -> bool:
    """Sign-free comparison of a Quaternion message with ``q`` [x, y, z, w] (1e-6)."""
    got = np.array([msg.x, msg.y, msg.z, msg.w])
    return abs(abs(float(got @ np.asarray(q))) - 1.0) < 1e-6


def run_planner_load(
    clients: int,
    requests: int,
    *,
    rng: np.random.Generator,
    object_name: str = "cam",
    generations: int = 0,
    sampling: str = "",
    cache_dir: Path | None = None,
    service: str = absolute(PLAN_SERVICE),
    spawn: bool = True,
    timeout_s: float = 60.0,
    workdir: Path | None = None,
    log: Log = _print,
) -> PlannerLoadReport:
    """Run ``clients`` concurrent ``/plan`` clients, ``requests`` requests each.

    Parameters
    ----------
    clients, requests : int
        Concurrent clients (threads, one rclpy node and service client each, one process),
        requests per client (sent one after the other).
    rng : numpy.random.Generator
        Draws the (start, goal) orientation pairs (uniform on SO(3)).
    object_name : str
        Bundled object or mesh file the planner serves.
    generations : int
        Requests' ``generations`` (0: the node's default); with ``spawn`` also the node's
        ``default_generations``.
    sampling : str
        Requests' ``sampling`` ("" = node default).
    cache_dir : Path, optional
        Graph cache of the spawned planner (default: the planner's own default).
    service : str
        Service name.
    spawn : bool
        Start a planner process (its log in ``workdir/planner.log``); False: use a running one.
    timeout_s : float
        Longest wait for one response [s]; a request not answered by then is an error.
    workdir : Path, optional
        Logs of the started processes (default: a temporary directory, removed after).
    log : callable
        Progress lines.

    Returns
    -------
    PlannerLoadReport
    """
    if clients < 1 or requests < 1:
        raise ValueError(f"clients and requests must be >= 1, got {clients}, {requests}")
    from scipy.spatial.transform import Rotation

    pairs = Rotation.random(2 * clients * requests, random_state=rng).as_quat()
    pairs = pairs.reshape(clients, requests, 2, 4)
    with tempfile.TemporaryDirectory(prefix="bench-load-") as tmp:
        work = Path(workdir) if workdir is not None else Path(tmp)
        work.mkdir(parents=True, exist_ok=True)
        env = child_env() if spawn else dict(os.environ)
        load_before = os.getloadavg()[0]
        with ProcessGroup(work) as children:
            server = None
            if spawn:
                params: dict[str, object] = {}
                if cache_dir is not None:
                    params["cache_dir"] = cache_dir
                if generations:
                    params["default_generations"] = generations
                server = children.start("planner", node_args("probe_planner.node", params=params))
                log(
                    f"started probe-planner (pid {server.pid}, "
                    f"ROS_DOMAIN_ID {env['ROS_DOMAIN_ID']})"
                )

            def server_gone() -> str | None:
                """The planner's log tail if the process we started has exited."""
                if server is None or server.alive():
                    return None
                return server.output()[-2000:]

            result = _drive_planner_clients(
                pairs, object_name, generations, sampling, service, timeout_s, env, log, server_gone
            )
            alive = server is None or server.alive()
            internal = 0
            if server is not None:
                internal = server.output().count("unexpected error")
        return PlannerLoadReport(
            clients=clients,
            requests_per_client=requests,
            load_average=(load_before, os.getloadavg()[0]),
            server_alive=alive,
            server_internal_errors=internal,
            **result,
        )


def _drive_planner_clients(
    pairs, object_name, generations, sampling, service, timeout_s, env, log, server_gone
):
    # The ROS environment of this process must match the children's before rclpy.init.
    os.environ.update({k: env[k] for k in DDS_VARIABLES if k in env})
    apply_dds_defaults()
    import rclpy
    from probe_msgs.srv import Plan as PlanSrv
    from rclpy.executors import MultiThreadedExecutor

    from probe_cell.cell import DEFAULT_GOAL

    clients, requests = pairs.shape[:2]
    context = rclpy.Context()
    rclpy.init(context=context)
    executor = MultiThreadedExecutor(num_threads=2, context=context)
    nodes = [rclpy.create_node(f"bench_client_{c}", context=context) for c in range(clients)]
    plan_clients = [node.create_client(PlanSrv, service) for node in nodes]
    for node in nodes:
        executor.add_node(node)
    spinner = threading.Thread(target=executor.spin, daemon=True)
    spinner.start()

    def make_request(start, goal):
        req = PlanSrv.Request()
        req.object_name = object_name
        req.start_orientation = _quat_msg(start)
        req.goal_orientation = _quat_msg(goal)
        req.generations = int(generations)
        req.sampling = sampling
        return req

    def call(client, req, wait_s=timeout_s):
        """(response or None, round trip [s])."""
        done = threading.Event()
        t0 = time.perf_counter()
        future = client.call_async(req)
        future.add_done_callback(lambda _f: done.set())
        if not done.wait(wait_s):
            client.remove_pending_request(future)
            return None, time.perf_counter() - t0
        return future.result(), time.perf_counter() - t0

    try:
        deadline = time.monotonic() + 120.0
        for client in plan_clients:
            while not client.wait_for_service(timeout_sec=0.5):
                gone = server_gone()
                if gone is not None:  # say why at once instead of waiting out the deadline
                    raise RuntimeError(f"probe-planner exited before serving {service}:\n{gone}")
                if time.monotonic() > deadline:
                    raise TimeoutError(f"service {service} not available after 120 s")
        # Handshake per client: a request that fails at once (no such object), resent every
        # 2 s until answered. A reply sent before the server has discovered this client's
        # reply reader is dropped; once one came back, none of the timed ones can be.
        for k, client in enumerate(plan_clients):
            for _attempt in range(30):
                reply, _ = call(client, PlanSrv.Request(object_name="no-such-object"), 2.0)
                if reply is not None:
                    break
            else:
                raise TimeoutError(f"client {k} got no reply from {service} in 60 s")
        # Warm-up (not timed): the first request builds or loads the graph (minutes, maybe).
        res, warmup = call(
            plan_clients[0],
            make_request((0.0, 0.0, 0.0, 1.0), DEFAULT_GOAL),
            max(timeout_s, 600.0),
        )
        if res is None:
            raise TimeoutError("the warm-up request got no response")
        log(
            f"warm-up: {warmup:.2f} s, graph "
            f"{'built' if res.graph.source == res.graph.SOURCE_BUILT else 'loaded or held'} "
            f"({res.graph.nodes} nodes), {res.error_code or 'ok'}"
        )
        outcomes: list[list[str]] = [[] for _ in range(clients)]
        latencies: list[list[float]] = [[] for _ in range(clients)]
        planning: list[list[float]] = [[] for _ in range(clients)]
        start_gate = threading.Barrier(clients)

        def run_client(c: int) -> None:
            start_gate.wait()
            for i in range(requests):
                start, goal = pairs[c, i]
                res, dt = call(plan_clients[c], make_request(start, goal))
                if res is None:
                    outcomes[c].append("timeout")
                    continue
                latencies[c].append(dt)
                planning[c].append(res.planning_time)
                if res.success:
                    plan = res.plan
                    matches = _same_orientation(
                        plan.start.orientation, start
                    ) and _same_orientation(plan.goal.orientation, goal)
                    outcomes[c].append("ok" if matches else "mismatch")
                else:
                    outcomes[c].append(res.error_code or "UNKNOWN")

        threads = [threading.Thread(target=run_client, args=(c,)) for c in range(clients)]
        log(f"{clients} clients x {requests} requests on {object_name!r} ...")
        t0 = time.perf_counter()
        for t in threads:
            t.start()
        for t in threads:
            t.join()
        wall = time.perf_counter() - t0
    finally:
        executor.shutdown()
        for node in nodes:
            node.destroy_node()
        rclpy.try_shutdown(context=context)
        spinner.join(timeout=5)
    counts = Counter(o for per in outcomes for o in per)
    all_lat = [x for per in latencies for x in per]
    answered = sum(len(per) for per in latencies)
    errors = sum(n for k, n in counts.items() if k not in ("ok", "NO_PATH"))
    return {
        "sent": clients * requests,
        "responses": answered,
        "outcomes": dict(counts),
        "errors": errors,
        "latency_s": _percentiles(all_lat),
        "planning_time_s": _percentiles([x for per in planning for x in per]),
        "wall_s": wall,
        "throughput_hz": answered / wall if wall > 0 else math.nan,
        "concurrency": sum(all_lat) / wall if wall > 0 else math.nan,
        "warmup_s": warmup,
        "warmup_from_cache": res.graph.source != res.graph.SOURCE_BUILT,
    }


# -- recorder -----------------------------------------------------------------------------


def seq_from_cdr(data: bytes) -> int:
    """Sequence number a load message carries in ``header.frame_id`` (read from the CDR).

    A message starting with ``std_msgs/Header`` has, after the 4-byte encapsulation header,
    ``stamp.sec`` (int32), ``stamp.nanosec`` (uint32) and the ``frame_id`` string (uint32
    length including the NUL, then the bytes), all 4-byte aligned.
    """
    endian = "<" if data[1] & 1 else ">"
    (n,) = struct.unpack_from(f"{endian}I", data, 12)
    return int(data[16 : 16 + n - 1])


@dataclass(frozen=True)
class TopicLoad:
    """One topic of :func:`run_recorder_load`.

    Attributes
    ----------
    topic : str
    published, recorded : int
        Messages sent; distinct sequence numbers in the file.
    before_stop : int
        Messages published before the recorder was signalled (all of them with SIGTERM,
        which comes after the last acknowledgement; with SIGKILL mid-run, those whose
        ``publish`` returned before the kill).
    lost : int
        ``before_stop - recorded`` (never negative: messages published after the kill
        that still made it count as 0 lost, not as a negative number).
    duplicates : int
        Messages stored more than once.
    in_order : bool
        Sequence numbers increase through the file.
    prefix : bool
        The recorded numbers are exactly ``0 .. recorded-1`` (what is missing is the tail).
    rate_hz : float
        Publish rate achieved: ``(published - 1) / (t_last - t_first)``.
    max_late_ms : float
        Largest delay of a publish after its deadline [ms].
    """

    topic: str
    published: int
    recorded: int
    before_stop: int
    lost: int
    duplicates: int
    in_order: bool
    prefix: bool
    rate_hz: float
    max_late_ms: float


@dataclass(frozen=True)
class RecorderLoadReport:
    """Result of :func:`run_recorder_load`.

    Attributes
    ----------
    topics : list of TopicLoad
    rate_hz, duration_s : float
        Requested rate per topic and duration.
    stop : {"term", "kill"}
    kill_after_s : float
        With ``stop="kill"``: seconds of publishing before the SIGKILL.
    published, recorded, lost : int
        Totals over the topics.
    lost_window_s : float
        ``max lost / rate_hz`` over the topics: how much of the end of the stream is
        missing [s] (after SIGKILL: at most the open chunk, ``flush_interval_s``).
    flush_interval_s : float
    acked : bool
        Every publisher saw every message acknowledged by the recorder before the stop.
    recorder_exit : int
        Recorder exit status (``-9`` after ``--stop kill``).
    recovered : dict or None
        With ``stop="kill"``: the :class:`~probe_cell.mcap_io.RecoveryReport` as a dict.
    file_bytes : int
        Size of the recording (the recovered file after a kill).
    read_s : float
        Time to read the file back [s].
    load_average : tuple of float
        1-minute load average before and after.
    path : str
        The recording read back (kept only with ``workdir``).
    """

    topics: list[TopicLoad]
    rate_hz: float
    duration_s: float
    stop: str
    kill_after_s: float
    published: int
    recorded: int
    lost: int
    lost_window_s: float
    flush_interval_s: float
    acked: bool
    recorder_exit: int
    recovered: dict | None
    file_bytes: int
    read_s: float
    load_average: tuple[float, float]
    path: str = ""
    notes: list[str] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        """SIGTERM: nothing lost, the recorder exited 0. SIGKILL: a gap-free prefix of each
        topic, missing at most the open chunk (flush interval + 0.5 s of queued messages).
        Both: no duplicate, in order."""
        clean = all(t.duplicates == 0 and t.in_order and t.prefix for t in self.topics)
        if self.stop == "kill":
            return clean and self.lost_window_s <= self.flush_interval_s + 0.5
        return (
            self.lost == 0
            and self.recorder_exit == 0
            and all(t.duplicates == 0 and t.in_order for t in self.topics)
        )

    def summary(self) -> str:
        lines = [
            f"recorder: {len(self.topics)} topics x {self.rate_hz:g} Hz x {self.duration_s:g} s, "
            f"stop by {'SIGKILL + probe-mcap-recover' if self.stop == 'kill' else 'SIGTERM'}: "
            f"published {self.published}, recorded {self.recorded}, lost {self.lost}; "
            f"recorder exit {self.recorder_exit}"
        ]
        if self.stop == "kill":
            lines.append(
                f"  killed {self.kill_after_s:g} s into the run: "
                f"{sum(t.before_stop for t in self.topics)} published before the kill, "
                f"{self.lost} of them missing after recovery = the "
                f"last {self.lost_window_s * 1e3:.0f} ms of the stream (flush interval "
                f"{self.flush_interval_s * 1e3:.0f} ms)"
            )
        else:
            lines.append(
                f"  every message acknowledged by the recorder before SIGTERM: {self.acked}"
            )
        for t in self.topics:
            lines.append(
                f"  {t.topic}: published {t.published} at {t.rate_hz:.1f} Hz (max "
                f"{t.max_late_ms:.1f} ms late), {t.before_stop} before the stop, recorded "
                f"{t.recorded}, lost {t.lost}, duplicates {t.duplicates}, in order {t.in_order}, "
                f"gap-free prefix {t.prefix}"
            )
        lines.append(
            f"  file {self.file_bytes / 1e6:.1f} MB, read back in {self.read_s:.1f} s; load "
            f"average {self.load_average[0]:.2f} -> {self.load_average[1]:.2f}"
        )
        lines += [f"  {n}" for n in self.notes]
        return "\n".join(lines)


def run_recorder_load(
    topics: int,
    rate_hz: float,
    duration_s: float,
    *,
    stop: str = "term",
    kill_after_s: float | None = None,
    flush_interval_s: float = 0.5,
    ack_timeout_s: float = 30.0,
    workdir: Path | None = None,
    log: Log = _print,
) -> RecorderLoadReport:
    """Publish ``topics`` × ``rate_hz`` for ``duration_s`` to a recorder process; count.

    Parameters
    ----------
    topics : int
        Topics ``/load/t0`` ... (one publisher process publishes them all, one message
        per topic per period, like the driver publishes its four topics each tick).
    rate_hz : float
        Messages per second per topic.
    duration_s : float
        Publishing time [s]; ``round(rate_hz * duration_s)`` messages per topic.
    stop : {"term", "kill"}
        ``"term"``: once every message is acknowledged, SIGTERM; the file must be complete.
        ``"kill"``: SIGKILL ``kill_after_s`` into the run, while messages still flow; the
        file is then repaired with :func:`probe_cell.mcap_io.recover`.
    kill_after_s : float, optional
        Default ``duration_s / 2``.
    flush_interval_s : float
        Recorder ``--flush-interval`` [s].
    ack_timeout_s : float
        Longest wait for the recorder's acknowledgements after the last publish [s].
    workdir : Path, optional
        Keep the recording and logs here (default: a temporary directory, removed).
    log : callable

    Returns
    -------
    RecorderLoadReport
    """
    if stop not in ("term", "kill"):
        raise ValueError(f"stop must be 'term' or 'kill', got {stop!r}")
    if topics < 1 or not (rate_hz > 0) or not (duration_s > 0):
        raise ValueError(f"bad load: {topics} topics, {rate_hz} Hz, {duration_s} s")
    kill_after = duration_s / 2 if kill_after_s is None else float(kill_after_s)
    from probe_cell.mcap_io.reader import iter_raw_messages
    from probe_cell.mcap_io.recover import recover

    names = [f"/load/t{i}" for i in range(topics)]
    with tempfile.TemporaryDirectory(prefix="bench-load-") as tmp:
        work = Path(workdir) if workdir is not None else Path(tmp)
        work.mkdir(parents=True, exist_ok=True)
        path = work / "load.mcap"
        result_path = work / "publisher.json"
        env = child_env()
        load_before = os.getloadavg()[0]
        with ProcessGroup(work) as children:
            recorder = children.start(
                "recorder",
                [
                    "-m",
                    "probe_cell.recorder",
                    "--output",
                    str(path),
                    "--flush-interval",
                    str(flush_interval_s),
                    "--topics",
                    *[f"{n}:{LOAD_TYPE}" for n in names],
                ],
            )
            # Both start at once (the publisher waits for the recorder's subscriptions).
            publisher = children.start(
                "publisher",
                [
                    "-m",
                    "probe_tools.load_bench",
                    "publish",
                    "--rate",
                    str(rate_hz),
                    "--duration",
                    str(duration_s),
                    "--result",
                    str(result_path),
                    "--ack-timeout",
                    # After a kill nobody acknowledges: do not wait long for it.
                    str(ack_timeout_s if stop == "term" else 1.0),
                    *names,
                ],
            )
            recorder.wait_for_output("probe-recorder: recording", 60.0)
            log(f"recorder running (pid {recorder.pid}, ROS_DOMAIN_ID {env['ROS_DOMAIN_ID']})")
            publisher.wait_for_output("clock started", 120.0)
            log(f"publishing {topics} x {rate_hz:g} Hz for {duration_s:g} s ...")
            t_stop = math.inf  # CLOCK_MONOTONIC is one clock for every process of the host
            if stop == "kill":
                time.sleep(kill_after)
                t_stop = time.monotonic()
                recorder.popen.send_signal(signal.SIGKILL)
            status = publisher.popen.wait(timeout=duration_s + ack_timeout_s + 120.0)
            if status != 0 or not result_path.exists():
                raise RuntimeError(f"publisher failed ({status}):\n" + publisher.output()[-2000:])
            published = json.loads(result_path.read_text())
            publish_times = np.load(result_path.with_suffix(".npy"))
            if stop == "term":
                recorder.popen.send_signal(signal.SIGTERM)
            recorder_exit = recorder.popen.wait(timeout=120.0)
            log(f"recorder stopped ({recorder_exit})")
        before_stop = int(np.searchsorted(publish_times, t_stop))
        recovered = None
        notes = []
        source = path
        if stop == "kill":
            source = work / "load-recovered.mcap"
            with source.open("wb") as out:
                rep = recover(path, out)
            recovered = asdict(rep)
            notes.append(
                f"recovered {rep.messages} messages in {rep.chunks} chunks, truncated at byte "
                f"{rep.truncated_at} of {path.stat().st_size}"
            )
        t0 = time.perf_counter()
        seqs: dict[str, list[int]] = {n: [] for n in names}
        for record in iter_raw_messages(source):
            seq = seq_from_cdr(record.data)
            if seq >= 0:  # -1 is the publisher's handshake
                seqs[record.topic].append(seq)
        read_s = time.perf_counter() - t0
        per_topic = []
        for name in names:
            got = np.asarray(seqs[name], dtype=np.int64)
            pub = published["topics"][name]
            distinct = np.unique(got)
            per_topic.append(
                TopicLoad(
                    topic=name,
                    published=pub["published"],
                    recorded=len(distinct),
                    before_stop=before_stop,
                    lost=max(0, before_stop - len(distinct)),
                    duplicates=len(got) - len(distinct),
                    in_order=bool(np.all(np.diff(got) > 0)),
                    prefix=bool(np.array_equal(distinct, np.arange(len(distinct)))),
                    rate_hz=pub["rate_hz"],
                    max_late_ms=pub["max_late_ms"],
                )
            )
        report = RecorderLoadReport(
            topics=per_topic,
            rate_hz=rate_hz,
            duration_s=duration_s,
            stop=stop,
            kill_after_s=kill_after if stop == "kill" else math.nan,
            published=sum(t.published for t in per_topic),
            recorded=sum(t.recorded for t in per_topic),
            lost=sum(t.lost for t in per_topic),
            lost_window_s=max(t.lost for t in per_topic) / rate_hz,
            flush_interval_s=flush_interval_s,
            acked=bool(published["acked"]),
            recorder_exit=recorder_exit,
            recovered=recovered,
            file_bytes=source.stat().st_size,
            read_s=read_s,
            load_average=(load_before, os.getloadavg()[0]),
            path=str(source) if workdir is not None else "",
            notes=notes,
        )
    return report


def publish_main(argv: Sequence[str]) -> int:
    """``probe-bench-load publish TOPIC... --rate HZ --duration S --result FILE`` (internal).

    Waits until every topic has a subscriber and a handshake message (number -1) is
    acknowledged on each, publishes message ``i`` on every topic at
    ``t0 + i / rate`` (late deadlines are caught up at once, so the count is exact), waits
    for the acknowledgements and writes per topic the count, achieved rate and lateness.
    """
    parser = argparse.ArgumentParser(prog="probe-bench-load publish")
    parser.add_argument("topics", nargs="+")
    parser.add_argument("--rate", type=float, required=True)
    parser.add_argument("--duration", type=float, required=True)
    parser.add_argument("--result", type=Path, required=True)
    parser.add_argument("--ack-timeout", type=float, default=30.0)
    parser.add_argument("--discovery-timeout", type=float, default=60.0)
    args = parser.parse_args(argv)

    import rclpy
    from geometry_msgs.msg import Pose, PoseArray
    from rclpy.duration import Duration

    from probe_cell.recorder import recording_qos
    from probe_common.ros.dds import apply_dds_defaults

    apply_dds_defaults()
    rclpy.init()
    node = rclpy.create_node("bench_load_publisher")
    pubs = [node.create_publisher(PoseArray, t, recording_qos(1000)) for t in args.topics]
    deadline = time.monotonic() + args.discovery_timeout
    while not all(p.get_subscription_count() >= 1 for p in pubs):
        if time.monotonic() > deadline:
            print("probe-bench-load publish: no subscriber on every topic", file=sys.stderr)
            return 2
        time.sleep(0.02)
    msg = PoseArray(poses=[Pose() for _ in range(4)])
    for k, pose in enumerate(msg.poses):
        pose.position.x, pose.orientation.w = 1e-6 * k, 1.0
    # Handshake: message -1 on every topic, acknowledged, so both ends have matched before
    # the clock starts (the reader counts only numbers >= 0).
    msg.header.frame_id = "-1"
    for pub in pubs:
        pub.publish(msg)
    if not all(p.wait_for_all_acked(Duration(seconds=args.discovery_timeout)) for p in pubs):
        print("probe-bench-load publish: the handshake was not acknowledged", file=sys.stderr)
        return 2
    n = round(args.rate * args.duration)
    period = 1.0 / args.rate
    first = [math.nan] * len(pubs)
    last = [math.nan] * len(pubs)
    done_at = np.empty(n)  # when message i had been published on every topic (monotonic)
    late = 0.0
    t0 = time.monotonic() + 0.05
    print(f"probe-bench-load publish: clock started at {t0:.6f}", flush=True)
    for i in range(n):
        due = t0 + i * period
        delay = due - time.monotonic()
        if delay > 0:
            time.sleep(delay)
        now = time.monotonic()
        late = max(late, now - due)
        msg.header.frame_id = str(i)
        stamp = time.time_ns()
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp, 1_000_000_000)
        for k, pub in enumerate(pubs):
            pub.publish(msg)
            if i == 0:
                first[k] = time.monotonic()
            last[k] = time.monotonic()
        done_at[i] = time.monotonic()
    acked = all(p.wait_for_all_acked(Duration(seconds=args.ack_timeout)) for p in pubs)
    result = {
        "acked": acked,
        "topics": {
            topic: {
                "published": n,
                "rate_hz": (n - 1) / (last[k] - first[k]) if n > 1 else math.nan,
                "max_late_ms": late * 1e3,
            }
            for k, topic in enumerate(args.topics)
        },
    }
    np.save(args.result.with_suffix(".npy"), done_at)
    args.result.write_text(json.dumps(result))
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


# -- command line -------------------------------------------------------------------------


def _build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="probe-bench-load",
        description="Load benchmarks: the /plan service under concurrent clients, and the "
        "MCAP recorder under kHz topics (see docs/robustness.md).",
    )
    sub = parser.add_subparsers(dest="bench", required=True)
    p = sub.add_parser("planner", help="concurrent /plan clients")
    p.add_argument("--clients", type=int, default=8)
    p.add_argument("--requests", type=int, default=100, help="requests per client")
    p.add_argument("--object", default="cam")
    p.add_argument("--seed", type=int, default=0, help="seed of the random orientation pairs")
    p.add_argument("--generations", type=int, default=0, help="0 = the node's default_generations")
    p.add_argument("--sampling", default="", choices=["", "octa", "ico"])
    p.add_argument("--cache-dir", type=Path, help="graph cache of the started planner")
    p.add_argument("--service", default=absolute(PLAN_SERVICE))
    p.add_argument(
        "--external", action="store_true", help="use a running planner instead of starting one"
    )
    p.add_argument("--timeout", type=float, default=60.0, help="per request [s]")
    p.add_argument("--workdir", type=Path, help="keep the logs here")
    p.add_argument("--json", type=Path, help="write the report as JSON")
    r = sub.add_parser("recorder", help="kHz topics into probe-recorder")
    r.add_argument("--topics", type=int, default=4)
    r.add_argument("--rate", type=float, default=1000.0, help="per topic [Hz]")
    r.add_argument("--duration", type=float, default=60.0, help="[s]")
    r.add_argument(
        "--stop",
        choices=["term", "kill"],
        default="term",
        help="term: SIGTERM after the last acknowledgement; kill: SIGKILL mid-run, then recover",
    )
    r.add_argument("--kill-after", type=float, help="with --stop kill [s] (default duration/2)")
    r.add_argument("--flush-interval", type=float, default=0.5, help="recorder's [s]")
    r.add_argument("--workdir", type=Path, help="keep the recording and logs here")
    r.add_argument("--json", type=Path, help="write the report as JSON")
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """``probe-bench-load planner|recorder ...``; exit 0 when the run had no error."""
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv[:1] == ["publish"]:
        return publish_main(argv[1:])
    args = _build_parser().parse_args(argv)
    if args.bench == "planner":
        report = run_planner_load(
            args.clients,
            args.requests,
            rng=np.random.default_rng(args.seed),
            object_name=args.object,
            generations=args.generations,
            sampling=args.sampling,
            cache_dir=args.cache_dir,
            service=args.service,
            spawn=not args.external,
            timeout_s=args.timeout,
            workdir=args.workdir,
        )
    else:
        report = run_recorder_load(
            args.topics,
            args.rate,
            args.duration,
            stop=args.stop,
            kill_after_s=args.kill_after,
            flush_interval_s=args.flush_interval,
            workdir=args.workdir,
        )
    print(report.summary(), flush=True)
    if args.json:
        doc = asdict(report)
        doc["ok"] = report.ok
        args.json.write_text(json.dumps(doc, indent=1))
    return 0 if report.ok else 1


if __name__ == "__main__":
    sys.exit(main())
