"""``probe-bench closed-loop``: closed vs open loop under a disturbance profile (docs/executive.md).

Seeded runs on the bundled parts and parts of the reach corpus (:mod:`probe_tools.parts`):
each run draws a goal orientation that the planner reaches from the home orientation,
then runs it twice with the same seed — open loop (one plan, executed to its end) and
closed loop (the executive) — in the in-process loop of :mod:`probe_tools.closed_loop`
(the nodes' cores on one simulated clock, no DDS). Reported, with PASS/MISS against the
targets: the share of closed-loop runs whose *true* final orientation is within 2° of the
goal (target ≥ 95 %), the open-loop share beside it, the median number of replans, and the
time from a slip to the start of the replanned motion (sim time).
"""

from __future__ import annotations

import json
import math
import statistics
import tempfile
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from probe_common.probes import default_probe_set
from probe_driver_sim.config import load_stages
from probe_driver_sim.disturbances import load_profile
from probe_executive.core import ReorientGoal
from probe_planner.core.errors import PlannerError
from probe_planner.core.objects import load_bundled
from probe_planner.core.params import PlannerParams
from probe_planner.core.planner import Planner
from probe_planner.core.request import PlanRequest
from probe_tools import parts as parts_mod
from probe_tools.bench_report import write_doc_section
from probe_tools.closed_loop import LoopResult, simulate

#: Target: share of closed-loop runs within :data:`TARGET_DEG` of the goal, per profile
#: (:data:`TARGET_SHARE` for a profile not named here).
TARGET_SHARE = 0.95
TARGET_SHARES = {"realistic": 0.95, "harsh": 0.90}
TARGET_DEG = 2.0


def target_share(profile: str) -> float:
    """The closed-loop target of a profile (``harsh``: 90 %, else 95 %)."""
    return TARGET_SHARES.get(profile, TARGET_SHARE)


#: Default parts: the bundled ones and six families of the reach corpus.
DEFAULT_PARTS = (
    "cam",
    "bracket",
    "lpart",
    "l_profile",
    "channel",
    "gear",
    "hex_nut",
    "wedge",
    "step_block",
)
QUICK_PARTS = ("cam",)


@dataclass(frozen=True)
class ClosedLoopConfig:
    """What a run of the benchmark does."""

    runs: int = 30
    seed: int = 0
    profile: str = "realistic"
    parts: tuple[str, ...] = DEFAULT_PARTS
    quick: bool = False
    cache_dir: Path | None = None


def _planner(name: str, workdir: Path, cfg: ClosedLoopConfig) -> Planner:
    params = PlannerParams()
    if cfg.quick:
        params = params.with_(n_contacts=24)
    if name in ("cam", "bracket", "lpart"):
        obj = load_bundled(name)
    else:
        obj = parts_mod.part_object(parts_mod.make_part(name, 0), workdir)
    return Planner(obj, default_probe_set(), params, cache_dir=cfg.cache_dir or workdir)


def _goal(planner: Planner, rng: np.random.Generator, tries: int = 12):
    """A goal 45–150° from home that the planner reaches (None if none in ``tries``)."""
    for _ in range(tries):
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        angle = math.radians(rng.uniform(45.0, 150.0))
        goal = tuple(float(v) for v in Rotation.from_rotvec(angle * axis).as_quat())
        try:
            planner.plan(PlanRequest(start_orientation=(0, 0, 0, 1), goal_orientation=goal))
        except PlannerError:
            continue
        return goal, angle
    return None


def run_closed_loop(cfg: ClosedLoopConfig, progress=print) -> dict:
    """Every run; returns the records and the summary (JSON-serialisable)."""
    t0 = time.perf_counter()
    profile = load_profile(cfg.profile)
    stages = load_stages()
    parts = QUICK_PARTS if cfg.quick and cfg.parts == DEFAULT_PARTS else cfg.parts
    records = []
    with tempfile.TemporaryDirectory(prefix="probe-closed-loop-") as tmp:
        planners: dict[str, Planner] = {}
        rng = np.random.default_rng(cfg.seed)
        attempt = 0
        while len(records) < cfg.runs and attempt < 3 * cfg.runs:
            i, attempt = len(records), attempt + 1
            name = parts[(attempt - 1) % len(parts)]
            if name not in planners:
                planners[name] = _planner(name, Path(tmp), cfg)
                progress(f"{name}: graph of {planners[name].graph.stats.nodes} nodes")
            planner = planners[name]
            found = _goal(planner, rng)
            if found is None:
                progress(f"{name}: no reachable goal in 12 draws, next part")
                continue
            goal_q, angle = found
            goal = ReorientGoal(name, (0.0, 0.0, 0.0, 1.0), goal_q)
            seed = cfg.seed * 1000 + i
            open_run = simulate(planner, stages, profile, goal, seed, closed_loop=False)
            closed = simulate(planner, stages, profile, goal, seed, closed_loop=True)
            records.append(_record(i, name, angle, seed, open_run, closed))
            progress(
                f"run {i + 1}/{cfg.runs} {name} ({math.degrees(angle):.0f}°): open "
                f"{math.degrees(open_run.final_error):.2f}°, closed "
                f"{math.degrees(closed.final_error):.2f}° ({closed.outcome}, "
                f"{closed.replans} replans, {len(closed.disturbances)} disturbances)"
            )
    return {
        "config": {
            "runs": cfg.runs,
            "seed": cfg.seed,
            "profile": cfg.profile,
            "parts": list(parts),
            "quick": cfg.quick,
        },
        "runs": records,
        "summary": summarise(records),
        "elapsed_s": time.perf_counter() - t0,
    }


def _record(i, name, angle, seed, open_run: LoopResult, closed: LoopResult) -> dict:
    return {
        "run": i + 1,
        "part": name,
        "goal_angle_deg": math.degrees(angle),
        "seed": seed,
        "open_error_deg": math.degrees(open_run.final_error),
        "open_outcome": open_run.outcome,
        "open_reason": open_run.reason,
        "closed_error_deg": math.degrees(closed.final_error),
        "closed_measured_deg": math.degrees(closed.measured_error),
        "closed_outcome": closed.outcome,
        "closed_reason": closed.reason,
        "replans": closed.replans,
        "disturbances": len(closed.disturbances),
        "open_disturbances": len(open_run.disturbances),
        "recover_s": list(closed.recover_s),
        "sim_s": closed.sim_s,
        "wall_s": open_run.wall_s + closed.wall_s,
    }


def summarise(records: Sequence[dict]) -> dict:
    """Shares within the target, median replans, recovery times."""
    n = len(records)
    closed_ok = sum(r["closed_error_deg"] <= TARGET_DEG for r in records)
    open_ok = sum(r["open_error_deg"] <= TARGET_DEG for r in records)
    recover = [t for r in records for t in r["recover_s"]]
    return {
        "runs": n,
        "closed_within": closed_ok,
        "open_within": open_ok,
        "closed_share": closed_ok / n if n else math.nan,
        "open_share": open_ok / n if n else math.nan,
        "median_replans": statistics.median(r["replans"] for r in records) if n else math.nan,
        "max_replans": max((r["replans"] for r in records), default=0),
        "runs_with_disturbance": sum(r["disturbances"] > 0 for r in records),
        "recover_median_s": statistics.median(recover) if recover else math.nan,
        "recover_max_s": max(recover) if recover else math.nan,
        "recoveries": len(recover),
        "failed_reasons": [
            r["closed_reason"] for r in records if r["closed_outcome"] != "succeeded"
        ],
    }


def format_closed_loop(res: dict) -> str:
    """Markdown: the summary with PASS/MISS, then one row per run."""
    s = res["summary"]
    n = s["runs"]
    target = target_share(res["config"]["profile"])
    verdict = "PASS" if n and s["closed_share"] >= target else "MISS"
    lines = [
        f"Profile `{res['config']['profile']}`, {n} runs (seed {res['config']['seed']}), "
        f"parts: {', '.join(res['config']['parts'])}; {res['elapsed_s']:.0f} s.",
        "",
        "| figure | closed loop | open loop | target |",
        "| --- | --- | --- | --- |",
        f"| within {TARGET_DEG:g}° of the goal (true pose) | {s['closed_within']}/{n} "
        f"({100 * s['closed_share']:.0f} %) | {s['open_within']}/{n} "
        f"({100 * s['open_share']:.0f} %) | ≥ {100 * target:.0f} % closed: **{verdict}** |",
        f"| median replans per run (max) | {s['median_replans']:g} ({s['max_replans']}) | 0 | — |",
        f"| runs with a disturbance that fired | {s['runs_with_disturbance']}/{n} | | — |",
        f"| slip → replanned motion starts, median (max) [sim s] | "
        f"{s['recover_median_s']:.1f} ({s['recover_max_s']:.1f}), {s['recoveries']} recoveries "
        "| — | — |",
        "",
        "| run | part | goal | open error | open outcome | closed error | replans "
        "| disturbances | closed outcome |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for r in res["runs"]:
        outcome = r["closed_outcome"] + (f": {r['closed_reason']}" if r["closed_reason"] else "")
        open_reason = r.get("open_reason", "")
        open_outcome = r["open_outcome"] + (f": {open_reason}" if open_reason else "")
        lines.append(
            f"| {r['run']} | {r['part']} | {r['goal_angle_deg']:.0f}° | "
            f"{r['open_error_deg']:.2f}° | {open_outcome} | {r['closed_error_deg']:.2f}° | "
            f"{r['replans']} | {r['disturbances']} | {outcome} |"
        )
    return "\n".join(lines)


def add_closed_loop_arguments(p) -> None:
    p.add_argument(
        "--runs", type=int, default=None, help="seeded runs (default 30; 2 with --quick)"
    )
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--profile", default="realistic", help="disturbance profile (default realistic)")
    p.add_argument(
        "--parts",
        default=None,
        help="comma-separated bundled parts and corpus families "
        f"(default {','.join(DEFAULT_PARTS)})",
    )
    p.add_argument("--quick", action="store_true", help="2 runs on cam with a small graph")
    p.add_argument("--cache-dir", type=Path, default=None, help="graph cache directory")
    p.add_argument(
        "--output",
        type=Path,
        default=None,
        help="directory whose benchmarks.md receives the closed-loop section (e.g. docs)",
    )
    p.add_argument("--json", type=Path, default=None, help="write every figure as JSON")


def main_closed_loop(args, argv: Sequence[str], clock) -> int:
    """Run ``probe-bench closed-loop`` from parsed arguments; exit status (0 also on MISS)."""
    cfg = ClosedLoopConfig(
        runs=args.runs or (2 if args.quick else 30),
        seed=args.seed,
        profile=args.profile,
        parts=tuple(args.parts.split(",")) if args.parts else DEFAULT_PARTS,
        quick=args.quick,
        cache_dir=args.cache_dir,
    )
    res = run_closed_loop(cfg, clock)
    text = format_closed_loop(res)
    print(text)
    if args.json:
        args.json.write_text(json.dumps(res, indent=1))
    if args.output is not None:
        command = "probe-bench " + " ".join(argv)
        stamp = time.strftime("%Y-%m-%d %H:%M")
        section = "closed-loop" if cfg.profile == "realistic" else f"closed-loop-{cfg.profile}"
        write_doc_section(
            args.output / "benchmarks.md",
            section,
            f"## Closed-loop benchmark, profile `{cfg.profile}`"
            f"{' — quick mode' if cfg.quick else ''}\n\n"
            f"Command: `{command}` ({stamp}).\n\n{text}\n",
        )
        clock(f"wrote {args.output / 'benchmarks.md'}")
    return 0
