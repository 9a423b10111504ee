"""probe-plan, the offline CLI: output, JSON file, exit codes and messages."""

import json

import pytest

from probe_planner.core.cli import main

GOAL = "0,0.5196152,0.6928203,0.5"  # 120° about (0, 0.6, 0.8)


@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    return str(tmp_path_factory.mktemp("cli-cache"))


def test_plan_is_printed_and_written(cache, tmp_path, capsys, plan_checker):
    out = tmp_path / "plan.json"
    code = main(["--object", "cam", "--goal", GOAL, "--cache-dir", cache, "--output", str(out)])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    assert "plan for 'cam'" in captured.out and "cost: rotation" in captured.out
    assert "graph built" in captured.err or "graph loaded" in captured.err  # progress
    doc = json.loads(out.read_text())
    assert doc["format"] == "probe-plan/1"
    plan_checker(doc)


def test_no_plan_exits_3_with_a_message(cache, capsys):
    # One generation samples rotations of 30° only (7 orientations): half turns are far
    # outside it, and at least one of these goals is not reached.
    for goal in ("1,0,0,0", "0,1,0,0", "0,0,1,0", "0.7071068,0.7071068,0,0"):
        code = main(
            [
                "--object",
                "lpart",
                "--generations",
                "1",
                "--goal",
                goal,
                "--cache-dir",
                cache,
                "--quiet",
            ]
        )
        err = capsys.readouterr().err
        if code == 3:
            assert "no plan" in err
            return
        assert code == 0, err
    pytest.fail("every goal was reachable on the one-generation graph")


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--object", "teapot", "--goal", GOAL], "UNKNOWN_OBJECT"),
        (["--object", "cam", "--goal", "0,0,0,0"], "zero quaternion"),
        (["--object", "cam", "--goal", "1,2,3,4"], "not unit"),
        (["--object", "cam", "--goal", "0,0,nan,1"], "finite"),
        (["--object", "cam", "--goal", GOAL, "--start-grasp", "1,2,3"], "4 comma-separated"),
        (["--object", "cam", "--goal", GOAL, "--start-grasp", "1,2,3,4"], "INELIGIBLE_GRASP"),
    ],
)
def test_bad_input_exits_2_with_a_clear_message(cache, capsys, argv, message):
    try:
        code = main([*argv, "--cache-dir", cache, "--quiet"])
    except SystemExit as exc:  # argparse refuses before planning
        code = exc.code
    assert code == 2
    assert message in capsys.readouterr().err
