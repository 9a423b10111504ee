"""``probe-bench``: benchmarks of the planning core and of the paper's experiments.

Five subcommands (one console script)::

    probe-bench core  [--quick] [--n-contacts 90] [--pairs 30] [--output DIR] ...
    probe-bench paper [--quick] [--nc-a 66] [--nc-b 80] [--pairs 30] [--output DIR] ...
    probe-bench reach [--quick] [--pairs 30] [--variant NAME | --ablation] [--output DIR] ...
    probe-bench closed-loop [--quick] [--runs 30] [--profile realistic] [--output DIR] ...
    probe-bench cli [--object cam] [--runs 3] [--install-runs 1] [--output DIR] ...

``reach`` is in :mod:`probe_tools.reach_bench`, ``closed-loop`` in
:mod:`probe_tools.closed_loop_bench`, ``cli`` (``probe-plan`` timed as whole processes) in
:mod:`probe_tools.cli_bench`.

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
import sys
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path

from probe_planner.core.errors import PlannerError
from probe_planner.core.objects import bundled_object_names
from probe_planner.core.params import PlannerParams
from probe_tools import cli_bench, closed_loop_bench, reach_bench
from probe_tools.bench_report import (
    Clock,
    machine_md,
    pass_miss,
    repo_docs_dir,
    save_json,
    write_doc_section,
)
from probe_tools.core_bench import (
    CoreConfig,
    format_core,
    plot_core,
    run_core,
)
from probe_tools.paper_bench import (
    BUDGET_FULL_S,
    BUDGET_QUICK_S,
    PaperConfig,
    format_paper,
    plot_paper,
    run_paper,
)


def _output_dir(arg: Path | None, quick: bool, kind: str) -> Path | None:
    if arg is not None:
        return Path(arg)
    if quick:
        return Path(tempfile.mkdtemp(prefix=f"probe-bench-{kind}-"))
    return None


def _command_line(argv: Sequence[str]) -> str:
    return "probe-bench " + " ".join(argv)


def _main_core(args: argparse.Namespace, argv: Sequence[str]) -> int:
    clock = Clock()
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
    save_json(cfg.json_path, res)
    if cfg.output is not None:
        img = plot_core(res, cfg.output / "img")
        section = (
            f"## Core benchmark\n\nCommand: `{res['command']}` "
            f"({time.strftime('%Y-%m-%d %H:%M')}).\n\n{machine_md(res['machine'])}\n\n{text}\n\n"
            f"![core query times](img/{img.name})\n"
        )
        write_doc_section(cfg.output / "benchmarks.md", "core", section)
        clock(f"wrote {cfg.output / 'benchmarks.md'} and {img}")
    ok = all(r["agree"] for r in res["queries"])
    clock(f"done in {clock.elapsed():.1f} s" + ("" if ok else " — COST DISAGREEMENTS"))
    return 0 if ok else 1


def _main_paper(args: argparse.Namespace, argv: Sequence[str]) -> int:
    clock = Clock()
    quick = args.quick
    output = _output_dir(args.output, quick, "paper")
    if output is None:
        output = repo_docs_dir()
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
        f"{pass_miss(res['elapsed_s'] <= budget)})."
    )
    print(
        ("## Paper benchmark (quick mode)\n\n" if quick else "## Paper benchmark\n\n")
        + text
        + "\n\n"
        + timing
    )
    save_json(cfg.json_path, res)
    imgs = plot_paper(res, output / "img")
    section = (
        "## Paper benchmark" + (" — quick mode" if quick else "") + "\n\n"
        f"Command: `{res['command']}` ({time.strftime('%Y-%m-%d %H:%M')}).\n\n"
        f"{machine_md(res['machine'])}\n\n{text}\n\n{timing}\n\n"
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

    reach = sub.add_parser(
        "reach",
        help="solve rate over the reach corpus and the bundled parts, ablations",
    )
    reach_bench.add_reach_arguments(reach)

    closed = sub.add_parser(
        "closed-loop",
        help="closed vs open loop under a disturbance profile: share within 2°, "
        "replans, recovery after a slip",
    )
    closed_loop_bench.add_closed_loop_arguments(closed)

    cli = sub.add_parser(
        "cli",
        help="probe-plan as whole processes: --help, a new part's cold first plan, cached",
    )
    cli_bench.add_cli_arguments(cli)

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
            return reach_bench.main_reach(args, argv, Clock())
        if args.command == "closed-loop":
            return closed_loop_bench.main_closed_loop(args, argv, Clock())
        if args.command == "cli":
            return cli_bench.main_cli(args, argv, Clock())
        return _main_paper(args, argv)
    except PlannerError as exc:
        print(f"probe-bench: {exc.code}: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
