"""Stability tables: force closure and pull-off of every contact triple of one contact set.

The per-triple tests are :mod:`probe_planner.core.stability` (object frame, µm, µN); this
module runs them over all C(n, 3) triples once per contact set (stability does not depend
on the orientation) and indexes the rows in the combinatorial number system.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from probe_planner.core.errors import InvalidRequestError
from probe_planner.core.parallel import map_chunks
from probe_planner.core.stability import (
    PULLOFF_TOL,
    check_parameters,
    finite_vectors,
    force_closure,
    friction_pyramid,
    normalised_candidates,
    pulloff_margin,
    pulloff_wrench,
    unit_normals,
)

__all__ = ["StabilityTable", "pulloff_table", "stability_table", "triple_index"]


def _binom2(x):
    return x * (x - 1) // 2


def _binom3(x):
    return x * (x - 1) * (x - 2) // 6


def triple_index(i, j, k) -> np.ndarray:
    """Row of the contact triple {i, j, k} in a :class:`StabilityTable` (vectorised).

    Rows follow the combinatorial number system (colexicographic order): the sorted
    triple ``a < b < c`` is row ``C(c, 3) + C(b, 2) + a``, independent of n.

    Parameters
    ----------
    i, j, k : int or array_like of int (broadcastable)
        Distinct 0-based contact indices, in any order.

    Returns
    -------
    row : ndarray of int64 (broadcast shape)
    """
    stacked = np.stack(np.broadcast_arrays(*(np.asarray(x) for x in (i, j, k))), axis=-1)
    if not np.issubdtype(stacked.dtype, np.integer):
        if not np.all(np.mod(stacked, 1) == 0):
            raise InvalidRequestError(f"contact indices must be integers, got {stacked!r}")
    s = np.sort(stacked.astype(np.int64), axis=-1)
    if np.any(s[..., 0] < 0):
        raise InvalidRequestError(f"contact indices must be >= 0, got minimum {s.min()}")
    if np.any((s[..., 0] == s[..., 1]) | (s[..., 1] == s[..., 2])):
        raise InvalidRequestError("the three contact indices of a triple must be distinct")
    return _binom3(s[..., 2]) + _binom2(s[..., 1]) + s[..., 0]


def _all_triples(n: int) -> np.ndarray:
    """All sorted triples of range(n) in colexicographic order, shape (C(n,3), 3)."""
    c = np.arange(n)
    a, b, cc = np.meshgrid(c, c, c, indexing="ij")
    keep = (a < b) & (b < cc)
    t = np.stack([a[keep], b[keep], cc[keep]], axis=-1)
    return t[np.argsort(triple_index(t[:, 0], t[:, 1], t[:, 2]))]


# eq=False: field-wise == on ndarrays is ambiguous; identity equality is what callers need.
@dataclass(frozen=True, eq=False)
class StabilityTable:
    """Force closure and quality of every contact triple of one contact set.

    Attributes
    ----------
    triples : ndarray of int64, shape (T, 3)
        All C(n, 3) sorted triples (0-based contact indices); row ``t`` is
        ``triple_index(*triples[t])`` (colexicographic order).
    is_fc : ndarray of bool, shape (T,)
    quality : ndarray, shape (T,) [µN]
        ε of :func:`force_closure`, 0 where not force closure.
    n_contacts : int
    mu, f_max, sides, torque_scale
        The parameters the table was computed with (checked by :func:`pulloff_table`).
    """

    triples: np.ndarray
    is_fc: np.ndarray
    quality: np.ndarray
    n_contacts: int
    mu: float
    f_max: float
    sides: int
    torque_scale: float

    def index(self, i, j, k) -> np.ndarray:
        """Row of triple {i, j, k} (vectorised), checked against ``n_contacts``."""
        stacked = np.stack(np.broadcast_arrays(*(np.asarray(x) for x in (i, j, k))))
        if stacked.size and stacked.max() >= self.n_contacts:
            raise InvalidRequestError(
                f"contact index {stacked.max()} out of range 0..{self.n_contacts - 1}"
            )
        return triple_index(i, j, k)


def _check_contact_set(points, normals):
    p = finite_vectors("points", points, (3,))
    n = unit_normals("normals", normals, (3,))
    if p.ndim != 2 or p.shape != n.shape:
        raise InvalidRequestError(
            f"points and normals must both have shape (n, 3), got {p.shape} and {n.shape}"
        )
    if p.shape[0] < 3:
        raise InvalidRequestError(f"need at least 3 contacts, got {p.shape[0]}")
    return p, n


def stability_table(
    points: np.ndarray,
    normals: np.ndarray,
    mu: float,
    f_max: float,
    sides: int,
    torque_scale: float,
) -> StabilityTable:
    """Force closure and quality of all C(n, 3) triples of a contact set.

    Parameters
    ----------
    points : ndarray, shape (n, 3) [µm]
        Contact points, object frame.
    normals : ndarray, shape (n, 3)
        Unit outward normals, object frame.
    mu, f_max, sides, torque_scale
        As in :func:`force_closure`.

    Returns
    -------
    StabilityTable
    """
    check_parameters(mu, f_max, sides, torque_scale)
    p, n = _check_contact_set(points, normals)
    triples = _all_triples(p.shape[0])
    is_fc, quality = force_closure(p[triples], n[triples], mu, f_max, sides, torque_scale)
    for arr in (triples, is_fc, quality):
        arr.setflags(write=False)
    return StabilityTable(
        triples=triples,
        is_fc=is_fc,
        quality=quality,
        n_contacts=int(p.shape[0]),
        mu=float(mu),
        f_max=float(f_max),
        sides=int(sides),
        torque_scale=float(torque_scale),
    )


def pulloff_table(
    table: StabilityTable,
    points: np.ndarray,
    normals: np.ndarray,
    mu: float,
    f_max: float,
    f_pulloff: float,
    sides: int,
    torque_scale: float,
    *,
    chunk: int = 64,
) -> np.ndarray:
    """Worst-case pull-off resistance of every force-closure triple against every contact.

    Parameters
    ----------
    table : StabilityTable
        From :func:`stability_table` on the same contacts and parameters.
    points, normals : ndarray, shape (n, 3)
        The contact set (object frame).
    mu, f_max, f_pulloff, sides, torque_scale
        As in :func:`pulloff_resisted`; must equal the table's.
    chunk : int
        Triples evaluated at once (memory ~ chunk · 1600 · n · 8 bytes).

    Returns
    -------
    resisted : ndarray of bool, shape (T, n)
        ``resisted[t, c]``: triple ``t`` is force closure, ``c`` is not one of its
        contacts, and the triple resists the pull-off of a probe detaching from ``c``.
    """
    check_parameters(mu, f_max, sides, torque_scale)
    if not (math.isfinite(f_pulloff) and f_pulloff >= 0):
        raise InvalidRequestError(f"f_pulloff must be finite and >= 0, got {f_pulloff!r}")
    p, n = _check_contact_set(points, normals)
    given = (float(mu), float(f_max), int(sides), float(torque_scale), int(p.shape[0]))
    stored = (table.mu, table.f_max, table.sides, table.torque_scale, table.n_contacts)
    if given != stored:
        raise InvalidRequestError(
            f"pulloff_table parameters (mu, f_max, sides, torque_scale, n) = {given} do not "
            f"match the stability table's {stored}"
        )
    T, nc = len(table.triples), p.shape[0]
    out = np.zeros((T, nc), dtype=bool)
    x_all = -pulloff_wrench(p, n, f_pulloff)  # (n, 6), unscaled
    rows = np.flatnonzero(table.is_fc)
    L = float(torque_scale)
    e_all = friction_pyramid(n, mu, sides)

    def rows_chunk(start: int) -> None:
        # Each chunk writes its own rows of ``out``: the chunks run on the build's threads.
        r = rows[start : start + chunk]
        tri = table.triples[r]
        twists, hp, hn = normalised_candidates(p[tri], e_all[tri], n[tri], L, full=True)
        x = np.broadcast_to(x_all, (len(r), nc, 6))
        margin = pulloff_margin(twists, f_max * hp, f_max * hn, x)
        out[r] = margin < -PULLOFF_TOL * f_max

    map_chunks(rows_chunk, range(0, rows.size, chunk))
    out[np.arange(T)[:, None], table.triples] = False
    return out
