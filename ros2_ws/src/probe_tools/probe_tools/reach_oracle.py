"""The dense oracle of the reach benchmark: is there any eligible grasp at all?

The planner's necessary condition (``reach_bench.graspable_brute_force``) asks whether an
orientation admits an eligible grasp *among the planner's own contacts* (44 by default).
This oracle asks it of the part: over a dense contact set (:data:`DENSE_CONTACTS` points,
spacing 0.04 R, edge clearance 0.01 R, so rims, narrow faces and the neighbourhood of
edges are included), is any assignment of three distinct contacts to three probes
accessible (eq. 2 with φ_l), free of cone collisions (exact closed-form test) and force
closure (the stability module's exact test, evaluated on demand and memoised per triple)?
A pair whose start or goal has no such grasp has no plan with any contact placement of
that density; reach is reported against the pairs the oracle calls possible.

Independent of the grasp catalogue, the graph and the planner's contact sampler settings.
The physics is the planner's (φ, Δφ, μ, f_max, pyramid sides); only the contacts differ.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.spatial.transform import Rotation

from probe_common import cones
from probe_common.probes import ProbeSet
from probe_planner.core import stability, stability_tables
from probe_planner.core.contacts import ContactSet, sample_contacts
from probe_planner.core.mesh import ObjectModel
from probe_planner.core.params import PlannerParams

#: Contacts of the dense set (as many as fit at the spacing below).
DENSE_CONTACTS = 300
#: Spacing and edge clearance of the dense set, as fractions of the object radius.
DENSE_SPACING = 0.04
DENSE_CLEARANCE = 0.01
#: Candidate triples per idle probe beyond which a random draw of that many is tested
#: (a "no" is then not proven: the answer is None, counted as possible).
MAX_CANDIDATES = 300_000
#: Force-closure tests per candidate set.
MAX_FC_TESTS = 100_000
#: Random candidates tried first per idle probe.
_RANDOM_DRAW = 4096
#: Candidate triples tested for force closure at once.
_CHUNK = 4096


@dataclass
class DenseOracle:
    """A dense contact set of one part and the cell's physics; :meth:`graspable` asks.

    Attributes
    ----------
    include : ContactSet, optional
        Contacts added to the dense set (the planner's own).
    points, normals : ndarray, shape (n, 3)
        The dense contacts (object frame, µm; unit outward normals).
    fc : dict of int to bool
        Memoised force closure per sorted triple (its colex index).
    """

    obj: ObjectModel
    probes: ProbeSet
    params: PlannerParams
    include: ContactSet | None = None
    points: np.ndarray = field(init=False)
    normals: np.ndarray = field(init=False)
    fc: dict = field(default_factory=dict, init=False)

    def __post_init__(self) -> None:
        R = self.obj.radius
        dense = sample_contacts(
            self.obj,
            DENSE_CONTACTS,
            np.random.default_rng(0),
            min_spacing=DENSE_SPACING * R,
            edge_clearance=DENSE_CLEARANCE * R,
            probe_margin=self.params.margin,
        )
        # The planner's own contacts too: the oracle then never says "impossible" where
        # the planner's necessary condition holds.
        extra = [] if self.include is None else [self.include]
        self.points = np.concatenate([dense.points, *(c.points for c in extra)])
        self.normals = np.concatenate([dense.normals, *(c.normals for c in extra)])
        self.axes = np.asarray(self.probes.axes_world, dtype=float)
        self.phi_l = np.asarray(self.probes.half_angles, dtype=float) + self.params.margin
        # The planner's collision cones: the probes' half-angles plus its collision margin.
        self.half = np.asarray(self.probes.half_angles, dtype=float) + self.params.collision_margin

    def _force_closure(self, triples: np.ndarray) -> np.ndarray:
        """Force closure of sorted contact triples (m, 3), memoised."""
        key = stability_tables.triple_index(triples[:, 0], triples[:, 1], triples[:, 2])
        out = np.zeros(len(triples), dtype=bool)
        todo = []
        for i, k in enumerate(key.tolist()):
            hit = self.fc.get(k)
            if hit is None:
                todo.append(i)
            else:
                out[i] = hit
        if todo:
            idx = np.array(todo)
            t = triples[idx]
            p = self.points[t]
            n = self.normals[t]
            ok, _ = stability.force_closure(
                p,
                n,
                self.params.mu,
                self.params.f_max,
                self.params.pyramid_sides,
                self.obj.radius,
            )
            out[idx] = ok
            for k, v in zip(key[idx].tolist(), ok.tolist(), strict=True):
                self.fc[k] = v
        return out

    def graspable(self, quat: np.ndarray, rng: np.random.Generator) -> bool | None:
        """Whether any grasp of the dense set is eligible at orientation ``quat``.

        Parameters
        ----------
        quat : ndarray, shape (4,)
            Object→world unit quaternion ``[x, y, z, w]``.
        rng : numpy.random.Generator
            Order in which candidates are tested (the answer does not depend on it).

        Returns
        -------
        bool or None
            None when the candidates were too many to test them all and none of those
            tested was eligible.
        """
        R = Rotation.from_quat(quat).as_matrix()
        normals = self.normals
        margin = (self.axes @ R) @ normals.T - np.sin(self.phi_l)[:, None]  # (4, n)
        acc = [np.flatnonzero(margin[k] >= 0.0) for k in range(4)]
        points_world = self.points @ R.T
        options = [
            [k for k in range(4) if k != idle]
            for idle in range(4)
            if all(len(acc[k]) > 0 for k in range(4) if k != idle)
        ]
        # First a random draw of candidates (most graspable orientations answer here),
        # then every candidate, up to MAX_CANDIDATES per idle probe.
        for active in options:
            c = np.stack([rng.choice(acc[k], size=_RANDOM_DRAW) for k in active], axis=1)
            if self._any_eligible(c, active, points_world, rng):
                return True
        undecided = False
        for active in options:
            sizes = [len(acc[k]) for k in active]
            if int(np.prod(sizes)) > MAX_CANDIDATES:
                undecided = True
                c = np.stack([rng.choice(acc[k], size=MAX_CANDIDATES) for k in active], axis=1)
            else:
                grids = np.meshgrid(*(acc[k] for k in active), indexing="ij")
                c = np.stack([g.ravel() for g in grids], axis=1)
            if self._any_eligible(c, active, points_world, rng):
                return True
        return None if undecided else False

    def _any_eligible(self, c, active, points_world, rng) -> bool:
        """Whether any ordered contact triple ``c`` (m, 3) for probes ``active`` is eligible."""
        c = c[(c[:, 0] != c[:, 1]) & (c[:, 0] != c[:, 2]) & (c[:, 1] != c[:, 2])]
        ok = np.ones(len(c), dtype=bool)
        for u, v in ((0, 1), (0, 2), (1, 2)):
            ka, kb = active[u], active[v]
            d = points_world[c[:, v]] - points_world[c[:, u]]
            ok &= ~cones.cones_intersect(
                d, self.axes[ka], self.axes[kb], self.half[ka], self.half[kb]
            )
        c = c[ok]
        if len(c) == 0:
            return False
        triples = np.unique(np.sort(c, axis=1), axis=0)
        triples = triples[rng.permutation(len(triples))][:MAX_FC_TESTS]
        lo, chunk = 0, 32  # small first chunks: an eligible grasp is usually among them
        while lo < len(triples):
            if self._force_closure(triples[lo : lo + chunk]).any():
                return True
            lo += chunk
            chunk = min(2 * chunk, _CHUNK)
        return False
