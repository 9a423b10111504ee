"""Smoke test of ``probe-bench --quick`` (both subcommands); no timing is asserted.

The quick runs go through the command-line entry point in-process and write into a
temporary directory. We check that they complete, that the tables are printed, that the
three solvers (our A*, scipy Dijkstra, networkx A*) gave the same costs on every pair, and
that the doc section and the plots were written.
"""

from __future__ import annotations

import json
import math

import pytest

from probe_tools import bench, bench_report


def _load(path):
    return json.loads(path.read_text())


@pytest.fixture(scope="module")
def paper_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("bench-paper")
    capture = out / "stdout.txt"
    import contextlib
    import io

    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        rc = bench.main(["paper", "--quick", "--output", str(out), "--json", str(out / "r.json")])
    capture.write_text(buf.getvalue())
    return rc, buf.getvalue(), out


def test_paper_quick_completes_and_prints_tables(paper_run):
    rc, text, out = paper_run
    assert rc == 0, text[-2000:]
    for heading in (
        "Sampling quality",
        "Table 1 analogue",
        "Table 2 analogue",
        "Table 3 analogue",
        "Table 4 analogue",
        "Solvers side by side",
        "Trends",
    ):
        assert heading in text
    for row in ("| Nodes |", "| Rotation edges |", "| Re-grasping edges |", "| Total cost [rad] |"):
        assert row in text
    doc = (out / "benchmarks.md").read_text()
    assert "<!-- BEGIN probe-bench paper -->" in doc and "Table 4 analogue" in doc
    for name in ("bench-paper-cost.png", "bench-paper-time.png"):
        assert (out / "img" / name).stat().st_size > 1000


def test_paper_quick_solvers_agree(paper_run):
    _, _, out = paper_run
    res = _load(out / "r.json")
    assert set(res["graphs"]) == {"G1", "G2", "G3", "G4"}
    n_compared = 0
    for label, graph in res["graphs"].items():
        pairs = graph["queries"]
        assert len(pairs) == res["config"]["pairs"]
        for r in pairs:
            assert r["agree"], (label, r["index"], r["disagreement"])
            if r["status"] == "OK":
                # Independent re-check of the recorded costs (the bench checks them too).
                assert math.isclose(r["ours_cost"], r["dijkstra_cost"], abs_tol=1e-9)
                assert math.isclose(r["ours_cost"], r["nx_cost"], abs_tol=1e-9)
                assert math.isclose(r["ours_cost"], r["cost_total"], abs_tol=1e-9)
                assert math.isclose(
                    r["cost_total"], r["cost_rotation"] + r["cost_gait"], abs_tol=1e-9
                )
                n_compared += 1
            else:
                assert r["status"] == "NO_PATH", r["message"]
    assert n_compared > 0  # the smoke test must compare at least some real paths


def test_paper_quick_adhesion_only_removes_gait_edges(paper_run):
    _, _, out = paper_run
    g = _load(out / "r.json")["graphs"]
    s3, s4 = g["G3"]["stats"], g["G4"]["stats"]
    assert (s3["nodes"], s3["rotation_edges"]) == (s4["nodes"], s4["rotation_edges"])
    assert s4["gait_edges"] < s3["gait_edges"]
    # Same pairs on both graphs: a path with adhesion is never cheaper than without.
    for a, b in zip(g["G3"]["queries"], g["G4"]["queries"], strict=True):
        if a["status"] == "OK" and b["status"] == "OK":
            assert b["cost_total"] >= a["cost_total"] - 1e-9


def test_core_quick(tmp_path, capsys):
    prof = tmp_path / "plan.prof"
    args = ["core", "--quick", "--output", str(tmp_path), "--json", str(tmp_path / "c.json")]
    rc = bench.main([*args, "--profile", str(prof)])
    text = capsys.readouterr().out
    assert rc == 0
    for needle in (
        "nodes",
        "build: cold",
        "reload: second construction",
        "peak RSS",
        "query p50",
        "query p50 / A* search p50",
        "p50 / A* p50",
        "Profile of `Planner.plan`",
    ):
        assert needle in text
    res = _load(tmp_path / "c.json")
    # The profile covers Planner.plan: its entry point is the top function.
    assert prof.stat().st_size > 0
    assert "planner.py" in res["profile"][0]["function"]
    assert res["profile"][0]["calls"] == len(res["queries"])
    assert res["reload"]["from_cache"] and not res["cold"]["from_cache"]
    assert all(r["agree"] for r in res["queries"])
    assert (tmp_path / "img" / "bench-core-query.png").stat().st_size > 1000
    assert "<!-- BEGIN probe-bench core -->" in (tmp_path / "benchmarks.md").read_text()


def test_doc_section_replaced_not_duplicated(tmp_path):
    doc = tmp_path / "b.md"
    doc.write_text("# Title\n\nhand-written intro\n")
    bench_report.write_doc_section(doc, "x", "first")
    bench_report.write_doc_section(doc, "x", "second")
    text = doc.read_text()
    assert text.count("<!-- BEGIN probe-bench x -->") == 1
    assert "second" in text and "first" not in text and "hand-written intro" in text
