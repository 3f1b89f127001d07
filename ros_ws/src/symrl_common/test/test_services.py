"""PatientCall against real rclpy nodes: a call lost because the service came late is made again."""

import time

import pytest
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from symrl_msgs.srv import Reset

from symrl_common.services import PatientCall

pytestmark = pytest.mark.ros


class Server(Node):
    def __init__(self, context):
        super().__init__("reset_server", context=context)
        self.requests = []
        self.create_service(Reset, "reset", self.on_reset)

    def on_reset(self, request, response):
        self.requests.append(list(request.state))
        response.success = True
        response.message = "ok"
        return response


def client_graph(context, service):
    """A node with a Reset client of ``service``, on an executor of its own."""
    node = Node("client", context=context)
    client = node.create_client(Reset, service)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    return node, client, executor


def test_a_call_sent_before_the_service_exists_is_made_again(rclpy_context, spin_until):
    client_node, client, executor = client_graph(rclpy_context, "reset")
    outcome = {}
    call = PatientCall(client_node, client, Reset.Request(state=[1.0, 2.0]),
                       lambda res: outcome.update(res=res), lambda why: outcome.update(why=why),
                       answer_s=1.0, tries=5)
    # Nobody serves the first call: it is lost, as when a service is listed before it matched.
    assert not spin_until(executor, lambda: outcome, 0.5)
    server = Server(rclpy_context)
    executor.add_node(server)
    assert spin_until(executor, lambda: outcome, 10.0)
    assert outcome["res"].success and call.attempt >= 2
    assert server.requests and all(r == [1.0, 2.0] for r in server.requests)
    # Answered: no further calls, and the timer is gone.
    n = len(server.requests)
    spin_until(executor, lambda: False, 1.5)
    assert len(server.requests) == n and call.timer not in client_node.timers
    executor.shutdown()


def test_unanswered_calls_give_up_with_the_service_name(rclpy_context, spin_until):
    node, client, executor = client_graph(rclpy_context, "nobody/reset")
    outcome = {}
    t0 = time.monotonic()
    PatientCall(node, client, Reset.Request(), lambda res: outcome.update(res=res),
                lambda why: outcome.update(why=why), answer_s=0.3, tries=3)
    assert spin_until(executor, lambda: outcome, 5.0)
    assert "res" not in outcome
    assert "nobody/reset" in outcome["why"] and "3 calls" in outcome["why"]
    assert time.monotonic() - t0 >= 0.9  # three calls of 0.3 s each
    executor.shutdown()
