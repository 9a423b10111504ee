"""Command lines of the planner (a surface, like the node): argparse over the core.

``probe-plan`` (:mod:`~probe_planner.cli.plan`), ``probe-layout``
(:mod:`~probe_planner.cli.layout`) and the argument policy every entry point shares
(:mod:`~probe_planner.cli.args`). The core imports nothing from here.
"""
