"""QoS profiles of the control path, shared by every node of symrl.

Choice (after REP-2003 and ros2/demos pendulum_control, adapted to lockstep):
- command: reliable, KeepLast(1). The newest command is the only one that
  matters, so no queue can go stale (depth 1); reliable, because in lockstep
  a lost answer would stall the plant for its whole timeout.
- measurement: reliable, KeepLast(10) on the publisher, so a recorder that
  falls briefly behind loses nothing; controllers subscribe with KeepLast(1)
  and always see the newest sample.
Best effort would not match the reliable subscription a recorder uses.
"""

from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

COMMAND_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=1, reliability=ReliabilityPolicy.RELIABLE
)
MEASUREMENT_PUB_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=10, reliability=ReliabilityPolicy.RELIABLE
)
MEASUREMENT_SUB_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=1, reliability=ReliabilityPolicy.RELIABLE
)
