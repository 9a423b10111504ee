"""The probe layout: four conical probes on XYZ stages, as configuration (no ROS).

One record for every package: the planner reads the cone geometry (axis, half-angle,
length), the driver the same records' stages (travel box, speed and acceleration limits,
retract distance), so the two cannot disagree about a probe. It lives here, not in the
planner, because the driver must not load the planner.

A probe only translates, so its axis ``axis_world`` (unit, tip → body) is fixed in the
world frame; its tip is the cone apex. The layout is read from YAML (the default ships
as package data, ``probe_common/config/probes.yaml``) and validated at the boundary:
every error is a :class:`~probe_common.errors.ConfigError` that names the bad value.

The default layout is the square: four probes in the horizontal plane at azimuths
0/90/180/270°, two opposed pairs, chosen for reach over a corpus of parts (``docs/reach.md``;
``probe_planner.analysis.layouts`` ranks candidate layouts for one part).
"""

from __future__ import annotations

import functools
import importlib.resources
import math
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from probe_common.errors import ConfigError
from probe_common.validators import is_integer, positive_number

__all__ = [
    "AXIS_SEPARATION_MARGIN",
    "N_PROBES",
    "Probe",
    "ProbeSet",
    "default_probe_set",
    "load_probe_set",
]

#: Probes of the cell (the length of every grasp, of ``/tip_poses``, of the stages).
N_PROBES = 4

#: Extra angle [rad] by which two probe axes must be further apart than the sum of their
#: half-angles. At exactly φ_i + φ_j the infinite cones share a generator and collide for
#: half of all tip offsets; closer, they collide for every offset. The rotation check of
#: :func:`probe_common.cones.cones_apart_along_rotation` inflates each cone by up
#: to half the collision step (default 1°) and the planner may add ``collision_margin``, so
#: a layout needs headroom beyond the bare sum to stay usable.
AXIS_SEPARATION_MARGIN = math.radians(5.0)

#: Relative deviation of an axis norm from 1 that is silently normalised away (YAML
#: values written to a few digits); larger deviations are refused as a likely typo.
_AXIS_NORM_TOLERANCE = 1e-3

_PROBE_KEYS = (
    "id",
    "axis",
    "half_angle",
    "length",
    "stage_min",
    "stage_max",
    "max_speed",
    "max_accel",
    "retract_distance",
)


def _frozen_vector(value: Any, name: str) -> np.ndarray:
    """Coerce to a read-only float64 (3,) array, or raise ConfigError naming ``name``."""
    try:
        array = np.array(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"{name} must be a list of 3 numbers, got {value!r}") from exc
    if array.shape != (3,):
        raise ConfigError(f"{name} must be a list of 3 numbers, got {value!r}")
    if not np.all(np.isfinite(array)):
        raise ConfigError(f"{name} must be finite, got {value!r}")
    array.setflags(write=False)
    return array


#: :func:`probe_common.validators.positive_number` raising ConfigError.
_positive = functools.partial(positive_number, error=ConfigError)


@dataclass(frozen=True, eq=False)
class Probe:
    """One conical probe on a three-axis translation stage.

    Attributes
    ----------
    id : int
        Probe number 1..4 (the order of ``/tip_poses`` and of plan grasps).
    axis_world : ndarray, shape (3,)
        Unit cone axis from the tip towards the probe body, world frame. Normalised on
        construction if its norm is within 1e-3 of 1.
    half_angle : float
        Cone half-angle φ [rad], in (0, π/2).
    length : float
        Modelled cone height L [µm] (the collision model itself uses infinite cones).
    stage_min, stage_max : ndarray, shape (3,)
        Travel limits of the XYZ stage, expressed as world coordinates of the tip [µm].
    max_speed : float
        Largest stage speed [µm/s].
    max_accel : float
        Largest stage acceleration [µm/s²].
    retract_distance : float
        How far an idle probe backs off from the object along its axis [µm].
    """

    id: int
    axis_world: np.ndarray
    half_angle: float
    length: float
    stage_min: np.ndarray
    stage_max: np.ndarray
    max_speed: float
    max_accel: float
    retract_distance: float

    def __post_init__(self) -> None:
        if not is_integer(self.id):
            raise ConfigError(f"probe id must be an integer 1..{N_PROBES}, got {self.id!r}")
        if not 1 <= int(self.id) <= N_PROBES:
            raise ConfigError(f"probe id must be an integer 1..{N_PROBES}, got {self.id!r}")
        object.__setattr__(self, "id", int(self.id))
        label = f"probe {self.id}"

        axis = _frozen_vector(self.axis_world, f"{label} axis")
        norm = float(np.linalg.norm(axis))
        if norm == 0.0:
            raise ConfigError(f"{label} axis must be a non-zero unit vector, got {axis.tolist()}")
        if abs(norm - 1.0) > _AXIS_NORM_TOLERANCE:
            raise ConfigError(
                f"{label} axis must be a unit vector, got {axis.tolist()} with norm {norm:.6g}"
            )
        axis = axis / norm
        axis.setflags(write=False)
        object.__setattr__(self, "axis_world", axis)

        half_angle = _positive(self.half_angle, f"{label} half_angle")
        if half_angle >= math.pi / 2:
            raise ConfigError(f"{label} half_angle must be < π/2 rad, got {self.half_angle!r}")
        object.__setattr__(self, "half_angle", half_angle)
        object.__setattr__(self, "length", _positive(self.length, f"{label} length"))

        stage_min = _frozen_vector(self.stage_min, f"{label} stage_min")
        stage_max = _frozen_vector(self.stage_max, f"{label} stage_max")
        if not np.all(stage_min < stage_max):
            raise ConfigError(
                f"{label} stage_min must be < stage_max on every axis, got "
                f"{stage_min.tolist()} and {stage_max.tolist()}"
            )
        object.__setattr__(self, "stage_min", stage_min)
        object.__setattr__(self, "stage_max", stage_max)
        object.__setattr__(self, "max_speed", _positive(self.max_speed, f"{label} max_speed"))
        object.__setattr__(self, "max_accel", _positive(self.max_accel, f"{label} max_accel"))
        object.__setattr__(
            self,
            "retract_distance",
            _positive(self.retract_distance, f"{label} retract_distance", allow_zero=True),
        )

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Probe):
            return NotImplemented
        return self.to_dict() == other.to_dict()

    def __hash__(self) -> int:
        # The arrays are read-only, so hashing their values is sound.
        return hash(tuple((key, str(value)) for key, value in self.to_dict().items()))

    def to_dict(self) -> dict:
        """Plain-JSON/YAML dict with the keys of ``probes.yaml``."""
        return {
            "id": self.id,
            "axis": self.axis_world.tolist(),
            "half_angle": self.half_angle,
            "length": self.length,
            "stage_min": self.stage_min.tolist(),
            "stage_max": self.stage_max.tolist(),
            "max_speed": self.max_speed,
            "max_accel": self.max_accel,
            "retract_distance": self.retract_distance,
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> Probe:
        """Build from a ``probes.yaml`` entry; every key is required, none unknown."""
        if not isinstance(data, Mapping):
            raise ConfigError(f"a probe entry must be a mapping, got {data!r}")
        label = f"probe {data.get('id', '?')}"
        missing = [key for key in _PROBE_KEYS if key not in data]
        if missing:
            raise ConfigError(f"{label}: missing key(s) {', '.join(missing)}")
        unknown = sorted(str(key) for key in data if key not in _PROBE_KEYS)
        if unknown:
            raise ConfigError(f"{label}: unknown key(s) {', '.join(unknown)}")
        return cls(
            id=data["id"],
            axis_world=data["axis"],
            half_angle=data["half_angle"],
            length=data["length"],
            stage_min=data["stage_min"],
            stage_max=data["stage_max"],
            max_speed=data["max_speed"],
            max_accel=data["max_accel"],
            retract_distance=data["retract_distance"],
        )


@dataclass(frozen=True)
class ProbeSet:
    """The four probes of the cell, in probe order (``probes[k].id == k + 1``).

    Construction refuses pairs of axes at most φ_i + φ_j apart: their infinite cones
    collide for every (or, at equality, half of every) tip placement, so no grasp using
    both could ever be collision-free. :meth:`from_dict` and :func:`load_probe_set`
    additionally demand :data:`AXIS_SEPARATION_MARGIN` of headroom.

    Attributes
    ----------
    probes : tuple of Probe, length 4
    """

    probes: tuple[Probe, ...]

    def __post_init__(self) -> None:
        probes = tuple(self.probes)
        if len(probes) != N_PROBES:
            raise ConfigError(f"a probe set needs exactly {N_PROBES} probes, got {len(probes)}")
        if not all(isinstance(probe, Probe) for probe in probes):
            raise ConfigError("a probe set must hold Probe records")
        ids = tuple(probe.id for probe in probes)
        if ids != tuple(range(1, N_PROBES + 1)):
            raise ConfigError(f"probe ids must be 1..{N_PROBES} in order, got {list(ids)}")
        object.__setattr__(self, "probes", probes)
        self.check_axis_separation(0.0)

    def check_axis_separation(self, margin: float) -> None:
        """Raise ConfigError if two axes are not more than φ_i + φ_j + ``margin`` apart.

        Parameters
        ----------
        margin : float
            Required headroom [rad] beyond the sum of the two half-angles.
        """
        axes = self.axes_world
        half = self.half_angles
        for i in range(N_PROBES):
            for j in range(i + 1, N_PROBES):
                cos_ij = float(np.clip(axes[i] @ axes[j], -1.0, 1.0))
                angle = math.acos(cos_ij)
                needed = half[i] + half[j] + margin
                if not angle > needed:
                    raise ConfigError(
                        f"probes {i + 1} and {j + 1}: axes are {math.degrees(angle):.2f}° "
                        f"apart, need more than {math.degrees(needed):.2f}° (sum of the "
                        f"half-angles + {math.degrees(margin):.2f}° margin); their cones "
                        "would collide for (nearly) every tip placement"
                    )

    def __len__(self) -> int:
        return len(self.probes)

    def __iter__(self) -> Iterator[Probe]:
        return iter(self.probes)

    def __getitem__(self, index: int) -> Probe:
        return self.probes[index]

    @property
    def ids(self) -> tuple[int, ...]:
        """Probe ids (1..4) in order."""
        return tuple(probe.id for probe in self.probes)

    @property
    def axes_world(self) -> np.ndarray:
        """Unit axes (tip → body), world frame, shape (4, 3)."""
        return np.stack([probe.axis_world for probe in self.probes])

    @property
    def half_angles(self) -> np.ndarray:
        """Half-angles φ_k [rad], shape (4,)."""
        return np.array([probe.half_angle for probe in self.probes])

    @property
    def lengths(self) -> np.ndarray:
        """Modelled cone heights [µm], shape (4,)."""
        return np.array([probe.length for probe in self.probes])

    def to_list(self) -> list[dict]:
        """The ``probes`` entry of a probe-plan/1 JSON: ``[{id, axis, half_angle, length}]``."""
        return [
            {
                "id": probe.id,
                "axis": probe.axis_world.tolist(),
                "half_angle": probe.half_angle,
                "length": probe.length,
            }
            for probe in self.probes
        ]

    def to_dict(self) -> dict:
        """Full plain dict in the ``probes.yaml`` form: ``{"probes": [...]}``."""
        return {"probes": [probe.to_dict() for probe in self.probes]}

    @classmethod
    def from_dict(
        cls, data: Mapping[str, Any], *, axis_margin: float = AXIS_SEPARATION_MARGIN
    ) -> ProbeSet:
        """Build from the ``probes.yaml`` form; entries may come in any id order.

        Parameters
        ----------
        data : mapping
            ``{"probes": [entry, entry, entry, entry]}``, each entry with the keys id,
            axis, half_angle, length, stage_min, stage_max, max_speed, max_accel,
            retract_distance.
        axis_margin : float
            Headroom [rad] demanded between axes beyond φ_i + φ_j.

        Raises
        ------
        ConfigError
            Missing/unknown keys, bad values, wrong probe count or ids, axes too close.
        """
        if not isinstance(data, Mapping):
            raise ConfigError(f"a probe layout must be a mapping with key 'probes', got {data!r}")
        unknown = sorted(str(key) for key in data if key != "probes")
        if unknown:
            raise ConfigError(f"probe layout: unknown key(s) {', '.join(unknown)}")
        if "probes" not in data:
            raise ConfigError("probe layout: missing key probes")
        entries = data["probes"]
        if not isinstance(entries, (list, tuple)):
            raise ConfigError(f"probe layout: 'probes' must be a list, got {entries!r}")
        if len(entries) != N_PROBES:
            raise ConfigError(f"probe layout: need exactly {N_PROBES} probes, got {len(entries)}")
        probes = [Probe.from_dict(entry) for entry in entries]
        ids = sorted(probe.id for probe in probes)
        if ids != list(range(1, N_PROBES + 1)):
            raise ConfigError(
                f"probe layout: ids must be 1..{N_PROBES} once each, got "
                f"{[probe.id for probe in probes]}"
            )
        probe_set = cls(tuple(sorted(probes, key=lambda probe: probe.id)))
        probe_set.check_axis_separation(_positive(axis_margin, "axis_margin", allow_zero=True))
        return probe_set


def load_probe_set(path: str | Path, *, axis_margin: float = AXIS_SEPARATION_MARGIN) -> ProbeSet:
    """Read and validate a probe layout YAML file.

    Parameters
    ----------
    path : str or Path
        YAML file in the ``probes.yaml`` form (see :meth:`ProbeSet.from_dict`).
    axis_margin : float
        Headroom [rad] demanded between axes beyond φ_i + φ_j.

    Raises
    ------
    ConfigError
        Unreadable file, invalid YAML, or an invalid layout (the message names the file
        and the bad value).
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise ConfigError(f"cannot read probe layout {path}: {exc}") from exc
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise ConfigError(f"probe layout {path} is not valid YAML: {exc}") from exc
    try:
        return ProbeSet.from_dict(data, axis_margin=axis_margin)
    except ConfigError as exc:
        raise ConfigError(f"probe layout {path}: {exc}") from exc


@functools.lru_cache(maxsize=1)
def default_probe_set() -> ProbeSet:
    """The shipped default layout (``probe_common/config/probes.yaml``, the square).

    Cached: the record is immutable (frozen dataclass, read-only arrays).
    """
    resource = importlib.resources.files("probe_common") / "config" / "probes.yaml"
    with importlib.resources.as_file(resource) as path:
        return load_probe_set(path)
