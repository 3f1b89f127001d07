"""symrl_plants: plant specs and dynamics (pure numpy, no ROS) and the simulator node."""
