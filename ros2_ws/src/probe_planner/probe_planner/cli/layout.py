"""``probe-layout``: rank probe layouts for one part by measured reach; write the best.

Example::

    probe-layout --object part.stl --units mm --output layout.yaml
    probe-plan --object part.stl --units mm --probes layout.yaml --goal ...

For every candidate layout (:func:`probe_planner.analysis.layouts.candidate_layouts`) it builds
the part's graph and plans the same seeded Haar-uniform start/goal pairs, then prints the
layouts best first (most pairs planned; ties: cheaper plans) and writes the best as a probe
YAML that ``--probes`` and the planner node's ``probes_config`` accept. Settings other
than the axes (half-angle, length, stage travel, speeds) come from ``--probes`` (default:
the shipped layout). A few minutes per part: each candidate builds its own graph (cached
with ``--cache-dir``).

Exit status: 0 on success, 2 for a bad request or a part that cannot be used (one line on
stderr), 1 on an internal error (one line, no traceback).
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np
import yaml

from probe_common.probes import default_probe_set, load_probe_set
from probe_planner.analysis.layouts import LayoutScore, candidate_layouts, rank_layouts
from probe_planner.analysis.reach import haar_pairs
from probe_planner.cli.args import (
    ArgumentParser,
    add_graph_arguments,
    add_object_arguments,
    cache_dir_from_args,
    load_object_from_args,
)
from probe_planner.core.errors import PlannerError
from probe_planner.core.params import PlannerParams


def build_parser() -> argparse.ArgumentParser:
    names = [c.name for c in candidate_layouts()]
    p = ArgumentParser(
        prog="probe-layout",
        description="Rank probe layouts for one part by measured reach; write the best as "
        "a probe layout YAML.",
    )
    add_object_arguments(p)
    p.add_argument("--pairs", type=int, default=30, help="random start/goal pairs (default 30)")
    p.add_argument("--seed", type=int, default=0, help="seed of the pairs (default 0)")
    p.add_argument(
        "--candidates",
        default=None,
        help=f"comma-separated layouts to compare (default all: {', '.join(names)})",
    )
    p.add_argument(
        "--probes",
        type=Path,
        default=None,
        help="probe YAML whose settings other than the axes the candidates take (default: "
        "the shipped layout)",
    )
    add_graph_arguments(p)
    p.add_argument("--no-adhesion", action="store_true", help="plan without the adhesion model")
    p.add_argument("--output", type=Path, default=None, help="write the best layout here (YAML)")
    p.add_argument("--quiet", action="store_true", help="no progress output")
    return p


def format_ranking(scores: list[LayoutScore]) -> str:
    """The ranking as a plain-text table, best first."""
    header = (
        f"{'rank':>4}  {'layout':<14} {'planned':>9} {'graspable':>10} {'of those':>9} "
        f"{'median cost':>12} {'nodes':>9}  description"
    )
    lines = [header, "-" * len(header)]
    for i, s in enumerate(scores, start=1):
        r = s.reach
        costs = r.costs()
        median = f"{np.median(costs):.2f} rad" if len(costs) else "–"
        of_those = "–" if math.isnan(r.rate_necessary) else f"{100 * r.rate_necessary:.0f} %"
        lines.append(
            f"{i:>4}  {s.candidate.name:<14} {r.solved:>4}/{r.pairs:<4} "
            f"{r.necessary:>5}/{r.pairs:<4} {of_those:>9} {median:>12} {s.nodes:>9}  "
            f"{s.candidate.description}"
        )
    return "\n".join(lines)


def layout_yaml(score: LayoutScore, part: str, pairs: int, seed: int) -> str:
    """The winning layout as a probe YAML, with a header saying where it comes from."""
    r = score.reach
    head = (
        f"# Probe layout '{score.candidate.name}' ({score.candidate.description}),\n"
        f"# ranked first for {part} by probe-layout on {time.strftime('%Y-%m-%d')}: "
        f"{r.solved} of {r.pairs} Haar-uniform\n# start/goal pairs planned (seed {seed}). "
        "Use with probe-plan --probes FILE or the planner node's probes_config.\n"
    )
    return head + yaml.safe_dump(score.probes.to_dict(), sort_keys=False)


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)

    def progress(line: str) -> None:
        if not args.quiet:
            print(f"[probe-layout] {line}", file=sys.stderr, flush=True)

    try:
        if args.pairs < 1:
            raise ValueError(f"--pairs must be >= 1, got {args.pairs}")
        known = {c.name: c for c in candidate_layouts()}
        wanted = args.candidates.split(",") if args.candidates else list(known)
        unknown = [w for w in wanted if w not in known]
        if unknown:
            raise ValueError(f"unknown layout(s) {', '.join(unknown)}; layouts: {', '.join(known)}")
        obj = load_object_from_args(args)
        template = load_probe_set(args.probes) if args.probes else default_probe_set()
        params = PlannerParams(n_contacts=args.contacts, adhesion=not args.no_adhesion)
        cache = cache_dir_from_args(args)
        pairs = haar_pairs(args.pairs, np.random.default_rng(args.seed))
        progress(
            f"{obj.name}: {len(wanted)} layouts × {args.pairs} pairs (each layout builds its "
            "graph; a few minutes)"
        )
        scores = rank_layouts(
            obj,
            template,
            params,
            pairs,
            candidates=tuple(known[w] for w in wanted),
            cache_dir=cache,
            progress=progress,
        )
    except (PlannerError, ValueError) as exc:
        code = getattr(exc, "code", "INVALID_REQUEST")
        print(f"probe-layout: error [{code}]: {' '.join(str(exc).split())}", file=sys.stderr)
        return 2
    except Exception as exc:  # a bug: one line, not a traceback
        print(f"probe-layout: internal error: {type(exc).__name__}: {exc}", file=sys.stderr)
        return 1
    print(format_ranking(scores))
    best = scores[0]
    print(
        f"best for {obj.name}: {best.candidate.name} ({best.reach.solved}/{best.reach.pairs} "
        "pairs planned)"
    )
    if args.output is not None:
        try:
            args.output.parent.mkdir(parents=True, exist_ok=True)
            args.output.write_text(layout_yaml(best, obj.name, args.pairs, args.seed))
        except OSError as exc:
            print(f"probe-layout: cannot write {args.output}: {exc}", file=sys.stderr)
            return 2
        print(f"wrote {args.output}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
