"""policy: controls a plant in real time with the greedy policy of a policy.json.

On every Measurement it updates the regressor window (outputs and the inputs
actually applied, from ``u_applied``) and publishes the Command answering that
step: u_k = argmax_U [rho + gamma V(f(xi_k, u))], or the safe input while the
window is not full (after start, a reset or a gap) or the sample is not finite.

Parameters:
  policy        path of a symrl.policy/1 file (required)
  plant         the plant it controls (arm | hopper | pendulum); empty: trust
                the file. A policy for another plant, or with actions outside
                the plant's input limits, is refused.
  safe_input    the input sent when the policy cannot act (default 0)
  refine        continuous refinement between neighbouring actions (off)
  exploration   epsilon: the share of decisions replaced by an action drawn
                uniformly from the action set (0, off: the policy's own only);
                such commands say so in Command.source ("exploration"), so a
                bag tells which commands were the policy's
  exploration_seed  seed of those draws (0)
  diagnostics_period  seconds between /diagnostics messages (1.0)

Service ``load_policy`` (symrl_msgs/srv/LoadPolicy) swaps the policy between two
measurements; a bad or mismatched file leaves the old one running.

Run as an executable, the measurement subscription is served on the main
thread by symrl_common.control_path (a bare wait set, for the hopper's
1000 steps/s in lockstep), everything else on an executor thread.
"""

from __future__ import annotations

import math
import threading
import time
from collections import deque

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.node import Node
from symrl_msgs.msg import Command, Measurement
from symrl_msgs.srv import LoadPolicy

from symrl_common import control_path, node_main
from symrl_common.parameters import Param, declare, finite, watch
from symrl_common.qos import COMMAND_QOS, MEASUREMENT_SUB_QOS
from symrl_learning.core.policy import decide
from symrl_learning.core.window import RegressorWindow
from symrl_learning.io.jsonfile import ArtifactError
from symrl_learning.io.policy_file import check_policy_fits, load_policy

PARAMS = (
    Param("policy", "", "path of a symrl.policy/1 file (required)"),
    Param("plant", "", "the plant it controls (arm, hopper, pendulum); empty: trust the file. A policy for "
          "another plant, or with actions outside the plant's input limits, is refused"),
    Param("safe_input", 0.0, "the input sent when the policy cannot act (window not full, bad sample)", live=True,
          check=finite),
    Param("refine", False, "continuous refinement between neighbouring actions", live=True),
    Param("exploration", 0.0, "share of decisions replaced by an action drawn uniformly from the action set",
          live=True, low=0.0, high=1.0),
    Param("start_at_rest", False, "after a reset (step 0) the plant is at rest: decide from the first sample"),
    Param("exploration_seed", 0, "seed of the exploration draws"),
    Param("diagnostics_period", 1.0, "seconds between /diagnostics messages", low=1e-3),
)


class PolicyNode(Node):
    def __init__(self, **kwargs):
        super().__init__("policy", **kwargs)
        p = declare(self, PARAMS)
        path, self.plant = p["policy"], p["plant"]
        self.safe_input, self.refine, self.exploration = p["safe_input"], p["refine"], p["exploration"]
        # After a reset (step 0) the plant is at rest: decide from the first sample (core/window.py).
        self.start_at_rest = p["start_at_rest"]
        self.rng = np.random.default_rng(p["exploration_seed"])
        if not path:
            raise ValueError("parameter 'policy' (path of a policy.json) is required")
        # The control path (on_measurement) runs on the main thread, the rest on an
        # executor thread (control_path.py); this lock keeps them apart.
        self.lock = threading.Lock()
        self.install(load_policy(path))

        self.names: tuple[str, ...] | None = None
        self.compute_s: deque = deque(maxlen=2000)
        self.counts = dict(steps=0, deadline_misses=0, refused_nonfinite=0, refused_names=0, safe_inputs=0,
                           explored=0)
        self.last_value = float("nan")

        self.pub = self.create_publisher(Command, "command", COMMAND_QOS)
        self.sub = self.create_subscription(Measurement, "measurement", self.on_measurement, MEASUREMENT_SUB_QOS,
                                            callback_group=control_path.ControlPathGroup())
        self.srv = self.create_service(LoadPolicy, "load_policy", self.on_load_policy)
        self.diag_pub = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self.diag_timer = self.create_timer(p["diagnostics_period"], self.publish_diagnostics)
        watch(self, PARAMS, self.on_parameters)

    def on_parameters(self, changed: dict) -> None:
        """refine, exploration, safe_input: from the next measurement on."""
        with self.lock:
            for name, value in changed.items():
                setattr(self, name, value)

    def install(self, loaded) -> None:
        check_policy_fits(loaded, self.plant or None)
        self.loaded = loaded
        self.window = RegressorWindow.for_policy(loaded.policy, start_at_rest=self.start_at_rest)
        self.get_logger().info(
            f"policy {loaded.path} (sha256 {loaded.sha256[:12]}): outputs {list(loaded.layout.outputs)}, "
            f"{len(loaded.policy.actions)} actions, input delay {loaded.policy.input_delay}, "
            f"refine={'on' if self.refine else 'off'}"
        )

    # --- control path --------------------------------------------------
    def on_measurement(self, msg: Measurement) -> None:
        t0 = time.perf_counter()
        names = tuple(msg.names)
        if names != self.names:
            self.names = names
            if names != self.loaded.layout.outputs:
                self.get_logger().error(
                    f"measurement outputs {list(names)} do not fit the policy's "
                    f"{list(self.loaded.layout.outputs)}; sending the safe input"
                )
        y = np.asarray(msg.y, dtype=float)
        if names != self.loaded.layout.outputs or len(y) != len(names):
            self.counts["refused_names"] += 1
            self.window.clear()
            self.answer(msg.step, self.safe_input, -1, t0)
            return
        if not (np.all(np.isfinite(y)) and math.isfinite(msg.u_applied)):
            self.counts["refused_nonfinite"] += 1
            self.get_logger().warn(f"refused non-finite measurement at step {msg.step}", throttle_duration_sec=1.0)
            self.window.clear()  # the window restarts after the bad sample
            self.answer(msg.step, self.safe_input, -1, t0)
            return
        self.window.push(msg.step, y, msg.u_applied)
        d = decide(self.loaded.policy, self.window, self.safe_input, self.refine)
        if d.safe[0]:
            self.counts["safe_inputs"] += 1
        else:
            self.last_value = float(d.value[0])
            if self.exploration and self.rng.random() < self.exploration:
                j = int(self.rng.integers(len(self.loaded.policy.actions)))
                u = float(self.loaded.policy.actions[j])
                if self.window.input_delay:
                    self.window.pending[:, -1] = u  # what is on the way is what was sent
                self.counts["explored"] += 1
                self.answer(msg.step, u, j, t0, source="exploration")
                return
        self.answer(msg.step, d.u[0], d.action_index[0], t0)

    def answer(self, step: int, u: float, action_index: int, t0: float, source: str = "policy") -> None:
        cmd = Command(step=step, u=float(u), action_index=int(action_index), source=source)
        cmd.header.stamp = self.get_clock().now().to_msg()
        self.pub.publish(cmd)
        dt = time.perf_counter() - t0
        self.compute_s.append(dt)
        self.counts["steps"] += 1
        if dt > self.loaded.ts:
            self.counts["deadline_misses"] += 1

    # --- hot swap ------------------------------------------------------
    def on_load_policy(self, request: LoadPolicy.Request, response: LoadPolicy.Response):
        try:
            loaded = load_policy(request.path)
            if self.names is not None and loaded.layout.outputs != self.names:
                raise ArtifactError(
                    request.path, "model.layout.outputs",
                    f"{list(loaded.layout.outputs)} do not fit the measured {list(self.names)}",
                )
            with self.lock:  # between two measurements
                old = (self.loaded.layout, self.loaded.policy.input_delay)
                old_window = self.window
                self.install(loaded)
                if (loaded.layout, loaded.policy.input_delay) == old:
                    self.window = old_window  # same regressors: keep acting without a gap
        except (ArtifactError, OSError) as err:
            response.success = False
            response.message = str(err)
            self.get_logger().error(f"load_policy refused, the old policy keeps running: {err}")
            return response
        response.success = True
        response.message = f"loaded {loaded.path} sha256 {loaded.sha256}"
        return response

    # --- diagnostics ---------------------------------------------------
    def publish_diagnostics(self) -> None:
        with self.lock:  # copies only: the control path waits while this holds the lock
            times = list(self.compute_s)
            counts = dict(self.counts)
            loaded, breaks, last_value = self.loaded, self.window.breaks, self.last_value
        times = np.array(times) * 1e3
        p50, p99 = (np.percentile(times, [50, 99]) if len(times) else (math.nan, math.nan))
        values = {
            "compute_p50_ms": f"{p50:.4f}",
            "compute_p99_ms": f"{p99:.4f}",
            "deadline_s": f"{loaded.ts}",
            "value_estimate": f"{last_value:.6g}",
            "policy_file": str(loaded.path),
            "policy_sha256": loaded.sha256,
            "refine": str(self.refine),
            "window_breaks": str(breaks),
            **{k: str(v) for k, v in counts.items()},
        }
        bad = counts["refused_nonfinite"] or counts["refused_names"]
        level = DiagnosticStatus.WARN if bad or counts["deadline_misses"] else DiagnosticStatus.OK
        status = DiagnosticStatus(
            level=level,
            name=f"{self.get_name()}: policy",
            message="refusing measurements" if bad else "running",
            hardware_id=self.plant or loaded.plant,
            values=[KeyValue(key=k, value=v) for k, v in values.items()],
        )
        arr = DiagnosticArray(status=[status])
        arr.header.stamp = self.get_clock().now().to_msg()
        self.diag_pub.publish(arr)


def main(args=None):
    node_main.run(PolicyNode, "policy", args)


if __name__ == "__main__":
    main()
