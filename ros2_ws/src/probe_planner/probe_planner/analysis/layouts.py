"""Candidate probe layouts, and ranking them for a part by measured reach.

A cell's four probes are mounted by hand, so the layout is a cell setting
(``probe_common/config/probes.yaml``, ``--probes``, the node's ``probes_config``). Which
layout reaches most depends on the part; :func:`rank_layouts` measures it (``probe-layout``)
and docs/reach.md says how the shipped default was chosen over a corpus of parts.

Geometry only enters through the four axes (unit, tip → body, world frame, z up); the other
probe settings (half-angle, length, stage travel, speeds) are taken from a template probe
set. Weight is neglected, so turning a whole layout changes nothing but the names of the
orientations: only the angles between the axes matter.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from probe_common.probes import ProbeSet
from probe_planner.analysis.reach import ReachSummary, measure_reach
from probe_planner.core.errors import ConfigError
from probe_planner.core.mesh import ObjectModel
from probe_planner.core.params import PlannerParams
from probe_planner.core.planner import Planner

__all__ = [
    "DEFAULT_LAYOUT",
    "LayoutCandidate",
    "LayoutScore",
    "candidate_layouts",
    "probe_set_with_axes",
    "rank_layouts",
]

#: Name of the shipped default (``probe_common/config/probes.yaml``).
DEFAULT_LAYOUT = "square"

Progress = Callable[[str], None]


def _azimuths(elevations_deg, azimuths_deg) -> np.ndarray:
    e = np.radians(np.asarray(elevations_deg, dtype=float))
    t = np.radians(np.asarray(azimuths_deg, dtype=float))
    return np.stack([np.cos(e) * np.cos(t), np.cos(e) * np.sin(t), np.sin(e)], axis=1)


@dataclass(frozen=True, eq=False)
class LayoutCandidate:
    """A named probe layout.

    Attributes
    ----------
    name : str
    description : str
    axes_world : ndarray, shape (4, 3)
        Unit axes, tip → body, world frame (z up), probes 1..4.
    """

    name: str
    description: str
    axes_world: np.ndarray


def candidate_layouts() -> tuple[LayoutCandidate, ...]:
    """The layouts ``probe-layout`` compares (all pass the axis-separation rule at φ = π/6).

    Families: two opposed pairs in a plane (``square``, ``rhombus-70``); four probes from
    above at one elevation (``crown-15``, ``crown-30``: the opposed pairs open up);
    alternately above and below (``twist-15``, ``twist-25``, bridging the square and the
    tetrahedron); three around and one from above (``tripod-top``, ``tripod-20-top``); and
    the ``tetrahedral`` layout (every pair 109.47° apart).
    """
    az = (0.0, 90.0, 180.0, 270.0)
    beta = 70.0
    return (
        LayoutCandidate(
            "square",
            "four probes in the horizontal plane, azimuths 0/90/180/270° (two opposed pairs)",
            _azimuths((0, 0, 0, 0), az),
        ),
        LayoutCandidate(
            "rhombus-70",
            "two opposed horizontal pairs 70° apart",
            _azimuths((0, 0, 0, 0), (0.0, beta, 180.0, 180.0 + beta)),
        ),
        LayoutCandidate(
            "crown-15", "four probes from above at 15° elevation", _azimuths((15,) * 4, az)
        ),
        LayoutCandidate(
            "crown-30", "four probes from above at 30° elevation", _azimuths((30,) * 4, az)
        ),
        LayoutCandidate(
            "twist-15",
            "alternately 15° above and below the horizontal plane",
            _azimuths((15, -15, 15, -15), az),
        ),
        LayoutCandidate(
            "twist-25",
            "alternately 25° above and below the horizontal plane",
            _azimuths((25, -25, 25, -25), az),
        ),
        LayoutCandidate(
            "tripod-top",
            "three horizontal probes 120° apart and one vertical from above",
            _azimuths((0, 0, 0, 90), (0.0, 120.0, 240.0, 0.0)),
        ),
        LayoutCandidate(
            "tripod-20-top",
            "three probes 120° apart from 20° below, one vertical from above",
            _azimuths((-20, -20, -20, 90), (0.0, 120.0, 240.0, 0.0)),
        ),
        LayoutCandidate(
            "tetrahedral",
            "two from above, two from below, every pair 109.47° apart",
            _azimuths(
                (math.degrees(math.asin(1 / math.sqrt(3))),) * 2
                + (-math.degrees(math.asin(1 / math.sqrt(3))),) * 2,
                (45.0, 225.0, 135.0, 315.0),
            ),
        ),
    )


def probe_set_with_axes(template: ProbeSet, axes_world: np.ndarray) -> ProbeSet:
    """``template`` with its four axes replaced (validated like a YAML layout).

    Parameters
    ----------
    template : ProbeSet
        Supplies every setting but the axes.
    axes_world : ndarray, shape (4, 3)
        New axes, tip → body, world frame (normalised).

    Raises
    ------
    ConfigError
        Wrong shape, or two axes too close for the cones (``ProbeSet.from_dict``).
    """
    axes = np.asarray(axes_world, dtype=float)
    if axes.shape != (len(template), 3):
        raise ConfigError(f"axes_world must have shape ({len(template)}, 3), got {axes.shape}")
    data = template.to_dict()
    for entry, axis in zip(data["probes"], axes, strict=True):
        entry["axis"] = (axis / np.linalg.norm(axis)).tolist()
    return ProbeSet.from_dict(data)


@dataclass(frozen=True)
class LayoutScore:
    """A layout's reach on one part.

    Attributes
    ----------
    candidate : LayoutCandidate
    probes : ProbeSet
    reach : ReachSummary
    nodes : int
        Nodes of its graph.
    build_s : float
        Wall time to build (or load) its planner [s].
    """

    candidate: LayoutCandidate
    probes: ProbeSet
    reach: ReachSummary
    nodes: int
    build_s: float

    def sort_key(self) -> tuple:
        """Most pairs solved first; then the cheaper plans (median cost) win."""
        costs = self.reach.costs()
        median = float(np.median(costs)) if len(costs) else math.inf
        return (-self.reach.solved, -self.reach.necessary, median)


def rank_layouts(
    obj: ObjectModel,
    template: ProbeSet,
    params: PlannerParams,
    pairs: np.ndarray,
    *,
    candidates: tuple[LayoutCandidate, ...] | None = None,
    cache_dir: Path | None = None,
    progress: Progress = lambda _: None,
) -> list[LayoutScore]:
    """Build a planner per candidate layout, plan every pair, best layout first.

    Parameters
    ----------
    obj : ObjectModel
    template : ProbeSet
        Probe settings other than the axes.
    params : PlannerParams
    pairs : ndarray, shape (n, 2, 4)
        Start/goal quaternions ``[x, y, z, w]`` (e.g. ``reach.haar_pairs``).
    candidates : tuple of LayoutCandidate, optional
        Default: :func:`candidate_layouts`.
    cache_dir : Path, optional
        Graph cache (a second ranking of the same part is then quick).
    progress : callable(str)
    """
    scores = []
    for cand in candidates or candidate_layouts():
        probes = probe_set_with_axes(template, cand.axes_world)
        t0 = time.perf_counter()
        planner = Planner(obj, probes, params, cache_dir=cache_dir)
        build_s = time.perf_counter() - t0
        progress(f"{cand.name}: graph of {planner.graph.n_nodes} nodes ({build_s:.1f} s)")
        reach = measure_reach(planner, pairs)
        progress(
            f"{cand.name}: {reach.solved}/{reach.pairs} pairs planned "
            f"({reach.necessary} with a grasp at both ends)"
        )
        scores.append(LayoutScore(cand, probes, reach, planner.graph.n_nodes, build_s))
        del planner  # one graph in memory at a time
    return sorted(scores, key=LayoutScore.sort_key)
