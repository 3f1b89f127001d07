"""The ROS engine of ``evaluate``: a policy on the real nodes, a reset per start.

Starts plant_sim, the policy node and a recorder capturing the run, as
processes; an ``Evaluator`` node in this process resets the plant to each
initial state (the plant's ``reset`` service) and collects the episode that
follows from ``measurement``. The runs come back as a core.rollout.Rollout, so
they are judged exactly as the pure engine's are.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np
import rclpy
from rclpy.node import Node
from symrl_msgs.msg import Measurement
from symrl_msgs.srv import Reset

from symrl_common.processes import NodeGroup, executable, ros_args
from symrl_learning.core.rollout import Rollout


class Evaluator(Node):
    """Resets the plant and records one episode of ``n_steps + 1`` samples from step 0."""

    def __init__(self, **kwargs):
        super().__init__("evaluate", **kwargs)
        self.episode: list = []
        self.recording = False
        self.create_subscription(Measurement, "measurement", self.on_measurement, 1000)
        self.reset_client = self.create_client(Reset, "reset")

    def on_measurement(self, msg: Measurement) -> None:
        if not self.recording:
            return
        if msg.step == 0 and self.episode:
            self.episode.clear()  # the reset's step 0 arrived after older samples
        if (not self.episode and msg.step == 0) or (self.episode and msg.step == self.episode[-1].step + 1):
            self.episode.append(msg)

    def run_from(self, x0, n_steps: int, timeout_s: float, check=lambda: None):
        """y (n+1, n_out) and u_applied (n,) of the episode after a reset to x0."""
        self.episode.clear()
        self.recording = True
        future = self.reset_client.call_async(Reset.Request(state=[float(v) for v in x0]))
        deadline = time.monotonic() + timeout_s
        while len(self.episode) <= n_steps:
            rclpy.spin_once(self, timeout_sec=0.05)
            check()
            if time.monotonic() > deadline:
                raise TimeoutError(f"{len(self.episode)} of {n_steps + 1} samples came after the reset")
        self.recording = False
        if not future.result().success:
            raise RuntimeError(f"reset refused: {future.result().message}")
        ep = self.episode[: n_steps + 1]
        return np.array([m.y for m in ep]), np.array([m.u_applied for m in ep[1:]])


def run_on_ros(loaded, plant, starts, n_steps: int, mode: str, refine: bool, out: Path) -> tuple[Rollout, Path]:
    """Closed loop over ROS: plant_sim + policy + recorder processes, a reset per start."""
    bag = out / "bag"
    if bag.exists():
        raise FileExistsError(f"{bag} exists; choose another --out")
    with NodeGroup(out / "logs") as group:
        group.start("recorder", [executable("symrl_learning", "recorder"),
                                 *ros_args(output=str(bag), custom_data=[f"plant={plant.name}", "protocol=evaluate"])])
        group.start("policy", [executable("symrl_learning", "policy"),
                               *ros_args(policy=loaded.path, plant=plant.name, refine=refine)])
        group.start("plant_sim", [executable("symrl_plants", "plant_sim"),
                                  *ros_args(plant=plant.name, mode=mode, wait_for_subscribers=3,
                                            lockstep_timeout=2.0)])
        rclpy.init()
        node = Evaluator()
        ys, us = [], []
        try:
            deadline = time.monotonic() + 30
            while not node.reset_client.wait_for_service(timeout_sec=0.5):
                group.check()
                if time.monotonic() > deadline:
                    raise TimeoutError("plant_sim's reset service did not appear within 30 s")
            for i, x0 in enumerate(starts):
                y, u = node.run_from(x0, n_steps, 60 + n_steps * plant.ts * 3, group.check)
                ys.append(y)
                us.append(u)
                print(f"[evaluate] ros: start {i + 1}/{len(starts)} done", file=sys.stderr, flush=True)
        finally:
            node.destroy_node()
            rclpy.try_shutdown()
    run = Rollout(np.arange(n_steps + 1) * plant.ts, np.array(ys), np.array(us), None,
                  np.zeros((len(starts), n_steps), dtype=bool))
    return run, bag
