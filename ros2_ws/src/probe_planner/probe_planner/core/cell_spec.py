"""What a manipulation graph is built from (:class:`CellSpec`), and the name it gives the graph.

The inputs (contacts, probes, parameters, object digest) and their cache key, a digest of
every input and of :data:`CACHE_VERSION`; the cell model (:mod:`probe_planner.core.cell_model`)
is computed from them and the disk cache (:mod:`probe_planner.core.graph_cache`) files the
graph under the key.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass

import numpy as np

from probe_planner.core.params import PlannerParams

__all__ = ["CACHE_VERSION", "CellSpec"]

CACHE_VERSION = 2


@dataclass(frozen=True)
class CellSpec:
    """What a graph is built from: contacts, probes, parameters, object. It names the cache.

    Attributes
    ----------
    points_object, normals_object : ndarray, shape (n, 3)
        Contact points [µm] and unit outward normals, object frame (contact id = row + 1).
    axes_world : ndarray, shape (4, 3)
        Probe axes, tip → body, world frame.
    half_angles : ndarray, shape (4,)
        Physical cone half-angles φ_k [rad].
    params : PlannerParams
    torque_scale : float
        Characteristic length [µm] dividing torques in wrench space (object radius).
    object_digest : str
        Digest of the object's mesh (``ObjectModel.digest``).
    """

    points_object: np.ndarray
    normals_object: np.ndarray
    axes_world: np.ndarray
    half_angles: np.ndarray
    params: PlannerParams
    torque_scale: float
    object_digest: str

    def __post_init__(self) -> None:
        for name in ("points_object", "normals_object", "axes_world", "half_angles"):
            value = np.ascontiguousarray(getattr(self, name), dtype=float)
            object.__setattr__(self, name, value)
        object.__setattr__(self, "torque_scale", float(self.torque_scale))

    def cache_key(self) -> str:
        """Hex digest naming the graph: object, contacts, probes, parameters, code version."""
        h = hashlib.sha256()
        meta = {
            "version": CACHE_VERSION,
            "object": self.object_digest,
            "params": self.params.to_dict(),
            "torque_scale": self.torque_scale,
        }
        h.update(json.dumps(meta, sort_keys=True).encode())
        for arr in (self.points_object, self.normals_object, self.axes_world, self.half_angles):
            h.update(arr.tobytes())
        return h.hexdigest()
