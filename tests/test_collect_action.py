"""The ``collect`` action across processes: the sim, the language node (the shipped reader),
the policy (the shipped checkpoint) and the collect node each run as a process; this test
drives the action with rclpy's ActionClient, as ``ros2 action send_goal`` does.

A good instruction gets feedback, then a result; the same instruction again gets a fresh
episode (the sim's ``reset``), a non-request is refused with the reader's reason, a new goal
preempts the one under way, and a cancel stops the fleet. ``status_typed`` carries the JSON
status as a ``findshape_interfaces/msg/FleetStatus``. Timeouts are generous (a loaded
machine), and every wait polls a condition.
"""

from __future__ import annotations

import signal
import time

import pytest

Collect = pytest.importorskip(
    "findshape_interfaces.action", reason="findshape_interfaces is not built (make setup)"
).Collect

from action_msgs.msg import GoalStatus  # noqa: E402
from rclpy.action import ActionClient  # noqa: E402
from rclpy.node import Node  # noqa: E402
from rosfleet_util import (  # noqa: E402
    NodeProcess,
    assert_clean_exit,
    fresh_namespace,
    ros_context,
    spin_until,
    start_language,
    start_sim,
)

from findshape_interfaces.msg import FleetStatus  # noqa: E402
from findshape_ros import ros_common as rc  # noqa: E402
from findshape_ros.collect_node import candidate_ids, status_to_typed  # noqa: E402
from findshape_ros.tools.client import FleetClient  # noqa: E402
from findshape_ros.topics import DIAGNOSTICS, OBSERVATION, STATUS, STATUS_QUEUE  # noqa: E402
from findshape_sim.tasks import instruction_id  # noqa: E402

R = Collect.Result
UP_S = 180.0  # the language node and the policy load torch models: slow on a busy machine
RESULT_S = 120.0


@pytest.fixture(scope="module", autouse=True)
def _ros():
    yield from ros_context()


class Operator(Node):
    """An action client and a typed-status subscriber, spun by ``spin_until``."""

    def __init__(self, namespace: str) -> None:
        super().__init__("operator", namespace=namespace)
        self.action = ActionClient(self, Collect, "collect")
        self.typed: list[FleetStatus] = []
        self.create_subscription(
            FleetStatus, "status_typed", self.typed.append, STATUS.profile(STATUS_QUEUE)
        )
        self.client = FleetClient(0, namespace=namespace, node_name="operator_status")
        from diagnostic_msgs.msg import DiagnosticArray

        self.diagnostics: list = []
        self.create_subscription(DiagnosticArray, DIAGNOSTICS.name,
                                 lambda m: self.diagnostics.extend(m.status), 10)  # fmt: skip

    def send(self, text: str):
        """Send a goal; (goal handle, result future, feedback list) once accepted."""
        feedback: list = []
        future = self.action.send_goal_async(
            Collect.Goal(instruction=text), feedback_callback=lambda m: feedback.append(m.feedback)
        )
        assert spin_until(self.nodes, future.done, 60), f"goal {text!r} got no answer"
        handle = future.result()
        assert handle.accepted
        return handle, handle.get_result_async(), feedback

    def result(self, future, timeout: float = RESULT_S):
        assert spin_until(self.nodes, future.done, timeout), "no result"
        return future.result()

    @property
    def nodes(self) -> list[Node]:
        return [self, self.client]


@pytest.fixture(scope="module")
def fleet():
    ns = fresh_namespace("collect")
    procs = {
        # at most 20 steps/s: an episode of every object lasts long enough to preempt or
        # cancel it
        "sim": start_sim(ns, num_agents=3, max_steps=200, max_step_hz=20.0, action_timeout=1.0),
        "language": start_language(ns),
        "policy": NodeProcess("findshape_ros.policy_node", ns, {"greedy": True, "log_period": 0.5}),
        "collect": NodeProcess("findshape_ros.collect_node", ns, {"log_period": 0.2}),
    }
    op = Operator(ns)
    try:

        def waiting() -> list[str]:
            checks = {
                "collect": op.action.server_is_ready(),
                "language": op.client.instruction_pub.get_subscription_count() >= 1,
                "sim": op.client.status is not None,
                "policy": op.count_subscribers(f"{ns}/{OBSERVATION.for_agent(2)}") >= 1,
            }
            return [name for name, ok in checks.items() if not ok]

        spin_until(op.nodes, lambda: not waiting(), UP_S)
        assert not waiting(), (waiting(), {n: p.output()[-800:] for n, p in procs.items()})
        yield op, procs
    finally:
        outputs = {}
        for name, p in procs.items():
            outputs[name] = p.stop()
        op.client.destroy_node()
        op.destroy_node()
        code, out = outputs["collect"]
        assert_clean_exit(code, out)


def test_candidate_ids_match_the_readers_normalisation():
    from findshape_language.text import normalize_instruction

    for text in [
        "collect the red boxes",
        "  Collect   THE red boxes ",
        "\ufeffcollect\x00 the ｒｅｄ boxes",
        "x" * 600,
    ]:
        try:
            clean = normalize_instruction(text)
        except ValueError:
            clean = text[:500]
        assert instruction_id(clean) in candidate_ids(text), text


def test_status_to_typed_takes_any_json_object():
    msg = status_to_typed(
        {
            "state": "running",
            "kinds": [["red", "box"], "bad"],
            "episode": "x",
            "recent_episodes": [{"episode": 2, "success": True}, 5],
            "refusal": {"id": "ab", "reason": "nope"},
            "collected": -3,
        }
    )
    assert msg.state == "running" and [(k.color, k.shape) for k in msg.reading.kinds] == [
        ("red", "box")
    ]
    assert msg.episode == 0 and msg.collected == 0 and msg.last_episode.episode == -1
    assert [e.episode for e in msg.recent_episodes] == [2] and msg.recent_episodes[0].success
    assert msg.refusal.refused and msg.refusal.reason == "nope"
    with pytest.raises(ValueError):
        status_to_typed([1, 2])


def test_good_instruction_feedback_then_result(fleet):
    op, procs = fleet
    _, future, feedback = op.send("collect the red boxes")
    response = op.result(future)
    result = response.result
    assert feedback, procs["collect"].output()[-2000:]
    assert result.reason in (R.REASON_DONE, R.REASON_TIMED_OUT), result
    assert result.words == "collecting: red boxes"
    assert feedback[0].words == "collecting: red boxes"
    assert result.steps > 0 and result.episode >= 0
    assert max(f.step for f in feedback) <= result.steps
    if result.reason == R.REASON_DONE:
        assert response.status == GoalStatus.STATUS_SUCCEEDED and result.success
        assert result.collected >= 1 and 0 < result.precision <= 1
    else:
        assert response.status == GoalStatus.STATUS_ABORTED and not result.success
    # the same instruction again: a fresh episode of it, not the old one
    _, future, feedback = op.send("Collect the RED boxes")
    again = op.result(future).result
    assert again.reason in (R.REASON_DONE, R.REASON_TIMED_OUT), again
    assert again.episode > result.episode, (again, result)
    assert "serves it already" in procs["collect"].output()


def test_typed_status_mirrors_the_json_status(fleet):
    op, _ = fleet
    assert spin_until(
        op.nodes,
        lambda: (
            op.typed
            and op.client.status
            and op.typed[-1].run_id == op.client.status["run_id"]
            and op.typed[-1].reading.id
        ),
        30,
    )
    last, status = op.typed[-1], op.client.status
    assert last.num_agents == 3 and last.max_steps == 200
    assert last.reading.words == status["reading"] and last.reading.id == status["instruction_id"]
    assert [[k.color, k.shape] for k in last.reading.kinds] == status["kinds"]


def test_diagnostics_from_the_collect_node(fleet):
    op, _ = fleet
    name = f"{op.get_namespace()}/collect"
    assert spin_until(op.nodes, lambda: any(d.name == name for d in op.diagnostics), 30)
    last = next(d for d in reversed(op.diagnostics) if d.name == name)
    assert last.level == b"\x00", (last.message, last.values)  # OK: the sim's status flows
    assert {kv.key for kv in last.values} >= {"goal", "goals done", "status age s"}


def test_refused_instruction(fleet):
    op, _ = fleet
    _, future, feedback = op.send("make me a sandwich")
    response = op.result(future, 60)
    assert response.status == GoalStatus.STATUS_ABORTED
    result = response.result
    assert result.reason == R.REASON_REFUSED, result
    assert "not a request" in result.refusal and not result.success
    assert not feedback


def test_new_goal_preempts_the_old_one(fleet):
    op, _procs = fleet
    _, first, feedback = op.send("collect all the balls and boxes")  # 20 objects
    assert spin_until(op.nodes, lambda: feedback or first.done(), RESULT_S)
    assert not first.done(), first.result().result  # 20 steps/s: it cannot be over yet
    _, second, feedback2 = op.send("collect the red balls")
    old = op.result(first, 60)
    assert old.result.reason == R.REASON_PREEMPTED, old.result
    assert old.status == GoalStatus.STATUS_ABORTED
    new = op.result(second)
    assert new.result.reason in (R.REASON_DONE, R.REASON_TIMED_OUT), new.result
    assert new.result.words == "collecting: red balls" and feedback2


def test_cancel_stops_the_fleet(fleet):
    op, _ = fleet
    handle, future, feedback = op.send("collect all the balls and boxes")
    assert spin_until(op.nodes, lambda: feedback or future.done(), RESULT_S)
    assert not future.done(), future.result().result
    cancel = handle.cancel_goal_async()
    assert spin_until(op.nodes, cancel.done, 30)
    response = op.result(future, 60)
    assert response.status == GoalStatus.STATUS_CANCELED, response.result
    assert response.result.reason == R.REASON_CANCELLED
    # the fleet stopped: the sim waits, not running
    assert spin_until(op.nodes, lambda: op.client.status["state"] == rc.DONE, 30), op.client.status
    assert response.result.steps < 200


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_signals_end_the_collect_node_quietly_in_any_state(sig):
    """Exit 0 within 2 s, no traceback, gone from the graph, 10 times per signal: idle, and
    with a goal under way (one waiting for a sim that is not there, in a worker thread)."""
    ns = fresh_namespace("collect_sig")
    op = Node("sig_operator", namespace=ns)
    action = ActionClient(op, Collect, "collect")
    try:
        for i in range(10):
            proc = NodeProcess("findshape_ros.collect_node", ns)
            state = ("idle", "goal")[i % 2]
            assert spin_until(
                [op], lambda p=proc: "collect ready" in p.output() or not p.alive(), 60
            ), proc.output()
            if state == "goal":
                assert spin_until([op], action.server_is_ready, 30)
                # a server that just appeared may miss a request sent the moment it is seen
                # (DDS matches the two directions of a service one at a time): ask again
                for _ in range(6):
                    sent = action.send_goal_async(Collect.Goal(instruction="collect the red "
                                                               "boxes"))  # fmt: skip
                    if spin_until([op], sent.done, 5):
                        break
                assert sent.done() and sent.result().accepted
                assert spin_until([op], lambda p=proc: "goal 'collect" in p.output(), 10)
            t0 = time.monotonic()
            code, out = proc.stop(sig, timeout=15)
            took = time.monotonic() - t0
            assert_clean_exit(code, out)
            assert took < 2.0, (state, took, out[-1500:])
            # and it left the graph (a participant not destroyed lingers for its 20 s lease)
            gone = spin_until([op], lambda: ("collect", ns) not in
                              op.get_node_names_and_namespaces(), 5)  # fmt: skip
            assert gone, (state, "the stopped node is still in the graph")
    finally:
        action.destroy()
        op.destroy_node()


def test_docs_list_the_collect_nodes_parameters_and_reasons():
    """docs/ros.md's collect section names every parameter with its default and range, and
    every result reason, as the code has them."""
    import re
    from pathlib import Path

    from findshape_ros.collect_node import _parameters

    text = (Path(__file__).resolve().parents[1] / "docs" / "ros.md").read_text()
    section = text.split("## The collect action", 1)[1].split("### The interface package")[0]
    rows = {
        m[1]: (float(m[2]), m[3])
        for m in re.finditer(r"^\| `(\w+)` \| ([\d.]+) \| ([\d.]+\.\.[\d.]+) \|", section, re.M)
    }
    params = _parameters()
    assert set(rows) == set(params), (sorted(rows), sorted(params))
    for name, (default, descriptor) in params.items():
        r = descriptor.floating_point_range[0]
        assert rows[name] == (default, f"{r.from_value:g}..{r.to_value:g}"), name
    reasons = {v for k, v in vars(R).items() if k.startswith("REASON_")}
    assert reasons == set(re.findall(r"^\| `([a-z ]+)` \| [A-Z]+ \|", section, re.M))
