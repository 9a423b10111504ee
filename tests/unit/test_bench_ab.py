"""The A/B comparison of two benchmark reports (``probe_tools.bench_ab``)."""

from __future__ import annotations

import json

from probe_tools import bench_ab


def _report(plan_s, cost, status="OK", build=10.0):
    return {
        "cold": {"total_s": build, "from_cache": False, "peak_rss_bytes": 1000},
        "config": {"pairs": len(plan_s), "seed": 0},
        "queries": [
            {"index": i, "status": status, "plan_s": t, "cost_total": c, "n_gaits": 3}
            for i, (t, c) in enumerate(zip(plan_s, cost, strict=True))
        ],
    }


def test_figures_are_times_and_sizes_and_percentiles_of_records():
    f = bench_ab.figures(_report([0.01, 0.02, 0.03], [1.0, 2.0, 3.0]))
    assert f["cold.total_s"] == 10.0
    assert f["cold.peak_rss_bytes"] == 1000
    assert f["queries[].plan_s p50"] == 0.02
    assert abs(f["queries[].plan_s p95"] - 0.029) < 1e-12
    # Not a time or a size: left out unless every number is asked for.
    assert "config.seed" not in f and "queries[].n_gaits p50" not in f
    assert "config.seed" in bench_ab.figures(_report([0.01], [1.0]), every=True)


def test_compare_prints_both_sides_and_the_ratio():
    a = _report([0.010, 0.020, 0.030], [1.0, 2.0, 3.0], build=10.0)
    b = _report([0.005, 0.010, 0.015], [1.0, 2.0, 3.0], build=5.0)
    text = bench_ab.compare([a], [b], ("main", "HEAD"))
    row = next(line for line in text.splitlines() if line.startswith("| cold.total_s |"))
    assert row == "| cold.total_s | 10.0 | 5 | 0.5 |"
    row = next(line for line in text.splitlines() if "queries[].plan_s p50" in line)
    assert row.endswith("| 0.5 |")
    assert "6 of 6 equal." in text  # status and cost of each of the three records


def test_outcome_differences_are_named():
    a = _report([0.01, 0.02], [1.0, 2.0])
    b = _report([0.01, 0.02], [1.0, 2.5])
    assert bench_ab.outcome_differences(a, b) == ["queries[1].cost_total"]
    assert "differ: queries[1].cost_total" in bench_ab.compare([a], [b])
    # Equal within the benchmarks' tolerance, and NaN (no plan) equals NaN.
    c = _report([0.01, 0.02], [1.0 + 1e-12, float("nan")])
    d = _report([0.01, 0.02], [1.0, float("nan")])
    assert bench_ab.outcome_differences(c, d) == []


def test_rounds_are_reduced_to_the_median(tmp_path):
    ra = [_report([0.01], [1.0], build=b) for b in (10.0, 30.0, 11.0)]
    rb = [_report([0.01], [1.0], build=b) for b in (5.0, 6.0, 50.0)]
    paths = []
    for name, reps in (("a", ra), ("b", rb)):
        files = []
        for i, r in enumerate(reps):
            f = tmp_path / f"{name}{i}.json"
            f.write_text(json.dumps(r))
            files.append(str(f))
        paths.append(",".join(files))
    text = bench_ab.compare(ra, rb)
    assert "| cold.total_s | 11.0 | 6 | 0.5455 |" in text
    assert bench_ab.main([*paths, "--names", "REF,NEW"]) == 0
