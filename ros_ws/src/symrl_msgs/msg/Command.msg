# A control input for the plant, answering one Measurement.

# stamp: when the command was computed; frame_id unused.
std_msgs/Header header
# The Measurement step k this command answers; it is applied over [k, k+1).
uint64 step
# Requested input u_k in the plant's units (V for the arm, kg s^-2 for the hopper).
float64 u
# Index of u in the discrete action set, or -1 when u is not from a discrete set.
int32 action_index
# Who sent it: "policy", "excitation", "manual", ...
string source
