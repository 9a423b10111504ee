"""Rotational symmetry of a part, found geometrically (docs/planning.md, "Goal symmetry").

A pin, a disk or a gear looks the same after a turn about its axis; the goal of a
reorientation is then reached at any orientation equivalent under that turn. trimesh's
``mesh.symmetry`` is inertia-based (a cube with a cut corner has equal principal moments
and reads as symmetric), so symmetry is decided here on the surface itself:

1. candidate axes through O (the centre of mass, which every symmetry fixes): the
   principal axes of inertia (an axis of a rotational symmetry always is one), and when
   two or three moments coincide (the axis is then not fixed by the inertia) the
   directions of the convex hull's vertices and largest facets;
2. for each axis and order n = 2 … :data:`MAX_ORDER`, the turn by 2π/n is a symmetry when
   every one of :data:`N_SAMPLES` seeded surface points, turned, lies within
   ``tolerance`` of the surface (screened against a dense point sample with a k-d tree,
   confirmed with trimesh's exact closest-point query), and so does every point of the
   turned surface the other way (the turned samples' nearest surface points, turned back);
3. an axis that passes every order up to :data:`MAX_ORDER` is *axial* (a body of
   revolution, within the tolerance): its equivalent goals are sampled every
   2π/:data:`AXIAL_STEPS`;
4. the group is closed under composition (at most :data:`MAX_GROUP` rotations).

The tolerance is :data:`TOLERANCE_FRACTION` of the part's largest extent unless given.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import trimesh
from scipy.spatial import cKDTree
from scipy.spatial.transform import Rotation

from probe_planner.core.mesh import ObjectModel

#: Symmetry tolerance, as a fraction of the part's largest extent.
TOLERANCE_FRACTION = 0.01
#: Highest order tested per axis; an axis passing all of them is axial.
MAX_ORDER = 12
#: Equivalent goals sampled about an axial axis.
AXIAL_STEPS = 12
#: Largest symmetry group kept (rotations, the identity included).
MAX_GROUP = 24
#: Surface points tested per candidate rotation, and in the dense reference sample.
N_SAMPLES = 800
N_DENSE = 20_000


@dataclass(frozen=True)
class Symmetry:
    """The rotations that map a part onto itself (within ``tolerance``).

    Attributes
    ----------
    rotations : ndarray, shape (m, 4)
        Object-frame rotations ``[x, y, z, w]``, the identity first. An orientation ``R``
        and ``R · S`` (for every ``S`` here) place the part identically.
    kind : str
        ``"none"`` (only the identity), ``"cyclic"`` (turns about one axis),
        ``"axial"`` (a body of revolution, turns sampled), ``"group"`` (several axes).
    axes : ndarray, shape (a, 3)
        Unit symmetry axes, object frame.
    orders : tuple of int
        Order per axis (:data:`MAX_ORDER` + 1 marks an axial axis).
    tolerance : float
        Largest distance [µm] between the turned surface and the surface.
    """

    rotations: np.ndarray
    kind: str
    axes: np.ndarray
    orders: tuple[int, ...]
    tolerance: float

    @property
    def n(self) -> int:
        return len(self.rotations)

    def describe(self) -> str:
        """One line: what was found."""
        if self.kind == "none":
            return f"no rotational symmetry within {self.tolerance:.3g} µm"
        parts = []
        for a, n in zip(self.axes, self.orders, strict=True):
            ax = ", ".join(f"{v:+.3f}" for v in a)
            parts.append(f"axial about [{ax}]" if n > MAX_ORDER else f"{n}-fold about [{ax}]")
        return (
            f"{self.kind} symmetry ({'; '.join(parts)}; {self.n} equivalent orientations) "
            f"within {self.tolerance:.3g} µm"
        )


def _surface_samples(mesh: trimesh.Trimesh, n: int, rng: np.random.Generator) -> np.ndarray:
    """``n`` points uniform by area on the mesh surface, shape (n, 3) [µm]."""
    area = np.asarray(mesh.area_faces)
    face = rng.choice(len(area), size=n, p=area / area.sum())
    u, v = rng.random(n), rng.random(n)
    flip = u + v > 1
    u[flip], v[flip] = 1 - u[flip], 1 - v[flip]
    tri = np.asarray(mesh.triangles)[face]
    return tri[:, 0] + u[:, None] * (tri[:, 1] - tri[:, 0]) + v[:, None] * (tri[:, 2] - tri[:, 0])


def _candidate_axes(obj: ObjectModel) -> np.ndarray:
    """Unit candidate axes through O, shape (c, 3), without duplicates up to sign."""
    mesh = obj.mesh
    inertia = np.asarray(mesh.moment_inertia if obj.closed else mesh.convex_hull.moment_inertia)
    moments, vectors = np.linalg.eigh(inertia)
    axes = [vectors[:, k] for k in range(3)]
    scale = max(float(np.max(np.abs(moments))), 1e-300)
    gaps = np.abs(np.diff(moments)) / scale
    if np.any(gaps < 0.02):
        hull = mesh.convex_hull
        v = np.asarray(hull.vertices)
        far = v[np.argsort(-np.linalg.norm(v, axis=1))[:60]]
        axes += list(far)
        big = np.argsort(-np.asarray(hull.area_faces))[:60]
        axes += list(np.asarray(hull.face_normals)[big])
        edges = v[np.asarray(hull.edges_unique)].mean(axis=1)
        axes += list(edges[np.argsort(-np.linalg.norm(edges, axis=1))[:60]])
    out: list[np.ndarray] = []
    for a in axes:
        norm = np.linalg.norm(a)
        if norm < 1e-9:
            continue
        a = np.asarray(a, dtype=float) / norm
        if all(abs(float(a @ b)) < np.cos(np.radians(1.0)) for b in out):
            out.append(a)
    return np.array(out).reshape(-1, 3)


class _Matcher:
    """Is a rotation a symmetry of the surface, within a tolerance? (screen, then exact)"""

    def __init__(self, mesh: trimesh.Trimesh, tolerance: float, rng: np.random.Generator):
        self.mesh = mesh
        self.tolerance = tolerance
        self.points = _surface_samples(mesh, N_SAMPLES, rng)
        dense = _surface_samples(mesh, N_DENSE, rng)
        self.tree = cKDTree(dense)
        # Nearest-sample distances overstate the distance to the surface by at most
        # about the dense sample's spacing: the screen allows that much more.
        spacing = float(np.sqrt(mesh.area / N_DENSE))
        self.screen = tolerance + 2.0 * spacing

    def screens(self, rotation: Rotation) -> bool:
        """Fast necessary test: turned samples near the dense sample, both ways."""
        for pts in (rotation.apply(self.points), rotation.inv().apply(self.points)):
            d, _ = self.tree.query(pts, distance_upper_bound=self.screen)
            if not np.all(np.isfinite(d)):
                return False
        return True

    def matches(self, rotation: Rotation) -> bool:
        """Exact: both ways, every turned sample within the tolerance of the surface."""
        if not self.screens(rotation):
            return False
        for pts in (rotation.apply(self.points), rotation.inv().apply(self.points)):
            _, dist, _ = trimesh.proximity.closest_point(self.mesh, pts)
            if float(np.max(dist)) > self.tolerance:
                return False
        return True


def detect_symmetry(
    obj: ObjectModel, rng: np.random.Generator, tolerance: float | None = None
) -> Symmetry:
    """The rotational symmetry of a part (see the module docstring).

    Parameters
    ----------
    obj : ObjectModel
    rng : numpy.random.Generator
        Draws the surface samples.
    tolerance : float, optional
        Largest surface displacement [µm]; default :data:`TOLERANCE_FRACTION` × size.
    """
    tol = TOLERANCE_FRACTION * obj.size if tolerance is None else float(tolerance)
    matcher = _Matcher(obj.mesh, tol, rng)
    axes, orders, generators = [], [], []
    group = _closure([])
    for axis in _candidate_axes(obj):
        if any(_in_group(group, Rotation.from_rotvec(axis * 2 * np.pi / n)) for n in range(2, 13)):
            continue  # already implied by the axes found (an image of one of them)
        if any(
            o > MAX_ORDER and abs(float(axis @ a)) < 1e-3 for a, o in zip(axes, orders, strict=True)
        ) and any(abs(float(axis @ a)) < 1e-3 for a in axes[1:]):
            continue  # one flip across a body of revolution's axis implies all the others
        # An axis of order n passes every prime dividing n: screen the primes first.
        if not any(
            matcher.screens(Rotation.from_rotvec(axis * 2 * np.pi / p)) for p in (2, 3, 5, 7, 11)
        ):
            continue
        order = 0
        for n in range(MAX_ORDER, 1, -1):
            turn = Rotation.from_rotvec(axis * 2 * np.pi / n)
            if matcher.screens(turn) and matcher.matches(turn):
                order = n
                break
        if order == 0:
            continue
        if order == MAX_ORDER and matcher.matches(Rotation.from_rotvec(axis * 2 * np.pi / 11)):
            order = MAX_ORDER + 1  # every order passes: a body of revolution
        axes.append(axis)
        orders.append(order)
        steps = AXIAL_STEPS if order > MAX_ORDER else order
        generators.append(Rotation.from_rotvec(axis * 2 * np.pi / steps))
        group = _closure(generators)
    rotations = _closure(generators)
    if len(rotations) == 1:
        kind = "none"
    elif len(axes) == 1:
        kind = "axial" if orders[0] > MAX_ORDER else "cyclic"
    else:
        kind = "group"
    return Symmetry(
        rotations=rotations,
        kind=kind,
        axes=np.array(axes).reshape(-1, 3),
        orders=tuple(orders),
        tolerance=tol,
    )


def _in_group(group: np.ndarray, rotation: Rotation) -> bool:
    """Whether a rotation is (up to round-off) one of the group's quaternions (m, 4)."""
    return bool(np.any(np.abs(group @ rotation.as_quat()) > 1 - 1e-9))


def _closure(generators: list[Rotation]) -> np.ndarray:
    """The group generated (at most :data:`MAX_GROUP` elements), identity first, (m, 4)."""
    group = [np.array([0.0, 0.0, 0.0, 1.0])]

    def known(q: np.ndarray) -> bool:
        return any(abs(float(np.dot(q, p))) > 1 - 1e-9 for p in group)

    frontier = list(group)
    while frontier and len(group) < MAX_GROUP:
        nxt = []
        for q in frontier:
            for gen in generators:
                r = (gen * Rotation.from_quat(q)).as_quat()
                if not known(r) and len(group) < MAX_GROUP:
                    group.append(r)
                    nxt.append(r)
        frontier = nxt
    return np.array(group)
