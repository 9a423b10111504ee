"""Command lines as users type them: one parser policy for every entry point.

``probe-plan``, ``probe-plan-client`` and ``probe-cell`` read --start/--goal (and the
positions) with ``probe_planner.cli.args``: negative components after the option
work, and the same text is accepted or refused the same way by all three.
"""

from __future__ import annotations

import argparse
import math

import pytest

from probe_planner.cli import plan as plan_cli
from probe_planner.cli.args import ArgumentParser, quaternion_arg

START = "-0.4477,0.3610,-0.7105,0.4055"  # Haar-random, the form that used to fail
GOAL = "-0.1,-0.2,-0.3,-0.9273618"  # every component negative


def _parsers():
    """(name, build_parser) of every entry point that reads orientations."""
    out = [("probe-plan", plan_cli.build_parser)]
    try:
        from probe_planner import client

        out.append(("probe-plan-client", client.build_parser))
    except ImportError:  # no ROS here: the core parser is still tested
        pass
    try:
        from probe_cell import cell

        out.append(("probe-cell", cell.build_parser))
    except ImportError:
        pass
    return out


PARSERS = _parsers()


def _required(name: str) -> list[str]:
    return ["--object", "cam"] if name != "probe-cell" else []


@pytest.mark.parametrize(("name", "build"), PARSERS, ids=[n for n, _ in PARSERS])
def test_negative_components_after_the_option(name, build):
    args = build().parse_args([*_required(name), "--start", START, "--goal", GOAL])
    assert args.start[0] == pytest.approx(-0.4477, abs=1e-3)
    assert args.start[2] == pytest.approx(-0.7105, abs=1e-3)
    assert math.isclose(math.hypot(*args.start), 1.0, rel_tol=1e-12)  # normalised
    assert all(v < 0 for v in args.goal)
    # The = form and a plain negative number keep working.
    args = build().parse_args([*_required(name), f"--start={START}", "--goal", GOAL])
    assert args.start[0] < 0


@pytest.mark.parametrize(("name", "build"), PARSERS, ids=[n for n, _ in PARSERS])
@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("1,2,3,4", "must be a unit quaternion: |q| = 5.477"),
        ("0,0,0,0", "zero quaternion"),
        ("0,0,nan,1", "must be finite"),
        ("0,0,1", "4 comma-separated numbers"),
        ("-1,x,0,0", "4 comma-separated numbers"),
    ],
)
def test_one_quaternion_policy_in_every_entry_point(name, build, text, message, capsys):
    with pytest.raises(SystemExit) as exc:
        build().parse_args([*_required(name), "--goal", text])
    assert exc.value.code == 2
    assert message in capsys.readouterr().err


def test_positions_and_abbreviations_take_negative_values():
    args = plan_cli.build_parser().parse_args(
        [
            "--object",
            "cam",
            "--goal",
            GOAL,
            "--start-position",
            "-10,0,-5.5",
            "--goal-pos",
            "-1,-2,-3",
        ]
    )
    assert args.start_position == (-10.0, 0.0, -5.5)
    assert args.goal_position == (-1.0, -2.0, -3.0)


def test_only_values_of_value_options_are_joined():
    p = ArgumentParser(prog="t")
    p.add_argument("--flag", action="store_true")
    p.add_argument("--x", type=float)
    p.add_argument("rest", nargs="*")
    # A flag takes no value: the negative number after it stays a positional argument.
    args = p.parse_args(["--flag", "-1.5", "--x", "-2e-3"])
    assert args.flag and args.x == -2e-3 and args.rest == ["-1.5"]
    # After "--" nothing is rewritten.
    args = p.parse_args(["--", "--x", "-1,2"])
    assert args.x is None and args.rest == ["--x", "-1,2"]


def test_hand_typed_quaternions_are_normalised_within_the_tolerance():
    q = quaternion_arg("0.7071,0,0,0.7071")
    assert math.isclose(math.hypot(*q), 1.0, rel_tol=1e-12)
    with pytest.raises(argparse.ArgumentTypeError, match=r"\|q\| = 1\.1 \(tolerance 0\.001\)"):
        quaternion_arg("0,0,0,1.1")


def test_units_and_body_options(tmp_path):
    args = plan_cli.build_parser().parse_args(
        ["--object", "x.stl", "--goal", GOAL, "--units", "mm", "--body", "2"]
    )
    assert args.units == "mm" and args.body == 2
    with pytest.raises(SystemExit):
        plan_cli.build_parser().parse_args(["--object", "x.stl", "--goal", GOAL, "--units", "ft"])
