"""A small client node: sends instructions and watches a suite's status, actions and
observations. The CLI tools, the entry script and the tests all use it."""

from __future__ import annotations

import time
from collections import Counter, deque
from collections.abc import Callable
from typing import Any

from rclpy.node import Node
from std_msgs.msg import String, UInt8MultiArray

from .. import ros_common as rc
from ..topics import (
    ACTION,
    INSTRUCTION,
    OBSERVATION,
    STATUS,
    STATUS_QUEUE,
    publisher,
    subscription,
)


class FleetClient(Node):
    """Publishes ``instruction``; subscribes ``status`` and, on request, every agent's
    ``action`` and ``observation``. Spin it (or call ``wait_for``) to fill its fields."""

    def __init__(
        self,
        num_agents: int = 0,
        watch_actions: bool = False,
        watch_observations: bool = False,
        node_name: str = "fleet_client",
        history: int = 2000,
        **kwargs: Any,
    ) -> None:
        super().__init__(node_name, **kwargs)
        self.instruction_pub = publisher(self, INSTRUCTION)
        self.status: dict | None = None
        self.statuses: deque[dict] = deque(maxlen=history)
        self.status_count = 0
        self.bad_statuses = 0  # messages on the status topic that were no status
        self.rlog = rc.RateLimitedLog(self.get_logger(), period=2.0)
        self.actions: dict[int, deque[str]] = {}
        self.action_counts: Counter[int] = Counter()
        self.observations: dict[int, rc.Stamp | None] = {}
        self.observation_counts: Counter[int] = Counter()
        self.on_status: Callable[[dict], None] | None = None
        subscription(self, STATUS, self._on_status, depth=STATUS_QUEUE)
        for i in range(num_agents):
            if watch_actions:
                self.actions[i] = deque(maxlen=history)
                subscription(self, ACTION, lambda m, i=i: self._on_action(i, m), i)
            if watch_observations:
                subscription(self, OBSERVATION, lambda m, i=i: self._on_obs(i, m), i)

    # ------------------------------------------------------------------ callbacks
    def _on_status(self, msg: String) -> None:
        """Keep a status that is what the sim publishes; anything else on the topic (another
        publisher, a hand-typed ``ros2 topic pub``) is logged, rate-limited, and dropped."""
        try:
            status = rc.parse_status(msg.data)
        except rc.StatusError as e:
            self.bad_statuses += 1
            self.rlog.warn(
                "status",
                f"malformed status on {self.resolve_topic_name(STATUS.name)} ignored: {e}",
            )
            return
        self.status = status
        self.statuses.append(status)
        self.status_count += 1
        if self.on_status is not None:
            try:
                self.on_status(status)
            except Exception as e:  # a watcher's bug must not end the spin
                self.rlog.error("on_status", f"status handler failed: {type(e).__name__}: {e}")

    def _on_action(self, agent: int, msg: String) -> None:
        self.actions[agent].append(msg.data)
        self.action_counts[agent] += 1

    def _on_obs(self, agent: int, msg: UInt8MultiArray) -> None:
        try:
            _, stamp = rc.msg_to_obs(msg)
        except rc.LayoutError:
            return
        self.observations[agent] = stamp
        self.observation_counts[agent] += 1

    # ------------------------------------------------------------------ actions
    def send_instruction(self, text: str) -> None:
        self.instruction_pub.publish(String(data=text))

    def spin_for(self, seconds: float, executor=None) -> None:
        self.wait_for(lambda: False, seconds, executor)

    def wait_for(self, predicate: Callable[[], Any], timeout: float, executor=None) -> Any:
        """Spin until ``predicate()`` is truthy (returns its value) or ``timeout`` s pass
        (returns the last falsy value)."""
        import rclpy

        end = time.monotonic() + timeout
        value = predicate()
        while not value and time.monotonic() < end:
            if executor is None:
                rclpy.spin_once(self, timeout_sec=0.02)
            else:
                executor.spin_once(timeout_sec=0.02)
            value = predicate()
        return value

    def wait_for_subscribers(self, count: int = 1, timeout: float = 10.0, executor=None) -> bool:
        """Wait until ``count`` subscriptions matched this client's instruction publisher."""
        return bool(
            self.wait_for(
                lambda: self.instruction_pub.get_subscription_count() >= count, timeout, executor
            )
        )
