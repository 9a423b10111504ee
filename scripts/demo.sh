#!/usr/bin/env bash
# Run the demo: the whole cell in one process on a bundled object, closed loop. The
# executive takes a /reorient goal (a 120° reorientation of the "cam", probe-cell's default
# object), plans it with finger gaits, executes it on the simulated four-probe driver and
# checks the result on the simulated camera; every topic (every node's /diagnostics too)
# is recorded to MCAP and the review rendered (PNG timeline, GIF animation, self-contained
# HTML page) into out/demo ($PROBE_DEMO_OUTPUT). Extra arguments go to probe-cell (see
# `probe-cell --help`; `--profile realistic` adds disturbances the loop corrects).
set -euo pipefail

repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$repo"
# The venv and the packages; no browser (only the tests need one).
bash scripts/setup.sh
export MPLBACKEND="${MPLBACKEND:-Agg}"
# DDS stays on this machine unless the caller says otherwise.
export ROS_AUTOMATIC_DISCOVERY_RANGE="${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}"

exec .venv/bin/probe-cell --closed-loop --output "${PROBE_DEMO_OUTPUT:-out/demo}" "$@"
