"""``probe-bench``: benchmarks of the planning core and of the paper's experiments.

Three subcommands (one console script)::

    probe-bench core  [--quick] [--n-contacts 90] [--pairs 30] [--output DIR] ...
    probe-bench paper [--quick] [--nc-a 66] [--nc-b 80] [--pairs 30] [--output DIR] ...
    probe-bench reach [--quick] [--pairs 30] [--variant NAME | --ablation] [--output DIR] ...
    probe-bench closed-loop [--quick] [--runs 30] [--profile realistic] [--output DIR] ...

``reach`` is in :mod:`probe_tools.reach_bench`.

``core`` builds one paper-scale graph (default: bracket, octasampling, 4
generations, n_c = 90, no adhesion — at least the paper's G2 size), then reports the cold
build time, the cached reload time (a second ``Planner`` construction on the same cache
directory), peak RSS, graph sizes and memory, and the query time p50/p95 over seeded random
start/goal pairs, each against its target (PASS/MISS).

``paper`` reproduces the paper's Tables 1–4 on our objects: object A (bracket)
with icosampling vs octasampling (no adhesion), object B (cam) with octasampling without vs
with adhesion; the same seeded random pairs on both graphs of a table. On every query it
also runs, on the same explicit query graph, our A* (:func:`probe_planner.core.search.astar`),
networkx A* and ``scipy.sparse.csgraph.dijkstra`` (full), checks that the three costs agree
to 1e-9 rad and prints the time ratios. It also prints the sampling-quality comparison of
paper §5.1 and writes ``benchmarks.md`` plus PNG plots into ``--output`` (default: the
repository's ``docs/`` for the full run, a fresh temporary directory for ``--quick``).

The generated parts of ``benchmarks.md`` sit between ``<!-- BEGIN probe-bench ... -->`` and
``<!-- END probe-bench ... -->`` markers; text outside the markers is kept on re-runs.

Exit status: 0 on success, 1 if any cost disagreement was found, 2 on bad arguments.
"""

from __future__ import annotations

import argparse
import cProfile
import gc
import itertools
import json
import math
import os
import platform
import pstats
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import scipy.sparse as sp
from probe_common.probes import default_probe_set
from probe_common.rotations import angle_between
from scipy.spatial.transform import Rotation

from probe_planner.core import graph as graph_mod
from probe_planner.core.errors import NoPathError, PlannerError
from probe_planner.core.objects import bundled_object_names, load_bundled
from probe_planner.core.params import PlannerParams
from probe_planner.core.planner import Planner, PlanRequest
from probe_planner.core.sampling import sample_orientations
from probe_planner.core.search import QueryGraph, SearchWorkspace, astar, dijkstra_reference
from probe_tools.sampling_quality import covering_radius, sampling_quality_table

#: The paper's rotation step θ_samp [rad]: the core and paper benchmarks reproduce its
#: sampling (N = 4 generations of 30°), not the product's default (PlannerParams).
PAPER_THETA_SAMP = math.pi / 6

#: Costs of the three solvers must agree to this [rad].
COST_TOL = 1e-9
MIB = 1024.0**2

# Targets of the core benchmark (docs/benchmarks.md).
TARGET_BUILD_S = 7.0
TARGET_RELOAD_S = 2.0
TARGET_RSS_BYTES = 1024**3
TARGET_P50_S = 0.015
TARGET_P95_S = 0.080
#: ``Planner.plan`` p50 at most this many times the A* search's own p50 (same run, same pairs).
TARGET_PLAN_OVER_SEARCH = 2.5
# Time budgets of the paper benchmark (docs/benchmarks.md).
BUDGET_FULL_S = 20 * 60.0
BUDGET_QUICK_S = 2 * 60.0

#: The paper's graph sizes (Tables 1–2). The paper does not say whether an edge is counted
#: once or per direction; ours are directed entries of the adjacency (see the doc).
PAPER_GRAPHS = {
    "G1": {"nodes": 632_822, "rotation_edges": 2_925_440, "gait_edges": 6_755_592},
    "G2": {"nodes": 286_147, "rotation_edges": 962_559, "gait_edges": 3_191_641},
    "G3": {"nodes": 544_769, "rotation_edges": 2_065_245, "gait_edges": 4_631_734},
    "G4": {"nodes": 544_769, "rotation_edges": 2_065_245, "gait_edges": 581_524},
}
#: The paper's Tables 3–4: (average, min, max, std); gait costs in units of π, time in s.
PAPER_TRAJ = {
    "T3": {
        "distance": (2.04, 0.83, 3.06, 0.77),
        "G1": {
            "rotation": (3.23, 1.34, 6.41, 1.51),
            "gait_pi": (2.69, 1.0, 3.0, 0.63),
            "total": (11.69, 4.89, 15.83, 3.02),
            "time_s": (621.55, 9.62, 2315.72, 608.32),
        },
        "G2": {
            "rotation": (3.61, 1.89, 6.89, 1.53),
            "gait_pi": (3.0, 2.0, 4.0, 0.70),
            "total": (13.04, 8.17, 16.73, 3.08),
            "time_s": (258.71, 13.10, 1333.48, 351.97),
        },
    },
    "T4": {
        "distance": (1.94, 0.37, 3.12, 0.72),
        "G3": {
            "rotation": (3.81, 1.46, 6.65, 1.20),
            "gait_pi": (2.73, 0.0, 4.0, 0.98),
            "total": (12.40, 1.46, 17.99, 3.78),
            "time_s": (391.81, 0.42, 2804.32, 631.45),
        },
        "G4": {
            "rotation": (4.67, 1.46, 8.78, 1.72),
            "gait_pi": (4.82, 0.0, 10.0, 2.3),
            "total": (19.82, 1.46, 38.47, 8.48),
            "time_s": (75.28, 0.31, 378.86, 95.37),
        },
    },
}
#: The paper's sampling homogeneity figure (§5.1): "standard deviation of the angles between
#: the samples"; how it was normalised is not stated.
PAPER_SPREAD = {"octa": 0.15, "ico": 0.15, "random-euler": 0.85, "random-quaternion": 0.65}

Progress = Callable[[str], None]


# --------------------------------------------------------------------------------------
# Small utilities


class _Clock:
    """Progress printer: ``[  12.3 s] message`` on stderr, flushed."""

    def __init__(self, stream=None) -> None:
        self.t0 = time.perf_counter()
        self.stream = stream

    def elapsed(self) -> float:
        return time.perf_counter() - self.t0

    def __call__(self, message: str) -> None:
        stream = self.stream or sys.stderr
        print(f"[{self.elapsed():7.1f} s] {message}", file=stream, flush=True)


def _rss_now_bytes() -> int:
    """Current resident set size [bytes] (Linux /proc; 0 elsewhere)."""
    try:
        with open("/proc/self/statm") as fh:
            return int(fh.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")
    except (OSError, ValueError, IndexError):
        return 0


def _rss_peak_bytes() -> int:
    """Peak RSS [bytes]: VmHWM (resettable) if available, else ``ru_maxrss``."""
    try:
        with open("/proc/self/status") as fh:
            for line in fh:
                if line.startswith("VmHWM:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError):
        pass
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024  # KiB on Linux


def _reset_peak_rss() -> bool:
    """Reset VmHWM to the current RSS (Linux ≥ 4.0); False when not possible."""
    try:
        with open("/proc/self/clear_refs", "w") as fh:
            fh.write("5")
        return True
    except OSError:
        return False


def _fmt_int(n: int | float) -> str:
    return f"{int(n):,}".replace(",", " ")


def _fmt(x: float, digits: int = 2) -> str:
    return "–" if x is None or not np.isfinite(x) else f"{x:.{digits}f}"


def _pass(ok: bool) -> str:
    return "PASS" if ok else "MISS"


def _summary(values: Sequence[float]) -> dict:
    """avg, min, max, std (sample, ddof=1), p50, p95, n of the finite values."""
    v = np.asarray([x for x in values if x is not None and np.isfinite(x)], dtype=float)
    if len(v) == 0:
        nan = float("nan")
        return {"n": 0, "avg": nan, "min": nan, "max": nan, "std": nan, "p50": nan, "p95": nan}
    return {
        "n": len(v),
        "avg": float(v.mean()),
        "min": float(v.min()),
        "max": float(v.max()),
        "std": float(v.std(ddof=1)) if len(v) > 1 else 0.0,
        "p50": float(np.percentile(v, 50)),
        "p95": float(np.percentile(v, 95)),
    }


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


def machine_info() -> dict:
    """CPU, memory, OS, interpreter and library versions, load average, git commit."""
    info: dict = {
        "python": sys.version.split()[0],
        "platform": platform.platform(),
        "cpus": os.cpu_count(),
    }
    try:
        out = subprocess.run(["lscpu"], capture_output=True, text=True, timeout=10).stdout
        for line in out.splitlines():
            key, _, value = line.partition(":")
            if key.strip() in ("Model name", "CPU(s)", "Thread(s) per core", "Hypervisor vendor"):
                info[key.strip()] = value.strip()
    except (OSError, subprocess.SubprocessError):
        pass
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemTotal:"):
                    info["mem_total_gib"] = round(int(line.split()[1]) / 1024**2, 1)
    except OSError:
        pass
    import networkx
    import scipy

    info.update(numpy=np.__version__, scipy=scipy.__version__, networkx=networkx.__version__)
    try:
        here = Path(__file__).resolve().parent
        rev = subprocess.run(
            ["git", "-C", str(here), "rev-parse", "--short", "HEAD"],
            capture_output=True,
            text=True,
            timeout=10,
        )
        if rev.returncode == 0:
            info["git_commit"] = rev.stdout.strip()
    except (OSError, subprocess.SubprocessError):
        pass
    info["loadavg_start"] = tuple(round(x, 2) for x in os.getloadavg())
    return info


def _repo_docs_dir() -> Path | None:
    """``docs/`` of the source tree this module lives in (editable install), if any."""
    for parent in Path(__file__).resolve().parents:
        if (parent / "pyproject.toml").is_file() and (parent / "docs").is_dir():
            return parent / "docs"
    return None


# --------------------------------------------------------------------------------------
# Planner construction and the three solvers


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
    reset = _reset_peak_rss()
    t0, c0 = time.perf_counter(), time.process_time()
    planner = Planner(
        load_bundled(object_name),
        default_probe_set(),
        params,
        cache_dir=cache_dir,
        progress=lambda s: progress("  " + s),
    )
    total, cpu = time.perf_counter() - t0, time.process_time() - c0
    stats = planner.graph.stats
    info = BuildInfo(
        total_s=total,
        cpu_s=cpu,
        graph_s=float(stats.build_time_s),
        from_cache=bool(stats.from_cache),
        peak_rss_bytes=_rss_peak_bytes(),
        peak_reset=reset,
        graph_bytes=graph_mod.graph_bytes(planner.graph),
        loadavg=tuple(round(x, 2) for x in os.getloadavg()),
    )
    return planner, info


class NetworkxAStar:
    """networkx A* on the same explicit graph (what a Python user would write).

    The base graph becomes an ``nx.DiGraph`` once (``convert_s``). Per query, the query
    graph's extra rows (the start layer), a super-source joined at cost 0 to every source
    and a super-sink joined from every target at its terminal cost are added, searched with
    ``nx.astar_path`` and the heuristic ``q.h`` (0 at the sink, h(sources) at the
    super-source: both keep it consistent), then removed again. Only ``nx.astar_path`` is
    timed as the query; the augmentation time is reported apart.

    Parameters
    ----------
    adjacency : scipy.sparse.csr_matrix, shape (n, n)
        Base graph edge costs [rad].
    edge_src : ndarray of int, shape (E,)
        Source node of each stored entry (CSR order).
    """

    def __init__(self, adjacency: sp.csr_matrix, edge_src: np.ndarray) -> None:
        import networkx as nx

        self._nx = nx
        t0 = time.perf_counter()
        self.n_base = adjacency.shape[0]
        self.nnz_base = adjacency.nnz
        g = nx.DiGraph()
        g.add_nodes_from(range(self.n_base))
        g.add_weighted_edges_from(
            zip(edge_src.tolist(), adjacency.indices.tolist(), adjacency.data.tolist(), strict=True)
        )
        self.graph = g
        self.convert_s = time.perf_counter() - t0

    def solve(self, q: QueryGraph) -> tuple[float, float, float]:
        """Optimal cost [rad] (inf if none), search time [s], augmentation time [s]."""
        nx = self._nx
        g = self.graph
        a = q.adjacency
        n_total = a.shape[0]
        if a.indptr[self.n_base] != self.nnz_base:
            raise RuntimeError("query graph does not extend the base graph row-wise")
        t0 = time.perf_counter()
        lo = int(a.indptr[self.n_base])
        src, s, t = q.edge_src[lo:], n_total, n_total + 1
        g.add_weighted_edges_from(
            zip(src.tolist(), a.indices[lo:].tolist(), a.data[lo:].tolist(), strict=True)
        )
        g.add_weighted_edges_from((s, int(v), 0.0) for v in q.sources)
        g.add_weighted_edges_from(
            (int(v), t, float(c)) for v, c in zip(q.targets, q.target_cost, strict=True)
        )
        g.add_node(s)
        g.add_node(t)
        h_list = q.h.tolist()
        h_list.append(float(q.h[q.sources[0]]) if len(q.sources) else 0.0)
        h_list.append(0.0)
        prepare_s = time.perf_counter() - t0

        def heuristic(u: int, _target: int) -> float:
            return h_list[u]

        t0 = time.perf_counter()
        try:
            path = nx.astar_path(g, s, t, heuristic=heuristic, weight="weight")
            cost = float(sum(g[u][v]["weight"] for u, v in itertools.pairwise(path)))
        except nx.NetworkXNoPath:
            cost = math.inf
        search_s = time.perf_counter() - t0
        g.remove_nodes_from(range(self.n_base, n_total + 2))
        return cost, search_s, prepare_s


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
    # search scratch in a reusable workspace (touched once here so that no query pays the
    # first-touch page faults).
    workspace = SearchWorkspace()
    for arr in workspace.arrays(int(planner.graph.adjacency.nnz * 1.05) + 4096):
        arr.fill(0.0)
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
            query = planner.build_query(req, reuse_buffers=True, connect_k=connect_k).graph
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


# --------------------------------------------------------------------------------------
# Markdown helpers and the doc file


def _md_table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    lines += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    return "\n".join(lines)


_DOC_HEADER = """# Benchmarks

Generated sections come from `probe-bench` (see `probe_tools/bench.py`); re-running the
command replaces only the text between its `BEGIN`/`END` markers.
"""


def write_doc_section(path: Path, name: str, text: str) -> None:
    """Replace (or append) the ``name`` generated section of the markdown file ``path``."""
    begin, end = f"<!-- BEGIN probe-bench {name} -->", f"<!-- END probe-bench {name} -->"
    block = f"{begin}\n{text.rstrip()}\n{end}\n"
    old = path.read_text() if path.exists() else _DOC_HEADER
    if begin in old and end in old:
        head, rest = old.split(begin, 1)
        _, tail = rest.split(end, 1)
        new = head + block + tail.lstrip("\n")
    else:
        new = old.rstrip() + "\n\n" + block
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(new)


def _machine_md(info: dict) -> str:
    rows = [
        (
            "CPU",
            f"{info.get('Model name', '?')} ({info.get('CPU(s)', info.get('cpus'))} CPUs, "
            f"{info.get('Hypervisor vendor', 'bare metal')} VM)",
        ),
        ("Memory", f"{info.get('mem_total_gib', '?')} GiB"),
        ("OS", info.get("platform", "?")),
        (
            "Python / numpy / scipy / networkx",
            f"{info['python']} / {info['numpy']} / {info['scipy']} / {info['networkx']}",
        ),
        ("git commit", info.get("git_commit", "?") + " (plus uncommitted work in the tree)"),
        (
            "load average (1/5/15 min) at start → end",
            f"{info['loadavg_start']} → {info.get('loadavg_end', '?')}",
        ),
    ]
    return _md_table(("machine", ""), rows)


def _save_json(path: Path | None, payload: dict) -> None:
    if path is None:
        return
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(payload, indent=1, default=_json_default))


def _json_default(obj):
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, Path):
        return str(obj)
    raise TypeError(f"not JSON serialisable: {type(obj).__name__}")


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


# --------------------------------------------------------------------------------------
# Core benchmark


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
        peak_before_nx = _rss_peak_bytes()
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
            peak_planner = max(peak_planner, _rss_peak_bytes())
        peak_all = max(peak_planner, _rss_peak_bytes())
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
    plan_t = _summary([r["plan_s"] for r in q])
    solved = [r for r in q if r["status"] == "OK"]
    n_nopath = sum(r["status"] == "NO_PATH" for r in q)
    n_other = len(q) - len(solved) - n_nopath
    plan_ok = _summary([r["plan_s"] for r in solved])
    ours = _summary([r["ours_s"] for r in q])
    dij = _summary([r["dijkstra_s"] for r in q])
    qb = _summary([r["query_build_s"] for r in q])
    agree = all(r["agree"] for r in q)
    rss = res["peak_rss_bytes"]
    ratio = plan_t["p50"] / ours["p50"] if ours["p50"] > 0 else float("nan")
    lines = [
        f"**Graph**: {cfg['object_name']}, {cfg['sampling']}sampling, N = {cfg['generations']}, "
        f"n_c = {g['contacts']}, adhesion {'on' if cfg['adhesion'] else 'off'}: "
        f"{g['orientations']} orientations, {g['elementary_rotations']} elementary rotations, "
        f"{_fmt_int(g['grasps'])} candidate grasps.",
        "",
    ]
    rows = [
        ("nodes", _fmt_int(g["nodes"]), _fmt_int(g2["nodes"]), _pass(g["nodes"] >= g2["nodes"])),
        (
            "rotation edges (directed)",
            _fmt_int(g["rotation_edges"]),
            _fmt_int(g2["rotation_edges"]),
            _pass(g["rotation_edges"] >= g2["rotation_edges"]),
        ),
        (
            "re-grasping (gait) edges (directed)",
            _fmt_int(g["gait_edges"]),
            _fmt_int(g2["gait_edges"]),
            _pass(g["gait_edges"] >= g2["gait_edges"]),
        ),
    ]
    lines += [_md_table(("graph size", "ours", "paper G2", "≥ G2"), rows), ""]
    rows = [
        (
            "build: cold `Planner(...)` construction",
            f"{cold['total_s']:.1f} s",
            f"≤ {TARGET_BUILD_S:.0f} s",
            _pass(cold["total_s"] <= TARGET_BUILD_S),
            f"graph {cold['graph_s']:.1f} s + contacts & stability tables "
            f"{cold['total_s'] - cold['graph_s']:.1f} s; CPU {cold['cpu_s']:.1f} s",
        ),
        (
            "reload: second construction, same cache_dir",
            f"{warm['total_s']:.2f} s",
            f"≤ {TARGET_RELOAD_S:.0f} s",
            _pass(warm["total_s"] <= TARGET_RELOAD_S),
            f"graph file load {warm['graph_s']:.2f} s + contacts & stability tables (not cached) "
            f"{warm['total_s'] - warm['graph_s']:.2f} s",
        ),
        (
            "peak RSS (planner process)",
            f"{rss / MIB:.0f} MiB",
            f"≤ {TARGET_RSS_BYTES / MIB:.0f} MiB",
            _pass(rss <= TARGET_RSS_BYTES),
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
            _pass(plan_t["p50"] <= TARGET_P50_S),
            f"solved pairs only: {plan_ok['p50'] * 1e3:.0f} ms",
        ),
        (
            "query p95",
            f"{plan_t['p95'] * 1e3:.0f} ms",
            f"≤ {TARGET_P95_S * 1e3:.0f} ms",
            _pass(plan_t["p95"] <= TARGET_P95_S),
            f"solved pairs only: {plan_ok['p95'] * 1e3:.0f} ms; max {plan_t['max'] * 1e3:.0f} ms",
        ),
        (
            "query p50 / A* search p50",
            f"{ratio:.1f} ×",
            f"≤ {TARGET_PLAN_OVER_SEARCH:g} ×",
            _pass(ratio <= TARGET_PLAN_OVER_SEARCH),
            f"`Planner.plan` {plan_t['p50'] * 1e3:.1f} ms over `astar` {ours['p50'] * 1e3:.1f} ms "
            "(on the same pairs' query graphs)",
        ),
    ]
    rows = [r for r in rows if r is not None]
    lines += [_md_table(("figure", "measured", "target", "", "detail"), rows), ""]
    rows = [
        ("`Planner.plan` (whole query)", plan_t),
        ("`build_query` (start/goal joined to the graph)", qb),
        ("`astar` on the query graph", ours),
        ("`dijkstra_reference` (scipy, full)", dij),
    ]
    if res.get("networkx_convert_s") is not None:
        rows.append(("networkx A*", _summary([r["nx_s"] for r in q])))
    lines += [
        _md_table(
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
        f"Graph size ≥ paper G2 on all three counts: {_pass(big)}.",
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
            _md_table(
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
    plt = _plt()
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
    ax.set_title(f"core benchmark: {_fmt_int(g['nodes'])} nodes, {len(q)} solved random pairs")
    ax.legend(loc="upper left", fontsize=8)
    fig.tight_layout()
    img_dir.mkdir(parents=True, exist_ok=True)
    path = img_dir / "bench-core-query.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


# --------------------------------------------------------------------------------------
# Paper benchmark


@dataclass(frozen=True)
class GraphSpec:
    """One of the paper's four graphs, on our objects."""

    label: str  # "G1".."G4"
    table: str  # "T3" or "T4"
    object_name: str
    sampling: str
    adhesion: bool
    n_contacts: int


@dataclass(frozen=True)
class PaperConfig:
    object_a: str = "bracket"
    object_b: str = "cam"
    nc_a: int = 66
    nc_b: int = 80
    generations: int = 4
    f_pulloff: float = PlannerParams().f_pulloff
    pairs: int = 30
    seed: int = 0
    networkx: bool = True
    quick: bool = False
    cache_dir: Path | None = None
    output: Path | None = None
    json_path: Path | None = None
    covering_probes: int = 200_000
    covering_refine: int = 128
    covering_iters: int = 80
    graph_specs: tuple = field(default=())

    def specs(self) -> tuple[GraphSpec, ...]:
        if self.graph_specs:
            return self.graph_specs
        return (
            GraphSpec("G1", "T3", self.object_a, "ico", False, self.nc_a),
            GraphSpec("G2", "T3", self.object_a, "octa", False, self.nc_a),
            GraphSpec("G3", "T4", self.object_b, "octa", False, self.nc_b),
            GraphSpec("G4", "T4", self.object_b, "octa", True, self.nc_b),
        )


def run_sampling_quality(cfg: PaperConfig, progress: Progress) -> dict:
    """Paper §5.1: axes, elementary rotations, covering radius, nearest-neighbour spread."""
    t0 = time.perf_counter()
    rows = sampling_quality_table(np.random.default_rng(cfg.seed), cfg.generations)
    cover = {}
    for kind in ("octa", "ico"):
        oset = sample_orientations(kind, cfg.generations, PAPER_THETA_SAMP)
        kw = dict(
            n_probe=cfg.covering_probes,
            n_refine=cfg.covering_refine,
            refine_iters=cfg.covering_iters,
        )
        cover[kind] = {
            "axes": oset.n_axis_lines,
            "orientations": oset.n_orientations,
            "elementary_rotations": oset.n_elementary_rotations,
            "max_sampled_angle": oset.max_sampled_angle,
            "covering_radius_so3": covering_radius(oset, np.random.default_rng(cfg.seed), **kw),
            "covering_radius_ball": covering_radius(
                oset, np.random.default_rng(cfg.seed), max_angle=oset.max_sampled_angle, **kw
            ),
        }
    progress(f"sampling quality computed in {time.perf_counter() - t0:.1f} s")
    return {"rows": rows, "cover": cover}


def format_sampling(sq: dict) -> str:
    cover = sq["cover"]
    rows = []
    for r in sq["rows"]:
        c = cover.get(r["sampler"]) if r["sampler"] in ("octa", "ico") else None
        rows.append(
            (
                r["sampler"],
                r["n_samples"],
                c["axes"] if c else "",
                r.get("n_elementary_rotations", ""),
                f"{r['nn_mean']:.3f}",
                f"{r['nn_std']:.3f}",
                f"{r['nn_cv']:.3f}",
                f"{r['nn_min']:.3f} / {r['nn_max']:.3f}",
                f"{r['edge_std']:.3f} ({r['edge_cv']:.3f})" if "edge_std" in r else "",
                f"{math.degrees(c['covering_radius_so3']):.1f}° / "
                f"{math.degrees(c['covering_radius_ball']):.1f}°"
                if c
                else "",
                PAPER_SPREAD.get(r["sampler"], ""),
            )
        )
    header = (
        "sampler",
        "samples M",
        "axes",
        "elementary rotations",
        "NN mean [rad]",
        "NN std [rad]",
        "NN CV",
        "NN min / max [rad]",
        "elem. rotation angle std [rad] (CV)",
        "covering radius SO(3) / ball",
        "paper",
    )
    return _md_table(header, rows)


def run_paper(cfg: PaperConfig, progress: Progress) -> dict:
    """Build the four graphs, run the same seeded pairs on both graphs of each table."""
    t_start = time.perf_counter()
    machine = machine_info()
    sq = run_sampling_quality(cfg, progress)
    rng = np.random.default_rng(cfg.seed)
    pairs = random_pairs(cfg.pairs, rng)
    progress(f"{cfg.pairs} seeded random pairs (seed {cfg.seed}), the same for every graph")
    graphs = {}
    for spec in cfg.specs():
        params = PlannerParams(
            n_contacts=spec.n_contacts,
            sampling=spec.sampling,
            generations=cfg.generations,
            theta_samp=PAPER_THETA_SAMP,
            adhesion=spec.adhesion,
            f_pulloff=cfg.f_pulloff,
        )
        progress(
            f"{spec.label}: {spec.object_name}, {spec.sampling}, n_c={spec.n_contacts}, "
            f"adhesion={'on' if spec.adhesion else 'off'}: building"
        )
        planner, info = build_planner(spec.object_name, params, cfg.cache_dir, progress)
        nx_solver = None
        if cfg.networkx:
            progress(f"{spec.label}: converting to networkx")
            nx_solver = NetworkxAStar(planner.graph.adjacency, planner.graph.edge_src)
            progress(f"{spec.label}: networkx graph in {nx_solver.convert_s:.1f} s")
        load = tuple(round(x, 2) for x in os.getloadavg())
        records = run_queries(
            planner, pairs, progress, networkx_solver=nx_solver, label=f"{spec.label} "
        )
        graphs[spec.label] = {
            "spec": asdict(spec),
            "stats": planner.graph.stats.to_dict(),
            "build": asdict(info),
            "networkx_convert_s": nx_solver.convert_s if nx_solver else None,
            "networkx_peak_rss_bytes": _rss_peak_bytes() if nx_solver else None,
            "loadavg_queries": load,
            "queries": [asdict(r) for r in records],
        }
        del planner, nx_solver
        gc.collect()
    machine["loadavg_end"] = tuple(round(x, 2) for x in os.getloadavg())
    return {
        "kind": "paper",
        "config": {
            k: (str(v) if isinstance(v, Path) else v)
            for k, v in asdict(cfg).items()
            if k != "graph_specs"
        },
        "machine": machine,
        "sampling": sq,
        "pairs": pairs,
        "graphs": graphs,
        "elapsed_s": time.perf_counter() - t_start,
    }


def _traj_values(queries: list[dict], key: str) -> list[float]:
    ok = [r for r in queries if r["status"] == "OK"]
    if key == "gait_pi":
        return [r["cost_gait"] / math.pi for r in ok]
    if key == "time_ms":
        return [r["plan_s"] * 1e3 for r in queries]
    return [r[f"cost_{key}"] for r in ok]


def _common_ok(qa: list[dict], qb: list[dict]) -> list[int]:
    return [
        i
        for i, (a, b) in enumerate(zip(qa, qb, strict=True))
        if a["status"] == "OK" and b["status"] == "OK"
    ]


def format_graph_table(res: dict, labels: tuple[str, str], title: str) -> str:
    g = res["graphs"]
    header = ["", *(f"{lab} ours" for lab in labels), *(f"{lab} paper" for lab in labels)]
    specs = [g[lab]["spec"] for lab in labels]
    stats = [g[lab]["stats"] for lab in labels]
    builds = [g[lab]["build"] for lab in labels]
    cover = res["sampling"]["cover"]
    f_po = res["config"]["f_pulloff"]
    rows = [
        [
            "Object",
            *(s["object_name"] for s in specs),
            *(("(a)",) * 2 if title == "1" else ("(b)",) * 2),
        ],
        [
            "Sampling",
            *(s["sampling"] for s in specs),
            *(("ico", "octa") if title == "1" else ("octa", "octa")),
        ],
        [
            "Adhesion",
            *(f"with (f_po = {f_po:g} µN)" if s["adhesion"] else "none" for s in specs),
            *(("none", "none") if title == "1" else ("none", "with (f_po = 0.5 µN)")),
        ],
        [
            "Contacts n_c",
            *(str(st["contacts"]) for st in stats),
            *(("44", "44") if title == "1" else ("41", "41")),
        ],
        [
            "Rotation axes",
            *(str(cover[s["sampling"]]["axes"]) for s in specs),
            *(("321", "129") if title == "1" else ("129", "129")),
        ],
        [
            "Elementary rotations",
            *(str(st["elementary_rotations"]) for st in stats),
            *(("8076", "3240") if title == "1" else ("3240", "3240")),
        ],
        ["Sampled orientations", *(str(st["orientations"]) for st in stats), "–", "–"],
        [
            "Nodes",
            *(_fmt_int(st["nodes"]) for st in stats),
            *(_fmt_int(PAPER_GRAPHS[lab]["nodes"]) for lab in labels),
        ],
        [
            "Rotation edges",
            *(_fmt_int(st["rotation_edges"]) for st in stats),
            *(_fmt_int(PAPER_GRAPHS[lab]["rotation_edges"]) for lab in labels),
        ],
        [
            "Re-grasping edges",
            *(_fmt_int(st["gait_edges"]) for st in stats),
            *(_fmt_int(PAPER_GRAPHS[lab]["gait_edges"]) for lab in labels),
        ],
        [
            "Build time (cold, whole `Planner`) [s]",
            *(f"{b['total_s']:.1f}" + (" (from cache)" if b["from_cache"] else "") for b in builds),
            "–",
            "–",
        ],
        ["  of which graph [s]", *(f"{b['graph_s']:.1f}" for b in builds), "–", "–"],
        ["  CPU time [s]", *(f"{b['cpu_s']:.1f}" for b in builds), "–", "–"],
        ["Graph memory [MiB]", *(f"{b['graph_bytes'] / MIB:.0f}" for b in builds), "–", "–"],
        [
            "Peak RSS during build [MiB]",
            *(f"{b['peak_rss_bytes'] / MIB:.0f}" for b in builds),
            "–",
            "–",
        ],
        [
            "networkx DiGraph conversion [s]",
            *(_fmt(g[lab]["networkx_convert_s"] or float("nan"), 1) for lab in labels),
            "–",
            "–",
        ],
        [
            "Peak RSS with networkx graph [MiB]",
            *(_fmt((g[lab]["networkx_peak_rss_bytes"] or float("nan")) / MIB, 0) for lab in labels),
            "–",
            "–",
        ],
    ]
    return f"**Table {title} analogue**\n\n" + _md_table(header, rows)


def format_traj_table(res: dict, table: str, labels: tuple[str, str], number: str) -> str:
    g = res["graphs"]
    paper = PAPER_TRAJ[table]
    qa = g[labels[0]]["queries"]
    header = (
        "Metric",
        "Graph",
        "Avg",
        "Min",
        "Max",
        "STD",
        "n",
        "paper Avg",
        "paper Min",
        "paper Max",
        "paper STD",
    )
    rows = []
    d = _summary([r["distance"] for r in qa])
    rows.append(
        (
            "Distance [rad]",
            "",
            *(_fmt(d[k]) for k in ("avg", "min", "max", "std")),
            d["n"],
            *(_fmt(v) for v in paper["distance"]),
        )
    )
    metrics = (
        ("Rotation cost [rad]", "rotation", ""),
        ("Finger-gaiting cost [rad]", "gait_pi", "π"),
        ("Total cost [rad]", "total", ""),
        ("Time (`Planner.plan`) [ms] / paper [s]", "time_ms", ""),
    )
    for name, key, unit in metrics:
        for lab in labels:
            s = _summary(_traj_values(g[lab]["queries"], key))
            p = paper[lab]["time_s" if key == "time_ms" else key]
            rows.append(
                (
                    name,
                    lab,
                    *(_fmt(s[k]) + unit for k in ("avg", "min", "max", "std")),
                    s["n"],
                    *(_fmt(v) + unit for v in p),
                )
            )
            name = ""
    out = [
        f"**Table {number} analogue** (costs over each graph's solved pairs; time over all "
        "pairs, NO_PATH answers included)",
        "",
        _md_table(header, rows),
        "",
    ]
    for lab in labels:
        q = g[lab]["queries"]
        bad = [r for r in q if r["status"] != "OK"]
        codes = sorted({r["status"] for r in bad})
        out.append(
            f"- {lab}: {len(q) - len(bad)} of {len(q)} pairs solved"
            + (
                f"; not solved: {len(bad)} ({', '.join(codes)}: pairs "
                f"{', '.join(str(r['index']) for r in bad)})"
                if bad
                else ""
            )
        )
    return "\n".join(out)


def _ratios(res: dict, la: str, lb: str) -> dict:
    """Mean of b over mean of a, for cost parts and time, over the pairs solved on both."""
    qa, qb = res["graphs"][la]["queries"], res["graphs"][lb]["queries"]
    common = _common_ok(qa, qb)
    out = {"n_common": len(common)}
    for key in ("cost_rotation", "cost_gait", "cost_total", "plan_s", "ours_s"):
        a = np.array([qa[i][key] for i in common])
        b = np.array([qb[i][key] for i in common])
        out[key] = float(b.mean() / a.mean()) if len(common) and a.mean() > 0 else float("nan")
    ta = np.array([r["plan_s"] for r in qa])
    tb = np.array([r["plan_s"] for r in qb])
    out["plan_s_all"] = float(tb.mean() / ta.mean())
    if common:
        out["cheaper_b"] = sum(qb[i]["cost_total"] < qa[i]["cost_total"] - 1e-9 for i in common)
        out["cheaper_a"] = sum(qa[i]["cost_total"] < qb[i]["cost_total"] - 1e-9 for i in common)
    return out


def format_trends(res: dict) -> str:
    g = res["graphs"]
    lines = ["**Trends** (ratios of means over the pairs solved on both graphs of a table)", ""]
    if {"G1", "G2"} <= g.keys():
        r = _ratios(res, "G1", "G2")
        lines.append(
            f"- Sampling (Table 3, {r['n_common']} common pairs): octa / ico total cost "
            f"×{r['cost_total']:.2f} (paper ×1.12), rotation ×{r['cost_rotation']:.2f} "
            f"(paper ×1.12), gait ×{r['cost_gait']:.2f} (paper ×1.12); ico cheaper on "
            f"{r.get('cheaper_a', 0)} pairs, octa cheaper on {r.get('cheaper_b', 0)}. "
            f"Query time ico / octa ×{1 / r['plan_s_all']:.2f} over all pairs "
            f"(search only ×{1 / r['ours_s']:.2f}; paper ×2.40)."
        )
    if {"G3", "G4"} <= g.keys():
        r = _ratios(res, "G3", "G4")
        s3, s4 = g["G3"]["stats"], g["G4"]["stats"]
        lines.append(
            f"- Adhesion (Table 4, {r['n_common']} common pairs): re-grasping edges "
            f"{_fmt_int(s3['gait_edges'])} → {_fmt_int(s4['gait_edges'])} "
            f"(×{s4['gait_edges'] / max(1, s3['gait_edges']):.2f}; paper ×0.13), nodes and "
            f"rotation edges {'unchanged' if (s3['nodes'], s3['rotation_edges']) == (s4['nodes'], s4['rotation_edges']) else 'CHANGED'}"  # noqa: E501
            f"; with / without total cost ×{r['cost_total']:.2f} (paper ×1.60), rotation "
            f"×{r['cost_rotation']:.2f} (paper ×1.23), gait ×{r['cost_gait']:.2f} (paper "
            f"×1.77); with adhesion cheaper on {r.get('cheaper_b', 0)} pairs (must be 0), "
            f"dearer on {r.get('cheaper_a', 0)}. Query time without / with "
            f"×{1 / r['plan_s_all']:.2f} (search only ×{1 / r['ours_s']:.2f}; paper ×5.2)."
        )
    return "\n".join(lines)


def format_solvers(res: dict) -> str:
    header = (
        "graph",
        "solved pairs timed",
        "A* p50 / p95 [ms]",
        "scipy Dijkstra p50 / p95 [ms]",
        "networkx A* p50 / p95 [ms]",
        "Dijkstra / A* at p50",
        "networkx / A* at p50",
        "per-pair median networkx / A*",
        "nx graph prep per query p50 [ms]",
        "costs equal (≤1e-9)",
    )
    rows = []
    for lab, gr in res["graphs"].items():
        searched = [r for r in gr["queries"] if np.isfinite(r["ours_s"])]
        # Timings over the solved pairs (a NO_PATH answer is often found in one cheap pass).
        q = [r for r in searched if np.isfinite(r["ours_cost"])]
        n_nopath = len(searched) - len(q)
        o = _summary([r["ours_s"] for r in q])
        d = _summary([r["dijkstra_s"] for r in q])
        n = _summary([r["nx_s"] for r in q])
        per = _summary([r["nx_s"] / r["ours_s"] for r in q if np.isfinite(r["nx_s"])])
        prep = _summary([r["nx_prepare_s"] for r in q])
        n_bad = sum(not r["agree"] for r in gr["queries"])
        rows.append(
            (
                lab,
                f"{len(q)} (+{n_nopath} NO_PATH)" if n_nopath else str(len(q)),
                f"{o['p50'] * 1e3:.1f} / {o['p95'] * 1e3:.1f}",
                f"{d['p50'] * 1e3:.1f} / {d['p95'] * 1e3:.1f}",
                f"{n['p50'] * 1e3:.1f} / {n['p95'] * 1e3:.1f}" if n["n"] else "not run",
                f"×{d['p50'] / o['p50']:.2f}",
                f"×{n['p50'] / o['p50']:.1f}" if n["n"] else "–",
                f"×{per['p50']:.1f}" if per["n"] else "–",
                _fmt(prep["p50"] * 1e3, 1),
                "yes" if n_bad == 0 else f"**NO ({n_bad} pairs)**",
            )
        )
    return (
        "**Solvers side by side** on the same explicit query graph (`build_query`), search "
        "time only, over the solved pairs (the query-graph construction and the networkx "
        "conversion are excluded and reported apart; NO_PATH answers are checked for "
        "agreement too)\n\n" + _md_table(header, rows)
    )


def format_paper(res: dict) -> str:
    cfg = res["config"]
    parts = [
        f"Pairs: {cfg['pairs']} seeded uniform random start/goal pairs (seed {cfg['seed']}), "
        f"the same on all four graphs; full run in {res['elapsed_s'] / 60:.1f} min.",
        "",
        "**Sampling quality** (paper §5.1; NN = angle from each sample to its nearest other "
        "sample; random rows have the same M as octa / ico; covering radius = largest angle "
        "from any orientation to its nearest sample, over SO(3) / over the ball the samples "
        "span, angle ≤ 4θ_samp)",
        "",
        format_sampling(res["sampling"]),
        "",
    ]
    if {"G1", "G2"} <= res["graphs"].keys():
        parts += [format_graph_table(res, ("G1", "G2"), "1"), ""]
    if {"G3", "G4"} <= res["graphs"].keys():
        parts += [format_graph_table(res, ("G3", "G4"), "2"), ""]
    if {"G1", "G2"} <= res["graphs"].keys():
        parts += [format_traj_table(res, "T3", ("G1", "G2"), "3"), ""]
    if {"G3", "G4"} <= res["graphs"].keys():
        parts += [format_traj_table(res, "T4", ("G3", "G4"), "4"), ""]
    parts += [format_trends(res), "", format_solvers(res), ""]
    loads = ", ".join(f"{lab} {gr['loadavg_queries']}" for lab, gr in res["graphs"].items())
    parts.append(
        f"Load average (1/5/15 min) before each graph's queries: {loads}; "
        f"{res['machine'].get('cpus')} CPUs."
    )
    return "\n".join(parts)


def plot_paper(res: dict, img_dir: Path) -> list[Path]:
    """Cost and time distributions (PNG)."""
    plt = _plt()
    img_dir.mkdir(parents=True, exist_ok=True)
    g = res["graphs"]
    tables = [
        (t, labs)
        for t, labs in (("Table 3: sampling", ("G1", "G2")), ("Table 4: adhesion", ("G3", "G4")))
        if set(labs) <= g.keys()
    ]
    paths = []

    def strip(ax, data, labels):
        ax.boxplot(data, whis=(0, 100))
        ax.set_xticks(range(1, len(labels) + 1), labels)
        for k, d in enumerate(data, start=1):
            jitter = np.linspace(-0.12, 0.12, len(d)) if len(d) > 1 else np.zeros(len(d))
            ax.plot(np.full(len(d), k) + jitter, d, ".", alpha=0.6)

    fig, axes = plt.subplots(len(tables), 3, figsize=(10, 3.3 * len(tables)), squeeze=False)
    for row, (title, labs) in enumerate(tables):
        for col, (key, name) in enumerate(
            (
                ("rotation", "rotation cost [rad]"),
                ("gait_pi", "finger-gaiting cost [π rad]"),
                ("total", "total cost [rad]"),
            )
        ):
            ax = axes[row, col]
            names = [
                f"{lab} ({g[lab]['spec']['sampling']}"
                f"{', adh.' if g[lab]['spec']['adhesion'] else ''})"
                for lab in labs
            ]
            strip(ax, [_traj_values(g[lab]["queries"], key) for lab in labs], names)
            ax.set_ylabel(name)
            if col == 0:
                ax.set_title(title, loc="left")
    fig.tight_layout()
    paths.append(img_dir / "bench-paper-cost.png")
    fig.savefig(paths[-1], dpi=110)
    plt.close(fig)

    fig, axes = plt.subplots(1, 2, figsize=(10, 3.6))
    labs = list(g)
    strip(axes[0], [[r["plan_s"] * 1e3 for r in g[lab]["queries"]] for lab in labs], labs)
    axes[0].set_yscale("log")
    axes[0].set_ylabel("Planner.plan time per query [ms] (log)")
    axes[0].set_title("planning time", loc="left")
    ax = axes[1]
    width = 0.25
    for k, (key, name) in enumerate(
        (("ours_s", "our A*"), ("dijkstra_s", "scipy Dijkstra"), ("nx_s", "networkx A*"))
    ):
        data = [
            [
                r[key] * 1e3
                for r in g[lab]["queries"]
                if np.isfinite(r[key]) and np.isfinite(r["ours_cost"])
            ]
            for lab in labs
        ]
        if not any(data):
            continue
        pos = np.arange(len(labs)) + (k - 1) * width
        bp = ax.boxplot(
            [d or [np.nan] for d in data],
            positions=pos,
            widths=width * 0.9,
            whis=(0, 100),
            patch_artist=True,
            medianprops={"color": "k"},
        )
        for patch in bp["boxes"]:
            patch.set_facecolor(f"C{k}")
        ax.plot([], [], "s", color=f"C{k}", label=name)
    ax.set_xticks(range(len(labs)), labs)
    ax.set_yscale("log")
    ax.set_ylabel("search time on the query graph [ms] (log)")
    ax.set_title("solvers, same query graphs (solved pairs)", loc="left")
    ax.legend(fontsize=8)
    fig.tight_layout()
    paths.append(img_dir / "bench-paper-time.png")
    fig.savefig(paths[-1], dpi=110)
    plt.close(fig)
    return paths


# --------------------------------------------------------------------------------------
# Command line


def _output_dir(arg: Path | None, quick: bool, kind: str) -> Path | None:
    if arg is not None:
        return Path(arg)
    if quick:
        return Path(tempfile.mkdtemp(prefix=f"probe-bench-{kind}-"))
    return None


def _command_line(argv: Sequence[str]) -> str:
    return "probe-bench " + " ".join(argv)


def _main_core(args: argparse.Namespace, argv: Sequence[str]) -> int:
    clock = _Clock()
    quick = args.quick
    cfg = CoreConfig(
        object_name=args.object,
        sampling=args.sampling,
        generations=args.generations,
        n_contacts=args.n_contacts or (30 if quick else 90),
        adhesion=args.adhesion,
        pairs=args.pairs or (8 if quick else 30),
        seed=args.seed,
        cache_dir=args.cache_dir,
        keep_cache=args.keep_cache,
        networkx=args.networkx,
        quick=quick,
        output=_output_dir(args.output, quick, "core"),
        json_path=args.json,
        profile_path=args.profile,
    )
    res = run_core(cfg, clock)
    res["command"] = _command_line(argv)
    text = format_core(res)
    print(
        (
            "## Core benchmark (quick mode: small graph, not the targets' scale)\n\n"
            if quick
            else "## Core benchmark\n\n"
        )
        + text
    )
    _save_json(cfg.json_path, res)
    if cfg.output is not None:
        img = plot_core(res, cfg.output / "img")
        section = (
            f"## Core benchmark\n\nCommand: `{res['command']}` "
            f"({time.strftime('%Y-%m-%d %H:%M')}).\n\n{_machine_md(res['machine'])}\n\n{text}\n\n"
            f"![core query times](img/{img.name})\n"
        )
        write_doc_section(cfg.output / "benchmarks.md", "core", section)
        clock(f"wrote {cfg.output / 'benchmarks.md'} and {img}")
    ok = all(r["agree"] for r in res["queries"])
    clock(f"done in {clock.elapsed():.1f} s" + ("" if ok else " — COST DISAGREEMENTS"))
    return 0 if ok else 1


def _main_paper(args: argparse.Namespace, argv: Sequence[str]) -> int:
    clock = _Clock()
    quick = args.quick
    output = _output_dir(args.output, quick, "paper")
    if output is None:
        output = _repo_docs_dir()
        if output is None:
            print(
                "probe-bench: cannot find the repository's docs/; pass --output DIR",
                file=sys.stderr,
            )
            return 2
    cfg = PaperConfig(
        object_a=args.object_a,
        object_b=args.object_b,
        nc_a=args.nc_a or (24 if quick else 66),
        nc_b=args.nc_b or (24 if quick else 80),
        generations=args.generations,
        f_pulloff=args.f_pulloff,
        pairs=args.pairs or (6 if quick else 30),
        seed=args.seed,
        networkx=not args.no_networkx,
        quick=quick,
        cache_dir=args.cache_dir,
        output=output,
        json_path=args.json,
        covering_probes=20_000 if quick else 200_000,
        covering_refine=16 if quick else 128,
        covering_iters=20 if quick else 80,
    )
    res = run_paper(cfg, clock)
    res["command"] = _command_line(argv)
    budget = BUDGET_QUICK_S if quick else BUDGET_FULL_S
    text = format_paper(res)
    timing = (
        f"Whole run: {res['elapsed_s']:.0f} s (budget {budget / 60:.0f} min: "
        f"{_pass(res['elapsed_s'] <= budget)})."
    )
    print(
        ("## Paper benchmark (quick mode)\n\n" if quick else "## Paper benchmark\n\n")
        + text
        + "\n\n"
        + timing
    )
    _save_json(cfg.json_path, res)
    imgs = plot_paper(res, output / "img")
    section = (
        "## Paper benchmark" + (" — quick mode" if quick else "") + "\n\n"
        f"Command: `{res['command']}` ({time.strftime('%Y-%m-%d %H:%M')}).\n\n"
        f"{_machine_md(res['machine'])}\n\n{text}\n\n{timing}\n\n"
        + "\n".join(f"![{p.stem}](img/{p.name})" for p in imgs)
        + "\n"
    )
    write_doc_section(output / "benchmarks.md", "paper", section)
    clock(f"wrote {output / 'benchmarks.md'} and {', '.join(p.name for p in imgs)}")
    ok = all(r["agree"] for gr in res["graphs"].values() for r in gr["queries"])
    clock(f"done in {clock.elapsed():.1f} s" + ("" if ok else " — COST DISAGREEMENTS"))
    return 0 if ok else 1


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="probe-bench",
        description="Benchmarks of the probe planner: 'core' (paper-scale graph and its "
        "targets), 'paper' (the paper's Tables 1–4, solvers side by side) and 'reach' (solve "
        "rate over a corpus of generated parts).",
    )
    sub = parser.add_subparsers(dest="command", required=True)
    names = bundled_object_names()

    core = sub.add_parser("core", help="paper-scale graph: build, reload, RSS, query p50/p95")
    core.add_argument("--object", default="bracket", choices=names)
    core.add_argument("--sampling", default="octa", choices=("octa", "ico"))
    core.add_argument("--generations", type=int, default=4)
    core.add_argument(
        "--n-contacts",
        type=int,
        default=None,
        help="contact points n_c (default 90; 30 with --quick)",
    )
    core.add_argument("--adhesion", action="store_true", help="worst-case adhesion model on")
    core.add_argument(
        "--networkx",
        action="store_true",
        help="also time networkx A* (adds ~2.5 GiB RSS at paper scale)",
    )
    core.add_argument("--keep-cache", action="store_true")
    core.add_argument(
        "--profile",
        type=Path,
        default=None,
        metavar="FILE",
        help="profile the Planner.plan calls with cProfile: stats to FILE (pstats), the "
        "top functions in the report",
    )

    paper = sub.add_parser("paper", help="the paper's Tables 1–4, sampling quality, solvers")
    paper.add_argument("--object-a", default="bracket", choices=names)
    paper.add_argument("--object-b", default="cam", choices=names)
    paper.add_argument(
        "--nc-a", type=int, default=None, help="contacts on object A (default 66; 24 with --quick)"
    )
    paper.add_argument(
        "--nc-b", type=int, default=None, help="contacts on object B (default 80; 24 with --quick)"
    )
    paper.add_argument("--generations", type=int, default=4)
    paper.add_argument(
        "--f-pulloff",
        type=float,
        default=PlannerParams().f_pulloff,
        help="pull-off force of a detaching probe [µN] for the adhesion graph (default 0.5)",
    )
    paper.add_argument("--no-networkx", action="store_true", help="skip networkx A*")

    from probe_tools import reach_bench  # it imports this module's helpers

    reach = sub.add_parser(
        "reach",
        help="solve rate over the reach corpus and the bundled parts, ablations",
    )
    reach_bench.add_reach_arguments(reach)

    from probe_tools import closed_loop_bench

    closed = sub.add_parser(
        "closed-loop",
        help="closed vs open loop under a disturbance profile: share within 2°, "
        "replans, recovery after a slip",
    )
    closed_loop_bench.add_closed_loop_arguments(closed)

    for p in (core, paper):
        p.add_argument(
            "--quick",
            action="store_true",
            help="small graphs and few pairs (< 2 min); writes to a temporary "
            "directory unless --output is given",
        )
        p.add_argument(
            "--pairs",
            type=int,
            default=None,
            help="random start/goal pairs (default 30; fewer with --quick)",
        )
        p.add_argument("--seed", type=int, default=0)
        p.add_argument(
            "--cache-dir",
            type=Path,
            default=None,
            help="graph cache directory (core: a fresh sub-directory is made in "
            "it; paper: graphs are loaded from it when present)",
        )
        p.add_argument(
            "--output",
            type=Path,
            default=None,
            help="directory receiving benchmarks.md and img/bench-*.png (paper "
            "default: the repository's docs/; core: nothing written by default)",
        )
        p.add_argument("--json", type=Path, default=None, help="write every figure as JSON")
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    args = build_parser().parse_args(argv)
    if getattr(args, "pairs", None) is not None and args.pairs < 1:
        print("probe-bench: --pairs must be ≥ 1", file=sys.stderr)
        return 2
    try:
        if args.command == "core":
            return _main_core(args, argv)
        if args.command == "reach":
            from probe_tools import reach_bench

            return reach_bench.main_reach(args, argv, _Clock())
        if args.command == "closed-loop":
            from probe_tools import closed_loop_bench

            return closed_loop_bench.main_closed_loop(args, argv, _Clock())
        return _main_paper(args, argv)
    except PlannerError as exc:
        print(f"probe-bench: {exc.code}: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
