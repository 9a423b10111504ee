# Simulated four-probe driver (probe-driver-sim). A ROS 2 parameter file: the node reads it
# for its defaults, and it can also be passed with `--ros-args --params-file driver.yaml`.
# Units: µm for lengths, Hz, s. See docs/driver.md.
/**:
  ros__parameters:
    control_rate: 100.0        # control loop and publishing rate [Hz]
    time_scale: 1.0            # simulation speed factor (trajectory time / node-clock time)
    probes_config: ""          # probe layout YAML; "" = probe_common/config/probes.yaml
    frame_id: "world"          # frame of every published header
    home_center_um: [0.0, 0.0, 0.0]   # where objects are expected, world [µm]
    home_distance_um: 1000.0   # home tip = home_center_um + home_distance_um * axis_k [µm]
    idle_status_rate: 1.0      # /execution_status while no plan executes [Hz] (executing: every tick)
    profile: "ideal"           # disturbances: ideal (perfect tracking) | realistic | harsh | a .yaml file
    seed: 0                    # seed of the disturbance profile's random generator
    inject_slips: ""           # extra slips, "STEP:PROGRESS:ANGLE_DEG[:PROBE],..." ("" = none)
