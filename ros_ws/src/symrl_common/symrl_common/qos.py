"""QoS profiles of the control path, shared by every node of symrl.

Choice (after REP-2003 and ros2/demos pendulum_control, adapted to lockstep):
- command: reliable, KeepLast(1). The newest command is the only one that
  matters, so no queue can go stale (depth 1); reliable, because in lockstep
  a lost answer would stall the plant for its whole timeout.
- measurement: reliable, KeepLast(10000) on the publisher; controllers
  subscribe with KeepLast(1) and always see the newest sample. The deep
  publisher history is what makes a lockstep recording complete: the plant
  starts once it sees the recorder's subscription, but the recorder's side of
  the match can complete later, and a recorder on a busy machine can fall
  behind; until it acknowledges, the writer must keep every sample to resend
  it (KeepLast overwrites the oldest unacknowledged one). With KeepLast(10), 2
  of 6 lockstep arm recordings here lost their first 63-96 samples; with 1000,
  none of 10 did, but a hopper recording at ~1000 steps/s during the test
  suite lost 80 samples mid-run (a recorder about 1 s behind). 10000 is 10 s
  of the hopper (about 1 MB).
Best effort would not match the reliable subscription a recorder uses.
"""

from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

COMMAND_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=1, reliability=ReliabilityPolicy.RELIABLE
)
MEASUREMENT_PUB_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=10000, reliability=ReliabilityPolicy.RELIABLE
)
# A subscriber that must hear every sample (the recorder, evaluate): as deep as the
# publisher's history, so a reader that falls behind a fast lockstep plant (a busy
# machine) catches up instead of losing the oldest samples of its queue.
MEASUREMENT_ALL_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=10000, reliability=ReliabilityPolicy.RELIABLE
)
MEASUREMENT_SUB_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=1, reliability=ReliabilityPolicy.RELIABLE
)
