"""Per-orientation grasp eligibility: which probe can touch which contact (eq. 2), which
probe cones are apart, and which catalogue grasps are nodes at which sampled orientation.

A *node* of the graph is (sampled orientation ``o``, grasp ``g``) where ``g`` is eligible
at ``o``: accessible (eq. 2) and the three cones pairwise apart. Everything is vectorised
over orientations, grasps and contact pairs; the only Python loops run over the six probe
pairs or over chunks.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from probe_common import cones
from probe_planner.core import accessibility
from probe_planner.core.grasp_catalogue import PAIRS
from probe_planner.core.parallel import map_chunks

if TYPE_CHECKING:
    from probe_planner.core.cell_model import CellModel
    from probe_planner.core.grasp_catalogue import GraspCatalogue


def accessible_contacts(cell: CellModel, R_object2world: np.ndarray) -> np.ndarray:
    """Which probe can touch which contact (eq. 2).

    Parameters
    ----------
    R_object2world : ndarray, shape (M, 3, 3)

    Returns
    -------
    ndarray of bool, shape (M, 4, n)
    """
    phi_ref = float(cell.phi_l[0])
    margin = accessibility.accessibility_margin(
        R_object2world, cell.axes_world, cell.normals_object, phi_ref
    )
    # Per-probe half-angles: shift each probe's row to its own sin φ_l.
    margin = margin + (np.sin(phi_ref) - np.sin(cell.phi_l))[None, :, None]
    return margin >= 0.0


def cones_free_static(
    cell: CellModel, R_object2world: np.ndarray, acc: np.ndarray | None = None
) -> np.ndarray:
    """Probe–probe separation for every probe pair and contact pair.

    Parameters
    ----------
    R_object2world : ndarray, shape (M, 3, 3)
    acc : ndarray of bool, shape (M, 4, n), optional
        Accessibility (:func:`accessible_contacts`). When given, only pairs of accessible
        assignments are tested and the others are reported *not* free — they can never be
        part of an eligible grasp, and this skips ~90 % of the cone tests.

    Returns
    -------
    ndarray of bool, shape (M, 6, n, n)
        ``[m, p, i, j]``: probe ``PAIRS[p][0]`` at contact ``i`` and probe ``PAIRS[p][1]``
        at contact ``j`` have disjoint cones at orientation ``m`` (``False`` on i == j).
    """
    R = np.asarray(R_object2world, dtype=float)
    M, n = len(R), cell.n_contacts
    free = np.zeros((M, len(PAIRS), n, n), dtype=bool)
    ha = cell.collision_half_angles
    pts = cell.points_object
    off_diagonal = ~np.eye(n, dtype=bool)

    def pair(p: int) -> None:
        # Each probe pair writes its own slice of ``free``: the six run on the build's threads.
        ka, kb = PAIRS[p]
        need = np.broadcast_to(off_diagonal, (M, n, n))
        if acc is not None:
            need = need & acc[:, ka, :, None] & acc[:, kb, None, :]
        m, i, j = np.nonzero(need)
        # Chunked to bound the temporaries; d = R (p_j − p_i), world frame.
        for lo in range(0, len(m), 1_000_000):
            sl = slice(lo, lo + 1_000_000)
            d = np.einsum("kab,kb->ka", R[m[sl]], pts[j[sl]] - pts[i[sl]])
            free[m[sl], p, i[sl], j[sl]] = ~cones.cones_intersect(
                d, cell.axes_world[ka], cell.axes_world[kb], ha[ka], ha[kb]
            )

    # One orientation (a query) is too little work to hand to threads.
    map_chunks(pair, range(len(PAIRS)), workers=1 if M == 1 else None)
    return free


def eligible_grasps(
    cell: CellModel, cat: GraspCatalogue, acc: np.ndarray, free: np.ndarray
) -> np.ndarray:
    """Eligibility of every catalogue grasp at every orientation.

    Parameters
    ----------
    acc : ndarray of bool, shape (M, 4, n)
        From :func:`accessible_contacts`.
    free : ndarray of bool, shape (M, 6, n, n)
        From :func:`cones_free_static`.

    Returns
    -------
    ndarray of bool, shape (M, G)
    """
    M = acc.shape[0]
    acc_flat = acc.reshape(M, -1)
    free_flat = free.reshape(M, -1)
    ai, fi = cat.acc_index, cat.free_index
    ok = acc_flat[:, ai[:, 0]] & acc_flat[:, ai[:, 1]] & acc_flat[:, ai[:, 2]]
    if M == 1:
        # One orientation (a query): test the cone pairs only where accessibility holds.
        cand = np.flatnonzero(ok[0])
        keep = free_flat[0, fi[cand, 0]] & free_flat[0, fi[cand, 1]] & free_flat[0, fi[cand, 2]]
        ok[0, cand[~keep]] = False
        return ok
    for u in range(3):
        ok &= free_flat[:, fi[:, u]]
    return ok
