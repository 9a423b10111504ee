"""Health of a component, as ``/diagnostics`` reports it: the ROS-free core (no ROS).

The convention is diagnostic_updater's (its wheels are not among the PyPI ROS packages, so
this is our small twin): every node reports one :class:`HealthStatus` per component it
owns, about once a second, with a level (:class:`Level`: OK, WARN, ERROR, STALE), a
one-line message, a ``hardware_id`` and key/value figures. The thresholds that set a
level are stated where each node builds its status (docs/driver.md "Health", and the
other nodes' docs); this module only holds the vocabulary and the measuring helpers:

- :class:`TickMeter`: the period, jitter and largest gap of a periodic loop (the driver's
  control loop, a camera's frames), and the age of its last tick;
- :class:`DurationWindow`: the last and the 95th percentile of recent durations (planning
  times);
- :func:`level_from_thresholds`: a figure against its WARN and ERROR thresholds.

The ROS side (the publisher, the message conversion) is
:mod:`probe_common.ros.diagnostics`.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from enum import IntEnum

import numpy as np

__all__ = [
    "DurationWindow",
    "HealthStatus",
    "Level",
    "TickMeter",
    "level_from_thresholds",
    "worst_level",
]


class Level(IntEnum):
    """Level of a status; the values of ``diagnostic_msgs/msg/DiagnosticStatus``."""

    OK = 0
    WARN = 1
    ERROR = 2
    #: No fresh data to judge by (the component's input stopped, or never came).
    STALE = 3


@dataclass(frozen=True)
class HealthStatus:
    """One component's health at one moment.

    Attributes
    ----------
    name : str
        ``"<node name>: <component>"`` (diagnostic_updater's naming).
    hardware_id : str
        What the component is (``"probe stages (simulated)"``, ``"camera (simulated)"``).
    level : Level
    message : str
        One line: what is wrong, or a summary when nothing is.
    values : tuple of (str, str)
        The figures, as text (units in the key: ``"period_ms"``).
    """

    name: str
    hardware_id: str
    level: Level
    message: str
    values: tuple[tuple[str, str], ...] = field(default=())

    @staticmethod
    def of(
        name: str, hardware_id: str, level: Level, message: str, values: Mapping[str, object]
    ) -> HealthStatus:
        """A status whose figures come from a mapping (floats get 6 significant digits)."""
        return HealthStatus(name, hardware_id, Level(level), message, tuple(_pairs(values.items())))

    def value(self, key: str) -> str | None:
        """The figure named ``key``, or None."""
        return next((v for k, v in self.values if k == key), None)


def _text(value: object) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return "nan" if math.isnan(value) else f"{value:.6g}"
    return str(value)


def _pairs(items: Iterable[tuple[str, object]]) -> Iterable[tuple[str, str]]:
    for key, value in items:
        yield str(key), _text(value)


def worst_level(levels: Iterable[Level]) -> Level:
    """The most severe of ``levels`` (OK when empty); STALE counts above ERROR, as
    diagnostic_aggregator ranks it."""
    return max((Level(v) for v in levels), default=Level.OK)


def level_from_thresholds(value: float, warn: float, error: float) -> Level:
    """``ERROR`` if ``value > error``, ``WARN`` if ``value > warn``, else ``OK`` (NaN: OK)."""
    if value > error:
        return Level.ERROR
    if value > warn:
        return Level.WARN
    return Level.OK


class TickMeter:
    """Timing of a periodic loop from the times of its ticks (a monotonic clock) [s].

    Keeps the tick times of the last ``window`` seconds. Not thread-safe on its own: one
    writer (:meth:`tick`) and a reader that tolerates a figure one tick old is fine, as the
    deque's appends and the reads of a copy are atomic under the GIL.

    Parameters
    ----------
    window : float
        Length of the window of ticks kept [s] (> 0).
    """

    def __init__(self, window: float = 2.0) -> None:
        if not window > 0:
            raise ValueError(f"window must be > 0 s, got {window!r}")
        self.window = float(window)
        self._times: deque[float] = deque()
        self.count = 0

    def tick(self, now: float) -> None:
        """Record a tick at ``now`` [s]."""
        self._times.append(float(now))
        self.count += 1
        while len(self._times) > 2 and self._times[0] < now - self.window:
            self._times.popleft()

    def last(self) -> float | None:
        """Time of the last tick [s], or None before the first."""
        return self._times[-1] if self._times else None

    def age(self, now: float) -> float:
        """Seconds since the last tick (``inf`` before the first)."""
        last = self.last()
        return math.inf if last is None else max(0.0, now - last)

    def intervals(self) -> np.ndarray:
        """Intervals between the ticks of the window, shape (n,) [s]."""
        return np.diff(np.fromiter(list(self._times), dtype=np.float64))

    def rate(self) -> float:
        """Ticks per second over the window (0 with fewer than two ticks)."""
        d = self.intervals()
        return float(d.size / d.sum()) if d.size and d.sum() > 0 else 0.0

    def summary(self, now: float) -> dict[str, float]:
        """``period``, ``jitter`` (standard deviation of the intervals), ``max_gap`` (the
        largest interval, or the time since the last tick if larger: a loop that stopped
        shows it at once) and ``age`` [s]; NaN where there are no intervals yet."""
        d = self.intervals()
        age = self.age(now)
        largest = float(d.max()) if d.size else math.nan
        return {
            "period": float(d.mean()) if d.size else math.nan,
            "jitter": float(d.std()) if d.size else math.nan,
            "max_gap": max(largest, age) if d.size else age,
            "age": age,
        }


class DurationWindow:
    """The last ``size`` durations of something (a request's planning time) [s].

    Parameters
    ----------
    size : int
        How many durations are kept (> 0).
    """

    def __init__(self, size: int = 100) -> None:
        if size < 1:
            raise ValueError(f"size must be >= 1, got {size!r}")
        self._values: deque[float] = deque(maxlen=int(size))
        self.count = 0

    def add(self, seconds: float) -> None:
        """Record one duration [s]."""
        self._values.append(float(seconds))
        self.count += 1

    def last(self) -> float:
        """The last duration [s] (NaN before the first)."""
        return self._values[-1] if self._values else math.nan

    def percentile(self, q: float) -> float:
        """The ``q``-th percentile (0–100) of the durations kept [s] (NaN when empty)."""
        if not self._values:
            return math.nan
        return float(np.percentile(np.fromiter(list(self._values), dtype=np.float64), q))
