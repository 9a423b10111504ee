# syntax=docker/dockerfile:1
#
# The four-probe micromanipulation cell on ROS 2 Jazzy: planner, simulated driver, recorder
# and tools from ros2_ws/src, built with colcon. Any node runs with
#
#   docker run --rm --init probe-cell:jazzy ros2 run probe_planner probe-planner
#
# Build from the repository root (the build context; its .dockerignore sends only
# ros2_ws/src):
#
#   docker build -f docker/Dockerfile -t probe-cell:jazzy .
#
# Not built by CI: there is no Docker engine on the development or CI machines. The static
# checks in tests/test_docker_files.py are all that runs there. See docker/README.md.
FROM ros:jazzy-ros-base

SHELL ["/bin/bash", "-o", "pipefail", "-c"]

# python3-venv: the venv below. python3-dev: Python headers for the probe_msgs bindings
# (normally already pulled in by the ROS packages; listed so the build does not depend on it).
RUN apt-get update \
    && DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends \
        python3-dev \
        python3-venv \
    && rm -rf /var/lib/apt/lists/*

# Python libraries that rosdep does not provide (osqp, manifold3d, mcap, mcap-ros2-support)
# or provides only in older Ubuntu versions, pinned exactly as in requirements-core.txt
# (included by requirements.txt; zstandard and lz4, mcap's dependencies, as in
# constraints.txt). The ros-jazzy-* wheels of requirements.txt are not used: the base image
# has ROS. tests/test_docker_files.py keeps these pins equal to those files.
#
# A venv that sees the system site-packages: ROS's Python modules and Ubuntu's numpy stay
# visible, and pip never touches the Debian-installed packages (installing over them with
# --break-system-packages fails for those without a RECORD file, e.g. PyYAML).
#
# numpy is deliberately NOT upgraded to requirements.txt's 2.x: the ROS debs' message
# bindings are compiled against Ubuntu's numpy 1.26, and modules built for numpy 1.x do not
# load under numpy 2. The constraint makes pip fail instead of upgrading it silently; every
# pin below accepts numpy 1.26.4 (checked against the wheels' metadata for cp312).
ENV PROBE_VENV=/opt/probe-venv
RUN python3 -m venv --system-site-packages "${PROBE_VENV}" \
    && /usr/bin/python3 -c 'import numpy; print("numpy==" + numpy.__version__)' \
        > "${PROBE_VENV}/system-constraints.txt" \
    && "${PROBE_VENV}/bin/python" -m pip install --no-cache-dir --disable-pip-version-check \
        -c "${PROBE_VENV}/system-constraints.txt" \
        scipy==1.17.1 \
        trimesh==5.2.4 \
        charset-normalizer==3.5.3 \
        rtree==1.4.1 \
        shapely==2.2.0 \
        manifold3d==3.5.5 \
        networkx==3.6.1 \
        numba==0.68.1 \
        osqp==1.1.3 \
        pyyaml==6.0.4 \
        mcap==1.6.0 \
        mcap-ros2-support==0.6.0 \
        zstandard==0.26.0 \
        lz4==4.4.5 \
        matplotlib==3.11.2 \
        pillow==13.0.0 \
        fast-simplification==0.2.0

# The venv's python first on PATH (python3 -m probe_cell.review.render etc. use it); matplotlib
# without a display.
ENV PATH="${PROBE_VENV}/bin:${PATH}" \
    MPLBACKEND=Agg

# The workspace. colcon runs under the venv's python, so the console scripts it installs in
# install/<pkg>/lib/<pkg>/ start with the venv's interpreter and see its packages (the
# approach of the ROS docs' "Using Python Packages with ROS 2"); CMake builds probe_msgs with
# the system python3, as the ROS debs were.
WORKDIR /ws
COPY ros2_ws/src /ws/src
RUN source /opt/ros/jazzy/setup.bash \
    && "${PROBE_VENV}/bin/python" -m colcon build \
        --cmake-args -DBUILD_TESTING=OFF -DPython3_EXECUTABLE=/usr/bin/python3 \
    && rm -rf /ws/build /ws/log \
    && [[ "$(head -n 1 /ws/install/probe_planner/lib/probe_planner/probe-planner)" \
        == "#!${PROBE_VENV}/bin/python"* ]] \
    && source /ws/install/setup.bash \
    && python3 -c 'import probe_msgs.msg, probe_common.ros.node_runner, probe_planner.node, probe_driver_sim.node, probe_cell.recorder'

# The entry point: source ROS and the workspace, put our console scripts (install/<pkg>/
# lib/<pkg>) on PATH, then run the command. `ros2 run PKG EXE ...` of one of our packages is
# exec'd as the executable itself (exactly the file ros2 run would start), so the node is the
# process that receives `docker stop`'s signal: the ros2 run wrapper does not forward
# SIGTERM in every Jazzy release, and a recorder that never sees it is SIGKILLed with its
# last chunk unwritten. Anything else is exec'd unchanged.
COPY --chmod=0755 <<'EOF' /usr/local/bin/probe-entrypoint
#!/bin/bash
# shellcheck disable=SC1091
# "--": the setup scripts must not see this script's arguments (as in ros_entrypoint.sh).
source /opt/ros/jazzy/setup.bash --
source /ws/install/setup.bash --
for pkg_dir in /ws/install/*; do
    pkg=${pkg_dir##*/}
    if [[ -d $pkg_dir/lib/$pkg ]]; then PATH="$pkg_dir/lib/$pkg:$PATH"; fi
done
export PATH
if [[ $# -ge 4 && $1 == ros2 && $2 == run && -x /ws/install/$3/lib/$3/$4 ]]; then
    exe="/ws/install/$3/lib/$3/$4"
    shift 4
    exec "$exe" "$@"
fi
exec "$@"
EOF

# A non-root user; /data holds the graph cache and the recordings (volumes). ROS logs go to
# the user's home (~/.ros/log).
ARG PROBE_UID=10001
RUN useradd --create-home --uid "${PROBE_UID}" --user-group --shell /bin/bash probe \
    && mkdir -p /data/cache /data/recordings \
    && chown -R probe:probe /data
USER probe
ENV PROBE_PLANNER_CACHE=/data/cache
VOLUME ["/data/cache", "/data/recordings"]
WORKDIR /data

ENTRYPOINT ["/usr/local/bin/probe-entrypoint"]
CMD ["ros2", "run", "probe_planner", "probe-planner"]
