"""The simulator node, in its own process, with a language node (the only reader of
instruction text; in the test process here, ``rosfleet_util.LocalLanguage``, so the encoder
loads once per session) against an rclpy node in the test.

Covers: waiting before an instruction, lockstep stepping on stamped actions, refusals and the
bad-input corpus on every subscribed topic (the node stays up and serves the next good input),
a flood of 1,000 instructions/s, a repeated instruction (no reset) and the reset service, a
policy restarted mid-episode, a sim restarted under a running policy (nodes in any order),
rate mode, ``on_instruction:=keep``, bad parameters.
"""

from __future__ import annotations

import json
import signal
import time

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

from findshape_ros import ros_common as rc
from findshape_ros.tools.client import FleetClient
from findshape_ros.topics import ACTION, INSTRUCTION, REFUSED, STATUS, STATUS_QUEUE


@pytest.fixture(scope="module", autouse=True)
def _ros():
    yield from ros_context()


def test_policy_restart_and_sim_restart():
    """A policy restarted mid-episode resumes acting; a sim restarted under a running policy
    starts a new episode that the policy acts in (so the nodes start in any order)."""
    ns = fresh_namespace("restart")
    policy = ScriptedPolicy(2, ns, lambda a, s: "left", name="policy_a")  # before the sim
    lang = local_language(ns)
    sim = start_sim(
        ns, num_agents=2, instruction="collect the boxes", action_timeout=5.0, republish_period=0.3
    )
    client = FleetClient(2, namespace=ns, node_name="client")
    assert spin_until([client, policy], lambda: (client.status or {}).get("step", 0) >= 5, 90), (
        sim.output()
    )
    run_id = client.status["run_id"]
    policy.destroy_node()
    spin_until([client], lambda: False, 0.3)
    step = client.status["step"]
    assert spin_until([client], lambda: False, 0.5) is False
    assert client.status["step"] == step  # lockstep waits for the missing answers
    policy = ScriptedPolicy(2, ns, lambda a, s: "right", name="policy_b")
    assert spin_until([client, policy], lambda: client.status["step"] >= step + 5, 10)
    assert_clean_exit(*sim.stop(signal.SIGTERM))
    seen = len(policy.seen)
    sim = start_sim(ns, num_agents=2, instruction="collect the balls")
    assert spin_until(
        [client, policy],
        lambda: client.status["run_id"] != run_id and client.status["step"] >= 3,
        90,
    ), sim.output()
    assert client.status["episode"] == 0 and client.status["instruction"] == "collect the balls"
    # the new sim's first observation reached the policy (status comes at most 10/s, so by
    # now the sim may be many steps further)
    assert any(s.episode == 0 and s.step == 0 for _, s in policy.seen[seen:])
    policy.destroy_node()
    client.destroy_node()
    assert_clean_exit(*sim.stop(signal.SIGINT))
    assert_clean_exit(*lang.stop(signal.SIGINT))


def test_rate_mode_keep_and_timeout():
    """rate: steps at rate_hz with the latest commands (silent agents stay still);
    on_instruction:=keep changes the task without a reset."""
    ns = fresh_namespace("rate")
    lang = local_language(ns)
    sim = start_sim(
        ns,
        num_agents=2,
        step_mode="rate",
        rate_hz=40.0,
        on_instruction="keep",
        instruction="collect the red objects",
        max_steps=10_000,
    )
    client = FleetClient(2, namespace=ns, node_name="client")
    assert spin_until([client], lambda: (client.status or {}).get("step", 0) >= 5, 90), sim.output()
    t0, s0 = time.monotonic(), client.status["step"]
    spin_until([client], lambda: False, 1.0)
    rate = (client.status["step"] - s0) / (time.monotonic() - t0)
    assert 15 < rate < 60, rate
    episode, step = client.status["episode"], client.status["step"]
    text = "collect the blue objects"
    assert _send_and_wait(client, text, lambda: client.status["instruction"] == text)
    assert client.status["episode"] == episode and client.status["step"] >= step
    assert client.status["task"] == [{"shape": "na", "color": "blue"}]
    client.destroy_node()
    assert_clean_exit(*sim.stop(signal.SIGINT))
    assert_clean_exit(*lang.stop(signal.SIGINT))


def test_lockstep_timeout_moves_on_without_a_policy():
    ns = fresh_namespace("timeout")
    lang = local_language(ns)
    sim = start_sim(
        ns,
        num_agents=1,
        action_timeout=0.1,
        max_steps=5,
        auto_reset=True,
        instruction="collect the balls",
    )
    client = FleetClient(1, namespace=ns, node_name="client")
    ok = spin_until([client], lambda: (client.status or {}).get("episodes_done", 0) >= 1, 90)
    assert ok, sim.output()
    # Discovery can take long enough for a few 0.5 s episodes to pass before the first status
    # arrives: every one of them must have run its 5 steps on timeouts alone.
    last = client.status["last_episode"]
    assert last["steps"] == 5 and last["success"] is False
    assert last["episode"] == client.status["episodes_done"] - 1
    assert client.status["recent_episodes"][-1] == last  # oldest first
    assert all(e["steps"] == 5 and e["success"] is False for e in client.status["recent_episodes"])
    client.destroy_node()
    assert_clean_exit(*sim.stop(signal.SIGINT))
    assert_clean_exit(*lang.stop(signal.SIGINT))


def test_bad_parameters_exit_with_one_line():
    sim = start_sim(fresh_namespace("bad"), step_mode="sideways")
    sim.proc.wait(20)
    code, out = sim.stop()
    assert code == 2, out
    assert "step_mode='sideways'" in out and "Traceback" not in out


# Writable sim parameters; the sim reads each where it is used, so a new value takes effect
# at once (test_parameters_set_at_runtime... shows it for max_step_hz).
SIM_WRITABLE = {"max_step_hz", "action_timeout", "republish_period", "auto_reset", "render_tile"}


def test_parameter_types_are_enforced_in_process():
    from rclpy.parameter import Parameter

    from findshape_ros.sim_node import SimNode

    ns = fresh_namespace("ptypes")
    sim = SimNode(
        namespace=ns,
        parameter_overrides=[  # integers for doubles: converted
            Parameter("rate_hz", value=20),
            Parameter("max_step_hz", value=50),
            Parameter("render", value=False),
        ],
    )
    try:
        for name in ("rate_hz", "max_step_hz"):
            value = sim.get_parameter(name).value
            assert isinstance(value, float) and value in (20.0, 50.0), (name, value)
        names = sim.list_parameters([], 0).names
        writable = {
            n
            for n, d in zip(names, sim.describe_parameters(names), strict=True)
            if not d.read_only and n != "use_sim_time"
        }
        assert writable == SIM_WRITABLE
        cases = [
            ("max_step_hz", 5000, "0..1000"),  # an integer out of range passed before
            ("max_step_hz", 5000.0, "1000"),
            ("max_step_hz", -1, "0..1000"),
            ("action_timeout", "fast", "double"),  # a string for a double was stored raw
            ("action_timeout", True, "double"),
            ("action_timeout", float("nan"), "3600"),
            ("republish_period", [1.0, 2.0], "double"),
            ("render_tile", 8.5, "INTEGER"),
            ("render_tile", 1000, "64"),
            ("auto_reset", 1, "BOOL"),
            ("size", 30, "read-only"),
            ("step_mode", "rate", "read-only"),
        ]
        for name, value, words in cases:
            before = sim.get_parameter(name).value
            result = sim.set_parameters([Parameter(name, value=value)])[0]
            assert not result.successful, (name, value)
            assert words in result.reason, (name, value, result.reason)
            assert sim.get_parameter(name).value == before
        result = sim.set_parameters([Parameter("max_step_hz", Parameter.Type.NOT_SET)])[0]
        assert not result.successful and sim.has_parameter("max_step_hz")
        for name, value in [
            ("max_step_hz", 500),
            ("action_timeout", 0),
            ("republish_period", 2),
            ("auto_reset", False),
            ("render_tile", 8),
        ]:
            result = sim.set_parameters([Parameter(name, value=value)])[0]
            assert result.successful, (name, result.reason)
            got = sim.params[name]
            assert got == value and type(got) is type(sim.get_parameter(name).value), name
        assert isinstance(sim.params["max_step_hz"], float)
        # `ros2 param describe` still says double after an integer was set
        assert sim.describe_parameter("max_step_hz").type == Parameter.Type.DOUBLE.value
    finally:
        sim.destroy_node()


def test_parameters_set_at_runtime_are_typed_and_take_effect():
    """`ros2 param set /fleet/sim max_step_hz 5000` used to pass (an integer: no range check)
    and stop the sim with ~100 errors/s; `action_timeout fast` was stored raw."""
    from rclpy.parameter import Parameter
    from rclpy.parameter_client import AsyncParameterClient

    ns = fresh_namespace("params")
    lang = local_language(ns)  # reads the sim's instruction parameter
    sim = start_sim(ns, num_agents=1, instruction="collect the balls", max_steps=100_000)
    client = FleetClient(1, namespace=ns, node_name="client")
    policy = ScriptedPolicy(1, ns, lambda a, s: "left")
    params = AsyncParameterClient(client, f"{ns}/sim")
    nodes = [client, policy]
    try:
        assert spin_until(
            nodes,
            lambda: params.services_are_ready() and (client.status or {}).get("step", 0) >= 5,
            90,
        ), sim.output()

        def set_param(name, value):
            future = params.set_parameters([Parameter(name, value=value)])
            assert spin_until(nodes, future.done, 10), name
            return future.result().results[0]

        errors = client.status["error_count"]
        for name, value, words in [
            ("max_step_hz", 5000, "0..1000"),
            ("action_timeout", "fast", "double"),
        ]:
            result = set_param(name, value)
            assert not result.successful and words in result.reason, result
        result = set_param("max_step_hz", 20)  # an integer for a double: converted
        assert result.successful, result.reason
        future = params.get_parameters(["max_step_hz"])
        assert spin_until(nodes, future.done, 10)
        value = future.result().values[0]
        assert value.type == Parameter.Type.DOUBLE.value and value.double_value == 20.0
        spin_until(nodes, lambda: False, 0.3)
        t0, s0 = time.monotonic(), client.status["step"]
        spin_until(nodes, lambda: False, 2.0)
        rate = (client.status["step"] - s0) / (time.monotonic() - t0)
        assert 2 < rate < 30, rate  # stepping, at the new cap
        assert client.status["error_count"] == errors, client.status["error"]
    finally:
        policy.destroy_node()
        client.destroy_node()
        assert_clean_exit(*sim.stop(signal.SIGINT))
        assert_clean_exit(*lang.stop())


def test_status_is_rate_limited_and_no_episode_end_is_missed():
    """The sim published a status on every step (~300/s with a fast policy) into a depth-1
    queue, so `ros2 topic echo` lost messages: now at most 10/s, plus one at once on each
    episode end and each new episode, and every finished episode still reaches a reader."""
    import json

    ns = fresh_namespace("status_rate")
    lang = local_language(ns)  # reads the sim's instruction parameter
    sim = start_sim(ns, num_agents=1, instruction="collect the balls", max_steps=30)
    received: list[dict] = []
    watcher = Node("status_watcher", namespace=ns)
    watcher.create_subscription(
        String,
        STATUS.name,
        lambda m: received.append(json.loads(m.data)),
        STATUS.profile(STATUS_QUEUE),
    )
    policy = ScriptedPolicy(1, ns, lambda a, s: "left")  # turning: episodes time out
    nodes = [watcher, policy]
    try:
        assert spin_until(nodes, lambda: received and received[-1]["episodes_done"] >= 1, 90), (
            sim.output()
        )
        start, t0 = len(received), time.monotonic()
        spin_until(nodes, lambda: False, 3.0)
        elapsed = time.monotonic() - t0
        window = received[start:]
        first, last = received[start - 1], received[-1]
        episodes = last["episodes_done"] - first["episodes_done"]
        steps = (last["episodes_done"] - first["episodes_done"]) * 30 + last["step"] - first["step"]
        assert steps > 40, steps  # the policy kept the sim busy, or the count means nothing
        assert len(window) <= 10 * (elapsed + 0.3) + 2 * episodes + 2, (
            len(window),
            steps,
            episodes,
            elapsed,
        )
        finished = {e["episode"] for s in received for e in s["recent_episodes"]}
        assert set(range(last["episodes_done"])) <= finished, (last["episodes_done"], finished)
        assert last["last_episode"]["episode"] == last["episodes_done"] - 1
    finally:
        policy.destroy_node()
        watcher.destroy_node()
        assert_clean_exit(*sim.stop(signal.SIGINT))
        assert_clean_exit(*lang.stop())


# The tests that share the module's ``suite`` come last: a module-scoped fixture lives
# until the module ends, and an idle sim still costs a fifth of a core.


@pytest.fixture(scope="module")
def suite():
    """One sim (3 agents, lockstep, a long action timeout) shared by the corpus tests."""
    ns = fresh_namespace("sim")
    sim = start_sim(ns, num_agents=3, max_steps=500)
    lang = local_language(ns)
    client = FleetClient(3, watch_observations=True, namespace=ns, node_name="client")
    raw = Node("raw_publisher", namespace=ns)
    assert spin_until([client], lambda: client.status is not None, 20), sim.output()
    assert client.wait_for_subscribers(1, 60), lang.output()
    yield ns, sim, client, raw
    client.destroy_node()
    raw.destroy_node()
    assert_clean_exit(*lang.stop(signal.SIGINT))
    assert_clean_exit(*sim.stop(signal.SIGINT))


def _send_and_wait(client: FleetClient, text: str, predicate, timeout: float = 5.0):
    assert client.wait_for_subscribers(1, 10)
    client.send_instruction(text)
    return spin_until([client], predicate, timeout)


def test_waits_for_instruction_first(suite):
    client = suite[2]
    status = client.status
    assert status["state"] == "waiting"
    assert status["message"] == "waiting for instruction"
    assert status["episode"] == 0 and status["step"] == 0
    assert set(status) == set(rc.STATUS_FIELDS)
    assert not client.observation_counts  # nothing published before an instruction


def test_lockstep_steps_on_stamped_actions(suite):
    ns, sim, client, _ = suite
    text = "collect the red boxes and the blue balls"
    ok = _send_and_wait(client, text, lambda: (client.status or {}).get("instruction") == text)
    assert ok, sim.output()
    status = client.status
    assert status["state"] == "running" and status["instruction_id"] == rc.instruction_id(text)
    assert status["task"] == [{"shape": "box", "color": "red"}, {"shape": "ball", "color": "blue"}]
    assert status["targets_left"] >= 2
    start = status["episode"]
    policy = ScriptedPolicy(3, ns, lambda a, s: "left")  # turning never ends an episode
    assert spin_until([client, policy], lambda: (client.status or {}).get("step", 0) >= 10, 10)
    # every agent saw every step, in order, and the stamps name the running episode
    for agent in range(3):
        steps = [s.step for a, s in policy.seen if a == agent and s.episode == start]
        assert steps[:10] == list(range(10)), steps
    policy.destroy_node()


def _refusal(client: FleetClient) -> dict:
    return (client.status or {}).get("refusal") or {}


def test_refusals_and_bad_instructions_change_nothing(suite):
    _, sim, client, raw = suite
    text = "pick up all the green objects"
    assert _send_and_wait(client, text, lambda: client.status["instruction"] == text)
    episode = client.status["episode"]
    garbage_pub = raw.create_publisher(String, INSTRUCTION.name, INSTRUCTION.profile())
    spin_until([client, raw], lambda: garbage_pub.get_subscription_count() >= 1, 10)
    corpus = {
        "": "empty",
        "   \n\t ": "empty",
        "x" * 100_000: "100000 characters",
        "collect the purple balls": "purple",
        "pick up the triangles": "triangles",
        "make me a sandwich": "",
        "how many red boxes are there?": "",
        "\x01\ufffd\u202e\U0001f600 boxes": "UTF-8",  # (a NUL would end the string)
        "drop table instructions; --": "",
    }
    refused: list[dict] = []
    sub = raw.create_subscription(
        String, REFUSED.name, lambda m: refused.append(json.loads(m.data)), REFUSED.profile()
    )
    for text, expected in corpus.items():
        before = len(refused)
        client.send_instruction(text)
        ok = spin_until([client, raw], lambda b=before: len(refused) > b, 10)
        assert ok, (text[:40], sim.output()[-1500:])
        assert refused[-1]["refused"] and expected in refused[-1]["reason"], refused[-1]
        # the sim shows it, and the fleet's task did not change
        assert spin_until(
            [client], lambda r=refused[-1]: _refusal(client).get("reason") == r["reason"], 5
        ), client.status
        assert client.status["instruction"] == "pick up all the green objects"
        assert client.status["episode"] == episode
    # bytes that are no std_msgs/String at all: refused as not text
    before = len(refused)
    garbage_pub.publish(b"\x00\x01\x00\x00\xff\xff\xff\x7fgarbage")
    assert spin_until([client, raw], lambda: len(refused) > before, 10)
    assert "UTF-8" in refused[-1]["reason"]
    assert client.status["instruction"] == "pick up all the green objects"
    raw.destroy_subscription(sub)
    # still alive, still serving
    text = "Team, I need every red box picked up, and grab the blue balls too"
    assert _send_and_wait(client, text, lambda: client.status["instruction"] == text)
    assert client.status["reading"] == "collecting: blue balls, red boxes"
    assert client.status["kinds"] == [["blue", "ball"], ["red", "box"]]
    assert client.status["error"] is None
    assert sim.alive()
    raw.destroy_publisher(garbage_pub)


def test_a_repeated_instruction_does_not_reset_and_reset_does(suite):
    from std_srvs.srv import Trigger

    _ns, _sim, client, raw = suite
    text = "collect the yellow balls and the blue boxes"
    assert _send_and_wait(client, text, lambda: client.status["instruction"] == text)
    episode = client.status["episode"]
    for _ in range(3):
        client.send_instruction(text)
        spin_until([client], lambda: False, 0.3)
    assert client.status["episode"] == episode
    cli = raw.create_client(Trigger, "reset")
    assert cli.wait_for_service(10)
    future = cli.call_async(Trigger.Request())
    assert spin_until([client, raw], lambda: future.done(), 10)
    assert future.result().success, future.result().message
    assert spin_until([client], lambda: client.status["episode"] == episode + 1, 5)
    raw.destroy_client(cli)


def test_bad_actions_are_reported(suite):
    ns, sim, client, raw = suite
    text = "collect the yellow balls"
    assert _send_and_wait(client, text, lambda: client.status["instruction"] == text)
    assert spin_until([client], lambda: client.observations.get(0) is not None, 5)
    pub = raw.create_publisher(String, ACTION.for_agent(1), ACTION.profile())
    assert spin_until([client, raw], lambda: pub.get_subscription_count() >= 1, 10)
    current = rc.Stamp(client.status["episode"], client.status["step"])
    stale = rc.Stamp(current.episode, max(current.step - 1, 0))
    if stale == current:
        stale = rc.Stamp(max(current.episode - 1, 0), 99)
    corpus = [
        ("jump", "unknown action"),
        ("", "unknown action"),
        ("forward@nonsense", "stamp"),
        ("f" * 10_000, "characters"),
        (f"left@{stale}", "stale"),
        (f"left@{current.episode}/{current.step + 5}", "future"),
    ]
    for text, expected in corpus:
        before = client.status["error_count"]
        pub.publish(String(data=text))
        ok = spin_until([client], lambda b=before: client.status["error_count"] > b, 5)
        assert ok, (text[:40], sim.output()[-2000:])
        assert expected in client.status["error"] and "agent 1" in client.status["error"]
    before = client.status["error_count"]
    pub.publish(b"\x00\x01\x00\x00\xff\xff\xff\x7f")
    assert spin_until([client], lambda: client.status["error_count"] > before, 5)
    assert "malformed" in client.status["error"]
    assert client.status["step"] == current.step  # none of that moved the world
    # good actions still step it; a bare name means "the current step"
    policy = ScriptedPolicy(3, ns, lambda a, s: "right")
    assert spin_until([client, policy], lambda: client.status["step"] >= current.step + 3, 10)
    policy.destroy_node()
    raw.destroy_publisher(pub)
    assert sim.alive()


def test_instruction_flood(suite):
    """1,000 instructions/s for 5 s, most of them bad: the sim keeps up, the status ends on
    the last good one, and the sim serves what comes after."""
    _, sim, client, _ = suite
    assert client.wait_for_subscribers(1, 10)
    good = ["collect the red balls", "collect the blue boxes", "collect the green balls"]
    sent, last_good, t0 = 0, None, time.monotonic()
    while time.monotonic() - t0 < 5.0:
        for _ in range(10):
            if sent % 10 == 0:
                last_good = good[(sent // 10) % len(good)]
                client.send_instruction(last_good)
            else:
                client.send_instruction(f"collect the flurb number {sent}")
            sent += 1
        spin_until([client], lambda: False, 0.0)
        behind = sent - (time.monotonic() - t0) * 1000
        if behind > 0:
            time.sleep(behind / 1000)
    for i in range(4):  # end on bad ones
        client.send_instruction(f"gather the {i} wugs")
    assert sent >= 4500
    # The language node keeps only the newest pending text, so which good instruction of the
    # flood (if any) was read depends on timing; what must hold is that nothing broke.
    assert sim.alive()
    text = "collect the red boxes"
    assert _send_and_wait(client, text, lambda: client.status["instruction"] == text, 10)


def test_an_idle_sim_sleeps_and_a_reading_wakes_it():
    """The 100 Hz service timer runs only while there is something to serve: waiting for a
    reading it is cancelled (an idle sim's wake-ups cost 27% of a core), a reading wakes it
    and the episode starts."""
    from rclpy.executors import SingleThreadedExecutor

    from findshape_ros.sim_node import SimNode
    from findshape_ros.topics import READING
    from findshape_sim.reading import Reading

    ns = fresh_namespace("idle")
    sim = SimNode(namespace=ns)
    test = Node("idle_test", namespace=ns)
    pub = test.create_publisher(String, READING.name, READING.profile())
    exe = SingleThreadedExecutor()
    for node in (sim, test):
        exe.add_node(node)
    try:
        end = time.monotonic() + 30
        while not sim._service_timer.is_canceled() and time.monotonic() < end:
            exe.spin_once(timeout_sec=0.05)
        assert sim._service_timer.is_canceled() and sim.state == rc.WAITING
        while not pub.get_subscription_count() and time.monotonic() < end:
            exe.spin_once(timeout_sec=0.05)
        pub.publish(
            String(data=Reading("collect the red boxes", kinds=(("red", "box"),)).to_json())
        )
        while sim.state != rc.RUNNING and time.monotonic() < end:
            exe.spin_once(timeout_sec=0.05)
        assert sim.state == rc.RUNNING and not sim._service_timer.is_canceled()
    finally:
        exe.shutdown()
        if hasattr(sim, "close"):
            sim.close()
        sim.destroy_node()
        test.destroy_node()


def test_a_step_cap_steps_when_the_step_is_due_not_on_the_next_tick():
    """``max_step_hz`` 50 gave 34 steps/s with a fast policy: answers that came early waited
    for the 10 ms service tick after the step was due. Now a timer is set to that moment."""
    from rclpy.parameter import Parameter
    from rclpy.serialization import serialize_message

    from findshape_ros.sim_node import SimNode
    from findshape_sim.reading import Reading

    sim = SimNode(
        namespace=fresh_namespace("cap"),
        parameter_overrides=[
            Parameter("num_agents", value=2),
            Parameter("max_step_hz", value=20.0),
            Parameter("render", value=False),
        ],
    )
    try:
        reading = Reading("collect the red boxes", kinds=(("red", "box"),))
        sim._on_reading_raw(serialize_message(String(data=reading.to_json())))
        sim._service()
        assert sim.state == rc.RUNNING
        for step in range(4):  # the first is due at once: no step before it
            stamp = sim.stamp
            for agent in (0, 1):  # at once: 50 ms before the step is due
                sim._on_action(agent, serialize_message(String(data=f"left@{stamp}")))
            if step == 0:
                assert sim.stamp.step == stamp.step + 1
                continue
            assert sim.stamp == stamp and not sim._cap_timer.is_canceled(), step
            due = sim._cap_timer.time_until_next_call() / 1e9
            assert 0.0 < due <= 0.05, due
            sim._service()  # a service tick before then does not step
            assert sim.stamp == stamp
            time.sleep(due)
            sim._capped_step()  # what the timer calls
            assert sim.stamp.step == stamp.step + 1 and sim._cap_timer.is_canceled(), step
    finally:
        sim.destroy_node()
