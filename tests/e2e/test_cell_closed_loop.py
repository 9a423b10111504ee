"""``probe-cell --profile realistic --closed-loop`` as a user runs it: the last two lines,
the recording and the review.

One slip is injected in the middle of the first rotation: the executive replans (a second
plan on ``/execute``) and ends within tolerance; the recording holds the measurements and
the disturbance, and the review's closed-loop figure and page section mark the replan.
(The open-loop baseline with the same slip missing the goal is checked in the in-process
loop, tests/integration/test_executive_closed_loop.py, in a fraction of the time.)
"""

from __future__ import annotations

import re
import subprocess
import sys

import pytest
from helpers.imports import require_module
from helpers.tiers import REPO_ROOT

from probe_tools.processes import child_env

pytestmark = [pytest.mark.ros, pytest.mark.e2e, pytest.mark.slow]

#: Sim time runs this much faster than the wall clock. The whole cell shares one process
#: here, and at 20× a rotation step lasts ~30 ms of wall time: the executive, behind the
#: 600 Hz (wall) camera stream, then read statuses up to two steps late and stopped the
#: motion after the next gait, where the held grasp no longer reached the slipped part (a
#: real limit, docs/executive.md "Not done", but not what this test is about). At 5× (as the
#: four-process test, tests/e2e/test_closed_loop_e2e.py) the same lag is a quarter of it.
TIME_SCALE = "5"


@pytest.fixture(scope="module")
def cache_dir(tmp_path_factory):
    return tmp_path_factory.mktemp("cache")


def _cell(out, cache_dir, *extra) -> str:
    require_module("probe_msgs.action")
    log = out.parent / f"{out.name}.log"
    with log.open("wb") as fh:
        rc = subprocess.call(
            [
                sys.executable,
                "-m",
                "probe_cell.cell",
                "--output",
                str(out),
                "--time-scale",
                TIME_SCALE,
                "--profile",
                "realistic",
                "--seed",
                "3",
                "--inject-slip",
                "1:0.5:6",
                *extra,
            ],
            env=child_env({"PROBE_PLANNER_CACHE": str(cache_dir)}),
            cwd=REPO_ROOT,
            stdin=subprocess.DEVNULL,
            stdout=fh,
            stderr=subprocess.STDOUT,
            timeout=300,
        )
    text = log.read_text(errors="replace")
    assert "Traceback" not in text, text[text.find("Traceback") :][:3000]
    return rc, text


def _last_two(text: str) -> tuple[str, float]:
    lines = [line for line in text.splitlines() if line.strip()]
    error = re.fullmatch(r"final orientation error: (\d+\.\d\d)°", lines[-1])
    assert error, lines[-3:]
    return lines[-2], float(error.group(1))


def test_closed_loop_cell_replans_after_the_slip_and_reaches_the_goal(tmp_path, cache_dir):
    from probe_cell.mcap_io.reader import iter_decoded_messages

    out = tmp_path / "closed"
    rc, text = _cell(out, cache_dir, "--closed-loop")
    outcome, error = _last_two(text)
    assert rc == 0 and outcome == "outcome: succeeded", text[-3000:]
    assert error < 1.5
    topics: dict[str, int] = {}
    health: dict[str, set[int]] = {}
    for record, msg in iter_decoded_messages((out / "run.mcap").read_bytes()):
        topics[record.topic] = topics.get(record.topic, 0) + 1
        if record.topic == "/diagnostics":
            for status in msg.status:
                health.setdefault(status.name.split(":")[0], set()).add(status.level)
    # /diagnostics from all five nodes of the live cell (docs/driver.md, "Health")
    nodes = {"probe_planner", "probe_driver_sim", "probe_recorder", "probe_executive"}
    assert nodes | {"probe_vision_sim"} <= set(health), health
    assert topics.get("/execute", 0) >= 2  # the first plan and the replan
    assert topics.get("/disturbances", 0) >= 1 and topics.get("/object_pose_measured", 0) > 10
    assert (out / "review" / "closed_loop.png").stat().st_size > 0
    page = (out / "review" / "index.html").read_text()
    assert "<h2>Closed loop</h2>" in page and "replan 1" in page
    assert "slipped at step 1" in page


def test_closed_loop_runs_at_five_times_real_time_unless_told():
    """``--closed-loop`` defaults to 5× (the executive shares the process, docs/executive.md);
    the open-loop cell keeps 10×; an explicit ``--time-scale`` always wins."""
    require_module("rclpy")
    from probe_cell.cell import build_parser, time_scale_of

    parse = build_parser().parse_args
    assert time_scale_of(parse(["--closed-loop", "--profile", "realistic"])) == 5.0
    assert time_scale_of(parse([])) == 10.0
    assert time_scale_of(parse(["--closed-loop", "--time-scale", "20"])) == 20.0
    assert time_scale_of(parse(["--time-scale", "1"])) == 1.0
