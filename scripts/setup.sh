#!/usr/bin/env bash
# Set up the project's venv (.venv at the repository root): idempotent, quick when done.
#
#   1. create .venv with python3.11 if it is missing;
#   2. install requirements.txt (+ constraints.txt) unless a stamp records that exact set;
#   3. build the probe_msgs interface package (ros2_ws/src/probe_msgs_py) with plain CMake
#      against the venv and install it into the venv root, unless its sources are unchanged;
#   4. install every ament_python package under ros2_ws/src (probe_common, probe_planner,
#      probe_driver, probe_driver_sim, probe_executive, probe_cell, probe_tools) editable, in
#      one pip command (--no-deps: the order does not matter), so their console scripts are
#      in .venv/bin, and register them in the venv's ament index with their executables
#      under .venv/lib/<pkg>/ (scripts/register_ament_index.py), so that a ROS 2 CLI pointed
#      at the venv (AMENT_PREFIX_PATH=.venv) finds them: `ros2 run probe_planner probe-planner`;
#   5. with PROBE_SETUP_BROWSER=1 (scripts/test.sh sets it), install Chromium (Debian
#      package) for the review page's browser test, where it can.
#
# Stamps live in .venv/.probe-setup/; delete that folder (or .venv) to force a full redo.
# Environment: PYTHON (interpreter to create the venv with, default python3.11),
# PROBE_SETUP_VERBOSE=1 (show pip and build output on success too),
# PROBE_SETUP_BROWSER=1 (also install Chromium: only the tests need it).
set -euo pipefail

repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
venv="$repo/.venv"
state="$venv/.probe-setup"
python_for_venv="${PYTHON:-python3.11}"
ws_src="$repo/ros2_ws/src"
msgs_src="$ws_src/probe_msgs_py"

t_start=$(date +%s%N)
log() { printf '[setup] %s\n' "$*"; }
die() { printf '[setup] ERROR: %s\n' "$*" >&2; exit 1; }

# Run a noisy command, keeping its output in a log that is shown only when it fails.
run_logged() {
    local name="$1"
    shift
    local logfile="$state/$name.log"
    if [[ "${PROBE_SETUP_VERBOSE:-0}" == 1 ]]; then
        "$@" 2>&1 | tee "$logfile"
        return "${PIPESTATUS[0]}"
    fi
    if ! "$@" >"$logfile" 2>&1; then
        tail -n 60 "$logfile" >&2
        die "$name failed (full log: $logfile)"
    fi
}

# sha256 over the names and contents of the given files (sorted by path).
hash_files() {
    local f
    for f in $(printf '%s\n' "$@" | LC_ALL=C sort); do
        printf '%s\n' "${f#"$repo"/}"
        sha256sum <"$f"
    done | sha256sum | cut -d' ' -f1
}

# ---------------------------------------------------------------------------------------
# 1. The venv.
if [[ ! -x "$venv/bin/python" ]] || ! "$venv/bin/python" -c 'import sys' 2>/dev/null; then
    command -v "$python_for_venv" >/dev/null || die "$python_for_venv not found (set PYTHON=...)"
    log "creating $venv with $python_for_venv"
    "$python_for_venv" -m venv "$venv"
fi
py_version=$("$venv/bin/python" -c 'import sys; print("%d.%d" % sys.version_info[:2])')
[[ "$py_version" == 3.11 ]] || die "the venv's python is $py_version; the ROS 2 Jazzy wheels need 3.11"
mkdir -p "$state"
site_packages="$venv/lib/python$py_version/site-packages"

# ---------------------------------------------------------------------------------------
# 2. Pinned requirements.
req_hash=$(hash_files "$repo/requirements.txt" "$repo/requirements-core.txt" "$repo/constraints.txt")
if [[ "$(cat "$state/requirements.sha256" 2>/dev/null)" != "$req_hash" ]]; then
    log "installing requirements.txt (pinned; this takes a few minutes on a new venv)"
    # The ROS wheels re-exec python with LD_LIBRARY_PATH set (ros_wheels_bootstrapper.pth);
    # pip runs fine under it.
    run_logged pip-install "$venv/bin/python" -m pip install --disable-pip-version-check \
        -r "$repo/requirements.txt" -c "$repo/constraints.txt"
    printf '%s\n' "$req_hash" >"$state/requirements.sha256"
    rm -f "$state/probe_msgs.sha256" "$state/python-packages.sha256"
fi

# ---------------------------------------------------------------------------------------
# 3. probe_msgs: plain CMake against the venv, installed into the venv root so that
#    `import probe_msgs.msg` works from the venv's python (its libraries land in .venv/lib,
#    which the wheels' bootstrapper puts on LD_LIBRARY_PATH).
mapfile -t msgs_inputs < <(find "$msgs_src" -maxdepth 2 \( -path "$msgs_src/msg/*.msg" \
    -o -path "$msgs_src/srv/*.srv" -o -path "$msgs_src/action/*.action" \
    -o -path "$msgs_src/CMakeLists.txt" -o -path "$msgs_src/package.xml" \) -type f)
msgs_hash=$( (
    hash_files "${msgs_inputs[@]}"
    printf '%s\n' "$req_hash" "$venv"
) | sha256sum | cut -d' ' -f1)
if [[ "$(cat "$state/probe_msgs.sha256" 2>/dev/null)" != "$msgs_hash" ]] \
    || [[ ! -f "$site_packages/probe_msgs/msg/__init__.py" ]]; then
    log "building probe_msgs (CMake + rosidl)"
    command -v cmake >/dev/null || die "cmake not found (apt-get install cmake)"
    build="$state/build/probe_msgs"
    # Remove what the previous build installed, so a deleted interface does not linger.
    if [[ -f "$build/install_manifest.txt" ]]; then
        xargs -r -d '\n' rm -f <"$build/install_manifest.txt"
    fi
    rm -rf "$build"
    generator=()
    command -v ninja >/dev/null && generator=(-G Ninja)
    (
        export PATH="$venv/bin:$PATH"
        export AMENT_PREFIX_PATH="$venv" CMAKE_PREFIX_PATH="$venv"
        run_logged probe_msgs-configure cmake -S "$msgs_src" -B "$build" "${generator[@]}" \
            -DCMAKE_BUILD_TYPE=Release -DBUILD_TESTING=OFF \
            -DCMAKE_INSTALL_PREFIX="$venv" \
            -DPython3_EXECUTABLE="$venv/bin/python" -DPython3_FIND_VIRTUALENV=ONLY
        run_logged probe_msgs-build cmake --build "$build" --parallel "$(nproc)"
        run_logged probe_msgs-install cmake --install "$build"
    )
    "$venv/bin/python" -c 'import probe_msgs.msg, probe_msgs.srv' \
        || die "probe_msgs was built but does not import from $venv/bin/python"
    printf '%s\n' "$msgs_hash" >"$state/probe_msgs.sha256"
fi

# ---------------------------------------------------------------------------------------
# 4. The ROS Python packages, editable. `pip install -e` of a setup.py-only project runs the
#    legacy `setup.py develop`, which honours setup.cfg's [develop] script_dir=lib/<pkg>
#    (what `ros2 run` needs under colcon) and so hides the console scripts from .venv/bin.
#    --use-pep517 builds a PEP 660 editable wheel instead: setup.cfg's install sections do
#    not apply to wheels, and pip writes the console scripts to .venv/bin. colcon keeps
#    using setup.cfg, so `colcon build` + `ros2 run` work unchanged.
mapfile -t py_pkgs < <(find "$ws_src" -mindepth 2 -maxdepth 2 -name setup.py -printf '%h\n' \
    | LC_ALL=C sort)
py_inputs=()
for d in "${py_pkgs[@]}"; do
    for f in setup.py setup.cfg package.xml; do
        [[ -f "$d/$f" ]] && py_inputs+=("$d/$f")
    done
done
py_hash=$( (
    hash_files "${py_inputs[@]}"
    printf '%s\n' "$req_hash" "$repo"
) | sha256sum | cut -d' ' -f1)
if [[ "$(cat "$state/python-packages.sha256" 2>/dev/null)" != "$py_hash" ]]; then
    log "installing editable: ${py_pkgs[*]#"$ws_src"/}"
    pip_args=()
    for d in "${py_pkgs[@]}"; do pip_args+=(-e "$d"); done
    # Uninstall first: when a console script moves from one package to another, pip's
    # reinstall of the old owner would otherwise delete the script the new owner wrote.
    # Only the packages installed here (probe_msgs, built by CMake, is a distribution too).
    mapfile -t installed < <("$venv/bin/python" -m pip list --disable-pip-version-check \
        --format=freeze 2>/dev/null | cut -d= -f1 | tr - _ | grep -xF -f <(
            for d in "${py_pkgs[@]}"; do basename "$d"; done) || true)
    if ((${#installed[@]})); then
        run_logged pip-uninstall "$venv/bin/python" -m pip uninstall -y \
            --disable-pip-version-check "${installed[@]}"
    fi
    run_logged pip-editable "$venv/bin/python" -m pip install --disable-pip-version-check \
        --no-deps --no-build-isolation --use-pep517 "${pip_args[@]}"
    rm -f "$state/ament-index.sha256"
    printf '%s\n' "$py_hash" >"$state/python-packages.sha256"
fi
# The ament index entries of those packages (their markers, package.xml, lib/<pkg>/ links
# to the console scripts), redone whenever the packages were reinstalled.
index_hash=$( (
    printf '%s\n' "$py_hash"
    hash_files "$repo/scripts/register_ament_index.py"
) | sha256sum | cut -d' ' -f1)
if [[ "$(cat "$state/ament-index.sha256" 2>/dev/null)" != "$index_hash" ]]; then
    log "registering in the venv's ament index: ${py_pkgs[*]#"$ws_src"/}"
    run_logged ament-index "$venv/bin/python" "$repo/scripts/register_ament_index.py" \
        "$venv" "${py_pkgs[@]}"
    printf '%s\n' "$index_hash" >"$state/ament-index.sha256"
fi

# ---------------------------------------------------------------------------------------
# 5. A headless browser for the review page's test (tests/integration/test_review.py), on
#    request only (PROBE_SETUP_BROWSER=1, which scripts/test.sh sets; the demo and the
#    benchmarks need none): Chromium from Debian's packages, where this runs as root with
#    apt-get. Never fatal: without a browser that test skips and says why.
if [[ "${PROBE_SETUP_BROWSER:-0}" == 1 ]] && ! command -v chromium >/dev/null \
    && [[ "$(id -u)" == 0 ]] && command -v apt-get >/dev/null; then
    log "installing chromium (apt-get; for the review page's browser test)"
    apt_browser() {
        DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends \
            chromium fonts-dejavu-core
    }
    # A stale package list (a fresh image) needs an update first; try without it first.
    if ! { apt_browser || { apt-get update && apt_browser; }; } \
        >"$state/chromium-install.log" 2>&1; then
        log "could not install chromium (see $state/chromium-install.log); the browser test will skip"
    fi
fi

elapsed_ms=$((($(date +%s%N) - t_start) / 1000000))
log "ready: $venv ($((elapsed_ms / 1000)).$(printf '%03d' $((elapsed_ms % 1000))) s)"
