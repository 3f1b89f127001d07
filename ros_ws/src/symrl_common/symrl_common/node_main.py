"""The one ``main()`` of symrl's control-path nodes (plant_sim, policy).

    def main(args=None):
        node_main.run(PolicyNode, "policy", args)

Init with rclpy's signal handlers off, build the node, serve its control path
(control_path.spin) until SIGINT or SIGTERM, then stop in order: the spin
loop ends, the executor thread is joined, the node is destroyed, the context
shut down. Exit 0 on a signal, 2 (with the message) when the node refuses its
parameters or files (a ValueError from its constructor).
"""

from __future__ import annotations

import signal
import sys

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.signals import SignalHandlerOptions

from symrl_common import control_path


class StopFlag:
    """SIGINT/SIGTERM set this instead of raising, so a node can stop in order."""

    def __init__(self, signals=(signal.SIGINT, signal.SIGTERM)):
        self.signum = None
        for signum in signals:
            signal.signal(signum, self._handle)

    def _handle(self, signum, _frame):
        self.signum = signum

    def __call__(self) -> bool:
        return self.signum is not None


def run(make_node, name: str, args=None) -> None:
    """Run a node whose ``sub`` is its control-path subscription and ``lock`` its lock."""
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    stop = StopFlag()
    node = None
    try:
        node = make_node()
        control_path.spin(node, node.sub, node.lock, should_stop=stop)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except ValueError as err:  # bad parameters or files: say which, exit non-zero
        print(f"{name}: {err}", file=sys.stderr, flush=True)
        raise SystemExit(2) from None
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
