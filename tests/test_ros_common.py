"""ros_common: layouts round-trip, actions parse, QoS match the documented table."""

from __future__ import annotations

import json
import re
import signal
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest
from rclpy.serialization import deserialize_message, serialize_message
from std_msgs.msg import Float32MultiArray, String, UInt8MultiArray

from findshape_ros import ros_common as rc
from findshape_sim.constants import ACTION_NAMES, NUM_CHANNELS


def test_observation_round_trip_and_layout():
    rng = np.random.default_rng(0)
    obs = rng.integers(0, 6, (7, 7, NUM_CHANNELS), dtype=np.uint8)
    msg = rc.obs_to_msg(obs, rc.Stamp(3, 17))
    dims = [(d.label, d.size, d.stride) for d in msg.layout.dim]
    assert dims == [("stamp/3/17", 1, 294), ("row", 7, 294), ("col", 7, 42), ("channel", 6, 6)]
    assert msg.layout.data_offset == 0
    # through the wire format too
    again = deserialize_message(serialize_message(msg), UInt8MultiArray)
    back, stamp = rc.msg_to_obs(again)
    assert stamp == rc.Stamp(3, 17)
    assert back.dtype == np.uint8 and np.array_equal(back, obs)
    # unstamped and other sizes
    small = rng.integers(0, 6, (5, 5, NUM_CHANNELS), dtype=np.uint8)
    back, stamp = rc.msg_to_obs(rc.obs_to_msg(small))
    assert stamp is None and np.array_equal(back, small)


@pytest.mark.parametrize("bad", ["short data", "wrong labels", "bad stamp"])
def test_observation_bad_layouts_raise(bad):
    msg = rc.obs_to_msg(np.zeros((7, 7, 6), np.uint8), rc.Stamp(0, 0))
    if bad == "short data":
        msg.data = msg.data[:100]
    elif bad == "wrong labels":
        msg.layout.dim[1].label = "height"
    else:
        msg.layout.dim[0].label = "stamp/x/y"
    with pytest.raises(rc.LayoutError):
        rc.msg_to_obs(msg)


def test_gating_round_trip():
    gate = np.random.default_rng(1).standard_normal((4, 32)).astype(np.float32)
    msg = rc.gating_to_msg(gate, instruction="Collect the  RED boxes")
    assert isinstance(msg, Float32MultiArray)
    again = deserialize_message(serialize_message(msg), Float32MultiArray)
    back, labels, stamp = rc.msg_to_gating(again)
    assert labels == ("target", "feature")
    assert stamp == rc.instruction_id("collect the red boxes")
    assert np.array_equal(back, gate)
    vec, labels, stamp = rc.msg_to_gating(rc.gating_to_msg(np.arange(5.0)))
    assert labels == ("feature",) and stamp is None and vec.tolist() == [0, 1, 2, 3, 4]
    custom, labels, _ = rc.msg_to_gating(
        rc.gating_to_msg(np.ones((2, 3, 4)), labels=("layer", "agent", "unit"))
    )
    assert labels == ("layer", "agent", "unit") and custom.shape == (2, 3, 4)


def test_image_round_trip():
    rgb = np.random.default_rng(2).integers(0, 256, (48, 64, 3), dtype=np.uint8)
    msg = rc.rgb_to_image(rgb)
    assert (msg.encoding, msg.height, msg.width, msg.step) == ("rgb8", 48, 64, 192)
    assert np.array_equal(rc.image_to_rgb(msg), rgb)


def test_actions_names_codes_and_stamps():
    for code, name in enumerate(ACTION_NAMES):
        assert rc.action_code(name) == code and rc.action_name(code) == name
        assert rc.parse_action(name) == (code, None)
        assert rc.parse_action(f" {name.upper()} ") == (code, None)
        assert rc.parse_action(str(code)) == (code, None)
    text = rc.format_action(3, rc.Stamp(2, 17))
    assert text == "forward@2/17"
    assert rc.parse_action(text) == (3, rc.Stamp(2, 17))
    for bad in ["", "jump", "forward@", "forward@1", "forward@a/b", "x" * 5000, "\x00\xff"]:
        with pytest.raises(rc.ActionMessageError) as err:
            rc.parse_action(bad)
        assert len(str(err.value)) < 300
    with pytest.raises(rc.ActionMessageError, match="still, left, right, forward, pickup"):
        rc.parse_action("jump")


def test_status_fields_and_json():
    status = rc.make_status(state=rc.WAITING, message="waiting for instruction")
    assert set(status) == set(rc.STATUS_FIELDS)
    msg = rc.status_to_msg(status)
    assert isinstance(msg, String)
    assert rc.msg_to_status(msg)["message"] == "waiting for instruction"
    assert json.loads(msg.data)["error"] is None
    with pytest.raises(KeyError):
        rc.make_status(bogus=1)


def _full_status(**fields) -> dict:
    """A status as the sim makes one, one finished episode in it."""
    ep = {
        "episode": 0,
        "instruction": "collect the balls",
        "steps": 5,
        "collected": 0,
        "pickups": 0,
        "success": False,
    }
    base = dict(
        state=rc.RUNNING,
        message="collecting balls",
        instruction="collect the balls",
        instruction_id=rc.instruction_id("collect the balls"),
        task=[{"color": "na", "shape": "ball"}],
        task_text="balls",
        episode=1,
        step=2,
        max_steps=5,
        targets_left=3,
        collected=0,
        pickups=0,
        success=None,
        last_episode=ep,
        recent_episodes=[ep],
        episodes_done=1,
        run_id="abcd0123",
        num_agents=1,
        step_mode="lockstep",
        error=None,
        error_count=0,
    )
    base.update(fields)
    return rc.make_status(**base)


def test_parse_status_takes_a_status_and_refuses_anything_else():
    good = _full_status()
    assert rc.parse_status(rc.status_to_msg(good).data) == json.loads(json.dumps(good))
    waiting = _full_status(
        state=rc.WAITING,
        instruction="",
        instruction_id="",
        task=[],
        last_episode=None,
        recent_episodes=[],
        episodes_done=0,
    )
    assert rc.parse_status(json.dumps(waiting))["last_episode"] is None
    episode = dict(good["last_episode"])
    bad = {
        "42": "int",
        '{"recent_episodes": 5}': "missing",
        "[1, 2]": "list",
        "null": "NoneType",
        '"running"': "str",
        "{not json": "not JSON",
        json.dumps({**good, "recent_episodes": 5}): "recent_episodes",
        json.dumps({**good, "recent_episodes": [5]}): "recent_episodes[0]",
        json.dumps({**good, "recent_episodes": [{**episode, "episode": "3"}]}): "episode",
        json.dumps({**good, "last_episode": {"steps": 4}}): "last_episode",
        json.dumps({**good, "step": True}): "step",
        json.dumps({**good, "step": 2.5}): "step",
        json.dumps({**good, "run_id": 7}): "run_id",
        json.dumps({**good, "error": ["x"]}): "error",
    }
    for text, expected in bad.items():
        with pytest.raises(rc.StatusError, match=re.escape(expected)):
            rc.parse_status(text)
    with pytest.raises(rc.StatusError):
        rc.parse_status(b"\xff\xfe")


def test_rate_limited_log_counts_drops():
    lines = []

    class Logger:
        def info(self, m):
            lines.append(("info", m))

        def warning(self, m):
            lines.append(("warn", m))

        def error(self, m):
            lines.append(("error", m))

    now = [0.0]
    log = rc.RateLimitedLog(Logger(), period=1.0, clock=lambda: now[0])
    assert log.warn("k", "first")
    for _ in range(5):
        assert not log.warn("k", "again")
    assert log.info("other", "independent key")
    now[0] = 1.5
    assert log.error("k", "later")
    assert lines[0] == ("warn", "first")
    assert lines[1] == ("info", "independent key")
    assert lines[2][0] == "error" and "5 similar" in lines[2][1]
    assert rc.clip_text("x" * 1000, 10).endswith("(1000 characters)")


def test_run_node_exits_cleanly_on_sigint_and_sigterm(tmp_path):
    script = tmp_path / "node.py"
    script.write_text(
        textwrap.dedent("""
        from rclpy.node import Node
        from findshape_ros.runner import init_node_process, run_node

        class N(Node):
            def __init__(self):
                super().__init__("n")
                self.create_timer(0.05, lambda: None)
                print("up", flush=True)

            def close(self):
                print("closed", flush=True)

        if __name__ == "__main__":
            init_node_process(lambda: run_node(N))
    """)
    )
    procs = {}
    for sig in (signal.SIGINT, signal.SIGTERM):
        procs[sig] = subprocess.Popen(
            [sys.executable, str(script), "--ros-args", "-r", "__ns:=/rc_test"],
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
        )
    for sig, p in procs.items():
        assert p.stdout.readline().strip() == "up"
        time.sleep(0.2)
        p.send_signal(sig)
        out, _ = p.communicate(timeout=10)
        assert p.returncode == 0, out
        assert "closed" in out and "Traceback" not in out, out


def test_docs_state_the_instruction_length_limit_the_code_enforces():
    """docs/ros.md said 1,000 characters where the nodes refuse anything over 500."""
    import re
    from pathlib import Path

    text = (Path(__file__).resolve().parents[1] / "docs" / "ros.md").read_text()
    limits = re.findall(r"over-long instructions \(more than\s+([\d,]+)\s+characters", text)
    assert limits, "docs/ros.md no longer states the instruction length limit"
    assert {int(n.replace(",", "")) for n in limits} == {rc.MAX_INSTRUCTION_CHARS}, limits
