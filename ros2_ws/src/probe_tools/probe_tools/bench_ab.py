"""A/B comparison of two runs of one benchmark: every figure of both and their ratio.

``scripts/bench-ab.sh REF BENCH [ARGS...]`` runs the same benchmark with the same
arguments (so the same seeded pairs) on the same machine in one go, once in a worktree of
the git ref REF (with its own venv) and once in this tree, each writing its ``--json``
report; this module reads the two reports and prints one table::

    python -m probe_tools.bench_ab --names REF,HEAD ref.json new.json
    python -m probe_tools.bench_ab --names REF,HEAD ref-1.json,ref-2.json new-1.json,new-2.json

Absolute times on a shared machine drift with its load; the ratio of two runs made
side by side drifts much less, which is why the ratio column is the figure to quote.
Several reports per side (comma-separated, one per round) are reduced to the median of
each figure.

What is a figure: every number of the report (a JSON object, walked recursively) whose
name says it is a time, a size or a rate (``--all``: every number). A list of records
(per-pair query records, per-part rows) gives the p50 and p95 of each such field over the
records, so both sides are compared over the same pairs. The outcome fields of those
records (``status``, ``kind``, costs) are compared record by record: a line under the table
says how many differ (the figures compare like with like only if none does).

Exit status: 0, or 2 when a report cannot be read.
"""

from __future__ import annotations

import argparse
import json
import math
import re
import sys
from collections.abc import Iterable, Sequence
from pathlib import Path

import numpy as np

#: Names of the numbers compared by default: times, memory, sizes, rates, counts of work.
_FIGURE = re.compile(
    r"(_s|_ms|_bytes|_mib|rss|time|latency|p50|p95|p99|mean|rate|nodes|edges|expanded|passes)$"
)
#: Fields of a record that say what the answer was (compared record by record).
_OUTCOME = ("status", "kind", "outcome", "cost", "cost_total", "ours_cost", "solved")
#: Costs agree to this [rad] (the benchmarks' own tolerance).
_COST_TOL = 1e-9


def _is_number(x) -> bool:
    return isinstance(x, int | float) and not isinstance(x, bool)


def _records(value) -> bool:
    return isinstance(value, list) and bool(value) and all(isinstance(v, dict) for v in value)


def figures(report: dict, *, every: bool = False) -> dict[str, float]:
    """The figures of one JSON report, by dotted path.

    Parameters
    ----------
    report : dict
        A benchmark's ``--json`` document.
    every : bool
        Every number, not only those named like a time, size or rate.

    Returns
    -------
    dict of str to float
        ``a.b.c`` for a number at ``report["a"]["b"]["c"]``; ``a[].f p50`` and
        ``a[].f p95`` for field ``f`` over the records of list ``a`` (finite values only).
    """
    out: dict[str, float] = {}

    def keep(name: str) -> bool:
        return every or bool(_FIGURE.search(name))

    def walk(prefix: str, value) -> None:
        if isinstance(value, dict):
            for k, v in value.items():
                walk(f"{prefix}.{k}" if prefix else str(k), v)
        elif _is_number(value):
            if keep(prefix.rsplit(".", 1)[-1]) and math.isfinite(value):
                out[prefix] = float(value)
        elif _records(value):
            fields = sorted({k for rec in value for k, v in rec.items() if _is_number(v)})
            for f in fields:
                if not keep(f):
                    continue
                vals = [float(r[f]) for r in value if _is_number(r.get(f))]
                vals = [v for v in vals if math.isfinite(v)]
                if vals:
                    out[f"{prefix}[].{f} p50"] = float(np.percentile(vals, 50))
                    out[f"{prefix}[].{f} p95"] = float(np.percentile(vals, 95))
            for i, rec in enumerate(value):
                for k, v in rec.items():
                    if isinstance(v, dict):
                        walk(f"{prefix}[{i}].{k}", v)

    walk("", report)
    return out


def outcomes(report: dict) -> dict[str, object]:
    """Outcome fields of every record of every list of records, by path and index."""
    out: dict[str, object] = {}

    def walk(prefix: str, value) -> None:
        if isinstance(value, dict):
            for k, v in value.items():
                walk(f"{prefix}.{k}" if prefix else str(k), v)
        elif _records(value):
            for i, rec in enumerate(value):
                key = rec.get("index", i)
                for f in _OUTCOME:
                    if f in rec:
                        out[f"{prefix}[{key}].{f}"] = rec[f]
                for k, v in rec.items():
                    if isinstance(v, dict | list):
                        walk(f"{prefix}[{key}].{k}", v)

    walk("", report)
    return out


def _same(a, b) -> bool:
    if _is_number(a) and _is_number(b):
        if math.isnan(a) and math.isnan(b):
            return True
        if math.isinf(a) or math.isinf(b):
            return a == b
        return abs(a - b) <= _COST_TOL
    return a == b


def outcome_differences(a: dict, b: dict) -> list[str]:
    """Outcome fields present in both reports whose values differ (paths)."""
    oa, ob = outcomes(a), outcomes(b)
    return [k for k in sorted(oa.keys() & ob.keys()) if not _same(oa[k], ob[k])]


def _median_figures(reports: Sequence[dict], every: bool) -> dict[str, float]:
    per = [figures(r, every=every) for r in reports]
    keys = set().union(*per)
    return {k: float(np.median([p[k] for p in per if k in p])) for k in keys}


def _fmt(x: float | None) -> str:
    if x is None:
        return "–"
    if x != 0 and (abs(x) >= 1e5 or abs(x) < 1e-3):
        return f"{x:.4g}"
    return f"{x:.4f}".rstrip("0").rstrip(".") if abs(x) < 10 else f"{x:.1f}"


def compare(
    reports_a: Sequence[dict],
    reports_b: Sequence[dict],
    names: tuple[str, str] = ("A", "B"),
    *,
    every: bool = False,
) -> str:
    """Markdown table of every figure of both sides and the ratio B / A, then the outcome
    check (record by record, first round of each side)."""
    fa, fb = _median_figures(reports_a, every), _median_figures(reports_b, every)
    rows = []
    for k in sorted(fa.keys() | fb.keys()):
        va, vb = fa.get(k), fb.get(k)
        ratio = vb / va if va not in (None, 0.0) and vb is not None else None
        rows.append(f"| {k} | {_fmt(va)} | {_fmt(vb)} | {_fmt(ratio)} |")
    head = [
        f"| figure | {names[0]} | {names[1]} | {names[1]} / {names[0]} |",
        "|---|---|---|---|",
    ]
    diff = outcome_differences(reports_a[0], reports_b[0])
    n_out = len(outcomes(reports_a[0]).keys() & outcomes(reports_b[0]).keys())
    tail = (
        f"Outcomes (status, kind, costs of each record): {n_out - len(diff)} of {n_out} "
        f"equal"
        + ("." if not diff else f"; differ: {', '.join(diff[:20])}")
        + (" …" if len(diff) > 20 else "")
    )
    rounds = f"Rounds: {len(reports_a)} per side (median of each figure)."
    return "\n".join([*head, *rows, "", tail, rounds])


def _load(paths: Iterable[str]) -> list[dict]:
    return [json.loads(Path(p).read_text()) for p in paths]


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(
        prog="python -m probe_tools.bench_ab",
        description="Compare two runs of one benchmark (their --json reports).",
    )
    p.add_argument("a", help="report(s) of side A, comma-separated (one per round)")
    p.add_argument("b", help="report(s) of side B, comma-separated")
    p.add_argument("--names", default="A,B", help="labels of the two sides, e.g. REF,HEAD")
    p.add_argument("--all", action="store_true", help="every number, not only times and sizes")
    args = p.parse_args(argv)
    names = tuple(args.names.split(",", 1)) if "," in args.names else (args.names, "B")
    try:
        ra, rb = _load(args.a.split(",")), _load(args.b.split(","))
    except (OSError, ValueError) as exc:
        print(f"bench_ab: cannot read a report: {exc}", file=sys.stderr)
        return 2
    print(compare(ra, rb, names, every=args.all))
    return 0


if __name__ == "__main__":
    sys.exit(main())
