"""symrl_pendulum_driver: the pendulum rig's device protocol, driver node and emulator.

protocol, emulator, side_channel, calibration, safety, timing, core and
diagnostics import no ROS; driver is the lifecycle node.
"""
