"""``probe-cell``, the README's demo command, as a user runs it: a separate process.

It must exit 0 (an abort at interpreter exit once went unnoticed because nothing ran it as
a process), print where the recording and the review are, and leave a recording that holds
every cell topic, ``/scene`` included, with the scenes drawn from the run's own plan.
"""

from __future__ import annotations

import re
import signal

import pytest
from conftest import wait_for


@pytest.fixture(scope="module")
def cache_dir(tmp_path_factory):
    """One graph cache for the module: the first run builds the graph, the others reload."""
    return tmp_path_factory.mktemp("cache")


def test_probe_cell_runs_records_and_reviews(python_process, ros_import, tmp_path, cache_dir):
    ros_import("visualization_msgs.msg")
    from probe_cell.mcap_io import iter_decoded_messages, read_metadata
    from probe_cell.recorder import CELL_TOPICS

    out = tmp_path / "demo"
    child = python_process(
        ["-m", "probe_cell.cell", "--output", str(out), "--time-scale", "40"],
        env={"PROBE_PLANNER_CACHE": str(cache_dir)},
    )
    assert child.popen.wait(timeout=300) == 0, child.output()[-4000:]
    text = child.output()
    assert "terminate called" not in text
    assert re.search(r"execution succeeded: plan '\w+' finished", text), text[-3000:]
    for path in ("run.mcap", "review/index.html", "review/timeline.png", "review/animation.gif"):
        assert (out / path).stat().st_size > 0, path
        assert str(out / path) in text  # printed for the user

    data = (out / "run.mcap").read_bytes()
    counts = {topic: 0 for topic in CELL_TOPICS}
    captions = []
    for record, msg in iter_decoded_messages(data):
        counts[record.topic] += 1
        if record.topic == "/scene":
            captions += [m.text for m in msg.markers if m.ns == "caption"]
    assert all(n > 0 for n in counts.values()), counts
    plan_id = dict(read_metadata(data))["probe_cell.plan"]["plan_id"]
    assert plan_id in text
    assert any(
        re.fullmatch(r"cam: step \d+/\d+ (rotate|gait|translate) \(\d+ %\)", c) for c in captions
    )
    assert captions[-1].startswith("cam: succeeded")


@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGINT])
def test_probe_cell_stopped_by_a_signal_cancels_and_leaves_a_complete_recording(
    python_process, ros_import, tmp_path, cache_dir, signum
):
    ros_import("probe_msgs.msg")
    from probe_cell.mcap_io import iter_decoded_messages

    out = tmp_path / "stopped"
    child = python_process(
        ["-m", "probe_cell.cell", "--output", str(out), "--time-scale", "1"],
        env={"PROBE_PLANNER_CACHE": str(cache_dir)},
    )
    wait_for(
        lambda: "executing step 1/" in child.output() or not child.alive(),
        240.0,
        message="the first step",
    )
    assert child.alive(), child.output()[-3000:]
    child.popen.send_signal(signum)
    assert child.popen.wait(timeout=60) == 128 + signum, child.output()[-3000:]
    text = child.output()
    assert f"{signal.Signals(signum).name} received: cancelling the plan" in text
    # The file is complete (summary and footer: the standard reader opens it) and ends
    # with the driver's CANCELLED status; the review of the partial run is there too.
    statuses = [
        m for r, m in iter_decoded_messages((out / "run.mcap").read_bytes())
        if r.topic == "/execution_status"
    ]  # fmt: skip
    assert statuses[-1].state == 3 and "cancelled" in statuses[-1].message
    assert (out / "review" / "index.html").stat().st_size > 0
