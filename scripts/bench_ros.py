#!/usr/bin/env python3
"""Latency and throughput of the ROS 2 node suite, in one run.

    python scripts/bench_ros.py [--json OUT] [--seconds S] [--checkpoint PATH]
                                [--fleets 3,30] [--instructions K]

Measures, each with real processes talking over Fast DDS on localhost:

* ``pingpong``: the floor. Two rclpy processes echo a std_msgs/String.
  ``pingpong_ms_median`` is the median *full round trip* (two one-way hops) with
  SingleThreadedExecutor at both ends (what the sim and language nodes spin);
  ``pingpong_one_way_ms_median`` is half of it; ``pingpong_events_ms_median`` the round trip
  with EventsExecutor at both ends (what the policy node spins).
* per fleet (3 agents on the paper's 20x20 world; 30 agents on 40x40 with 40 balls and
  40 boxes): ``findshape_ros.sim_node`` in lockstep (no step cap), the language node and the
  policy node, started as processes the way ``scripts/fleet.py`` starts them, and one probe
  node in this process:

  - ``lockstep_steps_per_s``: sim steps per second over ``--seconds`` (from the sim's
    status: episode ends and resets included), the probe subscribed to status only;
  - ``obs_to_action_ms_median`` / ``_p99``: for each observation, the time from the probe
    receiving it to the probe receiving the action stamped with the same step (the probe
    gets the observation when the policy does, give or take the DDS hop to a second
    reader, so this is observation publish -> action receipt minus about one one-way hop);
    the probe watches every agent for 3 agents and agents 0, N/2 and N-1 for 30 (watching
    all 60 topics from Python would load the 2-core machine more than the suite does);
  - ``obs_to_action_paced_*``: the same with the sim's ``max_step_hz`` set to 50 (a control
    loop's pace), against ``pingpong_paced_ms_median`` (a ping-pong that sleeps as long
    between rounds): flat out the processes queue for 2 cores, paced they wake from sleep;
  - ``instruction_to_gate_ms_median``: publish an instruction the language node has not
    seen -> receive the gate stamped with its id (the encoder runs); ``_cached`` the same
    for an instruction it has seen. Each instruction also restarts the sim's episode.

The checkpoint: ``--checkpoint``, else the shipped one, else an untrained one in a temporary
folder with the real default encoder (latency does not depend on training).

``--soak S`` then keeps the 3-agent fleet stepping for S more seconds and samples every
process's resident memory (VmRSS) every 10 s: ``soak.rss_mb`` per process, and
``soak.growth_mb``, the last sample minus the one a minute in (allocators and caches settle
in the first minute).

Bars (issue 12, this project's 2-core machine): 3 agents median obs -> action <= 3x the
ping-pong round trip measured in the same run (``obs_to_action_vs_pingpong``) and lockstep
>= 400 steps/s; 30 agents lockstep >= 120 steps/s; no process's RSS growing over the soak
(<= 5 MB). The load average before and after each part is in the JSON; the machine is
shared, so compare runs made under similar load.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import random
import signal
import subprocess
import sys
import tempfile
import time
import uuid
from collections.abc import Callable
from pathlib import Path

from findshape_ros.runner import executor_named, make_executor, run_node
from findshape_ros.topics import (
    ACTION,
    GATING,
    INSTRUCTION,
    OBSERVATION,
    STATUS,
    STATUS_QUEUE,
    publisher,
    subscription,
)

os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
os.environ.setdefault("ROS_DOMAIN_ID", str(random.SystemRandom().randint(101, 200)))
os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("HF_HUB_OFFLINE", "1")
os.environ.setdefault("TRANSFORMERS_OFFLINE", "1")
os.environ.setdefault("TOKENIZERS_PARALLELISM", "false")

ROOT = Path(__file__).resolve().parents[1]
BARS = {
    "agents_3": {
        "obs_to_action_vs_pingpong": ("<=", 3.0),
        "lockstep_steps_per_s": (">=", 400.0),
    },
    "agents_30": {"lockstep_steps_per_s": (">=", 120.0)},
    "agents_3.soak": {"max_growth_mb": ("<=", 5.0)},
}
# Latency is also read with the sim capped at this rate (a control loop's), against a
# ping-pong at the same pace: processes that sleep between steps pay for waking up.
PACED_HZ = 50.0
SOAK_SAMPLE_S = 10.0
SOAK_SETTLE_S = 60.0
FLEETS = {
    3: {"size": 20, "num_agents": 3, "num_balls": 10, "num_boxes": 10},
    30: {"size": 40, "num_agents": 30, "num_balls": 40, "num_boxes": 40},
}
COLORS = ("red", "blue", "green", "yellow")
SHAPES = ("boxes", "balls")


def instructions(k: int, salt: int) -> list[str]:
    """k distinct instructions (different per ``salt``)."""
    singles = [f"{c} {s}" for c in COLORS for s in SHAPES]
    pool = [f"collect the {a}" for a in singles]
    pool += [f"collect the {a} and the {b}" for a in singles for b in singles if a != b]
    random.Random(salt).shuffle(pool)
    return pool[:k]


def percentile(values: list[float], q: float) -> float:
    if not values:
        return float("nan")
    import numpy as np

    return float(np.percentile(np.asarray(values, dtype=float), q))


def load() -> list[float]:
    return [round(x, 2) for x in os.getloadavg()]


# ----------------------------------------------------------------------------- processes
class Proc:
    def __init__(self, cmd: list[str], name: str) -> None:
        self.name = name
        self.log = tempfile.NamedTemporaryFile("w+", suffix=f".{name}.log", delete=False)  # noqa: SIM115
        self.proc = subprocess.Popen(
            cmd,
            stdout=self.log,
            stderr=subprocess.STDOUT,
            cwd=ROOT,
            env=dict(os.environ, PYTHONUNBUFFERED="1"),
        )

    def output(self) -> str:
        return Path(self.log.name).read_text(errors="replace")

    def alive(self) -> bool:
        return self.proc.poll() is None

    def stop(self) -> int:
        if self.alive():
            self.proc.send_signal(signal.SIGINT)
        try:
            code = self.proc.wait(20)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            code = self.proc.wait()
        os.unlink(self.log.name)
        return code


def node_proc(module: str, ns: str, params: dict, name: str) -> Proc:
    cmd = [sys.executable, "-m", module, "--ros-args", "-r", f"__ns:={ns}"]
    for key, value in params.items():
        text = ("true" if value else "false") if isinstance(value, bool) else str(value)
        cmd += ["-p", f"{key}:={text}"]
    return Proc(cmd, name)


def spin_until(executor, predicate: Callable[[], object], timeout: float) -> object:
    end = time.monotonic() + timeout
    value = predicate()
    while not value and time.monotonic() < end:
        executor.spin_once(timeout_sec=0.005)
        value = predicate()
    return value


# ----------------------------------------------------------------------------- ping-pong
def pong_main(ns: str, kind: str) -> int:
    """The echo side: every String on ``ping`` goes back on ``pong``."""

    def make():
        import rclpy
        from std_msgs.msg import String

        node = rclpy.create_node("pong", namespace=ns)
        pub = node.create_publisher(String, "pong", 10)
        node.create_subscription(String, "ping", pub.publish, 10)
        return node

    return run_node(make, executor=lambda node: executor_named(kind))


def bench_pingpong(rounds: int, kind: str = "single", interval_s: float = 0.0) -> dict:
    """Median round trip of a String between this process and an echo process, both
    spinning the ``kind`` executor (single: SingleThreadedExecutor, events: EventsExecutor);
    with ``interval_s``, this process sleeps that long between rounds (both ends wake from
    sleep each round, as a paced control loop's do)."""
    import rclpy
    from std_msgs.msg import String

    ns = f"/bench_pp_{uuid.uuid4().hex[:6]}"
    child = Proc(
        [sys.executable, str(Path(__file__).resolve()), "--pong", ns, "--pong-executor", kind],
        "pong",
    )
    node = rclpy.create_node("ping", namespace=ns)
    got: list[str] = []
    pub = node.create_publisher(String, "ping", 10)
    node.create_subscription(String, "pong", lambda m: got.append(m.data), 10)
    exe = executor_named(kind)
    exe.add_node(node)
    rtts: list[float] = []
    try:
        ready = spin_until(
            exe,
            lambda: pub.get_subscription_count() >= 1 and node.count_publishers(ns + "/pong") >= 1,
            60,
        )
        if not ready:
            raise RuntimeError("pong process did not come up:\n" + child.output()[-2000:])
        for i in range(rounds + 20):
            tag = str(i)
            start = time.perf_counter()
            pub.publish(String(data=tag))
            if not spin_until(exe, lambda tag=tag: got and got[-1] == tag, 5):
                continue
            if i >= 20:  # warm-up first
                rtts.append((time.perf_counter() - start) * 1000)
            if interval_s > 0:
                time.sleep(interval_s)
    finally:
        exe.shutdown()
        node.destroy_node()
        child.stop()
    return {"median": percentile(rtts, 50), "p99": percentile(rtts, 99), "rounds": len(rtts)}


# ----------------------------------------------------------------------------- one fleet
class Probe:
    """The bench's node: instruction publisher, status/gating watcher, obs/action timer."""

    def __init__(self, ns: str, num_agents: int) -> None:
        import rclpy

        from findshape_ros import ros_common as rc

        self.rc = rc
        self.node = rclpy.create_node("bench_probe", namespace=ns)
        self.exe = make_executor()  # the EventsExecutor: its own overhead hardly counts
        self.exe.add_node(self.node)
        self.num_agents = num_agents
        self.instr = publisher(self.node, INSTRUCTION)
        self.status: dict | None = None
        self.steps_total = 0
        self._last: tuple[int, int] | None = None  # (episode, step) of the last status seen
        subscription(self.node, STATUS, self._on_status, depth=STATUS_QUEUE, raw=True)
        self.gates: dict[str, float] = {}
        subscription(self.node, GATING, self._on_gate)
        self.obs_seen: dict[tuple[int, bytes], float] = {}
        self.latencies: list[float] = []
        self._subs: list = []

    def _on_status(self, raw: bytes) -> None:
        from rclpy.serialization import deserialize_message
        from std_msgs.msg import String

        st = json.loads(deserialize_message(raw, String).data)
        self.status = st
        ep, step = int(st["episode"]), int(st["step"])
        if self._last is not None:
            last_ep, last_step = self._last
            if ep == last_ep:
                self.steps_total += max(0, step - last_step)
            else:  # the rest of the episode(s) we did not see, then this one's steps
                done = st.get("last_episode") or {}
                if done.get("episode") == last_ep:
                    self.steps_total += max(0, int(done["steps"]) - last_step)
                self.steps_total += step
        self._last = (ep, step)

    def _on_gate(self, msg) -> None:
        _, _, stamp = self.rc.msg_to_gating(msg)
        if stamp is not None and stamp not in self.gates:
            self.gates[stamp] = time.perf_counter()

    def watch_latency(self, agents: list[int]) -> None:
        for i in agents:
            on_obs = lambda m, i=i: self._on_obs(i, m)  # noqa: E731
            on_action = lambda m, i=i: self._on_action(i, m)  # noqa: E731
            self._subs.append(subscription(self.node, OBSERVATION, on_obs, i, raw=True))
            self._subs.append(subscription(self.node, ACTION, on_action, i, raw=True))

    def unwatch(self) -> None:
        for sub in self._subs:
            self.node.destroy_subscription(sub)
        self._subs.clear()

    # Raw CDR, read in place (little-endian CDR, what Fast DDS sends): an observation starts
    # with its dim count and the first dim's label, "stamp/<episode>/<step>"; an action is
    # one string "<name>@<episode>/<step>".
    def _on_obs(self, agent: int, raw: bytes) -> None:
        now = time.perf_counter()
        n = int.from_bytes(raw[8:12], "little")
        label = raw[12 : 12 + n - 1]
        if label.startswith(b"stamp/"):
            self.obs_seen.setdefault((agent, label[6:]), now)

    def _on_action(self, agent: int, raw: bytes) -> None:
        now = time.perf_counter()
        n = int.from_bytes(raw[4:8], "little")
        stamp = raw[8 : 8 + n - 1].partition(b"@")[2]
        start = self.obs_seen.pop((agent, stamp), None)
        if start is not None:
            self.latencies.append((now - start) * 1000)

    def spin_for(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.exe.spin_once(timeout_sec=0.005)

    def close(self) -> None:
        self.exe.shutdown()
        self.node.destroy_node()


def rss_mb(pid: int) -> float:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    return float("nan")


def soak(probe, procs: list, seconds: float) -> dict:
    """RSS of every process (and this one) every SOAK_SAMPLE_S while the fleet steps."""
    pids = {p.name: p.proc.pid for p in procs} | {"bench": os.getpid()}
    series: dict[str, list[float]] = {name: [] for name in pids}
    t0, s0 = time.perf_counter(), probe.steps_total
    while True:
        for name, pid in pids.items():
            series[name].append(round(rss_mb(pid), 1))
        left = seconds - (time.perf_counter() - t0)
        if left <= 0:
            break
        probe.spin_for(min(SOAK_SAMPLE_S, left))
    settled = min(int(SOAK_SETTLE_S // SOAK_SAMPLE_S), len(series["bench"]) - 1)
    growth = {name: round(v[-1] - v[settled], 1) for name, v in series.items()}
    return {
        "seconds": seconds,
        "steps": probe.steps_total - s0,
        "sample_s": SOAK_SAMPLE_S,
        "rss_mb": series,
        "growth_mb": growth,
        "max_growth_mb": max(growth.values()),
        "load_after": load(),
    }


def set_parameter(node, exe, target: str, name: str, value: float) -> None:
    """Set a double parameter of the node ``target`` through its set_parameters service
    (``node`` is spun by ``exe``)."""
    from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
    from rcl_interfaces.srv import SetParameters

    client = node.create_client(SetParameters, f"{target}/set_parameters")
    try:
        if not spin_until(exe, client.service_is_ready, 30):
            raise RuntimeError(f"no parameter service on {target}")
        value_msg = ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=value)
        request = SetParameters.Request(parameters=[Parameter(name=name, value=value_msg)])
        future = client.call_async(request)
        if not spin_until(exe, future.done, 30) or not future.result().results[0].successful:
            raise RuntimeError(f"{target}: setting {name} to {value} failed")
    finally:
        node.destroy_client(client)


def bench_fleet(
    n: int, checkpoint: str, seconds: float, k_instructions: int, soak_s: float = 0.0
) -> dict:
    from std_msgs.msg import String

    from findshape_ros import ros_common as rc

    ns = f"/bench_{n}_{uuid.uuid4().hex[:6]}"
    world = FLEETS[n]
    out: dict = {"world": dict(world), "load_before": load()}
    sim = node_proc(
        "findshape_ros.sim_node",
        ns,
        {
            **world,
            "step_mode": "lockstep",
            "render": False,
            "action_timeout": 5.0,
            "status_hz": 1.0,
            "log_period": 5.0,
        },
        "sim",
    )
    lang = node_proc("findshape_ros.language_node", ns, {"log_period": 5.0}, "language")
    pol = node_proc(
        "findshape_ros.policy_node",
        ns,
        {"checkpoint": checkpoint, "num_agents": n, "log_period": 5.0},
        "policy",
    )
    procs = [sim, lang, pol]
    probe = Probe(ns, n)
    try:

        def up() -> bool:
            for p in procs:
                if not p.alive():
                    raise RuntimeError(f"{p.name} exited:\n{p.output()[-3000:]}")
            return (
                "policy ready" in pol.output()
                and "language ready" in lang.output()
                and probe.instr.get_subscription_count() >= 1
                and probe.status is not None
            )

        if not spin_until(probe.exe, up, 120):
            raise RuntimeError(
                "the suite did not come up:\n" + "\n".join(p.output()[-1500:] for p in procs)
            )
        texts = instructions(k_instructions + 1, salt=n)
        probe.instr.publish(String(data=texts[0]))
        if not spin_until(probe.exe, lambda: probe.steps_total > 20, 60):
            raise RuntimeError(
                "no lockstep steps:\n" + "\n".join(p.output()[-1500:] for p in procs)
            )
        probe.spin_for(1.0)  # warm-up

        # lockstep throughput, probe on status only
        out["load_lockstep"] = load()
        s0, t0 = probe.steps_total, time.perf_counter()
        probe.spin_for(seconds)
        out["lockstep_steps_per_s"] = (probe.steps_total - s0) / (time.perf_counter() - t0)

        # observation -> action latency: flat out (every process busy: on 2 cores the
        # sim, the policy and this probe queue for the CPU), then paced
        agents = list(range(n)) if n <= 3 else sorted({0, n // 2, n - 1})
        out["latency_agents_probed"] = agents
        for key, hz in (("obs_to_action", 0.0), ("obs_to_action_paced", PACED_HZ)):
            set_parameter(probe.node, probe.exe, f"{ns}/sim", "max_step_hz", hz)
            probe.watch_latency(agents)
            probe.spin_for(0.5)
            probe.latencies.clear()
            s0, t0 = probe.steps_total, time.perf_counter()
            probe.spin_for(seconds)
            probe.unwatch()
            lat = probe.latencies
            out[f"{key}_ms_median"] = percentile(lat, 50)
            out[f"{key}_ms_p99"] = percentile(lat, 99)
            out[f"{key}_samples"] = len(lat)
            out[f"{key}_steps_per_s"] = (probe.steps_total - s0) / (time.perf_counter() - t0)
        set_parameter(probe.node, probe.exe, f"{ns}/sim", "max_step_hz", 0.0)

        # instruction -> gate (new instructions: the encoder runs; then a cached one)
        def gate_latency(text: str) -> float | None:
            gid = rc.instruction_id(text)
            probe.gates.pop(gid, None)
            start = time.perf_counter()
            probe.instr.publish(String(data=text))
            if not spin_until(probe.exe, lambda: gid in probe.gates, 10):
                return None
            ms = (probe.gates[gid] - start) * 1000
            probe.spin_for(0.2)
            return ms

        fresh = [ms for t in texts[1:] if (ms := gate_latency(t)) is not None]
        cached = [ms for t in texts[1:] if (ms := gate_latency(t)) is not None]
        out.update(
            instruction_to_gate_ms_median=percentile(fresh, 50),
            instruction_to_gate_cached_ms_median=percentile(cached, 50),
            instruction_to_gate_samples=len(fresh),
        )
        out["load_after"] = load()
        if soak_s > 0:
            out["soak"] = soak(probe, procs, soak_s)
        out["errors"] = [p.name for p in procs if not p.alive()]
    finally:
        probe.close()
        codes = {p.name: p.stop() for p in procs}
    out["exit_codes"] = codes
    return out


# ----------------------------------------------------------------------------- main
def default_checkpoint(tmp: Path) -> tuple[str, str]:
    from findshape_policy.checkpoint import DEFAULT_DIR
    from findshape_policy.untrained import make_untrained_checkpoint

    if (DEFAULT_DIR / "config.json").is_file():
        return "default", "shipped"
    path = make_untrained_checkpoint(tmp / "untrained", encoder="default", num_agents=3)
    return str(path), "untrained, default encoder (the shipped one is not installed)"


def check_bars(results: dict) -> list[str]:
    lines = []
    for path, bars in BARS.items():  # a path of keys into the results: "agents_3.soak"
        part = results
        for name in path.split("."):
            part = part.get(name, {})
        for key, (op, bar) in bars.items():
            value = part.get(key)
            if value is None:
                continue
            ok = value <= bar if op == "<=" else value >= bar
            lines.append(
                f"{'PASS' if ok else 'FAIL'} {path}.{key} = {value:.2f} (bar {op} {bar:g})"
            )
    return lines


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    p.add_argument("--json", type=Path, help="write the results here")
    p.add_argument("--seconds", type=float, default=5.0, help="length of each timed part")
    p.add_argument("--checkpoint", help="policy checkpoint (default: shipped, else untrained)")
    p.add_argument("--fleets", default="3,30", help="fleet sizes to run, from: 3, 30")
    p.add_argument(
        "--instructions",
        type=int,
        default=10,
        help="new instructions timed for instruction -> gate",
    )
    p.add_argument("--pingpong-rounds", type=int, default=300)
    p.add_argument(
        "--soak", type=float, default=0.0, metavar="S", help="3 agents: S more seconds, RSS sampled"
    )
    p.add_argument("--pong", metavar="NS", help=argparse.SUPPRESS)
    p.add_argument("--pong-executor", default="single", help=argparse.SUPPRESS)
    args = p.parse_args(argv)
    if args.pong:
        return pong_main(args.pong, args.pong_executor)
    fleets = [int(x) for x in args.fleets.split(",") if x.strip()]
    unknown = [f for f in fleets if f not in FLEETS]
    if unknown:
        p.error(f"--fleets: unknown sizes {unknown}; choose from {sorted(FLEETS)}")

    import rclpy

    results: dict = {
        "machine": {
            "cpus": os.cpu_count(),
            "platform": platform.platform(),
            "python": platform.python_version(),
            "load_average": load(),
        }
    }
    with tempfile.TemporaryDirectory() as tmp:
        if args.checkpoint:
            ckpt, kind = args.checkpoint, "given"
        else:
            ckpt, kind = default_checkpoint(Path(tmp))
        results["checkpoint"] = {"path": ckpt, "kind": kind}
        rclpy.init()
        try:
            single = bench_pingpong(args.pingpong_rounds, "single")
            events = bench_pingpong(args.pingpong_rounds, "events")
            paced = bench_pingpong(args.pingpong_rounds // 3, "single", 1.0 / PACED_HZ)
            results.update(
                pingpong_ms_median=single["median"],
                pingpong_one_way_ms_median=single["median"] / 2,
                pingpong_ms_p99=single["p99"],
                pingpong_rounds=single["rounds"],
                pingpong_events_ms_median=events["median"],
                pingpong_events_ms_p99=events["p99"],
                pingpong_paced_ms_median=paced["median"],
                pingpong_paced_hz=PACED_HZ,
            )
            print(
                f"pingpong: median round trip {single['median']:.3f} ms (one way "
                f"{single['median'] / 2:.3f} ms) SingleThreadedExecutor; "
                f"{events['median']:.3f} ms EventsExecutor; {paced['median']:.3f} ms paced at "
                f"{PACED_HZ:g} Hz (both ends asleep between rounds)",
                flush=True,
            )
            for n in fleets:
                r = bench_fleet(
                    n, ckpt, args.seconds, args.instructions, args.soak if n == 3 else 0.0
                )
                r["obs_to_action_vs_pingpong"] = (
                    r["obs_to_action_ms_median"] / results["pingpong_ms_median"]
                )
                r["obs_to_action_paced_vs_pingpong"] = (
                    r["obs_to_action_paced_ms_median"] / results["pingpong_paced_ms_median"]
                )
                results[f"agents_{n}"] = r
                print(
                    f"agents_{n}: obs->action median {r['obs_to_action_ms_median']:.2f} ms, "
                    f"p99 {r['obs_to_action_ms_p99']:.2f} ms "
                    f"({r['obs_to_action_vs_pingpong']:.1f}x the ping-pong); at "
                    f"{r['obs_to_action_paced_steps_per_s']:.0f} steps/s "
                    f"{r['obs_to_action_paced_ms_median']:.2f} ms, p99 "
                    f"{r['obs_to_action_paced_ms_p99']:.2f} ms "
                    f"({r['obs_to_action_paced_vs_pingpong']:.1f}x); lockstep "
                    f"{r['lockstep_steps_per_s']:.1f} steps/s; instruction->gate "
                    f"{r['instruction_to_gate_ms_median']:.1f} ms (cached "
                    f"{r['instruction_to_gate_cached_ms_median']:.1f} ms); load "
                    f"{r['load_before']} -> {r['load_after']}",
                    flush=True,
                )
        finally:
            rclpy.try_shutdown()
    results["machine"]["load_average_after"] = load()
    results["bars"] = check_bars(results)
    soaked = results.get("agents_3", {}).get("soak")
    if soaked:
        print(f"soak: {soaked['seconds']:.0f} s, {soaked['steps']} steps; RSS growth after the "
              f"first minute (MB): {soaked['growth_mb']}")  # fmt: skip
    for line in results["bars"]:
        print(line)
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(results, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    try:
        sys.exit(main())
    except KeyboardInterrupt:
        sys.exit(130)
