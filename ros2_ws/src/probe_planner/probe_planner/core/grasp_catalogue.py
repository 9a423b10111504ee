"""The grasp catalogue: every assignment of a force-closure contact triple to three of the
four probes (the fourth idle), and the probe-pair codes the eligibility tables use.

Row ``g`` of ``contacts`` holds the contact id (1..n_c) per probe, 0 for the idle probe.
Force closure does not depend on the orientation (weight is neglected), so unstable grasps
never enter the catalogue.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from probe_common.probes import N_PROBES
from probe_planner.core import stability_tables

#: The six probe pairs (k < k'), and their code in ``PAIR_CODE[k, k']``.
PAIRS = np.array([(0, 1), (0, 2), (0, 3), (1, 2), (1, 3), (2, 3)], dtype=np.int64)
PAIR_CODE = np.full((N_PROBES, N_PROBES), -1, dtype=np.int64)
PAIR_CODE[PAIRS[:, 0], PAIRS[:, 1]] = np.arange(len(PAIRS))
PAIR_CODE[PAIRS[:, 1], PAIRS[:, 0]] = np.arange(len(PAIRS))


@dataclass(frozen=True)
class GraspCatalogue:
    """Every force-closure triple assigned to three of the four probes.

    Attributes
    ----------
    contacts : ndarray of int16, shape (G, 4)
        Contact id per probe (1..n_c), 0 for the idle probe.
    idle : ndarray of int8, shape (G,)
        Index of the idle probe.
    active : ndarray of int64, shape (G, 3)
        The three grasping probes, increasing.
    active_contacts : ndarray of int64, shape (G, 3)
        0-based contact index of each grasping probe (same order as ``active``).
    triple : ndarray of int64, shape (G,)
        Row of the (sorted) contact triple in the stability table.
    acc_index : ndarray of int64, shape (G, 3)
        Flat index ``probe·n + contact`` of each assignment into an ``(M, 4·n)`` view of
        the accessibility table.
    free_index : ndarray of int64, shape (G, 3)
        Flat index ``(pair·n + i)·n + j`` of each of the grasp's three probe pairs (0–1,
        0–2, 1–2 of ``active``) into an ``(M, 6·n·n)`` view of the separation table.
    """

    contacts: np.ndarray
    idle: np.ndarray
    active: np.ndarray
    active_contacts: np.ndarray
    triple: np.ndarray
    acc_index: np.ndarray
    free_index: np.ndarray

    def __len__(self) -> int:
        return len(self.contacts)

    def find(self, grasps: np.ndarray) -> np.ndarray:
        """Row of each grasp (contact ids per probe), -1 where not in the catalogue.

        Parameters
        ----------
        grasps : ndarray of int, shape (m, 4)
        """
        keys = _grasp_keys(self.contacts)
        order = np.argsort(keys)
        q = _grasp_keys(np.asarray(grasps).reshape(-1, N_PROBES))
        if len(keys) == 0:  # no force-closure triple: nothing is in the catalogue
            return np.full(len(q), -1, dtype=np.int64)
        pos = np.searchsorted(keys[order], q)
        pos = np.minimum(pos, len(keys) - 1)
        rows = order[pos]
        return np.where(keys[rows] == q, rows, -1)


def _grasp_keys(contacts: np.ndarray) -> np.ndarray:
    c = np.asarray(contacts, dtype=np.int64)
    return ((c[:, 0] * 256 + c[:, 1]) * 256 + c[:, 2]) * 256 + c[:, 3]


_PERMUTATIONS = np.array(
    [(0, 1, 2), (0, 2, 1), (1, 0, 2), (1, 2, 0), (2, 0, 1), (2, 1, 0)], dtype=np.int64
)


def make_grasp_catalogue(table: stability_tables.StabilityTable) -> GraspCatalogue:
    """All probe assignments of the force-closure triples (6 orders × 4 idle probes)."""
    fc_rows = np.flatnonzero(table.is_fc)
    triples = np.asarray(table.triples, dtype=np.int64)[fc_rows]  # (F, 3)
    # (F, 6, 3): contacts in the order given to the three active probes.
    ordered = triples[:, _PERMUTATIONS]
    parts_contacts, parts_idle, parts_active, parts_triple = [], [], [], []
    for idle in range(N_PROBES):
        active = np.array([k for k in range(N_PROBES) if k != idle], dtype=np.int64)
        cont = np.zeros((len(fc_rows), 6, N_PROBES), dtype=np.int16)
        cont[:, :, active] = ordered + 1
        parts_contacts.append(cont.reshape(-1, N_PROBES))
        parts_idle.append(np.full(len(fc_rows) * 6, idle, dtype=np.int8))
        parts_active.append(np.broadcast_to(active, (len(fc_rows) * 6, 3)))
        parts_triple.append(np.repeat(fc_rows, 6))
    contacts = np.concatenate(parts_contacts)
    active = np.concatenate(parts_active).astype(np.int64)
    active_contacts = np.take_along_axis(contacts.astype(np.int64), active, axis=1) - 1
    n = int(table.n_contacts)
    # Flat indices make eligibility six 1-D gathers instead of multi-axis fancy indexing.
    free_index = np.stack(
        [
            (PAIR_CODE[active[:, u], active[:, v]] * n + active_contacts[:, u]) * n
            + active_contacts[:, v]
            for u, v in ((0, 1), (0, 2), (1, 2))
        ],
        axis=1,
    )
    return GraspCatalogue(
        contacts=contacts,
        idle=np.concatenate(parts_idle),
        active=active,
        active_contacts=active_contacts,
        triple=np.concatenate(parts_triple).astype(np.int64),
        acc_index=active * n + active_contacts,
        free_index=free_index,
    )


#: The three pairs of a grasp's assignments (in increasing probe order).
_COMBOS = ((0, 1), (0, 2), (1, 2))


def assignment_keys(cat: GraspCatalogue, n_contacts: int) -> np.ndarray:
    """One id per (probe, contact) assignment of every grasp: ``probe · n_c + contact``.

    Returns
    -------
    ndarray of int64, shape (G, 3), C-contiguous
        In the grasp's own (increasing probe) order.
    """
    return np.ascontiguousarray(cat.active * n_contacts + cat.active_contacts, dtype=np.int64)


def assignment_tables(
    keys: np.ndarray, rows: np.ndarray, n_contacts: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Lookup tables of the assignments that the grasps ``rows`` hold.

    Parameters
    ----------
    keys : ndarray of int64, shape (G, 3)
        From :func:`assignment_keys`.
    rows : ndarray of int
        Catalogue rows of the grasps to compare with (e.g. every grasp that can end a plan).

    Returns
    -------
    one : ndarray of bool, shape (W,), W = 4 · n_c
        Assignments held by one of ``rows``.
    two : ndarray of bool, shape (W · W,)
        Pairs ``a · W + b`` of assignments held together (a's probe < b's).
    target : ndarray of bool, shape (G,)
        The rows themselves.
    """
    rows = np.asarray(rows, dtype=np.int64)
    width = N_PROBES * n_contacts
    one = np.zeros(width, dtype=bool)
    two = np.zeros(width * width, dtype=bool)
    target = np.zeros(len(keys), dtype=bool)
    if len(rows):
        one[keys[rows].ravel()] = True
        for u, v in _COMBOS:
            two[keys[rows, u] * width + keys[rows, v]] = True
        target[rows] = True
    return one, two, target


def shared_from_tables(
    keys: np.ndarray, one: np.ndarray, two: np.ndarray, target: np.ndarray
) -> np.ndarray:
    """``s(g)`` of every catalogue grasp from the tables of :func:`assignment_tables`:
    3 for the rows themselves, else 2 if it holds a pair of theirs, else 1 if it holds
    one of their assignments, else 0 (the A* kernel evaluates the same per node).

    Returns
    -------
    ndarray of int8, shape (G,)
    """
    width = len(one)
    shared = np.zeros(len(keys), dtype=np.int8)
    if not one.any():  # no target grasp at all
        return shared
    shared[one[keys].any(axis=1)] = 1
    has_two = np.zeros(len(keys), dtype=bool)
    for u, v in _COMBOS:
        has_two |= two[keys[:, u] * width + keys[:, v]]
    shared[has_two] = 2
    shared[target] = 3
    return shared


def max_shared_assignments(cat: GraspCatalogue, rows: np.ndarray, n_contacts: int) -> np.ndarray:
    """For every catalogue grasp, the most (probe, contact) assignments it shares with ``rows``.

    A finger gait changes exactly one assignment (one probe leaves its contact, another
    takes a new one), so a grasp sharing ``s`` assignments with the best of ``rows`` needs at
    least ``3 − s`` gaits to become one of them: the planner's heuristic adds ``(3 − s)·g_g``.

    Parameters
    ----------
    rows : ndarray of int
        Catalogue rows of the grasps to compare with (e.g. every grasp that can end a plan).
    n_contacts : int

    Returns
    -------
    ndarray of int8, shape (G,), values 0..3
    """
    keys = assignment_keys(cat, n_contacts)
    return shared_from_tables(keys, *assignment_tables(keys, rows, n_contacts))
