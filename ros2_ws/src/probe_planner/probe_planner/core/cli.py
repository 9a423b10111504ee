"""``probe-plan``: plan a reorientation offline (no ROS graph), print it, write JSON.

Example::

    probe-plan --object bracket --start 0,0,0,1 --goal 0.7071,0,0,0.7071 --output plan.json

Exit status: 0 on success, 2 for a bad request (message on stderr), 3 when no plan
exists, 4 on a time-out.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from probe_planner.core.errors import (
    InvalidRequestError,
    NoPathError,
    PlannerError,
    PlanningTimeoutError,
    UnknownObjectError,
)
from probe_planner.core.graph import default_cache_dir
from probe_planner.core.objects import bundled_object_names, resolve_object
from probe_planner.core.params import PlannerParams
from probe_planner.core.plan import plan_to_json
from probe_planner.core.planner import Planner, PlanRequest
from probe_planner.core.probes import default_probe_set, load_probe_set


def floats_arg(text: str, n: int, what: str, *, finite: bool = True) -> tuple[float, ...]:
    """``n`` comma-separated numbers (argparse type helper shared with probe-plan-client)."""
    try:
        values = tuple(float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"{what} must be {n} comma-separated numbers") from None
    if len(values) != n:
        raise argparse.ArgumentTypeError(f"{what} must be {n} comma-separated numbers")
    if finite and not all(np.isfinite(values)):
        raise argparse.ArgumentTypeError(f"{what} must be finite, got {text}")
    return values


def _quat_arg(text: str) -> tuple[float, ...]:
    q = np.array(floats_arg(text, 4, "a quaternion x,y,z,w"))
    norm = np.linalg.norm(q)
    if norm < 1e-9:
        raise argparse.ArgumentTypeError("the zero quaternion is not a rotation")
    if abs(norm - 1) > 1e-3:
        raise argparse.ArgumentTypeError(f"quaternion {text} is not unit (|q| = {norm:.4f})")
    return tuple(q / norm)


def grasp_arg(text: str) -> tuple[int, ...]:
    """A grasp: 4 comma-separated contact ids, one per probe (0 = idle)."""
    try:
        values = tuple(int(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError("a grasp is 4 comma-separated contact ids") from None
    if len(values) != 4:
        raise argparse.ArgumentTypeError("a grasp is 4 comma-separated contact ids")
    return values


def _load_object(text: str):
    """A bundled name, or a mesh file path (the local operator may name any file)."""
    if text in bundled_object_names():
        return resolve_object(text)
    path = Path(text)
    if not path.is_file():
        raise UnknownObjectError(
            f"{text!r} is neither a bundled object ({', '.join(bundled_object_names())}) "
            "nor an existing mesh file"
        )
    return resolve_object(path.name, objects_dir=path.parent)


def add_query_arguments(p: argparse.ArgumentParser, quat_type, finite: bool = True) -> None:
    """--start, --goal, --start-position, --goal-position, --start-grasp (shared by CLIs)."""

    def position(text: str) -> tuple[float, ...]:
        return floats_arg(text, 3, "a position", finite=finite)

    p.add_argument(
        "--start",
        type=quat_type,
        default=(0.0, 0.0, 0.0, 1.0),
        help="start orientation x,y,z,w (default identity)",
    )
    p.add_argument("--goal", type=quat_type, required=True, help="goal orientation x,y,z,w")
    p.add_argument(
        "--start-position",
        type=position,
        default=(0.0, 0.0, 0.0),
        help="object position at the start x,y,z [µm] (default 0,0,0)",
    )
    p.add_argument(
        "--goal-position",
        type=position,
        default=None,
        help="object position at the goal x,y,z [µm] (default: the start position)",
    )
    p.add_argument(
        "--start-grasp",
        type=grasp_arg,
        default=None,
        help="contact id per probe 1..4 (0 = idle), e.g. 3,17,0,29 (default: planner chooses)",
    )


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="probe-plan",
        description="Plan an in-hand reorientation with four probes (offline, no ROS).",
    )
    p.add_argument(
        "--object",
        required=True,
        help=f"bundled object ({', '.join(bundled_object_names())}) or mesh path",
    )
    add_query_arguments(p, _quat_arg)
    p.add_argument("--sampling", choices=("octa", "ico"), default="octa")
    p.add_argument("--generations", type=int, default=4)
    p.add_argument(
        "--no-adhesion",
        action="store_true",
        help="ignore adhesion (default: worst-case adhesion model)",
    )
    p.add_argument(
        "--contacts",
        type=int,
        default=PlannerParams.n_contacts,
        help="target number of contact points n_c",
    )
    p.add_argument("--probes", type=Path, default=None, help="probe layout YAML")
    p.add_argument("--time-limit", type=float, default=None, help="search time limit [s]")
    p.add_argument(
        "--cache-dir",
        type=Path,
        default=None,
        help="graph cache directory (default $PROBE_PLANNER_CACHE or ~/.cache/probe_planner)",
    )
    p.add_argument("--no-cache", action="store_true", help="always rebuild the graph")
    p.add_argument("--output", type=Path, default=None, help="write the probe-plan/1 JSON here")
    p.add_argument("--quiet", action="store_true", help="no progress output")
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)

    def progress(line: str) -> None:
        if not args.quiet:
            print(f"[probe-plan] {line}", file=sys.stderr, flush=True)

    try:
        obj = _load_object(args.object)
        probes = load_probe_set(args.probes) if args.probes else default_probe_set()
        params = PlannerParams(
            sampling=args.sampling,
            generations=args.generations,
            adhesion=not args.no_adhesion,
            n_contacts=args.contacts,
        )
        cache = None if args.no_cache else (args.cache_dir or default_cache_dir())
        planner = Planner(obj, probes, params, cache_dir=cache, progress=progress)
        request = PlanRequest(
            start_orientation=args.start,
            goal_orientation=args.goal,
            start_position=args.start_position,
            goal_position=args.goal_position or args.start_position,
            start_grasp=args.start_grasp,
            time_limit=args.time_limit,
        )
        plan = planner.plan(request)
    except NoPathError as exc:
        print(f"probe-plan: no plan: {exc}", file=sys.stderr)
        return 3
    except PlanningTimeoutError as exc:
        print(f"probe-plan: time-out: {exc}", file=sys.stderr)
        return 4
    except (InvalidRequestError, PlannerError) as exc:
        print(f"probe-plan: error [{exc.code}]: {exc}", file=sys.stderr)
        return 2
    print(plan.summary())
    if args.output:
        args.output.parent.mkdir(parents=True, exist_ok=True)
        args.output.write_text(plan_to_json(plan))
        print(f"plan written to {args.output}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
