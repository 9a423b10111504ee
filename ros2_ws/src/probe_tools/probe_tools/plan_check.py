"""An independent re-simulation of a probe-plan/1 document (``check_plan``).

It reads only the JSON form and uses only numpy/scipy (no planner code), re-deriving every
claim of the plan from the design's definitions:

- continuity: each step starts where the previous one ended, the plan starts at the start
  and ends at the goal; ``after = rot(axis, angle) · before``; a gait changes exactly two
  grasp entries (the idle probe attaches, one grasping probe detaches);
- accessibility (eq. 2) of every engaged probe, at rotation samples at most 0.5° apart;
- probe cones apart, by dense sampling of one cone's surface tested against the other
  cone (the paper's conditions 5–6), both ways, at the same samples;
- grasp stability by LP (scipy.optimize.linprog): force closure of each rotating grasp and
  of each grasp after a gait; with adhesion, the remaining probes balance the detaching
  probe's full pull-off force along its outward normal;
- gait force set-points, when given, are in equilibrium with that pull-off wrench, inside
  the friction cones and under f_max;
- the cost adds up.

The LPs use friction cones *circumscribed* by a 32-sided pyramid and bound each probe's
normal force by f_max, a superset of the planner's inscribed 4-sided pyramid with
``|f| ≤ f_max``: a valid plan never fails here, while a wrong grasp does.
"""

from __future__ import annotations

import functools
import math

import numpy as np
from scipy.optimize import linprog
from scipy.spatial.transform import Rotation

from probe_common.rotations import angle_between

SIDES = 32
ROT_STEP = math.radians(0.5)
TOL = 1e-9


class PlanCheckError(AssertionError):
    """The plan violates a claim; the message says which step and what."""


def _pyramid(normal: np.ndarray, mu: float) -> np.ndarray:
    """Edges (SIDES, 3) of the circumscribed pyramid around −normal (push direction)."""
    n = normal / np.linalg.norm(normal)
    t1 = np.cross(n, [1.0, 0.0, 0.0] if abs(n[0]) < 0.9 else [0.0, 1.0, 0.0])
    t1 /= np.linalg.norm(t1)
    t2 = np.cross(n, t1)
    mu_c = mu / math.cos(math.pi / SIDES)
    ang = 2 * math.pi * np.arange(SIDES) / SIDES
    return -n + mu_c * (np.cos(ang)[:, None] * t1 + np.sin(ang)[:, None] * t2)


def _wrench_matrix(points: np.ndarray, normals: np.ndarray, mu: float, scale: float):
    cols = []
    for p, n in zip(points, normals, strict=True):
        e = _pyramid(n, mu)
        cols.append(np.hstack([e, np.cross(p, e) / scale]).T)
    return np.hstack(cols)  # (6, m·SIDES); normal component of each edge is 1


def force_closure_lp(points, normals, mu, scale) -> bool:
    """Origin strictly inside the cone of contact wrenches: rank 6 and G λ = 0, λ ≥ 1."""
    G = _wrench_matrix(points, normals, mu, scale)
    if np.linalg.matrix_rank(G, tol=1e-9) < 6:
        return False
    res = linprog(np.zeros(G.shape[1]), A_eq=G, b_eq=np.zeros(6), bounds=(1, None), method="highs")
    return res.status == 0


def pulloff_lp(points, normals, p_det, n_det, mu, f_max, f_po, scale) -> bool:
    """Forces inside the cones, normal part ≤ f_max, balancing f_po·n_det at p_det."""
    G = _wrench_matrix(points, normals, mu, scale)
    f = f_po * n_det / np.linalg.norm(n_det)
    w = np.hstack([f, np.cross(p_det, f) / scale])
    m = len(points)
    A_ub = np.kron(np.eye(m), np.ones((1, SIDES)))
    res = linprog(
        np.zeros(G.shape[1]),
        A_ub=A_ub,
        b_ub=np.full(m, f_max * (1 + 1e-9)),
        A_eq=G,
        b_eq=-w,
        bounds=(0, None),
        method="highs",
    )
    return res.status == 0


def _cone_surface(apex, axis, half_angle, length, n_len=40, n_around=48) -> np.ndarray:
    return np.asarray(apex, dtype=float) + _cone_offsets(
        tuple(float(x) for x in axis), float(half_angle), float(length), n_len, n_around
    )


@functools.lru_cache(maxsize=64)
def _cone_offsets(axis, half_angle, length, n_len, n_around) -> np.ndarray:
    """Surface points of the cone with its apex at the origin, shape (n_len, n_around, 3).

    Cached: a plan has four axes, and every check of a plan reuses them.
    """
    axis = np.asarray(axis) / np.linalg.norm(axis)
    t1 = np.cross(axis, [1.0, 0.0, 0.0] if abs(axis[0]) < 0.9 else [0.0, 1.0, 0.0])
    t1 /= np.linalg.norm(t1)
    t2 = np.cross(axis, t1)
    z = length * (np.arange(1, n_len + 1) / n_len) ** 2  # denser near the tip
    ang = 2 * math.pi * np.arange(n_around) / n_around
    r = z * math.tan(half_angle)
    ring = np.cos(ang)[:, None] * t1 + np.sin(ang)[:, None] * t2
    offsets = z[:, None, None] * axis + r[:, None, None] * ring[None]
    offsets.flags.writeable = False
    return offsets


def _inside_cone(points, apex, axis, half_angle) -> np.ndarray:
    v = points - apex
    z = v @ axis
    radial = np.linalg.norm(v - z[..., None] * axis, axis=-1)
    return (z >= 0) & (radial <= z * math.tan(half_angle))


def cones_collide_sampled(tip_a, axis_a, tip_b, axis_b, half_angle, length) -> bool:
    sa = _cone_surface(tip_a, axis_a, half_angle, length).reshape(-1, 3)
    sb = _cone_surface(tip_b, axis_b, half_angle, length).reshape(-1, 3)
    return bool(
        _inside_cone(sa, tip_b, axis_b, half_angle).any()
        or _inside_cone(sb, tip_a, axis_a, half_angle).any()
    )


def _angle(qa, qb) -> float:
    return float(angle_between(qa, qb))


def check_plan(doc: dict, mesh=None) -> dict:
    """Re-simulate a probe-plan/1 document; raise PlanCheckError on the first violation.

    ``mesh`` (a path or a trimesh.Trimesh, in the mesh file's coordinates in µm, i.e.
    scaled by its units when they are not µm) is needed only
    to verify a plan that claims to reach its goal up to a symmetry of the part
    (``goal.symmetry``); without it such a plan is refused.

    Returns a small report (counts of samples checked) so tests can assert coverage.
    """
    if doc.get("format") != "probe-plan/1":
        raise PlanCheckError(f"format is {doc.get('format')!r}")
    prm = doc["params"]
    extra = prm.get("all", {})
    phi, margin, mu = prm["half_angle"], prm["margin"], prm["mu"]
    f_max, f_po, g_g = prm["f_max"], prm["f_pulloff"], prm["gait_cost"]
    coll_half = phi + extra.get("collision_margin", 0.0)
    sin_phi_l = math.sin(phi + margin)
    probes = sorted(doc["probes"], key=lambda p: p["id"])
    axes = np.array([p["axis"] for p in probes], dtype=float)
    length = max(p["length"] for p in probes)
    contacts = sorted(doc["contacts"], key=lambda c: c["id"])
    P = np.array([c["point"] for c in contacts], dtype=float)
    N = np.array([c["normal"] for c in contacts], dtype=float)
    scale = float(np.max(np.linalg.norm(P, axis=1)))
    report = {"rotation_samples": 0, "cone_checks": 0, "lps": 0}

    def check_config(R, c, grasp, where):
        active = [k for k in range(4) if grasp[k]]
        for k in active:
            n_world = R @ N[grasp[k] - 1]
            if axes[k] @ n_world < sin_phi_l - TOL:
                raise PlanCheckError(
                    f"{where}: probe {k + 1} cannot access contact {grasp[k]} "
                    f"(margin {axes[k] @ n_world - sin_phi_l:.3g})"
                )
        tips = {k: c + R @ P[grasp[k] - 1] for k in active}
        for i, ka in enumerate(active):
            for kb in active[i + 1 :]:
                report["cone_checks"] += 1
                if cones_collide_sampled(tips[ka], axes[ka], tips[kb], axes[kb], coll_half, length):
                    raise PlanCheckError(f"{where}: cones of probes {ka + 1} and {kb + 1} meet")

    def check_fc(grasp, where):
        idx = [c - 1 for c in grasp if c]
        report["lps"] += 1
        if len(idx) != 3 or not force_closure_lp(P[idx], N[idx], mu, scale):
            raise PlanCheckError(f"{where}: grasp {grasp} is not force closure")

    q = np.asarray(doc["start"]["orientation"], dtype=float)
    c = np.asarray(doc["start"]["position"], dtype=float)
    grasp = list(doc["start"]["grasp"])
    check_config(Rotation.from_quat(q).as_matrix(), c, grasp, "start")
    check_fc(grasp, "start")
    cost_rot = cost_gait = 0.0
    for i, step in enumerate(doc["steps"]):
        where = f"step {i + 1} ({step['kind']})"
        if step["kind"] == "rotate":
            if list(step["grasp"]) != grasp:
                raise PlanCheckError(f"{where}: grasp {step['grasp']} != current {grasp}")
            if _angle(step["orientation_before"], q) > 1e-9:
                raise PlanCheckError(f"{where}: does not start at the current orientation")
            axis = np.asarray(step["axis"], dtype=float)
            if abs(np.linalg.norm(axis) - 1) > 1e-9:
                raise PlanCheckError(f"{where}: axis is not unit")
            angle = float(step["angle"])
            r0 = Rotation.from_quat(step["orientation_before"])
            predicted = Rotation.from_rotvec(axis * angle) * r0
            if _angle(predicted.as_quat(), step["orientation_after"]) > 1e-9:
                raise PlanCheckError(f"{where}: orientation_after != rot(axis, angle)·before")
            check_fc(grasp, where)
            n_samples = max(2, math.ceil(abs(angle) / ROT_STEP) + 1)
            for s in np.linspace(0.0, angle, n_samples):
                R = (Rotation.from_rotvec(axis * s) * r0).as_matrix()
                check_config(R, c, grasp, f"{where} at {math.degrees(s):.2f} deg")
                report["rotation_samples"] += 1
            q = np.asarray(step["orientation_after"], dtype=float)
            cost_rot += abs(angle)
        elif step["kind"] == "gait":
            before, after = list(step["grasp_before"]), list(step["grasp_after"])
            if before != grasp:
                raise PlanCheckError(f"{where}: grasp_before {before} != current {grasp}")
            if _angle(step["orientation"], q) > 1e-9:
                raise PlanCheckError(f"{where}: not at the current orientation")
            changed = [k for k in range(4) if before[k] != after[k]]
            attach = [k for k in changed if before[k] == 0 and after[k] != 0]
            detach = [k for k in changed if before[k] != 0 and after[k] == 0]
            if len(changed) != 2 or len(attach) != 1 or len(detach) != 1:
                raise PlanCheckError(f"{where}: {before} -> {after} is not one attach + detach")
            four = list(before)
            four[attach[0]] = after[attach[0]]
            if len(set(x for x in four if x)) != 4:
                raise PlanCheckError(f"{where}: two probes on one contact")
            R = Rotation.from_quat(q).as_matrix()
            check_config(R, c, four, f"{where} (four-probe grasp)")
            check_fc(after, where)
            c_det = before[detach[0]] - 1
            idx = [x - 1 for x in after if x]
            if prm["adhesion"]:
                report["lps"] += 1
                if not pulloff_lp(P[idx], N[idx], P[c_det], N[c_det], mu, f_max, f_po, scale):
                    raise PlanCheckError(f"{where}: remaining grasp cannot resist the pull-off")
            forces = step.get("forces") or [None] * 4
            if any(f is not None for f in forces):
                _check_forces(forces, after, R, P, N, c_det, mu, f_max, f_po, where)
            grasp = after
            cost_gait += float(step.get("cost", g_g))
        elif step["kind"] == "translate":
            c = c + np.asarray(step["delta"], dtype=float)
        else:
            raise PlanCheckError(f"{where}: unknown kind")
    goal_q = np.asarray(doc["goal"]["orientation"], dtype=float)
    symmetry = doc["goal"].get("symmetry")
    if symmetry is not None:
        # The plan claims the goal up to a symmetry S of the part: it must end at
        # R_goal · S, and S must map the part's surface onto itself.
        S = np.asarray(symmetry["rotation"], dtype=float)
        verify_symmetry(doc, S, float(symmetry["tolerance_um"]), mesh)
        goal_q = (Rotation.from_quat(goal_q) * Rotation.from_quat(S)).as_quat()
    tolerance = float(doc["goal"].get("tolerance", 0.0))
    if not 0.0 <= tolerance < math.pi:
        raise PlanCheckError(f"goal.tolerance {tolerance!r} is not an angle in [0, π)")
    if _angle(q, goal_q) > tolerance + 1e-9:
        raise PlanCheckError(
            f"plan ends {_angle(q, goal_q):.3g} rad away from the goal orientation"
            + (f" (tolerance {tolerance:.3g} rad)" if tolerance else "")
        )
    if "error" in doc["goal"] and abs(float(doc["goal"]["error"]) - _angle(q, goal_q)) > 1e-6:
        raise PlanCheckError(
            f"goal.error says {doc['goal']['error']:.6g} rad, the plan ends "
            f"{_angle(q, goal_q):.6g} rad from the goal"
        )
    if np.linalg.norm(c - np.asarray(doc["goal"]["position"], dtype=float)) > 1e-6:
        raise PlanCheckError("plan does not end at the goal position")
    cost = doc["cost"]
    for key, value in (
        ("rotation", cost_rot),
        ("gait", cost_gait),
        ("total", cost_rot + cost_gait),
    ):
        if abs(cost[key] - value) > 1e-9 * max(1.0, value):
            raise PlanCheckError(f"cost.{key} = {cost[key]} but the steps add up to {value}")
    return report


#: Largest symmetry tolerance a plan may claim, as a fraction of the part's largest extent.
SYMMETRY_TOLERANCE_FRACTION = 0.01
#: Surface points tested when verifying a symmetry claim.
SYMMETRY_SAMPLES = 2000


def verify_symmetry(doc: dict, rotation: np.ndarray, tolerance: float, mesh) -> None:
    """The claimed rotation ``S`` (object frame, about O) maps the surface onto itself.

    Seeded surface points, turned by ``S`` and by ``S⁻¹``, must lie within ``tolerance``
    of the surface (exact point-to-triangle distances, trimesh), and the tolerance may
    be at most :data:`SYMMETRY_TOLERANCE_FRACTION` of the part's largest extent.
    """
    import trimesh  # only here: the rest of the checker needs numpy and scipy only

    if mesh is None:
        raise PlanCheckError(
            "the plan claims its goal up to a symmetry of the part: give the mesh to verify it"
        )
    if not isinstance(mesh, trimesh.Trimesh):
        mesh = trimesh.load(mesh, force="mesh", process=False)
    vertices = np.asarray(mesh.vertices, dtype=float) - np.asarray(
        doc["object"]["center"], dtype=float
    )
    surface = trimesh.Trimesh(vertices, np.asarray(mesh.faces), process=False)
    size = float(np.max(np.ptp(vertices, axis=0)))
    if not 0.0 <= tolerance <= SYMMETRY_TOLERANCE_FRACTION * size * (1 + 1e-9):
        raise PlanCheckError(
            f"symmetry tolerance {tolerance:.3g} µm exceeds "
            f"{SYMMETRY_TOLERANCE_FRACTION:g} of the part's size ({size:.3g} µm)"
        )
    rng = np.random.default_rng(12345)
    area = np.asarray(surface.area_faces)
    face = rng.choice(len(area), size=SYMMETRY_SAMPLES, p=area / area.sum())
    u, v = rng.random(SYMMETRY_SAMPLES), rng.random(SYMMETRY_SAMPLES)
    flip = u + v > 1
    u[flip], v[flip] = 1 - u[flip], 1 - v[flip]
    tri = np.asarray(surface.triangles)[face]
    pts = tri[:, 0] + u[:, None] * (tri[:, 1] - tri[:, 0]) + v[:, None] * (tri[:, 2] - tri[:, 0])
    turn = Rotation.from_quat(rotation)
    for moved in (turn.apply(pts), turn.inv().apply(pts)):
        _, dist, _ = trimesh.proximity.closest_point(surface, moved)
        if float(np.max(dist)) > tolerance + 1e-9:
            raise PlanCheckError(
                f"the claimed symmetry moves the surface by up to {np.max(dist):.3g} µm, "
                f"more than its tolerance {tolerance:.3g} µm"
            )


def _check_forces(forces, grasp, R, P, N, c_det, mu, f_max, f_po, where):
    """Set-points (world frame) balance the pull-off wrench and respect cones and f_max."""
    total_f = np.zeros(3)
    total_t = np.zeros(3)
    for k in range(4):
        f = forces[k]
        if f is None:
            if grasp[k]:
                raise PlanCheckError(f"{where}: grasping probe {k + 1} has no force set-point")
            continue
        if not grasp[k]:
            raise PlanCheckError(f"{where}: idle probe {k + 1} has a force set-point")
        f_obj = R.T @ np.asarray(f, dtype=float)
        n = N[grasp[k] - 1]
        fn = -f_obj @ n
        ft = np.linalg.norm(f_obj + fn * n)
        if fn < -1e-9 or ft > mu * fn + 1e-7 or np.linalg.norm(f_obj) > f_max * (1 + 1e-6):
            raise PlanCheckError(f"{where}: force of probe {k + 1} outside its cone or bound")
        total_f += f_obj
        total_t += np.cross(P[grasp[k] - 1], f_obj)
    pull = f_po * N[c_det]
    total_f += pull
    total_t += np.cross(P[c_det], pull)
    if np.linalg.norm(total_f) > 1e-6 * f_max or np.linalg.norm(total_t) > 1e-6 * f_max * np.max(
        np.linalg.norm(P, axis=1)
    ):
        raise PlanCheckError(f"{where}: forces are not in equilibrium with the pull-off")
