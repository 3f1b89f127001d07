"""The set-up commands (README, docs/howto/setup.md): setup.sh is idempotent, env.sh works in a fresh shell."""

import os
import subprocess
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def fresh_env():
    # A shell as a new user would have it: none of our variables.
    return {"PATH": "/usr/local/bin:/usr/bin:/bin", "HOME": os.environ.get("HOME", "/root")}


def test_setup_again_is_quick_and_changes_nothing():
    install = ROOT / "ros_ws" / "install"
    before = {p: p.stat().st_mtime_ns for p in install.rglob("*") if p.is_file()}
    t0 = time.monotonic()
    out = subprocess.run(
        [str(ROOT / "scripts" / "setup.sh")], env=fresh_env(), capture_output=True, text=True, check=True
    ).stdout
    elapsed = time.monotonic() - t0
    assert "dependencies up to date" in out and "workspace up to date" in out, out
    after = {p: p.stat().st_mtime_ns for p in install.rglob("*") if p.is_file()}
    assert after == before
    assert elapsed < 15.0


def test_env_sh_gives_ros_the_messages_and_the_nodes():
    script = (
        "set -e; source scripts/env.sh; "
        "python -c 'import rclpy, symrl_msgs.msg, symrl_msgs.srv, symrl_plants.dynamics; print(\"ok\")'; "
        "test -x ros_ws/install/symrl_plants/lib/symrl_plants/plant_sim; "
        "source scripts/env.sh; echo $PATH"
    )
    res = subprocess.run(["bash", "-c", script], cwd=ROOT, env=fresh_env(), capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    lines = res.stdout.splitlines()
    assert lines[0] == "ok"
    # Sourcing twice does not stack the paths.
    assert lines[1].split(":").count(str(ROOT / ".venv" / "bin")) == 1
