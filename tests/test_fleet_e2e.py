"""End to end: scripts/fleet.py starts the three nodes as processes; an instruction sent
with ``ros2 topic pub``'s default QoS runs episodes; the bag holds every topic with counts
that agree with the steps taken; Ctrl-C and SIGTERM end everything cleanly.

Uses an untrained checkpoint (``findshape_policy.untrained``), so it tests the wiring, not
the skill: episodes advance, every agent acts, nothing is lost.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from collections import Counter, defaultdict
from pathlib import Path

import pytest
import rclpy
from rosfleet_util import (
    ROOT,
    ScriptedPolicy,
    fresh_namespace,
    ros_context,
    spin_until,
)
from std_msgs.msg import String

from findshape_ros import ros_common as rc
from findshape_ros.bag import bag_info, read_bag
from findshape_ros.tools.client import FleetClient
from findshape_ros.topics import (
    ACTION,
    GATING,
    INSTRUCTION,
    MAP,
    MARKERS,
    OBSERVATION,
    READING,
    RENDER,
    STATUS,
    qualify,
)

AGENTS = 3
FLEET = ROOT / "scripts" / "fleet.py"


@pytest.fixture(scope="module", autouse=True)
def _ros():
    yield from ros_context()


@pytest.fixture(scope="module")
def checkpoint(tmp_path_factory) -> Path:
    pytest.importorskip("torch")
    try:
        from findshape_policy.untrained import make_untrained_checkpoint
    except ImportError as e:
        pytest.skip(f"findshape_policy.untrained is not there yet: {e}")
    for module in ("findshape_ros.policy_node", "findshape_ros.language_node"):
        import importlib.util

        if importlib.util.find_spec(module) is None:
            pytest.skip(f"{module} is not there yet")
    return make_untrained_checkpoint(
        tmp_path_factory.mktemp("ckpt") / "untrained", num_agents=AGENTS
    )


def _fleet(ns: str, *args: str, new_session: bool = False) -> subprocess.Popen:
    cmd = [sys.executable, str(FLEET), "--namespace", ns, "--num-agents", str(AGENTS), *args]
    return subprocess.Popen(
        cmd,
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        start_new_session=new_session,
        env=dict(os.environ, PYTHONUNBUFFERED="1"),
    )


def _children_of(ns: str) -> list[str]:
    out = subprocess.run(["pgrep", "-af", f"__ns:={ns}"], capture_output=True, text=True)
    return [line for line in out.stdout.splitlines() if "pgrep" not in line]


def _wait_line(proc: subprocess.Popen, needle: str, timeout: float) -> list[str]:
    lines: list[str] = []
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        line = proc.stdout.readline()
        if not line:
            break
        lines.append(line)
        if needle in line:
            return lines
    raise AssertionError(f"no {needle!r} within {timeout} s:\n{''.join(lines)}")


def _per_episode_stamps(bag: Path, ns: str):
    """agent -> episode -> sorted steps, for observations and for actions."""
    obs: dict[int, dict[int, list[int]]] = defaultdict(lambda: defaultdict(list))
    act: dict[int, dict[int, list[int]]] = defaultdict(lambda: defaultdict(list))
    statuses = []
    counts: Counter[str] = Counter()
    for topic, _, msg in read_bag(bag):
        counts[topic] += 1
        rel = topic[len(ns) + 1 :]
        if rel.endswith("/observation"):
            _, stamp = rc.msg_to_obs(msg)
            obs[int(rel.split("/")[0][6:])][stamp.episode].append(stamp.step)
        elif rel.endswith("/action"):
            _, stamp = rc.parse_action(msg.data)
            act[int(rel.split("/")[0][6:])][stamp.episode].append(stamp.step)
        elif rel == STATUS.name:
            statuses.append(rc.msg_to_status(msg))
    return obs, act, statuses, counts


def test_fleet_runs_episodes_and_records_them(checkpoint, tmp_path):
    ns = fresh_namespace("e2e")
    bag, gif = tmp_path / "bag", tmp_path / "run.gif"
    proc = _fleet(
        ns,
        "--checkpoint",
        str(checkpoint),
        "--episodes",
        "2",
        "--max-steps",
        "25",
        "--action-timeout",
        "20",
        "--record",
        str(bag),
        "--gif",
        str(gif),
        "--timeout",
        "150",
        "--quiet",
    )
    client = FleetClient(AGENTS, watch_actions=True, namespace=ns, node_name="e2e_client")
    try:
        _wait_line(proc, "waiting for an instruction", 120)
        # what `ros2 topic pub --once <ns>/instruction std_msgs/msg/String ...` offers
        assert client.wait_for_subscribers(1, 60)  # the language node
        text = "collect the red boxes"
        client.send_instruction(text)
        ok = spin_until(
            [client],
            lambda: (
                (client.status or {}).get("episodes_done", 0) >= 1
                and all(client.action_counts[i] > 0 for i in range(AGENTS))
            ),
            60,
        )
        assert ok, (client.status, dict(client.action_counts))
        out, _ = proc.communicate(timeout=90)
    finally:
        client.destroy_node()
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, out
    assert "Traceback" not in out, out
    assert out.count("episode ") >= 2 and "2 episode(s)" in out, out
    assert not _children_of(ns)
    assert gif.is_file() and gif.stat().st_size > 1000

    info = bag_info(bag)
    carried = (INSTRUCTION, READING, GATING, STATUS, RENDER, MAP, MARKERS, OBSERVATION, ACTION)
    names = {qualify(ns, n) for t in carried for n in t.names(AGENTS)}
    assert names <= set(info), sorted(set(info) ^ names)
    obs, act, statuses, counts = _per_episode_stamps(bag, ns)
    assert counts[qualify(ns, INSTRUCTION.name)] == 1
    assert counts[qualify(ns, GATING.name)] >= 1
    assert counts[qualify(ns, RENDER.name)] >= 10
    finished = {e["episode"]: e["steps"] for s in statuses for e in s["recent_episodes"]}
    assert len(finished) >= 2, finished
    for episode, steps in finished.items():
        for agent in range(AGENTS):
            # one observation per step taken (none after the last), one answer to each
            assert obs[agent][episode] == list(range(steps)), (agent, episode)
            assert sorted(act[agent][episode]) == list(range(steps)), (agent, episode)


def test_fleet_ctrl_c_mid_run_exits_clean_with_a_complete_bag(checkpoint, tmp_path):
    ns = fresh_namespace("e2e_int")
    bag = tmp_path / "bag"
    proc = _fleet(
        ns,
        "--checkpoint",
        str(checkpoint),
        "--episodes",
        "0",
        "--instruction",
        "collect the balls",
        "--record",
        str(bag),
        "--quiet",
        "--timeout",
        "150",
        new_session=True,
    )
    try:
        _wait_line(proc, "instruction: 'collect the balls'", 120)
        time.sleep(2.0)
        os.killpg(proc.pid, signal.SIGINT)  # what Ctrl-C in a terminal does
        out, _ = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, out
    assert "SIGINT: stopping" in out and "Traceback" not in out, out
    assert not _children_of(ns)
    info = bag_info(bag)
    obs0 = qualify(ns, OBSERVATION.for_agent(0))
    assert info[obs0]["count"] > 0, info
    assert info["_version"] == 9


def test_fleet_sigterm_with_an_outside_policy(tmp_path):
    """--nodes sim,language: the policy runs elsewhere (here, in the test, named ``policy``: the
    node fleet.py's sim takes actions from); SIGTERM to the entry script ends its sim and
    closes the bag."""
    ns = fresh_namespace("e2e_term")
    bag = tmp_path / "bag"
    policy = ScriptedPolicy(
        AGENTS, ns, lambda a, s: "forward" if s.step % 3 else "right", name="policy"
    )
    proc = _fleet(
        ns,
        "--nodes",
        "sim,language",
        "--episodes",
        "0",
        "--instruction",
        "collect the green objects",
        "--record",
        str(bag),
        "--quiet",
        "--timeout",
        "120",
    )
    try:
        spin_until([policy], lambda: len(policy.seen) >= 3 * AGENTS, 60)
        assert len(policy.seen) >= 3 * AGENTS
        proc.send_signal(signal.SIGTERM)
        out, _ = proc.communicate(timeout=60)
    finally:
        policy.destroy_node()
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, out
    assert "SIGTERM: stopping" in out and "Traceback" not in out, out
    assert not _children_of(ns)
    obs, act, _, _ = _per_episode_stamps(bag, ns)
    for agent in range(AGENTS):
        assert len(obs[agent][0]) >= 3
        assert set(act[agent][0]) <= set(obs[agent][0])


class _LineCounter:
    """A stdout that counts the episode lines fleet.py prints and keeps nothing."""

    def __init__(self) -> None:
        self.episodes = 0

    def write(self, text: str) -> int:
        self.episodes += text.count("\repisode ")
        return len(text)

    def flush(self) -> None:
        pass


def test_fleet_memory_stays_bounded_over_many_episodes():
    """--episodes 0 kept every finished episode (about 1 KiB each) for the whole run."""
    import contextlib
    import importlib.util
    import tracemalloc

    spec = importlib.util.spec_from_file_location("fleet_script", FLEET)
    fleet = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(fleet)
    run = fleet.FleetRun(fleet.build_parser().parse_args(["--episodes", "0", "--quiet"]))

    def status(run_id: str, episode: int) -> dict:  # as the sim sends it: the last 8 episodes
        recent = [
            {
                "episode": e,
                "instruction": "collect the red boxes and the blue balls",
                "steps": 200,
                "collected": e % 3,
                "pickups": e % 5,
                "success": e % 2 == 0,
            }
            for e in range(max(0, episode - 7), episode + 1)
        ]
        return {
            "run_id": run_id,
            "error": None,
            "recent_episodes": recent,
            "last_episode": recent[-1],
            "state": "running",
            "episode": episode + 1,
        }

    out = _LineCounter()
    with contextlib.redirect_stdout(out):
        for e in range(500):
            run._on_status(status("run-a", e))
            run._on_status(status("run-a", e))  # the same status twice: counted once
        tracemalloc.start()
        try:
            before = tracemalloc.get_traced_memory()[0]
            for e in range(500, 5500):
                run._on_status(status("run-a", e))
            grown = tracemalloc.get_traced_memory()[0] - before
        finally:
            tracemalloc.stop()
        for e in range(10):  # the sim restarted: its episodes count from 0 again
            run._on_status(status("run-b", e))
    assert out.episodes == 5510
    assert grown < 100_000, f"{grown} bytes more after 5,000 episodes"


MALFORMED_STATUSES = [
    "42",
    '{"recent_episodes": 5}',
    "{not json",
    "[]",
    '{"state": "running", "recent_episodes": [5]}',
]


def test_client_drops_malformed_statuses_and_keeps_the_last_good_one():
    ns = fresh_namespace("badstatus")
    client = FleetClient(namespace=ns, node_name="client")
    pub_node = rclpy.create_node("status_faker", namespace=ns)
    pub = pub_node.create_publisher(String, STATUS.name, STATUS.profile())
    seen = []

    def handler(status):  # a watcher that breaks on one status must not end the spin
        seen.append(status)
        if len(seen) == 1:
            raise RuntimeError("watcher bug")

    client.on_status = handler
    try:
        assert spin_until([client, pub_node], lambda: pub.get_subscription_count() >= 1, 10)
        good = rc.make_status(
            state=rc.WAITING,
            message="waiting for instruction",
            instruction="",
            instruction_id="",
            task=[],
            task_text="",
            episode=0,
            step=0,
            max_steps=5,
            targets_left=0,
            collected=0,
            pickups=0,
            recent_episodes=[],
            episodes_done=0,
            run_id="ab12",
            num_agents=1,
            step_mode="lockstep",
            error_count=0,
        )
        pub.publish(rc.status_to_msg(good))
        assert spin_until([client, pub_node], lambda: client.status_count == 1, 10)
        for n, text in enumerate(MALFORMED_STATUSES, 1):  # one at a time: depth 1
            pub.publish(String(data=text))
            assert spin_until([client, pub_node], lambda n=n: client.bad_statuses == n, 10), text
        assert client.status["run_id"] == "ab12" and client.status_count == 1
        pub.publish(rc.status_to_msg(dict(good, step=1)))
        assert spin_until([client, pub_node], lambda: client.status_count == 2, 10)
        assert client.status["step"] == 1 and len(seen) == 2
    finally:
        pub_node.destroy_node()
        client.destroy_node()


def test_fleet_survives_malformed_statuses():
    """One '42' on the status topic used to end fleet.py (and every node with it)."""
    ns = fresh_namespace("e2e_badstatus")
    proc = _fleet(
        ns,
        "--nodes",
        "sim,language",
        "--episodes",
        "0",
        "--max-steps",
        "5",
        "--action-timeout",
        "0.05",
        "--instruction",
        "collect the balls",
        "--timeout",
        "120",
        "--quiet",
        "--log-level",
        "info",
    )
    node = rclpy.create_node("status_faker", namespace=ns)
    pub = node.create_publisher(String, STATUS.name, STATUS.profile())
    try:
        _wait_line(proc, "instruction: 'collect the balls'", 120)
        assert spin_until([node], lambda: pub.get_subscription_count() >= 1, 30)
        for text in MALFORMED_STATUSES:
            pub.publish(String(data=text))
            spin_until([node], lambda: False, 0.1)
        _wait_line(proc, "malformed status", 30)
        lines = _wait_line(proc, "episode ", 30)  # still counting the sim's episodes
        assert proc.poll() is None, "".join(lines)
        proc.send_signal(signal.SIGINT)
        out, _ = proc.communicate(timeout=60)
    finally:
        node.destroy_node()
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, out
    assert "Traceback" not in out and "SIGINT: stopping" in out, out
    assert not _children_of(ns)


def test_trained_policy_reaches_success_on_an_easy_instruction(tmp_path):
    """The shipped checkpoint, through the whole suite, in a small world: an instruction
    published with `ros2 topic pub`'s default QoS ends in a status that says success."""
    from findshape_policy.checkpoint import load_checkpoint

    load_checkpoint("default")  # the shipped policy must be there
    ns = fresh_namespace("e2e_trained")
    proc = _fleet(
        ns,
        "--checkpoint",
        "default",
        "--episodes",
        "0",
        "--size",
        "10",
        "--max-steps",
        "100",
        "--node-arg",
        "sim:num_balls:=3",
        "--node-arg",
        "sim:num_boxes:=3",
        "--timeout",
        "200",
        "--quiet",
    )
    client = FleetClient(AGENTS, watch_actions=True, namespace=ns, node_name="e2e_trained")
    try:
        _wait_line(proc, "waiting for an instruction", 120)
        assert client.wait_for_subscribers(1, 60)  # the language node
        client.send_instruction("collect the red balls")
        ok = spin_until(
            [client],
            lambda: any(e.get("success") for e in (client.status or {}).get("recent_episodes", [])),
            150,
        )
        assert ok, json.dumps(client.status)
        assert all(client.action_counts[i] > 0 for i in range(AGENTS))
    finally:
        client.destroy_node()
        proc.send_signal(signal.SIGINT)
        try:
            proc.communicate(timeout=60)
        except subprocess.TimeoutExpired:
            proc.kill()
    assert proc.returncode == 0


def test_respawn_starts_a_killed_node_again_and_the_run_goes_on(checkpoint):
    """--respawn: the policy node killed (SIGKILL) mid-run is started again, logged, and the
    episodes go on to the end without a new instruction."""
    ns = fresh_namespace("e2e_respawn")
    proc = _fleet(
        ns,
        *("--checkpoint", str(checkpoint), "--episodes", "3", "--max-steps", "20"),
        *("--respawn", "--respawn-delay", "0.2", "--timeout", "150", "--quiet"),
        *("--instruction", "collect the boxes"),
    )
    try:
        _wait_line(proc, "episode 1/3", 120)
        policy = [line for line in _children_of(ns) if "policy_node" in line]
        assert len(policy) == 1, _children_of(ns)
        os.kill(int(policy[0].split()[0]), signal.SIGKILL)
        _wait_line(proc, "respawn: the policy node exited with code -9", 30)
        _wait_line(proc, "respawn: started the policy node again", 30)
        out, _ = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, out
    assert "episode 3/3" in out and "Traceback" not in out, out
    assert not _children_of(ns)


class _DeadChild:
    def __init__(self, name: str) -> None:
        self.name = name
        self.proc = type("Proc", (), {"returncode": 1})()
        self.thread = type("Thread", (), {"join": lambda self, timeout=None: None})()


def _fleet_run(*argv: str):
    import importlib.util

    spec = importlib.util.spec_from_file_location("fleet_script", FLEET)
    fleet = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(fleet)
    return fleet, fleet.FleetRun(fleet.build_parser().parse_args(list(argv)))


def test_a_dead_node_ends_the_run_unless_respawn_and_a_crash_loop_ends_it_anyway(capsys):
    fleet, run = _fleet_run()
    with pytest.raises(fleet.Stop):
        run._on_death(_DeadChild("sim"))
    assert run.exit_code == 1 and "the sim node exited with code 1" in capsys.readouterr().err

    fleet, run = _fleet_run("--respawn", "--respawn-delay", "0.5")
    for _ in range(fleet.RESPAWN_LIMIT - 1):
        run._on_death(_DeadChild("policy"))
        assert run.exit_code == 0 and "policy" in run.respawn_at
    assert "starting it again in 0.5 s" in capsys.readouterr().out
    with pytest.raises(fleet.Stop):
        run._on_death(_DeadChild("policy"))
    assert run.exit_code == 1
    assert f"exited {fleet.RESPAWN_LIMIT} times" in capsys.readouterr().err
