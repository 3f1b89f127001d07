"""symrl_plants: each fact about a plant written once, and its simulation. No ROS but ``plant_sim``.

- ``specs``: plant specs (Ts, input limits, actions, outputs and angles, starts, criterion, baseline);
- ``dynamics``: the arm's and the hopper's equations of motion (pure numpy, RK4);
- ``heuristics``: feedback heuristics by name (the hopper's eq. 13);
- ``plant_sim``: the simulator node (lockstep or real time).
"""
