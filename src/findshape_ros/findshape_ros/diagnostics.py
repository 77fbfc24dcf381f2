"""``/diagnostics`` for every node of the suite: one diagnostic_msgs/DiagnosticStatus a
second, OK / WARN / ERROR with a message and the node's key figures.

    self.diagnostics = Diagnostics(self, self._health)   # in a node's __init__

    def _health(self) -> tuple[int, str, dict]:
        return OK, "stepping", {"steps/s": 312.0, "episode": 4}

The status is named after the node's fully qualified name (``/fleet/sim``), so the three
nodes of a fleet and two fleets side by side stay apart in ``rqt_robot_monitor`` or
Foxglove; ``hardware_id`` is ``findshape_fleet``. ``/diagnostics`` is an absolute name (what
the diagnostic aggregator and the tools read), whatever the node's namespace. A report
function that raises gives an ERROR status naming the exception instead of stopping the
node.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

from .topics import DIAGNOSTICS, publisher

HARDWARE_ID = "findshape_fleet"
OK, WARN, ERROR, STALE = 0, 1, 2, 3
LEVEL_NAMES = {OK: "OK", WARN: "WARN", ERROR: "ERROR", STALE: "STALE"}


def _text(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return f"{value:.3g}" if abs(value) < 1000 else f"{value:.0f}"
    if value is None:
        return ""
    return str(value)


def diagnostic_status(
    name: str, level: int, message: str, values: Mapping[str, Any], hardware_id: str = HARDWARE_ID
):
    """A DiagnosticStatus from key figures: every value as text (floats to 3 digits, None
    as ''), in the dict's order."""
    from diagnostic_msgs.msg import DiagnosticStatus, KeyValue

    status = DiagnosticStatus()
    status.level = bytes([int(level)])
    status.name = name
    status.message = message
    status.hardware_id = hardware_id
    status.values = [KeyValue(key=str(k), value=_text(v)) for k, v in values.items()]
    return status


def diagnostic_array(statuses, stamp=None):
    from diagnostic_msgs.msg import DiagnosticArray

    msg = DiagnosticArray()
    if stamp is not None:
        msg.header.stamp = stamp
    msg.status = list(statuses)
    return msg


def status_to_dict(status) -> dict:
    """A DiagnosticStatus (rclpy or rosbags) -> {"name", "level", "message", "values"}."""
    level = status.level
    level = level[0] if isinstance(level, (bytes, bytearray)) else int(level)
    return {
        "name": status.name,
        "level": level,
        "message": status.message,
        "values": {kv.key: kv.value for kv in status.values},
    }


class Diagnostics:
    """Publishes ``report()`` -> (level, message, key figures) on ``/diagnostics`` every
    ``period`` seconds. ``stamp()`` gives the header stamp (default: the node's clock)."""

    def __init__(
        self,
        node,
        report: Callable[[], tuple[int, str, Mapping[str, Any]]],
        period: float = 1.0,
        stamp: Callable[[], Any] | None = None,
    ) -> None:
        self.node = node
        self.report = report
        self.name = node.get_fully_qualified_name()
        self.stamp = stamp or (lambda: node.get_clock().now().to_msg())
        self.published = 0
        self.pub = publisher(node, DIAGNOSTICS)
        self.timer = node.create_timer(period, self.publish)

    def publish(self) -> None:
        try:
            level, message, values = self.report()
        except Exception as e:  # a bug in a report must not stop the node
            level, message, values = ERROR, f"diagnostics failed: {type(e).__name__}: {e}", {}
        status = diagnostic_status(self.name, level, message, values)
        self.pub.publish(diagnostic_array([status], self.stamp()))
        self.published += 1


class Rate:
    """Events per second over the last report period: ``rate(count_now, now)``."""

    def __init__(self) -> None:
        self.count: int | None = None
        self.time = 0.0

    def __call__(self, count: int, now: float) -> float:
        if self.count is None or now <= self.time:
            self.count, self.time = count, now
            return 0.0
        rate = (count - self.count) / (now - self.time)
        self.count, self.time = count, now
        return max(0.0, rate)
