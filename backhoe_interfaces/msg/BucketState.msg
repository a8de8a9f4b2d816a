# The bucket tip in the base frame (frame 0 of the report's Table 1: swing pivot, z up).
std_msgs/Header header
geometry_msgs/Point tip_position  # m
float64 bucket_angle              # phi of eq. (16), rad: x4 below horizontal, from the -x1 side
geometry_msgs/Vector3 tip_velocity  # m/s
geometry_msgs/Vector3 tip_force   # N: force the bucket exerts at the tip, estimated from the cylinder forces through the statics
