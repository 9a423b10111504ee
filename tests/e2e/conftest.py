"""Fixtures of the end-to-end tier: ROS nodes as OS processes over real DDS."""

from __future__ import annotations

from collections.abc import Callable, Iterator, Sequence
from pathlib import Path

import pytest
from helpers.imports import require_module
from helpers.live_cell import LiveCell
from helpers.tiers import REPO_ROOT, mark_tier

from probe_tools.processes import NodeProcess, ProcessGroup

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


def pytest_collection_modifyitems(items):
    mark_tier(items, __file__)


@pytest.fixture(scope="session")
def cell_graph_cache(tmp_path_factory) -> Path:
    """One graph cache for the live-cell tests of a run (the cam's graph is built once)."""
    return tmp_path_factory.mktemp("cell-graphs")


@pytest.fixture
def live_cell(ros_context, python_process, cell_graph_cache) -> LiveCell:
    """A :class:`LiveCell` with no node started yet (its ``run`` starts them)."""
    import uuid

    require_module("probe_msgs.action")
    return LiveCell(ros_context, python_process, f"/t{uuid.uuid4().hex[:12]}", cell_graph_cache)
