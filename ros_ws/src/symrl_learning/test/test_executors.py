"""The executor seam: the same bytes from one process, local workers, or a real Dask cluster.

The cluster is the real thing: a scheduler and two workers started as separate
processes with the ``dask`` command-line tools on localhost, and ``learn`` run
as a process against it.
"""

import os
import shutil
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

from symrl_learning.io.yamlfile import load_yaml_text
from symrl_learning.parallel.executor import worker_environment

pytestmark = pytest.mark.slow

CONFIG = Path(__file__).resolve().parents[1] / "config"
ARTIFACTS = ("model.json", "policy.json", "value_functions.jsonl")
DASK = shutil.which("dask") or str(Path(sys.executable).with_name("dask"))


# The arm's config with a preset whose model runs last a few seconds each (a worker can be killed
# while it computes one) and whose value iteration is tiny: the whole learn takes about 10 s.
FAULTS = {"model": {"n_epochs": 3, "n_runs": 4},
          "value": {"population_size": 100, "generations_per_iteration": 20, "n_runs": 4, "n_iterations": 4},
          "selection": {"horizon": 40}}


@pytest.fixture(scope="module")
def config(tmp_path_factory):
    doc = load_yaml_text((CONFIG / "learn_arm.yaml").read_text())
    doc["presets"]["faults"] = FAULTS
    path = tmp_path_factory.mktemp("config") / "learn_arm.yaml"
    path.write_text(yaml.safe_dump(doc))
    return path


def learn(bag, out, *engine, preset="tiny", log=None, config=CONFIG / "learn_arm.yaml"):
    cmd = [sys.executable, "-m", "symrl_learning.cli.learn", str(bag), "--config", str(config),
           "--preset", preset, "--out", str(out), *engine]
    if log is None:
        return subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    return subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, text=True)


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Cluster:
    """``dask scheduler`` and ``dask worker`` processes on localhost (no nanny: a killed worker stays dead)."""

    def __init__(self, tmp: Path, n_workers: int = 2):
        self.address = f"tcp://127.0.0.1:{free_port()}"
        port = self.address.rsplit(":", 1)[1]
        self.logs = tmp
        self.scheduler = self._start("scheduler", [DASK, "scheduler", "--host", "127.0.0.1", "--port", port,
                                                   "--no-dashboard", "--no-show"])
        # Started as docs/howto/dask-cluster.md says: with the settings --scheduler local:N gives its workers.
        self.workers = [self._start(f"worker{i}", [DASK, "worker", self.address, "--nthreads", "1", "--no-nanny",
                                                   "--no-dashboard", "--name", f"w{i}"], worker_environment())
                        for i in range(n_workers)]
        from distributed import Client

        with Client(self.address, timeout="30s") as client:
            client.wait_for_workers(n_workers, timeout=60)

    def _start(self, name, cmd, env=None):
        log = open(self.logs / f"{name}.log", "w")
        return subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, start_new_session=True,
                                env={**os.environ, **(env or {})})

    def stop(self):
        # Workers are killed, not asked: one may still be computing a discarded run (after the Ctrl-C test),
        # and a worker finishes its task before it exits (10 s of the suite). They hold nothing to keep.
        for proc in self.workers:
            if proc.poll() is None:
                proc.kill()
        for proc in [*self.workers, self.scheduler]:
            if proc.poll() is None:
                proc.terminate()
        for proc in [*self.workers, self.scheduler]:
            try:
                proc.wait(10)
            except subprocess.TimeoutExpired:
                proc.kill()


@pytest.fixture(scope="module")
def arm_bag(tmp_path_factory, simulated_bag):
    return simulated_bag(tmp_path_factory.mktemp("bag") / "arm", "arm", CONFIG / "protocol_arm.yaml", 0)


@pytest.fixture(scope="module")
def embedded(arm_bag, tmp_path_factory):
    """The reference: the tiny preset in one process."""
    out = tmp_path_factory.mktemp("embedded") / "out"
    res = learn(arm_bag, out, "--jobs", "1")
    assert res.returncode == 0, res.stderr[-3000:]
    return out


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    """A scheduler and two workers shared by the tests that leave them running."""
    c = Cluster(tmp_path_factory.mktemp("cluster"))
    yield c
    c.stop()


def same_bytes(a: Path, b: Path):
    for name in ARTIFACTS:
        assert (a / name).read_bytes() == (b / name).read_bytes(), name


def test_the_documented_worker_variables_are_what_dask_reads_as_the_worker_config():
    import dask.config

    from symrl_learning.parallel.executor import WORKER_CONFIG

    read = dask.config.collect(paths=[], env=worker_environment())
    for key, value in WORKER_CONFIG.items():
        assert dask.config.get(key, config=read) == value, key  # dask reads '_' and '-' as one


def worker_variables(client) -> set:
    names = ("MALLOC_TRIM_THRESHOLD_", "OMP_NUM_THREADS")
    return set(client.run(lambda: tuple(os.environ.get(n) for n in names)).values())  # one per worker


def test_workers_with_a_nanny_keep_glibc_s_own_malloc_thresholds(tmp_path):
    """The nanny's MALLOC_TRIM_THRESHOLD_ makes every large array a fresh mmap (executor.py: 22 % slower
    value iteration); local:N and a hand-started worker with the documented variables both go without it,
    and keep the nanny's one BLAS thread."""
    from symrl_learning.parallel.executor import DaskExecutor

    assert "MALLOC_TRIM_THRESHOLD_" not in os.environ  # else every worker would inherit it anyway
    ex = DaskExecutor("local:1")
    try:
        assert worker_variables(ex.client) == {(None, "1")}
    finally:
        ex.close()
    port = free_port()
    address = f"tcp://127.0.0.1:{port}"
    env = {**os.environ, **worker_environment()}
    procs = [subprocess.Popen([DASK, "scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard",
                               "--no-show"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)]
    try:
        procs.append(subprocess.Popen([DASK, "worker", address, "--nthreads", "1", "--no-dashboard"], env=env,
                                      stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        from distributed import Client

        with Client(address, timeout="30s") as client:
            client.wait_for_workers(1, timeout=60)
            assert worker_variables(client) == {(None, "1")}
    finally:
        for proc in reversed(procs):
            proc.terminate()
            proc.wait(20)


def test_local_workers_give_the_bytes_of_one_process(arm_bag, embedded, tmp_path):
    res = learn(arm_bag, tmp_path / "out", "--jobs", "2")
    assert res.returncode == 0, res.stderr[-3000:]
    same_bytes(embedded, tmp_path / "out")


def test_a_dask_cluster_gives_the_same_bytes(arm_bag, embedded, cluster, tmp_path):
    res = learn(arm_bag, tmp_path / "out", "--scheduler", cluster.address)
    assert res.returncode == 0, res.stderr[-3000:]
    same_bytes(embedded, tmp_path / "out")


def start_and_wait_for_the_model_runs(arm_bag, out, address, log_path, config, preset="faults"):
    log = open(log_path, "w")
    proc = learn(arm_bag, out, "--scheduler", address, preset=preset, log=log, config=config)
    deadline = time.monotonic() + 60
    while "model alpha" not in log_path.read_text() and time.monotonic() < deadline:
        time.sleep(0.1)
    time.sleep(1.0)  # both workers are fitting model runs now
    assert proc.poll() is None, log_path.read_text()  # mid-run
    return proc


def test_faults_a_killed_worker_costs_a_retry_a_lost_scheduler_a_clear_exit(arm_bag, config, tmp_path):
    """On a cluster of its own: one worker is killed mid-run, then the scheduler."""
    cluster = Cluster(tmp_path)
    try:
        proc = start_and_wait_for_the_model_runs(arm_bag, tmp_path / "out", cluster.address, tmp_path / "a.log",
                                                 config)
        cluster.workers[0].send_signal(signal.SIGKILL)
        assert proc.wait(timeout=600) == 0, (tmp_path / "a.log").read_text()[-3000:]
        assert cluster.workers[0].wait(5) == -signal.SIGKILL and cluster.workers[1].poll() is None
        assert "Remove worker" in (cluster.logs / "scheduler.log").read_text()  # the scheduler saw it go
        ref = tmp_path / "ref"
        res = learn(arm_bag, ref, "--jobs", "1", preset="faults", config=config)
        assert res.returncode == 0, res.stderr[-3000:]
        same_bytes(ref, tmp_path / "out")
        # Now the scheduler goes: learn ends with its own exit code and leaves nothing that looks finished.
        proc = start_and_wait_for_the_model_runs(arm_bag, tmp_path / "out2", cluster.address, tmp_path / "b.log",
                                                 config)
        cluster.scheduler.send_signal(signal.SIGKILL)
        rc = proc.wait(timeout=120)
        text = (tmp_path / "b.log").read_text()
        assert rc == 3, text[-3000:]
        assert "lost the Dask scheduler" in text and cluster.address in text
        assert not (tmp_path / "out2").exists() and (tmp_path / "out2.partial").exists()
    finally:
        cluster.stop()


def test_an_unreachable_scheduler_is_refused_at_once(arm_bag, tmp_path):
    t0 = time.monotonic()
    res = learn(arm_bag, tmp_path / "out", "--scheduler", f"tcp://127.0.0.1:{free_port()}")
    assert res.returncode == 3 and "cannot reach the Dask scheduler" in res.stderr
    assert time.monotonic() - t0 < 60
    assert not (tmp_path / "out").exists()


def test_ctrl_c_cancels_the_runs_on_the_cluster(arm_bag, cluster, config, tmp_path):
    from distributed import Client

    log_path = tmp_path / "learn.log"
    proc = start_and_wait_for_the_model_runs(arm_bag, tmp_path / "out", cluster.address, log_path, config,
                                             preset="demo")
    try:
        proc.send_signal(signal.SIGINT)
        t0 = time.monotonic()
        rc = proc.wait(timeout=60)
        stopped_in = time.monotonic() - t0
    finally:
        if proc.poll() is None:
            proc.kill()
    assert rc == 130 and stopped_in < 10, (rc, stopped_in, log_path.read_text()[-2000:])
    with Client(cluster.address, timeout="10s") as client:
        deadline = time.monotonic() + 10
        while client.run_on_scheduler(lambda dask_scheduler: len(dask_scheduler.tasks)) and time.monotonic() < deadline:
            time.sleep(0.2)
        assert client.run_on_scheduler(lambda dask_scheduler: len(dask_scheduler.tasks)) == 0


WORKER_TASKS = """
import sys
import numpy as np
from symrl_learning.core.model import SymbolicModel
from symrl_learning.io.learn_config import load_config
from symrl_learning.pipeline.value_search import _vi_run
from symrl_learning.sngp.model import SymbolicExpression
from symrl_learning.sngp.runs import _one_run
from symrl_learning.sngp.search import Search
from symrl_learning.sngp.expression import Var

cfg = load_config(sys.argv[1], "tiny")
cols = cfg.layout.columns
rng = np.random.default_rng(0)
X = rng.uniform(-1, 1, (200, len(cols)))
y = X[:, 0] * X[:, 1] + X[:, -1]
w = np.full(len(y), 1 / len(y))
run = _one_run((0, 5), Search(population_size=100, n_generations=40, epoch_length=20), cols, X, y, X, y, w, None,
               False, False)
assert np.isfinite(run.val_rmse)
lin = {"alpha[k]": 1.9, "alpha[k-1]": -0.9, "u[k]": 0.02}
model = SymbolicModel(cfg.layout, {"alpha": SymbolicExpression(tuple(Var(cols.index(c)) for c in lin),
                                                                tuple(lin.values()), 0.0, cols)})
xi = rng.uniform(-1, 1, (100, cfg.layout.n_regressors))
r, out, figures = _vi_run((0, 7), model, cfg, xi)
assert len(out) == cfg.value.n_iterations + 1
print("sklearn" in sys.modules, "pandas" in sys.modules)
"""


def test_the_workers_tasks_do_not_import_scikit_learn():
    """A model run and a value-iteration run, as a worker computes them, load neither scikit-learn
    nor pandas (86 MB of a worker's memory here: sngp/search.py)."""
    res = subprocess.run([sys.executable, "-c", WORKER_TASKS, str(CONFIG / "learn_arm.yaml")],
                         capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr[-3000:]
    assert res.stdout.split() == ["False", "False"], res.stdout
