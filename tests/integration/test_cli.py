"""probe-plan, the offline CLI: output, JSON file, exit codes and messages."""

import json

import pytest

from probe_planner.cli.plan import main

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
        (["--object", "cam", "--goal", "1,2,3,4"], "must be a unit quaternion"),
        (["--object", "cam", "--goal", "0,0,nan,1"], "finite"),
        (["--object", "cam", "--goal", GOAL, "--start-grasp", "1,2,3"], "4 comma-separated"),
        (["--object", "cam", "--goal", GOAL, "--start-grasp", "1,2,3,4"], "INELIGIBLE_GRASP"),
        (["--object", "cam", "--goal", GOAL, "--theta-samp", "30"], "at most 180° (the half-turn)"),
        (["--object", "cam", "--goal", GOAL, "--theta-samp", "0"], "INVALID_REQUEST"),
    ],
)
def test_bad_input_exits_2_with_a_clear_message(cache, capsys, argv, message):
    try:
        code = main([*argv, "--cache-dir", cache, "--quiet"])
    except SystemExit as exc:  # argparse refuses before planning
        code = exc.code
    assert code == 2
    assert message in capsys.readouterr().err


def test_no_plan_writes_the_no_plan_report_with_the_closest_orientation(cache, tmp_path, capsys):
    out = tmp_path / "no-plan.json"
    for goal in ("1,0,0,0", "0,1,0,0", "0,0,1,0", "0.7071068,0.7071068,0,0"):
        argv = ["--object", "lpart", "--generations", "1", "--goal", goal]
        code = main([*argv, "--cache-dir", cache, "--quiet", "--output", str(out)])
        err = capsys.readouterr().err
        if code != 3:
            continue
        first = err.splitlines()[0]
        assert first.startswith("probe-plan: no plan [NO_PATH/")
        doc = json.loads(out.read_text())
        assert doc["format"] == "probe-no-plan/1" and doc["error_code"] == "NO_PATH"
        assert doc["failure_kind"] in first and doc["message"] in first
        d = doc["diagnosis"]
        assert d["kind"] == doc["failure_kind"] and d["contacts"] > 0
        if d["closest_orientation"] is not None:
            assert f"{d['closest_angle_deg']:.1f}° from the goal" in first
        return
    pytest.fail("every goal was reachable on the one-generation graph")


def test_a_negative_start_as_users_type_it(cache, capsys):
    argv = ["--object", "cam", "--start", "-0.4477,0.3610,-0.7105,0.4055", "--goal", GOAL]
    code = main([*argv, "--generations", "1", "--cache-dir", cache, "--quiet"])
    captured = capsys.readouterr()
    assert code in (0, 3), captured.err  # planned, or a NO_PATH that says why
    assert "expected one argument" not in captured.err


def test_units_of_a_mesh_file(cache, tmp_path, capsys):
    from probe_planner.core.objects import make_cam

    cam = make_cam()
    cam.apply_scale(1e-3)  # the cam drawn in millimetres
    path = tmp_path / "cam_mm.stl"
    path.write_bytes(cam.export(file_type="stl"))
    argv = ["--object", str(path), "--goal", GOAL, "--generations", "1", "--contacts", "20"]
    assert main([*argv, "--cache-dir", cache, "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "error [BAD_MESH]" in err and "--units mm" in err and len(err.splitlines()) == 1
    assert main([*argv, "--cache-dir", cache, "--quiet", "--units", "mm"]) in (0, 3)


def test_an_internal_error_is_one_line_without_a_traceback(cache, capsys, monkeypatch):
    from probe_planner.core.planner import Planner

    def broken(*_args, **_kwargs):
        raise RuntimeError("forced by the test")

    monkeypatch.setattr(Planner, "plan", broken)
    code = main(["--object", "cam", "--goal", GOAL, "--generations", "1", "--cache-dir", cache])
    err = capsys.readouterr().err
    assert code == 1 and "Traceback" not in err
    assert err.splitlines()[-1] == (
        "probe-plan: internal error [INTERNAL]: RuntimeError: forced by the test"
    )


def test_trajectory_is_the_drivers_motion_as_joint_points(cache, tmp_path, capsys, stages, home):
    """--trajectory: the twelve axes from home (m, m/s, time_from_start) and the markers,
    the same motion the driver builds for the plan (its duration, its segment starts)."""
    pytest.importorskip("probe_msgs.msg")
    import numpy as np

    plan_out, traj_out = tmp_path / "plan.json", tmp_path / "traj.json"
    code = main(
        [
            "--object",
            "cam",
            "--goal",
            GOAL,
            "--cache-dir",
            cache,
            "--output",
            str(plan_out),
            "--trajectory",
            str(traj_out),
            "--quiet",
        ]
    )
    captured = capsys.readouterr()
    assert code == 0, captured.err
    assert f"trajectory written to {traj_out}" in captured.out
    doc = json.loads(traj_out.read_text())
    assert doc["format"] == "probe-joint-trajectory/1"
    assert doc["joint_names"] == [f"probe{k}_{a}" for k in range(1, 5) for a in "xyz"]
    times = np.array([p["time_from_start"] for p in doc["points"]])
    positions = np.array([p["positions"] for p in doc["points"]]) * 1e6  # µm
    velocities = np.array([p["velocities"] for p in doc["points"]])
    assert times[0] == 0.0 and np.all(np.diff(times) > 0) and np.diff(times).max() <= 0.01 + 1e-9
    np.testing.assert_allclose(positions[0].reshape(4, 3), home, atol=1e-6)
    assert not velocities[0].any() and not velocities[-1].any()  # rest to rest
    markers = doc["markers"]
    assert markers[0] == {"time_from_start": 0.0, "step": -1, "phase": "approach", "grasp": None}
    steps = {m["step"] for m in markers}
    plan_steps = json.loads(plan_out.read_text())["steps"]
    assert steps == set(range(-1, len(plan_steps)))
    kinds = {m["phase"] for m in markers}
    assert "rotate" in kinds and {"attach", "detach"} <= kinds  # the demo plan has gaits
    # every marker is a point (a segment start is a stop)
    for m in markers:
        assert np.min(np.abs(times - m["time_from_start"])) < 1e-9
