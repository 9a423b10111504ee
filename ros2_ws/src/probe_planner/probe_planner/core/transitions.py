"""Which moves a grasp can make: rotation feasibility along an elementary rotation and the
finger gaits between grasps at one orientation (the graph's two kinds of edge).

- *rotation edge*: same grasp, two adjacent orientations; accessibility holds along the
  whole rotation (closed form) and the cones stay apart along it (sampled at δθ with cones
  inflated by δθ/2, which is conservative). Cost: the rotation angle. Both directions.
- *gait edge*: same orientation; the idle probe attaches at a new contact and one grasping
  probe detaches. The four-probe grasp must be accessible and collision-free (its two new
  cone pairs are checked; the other four pairs are already checked in the two nodes).
  Without adhesion both three-probe grasps are force closure (they are nodes). With the
  worst-case adhesion model the remaining three probes must also balance the pull-off
  wrench of the detaching one (precomputed per (triple, contact)). Cost: g_g. Directed
  (adhesion makes the two directions differ).

Used by the graph's assembly and by the planner's query edges alike.
"""

from __future__ import annotations

import itertools
from typing import TYPE_CHECKING

import numpy as np

from probe_common import cones
from probe_common.probes import N_PROBES
from probe_planner.core import accessibility
from probe_planner.core.grasp_catalogue import PAIR_CODE, PAIRS
from probe_planner.core.parallel import map_chunks

if TYPE_CHECKING:
    from probe_planner.core.cell_model import CellModel
    from probe_planner.core.grasp_catalogue import GraspCatalogue

#: Nodes per run of :func:`gait_pairs` (whole orientations; bounds its memory).
_GAIT_CHUNK = 200_000


#: Candidates :func:`rotation_feasible` checks at once (a retried query's join on a large
#: graph has millions: their temporaries would take GiB).
_CHECK_CHUNK = 1 << 19


def rotation_feasible(
    cell: CellModel,
    cat: GraspCatalogue,
    R_from: np.ndarray,
    axis_world: np.ndarray,
    angle: np.ndarray,
    edge: np.ndarray,
    grasp: np.ndarray,
) -> np.ndarray:
    """Whether grasp ``grasp[i]`` can perform rotation ``edge[i]`` all along it.

    Parameters
    ----------
    R_from : ndarray, shape (P, 3, 3)
        Orientation at the start of each rotation (object→world).
    axis_world : ndarray, shape (P, 3)
        Unit rotation axis, world frame; ``R(s) = rot(axis, s) · R_from``.
    angle : ndarray, shape (P,)
        Rotation angle [rad].
    edge, grasp : ndarray of int, shape (m,)
        Pairs (rotation, catalogue row) to test; both end orientations are assumed
        eligible for the grasp (the caller intersects the node sets).

    Returns
    -------
    ndarray of bool, shape (m,)
    """
    edge = np.asarray(edge, dtype=np.int64)
    grasp = np.asarray(grasp, dtype=np.int64)
    if len(edge) == 0:
        return np.zeros(0, dtype=bool)
    if len(edge) > _CHECK_CHUNK:
        # Each answer depends on its own (rotation, grasp) only: chunks bound the
        # temporaries (a dozen int64 per candidate) and change no answer.
        args = (cell, cat, R_from, axis_world, angle)
        c = _CHECK_CHUNK
        parts = [
            rotation_feasible(*args, edge[i : i + c], grasp[i : i + c])
            for i in range(0, len(edge), c)
        ]
        return np.concatenate(parts)
    phi_ref = float(cell.phi_l[0])
    # Closed-form accessibility for every (probe, contact), only along the rotations asked
    # about (callers pass the whole rotation table with a chunk of it in ``edge``): (U, 4, n).
    rot_used, rot_of = np.unique(edge, return_inverse=True)
    acc_along = accessibility.accessible_along_rotation(
        R_from[rot_used], axis_world[rot_used], angle[rot_used], cell.axes_world,
        cell.normals_object, phi_ref,
    )  # fmt: skip
    if not np.allclose(cell.phi_l, phi_ref):
        # Different probe half-angles: fall back to the exact test probe by probe.
        for k in range(N_PROBES):
            acc_along[:, k] = accessibility.accessible_along_rotation(
                R_from[rot_used],
                axis_world[rot_used],
                angle[rot_used],
                cell.axes_world[k : k + 1],
                cell.normals_object,
                float(cell.phi_l[k]),
            )[:, 0]
    a, c = cat.active[grasp], cat.active_contacts[grasp]
    ok = np.ones(len(edge), dtype=bool)
    for u in range(3):
        ok &= acc_along[rot_of, a[:, u], c[:, u]]
    # Cone separation along the rotation, only for the (edge, pair, i, j) actually asked,
    # the grasp's three probe pairs in one batch (each test depends on its own element
    # only, so batching changes no answer; one call instead of three per check).
    sel = np.flatnonzero(ok)
    if len(sel) == 0:
        return ok
    n = cell.n_contacts
    ka = np.concatenate([a[sel, u] for u, _ in _PAIRS_OF_THREE])
    kb = np.concatenate([a[sel, v] for _, v in _PAIRS_OF_THREE])
    ci = np.concatenate([c[sel, u] for u, _ in _PAIRS_OF_THREE])
    cj = np.concatenate([c[sel, v] for _, v in _PAIRS_OF_THREE])
    e = np.tile(edge[sel], len(_PAIRS_OF_THREE))
    # Deduplicate: many grasps share a (rotation, probe pair, contact pair).
    key = (((e * N_PROBES + ka) * N_PROBES + kb) * n + ci) * n + cj
    ukey, inverse = np.unique(key, return_inverse=True)
    first = np.zeros(len(ukey), dtype=np.int64)
    first[inverse] = np.arange(len(key))
    ue, uka, ukb, uci, ucj = e[first], ka[first], kb[first], ci[first], cj[first]
    ha = cell.collision_half_angles
    d0 = np.einsum("mab,mb->ma", R_from[ue], cell.points_object[ucj] - cell.points_object[uci])
    apart = cones.cones_apart_along_rotation(
        d0,
        axis_world[ue],
        angle[ue],
        cell.axes_world[uka],
        cell.axes_world[ukb],
        ha[uka],
        ha[ukb],
        cell.params.collision_step,
    )
    ok[sel] = apart[inverse].reshape(len(_PAIRS_OF_THREE), len(sel)).all(axis=0)
    return ok


#: The three probe pairs of a grasp, as positions in its ``active`` probes.
_PAIRS_OF_THREE = ((0, 1), (0, 2), (1, 2))


def gait_pairs(
    cell: CellModel,
    cat: GraspCatalogue,
    node_orient: np.ndarray,
    node_grasp: np.ndarray,
    free: np.ndarray,
    free_orient: np.ndarray | None = None,
    dtype: type = np.int64,
) -> tuple[np.ndarray, np.ndarray]:
    """All gait edges among nodes that share an orientation.

    Parameters
    ----------
    node_orient, node_grasp : ndarray of int, shape (N,)
        Orientation index and catalogue row of each node.
    free : ndarray of bool, shape (M', 6, n, n)
        Static cone separation, indexed by ``free_orient[node_orient]`` (or by
        ``node_orient`` when ``free_orient`` is None).

    dtype : numpy integer type
        Of the returned ids (the graph's build asks for int32: half the memory).

    Returns
    -------
    src, dst : ndarray of ``dtype`` (int64 by default), shape (E,)
        Directed gait edges (node ids, positions in the input arrays).

    Gaits never leave an orientation, so the nodes are processed in runs of whole
    orientations of about ``_GAIT_CHUNK`` nodes: the intermediate arrays (a dozen per
    entry, and the candidate pairs of each group) then stay bounded whatever the graph's
    size, and the result is the same. The runs go to the build's threads
    (:func:`~probe_planner.core.parallel.map_chunks`) and are stacked in run order.
    """
    node_orient = np.asarray(node_orient, dtype=np.int64)
    node_grasp = np.asarray(node_grasp, dtype=np.int64)
    if len(node_orient) <= _GAIT_CHUNK:
        src, dst = _gait_pairs_run(cell, cat, node_orient, node_grasp, free, free_orient)
        return src.astype(dtype, copy=False), dst.astype(dtype, copy=False)
    order = np.argsort(node_orient, kind="stable")
    sorted_orient = node_orient[order]
    cuts = np.flatnonzero(np.r_[True, sorted_orient[1:] != sorted_orient[:-1]])
    # Run boundaries: the last orientation start at or before every multiple of the chunk.
    at = np.searchsorted(cuts, np.arange(0, len(order), _GAIT_CHUNK), side="right") - 1
    bounds = np.unique(cuts[at])

    def run(span: tuple[int, int]):
        ids = order[span[0] : span[1]]
        src, dst = _gait_pairs_run(cell, cat, node_orient[ids], node_grasp[ids], free, free_orient)
        return ids[src].astype(dtype, copy=False), ids[dst].astype(dtype, copy=False)

    parts = map_chunks(run, list(itertools.pairwise([*bounds.tolist(), len(order)])))
    return np.concatenate([p[0] for p in parts]), np.concatenate([p[1] for p in parts])


def _gait_pairs_run(cell, cat, node_orient, node_grasp, free, free_orient):
    """:func:`gait_pairs` on one run of nodes (int64 arrays); ids local to the run."""
    n = cell.n_contacts
    contacts = cat.contacts[node_grasp].astype(np.int64)  # (N, 4) ids
    idle = cat.idle[node_grasp].astype(np.int64)
    # One entry per (node, grasping probe q): q would detach while the idle probe p attaches
    # (or, read the other way, the node is the result of p having detached and q attached).
    node_ids = np.repeat(np.arange(len(node_grasp)), 3)
    p = np.repeat(idle, 3)
    q = cat.active[node_grasp].reshape(-1)
    cq = contacts[node_ids, q]  # contact id of q
    pair = PAIR_CODE[p, q]
    # The two probes other than p and q keep their contacts: they define the group.
    others = np.array(
        [[k for k in range(N_PROBES) if k not in (a, b)] for a, b in PAIRS], dtype=np.int64
    )
    o1, o2 = others[pair, 0], others[pair, 1]
    kept1, kept2 = contacts[node_ids, o1], contacts[node_ids, o2]
    key = ((node_orient[node_ids] * len(PAIRS) + pair) * (n + 1) + kept1) * (n + 1) + kept2
    side = (p > q).astype(np.int64)  # side 0: idle probe is the lower of the pair
    order = np.lexsort((side, key))
    key, side = key[order], side[order]
    node_ids, p, q, cq, pair = node_ids[order], p[order], q[order], cq[order], pair[order]
    # Group boundaries and, inside each group, the split between the two sides.
    # (With no entry at all there is no group: np.r_[True] alone would make one.)
    starts = np.flatnonzero(np.r_[True, key[1:] != key[:-1]]) if len(key) else key[:0]
    ends = np.r_[starts[1:], len(key)]
    is0 = (side == 0).astype(np.int64)
    n_side0 = np.add.reduceat(is0, starts) if len(starts) else np.zeros(0, dtype=np.int64)
    n_side1 = (ends - starts) - n_side0
    # Cross pairs: every side-0 entry with every side-1 entry of its group.
    group_of = np.repeat(np.arange(len(starts)), ends - starts)
    a_idx = np.flatnonzero(is0)
    reps = n_side1[group_of[a_idx]]
    a_rep = np.repeat(a_idx, reps)
    first1 = (starts + n_side0)[group_of[a_rep]]
    offset = np.arange(len(a_rep)) - np.repeat(np.cumsum(reps) - reps, reps)
    b_rep = first1 + offset
    # Entry a: node A with idle p_a (= the pair's lower probe) and q_a grasping at cq_a.
    # Entry b: node B with idle p_b = q_a and p_a grasping at cq_b.
    na, nb = node_ids[a_rep], node_ids[b_rep]
    ca, cb = cq[a_rep], cq[b_rep]  # ca: contact of q_a in A; cb: contact of p_a in B
    valid = ca != cb
    o = node_orient[na]
    fo = o if free_orient is None else free_orient[o]
    # The four-probe grasp adds the pair (p_a @ cb, q_a @ ca); on side 0, p_a < q_a, so
    # p_a is the pair's first probe.
    valid &= free[fo, pair[a_rep], cb - 1, ca - 1]
    na, nb, ca, cb = na[valid], nb[valid], ca[valid], cb[valid]
    if cell.pulloff is None:
        src = np.concatenate([na, nb])
        dst = np.concatenate([nb, na])
        return src, dst
    # A → B: probe q_a (contact ca) detaches, B's triple must resist its pull-off.
    ab = cell.pulloff[cat.triple[node_grasp[nb]], ca - 1]
    # B → A: probe p_a (contact cb) detaches, A's triple must resist it.
    ba = cell.pulloff[cat.triple[node_grasp[na]], cb - 1]
    src = np.concatenate([na[ab], nb[ba]])
    dst = np.concatenate([nb[ab], na[ba]])
    return src, dst
