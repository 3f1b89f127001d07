"""What the stories (demo, rig, robot) share: their output folder, the learn step, the recorder and the
excitation node, the online learner beside a policy that explores, the optimum's line, and how a story
ends when one of its nodes dies or Ctrl-C comes."""

from __future__ import annotations

import argparse
import os
import sys
import time
from dataclasses import replace
from pathlib import Path

from ament_index_python.packages import get_package_share_directory

from symrl_common.processes import NodeDied, NodeGroup, executable, ros_args
from symrl_learning.core.optimal import GridOptimum
from symrl_learning.io.learn_config import load_config
from symrl_learning.pipeline.learn import learn
from symrl_learning.pipeline.online import read_history, running_policy
from symrl_learning.report.progress import log_to_stderr

STORY_ERRORS = (NodeDied, TimeoutError)


def say(msg: str) -> None:
    print(f"\n== {msg}", flush=True)


def note(prog: str, msg: str) -> None:
    """A progress line on stderr, ``[prog] msg``."""
    print(f"[{prog}] {msg}", file=sys.stderr, flush=True)


def add_learn_args(ap: argparse.ArgumentParser, config: str) -> None:
    """--preset (of ``config``; 'paper': its own settings), --seed and --jobs, as rig and robot take them."""
    ap.add_argument("--preset", default="demo", help=f"preset of {config} ('paper': its own settings)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--jobs", type=int, default=os.cpu_count() or 1)


def config_dir() -> Path:
    """symrl_learning's installed config folder (protocols and learn configs)."""
    return Path(get_package_share_directory("symrl_learning")) / "config"


def runs_dir() -> Path:
    """Where a story writes by default: runs/ of the checkout (SYMRL_ROOT, set by scripts/env.sh), else of the
    working directory."""
    return Path(os.environ.get("SYMRL_ROOT") or os.getcwd()) / "runs"


def new_out(out: str | None, kind: str, prog: str) -> Path | None:
    """The story's output folder, made: ``out``, or runs/<kind>-<time>. None (and a line why) when it exists."""
    path = Path(out or runs_dir() / time.strftime(f"{kind}-%Y%m%d-%H%M%S")).resolve()
    if path.exists():
        print(f"{prog}: {path} exists; choose another --out", file=sys.stderr)
        return None
    path.mkdir(parents=True)
    return path


def guarded(prog: str, run, lead: str = "") -> int:
    """run()'s exit status; a node that died or timed out: 1, Ctrl-C: 130 (every node is stopped by then)."""
    try:
        return run()
    except KeyboardInterrupt:
        print(f"{lead}{prog}: interrupted; every node was stopped", file=sys.stderr)
        return 130
    except STORY_ERRORS as err:
        print(f"{lead}{prog}: error: {err}", file=sys.stderr)
        return 1


def learn_from(bags: list[Path], config: Path, preset: str | None, seed: int, out: Path, jobs: int):
    """(the config, learn's summary): the learn config at ``preset`` (None: its own settings) with ``seed``,
    learnt from ``bags`` into ``out``."""
    cfg = replace(load_config(config, preset), seed=seed)
    log_to_stderr("learn")  # learn's progress lines, as the learn command shows them
    return cfg, learn(bags, cfg, out, jobs)


def start_recorder(group: NodeGroup, bag: Path, plant: str, protocol_name: str):
    return group.start("recorder", [executable("symrl_learning", "recorder"),
                                    *ros_args(output=str(bag), custom_data=[f"plant={plant}",
                                                                            f"protocol={protocol_name}"])])


def run_excitation(group: NodeGroup, protocol: Path, seed: int, timeout_s: float) -> None:
    """The excitation node (realtime) through the protocol, to its end."""
    exc = group.start("excitation", [executable("symrl_learning", "excitation"),
                                     *ros_args(protocol=str(protocol), mode="realtime", seed=seed, timeout=10.0)],
                      expect_exit=True)
    rc = group.wait(exc, timeout_s=timeout_s)
    if rc != 0:
        raise NodeDied(f"excitation failed with status {rc}:\n{group.tail(exc)}")


def start_online_learner(group: NodeGroup, **params):
    """The online learner node with these parameters; it exits after its last batch."""
    return group.start("online", [executable("symrl_learning", "online"), *ros_args(**params)], expect_exit=True)


def start_explorer(group: NodeGroup, name: str, policy: Path, plant: str, exploration: float = 0.1):
    """The policy node on ``policy`` with ``exploration`` of random actions (the online learner's data)."""
    return group.start(name, [executable("symrl_learning", "policy"),
                              *ros_args(policy=str(policy), plant=plant, exploration=exploration)])


def online_outcome(history_dir: Path, policy: Path) -> tuple[list, Path]:
    """(the online learner's history, the policy running at its end) from its folder."""
    history = read_history(history_dir / "online.jsonl")
    return history, running_policy(history, policy)


def optimum_line(plant, cfg, starts, steps: int, mean: float, where: str, wait: int = 0) -> str:
    """A mean return beside the task's optimum from ``starts`` over ``steps``: dynamic programming on ``plant``'s
    true state with the config's actions and reward (core/optimal.py), the first ``wait`` inputs the safe one."""
    best = GridOptimum(plant, cfg.reward, cfg.actions, steps).runs(starts, wait).mean_return
    return f"mean return {mean:.2f}; the optimum (dynamic programming on {where}) {best:.2f}: {mean / best:.2f}x it"
