"""``probe-bench cli``: the whole-process timing and its report (probe_tools.cli_bench).

The planner itself is replaced by a fake ``probe-plan`` (a few lines of Python that write a
plan file whose ``stats.graph.from_cache`` says whether its cache directory existed), so
the orchestration is tested in a second instead of the minutes of real builds.
"""

from __future__ import annotations

import json
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from probe_tools import cli_bench

FAKE_PROBE_PLAN = textwrap.dedent(
    """
    import json, sys
    from pathlib import Path
    args = sys.argv[1:]
    if "--help" in args:
        print("usage: probe-plan ...")
        sys.exit(0)
    value = lambda flag: args[args.index(flag) + 1]
    cache = Path(value("--cache-dir"))
    cached = cache.exists()
    cache.mkdir(parents=True, exist_ok=True)
    assert Path(value("--object")).is_file()
    print("plan for 'part': 1 steps")
    graph = {"nodes": 1234, "from_cache": cached}
    Path(value("--output")).write_text(json.dumps({"stats": {"graph": graph}}))
    """
)


@pytest.fixture
def fake_cfg(tmp_path: Path) -> cli_bench.CliConfig:
    script = tmp_path / "fake_probe_plan.py"
    script.write_text(FAKE_PROBE_PLAN)
    part = tmp_path / "part.ply"
    part.write_bytes(b"ply\n")
    return cli_bench.CliConfig(
        part=part, runs=2, install_runs=1, command=(sys.executable, str(script))
    )


def test_time_process_counts_the_child_alone():
    # The test process holds numpy and more (> 40 MiB); a child forked from it directly
    # would report at least that as its peak RSS. The launcher keeps it to the child's own.
    ballast = np.ones(64 * 1024 * 1024 // 8)  # 64 MiB resident in this process
    run = cli_bench.time_process([sys.executable, "-S", "-c", "print('answer'); print('more')"])
    assert ballast.sum() > 0
    assert run.returncode == 0
    assert run.answer_s is not None and 0.0 < run.answer_s <= run.wall_s
    assert 0.0 < run.cpu_s < 5.0
    assert 1.0 < run.peak_rss_mib < 40.0


def test_time_process_reports_exit_status_and_silence():
    run = cli_bench.time_process([sys.executable, "-S", "-c", "import sys; sys.exit(3)"])
    assert run.returncode == 3
    assert run.answer_s is None


def test_time_process_refuses_a_missing_command(tmp_path: Path):
    with pytest.raises(RuntimeError, match="could not time"):
        cli_bench.time_process([str(tmp_path / "no-such-command")])


def test_run_cli_times_cold_then_cached(fake_cfg: cli_bench.CliConfig):
    res = cli_bench.run_cli(fake_cfg)
    runs = res["runs"]
    assert [len(runs[k]) for k in ("help", "cold", "cached", "install")] == [2, 2, 2, 1]
    assert all(r["from_cache"] is False for r in runs["cold"] + runs["install"])
    assert all(r["from_cache"] is True for r in runs["cached"])
    assert all(r["nodes"] == 1234 for r in runs["cold"])
    assert all(r["nodes"] is None for r in runs["help"])
    text = cli_bench.format_cli(res)
    # Fast fake processes: every target met; the table names each figure and the size.
    assert text.count("PASS") == 3 and "MISS" not in text
    assert "cold first plan of a new part" in text and "1 234" in text
    json.dumps(res)  # the --json output


def test_run_cli_refuses_a_cold_run_that_was_cached(fake_cfg: cli_bench.CliConfig, tmp_path):
    # A fake that always claims a cached graph: the cold figure would be a lie.
    script = Path(fake_cfg.command[1])
    script.write_text(FAKE_PROBE_PLAN.replace("cached = cache.exists()", "cached = True"))
    with pytest.raises(RuntimeError, match="cold run found a cached graph"):
        cli_bench.run_cli(fake_cfg)


def test_verdicts_follow_the_targets():
    def runs(wall: float) -> list[dict]:
        return [{"wall_s": wall, "answer_s": wall, "cpu_s": wall, "peak_rss_mib": 1.0}]

    res = {"runs": {"help": runs(0.31), "cold": runs(3.9), "cached": runs(0.5), "install": []}}
    assert cli_bench.verdicts(res) == {"help": False, "cold": True, "cached": True}


def test_bad_arguments_exit_2(capsys):
    from probe_tools.bench import main

    assert main(["cli", "--runs", "0"]) == 2
    assert main(["cli", "--object", "/no/such/part.stl"]) == 2
    assert "no such mesh file" in capsys.readouterr().err
