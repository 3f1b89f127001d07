"""The ``param`` command on a policy node started from a params file (``--params-file``).

One graph for the module: the installed policy node, started from a copy of its shipped
params file with some values changed, and a rig node in this process that sends it
measurements and hears its commands. What is asserted is behaviour: the file's values are
the node's (``param dump``; the safe input it sends), ``param set /policy refine true`` turns
the very next command from the action set into a refined input, and the sets a node must
refuse (a read-only parameter, a value out of range) are refused with their reasons and a
non-zero exit, the value unchanged.
"""

import subprocess
from pathlib import Path

import numpy as np
import pytest
import yaml
from ament_index_python.packages import get_package_share_directory
from rclpy.node import Node
from symrl_msgs.msg import Command, Measurement

from symrl_common.param_cli import main as param
from symrl_common.processes import NodeGroup, executable
from symrl_common.qos import COMMAND_QOS, MEASUREMENT_PUB_QOS
from symrl_learning.core.policy import decide
from symrl_learning.core.window import RegressorWindow
from symrl_learning.io.policy_file import load_policy

pytestmark = pytest.mark.ros

POLICY = Path(__file__).resolve().parents[1] / "ros_ws/src/symrl_learning/test/data/limit_cycle/current.json"
# Where refine shows: at rest at alpha = 1.0 with 2 V applied the action set's best is 2 V, the
# refined input about 2.43 V (the pure engine's figures, computed below).
ALPHA, U_APPLIED = 1.0, 2.0
CHANGED = dict(policy=str(POLICY), plant="arm", safe_input=0.25, diagnostics_period=0.5, exploration_seed=3)


class Rig(Node):
    def __init__(self, context):
        super().__init__("rig", context=context)
        self.pub = self.create_publisher(Measurement, "measurement", MEASUREMENT_PUB_QOS)
        self.cmds = []
        self.create_subscription(Command, "command", self.cmds.append, COMMAND_QOS)


@pytest.fixture(scope="module")
def graph(ros_domain_module, tmp_path_factory):
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor

    tmp = tmp_path_factory.mktemp("param")
    shipped = Path(get_package_share_directory("symrl_learning")) / "config" / "policy.params.yaml"
    doc = yaml.safe_load(shipped.read_text())
    doc["/**"]["ros__parameters"].update(CHANGED)
    params_file = tmp / "policy.params.yaml"
    params_file.write_text(yaml.safe_dump(doc))

    context = Context()
    rclpy.init(context=context, domain_id=ros_domain_module)
    with NodeGroup(tmp / "logs") as group:
        node = group.start("policy", [executable("symrl_learning", "policy"), "--ros-args",
                                      "--params-file", str(params_file)])
        rig = Rig(context)
        ex = SingleThreadedExecutor(context=context)
        ex.add_node(rig)

        def spin_until(predicate, timeout_s):
            import time

            deadline = time.monotonic() + timeout_s
            while time.monotonic() < deadline and not predicate():
                group.check()
                ex.spin_once(timeout_sec=0.02)
            assert predicate(), group.tail(node)

        spin_until(lambda: rig.pub.get_subscription_count() > 0 and rig.count_publishers("command") > 0, 15)

        def step(k):
            n = len(rig.cmds)
            rig.pub.publish(Measurement(step=k, names=["alpha"], y=[ALPHA], u_applied=U_APPLIED))
            spin_until(lambda: len(rig.cmds) > n, 5)
            return rig.cmds[-1]

        yield doc["/**"]["ros__parameters"], step, executable("symrl_common", "param")
        ex.shutdown()
    rclpy.try_shutdown(context=context)


def expected(refine: bool) -> float:
    """The pure engine's command after two measurements at (ALPHA, U_APPLIED)."""
    loaded = load_policy(POLICY)
    window = RegressorWindow.for_policy(loaded.policy, start_at_rest=False)
    for k in (0, 1):
        window.push(k, np.array([ALPHA]), U_APPLIED)
    return float(decide(loaded.policy, window, 0.0, refine).u[0])


def run_param(capsys, *words):
    rc = param(["--timeout", "10", *words])
    out = capsys.readouterr()
    return rc, out.out, out.err


def test_the_node_runs_with_the_params_files_values(graph, capsys):
    given, step, _ = graph
    rc, out, _ = run_param(capsys, "dump", "/policy")
    assert rc == 0
    dumped = yaml.safe_load(out)["/policy"]["ros__parameters"]
    # The file names every parameter the node declares; rclpy declares these two itself.
    assert set(dumped) == set(given) | {"use_sim_time", "start_type_description_service"}
    assert {k: dumped[k] for k in given} == given
    assert step(0).u == CHANGED["safe_input"]  # the window is not full yet: the file's safe input


def test_param_set_refine_takes_effect_on_the_next_step(graph):
    _, step, param_exe = graph
    actions = load_policy(POLICY).policy.actions
    step(0)
    before = step(1)
    assert before.u == expected(False) == 2.0 and before.u in actions
    res = subprocess.run([param_exe, "set", "/policy", "refine", "true"], capture_output=True, text=True, timeout=30)
    assert (res.returncode, res.stdout.strip()) == (0, "Set parameter successful"), res.stderr
    after = step(2)  # the same measurement: now refined between the actions
    assert after.u == pytest.approx(expected(True)) and after.u not in actions and 2.0 < after.u < 3.0


def test_a_read_only_parameter_is_refused_with_its_reason(graph, capsys):
    rc, out, err = run_param(capsys, "set", "/policy", "plant", "hopper")
    assert rc == 1 and "Set parameter successful" not in out
    assert "Setting parameter failed" in err and "read-only" in err and "restart the node to change it" in err, err
    rc, out, _ = run_param(capsys, "describe", "/policy", "plant")
    assert rc == 0 and "Read only: true" in out and "restart the node to change it" in out
    assert run_param(capsys, "get", "/policy", "plant")[:2] == (0, "String value is: arm\n")


def test_a_value_out_of_range_is_refused_with_its_reason(graph, capsys):
    rc, _, err = run_param(capsys, "set", "/policy", "exploration", "2.0")
    assert rc == 1 and "Setting parameter failed" in err and "exploration" in err, err
    assert run_param(capsys, "get", "/policy", "exploration")[:2] == (0, "Double value is: 0.0\n")


def test_a_node_that_is_not_there_exits_2(graph, capsys):
    rc, _, err = run_param(capsys, "--timeout", "0.5", "list", "/no_such_node")
    assert rc == 2 and "/no_such_node not found" in err
