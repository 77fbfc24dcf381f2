"""The reader end to end over ROS with the shipped reader and policy: a natural phrasing the
old grammar refused is carried out; a non-request is refused in the status and the fleet's
task does not change; killing and restarting any node, or two of them, never leaves the sim
and the policy on different instructions, and the fleet steps on the policy's actions again
within seconds of the restarted nodes being up."""

from __future__ import annotations

import os
import re
import signal
import time

import pytest
from rosfleet_util import (
    NodeProcess,
    assert_clean_exit,
    fresh_namespace,
    ros_context,
    spin_until,
    start_language,
    start_sim,
)

from findshape_ros.tools.client import FleetClient
from findshape_sim.grammar import InstructionError, parse_instruction

NATURAL = "Team, I need every red box picked up, and grab the blue balls too"
RESUME_S = 45.0  # generous for a loaded CI machine; the fleet usually moves on in 1-3 s
READY_S = 150.0  # a node's start-up (imports, weights): 3-5 s idle, 20-40 s at load 6-8
CATCH_UP_S = 3.0  # for the sim's status to reach a just-created language node
READY = {"sim": "sim ready", "language": "language ready", "policy": "policy ready"}
# Kill/restart matrix: each round kills and restarts its groups one after the other (the
# nodes of a group together, restarted in the other order). [language] then [sim]: the sim
# killed and restarted a few seconds after the restarted language node is on the graph,
# while it loads its reader (10-40 s under load): neither holds the task when the sim comes
# back (it used to wait for an instruction for good). Not covered: the sim and the language
# node killed together, or the sim killed before the new language node exists: no survivor
# holds the instruction text.
RESTARTS = (
    [["language"]],
    [["policy"]],
    [["sim"]],
    [["language", "policy"]],
    [["policy", "sim"]],
    [["language"], ["sim"]],
)


def _resume_limit() -> float:
    """5 s from every node being up, on an idle machine; more under load (2 cores)."""
    return 5.0 * max(1.0, os.getloadavg()[0] / 2.0)


@pytest.fixture(scope="module", autouse=True)
def _ros():
    yield from ros_context()


def _policy(ns: str) -> NodeProcess:
    return NodeProcess("findshape_ros.policy_node", ns, {"log_period": 0.5, "greedy": True})


def _gate_in_use(policy: NodeProcess) -> str | None:
    found = re.findall(r"gate ([0-9a-f]{12}) in use", policy.output())
    return found[-1] if found else None


def _moving(client: FleetClient, timeout: float) -> bool:
    start = client.status.get("step", 0), client.status.get("episode", 0)
    return bool(
        spin_until(
            [client],
            lambda: (
                (client.status["step"], client.status["episode"]) != start
                and client.status["state"] == "running"
            ),
            timeout,
        )
    )


def _rosout_publishers(client: FleetClient) -> set[tuple[str, bytes]]:
    """(node name, endpoint GID) of the /rosout publishers in the client's namespace: every
    node has one from its creation on (for the language node: before its reader loads). A
    SIGKILLed node's stays in the graph until its lease runs out: compare GIDs, not names."""
    return {
        (info.node_name, bytes(info.endpoint_gid))
        for info in client.get_publishers_info_by_topic("/rosout")
        if info.node_namespace == client.get_namespace()
    }


def _created(client: FleetClient, names: list[str], before: set) -> bool:
    """Each named node is on the graph again, as a node that was not there ``before``."""
    new = {name for name, gid in _rosout_publishers(client) - before}
    return all(name in new for name in names)


def _all_up(procs: dict[str, NodeProcess]) -> bool:
    return all(READY[name] in p.output() for name, p in procs.items())


class _Steps:
    """The client's statuses, kept with their arrival times."""

    def __init__(self, client: FleetClient) -> None:
        self.client = client
        self.samples: list[tuple[float, str, int, int]] = []
        client.on_status = lambda st: self.samples.append(
            (time.monotonic(), st["run_id"], st["episode"], st["step"])
        )

    def stepping(self) -> bool:
        """On the policy's actions: 4 steps in the last second of one sim run's statuses
        (the sim's action_timeout of 1 s steps at most once a second without them)."""
        recent = [x for x in self.samples if x[0] >= time.monotonic() - 1.0]
        if len(recent) < 2 or recent[0][1] != recent[-1][1]:
            return False
        (_, _, e0, s0), (_, _, e1, s1) = recent[0], recent[-1]
        return e1 > e0 or s1 - s0 >= 4

    def resumed(self, iid: str, run_id: str | None, not_run_id: str | None) -> bool:
        """Running the instruction ``iid``, stepping, in sim run ``run_id`` (the same sim)
        or in any run but ``not_run_id`` (a restarted sim; the dead one's last status does
        not count)."""
        st = self.client.status
        return (
            st["state"] == "running"
            and st["instruction_id"] == iid
            and (run_id is None or st["run_id"] == run_id)
            and (not_run_id is None or st["run_id"] != not_run_id)
            and self.stepping()
        )


def test_operator_language_end_to_end_with_restarts():
    with pytest.raises(InstructionError):
        parse_instruction(NATURAL)  # the old grammar refused it
    ns = fresh_namespace("e2e_read")
    nodes = {
        "sim": lambda: start_sim(ns, num_agents=3, max_steps=200, action_timeout=1.0),
        "language": lambda: start_language(ns),
        "policy": lambda: _policy(ns),
    }
    procs = {name: make() for name, make in nodes.items()}
    client = FleetClient(3, namespace=ns, node_name="client")
    try:
        assert client.wait_for_subscribers(1, 90), procs["language"].output()
        client.send_instruction(NATURAL)  # reliable, volatile, depth 10: ros2 topic pub's QoS
        ok = spin_until(
            [client],
            lambda: any(
                e["success"] and e["instruction"] == NATURAL
                for e in (client.status or {}).get("recent_episodes") or []
            ),
            120,
        )
        assert ok, (client.status, procs["policy"].output()[-2000:])
        status = client.status
        assert status["reading"] == "collecting: blue balls, red boxes"
        iid = status["instruction_id"]
        assert _gate_in_use(procs["policy"]) == iid

        episode = client.status["episode"]
        client.send_instruction("make me a sandwich")
        assert spin_until(
            [client],
            lambda: (
                "not a request" in ((client.status or {}).get("refusal") or {}).get("reason", "")
            ),
            20,
        ), client.status
        assert client.status["instruction_id"] == iid
        assert client.status["episode"] >= episode  # the same task goes on
        assert _moving(client, RESUME_S)

        steps = _Steps(client)
        for groups in RESTARTS:
            run_id = client.status["run_id"]
            nodes_before = _rosout_publishers(client)
            for k, victims in enumerate(groups):
                if k:  # the nodes just restarted exist (the language node: still loading)
                    last = groups[k - 1]
                    assert spin_until(
                        [client], lambda n=last, b=nodes_before: _created(client, n, b), 60
                    ), last
                    spin_until([client], lambda: False, CATCH_UP_S)  # the sim's status gets there
                nodes_before = _rosout_publishers(client)
                for name in victims:
                    procs[name].proc.send_signal(signal.SIGKILL)
                    procs[name].proc.wait(10)
                spin_until([client], lambda: False, 0.5)
                for name in reversed(victims):  # restart in the other order
                    procs[name] = nodes[name]()
            new_sim = any("sim" in victims for victims in groups)
            assert spin_until([client], lambda: _all_up(procs), READY_S), (
                groups,
                {n: p.output()[-800:] for n, p in procs.items()},
            )
            same, dead = (None, run_id) if new_sim else (run_id, None)
            up, limit = time.monotonic(), _resume_limit()
            ok = spin_until(
                [client],
                lambda s=same, d=dead: (
                    steps.resumed(iid, s, d) and _gate_in_use(procs["policy"]) == iid
                ),
                limit,
            )
            took = time.monotonic() - up
            assert ok, (
                groups,
                f"not resumed {took:.1f} s after every node was up (limit {limit:.1f} s)",
                client.status,
                {n: p.output()[-1500:] for n, p in procs.items()},
            )
            assert client.status["instruction_id"] == iid
    finally:
        client.destroy_node()
        for name, p in procs.items():
            code, out = p.stop(signal.SIGINT)
            if name != "sim":  # a sim killed mid-step may leave a half-sent frame; fine
                assert_clean_exit(code, out)
