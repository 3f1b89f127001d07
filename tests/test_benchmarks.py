"""Every benchmark of benchmarks/ at ``--preset tiny``, as a user runs it (a subprocess): it must print the
machine it ran on and its measured figure beside its target, the figure a finite number in a sane range.

The figures of a tiny run say nothing about the targets (a smoke run of seconds, on a shared 2-core
machine): what is asserted is that each bench still runs to its end and measures. Where a bench records a
bag over ROS before it learns, the bag here is the one the plant's simulation model writes without ROS
(conftest's simulated_bag), bit for bit what plant_sim in lockstep records; bench_pipeline and
bench_swingup still record theirs over ROS. check_numerics, the last of benchmarks/, has its own test at its tiny
preset (tests/test_numerics.py: every setting, a minute or two), not repeated here.
"""

from __future__ import annotations

import math
import re
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = [pytest.mark.slow]

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / "ros_ws" / "src" / "symrl_learning" / "config"
NUMBER = r"([-+]?(?:\d+\.?\d*|\.\d+)(?:e[-+]?\d+)?|nan|inf)"


def bench(name: str, *args: str, ok=(0,), timeout: int = 300) -> str:
    """stdout of ``benchmarks/NAME --preset tiny ARGS``, which must exit with one of ``ok`` and print the
    machine it ran on first."""
    proc = subprocess.run([sys.executable, str(ROOT / "benchmarks" / name), "--preset", "tiny", *args],
                          capture_output=True, text=True, timeout=timeout, cwd=ROOT)
    assert proc.returncode in ok, proc.stdout[-3000:] + proc.stderr[-3000:]
    first = proc.stdout.splitlines()[0]
    assert first.startswith("machine: ") and " cores; BLAS " in first and "numpy " in first, first
    assert re.search(r"commit [0-9a-f]{7,}\+?$|commit unknown$", first), first
    return proc.stdout


def figure(text: str, pattern: str, low: float, high: float, group: int = 1) -> float:
    """The number ``pattern`` finds in ``text`` (its ``group``), finite and within [low, high]."""
    m = re.search(pattern, text, re.MULTILINE)
    assert m, (pattern, text[-3000:])
    value = float(m.group(group))
    assert math.isfinite(value) and low <= value <= high, (pattern, value, m.group(0))
    return value


@pytest.mark.ros
def test_bench_lockstep(ros_domain):
    out = bench("bench_lockstep.py")
    figure(out, rf"{NUMBER} steps/s \({NUMBER}x real time at Ts {NUMBER} s\); target >= 1000 steps/s", 10, 1e6)


@pytest.mark.ros
def test_bench_bridge(ros_domain):
    out = bench("bench_bridge.py", ok=(0, 1))  # 1: over its target, on a loaded machine
    assert "(target p99 <= 1.0 ms)" in out and ("within target" in out or "OVER TARGET" in out), out
    for what in ("robot sample -> measurement", "command -> Float64MultiArray"):
        figure(out, rf"{re.escape(what)}: joint_bridge p50 {NUMBER} ms, p99 {NUMBER} ms", 0.0, 1000.0, group=2)
    figure(out, rf"null relay\s+p50 {NUMBER} ms, p99 {NUMBER} ms, max .*; p99 ratio {NUMBER}", 0.0, 1e4, group=3)


@pytest.mark.ros
def test_bench_latency(ros_domain):
    out = bench("bench_latency.py", ok=(0, 1))
    figure(out, rf"^sample -> device p99 {NUMBER} ms \(target < Ts 50 ms: (met|NOT met)\)", 0.0, 1000.0)
    figure(out, rf'"frame_rate_hz": {NUMBER}', 15.0, 25.0)  # the rig's 20 Hz


@pytest.mark.ros
def test_bench_realtime(ros_domain):
    out = bench("bench_realtime.py")
    figure(out, rf"^  arm\s+p50 {NUMBER} ms  p99 {NUMBER} ms  max .*\(target p99 < 1 ms: (met|NOT met)\)",
           0.0, 100.0, group=2)
    loops = re.findall(rf"ROS realtime loop, .*: (\d+) steps, latency p50 {NUMBER} ms p99 {NUMBER} ms .*"
                       r"\(target p99 < 5 ms, no misses: (?:met|NOT met)\)", out)
    assert len(loops) == 2, out  # idle, then the other core loaded
    for steps, _, p99 in loops:
        assert int(steps) >= 3 and 0.0 < float(p99) < 1000.0, loops


@pytest.mark.ros
def test_bench_pipeline(ros_domain):
    out = bench("bench_pipeline.py")
    # learn's summary: best and median validation RMSE beside the paper's 4.43e-3 / 1.02e-2
    figure(out, rf"^\| alpha \| {NUMBER} \| {NUMBER} \| 0.00443 \| 0.0102 \|", 1e-6, 10.0)
    assert "targets: model RMSE best/median vs 4.43e-3 / 1.02e-2" in out, out
    figure(out, r"^physical check: (\d+)/16 ok", 0, 16)
    figure(out, rf"^recording {NUMBER} s, learning {NUMBER} s, total {NUMBER} s", 0, 600, group=3)


def test_bench_sngp():
    out = bench("bench_sngp.py")
    figure(out, rf"^arm\s+{NUMBER} \(4.43e-03\) {NUMBER} \(1.02e-02\)", 1e-8, 10.0)
    figure(out, rf"^arm\s+{NUMBER} \(4.43e-03\) {NUMBER} \(1.02e-02\)", 1e-8, 10.0, group=2)


def test_bench_sngp_nguyen():
    out = bench("bench_sngp.py", "--nguyen")
    figure(out, r"in every seed: (\d+) of 2 \(target >= 2\)", 0, 2)
    figure(out, rf"^slowest fit {NUMBER} s of CPU \(target <= 20 s\)", 0.0, 120.0)


def test_bench_hopper(tmp_path, simulated_bag):
    bag = simulated_bag(tmp_path / "bag", "hopper", CONFIG / "protocol_hopper.yaml", 0)
    out = bench("bench_hopper.py", "--bag", str(bag), "--out", str(tmp_path / "out"))
    figure(out, r"^more reward than eq\. \(13\) from both starts: (\d+) of 1 seeds \(target: all\)", 0, 1)
    figure(out, rf"^median gain per start: \[.*?\] {NUMBER} %", -1e4, 1e4)


@pytest.mark.ros
def test_bench_swingup(ros_domain):
    out = bench("bench_swingup.py")
    best = figure(out, rf"^optimum \(DP on a 90 x 61 grid .*\): mean return {NUMBER} over 200 steps", -1e4, 0.0)
    assert best < 0  # a quadratic cost: every return is negative
    figure(out, rf"^return: median {NUMBER}x the optimum, worst {NUMBER}x \(target <= 1.25x\)", 0.5, 1e4)
    figure(out, r"^reached: 16 of 16 in (\d+) of 1 seeds, median \d+, worst \d+ \(target 16 of 16 in at least 9", 0, 1)
    # The tiny preset judges on both its model runs: the V check_top picks on the best model alone is run too.
    figure(out, r"^  check_top on the selected model alone, from the same runs: 16 of 16 in (\d+) of 1 seeds", 0, 1)
    assert re.search(r"^seed 0: \d+ of 16 reached, .*; check_top on the selected model alone: \d+ of 16", out, re.M)


@pytest.mark.ros
def test_bench_cartpole(ros_domain):
    out = bench("bench_cartpole.py")
    ref = figure(out, rf"^reference \(sampling MPC on the true model, horizon 20, 129 plans a step, .*\): mean return "
                      rf"{NUMBER} over 200 steps, (\d+) of 4 starts", -1e4, 0.0)
    assert ref > -500  # it swings up (hanging for 10 s is about -1970)
    figure(out, r"^reached: at least 3.8 of 4 in \d+ of 1 seeds, median (\d+), worst \d+ \(target: in every seed\)", 0, 4)
    figure(out, rf"^return: median {NUMBER}x the reference, worst {NUMBER}x \(target <= 1.25x\)", 0.1, 1e4)
    figure(out, r"^data: (\d+) samples \(target <= 1200\)", 1048, 1048)


def test_bench_online():
    out = bench("bench_online.py")
    figure(out, r"^batch 0: 396 samples, the excitation policy: (\d+)/16 starts", 0, 16)
    m = re.search(r"^16/16 (?:after (\d+) samples|not reached within (\d+) samples \(best (\d+)/16\)).*"
                  r"\(target: 16/16 within 1000 samples in all\)", out, re.MULTILINE)
    assert m, out
    assert 396 <= int(m.group(1) or m.group(2)) <= 450, m.group(0)


def test_bench_scaleout(tmp_path, simulated_bag):
    bag = simulated_bag(tmp_path / "bag", "arm", CONFIG / "protocol_arm.yaml", 0)
    out = bench("bench_scaleout.py", "--bag", str(bag), "--out", str(tmp_path / "out"))
    assert re.search(r"same bytes \(model.json, policy.json, value_functions.jsonl\) in all 2 runs: True", out), out
    figure(out, rf"^Dask overhead at 1 worker\(s\): {NUMBER} % \(target <= 5 %\)", -90.0, 1000.0)

