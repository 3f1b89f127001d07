"""learn: bags in, model.json and policy.json out (sections II-III of the paper).

    learn BAG [BAG ...] --config learn_arm.yaml --out DIR [--preset small] [--seed S]
          [--jobs N | --scheduler tcp://HOST:8786 | --scheduler local:N]
          [--method sngp|least_squares|sindy|operon | --compare sngp,least_squares,sindy]

Reads the Measurement topic of each bag, fits one SNGP process model per
output (n_r runs, best on validation), runs symbolic value iteration n_r
times, selects the V-function whose greedy policy collects the most reward on
the symbolic model, checks it on the physical model where the plant has one,
and writes model.json, policy.json, value_functions.jsonl and report/.
--method picks another process-model learner (learners/); --compare runs
the whole pipeline once per learner into DIR/<method>/ and writes
DIR/comparison.md (one-step and free-run error, fit time, size, the policy's
reward and starts reached).

Everything is written into DIR.partial and renamed to DIR at the end, so an
interrupted learn leaves nothing that looks finished; re-running starts over.
The runs are computed by local worker processes (--jobs N, the default: all
cores) or on a Dask cluster (--scheduler): the same seed and data give the
same artifacts, byte for byte, whatever the engine and the number of workers.
Exit status: 0 done, 2 bad input (config, bag, output), 3 the Dask scheduler
could not be reached or was lost (OUT.partial is left unfinished), 130 interrupted.
"""

from __future__ import annotations

import argparse
import logging
import os
import signal
import sys
import threading
from contextlib import contextmanager
from dataclasses import replace
from pathlib import Path

from symrl_learning.core.narx import NarxError
from symrl_learning.io.bags import BagError
from symrl_learning.io.jsonfile import ArtifactError
from symrl_learning.io.learn_config import ConfigError, load_config
from symrl_learning.learners import METHODS, BoundsError, LearnerUnavailable
from symrl_learning.parallel import ExecutorError, make_executor
from symrl_learning.pipeline.compare import compare, parse_methods
from symrl_learning.pipeline.learn import LearnError, learn
from symrl_learning.report.progress import log_to_stderr
from symrl_learning.report.summary import comparison_md, learn_summary


@contextmanager
def interrupt_on_signals():
    """SIGINT and SIGTERM stop learn the same way (KeyboardInterrupt: workers
    stopped, OUT.partial left unfinished), even when SIGINT came in ignored,
    as it does for a background job of a non-interactive shell."""

    def interrupt(signum, frame):
        raise KeyboardInterrupt(signal.Signals(signum).name)

    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = {s: signal.signal(s, interrupt) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for s, handler in old.items():
            signal.signal(s, handler)


def main(argv=None):
    ap = argparse.ArgumentParser(prog="learn", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("bags", nargs="+", help="rosbag2 MCAP bag directories")
    ap.add_argument("--config", required=True, help="symrl.learn/1 YAML (config/learn_*.yaml)")
    ap.add_argument("--out", required=True, help="output directory (must not exist)")
    ap.add_argument("--preset", help="a preset of the config (e.g. small); default: the paper's settings")
    engine = ap.add_mutually_exclusive_group()
    engine.add_argument("--jobs", type=int, default=os.cpu_count() or 1, help="worker processes (default: all cores)")
    engine.add_argument("--scheduler", help="Dask: tcp://HOST:PORT of a running scheduler, or local:N to start "
                                            "a LocalCluster of N worker processes for this run")
    ap.add_argument("--seed", type=int, help="overrides the config's seed")
    learner = ap.add_mutually_exclusive_group()
    learner.add_argument("--method", choices=METHODS, help="overrides the config's model.method")
    learner.add_argument("--compare", metavar="M1,M2,...", help="learn with each model learner (OUT/<method>/) "
                                                                 "and write OUT/comparison.md")
    args = ap.parse_args(argv)
    log_to_stderr("learn")
    try:
        cfg = load_config(args.config, args.preset)
        if args.seed is not None:
            cfg = replace(cfg, seed=args.seed)
        if args.method is not None:
            cfg = replace(cfg, model=replace(cfg.model, method=args.method))
        methods = parse_methods(args.compare) if args.compare else None
        with interrupt_on_signals(), make_executor(max(1, args.jobs), args.scheduler) as executor:
            link = getattr(executor, "dashboard_link", None)
            if link:
                logging.getLogger("symrl_learning.cli.learn").info(f"Dask dashboard: {link}")
            if methods:
                doc = compare(args.bags, cfg, methods, Path(args.out), executor)
            else:
                summary = learn(args.bags, cfg, Path(args.out), executor=executor)
    except (ConfigError, BagError, NarxError, LearnError, ArtifactError, LearnerUnavailable, BoundsError) as err:
        print(f"learn: error: {err}", file=sys.stderr)
        return 2
    except ExecutorError as err:
        print(f"learn: error: {err}; nothing finished was written", file=sys.stderr)
        return 3
    except KeyboardInterrupt:
        print("learn: interrupted; nothing finished was written", file=sys.stderr)
        return 130
    print(comparison_md(doc) if methods else learn_summary(summary))
    return 0


if __name__ == "__main__":
    sys.exit(main())
