"""symrl_demos: the stories of symrl end to end, as installed executables (``ros2 run symrl_demos NAME``).

demo   the simulated arm: collect -> record -> learn -> control (and --online: learning while controlling)
rig    the paper's pendulum experiment on a rig: the device emulator, or a real port, through the driver
robot  a ros2_control robot through joint_bridge: excitation, a bag, learn, control

story holds what they share: the output folder, the recorder and excitation nodes, the online learner
beside a policy with exploration, the optimum's line, and the error handling of a story's nodes.
"""
