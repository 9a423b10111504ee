"""The planner node's settings: its declared parameters and their check, without ROS.

:data:`PARAMETERS` declares every ``probe-planner`` parameter (name → default and
description); :meth:`PlannerSettings.from_values` checks the raw values the node read and
turns them into one frozen record, raising :class:`~probe_planner.core.errors.ConfigError`
with a message that names the parameter and the bad value. The node
(:mod:`probe_planner.node`) only declares and reads the parameters.

Also here: the adhesion-model names shared by the parameters and ``Plan.srv``
(:data:`ADHESION_MODELS`) and the generations the planner accepts.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

from probe_common.validators import is_integer
from probe_planner.core.errors import ConfigError
from probe_planner.core.graph_cache import default_cache_dir
from probe_planner.core.intake import EXTENT_RANGE, UNITS
from probe_planner.core.mesh import DEFAULT_MAX_BYTES, DEFAULT_MAX_FACES
from probe_planner.core.params import SAMPLINGS, PlannerParams

#: ``Plan.srv`` adhesion strings (and the ``default_adhesion`` parameter's) and the
#: planner's ``adhesion`` flag.
ADHESION_MODELS = {"none": False, "worst_case": True}

#: Generations the planner accepts (``PlannerParams``).
GENERATIONS_RANGE = (1, 8)


def adhesion_name(adhesion: bool) -> str:
    """The planner's ``adhesion`` flag → its ``Plan.srv`` string (``"worst_case"``/``"none"``)."""
    return "worst_case" if adhesion else "none"


#: Declared parameters: name → (default, description). ``preload`` is a string array.
PARAMETERS: dict[str, tuple[object, str]] = {
    "objects_dir": ("", "directory of user mesh files ('' = bundled objects only)"),
    "objects_uri": (
        "",
        "base URI where objects_dir is served, for plans' mesh_uri ('' = relative paths)",
    ),
    "default_sampling": ("octa", "SO(3) sampling when a request leaves it empty: octa | ico"),
    "default_generations": (
        PlannerParams.generations,
        "generations N when a request gives 0 (1..8, N·theta_samp ≤ π)",
    ),
    "theta_samp": (
        PlannerParams.theta_samp,
        "rotation step θ_samp between generations [rad] (π/8; the paper's π/6 with N = 4)",
    ),
    "default_adhesion": ("worst_case", "adhesion model when a request leaves it empty"),
    "cache_dir": (
        "",
        "graph cache directory ('' = $PROBE_PLANNER_CACHE or ~/.cache/probe_planner)",
    ),
    "probes_config": ("", "probe layout YAML ('' = the shipped square layout)"),
    "default_time_limit": (10.0, "search time limit when a request gives 0 [s]"),
    "frame_id": ("world", "world frame of the plans (header.frame_id)"),
    "preload": ([], "objects whose graphs are built at start-up (default parameters)"),
    "planner_cache_size": (8, "planners kept in memory (least recently used dropped)"),
    "max_mesh_bytes": (DEFAULT_MAX_BYTES, "largest accepted mesh file [bytes]"),
    "max_mesh_faces": (DEFAULT_MAX_FACES, "largest accepted number of mesh triangles"),
    "n_contacts": (PlannerParams.n_contacts, "target number of contact points n_c (4..200)"),
    "default_units": ("um", "length unit of user mesh files when a request leaves units ''"),
    "min_extent_um": (EXTENT_RANGE[0], "smallest plausible largest side of a part [µm]"),
    "max_extent_um": (EXTENT_RANGE[1], "largest plausible largest side of a part [µm]"),
}


@dataclass(frozen=True)
class PlannerSettings:
    """The node's parameters, checked.

    Attributes
    ----------
    objects_dir : Path or None
        Directory of user mesh files; None: bundled objects only.
    objects_uri : str
        Base URI where ``objects_dir`` is served (plans' ``mesh_uri``); "" = none.
    params : PlannerParams
        Planner parameters used when a request leaves sampling/generations/adhesion at
        their defaults.
    cache_dir : Path
        Graph cache directory.
    probes_config : Path or None
        Probe layout YAML; None: the shipped layout.
    default_time_limit : float
        Search time limit [s] when a request gives 0.
    frame_id : str
    preload : tuple of str
        Objects built at start-up.
    planner_cache_size : int
        Planners kept in memory.
    max_mesh_bytes, max_mesh_faces : int
        Largest accepted mesh file [bytes] and number of triangles; at most the loader's
        own caps (``core.mesh.DEFAULT_MAX_BYTES``/``DEFAULT_MAX_FACES``), which bound the
        work of reading a file before these are checked.
    default_units : str
        Length unit of user mesh files when a request gives none (``core.intake.UNITS``).
    extent_range : (float, float)
        Plausible largest side of a part [µm]; meshes outside it are refused.
    """

    objects_dir: Path | None
    params: PlannerParams
    cache_dir: Path
    probes_config: Path | None
    default_time_limit: float
    frame_id: str
    preload: tuple[str, ...]
    planner_cache_size: int
    max_mesh_bytes: int = DEFAULT_MAX_BYTES
    max_mesh_faces: int = DEFAULT_MAX_FACES
    objects_uri: str = ""
    default_units: str = "um"
    extent_range: tuple[float, float] = EXTENT_RANGE

    @classmethod
    def from_values(cls, values: dict) -> PlannerSettings:
        """Check raw parameter values (as declared in :data:`PARAMETERS`).

        Raises
        ------
        ConfigError
            The message names the parameter and the bad value.
        """
        sampling = values["default_sampling"]
        if sampling not in SAMPLINGS:
            raise ConfigError(f"default_sampling must be one of {SAMPLINGS}, got {sampling!r}")
        adhesion = values["default_adhesion"]
        if adhesion not in ADHESION_MODELS:
            raise ConfigError(
                f"default_adhesion must be one of {tuple(ADHESION_MODELS)}, got {adhesion!r}"
            )
        generations = values["default_generations"]
        lo, hi = GENERATIONS_RANGE
        if not (is_integer(generations) and lo <= generations <= hi):
            raise ConfigError(
                f"default_generations must be an integer {lo}..{hi}, got {generations!r}"
            )
        theta = values.get("theta_samp", PlannerParams.theta_samp)
        numeric = isinstance(theta, int | float) and not isinstance(theta, bool)
        if not (numeric and 0 < theta <= math.pi):
            raise ConfigError(f"theta_samp must be a number in (0, π] [rad], got {theta!r}")
        if generations * float(theta) > math.pi + 1e-9:
            raise ConfigError(
                f"default_generations {generations} at theta_samp {float(theta):.4f} rad reach "
                f"{math.degrees(generations * float(theta)):.0f}°, beyond the half-turn"
            )
        time_limit = float(values["default_time_limit"])
        if not (time_limit > 0 and time_limit < float("inf")):
            raise ConfigError(f"default_time_limit must be > 0 s, got {time_limit!r}")
        size = values["planner_cache_size"]
        if not (is_integer(size) and size >= 1):
            raise ConfigError(f"planner_cache_size must be an integer >= 1, got {size!r}")
        limits = {}
        for name, cap in (
            ("max_mesh_bytes", DEFAULT_MAX_BYTES),
            ("max_mesh_faces", DEFAULT_MAX_FACES),
        ):
            value = values.get(name, cap)
            if not (is_integer(value) and 1 <= value <= cap):
                raise ConfigError(f"{name} must be an integer 1..{cap}, got {value!r}")
            limits[name] = value
        objects_dir = None
        if values["objects_dir"]:
            objects_dir = Path(values["objects_dir"]).expanduser()
            if not objects_dir.is_dir():
                raise ConfigError(f"objects_dir {str(objects_dir)!r} is not a directory")
        frame_id = str(values["frame_id"])
        if not frame_id:
            raise ConfigError("frame_id must not be empty")
        objects_uri = str(values.get("objects_uri", ""))
        if objects_uri and ("://" not in objects_uri or objects_uri.startswith("file:")):
            # A file:// URI would put a host path in every plan (docs/planner-node.md).
            raise ConfigError(
                f"objects_uri must be a URI with a scheme other than file://, got {objects_uri!r}"
            )
        units = values.get("default_units", "um")
        if units not in UNITS:
            raise ConfigError(f"default_units must be one of {', '.join(UNITS)}, got {units!r}")
        extent = []
        for name, default in (
            ("min_extent_um", EXTENT_RANGE[0]),
            ("max_extent_um", EXTENT_RANGE[1]),
        ):
            value = values.get(name, default)
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise ConfigError(f"{name} must be a number [µm], got {value!r}")
            extent.append(float(value))
        if not (0 <= extent[0] < extent[1] < float("inf")):
            raise ConfigError(
                f"min_extent_um and max_extent_um must satisfy 0 <= min < max < inf, got "
                f"{extent[0]!r} and {extent[1]!r}"
            )
        return cls(
            objects_dir=objects_dir,
            params=PlannerParams(
                sampling=sampling,
                generations=generations,
                theta_samp=float(theta),
                adhesion=ADHESION_MODELS[adhesion],
                n_contacts=values.get("n_contacts", PlannerParams.n_contacts),
            ),
            cache_dir=Path(values["cache_dir"]).expanduser()
            if values["cache_dir"]
            else default_cache_dir(),
            probes_config=Path(values["probes_config"]).expanduser()
            if values["probes_config"]
            else None,
            default_time_limit=time_limit,
            frame_id=frame_id,
            preload=tuple(str(v) for v in values["preload"] or ()),
            planner_cache_size=size,
            objects_uri=objects_uri,
            default_units=units,
            extent_range=(extent[0], extent[1]),
            **limits,
        )
