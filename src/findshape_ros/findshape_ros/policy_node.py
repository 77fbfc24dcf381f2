"""The policy node: one action per agent per observation, from a trained checkpoint.

    python -m findshape_ros.policy_node --ros-args -r __ns:=/fleet \\
        -p checkpoint:=default -p num_agents:=3

Subscribes ``gating`` (the language node's gate, transient_local), every
``agent_<i>/observation`` and ``status`` (optional, ``follow_status``); publishes
``agent_<i>/action`` as ``"<action>@<episode>/<step>"``, naming the observation it answers
(formats: ``findshape_ros.ros_common``). Each agent keeps its LSTM memory (one memory for
the centralized ``paper`` variant); it is zeroed when a new gate comes into use and, per
agent, when an observation of a new episode arrives.

Acting
- Per-agent variants (gated_attention, concat, blind): when every agent's observation is
  in they are answered in one forward pass; otherwise those that are in are answered
  together ``batch_wait`` (1 ms) after the first of them arrived, whatever the others do
  (0: each agent is answered on arrival). Nothing waits longer for a missing agent.
- ``paper`` (centralized): waits until every agent's observation of the same step is in,
  then answers all of them at once; older partial steps are dropped.
- Before any usable gate, observations are kept (the newest per agent) and answered as soon
  as a gate arrives.
- An observation with the stamp already answered (the sim re-publishes while waiting, e.g.
  when our first action went out before the sim's subscription matched) gets the same
  action again, without stepping the memory. An older stamp is stale: ignored with a log
  line, unless stale stamps keep coming for ``stale_reset`` seconds (a sim restarted
  without a status topic), or the status's ``run_id`` changes: then the agent starts over.

Which gate: the newest valid one on ``gating``; with ``follow_status`` (default) the gate
whose instruction id is the sim status's ``instruction_id`` when the node has it, so a gate
for an instruction the sim refused is not used. A gate is valid when its layout is the
checkpoint's (its variant's ``condition_labels`` and ``condition_shape``) and its values are finite.

Bad input on any topic (undecodable bytes, wrong layout, wrong sizes, out-of-range cell
codes, stale stamps) is dropped with a rate-limited log line; the node keeps serving.

Every second it publishes its health on ``/diagnostics`` (``findshape_ros.diagnostics``):
actions/s, the gate in use and its age, bad inputs; WARN while observations wait for a gate
or bad input arrived in the last second.

The acting path is ``findshape_policy.acting.FleetActing.act_agents``: the variant's forward
pass without its value head, with oneDNN off and one torch thread by default (``threads``).
"""

from __future__ import annotations

if __name__ == "__main__":  # a signal while the imports below load: exit 0, quietly
    from findshape_ros.runner import exit_quietly_while_loading

    exit_quietly_while_loading()

import hashlib
import re
import time
from collections import OrderedDict
from collections.abc import Callable

import numpy as np
import torch
from rclpy.node import Node
from rclpy.serialization import deserialize_message
from std_msgs.msg import Float32MultiArray, String, UInt8MultiArray

from findshape_policy.acting import set_torch_threads
from findshape_sim.reading import kinds_table

from . import ros_common as rc
from .cdr import parse_observation_cdr, string_cdr
from .diagnostics import OK, WARN, Diagnostics, Rate
from .params import TypedParameters, bool_param, float_param, int_param, str_param
from .runner import EXECUTORS, executor_named, init_node_process, run_node
from .topics import ACTION, GATING, OBSERVATION, READING, STATUS, publisher, subscription

# Channels the one-hot encoder reads and how many codes each has (type, color, dir, self).
_CELL_LIMITS = np.array([6, 5, 5, 2], dtype=np.uint8)
MAX_GATES = 64


def load_bundle(checkpoint: str):
    """``PolicyBundle.load`` with a start-up error (``ValueError``: one line, exit 2) when the
    shipped checkpoint is missing."""
    from findshape_policy.checkpoint import DEFAULT_DIR, CheckpointError
    from findshape_policy.loaded_policy import PolicyBundle

    try:
        return PolicyBundle.load(checkpoint or "default")
    except CheckpointError:
        if checkpoint in ("", "default") and not (DEFAULT_DIR / "config.json").is_file():
            raise CheckpointError(
                f"the shipped checkpoint is not installed ({DEFAULT_DIR} is missing); pass "
                "-p checkpoint:=PATH (a folder with model.safetensors and config.json; "
                "findshape_policy.untrained.make_untrained_checkpoint makes one for wiring)"
            ) from None
        raise


_STATUS_FIELD = {
    k: re.compile(rb'"' + k.encode() + rb'"\s*:\s*"([0-9a-fA-F]*)"')
    for k in ("instruction_id", "run_id")
}


class PolicyNode(Node):
    """Answers every agent's observation with an action (see the module doc)."""

    def __init__(self, **kwargs) -> None:
        super().__init__("policy", **kwargs)
        # Every value is held to its descriptor (type, range, choices); the writable ones
        # (stale_reset, log_period) take effect when set: see _on_param.
        self.params = TypedParameters(self)
        p = self.params.declare
        p(
            "checkpoint",
            "default",
            str_param("policy checkpoint folder, or 'default' for the shipped one"),
        )
        p("num_agents", 0, int_param("fleet size (0 = the checkpoint's)", 0, 254))
        p("greedy", False, bool_param("take the most likely action instead of sampling"))
        p("seed", 0, int_param("sampling seed", 0, 2**31 - 1))
        p("threads", 1, int_param("torch threads (1 suits a shared machine)", 1, 256))
        p(
            "follow_status",
            True,
            bool_param("use the gate of the instruction the sim's status names when it is known"),
        )
        p(
            "stale_reset",
            2.0,
            float_param(
                "seconds of only-stale observations for an agent "
                "before it starts over (a restarted sim)",
                0.0,
                3600.0,
                read_only=False,
            ),
        )
        p(
            "batch_wait",
            0.001,
            float_param(
                "per-agent variants: seconds an observation waits for "
                "the other agents' before a partial batch is acted "
                "on (0 = act on each at once)",
                0.0,
                1.0,
                True,
            ),
        )
        p(
            "executor",
            "events",
            str_param(
                "events (rclpy's EventsExecutor, less overhead per "
                "message) or single (SingleThreadedExecutor)",
                choices=EXECUTORS,
            ),
        )
        p(
            "log_period",
            2.0,
            float_param(
                "seconds between repeated log lines about bad input", 0.0, 3600.0, read_only=False
            ),
        )
        g = self.params
        set_torch_threads(g["threads"])
        self.rlog = rc.RateLimitedLog(self.get_logger(), g["log_period"])
        self.bundle = load_bundle(g["checkpoint"])
        cfg = self.bundle.config
        self.num_agents = int(g["num_agents"]) or cfg.num_agents
        self.acting = self.bundle.acting(self.num_agents, greedy=g["greedy"], seed=g["seed"])
        self.paper = cfg.kind.centralized  # acts on whole steps only
        self.needs_gate = cfg.kind.reads != "nothing"
        self.gate_shape = tuple(self.bundle.condition_shape)
        self.gate_labels = cfg.kind.condition_labels
        self.obs_shape = (cfg.view_size, cfg.view_size, cfg.num_channels)
        self.follow_status = bool(g["follow_status"])
        self.stale_reset = float(g["stale_reset"])

        a = self.num_agents
        self.pending: list[tuple[np.ndarray, rc.Stamp | None] | None] = [None] * a
        self.answered: list[tuple[rc.Stamp, int] | None] = [None] * a
        self.episode: list[int | None] = [None] * a  # episode each agent's memory belongs to
        self.stale_since: list[float | None] = [None] * a
        self.gates: OrderedDict[str, np.ndarray] = OrderedDict()
        self.latest_gate: str | None = None
        self.status_instruction: str | None = None
        self.run_id: str | None = None
        self.active_gate: str | None = None
        self.gate_since: float | None = None  # monotonic time the active gate came into use
        if not self.needs_gate:
            self.active_gate = "none"
            self.gate_since = time.monotonic()
            self.acting.set_condition(None)
        # counters (tests and tools read them)
        self.actions_sent = 0
        self.forward_passes = 0
        self.bad_inputs = 0
        self.last_error: str | None = None

        self.action_pubs = [publisher(self, ACTION, i) for i in range(a)]
        # raw subscriptions: bytes that do not decode must not raise inside the executor
        subscription(self, GATING, self._guard(self._on_gate), raw=True)
        self.reads_text = self.needs_gate and self.gate_labels != rc.TABLE_LABELS
        if self.reads_text:  # a gate that reads text: from each reading's plain sentence
            # the text encoder now, before "policy ready": built on the first reading, its
            # import and weights (3-5 s of CPU, 20-40 s under load) held up every callback,
            # observations and status included, and the sim waited on actions all along
            from findshape_language.text import EncoderNotFoundError

            try:
                self.bundle.gater()
            except EncoderNotFoundError as e:  # a start-up error: one line, exit 2
                raise ValueError(f"the checkpoint's text encoder: {e}") from None
            subscription(self, READING, self._guard(self._on_reading), raw=True)
        if self.follow_status:
            subscription(self, STATUS, self._guard(self._on_status), raw=True)
        for i in range(a):
            subscription(self, OBSERVATION, self._guard(self._obs_cb(i)), i, raw=True)
        # a partial batch is flushed by this timer (EventsExecutor has no guard conditions)
        self.batch_wait = float(g["batch_wait"])
        self.flush_timer = self.create_timer(max(self.batch_wait, 1e-4), self._guard(self._flush))
        self.flush_timer.cancel()
        self._actions_rate, self._bad_rate = Rate(), Rate()
        self.diagnostics = Diagnostics(self, self._health)
        self.get_logger().info(
            f"policy ready: checkpoint {self.bundle.checkpoint.path} ({cfg.variant}), "
            f"{a} agents, {'greedy' if self.acting.greedy else 'sampling'}, "
            f"{torch.get_num_threads()} torch thread(s); waiting for "
            f"{self.resolve_topic_name(GATING.name) if self.needs_gate else 'observations'}"
        )
        self.params.on_change = self._on_param

    def _on_param(self, name: str, value) -> None:
        """A writable parameter was set (``ros2 param set``): use the new value from now on."""
        if name == "stale_reset":
            self.stale_reset = float(value)
        elif name == "log_period":
            self.rlog.period = float(value)
        else:  # only the two above are writable (test_policy_node checks it)
            return
        self.get_logger().info(f"{name} is now {value:g}")

    # ---------------------------------------------------------------- helpers

    def _guard(self, fn: Callable) -> Callable:
        return rc.guarded(fn, self._bad)

    def _bad(self, key: str, message: str) -> None:
        self.bad_inputs += 1
        self.last_error = message
        self.rlog.warn(key, message)

    # ---------------------------------------------------------------- gate
    def _on_gate(self, raw: bytes) -> None:
        try:
            msg = deserialize_message(raw, Float32MultiArray)
            arr, labels, stamp = rc.msg_to_gating(msg)
        except Exception as e:
            self._bad(
                "gate", f"gate ignored: not a usable Float32MultiArray ({type(e).__name__}: {e})"
            )
            return
        if self.reads_text and labels == rc.TABLE_LABELS:
            return  # the language node's table; this policy conditions on the reading
        if arr.shape != self.gate_shape or labels != self.gate_labels:
            got = dict(zip(labels, arr.shape, strict=True))
            want = dict(zip(self.gate_labels, self.gate_shape, strict=True))
            self._bad("gate", f"gate ignored: layout {got}, this policy expects {want}")
            return
        if not np.isfinite(arr).all():
            self._bad("gate", "gate ignored: it holds NaN or infinite values")
            return
        gid = stamp or "anon-" + hashlib.sha1(arr.tobytes()).hexdigest()[:12]
        self._add_gate(gid, np.array(arr, dtype=np.float32))
        self.latest_gate = gid
        self._select_gate()

    def _on_reading(self, raw: bytes) -> None:
        from findshape_sim.reading import Reading

        reading = Reading.from_json(deserialize_message(raw, String).data)
        if reading.refused:
            return
        gate = self.bundle.gater().condition(reading.sentence())
        self._add_gate(reading.id, np.asarray(gate, dtype=np.float32).reshape(self.gate_shape))
        self.latest_gate = reading.id
        self._select_gate()

    def _add_gate(self, gid: str, gate: np.ndarray) -> None:
        self.gates[gid] = gate
        self.gates.move_to_end(gid)
        while len(self.gates) > MAX_GATES:
            self.gates.popitem(last=False)

    def _on_status(self, raw: bytes) -> None:
        # The sim publishes a status every step: look for the two fields in the bytes (a
        # JSON string value cannot hold an unescaped quote, so the keys match only as keys).
        found = [_STATUS_FIELD[k].search(raw) for k in ("instruction_id", "run_id")]
        if all(found):
            iid, run_id = (found[0].group(1).decode() or None), found[1].group(1).decode()
        else:
            try:
                status = rc.msg_to_status(deserialize_message(raw, String))
                iid, run_id = status.get("instruction_id") or None, status.get("run_id")
            except Exception as e:
                self._bad("status", f"status ignored: not a JSON object ({type(e).__name__}: {e})")
                return
        if run_id and self.run_id and run_id != self.run_id:
            self.get_logger().info(
                f"sim restarted (run {self.run_id} -> {run_id}): every agent starts over"
            )
            self._start_over(range(self.num_agents))
        self.run_id = run_id or self.run_id
        if iid != self.status_instruction:
            self.status_instruction = iid
            if iid and iid not in self.gates and self.gate_labels == rc.TABLE_LABELS:
                self._gate_from_status(raw, iid)
            self._select_gate()

    def _gate_from_status(self, raw: bytes, iid: str) -> None:
        """The sim's status names the kinds of its task: a table policy needs nothing else,
        so a policy (re)started after the language node's gate is gone still acts on the
        sim's task, never on another."""
        try:
            status = rc.msg_to_status(deserialize_message(raw, String))
            table = kinds_table(status.get("kinds") or [])
        except Exception as e:
            self._bad("status", f"status kinds ignored ({type(e).__name__}: {e})")
            return
        if table.any():
            self._add_gate(iid, table)

    def _select_gate(self) -> None:
        gid = self.latest_gate
        if self.follow_status and self.status_instruction in self.gates:
            gid = self.status_instruction
        if gid is None or gid == self.active_gate:
            return
        self.acting.set_condition(self.gates[gid])
        self.acting.reset_agents()
        self.get_logger().info(
            f"gate {gid} in use{'' if self.active_gate is None else ' (new)'}; memory reset"
        )
        self.active_gate = gid
        self.gate_since = time.monotonic()
        self._flush()

    def _health(self) -> tuple[int, str, dict]:
        """/diagnostics: (level, message, key figures)."""
        now = time.monotonic()
        rate = self._actions_rate(self.actions_sent, now)
        bad = self._bad_rate(self.bad_inputs, now)
        waiting = sum(p is not None for p in self.pending)
        values = {
            "actions/s": rate,
            "actions sent": self.actions_sent,
            "forward passes": self.forward_passes,
            "gate": self.active_gate or "",
            "gate age (s)": None if self.gate_since is None else now - self.gate_since,
            "sim instruction id": self.status_instruction or "",
            "bad inputs": self.bad_inputs,
            "bad inputs/s": bad,
            "last error": self.last_error or "",
            "observations waiting": waiting,
        }
        if self.active_gate is None and waiting:
            return (
                WARN,
                (
                    f"observations arrive but no gate: nothing to act on (waiting on "
                    f"{self.resolve_topic_name(GATING.name)})"
                ),
                values,
            )
        if bad > 0:
            return WARN, f"bad input: {self.last_error}", values
        if self.active_gate is None:
            return OK, "waiting for a gate", values
        return OK, f"acting on gate {self.active_gate}: {rate:.0f} actions/s", values

    def _start_over(self, agents) -> None:
        for i in agents:
            self.answered[i] = None
            self.episode[i] = None
            self.stale_since[i] = None
        self.acting.reset_agents(list(agents))

    # ---------------------------------------------------------------- observations
    def _obs_cb(self, agent: int) -> Callable[[bytes], None]:
        def on_observation(raw: bytes) -> None:
            self._on_obs(agent, raw)

        return on_observation

    def _on_obs(self, agent: int, raw: bytes) -> None:
        fast = parse_observation_cdr(raw, self.obs_shape)
        if fast is not None:
            obs, stamp = fast
        else:
            try:
                obs, stamp = rc.msg_to_obs(deserialize_message(raw, UInt8MultiArray))
            except Exception as e:
                self._bad(
                    f"obs{agent}", f"agent {agent}: observation ignored ({type(e).__name__}: {e})"
                )
                return
        if obs.shape != self.obs_shape:
            self._bad(
                f"obs{agent}",
                f"agent {agent}: observation of shape {obs.shape} ignored; "
                f"this policy sees {self.obs_shape} windows",
            )
            return
        if (obs[..., :4] >= _CELL_LIMITS).any():
            self._bad(
                f"obs{agent}",
                f"agent {agent}: observation ignored: cell codes out of "
                f"range (type<6, color<5, agent_dir<5, self<2)",
            )
            return
        if stamp is not None and not self._fresh(agent, stamp):
            return
        self.pending[agent] = (obs, stamp)
        if self.active_gate is None:
            self.rlog.info(
                "nogate",
                f"observations arriving but no gate yet on "
                f"{self.resolve_topic_name(GATING.name)}; they wait for one",
            )
            return
        if self.paper:
            self._act_paper()
        elif self.batch_wait <= 0:
            self._act([agent])
        elif all(p is not None for p in self.pending):
            self._act(list(range(self.num_agents)))
        elif self.flush_timer.is_canceled():
            self.flush_timer.reset()

    def _fresh(self, agent: int, stamp: rc.Stamp) -> bool:
        """False for a stamp already answered (the answer is re-sent) or stale."""
        done = self.answered[agent]
        if done is None:
            return True
        if stamp == done[0]:
            self.action_pubs[agent].publish(string_cdr(rc.format_action(done[1], stamp)))
            self.rlog.info(
                f"dup{agent}",
                f"agent {agent}: observation {stamp} again; re-sent {rc.action_name(done[1])!r}",
            )
            return False
        if stamp > done[0]:
            self.stale_since[agent] = None
            return True
        now = time.monotonic()
        since = self.stale_since[agent]
        if since is None:
            self.stale_since[agent] = since = now
        if now - since >= self.stale_reset:
            self.get_logger().warning(
                f"agent {agent}: observation stamps went back from "
                f"{done[0]} to {stamp} for {now - since:.1f} s; starting "
                "over (sim restarted?)"
            )
            self._start_over([agent])
            return True
        self._bad(
            f"stale{agent}",
            f"agent {agent}: stale observation {stamp} ignored (already answered {done[0]})",
        )
        return False

    def _flush(self) -> None:
        self.flush_timer.cancel()
        if self.active_gate is None:
            return
        if self.paper:
            self._act_paper()
            return
        ready = [i for i, p in enumerate(self.pending) if p is not None]
        if ready:
            self._act(ready)

    def _act_paper(self) -> None:
        stamps = [p[1] for p in self.pending if p is not None]
        known = [s for s in stamps if s is not None]
        newest = max(known) if known else None
        for i, p in enumerate(self.pending):  # a newer step makes older partial ones moot
            if p is not None and p[1] is not None and newest is not None and p[1] < newest:
                self.pending[i] = None
        complete = all(p is not None for p in self.pending)
        if complete and len({p[1] for p in self.pending}) == 1:
            self._act(list(range(self.num_agents)))

    def _act(self, agents: list[int]) -> None:
        batch = [self.pending[i] for i in agents]
        for i in agents:
            self.pending[i] = None
        for i, (_, stamp) in zip(agents, batch, strict=True):
            if stamp is not None and stamp.episode != self.episode[i]:
                self.acting.reset_agents([i])  # a new episode (for paper: all of memory)
                self.episode[i] = stamp.episode
        codes = self.acting.act_agents(torch.from_numpy(np.stack([b[0] for b in batch])), agents)
        self.forward_passes += 1
        for i, (_, stamp), code in zip(agents, batch, codes, strict=True):
            self.action_pubs[i].publish(string_cdr(rc.format_action(int(code), stamp)))
            self.answered[i] = None if stamp is None else (stamp, int(code))
            self.actions_sent += 1


def main(args=None) -> int:
    # the executor its `executor` parameter names (run_node drives it with spin_once: on
    # Jazzy the EventsExecutor's spin does not return when a signal shuts the context down)
    return run_node(PolicyNode, args, executor=lambda node: executor_named(node.params["executor"]))


if __name__ == "__main__":
    init_node_process(main)
