"""The topic table (``findshape_ros.topics``): every topic's QoS as the suite has always
offered it, the names it derives, the recorder's list, fleet.py's readiness signs, and the
table in docs/ros.md, which must be what the module renders."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
from rclpy.qos import DurabilityPolicy, HistoryPolicy, ReliabilityPolicy, qos_profile_sensor_data

from findshape_ros import topics
from findshape_ros.bag import compatible_qos, suite_topic_types
from findshape_ros.topics import (
    ACTION,
    CLOCK,
    DIAGNOSTICS,
    GATING,
    INSTRUCTION,
    MAP,
    MARKERS,
    OBSERVATION,
    READING,
    REFUSED,
    RENDER,
    STATUS,
    STATUS_TYPED,
    TOPICS,
    qualify,
)

ROOT = Path(__file__).resolve().parents[1]
R, B = ReliabilityPolicy.RELIABLE, ReliabilityPolicy.BEST_EFFORT
T, V = DurabilityPolicy.TRANSIENT_LOCAL, DurabilityPolicy.VOLATILE
# what each topic offered before the table existed (ros_common's QoS functions)
EXPECTED = {
    INSTRUCTION: (R, V, 10),
    READING: (R, T, 1),
    REFUSED: (R, V, 10),
    GATING: (R, T, 1),
    OBSERVATION: (R, V, 1000),
    ACTION: (R, V, 1000),
    STATUS: (R, T, 1),
    RENDER: (B, V, 5),
    MAP: (R, T, 1),
    MARKERS: (R, T, 1),
    CLOCK: (R, V, 10),
    DIAGNOSTICS: (R, V, 10),
    STATUS_TYPED: (R, T, 1),
}


def test_every_topic_keeps_its_qos():
    assert set(EXPECTED) == set(TOPICS)
    for topic, want in EXPECTED.items():
        qos = topic.profile()
        assert qos.history == HistoryPolicy.KEEP_LAST, topic.name
        assert (qos.reliability, qos.durability, qos.depth) == want, topic.name
    assert RENDER.profile() == qos_profile_sensor_data
    deep = STATUS.profile(topics.STATUS_QUEUE)
    assert (deep.reliability, deep.durability, deep.depth) == (R, T, 20)


def test_names():
    assert [t.name for t in TOPICS if t.per_agent] == ["agent_<i>/observation", "agent_<i>/action"]
    assert OBSERVATION.for_agent(2) == "agent_2/observation"
    assert ACTION.names(2) == ["agent_0/action", "agent_1/action"]
    assert STATUS.names(5) == ["status"]
    with pytest.raises(ValueError):
        STATUS.for_agent(0)
    assert qualify("/fleet", OBSERVATION.for_agent(2)) == "/fleet/agent_2/observation"
    assert qualify("", STATUS.name) == "/status"
    assert qualify("/fleet", CLOCK.name) == "/clock"  # absolute names stay
    assert (CLOCK.name, DIAGNOSTICS.name) == ("/clock", "/diagnostics")
    assert len({t.name for t in TOPICS}) == len(TOPICS)
    for t in TOPICS:
        assert t.type.count("/") == 2 and "/msg/" in t.type, t.type
        assert t.publishers and t.subscribers and t.holds, t.name


def test_message_classes_import():
    for t in TOPICS:
        if t is not STATUS_TYPED:  # findshape_interfaces: built by make setup
            assert t.msg_class().__name__ == t.type.rsplit("/", 1)[1]


def test_the_recorder_records_every_topic_the_typed_status_included():
    types = suite_topic_types(3)
    assert len(types) == 11 + 2 * 3
    assert types[STATUS_TYPED.name][0] == "findshape_interfaces/msg/FleetStatus"
    assert types["agent_2/observation"][0] == "std_msgs/msg/UInt8MultiArray"
    for name, (msgtype, qos) in types.items():
        topic = next(t for t in TOPICS if name in t.names(3))
        assert msgtype == topic.type and qos.depth == 1000
        assert (qos.reliability, qos.durability) == EXPECTED[topic][:2], name
    offered = [STATUS.profile(), RENDER.profile()]
    assert compatible_qos(offered).reliability == B
    assert compatible_qos([STATUS.profile()]).durability == T


def test_readiness_signs():
    signs = topics.readiness(["sim", "language", "policy", "collect"], 2)
    assert set(signs) == {
        ("language", "sub", "instruction"),
        ("language", "pub", "gating"),
        ("sim", "pub", "agent_0/observation"),
        ("sim", "pub", "agent_1/observation"),
        ("policy", "sub", "agent_0/observation"),
        ("policy", "sub", "agent_1/observation"),
        ("policy", "pub", "agent_0/action"),
        ("policy", "pub", "agent_1/action"),
        ("sim", "pub", "status"),
    }
    assert topics.readiness(["policy"], 1) == [
        ("policy", "sub", "agent_0/observation"),
        ("policy", "pub", "agent_0/action"),
    ]


def test_docs_topic_table_is_the_modules():
    """docs/ros.md holds the table ``python -m findshape_ros.topics`` renders; after a change
    to the table, ``python -m findshape_ros.topics --update docs/ros.md`` rewrites it."""
    page = (ROOT / "docs" / "ros.md").read_text()
    assert topics.DOC_BEGIN in page and topics.DOC_END in page
    fix = "python -m findshape_ros.topics --update docs/ros.md"
    assert topics.with_table(page) == page, f"the table is out of date: run {fix}"
    assert topics.markdown() in page


def test_update_rewrites_a_page(tmp_path):
    page = tmp_path / "page.md"
    page.write_text(f"# t\n\n{topics.DOC_BEGIN}\nSTALE TABLE\n{topics.DOC_END}\n\nafter\n")
    out = subprocess.run([sys.executable, "-m", "findshape_ros.topics", "--update", str(page)],
                         capture_output=True, text=True, timeout=60)  # fmt: skip
    assert out.returncode == 0, out.stderr
    text = page.read_text()
    assert topics.markdown() in text and "STALE TABLE" not in text and text.endswith("after\n")
    assert topics.with_table(text) == text


def test_endpoints_come_from_the_table():
    import rclpy

    context = rclpy.Context()
    rclpy.init(context=context)
    try:
        node = rclpy.create_node("topics_test", namespace="/topics_test", context=context)
        pub = topics.publisher(node, OBSERVATION, 1)
        assert pub.topic_name == "/topics_test/agent_1/observation"
        assert pub.qos_profile == OBSERVATION.profile()
        sub = topics.subscription(node, STATUS, lambda m: None, depth=topics.STATUS_QUEUE)
        assert sub.topic_name == "/topics_test/status" and sub.qos_profile.depth == 20
        assert topics.publisher(node, CLOCK).topic_name == "/clock"
        with pytest.raises(ValueError, match="per agent"):
            topics.subscription(node, ACTION, lambda m: None)
        node.destroy_node()
    finally:
        rclpy.shutdown(context=context)
