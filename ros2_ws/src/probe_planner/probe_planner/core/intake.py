"""What a part may be and be called, known before any mesh is read: the mesh file
extensions, the length units a file may be drawn in, the size range of a part and the
bundled objects' names.

No trimesh, no scipy here: the command lines build their ``--help`` from these
(``probe-plan --help`` answers without loading the mesh stack); :mod:`.mesh` and
:mod:`.objects` use the same values.
"""

from __future__ import annotations

from probe_planner.core.errors import InvalidRequestError

#: File extensions :func:`load_object` accepts (lower case, with the dot).
MESH_EXTENSIONS = (".stl", ".obj", ".ply")

#: Length units a mesh file may be drawn in, and their length in µm.
UNITS: dict[str, float] = {
    "nm": 1e-3,
    "um": 1.0,
    "mm": 1e3,
    "cm": 1e4,
    "m": 1e6,
    "in": 25_400.0,
}

#: Largest side of a part [µm] that the cell plausibly handles (min, max): smaller or
#: larger parts are refused with a hint at the units (a CAD part in mm read as µm).
EXTENT_RANGE = (20.0, 5000.0)

#: Names of the bundled objects, sorted (the generators in :mod:`.objects` make them).
BUNDLED_OBJECTS = ("bracket", "cam", "lpart")


def scale_from_units(units: str | None) -> float:
    """Factor from a file's length unit to µm (``None`` or ``""``: µm, factor 1).

    Raises
    ------
    InvalidRequestError
        An unknown unit (the message lists the known ones).
    """
    if units is None or units == "":
        return 1.0
    key = "um" if units in ("µm", "μm") else units
    if key not in UNITS:
        raise InvalidRequestError(
            f"units must be one of {', '.join(UNITS)} (the mesh file's length unit), got {units!r}"
        )
    return UNITS[key]
