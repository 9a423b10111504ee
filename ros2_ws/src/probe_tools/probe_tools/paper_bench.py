"""``probe-bench paper``: the paper's Tables 1–4 on our objects, sampling quality, solvers.

Object A (bracket) with icosampling vs octasampling (no adhesion), object B (cam) with
octasampling without vs with adhesion; the same seeded random pairs on both graphs of a
table. On every query it also runs, on the same explicit query graph, our A*, networkx A*
and ``scipy.sparse.csgraph.dijkstra`` (full), checks that the three costs agree to 1e-9 rad
and prints the time ratios. It also prints the sampling-quality comparison of paper §5.1
and writes ``benchmarks.md`` plus PNG plots.
"""

from __future__ import annotations

import gc
import math
import os
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from probe_planner.core.params import PlannerParams
from probe_planner.core.sampling import sample_orientations
from probe_tools.bench_report import (
    MIB,
    Progress,
    fmt,
    fmt_int,
    machine_info,
    md_table,
    pyplot,
    rss_peak_bytes,
    summary_stats,
)
from probe_tools.core_bench import (
    PAPER_GRAPHS,
    PAPER_THETA_SAMP,
    build_planner,
    random_pairs,
    run_queries,
)
from probe_tools.networkx_astar import NetworkxAStar
from probe_tools.sampling_quality import covering_radius, sampling_quality_table

# Time budgets of the paper benchmark (docs/benchmarks.md).
BUDGET_FULL_S = 20 * 60.0


BUDGET_QUICK_S = 2 * 60.0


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
    return md_table(header, rows)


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
            "networkx_peak_rss_bytes": rss_peak_bytes() if nx_solver else None,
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
            *(fmt_int(st["nodes"]) for st in stats),
            *(fmt_int(PAPER_GRAPHS[lab]["nodes"]) for lab in labels),
        ],
        [
            "Rotation edges",
            *(fmt_int(st["rotation_edges"]) for st in stats),
            *(fmt_int(PAPER_GRAPHS[lab]["rotation_edges"]) for lab in labels),
        ],
        [
            "Re-grasping edges",
            *(fmt_int(st["gait_edges"]) for st in stats),
            *(fmt_int(PAPER_GRAPHS[lab]["gait_edges"]) for lab in labels),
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
            *(fmt(g[lab]["networkx_convert_s"] or float("nan"), 1) for lab in labels),
            "–",
            "–",
        ],
        [
            "Peak RSS with networkx graph [MiB]",
            *(fmt((g[lab]["networkx_peak_rss_bytes"] or float("nan")) / MIB, 0) for lab in labels),
            "–",
            "–",
        ],
    ]
    return f"**Table {title} analogue**\n\n" + md_table(header, rows)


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
    d = summary_stats([r["distance"] for r in qa])
    rows.append(
        (
            "Distance [rad]",
            "",
            *(fmt(d[k]) for k in ("avg", "min", "max", "std")),
            d["n"],
            *(fmt(v) for v in paper["distance"]),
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
            s = summary_stats(_traj_values(g[lab]["queries"], key))
            p = paper[lab]["time_s" if key == "time_ms" else key]
            rows.append(
                (
                    name,
                    lab,
                    *(fmt(s[k]) + unit for k in ("avg", "min", "max", "std")),
                    s["n"],
                    *(fmt(v) + unit for v in p),
                )
            )
            name = ""
    out = [
        f"**Table {number} analogue** (costs over each graph's solved pairs; time over all "
        "pairs, NO_PATH answers included)",
        "",
        md_table(header, rows),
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
            f"{fmt_int(s3['gait_edges'])} → {fmt_int(s4['gait_edges'])} "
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
        o = summary_stats([r["ours_s"] for r in q])
        d = summary_stats([r["dijkstra_s"] for r in q])
        n = summary_stats([r["nx_s"] for r in q])
        per = summary_stats([r["nx_s"] / r["ours_s"] for r in q if np.isfinite(r["nx_s"])])
        prep = summary_stats([r["nx_prepare_s"] for r in q])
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
                fmt(prep["p50"] * 1e3, 1),
                "yes" if n_bad == 0 else f"**NO ({n_bad} pairs)**",
            )
        )
    return (
        "**Solvers side by side** on the same explicit query graph (`build_query`), search "
        "time only, over the solved pairs (the query-graph construction and the networkx "
        "conversion are excluded and reported apart; NO_PATH answers are checked for "
        "agreement too)\n\n" + md_table(header, rows)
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
    plt = pyplot()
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
