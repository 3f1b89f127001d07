"""The ROS engine of ``evaluate``: a policy on real nodes, judged from a set of starts.

Two ways to get a plant:

- simulated: plant_sim is started as a process (lockstep or realtime);
- attached (``--attach``): a plant that is already running (a node of your own,
  the pendulum driver on a rig), found in ``namespace``.

The policy node and a recorder capturing the run are started as processes.
An ``Evaluator`` node in this process then makes each run:

- from a reset: it calls the plant's ``reset`` service with the start state
  and collects the episode that follows (steps 0..n). It listens to the
  measurements only for the episode: a lockstep plant runs on between episodes
  as fast as the policy answers (the hopper: about 1000 samples/s), and a
  listener that had to read all of those fell behind by its queue's depth on a
  loaded machine and lost the next reset's step 0 (CI: "0 of 5001 samples
  came"). An episode that stops growing (a lost sample) is tried again from a
  new reset, up to ``ATTEMPTS`` times;
- free (a rig that cannot be reset): it stops the policy node and answers the
  plant's measurements with the safe input for ``rest_s`` seconds, so the plant
  comes to rest where it rests on its own (a pendulum hanging down), starts the
  policy node again and collects n + 1 samples from its first answer on.

The runs come back as a core.rollout.Rollout, so they are judged exactly as
the pure engine's are.
"""

from __future__ import annotations

import math
import sys
import time
from pathlib import Path

import numpy as np
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from symrl_msgs.msg import Command, Measurement
from symrl_msgs.srv import Reset

from symrl_common import services
from symrl_common.processes import NodeGroup, executable, ros_args
from symrl_common.qos import COMMAND_QOS, MEASUREMENT_ALL_QOS
from symrl_learning.core.criterion import Criterion
from symrl_learning.core.rollout import Rollout
from symrl_learning.pipeline.evaluation import RosRun

ATTEMPTS = 3  # resets to one start before an episode that keeps losing samples is an error
STALL_S = 5.0  # an episode that has not grown for this long while samples come has lost one
SILENCE_S = 60.0  # from a reset: no sample at all for this long is an error (a slow loop is not)


class Stalled(TimeoutError):
    pass


class Evaluator(Node):
    def __init__(self, namespace: str = "", safe_input: float = 0.0, listen: bool = True, **kwargs):
        """``listen``: hear the measurements from the start (free runs); else only during episodes from a
        reset (``run_from_reset``)."""
        super().__init__("evaluate", namespace=namespace or "", **kwargs)
        self.safe_input = float(safe_input)
        self.episode: list = []
        self.mode = None  # None: not recording; "reset": from step 0; "free": from the policy's first answer
        self.resting = False
        self.policy_answered = False
        self.measurements = self.listen() if listen else None
        self.create_subscription(Command, "command", self.on_command, 100)
        self.command_pub = self.create_publisher(Command, "command", COMMAND_QOS)
        self.reset_client = self.create_client(Reset, "reset")
        self.heard = 0
        # Its own executor: the node spins itself (spin_until), in whatever context it was made in.
        self.executor_ = SingleThreadedExecutor(context=self.context)
        self.executor_.add_node(self)

    def destroy_node(self):
        self.executor_.shutdown()
        super().destroy_node()

    def listen(self):
        return self.create_subscription(Measurement, "measurement", self.on_measurement, MEASUREMENT_ALL_QOS)

    def on_measurement(self, msg: Measurement) -> None:
        self.heard += 1
        if self.resting:
            self.command_pub.publish(Command(step=msg.step, u=self.safe_input, action_index=-1, source="evaluate"))
        if self.mode == "reset":
            if msg.step == 0 and self.episode:
                self.episode.clear()  # the reset's step 0 arrived after older samples
            if (not self.episode and msg.step == 0) or (self.episode and msg.step == self.episode[-1].step + 1):
                self.episode.append(msg)
        elif self.mode == "free" and self.policy_answered:
            if not self.episode or msg.step == self.episode[-1].step + 1:
                self.episode.append(msg)
            else:
                self.episode.clear()  # a gap: start the run again from here

    def on_command(self, msg: Command) -> None:
        if msg.source == "policy":
            self.policy_answered = True
            self.resting = False  # the policy answers now

    def spin_until(self, done, timeout_s: float, what, check=lambda: None) -> None:
        """Spin until done(); TimeoutError(what, or what()) after timeout_s."""
        deadline = time.monotonic() + timeout_s
        while not done():
            self.executor_.spin_once(timeout_sec=0.05)
            check()
            if time.monotonic() > deadline:
                raise TimeoutError(what() if callable(what) else what)

    def _record(self, n_steps: int, timeout_s: float, check, stall_s: float | None = None):
        """The episode's first n + 1 samples.

        Free runs (no ``stall_s``): within ``timeout_s``. From a reset: as long as samples come, since a
        loaded machine slows a lockstep loop down without stopping it (a hopper episode took over 90 s
        beside three busy processes); TimeoutError after ``timeout_s`` without a sample, Stalled after
        ``stall_s`` of samples that do not extend the episode (one was lost)."""
        now = time.monotonic()
        seen = {"len": len(self.episode), "heard": self.heard, "grew": now, "heard_at": now}

        def came() -> str:
            return f"{len(self.episode)} of {n_steps + 1} samples came"

        def watch():
            check()
            if stall_s is None:
                return
            now = time.monotonic()
            if self.heard != seen["heard"]:
                seen.update(heard=self.heard, heard_at=now)
            if len(self.episode) != seen["len"]:
                seen.update(len=len(self.episode), grew=now)
            if now - seen["heard_at"] > timeout_s:
                raise TimeoutError(f"{came()}, then none for {timeout_s:.0f} s")
            if seen["heard_at"] > seen["grew"] and now - seen["grew"] > stall_s:
                raise Stalled(f"{came()}, then a gap")

        try:
            self.spin_until(lambda: len(self.episode) > n_steps, timeout_s if stall_s is None else math.inf,
                            came, watch)
        finally:
            self.mode = None
        ep = self.episode[: n_steps + 1]
        return np.array([m.y for m in ep]), np.array([m.u_applied for m in ep[1:]])

    def run_from_reset(self, x0, n_steps: int, timeout_s: float, check=lambda: None, stall_s: float = STALL_S):
        """y (n+1, n_out) and u_applied (n,) of the episode after a reset to x0 (``ATTEMPTS`` tries)."""
        for attempt in range(1, ATTEMPTS + 1):
            own = self.measurements is None
            if own:  # hear this episode only (the module's docstring says why)
                self.measurements = self.listen()
                heard = self.heard
                try:  # matched once a sample comes; a plant that sends none is reset anyway
                    self.spin_until(lambda: self.heard > heard, 5.0, "", check)
                except TimeoutError:
                    pass
            try:
                return self._reset_and_record(x0, n_steps, timeout_s, check, stall_s)
            except Stalled as err:
                if attempt == ATTEMPTS:
                    raise TimeoutError(f"start {list(x0)}: {err}, in each of {ATTEMPTS} resets") from None
                self.get_logger().warn(f"start {list(x0)}: {err}; resetting again ({attempt + 1}/{ATTEMPTS})")
            finally:
                if own:
                    self.destroy_subscription(self.measurements)
                    self.measurements = None

    def _reset_and_record(self, x0, n_steps: int, timeout_s: float, check, stall_s: float):
        self.episode.clear()
        self.mode = "reset"
        outcome = {}
        services.PatientCall(self, self.reset_client, Reset.Request(state=[float(v) for v in x0]),
                             lambda res: outcome.update(res=res), lambda why: outcome.update(why=why))
        self.spin_until(lambda: outcome, services.TRIES * services.ANSWER_S + 5.0, "reset: no outcome", check)
        if "why" in outcome:
            self.mode = None
            raise TimeoutError(f"reset to {list(x0)}: {outcome['why']}")
        if not outcome["res"].success:
            self.mode = None
            raise RuntimeError(f"reset to {list(x0)} refused: {outcome['res'].message}")
        return self._record(n_steps, timeout_s, check, stall_s)

    def run_free(self, n_steps: int, timeout_s: float, start_policy, check=lambda: None):
        """The same, from wherever the plant is when the (re)started policy node first answers."""
        self.episode.clear()
        self.policy_answered = False
        self.mode = "free"
        start_policy()
        return self._record(n_steps, timeout_s, check)

    def rest(self, seconds: float, check=lambda: None) -> None:
        """Answer every measurement with the safe input for ``seconds`` (the policy node is stopped)."""
        self.resting = True
        t_end = time.monotonic() + seconds
        self.spin_until(lambda: time.monotonic() > t_end, seconds + 1.0, "rest", check)


def run_on_ros(loaded, plant_name: str, ts: float, starts, criterion: Criterion, out: Path, ros: RosRun, *,
               refine: bool = False, physics=()) -> tuple[Rollout, Path]:
    """Closed loop over ROS from each start (or ``ros.free_runs`` free runs), ``criterion``'s duration each;
    the runs and the bag."""
    bag = out / "bag"
    if bag.exists():
        raise FileExistsError(f"{bag} exists; choose another --out")
    mode, attach, namespace, free_runs, rest_s = ros.mode, ros.attach, ros.namespace, ros.free_runs, ros.rest_s
    n_steps = criterion.steps(ts)
    ns = ["-r", f"__ns:={namespace}"] if namespace else []
    policy_cmd = [executable("symrl_learning", "policy"),
                  *ros_args(policy=loaded.path, plant=plant_name, refine=refine,
                            start_at_rest=criterion.start_at_rest), *ns]
    timeout = 60 + n_steps * ts * 3  # a free run's whole run
    with NodeGroup(out / "logs") as group:
        group.start("recorder", [executable("symrl_learning", "recorder"),
                                 *ros_args(output=str(bag), custom_data=[f"plant={plant_name}", "protocol=evaluate"]),
                                 *ns])
        if not free_runs:
            group.start("policy", policy_cmd)
        if not attach:
            group.start("plant_sim", [executable("symrl_plants", "plant_sim"),
                                      *ros_args(plant=plant_name, mode=mode, wait_for_subscribers=3,
                                                lockstep_timeout=2.0, physics=list(physics) or [""])])
        rclpy.init()
        node = Evaluator(namespace, listen=bool(free_runs))
        ys, us = [], []
        try:
            if free_runs:
                node.spin_until(lambda: node.heard > 0, 30, f"no measurement on {namespace or ''}/measurement "
                                "within 30 s: is the plant running?", group.check)
                for i in range(free_runs):
                    node.rest(rest_s, group.check)
                    holder = {}

                    def start_policy(i=i):
                        holder["proc"] = group.start(f"policy{i}", policy_cmd)

                    y, u = node.run_free(n_steps, timeout, start_policy, group.check)
                    node.resting = True  # hold the plant with the safe input while the policy stops
                    group.stop(holder["proc"])
                    ys.append(y)
                    us.append(u)
                    print(f"[evaluate] ros: free run {i + 1}/{free_runs} done", file=sys.stderr, flush=True)
                node.resting = False
            else:
                node.spin_until(lambda: node.reset_client.wait_for_service(timeout_sec=0.5), 30,
                                f"no reset service at {node.reset_client.srv_name} within 30 s"
                                + (" (a plant that cannot be reset: use free runs)" if attach else ""), group.check)
                for i, x0 in enumerate(starts):
                    y, u = node.run_from_reset(x0, n_steps, SILENCE_S, group.check)
                    ys.append(y)
                    us.append(u)
                    print(f"[evaluate] ros: start {i + 1}/{len(starts)} done", file=sys.stderr, flush=True)
        finally:
            node.destroy_node()
            rclpy.try_shutdown()
    run = Rollout(np.arange(n_steps + 1) * ts, np.array(ys), np.array(us), None,
                  np.zeros((len(ys), n_steps), dtype=bool))
    return run, bag
