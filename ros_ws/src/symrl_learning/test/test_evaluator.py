"""evaluate's ROS engine (nodes/evaluator.py) against a real plant_sim process: it hears the plant only
during its episodes from a reset (a fast lockstep plant between episodes once buried its next step 0, CI),
and an episode that loses a sample is run again from a new reset."""

import numpy as np
import pytest

from symrl_common.processes import NodeGroup, executable, ros_args
from symrl_learning.nodes.evaluator import ATTEMPTS, Evaluator

pytestmark = pytest.mark.ros

N_STEPS = 20  # 1 s of the arm in real time
START = [0.5, 0.0]


class LosingEvaluator(Evaluator):
    """Loses the sample of step 5 of the first ``lose`` episodes, as a reader that fell behind would."""

    def __init__(self, lose: int, **kwargs):
        super().__init__(**kwargs)
        self.lose, self.lost = lose, 0

    def on_measurement(self, msg):
        if self.mode == "reset" and msg.step == 5 and self.lost < self.lose:
            self.lost += 1
            self.heard += 1
            return
        super().on_measurement(msg)


@pytest.fixture
def arm_plant(rclpy_context, tmp_path):
    with NodeGroup(tmp_path / "logs") as group:
        group.start("plant_sim", [executable("symrl_plants", "plant_sim"), *ros_args(plant="arm", mode="realtime")])
        yield rclpy_context, group


def evaluator(context, cls=Evaluator, **kwargs):
    node = cls(listen=False, context=context, **kwargs)
    node.spin_until(lambda: node.reset_client.wait_for_service(timeout_sec=0.2), 30, "no reset service")
    return node


def test_the_evaluator_hears_the_plant_only_during_its_episodes(arm_plant):
    context, group = arm_plant
    node = evaluator(context)
    try:
        y, u = node.run_from_reset(START, N_STEPS, 30, group.check)
        assert y.shape == (N_STEPS + 1, 1) and y[0, 0] == pytest.approx(START[0]) and u.shape == (N_STEPS,)
        heard = node.heard
        t_end = node.get_clock().now().nanoseconds + 1e9
        node.spin_until(lambda: node.get_clock().now().nanoseconds > t_end, 5, "")
        assert node.heard == heard and node.measurements is None  # the plant publishes on; nobody listens
        y2, _ = node.run_from_reset(START, N_STEPS, 30, group.check)
        np.testing.assert_allclose(y2, y, atol=1e-9)  # the same start, no input yet: the same free motion
    finally:
        node.destroy_node()


def test_a_plant_that_falls_silent_mid_episode_is_an_error_after_the_timeout(arm_plant):
    context, group = arm_plant
    node = evaluator(context)

    def stop_the_plant():  # after a few samples: the plant's process ends, as on a crash
        if len(node.episode) > 5 and group.nodes:
            group.stop(group.nodes[0])

    try:
        with pytest.raises(TimeoutError, match=r"of 21 samples came, then none for 2 s"):
            node.run_from_reset(START, N_STEPS, 2.0, stop_the_plant)
        assert 5 < len(node.episode) < N_STEPS + 1
    finally:
        node.destroy_node()


def test_an_episode_that_loses_a_sample_is_run_again_from_a_new_reset(arm_plant):
    context, group = arm_plant
    node = evaluator(context, LosingEvaluator, lose=ATTEMPTS - 1)
    try:
        y, _ = node.run_from_reset(START, N_STEPS, 30, group.check, stall_s=0.5)
        assert node.lost == ATTEMPTS - 1 and len(y) == N_STEPS + 1 and y[0, 0] == pytest.approx(START[0])
    finally:
        node.destroy_node()


def test_an_episode_that_keeps_losing_samples_is_an_error_naming_the_start(arm_plant):
    context, group = arm_plant
    node = evaluator(context, LosingEvaluator, lose=ATTEMPTS)
    try:
        with pytest.raises(TimeoutError, match=rf"start \[0.5, 0.0\]: 5 of 21 samples came, then a gap, in each of {ATTEMPTS}"):
            node.run_from_reset(START, N_STEPS, 30, group.check, stall_s=0.5)
    finally:
        node.destroy_node()
