"""The closed loop in one thread (no DDS): planner, disturbed driver, camera and executive.

``probe_tools.closed_loop.simulate`` runs the cam's planner (the session's, tests/conftest.py),
the simulated driver with one slip injected mid-rotation, the camera model and the
executive's state machine (tests/unit/test_executive_core.py) in process: the closed loop
replans and recovers, where the open loop with the same slip misses the goal.
"""

from __future__ import annotations

import math

from helpers.plans import CAM_GOAL

from probe_driver_sim.disturbances import DisturbanceProfile, load_profile
from probe_executive.core import ReorientGoal
from probe_tools.closed_loop import simulate

GOAL = ReorientGoal("cam", (0.0, 0.0, 0.0, 1.0), CAM_GOAL)


def test_the_closed_loop_recovers_from_a_slip_the_open_loop_misses(cam_planner, stages):
    # realistic noise, no random slips: one slip of 6° injected in the middle of step 1
    profile = DisturbanceProfile(
        **{
            **load_profile("realistic").to_dict(),
            "name": "one-slip",
            "slip_rate_per_s": 0.0,
            "pulloff_scale": [1.0, 1.0],
            "scheduled_slips": ["1:0.5:6"],
        }
    )
    closed = simulate(cam_planner, stages, profile, GOAL, seed=4)
    open_loop = simulate(cam_planner, stages, profile, GOAL, seed=4, closed_loop=False)
    assert closed.outcome == "succeeded", closed.reason
    assert closed.replans >= 1 and len(closed.recover_s) >= 1
    assert math.degrees(closed.final_error) < 1.0
    assert abs(math.degrees(closed.measured_error) - math.degrees(closed.final_error)) < 0.5
    assert any("slipped at step 1" in m for m in closed.disturbances)
    assert math.degrees(open_loop.final_error) > 4.0
