# One sample of a plant's measured outputs, published once per sampling period Ts.

# stamp: the sampling instant of y; frame_id unused.
std_msgs/Header header
# Sample index k since the last reset (0 is the state the plant was reset to).
uint64 step
# Output names, in the order of y (e.g. ["alpha"], or ["y1", "y2"]).
string[] names
# Measured outputs y_k, one per name, in SI units (rad, m).
float64[] y
# Input actually applied over the interval that ended at this sample
# (u_{k-1}), after saturation and watchdog; 0 at step 0.
float64 u_applied
