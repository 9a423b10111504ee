"""Bundled micro-objects and safe resolution of object names.

Three parts in the spirit of the paper's Fig. 11 ship with the package, each 100–500 µm,
with flat faces and curved surfaces, non-convex and without rotational symmetry:

``bracket``
    Stepped bracket: a base plate with a rounded end and a through-hole, an upright
    block with a slanted face, and a cylindrical boss on top.
``lpart``
    L-shaped plate with unequal legs, a rounded end pierced by a hole, and a chamfer
    along the outer top edge of the short leg.
``cam``
    Pear-shaped cam disc with a conical/flat chamfer on its top rim, a hub below, a
    bore with a keyway, and a notch in the rim.

The committed files (``probe_planner/objects/<name>.ply``, binary PLY in µm) are what the
planner loads; the generator functions here reproduce them exactly (tested), and

    python -m probe_planner.cli.objects --write

rewrites them; `python -m probe_tools.object_pictures DIR` draws one PNG per object with
its contact points.

Object files from elsewhere are only read from a configured directory: see
:func:`resolve_object`.
"""

from __future__ import annotations

import dataclasses
import math
import pathlib
from collections.abc import Callable

import numpy as np
import trimesh
from shapely.geometry import box
from shapely.ops import unary_union

from probe_planner.core.errors import MeshError, UnknownObjectError
from probe_planner.core.intake import BUNDLED_OBJECTS, EXTENT_RANGE, MESH_EXTENSIONS
from probe_planner.core.mesh import ObjectModel, load_object
from probe_planner.core.solids import (
    QUAD_SEGS,
    difference,
    disc,
    extrude,
    finish_mesh,
    prism_xz,
    union,
)

#: Directory of the bundled object files.
OBJECTS_DIR = pathlib.Path(__file__).resolve().parent.parent / "objects"


def make_bracket() -> trimesh.Trimesh:
    """Stepped bracket, 470 × 220 × 235 µm.

    A base plate (80 µm thick) with a semicircular end (radius 110 µm) and a
    through-hole (radius 40 µm) at the centre of that end; an upright block at the other
    end, 190 µm tall, whose outer top edge is cut by a slanted face (24° from vertical);
    a cylindrical boss (radius 40 µm, 45 µm high) on the upright's top, off the
    mid-plane, low enough that the slanted face's plane clears it. Coordinates: the base's
    straight end corner at the origin, Z up [µm].
    """
    plan = unary_union([box(0, 0, 360, 220), disc(0, 110, 110)]).difference(disc(0, 110, 40))
    base = extrude(plan, 0, 80)
    upright = prism_xz([(200, 0), (360, 0), (360, 100), (320, 190), (200, 190)], 0, 220)
    boss = extrude(disc(245, 130, 40), 185, 235)
    return finish_mesh(union(base, upright, boss))


def make_lpart() -> trimesh.Trimesh:
    """L-shaped plate, 435 × 300 × 90 µm.

    Legs of 435 µm (with a semicircular end of radius 55 µm pierced by a hole of radius
    28 µm) and 300 µm, both 110 µm wide and 90 µm thick; a 45° chamfer (35 µm) runs along
    the outer top edge of the short leg. Coordinates: outer corner at the origin, Z up.
    """
    plan = unary_union([box(0, 0, 380, 110), disc(380, 55, 55), box(0, 0, 110, 300)])
    body = extrude(plan.difference(disc(380, 55, 28)), 0, 90)
    chamfer = prism_xz([(-5, 50), (-5, 95), (40, 95)], -5, 305)
    return finish_mesh(difference(body, chamfer))


def make_cam() -> trimesh.Trimesh:
    """Pear-shaped cam, 410 × 300 × 160 µm.

    The disc profile is the convex hull of two circles (radius 150 µm at the origin and
    70 µm at x = 190 µm), 100 µm thick, with a 25 µm chamfer around its top rim (conical
    on the arcs, flat along the straight flanks). A hub (radius 90 µm, 60 µm long) sits
    below; a bore (radius 32 µm) with a 14 µm keyway runs through both, and a 40 µm wide
    notch cuts the rim at 115°. Coordinates: bore axis along Z through the origin.
    """
    profile = unary_union([disc(0, 0, 150), disc(190, 0, 70)]).convex_hull
    top = profile.buffer(-25, quad_segs=QUAD_SEGS)
    rim = np.asarray(profile.exterior.coords)[:-1]
    inner = np.asarray(top.exterior.coords)[:-1]
    cam_disc = trimesh.convex.convex_hull(
        np.vstack(
            [
                np.column_stack([rim, np.zeros(len(rim))]),
                np.column_stack([rim, np.full(len(rim), 75.0)]),
                np.column_stack([inner, np.full(len(inner), 100.0)]),
            ]
        )
    )
    hub = extrude(disc(0, 0, 90), -60, 1)
    bore = extrude(unary_union([disc(0, 0, 32), box(-7, 0, 7, 44)]), -70, 110)
    angle = math.radians(115.0)
    notch = trimesh.creation.box((70.0, 40.0, 200.0))
    notch.apply_transform(trimesh.transformations.rotation_matrix(angle, [0, 0, 1]))
    notch.apply_translation([150 * math.cos(angle), 150 * math.sin(angle), 20.0])
    return finish_mesh(difference(union(cam_disc, hub), bore, notch))


#: Generators of the bundled objects, by name.
GENERATORS: dict[str, Callable[[], trimesh.Trimesh]] = {
    "bracket": make_bracket,
    "lpart": make_lpart,
    "cam": make_cam,
}


def bundled_object_names() -> tuple[str, ...]:
    """Names of the bundled objects, e.g. ``("bracket", "cam", "lpart")`` (sorted)."""
    return BUNDLED_OBJECTS


def bundled_object_path(name: str) -> pathlib.Path:
    """Path of a bundled object's mesh file.

    Raises
    ------
    UnknownObjectError
        If ``name`` is not a bundled object (the message lists the known names).
    """
    if name not in GENERATORS:
        raise UnknownObjectError(
            f"unknown object {name!r}; bundled objects: {', '.join(bundled_object_names())}"
        )
    return OBJECTS_DIR / f"{name}.ply"


def is_bundled(obj: ObjectModel) -> bool:
    """True when ``obj`` was loaded from the bundled objects (not a user file)."""
    return obj.name in GENERATORS and pathlib.Path(obj.source) == bundled_object_path(obj.name)


def load_bundled(name: str) -> ObjectModel:
    """Load a bundled object by name (see :func:`bundled_object_names`)."""
    return load_object(bundled_object_path(name), name=name)


@dataclasses.dataclass(frozen=True)
class ObjectFile:
    """Where an object name leads (:func:`locate_object`), before the file is read.

    Attributes
    ----------
    path : pathlib.Path
        Absolute path of the mesh file (symbolic links resolved).
    name : str
        The object's name (bundled name, or the file stem).
    resource : str or None
        Portable name relative to the objects directory (None for a bundled object: its
        file name).
    bundled : bool
        A bundled object (drawn in µm, one body: ``scale`` and ``body`` do not apply).
    """

    path: pathlib.Path
    name: str
    resource: str | None
    bundled: bool


def locate_object(
    name_or_path: str, objects_dir: str | pathlib.Path | None = None, *, body: int | None = None
) -> ObjectFile:
    """The mesh file a bundled name or a path inside ``objects_dir`` names, unread.

    The checks of :func:`resolve_object` that need no parsing: bundled names, and for
    user files the confinement to ``objects_dir`` (absolute paths, ``..`` and symbolic
    links leading out are refused) and the extension search (``.stl``, ``.ply``, ``.obj``).

    Raises
    ------
    UnknownObjectError
        As :func:`resolve_object`.
    MeshError
        A ``body`` other than 1 for a bundled object.
    """
    if not isinstance(name_or_path, str) or not name_or_path.strip():
        raise UnknownObjectError(f"object name must be a non-empty string, got {name_or_path!r}")
    if name_or_path in GENERATORS:
        if body not in (None, 1):
            raise MeshError(
                f"bundled object {name_or_path!r} holds 1 body, so there is no body {body}"
            )
        return ObjectFile(bundled_object_path(name_or_path), name_or_path, None, True)
    known = ", ".join(bundled_object_names())
    if objects_dir is None:
        raise UnknownObjectError(
            f"unknown object {name_or_path!r}: not a bundled object ({known}) and no "
            "objects directory is configured"
        )
    if "\0" in name_or_path:
        raise UnknownObjectError(f"object name {name_or_path!r} contains a NUL character")
    rel = pathlib.PurePosixPath(name_or_path.replace("\\", "/"))
    if rel.is_absolute() or pathlib.PureWindowsPath(name_or_path).drive:
        raise UnknownObjectError(
            f"object path {name_or_path!r} is absolute; give a path relative to the "
            "objects directory"
        )
    if ".." in rel.parts:
        raise UnknownObjectError(
            f"object path {name_or_path!r} contains '..'; it must stay inside the objects directory"
        )
    if not rel.name or rel.name == ".":
        raise UnknownObjectError(f"object path {name_or_path!r} does not name a file")
    root = pathlib.Path(objects_dir).resolve()
    tries = (
        [rel]
        if rel.suffix.lower() in MESH_EXTENSIONS
        else [rel] + [rel.with_name(rel.name + ext) for ext in MESH_EXTENSIONS]
    )
    for candidate in tries:
        path = (root / candidate).resolve()
        # resolve() follows symlinks: a link pointing outside the directory is refused.
        if not path.is_relative_to(root):
            raise UnknownObjectError(
                f"object path {name_or_path!r} leads outside the objects directory {root}"
            )
        if path.is_file():
            posix = pathlib.PurePosixPath(candidate)
            return ObjectFile(path, posix.stem, posix.as_posix(), False)
    raise UnknownObjectError(
        f"unknown object {name_or_path!r}: not a bundled object ({known}) and no such "
        f"mesh file in {root}"
    )


def resolve_object(
    name_or_path: str,
    objects_dir: str | pathlib.Path | None = None,
    *,
    max_bytes: int | None = None,
    max_faces: int | None = None,
    scale: float = 1.0,
    body: int | None = None,
    extent_range: tuple[float, float] | None = EXTENT_RANGE,
) -> ObjectModel:
    """Load an object given by bundled name or by a file path inside ``objects_dir``.

    Object files are only ever read from the configured directory: absolute paths, ``..``
    components and symbolic links leading out of ``objects_dir`` are refused. A name
    without extension is also tried with ``.stl``, ``.ply`` and ``.obj``
    (:func:`locate_object`).

    Parameters
    ----------
    name_or_path : str
        A bundled object name, or a file name / relative path inside ``objects_dir``.
    objects_dir : str or pathlib.Path, optional
        Directory of user object files; without it only bundled names resolve.
    max_bytes, max_faces : int, optional
        Tighter limits than :func:`load_object`'s defaults for user files, checked before
        the file is parsed (the size) and right after (the triangle count).
    scale, body, extent_range : optional
        How a user file is read (:func:`~probe_planner.core.mesh.load_object`): file units
        to µm, which body of a multi-body file, plausible size. Bundled objects are drawn
        in µm, one body each: ``scale`` does not apply to them (a node whose default units
        are mm still serves them), and a ``body`` other than 1 is refused.

    Raises
    ------
    UnknownObjectError
        If the name is neither bundled nor a file inside ``objects_dir``, or the path
        tries to leave ``objects_dir``.
    MeshError
        If the file exists but is not a usable mesh.
    """
    where = locate_object(name_or_path, objects_dir, body=body)
    if where.bundled:
        return load_bundled(where.name)
    limits = {k: v for k, v in (("max_bytes", max_bytes), ("max_faces", max_faces)) if v}
    return load_object(
        where.path,
        name=where.name,
        resource=where.resource,
        scale=scale,
        body=body,
        extent_range=extent_range,
        **limits,
    )


def write_bundled(directory: str | pathlib.Path | None = None) -> list[pathlib.Path]:
    """Regenerate the bundled mesh files (binary PLY, µm) and return their paths."""
    out_dir = OBJECTS_DIR if directory is None else pathlib.Path(directory)
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = []
    for name in bundled_object_names():
        path = out_dir / f"{name}.ply"
        path.write_bytes(GENERATORS[name]().export(file_type="ply", encoding="binary"))
        paths.append(path)
    return paths
