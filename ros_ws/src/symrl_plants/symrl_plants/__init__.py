"""symrl_plants: plant dynamics (pure numpy) and the simulator node."""
