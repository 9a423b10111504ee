"""Health figures of /diagnostics (pure): the meters against brute-force recomputation,
and every threshold of the nodes' statuses moving the level where documented."""

from __future__ import annotations

import math

import numpy as np
import pytest

from probe_cell.recorder_health import RecorderHealth, TopicIntake
from probe_common.execution import ExecutionState
from probe_common.health import (
    DurationWindow,
    HealthStatus,
    Level,
    TickMeter,
    level_from_thresholds,
    worst_level,
)
from probe_driver.status import DriverStatus
from probe_driver_sim.health import (
    STALL_PERIODS,
    camera_health,
    control_loop_health,
    limit_margin_um,
    stages_health,
)
from probe_executive.health import executive_health
from probe_planner.health import QUERY_P95_WARN_S, PlannerHealth


def test_levels_are_the_message_values_and_rank():
    assert [int(v) for v in (Level.OK, Level.WARN, Level.ERROR, Level.STALE)] == [0, 1, 2, 3]
    assert worst_level([]) == Level.OK
    assert worst_level([Level.OK, Level.ERROR, Level.WARN]) == Level.ERROR
    assert level_from_thresholds(1.0, 2.0, 3.0) == Level.OK
    assert level_from_thresholds(2.5, 2.0, 3.0) == Level.WARN
    assert level_from_thresholds(3.5, 2.0, 3.0) == Level.ERROR
    assert level_from_thresholds(math.nan, 2.0, 3.0) == Level.OK


def test_status_values_are_text():
    s = HealthStatus.of("n: c", "hw", Level.WARN, "m", {"a": 1.23456789, "b": True, "c": "x"})
    assert s.values == (("a", "1.23457"), ("b", "true"), ("c", "x"))
    assert s.value("c") == "x" and s.value("zz") is None


def test_tick_meter_against_numpy():
    rng = np.random.default_rng(7)
    times = np.cumsum(0.01 + 0.002 * rng.standard_normal(300))
    meter = TickMeter(window=1.0)
    for t in times:
        meter.tick(t)
    now = times[-1] + 0.005
    kept = times[times >= times[-1] - 1.0]
    d = np.diff(kept)
    s = meter.summary(now)
    # the window keeps the ticks of the last second (plus at most one older one)
    assert meter.intervals().size in (d.size, d.size + 1)
    ref = np.diff(times[-(meter.intervals().size + 1) :])
    assert s["period"] == pytest.approx(ref.mean())
    assert s["jitter"] == pytest.approx(ref.std())
    assert s["max_gap"] == pytest.approx(ref.max())
    assert s["age"] == pytest.approx(0.005)
    assert meter.rate() == pytest.approx(1 / ref.mean())
    # a loop that stopped shows its silence as the largest gap at once
    assert meter.summary(times[-1] + 3.0)["max_gap"] == pytest.approx(3.0)
    with pytest.raises(ValueError, match="window"):
        TickMeter(window=0)


def test_duration_window_percentile():
    w = DurationWindow(size=10)
    assert math.isnan(w.last()) and math.isnan(w.percentile(95))
    for v in range(20):
        w.add(float(v))
    assert w.last() == 19.0
    assert w.percentile(95) == pytest.approx(np.percentile(np.arange(10, 20), 95))


def test_control_loop_stall_and_late_tick():
    period = 0.01
    meter = TickMeter(window=2.0)
    for k in range(100):
        meter.tick(k * period)
    now = 99 * period
    ok = control_loop_health("d: control loop", "hw", meter, now, period, meter.rate())
    assert ok.level == Level.OK, ok
    assert float(ok.value("period_ms")) == pytest.approx(10.0)
    late = control_loop_health("d", "hw", meter, now + 3 * period, period, 0)
    assert late.level == Level.WARN and "late" in late.message
    stalled = control_loop_health("d", "hw", meter, now + (STALL_PERIODS + 1) * period, period, 0)
    assert stalled.level == Level.ERROR and "stalled" in stalled.message
    assert control_loop_health("d", "hw", TickMeter(), 0.0, period, 0).level == Level.STALE


def test_stages_thresholds(stages, home):
    idle = DriverStatus(ExecutionState.IDLE)
    margin = limit_margin_um(home, stages)
    lo = np.array([s.stage_min for s in stages])
    hi = np.array([s.stage_max for s in stages])
    assert margin == pytest.approx(min((home - lo).min(), (hi - home).min()))
    kw = dict(margin_um=margin, interlock="on")
    assert stages_health("d", "hw", following_error_um=0.0, status=idle, **kw).level == Level.OK
    assert stages_health("d", "hw", following_error_um=3.0, status=idle, **kw).level == Level.WARN
    assert stages_health("d", "hw", following_error_um=20, status=idle, **kw).level == Level.ERROR
    out = stages_health("d", "hw", following_error_um=0, status=idle, margin_um=-1.0, interlock="")
    assert out.level == Level.ERROR and "beyond its stage limit" in out.message
    refused = DriverStatus(ExecutionState.REJECTED, message="plan 'x' rejected: bad")
    r = stages_health("d", "hw", following_error_um=0.0, status=refused, **kw)
    assert r.level == Level.WARN and "bad" in r.message
    inactive = stages_health(
        "d", "hw", following_error_um=0.0, status=idle, lifecycle="inactive", **kw
    )
    assert inactive.level == Level.WARN and "plans are refused" in inactive.message


def test_camera_stale_and_slow():
    meter = TickMeter(window=2.0)
    for k in range(60):
        meter.tick(k / 30)
    kw = dict(meter=meter, now=2.0, nominal_rate=30.0, nominal_latency=0.05)
    assert camera_health("c", "hw", wall_age=0.01, latency=0.06, **kw).level == Level.OK
    assert camera_health("c", "hw", wall_age=0.01, latency=0.5, **kw).level == Level.WARN
    stale = camera_health("c", "hw", wall_age=2.0, latency=0.06, **kw)
    assert stale.level == Level.STALE and "no measurement for 2.0 s" in stale.message
    never = camera_health(
        "c",
        "hw",
        meter=TickMeter(),
        now=0.0,
        wall_age=math.inf,
        latency=math.nan,
        nominal_rate=30.0,
        nominal_latency=0.05,
    )
    assert never.level == Level.STALE


def test_planner_health_counts():
    h = PlannerHealth()
    assert h.status("p", "hw", 0).level == Level.OK
    h.record(success=True, error_code="", query_s=0.2, graph_built=True)
    h.record(success=False, error_code="NO_PATH", query_s=0.1, graph_built=False)
    h.record(success=False, error_code="UNKNOWN_OBJECT", query_s=None, graph_built=None)
    s = h.status("p", "hw", 1)
    assert s.level == Level.OK
    assert (s.value("requests"), s.value("requests_refused")) == ("3", "2")
    assert (s.value("cache_hits"), s.value("graph_builds")) == ("1", "1")
    for _ in range(20):
        h.record(success=True, error_code="", query_s=QUERY_P95_WARN_S * 2, graph_built=False)
    assert h.status("p", "hw", 1).level == Level.WARN
    h.record(success=False, error_code="INTERNAL", query_s=None, graph_built=False)
    assert h.status("p", "hw", 1).level == Level.ERROR


def test_executive_measurement_age():
    kw = dict(replans=1, goals=0, last_outcome="")
    assert executive_health("e", "hw", phase="idle", measurement_age=math.inf, **kw).level == 0
    assert executive_health("e", "hw", phase="executing", measurement_age=0.1, **kw).level == 0
    assert executive_health("e", "hw", phase="executing", measurement_age=1.0, **kw).level == 1
    blind = executive_health("e", "hw", phase="executing", measurement_age=math.inf, **kw)
    assert blind.level == Level.ERROR and "no measurement yet" in blind.message
    failed = executive_health(
        "e",
        "hw",
        phase="idle",
        measurement_age=0.1,
        replans=5,
        goals=1,
        last_outcome="failed: too many replans",
    )
    assert failed.level == Level.WARN


def _queue_depths_brute(received, taken):
    """Queue depth each message met: earlier messages not yet taken at its receive time."""
    return [int(np.sum(np.asarray(taken[:j]) > received[j])) for j in range(len(received))]


def test_topic_intake_depth_against_brute_force():
    rng = np.random.default_rng(3)
    n = 400
    received = np.cumsum(rng.integers(1, 50, n))
    # the executor takes in order, sometimes long after (a stall), never before arrival
    stalls = np.where(rng.random(n) < 0.02, rng.integers(500, 5000, n), 0)
    taken = np.maximum.accumulate(received + rng.integers(0, 30, n) + stalls)
    intake = TopicIntake()
    depths = [
        intake.on_message(int(r), int(t), k + 1)
        for k, (r, t) in enumerate(zip(received, taken, strict=True))
    ]
    assert depths == _queue_depths_brute(received, taken)
    assert intake.max_depth == max(depths) > 5


def test_recorder_drops_and_full_queue():
    h = RecorderHealth(queue_capacity=10)
    intake = h.intake("/a")
    intake.single_publisher = True
    for seq in (1, 2, 3, 7, 8):  # 4, 5, 6 lost
        intake.on_message(seq, seq, seq)
    s = h.status("r", "hw", file_bytes=100, disk_free_bytes=10 << 30, messages=5)
    assert s.level == Level.ERROR and "3 message(s) dropped" in s.message
    assert s.value("dropped_messages") == "3"
    # drops are reported once: the next status is OK again
    assert h.status("r", "hw", file_bytes=100, disk_free_bytes=10 << 30, messages=5).level == 0
    # ten messages received before the first was taken: a full queue
    for k in range(10):
        h.intake("/b").on_message(k, 100 + k, 0)
    full = h.status("r", "hw", file_bytes=100, disk_free_bytes=10 << 30, messages=15)
    assert full.level == Level.ERROR and "queue full" in full.message
    low = h.status("r", "hw", file_bytes=100, disk_free_bytes=50 << 20, messages=15)
    assert low.level == Level.ERROR and "disk almost full" in low.message
    # several publishers interleave their numbers: no drop is inferred
    multi = RecorderHealth(queue_capacity=10)
    for seq in (1, 5, 2, 6):
        multi.intake("/m").on_message(seq, seq, seq)
    assert multi.status("r", "hw", file_bytes=None, disk_free_bytes=None, messages=4).level == 0


def test_health_strip_is_the_worst_latest_level_against_brute_force():
    from probe_cell.review.data import health_strip

    rng = np.random.default_rng(11)
    names = ["a: x", "b: y", "c: z"]
    reports = sorted(
        (int(t), names[int(k)], int(v))
        for t, k, v in zip(
            rng.integers(0, 50, 200),
            rng.integers(0, 3, 200),
            rng.integers(0, 4, 200),
            strict=True,
        )
    )
    times, levels = health_strip(reports)
    assert times == sorted(set(t for t, _, _ in reports))
    for t, level in zip(times, levels, strict=True):
        latest = {}
        for stamp, name, v in reports:
            if stamp <= t:
                latest[name] = v
        assert level == max(latest.values())
