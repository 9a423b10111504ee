"""The planning core: pure numpy/scipy/trimesh/osqp, never rclpy or a message package.

Units everywhere: lengths [µm], forces [µN], angles [rad]; quaternions [x, y, z, w].
"""
