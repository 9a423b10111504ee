"""Reach: the share of start/goal orientation pairs a planner finds a plan for.

Reach is how we judge a probe layout for a part (``probe-layout``) and the planner over a
corpus of parts (``probe-bench reach``, docs/reach.md). Pairs are Haar-uniform random
orientations, so every region of SO(3) counts by its volume. A pair *meets the necessary
condition* when both of its orientations admit an eligible grasp (accessible, cones apart,
force closure): no planner can do better than the pairs that do.

Quaternions are ``[x, y, z, w]``, object→world; angles in radians; times in seconds.
"""

from __future__ import annotations

import time
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from probe_common.validators import is_integer
from probe_planner.core.errors import InvalidRequestError, PlannerError
from probe_planner.core.plan import Plan
from probe_planner.core.planner import Planner
from probe_planner.core.request import PlanRequest

__all__ = ["PairOutcome", "ReachSummary", "haar_pairs", "measure_reach"]

Progress = Callable[[str], None]


def _quiet(_: str) -> None:
    """The default progress callback: says nothing."""


def haar_pairs(n: int, rng: np.random.Generator) -> np.ndarray:
    """Seeded Haar-uniform random start/goal orientation pairs.

    Parameters
    ----------
    n : int
        Number of pairs (≥ 1).
    rng : numpy.random.Generator

    Returns
    -------
    ndarray, shape (n, 2, 4)
        ``[i, 0]`` start, ``[i, 1]`` goal; unit quaternions ``[x, y, z, w]``, object→world.
    """
    if not is_integer(n) or n < 1:
        raise InvalidRequestError(f"n must be an integer >= 1, got {n!r}")
    if not isinstance(rng, np.random.Generator):
        raise InvalidRequestError(f"rng must be a numpy.random.Generator, got {type(rng)!r}")
    return Rotation.random(2 * int(n), rng=rng).as_quat().reshape(int(n), 2, 4)


@dataclass(frozen=True)
class PairOutcome:
    """What the planner answered for one start/goal pair.

    Attributes
    ----------
    start, goal : tuple of 4 float
        Quaternions ``[x, y, z, w]``.
    start_graspable, goal_graspable : bool
        Whether an eligible grasp exists at the start / at the goal.
    kind : str
        ``"SOLVED"``, or why not: the no-path diagnosis kind when the planner gives one
        (e.g. ``"GOAL_UNREACHABLE"``), else the error code (``"NO_PATH"``, ``"TIMEOUT"``).
    message : str
        The planner's message for a failure, ``""`` when solved.
    cost : float
        Plan cost [rad] (NaN when not solved).
    time_s : float
        Wall time of ``Planner.plan`` [s].
    plan : Plan or None
        The plan, when asked for (``keep_plans``).
    cpu_s : float
        Process CPU time of ``Planner.plan`` [s]: what the query costs whatever else the
        machine runs (the planner is single-threaded, so on an idle machine ≈ ``time_s``).
    """

    start: tuple[float, float, float, float]
    goal: tuple[float, float, float, float]
    start_graspable: bool
    goal_graspable: bool
    kind: str
    message: str
    cost: float
    time_s: float
    plan: Plan | None = None
    cpu_s: float = float("nan")

    @property
    def solved(self) -> bool:
        return self.kind == "SOLVED"

    @property
    def necessary(self) -> bool:
        """Both ends admit an eligible grasp (a plan can exist only then)."""
        return self.start_graspable and self.goal_graspable


@dataclass(frozen=True)
class ReachSummary:
    """Outcomes of a set of pairs on one planner."""

    outcomes: tuple[PairOutcome, ...]

    @property
    def pairs(self) -> int:
        return len(self.outcomes)

    @property
    def solved(self) -> int:
        return sum(o.solved for o in self.outcomes)

    @property
    def necessary(self) -> int:
        """Pairs whose start and goal both admit an eligible grasp."""
        return sum(o.necessary for o in self.outcomes)

    @property
    def rate(self) -> float:
        """Solved share of all pairs (NaN for no pairs)."""
        return self.solved / self.pairs if self.pairs else float("nan")

    @property
    def rate_necessary(self) -> float:
        """Solved share of the pairs that meet the necessary condition."""
        n = self.necessary
        return sum(o.solved for o in self.outcomes if o.necessary) / n if n else float("nan")

    @property
    def kinds(self) -> Counter:
        """How many pairs ended in each kind (``"SOLVED"`` included)."""
        return Counter(o.kind for o in self.outcomes)

    def costs(self) -> np.ndarray:
        """Costs [rad] of the solved pairs."""
        return np.array([o.cost for o in self.outcomes if o.solved])

    def times(self) -> np.ndarray:
        """``Planner.plan`` wall times [s] of every pair."""
        return np.array([o.time_s for o in self.outcomes])


def failure_kind(error: PlannerError) -> str:
    """The no-path diagnosis kind of a planner error, else its error code."""
    diagnosis = getattr(error, "diagnosis", None)
    kind = getattr(diagnosis, "kind", None)
    if kind is not None:
        return str(getattr(kind, "value", kind))
    return error.code


def measure_reach(
    planner: Planner,
    pairs: np.ndarray,
    *,
    time_limit: float | None = None,
    keep_plans: bool = False,
    progress: Progress = _quiet,
) -> ReachSummary:
    """Plan every pair and record the outcome.

    Parameters
    ----------
    planner : Planner
    pairs : ndarray, shape (n, 2, 4)
        Start and goal quaternions ``[x, y, z, w]`` (:func:`haar_pairs`).
    time_limit : float, optional
        Search time limit per pair [s].
    keep_plans : bool
        Keep each plan in its outcome (for checking them afterwards).
    progress : callable(str)
        Receives one line per pair.
    """
    pairs = np.asarray(pairs, dtype=float)
    if pairs.ndim != 3 or pairs.shape[1:] != (2, 4):
        raise InvalidRequestError(f"pairs must have shape (n, 2, 4), got {pairs.shape}")
    outcomes = []
    for i, (q_s, q_g) in enumerate(pairs):
        start, goal = tuple(map(float, q_s)), tuple(map(float, q_g))
        graspable = (len(planner.eligible_at(q_s)) > 0, len(planner.eligible_at(q_g)) > 0)
        t0, c0 = time.perf_counter(), time.process_time()
        try:
            plan = planner.plan(PlanRequest(start, goal, time_limit=time_limit))
        except PlannerError as exc:
            elapsed, cpu = time.perf_counter() - t0, time.process_time() - c0
            outcome = PairOutcome(
                start, goal, *graspable, failure_kind(exc), str(exc), float("nan"), elapsed,
                cpu_s=cpu,
            )  # fmt: skip
        else:
            elapsed, cpu = time.perf_counter() - t0, time.process_time() - c0
            outcome = PairOutcome(
                start, goal, *graspable, "SOLVED", "", plan.cost_total, elapsed,
                plan if keep_plans else None, cpu,
            )  # fmt: skip
        outcomes.append(outcome)
        progress(f"pair {i + 1}/{len(pairs)}: {outcome.kind} ({elapsed * 1e3:.0f} ms)")
    return ReachSummary(tuple(outcomes))
