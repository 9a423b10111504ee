"""Disturbance profiles of the simulated driver: what makes a real cell imperfect (no ROS).

Pure numpy/scipy. Units: µm, µN, s, rad (profile files give angles in degrees, named
``*_deg``). Quaternions ``[x, y, z, w]``, object → world.

The driver tracks a *nominal* pose: the one its trajectory says (exactly the plan). A
:class:`Disturbances` instance turns each nominal sample into what really happens:

- **stage positioning error**: every tip is off its commanded position by a constant bias
  per stage and axis (encoder zero, thermal drift: ``stage_bias_um``, σ of a draw at start)
  plus white noise per tick and axis (``stage_noise_um``, σ);
- **tip calibration error**: a constant offset of each tip from where its stage believes it
  is (``tip_calibration_um``, σ per axis, drawn at start: the tip was located under the
  microscope to a few µm);
- the object held by three (or four) tips follows them: its true pose is the nominal one
  composed with the small rigid least-squares fit of the nominal grasping tips onto the
  real ones (:func:`grasp_fit`);
- **contact slip**: the object turns relative to the probes, either *about the contact
  normal* at one probe (a pivot: the tip's friction cannot hold the torsion) or *sliding*
  (one contact slides, the part turns about the line through the other two). Slips fire
  at random during rotations at ``slip_rate_per_s`` per second of motion, and
  deterministically at a gait when a set-point force leaves its friction cone about the
  *real* contact normal by more than ``friction_margin_deg`` (:func:`cone_excess`). A slip
  turns the part by an angle drawn from ``slip_angle_deg`` and stays: the error is carried
  in the object frame (``R_true = R_fit · R_nominal · E``), so later rotations carry it along;
- **adhesion drag on detach**: a detaching probe pulls the part with the real pull-off
  force, ``f_po`` times a factor drawn from ``pulloff_scale`` (adhesion varies with
  humidity and charge). The remaining grasp's set-points balance exactly ``f_po`` (the
  planner's worst case); scaled to the real pull they must stay under ``f_max``, or the
  part is dragged: it turns about the axis of the pull's torque about O;
- a slip larger than ``lose_angle_deg`` loses the part (:attr:`DisturbanceEvent.lost`): the
  driver fails the execution with the reason ("probe 3 slipped at step 4, part lost").

All randomness comes from one seeded ``numpy.random.Generator``. The ``ideal`` profile has
every term zero: :attr:`DisturbanceProfile.is_ideal`, and the driver then uses no
:class:`Disturbances` at all (exactly today's perfect tracking).
"""

from __future__ import annotations

import enum
import importlib.resources
import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
import yaml
from scipy.spatial.transform import Rotation

from probe_common.execution import PART_LOST
from probe_common.probes import N_PROBES
from probe_common.steps import StepKind
from probe_common.validators import dataclass_from_mapping, positive_number
from probe_driver.errors import DriverConfigError
from probe_driver.plan_records import DriverPlan
from probe_driver.segments import MotionSample
from probe_driver.trajectory import Trajectory

#: Profiles shipped in ``probe_driver_sim/profiles/<name>.yaml``.
PROFILE_NAMES = ("ideal", "realistic", "harsh")


class DisturbanceKind(enum.Enum):
    """What fired."""

    PIVOT = "pivot"  # turned about a contact normal (random slip)
    SLIDE = "slide"  # a contact slid (random slip)
    FRICTION = "friction"  # a set-point force left its friction cone (at a gait)
    DRAG = "drag"  # adhesion drag on detach (the remaining grasp could not hold)
    INJECTED = "injected"  # a slip scheduled by the profile (tests, demos)


@dataclass(frozen=True)
class ScheduledSlip:
    """A slip that fires once, when the first plan to get there reaches it.

    Attributes
    ----------
    step : int
        Plan step, numbered from 1 (as people read them).
    progress : float
        Progress within that step [0, 1] at which it fires.
    angle_deg : float
        Signed slip angle [deg] about the contact normal of ``probe``.
    probe : int
        Probe 1..4 (must hold the part then; 0: the first grasping probe).
    """

    step: int
    progress: float
    angle_deg: float
    probe: int = 0

    @classmethod
    def parse(cls, text: str) -> ScheduledSlip:
        """``"STEP:PROGRESS:ANGLE_DEG[:PROBE]"``, e.g. ``"3:0.5:6"``.

        Raises
        ------
        DriverConfigError
            When the text is not of that form (the message quotes it).
        """
        parts = str(text).split(":")
        try:
            if len(parts) not in (3, 4):
                raise ValueError
            slip = cls(
                int(parts[0]),
                float(parts[1]),
                float(parts[2]),
                int(parts[3] or 0) if len(parts) == 4 else 0,
            )
        except ValueError:
            raise DriverConfigError(
                f"a scheduled slip is STEP:PROGRESS:ANGLE_DEG[:PROBE], got {text!r}"
            ) from None
        if slip.step < 1 or not 0.0 <= slip.progress <= 1.0 or not 0 <= slip.probe <= N_PROBES:
            raise DriverConfigError(f"scheduled slip out of range: {text!r}")
        return slip


def _pair(value, name: str) -> tuple[float, float]:
    lo, hi = (float(v) for v in value)
    if not (math.isfinite(lo) and math.isfinite(hi) and 0.0 <= lo <= hi):
        raise DriverConfigError(f"{name} must be [low, high] with 0 <= low <= high, got {value!r}")
    return lo, hi


@dataclass(frozen=True)
class DisturbanceProfile:
    """One disturbance profile (a ``profiles/*.yaml`` file; every default is ``ideal``).

    Attributes
    ----------
    name : str
    stage_noise_um : tuple of 3 float
        σ of each stage's white positioning noise per tick, x, y, z [µm].
    stage_bias_um : tuple of 3 float
        σ of each stage's constant positioning bias (drawn once), x, y, z [µm].
    tip_calibration_um : float
        σ per axis of each tip's constant calibration offset (drawn once) [µm].
    slip_rate_per_s : float
        Random slips per second of rotation [1/s].
    slip_angle_deg : tuple of 2 float
        Range of a slip's angle [deg] (uniform; the sign is random).
    slide_share : float
        Share of random slips that slide (the others pivot about a contact normal) [0, 1].
    friction_margin_deg : float
        A gait set-point force more than this outside its friction cone about the real
        contact normal makes the part slip [deg]; 0 = no such test.
    pulloff_scale : tuple of 2 float
        Range of the real pull-off force as a multiple of the plan's ``f_po`` (uniform).
    lose_angle_deg : float
        A slip of this angle or more loses the part [deg].
    reseat_max_deg, reseat_max_um : float
        A plan starting this close to the true pose (with the held grasp) is accepted and
        the grasp re-seated first (:func:`probe_driver.trajectory.reseated_state`).
    vision_noise_deg : float
        σ of the camera's orientation noise per axis (rotation vector) [deg].
    vision_noise_um : float
        σ of the camera's position noise per axis [µm].
    vision_latency_s : float
        Age of a measurement when it is published [s].
    vision_rate_hz : float
        Rate of ``/object_pose_measured`` [Hz].
    scheduled_slips : tuple of ScheduledSlip
        Slips injected at given steps (each fires once).
    """

    name: str = "ideal"
    stage_noise_um: tuple[float, float, float] = (0.0, 0.0, 0.0)
    stage_bias_um: tuple[float, float, float] = (0.0, 0.0, 0.0)
    tip_calibration_um: float = 0.0
    slip_rate_per_s: float = 0.0
    slip_angle_deg: tuple[float, float] = (0.0, 0.0)
    slide_share: float = 0.5
    friction_margin_deg: float = 0.0
    pulloff_scale: tuple[float, float] = (1.0, 1.0)
    lose_angle_deg: float = 90.0
    reseat_max_deg: float = 0.0
    reseat_max_um: float = 0.0
    vision_noise_deg: float = 0.0
    vision_noise_um: float = 0.0
    vision_latency_s: float = 0.0
    vision_rate_hz: float = 30.0
    scheduled_slips: tuple[ScheduledSlip, ...] = ()

    def __post_init__(self) -> None:
        for name in ("stage_noise_um", "stage_bias_um"):
            vec = tuple(float(v) for v in getattr(self, name))
            if len(vec) != 3 or not all(math.isfinite(v) and v >= 0 for v in vec):
                raise DriverConfigError(f"{name} must be 3 numbers >= 0, got {vec!r}")
            object.__setattr__(self, name, vec)
        for name in (
            "tip_calibration_um",
            "slip_rate_per_s",
            "friction_margin_deg",
            "lose_angle_deg",
            "reseat_max_deg",
            "reseat_max_um",
            "vision_noise_deg",
            "vision_noise_um",
            "vision_latency_s",
            "vision_rate_hz",
            "slide_share",
        ):
            value = getattr(self, name)
            value = positive_number(value, name, allow_zero=True, error=DriverConfigError)
            object.__setattr__(self, name, value)
        if self.slide_share > 1.0 or self.vision_rate_hz <= 0.0:
            raise DriverConfigError("slide_share must be <= 1 and vision_rate_hz > 0")
        object.__setattr__(self, "slip_angle_deg", _pair(self.slip_angle_deg, "slip_angle_deg"))
        object.__setattr__(self, "pulloff_scale", _pair(self.pulloff_scale, "pulloff_scale"))
        slips = tuple(
            s if isinstance(s, ScheduledSlip) else ScheduledSlip.parse(s)
            for s in self.scheduled_slips
        )
        object.__setattr__(self, "scheduled_slips", slips)

    @property
    def is_ideal(self) -> bool:
        """True when nothing disturbs the motion (the driver then tracks plans exactly)."""
        return (
            not any(self.stage_noise_um)
            and not any(self.stage_bias_um)
            and self.tip_calibration_um == 0.0
            and self.slip_rate_per_s == 0.0
            and self.pulloff_scale[1] <= 1.0
            and self.friction_margin_deg == 0.0
            and not self.scheduled_slips
        )

    def to_dict(self) -> dict:
        """Plain dict (scheduled slips as ``"STEP:PROGRESS:ANGLE_DEG:PROBE"`` strings)."""
        data = asdict(self)
        data["scheduled_slips"] = [
            f"{s.step}:{s.progress:g}:{s.angle_deg:g}:{s.probe}" for s in self.scheduled_slips
        ]
        return data

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> DisturbanceProfile:
        """Build from a flat mapping, rejecting unknown keys."""
        try:
            return dataclass_from_mapping(cls, data, "disturbance setting", error=DriverConfigError)
        except DriverConfigError:
            raise
        except (TypeError, ValueError) as exc:
            raise DriverConfigError(f"bad disturbance setting: {exc}") from None


def profile_path(name: str) -> Path:
    """The shipped file of profile ``name`` (``ideal``, ``realistic``, ``harsh``)."""
    return Path(str(importlib.resources.files("probe_driver_sim") / "profiles" / f"{name}.yaml"))


def load_profile(name_or_path: str | Path) -> DisturbanceProfile:
    """A shipped profile by name, or a profile YAML file (a flat mapping of the fields).

    Raises
    ------
    DriverConfigError
        Unknown name, unreadable file, unknown keys or bad values (the message names them).
    """
    text = str(name_or_path)
    if text in PROFILE_NAMES:
        path = profile_path(text)
    elif text.endswith((".yaml", ".yml")):
        path = Path(text)
    else:
        raise DriverConfigError(
            f"unknown disturbance profile {text!r} (shipped: {', '.join(PROFILE_NAMES)}; "
            "or a .yaml file)"
        )
    try:
        data = yaml.safe_load(path.read_text(encoding="utf-8")) or {}
    except (OSError, yaml.YAMLError) as exc:
        raise DriverConfigError(f"cannot read disturbance profile {path}: {exc}") from exc
    if not isinstance(data, Mapping):
        raise DriverConfigError(f"disturbance profile {path} must be a mapping")
    data = dict(data)
    data.setdefault("name", path.stem)
    try:
        return DisturbanceProfile.from_dict(data)
    except DriverConfigError as exc:
        raise DriverConfigError(f"disturbance profile {path}: {exc}") from None


# --------------------------------------------------------------------------------------
# the physics, as pure functions
# --------------------------------------------------------------------------------------


def cone_excess(force_world, normal_world, mu: float) -> float:
    """How far a contact force lies outside its friction cone [rad] (≤ 0: inside).

    The probe pushes on the object, so a force inside the Coulomb cone points into the
    object: its angle to the inward normal ``-n`` is at most ``atan(μ)``. Adhesion is not
    counted (the planner's worst case: grasping probes get the plain cone).

    Parameters
    ----------
    force_world : array_like, shape (3,)
        Force of the probe on the object, world [µN].
    normal_world : array_like, shape (3,)
        Outward unit normal at the contact, world.
    mu : float
        Friction coefficient.

    Returns
    -------
    float
        ``angle(f, -n) - atan(μ)`` [rad]; ``-atan(μ)`` for a zero force.
    """
    f = np.asarray(force_world, dtype=float)
    n = np.asarray(normal_world, dtype=float)
    norm = float(np.linalg.norm(f))
    if norm == 0.0:
        return -math.atan(mu)
    cos = float(np.clip(-(f @ n) / (norm * np.linalg.norm(n)), -1.0, 1.0))
    return math.acos(cos) - math.atan(mu)


def grasp_fit(
    points_world, errors_world, ridge: float = 1.0 / 6.0
) -> tuple[np.ndarray, np.ndarray]:
    """Small rigid motion of a held part whose grasping tips are off by ``errors_world``.

    Small-angle least squares: the rotation vector ``δθ`` and translation ``t`` minimising
    ``Σ_k ‖δθ × r_k + t − e_k‖²`` (``r_k`` the tips about their centroid), so
    ``t = mean(e)`` and ``(A + λ I) δθ = Σ_k r_k × (e_k − t)`` with ``A = Σ_k (‖r_k‖² I −
    r_k r_kᵀ)`` (the contact points' inertia about their centroid). The ridge
    ``λ = ridge · trace(A)`` keeps a nearly collinear contact triangle from turning µm of
    tip error into degrees: the grasp's friction takes up motions its contacts barely
    constrain. ``ridge = 0`` is the plain (Kabsch) fit to first order.

    Parameters
    ----------
    points_world : array_like, shape (m, 3)
        Nominal grasping tips, world [µm] (m ≥ 3).
    errors_world : array_like, shape (m, 3)
        Real minus nominal tip positions, world [µm].
    ridge : float

    Returns
    -------
    rotvec : ndarray, shape (3,)
        World-frame rotation vector about the tips' centroid [rad].
    translation : ndarray, shape (3,)
        [µm].
    """
    r = np.asarray(points_world, dtype=float)
    r = r - r.mean(axis=0)
    e = np.asarray(errors_world, dtype=float)
    t = e.mean(axis=0)
    a = np.sum(np.einsum("ki,ki->k", r, r)) * np.eye(3) - r.T @ r
    b = np.sum(np.cross(r, e - t), axis=0)
    rotvec = np.linalg.solve(a + ridge * np.trace(a) * np.eye(3), b)
    return rotvec, t


class DisturbanceEvent(NamedTuple):
    """One disturbance that fired (published on ``/disturbances`` and logged).

    Attributes
    ----------
    kind : DisturbanceKind
    probe : int
        Probe 1..4 concerned (the slipping or detaching one).
    step_index : int
        0-based plan step (-1: approach, re-seat or idle).
    angle : float
        Slip angle [rad] (signed).
    axis_object : tuple of 3 float
        Unit axis of the slip, object frame.
    lost : bool
        The part is lost: the driver fails the execution.
    message : str
        For people: ``"probe 3 slipped at step 4 (pivot, 5.2°)"``,
        ``"probe 3 slipped at step 4, part lost"``.
    """

    kind: DisturbanceKind
    probe: int
    step_index: int
    angle: float
    axis_object: tuple[float, float, float]
    lost: bool
    message: str

    def to_dict(self) -> dict:
        """JSON-ready form (angle also in degrees; step numbered from 1)."""
        return {
            "kind": self.kind.value,
            "probe": self.probe,
            "step": self.step_index + 1,
            "angle_rad": self.angle,
            "angle_deg": math.degrees(self.angle),
            "axis_object": list(self.axis_object),
            "lost": self.lost,
            "message": self.message,
        }


def _unit(v) -> np.ndarray:
    v = np.asarray(v, dtype=float)
    n = float(np.linalg.norm(v))
    return v / n if n > 1e-12 else np.array([0.0, 0.0, 1.0])


class Disturbances:
    """The disturbed cell: turns the driver's nominal samples into what really happens.

    Parameters
    ----------
    profile : DisturbanceProfile
    rng : numpy.random.Generator
        The only source of randomness (seed it for a reproducible run).

    Attributes
    ----------
    tip_offsets_world : ndarray, shape (4, 3)
        Constant error of each tip (stage bias + calibration), world [µm].
    error : Rotation
        Object-frame orientation error ``E`` accumulated by slips.
    shift : ndarray, shape (3,)
        Position error ``d`` accumulated by slips, in the nominal object frame [µm]: the
        true centre is ``c + R d`` (before the grasp fit). A slip turns the part about a
        point of it that stays put (a pivoting contact, the line through two contacts),
        so a slip moves the centre as well as turning the part.
    """

    def __init__(self, profile: DisturbanceProfile, rng: np.random.Generator) -> None:
        self.profile = profile
        self.rng = rng
        bias = rng.normal(0.0, 1.0, (N_PROBES, 3)) * np.asarray(profile.stage_bias_um)
        calibration = rng.normal(0.0, profile.tip_calibration_um, (N_PROBES, 3))
        self.tip_offsets_world = bias + calibration
        self._noise = np.asarray(profile.stage_noise_um)
        self.error = Rotation.identity()
        self.shift = np.zeros(3)
        self._fit = Rotation.identity()  # the grasp fit of the last tick
        self._fit_about = (np.zeros(3), np.zeros(3))  # (centroid, shift) of that fit [µm]
        self._fired: set[ScheduledSlip] = set()
        self._segment = None  # (plan id, segment index) of the last tick
        self.true_position: np.ndarray | None = None
        self.true_orientation: np.ndarray | None = None

    # -- plan boundaries ---------------------------------------------------------------

    def new_object(self) -> None:
        """A plan starts with an approach: a fresh part, placed exactly (no error yet)."""
        self.error = Rotation.identity()
        self.shift = np.zeros(3)

    def rebase(self, nominal_orientation, nominal_position=None) -> None:
        """The grasp was re-seated on a plan starting at ``nominal_orientation`` (and
        ``nominal_position`` [µm]): the errors become what is left between it and the true
        pose (the measurement error).

        The true pose is ``fit · nominal · E`` and ``fit(c + R d − m) + m + t`` (``m``,
        ``t``: the fit's centroid and shift); the grasp fit of the tips' errors stays with
        the grasp, so ``E = nominal⁻¹ · fit⁻¹ · true`` and ``d = R⁻¹ (fit⁻¹(true − m − t)
        + m − c)`` (the fit is not counted twice).
        """
        if self.true_orientation is None:
            return
        nominal = Rotation.from_quat(nominal_orientation)
        self.error = nominal.inv() * self._fit.inv() * Rotation.from_quat(self.true_orientation)
        if nominal_position is not None and self.true_position is not None:
            centroid, shift = self._fit_about
            unfit = self._fit.inv().apply(self.true_position - centroid - shift) + centroid
            self.shift = nominal.inv().apply(unfit - np.asarray(nominal_position, dtype=float))

    # -- one tick ----------------------------------------------------------------------

    def apply(
        self,
        sample: MotionSample,
        *,
        plan: DriverPlan | None,
        trajectory: Trajectory | None,
        tau: float,
        dtau: float,
        grasp,
    ) -> tuple[MotionSample, list[DisturbanceEvent]]:
        """The real sample for a nominal one, and the disturbances that fired this tick.

        Parameters
        ----------
        sample : MotionSample
            Nominal, unbatched (tips (4, 3) [µm], pose).
        plan, trajectory : DriverPlan, Trajectory or None
            What runs (None when idle).
        tau : float
            Trajectory time of the sample [s].
        dtau : float
            Trajectory time since the previous tick [s] (for the slip rate).
        grasp : tuple of 4 int, or None
            Probes holding the part now.
        """
        events: list[DisturbanceEvent] = []
        holding = grasp is not None and sum(1 for c in grasp if c) >= 3
        if trajectory is not None and plan is not None and holding:
            events = self._slips(plan, trajectory, tau, dtau, grasp)
        noise = self.rng.normal(0.0, 1.0, (N_PROBES, 3)) * self._noise
        tips_real = sample.tips_world + self.tip_offsets_world + noise
        nominal = Rotation.from_quat(sample.object_orientation)
        position = np.asarray(sample.object_position, dtype=float) + nominal.apply(self.shift)
        if holding:
            engaged = np.flatnonzero(np.asarray(grasp) != 0)
            nominal_tips = sample.tips_world[engaged]
            rotvec, shift = grasp_fit(nominal_tips, tips_real[engaged] - nominal_tips)
            fit = Rotation.from_rotvec(rotvec)
            self._fit = fit
            centroid = nominal_tips.mean(axis=0)
            self._fit_about = (centroid, shift)
            rotation = fit * nominal * self.error
            position = fit.apply(position - centroid) + centroid + shift
        else:
            self._fit = Rotation.identity()
            self._fit_about = (np.zeros(3), np.zeros(3))
            rotation = nominal * self.error
        orientation = rotation.as_quat()
        self.true_position, self.true_orientation = position, orientation
        real = MotionSample(
            tips_real,
            position,
            orientation,
            tips_real.reshape(3 * N_PROBES),
            sample.joint_velocities,
        )
        return real, events

    def _slips(self, plan, trajectory, tau, dtau, grasp) -> list[DisturbanceEvent]:
        seg_index = trajectory.segment_at(tau)
        segment = trajectory.segments[seg_index]
        step_index = segment.step_index
        events = []
        entered = (plan.plan_id, seg_index) != self._segment
        self._segment = (plan.plan_id, seg_index)
        p = self.profile
        if segment.phase == "rotate" and p.slip_rate_per_s > 0.0 and dtau > 0.0:
            if self.rng.random() < -math.expm1(-p.slip_rate_per_s * dtau):
                events.append(self._random_slip(plan, grasp, step_index))
        for slip in p.scheduled_slips:
            if slip in self._fired or step_index != slip.step - 1:
                continue
            if trajectory.progress_at(tau).step_progress >= slip.progress:
                self._fired.add(slip)
                events.append(self._scheduled(plan, grasp, step_index, slip))
        if entered and segment.phase == "detach":
            events += self._detach(plan, plan.steps[step_index], step_index)
        return [e for e in events if e is not None]

    def _turn(self, axis_object, angle: float, pivot_object) -> None:
        """Turn the part by ``angle`` about ``axis_object`` through its point ``pivot_object``
        [µm] (object frame): that point stays put, so the centre moves by ``p − δ p``."""
        turn = Rotation.from_rotvec(_unit(axis_object) * angle)
        pivot = np.asarray(pivot_object, dtype=float)
        self.shift = self.shift + self.error.apply(pivot - turn.apply(pivot))
        self.error = self.error * turn

    def _event(self, kind, probe, step_index, angle, axis, pivot) -> DisturbanceEvent:
        lost = abs(angle) >= math.radians(self.profile.lose_angle_deg)
        where = f"probe {probe} slipped at step {step_index + 1}"
        message = (
            f"{where}, {PART_LOST}"
            if lost
            else f"{where} ({kind.value}, {math.degrees(abs(angle)):.1f}°)"
        )
        self._turn(axis, angle, pivot)
        return DisturbanceEvent(
            kind,
            probe,
            step_index,
            float(angle),
            tuple(float(x) for x in _unit(axis)),
            lost,
            message,
        )

    def _draw_angle(self) -> float:
        lo, hi = self.profile.slip_angle_deg
        return math.radians(self.rng.uniform(lo, hi)) * (1.0 if self.rng.random() < 0.5 else -1.0)

    def _random_slip(self, plan, grasp, step_index) -> DisturbanceEvent:
        engaged = [k for k in range(N_PROBES) if grasp[k]]
        k = int(self.rng.choice(engaged))
        angle = self._draw_angle()
        points = plan.contact_points(grasp)
        normals = plan.contact_normals(grasp)
        if self.rng.random() < self.profile.slide_share or normals is None:
            # Contact k slides: the part turns about the line through the other two.
            i, j = (e for e in engaged if e != k)
            return self._event(
                DisturbanceKind.SLIDE, k + 1, step_index, angle, points[j] - points[i], points[i]
            )
        return self._event(DisturbanceKind.PIVOT, k + 1, step_index, angle, normals[k], points[k])

    def _scheduled(self, plan, grasp, step_index, slip: ScheduledSlip) -> DisturbanceEvent:
        engaged = [k for k in range(N_PROBES) if grasp[k]]
        k = slip.probe - 1 if slip.probe and grasp[slip.probe - 1] else engaged[0]
        normals = plan.contact_normals(grasp)
        points = plan.contact_points(grasp)
        axis = normals[k] if normals is not None else points[k]
        return self._event(
            DisturbanceKind.INJECTED,
            k + 1,
            step_index,
            math.radians(slip.angle_deg),
            axis,
            points[k],
        )

    def _detach(self, plan: DriverPlan, step, step_index: int) -> list[DisturbanceEvent]:
        """Friction-cone and adhesion-drag checks at the detach of a gait."""
        if step.kind != StepKind.GAIT or step.forces_world is None or plan.mu <= 0.0:
            return []
        normals = plan.contact_normals(step.grasp_after)
        if normals is None:
            return []
        before, after = np.asarray(step.grasp_before), np.asarray(step.grasp_after)
        k_d = int(np.flatnonzero((before != 0) & (after == 0))[0])
        true_rot = (
            Rotation.from_quat(self.true_orientation)
            if self.true_orientation is not None
            else Rotation.from_quat(step.orientation_before) * self.error
        )
        events = []
        margin = math.radians(self.profile.friction_margin_deg)
        for k in np.flatnonzero(after != 0) if margin > 0.0 else ():
            force = step.forces_world[k]
            if not np.all(np.isfinite(force)):
                continue
            if cone_excess(force, true_rot.apply(normals[k]), plan.mu) > margin:
                events.append(
                    self._event(
                        DisturbanceKind.FRICTION,
                        int(k) + 1,
                        step_index,
                        self._draw_angle(),
                        normals[k],
                        plan.contact_points(step.grasp_after)[k],
                    )
                )
                break
        scale = self.rng.uniform(*self.profile.pulloff_scale)
        forces = step.forces_world[after != 0]
        forces = forces[np.all(np.isfinite(forces), axis=1)]
        if (
            plan.f_max > 0.0
            and len(forces)
            and scale * np.max(np.linalg.norm(forces, axis=1)) > plan.f_max
        ):
            point = plan.contact_points(step.grasp_before)[k_d]
            normal = plan.contact_normals(step.grasp_before)[k_d]
            torque_axis = np.cross(point, normal)  # pull along +n at the contact, about O
            angle = abs(self._draw_angle())
            # The remaining grasp gives way about its contacts' centroid.
            held = plan.contact_points(step.grasp_after)[after != 0]
            events.append(
                self._event(
                    DisturbanceKind.DRAG, k_d + 1, step_index, angle, torque_axis, held.mean(0)
                )
            )
        return events


def disturbed_settings(profile: DisturbanceProfile, scheduled: list[str]) -> DisturbanceProfile:
    """``profile`` with the scheduled slips of ``scheduled`` (``STEP:PROGRESS:ANGLE_DEG``)
    added (the driver's ``inject_slips`` parameter)."""
    if not scheduled:
        return profile
    extra = tuple(ScheduledSlip.parse(s) for s in scheduled if str(s).strip())
    return replace(profile, scheduled_slips=profile.scheduled_slips + extra)
