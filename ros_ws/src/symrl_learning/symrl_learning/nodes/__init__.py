"""The ROS nodes of symrl_learning: thin adapters around the pure code.

- ``policy``: the real-time controller (greedy policy of a policy.json);
- ``excitation``: runs a data-collection protocol against any plant;
- ``recorder``: writes topics to a rosbag2 MCAP bag;
- ``evaluator``: resets a running plant to each start and records the runs (evaluate --engine ros).
"""
