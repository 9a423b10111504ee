"""The planner end to end on a bundled object at paper defaults.

Every plan is re-simulated by the independent checker (``plan_checker``); every cost is
compared with plain Dijkstra on the same explicit query graph.
"""

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from probe_common.probes import default_probe_set
from probe_common.steps import StepKind
from probe_planner.core import cell_spec, graph_cache
from probe_planner.core.eligibility import cones_free_static
from probe_planner.core.errors import CacheError, IneligibleGraspError, NoPathError
from probe_planner.core.grasp_catalogue import PAIR_CODE
from probe_planner.core.objects import load_bundled
from probe_planner.core.params import PlannerParams
from probe_planner.core.plan import plan_to_json
from probe_planner.core.planner import Planner
from probe_planner.core.request import PlanRequest
from probe_planner.core.search import dijkstra_reference
from probe_planner.core.transitions import gait_pairs


@pytest.fixture(scope="module")
def cache_dir(tmp_path_factory):
    return tmp_path_factory.mktemp("graph-cache")


@pytest.fixture(scope="module", params=[False, True], ids=["no-adhesion", "adhesion"])
def planner(request, cache_dir):
    params = PlannerParams(adhesion=request.param)
    return Planner(load_bundled("cam"), default_probe_set(), params, cache_dir=cache_dir)


def _random_requests(seed: int, n: int):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        qs = Rotation.random(random_state=rng).as_quat()
        qg = Rotation.random(random_state=rng).as_quat()
        yield PlanRequest(tuple(qs), tuple(qg))


def test_random_queries_are_optimal_and_pass_the_checker(planner, plan_checker):
    planned = 0
    for req in _random_requests(seed=7, n=8):
        try:
            plan = planner.plan(req)
        except NoPathError:
            with pytest.raises(NoPathError):
                dijkstra_reference(planner.build_query(req).graph)
            continue
        planned += 1
        ref_cost, _ = dijkstra_reference(planner.build_query(req).graph)
        assert plan.cost_total == pytest.approx(ref_cost, abs=1e-9)
        assert plan.stats["search_cost"] == pytest.approx(ref_cost, abs=1e-9)
        report = plan_checker(json.loads(plan_to_json(plan)))
        assert report["rotation_samples"] > 0 or plan.cost_rotation == 0
    assert planned >= 5


def test_given_start_grasp_is_kept(planner, plan_checker):
    for req in _random_requests(seed=3, n=10):
        try:
            free_choice = planner.plan(req)
        except NoPathError:
            continue
        grasp = free_choice.start_grasp.contacts
        plan = planner.plan(
            PlanRequest(req.start_orientation, req.goal_orientation, start_grasp=grasp)
        )
        assert plan.start_grasp.contacts == grasp
        # The free choice was optimal over all start grasps, so imposing it costs the same.
        assert plan.cost_total == pytest.approx(free_choice.cost_total, abs=1e-9)
        plan_checker(json.loads(plan_to_json(plan)))
        return
    pytest.fail("no random query had a plan")


def test_ineligible_start_grasp_is_refused_with_the_reason(planner):
    q = (0.0, 0.0, 0.0, 1.0)
    with pytest.raises(IneligibleGraspError, match="exactly three probes"):
        planner.plan(PlanRequest(q, q, start_grasp=(1, 2, 3, 4)))
    with pytest.raises(IneligibleGraspError, match="unknown contact"):
        planner.plan(PlanRequest(q, q, start_grasp=(1, 2, 999, 0)))
    # A triple that is not force closure: find one in the stability table.
    table = planner.cell.stability
    bad = table.triples[np.flatnonzero(~table.is_fc)[0]] + 1
    with pytest.raises(IneligibleGraspError, match="not a force-closure grasp"):
        planner.plan(PlanRequest(q, q, start_grasp=(int(bad[0]), int(bad[1]), int(bad[2]), 0)))


def test_same_start_and_goal_needs_no_motion(planner):
    q = tuple(Rotation.from_rotvec([0.1, 0.2, 0.3]).as_quat())
    plan = planner.plan(PlanRequest(q, q))
    assert plan.steps == ()
    assert plan.cost_total == 0.0


def test_translation_is_appended_and_checked(planner, plan_checker):
    q = (0.0, 0.0, 0.0, 1.0)
    goal = tuple(Rotation.from_rotvec([0.0, 0.0, 0.4]).as_quat())
    plan = planner.plan(
        PlanRequest(q, goal, start_position=(10.0, 0.0, 0.0), goal_position=(10.0, 50.0, -20.0))
    )
    assert plan.steps[-1].kind is StepKind.TRANSLATE
    assert plan.steps[-1].delta == (0.0, 50.0, -20.0)
    plan_checker(json.loads(plan_to_json(plan)))


def test_cached_graph_reloads_identically(planner, cache_dir):
    again = Planner(planner.obj, planner.probes, planner.params, cache_dir=cache_dir)
    assert again.graph.stats.from_cache
    assert again.graph.stats.nodes == planner.graph.stats.nodes
    assert (again.graph.adjacency != planner.graph.adjacency).nnz == 0
    np.testing.assert_array_equal(again.graph.node_grasp, planner.graph.node_grasp)


def test_cache_key_names_every_input_and_a_foreign_file_is_refused(planner, cache_dir, tmp_path):
    c = planner.cell
    spec = cell_spec.CellSpec(
        points_object=c.points_object.tolist(),  # lists and arrays name the same graph
        normals_object=c.normals_object,
        axes_world=c.axes_world,
        half_angles=c.half_angles,
        params=c.params,
        torque_scale=c.torque_scale,
        object_digest=planner.obj.digest,
    )
    key = spec.cache_key()
    assert (Path(cache_dir) / f"graph-{key[:24]}.npz").exists()  # the planner's own file
    moved = c.points_object.copy()
    moved[3, 1] += 1e-9
    changes = {
        "points_object": moved,
        "normals_object": -c.normals_object,
        "axes_world": c.axes_world[::-1],
        "half_angles": c.half_angles + 1e-12,
        "params": dataclasses.replace(c.params, mu=0.4),
        "torque_scale": c.torque_scale * 2,
        "object_digest": "another mesh",
    }
    keys = {name: dataclasses.replace(spec, **{name: v}).cache_key() for name, v in changes.items()}
    assert key not in keys.values() and len(set(keys.values())) == len(changes)
    # A cache file is reloaded only for its own spec.
    path = tmp_path / "graph.npz"
    graph_cache.save_graph(planner.graph, path, key)
    assert graph_cache.load_graph(path, spec).stats.nodes == planner.graph.stats.nodes
    other = dataclasses.replace(spec, torque_scale=c.torque_scale * 2)
    with pytest.raises(CacheError, match="belongs to another graph"):
        graph_cache.load_graph(path, other)


def _one_step_doc(planner, q_before, q_after, grasp_row):
    """A probe-plan/1 document holding one rotation along a graph edge."""
    req = PlanRequest(tuple(q_before), tuple(q_after))
    step = planner._rotate_step(
        np.asarray(q_before), np.asarray(q_after), grasp_row, req.start_position
    )
    doc = json.loads(plan_to_json(planner.plan(PlanRequest(tuple(q_before), tuple(q_before)))))
    doc["start"]["grasp"] = step.grasp.to_list()
    doc["goal"]["orientation"] = list(step.orientation_after)
    doc["steps"] = [
        {
            "kind": "rotate",
            "grasp": step.grasp.to_list(),
            "axis": list(step.axis_world),
            "angle": step.angle,
            "orientation_before": list(step.orientation_before),
            "orientation_after": list(step.orientation_after),
        }
    ]
    doc["cost"] = {"rotation": step.angle, "gait": 0.0, "total": step.angle}
    return doc


def test_sampled_rotation_edges_pass_the_checker(planner, plan_checker):
    g = planner.graph
    coo = g.adjacency.tocoo()
    rot = np.flatnonzero(g.node_orient[coo.row] != g.node_orient[coo.col])
    rng = np.random.default_rng(0)
    quats = g.orientations.quaternions
    for e in rng.choice(rot, size=25, replace=False):
        u, v = coo.row[e], coo.col[e]
        assert g.node_grasp[u] == g.node_grasp[v]
        doc = _one_step_doc(
            planner, quats[g.node_orient[u]], quats[g.node_orient[v]], int(g.node_grasp[u])
        )
        plan_checker(doc)


def test_adhesion_only_removes_gait_edges(cache_dir):
    obj, probes = load_bundled("cam"), default_probe_set()
    free = Planner(obj, probes, PlannerParams(adhesion=False), cache_dir=cache_dir).graph
    adh = Planner(obj, probes, PlannerParams(adhesion=True), cache_dir=cache_dir).graph
    assert free.stats.nodes == adh.stats.nodes
    assert free.stats.rotation_edges == adh.stats.rotation_edges
    assert adh.stats.gait_edges < free.stats.gait_edges
    # Every adhesion gait edge is also a gait edge without adhesion.
    diff = adh.adjacency.astype(bool).astype(int) - free.adjacency.astype(bool).astype(int)
    assert diff.max() <= 0


def test_gait_pairs_match_brute_force(planner):
    """Vectorised gait enumeration vs a direct double loop over nodes of one orientation."""
    g, cell, cat = planner.graph, planner.cell, planner.catalogue
    o = int(np.bincount(g.node_orient).argmax())
    at_o = np.flatnonzero(g.node_orient == o)
    # 300 of its nodes: the ends of some of the graph's gait edges there (so that the
    # oracle has edges to find) and others, in their node order.
    coo = g.adjacency[at_o][:, at_o].tocoo()
    ends = np.unique(np.r_[coo.row[:60], coo.col[:60]])
    others = np.setdiff1d(np.arange(len(at_o)), ends)[: 300 - len(ends)]
    rows = g.node_grasp[at_o[np.sort(np.r_[ends, others])]].astype(np.int64)
    free = cones_free_static(cell, g.orientations.matrices[o : o + 1])
    src, dst = gait_pairs(cell, cat, np.zeros(len(rows), int), rows, free)
    got = set(zip(src.tolist(), dst.tolist(), strict=True))
    expected = set()
    contacts = cat.contacts[rows].astype(int)
    for a in range(len(rows)):
        for b in range(len(rows)):
            ga, gb = contacts[a], contacts[b]
            changed = np.flatnonzero(ga != gb)
            if len(changed) != 2:
                continue
            attach = [k for k in changed if ga[k] == 0]
            detach = [k for k in changed if gb[k] == 0]
            if len(attach) != 1 or len(detach) != 1:
                continue
            p, q = attach[0], detach[0]
            if gb[p] == ga[q]:
                continue
            lo, hi = (p, q) if p < q else (q, p)
            c_lo, c_hi = (gb[p], ga[q]) if p < q else (ga[q], gb[p])
            if not free[0, PAIR_CODE[lo, hi], c_lo - 1, c_hi - 1]:
                continue
            if cell.pulloff is not None and not cell.pulloff[cat.triple[rows[b]], ga[q] - 1]:
                continue
            expected.add((a, b))
    assert got == expected
    assert len(expected) > 0


def test_eligibility_matches_a_per_grasp_loop(planner):
    from probe_common.cones import cones_intersect

    cell, cat = planner.cell, planner.catalogue
    R = Rotation.from_rotvec([0.3, -0.5, 0.2]).as_matrix()
    got = set(planner.eligible_at(Rotation.from_matrix(R).as_quat()).tolist())
    rng = np.random.default_rng(1)
    for row in rng.choice(len(cat), size=3000, replace=False):
        c = cat.contacts[row]
        active = [k for k in range(4) if c[k]]
        ok = all(
            cell.axes_world[k] @ (R @ cell.normals_object[c[k] - 1]) >= np.sin(cell.phi_l[k])
            for k in active
        )
        for i, ka in enumerate(active):
            for kb in active[i + 1 :]:
                d = R @ (cell.points_object[c[kb] - 1] - cell.points_object[c[ka] - 1])
                ha = cell.collision_half_angles
                ok &= not bool(
                    cones_intersect(d, cell.axes_world[ka], cell.axes_world[kb], ha[ka], ha[kb])
                )
        assert (row in got) == ok, (row, c)


@pytest.fixture(scope="module")
def ico_planner(cache_dir):
    # Icosampling at N = 3: starts and goals outside the sampled ball are joined to their
    # nearest samples, where the 12 nearest are sometimes all in a small component.
    return Planner(
        load_bundled("cam"),
        default_probe_set(),
        PlannerParams(sampling="ico", generations=3),
        cache_dir=cache_dir,
    )


def _seeded_pairs(seed: int, n: int):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        qs = Rotation.random(random_state=int(rng.integers(1e9))).as_quat()
        qg = Rotation.random(random_state=int(rng.integers(1e9))).as_quat()
        yield PlanRequest(tuple(qs), tuple(qg))


def test_local_patch_only_adds_plans_and_they_check(ico_planner, plan_checker):
    """The retry's local refinement never loses a plan the plain wider join finds, and
    plans through the patch pass the independent checker and are optimal there."""
    plain = Planner.__new__(Planner)
    plain.__dict__.update(ico_planner.__dict__)
    plain.patch_k = 0
    for request in _seeded_pairs(7, 30):
        try:
            base_cost = plain.plan(request).cost_total
        except NoPathError:
            base_cost = None
        try:
            plan = ico_planner.plan(request)
        except NoPathError:
            assert base_cost is None
            continue
        if base_cost is not None:
            assert plan.cost_total <= base_cost + 1e-9
        if plan.stats["join_patch"]:
            plan_checker(json.loads(plan_to_json(plan)))
            query = ico_planner.build_query(request, connect_k=plan.stats["connect_k"])
            best, _ = dijkstra_reference(query.graph)
            assert plan.stats["search_cost"] == pytest.approx(best, abs=1e-9)
    query = ico_planner.build_query(next(_seeded_pairs(7, 1)), connect_k=40)
    n_patch = len(np.unique(query.node_orient_key[ico_planner.graph.n_nodes :]))
    assert n_patch > 1  # the start layer and patch layers (2 ends × 6 samples × 2 fractions)


def test_no_path_is_retried_with_a_wider_join_and_optimal_there(ico_planner, plan_checker):
    narrow = Planner.__new__(Planner)  # the same planner without the retry
    narrow.__dict__.update(ico_planner.__dict__)
    narrow.connect_k_retry = 0
    rescued = 0
    for request in _seeded_pairs(5, 30):
        try:
            narrow.plan(request)
            first_failed = False
        except NoPathError:
            first_failed = True
        try:
            plan = ico_planner.plan(request)
        except NoPathError as exc:
            assert first_failed  # the retry never loses a plan
            if "no grasp is eligible at the start" not in str(exc):
                assert "joined to their 12 and then 40 nearest" in str(exc)
            continue
        if not first_failed:
            assert plan.stats["connect_k"] == 12  # found plans are the same as before
            continue
        rescued += 1
        assert plan.stats["connect_k"] == 40
        plan_checker(json.loads(plan_to_json(plan)))
        # Optimal on the wider query graph (plain Dijkstra on the same explicit graph).
        query = ico_planner.build_query(request, connect_k=40)
        best, _ = dijkstra_reference(query.graph)
        assert plan.stats["search_cost"] == pytest.approx(best, abs=1e-9)
    assert rescued >= 1, "no pair needed the wider join: the test shows nothing"


def test_lazy_join_gives_the_checked_join_answer(planner, monkeypatch):
    """Planner.plan checks only the join rotations of the path it finds; the answer is the
    one of the fully checked query graph, and when a check fails it falls back to it."""
    from probe_planner.core.search import astar

    requests = list(_random_requests(seed=11, n=6))
    lazy = {}
    for i, req in enumerate(requests):
        try:
            plan = planner.plan(req)
        except NoPathError:
            with pytest.raises(NoPathError):
                astar(planner.build_query(req, connect_k=planner.connect_k_retry).graph)
            continue
        assert plan.stats["join_check"] == "lazy"
        checked = astar(planner.build_query(req, connect_k=plan.stats["connect_k"]).graph)
        assert plan.cost_total == pytest.approx(checked.cost, abs=1e-9)
        lazy[i] = plan
    assert len(lazy) >= 3
    # A failed check of the path's join rotations: the whole join is checked and searched.
    monkeypatch.setattr(Planner, "_path_join_ok", lambda self, query, path: False)
    for i, plan in lazy.items():
        again = planner.plan(requests[i])
        assert again.stats["join_check"] == "checked after a failed check"
        assert again.cost_total == pytest.approx(plan.cost_total, abs=1e-9)


def test_path_join_check_is_the_rotation_check(planner):
    """The two join rotations a lazy path uses are checked exactly as the fully checked
    query graph checks them: a candidate edge or target passes iff the checked graph has it."""
    req = next(r for r in _random_requests(seed=5, n=20) if _plans(planner, r))
    lazy = planner.build_query(req, check_join=False)
    checked = planner.build_query(req)
    n_base = planner.graph.n_nodes
    assert lazy.unchecked is not None and checked.unchecked is None

    def join_edges(q):
        qg = q.graph
        rows = np.repeat(np.arange(len(qg.h_tail)), np.diff(qg.tail_indptr)) + n_base
        into = qg.tail_indices < n_base
        return list(zip(rows[into].tolist(), qg.tail_indices[into].tolist(), strict=True))

    edges, edges_ok = join_edges(lazy), set(join_edges(checked))
    targets, targets_ok = lazy.graph.targets.tolist(), set(checked.graph.targets.tolist())
    assert edges_ok <= set(edges) and targets_ok <= set(targets)
    # Only a path's first base node and its last node matter: paths made by hand, with a
    # feasible rotation at the other end; every infeasible candidate (they are rare) and
    # a sample of the others.
    u_ok, v_ok = next(iter(sorted(edges_ok)))
    t_ok = min(targets_ok)
    rng = np.random.default_rng(0)

    def picked(items, good):
        bad = [x for x in items if x not in good][:30]
        return bad + [items[i] for i in rng.choice(len(items), min(30, len(items)), False)]

    for u, v in picked(edges, edges_ok):
        assert planner._path_join_ok(lazy, (u, v, t_ok)) == ((u, v) in edges_ok)
    for t in picked(targets, targets_ok):
        assert planner._path_join_ok(lazy, (u_ok, v_ok, t)) == (t in targets_ok)


def _plans(planner, req) -> bool:
    try:
        planner.plan(req)
    except NoPathError:
        return False
    return True


def test_factored_heuristic_equals_the_explicit_one(planner):
    """h of every base node, as the kernel evaluates it, equals the gait-count heuristic
    computed over the whole catalogue (max_shared_assignments)."""
    from probe_common.rotations import angle_between
    from probe_planner.core.grasp_catalogue import max_shared_assignments

    req = next(r for r in _random_requests(seed=2, n=20) if _plans(planner, r))
    query = planner.build_query(req)
    qg, g = query.graph, planner.graph
    rows = np.unique(query.node_grasp[qg.targets])
    shared = max_shared_assignments(planner.catalogue, rows, planner.cell.n_contacts)
    h_orient = angle_between(planner.oset.quaternions, np.asarray(req.goal_orientation))
    expected = h_orient[g.node_orient] + planner.params.gait_cost * (3 - shared[g.node_grasp])
    np.testing.assert_array_equal(qg.h[: g.n_nodes], expected)
    # The tail: the start layer's own gait term at the start orientation.
    start = angle_between(np.asarray(req.start_orientation)[None], req.goal_orientation)[0]
    n_s = len(query.temp_grasp)
    tail = start + planner.params.gait_cost * (3 - shared[query.temp_grasp])
    np.testing.assert_array_equal(qg.h[g.n_nodes : g.n_nodes + n_s], tail)
