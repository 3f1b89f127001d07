"""Same bytes on every machine (benchmarks/check_numerics.py at preset tiny): a default SNGP fit, a learn run on
the arm and an online relearn, each under the machine's defaults, every other OpenBLAS core type this CPU
runs, and numpy's SIMD dispatch switched off, give identical model dicts, model.json, policy.json,
value_functions.jsonl, candidate policy and populations.json. Before the search's arithmetic was pinned
(sngp/kernels.py), the four core types of the development machine gave four policies."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parents[1]
PROTOCOL = ROOT / "ros_ws" / "src" / "symrl_learning" / "config" / "protocol_arm.yaml"


def test_every_blas_kernel_and_simd_setting_gives_the_same_bytes(tmp_path, simulated_bag):
    base, batch = tmp_path / "base", tmp_path / "batch"
    simulated_bag(base, "arm", PROTOCOL, 0)
    simulated_bag(batch, "arm", PROTOCOL, 1)
    out = tmp_path / "numerics.json"
    proc = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "check_numerics.py"), "--bags", str(base), str(batch),
                           "--preset", "tiny", "--work", str(tmp_path / "work"), "--json", str(out)],
                          capture_output=True, text=True, timeout=900)
    assert proc.returncode in (0, 1), proc.stderr[-3000:]
    report = json.loads(out.read_text())
    kernels = {r["blas"] for r in report["results"]}
    # Nehalem and Core2 run on every x86-64 CPU this project meets, beside the machine's own kernel.
    assert len(kernels) >= 3, kernels
    assert any("NPY_DISABLE_CPU_FEATURES" in r["setting"] for r in report["results"])
    assert report["differ"] == [], proc.stdout
    assert proc.returncode == 0
