# What the five cylinders' linear position sensors (and pressure transducers) read.
# Index order is the report's y_c(1..5); SI units.
uint8 SWING_1 = 0  # y_c(1), swing cylinder 1 (right side, -y0)
uint8 SWING_2 = 1  # y_c(2), swing cylinder 2 (left side, +y0)
uint8 BOOM = 2     # y_c(3)
uint8 STICK = 3    # y_c(4)
uint8 BUCKET = 4   # y_c(5)

std_msgs/Header header
float64[5] length    # pin to pin, m
float64[5] velocity  # m/s, + extending
float64[5] force     # rod force, N, + pushing the rod out
