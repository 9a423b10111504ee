"""Planner parameters (paper defaults) as one frozen dataclass."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields, replace

from probe_common.validators import is_integer
from probe_planner.core.errors import ConfigError

SAMPLINGS = ("octa", "ico")


@dataclass(frozen=True)
class PlannerParams:
    """Physical and sampling parameters of the planner.

    Attributes
    ----------
    half_angle : float
        Probe cone half-angle φ [rad] (paper: π/6).
    margin : float
        Safety margin Δφ [rad] added to φ for accessibility (paper: π/20).
    mu : float
        Coulomb friction coefficient at the probe tips (paper: 0.5).
    f_max : float
        Largest force a grasping probe applies [µN] (paper: 1).
    f_pulloff : float
        Pull-off (adhesion) force of a detaching probe [µN] (paper: 0.5).
    gait_cost : float
        Cost g_g of one finger-gaiting step [rad] (paper: π).
    adhesion : bool
        Worst-case adhesion model on gait edges (paper §4.1).
    sampling : str
        ``"octa"`` or ``"ico"`` geodesic sampling of SO(3).
    generations : int
        Number of generations N (paper: 4). The samples reach N·θ_samp from home; the
        default 8 × π/8 = π ends in the half-turn shell, so they cover all of SO(3).
    theta_samp : float
        Rotation angle step between generations θ_samp [rad] (paper: π/6; default π/8).
        π/8 samples the 45° turns about the principal axes, where a part drawn
        axis-aligned hands a face over from one probe to the next: at π/6 the graph of
        such a part has an island around its CAD pose that no plan leaves (docs/reach.md).
        The paper's sampling is ``theta_samp=π/6, generations=4``.
    axis_max_level : int
        Finest subdivision level of the rotation-axis meshes: generation n uses level
        min(n − 1, axis_max_level). The paper's N ≤ 4 never goes beyond level 3, so the
        default 3 reproduces it; later generations reuse the level-3 axes.
    n_contacts : int
        Target number of contact points n_c on the object (paper: 41–44).
    pyramid_sides : int
        Sides of the inscribed pyramid that linearises each friction cone.
    collision_step : float
        Angular step δθ [rad] at which cone separation is checked along rotations;
        the check inflates the cones by δθ/2 so it is conservative between samples.
    collision_margin : float
        Extra half-angle [rad] added to the cones in the probe–probe test.
    contact_seed : int
        Seed of the contact sampler's ``numpy.random.Generator``.
    """

    half_angle: float = math.pi / 6
    margin: float = math.pi / 20
    mu: float = 0.5
    f_max: float = 1.0
    f_pulloff: float = 0.5
    gait_cost: float = math.pi
    adhesion: bool = True
    sampling: str = "octa"
    generations: int = 8
    theta_samp: float = math.pi / 8
    axis_max_level: int = 3
    n_contacts: int = 44
    pyramid_sides: int = 4
    collision_step: float = math.radians(2.0)
    collision_margin: float = 0.0
    contact_seed: int = 0

    def __post_init__(self) -> None:
        if self.sampling not in SAMPLINGS:
            raise ConfigError(f"sampling must be one of {SAMPLINGS}, got {self.sampling!r}")
        if not (is_integer(self.generations) and 1 <= self.generations <= 8):
            raise ConfigError(f"generations must be an integer in 1..8, got {self.generations!r}")
        if not (is_integer(self.axis_max_level) and 0 <= self.axis_max_level <= 10):
            raise ConfigError(
                f"axis_max_level must be an integer in 0..10, got {self.axis_max_level!r}"
            )
        for name in ("half_angle", "margin", "mu", "f_max", "theta_samp", "collision_step"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ConfigError(f"{name} must be finite and > 0, got {value!r}")
        for name in ("f_pulloff", "gait_cost", "collision_margin"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ConfigError(f"{name} must be finite and >= 0, got {value!r}")
        if self.half_angle + self.margin >= math.pi / 2:
            raise ConfigError("half_angle + margin must be < π/2")
        if not (is_integer(self.n_contacts) and 4 <= self.n_contacts <= 200):
            raise ConfigError(f"n_contacts must be an integer in 4..200, got {self.n_contacts!r}")
        if not (is_integer(self.pyramid_sides) and self.pyramid_sides >= 3):
            raise ConfigError(f"pyramid_sides must be an integer >= 3, got {self.pyramid_sides!r}")
        # numpy integers are accepted and stored as int: the cache key is their JSON.
        for name in ("generations", "axis_max_level", "n_contacts", "pyramid_sides"):
            object.__setattr__(self, name, int(getattr(self, name)))

    @property
    def phi_l(self) -> float:
        """Admissible angle φ_l = φ + Δφ [rad] of the accessibility test (eq. 2)."""
        return self.half_angle + self.margin

    def to_dict(self) -> dict:
        """Plain-JSON dict of every field."""
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict) -> PlannerParams:
        """Build from a dict, rejecting unknown keys with a clear message."""
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(data) - known)
        if unknown:
            raise ConfigError(f"unknown planner parameter(s): {', '.join(unknown)}")
        return cls(**data)

    def with_(self, **changes) -> PlannerParams:
        """Copy with some fields changed (validated)."""
        return replace(self, **changes)
