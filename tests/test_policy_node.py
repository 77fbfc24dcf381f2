"""The policy node: its lean forward, its message handling, and a crash mid-episode.

In-process (the node spun beside a test node that plays sim and language over DDS): acting
only once a gate is in, one stamped action per observation, duplicates re-answered, stale
stamps ignored, the bad-input corpus on ``gating`` and every ``agent_<i>/observation``,
following the sim status's instruction id, the ``paper`` variant waiting for a full step,
start-up errors. Cross-process: policy started before the sim, SIGKILLed mid-episode and
restarted; acting resumes in the same episode; SIGINT/SIGTERM end it with exit 0.
"""

from __future__ import annotations

import json
import signal
import time

import numpy as np
import pytest
import torch
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.serialization import deserialize_message, serialize_message
from rosfleet_util import (
    NodeProcess,
    assert_clean_exit,
    fresh_namespace,
    ros_context,
    spin_until,
    start_sim,
)
from std_msgs.msg import Float32MultiArray, MultiArrayDimension, String, UInt8MultiArray

from findshape_policy.acting import plain_kernels
from findshape_policy.checkpoint import CheckpointError
from findshape_policy.loaded_policy import PolicyBundle
from findshape_policy.untrained import make_untrained_checkpoint
from findshape_ros import ros_common as rc
from findshape_ros.cdr import cdr_string, obs_cdr, parse_observation_cdr, string_cdr
from findshape_ros.policy_node import PolicyNode
from findshape_ros.topics import ACTION, GATING, OBSERVATION, READING, STATUS, STATUS_QUEUE
from findshape_sim.reading import Reading

A = 3
TEXT = "collect the red boxes"
READY_S = 150.0  # a policy process's start-up: a few s idle, 30-50 s with two busy loops


@pytest.fixture(scope="module", autouse=True)
def _ros():
    yield from ros_context()


@pytest.fixture(scope="module")
def checkpoints(tmp_path_factory):
    root = tmp_path_factory.mktemp("ckpt")
    made = {
        v: make_untrained_checkpoint(root / v, variant=v)
        for v in ("gated_attention", "paper", "concat", "blind")
    }
    for stage in ("cells", "features"):
        made[f"gated_attention/{stage}"] = make_untrained_checkpoint(
            root / stage, variant="gated_attention", gate_stage=stage
        )
    for paper_input in ("onehot", "table"):
        made[f"paper/{paper_input}"] = make_untrained_checkpoint(
            root / f"paper_{paper_input}", variant="paper", paper_input=paper_input
        )
    return made


CHECKPOINTS = [
    "gated_attention",
    "gated_attention/cells",
    "gated_attention/features",
    "paper",
    "paper/onehot",
    "paper/table",
    "concat",
    "blind",
    "shipped",
]


# ----------------------------------------------------------------------------- lean path
@pytest.mark.parametrize("variant", CHECKPOINTS)
def test_lean_forward_matches_the_model(checkpoints, variant):
    bundle = PolicyBundle.load("default" if variant == "shipped" else checkpoints[variant])
    policy = bundle.model.policy
    cond = bundle.gater().condition(TEXT)
    acting = bundle.acting(A)
    acting.set_condition(None if variant == "blind" else cond)
    rng = np.random.default_rng(0)
    memory = policy.initial_memory(1, A)
    for _ in range(3):  # a few steps, so the memory path is compared too
        obs = np.zeros((A, 7, 7, 6), np.uint8)
        obs[..., 0] = rng.integers(0, 6, (A, 7, 7))
        obs[..., 1] = rng.integers(0, 5, (A, 7, 7))
        obs[..., 2] = rng.integers(0, 5, (A, 7, 7))
        obs[..., 3] = rng.integers(0, 2, (A, 7, 7))
        with torch.no_grad():
            c = None if variant == "blind" else torch.from_numpy(cond)[None]
            dist, _, memory = policy(torch.from_numpy(obs)[None], c, memory)
        with torch.inference_mode(), plain_kernels():  # as the node runs it
            logits = acting.logits_agents(torch.from_numpy(obs), list(range(A)))
        assert torch.allclose(torch.softmax(logits, -1), dist.probs[0], atol=1e-5)
        assert torch.allclose(acting.memory, memory, atol=1e-5)
        assert float(torch.softmax(logits, -1)[:, 0].max()) == 0.0  # "still" masked


def test_fast_observation_parser_matches_the_generic_one():
    rng = np.random.default_rng(1)
    for v in (3, 7, 9):
        obs = rng.integers(0, 5, (v, v, 6)).astype(np.uint8)
        for stamp in (rc.Stamp(0, 0), rc.Stamp(12, 345), rc.Stamp(10**11, 7)):
            raw = serialize_message(rc.obs_to_msg(obs, stamp))
            got = parse_observation_cdr(raw, (v, v, 6))
            assert got is not None and np.array_equal(got[0], obs) and got[1] == stamp
            assert parse_observation_cdr(raw, (v, v, 5)) is None
            assert all(
                parse_observation_cdr(raw[:cut], (v, v, 6)) is None for cut in range(0, len(raw), 5)
            )
    # what the fast path does not take goes the generic way (no stamp, other labels)
    assert parse_observation_cdr(serialize_message(rc.obs_to_msg(obs)), (9, 9, 6)) is None
    for text in ("forward@3/17", "left", "", "héllo"):
        raw = serialize_message(String(data=text))
        assert string_cdr(text) == raw and cdr_string(raw) == text
    for bad in (
        b"",
        b"\x00\x01\x00\x00\x05\x00\x00\x00ab\x00",
        b"\x00\x00\x00\x00\x01\x00\x00\x00\x00",
        b"\x00\x01\x00\x00\x03\x00\x00\x00abc",
        b"\x00\x01\x00\x00\x02\x00\x00\x00\xff\x00",
    ):
        assert cdr_string(bad) is None, bad  # short, big-endian, no NUL, not UTF-8


def test_observation_bytes_read_back_as_the_message_obs_to_msg_builds():
    """The sim writes each observation's bytes itself (~75 us per agent per step through
    rclpy's message objects): rclpy's reader must see exactly ``obs_to_msg``'s message
    (the bytes may differ only in alignment padding, which Fast CDR leaves unset)."""
    rng = np.random.default_rng(2)
    for v, c in ((7, 6), (3, 6), (9, 5), (1, 1)):
        obs = rng.integers(0, 5, (v, v, c)).astype(np.uint8)
        for stamp in (rc.Stamp(0, 0), rc.Stamp(3, 17), rc.Stamp(1234, 99999), rc.Stamp(10**11, 7)):
            raw = obs_cdr(obs, stamp)
            got, want = deserialize_message(raw, UInt8MultiArray), rc.obs_to_msg(obs, stamp)
            assert got == want, (v, c, stamp)
            assert len(raw) == len(serialize_message(want))
            back = parse_observation_cdr(raw, (v, v, c))
            assert back is not None and np.array_equal(back[0], obs) and back[1] == stamp


# ----------------------------------------------------------------------------- in-process
class FakeSuite(Node):
    """Plays sim and language: publishes gates, observations and status; records actions."""

    def __init__(self, namespace: str, num_agents: int = A) -> None:
        super().__init__("fake_suite", namespace=namespace)
        self.gate_pub = self.create_publisher(Float32MultiArray, GATING.name, GATING.profile())
        self.status_pub = self.create_publisher(String, STATUS.name, STATUS.profile())
        self.obs_pubs = [
            self.create_publisher(UInt8MultiArray, OBSERVATION.for_agent(i), OBSERVATION.profile())
            for i in range(num_agents)
        ]
        self.actions: list[tuple[int, str]] = []
        for i in range(num_agents):
            self.create_subscription(
                String,
                ACTION.for_agent(i),
                lambda m, i=i: self.actions.append((i, m.data)),
                ACTION.profile(),
            )

    def send_obs(self, agent: int, stamp: rc.Stamp | None, obs: np.ndarray | None = None):
        self.obs_pubs[agent].publish(rc.obs_to_msg(_obs() if obs is None else obs, stamp))

    def send_step(self, stamp: rc.Stamp) -> None:
        for i in range(len(self.obs_pubs)):
            self.send_obs(i, stamp)

    def send_gate(self, gate: np.ndarray, text: str | None = TEXT, labels=("feature",)):
        self.gate_pub.publish(rc.gating_to_msg(gate, labels, instruction=text))

    def answers(self, stamp: rc.Stamp) -> dict[int, str]:
        out = {}
        for agent, text in self.actions:
            code, s = rc.parse_action(text)
            if s == stamp:
                out[agent] = rc.action_name(code)
        return out


def _obs(kind: int = 1) -> np.ndarray:
    obs = np.zeros((7, 7, 6), np.uint8)
    obs[..., 0] = kind
    obs[6, 3, 3] = 1
    return obs


def _gate(seed: int = 0, size: int = 32) -> np.ndarray:
    return np.random.default_rng(seed).random(size).astype(np.float32)


def _policy(ns: str, checkpoint, **params) -> PolicyNode:
    values = {"checkpoint": str(checkpoint), "num_agents": A, "log_period": 0.0, **params}
    return PolicyNode(
        namespace=ns, parameter_overrides=[Parameter(k, value=v) for k, v in values.items()]
    )


@pytest.fixture()
def pair(checkpoints):
    ns = fresh_namespace("pol")
    suite = FakeSuite(ns)
    policy = _policy(ns, checkpoints["gated_attention/cells"])  # a gate of 32 "feature"s
    nodes = [suite, policy]
    assert spin_until(
        nodes,
        lambda: (
            all(p.get_subscription_count() for p in suite.obs_pubs)
            and suite.gate_pub.get_subscription_count()
            and all(p.get_subscription_count() for p in policy.action_pubs)
        ),
        10,
    )
    yield suite, policy, nodes
    policy.destroy_node()
    suite.destroy_node()


def test_waits_for_a_gate_then_answers_every_agent(pair):
    suite, policy, nodes = pair
    s0 = rc.Stamp(0, 0)
    suite.send_step(s0)
    spin_until(nodes, lambda: False, 0.5)
    assert suite.actions == [] and policy.active_gate is None
    suite.send_gate(_gate())
    assert spin_until(nodes, lambda: len(suite.answers(s0)) == A, 5), suite.actions
    assert policy.active_gate == rc.instruction_id(TEXT)
    for step in range(1, 6):  # one action per agent per observation, stamped with its step
        s = rc.Stamp(0, step)
        suite.send_step(s)
        assert spin_until(nodes, lambda s=s: len(suite.answers(s)) == A, 5)
    assert len(suite.actions) == 6 * A
    assert all(name != "still" for name in suite.answers(rc.Stamp(0, 3)).values())
    assert policy.forward_passes <= 6 * A


def test_duplicates_are_reanswered_and_stale_stamps_ignored(pair):
    suite, policy, nodes = pair
    suite.send_gate(_gate())
    s = rc.Stamp(2, 7)
    suite.send_obs(1, s)
    assert spin_until(nodes, lambda: 1 in suite.answers(s), 5)
    first = suite.answers(s)[1]
    passes = policy.forward_passes
    suite.send_obs(1, s)  # the sim re-publishing: same answer, memory not stepped again
    assert spin_until(nodes, lambda: sum(a == 1 for a, _ in suite.actions) == 2, 5)
    assert suite.actions[-1] == (1, f"{first}@{s}") and policy.forward_passes == passes
    bad = policy.bad_inputs
    for stale in (rc.Stamp(2, 6), rc.Stamp(1, 50)):
        suite.send_obs(1, stale)
    assert spin_until(nodes, lambda: policy.bad_inputs == bad + 2, 5)
    assert len(suite.actions) == 2
    nxt = rc.Stamp(2, 8)
    suite.send_obs(1, nxt)
    assert spin_until(nodes, lambda: 1 in suite.answers(nxt), 5)
    suite.send_obs(0, None)  # a bare observation gets a bare action
    assert spin_until(nodes, lambda: any(a == 0 and "@" not in t for a, t in suite.actions), 5)


def _obs_msg(data: bytes | list, dims: list[tuple[str, int]], offset: int = 0):
    msg = UInt8MultiArray()
    stride = int(np.prod([s for _, s in dims])) if dims else 0
    out = []
    for label, size in dims:
        out.append(MultiArrayDimension(label=label, size=size, stride=stride))
        stride = stride // size if size else 0
    msg.layout.dim = out
    msg.layout.data_offset = offset
    msg.data = bytes(data)
    return msg


def _garbage(msg_type, good) -> list[bytes]:
    raw = serialize_message(good)
    return [b"", b"\x00\x01\x00\x00\xff\xff\xff\x7f", raw[: len(raw) // 2], b"\x01" * 3]


def test_bad_observations_are_dropped_and_later_ones_served(pair):
    suite, policy, nodes = pair
    suite.send_gate(_gate())
    good = _obs()
    v, c = 7, 6
    lay = [("stamp/0/1", 1), ("row", v), ("col", v), ("channel", c)]
    corpus = [
        _obs_msg(good.tobytes()[:-10], lay),  # data shorter than the layout
        _obs_msg(good.tobytes(), [("stamp/0/1", 1), ("col", v), ("row", v), ("channel", c)]),
        _obs_msg(good.tobytes(), []),  # no layout at all
        _obs_msg(
            np.zeros((5, 5, 6), np.uint8).tobytes(),
            [("stamp/0/1", 1), ("row", 5), ("col", 5), ("channel", c)],
        ),  # wrong window
        _obs_msg(np.full((7, 7, 6), 9, np.uint8).tobytes(), lay),  # cell codes out of range
        _obs_msg(good.tobytes(), [("stamp/zz", 1), ("row", v), ("col", v), ("channel", c)]),
        _obs_msg(good.tobytes(), [("stamp/0/1", 4), ("row", v), ("col", v), ("channel", c)]),
        _obs_msg(good.tobytes(), lay, offset=10**6),
        _obs_msg(np.ones((7, 7, 6), np.float32).tobytes(), lay),  # float32 bytes as uint8
    ]
    raw = [serialize_message(m) for m in corpus] + _garbage(UInt8MultiArray, rc.obs_to_msg(good))
    for agent in range(A):  # one at a time: a burst over the depth-10 queue would lose some
        for n, blob in enumerate(raw):
            bad = policy.bad_inputs
            suite.obs_pubs[agent].publish(blob)
            assert spin_until(nodes, lambda bad=bad: policy.bad_inputs > bad, 5) or not blob, (
                agent,
                n,
                policy.last_error,
            )
    assert suite.actions == []
    s = rc.Stamp(0, 2)
    suite.send_step(s)
    assert spin_until(nodes, lambda: len(suite.answers(s)) == A, 5), policy.last_error


def test_bad_gates_are_dropped_and_the_last_good_one_kept(pair):
    suite, policy, nodes = pair
    suite.send_gate(_gate(1))
    assert spin_until(nodes, lambda: policy.active_gate is not None, 5)
    good_id = policy.active_gate
    bad_gates = [
        rc.gating_to_msg(_gate(2, 16), ("feature",), instruction="short gate"),
        rc.gating_to_msg(_gate(2, 64).reshape(2, 32), ("target", "feature"), instruction="2d"),
        rc.gating_to_msg(_gate(2), ("channel",), instruction="wrong label"),
        rc.gating_to_msg(np.full(32, np.nan, np.float32), ("feature",), instruction="nan"),
        Float32MultiArray(data=[0.5] * 32),  # no layout
    ]
    short = rc.gating_to_msg(_gate(2), ("feature",), instruction="truncated")
    short.data = short.data[:10]
    bad_gates.append(short)
    blobs = [serialize_message(m) for m in bad_gates]
    blobs += _garbage(Float32MultiArray, rc.gating_to_msg(_gate(), ("feature",)))
    for blob in blobs:  # transient_local depth 1: send one at a time so none is overwritten
        bad = policy.bad_inputs
        suite.gate_pub.publish(blob)
        assert spin_until(nodes, lambda bad=bad: policy.bad_inputs > bad, 5) or blob == b""
    assert policy.active_gate == good_id
    s = rc.Stamp(0, 0)
    suite.send_step(s)
    assert spin_until(nodes, lambda: len(suite.answers(s)) == A, 5)
    suite.send_gate(_gate(3), text="collect the blue balls")
    assert spin_until(
        nodes, lambda: policy.active_gate == rc.instruction_id("collect the blue balls"), 5
    )


def test_follows_the_instruction_in_the_sim_status(pair):
    suite, policy, nodes = pair
    x, y = "collect the red boxes", "florp the zibble"  # the sim refused y
    suite.status_pub.publish(
        rc.status_to_msg(
            rc.make_status(instruction=x, instruction_id=rc.instruction_id(x), run_id="aaaa")
        )
    )
    assert spin_until(nodes, lambda: policy.status_instruction == rc.instruction_id(x), 5)
    suite.send_gate(_gate(1), text=x)
    assert spin_until(nodes, lambda: policy.active_gate == rc.instruction_id(x), 5)
    suite.send_gate(_gate(2), text=y)
    assert spin_until(nodes, lambda: policy.latest_gate == rc.instruction_id(y), 5)
    assert policy.active_gate == rc.instruction_id(x)
    s = rc.Stamp(4, 4)
    suite.send_obs(0, s)
    assert spin_until(nodes, lambda: 0 in suite.answers(s), 5)
    suite.status_pub.publish(String(data="{not json"))
    suite.status_pub.publish(
        rc.status_to_msg(
            rc.make_status(instruction=y, instruction_id=rc.instruction_id(y), run_id="bbbb")
        )
    )
    assert spin_until(nodes, lambda: policy.active_gate == rc.instruction_id(y), 5)
    # the sim restarted (new run id): answered stamps are forgotten, 0/0 is served again
    s0 = rc.Stamp(0, 0)
    suite.send_obs(0, s0)
    assert spin_until(nodes, lambda: 0 in suite.answers(s0), 5)


def _writable(node) -> set[str]:
    names = node.list_parameters([], 0).names
    return {
        n
        for n, d in zip(names, node.describe_parameters(names), strict=True)
        if not d.read_only and n != "use_sim_time"
    }  # use_sim_time is rclpy's own


def test_parameters_are_typed_and_writable_ones_take_effect(pair):
    """`ros2 param set /fleet/policy stale_reset 0` was refused (an integer for a double) and
    `stale_reset 0.0` or a new log_period were accepted and ignored."""
    suite, policy, nodes = pair
    assert _writable(policy) == {"stale_reset", "log_period"}  # each is checked below
    suite.send_gate(_gate())
    s = rc.Stamp(2, 7)
    suite.send_obs(1, s)
    assert spin_until(nodes, lambda: 1 in suite.answers(s), 5)
    result = policy.set_parameters([Parameter("stale_reset", value=0)])[0]  # an integer
    assert result.successful, result.reason
    assert policy.get_parameter("stale_reset").value == 0.0
    assert isinstance(policy.get_parameter("stale_reset").value, float)
    older = rc.Stamp(0, 3)  # stale, and stale_reset is now 0: the agent starts over at once
    suite.send_obs(1, older)
    assert spin_until(nodes, lambda: 1 in suite.answers(older), 5), policy.last_error
    result = policy.set_parameters([Parameter("log_period", value=30)])[0]
    assert result.successful and policy.rlog.period == 30.0
    for name, value, words in [
        ("stale_reset", "soon", "double"),
        ("stale_reset", -1, "0..3600"),
        ("stale_reset", True, "double"),
        ("log_period", 1e9, "3600"),
        ("threads", 2, "read-only"),
        ("executor", "fast", "read-only"),
    ]:
        result = policy.set_parameters([Parameter(name, value=value)])[0]
        assert not result.successful, (name, value)
        assert words in result.reason, result.reason
    assert policy.get_parameter("stale_reset").value == 0.0 and policy.rlog.period == 30.0


def test_parameter_types_at_start(checkpoints):
    ck = checkpoints["blind"]
    policy = _policy("/x", ck, stale_reset=5, batch_wait=0)  # integers for doubles: converted
    try:
        assert policy.stale_reset == 5.0 and policy.batch_wait == 0.0
        assert isinstance(policy.get_parameter("batch_wait").value, float)
    finally:
        policy.destroy_node()
    for name, value, words in [
        ("stale_reset", "soon", "double"),
        ("batch_wait", 2.0, "0..1"),
        ("executor", "fast", "accepted events, single"),
    ]:
        with pytest.raises(ValueError, match=words):
            _policy("/x", ck, **{name: value})


def test_paper_waits_for_every_agent_of_a_step(checkpoints):
    ns = fresh_namespace("paper")
    suite = FakeSuite(ns)
    policy = _policy(ns, checkpoints["paper"])
    nodes = [suite, policy]
    try:
        assert spin_until(
            nodes, lambda: all(p.get_subscription_count() for p in suite.obs_pubs), 10
        )
        gate = np.random.default_rng(0).random((7, 7, 18)).astype(np.float32)
        suite.send_gate(gate, labels=("row", "col", "channel"))
        assert spin_until(nodes, lambda: policy.active_gate is not None, 5)
        suite.send_obs(0, rc.Stamp(0, 0))
        suite.send_obs(1, rc.Stamp(0, 0))
        suite.send_obs(0, rc.Stamp(0, 1))  # a newer step drops the partial one
        suite.send_obs(1, rc.Stamp(0, 1))
        spin_until(nodes, lambda: False, 0.5)
        assert suite.actions == []
        suite.send_obs(2, rc.Stamp(0, 1))
        assert spin_until(nodes, lambda: len(suite.answers(rc.Stamp(0, 1))) == A, 5)
        assert policy.forward_passes == 1 and len(suite.actions) == A
    finally:
        policy.destroy_node()
        suite.destroy_node()


def test_startup_errors_are_one_line(checkpoints, tmp_path):
    with pytest.raises(CheckpointError, match="no checkpoint"):
        _policy("/x", tmp_path / "missing")
    with pytest.raises(CheckpointError, match="trained for 3 agents"):
        _policy("/x", checkpoints["paper"], num_agents=5)
    proc = NodeProcess(
        "findshape_ros.policy_node",
        fresh_namespace("bad"),
        {"checkpoint": str(tmp_path / "missing")},
    )
    proc.proc.wait(60)
    code, out = proc.stop()
    assert code == 2 and "error: no checkpoint" in out and "Traceback" not in out, out


# ----------------------------------------------------------------------------- cross-process
def test_killed_and_restarted_mid_episode_resumes(checkpoints):
    """Policy started first, then the sim; SIGKILL the policy mid-episode, start another:
    the sim re-publishes the waiting observation and acting resumes in the same episode."""
    ns = fresh_namespace("restart")
    ck = str(checkpoints["gated_attention/cells"])
    params = {"checkpoint": ck, "num_agents": A, "log_period": 0.5}
    policy = NodeProcess("findshape_ros.policy_node", ns, params)
    sim = start_sim(
        ns,
        num_agents=A,
        max_steps=100_000,
        max_step_hz=40.0,
        action_timeout=0.0,
        republish_period=0.5,
    )
    test = Node("restart_test", namespace=ns)
    status: dict = {}
    test.create_subscription(
        String,
        STATUS.name,
        lambda m: status.update(json.loads(m.data)),
        STATUS.profile(STATUS_QUEUE),
    )
    gate_pub = test.create_publisher(Float32MultiArray, GATING.name, GATING.profile())
    # what a language node would publish: the reading the sim plays (the test is the reader)
    instr = test.create_publisher(String, READING.name, READING.profile())
    restarted = None
    try:
        gate_pub.publish(rc.gating_to_msg(_gate(), ("feature",), instruction=TEXT))
        assert spin_until([test], lambda: instr.get_subscription_count() >= 1, 30), sim.output()
        instr.publish(String(data=Reading(TEXT, kinds=(("red", "box"),)).to_json()))
        # start-up (torch, the weights, the text encoder) is not what is timed here
        assert spin_until([test], lambda: "policy ready" in policy.output(), READY_S), (
            policy.output()[-2000:]
        )
        assert spin_until([test], lambda: status.get("step", 0) >= 20, 40), (
            status,
            policy.output()[-2000:],
        )
        episode = status["episode"]
        policy.proc.send_signal(signal.SIGKILL)
        policy.proc.wait(10)
        spin_until([test], lambda: False, 0.5)
        frozen = status["step"]
        spin_until([test], lambda: False, 1.0)
        assert status["step"] == frozen  # no actions, no timeout: the sim waits
        restarted = NodeProcess("findshape_ros.policy_node", ns, params)
        assert spin_until([test], lambda: "policy ready" in restarted.output(), READY_S), (
            restarted.output()[-2000:]
        )
        assert spin_until([test], lambda: status.get("step", 0) >= frozen + 20, 40), (
            status,
            restarted.output()[-2000:],
        )
        assert status["episode"] == episode
        assert sim.alive() and restarted.alive()
        code, out = restarted.stop(signal.SIGTERM)
        assert_clean_exit(code, out)
    finally:
        test.destroy_node()
        policy.stop(signal.SIGKILL)
        if restarted is not None and restarted.alive():
            restarted.stop()
        assert_clean_exit(*sim.stop(signal.SIGINT))


def test_sigint_exits_cleanly_after_serving(checkpoints):
    ns = fresh_namespace("sigint")
    proc = NodeProcess(
        "findshape_ros.policy_node",
        ns,
        {"checkpoint": str(checkpoints["blind"]), "num_agents": A},
    )
    suite = FakeSuite(ns)
    try:
        assert spin_until(
            [suite],
            lambda: suite.obs_pubs[0].get_subscription_count() and "policy ready" in proc.output(),
            40,
        ), proc.output()
        s = rc.Stamp(0, 0)
        end = time.monotonic() + 20
        while 0 not in suite.answers(s) and time.monotonic() < end:  # blind: no gate needed
            suite.send_obs(0, s)
            spin_until([suite], lambda: 0 in suite.answers(s), 0.5)
        assert 0 in suite.answers(s), proc.output()
    finally:
        suite.destroy_node()
        assert_clean_exit(*proc.stop(signal.SIGINT))


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_a_signal_while_busy_stops_it_silently(checkpoints, sig):
    """Ctrl-C while the node was inside a callback logged an empty `[FATAL] Exception in
    'subscriptions' callback:` and a stack (the KeyboardInterrupt was raised in the callback,
    and rclpy's events executor logs what leaves one)."""
    ns = fresh_namespace("busy")
    proc = NodeProcess(
        "findshape_ros.policy_node",
        ns,
        {"checkpoint": str(checkpoints["blind"]), "num_agents": A},
    )
    suite = FakeSuite(ns)
    try:
        assert spin_until(
            [suite],
            lambda: (
                all(p.get_subscription_count() for p in suite.obs_pubs)
                and "policy ready" in proc.output()
            ),
            60,
        ), proc.output()
        raw = serialize_message(rc.obs_to_msg(_obs(), rc.Stamp(0, 0)))
        suite.obs_pubs[0].publish(raw)
        assert spin_until([suite], lambda: suite.actions, 20), proc.output()
        end, step = time.monotonic() + 1.0, 1  # a flood: the node is in a callback all along
        while time.monotonic() < end:
            for i in range(A):
                suite.send_obs(i, rc.Stamp(0, step))
            step += 1
        t0 = time.monotonic()
        code, out = proc.stop(sig)
        took = time.monotonic() - t0
    finally:
        suite.destroy_node()
        if proc.alive():
            proc.stop(signal.SIGKILL)
    assert_clean_exit(code, out)
    for noise in (
        "FATAL",
        "Exception in",
        "Error occurred",
        "context is invalid",
        "KeyboardInterrupt",
    ):
        assert noise not in out, out[-3000:]
    assert took < 10, took
