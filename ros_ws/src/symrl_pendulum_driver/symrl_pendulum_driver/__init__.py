"""symrl_pendulum_driver: the pendulum rig's device protocol, driver node and emulator.

protocol, emulated_device, emulator, side_channel, calibration, safety, timing,
core and diagnostics import no ROS; driver (the lifecycle node) and bench_latency do.
"""
