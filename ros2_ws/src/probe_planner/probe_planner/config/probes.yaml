# Default probe layout of the four-probe cell (see docs/geometry.md, "Probe layout").
#
# Tetrahedral axes: two probes come from above, two from below, with azimuths 90° apart
# from one pair to the other. Every pair of axes is 109.47° apart (the largest smallest
# angle four directions can have), which keeps the probe-probe collision regions smallest
# and spreads the accessible regions evenly over the object.
#
# axis: unit vector from the tip towards the probe body, world frame (normalised on load
#       if it is off by less than 1e-3; written here as (±1, ±1, ±1)/√3).
# half_angle [rad]: π/6 (paper).  length [µm]: modelled cone height.
# stage_min/stage_max [µm]: XYZ-stage travel, world coordinates of the tip.
# max_speed [µm/s], max_accel [µm/s²]; retract_distance [µm]: how far an idle probe backs
# off along its axis.
probes:
  - id: 1
    axis: [0.5773502691896258, 0.5773502691896258, 0.5773502691896258]
    half_angle: 0.5235987755982988
    length: 2000.0
    stage_min: [-5000.0, -5000.0, -5000.0]
    stage_max: [5000.0, 5000.0, 5000.0]
    max_speed: 200.0
    max_accel: 1000.0
    retract_distance: 150.0
  - id: 2
    axis: [-0.5773502691896258, -0.5773502691896258, 0.5773502691896258]
    half_angle: 0.5235987755982988
    length: 2000.0
    stage_min: [-5000.0, -5000.0, -5000.0]
    stage_max: [5000.0, 5000.0, 5000.0]
    max_speed: 200.0
    max_accel: 1000.0
    retract_distance: 150.0
  - id: 3
    axis: [-0.5773502691896258, 0.5773502691896258, -0.5773502691896258]
    half_angle: 0.5235987755982988
    length: 2000.0
    stage_min: [-5000.0, -5000.0, -5000.0]
    stage_max: [5000.0, 5000.0, 5000.0]
    max_speed: 200.0
    max_accel: 1000.0
    retract_distance: 150.0
  - id: 4
    axis: [0.5773502691896258, -0.5773502691896258, -0.5773502691896258]
    half_angle: 0.5235987755982988
    length: 2000.0
    stage_min: [-5000.0, -5000.0, -5000.0]
    stage_max: [5000.0, 5000.0, 5000.0]
    max_speed: 200.0
    max_accel: 1000.0
    retract_distance: 150.0
