"""Every node exits 0 within 2 s of the first SIGINT or SIGTERM, with no traceback, in any
state: loading (before its "ready" line), waiting (ready, nothing to do) and busy (the sim
stepping, the language node reading a flood of instructions, the policy node answering a
flood of observations). Signals and states alternate over the repetitions.

``FINDSHAPE_SIGNAL_REPEATS`` sets the repetitions per node (default 3: each state once, in
``make test``); ``make signal-test`` runs 20 per node. The collect node's own test
(``tests/test_collect_action.py``) repeats it 10 times per signal; fleet.py's are in
``tests/test_fleet_e2e.py``.
"""

from __future__ import annotations

import json
import os
import random
import signal
import time

import numpy as np
import pytest
from rosfleet_util import (
    NodeProcess,
    assert_clean_exit,
    fresh_namespace,
    ros_context,
    spin_until,
    wait_for_signal_handler,
)
from std_msgs.msg import String, UInt8MultiArray

from findshape_ros import ros_common as rc
from findshape_ros.topics import INSTRUCTION, OBSERVATION, READING, STATUS
from findshape_sim.reading import Reading

REPEATS = int(os.environ.get("FINDSHAPE_SIGNAL_REPEATS", "3"))
STATES = ("loading", "waiting", "busy")
SIGNALS = (signal.SIGINT, signal.SIGTERM)
AGENTS = 3
EXIT_S = 2.0


@pytest.fixture(scope="module", autouse=True)
def _ros():
    yield from ros_context()


@pytest.fixture(scope="module")
def checkpoint(tmp_path_factory):
    from findshape_policy.untrained import make_untrained_checkpoint

    # blind: acts without a gate, so a flood of observations keeps it in its callbacks
    return make_untrained_checkpoint(tmp_path_factory.mktemp("ckpt") / "blind", variant="blind")


def _params(node: str, state: str, checkpoint) -> dict:
    if node == "sim":
        base = {"render": False, "num_agents": AGENTS, "action_timeout": 0.05}
        if state == "busy":  # steps on its own once it has a reading: no policy needed
            base.update(step_mode="rate", rate_hz=200.0)
        return base
    if node == "policy":
        return {"checkpoint": str(checkpoint), "num_agents": AGENTS}
    return {}


def _keep_busy(node: str, operator, until: float) -> None:
    """Work for the node until ``until``: instructions for the language node, observations
    for the policy node, a reading for the sim (which then steps at 200 Hz by itself; the
    status must say so)."""
    if node == "sim":
        status: dict = {}
        operator.create_subscription(
            String, STATUS.name, lambda m: status.update(json.loads(m.data)), STATUS.profile()
        )
        pub = operator.create_publisher(String, READING.name, READING.profile())
        pub.publish(
            String(data=Reading("collect the red boxes", kinds=(("red", "box"),)).to_json())
        )
        stepping = spin_until([operator], lambda: status.get("step", 0) >= 20, 30)
        assert stepping, status
        spin_until([operator], lambda: False, max(0.0, until - time.monotonic()))
        return
    if node == "language":
        pub = operator.create_publisher(String, INSTRUCTION.name, INSTRUCTION.profile())
        texts = ["collect the red boxes", "grab every ball except the green ones"]
        make = lambda i: String(data=f"{texts[i % 2]} {i}")  # noqa: E731
    elif node == "policy":
        pubs = [
            operator.create_publisher(
                UInt8MultiArray, OBSERVATION.for_agent(i), OBSERVATION.profile()
            )
            for i in range(AGENTS)
        ]
    i = 0
    while time.monotonic() < until:
        if node == "language":
            pub.publish(make(i))
        else:
            for p in pubs:
                p.publish(rc.obs_to_msg(_obs(), rc.Stamp(0, i)))
        i += 1
        time.sleep(0.002)


def _obs() -> np.ndarray:
    obs = np.zeros((7, 7, 6), np.uint8)
    obs[..., 0] = 1
    obs[6, 3, 3] = 1
    return obs


@pytest.mark.parametrize("node", ["sim", "language", "policy"])
def test_a_node_exits_quickly_and_quietly_on_a_signal_in_any_state(node, checkpoint):
    import rclpy

    rng = random.Random(node)
    ns = fresh_namespace(f"sig_{node}")
    operator = rclpy.create_node("signaller", namespace=ns)
    hit: list[str] = []
    try:
        for i in range(REPEATS):
            state, sig = STATES[i % len(STATES)], SIGNALS[(i // len(STATES) + i) % 2]
            proc = NodeProcess(f"findshape_ros.{node}_node", ns, _params(node, state, checkpoint))
            ready = f"{node} ready"
            if state == "loading":
                wait_for_signal_handler(proc.proc)  # the interpreter is up
                time.sleep(rng.uniform(0.0, 1.3))  # importing, loading weights or kernels
                if ready in proc.output():
                    state = "waiting"  # it was faster than that: counts as waiting
            else:
                end = time.monotonic() + 120
                while ready not in proc.output() and proc.alive() and time.monotonic() < end:
                    time.sleep(0.05)
                assert ready in proc.output(), proc.output()[-3000:]
                if state == "busy":
                    _keep_busy(node, operator, time.monotonic() + 1.0)
            hit.append(state)
            t0 = time.monotonic()
            code, out = proc.stop(sig, timeout=15)
            took = time.monotonic() - t0
            assert_clean_exit(code, out)
            for noise in ("FATAL", "Exception in", "KeyboardInterrupt"):
                assert noise not in out, (state, sig, out[-3000:])
            assert took < EXIT_S, (state, signal.Signals(sig).name, took, out[-1500:])
    finally:
        operator.destroy_node()
    assert set(hit) >= {"waiting", "busy"} or len(STATES) > REPEATS, hit


@pytest.mark.parametrize("sig", SIGNALS, ids=["SIGINT", "SIGTERM"])
def test_a_console_script_is_quiet_from_its_first_moment(sig):
    """``ros2 run findshape_ros sim_node`` runs ``findshape_ros.entry``: a signal while the
    node's module still imports exits 0 (SIGTERM there ended it with -15, SIGINT with a
    KeyboardInterrupt traceback from inside an import)."""
    import subprocess
    import sys

    ns = fresh_namespace("sig_entry")
    code = "from findshape_ros.entry import sim_node; sim_node()"
    proc = subprocess.Popen(
        [sys.executable, "-c", code, "--ros-args", "-r", f"__ns:={ns}"],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    wait_for_signal_handler(proc)  # our first lines ran: the imports have begun
    time.sleep(0.1)
    proc.send_signal(sig)
    out, _ = proc.communicate(timeout=15)
    assert_clean_exit(proc.returncode, out)


SLOW_NODE = """
import time
from rclpy.node import Node
from findshape_ros.runner import init_node_process, run_node

class Slow(Node):
    def __init__(self):
        super().__init__("slow")
        self.create_timer(0.05, self.work)

    def work(self):
        print("working", flush=True)
        time.sleep(60)  # a callback that does not return soon (numba compiling, say)

init_node_process(lambda: run_node(Slow))
"""


def test_a_signal_during_a_long_callback_still_exits_within_the_bar():
    """The orderly exit waits for the callback under way; the process's exit deadline
    (runner.EXIT_GRACE_S) ends it anyway: on a fresh clone the sim compiled its kernels in
    a callback for over 6 s under load, and a signal then took until the kill."""
    import subprocess
    import sys

    ns = fresh_namespace("sig_slow")
    for sig in SIGNALS:
        proc = subprocess.Popen(
            [sys.executable, "-c", SLOW_NODE, "--ros-args", "-r", f"__ns:={ns}"],
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
        )
        assert proc.stdout.readline().strip() == "working"
        t0 = time.monotonic()
        proc.send_signal(sig)
        out, _ = proc.communicate(timeout=15)
        took = time.monotonic() - t0
        assert_clean_exit(proc.returncode, out)
        assert took < EXIT_S, (signal.Signals(sig).name, took, out)


BIG_BUILD = """
import gc
import sys
import time
from rclpy.node import Node
from findshape_ros.runner import init_node_process, run_node

class Big(Node):
    def __init__(self):
        super().__init__("big")
        self.weights = [[i] for i in range(500_000)]  # the reader's heap, in small
        self.create_timer(0.05, lambda: print("waiting", flush=True))

    def close(self):
        print("frozen", gc.get_freeze_count(), flush=True)

init_node_process(lambda: run_node(Big))
"""


def test_what_the_build_made_is_left_out_of_the_exits_collection():
    """The busy language node took 2.16 s from a SIGINT to its exit under load (a loaded CI
    run failed the 2 s bar): the exit's full garbage collection walked torch's and the
    reader's heap for 0.55 s idle, holding the GIL, so the exit deadline could not fire
    either. A node process freezes what its build made; the exit collects only the rest."""
    import subprocess
    import sys

    ns = fresh_namespace("sig_big")
    proc = subprocess.Popen(
        [sys.executable, "-c", BIG_BUILD, "--ros-args", "-r", f"__ns:={ns}"],
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
    )  # fmt: skip
    assert proc.stdout.readline().strip() == "waiting"
    proc.send_signal(signal.SIGINT)
    out, _ = proc.communicate(timeout=15)
    assert_clean_exit(proc.returncode, out)
    frozen = int(next(line for line in out.splitlines() if line.startswith("frozen")).split()[1])
    assert frozen >= 500_000, out


SIGNAL_WHILE_BUILDING = """
import os
import signal
import time
from rclpy.node import Node
from findshape_ros.runner import init_node_process, run_node

def build():
    node = Node("building")
    try:
        os.kill(os.getpid(), signal.SIGINT)  # as if it landed inside torch's import
        time.sleep(5)
    except KeyboardInterrupt:
        print("raised into the loading code")
        raise
    return node

init_node_process(lambda: run_node(build))
"""


def test_a_signal_while_the_node_is_built_exits_without_raising_into_it():
    """Under load a SIGINT reached the language node while it imported torch inside its
    constructor: the KeyboardInterrupt raised there came out of pybind11 as a C++
    exception and aborted the process ("terminate called after throwing an instance of
    'pybind11::error_already_set'", exit -6; a stress round failed on it). A signal while a
    node process builds its node exits 0 at once, raising nothing into the loading code."""
    import subprocess
    import sys

    ns = fresh_namespace("sig_build")
    t0 = time.monotonic()
    proc = subprocess.run(
        [sys.executable, "-c", SIGNAL_WHILE_BUILDING, "--ros-args", "-r", f"__ns:={ns}"],
        capture_output=True, text=True, timeout=60,
    )  # fmt: skip
    out = proc.stdout + proc.stderr
    assert_clean_exit(proc.returncode, out)
    assert "raised into the loading code" not in out and time.monotonic() - t0 < 30


BUILT_AS_THE_SIGNAL_LANDS = """
import os
import signal
import sys
from rclpy.node import Node
from findshape_ros.runner import init_node_process, run_node

def build():
    node = Node("just_built")
    sys.stdin.readline()  # the test has seen the node in the graph
    os.kill(os.getpid(), signal.SIGTERM)  # as a signal sent on the "ready" line lands
    return node

init_node_process(lambda: run_node(build))
"""


def test_a_node_signalled_as_its_build_ends_leaves_the_graph():
    """A collect node logs "ready" at the end of its constructor; under load a SIGTERM sent on
    that line landed before the constructor returned, the process exited at once and the
    node stayed in the graph for its 20 s lease (a fresh-clone CI run failed on it). A build
    that ends within the grace is torn down in order: exit 0 and gone from the graph."""
    import subprocess
    import sys

    from rclpy.node import Node

    ns = fresh_namespace("sig_built")
    op = Node("sig_built_operator", namespace=ns)
    try:
        proc = subprocess.Popen(
            [sys.executable, "-c", BUILT_AS_THE_SIGNAL_LANDS, "--ros-args", "-r", f"__ns:={ns}"],
            stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
        )  # fmt: skip
        listed = lambda: ("just_built", ns) in op.get_node_names_and_namespaces()  # noqa: E731
        seen = spin_until([op], listed, 60)
        out, _ = proc.communicate("go\n", timeout=60)
        assert seen, out
        assert_clean_exit(proc.returncode, out)
        assert spin_until([op], lambda: not listed(), 5), "the node is still in the graph"
    finally:
        op.destroy_node()


HALF_BUILT_EXECUTOR = """
import os
import signal
from rclpy.executors import MultiThreadedExecutor
from rclpy.node import Node
from findshape_ros.runner import init_node_process, run_node

class Half(MultiThreadedExecutor):
    def __init__(self):
        os.kill(os.getpid(), signal.SIGTERM)  # the signal lands before rclpy's __init__ ran
        super().__init__()

init_node_process(lambda: run_node(lambda: Node("half"), executor=Half))
"""


def test_a_signal_while_the_executor_is_built_exits_quietly():
    """Under load a SIGTERM reached the collect node inside its executor's constructor:
    exit 0, but the half-built executor's ``__del__`` printed "Exception ignored ...
    AttributeError: '_Executor' object has no attribute '_sigint_gc'" (a stress round
    failed on it)."""
    import subprocess
    import sys

    ns = fresh_namespace("sig_half")
    proc = subprocess.run(
        [sys.executable, "-c", HALF_BUILT_EXECUTOR, "--ros-args", "-r", f"__ns:={ns}"],
        capture_output=True, text=True, timeout=60,
    )  # fmt: skip
    assert_clean_exit(proc.returncode, proc.stdout + proc.stderr)
