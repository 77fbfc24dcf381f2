"""The language node in its own process: gates with a labelled, stamped layout; a late
subscriber gets the current gate; the bad-input corpus on ``instruction`` (the node stays
up, the last good gate stays published, later good input is served); a flood of 1,000
instructions/s for 5 s ends serving the last one; start-up errors; clean SIGTERM exit.
"""

from __future__ import annotations

import signal
import time

import numpy as np
import pytest
from rclpy.node import Node
from rclpy.serialization import serialize_message
from rosfleet_util import NodeProcess, assert_clean_exit, fresh_namespace, ros_context, spin_until
from std_msgs.msg import Float32MultiArray, String

from findshape_language.language_node import condition_labels
from findshape_policy.runtime import PolicyBundle
from findshape_policy.untrained import make_untrained_checkpoint
from findshape_sim import ros_common as rc

GOOD = "collect the red boxes and the blue balls"


@pytest.fixture(scope="module", autouse=True)
def _ros():
    yield from ros_context()


class GateWatcher(Node):
    def __init__(self, namespace: str, name: str = "gate_watcher") -> None:
        super().__init__(name, namespace=namespace)
        self.gates: list[tuple[np.ndarray, tuple[str, ...], str | None]] = []
        self.create_subscription(Float32MultiArray, rc.GATING_TOPIC,
                                 lambda m: self.gates.append(rc.msg_to_gating(m)),
                                 rc.gating_qos())
        self.pub = self.create_publisher(String, rc.INSTRUCTION_TOPIC, rc.instruction_qos())

    def last_id(self) -> str | None:
        return self.gates[-1][2] if self.gates else None


@pytest.fixture(scope="module")
def suite(tmp_path_factory):
    ck = make_untrained_checkpoint(tmp_path_factory.mktemp("ckpt") / "ga")
    ns = fresh_namespace("lang")
    proc = NodeProcess("findshape_language.language_node", ns,
                       {"checkpoint": str(ck), "log_period": 0.2})
    watcher = GateWatcher(ns)
    assert spin_until([watcher], lambda: watcher.pub.get_subscription_count() >= 1
                      and "language ready" in proc.output(), 60), proc.output()
    yield ns, proc, watcher, ck
    watcher.destroy_node()
    assert_clean_exit(*proc.stop(signal.SIGTERM))


def _send(watcher: GateWatcher, text: str, timeout: float = 10.0) -> bool:
    watcher.pub.publish(String(data=text))
    want = rc.instruction_id(text)
    return bool(spin_until([watcher], lambda: watcher.last_id() == want, timeout))


def test_gate_layout_and_value(suite):
    _, proc, watcher, ck = suite
    assert _send(watcher, GOOD), proc.output()
    gate, labels, stamp = watcher.gates[-1]
    bundle = PolicyBundle.load(ck)
    # The default gate is the (shape, color) table of what is wanted.
    assert labels == condition_labels("gated_attention", bundle.condition_shape)
    assert labels == ("shape", "color")
    assert gate.shape == bundle.condition_shape == (2, 4)
    assert stamp == rc.instruction_id(GOOD)
    np.testing.assert_allclose(gate, bundle.gater().condition(GOOD), atol=1e-5)


def test_late_subscriber_gets_the_current_gate(suite):
    ns, proc, watcher, _ = suite
    assert _send(watcher, "pick up the green boxes"), proc.output()
    late = GateWatcher(ns, "late_watcher")
    try:
        assert spin_until([late], lambda: late.gates, 10)
        assert late.last_id() == rc.instruction_id("pick up the green boxes")
        assert len(late.gates) == 1  # transient_local depth 1: only the current gate
    finally:
        late.destroy_node()


def _raw_string(payload: bytes) -> bytes:
    """A std_msgs/String in CDR whose characters are ``payload`` (valid UTF-8 or not)."""
    marker = "M" * len(payload)
    raw = serialize_message(String(data=marker))
    return raw.replace(marker.encode(), payload)


def test_bad_input_corpus_keeps_the_last_good_gate(suite):
    _, proc, watcher, _ = suite
    assert _send(watcher, GOOD), proc.output()
    refused_texts = ["", "   \t\n ", "x" * 100_000, "\x00\x01\x02", "word " * 400, "red " * 100]
    for text in refused_texts:
        watcher.pub.publish(String(data=text))
        spin_until([watcher], lambda: False, 0.3)
    raw = [_raw_string(b"\xff\xfe\xfd\xfc"), _raw_string(b"collect \xc3\x28 boxes"),
           b"\x00\x01\x00\x00\xff\xff\xff\x7f", b"\x00\x01\x00\x00", b"\x07" * 3]
    for blob in raw:
        watcher.pub.publish(blob)
        spin_until([watcher], lambda: False, 0.2)
    spin_until([watcher], lambda: False, 1.0)
    assert proc.alive(), proc.output()
    assert watcher.last_id() == rc.instruction_id(GOOD)  # nothing refused was published
    out = proc.output()
    assert "the last good gate stays published" in out and "malformed instruction" in out
    # accepted oddities: the encoder maps what it does not know to [UNK]; no crash either way
    for text in ["🟥📦 collect 🔵", "florp the zibble wug", "ＣＯＬＬＥＣＴ the red boxes",
                 "collect\u200bthe red\ufeff boxes", "собери красные коробки", "1234 !!! ???"]:
        assert _send(watcher, text), (text, proc.output()[-2000:])
    assert _send(watcher, "collect the yellow balls")
    assert proc.alive() and "Traceback" not in proc.output()


def test_flood_ends_serving_the_last_instruction(suite):
    _, proc, watcher, _ = suite
    colors = ("red", "blue", "green", "yellow")
    shapes = ("boxes", "balls")
    start, sent = time.monotonic(), 0
    while time.monotonic() - start < 5.0:  # ~1,000 instructions/s for 5 s
        due = int((time.monotonic() - start) * 1000)
        while sent < due:
            sent += 1
            watcher.pub.publish(String(data=f"collect the {colors[sent % 4]} "
                                            f"{shapes[sent % 2]} number {sent}"))
        time.sleep(0.002)
    last = "collect the green balls after the flood"
    watcher.pub.publish(String(data=last))
    want = rc.instruction_id(last)
    assert spin_until([watcher], lambda: watcher.last_id() == want, 20), proc.output()[-2000:]
    assert proc.alive() and sent >= 4000
    served = len(watcher.gates)
    spin_until([watcher], lambda: False, 1.0)
    assert len(watcher.gates) == served  # nothing left in a backlog
    assert served < sent  # coalesced: only the newest pending instruction was encoded


def test_startup_errors(tmp_path):
    proc = NodeProcess("findshape_language.language_node", fresh_namespace("bad"),
                       {"checkpoint": str(tmp_path / "missing")})
    proc.proc.wait(60)
    code, out = proc.stop()
    assert code == 2 and "error: no checkpoint" in out and "Traceback" not in out, out


def test_missing_default_checkpoint_message():
    from findshape_language.language_node import load_bundle
    from findshape_policy.checkpoint import DEFAULT_DIR, CheckpointError

    if (DEFAULT_DIR / "config.json").is_file():
        pytest.skip("the shipped checkpoint is installed")
    with pytest.raises(CheckpointError, match="shipped checkpoint is not installed"):
        load_bundle("default")
