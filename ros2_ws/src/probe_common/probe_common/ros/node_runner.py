"""What every console script of the cell does around its node: one place for it (ROS).

:func:`split_ros_args` separates a command line's own arguments from the ``--ros-args``
tail; :func:`spin_node` runs one node until Ctrl-C / shutdown with the cell's DDS
defaults, turning a configuration error into a one-line message and exit status 2;
:func:`freeze_heap` hides a long-lived process's start-up heap from the collector.
"""

from __future__ import annotations

import gc
import sys
from collections.abc import Callable, Sequence

import rclpy
from rclpy.executors import Executor, ExternalShutdownException
from rclpy.node import Node

from probe_common.ros.dds import apply_dds_defaults

__all__ = ["freeze_heap", "spin_node", "split_ros_args"]


def freeze_heap() -> None:
    """Move every object alive now out of the garbage collector's sight (``gc.freeze``).

    A node process keeps what it loaded at start-up (rclpy, numpy, scipy, trimesh, its
    nodes) for its whole life. Left in the collector's generations, a full collection
    (triggered by the many small records a checked plan brings back) walks all of it while
    holding the GIL: 50-60 ms in the one-process cell, which the driver's control loop
    shows as a stall of 5-6 periods on ``/diagnostics``. Call it only where the process
    holds its nodes until it exits (a console script, ``probe-cell``): frozen objects are
    never collected, so a freeze inside a node's own code made every driver of a test
    process immortal, its DDS participant too (after enough of them, a participant
    created later was not discovered).
    """
    gc.collect()
    gc.freeze()


def split_ros_args(argv: Sequence[str]) -> tuple[list[str], list[str]]:
    """``(own arguments, ["--ros-args", ...])`` of a command line (no program name)."""
    argv = list(argv)
    if "--ros-args" in argv:
        i = argv.index("--ros-args")
        return argv[:i], argv[i:]
    return argv, []


def spin_node(
    prog: str,
    make_node: Callable[[], Node],
    args: Sequence[str] | None = None,
    *,
    config_errors: type[Exception] | tuple[type[Exception], ...],
    describe: Callable[[Exception], str] = str,
    make_executor: Callable[[], Executor] | None = None,
) -> int:
    """Run the node ``make_node()`` until Ctrl-C or an external shutdown.

    Parameters
    ----------
    prog : str
        Program name for error messages.
    make_node : callable
        Builds the node (after ``rclpy.init``).
    args : sequence of str, optional
        Passed to ``rclpy.init`` (default ``sys.argv``).
    config_errors : exception type(s)
        Raised by ``make_node`` for bad parameters: printed as ``prog: <describe(exc)>``.
    describe : callable
        Text of such an error.
    make_executor : callable, optional
        Builds the executor (after ``rclpy.init``); default rclpy's global one.

    Returns
    -------
    int
        0, or 2 after a configuration error.
    """
    apply_dds_defaults()  # discovery stays on this host unless configured
    rclpy.init(args=args)
    node = None
    try:
        node = make_node()
        rclpy.spin(node, executor=make_executor() if make_executor else None)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except config_errors as exc:
        print(f"{prog}: {describe(exc)}", file=sys.stderr)
        return 2
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return 0
