"""The planner node's pool of planners, without ROS: object intake, mesh limits, LRU.

A :class:`PlannerPool` resolves an object name (bundled or in ``objects_dir``) with the
node's limits (file size, triangles, units, body, plausible size), and holds one
:class:`~probe_planner.core.planner.Planner` (object, contacts, stability tables, graph)
per (object file, file digest, planner parameters), least recently used first out. Graphs
are also cached on disk (``settings.cache_dir``), so a restarted node reloads instead of
rebuilding. It says where each call's graph came from as a :class:`GraphSource`; the node
turns that into ``GraphStats.source``.

It holds the loaded objects too, keyed by the file's SHA-256: every request still finds
its file (the objects directory may change under the node) and hashes its bytes, but a
mesh is parsed, repaired and measured only when its content (or how it is read) changes.
Parsing the cam's mesh on every request cost 6 ms, a fifth of a plan's time.
"""

from __future__ import annotations

import enum
import hashlib
import os
import time
from collections import OrderedDict
from collections.abc import Callable

from probe_common.probes import ProbeSet
from probe_planner.core.errors import MeshError, UnknownObjectError
from probe_planner.core.intake import scale_from_units
from probe_planner.core.mesh import ObjectModel
from probe_planner.core.objects import locate_object, resolve_object
from probe_planner.core.params import PlannerParams
from probe_planner.core.planner import Planner
from probe_planner.settings import PlannerSettings, adhesion_name

#: Characters of an object name shown in the log (requests may send very long names).
LOG_NAME_LENGTH = 120


class GraphSource(enum.Enum):
    """Where a request's graph came from."""

    #: A planner held since an earlier request.
    MEMORY = "memory"
    #: Loaded from the disk cache into a new planner.
    DISK_CACHE = "disk_cache"
    #: Built for a new planner.
    BUILT = "built"


def log_name(name: str) -> str:
    """``repr(name)``, elided after :data:`LOG_NAME_LENGTH` characters."""
    if len(name) <= LOG_NAME_LENGTH:
        return repr(name)
    return f"{name[:LOG_NAME_LENGTH]!r}... ({len(name)} characters)"


def params_label(params: PlannerParams) -> str:
    """One-line label of the parameters that select a graph (``octa N=8 adhesion=none``)."""
    return f"{params.sampling} N={params.generations} adhesion={adhesion_name(params.adhesion)}"


def check_mesh_limits(obj: ObjectModel, max_bytes: int, max_faces: int) -> None:
    """Refuse a mesh file above the node's limits.

    Parameters
    ----------
    obj : ObjectModel
        The loaded object (``obj.source`` is its file).
    max_bytes, max_faces : int
        Largest accepted file size [bytes] and number of triangles.

    Raises
    ------
    MeshError
        The message names the file, its size or face count and the limit.
    """
    # resolve_object reads with the loader's default caps (it takes no limits), so the
    # node's tighter ones are applied here, before any contact sampling or graph build.
    size = os.stat(obj.source).st_size
    if size > max_bytes:
        raise MeshError(
            f"mesh file {obj.source} is too big: {size} bytes > max_mesh_bytes={max_bytes}"
        )
    faces = len(obj.faces)
    if faces > max_faces:
        raise MeshError(
            f"mesh file {obj.source} has too many faces: {faces} > max_mesh_faces={max_faces}"
        )


def _file_sha256(path: os.PathLike, max_bytes: int) -> str | None:
    """SHA-256 hex digest of a mesh file's bytes; None where the loader would refuse it
    (too big, unreadable): the load then raises its own error."""
    try:
        if os.stat(path).st_size > max_bytes:
            return None
        with open(path, "rb") as fh:
            return hashlib.file_digest(fh, "sha256").hexdigest()
    except OSError:
        return None


class PlannerPool:
    """Planners of the node's objects, built (or loaded) on first use, LRU-bounded.

    Parameters
    ----------
    settings : PlannerSettings
        Objects directory, mesh limits, default units, cache directory and pool size.
    probes : ProbeSet
        The probe layout every planner uses.
    log : callable(str), optional
        Receives one progress line at a time (the node passes its logger's ``info``).
    """

    def __init__(
        self,
        settings: PlannerSettings,
        probes: ProbeSet,
        log: Callable[[str], None] = lambda _line: None,
    ) -> None:
        self.settings = settings
        self.probes = probes
        self._log = log
        self._planners: OrderedDict[tuple, Planner] = OrderedDict()
        # (file, SHA-256 of its bytes, how it is read) → the object loaded from it.
        self._objects: OrderedDict[tuple, ObjectModel] = OrderedDict()

    def __len__(self) -> int:
        """Number of planners held in memory."""
        return len(self._planners)

    def resolve(self, object_name: str, *, units: str | None, body: int | None) -> ObjectModel:
        """The object a request names, read with the node's limits.

        Parameters
        ----------
        object_name : str
            A bundled object's name or a path relative to ``settings.objects_dir``.
        units : str or None
            Length unit of a mesh file (a key of ``core.intake.UNITS``); None: the node's
            ``default_units``.
        body : int or None
            Which body (1 = largest) of a file holding several.

        Raises
        ------
        UnknownObjectError, MeshError
            From :func:`probe_planner.core.objects.resolve_object`; ``MeshError`` also for a
            mesh file larger than ``max_mesh_bytes`` or with more than ``max_mesh_faces``
            triangles, of several bodies (unless ``body`` picks one), of a size outside
            ``extent_range``.
        """
        settings = self.settings
        scale = scale_from_units(units or settings.default_units)
        try:
            where = locate_object(object_name, settings.objects_dir, body=body)
            how = (1.0 if where.bundled else scale, body, settings.extent_range)
            digest = _file_sha256(where.path, settings.max_mesh_bytes)
            obj = self._objects.get((where.path, digest, *how)) if digest else None
            if obj is None:
                obj = resolve_object(
                    object_name,
                    settings.objects_dir,
                    max_bytes=settings.max_mesh_bytes,
                    max_faces=settings.max_mesh_faces,
                    scale=scale,
                    body=body,
                    extent_range=settings.extent_range,
                )
        except OSError as exc:
            # The file system refused the name (a component over NAME_MAX, EACCES, ...).
            raise UnknownObjectError(
                f"object {log_name(object_name)} cannot be opened in the objects directory: "
                f"{exc.strerror or exc}"
            ) from exc
        except RuntimeError as exc:
            if not str(exc).startswith("Symlink loop"):  # pathlib's; anything else is a bug
                raise
            raise UnknownObjectError(
                f"object {log_name(object_name)} is a symbolic link loop in the objects directory"
            ) from exc
        # The node's limits are checked on every request (they are live parameters).
        check_mesh_limits(obj, settings.max_mesh_bytes, settings.max_mesh_faces)
        # Keyed by the digest of what was parsed (the file may have changed since hashed).
        key = (where.path, obj.file_sha256, *how)
        self._objects[key] = obj
        self._objects.move_to_end(key)
        while len(self._objects) > max(self.settings.planner_cache_size, 1):
            self._objects.popitem(last=False)
        return obj

    def planner_and_source(
        self, obj: ObjectModel, params: PlannerParams
    ) -> tuple[Planner, GraphSource]:
        """The planner of an object and parameters, and where its graph came from.

        Parameters
        ----------
        obj : ObjectModel
            From :meth:`resolve`.
        params : PlannerParams
            The request's planner parameters (the node's defaults with its overrides).

        Raises
        ------
        MeshError
            A mesh without three usable contacts.
        """
        # The file digest is in the key, so an edited user mesh gets a new planner.
        key = (obj.source, obj.digest, params)
        planner = self._planners.get(key)
        if planner is not None:
            self._planners.move_to_end(key)
            return planner, GraphSource.MEMORY
        label = f"{obj.name} ({params_label(params)})"
        self._log(f"{label}: loading or building the graph")
        log = self._log
        t0 = time.perf_counter()
        planner = Planner(
            obj,
            self.probes,
            params,
            cache_dir=self.settings.cache_dir,
            progress=lambda line: log(f"{label}: {line}"),
        )
        stats = planner.graph.stats
        self._log(
            f"{label}: ready in {time.perf_counter() - t0:.2f} s ({stats.nodes} nodes, "
            f"{stats.rotation_edges} rotation + {stats.gait_edges} gait edges, "
            f"{'from cache' if stats.from_cache else 'built'})"
        )
        self._planners[key] = planner
        while len(self._planners) > self.settings.planner_cache_size:
            self._planners.popitem(last=False)
        return planner, GraphSource.DISK_CACHE if stats.from_cache else GraphSource.BUILT
