# Geometry of one conical probe (a needle on an XYZ stage; it translates, never rotates).

uint8 id                         # 1..4
geometry_msgs/Vector3 axis       # unit cone axis, tip -> body, world frame [-]
float64 half_angle               # cone half-angle phi [rad]
float64 length                   # modelled cone height [m]
