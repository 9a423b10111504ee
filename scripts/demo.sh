#!/usr/bin/env bash
# Run the demo. Until the full cell demo exists, this runs what exists: the offline
# planner CLI on the first bundled object, or (if that does not work yet) a list of what
# is installed.
set -euo pipefail

repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$repo"
bash scripts/setup.sh
export MPLBACKEND="${MPLBACKEND:-Agg}"
py=.venv/bin/python

if .venv/bin/probe-plan --help >/dev/null 2>&1; then
    object=$("$py" -c 'from probe_planner.core.objects import bundled_object_names as n; print(n()[0])')
    # Start: identity; goal: 90° about the world z axis. Quaternions are x,y,z,w.
    set -x
    exec .venv/bin/probe-plan --object "$object" --start 0,0,0,1 \
        --goal 0,0,0.7071067811865476,0.7071067811865476
fi

echo "[demo] probe-plan is not usable yet; what is installed:"
for exe in .venv/bin/probe-*; do
    [[ -e "$exe" ]] && echo "  console script: ${exe#.venv/bin/}"
done
"$py" - <<'PY'
import importlib

for name in ("probe_msgs.msg", "probe_msgs.srv", "probe_planner", "probe_planner.core",
             "probe_driver_sim", "rclpy"):
    try:
        module = importlib.import_module(name)
        print(f"  import {name}: ok ({getattr(module, '__file__', '')})")
    except Exception as exc:  # report, do not fail: this is a status listing
        print(f"  import {name}: {type(exc).__name__}: {exc}")
PY
