"""The review timeline's axis and layout: :class:`TimeWarp` (time ↔ axis position), rows
of step labels that never overlap (:func:`label_lanes`), and frames spread evenly along the
axis (:func:`frame_indices`).

Shared by the page's data (:mod:`probe_cell.review.view`) and the static figures
(:mod:`probe_cell.review.figures`), so the PNG timeline, the GIF and the page's slider move
along the same axis. Times in seconds from the recording's first sample; the axis runs
from 0 to 1.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from probe_cell.review.data import StepSegment

__all__ = ["APPROACH_SHARE", "TAIL_SHARE", "TimeWarp", "frame_indices", "label_lanes"]

#: Largest share of the timeline's width given to the approach (before the first step) and
#: to what follows the last step; the manipulation gets the rest.
APPROACH_SHARE = 0.12
TAIL_SHARE = 0.05


@dataclass(frozen=True)
class TimeWarp:
    """A piecewise-linear map between time [s] and a timeline axis [0, 1].

    The approach before the first step and the time after the last one are squeezed to at
    most :data:`APPROACH_SHARE` and :data:`TAIL_SHARE` of the axis, so that the steps get
    the width; inside each phase the map is linear (equal times, equal widths).

    Attributes
    ----------
    knots_s : ndarray, shape (K,)
        Increasing times [s].
    knots_x : ndarray, shape (K,)
        Their axis positions, increasing from 0 to 1.
    """

    knots_s: np.ndarray
    knots_x: np.ndarray

    @classmethod
    def for_run(
        cls,
        segments: Sequence[StepSegment],
        end_s: float,
        *,
        approach_share: float = APPROACH_SHARE,
        tail_share: float = TAIL_SHARE,
    ) -> TimeWarp:
        """The axis of a run of ``end_s`` seconds whose steps are ``segments``."""
        end_s = max(float(end_s), 1e-9)
        if not segments:
            return cls(np.array([0.0, end_s]), np.array([0.0, 1.0]))
        a = min(max(segments[0].start_s, 0.0), end_s)
        b = min(max(segments[-1].end_s, a), end_s)
        xa = min(a / end_s, approach_share)
        xb = 1.0 - min((end_s - b) / end_s, tail_share)
        knots = [(0.0, 0.0), (a, xa), (b, xb), (end_s, 1.0)]
        # Drop knots that coincide with their predecessor (no approach, no tail).
        kept = [knots[0]] + [k for p, k in itertools.pairwise(knots) if k[0] > p[0]]
        s, x = np.array(kept).T
        return cls(s, x)

    @property
    def approach_s(self) -> float:
        """Length of the squeezed approach [s] (0 without one)."""
        return float(self.knots_s[1]) if self.knots_s.size == 4 else 0.0

    def to_axis(self, t_s: np.ndarray | float) -> np.ndarray:
        """Axis position of each time (clamped to [0, 1])."""
        return np.interp(t_s, self.knots_s, self.knots_x)

    def to_time(self, x: np.ndarray | float) -> np.ndarray:
        """Time of each axis position [s] (the inverse of :meth:`to_axis`)."""
        return np.interp(x, self.knots_x, self.knots_s)


def label_lanes(x0: Sequence[float], x1: Sequence[float], gap: float = 0.0) -> list[int]:
    """Rows for labels so that no two in a row overlap: ``lanes[i]`` for label ``[x0, x1]``.

    Greedy in order of ``x0``: each label goes to the lowest row whose last label ends at
    least ``gap`` before it starts (optimal for intervals: as many rows as the largest
    pile-up of labels).
    """
    order = sorted(range(len(x0)), key=lambda i: (x0[i], x1[i]))
    row_end: list[float] = []
    lanes = [0] * len(x0)
    for i in order:
        row = next((r for r, end in enumerate(row_end) if end + gap <= x0[i]), len(row_end))
        if row == len(row_end):
            row_end.append(x1[i])
        row_end[row] = x1[i]
        lanes[i] = row
    return lanes


def frame_indices(times_s: np.ndarray, max_frames: int) -> np.ndarray:
    """Indices of at most ``max_frames`` samples evenly spread in time (first and last kept).

    Parameters
    ----------
    times_s : ndarray, shape (N,)
        Sorted sample times [s] (or any increasing axis, such as :meth:`TimeWarp.to_axis`).
    max_frames : int
        Upper bound of the frame count (≥ 1).

    Returns
    -------
    ndarray of int, shape (F,)
        Strictly increasing indices into ``times_s``, ``F <= min(N, max_frames)``.
    """
    if max_frames < 1:
        raise ValueError(f"max_frames must be >= 1, got {max_frames!r}")
    n = times_s.size
    if n == 0:
        return np.zeros(0, dtype=np.int64)
    if n <= max_frames:
        return np.arange(n)
    targets = np.linspace(times_s[0], times_s[-1], max_frames)
    idx = np.clip(np.searchsorted(times_s, targets), 0, n - 1)
    return np.unique(idx)
