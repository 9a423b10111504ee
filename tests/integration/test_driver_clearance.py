"""Free moves keep clear of the object: a brute-force check of the driver's trajectories.

For real plans (the planner on ``cam`` and ``bracket``, seeded random goals) and the
synthetic cube plan, the driver's trajectory is sampled densely; at every sample the object
is posed and its surface densely sampled, and no sample point may lie inside any probe's
cone, except right at the apex of a probe that holds it there. Idle probes must also be at
or above their clearance height during every rotation, and no two probe cones may meet
(exact infinite-cone test of the planner's collision module) at any sample. Before, the
driver kept idle probes only ``d_k`` off their last contact, and ``bracket`` with
:data:`GRAZING_GOAL` grazed idle probe 4 while rotating (0.5 µm deep); that plan is
checked first.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from helpers.imports import require_module
from scipy.spatial.transform import Rotation

from probe_common.cones import cones_intersect
from probe_driver.errors import PlanRejectedError
from probe_driver.plan_records import DriverState
from probe_driver.profiles import linear_profile
from probe_driver.segments import LinearSegment, RotateSegment
from probe_driver.trajectory import Trajectory, build_trajectory
from probe_driver.validation import cone_problems, prepare_execution

APEX_EXCLUSION_UM = 1.0  # surface points this close to a holding probe's apex are its contact
DEPTH_TOL_UM = 1e-3
SAMPLES_PER_SEGMENT = 40


def _penetrations(traj, surface_object_um, stages, half_angle, length_um):
    """Deepest penetration [µm] of the object into each probe's cone over the trajectory,
    shape (4,) (<= 0: clear), and where (time, phase) the worst one happens."""
    axes = np.array([s.axis_world for s in stages])
    # Every segment sampled alike (a short rotation matters as much as a long move).
    t = np.concatenate(
        [
            np.linspace(a, b, SAMPLES_PER_SEGMENT)
            for a, b in zip(traj.starts, traj.ends, strict=True)
        ]
    )
    sample = traj.sample(t)
    rot = Rotation.from_quat(sample.object_orientation)
    worst = np.full(4, -np.inf)
    where = [None] * 4
    tan = np.tan(half_angle)
    for i in range(len(t)):
        world = rot[i].apply(surface_object_um) + sample.object_position[i]
        for k in range(4):
            rel = world - sample.tips_world[i, k]
            h = rel @ axes[k]
            radial = np.linalg.norm(rel - h[:, None] * axes[k], axis=1)
            # depth inside the (finite) cone, measured normal to its surface
            depth = (h * tan - radial) * np.cos(half_angle)
            depth = np.where((h > 0) & (h <= length_um), depth, -np.inf)
            depth[np.linalg.norm(rel, axis=1) < APEX_EXCLUSION_UM] = -np.inf
            d = float(depth.max())
            if d > worst[k]:
                worst[k] = d
                where[k] = (float(t[i]), traj.segments[traj.segment_at(float(t[i]))].phase)
    return worst, where


def _cone_pairs_that_meet(traj, stages, half_angle):
    """Probe pairs whose (infinite, hence conservative) cones meet at some sample."""
    from probe_common.cones import cones_intersect

    axes = np.array([s.axis_world for s in stages])
    t = np.concatenate(
        [
            np.linspace(a, b, SAMPLES_PER_SEGMENT)
            for a, b in zip(traj.starts, traj.ends, strict=True)
        ]
    )
    tips = traj.sample(t).tips_world
    met = {}
    for i in range(4):
        for j in range(i + 1, 4):
            hit = cones_intersect(tips[:, j] - tips[:, i], axes[i], axes[j], half_angle, half_angle)
            if hit.any():
                met[(i + 1, j + 1)] = float(t[np.argmax(hit)])
    return met


def _check_idle_clearance(traj, plan, stages):
    axes = np.array([s.axis_world for s in stages])
    clearance = plan.clearance_radius + np.array([s.retract_distance for s in stages])
    for i, seg in enumerate(traj.segments):
        if not isinstance(seg, RotateSegment):
            continue
        sample = traj.sample(np.linspace(traj.starts[i], traj.ends[i], 50))
        heights = np.einsum("nkj,kj->nk", sample.tips_world - sample.object_position[:, None], axes)
        idle = ~seg.grasping
        assert np.all(heights[:, idle] >= clearance[idle] - 1e-9), (i, heights[:, idle].min())


#: A goal whose plan the old driver (idle probes only d_k off their last contact) executed
#: with the rotating bracket grazing idle probe 4 by 0.5 µm.
GRAZING_GOAL = (0.58146245756191, 0.7079557950784923, -0.32672988313802653, -0.23226619669132967)


def _real_plans(name, n_goals, tmp_path_factory, extra_goals=()):
    require_module("probe_msgs.msg")
    from probe_common.probes import default_probe_set
    from probe_planner.core.errors import NoPathError
    from probe_planner.core.objects import load_bundled
    from probe_planner.core.params import PlannerParams
    from probe_planner.core.planner import Planner
    from probe_planner.core.request import PlanRequest
    from probe_tools.driver_plans import driver_plan_from_plan

    obj = load_bundled(name)
    probes = default_probe_set()
    planner = Planner(obj, probes, PlannerParams(), cache_dir=tmp_path_factory.mktemp(name))
    rng = np.random.default_rng(0)
    plans = []
    goals = [Rotation.random(random_state=int(rng.integers(1e9))).as_quat() for _ in range(n_goals)]
    for i, goal in enumerate([*extra_goals, *goals]):
        try:
            plan = planner.plan(PlanRequest((0.0, 0.0, 0.0, 1.0), tuple(goal)))
        except NoPathError:
            continue
        plans.append(
            driver_plan_from_plan(
                plan,
                f"{name}-{i}",
                object_radius=obj.radius,
                retract_distances=[p.retract_distance for p in probes],
            )
        )
    return obj, probes, plans


@pytest.mark.parametrize(("name", "n_goals"), [("bracket", 8), ("cam", 4)])
def test_no_probe_cone_enters_the_object_on_real_plans(
    name, n_goals, stages, home, tmp_path_factory
):
    import trimesh

    extra = [GRAZING_GOAL] if name == "bracket" else []
    obj, probes, plans = _real_plans(name, n_goals, tmp_path_factory, extra)
    if name == "bracket":
        assert plans[0].plan_id == "bracket-0", "the grazing regression goal became unreachable"
    assert len(plans) >= 3, "too few reachable goals to say anything"
    surface, _ = trimesh.sample.sample_surface_even(obj.mesh, 10000, seed=1)
    surface = np.vstack([surface, obj.mesh.vertices])
    for plan in plans:
        traj = build_trajectory(plan, stages, DriverState(home))
        worst, where = _penetrations(traj, surface, stages, probes[0].half_angle, probes[0].length)
        assert np.all(worst <= DEPTH_TOL_UM), (plan.plan_id, worst, where)
        _check_idle_clearance(traj, plan, stages)
        # The driver's interlock (validation.cone_problems) accepts these plans, and the
        # sampled oracle agrees that no two cones meet.
        assert np.allclose(plan.probe_half_angles, [p.half_angle for p in probes])
        assert cone_problems(traj, plan, stages) == [], plan.plan_id
        assert _cone_pairs_that_meet(traj, stages, probes[0].half_angle) == {}, plan.plan_id
    # Wired into acceptance: the same plan with cones so wide that the tetrahedral axes
    # (109.5° apart) leave no room between them is refused before any motion.
    wide = dataclasses.replace(plans[0], probe_half_angles=np.full(4, np.radians(56.0)))
    with pytest.raises(PlanRejectedError, match=r"probes 1 and 2 would collide"):
        prepare_execution(wide, stages, DriverState(home), control_period=0.01)


def _sweep(stages, home, height_um: float):
    """A one-segment trajectory in which probe 1's tip sweeps sideways, 8 mm, across probe
    2's cone axis ``height_um`` up that axis from probe 2's tip (negative: below it)."""
    axes = np.array([s.axis_world for s in stages])
    across = home[1] + height_um * axes[1]
    side = np.cross(axes[1], axes[0])
    side /= np.linalg.norm(side)
    start, end = home.copy(), home.copy()
    start[0], end[0] = across - 4000.0 * side, across + 4000.0 * side
    segment = LinearSegment(
        start, end, np.zeros(3), np.zeros(3), np.array([0.0, 0, 0, 1]),
        linear_profile(start, end, stages), -1, "reposition", None,
    )  # fmt: skip
    return Trajectory("sweep", (segment,), 0)


def test_cone_interlock_is_rigorous_between_samples(stages, home, monkeypatch):
    from probe_driver import validation
    from probe_driver_sim.synthetic import default_synthetic_plan

    plan = dataclasses.replace(default_synthetic_plan(stages), probe_half_angles=np.full(4, 0.5))
    axes = np.array([s.axis_world for s in stages])

    def oracle(trajectory):
        t = np.linspace(0.0, trajectory.duration, 8001)
        tips = trajectory.sample(t).tips_world
        return t, cones_intersect(tips[:, 1] - tips[:, 0], axes[0], axes[1], 0.5, 0.5)

    # Probe 1 sweeps 8 mm across probe 2's axis 20 µm above its tip: the cones meet for
    # ~0.2 % of the sweep (dense oracle), between the samples of a 4-point check.
    grazing = _sweep(stages, home, 20.0)
    t, meet = oracle(grazing)
    assert meet.any() and meet.mean() < 0.01 and not meet[np.linspace(0, 8000, 4).astype(int)].any()
    problems = cone_problems(grazing, plan, stages)
    assert len(problems) == 1 and problems[0].startswith(
        "probes 1 and 2 would collide (their cones meet) in the approach (reposition) at t = "
    )
    when = float(problems[0].rsplit("t = ", 1)[1].removesuffix(" s"))
    assert t[meet][0] - 0.05 <= when <= t[meet][-1]  # reported where the oracle finds it
    # Rigorous by inflation, not by luck of the sampling: with samples 1 mm apart, 50
    # times the width of the window, it is still caught.
    monkeypatch.setattr(validation, "CONE_CHECK_STEP_UM", 1000.0)
    assert len(cone_problems(grazing, plan, stages)) == 1
    monkeypatch.undo()
    # No false alarm: 200 µm below probe 2's tip the oracle finds no contact, nor does it.
    clear = _sweep(stages, home, -200.0)
    assert not oracle(clear)[1].any()
    assert cone_problems(clear, plan, stages) == []
    # A plan without half-angles (synthetic, hand-made) is not checked.
    assert cone_problems(grazing, default_synthetic_plan(stages), stages) == []


def test_idle_probes_keep_their_clearance_on_the_synthetic_plan(stages, home):
    # The synthetic cube's contacts are not checked for accessibility, so only the idle
    # probes' clearance (the geometric invariant of the free moves) is checked here.
    from probe_driver_sim.synthetic import default_synthetic_plan

    plan = default_synthetic_plan(stages)
    assert plan.clearance_radius == pytest.approx(100.0 * np.sqrt(3.0))
    traj = build_trajectory(plan, stages, DriverState(home))
    _check_idle_clearance(traj, plan, stages)
    # Starting below the clearance height, the approach lifts every probe first.
    low = plan.start_position + 0.2 * (home - plan.start_position)  # 200 µm < 323 µm
    lifted = build_trajectory(plan, stages, DriverState(low))
    assert lifted.segments[0].phase == "lift"
    _check_idle_clearance(lifted, plan, stages)
