"""The real-rig workflow on the emulator, end to end (tiny preset, short control).

The emulator behaves as a device on a real pseudo-terminal; the driver, the
excitation node, the recorder and the policy node run as processes. The bag
recorded through the driver must be accepted by the learner.
"""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np

from symrl_learning.io.bags import read_custom_data, read_measurements
from symrl_learning.io.policy_file import load_policy

ROOT = Path(__file__).resolve().parents[1]


def test_rig_workflow_on_the_emulator(ros_domain, tmp_path):
    out = tmp_path / "rig"
    res = subprocess.run(
        [sys.executable, str(ROOT / "scripts" / "rig.py"), "--preset", "tiny", "--starts", "2",
         "--control-s", "2", "--out", str(out)],
        capture_output=True, text=True, timeout=600,
    )
    assert res.returncode == 0, res.stdout[-3000:] + res.stderr[-3000:]
    # The driver's bag: 30 s at Ts 0.05 s through the real protocol, accepted by the learner.
    meas = read_measurements(out / "bag")
    assert read_custom_data(out / "bag")["plant"] == "pendulum"
    assert 550 <= len(meas) <= 650 and meas.names == ("alpha",)
    assert np.all(np.diff(meas.step.astype(np.int64)) == 1)  # no lost sample over the pty
    assert set(np.round(meas.u_applied, 6)) <= {float(v) for v in range(-5, 6)}
    summary = json.loads((out / "learn" / "report" / "summary.json").read_text())
    assert summary["data"]["rows"] >= 550
    load_policy(out / "learn" / "policy.json")
    results = json.loads((out / "results.json").read_text())
    assert len(results["discrete"]) == len(results["refined"]) == 2
    # The driver's own latency figures, from its diagnostics during live control.
    assert float(results["driver"]["latency_p99_ms"]) > 0 and int(results["driver"]["latency_samples"]) > 0
    assert "Live control through the driver" in res.stdout
    assert (out / "fig8_discrete.png").exists() and (out / "fig8_refined.png").exists()
