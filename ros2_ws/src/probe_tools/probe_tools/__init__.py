"""Tooling of the four-probe micromanipulation cell (not part of what runs in a cell).

``probe_tools.parts``: the reach corpus, seeded generators of CAD-like micro-parts.
``probe_tools.bench`` (the ``probe-bench`` CLI) over ``bench_report``, ``core_bench``,
``paper_bench``, ``networkx_astar``, ``reach_bench``, ``closed_loop_bench``; ``load_bench``: the
benchmarks.
``probe_tools.sampling_quality``: how well a sample set covers SO(3).
``probe_tools.processes``: the process harness of the load benchmark and the tests.
"""
