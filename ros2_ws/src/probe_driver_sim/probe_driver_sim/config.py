"""Driver configuration: settings from ``config/driver.yaml`` and the probe stages (no ROS).

``driver.yaml`` is a ROS 2 parameter file (``/**: ros__parameters: {...}``), so the same
file can also be given to the node with ``--ros-args --params-file``. The probe geometry and
stage limits come from the cell's one probe layout (``probe_common/config/probes.yaml`` by
default, read through :mod:`probe_common.probes`), so planner and driver agree.
"""

from __future__ import annotations

import importlib.resources
import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import yaml

from probe_common.errors import ConfigError
from probe_common.probes import Probe, default_probe_set, load_probe_set
from probe_common.validators import dataclass_from_mapping, is_integer, positive_number
from probe_driver.errors import DriverConfigError
from probe_driver.stages import check_stages


@dataclass(frozen=True)
class DriverSettings:
    """Settings of the simulated driver (the node's ROS parameters).

    Attributes
    ----------
    control_rate : float
        Rate of the control loop and of every published topic [Hz].
    time_scale : float
        Simulation speed factor: trajectory time runs ``time_scale`` times faster than the
        node clock (1 = real time).
    probes_config : str
        Probe layout YAML (``probes.yaml`` form); ``""`` = the cell's default layout.
    frame_id : str
        World frame of every published header.
    home_center_um : tuple of 3 float
        Where objects are expected, world [µm]; home tips are set back from it.
    home_distance_um : float
        Stand-off of each probe's home tip from ``home_center_um`` along its axis [µm].
    idle_status_rate : float
        Rate of ``execution_status`` while no plan executes [Hz] (while one does: every
        control tick; a change of state, plan or message: at once).
    profile : str
        Disturbance profile: ``ideal`` (perfect tracking, the default), ``realistic``,
        ``harsh``, or a profile YAML file (:mod:`probe_driver_sim.disturbances`).
    seed : int
        Seed of the profile's random generator (one ``numpy.random.Generator``).
    inject_slips : str
        Extra slips to inject, comma-separated ``STEP:PROGRESS:ANGLE_DEG[:PROBE]``
        (``"3:0.5:6"``: at half of step 3, 6° about a grasping probe's contact normal);
        ``""`` = none.
    """

    control_rate: float = 100.0
    time_scale: float = 1.0
    probes_config: str = ""
    frame_id: str = "world"
    home_center_um: tuple[float, float, float] = (0.0, 0.0, 0.0)
    home_distance_um: float = 1000.0
    idle_status_rate: float = 1.0
    profile: str = "ideal"
    seed: int = 0
    inject_slips: str = ""

    def __post_init__(self) -> None:
        if not is_integer(self.seed) or self.seed < 0:
            raise DriverConfigError(f"seed must be an integer >= 0, got {self.seed!r}")
        for name in ("profile", "inject_slips"):
            if not isinstance(getattr(self, name), str):
                raise DriverConfigError(f"{name} must be a string, got {getattr(self, name)!r}")
        for name in ("control_rate", "time_scale", "home_distance_um", "idle_status_rate"):
            value = positive_number(getattr(self, name), name, error=DriverConfigError)
            object.__setattr__(self, name, value)
        center = tuple(float(x) for x in self.home_center_um)
        if len(center) != 3 or not all(math.isfinite(x) for x in center):
            raise DriverConfigError(
                f"home_center_um must be 3 finite numbers, got {self.home_center_um!r}"
            )
        object.__setattr__(self, "home_center_um", center)
        if not isinstance(self.frame_id, str) or not self.frame_id:
            raise DriverConfigError(f"frame_id must be a non-empty string, got {self.frame_id!r}")
        if not isinstance(self.probes_config, str):
            raise DriverConfigError(
                f"probes_config must be a path string, got {self.probes_config!r}"
            )

    @property
    def control_period(self) -> float:
        """Control period on the node clock [s]."""
        return 1.0 / self.control_rate

    def to_dict(self) -> dict:
        """Plain dict of every field."""
        return asdict(self)

    def disturbance_profile(self):
        """The :class:`~probe_driver_sim.disturbances.DisturbanceProfile` selected by
        ``profile``, with ``inject_slips`` added.

        Raises
        ------
        DriverConfigError
            Unknown profile, bad file, bad injected slip.
        """
        from probe_driver_sim.disturbances import disturbed_settings, load_profile

        slips = [s for s in self.inject_slips.split(",") if s.strip()]
        return disturbed_settings(load_profile(self.profile or "ideal"), slips)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> DriverSettings:
        """Build from a flat mapping, rejecting unknown keys."""
        return dataclass_from_mapping(cls, data, "driver setting", error=DriverConfigError)


def default_driver_config_path() -> Path:
    """The shipped ``probe_driver_sim/config/driver.yaml``."""
    return Path(str(importlib.resources.files("probe_driver_sim") / "config" / "driver.yaml"))


def load_driver_settings(path: str | Path | None = None) -> DriverSettings:
    """Read driver settings from a YAML file (default: the shipped ``driver.yaml``).

    Parameters
    ----------
    path : str or Path, optional
        A ROS 2 parameter file (``/**`` or ``probe_driver_sim`` → ``ros__parameters``) or a
        flat mapping of :class:`DriverSettings` fields.

    Raises
    ------
    DriverConfigError
        Unreadable file, invalid YAML, unknown keys or bad values (the message names the
        file).
    """
    path = Path(path) if path else default_driver_config_path()
    try:
        data = yaml.safe_load(path.read_text(encoding="utf-8")) or {}
    except (OSError, yaml.YAMLError) as exc:
        raise DriverConfigError(f"cannot read driver config {path}: {exc}") from exc
    if not isinstance(data, Mapping):
        raise DriverConfigError(f"driver config {path} must be a mapping, got {data!r}")
    for key in ("/**", "probe_driver_sim", "/probe_driver_sim"):
        if key in data:
            data = (data[key] or {}).get("ros__parameters", {})
            break
    try:
        return DriverSettings.from_dict(data)
    except (DriverConfigError, TypeError) as exc:
        raise DriverConfigError(f"driver config {path}: {exc}") from exc


def load_stages(probes_config: str | Path | None = None) -> tuple[Probe, ...]:
    """The four stages from a probe layout YAML (``""``/None: the cell's default).

    Raises
    ------
    DriverConfigError
        When the layout cannot be read or is invalid (wrapping the layout's ConfigError).
    """
    try:
        probe_set = load_probe_set(probes_config) if probes_config else default_probe_set()
    except ConfigError as exc:
        raise DriverConfigError(str(exc)) from exc
    return check_stages(probe_set)
