"""``probe-bench reach``: the planner's reach over a corpus of generated parts (docs/reach.md).

For every part of the reach corpus (:mod:`probe_tools.parts`, one part per family, seeded)
and the bundled parts, with the planner's default settings (or a variant), it builds the
graph (cold, then reloaded from its cache), plans the same seeded Haar-uniform start/goal
pairs and reports, per part and overall:

- the solve rate, and the failure kinds of the pairs without a plan;
- the *necessary condition*: start and goal each admit an eligible grasp, decided by brute
  force over every assignment of three distinct contacts to three probes (accessibility,
  exact cone test, force closure from the stability table) — independent of the grasp
  catalogue and the graph; a pair that fails it cannot have a plan;
- component statistics: the largest strongly connected component of the graph, and per
  pair the nodes reachable from the start layer and the nodes that can reach the goal;
- every plan re-simulated by the independent plan checker (:mod:`probe_tools.plan_check`)
  and its cost compared with plain Dijkstra on the query graph searched (optimality);
- build, reload, peak RSS and query times against the targets below.

``--variant NAME`` runs the corpus with one constraint or planner choice switched
(:data:`VARIANTS`); ``probe-bench reach --ablation`` runs them all on a smaller set and
writes the table of docs/reach.md. Relaxations of the physics are diagnostic only: they
say what limits reach, they are never planner settings.
"""

from __future__ import annotations

import contextlib
import gc
import json
import math
import os
import tempfile
import time
from collections import Counter
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import breadth_first_order, connected_components
from scipy.spatial.transform import Rotation

from probe_common import cones
from probe_common.probes import ProbeSet, default_probe_set, load_probe_set
from probe_planner.analysis.layouts import DEFAULT_LAYOUT, candidate_layouts, probe_set_with_axes
from probe_planner.analysis.reach import haar_pairs, measure_reach
from probe_planner.core import accessibility, stability_tables
from probe_planner.core import contacts as contacts_mod
from probe_planner.core.errors import PlannerError
from probe_planner.core.mesh import ObjectModel
from probe_planner.core.objects import bundled_object_names, load_bundled
from probe_planner.core.params import PlannerParams
from probe_planner.core.plan import plan_to_json
from probe_planner.core.planner import Planner
from probe_planner.core.request import PlanRequest
from probe_planner.core.search import dijkstra_reference
from probe_tools import parts as parts_mod
from probe_tools.bench_report import (
    fmt,
    fmt_int,
    json_default,
    machine_info,
    machine_md,
    md_table,
    pass_miss,
    pyplot,
    reset_peak_rss,
    rss_peak_bytes,
    write_doc_section,
)
from probe_tools.plan_check import PlanCheckError, check_plan
from probe_tools.reach_oracle import DenseOracle

Progress = Callable[[str], None]

# Targets of the reach benchmark (printed with PASS/MISS; never asserted by tests).
TARGET_SOLVED_OF_NECESSARY = 0.95
TARGET_SOLVED = 0.80
TARGET_LPART = 0.90
TARGET_QUERY_P50_S = 0.100
TARGET_QUERY_P95_S = 1.0
TARGET_BUILD_S = 60.0
TARGET_RELOAD_S = 2.0
TARGET_RSS_BYTES = 2 * 1024**3
#: Every family, the corpus, and the pairs the dense oracle calls possible.
TARGET_FAMILY = 0.70
TARGET_CORPUS = 0.90
TARGET_SOLVED_OF_ORACLE = 0.98

#: Parts of the quick mode (the test suite's smoke run) and of the ablation study.
QUICK_PARTS = ("block", "gear", "lpart")
ABLATION_PARTS = (
    "block", "l_profile", "channel", "thin_plate", "gear", "shaft", "wedge", "sensor_package",
    "bracket", "lpart",
)  # fmt: skip


@dataclass(frozen=True)
class Variant:
    """One switch of the ablation study.

    Attributes
    ----------
    name, description : str
    params : dict
        ``PlannerParams`` fields changed.
    layout : str or None
        A candidate layout name (:mod:`probe_planner.analysis.layouts`) instead of the default.
    planner : dict
        ``Planner`` keyword arguments changed (``connect_k``, ``connect_k_retry``).
    relax : str or None
        A diagnostic relaxation of the geometry (see :func:`relaxed`): not a planner setting.
    """

    name: str
    description: str
    params: dict = field(default_factory=dict)
    layout: str | None = None
    planner: dict = field(default_factory=dict)
    relax: str | None = None


VARIANTS: tuple[Variant, ...] = (
    Variant("default", "shipped settings"),
    Variant("no-margin", "access margin Δφ → 0 (relaxed)", params={"margin": 1e-9}),
    Variant("friction-2", "friction μ = 2 instead of 0.5 (relaxed)", params={"mu": 2.0}),
    Variant("no-adhesion", "no pull-off on detach (the paper's no-adhesion graphs)",
            params={"adhesion": False}),
    Variant("no-cone-collisions", "probe–probe collisions ignored (relaxed)",
            relax="no-cone-collisions"),
    Variant("no-rotation-limits", "accessibility and cones checked at rotation ends only "
            "(relaxed)", relax="no-rotation-limits"),
    Variant("n_c-22", "22 contacts instead of 44", params={"n_contacts": 22}),
    Variant("n_c-88", "88 contacts instead of 44", params={"n_contacts": 88}),
    Variant("pyramid-8", "friction cones as inscribed 8-sided pyramids (still conservative)",
            params={"pyramid_sides": 8}),
    Variant("paper-sampling", "the paper's sampling: N = 4 × θ_samp = 30°, the 120° ball "
            "(39 % of SO(3))", params={"generations": 4, "theta_samp": math.pi / 6}),
    Variant("theta-30", "θ_samp = 30°, N = 6 (to π; the default before the CAD-pose study)",
            params={"generations": 6, "theta_samp": math.pi / 6}),
    Variant("N-6", "N = 6 at 22.5°: the 135° ball (52 % of SO(3))", params={"generations": 6}),
    Variant("ico", "icosampling (to π)", params={"sampling": "ico"}),
    Variant("join-12", "start and goal joined to 12 samples, no wider retry",
            planner={"connect_k_retry": 0}),
    Variant("join-40", "start and goal joined to 40 samples at once", planner={"connect_k": 40}),
    Variant("no-refine", "no local refinement of the join on the retry (patch_k = 0)",
            planner={"patch_k": 0}),
    Variant("fixed-contacts", "n_c contacts at 0.10 R always: no denser set for a split "
            "graph or one with holes", planner={"adaptive_contacts": False}),
    Variant("no-rim-contacts", "every region keeps the full edge clearance (no contacts on "
            "rims and faces narrower than twice the clearance)", relax="no-rim-contacts"),
    *(
        Variant(f"layout-{c.name}", f"layout {c.name}: {c.description}", layout=c.name)
        for c in candidate_layouts()
        if c.name != DEFAULT_LAYOUT
    ),
)  # fmt: skip


def variant(name: str) -> Variant:
    """The variant called ``name`` (ValueError listing the known ones otherwise)."""
    for v in VARIANTS:
        if v.name == name:
            return v
    raise ValueError(f"unknown variant {name!r}; variants: {', '.join(v.name for v in VARIANTS)}")


@contextlib.contextmanager
def relaxed(kind: str | None) -> Iterator[None]:
    """Switch off one geometric constraint of the planner core while the block runs.

    Diagnostic only (the ablation study): the functions are swapped in their modules and
    restored on exit; graphs built under a relaxation must not be cached.

    - ``"no-cone-collisions"``: cones never meet, statically or along rotations;
    - ``"no-rotation-limits"``: accessibility and cone separation are checked at the two
      ends of a rotation only;
    - ``"no-rim-contacts"``: the contact sampler's narrow regions keep the full edge
      clearance (the sampler before rims and narrow faces got their own).
    """
    if kind is None:
        yield
        return
    saved = {}

    def swap(module, name, func):
        saved[(module, name)] = getattr(module, name)
        setattr(module, name, func)

    if kind == "no-cone-collisions":
        swap(cones, "cones_intersect", lambda d, *a, **k: np.zeros(np.shape(d)[:-1], bool))
        swap(
            cones,
            "cones_apart_along_rotation",
            lambda d0, *a, **k: np.ones(np.shape(d0)[:-1], bool),
        )
    elif kind == "no-rotation-limits":
        along = accessibility.accessible_along_rotation
        apart = cones.cones_apart_along_rotation

        def ends_accessible(R0, axis_world, angle, axes_world, normals, phi_l):
            zero = along(R0, axis_world, np.zeros_like(angle), axes_world, normals, phi_l)
            R1 = Rotation.from_rotvec(axis_world * angle[:, None]).as_matrix() @ R0
            one = along(R1, axis_world, np.zeros_like(angle), axes_world, normals, phi_l)
            return zero & one

        def ends_apart(d0, u, angle, *rest):
            angle = np.broadcast_to(np.asarray(angle, dtype=float), np.shape(d0)[:-1])
            d1 = Rotation.from_rotvec(np.asarray(u) * angle[..., None]).apply(d0)
            zero = np.zeros_like(angle)
            return apart(d0, u, zero, *rest) & apart(d1, u, zero, *rest)

        swap(accessibility, "accessible_along_rotation", ends_accessible)
        swap(cones, "cones_apart_along_rotation", ends_apart)
    elif kind == "no-rim-contacts":
        swap(contacts_mod, "region_clearance", lambda regions, r, clearance: clearance)
    else:
        raise ValueError(f"unknown relaxation {kind!r}")
    try:
        yield
    finally:
        for (module, name), func in saved.items():
            setattr(module, name, func)


def graspable_brute_force(planner: Planner, quat: np.ndarray) -> bool:
    """Whether any assignment of three distinct contacts to three probes is eligible.

    Enumerates every idle probe and every ordered triple of contacts accessible to the
    three others (eq. 2 evaluated directly), keeps those whose three cone pairs are apart
    (exact closed-form test) and whose contact triple is force closure (the stability
    table). Independent of the grasp catalogue and of the graph.
    """
    cell = planner.cell
    R = Rotation.from_quat(quat).as_matrix()
    axes_object = cell.axes_world @ R  # (4, 3): Rᵀ a_k per row
    margin = axes_object @ cell.normals_object.T - np.sin(cell.phi_l)[:, None]
    acc = [np.flatnonzero(margin[k] >= 0.0) for k in range(4)]
    points_world = cell.points_object @ R.T
    half = cell.collision_half_angles
    for idle in range(4):
        active = [k for k in range(4) if k != idle]
        if any(len(acc[k]) == 0 for k in active):
            continue
        grids = np.meshgrid(*(acc[k] for k in active), indexing="ij")
        c = np.stack([g.ravel() for g in grids], axis=1)  # (m, 3) contact indices
        c = c[(c[:, 0] != c[:, 1]) & (c[:, 0] != c[:, 2]) & (c[:, 1] != c[:, 2])]
        if len(c) == 0:
            continue
        s = np.sort(c, axis=1)
        fc = cell.stability.is_fc[stability_tables.triple_index(s[:, 0], s[:, 1], s[:, 2])]
        c = c[fc]
        ok = np.ones(len(c), dtype=bool)
        for u, v in ((0, 1), (0, 2), (1, 2)):
            ka, kb = active[u], active[v]
            d = points_world[c[:, v]] - points_world[c[:, u]]
            ok &= ~cones.cones_intersect(
                d, cell.axes_world[ka], cell.axes_world[kb], half[ka], half[kb]
            )
        if ok.any():
            return True
    return False


def scc_stats(planner: Planner) -> dict:
    """Largest strongly connected component of the graph: nodes, share, orientations."""
    g = planner.graph
    if g.n_nodes == 0:
        return {"count": 0, "largest": 0, "largest_share": 0.0, "largest_orientations": 0}
    count, labels = connected_components(g.adjacency, directed=True, connection="strong")
    sizes = np.bincount(labels)
    big = int(np.argmax(sizes))
    return {
        "count": int(count),
        "largest": int(sizes[big]),
        "largest_share": float(sizes[big] / g.n_nodes),
        "largest_orientations": len(np.unique(g.node_orient[labels == big])),
    }


def pair_components(planner: Planner, request: PlanRequest, connect_k: int | None) -> dict:
    """Nodes reachable from the start layer, and nodes from which the goal is reachable,
    in the query graph of a request (the wider join when ``connect_k`` says so)."""
    try:
        query = planner.build_query(request, connect_k=connect_k)
    except PlannerError:
        return {"start_reach": 0, "goal_reach": 0}
    q = query.graph
    n = q.adjacency.shape[0]
    forward = breadth_first_order(
        q.adjacency, int(q.sources[0]), directed=True, return_predecessors=False
    )
    # Reverse search from a virtual sink fed by every target.
    rev = sp.vstack(
        [
            sp.hstack([q.adjacency.T.tocsr(), sp.csr_matrix((n, 1))]),
            sp.csr_matrix(
                (np.ones(len(q.targets)), (np.zeros(len(q.targets)), q.targets)), shape=(1, n + 1)
            ),
        ]
    ).tocsr()
    backward = breadth_first_order(rev, n, directed=True, return_predecessors=False)
    return {"start_reach": len(forward), "goal_reach": int(len(backward) - 1)}


@dataclass(frozen=True)
class ReachConfig:
    """What ``probe-bench reach`` runs (see ``build_reach_parser``)."""

    quick: bool = False
    pairs: int = 30
    seed: int = 0
    corpus_seed: int = 0
    parts: tuple[str, ...] | None = None
    variant: str = "default"
    probes_path: Path | None = None
    check_plans: bool = True
    components: bool = True
    cache_dir: Path | None = None
    home_pairs: int = 10
    oracle: bool = True


def _family(name: str) -> str:
    """The family of a corpus part's name (``gear-s1`` → ``gear``), or the name itself."""
    return name.split("-s")[0]


def _objects(cfg: ReachConfig, workdir: Path) -> list[tuple[str, str, ObjectModel]]:
    """(name, source, object) for the configured parts: corpus families, then bundled."""
    families = parts_mod.family_names()
    bundled = bundled_object_names()
    if cfg.parts is not None:
        wanted = list(cfg.parts)
    elif cfg.quick:
        wanted = list(QUICK_PARTS)
    else:
        wanted = [*families, *bundled]
    unknown = [w for w in wanted if w not in families and w not in bundled]
    if unknown:
        raise ValueError(
            f"unknown part(s) {', '.join(unknown)}; families: {', '.join(families)}; "
            f"bundled: {', '.join(bundled)}"
        )
    out = []
    for name in wanted:
        if name in bundled:
            out.append((name, "bundled", load_bundled(name)))
        else:
            part = parts_mod.make_part(name, cfg.corpus_seed)
            out.append((part.name, "corpus", parts_mod.part_object(part, workdir)))
    return out


def _params_and_probes(cfg: ReachConfig) -> tuple[PlannerParams, ProbeSet, Variant]:
    v = variant(cfg.variant)
    base = PlannerParams()
    if cfg.quick:
        base = base.with_(n_contacts=24)
    params = base.with_(**v.params)
    probes = load_probe_set(cfg.probes_path) if cfg.probes_path else default_probe_set()
    if v.layout is not None:
        cand = {c.name: c for c in candidate_layouts()}[v.layout]
        probes = probe_set_with_axes(probes, cand.axes_world)
    return params, probes, v


def _checked(plan) -> tuple[bool, str]:
    """The independent plan checker's verdict on a plan: (valid, why not)."""
    try:
        check_plan(json.loads(plan_to_json(plan)))
    except PlanCheckError as exc:
        return False, str(exc)
    return True, ""


def run_part(
    name: str,
    source: str,
    obj: ObjectModel,
    params: PlannerParams,
    probes: ProbeSet,
    v: Variant,
    pairs: np.ndarray,
    cfg: ReachConfig,
    progress: Progress,
) -> dict:
    """Build, reload, plan every pair and check it, for one part."""
    if cfg.cache_dir is not None:
        Path(cfg.cache_dir).mkdir(parents=True, exist_ok=True)
    cache = None if v.relax else Path(tempfile.mkdtemp(prefix="probe-reach-", dir=cfg.cache_dir))
    gc.collect()
    peak_reset = reset_peak_rss()
    with relaxed(v.relax):
        t0, c0 = time.perf_counter(), time.process_time()
        planner = Planner(obj, probes, params, cache_dir=cache, **v.planner)
        build_s, build_cpu = time.perf_counter() - t0, time.process_time() - c0
        peak = rss_peak_bytes()
        reload_s = float("nan")
        if cache is not None:
            del planner
            gc.collect()
            t0 = time.perf_counter()
            planner = Planner(obj, probes, params, cache_dir=cache, **v.planner)
            reload_s = time.perf_counter() - t0
        st = planner.graph.stats
        progress(
            f"{name}: {planner.contacts.n} contacts, {st.nodes} nodes, "
            f"{st.rotation_edges} rotation + {st.gait_edges} gait edges; build {build_s:.1f} s"
            + ("" if math.isnan(reload_s) else f", reload {reload_s:.2f} s")
        )
        scc = scc_stats(planner)
        oracle = DenseOracle(obj, probes, params, planner.contacts) if cfg.oracle else None
        oracle_rng = np.random.default_rng(0)
        reach = measure_reach(planner, pairs, keep_plans=True)
        records = []
        for i, o in enumerate(reach.outcomes):
            rec = {
                "start": list(o.start),
                "goal": list(o.goal),
                "kind": o.kind,
                "message": o.message,
                "cost": o.cost,
                "time_s": o.time_s,
                "cpu_s": o.cpu_s,
                "start_graspable": o.start_graspable,
                "goal_graspable": o.goal_graspable,
                "bf_start": graspable_brute_force(planner, np.asarray(o.start)),
                "bf_goal": graspable_brute_force(planner, np.asarray(o.goal)),
                "plan_valid": None,
                "plan_error": "",
                "optimal": None,
                "steps": None,
            }
            if oracle is not None:
                rec["oracle_start"] = oracle.graspable(np.asarray(o.start), oracle_rng)
                rec["oracle_goal"] = oracle.graspable(np.asarray(o.goal), oracle_rng)
            connect_k = o.plan.stats.get("connect_k") if o.plan is not None else None
            if cfg.components:
                request = PlanRequest(o.start, o.goal)
                rec.update(pair_components(planner, request, connect_k))
            if o.plan is not None:
                rec["steps"] = len(o.plan.steps)
                if cfg.check_plans:
                    rec["plan_valid"], rec["plan_error"] = _checked(o.plan)
                query = planner.build_query(PlanRequest(o.start, o.goal), connect_k=connect_k)
                best, _ = dijkstra_reference(query.graph)
                rec["optimal"] = bool(abs(best - o.plan.stats["search_cost"]) <= 1e-9)
            records.append(rec)
            progress(
                f"{name} pair {i + 1}/{len(pairs)}: {o.kind}"
                + (f", cost {o.cost:.3f} rad" if o.solved else "")
                + ("" if rec["plan_valid"] in (None, True) else " — PLAN INVALID")
            )
        home = _home_records(planner, pairs[: cfg.home_pairs, 1], cfg, name, progress)
        del planner
        if oracle is not None:
            t_o = _oracle_totals(records, [r["kind"] == "SOLVED" for r in records])
            progress(
                f"{name}: dense oracle over {len(oracle.points)} contacts: "
                f"{t_o['oracle_possible']}/{len(records)} pairs possible"
            )
    gc.collect()
    return {
        "name": name,
        "source": source,
        "extent": [float(x) for x in obj.extent],
        "faces": len(obj.faces),
        "contacts": st.contacts,
        "family": _family(name) if source == "corpus" else name,
        "oracle_contacts": None if oracle is None else len(oracle.points),
        "graph": {
            "nodes": st.nodes,
            "rotation_edges": st.rotation_edges,
            "gait_edges": st.gait_edges,
            "orientations": st.orientations,
        },
        "build_s": build_s,
        "build_cpu_s": build_cpu,
        "reload_s": reload_s,
        "peak_rss_bytes": peak if peak_reset else None,
        "scc": scc,
        "pairs": records,
        "home": home,
    }


#: The part's own (CAD) frame: where a part drawn axis-aligned sits when nobody turned it.
HOME = (0.0, 0.0, 0.0, 1.0)


def _home_records(planner, goals: np.ndarray, cfg: ReachConfig, name: str, progress) -> list:
    """Pairs that start at the part's CAD pose (the identity) and end at Haar goals.

    Haar pairs almost never start near the identity, yet it is where a part drawn in CAD
    starts when nobody turned it, and where axis-aligned faces face the probes square on:
    the orientations least like a random one. Every plan is checked like the others'.
    """
    pairs = np.array([[HOME, tuple(g)] for g in goals], dtype=float).reshape(-1, 2, 4)
    reach = measure_reach(planner, pairs, keep_plans=True)
    out = []
    for o in reach.outcomes:
        valid, error = None, ""
        if o.plan is not None and cfg.check_plans:
            valid, error = _checked(o.plan)
        out.append(
            {
                "goal": list(o.goal),
                "kind": o.kind,
                "cost": o.cost,
                "start_graspable": o.start_graspable,
                "goal_graspable": o.goal_graspable,
                "plan_valid": valid,
                "plan_error": error,
            }
        )
    solved = sum(r["kind"] == "SOLVED" for r in out)
    progress(f"{name}: {solved}/{len(out)} planned from the CAD pose (identity start)")
    return out


def run_reach(cfg: ReachConfig, progress: Progress) -> dict:
    """Every part of the configuration; returns all figures (JSON-serialisable)."""
    params, probes, v = _params_and_probes(cfg)
    pairs = haar_pairs(cfg.pairs, np.random.default_rng(cfg.seed))
    info = machine_info()
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="probe-reach-parts-") as workdir:
        objects = _objects(cfg, Path(workdir))
        progress(
            f"reach: {len(objects)} parts × {cfg.pairs} pairs, variant {v.name!r} "
            f"({v.description}), layout {v.layout or DEFAULT_LAYOUT}"
        )
        results = [
            run_part(name, source, obj, params, probes, v, pairs, cfg, progress)
            for name, source, obj in objects
        ]
    info["loadavg_end"] = tuple(round(x, 2) for x in os.getloadavg())
    return {
        "config": {
            "quick": cfg.quick,
            "pairs": cfg.pairs,
            "seed": cfg.seed,
            "corpus_seed": cfg.corpus_seed,
            "variant": v.name,
            "variant_description": v.description,
            "layout": v.layout or (str(cfg.probes_path) if cfg.probes_path else DEFAULT_LAYOUT),
            "params": params.to_dict(),
        },
        "machine": info,
        "parts": results,
        "elapsed_s": time.perf_counter() - t0,
    }


def totals(parts: Sequence[dict]) -> dict:
    """Overall counts and rates over the parts' pairs."""
    recs = [r for p in parts for r in p["pairs"]]
    solved = [r["kind"] == "SOLVED" for r in recs]
    nec = [r["start_graspable"] and r["goal_graspable"] for r in recs]
    times = [r["time_s"] for r in recs]
    cpu = [r.get("cpu_s", float("nan")) for r in recs]
    return {
        "pairs": len(recs),
        "solved": int(sum(solved)),
        "necessary": int(sum(nec)),
        "solved_necessary": int(sum(s and n for s, n in zip(solved, nec, strict=True))),
        "bf_disagree": int(
            sum(
                (r["bf_start"] != r["start_graspable"]) or (r["bf_goal"] != r["goal_graspable"])
                for r in recs
            )
        ),
        **_oracle_totals(recs, solved),
        "plans_checked": int(sum(r["plan_valid"] is not None for r in recs)),
        "plans_valid": int(sum(r["plan_valid"] is True for r in recs)),
        "optimal_checked": int(sum(r["optimal"] is not None for r in recs)),
        "optimal": int(sum(r["optimal"] is True for r in recs)),
        "kinds": dict(Counter(r["kind"] for r in recs)),
        "query_p50_s": float(np.percentile(times, 50)) if times else float("nan"),
        "query_p95_s": float(np.percentile(times, 95)) if times else float("nan"),
        "query_cpu_p50_s": float(np.percentile(cpu, 50)) if cpu else float("nan"),
        **_home_totals([r for p in parts for r in p.get("home", [])]),
    }


def _oracle_totals(recs: Sequence[dict], solved: Sequence[bool]) -> dict:
    """Pairs the dense oracle decided, called possible (both ends graspable; undecided
    ends count as possible) and how many of those got a plan."""
    checked = ["oracle_start" in r for r in recs]
    possible = [
        c and r["oracle_start"] is not False and r["oracle_goal"] is not False
        for c, r in zip(checked, recs, strict=True)
    ]
    undecided = [
        c and (r["oracle_start"] is None or r["oracle_goal"] is None)
        for c, r in zip(checked, recs, strict=True)
    ]
    return {
        "oracle_checked": int(sum(checked)),
        "oracle_possible": int(sum(possible)),
        "oracle_undecided": int(sum(undecided)),
        "solved_oracle": int(sum(s and p for s, p in zip(solved, possible, strict=True))),
    }


def _home_totals(recs: Sequence[dict]) -> dict:
    nec = [r["start_graspable"] and r["goal_graspable"] for r in recs]
    solved = [r["kind"] == "SOLVED" for r in recs]
    return {
        "home_pairs": len(recs),
        "home_solved": int(sum(solved)),
        "home_necessary": int(sum(nec)),
        "home_solved_necessary": int(sum(a and b for a, b in zip(solved, nec, strict=True))),
        "home_plans_valid": int(sum(r["plan_valid"] is True for r in recs)),
        "home_plans_checked": int(sum(r["plan_valid"] is not None for r in recs)),
    }


def _rate(a: int, b: int) -> str:
    return "–" if b == 0 else f"{a}/{b} ({100.0 * a / b:.0f} %)"


def format_reach(res: dict) -> str:
    """Markdown: the per-part table, the totals and the targets with PASS/MISS."""
    cfg = res["config"]
    parts = res["parts"]
    rows = []
    for p in parts:
        t = totals([p])
        kinds = ", ".join(
            f"{k} {n}" for k, n in sorted(t["kinds"].items(), key=lambda kv: -kv[1])
            if k != "SOLVED"
        )  # fmt: skip
        recs = p["pairs"]
        start_reach = [r["start_reach"] for r in recs if "start_reach" in r]
        goal_reach = [r["goal_reach"] for r in recs if "goal_reach" in r]
        rows.append(
            (
                p["name"],
                " × ".join(f"{x:.0f}" for x in p["extent"]),
                str(p["contacts"]),
                fmt_int(p["graph"]["nodes"]),
                f"{100 * p['scc']['largest_share']:.0f} %",
                _rate(t["solved"], t["pairs"]),
                _rate(t["necessary"], t["pairs"]),
                _rate(t["solved_necessary"], t["necessary"]),
                _rate(t["oracle_possible"], t["oracle_checked"]),
                _rate(t["solved_oracle"], t["oracle_possible"]),
                kinds or "–",
                fmt_int(np.median(start_reach)) if start_reach else "–",
                fmt_int(np.median(goal_reach)) if goal_reach else "–",
                f"{p['build_s']:.1f} ({p.get('build_cpu_s', float('nan')):.1f})",
                fmt(p["reload_s"], 2),
                "–" if p["peak_rss_bytes"] is None else f"{p['peak_rss_bytes'] / 2**20:.0f}",
                f"{1e3 * t['query_p50_s']:.0f} / {1e3 * t['query_p95_s']:.0f}",
                f"{1e3 * t['query_cpu_p50_s']:.0f}",
                _rate(t["home_solved"], t["home_pairs"]),
            )
        )
    table = md_table(
        (
            "part", "extent [µm]", "n_c", "nodes", "largest SCC", "solved", "necessary",
            "solved of necessary", "oracle: possible", "solved of possible", "failures",
            "start reach (median nodes)",
            "goal reach (median nodes)", "build [s] (CPU)", "reload [s]", "peak RSS [MiB]",
            "query p50 / p95 [ms]", "query CPU p50 [ms]", "from the CAD pose",
        ),
        rows,
    )  # fmt: skip
    t = totals(parts)
    corpus = [p for p in parts if p["source"] == "corpus"]
    lpart = [p for p in parts if p["name"] == "lpart"]
    worst_build = max((p["build_s"] for p in parts), default=float("nan"))
    worst_reload = max((p["reload_s"] for p in parts), default=float("nan"))
    rss = [p["peak_rss_bytes"] for p in parts if p["peak_rss_bytes"] is not None]
    per_part_p50 = [totals([p])["query_p50_s"] for p in parts]
    per_part_p95 = [totals([p])["query_p95_s"] for p in parts]
    per_part_cpu = [totals([p])["query_cpu_p50_s"] for p in parts]
    tc = totals(corpus) if corpus else None
    thin_names = {*parts_mod.THIN_FAMILIES, *parts_mod.OPEN_FAMILIES}
    thin_rows = [
        (row[0], row[1], row[5], row[8], row[9], row[10])
        for row, p in zip(rows, parts, strict=True)
        if p.get("family", _family(p["name"])) in thin_names
    ]
    thin_table = (
        md_table(
            (
                "thin / slender / scanned part",
                "extent [µm]",
                "solved",
                "oracle: possible",
                "solved of possible",
                "failures",
            ),
            thin_rows,
        )
        if thin_rows
        else ""
    )
    lines = [
        f"Pairs: {cfg['pairs']} Haar-uniform start/goal pairs (seed {cfg['seed']}), the same "
        f"on every part; corpus seed {cfg['corpus_seed']}; variant `{cfg['variant']}` "
        f"({cfg['variant_description']}); layout `{cfg['layout']}`; "
        f"N = {cfg['params']['generations']}, θ_samp = "
        f"{math.degrees(cfg['params']['theta_samp']):.1f}°, n_c = {cfg['params']['n_contacts']}, "
        f"adhesion {'on' if cfg['params']['adhesion'] else 'off'}. "
        f"Whole run {res['elapsed_s'] / 60:.1f} min.",
        "",
        table,
        "",
        *(
            [
                "Thin, slender and scanned parts (the same pairs; the oracle is the dense "
                "contact-independent one, docs/reach.md):",
                "",
                thin_table,
                "",
            ]
            if thin_table
            else []
        ),
        "| target | measured | |",
        "|---|---|---|",
    ]

    def target(label, measured, ok):
        lines.append(f"| {label} | {measured} | {pass_miss(ok)} |")

    nec_rate = t["solved_necessary"] / t["necessary"] if t["necessary"] else float("nan")
    if tc is not None:
        c_nec = tc["solved_necessary"] / tc["necessary"] if tc["necessary"] else float("nan")
        target(
            "corpus: ≥ 95 % of the pairs meeting the necessary condition get a plan",
            _rate(tc["solved_necessary"], tc["necessary"]),
            c_nec >= TARGET_SOLVED_OF_NECESSARY,
        )
        target(
            "corpus: ≥ 80 % of all pairs get a plan",
            _rate(tc["solved"], tc["pairs"]),
            tc["solved"] >= TARGET_SOLVED * tc["pairs"],
        )
    if corpus:
        worst = min(corpus, key=lambda p: totals([p])["solved"] / max(1, totals([p])["pairs"]))
        tw = totals([worst])
        target(
            "every family ≥ 70 % of all pairs",
            f"worst {worst['name']} {_rate(tw['solved'], tw['pairs'])}",
            tw["solved"] >= TARGET_FAMILY * tw["pairs"],
        )
        target(
            "corpus ≥ 90 % of all pairs",
            _rate(tc["solved"], tc["pairs"]),
            tc["solved"] >= TARGET_CORPUS * tc["pairs"],
        )
    if t["oracle_checked"]:
        target(
            "≥ 98 % of the pairs the dense oracle calls possible get a plan",
            _rate(t["solved_oracle"], t["oracle_possible"])
            + (f" ({t['oracle_undecided']} undecided, counted possible)"
               if t["oracle_undecided"] else ""),
            t["solved_oracle"] >= TARGET_SOLVED_OF_ORACLE * t["oracle_possible"],
        )  # fmt: skip
    target(
        "all parts: ≥ 95 % of the pairs meeting the necessary condition get a plan",
        _rate(t["solved_necessary"], t["necessary"]),
        nec_rate >= TARGET_SOLVED_OF_NECESSARY,
    )
    if lpart:
        tl = totals(lpart)
        target(
            "bundled lpart ≥ 90 %",
            _rate(tl["solved"], tl["pairs"]),
            tl["solved"] >= TARGET_LPART * tl["pairs"],
        )
    if t["home_pairs"]:
        h_nec = t["home_solved_necessary"] / t["home_necessary"] if t["home_necessary"] else 1.0
        target(
            "from the CAD pose (start = identity; ours, not the issue's): ≥ 95 % of the pairs "
            "meeting the necessary condition get a plan",
            _rate(t["home_solved_necessary"], t["home_necessary"]),
            h_nec >= TARGET_SOLVED_OF_NECESSARY,
        )
    checked = t["plans_checked"] + t["home_plans_checked"]
    if checked == 0 and t["solved"] + t["home_solved"] > 0:
        lines.append(
            "| 100 % of plans valid under the plan checker | not checked (--no-check) | – |"
        )
    else:
        target(
            "100 % of plans valid under the plan checker",
            _rate(
                t["plans_valid"] + t["home_plans_valid"],
                t["plans_checked"] + t["home_plans_checked"],
            ),
            t["plans_valid"] == t["plans_checked"] == t["solved"]
            and t["home_plans_valid"] == t["home_plans_checked"] == t["home_solved"],
        )
    target(
        "costs optimal on the graph searched (A* = Dijkstra)",
        _rate(t["optimal"], t["optimal_checked"]),
        t["optimal"] == t["optimal_checked"],
    )
    target(
        "query p50 ≤ 100 ms on every part",
        f"worst part {1e3 * max(per_part_p50):.0f} ms wall "
        f"(CPU {1e3 * max(per_part_cpu):.0f} ms; load average at the end "
        f"{res['machine'].get('loadavg_end', '?')} on {res['machine'].get('cpus', '?')} CPUs)",
        max(per_part_p50) <= TARGET_QUERY_P50_S,
    )
    target(
        "query p95 ≤ 1 s on every part",
        f"worst part {1e3 * max(per_part_p95):.0f} ms",
        max(per_part_p95) <= TARGET_QUERY_P95_S,
    )
    worst_build_cpu = max((p.get("build_cpu_s", float("nan")) for p in parts), default=float("nan"))
    target(
        "cold build ≤ 60 s",
        f"worst part {worst_build:.1f} s wall (CPU {worst_build_cpu:.1f} s)",
        worst_build <= TARGET_BUILD_S,
    )
    if not math.isnan(worst_reload):
        target(
            "cached reload ≤ 2 s",
            f"worst part {worst_reload:.2f} s",
            worst_reload <= TARGET_RELOAD_S,
        )
    if rss:
        target(
            "peak RSS ≤ 2 GiB",
            f"worst part {max(rss) / 2**20:.0f} MiB",
            max(rss) <= TARGET_RSS_BYTES,
        )
    lines += [
        "",
        f"Necessary condition by brute force over the contact set agrees with the planner's "
        f"eligibility on {t['pairs'] - t['bf_disagree']} of {t['pairs']} pairs (both ends).",
        "Failure kinds over all parts: "
        + (", ".join(f"{k} {n}" for k, n in sorted(t["kinds"].items()) if k != "SOLVED") or "none")
        + ".",
    ]
    return "\n".join(lines)


def plot_reach(res: dict, img_dir: Path, name: str = "bench-reach.png") -> Path:
    """Per part: solved share and necessary-condition share of the pairs (bars)."""
    plt = pyplot()
    parts = res["parts"]
    labels = [p["name"] for p in parts]
    solved, nec = [], []
    for p in parts:
        t = totals([p])
        solved.append(100.0 * t["solved"] / t["pairs"])
        nec.append(100.0 * t["necessary"] / t["pairs"])
    y = np.arange(len(parts))
    fig, ax = plt.subplots(figsize=(7.5, 0.32 * len(parts) + 1.4))
    ax.barh(y + 0.2, nec, height=0.4, color="#c8d3e6", label="a grasp at start and goal")
    ax.barh(y - 0.2, solved, height=0.4, color="#2f5d9e", label="planned")
    ax.set_yticks(y, labels, fontsize=8)
    ax.invert_yaxis()
    ax.set_xlim(0, 100)
    ax.set_xlabel("share of the pairs [%]")
    ax.axvline(80, color="#999", lw=0.8, ls="--")
    cfg = res["config"]
    ax.set_title(
        f"Reach: {cfg['pairs']} Haar pairs per part, layout {cfg['layout']}, "
        f"variant {cfg['variant']}",
        fontsize=9,
    )
    ax.legend(fontsize=8, loc="lower right")
    fig.tight_layout()
    img_dir.mkdir(parents=True, exist_ok=True)
    path = img_dir / name
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def run_ablation(cfg: ReachConfig, names: Sequence[str] | None, progress: Progress) -> dict:
    """Every variant (or ``names``) on the ablation parts; per-variant totals."""
    rows = []
    for v in VARIANTS:
        if names is not None and v.name not in names:
            continue
        vcfg = ReachConfig(
            quick=cfg.quick,
            pairs=cfg.pairs,
            seed=cfg.seed,
            corpus_seed=cfg.corpus_seed,
            parts=cfg.parts or ABLATION_PARTS,
            variant=v.name,
            probes_path=cfg.probes_path,
            check_plans=cfg.check_plans,
            components=False,
            cache_dir=cfg.cache_dir,
            home_pairs=cfg.home_pairs,
            oracle=False,
        )
        res = run_reach(vcfg, progress)
        rows.append(
            {
                "variant": v.name,
                "description": v.description,
                "totals": totals(res["parts"]),
                "nodes_median": float(np.median([p["graph"]["nodes"] for p in res["parts"]])),
                "build_median_s": float(np.median([p["build_s"] for p in res["parts"]])),
                "per_part": {p["name"]: totals([p]) for p in res["parts"]},
            }
        )
        t = rows[-1]["totals"]
        progress(f"variant {v.name}: {t['solved']}/{t['pairs']} planned")
    return {"rows": rows, "pairs": cfg.pairs, "parts": list(cfg.parts or ABLATION_PARTS)}


def format_ablation(res: dict) -> str:
    rows = []
    base = next((r for r in res["rows"] if r["variant"] == "default"), None)
    for r in res["rows"]:
        t = r["totals"]
        delta = ""
        if base is not None:
            delta = f"{t['solved'] - base['totals']['solved']:+d}"
        rows.append(
            (
                f"`{r['variant']}`",
                r["description"],
                _rate(t["solved"], t["pairs"]),
                delta,
                _rate(t["necessary"], t["pairs"]),
                _rate(t["solved_necessary"], t["necessary"]),
                _rate(t.get("home_solved", 0), t.get("home_pairs", 0)),
                fmt_int(r["nodes_median"]),
                f"{r['build_median_s']:.1f}",
                _rate(t["plans_valid"], t["plans_checked"]),
            )
        )
    table = md_table(
        (
            "variant", "what changes", "solved", "Δ vs default", "necessary",
            "solved of necessary", "from the CAD pose", "nodes (median)", "build [s] (median)",
            "plans valid",
        ),
        rows,
    )  # fmt: skip
    return (
        f"Parts: {', '.join(res['parts'])}; {res['pairs']} Haar pairs per part (seed 0).\n\n"
        + table
    )


def add_reach_arguments(p) -> None:
    """The options of ``probe-bench reach``."""
    p.add_argument(
        "--quick",
        action="store_true",
        help=f"{len(QUICK_PARTS)} parts ({', '.join(QUICK_PARTS)}), n_c = 24, 4 pairs: a smoke "
        "run; writes nothing unless --output is given",
    )
    p.add_argument("--pairs", type=int, default=None, help="pairs per part (default 30)")
    p.add_argument(
        "--home-pairs",
        type=int,
        default=None,
        help="pairs per part that start at the part's CAD pose (the identity), to the first "
        "Haar goals (default 10; 2 with --quick)",
    )
    p.add_argument("--seed", type=int, default=0, help="seed of the start/goal pairs")
    p.add_argument(
        "--corpus-seed",
        type=int,
        default=0,
        help="seed of the generated parts (0: the corpus; others: held-out variants)",
    )
    p.add_argument("--parts", default=None, help="comma-separated families / bundled names")
    p.add_argument(
        "--variant",
        default="default",
        help=f"one switch of the ablation study ({', '.join(v.name for v in VARIANTS)})",
    )
    p.add_argument(
        "--ablation",
        nargs="?",
        const="all",
        default=None,
        help="run every variant (or a comma-separated list) on the ablation parts and write "
        "the table of docs/reach.md",
    )
    p.add_argument("--probes", type=Path, default=None, help="probe layout YAML")
    p.add_argument("--no-check", action="store_true", help="skip the plan checker")
    p.add_argument(
        "--no-oracle", action="store_true", help="skip the dense contact-independent oracle"
    )
    p.add_argument("--cache-dir", type=Path, default=None, help="where temporary caches go")
    p.add_argument(
        "--output",
        type=Path,
        default=None,
        help="docs directory receiving benchmarks.md / reach.md and img/bench-reach*.png",
    )
    p.add_argument("--json", type=Path, default=None, help="write every figure as JSON")
    p.add_argument(
        "--render",
        type=Path,
        default=None,
        metavar="JSON",
        help="render the tables (and, with --output, the docs) of a run saved with --json, "
        "without planning",
    )


def main_reach(args, argv: Sequence[str], clock: Progress) -> int:
    """Run ``probe-bench reach`` from parsed arguments; exit status."""
    quick = args.quick
    cfg = ReachConfig(
        quick=quick,
        pairs=args.pairs or (4 if quick else 30),
        seed=args.seed,
        corpus_seed=args.corpus_seed,
        parts=tuple(args.parts.split(",")) if args.parts else None,
        variant=args.variant,
        probes_path=args.probes,
        check_plans=not args.no_check,
        cache_dir=args.cache_dir,
        home_pairs=args.home_pairs if args.home_pairs is not None else (2 if quick else 10),
        oracle=not args.no_oracle,
    )
    command = "probe-bench " + " ".join(argv)
    stamp = time.strftime("%Y-%m-%d %H:%M")
    if args.render is not None:
        # Figures of a saved run (--json), rendered again: no planning at all.
        res = json.loads(args.render.read_text())
        command, stamp = res.get("command", "(not recorded)"), res.get("stamp", "?")
        if "rows" in res:
            print(format_ablation(res))
            if args.output is not None:
                _write_ablation_docs(res, args.output, command, stamp, clock)
            return 0
        print(format_reach(res))
        if args.output is not None:
            _write_reach_docs(res, args.output, command, stamp, clock)
        return 0
    if args.ablation is not None:
        names = None if args.ablation == "all" else args.ablation.split(",")
        res = run_ablation(cfg, names, clock)
        res.update(command=command, stamp=stamp)
        print(format_ablation(res))
        if args.json:
            args.json.write_text(json.dumps(res, indent=1, default=json_default))
        if args.output is not None:
            _write_ablation_docs(res, args.output, command, stamp, clock)
        return 0
    res = run_reach(cfg, clock)
    res.update(command=command, stamp=stamp)
    print(format_reach(res))
    if args.json:
        args.json.write_text(json.dumps(res, indent=1, default=json_default))
    if args.output is not None:
        _write_reach_docs(res, args.output, command, stamp, clock)
    t = totals(res["parts"])
    bad = t["plans_valid"] != t["plans_checked"] or t["optimal"] != t["optimal_checked"]
    clock(f"done in {res['elapsed_s']:.1f} s" + (" — INVALID OR SUBOPTIMAL PLANS" if bad else ""))
    return 1 if bad else 0


def _write_ablation_docs(res: dict, output: Path, command: str, stamp: str, clock) -> None:
    write_doc_section(
        output / "reach.md",
        "reach-ablation",
        f"Command: `{command}` ({stamp}).\n\n{format_ablation(res)}\n",
    )
    clock(f"wrote {output / 'reach.md'}")


def _write_reach_docs(res: dict, output: Path, command: str, stamp: str, clock) -> None:
    cfg = res["config"]
    seed = cfg["corpus_seed"]
    name = "bench-reach.png" if seed == 0 else f"bench-reach-s{seed}.png"
    img = plot_reach(res, output / "img", name)
    section = "reach" if seed == 0 else f"reach-s{seed}"
    write_doc_section(
        output / "benchmarks.md",
        section,
        f"## Reach benchmark{' — quick mode' if cfg['quick'] else ''}"
        + ("" if seed == 0 else f", held-out corpus seed {seed}")
        + f"\n\nCommand: `{command}` ({stamp}).\n\n{machine_md(res['machine'])}\n\n"
        f"{format_reach(res)}\n\n![reach per part](img/{img.name})\n",
    )
    clock(f"wrote {output / 'benchmarks.md'} and {img}")
