"""symrl_pendulum_driver: the pendulum rig's device protocol, driver node and emulator.

protocol, emulated_device, emulator, side_channel, calibration, safety, timing,
core and diagnostics import no ROS; driver (the lifecycle node) does. The latency bench against the
emulator's true clock is benchmarks/bench_latency.py (of the checkout).
"""
