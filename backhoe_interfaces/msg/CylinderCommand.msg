# Setpoints for the five cylinders, in CylinderState's index order (y_c(1..5)).
std_msgs/Header header
float64[5] length    # setpoint, pin to pin, m
float64[5] velocity  # feed-forward, m/s, + extending
