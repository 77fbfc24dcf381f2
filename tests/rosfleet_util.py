"""Helpers for the ROS tests: node processes, an in-test policy, waiting on conditions.

Every test uses its own namespace, so tests in one DDS domain (conftest.py picks a random
``ROS_DOMAIN_ID`` and localhost-only discovery) never see each other's topics.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import tempfile
import threading
import time
import uuid
from collections.abc import Callable
from pathlib import Path
from typing import ClassVar

import rclpy
from rclpy.node import Node
from std_msgs.msg import String, UInt8MultiArray

from findshape_ros import ros_common as rc
from findshape_ros.topics import ACTION, OBSERVATION

ROOT = Path(__file__).resolve().parents[1]


def fresh_namespace(prefix: str = "t") -> str:
    return f"/{prefix}_{uuid.uuid4().hex[:8]}"


def node_environment() -> dict[str, str]:
    """A node process's environment: the DDS profile ``scripts/fleet.py`` gives local runs
    (loopback and shared memory, heartbeats every 100 ms), so the tests' nodes talk as a
    user's do, unless the environment names a profile of its own."""
    from findshape_ros.dds_security import LOOPBACK_PROFILE, PROFILE_VARIABLES

    env = dict(os.environ, PYTHONUNBUFFERED="1")
    if not any(env.get(v) for v in PROFILE_VARIABLES):
        env["FASTRTPS_DEFAULT_PROFILES_FILE"] = str(LOOPBACK_PROFILE)
    return env


class NodeProcess:
    """``python -m MODULE --ros-args -r __ns:=NS -p k:=v ...`` with its output in a file."""

    started: ClassVar[list[NodeProcess]] = []  # conftest kills what a test module left running

    def __init__(
        self,
        module: str,
        namespace: str,
        params: dict | None = None,
        extra: list[str] | None = None,
        args: list[str] | None = None,
    ) -> None:
        self.log = tempfile.NamedTemporaryFile("w+", suffix=".log", delete=False)  # noqa: SIM115
        cmd = [sys.executable, "-m", module, *(args or [])]
        if module.endswith("_node") or params or extra:
            cmd += ["--ros-args", "-r", f"__ns:={namespace}"]
            for key, value in (params or {}).items():
                cmd += ["-p", f"{key}:={_param(value)}"]
            cmd += extra or []
        self.cmd = cmd
        self.proc = subprocess.Popen(
            cmd,
            stdout=self.log,
            stderr=subprocess.STDOUT,
            cwd=ROOT,
            env=node_environment(),
        )
        NodeProcess.started.append(self)

    def alive(self) -> bool:
        return self.proc.poll() is None

    def output(self) -> str:
        return Path(self.log.name).read_text(errors="replace")

    def stop(self, sig: int = signal.SIGINT, timeout: float = 15.0) -> tuple[int, str]:
        if self.alive():
            self.proc.send_signal(sig)
        try:
            code = self.proc.wait(timeout)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            code = self.proc.wait()
        out = self.output()
        os.unlink(self.log.name)
        return code, out


def _param(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value)
    return str(value)


def start_sim(namespace: str, **params) -> NodeProcess:
    base = {"action_timeout": 5.0, "render": False, "log_period": 0.5}
    base.update(params)
    return NodeProcess("findshape_ros.sim_node", namespace, base)


def start_language(namespace: str, **params) -> NodeProcess:
    """The language node with the shipped reader: the only reader of instruction text."""
    base = {"log_period": 0.2}
    base.update(params)
    return NodeProcess("findshape_ros.language_node", namespace, base)


class LocalLanguage:
    """The language node (the real ``LanguageNode``) in the test process, spun on a thread of
    its own, with the shipped reader loaded once per test session: the MiniLM encoder costs
    7-12 s of CPU per node process, which tests of the sim paid again and again. For tests
    whose subject is not the language node; ``test_language_node`` and the end-to-end tests
    run it as a process. Handle like a ``NodeProcess``: ``alive``, ``output``, ``stop``."""

    started: ClassVar[list[LocalLanguage]] = []  # ros_context stops what a module left
    _reader = None
    _reader_lock = threading.Lock()

    def __init__(self, namespace: str, params: dict | None = None) -> None:
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.parameter import Parameter

        from findshape_language import reader as reader_module
        from findshape_ros.language_node import LanguageNode

        with LocalLanguage._reader_lock:
            if LocalLanguage._reader is None:
                LocalLanguage._reader = reader_module.load_reader(None, None, threads=1)
            shared = LocalLanguage._reader
            load = reader_module.load_reader
            reader_module.load_reader = lambda *a, **k: shared  # LanguageNode calls it
            try:
                values = {"log_period": 0.2, **(params or {})}
                self.node = LanguageNode(
                    namespace=namespace,
                    parameter_overrides=[Parameter(k, value=v) for k, v in values.items()],
                )
            finally:
                reader_module.load_reader = load
        self.errors: list[str] = []
        self._executor = SingleThreadedExecutor()
        self._executor.add_node(self.node)
        self._stopping = threading.Event()
        self._thread = threading.Thread(target=self._spin, name=f"language{namespace}")
        self._thread.start()
        LocalLanguage.started.append(self)

    def _spin(self) -> None:
        import traceback

        try:
            while not self._stopping.is_set() and rclpy.ok():
                self._executor.spin_once(timeout_sec=0.05)
        except Exception:
            self.errors.append(traceback.format_exc())

    def alive(self) -> bool:
        return self._thread.is_alive()

    def output(self) -> str:
        n = self.node
        return (
            f"in-process language node: received {n.received}, served {n.served}, refused "
            f"{n.refused}, current {n.current.words if n.current else None!r}\n"
            + "".join(self.errors)
        )

    def stop(self, sig: int = signal.SIGINT, timeout: float = 15.0) -> tuple[int, str]:
        """Stops the spin thread and the node (``sig`` is ignored: no process to signal);
        returns (0, ...) when everything stopped without an error, like a clean exit."""
        if self not in LocalLanguage.started:
            return 0, self.output()
        LocalLanguage.started.remove(self)
        self._stopping.set()
        self._thread.join(timeout)
        code = 0 if not self._thread.is_alive() and not self.errors else 1
        self.node.close()
        if self.node._worker.is_alive():
            code = 1
        out = self.output()
        self._executor.remove_node(self.node)
        self.node.destroy_node()
        self._executor.shutdown()
        return code, out


def local_language(namespace: str, **params) -> LocalLanguage:
    """The language node with the shipped reader, in this process (see LocalLanguage)."""
    return LocalLanguage(namespace, params)


def handles_signal(pid: int, sig: int = signal.SIGTERM) -> bool:
    """The process has a handler for ``sig`` (its /proc status's caught-signal mask)."""
    try:
        status = Path(f"/proc/{pid}/status").read_text()
    except OSError:
        return False
    mask = next((line.split()[1] for line in status.splitlines() if line.startswith("SigCgt")), "0")
    return bool(int(mask, 16) >> (int(sig) - 1) & 1)


def wait_for_signal_handler(proc: subprocess.Popen, timeout: float = 60.0) -> None:
    """Until the process runs its own first lines (its SIGTERM handler is set): before that
    no program can exit 0 on a signal. On a fresh clone under load, Python compiling the
    module's source took long enough for a SIGINT to end it with a KeyboardInterrupt from
    inside runpy, and a SIGTERM with -15. (SIGINT is caught from the interpreter's start,
    by its default handler, so SIGTERM is the sign.)"""
    end = time.monotonic() + timeout
    while not handles_signal(proc.pid, signal.SIGTERM) and proc.poll() is None:
        assert time.monotonic() < end, f"the process set no SIGTERM handler in {timeout} s"
        time.sleep(0.01)


def assert_clean_exit(code: int, out: str) -> None:
    assert code == 0, out[-3000:]
    assert "Traceback" not in out, out[-3000:]


class ScriptedPolicy(Node):
    """Answers each observation with ``choose(agent, stamp)`` (an action name, or None to
    stay silent), stamped with the observation it answers."""

    def __init__(
        self,
        num_agents: int,
        namespace: str,
        choose: Callable[[int, rc.Stamp], str | None] | None = None,
        name: str = "test_policy",
    ) -> None:
        super().__init__(name, namespace=namespace)
        self.choose = choose or (lambda agent, stamp: "left")
        self.seen: list[tuple[int, rc.Stamp]] = []
        self.answered: dict[int, rc.Stamp] = {}
        self.pubs = [
            self.create_publisher(String, ACTION.for_agent(i), ACTION.profile())
            for i in range(num_agents)
        ]
        for i in range(num_agents):
            self.create_subscription(
                UInt8MultiArray,
                OBSERVATION.for_agent(i),
                lambda m, i=i: self._on_obs(i, m),
                OBSERVATION.profile(),
            )

    def _on_obs(self, agent: int, msg: UInt8MultiArray) -> None:
        obs, stamp = rc.msg_to_obs(msg)
        assert obs.dtype.name == "uint8" and obs.ndim == 3
        self.seen.append((agent, stamp))
        action = self.choose(agent, stamp)
        if action is not None:
            self.pubs[agent].publish(String(data=rc.format_action(action, stamp)))
            self.answered[agent] = stamp


def spin_until(nodes, predicate: Callable[[], object], timeout: float) -> object:
    """Spin the given nodes until ``predicate()`` is truthy; return its last value."""
    from rclpy.executors import SingleThreadedExecutor

    exe = SingleThreadedExecutor()
    for n in nodes:
        exe.add_node(n)
    try:
        end = time.monotonic() + timeout
        value = predicate()
        while not value and time.monotonic() < end:
            exe.spin_once(timeout_sec=0.02)
            value = predicate()
        return value
    finally:
        for n in nodes:
            exe.remove_node(n)
        exe.shutdown()


def ros_context():
    """A pytest fixture body: rclpy up for a module."""
    rclpy.init()
    try:
        yield
    finally:
        for lang in list(LocalLanguage.started):  # a test that failed before stopping it
            lang.stop()
        rclpy.try_shutdown()
