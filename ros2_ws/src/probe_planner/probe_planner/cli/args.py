"""Command-line arguments as users type them: one parser and one policy for every entry point.

``probe-plan``, ``probe-plan-client`` and ``probe-cell`` read orientations, positions and
grasps with these helpers, so the three accept (and refuse) exactly the same text:

- numbers are comma-separated, finite (``nan`` and ``inf`` are refused);
- a quaternion is ``x,y,z,w``, checked by the cell's one policy
  (:func:`probe_common.rotations.checked_quaternion`, hand-typed tolerance): the zero
  quaternion is refused; a norm within :data:`~probe_common.rotations.HAND_TYPED_TOLERANCE`
  of 1 is what hand-typed digits give (``0.7071,0,0,0.7071``) and is normalised; any other
  norm is refused with the norm in the message;
- a position is ``x,y,z`` [µm];
- a grasp is four contact ids ``c1,c2,c3,c4`` (probe 1..4, 0 = idle);
- a value may start with a minus sign: ``--start -0.4477,0.3610,-0.7105,0.4055`` works.
  Plain argparse takes any word starting with ``-`` that is not a plain negative number
  for an option (and then says ``expected one argument``); :class:`ArgumentParser` joins
  such a number list to the option before argparse sees it.

No ROS here: ``probe-plan`` uses it without a ROS installation.
"""

from __future__ import annotations

import argparse
import math
import re
import sys
from pathlib import Path

# Only light modules at import time: ``--help`` must answer without the mesh stack
# (trimesh, scipy); what reads or checks values imports the rest when it runs.
from probe_planner.core.errors import UnknownObjectError
from probe_planner.core.intake import BUNDLED_OBJECTS, EXTENT_RANGE, UNITS, scale_from_units
from probe_planner.core.params import PlannerParams

# A word that starts like a negative number (``-0.4,...``, ``-.5``, ``-1e-3``, ``-inf``):
# never an option of ours, so it is the value of the option before it.
_NEGATIVE_NUMBER = re.compile(r"^-(\d|\.\d|inf|nan)", re.IGNORECASE)


class ArgumentParser(argparse.ArgumentParser):
    """``argparse.ArgumentParser`` that accepts values with a leading minus sign.

    ``--start -0.4,0.3,-0.7,0.4`` is rewritten to ``--start=-0.4,0.3,-0.7,0.4`` when
    ``--start`` (or an unambiguous abbreviation of it) takes one value, before argparse
    parses the words; everything after ``--`` is left alone.
    """

    def parse_known_args(self, args=None, namespace=None):
        words = sys.argv[1:] if args is None else list(args)
        return super().parse_known_args(self._join_negative_values(words), namespace)

    def _takes_one_value(self, word: str) -> bool:
        if not word.startswith("-") or "=" in word:
            return False
        actions = self._option_string_actions
        action = actions.get(word)
        if action is None and word.startswith("--") and self.allow_abbrev:
            matches = {actions[s] for s in actions if s.startswith(word)}
            action = matches.pop() if len(matches) == 1 else None
        return action is not None and action.nargs in (None, "?")

    def _join_negative_values(self, words: list[str]) -> list[str]:
        out: list[str] = []
        i = 0
        while i < len(words):
            word = words[i]
            if word == "--":
                out.extend(words[i:])
                break
            nxt = words[i + 1] if i + 1 < len(words) else None
            if nxt is not None and _NEGATIVE_NUMBER.match(nxt) and self._takes_one_value(word):
                out.append(f"{word}={nxt}")
                i += 2
                continue
            out.append(word)
            i += 1
        return out


def floats_arg(text: str, n: int, what: str) -> tuple[float, ...]:
    """``n`` comma-separated finite numbers (an argparse ``type``).

    Raises
    ------
    argparse.ArgumentTypeError
        Not ``n`` numbers, or a NaN/inf among them (the message names ``what``).
    """
    try:
        values = tuple(float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"{what} must be {n} comma-separated numbers, got {text!r}"
        ) from None
    if len(values) != n:
        raise argparse.ArgumentTypeError(
            f"{what} must be {n} comma-separated numbers, got {len(values)}: {text!r}"
        )
    if not all(math.isfinite(v) for v in values):
        raise argparse.ArgumentTypeError(f"{what} must be finite, got {text}")
    return values


def quaternion_arg(text: str) -> tuple[float, float, float, float]:
    """A unit quaternion ``x,y,z,w`` as typed by hand (an argparse ``type``).

    Returns
    -------
    tuple of 4 float
        Normalised when the norm is within
        :data:`~probe_common.rotations.HAND_TYPED_TOLERANCE` of 1.

    Raises
    ------
    argparse.ArgumentTypeError
        Not 4 finite numbers, the zero quaternion, or a norm further from 1.
    """
    q = floats_arg(text, 4, "a quaternion x,y,z,w")
    from probe_common.rotations import HAND_TYPED_TOLERANCE, checked_quaternion

    return checked_quaternion(
        q, f"quaternion {text}", tolerance=HAND_TYPED_TOLERANCE, error=argparse.ArgumentTypeError
    )


def position_arg(text: str) -> tuple[float, float, float]:
    """A position ``x,y,z`` [µm] (an argparse ``type``)."""
    x, y, z = floats_arg(text, 3, "a position x,y,z")
    return (x, y, z)


def grasp_arg(text: str) -> tuple[int, int, int, int]:
    """A grasp: 4 comma-separated contact ids, one per probe (0 = idle)."""
    try:
        values = tuple(int(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError("a grasp is 4 comma-separated contact ids") from None
    if len(values) != 4:
        raise argparse.ArgumentTypeError("a grasp is 4 comma-separated contact ids")
    a, b, c, d = values
    return (a, b, c, d)


def add_query_arguments(p: argparse.ArgumentParser, *, start_grasp: bool = True) -> None:
    """--start, --goal, --start-position, --goal-position (and --start-grasp)."""
    p.add_argument(
        "--start",
        type=quaternion_arg,
        default=(0.0, 0.0, 0.0, 1.0),
        help="start orientation x,y,z,w (default identity; a leading minus is fine)",
    )
    p.add_argument("--goal", type=quaternion_arg, required=True, help="goal orientation x,y,z,w")
    p.add_argument(
        "--start-position",
        type=position_arg,
        default=(0.0, 0.0, 0.0),
        help="object position at the start x,y,z [µm] (default 0,0,0)",
    )
    p.add_argument(
        "--goal-position",
        type=position_arg,
        default=None,
        help="object position at the goal x,y,z [µm] (default: the start position)",
    )
    if start_grasp:
        p.add_argument(
            "--start-grasp",
            type=grasp_arg,
            default=None,
            help="contact id per probe 1..4 (0 = idle), e.g. 3,17,0,29 (default: planner chooses)",
        )


def add_mesh_arguments(p: argparse.ArgumentParser) -> None:
    """--units and --body: how a user's mesh file is read."""
    p.add_argument(
        "--units",
        choices=tuple(UNITS),
        default=None,
        help="length unit of the mesh file (default um; CAD files are mostly mm)",
    )
    p.add_argument(
        "--body",
        type=int,
        default=None,
        metavar="K",
        help="plan for body K (1 = largest) of a file holding several separate bodies",
    )


def add_object_arguments(p: argparse.ArgumentParser) -> None:
    """--object (bundled name or mesh path) and how the file is read (--units, --body,
    --no-size-check): the part options of the offline tools (``probe-plan``,
    ``probe-layout``)."""
    p.add_argument(
        "--object",
        required=True,
        help=f"bundled object ({', '.join(BUNDLED_OBJECTS)}) or mesh path",
    )
    add_mesh_arguments(p)
    p.add_argument(
        "--no-size-check",
        action="store_true",
        help=f"accept parts outside {EXTENT_RANGE[0]:g} µm to {EXTENT_RANGE[1] / 1000:g} mm",
    )


def load_object_from_args(args: argparse.Namespace):
    """The part of :func:`add_object_arguments`: a bundled name, or a mesh file path (the
    local operator may name any file). Raises UnknownObjectError or MeshError."""
    from probe_planner.core.objects import resolve_object

    text = args.object
    read = {
        "scale": scale_from_units(args.units),
        "body": args.body,
        "extent_range": None if args.no_size_check else EXTENT_RANGE,
    }
    if text in BUNDLED_OBJECTS:
        # Bundled objects are drawn in µm whatever --units says (resolve_object).
        return resolve_object(text, **read)
    path = Path(text)
    if not path.is_file():
        raise UnknownObjectError(
            f"{text!r} is neither a bundled object ({', '.join(BUNDLED_OBJECTS)}) "
            "nor an existing mesh file"
        )
    return resolve_object(path.name, objects_dir=path.parent, **read)


def add_graph_arguments(p: argparse.ArgumentParser) -> None:
    """``--contacts`` (n_c) and the graph cache options (``--cache-dir``, ``--no-cache``)."""
    p.add_argument(
        "--contacts",
        type=int,
        default=PlannerParams.n_contacts,
        help="target number of contact points n_c (a graph that comes out split is built "
        "again on 1.5 × n_c at a finer spacing: docs/objects-and-contacts.md)",
    )
    p.add_argument(
        "--cache-dir",
        type=Path,
        default=None,
        help="graph cache directory (default $PROBE_PLANNER_CACHE or ~/.cache/probe_planner)",
    )
    p.add_argument("--no-cache", action="store_true", help="always rebuild the graph")


def cache_dir_from_args(args: argparse.Namespace) -> Path | None:
    """The cache directory :func:`add_graph_arguments` selected (None: no cache)."""
    from probe_planner.core.graph_cache import default_cache_dir

    return None if args.no_cache else (args.cache_dir or default_cache_dir())
