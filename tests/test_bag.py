"""Recording: a bag recorded (in its own process) through SIGINT and through SIGTERM reads
back completely with ``rosbags`` and with the ``mcap`` library, with the offered QoS and
message counts that agree with the steps taken; a SIGKILLed one can be repaired."""

from __future__ import annotations

import signal
import subprocess
import sys
from collections import Counter
from pathlib import Path

import pytest
import yaml
from rosfleet_util import (
    NodeProcess,
    ScriptedPolicy,
    assert_clean_exit,
    fresh_namespace,
    local_language,
    ros_context,
    spin_until,
    start_sim,
)

from findshape_ros import ros_common as rc
from findshape_ros.bag import bag_info, read_bag, repair, teach_types
from findshape_ros.tools.client import FleetClient
from findshape_ros.topics import ACTION, INSTRUCTION, OBSERVATION, RENDER, STATUS, qualify

AGENTS = 2
STEPS = 25


@pytest.fixture(scope="module", autouse=True)
def _ros():
    yield from ros_context()


@pytest.fixture(scope="module")
def sim():
    ns = fresh_namespace("bag")
    proc = start_sim(
        ns,
        num_agents=AGENTS,
        max_steps=1000,
        action_timeout=60.0,
        republish_period=0.0,
        render=True,
        render_hz=20.0,
        render_tile=4,
    )
    lang = local_language(ns)  # the reader of the instructions (in this process)
    client = FleetClient(AGENTS, namespace=ns, node_name="client")
    assert spin_until([client], lambda: client.status is not None, 20), proc.output()
    yield ns, proc, client
    client.destroy_node()
    assert_clean_exit(*lang.stop())
    assert_clean_exit(*proc.stop())


def _record_episode(sim, path: Path, instruction: str):
    """Start a recorder, run one instructed episode for STEPS steps, stop the policy."""
    ns, proc, client = sim
    recorder = NodeProcess(
        "findshape_ros.bag",
        ns,
        args=["record", str(path), "--namespace", ns, "--num-agents", str(AGENTS)],
    )
    # the recorder logs each topic once its publisher is matched
    wanted = [qualify(ns, OBSERVATION.for_agent(i)) for i in range(AGENTS)]
    wanted += [qualify(ns, STATUS.name), qualify(ns, RENDER.name)]
    assert spin_until(
        [client], lambda: all(f"recording {t} " in recorder.output() for t in wanted), 20
    ), recorder.output()
    assert client.wait_for_subscribers(2, 90), recorder.output()  # language node + recorder
    spin_until([client], lambda: False, 0.2)
    policy = ScriptedPolicy(AGENTS, ns, lambda a, s: "left" if s.step < STEPS else None)
    client.send_instruction(instruction)
    done = spin_until(
        [client, policy],
        lambda: client.status["instruction"] == instruction and client.status["step"] == STEPS,
        20,
    )
    assert done, (client.status, proc.output()[-2000:])
    episode = client.status["episode"]
    spin_until([client, policy], lambda: False, 0.6)  # a few renders and heartbeats more
    policy.destroy_node()
    return recorder, episode


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_bag_is_complete_after_signal(sim, tmp_path, sig):
    ns = sim[0]
    path = tmp_path / "bag"
    instruction = "collect the boxes" if sig == signal.SIGINT else "collect the boxes please"
    recorder, episode = _record_episode(sim, path, instruction)
    assert_clean_exit(*recorder.stop(sig))

    # metadata: rosbag2 version 9, MCAP storage, counts that match the file
    meta = yaml.safe_load((path / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["version"] == 9 and meta["storage_identifier"] == "mcap"
    info = bag_info(path)
    topic = lambda rel: qualify(ns, rel)  # noqa: E731
    expected_types = {
        topic(INSTRUCTION.name): "std_msgs/msg/String",
        topic(STATUS.name): "std_msgs/msg/String",
        topic(RENDER.name): "sensor_msgs/msg/Image",
    }
    for i in range(AGENTS):
        expected_types[topic(OBSERVATION.for_agent(i))] = "std_msgs/msg/UInt8MultiArray"
        expected_types[topic(ACTION.for_agent(i))] = "std_msgs/msg/String"
    for name, msgtype in expected_types.items():
        assert name in info and info[name]["type"] == msgtype, (name, sorted(info))
    # the publishers' offered QoS, as ros2 bag record stores it
    assert info[topic(STATUS.name)]["offered_qos"] == [
        {"reliability": "reliable", "durability": "transient_local"}
    ]
    assert info[topic(RENDER.name)]["offered_qos"] == [
        {"reliability": "best_effort", "durability": "volatile"}
    ]
    assert info[topic(OBSERVATION.for_agent(0))]["offered_qos"] == [
        {"reliability": "reliable", "durability": "volatile"}
    ]

    # rosbags: every message deserializes; counts agree with the steps taken
    obs_stamps: dict[str, list] = {}
    action_stamps: dict[str, list] = {}
    counts: Counter[str] = Counter()
    for name, _, msg in read_bag(path):
        counts[name] += 1
        if name.endswith("/observation"):
            _, stamp = rc.msg_to_obs(msg)
            obs_stamps.setdefault(name, []).append(stamp)
        elif name.endswith("/action"):
            action_stamps.setdefault(name, []).append(rc.parse_action(msg.data)[1])
        elif name.endswith("/render"):
            assert rc.image_to_rgb(msg).shape[2] == 3
    assert counts[topic(INSTRUCTION.name)] == 1
    assert counts[topic(RENDER.name)] >= 3
    assert counts[topic(STATUS.name)] >= 1
    for i in range(AGENTS):
        stamps = [s for s in obs_stamps[topic(OBSERVATION.for_agent(i))] if s.episode == episode]
        assert [s.step for s in stamps] == list(range(STEPS + 1)), stamps
        answered = [s for s in action_stamps[topic(ACTION.for_agent(i))] if s.episode == episode]
        assert [s.step for s in answered] == list(range(STEPS))
    assert {k: v["count"] for k, v in info.items() if not k.startswith("_")} == dict(counts)

    # the mcap library reads the same file, with its summary and a ros2 profile
    from mcap.reader import make_reader

    mcap_file = next(path.glob("*.mcap"))
    with open(mcap_file, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary is not None and summary.statistics.message_count == sum(counts.values())
        assert reader.get_header().profile == "ros2"
        mcap_counts = Counter(ch.topic for _, ch, _ in reader.iter_messages())
    assert mcap_counts == counts


def test_sigkill_loses_only_the_tail_and_repair_rebuilds(sim, tmp_path):
    path = tmp_path / "killed"
    recorder, _ = _record_episode(sim, path, "collect the objects")
    spin_until([sim[2]], lambda: False, 1.5)  # past a flush
    recorder.proc.kill()
    recorder.stop()
    assert not (path / "metadata.yaml").exists()  # what a SIGKILL costs
    fixed = tmp_path / "fixed"
    counts = repair(path, fixed)
    info = bag_info(fixed)
    obs = qualify(sim[0], OBSERVATION.for_agent(0))
    assert counts[obs] == info[obs]["count"] >= STEPS
    out = subprocess.run(
        [sys.executable, "-m", "findshape_ros.bag", "info", str(fixed)],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert out.returncode == 0 and "version 9" in out.stdout, out.stderr


def test_own_interfaces_are_written_and_read_back(tmp_path):
    """findshape_interfaces types, which rosbags' typestores do not know, are taught from
    the rclpy classes: a FleetStatus (nested Reading, Kind[] and Episode[]) goes into a bag
    and comes out of it whole, its definition carried in the bag (make demo warned
    'unknown to rosbags' and left the typed status out)."""
    from rclpy.serialization import serialize_message
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    from findshape_interfaces.msg import Episode, FleetStatus, Kind, Reading

    msgtype = "findshape_interfaces/msg/FleetStatus"
    store = get_typestore(Stores.ROS2_JAZZY)
    assert msgtype not in store.fielddefs
    teach_types(store, msgtype)
    sent = FleetStatus(
        run_id="r1", state="running",
        reading=Reading(id="7", kinds=[Kind(color="red", shape="box")]),
        recent_episodes=[Episode(episode=2, success=True, steps=31)], error_count=3,
    )  # fmt: skip
    with Writer(tmp_path / "bag", version=9, storage_plugin=StoragePlugin.MCAP) as w:
        conn = w.add_connection("/fleet/status_typed", msgtype, typestore=store)
        w.write(conn, 1, serialize_message(sent))
    [(topic, _, got)] = list(read_bag(tmp_path / "bag"))
    assert topic == "/fleet/status_typed" and got.run_id == "r1" and got.error_count == 3
    assert [(k.color, k.shape) for k in got.reading.kinds] == [("red", "box")]
    assert [(e.episode, e.success, e.steps) for e in got.recent_episodes] == [(2, True, 31)]
