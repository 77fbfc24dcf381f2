"""Visualisation and time over ROS: a sim process publishes ``map`` (latched), ``markers``
(the world's objects, the wanted ones, the agents and their views), ``/clock`` (sim time,
so ``use_sim_time:=true`` works) and ``/diagnostics`` (WARN when it stalls longer than the
action timeout, OK again once the agents answer); and a bag of a ``fleet.py`` run holds them,
with diagnostics from all three nodes, and a 480 px render in frame ``map``."""

from __future__ import annotations

import os
import random
import subprocess
import sys
from collections import Counter
from pathlib import Path

import numpy as np
import pytest
from rclpy.node import Node
from rclpy.parameter import Parameter
from rosfleet_util import (
    ROOT,
    ScriptedPolicy,
    assert_clean_exit,
    fresh_namespace,
    ros_context,
    spin_until,
    start_sim,
)
from std_msgs.msg import String

from findshape_ros import ros_common as rc
from findshape_ros.diagnostics import OK, WARN, status_to_dict
from findshape_ros.tools.client import FleetClient
from findshape_ros.topics import ACTION, CLOCK, DIAGNOSTICS, MAP, MARKERS, READING, RENDER, qualify
from findshape_sim.reading import Reading

AGENTS = 3
ANSWERED = 6  # steps the scripted policy answers before it goes silent
STEP_NS = 100_000_000  # sim_step_s 0.1
TIMEOUT = 1.5  # the sim's action_timeout here


@pytest.fixture(scope="module", autouse=True)
def _ros():
    yield from ros_context()


class Watcher(Node):
    """Keeps what arrives on map, markers, /clock and /diagnostics."""

    def __init__(self, namespace: str) -> None:
        super().__init__("viz_watcher", namespace=namespace)
        from diagnostic_msgs.msg import DiagnosticArray
        from nav_msgs.msg import OccupancyGrid
        from rosgraph_msgs.msg import Clock
        from visualization_msgs.msg import MarkerArray

        self.maps, self.markers, self.clocks, self.diagnostics = [], [], [], []
        self.create_subscription(OccupancyGrid, MAP.name, self.maps.append, MAP.profile())
        self.create_subscription(MarkerArray, MARKERS.name, self.markers.append, MARKERS.profile())
        self.create_subscription(
            Clock, CLOCK.name, lambda m: self.clocks.append(_ns(m.clock)), CLOCK.profile()
        )
        self.create_subscription(
            DiagnosticArray, DIAGNOSTICS.name, self._on_diag, DIAGNOSTICS.profile()
        )

    def _on_diag(self, msg) -> None:
        self.diagnostics += [status_to_dict(s) for s in msg.status]

    def last_diag(self, name: str) -> dict | None:
        mine = [d for d in self.diagnostics if d["name"] == name]
        return mine[-1] if mine else None


def _ns(t) -> int:
    return t.sec * 1_000_000_000 + t.nanosec


def _by_ns(markers, ns: str) -> list:
    return [m for m in markers.markers if m.ns == ns]


def test_map_markers_clock_and_diagnostics_follow_the_world():
    ns = fresh_namespace("viz")
    sim = start_sim(ns, num_agents=AGENTS, max_steps=500, action_timeout=TIMEOUT, render=False)
    client = FleetClient(AGENTS, namespace=ns, node_name="viz_client")
    watcher = Watcher(ns)
    talk = Node("viz_reading", namespace=ns)
    resume = {"on": False}
    policy = ScriptedPolicy(
        AGENTS,
        ns,
        lambda a, s: (
            ("forward" if (s.step + a) % 3 else "left")
            if s.step < ANSWERED or resume["on"]
            else None
        ),
    )
    sim_diag = f"{ns}/sim"
    nodes = [client, watcher, talk, policy]
    try:
        ok = spin_until(
            nodes, lambda: client.status is not None and watcher.last_diag(sim_diag) is not None, 30
        )
        assert ok, sim.output()[-3000:]
        assert watcher.last_diag(sim_diag)["level"] == OK  # waiting for an instruction is fine
        assert not watcher.maps and not watcher.markers  # nothing to show before a task
        pub = talk.create_publisher(String, READING.name, READING.profile())
        reading = Reading(
            "collect the red boxes and the blue balls", kinds=(("red", "box"), ("blue", "ball"))
        )
        pub.publish(String(data=reading.to_json()))  # what the language node would publish
        ok = spin_until(
            nodes,
            lambda: client.status["step"] >= ANSWERED and watcher.maps and watcher.markers,
            30,
        )
        assert ok, (client.status, sim.output()[-3000:])

        # the map: the walls of this episode, latched, in frame map, stamped at its start
        grid = watcher.maps[-1]
        assert grid.header.frame_id == "map" and (grid.info.width, grid.info.height) == (20, 20)
        cells = np.array(grid.data, dtype=np.int8).reshape(20, 20)
        assert (cells[0] == 100).all() and (cells[:, 0] == 100).all()  # the border walls
        assert set(np.unique(cells)) <= {0, 100} and _ns(grid.header.stamp) == 0

        # the markers: the world as the status counts it (silent agents: it stands still)
        def same_step() -> bool:
            caption = _by_ns(watcher.markers[-1], "caption")[0].text
            return caption.endswith(
                f"episode {client.status['episode']}, step {client.status['step']}"
            )

        assert spin_until(nodes, same_step, 10), (client.status, watcher.markers[-1])
        status, markers = client.status, watcher.markers[-1]
        assert markers.markers[0].action == markers.markers[0].DELETEALL
        objects, wanted = _by_ns(markers, "objects"), _by_ns(markers, "wanted")
        assert len(objects) == 20 - status["pickups"]  # 10 balls + 10 boxes at the start
        assert len(wanted) == status["targets_left"] > 0
        assert len(_by_ns(markers, "agents")) == len(_by_ns(markers, "views")) == AGENTS
        assert all(m.header.frame_id == "map" for m in markers.markers)
        for m in objects:  # on free cells of the map
            assert cells[int(m.pose.position.y), int(m.pose.position.x)] == 0
        caption = _by_ns(markers, "caption")[0].text
        assert caption.startswith(reading.words) and f"step {status['step']}" in caption

        # /clock: sim_step_s per step; the markers carry the sim time of their step
        assert ANSWERED * STEP_NS in watcher.clocks
        assert watcher.clocks == sorted(watcher.clocks)
        assert _ns(markers.markers[1].header.stamp) == status["step"] * STEP_NS
        user = Node(
            "sim_time_user",
            namespace=ns,
            parameter_overrides=[Parameter("use_sim_time", value=True)],
        )
        ok = spin_until(
            [user, client],
            lambda: 0 < user.get_clock().now().nanoseconds <= (client.status["step"] + 1) * STEP_NS,
            10,
        )
        assert ok, user.get_clock().now()  # use_sim_time:=true runs on the sim's time
        user.destroy_node()

        # silent agents: a stall longer than action_timeout is WARN; answers make it OK
        ok = spin_until(
            nodes,
            lambda: (watcher.last_diag(sim_diag) or {}).get("level") == WARN,
            TIMEOUT * 2 + 10,
        )
        diag = watcher.last_diag(sim_diag)
        assert ok, (diag, sim.output()[-2000:])
        assert "stalled" in diag["message"] and float(diag["values"]["stall (s)"]) > TIMEOUT
        assert int(diag["values"]["timeout steps"]) >= 1 and diag["values"]["state"] == "running"
        resume["on"] = True
        ok = spin_until(nodes, lambda: watcher.last_diag(sim_diag)["level"] == OK, 15)
        diag = watcher.last_diag(sim_diag)
        assert ok and diag["message"].startswith("running"), diag
        assert float(diag["values"]["steps/s"]) > 0
    finally:
        for node in nodes:
            node.destroy_node()
        code, out = sim.stop()
    assert_clean_exit(code, out)


# --------------------------------------------------------------------------- a fleet's bag
@pytest.fixture(scope="module")
def checkpoint(tmp_path_factory) -> Path:
    pytest.importorskip("torch")
    from findshape_policy.untrained import make_untrained_checkpoint

    return make_untrained_checkpoint(
        tmp_path_factory.mktemp("ckpt") / "untrained", num_agents=AGENTS
    )


def test_a_bag_of_a_fleet_run_is_a_scene(checkpoint, tmp_path):
    from findshape_ros.bag import read_bag

    ns = fresh_namespace("vizbag")
    bag, gif = tmp_path / "bag", tmp_path / "run.gif"
    steps = 30
    # its own domain: /clock and /diagnostics are absolute, shared by a domain
    domain = str(random.SystemRandom().randint(101, 232))
    cmd = [
        sys.executable,
        str(ROOT / "scripts" / "fleet.py"),
        "--namespace",
        ns,
        "--num-agents",
        str(AGENTS),
        "--checkpoint",
        str(checkpoint),
        "--episodes",
        "1",
        "--max-steps",
        str(steps),
        "--step-hz",
        "15",
        "--action-timeout",
        "20",
        "--instruction",
        "collect the red boxes",
        "--record",
        str(bag),
        "--gif",
        str(gif),
        "--timeout",
        "240",
        "--domain-id",
        domain,
    ]
    out = subprocess.run(
        cmd,
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=300,
        env=dict(os.environ, PYTHONUNBUFFERED="1"),
    ).stdout
    assert "1 episode(s)" in out and "Traceback" not in out, out[-4000:]
    assert out.count("instruction: ") == 1 and "sent again" not in out, out  # said once
    assert "Loading weights" not in out and "stale" not in out, out

    counts: Counter[str] = Counter()
    clocks, maps, markers, frames, diags = [], [], [], [], {}
    for topic, _, msg in read_bag(bag):
        counts[topic] += 1
        if topic == CLOCK.name:
            clocks.append(_ns(msg.clock))
        elif topic == qualify(ns, MAP.name):
            maps.append(msg)
        elif topic == qualify(ns, MARKERS.name):
            markers.append(msg)
        elif topic == qualify(ns, RENDER.name):
            frames.append(msg)
        elif topic == DIAGNOSTICS.name:
            for s in msg.status:
                diags.setdefault(s.name, []).append(status_to_dict(s))
    assert maps and markers and frames, dict(counts)
    # sim time: one tick a step (sim_step_s 0.1), none lost, never back
    assert clocks == sorted(clocks) and all(c % STEP_NS == 0 for c in clocks)
    assert set(range(1, steps + 1)) <= {c // STEP_NS for c in clocks}
    assert {f"{ns}/sim", f"{ns}/language", f"{ns}/policy"} <= set(diags), sorted(diags)
    for name in ("sim", "language", "policy"):
        assert all(d["level"] in (OK, WARN) for d in diags[f"{ns}/{name}"]), diags[f"{ns}/{name}"]
    assert int(diags[f"{ns}/language"][-1]["values"]["readings served"]) >= 1
    assert int(diags[f"{ns}/policy"][-1]["values"]["actions sent"]) >= AGENTS
    # one frame: the map, the markers and the render agree
    cells = np.array(maps[-1].data, dtype=np.int8).reshape(20, 20)
    for m in markers:
        assert m.markers[0].action == 3  # DELETEALL: each is the whole scene
        placed = [x for x in m.markers if x.ns in ("objects", "agents", "views")]
        assert all(x.header.frame_id == "map" for x in placed)
        assert sum(x.ns == "agents" for x in placed) == AGENTS
        for x in placed:
            if x.ns == "objects":
                assert cells[int(x.pose.position.y), int(x.pose.position.x)] == 0
    assert maps[-1].header.frame_id == "map" and frames[-1].header.frame_id == "map"
    assert frames[-1].width >= 480 and frames[-1].height > frames[-1].width
    from PIL import Image

    with Image.open(gif) as image:
        assert image.size[0] >= 480


def test_an_answer_crossing_a_reset_is_no_error():
    """After a reset (here: the reset service) the answers to the last observation before it
    still arrive; they were reported as 'stale action ignored' errors at each restart."""
    from std_srvs.srv import Trigger

    ns = fresh_namespace("late")
    sim = start_sim(ns, num_agents=1, max_steps=500, action_timeout=30.0)
    client = FleetClient(1, namespace=ns, node_name="late_client")
    talk = Node("late_talk", namespace=ns)
    nodes = [client, talk]
    try:
        assert spin_until(nodes, lambda: client.status is not None, 30), sim.output()
        pub = talk.create_publisher(String, READING.name, READING.profile())
        pub.publish(
            String(
                data=Reading(
                    "collect the balls", kinds=(("red", "ball"), ("blue", "ball"))
                ).to_json()
            )
        )
        assert spin_until(nodes, lambda: client.status["state"] == "running", 30)
        before = rc.Stamp(client.status["episode"], client.status["step"])
        reset = talk.create_client(Trigger, "reset")
        assert reset.wait_for_service(30)
        future = reset.call_async(Trigger.Request())
        assert spin_until(nodes, future.done, 30) and future.result().success
        assert spin_until(nodes, lambda: client.status["episode"] == before.episode + 1, 30)
        act = talk.create_publisher(String, ACTION.for_agent(0), ACTION.profile())
        assert spin_until(nodes, lambda: act.get_subscription_count() >= 1, 30)
        errors = client.status["error_count"]
        act.publish(String(data=rc.format_action("left", before)))  # the late answer
        old = rc.Stamp(before.episode, 99)  # any other old stamp still is an error
        act.publish(String(data=rc.format_action("left", old)))
        assert spin_until(nodes, lambda: client.status["error_count"] > errors, 30)
        spin_until(nodes, lambda: False, 0.5)
        # in order from one publisher: the late answer was served first, and was no error
        assert client.status["error_count"] == errors + 1, client.status["error"]
        assert "stale" in client.status["error"] and str(old) in client.status["error"]
    finally:
        for node in nodes:
            node.destroy_node()
        code, out = sim.stop()
    assert_clean_exit(code, out)
