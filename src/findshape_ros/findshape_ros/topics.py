"""The suite's topics, declared once: name, message type, QoS, who publishes and who reads
them, per agent or not, recorded or not, and why.

Everything else comes from this table: the nodes' publishers and subscriptions
(``publisher``, ``subscription``), the recorder's topic list (``recorded``), fleet.py's
readiness check (``readiness``) and the topic table of docs/ros.md (``markdown``; a test
holds the page to it, and ``python -m findshape_ros.topics --update docs/ros.md`` rewrites
it). QoS profiles are built in one place, ``Qos.profile``.

Names are relative, so one suite lives under whatever namespace its nodes start in
(``fleet.py`` uses ``/fleet``); a per-agent name holds ``<i>`` (``agent_<i>/observation``).
``/clock`` and ``/diagnostics`` are absolute: that is where ``use_sim_time`` and the
diagnostic tools look, whatever the namespace.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

DEFAULT_NAMESPACE = "/fleet"
FRAME_ID = "map"  # the one frame of map, markers and render (findshape_ros.viz)
AGENT = "<i>"  # the agent number in a per-agent name
STATUS_QUEUE = 20  # a status subscriber's queue: a few statuses may wait to be read
# the suite's services and action (relative, like the topics)
RESET_SERVICE = "reset"
STOP_SERVICE = "stop"
COLLECT_ACTION = "collect"


@dataclass(frozen=True)
class Qos:
    """Reliability, durability and depth of a keep-last history; the rest is rclpy's default."""

    reliable: bool
    latched: bool  # transient_local: a late subscriber gets the last ``depth`` messages
    depth: int
    label: str = ""  # the name of a standard profile, e.g. "sensor data"

    def profile(self, depth: int | None = None):
        """The rclpy ``QoSProfile`` (``depth`` overrides the queue depth, e.g. a recorder's)."""
        from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

        R, D = ReliabilityPolicy, DurabilityPolicy
        return QoSProfile(
            history=HistoryPolicy.KEEP_LAST,
            depth=self.depth if depth is None else int(depth),
            reliability=R.RELIABLE if self.reliable else R.BEST_EFFORT,
            durability=D.TRANSIENT_LOCAL if self.latched else D.VOLATILE,
        )

    def __str__(self) -> str:
        text = (
            f"{'reliable' if self.reliable else 'best effort'}, "
            f"{'transient_local' if self.latched else 'volatile'}, keep last {self.depth}"
        )
        return f"{self.label}: {text}" if self.label else text


@dataclass(frozen=True)
class Topic:
    """One topic of the suite. ``publishers`` and ``subscribers`` name fleet.py's nodes
    (``sim``, ``language``, ``policy``, ``collect``) or others (``user``, ``viewers``);
    ``ready`` lists the endpoints that show a node is up: ``pub`` (the first publisher's),
    ``sub`` (the first subscriber's)."""

    name: str
    type: str  # e.g. std_msgs/msg/String
    qos: Qos
    publishers: tuple[str, ...]
    subscribers: tuple[str, ...]
    holds: str = ""  # what a message holds, in words
    why: str = ""  # why this QoS
    note: str = ""  # said after who publishes and reads it
    recorded: bool = True  # in the recorder's topic list
    ready: tuple[str, ...] = ()

    @property
    def per_agent(self) -> bool:
        return AGENT in self.name

    @property
    def absolute(self) -> bool:
        return self.name.startswith("/")

    def for_agent(self, agent: int) -> str:
        """``OBSERVATION.for_agent(2) -> "agent_2/observation"``."""
        if not self.per_agent:
            raise ValueError(f"{self.name} is not a per-agent topic")
        return self.name.replace(AGENT, str(int(agent)))

    def names(self, num_agents: int) -> list[str]:
        """The topic's names in a suite of ``num_agents``."""
        if not self.per_agent:
            return [self.name]
        return [self.for_agent(i) for i in range(num_agents)]

    def profile(self, depth: int | None = None):
        return self.qos.profile(depth)

    def msg_class(self) -> type:
        return message_class(self.type)


def message_class(msgtype: str) -> type:
    """``"std_msgs/msg/String"`` -> the rclpy message class."""
    pkg, kind, name = msgtype.split("/")
    return getattr(importlib.import_module(f"{pkg}.{kind}"), name)


RELIABLE_10 = Qos(True, False, 10)
LATCHED_1 = Qos(True, True, 1)
DEEP = Qos(True, False, 1000)
SENSOR_DATA = Qos(False, False, 5, "sensor data")  # rclpy's qos_profile_sensor_data

INSTRUCTION = Topic(
    "instruction", "std_msgs/msg/String", RELIABLE_10, ("user", "collect"), ("language",),
    holds="the instruction text",
    why="volatile, so that `ros2 topic pub` (reliable, volatile, depth 10) matches, and an old "
    "instruction is never replayed to a node that starts later",
    note="the only reader of text; the sim publishes its `instruction` parameter there once",
    ready=("sub",),
)  # fmt: skip
READING = Topic(
    "reading", "std_msgs/msg/String", LATCHED_1, ("language",), ("sim", "policy", "collect"),
    holds="one JSON reading (below)",
    why="transient_local, depth 1: the current task's reading (never a refusal), so a node "
    "(re)started later catches up without anyone repeating the instruction",
)  # fmt: skip
REFUSED = Topic(
    "refused", "std_msgs/msg/String", RELIABLE_10, ("language",), ("sim", "collect", "user"),
    holds="one JSON reading with `refused: true`",
    why="volatile, depth 10: every refused instruction, as it happens",
)  # fmt: skip
GATING = Topic(
    "gating", "std_msgs/msg/Float32MultiArray", LATCHED_1, ("language",), ("policy",),
    holds="dims `stamp/<reading id>`, `shape` (2), `color` (4)",
    why="transient_local, depth 1: a policy that starts late gets the current gate at once",
    ready=("pub",),
)  # fmt: skip
OBSERVATION = Topic(
    f"agent_{AGENT}/observation", "std_msgs/msg/UInt8MultiArray", DEEP, ("sim",), ("policy",),
    holds="dims `stamp/…`, `row`, `col`, `channel`",
    why="volatile, so a policy (re)started mid-episode is not fed stale steps (in lockstep "
    "the sim re-publishes the current observation to agents that have not answered, every "
    "`republish_period`, so a late joiner gets it within a second); depth 1000 so that a slow "
    "reader (a recorder on a loaded machine) loses nothing while the sim steps on: a "
    "recorder starved of CPU lost observations with depth 10, and under two busy loops still "
    "with depth 100 (a stall of a quarter of a second at 400 steps/s)",
    ready=("pub", "sub"),
)  # fmt: skip
ACTION = Topic(
    f"agent_{AGENT}/action", "std_msgs/msg/String", DEEP, ("policy",), ("sim",),
    holds='`"<action>[@<episode>/<step>]"`',
    why="volatile, depth 1000, as observations: a slow recorder must lose nothing",
    ready=("pub",),
)  # fmt: skip
STATUS = Topic(
    "status", "std_msgs/msg/String", LATCHED_1, ("sim",), ("user", "policy", "language", "collect"),
    holds="one JSON object (below)",
    why="transient_local, depth 1: a monitor that starts late gets the current status at "
    f"once; fleet.py, the tools and the collect node subscribe with depth {STATUS_QUEUE}, the "
    "language node with 200, to keep a few queued",
    ready=("pub",),
)  # fmt: skip
RENDER = Topic(
    "render", "sensor_msgs/msg/Image", SENSOR_DATA, ("sim",), ("viewers",),
    holds="`rgb8`, frame `map`",
)  # fmt: skip
MAP = Topic(
    "map", "nav_msgs/msg/OccupancyGrid", LATCHED_1, ("sim",), ("viewers",),
    holds="frame `map`: walls 100, every other cell 0",
    why="transient_local, depth 1 (what map servers offer): a viewer that starts later gets the "
    "current episode's walls at once",
    note="at each episode start",
)  # fmt: skip
MARKERS = Topic(
    "markers", "visualization_msgs/msg/MarkerArray", LATCHED_1, ("sim",), ("viewers",),
    holds="frame `map` (below)",
    why="transient_local, depth 1: each message is the whole scene (it starts with a "
    "DELETEALL), so a late viewer gets the current one at once",
    note="at most `markers_hz`, 10/s",
)  # fmt: skip
CLOCK = Topic(
    "/clock", "rosgraph_msgs/msg/Clock", RELIABLE_10, ("sim",),
    ("nodes with `use_sim_time:=true`",),
    holds="sim time",
    why="reliable, volatile, depth 10: matches rclpy's and rclcpp's /clock subscriptions (best "
    "effort, depth 1) and reliable ones such as a recorder's",
)  # fmt: skip
DIAGNOSTICS = Topic(
    "/diagnostics", "diagnostic_msgs/msg/DiagnosticArray", RELIABLE_10, ("every node",),
    ("monitors",),
    holds="each node's health",
    why="reliable, volatile, depth 10: what diagnostic_updater offers",
    note="1/s",
)  # fmt: skip
STATUS_TYPED = Topic(
    "status_typed", "findshape_interfaces/msg/FleetStatus", LATCHED_1, ("collect",),
    ("user", "plotting tools"),
    holds="the status, typed",
    why="as `status`",
)  # fmt: skip

TOPICS: tuple[Topic, ...] = (
    INSTRUCTION, READING, REFUSED, GATING, OBSERVATION, ACTION, STATUS, RENDER, MAP, MARKERS,
    CLOCK, DIAGNOSTICS, STATUS_TYPED,
)  # fmt: skip


def qualify(namespace: str, topic: str) -> str:
    """``qualify("/fleet", "status") -> "/fleet/status"``; an empty namespace gives
    ``/status``; an absolute name stays as it is."""
    if topic.startswith("/"):
        return topic
    ns = "/" + namespace.strip("/") if namespace.strip("/") else ""
    return f"{ns}/{topic}"


# ----------------------------------------------------------------------------- endpoints
def publisher(node, topic: Topic, agent: int | None = None, **kwargs: Any):
    """``node.create_publisher`` for ``topic`` (agent ``agent`` of a per-agent one)."""
    return node.create_publisher(
        topic.msg_class(), _endpoint_name(topic, agent), topic.profile(), **kwargs
    )


def subscription(
    node,
    topic: Topic,
    callback: Callable,
    agent: int | None = None,
    depth: int | None = None,
    **kwargs: Any,
):
    """``node.create_subscription`` for ``topic``; ``depth`` overrides the queue depth and
    ``kwargs`` go to rclpy (``raw=True``, ``callback_group``)."""
    return node.create_subscription(
        topic.msg_class(), _endpoint_name(topic, agent), callback, topic.profile(depth), **kwargs
    )


def _endpoint_name(topic: Topic, agent: int | None) -> str:
    if topic.per_agent and agent is None:
        raise ValueError(f"{topic.name} is per agent: name the agent")
    return topic.name if agent is None else topic.for_agent(agent)


# ----------------------------------------------------------------------------- derived lists
def recorded(num_agents: int) -> list[tuple[str, Topic]]:
    """(name, topic) of every topic the recorder subscribes for a suite of ``num_agents``."""
    return [(name, t) for t in TOPICS if t.recorded for name in t.names(num_agents)]


def readiness(nodes: Iterable[str], num_agents: int) -> list[tuple[str, str, str]]:
    """(node, ``pub`` or ``sub``, topic name): the endpoints that show each of ``nodes`` is
    up, from each topic's ``ready``."""
    wanted = set(nodes)
    signs = []
    for t in TOPICS:
        for kind in t.ready:
            node = (t.publishers if kind == "pub" else t.subscribers)[0]
            if node in wanted:
                signs += [(node, kind, name) for name in t.names(num_agents)]
    return signs


# ----------------------------------------------------------------------------- docs
DOC_BEGIN = (
    "<!-- topics: generated from findshape_ros/topics.py by "
    "`python -m findshape_ros.topics --update docs/ros.md`; edit the table there -->"
)
DOC_END = "<!-- end of topics -->"


def markdown() -> str:
    """The topic table of docs/ros.md, with why each QoS is what it is."""
    rows = [
        "| topic (relative) | type | QoS | from → to | recorded |",
        "|---|---|---|---|---|",
    ]
    for t in TOPICS:
        name = f"`{t.name}` (absolute)" if t.absolute else f"`{t.name}`"
        kind = f"`{t.type}`" + (f": {t.holds}" if t.holds else "")
        flow = f"{', '.join(t.publishers)} → {', '.join(t.subscribers)}"
        flow += f" ({t.note})" if t.note else ""
        rows.append(f"| {name} | {kind} | {t.qos} | {flow} | {'yes' if t.recorded else 'no'} |")
    rows += ["", "Why these QoS:", ""]
    rows += [f"- `{t.name}`: {t.why}." for t in TOPICS if t.why]
    return "\n".join(rows) + "\n"


def with_table(text: str) -> str:
    """``text`` (a page holding ``DOC_BEGIN`` ... ``DOC_END``) with the current table."""
    head, sep, rest = text.partition(DOC_BEGIN)
    _, sep2, tail = rest.partition(DOC_END)
    if not (sep and sep2):
        raise ValueError(f"the page has no {DOC_BEGIN!r} ... {DOC_END!r} block")
    return f"{head}{DOC_BEGIN}\n\n{markdown()}\n{DOC_END}{tail}"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m findshape_ros.topics", description="Print the suite's topic table."
    )
    parser.add_argument("--update", metavar="PAGE", help="rewrite the table in PAGE instead")
    args = parser.parse_args(argv)
    if args.update is None:
        sys.stdout.write(markdown())
        return 0
    page = Path(args.update)
    text = page.read_text()
    new = with_table(text)
    if new != text:
        page.write_text(new)
        print(f"{page}: topic table updated")
    return 0


if __name__ == "__main__":
    sys.exit(main())
