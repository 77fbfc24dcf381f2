#!/usr/bin/env python3
"""Run the FindShape Fleet suite: simulator, language, policy and collect nodes, as processes.

    python scripts/fleet.py --instruction "collect the red boxes and the blue balls" \\
        --episodes 3 --record out/run/bag --gif out/run/run.gif

Starts ``findshape_ros.sim_node``, ``findshape_ros.language_node``,
``findshape_ros.policy_node`` and ``findshape_ros.collect_node`` (the ``collect`` action
and ``status_typed``) under ``--namespace`` (default /fleet), waits until they see each
other, publishes ``--instruction`` (or waits for one on <namespace>/instruction),
prints one line per finished episode and stops after ``--episodes`` (0: until Ctrl-C).
``--record DIR`` writes every suite topic to a rosbag2 bag (MCAP, metadata version 9, the
publishers' offered QoS), ``--gif PATH`` the rendered frames of the run. Ctrl-C or SIGTERM
stop everything cleanly: exit 0, the bag closed. ``--respawn`` starts a node that dies
again (as launch's respawn does) and logs it. Exit 1: a node failed or --timeout passed;
2: bad arguments; 3: --secure asked for DDS-Security and this middleware has none.

Who can reach the fleet (docs/ros.md, "Security"): by default this machine only
(``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` for fleet.py and the nodes, unless set in the
environment, and with Fast DDS a profile that binds it to the loopback interface);
``--network`` opens discovery to the subnet, ``--domain-id`` picks the DDS domain. The sim
takes agents' actions only from the policy node (``--accept-actions-from any`` for
hand-typed ones). ``--secure KEYSTORE`` runs every process with SROS2
(``ROS_SECURITY_ENABLE=true``, Enforce) in its enclave ``/findshape/<node>``.
"""

from __future__ import annotations

import argparse
import contextlib
import ctypes
import importlib.util
import os
import signal
import subprocess
import sys
import threading
import time
from collections import OrderedDict, deque
from pathlib import Path

from findshape_ros.runner import make_executor
from findshape_ros.topics import (
    COLLECT_ACTION,
    INSTRUCTION,
    READING,
    REFUSED,
    RENDER,
    readiness,
    subscription,
)

DISCOVERY = "ROS_AUTOMATIC_DISCOVERY_RANGE"
RANGES = ("LOCALHOST", "SUBNET", "OFF", "SYSTEM_DEFAULT")  # what rcl accepts on Jazzy
EXIT_NO_SECURITY = 3
MODULES = {
    "sim": "findshape_ros.sim_node",
    "language": "findshape_ros.language_node",
    "policy": "findshape_ros.policy_node",
    "collect": "findshape_ros.collect_node",
}
REQUIRES = {"collect": "findshape_interfaces"}  # a node's module needs this package too
OWN_NODES = {"fleet", "recorder"}
# --respawn gives up on a node that dies this often this fast (a crash loop, not a crash).
RESPAWN_LIMIT = 5
RESPAWN_WINDOW_S = 60.0


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    p.add_argument("--namespace", default="/fleet", help="ROS namespace of the suite")
    p.add_argument(
        "--checkpoint",
        default="default",
        help="policy checkpoint folder, or 'default' for the shipped one",
    )
    p.add_argument(
        "--reader", default="", help="reader folder for the language node ('' = the shipped reader)"
    )
    p.add_argument("--step-mode", choices=("lockstep", "rate"), default="lockstep")
    p.add_argument(
        "--step-hz",
        type=float,
        default=0.0,
        help="lockstep: at most this many steps/s (0: as fast as the policy); "
        "rate: steps/s (default 10)",
    )
    p.add_argument("--num-agents", type=int, default=3)
    p.add_argument("--size", type=int, default=20)
    p.add_argument("--max-steps", type=int, default=200)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--episodes", type=int, default=1, help="stop after N episodes (0: never)")
    p.add_argument(
        "--instruction",
        default=None,
        help="publish this instruction once the nodes are up (else wait for one)",
    )
    p.add_argument("--record", default=None, metavar="DIR", help="record a bag to DIR (new)")
    p.add_argument("--gif", default=None, metavar="PATH", help="write a GIF of the run")
    p.add_argument("--gif-fps", type=float, default=8.0)
    p.add_argument(
        "--timeout",
        type=float,
        default=0.0,
        help="give up after this many seconds in all (0: never); exit 1",
    )
    p.add_argument(
        "--startup-timeout",
        type=float,
        default=90.0,
        help="seconds to wait for the nodes to discover each other",
    )
    p.add_argument(
        "--action-timeout",
        type=float,
        default=2.0,
        help="lockstep: seconds before missing actions count as 'still'",
    )
    p.add_argument(
        "--nodes",
        default=",".join(MODULES),
        help="which nodes to start (comma-separated); others may run elsewhere",
    )
    p.add_argument(
        "--log-level",
        default="warn",
        choices=("debug", "info", "warn", "error"),
        help="log level of the nodes (their lines are shown prefixed)",
    )
    p.add_argument("--quiet", action="store_true", help="no progress line")
    p.add_argument(
        "--respawn",
        action="store_true",
        help="start a node again when it dies (as launch's respawn=True), and log it; "
        f"a node that dies {RESPAWN_LIMIT} times within {RESPAWN_WINDOW_S:g} s stops the run",
    )
    p.add_argument(
        "--respawn-delay",
        type=float,
        default=1.0,
        metavar="S",
        help="seconds between a node's exit and its new start (with --respawn)",
    )
    p.add_argument(
        "--node-arg",
        action="append",
        default=[],
        metavar="NODE:NAME:=VALUE",
        help="extra parameter for one node, e.g. sim:render_tile:=8 (repeatable)",
    )
    g = p.add_argument_group("who can reach the fleet (docs/ros.md, Security)")
    g.add_argument(
        "--network",
        action="store_true",
        help=f"discover and be discovered on the subnet ({DISCOVERY}=SUBNET); "
        "anyone on that network and domain can then command the fleet. "
        "Default: this machine only (LOCALHOST), unless the environment "
        f"sets {DISCOVERY}",
    )
    g.add_argument(
        "--domain-id",
        type=int,
        default=None,
        metavar="N",
        help="ROS_DOMAIN_ID for fleet.py and the nodes (0..232; default: the "
        "environment's, else 0)",
    )
    g.add_argument(
        "--accept-actions-from",
        default="policy",
        metavar="NODES",
        help="the sim takes agents' actions only from these nodes (default: the "
        "policy node); 'any' also takes hand-typed ones",
    )
    g.add_argument(
        "--secure",
        default=None,
        metavar="KEYSTORE",
        help="run with SROS2 DDS-Security (Enforce), each process in its enclave "
        "/findshape/<node> of KEYSTORE; exit 3 if the middleware has none",
    )
    return p


def _float(x: float) -> str:
    return repr(float(x))  # rclpy types "1" as an integer; declared doubles need "1.0"


# --------------------------------------------------------------------------- environment
def ros_environment(
    args: argparse.Namespace, environ: dict[str, str]
) -> tuple[dict[str, str | None], str]:
    """The ROS variables fleet.py sets for itself and its nodes (None: remove), and the one
    line that says who can reach the fleet. ValueError on a value rcl would refuse."""
    from findshape_ros.dds_security import LOOPBACK_PROFILE, PROFILE_VARIABLES, uses_fast_dds

    env: dict[str, str | None] = {}
    user_range = environ.get(DISCOVERY, "").strip().upper()
    if user_range and user_range not in RANGES:
        raise ValueError(f"{DISCOVERY}={environ[DISCOVERY]!r}: accepted {', '.join(RANGES)}")
    if args.network:
        rng = "SUBNET"
        if environ.get("ROS_LOCALHOST_ONLY"):  # the deprecated switch would win in rcl
            env["ROS_LOCALHOST_ONLY"] = None
    elif user_range:
        rng = user_range
        if environ.get("ROS_LOCALHOST_ONLY", "").strip() == "1":
            rng = "LOCALHOST"  # rcl lets the deprecated ROS_LOCALHOST_ONLY=1 win
    else:
        rng = "LOCALHOST"
    env[DISCOVERY] = rng
    if args.domain_id is not None:
        if not 0 <= args.domain_id <= 232:
            raise ValueError(f"--domain-id {args.domain_id}: accepted 0..232")
        env["ROS_DOMAIN_ID"] = str(args.domain_id)
    domain = env.get("ROS_DOMAIN_ID") or environ.get("ROS_DOMAIN_ID") or "0"
    peers = environ.get("ROS_STATIC_PEERS", "").strip()
    transport = ""
    if (
        rng == "LOCALHOST"
        and not peers
        and uses_fast_dds(environ)
        and not any(environ.get(v) for v in PROFILE_VARIABLES)
    ):
        # LOCALHOST alone leaves the sockets on every interface (a host naming this one in
        # ROS_STATIC_PEERS gets in); this profile binds them to 127.0.0.1 (and shared memory)
        env["FASTRTPS_DEFAULT_PROFILES_FILE"] = str(LOOPBACK_PROFILE)
        transport = ", Fast DDS on loopback only"
    if rng in ("LOCALHOST", "OFF"):
        line = (
            f"network: this machine only ({DISCOVERY}={rng}{transport}, "
            f"ROS_DOMAIN_ID={domain}{', ROS_STATIC_PEERS=' + peers if peers else ''}); "
            "--network opens the fleet to the subnet"
        )
    else:
        line = (
            f"WARNING: network discovery ({DISCOVERY}={rng}, ROS_DOMAIN_ID={domain}): "
            f"anyone on this network using domain {domain} can read and command the fleet"
        )
    return env, line


def security_environment(
    args: argparse.Namespace, environ: dict[str, str]
) -> dict[str, str | None] | None:
    """SROS2 variables when security is asked for (--secure, or ROS_SECURITY_ENABLE=true in
    the environment), else None. Always Enforce: never fall back to running unsecured."""
    if not args.secure and environ.get("ROS_SECURITY_ENABLE", "").strip().lower() != "true":
        return None
    keystore = args.secure or environ.get("ROS_SECURITY_KEYSTORE", "").strip()
    if not keystore:
        raise ValueError(
            "ROS_SECURITY_ENABLE=true needs a keystore: --secure KEYSTORE or ROS_SECURITY_KEYSTORE"
        )
    return {
        "ROS_SECURITY_ENABLE": "true",
        "ROS_SECURITY_STRATEGY": "Enforce",
        "ROS_SECURITY_KEYSTORE": str(Path(keystore).resolve()),
        "ROS_SECURITY_ENCLAVE_OVERRIDE": None,
    }  # each process has its own enclave


def apply_environment(updates: dict[str, str | None]) -> None:
    """Into os.environ, which rclpy.init here and every node process then read."""
    for key, value in updates.items():
        if value is None:
            os.environ.pop(key, None)
        else:
            os.environ[key] = value


def node_commands(args: argparse.Namespace) -> dict[str, list[str]]:
    from findshape_ros.dds_security import enclave

    py = sys.executable
    base = ["--ros-args", "-r", f"__ns:={args.namespace}", "--log-level", args.log_level]
    sim = [
        "-p",
        f"num_agents:={args.num_agents}",
        "-p",
        f"size:={args.size}",
        "-p",
        f"seed:={args.seed}",
        "-p",
        f"max_steps:={args.max_steps}",
        "-p",
        f"step_mode:={args.step_mode}",
        "-p",
        f"action_timeout:={_float(args.action_timeout)}",
        "-p",
        f"accept_actions_from:={args.accept_actions_from}",
    ]
    if args.step_mode == "lockstep":
        sim += ["-p", f"max_step_hz:={_float(args.step_hz)}"]
    else:
        sim += ["-p", f"rate_hz:={_float(args.step_hz or 10.0)}"]
    if args.gif:
        sim += ["-p", "render_hz:=0.0"]  # a frame per step, 480 px wide (render_tile auto)
    policy = ["-p", f"checkpoint:={args.checkpoint}", "-p", f"num_agents:={args.num_agents}"]
    language = ["-p", f"reader:={args.reader}"] if args.reader else []
    extra = {"sim": sim, "language": language, "policy": policy, "collect": []}
    for item in args.node_arg:
        name, _, param = item.partition(":")
        if name not in extra or ":=" not in param:
            raise SystemExit(
                f"--node-arg {item!r}: expected NODE:NAME:=VALUE, NODE one of {', '.join(MODULES)}"
            )
        extra[name] += ["-p", param]
    return {
        name: [py, "-m", MODULES[name], *base, "--enclave", enclave(name), *extra[name]]
        for name in MODULES
    }


# --------------------------------------------------------------------------- processes
def _die_with_parent() -> None:
    """Child side: get SIGTERM if the entry script dies (even by SIGKILL); own session."""
    with contextlib.suppress(OSError):
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG


class Child:
    """One node process; its output lines are printed with a ``[name]`` prefix."""

    def __init__(self, name: str, cmd: list[str], environ: dict[str, str]) -> None:
        self.name = name
        self.tail: deque[str] = deque(maxlen=40)
        env = dict(environ, PYTHONUNBUFFERED="1", RCUTILS_COLORIZED_OUTPUT="0")
        self.proc = subprocess.Popen(
            cmd,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            stdin=subprocess.DEVNULL,
            env=env,
            start_new_session=True,
            preexec_fn=_die_with_parent,
            text=True,
            errors="replace",
        )
        self.thread = threading.Thread(target=self._pump, daemon=True)
        self.thread.start()

    def _pump(self) -> None:
        assert self.proc.stdout is not None
        for line in self.proc.stdout:
            line = line.rstrip()
            self.tail.append(line)
            print(f"[{self.name}] {line}", flush=True)

    def alive(self) -> bool:
        return self.proc.poll() is None

    def interrupt(self) -> None:
        if self.alive():
            self.proc.send_signal(signal.SIGINT)

    def kill(self) -> None:
        if self.alive():
            self.proc.kill()


# --------------------------------------------------------------------------- the run
class Stop(Exception):  # noqa: N818 - control flow, not an error
    pass


class FleetRun:
    def __init__(self, args: argparse.Namespace) -> None:
        self.args = args
        self.children: dict[str, Child] = {}
        self.stop_reason: str | None = None
        self.exit_code = 0
        # Finished episodes: counts only, and per sim run the newest episode printed (the
        # status repeats the last 8, oldest first), so a run of any length holds the same.
        self.printed: OrderedDict[str, int] = OrderedDict()  # run_id -> last episode printed
        self.episodes_seen = 0
        self.episodes_won = 0
        self.frames: list = []
        self.frame_stride = 1
        self.frame_count = 0
        self.seen_errors: set[str] = set()
        self.sent_at = 0.0
        self.run_id: str | None = None
        self.last_refusal: str | None = None
        self.sent_run: str | None = None  # the sim's run_id when the instruction was sent
        self.heard = False  # a reading or refusal came back since it was sent
        self.commands: dict[str, list[str]] = {}
        self.deaths: dict[str, deque[float]] = {}  # --respawn: when each node died lately
        self.respawn_at: dict[str, float] = {}  # --respawn: node -> when to start it again

    # ------------------------------------------------------------------ signals
    def _on_signal(self, signum, frame) -> None:
        if self.stop_reason is None:
            self.stop_reason = signal.Signals(signum).name
        else:  # a second Ctrl-C: stop waiting for the nodes
            for child in self.children.values():
                child.kill()

    # ------------------------------------------------------------------ main
    def run(self) -> int:
        args = self.args
        names = [n.strip() for n in args.nodes.split(",") if n.strip()]
        unknown = [n for n in names if n not in MODULES]
        if unknown:
            print(
                f"error: --nodes: unknown {unknown}; accepted {', '.join(MODULES)}", file=sys.stderr
            )
            return 2
        missing = [
            n
            for n in names
            if importlib.util.find_spec(MODULES[n].rsplit(".", 1)[0]) is None
            or importlib.util.find_spec(MODULES[n]) is None
            or (n in REQUIRES and importlib.util.find_spec(REQUIRES[n]) is None)
        ]
        if missing:
            what = [
                MODULES[n] + (f" (needs {REQUIRES[n]})" if n in REQUIRES else "") for n in missing
            ]
            print(
                f"error: node module(s) not installed: {', '.join(what)} (run `make setup`)",
                file=sys.stderr,
            )
            return 2
        if args.record and Path(args.record).exists():
            print(
                f"error: --record {args.record} exists already; a bag is always a new folder",
                file=sys.stderr,
            )
            return 2
        from findshape_ros.action_sources import parse_allowed
        from findshape_ros.dds_security import enclave, middleware_security, missing_enclaves

        try:
            parse_allowed(args.accept_actions_from)
            env, reach = ros_environment(args, dict(os.environ))
            secure = security_environment(args, dict(os.environ))
        except ValueError as e:
            print(f"error: {e}", file=sys.stderr)
            return 2
        apply_environment(env)  # the nodes inherit it (Child passes os.environ on)
        print(reach, flush=True)
        if secure is not None:
            apply_environment(secure)
            ok, detail = middleware_security()
            if ok is False:
                print(
                    f"error: DDS-Security was asked for, but {detail}; not starting "
                    "unsecured (docs/ros.md, Security)",
                    file=sys.stderr,
                    flush=True,
                )
                return EXIT_NO_SECURITY
            keystore = secure["ROS_SECURITY_KEYSTORE"]
            missing = missing_enclaves(keystore, [*names, "fleet"])
            if missing:
                print(
                    f"error: keystore {keystore} lacks enclave(s) {', '.join(missing)}; "
                    "create them with `ros2 security create_enclave "
                    f"{keystore} <enclave>`",
                    file=sys.stderr,
                )
                return 2
            print(
                f"security: DDS-Security enforced, keystore {keystore}, enclaves "
                f"{', '.join(enclave(n) for n in [*names, 'fleet'])}",
                flush=True,
            )
        signal.signal(signal.SIGINT, self._on_signal)
        signal.signal(signal.SIGTERM, self._on_signal)

        import rclpy
        from rclpy.logging import LoggingSeverity
        from rclpy.signals import SignalHandlerOptions

        from findshape_ros import ros_common as rc
        from findshape_ros.tools.client import FleetClient

        self.rc = rc
        from rclpy.impl.implementation_singleton import rclpy_implementation

        try:  # ours handle signals
            rclpy.init(
                args=["fleet", "--ros-args", "--enclave", enclave("fleet")],
                signal_handler_options=SignalHandlerOptions.NO,
            )
            self.client = FleetClient(
                args.num_agents, node_name="fleet", namespace=args.namespace, history=50
            )
        except rclpy_implementation.RCLError as e:  # e.g. security the middleware lacks
            print(f"error: cannot start a ROS node: {str(e).splitlines()[0]}", file=sys.stderr)
            rclpy.try_shutdown()
            return EXIT_NO_SECURITY if secure is not None else 1
        self.executor = make_executor()
        self.client.on_status = self._on_status
        self.executor.add_node(self.client)
        self.recorder = None
        if args.record:
            from findshape_ros.bag import BagRecorder, suite_topic_types

            Path(args.record).parent.mkdir(parents=True, exist_ok=True)
            self.recorder = BagRecorder(
                args.record, suite_topic_types(args.num_agents), namespace=args.namespace
            )
            self.recorder.get_logger().set_level(LoggingSeverity.WARN)  # we say it ourselves
            self.executor.add_node(self.recorder)
        # did the language node read what we sent? (else it is sent again, see _loop)
        for topic in (READING, REFUSED):
            subscription(self.client, topic, self._on_reading)
        if args.gif:
            subscription(self.client, RENDER, self._on_frame)
        self.started = time.monotonic()
        try:
            self.commands = node_commands(args)
            for name in names:
                self.children[name] = Child(name, self.commands[name], dict(os.environ))
            self._wait_ready(names)
            if args.instruction:
                self._send(args.instruction)
            else:
                print(
                    f"waiting for an instruction on {args.namespace}/instruction, e.g. "
                    f"python -m findshape_ros.tools.instruct --namespace {args.namespace} "
                    '"collect the red boxes"',
                    flush=True,
                )
            self._loop()
        except Stop:
            pass
        finally:
            self._shutdown()
        return self.exit_code

    def _drain_recorder(self, quiet_s: float = 0.3, limit_s: float = 3.0) -> None:
        """Spin until the recorder has taken nothing new for ``quiet_s`` (at most ``limit_s``):
        the nodes waited for it to acknowledge their last messages before they exited, and
        on a loaded machine it may still hold some of them in its queues."""
        end = time.monotonic() + limit_s
        seen, quiet_since = -1, time.monotonic()
        while time.monotonic() < end:
            total = sum(self.recorder.counts.values())
            if total != seen:
                seen, quiet_since = total, time.monotonic()
            elif time.monotonic() - quiet_since >= quiet_s:
                return
            try:
                self._spin(0.05)
            except Exception:
                return

    def _spin(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while True:
            self.executor.spin_once(timeout_sec=min(0.05, max(0.0, end - time.monotonic())))
            if time.monotonic() >= end:
                return

    def _check(self) -> None:
        if self.stop_reason is not None:
            print(f"\n{self.stop_reason}: stopping", flush=True)
            raise Stop
        for name, child in self.children.items():
            if name in self.respawn_at:
                if time.monotonic() >= self.respawn_at[name]:
                    del self.respawn_at[name]
                    self.children[name] = Child(name, self.commands[name], dict(os.environ))
                    print(f"respawn: started the {name} node again", flush=True)
            elif not child.alive():
                self._on_death(child)
        if self.args.timeout and time.monotonic() - self.started > self.args.timeout:
            print(f"error: --timeout {self.args.timeout:g} s passed", file=sys.stderr)
            self.exit_code = 1
            raise Stop

    def _on_death(self, child: Child) -> None:
        """A node exited while the run goes on: the run fails, or with --respawn the node
        starts again after --respawn-delay (unless it is dying in a loop)."""
        code = child.proc.returncode
        if not self.args.respawn:
            print(f"error: the {child.name} node exited with code {code}", file=sys.stderr)
            self.exit_code = 1
            raise Stop
        now = time.monotonic()
        deaths = self.deaths.setdefault(child.name, deque(maxlen=RESPAWN_LIMIT))
        deaths.append(now)
        if len(deaths) == RESPAWN_LIMIT and now - deaths[0] < RESPAWN_WINDOW_S:
            print(
                f"error: the {child.name} node exited {RESPAWN_LIMIT} times in "
                f"{now - deaths[0]:.0f} s (last code {code}); not starting it again",
                file=sys.stderr,
            )
            self.exit_code = 1
            raise Stop
        child.thread.join(timeout=1.0)  # its last lines first
        print(
            f"respawn: the {child.name} node exited with code {code}; starting it again in "
            f"{self.args.respawn_delay:g} s",
            flush=True,
        )
        self.respawn_at[child.name] = now + max(0.0, self.args.respawn_delay)

    # ------------------------------------------------------------------ discovery
    def _wait_ready(self, names: list[str]) -> None:
        node, args = self.client, self.args
        t0 = time.monotonic()
        print(f"starting {', '.join(names)} under {args.namespace} ...", flush=True)

        def endpoints(kind: str, topic: str) -> int:
            fq = node.resolve_topic_name(topic)
            infos = (
                node.get_publishers_info_by_topic(fq)
                if kind == "pub"
                else node.get_subscriptions_info_by_topic(fq)
            )
            return sum(1 for i in infos if i.node_name not in OWN_NODES)

        def seen(kind: str, topic: str) -> bool:
            if kind == "sub" and topic == INSTRUCTION.name:
                # matched with our publisher, so that the instruction we send is delivered
                return node.instruction_pub.get_subscription_count() >= 1
            return endpoints(kind, topic) >= 1

        signs = readiness(names, args.num_agents)  # the topic table's ready endpoints

        def ready() -> list[str]:
            waiting = list(dict.fromkeys(n for n, kind, topic in signs if not seen(kind, topic)))
            if "collect" in names:
                goal = node.resolve_topic_name(COLLECT_ACTION) + "/_action/send_goal"
                if goal not in dict(node.get_service_names_and_types()):
                    waiting.append("collect")
            if self.recorder is not None:
                published = [node.resolve_topic_name(t) for _, kind, t in signs if kind == "pub"]
                if not all(self.recorder.matched(t) for t in published):
                    waiting.append("recorder")
            return waiting

        last_print = t0
        while True:
            self._check()
            waiting = ready()
            if not waiting:
                break
            now = time.monotonic()
            if now - t0 > args.startup_timeout:
                print(
                    f"error: after {args.startup_timeout:g} s still waiting for: "
                    f"{', '.join(waiting)}",
                    file=sys.stderr,
                )
                self.exit_code = 1
                raise Stop
            if now - last_print > 10:
                print(f"  still waiting for: {', '.join(waiting)}", flush=True)
                last_print = now
            self._spin(0.1)
        self._spin(0.3)  # let matched endpoints settle
        print(f"suite up in {time.monotonic() - t0:.1f} s", flush=True)

    # ------------------------------------------------------------------ running
    def _send(self, text: str, again: str = "") -> None:
        self.client.send_instruction(text)
        self.sent_at = time.monotonic()
        self.sent_run = self.run_id
        self.heard = False
        print(f"instruction{' sent again (' + again + ')' if again else ''}: {text!r}", flush=True)

    def _on_reading(self, msg) -> None:
        """A reading or a refusal: the language node read an instruction. Ours, if it has
        our instruction's id, or if it came after we sent it (the latched reading of an
        earlier instruction arrives when the subscription matches, at the start)."""
        import json

        try:
            ident = json.loads(msg.data).get("id")
        except (ValueError, AttributeError):
            return  # not a reading; the sim and the policy say so themselves
        ours = self.args.instruction and ident == self.rc.instruction_id(self.args.instruction)
        if ours or (self.sent_at and time.monotonic() > self.sent_at):
            self.heard = True

    def _on_frame(self, msg) -> None:
        self.frame_count += 1
        if self.frame_count % self.frame_stride:
            return
        self.frames.append(self.rc.image_to_rgb(msg))
        if len(self.frames) >= 1200:  # keep the GIF bounded: every other frame from now on
            self.frames = self.frames[::2]
            self.frame_stride *= 2

    def _on_status(self, status: dict) -> None:
        if status.get("run_id") != self.run_id:
            if self.run_id is not None:
                print("the sim restarted: a new episode", flush=True)
            self.run_id = status.get("run_id")
        refusal = status.get("refusal")
        if isinstance(refusal, dict) and refusal.get("id") != self.last_refusal:
            self.last_refusal = refusal.get("id")
            print(
                f"refused {str(refusal.get('instruction'))[:80]!r}: {refusal.get('reason')}",
                flush=True,
            )
        err = status.get("error")
        if err and err not in self.seen_errors and len(self.seen_errors) < 100:
            self.seen_errors.add(err)
            print(f"sim: {err[:300]}", flush=True)
        run = self.run_id or ""
        for ep in status.get("recent_episodes") or []:
            episode = int(ep["episode"])
            if episode <= self.printed.get(run, -1) or (
                self.args.episodes and self.episodes_seen >= self.args.episodes
            ):
                continue
            self.printed[run] = episode
            self.printed.move_to_end(run)
            while len(self.printed) > 16:  # sims restarted long ago
                self.printed.popitem(last=False)
            self.episodes_seen += 1
            self.episodes_won += bool(ep["success"])
            total = f"/{self.args.episodes}" if self.args.episodes else ""
            print(
                f"\repisode {self.episodes_seen}{total}: {ep['instruction']!r}  "
                f"steps {ep['steps']}  collected {ep['collected']}  "
                f"success {'yes' if ep['success'] else 'no'}",
                flush=True,
            )

    def _loop(self) -> None:
        args = self.args
        tty = sys.stdout.isatty() and not args.quiet
        last_progress = 0.0
        while True:
            self._check()
            self._spin(0.1)
            if args.episodes and self.episodes_seen >= args.episodes:
                return
            status = self.client.status or {}
            now = time.monotonic()
            if args.instruction and status.get("state") == "waiting" and now - self.sent_at > 3.0:
                # Only when it was lost (no reading came back: a language node not quite
                # matched yet) or the sim restarted without the latched reading. A sim that
                # is still busy starting the episode has it already: sending it again only
                # printed the instruction two to five times.
                if self.sent_run is None:
                    self.sent_run = status.get("run_id")  # sent before the first status
                if not self.heard:
                    self._send(args.instruction, "no reading came back")
                elif status.get("run_id") != self.sent_run:
                    self._send(args.instruction, "the sim restarted")
            if (
                not args.quiet
                and status.get("state") == "running"
                and (now - last_progress > (0.5 if tty else 10.0))
            ):
                last_progress = now
                line = (
                    f"  episode {self.episodes_seen + 1}: step {status['step']}/"
                    f"{status['max_steps']}  collected {status['collected']}  "
                    f"left {status['targets_left']}"
                )
                print(("\r" + line + "   ") if tty else line, end="" if tty else "\n", flush=True)

    # ------------------------------------------------------------------ ending
    def _shutdown(self) -> None:
        for child in self.children.values():
            child.interrupt()
        end = time.monotonic() + 10.0
        while any(c.alive() for c in self.children.values()) and time.monotonic() < end:
            try:
                self._spin(0.05)  # keep recording what the nodes say on the way out
            except Exception:
                time.sleep(0.05)
        for child in self.children.values():
            if child.alive():
                print(
                    f"warning: the {child.name} node did not stop in 10 s; killed", file=sys.stderr
                )
                child.kill()
                child.proc.wait()
            child.thread.join(timeout=1.0)
        self._spin(0.2)
        if self.recorder is not None:
            self._drain_recorder()
            self.recorder.close()
            total = sum(self.recorder.counts.values())
            print(
                f"bag: {self.args.record} ({total} messages on {len(self.recorder.counts)} topics)",
                flush=True,
            )
        if self.args.gif:
            if self.frames:
                from findshape_sim.render import write_gif

                path = write_gif(self.frames, self.args.gif, self.args.gif_fps)
                print(f"gif: {path} ({len(self.frames)} frames)", flush=True)
            else:
                print("gif: no frames were rendered; none written", file=sys.stderr)
        if self.episodes_seen:
            print(f"{self.episodes_seen} episode(s), {self.episodes_won} succeeded", flush=True)
        import rclpy

        self.executor.shutdown()
        for node in (self.client, self.recorder):
            if node is not None:
                node.destroy_node()
        rclpy.try_shutdown()


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    if args.num_agents < 1:
        build_parser().error("--num-agents must be >= 1")
    return FleetRun(args).run()


if __name__ == "__main__":
    sys.exit(main())
