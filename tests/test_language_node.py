"""The language node in its own process: the one reader of instruction text. Readings and
their table gates carry the reading's id; a late subscriber gets the current reading and
gate; a repeated instruction is not re-published; refusals are published with a reason and
change nothing else (the bad-input corpus, raw bytes that are not UTF-8); a flood ends
serving the last instruction; a restarted node catches up from the sim's status; start-up
errors are one line; SIGINT and SIGTERM exit cleanly.
"""

from __future__ import annotations

import json
import signal
import time

import numpy as np
import pytest
from rclpy.node import Node
from rclpy.serialization import serialize_message
from rosfleet_util import (
    NodeProcess,
    assert_clean_exit,
    fresh_namespace,
    ros_context,
    spin_until,
    start_language,
)
from std_msgs.msg import Float32MultiArray, String

from findshape_language.text import normalize_instruction
from findshape_ros import ros_common as rc
from findshape_ros.topics import GATING, INSTRUCTION, READING, REFUSED, STATUS
from findshape_sim.reading import Reading

GOOD = "Team, I need every red box picked up, and grab the blue balls too"


@pytest.fixture(scope="module", autouse=True)
def _ros():
    yield from ros_context()


class Watcher(Node):
    def __init__(self, namespace: str, name: str = "watcher") -> None:
        super().__init__(name, namespace=namespace)
        self.gates: list[tuple[np.ndarray, tuple[str, ...], str | None]] = []
        self.readings: list[Reading] = []
        self.refused: list[dict] = []
        self.create_subscription(Float32MultiArray, GATING.name,
                                 lambda m: self.gates.append(rc.msg_to_gating(m)),
                                 GATING.profile())  # fmt: skip
        self.create_subscription(String, READING.name,
                                 lambda m: self.readings.append(Reading.from_json(m.data)),
                                 READING.profile())  # fmt: skip
        self.create_subscription(String, REFUSED.name,
                                 lambda m: self.refused.append(json.loads(m.data)),
                                 REFUSED.profile())  # fmt: skip
        self.pub = self.create_publisher(String, INSTRUCTION.name, INSTRUCTION.profile())

    def last_id(self) -> str | None:
        return self.readings[-1].id if self.readings else None


@pytest.fixture(scope="module")
def suite():
    ns = fresh_namespace("lang")
    proc = start_language(ns)
    watcher = Watcher(ns)
    assert spin_until([watcher], lambda: watcher.pub.get_subscription_count() >= 1
                      and "language ready" in proc.output(), 90), proc.output()  # fmt: skip
    yield ns, proc, watcher
    watcher.destroy_node()
    assert_clean_exit(*proc.stop(signal.SIGTERM))


def _send(watcher: Watcher, text: str, timeout: float = 10.0) -> bool:
    watcher.pub.publish(String(data=text))
    text = normalize_instruction(text)  # a reading names the text as the reader read it
    return bool(spin_until([watcher], lambda: watcher.readings
                           and watcher.readings[-1].instruction == text, timeout))  # fmt: skip


def _refuse(watcher: Watcher, payload, timeout: float = 10.0) -> dict:
    before = len(watcher.refused)
    watcher.pub.publish(payload if isinstance(payload, bytes) else String(data=payload))
    assert spin_until([watcher], lambda: len(watcher.refused) > before, timeout), payload
    return watcher.refused[-1]


def test_reading_and_its_gate_carry_one_id(suite):
    _, proc, watcher = suite
    assert _send(watcher, GOOD), proc.output()
    reading = watcher.readings[-1]
    assert reading.words == "collecting: blue balls, red boxes"
    assert spin_until([watcher], lambda: watcher.gates and watcher.gates[-1][2] == reading.id, 5)
    gate, labels, _stamp = watcher.gates[-1]
    assert labels == ("shape", "color") and gate.shape == (2, 4)
    np.testing.assert_array_equal(gate, reading.table())


def test_late_subscriber_gets_the_current_reading_and_gate(suite):
    ns, proc, watcher = suite
    assert _send(watcher, "pick up the green crates"), proc.output()
    late = Watcher(ns, "late_watcher")
    try:
        assert spin_until([late], lambda: late.gates and late.readings, 10)
        assert late.readings[-1].kinds == (("green", "box"),)
        assert len(late.gates) == 1 and late.gates[0][2] == late.readings[0].id
    finally:
        late.destroy_node()


def test_a_repeated_instruction_is_not_republished(suite):
    _, proc, watcher = suite
    assert _send(watcher, "collect the yellow balls"), proc.output()
    n = len(watcher.readings)
    for _ in range(3):
        watcher.pub.publish(String(data="collect the yellow balls"))
        spin_until([watcher], lambda: False, 0.3)
    assert len(watcher.readings) == n


def _raw_string(payload: bytes) -> bytes:
    """A std_msgs/String in CDR whose characters are ``payload`` (valid UTF-8 or not)."""
    marker = "M" * len(payload)
    raw = serialize_message(String(data=marker))
    return raw.replace(marker.encode(), payload)


def test_refusals_are_published_and_change_nothing(suite):
    _, proc, watcher = suite
    assert _send(watcher, GOOD) or watcher.readings[-1].instruction == GOOD
    current = watcher.readings[-1].id
    corpus = {
        "": "empty", "   \t\n ": "empty", "x" * 100_000: "characters",
        "\x00\x01\x02": "empty", "collect the purple balls": "purple",
        "pick up the triangles": "triangles", "make me a sandwich": "not a request",
        "go left": "not a request", "how many red boxes are there?": "question",
        "recoge las pelotas rojas": "", "🟥📦 collect 🔵": "",
    }  # fmt: skip
    for text, expected in corpus.items():
        got = _refuse(watcher, text)
        assert got["refused"] and got["kinds"] == [] and expected in got["reason"], got
    for blob in (
        _raw_string(b"\xff\xfe\xfd\xfc"),
        _raw_string(b"collect \xc3\x28 boxes"),
        b"\x00\x01\x00\x00\xff\xff\xff\x7f",
        b"\x07" * 3,
    ):
        assert "UTF-8" in _refuse(watcher, blob)["reason"]
    assert proc.alive(), proc.output()
    assert watcher.last_id() == current  # nothing refused was published as a reading
    assert watcher.gates[-1][2] == current
    assert _send(watcher, "ＣＯＬＬＥＣＴ the red boxes")
    assert watcher.readings[-1].kinds == (("red", "box"),)
    assert "Traceback" not in proc.output()


def test_flood_ends_serving_the_last_instruction(suite):
    _, proc, watcher = suite
    colors = ("red", "blue", "green", "yellow")
    shapes = ("boxes", "balls")
    start, sent = time.monotonic(), 0
    n0 = len(watcher.readings) + len(watcher.refused)
    while time.monotonic() - start < 5.0:  # ~1,000 instructions/s for 5 s
        due = int((time.monotonic() - start) * 1000)
        while sent < due:
            sent += 1
            watcher.pub.publish(String(data=f"collect the {colors[sent % 4]} "
                                            f"{shapes[sent % 2]}, order {sent}"))  # fmt: skip
        time.sleep(0.002)
    last = "collect the green balls after the flood"
    assert _send(watcher, last, 30), proc.output()[-2000:]
    assert proc.alive() and sent >= 4000
    served = len(watcher.readings) + len(watcher.refused) - n0
    assert served < sent  # coalesced: only the newest pending instruction was read


def test_restarted_node_catches_up_from_the_sim_status():
    ns = fresh_namespace("catchup")
    status = Node("fake_sim", namespace=ns)
    pub = status.create_publisher(String, STATUS.name, STATUS.profile())
    pub.publish(
        rc.status_to_msg(rc.make_status(state="running", instruction="collect the blue boxes"))
    )
    proc = start_language(ns)
    watcher = Watcher(ns)
    try:
        assert spin_until([watcher, status], lambda: watcher.readings and watcher.gates,
                          90), proc.output()  # fmt: skip
        assert watcher.readings[-1].kinds == (("blue", "box"),)
    finally:
        watcher.destroy_node()
        status.destroy_node()
        assert_clean_exit(*proc.stop(signal.SIGINT))


def test_startup_errors(tmp_path):
    proc = NodeProcess("findshape_ros.language_node", fresh_namespace("bad"),
                       {"reader": str(tmp_path / "missing")})  # fmt: skip
    proc.proc.wait(60)
    code, out = proc.stop()
    assert code == 2 and "no reader in" in out and "Traceback" not in out, out
