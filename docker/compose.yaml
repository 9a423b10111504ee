# The cell as six containers: planner, simulated driver, camera, executive (the closed
# loop's /reorient action), scene publisher, recorder.
#
#   docker compose -f docker/compose.yaml up --build     # from the repository root
#   docker compose -f docker/compose.yaml exec planner probe-entrypoint \
#       probe-plan-client --object bracket --goal 0,0,0.7071068,0.7071068 --execute
#   (or a /reorient goal from a ROS client on the `cell` network, docs/executive.md)
#
# Not built or run by CI (no Docker engine there): see docker/README.md.
#
# Networking: one user-defined bridge network, `cell`, with
# ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET. Our entry points default discovery to LOCALHOST,
# which inside a container means that container only, so the services set SUBNET
# explicitly: DDS discovery (multicast) then reaches the other containers on `cell` and
# nothing else. No port is published, so the lab network cannot reach the cell; processes
# on the host cannot either (use `exec`/`run` as above, or see docker/README.md for host
# networking). FASTDDS_BUILTIN_TRANSPORTS=UDPv4: Fast DDS's shared-memory transport needs a
# shared /dev/shm between containers; plain UDP needs nothing.
name: probe-cell

x-cell: &cell
  image: probe-cell:jazzy
  build:
    context: ..
    dockerfile: docker/Dockerfile
  init: true # tini as PID 1 passes the stop signal on and reaps children
  stop_signal: SIGINT
  restart: unless-stopped
  networks: [cell]
  environment: &cell-env
    ROS_DOMAIN_ID: ${ROS_DOMAIN_ID:-42}
    ROS_AUTOMATIC_DISCOVERY_RANGE: SUBNET
    FASTDDS_BUILTIN_TRANSPORTS: UDPv4

services:
  planner:
    <<: *cell
    command: ["ros2", "run", "probe_planner", "probe-planner"]
    environment:
      <<: *cell-env
      PROBE_PLANNER_CACHE: /data/cache # graphs survive restarts (reloaded, not rebuilt)
    volumes:
      - planner-cache:/data/cache
    depends_on: [driver, scene, recorder]

  driver:
    <<: *cell
    command: ["ros2", "run", "probe_driver_sim", "probe-driver-sim"]

  # The simulated camera: /object_pose_measured from the driver's /object_pose.
  vision:
    <<: *cell
    command: ["ros2", "run", "probe_driver_sim", "probe-vision-sim"]

  # The closed loop: serves /reorient, plans through /plan, executes through /execute.
  executive:
    <<: *cell
    command: ["ros2", "run", "probe_executive", "probe-executive"]
    depends_on: [planner, driver, vision]

  # /scene markers (object, probe cones, caption) for Foxglove or RViz, also recorded.
  scene:
    <<: *cell
    command: ["ros2", "run", "probe_cell", "probe-scene"]

  recorder:
    <<: *cell
    # One file per start, named by its UTC start time ($$ is a literal $ for compose). The
    # inner probe-entrypoint execs the recorder itself, so SIGINT reaches it and it writes
    # the last chunk, summary and footer before exiting.
    command:
      - bash
      - -c
      - >-
        exec probe-entrypoint ros2 run probe_cell probe-recorder
        --output /data/recordings/run-$$(date -u +%Y%m%dT%H%M%SZ).mcap
    stop_grace_period: 30s
    volumes:
      - recordings:/data/recordings

  # Offline tools on the recordings; not started by `up` (profile "tools"). Any console
  # script of the image is a command here (the entry point puts them on PATH):
  #   docker compose -f docker/compose.yaml run --rm tools \
  #       probe-review /data/recordings/run-....mcap --output /data/recordings/review
  #   docker compose -f docker/compose.yaml run --rm tools \
  #       probe-mcap-recover /data/recordings/BROKEN.mcap /data/recordings/FIXED.mcap
  tools:
    <<: *cell
    profiles: [tools]
    restart: "no"
    command: ["probe-review", "--help"]
    volumes:
      - recordings:/data/recordings

networks:
  cell:
    driver: bridge

volumes:
  planner-cache:
  recordings:
