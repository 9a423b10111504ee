#!/usr/bin/env bash
# Regenerate constraints.txt (the transitive pins) from the repository's venv.
# Run after changing requirements.txt and `scripts/setup.sh`; review the diff.
# Only distributions that pip installed are listed (the ROS wheels also drop bare
# *.egg-info records of their own ROS packages, which pip cannot resolve); the project's
# own packages (installed editable) are left out.
set -euo pipefail
repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
"$repo/.venv/bin/python" - "$repo/constraints.txt" <<'PY'
import importlib.metadata as md
import json
import sys

pins = {}
for dist in md.distributions():
    name = dist.metadata["Name"]
    if not name or dist.read_text("RECORD") is None or dist.read_text("INSTALLER") is None:
        continue
    direct_url = json.loads(dist.read_text("direct_url.json") or "{}")
    if direct_url.get("dir_info", {}).get("editable"):
        continue
    key = name.lower().replace("_", "-")
    if key == "pip":
        continue
    pins[key] = f"{key}=={dist.version}"
with open(sys.argv[1], "w", encoding="utf-8") as out:
    out.write("# Transitive pins for requirements.txt (written by scripts/freeze-constraints.sh).\n")
    out.writelines(line + "\n" for _, line in sorted(pins.items()))
print(f"{len(pins)} pins written to {sys.argv[1]}")
PY
