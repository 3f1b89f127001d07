"""The real-rig workflow on the emulator, end to end: the learnt policy must reach pi/4 on the rig.

The emulator behaves as a device on a real pseudo-terminal (its pendulum off
the arm's nominal parameters, a one-sample actuation delay); the driver, the
excitation node, the recorder and the policy node run as processes, in real
time. 30 s of random excitation through the driver, learning at the pendulum's
``demo`` preset (a least-squares model, SNGP value iteration), then live control
from 4 placed starts (each held at rest, then let go), discrete and refined.

Unlike the lockstep stories, the recording differs from run to run (real time),
so the outcome is a statistic: see MIN_DISCRETE / MIN_REFINED.
"""

import json
import subprocess
from pathlib import Path

import numpy as np
import pytest

from symrl_learning.io.bags import read_custom_data, read_measurements
from symrl_learning.io.policy_file import load_policy

# serial: each run must begin where the emulator let go of its start, which a loaded machine delays (a second
# worker beside it moved one first sample 0.14 rad).
pytestmark = [pytest.mark.ros, pytest.mark.slow, pytest.mark.serial]

ROOT = Path(__file__).resolve().parents[1]
STARTS, CONTROL_S = 4, 6.0
# Measured on this machine (AMD EPYC, 2026-12-18). The small preset (all SNGP) failed CI: its policy settled in
# 5.0-5.7 s, just past the 5 s limit (discrete 1 of 4); offline, on four recordings, its seed-0 policy reached 1 of 4
# on one of them. The demo preset, seed 0, on the same four recordings judged offline on the emulator's pendulum
# (m x1.15, c x1.2, one sample of delay): 18 of 18 starts in both modes on each, this test's 4 within 3.2 s. Live, in this test's
# settings, three runs: 4 of 4 in both modes in each, every start within 1.6 s (median steady-state error 0.011-0.029
# rad). At least 3 of 4 leaves room for one start lost to a loaded machine. A policy that does not work reaches none.
MIN_DISCRETE, MIN_REFINED = 3, 3


def test_rig_workflow_on_the_emulator(ros_domain, tmp_path, installed_exe):
    out = tmp_path / "rig"
    res = subprocess.run(
        [installed_exe("symrl_demos", "rig"), "--preset", "demo", "--seed", "0",
         "--starts", str(STARTS), "--control-s", str(CONTROL_S), "--out", str(out)],
        capture_output=True, text=True, timeout=900,
    )
    assert res.returncode == 0, res.stdout[-3000:] + res.stderr[-3000:]
    # The driver's bag: 30 s at Ts 0.05 s through the real protocol, accepted by the learner.
    meas = read_measurements(out / "bag")
    assert read_custom_data(out / "bag")["plant"] == "pendulum"
    assert 550 <= len(meas) <= 650 and meas.names == ("alpha",)
    assert np.all(np.diff(meas.step.astype(np.int64)) == 1)  # no lost sample over the pty
    # u_applied is the mean voltage over each sample interval: a command that reaches the device late (a loaded
    # machine) mixes two levels in one interval. Nearly every interval holds one of the protocol's 11 levels.
    levels = np.isin(np.round(meas.u_applied, 6), [float(v) for v in range(-5, 6)])
    assert levels.mean() >= 0.9 and np.all(np.abs(meas.u_applied) <= 5.0), meas.u_applied[~levels]
    loaded = load_policy(out / "learn" / "policy.json")
    results = json.loads((out / "results.json").read_text())
    assert len(results["discrete"]) == len(results["refined"]) == STARTS
    # Each run begins where the emulator let go of the held start (noise 0.001 rad, a count 0.0031 rad), not
    # at the angle the last run left the link at before the placing.
    for r in results["discrete"] + results["refined"]:
        assert abs(r["alpha_first"] - r["alpha0"]) < 0.01, r
    # The outcome: starts from which the live loop reached the policy's reference within 5 s and stayed.
    reference = loaded.policy.reward.spec.reference
    for mode, least in (("discrete", MIN_DISCRETE), ("refined", MIN_REFINED)):
        reached = [r for r in results[mode] if r["reached"]]
        assert len(reached) >= least, (mode, results[mode])
        assert all(r["settle_time"] <= 5.0 and r["steady_state_error"] < 0.1 for r in reached)
    assert abs(reference - np.pi / 4) < 1e-12
    assert (out / "fig8_discrete.png").exists() and (out / "fig8_refined.png").exists()
