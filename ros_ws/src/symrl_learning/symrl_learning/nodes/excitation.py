"""excitation: runs a data-collection protocol (YAML) against any plant node.

It answers every Measurement of an episode with the protocol's input for that
step (publishing Command), and starts each episode with the plant's ``reset``
service when the protocol asks for one. That one rule works in both plant
modes: in lockstep the plant waits for each answer, in realtime it applies the
latest answer at its next tick.

Parameters:
  protocol   path of a symrl.protocol/1 YAML (required)
  seed       overrides the protocol's seed when >= 0
  mode       lockstep | realtime (realtime: a last u = 0 is sent when done)
  timeout    seconds of plant silence (no measurement, no reset answer)
             after which it gives up with an error, instead of hanging

Exit status: 0 when the protocol is done, 1 when the plant did not answer or
refused a reset, 2 for a bad protocol file.
"""

from __future__ import annotations

import time

import numpy as np
import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions
from symrl_msgs.msg import Command, Measurement
from symrl_msgs.srv import Reset

from symrl_common.node_main import StopFlag
from symrl_common.parameters import Param, declare
from symrl_common.qos import COMMAND_QOS, MEASUREMENT_SUB_QOS
from symrl_common.services import PatientCall
from symrl_learning.io.excitation_protocol import ExcitationProtocolError, load_protocol

PARAMS = (
    Param("protocol", "", "path of a symrl.protocol/1 YAML (required)"),
    Param("seed", -1, "overrides the protocol's seed when >= 0", low=-1),
    Param("mode", "lockstep", "the plant's mode (realtime: a last u = 0 is sent when done)",
          choices=("lockstep", "realtime")),
    Param("timeout", 5.0, "seconds of plant silence after which it gives up with an error", low=1e-3),
)


class Excitation(Node):
    def __init__(self, **kwargs):
        super().__init__("excitation", **kwargs)
        try:
            p = declare(self, PARAMS)
        except ValueError as err:
            raise ExcitationProtocolError(str(err)) from None
        path, seed, self.mode, self.timeout = p["protocol"], p["seed"], p["mode"], p["timeout"]
        if not path:
            raise ExcitationProtocolError("parameter 'protocol' (path of a protocol YAML) is required")
        self.protocol = load_protocol(path, None if seed < 0 else seed)

        self.pub = self.create_publisher(Command, "command", COMMAND_QOS)
        self.sub = self.create_subscription(Measurement, "measurement", self.on_measurement, MEASUREMENT_SUB_QOS)
        self.reset_client = self.create_client(Reset, "reset")
        self.watchdog = self.create_timer(0.2, self.on_watchdog)

        self.exit_code: int | None = None
        self.episode_index = -1
        self.gaps = 0
        self.last_heard = time.monotonic()
        self.get_logger().info(
            f"protocol {self.protocol.name} (seed {self.protocol.seed}): "
            f"{len(self.protocol.episodes)} episodes, {self.protocol.total_steps} steps"
        )
        # Start once the plant is heard: a reset sent after that is answered by
        # a step-0 measurement that cannot be confused with the plant's first.
        self.phase = "await_alive"

    # --- sequencing ------------------------------------------------------
    def next_episode(self) -> None:
        self.episode_index += 1
        if self.episode_index == len(self.protocol.episodes):
            self.finish()
            return
        self.episode = self.protocol.episodes[self.episode_index]
        self.history: list[np.ndarray] = []
        self.k0 = None  # plant step of this episode's first sample
        self.last_step = None
        self.last_heard = time.monotonic()
        if self.episode.reset is None:
            self.phase = "await_first"
            return
        self.phase = "resetting"
        state = [] if self.episode.reset == "default" else list(self.episode.reset)
        if not self.reset_client.wait_for_service(timeout_sec=self.timeout):
            self.fail(f"no reset service at {self.reset_client.srv_name} within {self.timeout} s")
            return
        self.reset_call = PatientCall(self, self.reset_client, Reset.Request(state=state), self.on_reset_answer,
                                      lambda why: self.fail(f"no reset for episode {self.episode_index}: {why}"))

    def on_reset_answer(self, res) -> None:
        if not res.success:
            self.fail(f"plant refused reset for episode {self.episode_index}: {res.message}")

    def on_measurement(self, msg: Measurement) -> None:
        if self.exit_code is not None:
            return
        self.last_heard = time.monotonic()
        if self.phase == "await_alive":
            self.next_episode()
            if self.phase != "await_first":
                return
        if self.phase == "resetting":
            # The reset publishes step 0; any other step is the old episode.
            if msg.step != 0:
                return
            self.reset_call.cancel()  # it reached the plant: a late second call would cut this episode
            self.phase = "running"
        elif self.phase == "await_first":
            self.phase = "running"
        if self.k0 is None:
            self.k0 = msg.step
        elif msg.step <= self.last_step:
            return  # stale or repeated
        elif msg.step > self.last_step + 1:
            self.gaps += 1
            self.get_logger().warn(f"missed measurements {self.last_step + 1}..{msg.step - 1}")
        self.last_step = msg.step
        k = msg.step - self.k0
        self.history.append(np.asarray(msg.y, dtype=float))
        if k >= self.episode.steps:
            self.next_episode()
            return
        u = float(self.episode.input_for(k, msg.names, self.history))
        self.publish(msg.step, u)

    def publish(self, step: int, u: float) -> None:
        cmd = Command(step=step, u=u, action_index=self.protocol.action_index(u), source="excitation")
        cmd.header.stamp = self.get_clock().now().to_msg()
        self.pub.publish(cmd)

    def on_watchdog(self) -> None:
        if self.exit_code is None and time.monotonic() - self.last_heard > self.timeout:
            where = self.sub.topic_name
            self.fail(
                f"plant did not answer: no measurement on {where} for {self.timeout} s "
                f"(episode {self.episode_index}, phase {self.phase})"
            )

    def finish(self) -> None:
        if self.mode == "realtime" and self.last_step is not None:
            self.publish(self.last_step, 0.0)  # leave the plant with no drive
        self.get_logger().info(
            f"excitation done: {len(self.protocol.episodes)} episodes, "
            f"{self.protocol.total_steps} steps, {self.gaps} gaps"
        )
        self.exit_code = 0

    def fail(self, why: str) -> None:
        self.get_logger().error(why)
        self.exit_code = 1


def main(args=None):
    # Our own signal handlers, as every symrl node: rclpy's shut the context down
    # under a running spin_once (see node_main).
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    stop = StopFlag()
    node = None
    code = 0
    try:
        node = Excitation()
        while rclpy.ok() and node.exit_code is None and not stop():
            rclpy.spin_once(node, timeout_sec=0.1)
        if stop():
            raise KeyboardInterrupt
        code = node.exit_code if node.exit_code is not None else 1
        # Let the last command leave before the process ends.
        rclpy.spin_once(node, timeout_sec=0.05)
    except (KeyboardInterrupt, ExternalShutdownException):
        code = 130
    except ExcitationProtocolError as err:
        print(f"excitation: {err}", flush=True)
        code = 2
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    raise SystemExit(code)


if __name__ == "__main__":
    main()
