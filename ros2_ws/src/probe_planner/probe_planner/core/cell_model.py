"""The cell a manipulation graph is built from: its inputs and the orientation-independent
stability tables (force closure of every contact triple, worst-case pull-off resistance).

The inputs themselves (:class:`~probe_planner.core.cell_spec.CellSpec`) name the graph's
cache file; this module turns them into a :class:`CellModel` by
computing the tables (the paper's force-closure test, eqs. 3–6, and the adhesion model).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from probe_planner.core import stability_tables
from probe_planner.core.cell_spec import CellSpec
from probe_planner.core.params import PlannerParams

#: A progress callback of the builders: receives one human-readable line at a time.
Progress = Callable[[str], None]


def no_progress(_: str) -> None:
    """The default progress callback: says nothing."""


@dataclass(frozen=True)
class CellModel:
    """Everything about object, probes and physics that the graph is built from: its
    :class:`CellSpec` and the orientation-independent stability tables.

    Attributes
    ----------
    spec : CellSpec
        Contacts, probes, parameters, object (``points_object``, ``axes_world``, ``params``,
        ... are read through to it).
    stability : stability_tables.StabilityTable
        Force closure and quality of every contact triple.
    pulloff : ndarray of bool, shape (T, n) or None
        ``pulloff[t, c]``: triple ``t`` resists the worst-case pull-off of contact ``c``
        (only with the adhesion model).
    """

    spec: CellSpec
    stability: stability_tables.StabilityTable
    pulloff: np.ndarray | None

    @property
    def points_object(self) -> np.ndarray:
        """Contact points [µm], object frame, shape (n, 3)."""
        return self.spec.points_object

    @property
    def normals_object(self) -> np.ndarray:
        """Unit outward contact normals, object frame, shape (n, 3)."""
        return self.spec.normals_object

    @property
    def axes_world(self) -> np.ndarray:
        """Probe axes, tip → body, world frame, shape (4, 3)."""
        return self.spec.axes_world

    @property
    def half_angles(self) -> np.ndarray:
        """Physical cone half-angles φ_k [rad], shape (4,)."""
        return self.spec.half_angles

    @property
    def params(self) -> PlannerParams:
        return self.spec.params

    @property
    def torque_scale(self) -> float:
        """Characteristic length [µm] dividing torques in wrench space."""
        return self.spec.torque_scale

    @property
    def n_contacts(self) -> int:
        return len(self.points_object)

    @property
    def phi_l(self) -> np.ndarray:
        """Admissible accessibility angle per probe φ_k + Δφ [rad], shape (4,)."""
        return self.half_angles + self.params.margin

    @property
    def collision_half_angles(self) -> np.ndarray:
        """Half-angles [rad] used in the probe–probe test, shape (4,)."""
        return self.half_angles + self.params.collision_margin


def make_cell_model(spec: CellSpec, progress: Progress = no_progress) -> CellModel:
    """Compute the stability tables and bundle the cell description."""
    points, normals, params = spec.points_object, spec.normals_object, spec.params
    torque_scale = spec.torque_scale
    t0 = time.perf_counter()
    table = stability_tables.stability_table(
        points, normals, params.mu, params.f_max, params.pyramid_sides, torque_scale
    )
    progress(
        f"stability: {int(table.is_fc.sum())} of {len(table.triples)} contact triples are "
        f"force closure ({time.perf_counter() - t0:.2f} s)"
    )
    pulloff = None
    if params.adhesion:
        t0 = time.perf_counter()
        pulloff = stability_tables.pulloff_table(
            table,
            points,
            normals,
            params.mu,
            params.f_max,
            params.f_pulloff,
            params.pyramid_sides,
            torque_scale,
        )
        progress(
            f"adhesion: {int(pulloff.sum())} (triple, detaching contact) pairs resist the "
            f"pull-off ({time.perf_counter() - t0:.2f} s)"
        )
    return CellModel(spec, table, pulloff)
