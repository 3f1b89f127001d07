"""A service call that is made again when its answer does not come.

Why: a service can be listed (``wait_for_service`` true) before its request reader
has matched the client's writer; a request sent then is lost and its future never
completes (ros2/rclpy#1191, ros2/rclcpp#625). Seen here: an evaluation of the hopper
under load waited 90 s for the step 0 of a reset that never reached the plant, while
the plant ran on. Only calls that are safe to repeat belong here (a reset is: the
episode starts again at its step 0).
"""

from __future__ import annotations

from typing import Callable

ANSWER_S = 10.0  # a plant answers in milliseconds; 10 s without an answer is a lost call
TRIES = 3


class PatientCall:
    """Call ``client`` with ``request``; ``on_answer(response)`` once it is answered, or
    ``on_give_up(why)`` after ``tries`` calls of ``answer_s`` seconds each went unanswered.

    Works under any executor that serves ``node``'s timers and the client."""

    def __init__(self, node, client, request, on_answer: Callable, on_give_up: Callable[[str], None],
                 *, answer_s: float = ANSWER_S, tries: int = TRIES):
        self.node, self.client, self.request = node, client, request
        self.on_answer, self.on_give_up = on_answer, on_give_up
        self.answer_s, self.tries = answer_s, tries
        self.attempt = 0
        self.finished = False
        self.timer = node.create_timer(answer_s, self._on_timeout)
        self._send()

    def _send(self) -> None:
        self.attempt += 1
        self.future = self.client.call_async(self.request)
        self.future.add_done_callback(self._on_done)

    def _on_done(self, future) -> None:
        if self.finished or future is not self.future:
            return  # an earlier call we gave up on
        self._finish()
        self.on_answer(future.result())

    def _on_timeout(self) -> None:
        if self.finished:
            return
        self.client.remove_pending_request(self.future)
        if self.attempt >= self.tries:
            self._finish()
            self.on_give_up(f"{self.client.srv_name} answered none of {self.tries} calls "
                            f"within {self.answer_s:g} s each")
            return
        self.node.get_logger().warn(f"no answer from {self.client.srv_name} within {self.answer_s:g} s "
                                    f"(call {self.attempt} of {self.tries}); calling again")
        self._send()  # the timer keeps its period: this call gets answer_s too

    def cancel(self) -> None:
        """No more calls and no callbacks: the caller saw the call take effect another way."""
        if not self.finished:
            self.client.remove_pending_request(self.future)
            self._finish()

    def _finish(self) -> None:
        self.finished = True
        self.node.destroy_timer(self.timer)
