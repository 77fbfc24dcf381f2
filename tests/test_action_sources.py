"""The sim's ``accept_actions_from``: actions from any other node move nothing and are
reported at most once per second, naming the publisher's node; the allowed node drives it.
The publisher is told by its GID (``findshape_ros.action_sources``)."""

from __future__ import annotations

import itertools
import re
import signal
import time
from types import SimpleNamespace

import pytest
from rclpy.node import Node
from rosfleet_util import (
    ScriptedPolicy,
    assert_clean_exit,
    fresh_namespace,
    local_language,
    ros_context,
    spin_until,
    start_sim,
)
from std_msgs.msg import String

from findshape_ros.action_sources import ActionSources, Source, parse_allowed
from findshape_ros.tools.client import FleetClient
from findshape_ros.topics import ACTION

AGENTS = 2


@pytest.fixture(scope="module", autouse=True)
def _ros():
    yield from ros_context()


def _refused_lines(out: str, who: str) -> list[float]:
    """The times (rcutils' stamps) of the sim's log lines that refuse ``who``'s actions."""
    stamps = []
    for line in out.splitlines():
        if f"action from {who} refused" in line:
            m = re.search(r"\[(\d+\.\d+)\]", line)
            assert m, line
            stamps.append(float(m.group(1)))
    return stamps


def test_parse_allowed():
    assert parse_allowed("") is None and parse_allowed("any") is None
    assert parse_allowed(" * ") is None and parse_allowed("policy, any") is None
    assert parse_allowed("policy") == ("policy",)
    assert parse_allowed("policy,/ops/teleop") == ("policy", "/ops/teleop")
    for bad in ("no such!", "9lives", "/a//b"):
        with pytest.raises(ValueError, match="no node name"):
            parse_allowed(bad)


def test_foreign_actions_move_nothing_and_are_reported_once_a_second():
    ns = fresh_namespace("acl")
    lang = local_language(ns)  # reads the sim's instruction parameter
    # action_timeout 0: lockstep waits for every agent, so only accepted actions step it
    sim = start_sim(
        ns,
        num_agents=AGENTS,
        accept_actions_from="policy",
        action_timeout=0.0,
        instruction="collect the boxes",
        max_steps=500,
    )
    client = FleetClient(AGENTS, namespace=ns, node_name="client")
    intruder = Node("intruder", namespace=ns)
    pubs = [
        intruder.create_publisher(String, ACTION.for_agent(i), ACTION.profile())
        for i in range(AGENTS)
    ]
    try:
        assert spin_until(
            [client, intruder],
            lambda: (
                (client.status or {}).get("state") == "running"
                and all(p.get_subscription_count() for p in pubs)
            ),
            90,
        ), sim.output()
        assert "actions from /{}/policy only".format(ns.strip("/")) in sim.output()
        # hand-typed-style actions (a bare name: "the current step") to every agent, 40 a
        # second each (accepted, the first pair would step the world), until the sim has
        # been refusing them for 2 s by its statuses' clock (so under load too), 30 s at most
        who = f"{ns}/intruder"

        def refusing_for() -> float:
            times = [s["time"] for s in client.statuses if s["error_count"] > 0]
            return times[-1] - times[0] if times else 0.0

        t0 = time.monotonic()
        sent = 0
        while refusing_for() < 2.0 and time.monotonic() - t0 < 30:
            for pub in pubs:
                pub.publish(String(data="forward"))
                sent += 1
            spin_until([client, intruder], lambda: False, 0.025)
        assert refusing_for() >= 2.0, (client.status, sim.output()[-2000:])
        assert who in client.status["error"], client.status
        # let the sim work off what is queued: the error count stops growing
        last = [-1, time.monotonic()]

        def settled() -> bool:
            count = client.status["error_count"]
            if count != last[0]:
                last[:] = [count, time.monotonic()]
            return time.monotonic() - last[1] > 1.0

        assert spin_until([client], settled, 20)
        assert client.status["error_count"] >= min(sent // 2, 100), (sent, client.status)
        assert all(s["step"] == 0 for s in client.statuses if s.get("state") == "running"), [
            s["step"] for s in client.statuses
        ]
        assert (
            f"agent 0: action from {who} refused" in client.status["error"]
            or f"agent 1: action from {who} refused" in client.status["error"]
        )

        # the allowed node drives it (its first actions may wait for the graph to name it)
        policy = ScriptedPolicy(AGENTS, ns, lambda a, s: "left", name="policy")
        try:
            assert spin_until([client, policy], lambda: client.status["step"] >= 5, 30), (
                client.status,
                sim.output()[-2000:],
            )
        finally:
            policy.destroy_node()
    finally:
        client.destroy_node()
        intruder.destroy_node()
        code, out = sim.stop(signal.SIGINT)
        assert_clean_exit(*lang.stop())
    assert_clean_exit(code, out)
    stamps = _refused_lines(out, who)
    # refusing for >= 2 s: several lines, at most one a second (the dropped ones counted)
    assert len(stamps) >= 2, out[-3000:]
    assert all(b - a >= 0.95 for a, b in itertools.pairwise(stamps)), stamps
    assert "similar in the last" in out
    assert "policy refused" not in out  # the allowed node was never refused


def test_bad_accept_actions_from_exits_with_one_line():
    sim = start_sim(fresh_namespace("acl_bad"), accept_actions_from="no such!")
    sim.proc.wait(20)
    code, out = sim.stop()
    assert code == 2, out
    assert "accept_actions_from" in out and "Traceback" not in out


class _Graph:
    """Stands in for a node's graph queries."""

    def __init__(self, namespace: str) -> None:
        self.namespace = namespace
        self.publishers: list[SimpleNamespace] = []
        self.queries = 0

    def get_namespace(self) -> str:
        return self.namespace

    def get_publishers_info_by_topic(self, topic: str) -> list[SimpleNamespace]:
        self.queries += 1
        return list(self.publishers)


def _pub(name: str, namespace: str, gid: int) -> SimpleNamespace:
    return SimpleNamespace(
        node_name=name, node_namespace=namespace, endpoint_gid=list(gid.to_bytes(16, "big"))
    )


def test_action_sources_cache_and_refresh():
    now = [0.0]
    graph = _Graph("/fleet")
    sources = ActionSources(graph, ["policy", "/ops/teleop"], clock=lambda: now[0])
    topic = "/fleet/agent_0/action"
    gid = (7).to_bytes(16, "big")
    assert sources.lookup(topic, gid) is None and graph.queries == 1
    assert sources.lookup(topic, gid) is None and graph.queries == 1  # at most every 50 ms
    graph.publishers = [_pub(ActionSources.UNKNOWN_NODE, "_NODE_NAMESPACE_UNKNOWN_", 7)]
    now[0] += 0.06
    assert sources.lookup(topic, gid) is None and graph.queries == 2  # not named yet
    graph.publishers = [
        _pub("policy", "/fleet", 7),
        _pub("policy", "/other", 8),
        _pub("teleop", "/ops", 9),
    ]
    now[0] += 0.06
    assert sources.lookup(topic, gid) == Source("/fleet/policy", True)
    assert sources.lookup(topic, (8).to_bytes(16, "big")) == Source("/other/policy", False)
    assert sources.lookup(topic, (9).to_bytes(16, "big")) == Source("/ops/teleop", True)
    assert graph.queries == 3  # known GIDs are a dict lookup
    assert sources.describe() == "/fleet/policy, /ops/teleop"
