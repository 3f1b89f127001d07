"""The whole story on a ros2_control robot, through joint_bridge: the installed robot of symrl_demos on fake_robot.

fake_robot is the arm at 100 Hz behind ros2_control's topics (JointState out, its angle wrapped as a
continuous joint's; Float64MultiArray commands in, the last one held); joint_bridge runs from its
shipped params file; the excitation node, the recorder, the policy node run as processes, in real
time. 30 s of random excitation with no reset, learning at learn_arm_robot.yaml's demo preset, then
free runs of the policy from where the arm rests.

Real time: the recording differs from run to run, so the outcome is a statistic (MIN_REACHED).
"""

import json
import math
import subprocess
from pathlib import Path

import numpy as np
import pytest

from symrl_learning.io.bags import read_custom_data, read_measurements
from symrl_learning.io.policy_file import load_policy

pytestmark = [pytest.mark.ros, pytest.mark.slow]

ROOT = Path(__file__).resolve().parents[1]
FREE, DURATION_S = 2, 6.0
# Measured on this machine (AMD EPYC, 2 cores, 2026-12-22): `ros2 run symrl_demos robot --free 16` reached pi/4 in
# 15 of 16 free runs (each within 0.25 s; the other left the 0.1 rad band by 3 mrad once). One of 2 leaves
# room for a run lost to a loaded machine; a policy that does not work reaches none.
MIN_REACHED = 1


def test_the_arm_behind_ros2_control_learnt_and_controlled_through_the_bridge(ros_domain, tmp_path, installed_exe):
    out = tmp_path / "robot"
    res = subprocess.run(
        [installed_exe("symrl_demos", "robot"), "--preset", "demo", "--seed", "0", "--free", str(FREE),
         "--rest-s", "2", "--duration", str(DURATION_S), "--out", str(out)],
        capture_output=True, text=True, timeout=900,
    )
    assert res.returncode == 0, res.stdout[-3000:] + res.stderr[-3000:]
    # The bridge's bag: 30 s at Ts through the protocol, every sample a robot sample on the Ts grid.
    meas = read_measurements(out / "bag")
    assert read_custom_data(out / "bag")["plant"] == "arm" and meas.names == ("alpha",)
    assert 550 <= len(meas) <= 650
    assert np.all(np.diff(meas.step.astype(np.int64)) == 1)
    assert np.allclose(np.diff(meas.stamp), 0.05, atol=1e-6)  # the robot's stamps, every 5th sample
    # Unwrapped: random inputs turn the arm over the top (the robot reports the angle wrapped), and the
    # measured angle goes on past pi with no jump of a turn (at most 87 rad/s at 5 V: 1.6 rad in a Ts measured).
    assert np.max(np.abs(meas.y[:, 0])) > math.pi and np.max(np.abs(np.diff(meas.y[:, 0]))) < 3.0
    # u_applied: what the bridge forwarded, one of the 11 levels, clipped to the arm's 5 V.
    assert np.all(np.isin(np.round(meas.u_applied, 9), [float(v) for v in range(-5, 6)]))
    loaded = load_policy(out / "learn" / "policy.json")
    assert abs(loaded.policy.reward.spec.reference - math.pi / 4) < 1e-12
    results = json.loads((out / "results.json").read_text())
    assert results["free_runs"] == FREE
    assert results["reached"] >= MIN_REACHED, results["runs"]
    for run in results["runs"]:
        if run["reached"]:
            assert run["settle_time"] <= 5.0 and run["steady_state_error"] < 0.1
