"""symrl_learning: SNGP, NARX data, symbolic value iteration, bag I/O and the learning nodes."""
