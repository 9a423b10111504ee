"""``probe-bench core``: one paper-scale graph against the core's targets (PASS/MISS).

Builds one paper-scale graph (default: bracket, octasampling, 4 generations, n_c = 90, no
adhesion — at least the paper's G2 size), then reports the cold build time, the cached
reload time (a second ``Planner`` construction on the same cache directory), peak RSS,
graph sizes and memory, and the query time p50/p95 over seeded random start/goal pairs,
each against its target. Also the planner construction and the query runner the paper
benchmark shares: every query solved by our A* (:func:`probe_planner.core.search.astar`),
``scipy.sparse.csgraph.dijkstra`` and optionally networkx A*
(:mod:`probe_tools.networkx_astar`), costs compared to 1e-9 rad.
"""

from __future__ import annotations

import cProfile
import gc
import math
import os
import pstats
import shutil
import tempfile
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from probe_common.probes import default_probe_set
from probe_common.rotations import angle_between
from probe_planner.core import graph as graph_mod
from probe_planner.core.errors import NoPathError, PlannerError
from probe_planner.core.objects import load_bundled
from probe_planner.core.params import PlannerParams
from probe_planner.core.planner import Planner
from probe_planner.core.request import PlanRequest
from probe_planner.core.search import SearchWorkspace, astar, dijkstra_reference
from probe_tools.bench_report import (
    MIB,
    Progress,
    fmt_int,
    machine_info,
    md_table,
    pass_miss,
    pyplot,
    reset_peak_rss,
    rss_peak_bytes,
    summary_stats,
)
from probe_tools.networkx_astar import NetworkxAStar

#: The paper's rotation step θ_samp [rad]: the core and paper benchmarks reproduce its
#: sampling (N = 4 generations of 30°), not the product's default (PlannerParams).
PAPER_THETA_SAMP = math.pi / 6
#: The paper's graph sizes (Tables 1–2). The paper does not say whether an edge is counted
#: once or per direction; ours are directed entries of the adjacency (see the doc).
PAPER_GRAPHS = {
    "G1": {"nodes": 632_822, "rotation_edges": 2_925_440, "gait_edges": 6_755_592},
    "G2": {"nodes": 286_147, "rotation_edges": 962_559, "gait_edges": 3_191_641},
    "G3": {"nodes": 544_769, "rotation_edges": 2_065_245, "gait_edges": 4_631_734},
    "G4": {"nodes": 544_769, "rotation_edges": 2_065_245, "gait_edges": 581_524},
}


#: Costs of the three solvers must agree to this [rad].
COST_TOL = 1e-9


# Targets of the core benchmark (docs/benchmarks.md).
TARGET_BUILD_S = 7.0


TARGET_RELOAD_S = 2.0


TARGET_RSS_BYTES = 1024**3


TARGET_P50_S = 0.015


TARGET_P95_S = 0.080


#: ``Planner.plan`` p50 at most this many times the A* search's own p50 (same run, same pairs).
TARGET_PLAN_OVER_SEARCH = 2.5


def random_pairs(n: int, rng: np.random.Generator) -> np.ndarray:
    """Seeded uniform (Haar) random start/goal orientation pairs.

    Parameters
    ----------
    n : int
        Number of pairs.
    rng : numpy.random.Generator

    Returns
    -------
    ndarray, shape (n, 2, 4)
        ``[i, 0]`` start, ``[i, 1]`` goal; unit quaternions ``[x, y, z, w]``, object→world.
    """
    q = Rotation.random(2 * n, rng=rng).as_quat()
    return q.reshape(n, 2, 4)


@dataclass(frozen=True)
class BuildInfo:
    """Cost of one ``Planner`` construction.

    Attributes
    ----------
    total_s : float
        Wall time of the whole construction [s] (contacts, stability tables, graph).
    cpu_s : float
        Process CPU time over the same span [s] (≪ wall time means the machine was busy).
    graph_s : float
        Graph build, or graph-file load when ``from_cache`` [s].
    from_cache : bool
    peak_rss_bytes : int
        Peak RSS during the construction (VmHWM reset before it when ``peak_reset``).
    peak_reset : bool
    graph_bytes : int
        Memory held by the graph arrays.
    loadavg : tuple of float
        1/5/15-minute load averages right after the construction.
    """

    total_s: float
    cpu_s: float
    graph_s: float
    from_cache: bool
    peak_rss_bytes: int
    peak_reset: bool
    graph_bytes: int
    loadavg: tuple


def build_planner(
    object_name: str, params: PlannerParams, cache_dir: Path | None, progress: Progress
) -> tuple[Planner, BuildInfo]:
    """Construct a ``Planner`` with the default probe set and measure it."""
    gc.collect()
    reset = reset_peak_rss()
    t0, c0 = time.perf_counter(), time.process_time()
    planner = Planner(
        load_bundled(object_name),
        default_probe_set(),
        params,
        cache_dir=cache_dir,
        progress=lambda s: progress("  " + s),
        # The benchmarks measure the graph of the n_c they name (the paper's tables, the
        # core graph's 90), never the denser set a split graph gets (docs/objects-and-
        # contacts.md, "The contact budget").
        adaptive_contacts=False,
    )
    total, cpu = time.perf_counter() - t0, time.process_time() - c0
    stats = planner.graph.stats
    info = BuildInfo(
        total_s=total,
        cpu_s=cpu,
        graph_s=float(stats.build_time_s),
        from_cache=bool(stats.from_cache),
        peak_rss_bytes=rss_peak_bytes(),
        peak_reset=reset,
        graph_bytes=graph_mod.graph_bytes(planner.graph),
        loadavg=tuple(round(x, 2) for x in os.getloadavg()),
    )
    return planner, info


@dataclass(frozen=True)
class QueryRecord:
    """One start/goal pair on one graph.

    Costs in rad (NaN when no path), times in s (NaN when not run). ``status`` is ``OK``,
    ``NO_PATH`` or another error code of :class:`PlannerError`.
    """

    index: int
    distance: float
    status: str
    message: str
    plan_s: float
    cost_rotation: float
    cost_gait: float
    cost_total: float
    n_gaits: int
    query_build_s: float
    query_nodes: int
    query_edges: int
    ours_s: float
    ours_cost: float
    nodes_expanded: int
    passes: int
    dijkstra_s: float
    dijkstra_cost: float
    nx_s: float
    nx_cost: float
    nx_prepare_s: float
    agree: bool
    disagreement: str


def _same(a: float, b: float) -> bool:
    if math.isinf(a) or math.isinf(b) or math.isnan(a) or math.isnan(b):
        return (math.isinf(a) and math.isinf(b)) or (math.isnan(a) and math.isnan(b))
    return abs(a - b) <= COST_TOL


def run_queries(
    planner: Planner,
    pairs: np.ndarray,
    progress: Progress,
    *,
    networkx_solver: NetworkxAStar | None = None,
    label: str = "",
    profiler: cProfile.Profile | None = None,
) -> list[QueryRecord]:
    """Plan every pair, then solve its query graph with A*, Dijkstra (and networkx).

    Parameters
    ----------
    planner : Planner
    pairs : ndarray, shape (m, 2, 4)
        Start and goal quaternions ``[x, y, z, w]``.
    progress : callable(str)
    networkx_solver : NetworkxAStar or None
        Built on ``planner.graph``; None skips networkx.
    profiler : cProfile.Profile or None
        Enabled around each ``Planner.plan`` call only (not around the solver comparison).

    Returns
    -------
    list of QueryRecord
    """
    nan = float("nan")
    records = []
    dist = angle_between(pairs[:, 0], pairs[:, 1])
    # Our A* is timed as Planner.plan runs it: query graph in the planner's reusable buffers,
    # per-node search state in a reusable workspace (allocated filled here, so that no
    # query pays the first-touch page faults). The compiled kernel needs no per-edge
    # scratch: only the node state is allocated (an edge-sized one cost the benchmark
    # 2 × 8 bytes per edge of RSS that the planner never uses).
    workspace = SearchWorkspace()
    workspace.node_state(planner.graph.n_nodes)
    for i, (q_s, q_g) in enumerate(pairs):
        req = PlanRequest(start_orientation=tuple(q_s), goal_orientation=tuple(q_g))
        t0 = time.perf_counter()
        status, message = "OK", ""
        c_rot = c_gait = c_tot = nan
        n_gaits = -1
        # The solvers are compared on the query graph the plan came from: the planner's
        # wider retry join when the first search found no path.
        connect_k = max(planner.connect_k, planner.connect_k_retry)
        try:
            if profiler is not None:
                profiler.enable()
            try:
                plan = planner.plan(req)
            finally:
                if profiler is not None:
                    profiler.disable()
            connect_k = int(plan.stats["connect_k"])
            c_rot, c_gait, c_tot, n_gaits = (
                plan.cost_rotation,
                plan.cost_gait,
                plan.cost_total,
                plan.n_gaits,
            )
        except PlannerError as exc:
            status, message = exc.code, str(exc)
        plan_s = time.perf_counter() - t0

        qb_s = ours_s = dij_s = nx_s = nx_prep = nan
        ours_c = dij_c = nx_c = nan
        expanded = passes = n_q = e_q = -1
        problems = []
        t0 = time.perf_counter()
        try:
            query = planner.build_query(req, connect_k=connect_k).graph
        except NoPathError:
            query = None  # no start layer or no eligible grasp: the plan said NO_PATH too
        qb_s = time.perf_counter() - t0
        if query is not None:
            n_q, e_q = query.n_nodes, int(query.adjacency.nnz)
            t0 = time.perf_counter()
            try:
                res = astar(query, workspace=workspace)
                ours_c, expanded, passes = res.cost, res.nodes_expanded, res.passes
            except NoPathError:
                ours_c = math.inf
            ours_s = time.perf_counter() - t0
            t0 = time.perf_counter()
            try:
                dij_c, _ = dijkstra_reference(query)
            except NoPathError:
                dij_c = math.inf
            dij_s = time.perf_counter() - t0
            if networkx_solver is not None:
                nx_c, nx_s, nx_prep = networkx_solver.solve(query)
            if not _same(ours_c, dij_c):
                problems.append(f"A* {ours_c!r} vs Dijkstra {dij_c!r}")
            if networkx_solver is not None and not _same(ours_c, nx_c):
                problems.append(f"A* {ours_c!r} vs networkx {nx_c!r}")
            plan_c = c_tot if status == "OK" else math.inf
            if status in ("OK", "NO_PATH") and not _same(plan_c, ours_c):
                problems.append(f"plan {plan_c!r} vs A* {ours_c!r}")
        elif status == "OK":
            problems.append("plan succeeded but build_query found no path")
        # The explicit CSR copy the scipy reference needed goes now, not when the next
        # pair's query replaces it (it would count in the next Planner.plan's peak RSS).
        query = None
        rec = QueryRecord(
            index=i,
            distance=float(dist[i]),
            status=status,
            message=message,
            plan_s=plan_s,
            cost_rotation=c_rot,
            cost_gait=c_gait,
            cost_total=c_tot,
            n_gaits=n_gaits,
            query_build_s=qb_s,
            query_nodes=n_q,
            query_edges=e_q,
            ours_s=ours_s,
            ours_cost=ours_c,
            nodes_expanded=expanded,
            passes=passes,
            dijkstra_s=dij_s,
            dijkstra_cost=dij_c,
            nx_s=nx_s,
            nx_cost=nx_c,
            nx_prepare_s=nx_prep,
            agree=not problems,
            disagreement="; ".join(problems),
        )
        records.append(rec)
        cost_txt = f"cost {c_tot:7.3f} rad ({n_gaits} gaits)" if status == "OK" else status
        nx_txt = f", networkx {nx_s * 1e3:7.1f} ms" if networkx_solver is not None else ""
        progress(
            f"{label}pair {i + 1:2d}/{len(pairs)}: {cost_txt}; plan {plan_s * 1e3:7.1f} ms, "
            f"A* {ours_s * 1e3:6.1f} ms, Dijkstra {dij_s * 1e3:6.1f} ms{nx_txt}"
            + ("" if rec.agree else f"  COST MISMATCH: {rec.disagreement}")
        )
    return records


@dataclass(frozen=True)
class CoreConfig:
    object_name: str = "bracket"
    sampling: str = "octa"
    generations: int = 4
    n_contacts: int = 90
    adhesion: bool = False
    pairs: int = 30
    seed: int = 0
    cache_dir: Path | None = None
    keep_cache: bool = False
    networkx: bool = False
    quick: bool = False
    output: Path | None = None
    json_path: Path | None = None
    profile_path: Path | None = None


#: Functions listed in the query-path profile (by cumulative time).
PROFILE_TOP = 25


def profile_summary(profiler: cProfile.Profile, top: int = PROFILE_TOP) -> list[dict]:
    """The ``top`` functions of a profile by cumulative time, as records.

    Returns
    -------
    list of dict
        ``function`` (``module:line(name)``, paths shortened to the package), ``calls``,
        ``own_s`` (time in the function itself) and ``cumulative_s`` [s].
    """
    stats = pstats.Stats(profiler)
    rows = []
    for (path, line, name), (_, ncalls, tottime, cumtime, _) in stats.stats.items():
        short = path
        for marker in ("/probe_planner/", "/probe_common/", "/probe_tools/", "/site-packages/"):
            if marker in path:
                start = path.rfind(marker) + 1
                short = path[start + (len("site-packages/") if "site" in marker else 0) :]
                break
        rows.append(
            {
                "function": f"{short}:{line}({name})",
                "calls": int(ncalls),
                "own_s": float(tottime),
                "cumulative_s": float(cumtime),
            }
        )
    rows.sort(key=lambda r: -r["cumulative_s"])
    return rows[:top]


def run_core(cfg: CoreConfig, progress: Progress) -> dict:
    """Build, reload and query one paper-scale graph; return every measured figure."""
    params = PlannerParams(
        n_contacts=cfg.n_contacts,
        sampling=cfg.sampling,
        generations=cfg.generations,
        theta_samp=PAPER_THETA_SAMP,
        adhesion=cfg.adhesion,
    )
    machine = machine_info()
    # A fresh sub-directory makes the first construction a cold build.
    base = Path(cfg.cache_dir) if cfg.cache_dir else Path(tempfile.gettempdir())
    base.mkdir(parents=True, exist_ok=True)
    cache = Path(tempfile.mkdtemp(prefix="probe-bench-core-", dir=base))
    progress(
        f"core benchmark: {cfg.object_name}, {cfg.sampling}, N={cfg.generations}, "
        f"n_c={cfg.n_contacts}, adhesion={'on' if cfg.adhesion else 'off'}; cache {cache}"
    )
    try:
        progress("cold build (first Planner construction)")
        planner, cold = build_planner(cfg.object_name, params, cache, progress)
        stats = planner.graph.stats
        cache_files = list(cache.glob("graph-*.npz"))
        cache_bytes = sum(f.stat().st_size for f in cache_files)
        del planner
        gc.collect()
        progress("cached reload (second Planner construction, same cache_dir)")
        planner, warm = build_planner(cfg.object_name, params, cache, progress)
        if not warm.from_cache:
            progress("WARNING: the second construction did not load from the cache")
        nx_solver = None
        peak_before_nx = rss_peak_bytes()
        if cfg.networkx:
            progress("networkx: converting the graph")
            nx_solver = NetworkxAStar(planner.graph.adjacency, planner.graph.edge_src)
            progress(f"networkx: converted in {nx_solver.convert_s:.1f} s")
        # The first search of a process loads the compiled A* kernel (numba's cache, or a
        # compilation): a node pays it once, so it is timed apart from the queries.
        t0 = time.perf_counter()
        try:
            planner.plan(PlanRequest(start_orientation=(0, 0, 0, 1), goal_orientation=(0, 0, 0, 1)))
        except PlannerError:
            pass  # only the kernel load matters here
        first_query_s = time.perf_counter() - t0
        progress(f"first query (loads the A* kernel): {first_query_s:.2f} s, not counted")
        rng = np.random.default_rng(cfg.seed)
        pairs = random_pairs(cfg.pairs, rng)
        progress(f"{cfg.pairs} seeded random pairs (seed {cfg.seed})")
        profiler = cProfile.Profile() if cfg.profile_path else None
        records = run_queries(
            planner, pairs, progress, networkx_solver=nx_solver, profiler=profiler
        )
        if profiler is not None:
            Path(cfg.profile_path).parent.mkdir(parents=True, exist_ok=True)
            profiler.dump_stats(str(cfg.profile_path))
            progress(f"profile of Planner.plan written to {cfg.profile_path}")
        # VmHWM was reset before each construction: combine the spans.
        peak_planner = max(cold.peak_rss_bytes, warm.peak_rss_bytes, peak_before_nx)
        if nx_solver is None:
            peak_planner = max(peak_planner, rss_peak_bytes())
        peak_all = max(peak_planner, rss_peak_bytes())
    finally:
        if not cfg.keep_cache:
            shutil.rmtree(cache, ignore_errors=True)
    machine["loadavg_end"] = tuple(round(x, 2) for x in os.getloadavg())
    return {
        "kind": "core",
        "config": {k: (str(v) if isinstance(v, Path) else v) for k, v in asdict(cfg).items()},
        "machine": machine,
        "graph": stats.to_dict(),
        "cold": asdict(cold),
        "reload": asdict(warm),
        "cache_file_bytes": cache_bytes,
        "first_query_s": first_query_s,
        # Peak RSS of the planner itself (networkx, which is not the product, excluded).
        "peak_rss_bytes": peak_planner,
        "peak_rss_all_bytes": peak_all,
        "networkx_convert_s": nx_solver.convert_s if nx_solver else None,
        "queries": [asdict(r) for r in records],
        "profile": profile_summary(profiler) if profiler is not None else None,
    }


def format_core(res: dict) -> str:
    """Markdown report of :func:`run_core`'s result."""
    g, cold, warm, cfg = res["graph"], res["cold"], res["reload"], res["config"]
    q = res["queries"]
    g2 = PAPER_GRAPHS["G2"]
    big = all(g[k] >= g2[k] for k in ("nodes", "rotation_edges", "gait_edges"))
    plan_t = summary_stats([r["plan_s"] for r in q])
    solved = [r for r in q if r["status"] == "OK"]
    n_nopath = sum(r["status"] == "NO_PATH" for r in q)
    n_other = len(q) - len(solved) - n_nopath
    plan_ok = summary_stats([r["plan_s"] for r in solved])
    ours = summary_stats([r["ours_s"] for r in q])
    dij = summary_stats([r["dijkstra_s"] for r in q])
    qb = summary_stats([r["query_build_s"] for r in q])
    agree = all(r["agree"] for r in q)
    rss = res["peak_rss_bytes"]
    ratio = plan_t["p50"] / ours["p50"] if ours["p50"] > 0 else float("nan")
    lines = [
        f"**Graph**: {cfg['object_name']}, {cfg['sampling']}sampling, N = {cfg['generations']}, "
        f"n_c = {g['contacts']}, adhesion {'on' if cfg['adhesion'] else 'off'}: "
        f"{g['orientations']} orientations, {g['elementary_rotations']} elementary rotations, "
        f"{fmt_int(g['grasps'])} candidate grasps.",
        "",
    ]
    rows = [
        ("nodes", fmt_int(g["nodes"]), fmt_int(g2["nodes"]), pass_miss(g["nodes"] >= g2["nodes"])),
        (
            "rotation edges (directed)",
            fmt_int(g["rotation_edges"]),
            fmt_int(g2["rotation_edges"]),
            pass_miss(g["rotation_edges"] >= g2["rotation_edges"]),
        ),
        (
            "re-grasping (gait) edges (directed)",
            fmt_int(g["gait_edges"]),
            fmt_int(g2["gait_edges"]),
            pass_miss(g["gait_edges"] >= g2["gait_edges"]),
        ),
    ]
    lines += [md_table(("graph size", "ours", "paper G2", "≥ G2"), rows), ""]
    rows = [
        (
            "build: cold `Planner(...)` construction",
            f"{cold['total_s']:.1f} s",
            f"≤ {TARGET_BUILD_S:.0f} s",
            pass_miss(cold["total_s"] <= TARGET_BUILD_S),
            f"graph {cold['graph_s']:.1f} s + contacts & stability tables "
            f"{cold['total_s'] - cold['graph_s']:.1f} s; CPU {cold['cpu_s']:.1f} s",
        ),
        (
            "reload: second construction, same cache_dir",
            f"{warm['total_s']:.2f} s",
            f"≤ {TARGET_RELOAD_S:.0f} s",
            pass_miss(warm["total_s"] <= TARGET_RELOAD_S),
            f"graph file load {warm['graph_s']:.2f} s + contacts & stability tables (not cached) "
            f"{warm['total_s'] - warm['graph_s']:.2f} s",
        ),
        (
            "peak RSS (planner process)",
            f"{rss / MIB:.0f} MiB",
            f"≤ {TARGET_RSS_BYTES / MIB:.0f} MiB",
            pass_miss(rss <= TARGET_RSS_BYTES),
            "getrusage/VmHWM, before any networkx conversion",
        ),
        (
            "cache file",
            f"{res['cache_file_bytes'] / MIB:.0f} MiB",
            "",
            "",
            "uncompressed .npz: graph, node arrays, stability tables",
        ),
        (
            "first query of the process",
            f"{res['first_query_s']:.2f} s",
            "",
            "",
            "loads the compiled A* kernel (numba cache); not in the query figures",
        )
        if "first_query_s" in res
        else None,
        (
            "graph memory",
            f"{cold['graph_bytes'] / MIB:.0f} MiB",
            "",
            "",
            f"CSR + node arrays; cache file {res['cache_file_bytes'] / MIB:.0f} MiB",
        ),
        (
            f"query p50 (`Planner.plan`, {len(q)} pairs)",
            f"{plan_t['p50'] * 1e3:.0f} ms",
            f"≤ {TARGET_P50_S * 1e3:.0f} ms",
            pass_miss(plan_t["p50"] <= TARGET_P50_S),
            f"solved pairs only: {plan_ok['p50'] * 1e3:.0f} ms",
        ),
        (
            "query p95",
            f"{plan_t['p95'] * 1e3:.0f} ms",
            f"≤ {TARGET_P95_S * 1e3:.0f} ms",
            pass_miss(plan_t["p95"] <= TARGET_P95_S),
            f"solved pairs only: {plan_ok['p95'] * 1e3:.0f} ms; max {plan_t['max'] * 1e3:.0f} ms",
        ),
        (
            "query p50 / A* search p50",
            f"{ratio:.1f} ×",
            f"≤ {TARGET_PLAN_OVER_SEARCH:g} ×",
            pass_miss(ratio <= TARGET_PLAN_OVER_SEARCH),
            f"`Planner.plan` {plan_t['p50'] * 1e3:.1f} ms over `astar` {ours['p50'] * 1e3:.1f} ms "
            "(on the same pairs' query graphs)",
        ),
    ]
    rows = [r for r in rows if r is not None]
    lines += [md_table(("figure", "measured", "target", "", "detail"), rows), ""]
    rows = [
        ("`Planner.plan` (whole query)", plan_t),
        ("`build_query` (start/goal joined to the graph)", qb),
        ("`astar` on the query graph", ours),
        ("`dijkstra_reference` (scipy, full)", dij),
    ]
    if res.get("networkx_convert_s") is not None:
        rows.append(("networkx A*", summary_stats([r["nx_s"] for r in q])))
    lines += [
        md_table(
            ("time per query", "p50 [ms]", "p95 [ms]", "mean [ms]", "max [ms]", "p50 / A* p50"),
            [
                (
                    n,
                    f"{s['p50'] * 1e3:.1f}",
                    f"{s['p95'] * 1e3:.1f}",
                    f"{s['avg'] * 1e3:.1f}",
                    f"{s['max'] * 1e3:.1f}",
                    f"{s['p50'] / ours['p50']:.1f} ×" if ours["p50"] > 0 else "–",
                )
                for n, s in rows
            ],
        ),
        "",
        f"Pairs: {len(q)} (seed {cfg['seed']}); solved {len(solved)}, NO_PATH {n_nopath}"
        + (f", other errors {n_other}" if n_other else "")
        + f". A* cost = Dijkstra cost (to {COST_TOL:g} rad) on every pair: "
        + ("yes" if agree else "**NO**")
        + ".",
        f"Graph size ≥ paper G2 on all three counts: {pass_miss(big)}.",
        f"Load average at start {res['machine']['loadavg_start']}, after the cold build "
        f"{tuple(cold['loadavg'])}, at the end {res['machine'].get('loadavg_end')}"
        f" ({res['machine'].get('cpus')} CPUs).",
    ]
    if n_nopath:
        lines.append("")
        lines.append(
            "NO_PATH pairs: "
            + "; ".join(f"#{r['index']} ({r['message']})" for r in q if r["status"] == "NO_PATH")
        )
    if res.get("profile"):
        total = sum(r["plan_s"] for r in q)
        lines += [
            "",
            f"Profile of `Planner.plan` over the {len(q)} pairs (cProfile, {total:.2f} s in all; "
            f"the {len(res['profile'])} functions with the most cumulative time):",
            "",
            md_table(
                ("function", "calls", "own [ms]", "cumulative [ms]", "share"),
                [
                    (
                        f"`{r['function']}`",
                        r["calls"],
                        f"{r['own_s'] * 1e3:.1f}",
                        f"{r['cumulative_s'] * 1e3:.1f}",
                        f"{100 * r['cumulative_s'] / total:.0f} %" if total > 0 else "–",
                    )
                    for r in res["profile"]
                ],
            ),
        ]
    return "\n".join(lines)


def plot_core(res: dict, img_dir: Path) -> Path:
    """Histogram of the core benchmark's query times with the targets."""
    plt = pyplot()
    q = [r for r in res["queries"] if r["status"] == "OK"]
    fig, ax = plt.subplots(figsize=(7, 3.6))
    series = [
        ("Planner.plan", [r["plan_s"] for r in q]),
        ("build_query", [r["query_build_s"] for r in q]),
        ("astar", [r["ours_s"] for r in q]),
        ("scipy Dijkstra", [r["dijkstra_s"] for r in q]),
    ]
    data = [np.asarray([v for v in s if np.isfinite(v)]) * 1e3 for _, s in series]
    ax.boxplot(data, orientation="horizontal", whis=(5, 95))
    ax.set_yticks(range(1, len(series) + 1), [n for n, _ in series])
    for d, y in zip(data, range(1, len(series) + 1), strict=True):
        ax.plot(d, np.full(len(d), y) + np.linspace(-0.15, 0.15, len(d)), ".", alpha=0.5)
    ax.axvline(
        TARGET_P50_S * 1e3, color="g", ls="--", label=f"p50 target {TARGET_P50_S * 1e3:g} ms"
    )
    ax.axvline(TARGET_P95_S * 1e3, color="r", ls=":", label=f"p95 target {TARGET_P95_S * 1e3:g} ms")
    ax.set_xscale("log")
    ax.set_xlabel("time per query [ms] (log)")
    g = res["graph"]
    ax.set_title(f"core benchmark: {fmt_int(g['nodes'])} nodes, {len(q)} solved random pairs")
    ax.legend(loc="upper left", fontsize=8)
    fig.tight_layout()
    img_dir.mkdir(parents=True, exist_ok=True)
    path = img_dir / "bench-core-query.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
