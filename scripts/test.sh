#!/usr/bin/env bash
# Run the project's checks: set up (scripts/setup.sh, Chromium included), lint (ruff check, ruff format
# --check), then the test suite (pytest, tests/). Exits non-zero when any of them fails;
# all of them run, so one report shows every problem. Extra arguments go to pytest,
# e.g. `scripts/test.sh -m "not slow"` or `scripts/test.sh tests/packaging/test_foundation_colcon.py`.
# `scripts/test.sh --unit` runs the unit tier only (tests/unit, under a minute): the quick
# feedback while working on the maths; CI runs everything.
set -euo pipefail

repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$repo"
# The tests are the one command that needs a browser (the review page's test).
PROBE_SETUP_BROWSER=1 bash scripts/setup.sh

# DDS isolation: this run gets its own ROS domain, never the shell's: tests/conftest.py
# derives it from the pytest PID (probe_tools.processes, the one harness; pytest prints it
# in its header), and discovers peers on this machine only.
unset ROS_DOMAIN_ID
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
# A missing ROS stack is an error here, not a skip (tests/conftest.py).
export PROBE_REQUIRE_ROS=1
# Plots render off-screen.
export MPLBACKEND=Agg

status=0
echo "[test] ruff check"
.venv/bin/ruff check . || status=1
echo "[test] ruff format --check"
.venv/bin/ruff format --check . || status=1
echo "[test] pytest"
args=("$@")
if [[ ${#args[@]} -gt 0 && ${args[0]} == "--unit" ]]; then
    args=("${args[@]:1}" tests/unit)
fi
# pytest exits 5 when it collected no test: that is a failure too.
.venv/bin/python -m pytest "${args[@]}" || status=1

if [[ $status -ne 0 ]]; then
    echo "[test] FAILED (see above)" >&2
fi
exit "$status"
