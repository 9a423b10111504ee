"""``probe-plan``: plan a reorientation offline (no ROS graph), print it, write JSON.

Example::

    probe-plan --object bracket --start 0,0,0,1 --goal 0.7071,0,0,0.7071 --output plan.json
    probe-plan --object part.stl --units mm --start -0.4477,0.3610,-0.7105,0.4055 --goal ...

Exit status: 0 on success, 2 for a bad request or a part that cannot be used (one line
on stderr: ``probe-plan: error [CODE]: ...``), 3 when no plan exists (one line: ``probe-plan:
no plan [NO_PATH/KIND]: why; counts; closest reachable orientation``; with ``--output`` a
``probe-no-plan/1`` JSON document is written instead of the plan), 4 on a time-out, 1 on an
internal error (a bug: one line, no traceback).
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

from probe_planner.cli.args import (
    ArgumentParser,
    add_graph_arguments,
    add_object_arguments,
    add_query_arguments,
    cache_dir_from_args,
    load_object_from_args,
)
from probe_planner.core.errors import (
    InvalidRequestError,
    NoPathError,
    PlannerError,
    PlanningTimeoutError,
)
from probe_planner.core.params import PlannerParams

# The planning stack (numpy, scipy, trimesh, numba) is imported by main() once the
# arguments are read: `probe-plan --help` and a bad argument answer without it.


def build_parser() -> argparse.ArgumentParser:
    p = ArgumentParser(
        prog="probe-plan",
        description="Plan an in-hand reorientation with four probes (offline, no ROS).",
    )
    add_object_arguments(p)
    add_query_arguments(p)
    p.add_argument("--sampling", choices=("octa", "ico"), default="octa")
    p.add_argument(
        "--generations",
        type=int,
        default=PlannerParams.generations,
        help=f"generations N of the SO(3) sampling (default {PlannerParams.generations}: "
        "with the default θ_samp all of SO(3); the paper's is 4 at 30°)",
    )
    p.add_argument(
        "--theta-samp",
        type=float,
        default=math.degrees(PlannerParams.theta_samp),
        help=f"rotation step θ_samp between generations [deg] (default "
        f"{math.degrees(PlannerParams.theta_samp):g}; the paper's is 30); N·θ_samp ≤ 180",
    )
    p.add_argument(
        "--no-adhesion",
        action="store_true",
        help="ignore adhesion (default: worst-case adhesion model)",
    )
    add_graph_arguments(p)
    p.add_argument("--probes", type=Path, default=None, help="probe layout YAML")
    p.add_argument("--time-limit", type=float, default=None, help="search time limit [s]")
    p.add_argument(
        "--goal-symmetry",
        choices=(
            "auto",
            "none",
        ),  # core.request.GOAL_SYMMETRY_MODES (not imported: --help stays light)
        default="auto",
        help="auto (default): end at the cheapest orientation equivalent to the goal under "
        "the part's rotational symmetry, detected on its surface (none when it has none); "
        "none: the goal as given",
    )
    p.add_argument(
        "--goal-tolerance-deg",
        type=float,
        default=0.0,
        help="the plan may end within this angle of the goal [deg] (default 0: exact)",
    )
    p.add_argument(
        "--output",
        type=Path,
        default=None,
        help="write the probe-plan/1 JSON here (probe-no-plan/1 when no plan exists)",
    )
    p.add_argument(
        "--trajectory",
        type=Path,
        default=None,
        help="also write the plan's motion from the stages' home as a joint trajectory "
        "(probe-joint-trajectory/1 JSON: the twelve axes, m, m/s, time_from_start, and the "
        "gait and contact markers; docs/driver.md)",
    )
    p.add_argument("--quiet", action="store_true", help="no progress output")
    return p


def _one_line(text: str) -> str:
    return " ".join(str(text).split())


def _write(path: Path, text: str, what: str) -> bool:
    """Write an output file; False (and one line on stderr) when the file system refuses."""
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)
    except OSError as exc:
        print(f"probe-plan: cannot write {what} to {path}: {exc.strerror or exc}", file=sys.stderr)
        return False
    return True


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    from probe_common.probes import default_probe_set, load_probe_set
    from probe_planner.core.diagnosis import no_plan_to_json
    from probe_planner.core.plan import plan_to_json
    from probe_planner.core.planner import Planner
    from probe_planner.core.request import PlanRequest

    def progress(line: str) -> None:
        if not args.quiet:
            print(f"[probe-plan] {line}", file=sys.stderr, flush=True)

    obj = request = None
    try:
        obj = load_object_from_args(args)
        for repair in obj.repairs:
            progress(f"{obj.name}: {repair}")
        probes = load_probe_set(args.probes) if args.probes else default_probe_set()
        if not (0 < args.theta_samp and args.generations * args.theta_samp <= 180 + 1e-9):
            raise InvalidRequestError(
                f"--generations {args.generations} × --theta-samp {args.theta_samp:g}° must be "
                "at most 180° (the half-turn)"
            )
        params = PlannerParams(
            sampling=args.sampling,
            generations=args.generations,
            theta_samp=math.radians(args.theta_samp),
            adhesion=not args.no_adhesion,
            n_contacts=args.contacts,
        )
        cache = cache_dir_from_args(args)
        planner = Planner(obj, probes, params, cache_dir=cache, progress=progress)
        request = PlanRequest(
            start_orientation=args.start,
            goal_orientation=args.goal,
            start_position=args.start_position,
            goal_position=args.goal_position or args.start_position,
            start_grasp=args.start_grasp,
            time_limit=args.time_limit,
            goal_tolerance=math.radians(args.goal_tolerance_deg),
            goal_symmetry=args.goal_symmetry,
        )
        plan = planner.plan(request)
    except NoPathError as exc:
        kind = f"/{exc.diagnosis.kind.value}" if exc.diagnosis is not None else ""
        print(f"probe-plan: no plan [{exc.code}{kind}]: {_one_line(exc)}", file=sys.stderr)
        if args.output and request is not None:
            text = no_plan_to_json(exc, request, object_name=obj.name, mesh=obj.source)
            if _write(args.output, text, "the no-plan report"):
                print(f"no-plan report written to {args.output}", file=sys.stderr)
        return 3
    except PlanningTimeoutError as exc:
        print(f"probe-plan: time-out [{exc.code}]: {_one_line(exc)}", file=sys.stderr)
        return 4
    except PlannerError as exc:
        print(f"probe-plan: error [{exc.code}]: {_one_line(exc)}", file=sys.stderr)
        return 2
    except Exception as exc:  # a bug: say so on one line rather than with a traceback
        print(
            f"probe-plan: internal error [INTERNAL]: {type(exc).__name__}: {_one_line(exc)}",
            file=sys.stderr,
        )
        return 1
    print(plan.summary())
    if args.output:
        if not _write(args.output, plan_to_json(plan), "the plan"):
            return 2
        print(f"plan written to {args.output}")
    if args.trajectory:
        import json

        from probe_driver.errors import PlanRejectedError
        from probe_planner.cli.trajectory import trajectory_document

        try:
            document = trajectory_document(planner, plan)
        except PlanRejectedError as exc:
            print(f"probe-plan: no trajectory: {_one_line(exc)}", file=sys.stderr)
            return 2
        if not _write(args.trajectory, json.dumps(document), "the trajectory"):
            return 2
        print(
            f"trajectory written to {args.trajectory} ({len(document['points'])} points, "
            f"{document['points'][-1]['time_from_start']:.3f} s, "
            f"{len(document['markers'])} markers)"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
