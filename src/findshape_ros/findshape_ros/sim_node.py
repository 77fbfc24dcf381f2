"""The simulator node: one FindShape world, driven over ROS 2 topics.

    python -m findshape_ros.sim_node --ros-args -r __ns:=/fleet -p num_agents:=3

Subscribes ``reading`` (the language node's reading of the current instruction: the sim
never reads instruction text itself), ``refused`` and ``agent_<i>/action``; publishes
``agent_<i>/observation``, ``status``, ``render``, ``map`` (the walls, at each episode start)
and ``markers`` (the scene, at most ``markers_hz``), all in frame ``map``
(``findshape_ros.viz``), ``/clock`` (``sim_step_s`` per step, so other nodes can run with
``use_sim_time:=true``; ``publish_clock:=false`` for every sim but one in a domain) and
``/diagnostics`` (1 Hz); serves ``reset`` (std_srvs/Trigger: start the current task over)
and ``stop`` (std_srvs/Trigger: end the episode and wait).
Formats and QoS are in ``findshape_ros.ros_common`` and
docs/ros.md. Until a reading arrives the world idles and ``status`` says "waiting for
instruction". A reading with the id of the current one changes nothing. Bad input never
stops the node: it is logged (rate-limited), named in ``status.error``, and the next good
input is served. With
``accept_actions_from:=policy`` (what scripts/fleet.py sets) actions from any other node
move nothing and are logged at most once per second, naming the publisher's node
(``findshape_ros.action_sources``).
"""

from __future__ import annotations

if __name__ == "__main__":  # a signal while the imports below load: exit 0, quietly
    from findshape_ros.runner import exit_quietly_while_loading

    exit_quietly_while_loading()

import json
import os
import time
from collections import deque
from collections.abc import Callable

import numpy as np
from rclpy.node import Node
from rclpy.serialization import deserialize_message
from std_msgs.msg import String

from findshape_sim.config import ConfigError, WorldConfig
from findshape_sim.core import BatchedWorld
from findshape_sim.reading import Reading
from findshape_sim.tasks import Target, Task, instruction_id

from . import ros_common as rc
from . import viz
from .action_sources import ActionSources, GidExecutor, gid_of, parse_allowed, want_publisher_gid
from .cdr import cdr_string, obs_cdr
from .diagnostics import ERROR, OK, WARN, Diagnostics, Rate
from .params import TypedParameters, bool_param, float_param, int_param, str_param
from .runner import init_node_process, run_node
from .topics import (
    ACTION,
    CLOCK,
    FRAME_ID,
    INSTRUCTION,
    MAP,
    MARKERS,
    OBSERVATION,
    READING,
    REFUSED,
    RENDER,
    RESET_SERVICE,
    STATUS,
    STOP_SERVICE,
    publisher,
    subscription,
)

STEP_MODES = ("lockstep", "rate")
UNATTRIBUTED_WAIT = 1.0  # s an action may wait for the graph to name its publisher's node
UNATTRIBUTED_MAX = 1000  # actions waiting so at most; more are refused at once

# Status: at most one every STATUS_PERIOD seconds, plus one at once whenever the state, the
# episode or the instruction changes (so every episode's end is published), instead of one per
# step: at ~300 steps/s a depth-1 status queue lost messages for every reader.
STATUS_PERIOD = 0.1
ON_INSTRUCTION = ("reset", "keep")


def _render(world: BatchedWorld, tile: int, **labels) -> np.ndarray:
    """``render.render_frame`` (header, wanted objects, views), else a flat picture."""
    try:
        from findshape_sim.render import frame_tile, render_frame
    except ImportError:  # the renderer module (Pillow) is optional for the node
        return _flat_render(world, max(4, tile))
    tile = frame_tile(world.config.size) if tile <= 0 else max(4, tile)
    return render_frame(world, 0, tile, **labels)


_PALETTE = np.array(
    [[0, 0, 0], [230, 60, 50], [50, 100, 230], [40, 170, 70], [235, 200, 40]], dtype=np.uint8
)


def _flat_render(world: BatchedWorld, tile: int) -> np.ndarray:
    """A plain fallback picture: walls grey, objects in their color, agents white."""
    grid, color, occ = world.grid[0], world.color[0], world.occupant[0]
    img = np.full((*grid.shape, 3), 20, dtype=np.uint8)
    img[grid == 2] = 110
    objects = (grid == 3) | (grid == 4)
    img[objects] = _PALETTE[color[objects]]
    img[occ > 0] = 255
    return np.repeat(np.repeat(img, tile, axis=0), tile, axis=1)


# Parameter descriptors, read-only unless said otherwise; TypedParameters holds every
# value to its descriptor: type (an integer for a double is converted), range, choices.
_int = int_param
_bool = bool_param


def _float(desc: str, lo: float, hi: float, read_only: bool = True):
    return float_param(desc, lo, hi, read_only)


def _str(desc: str, choices: tuple[str, ...] | None = None):
    return str_param(desc, choices=choices)


class SimNode(Node):
    """Owns ``BatchedWorld(num_worlds=1, auto_reset=False)`` and serves it over topics."""

    def __init__(self, **kwargs) -> None:
        super().__init__("sim", **kwargs)
        d = WorldConfig()
        # self.params[name] is the value now: a writable one takes effect where it is read
        self.params = TypedParameters(self)
        p = self.params.declare

        p("size", d.size, _int("grid side, border walls included", 4, 255))
        p("num_agents", d.num_agents, _int("fleet size", 1, 254))
        p("num_balls", d.num_balls, _int("balls per episode", 0, 10000))
        p("num_boxes", d.num_boxes, _int("boxes per episode", 0, 10000))
        p("view_size", d.view_size, _int("side of each agent's window (odd)", 3, 31))
        p("max_steps", d.max_steps, _int("steps before an episode times out", 1, 1_000_000))
        p("seed", 0, _int("world seed; -1 draws one", -1, 2**31 - 1))
        p(
            "step_mode",
            "lockstep",
            _str(
                "lockstep: step when every agent answered the current "
                "observation; rate: step at rate_hz",
                STEP_MODES,
            ),
        )
        p("rate_hz", 10.0, _float("steps per second in rate mode", 0.1, 1000.0))
        p(
            "max_step_hz",
            0.0,
            _float(
                "lockstep: at most this many steps/s (0 = no cap)", 0.0, 1000.0, read_only=False
            ),
        )
        p(
            "action_timeout",
            2.0,
            _float(
                "lockstep: seconds to wait for actions before the "
                "missing ones count as 'still' (0 = wait forever)",
                0.0,
                3600.0,
                read_only=False,
            ),
        )
        p(
            "republish_period",
            1.0,
            _float(
                "lockstep: re-publish the current observation to "
                "agents that have not answered, every this many "
                "seconds (0 = never)",
                0.0,
                60.0,
                read_only=False,
            ),
        )
        p(
            "on_instruction",
            "reset",
            _str(
                "a new instruction resets the world, or keeps it and changes only the task",
                ON_INSTRUCTION,
            ),
        )
        p("auto_reset", True, _bool("start the next episode when one ends", read_only=False))
        p(
            "instruction",
            "",
            _str(
                "an instruction to start with (optional): published on "
                "'instruction' once a language node listens"
            ),
        )
        p("render", True, _bool("publish rendered frames on 'render'"))
        p("render_hz", 5.0, _float("frames per second on 'render' (0 = one per step)", 0.0, 60.0))
        p(
            "render_tile",
            0,
            _int(
                "pixels per grid cell in rendered frames (0 = the smallest "
                "that makes them at least 480 px wide: 24 for 20x20; "
                "1..3 count as 4)",
                0,
                64,
                False,
            ),
        )
        p(
            "markers_hz",
            10.0,
            _float(
                "at most this many MarkerArrays per second on 'markers' "
                "(one at each episode start, and after the last step "
                "when steps come faster)",
                0.1,
                100.0,
            ),
        )
        p("viz", True, _bool("publish 'map' and 'markers'"))
        p(
            "publish_clock",
            True,
            _bool(
                "publish sim time on /clock (absolute: only one sim "
                "per ROS domain may, so false for the others)"
            ),
        )
        p(
            "sim_step_s",
            0.1,
            _float(
                "sim time per step, seconds (/clock and the stamps of "
                "map, markers, render and diagnostics)",
                1e-6,
                3600.0,
            ),
        )
        p("status_hz", 1.0, _float("heartbeat status messages per second", 0.1, 10.0))
        p(
            "log_period",
            2.0,
            _float("seconds between repeated log lines about bad input", 0.0, 3600.0),
        )
        p(
            "accept_actions_from",
            "",
            _str(
                "take actions only from these nodes (comma-"
                "separated; relative names are in the sim's "
                "namespace, e.g. 'policy'); '' or 'any': anyone"
            ),
        )

        g = self.params
        self.config = WorldConfig(
            size=g["size"],
            num_agents=g["num_agents"],
            num_balls=g["num_balls"],
            num_boxes=g["num_boxes"],
            view_size=g["view_size"],
            max_steps=g["max_steps"],
        )
        self.step_mode = g["step_mode"]  # one of STEP_MODES: the descriptor's choices
        self.on_instruction = g["on_instruction"]
        seed = g["seed"]
        self.world = BatchedWorld(
            num_worlds=1, config=self.config, auto_reset=False, seed=None if seed < 0 else seed
        )
        self.rlog = rc.RateLimitedLog(self.get_logger(), g["log_period"])
        try:
            allowed = parse_allowed(g["accept_actions_from"])
        except ValueError as e:
            raise ConfigError(str(e)) from None
        # Refused actions: one log line per second at most, naming the publisher's node.
        self.sources = None if allowed is None else ActionSources(self, allowed)
        self.refused_log = rc.RateLimitedLog(self.get_logger(), max(1.0, g["log_period"]))
        self.actions_refused = 0
        self.num_agents = self.config.num_agents

        # ------------------------------------------------------------ state
        self.state = rc.WAITING
        self.task: Task | None = None
        self.reading: Reading | None = None
        self.instruction = ""
        self.refusal: dict | None = None
        self.episode = -1  # incremented as each episode starts: the first is 0
        self.collected = 0
        self.pickups = 0
        self.episodes_done = 0
        self.last_episode: dict | None = None
        self.recent_episodes: deque[dict] = deque(maxlen=8)
        self.error: str | None = None
        self.error_count = 0
        self.run_id = os.urandom(4).hex()
        self._pending: tuple[Task, Reading] | None = None
        self._initial_instruction = self.params["instruction"]
        # with an instruction parameter, other (latched) readings wait until ours is read
        self._await_id = (
            instruction_id(self._initial_instruction)
            if (self._initial_instruction.strip())
            else None
        )
        self._actions: list[int | None] = [None] * self.num_agents
        self._obs_time = 0.0  # when the current observation was published
        self._step_time = 0.0
        self._republish_time = 0.0
        self._status_time = 0.0
        self._status_dirty = True
        self._unattributed: deque[tuple[float, int, bytes, bytes]] = deque()
        self._status_sent: tuple | None = None  # _status_key() of the last status published
        # sim time: sim_step_s per step, counted over every episode since the start
        self.sim_steps = 0
        self._step_ns = max(1, round(float(g["sim_step_s"]) * 1e9))
        self._previous_stamp: rc.Stamp | None = None  # last observation before a reset
        # health (diagnostics): when every agent last answered in time, timeout steps
        self._answered_time = time.monotonic()
        self.timeout_steps = 0
        self.late_actions = 0
        self._markers_time = 0.0
        self._markers_dirty = False

        # ------------------------------------------------------------ topics
        self.obs_pubs = [publisher(self, OBSERVATION, i) for i in range(self.num_agents)]
        self.status_pub = publisher(self, STATUS)
        self.render_pub = publisher(self, RENDER) if g["render"] else None
        self.instruction_pub = publisher(self, INSTRUCTION)
        self.map_pub = self.markers_pub = self.clock_pub = None
        if g["viz"]:
            self.map_pub = publisher(self, MAP)
            self.markers_pub = publisher(self, MARKERS)
        if g["publish_clock"]:
            self.clock_pub = publisher(self, CLOCK)
        if self.get_parameter("use_sim_time").value:
            # the sim is the clock: on its own /clock its timers would wait for steps that
            # wait for its timers
            from rclpy.parameter import Parameter

            self.set_parameters([Parameter("use_sim_time", value=False)])
            self.get_logger().warning(
                "use_sim_time ignored: the sim is the clock (it publishes sim time on /clock)"
            )
        # raw: a malformed message must not raise inside the executor
        subscription(self, READING, self._on_reading_raw, raw=True)
        subscription(self, REFUSED, self._on_refused_raw, raw=True)
        from std_srvs.srv import Trigger

        self.create_service(Trigger, RESET_SERVICE, self._on_reset)
        self.create_service(Trigger, STOP_SERVICE, self._on_stop)
        self.action_topics = [
            self.resolve_topic_name(ACTION.for_agent(i)) for i in range(self.num_agents)
        ]
        for i in range(self.num_agents):
            sub = subscription(self, ACTION, self._action_cb(i), i, raw=True)
            if self.sources is not None:
                want_publisher_gid(sub)  # GidExecutor passes (raw, info with the GID)

        # ------------------------------------------------------------ timers
        # 100 Hz while there is something to serve (an episode, a reading to apply, a status
        # to send); cancelled when idle and woken by every callback: an idle sim's 100
        # wake-ups a second, each rebuilding the executor's wait set, cost 27% of a core.
        self._service_timer = self.create_timer(0.01, self._guard(self._service))
        self._cap_timer = self.create_timer(1.0, self._guard(self._capped_step))
        self._cap_timer.cancel()  # set to the due step's moment (max_step_hz)
        self.create_timer(1.0 / g["status_hz"], self._guard(self._heartbeat))
        if self.step_mode == "rate":
            self.create_timer(1.0 / g["rate_hz"], self._guard(self._rate_step))
        render_hz = g["render_hz"]
        if self.render_pub is not None and render_hz > 0:
            self.create_timer(1.0 / render_hz, self._guard(self._publish_render))
        if self.markers_pub is not None:
            self.create_timer(1.0 / g["markers_hz"], self._guard(self._markers_timer))
        self._steps_rate = Rate()
        self.diagnostics = Diagnostics(self, self._health, stamp=self.sim_now)
        # compile (or load from numba's cache) the kernels before the first instruction, not
        # on it: in a fresh checkout the first reset and step took 7 + 6 s, and fleet.py,
        # seeing "waiting" that long, sent its instruction again and again
        self._warm_timer = self.create_timer(0.05, self._guard(self._warm_up))

        self.get_logger().info(
            f"sim ready: {self.config.size}x{self.config.size}, {self.num_agents} agents, "
            f"{self.step_mode} steps, actions from "
            f"{'anyone' if self.sources is None else self.sources.describe() + ' only'}, "
            f"waiting for a reading on {self.resolve_topic_name(READING.name)}"
        )
        self._publish_status()
        self._publish_clock()

    # ---------------------------------------------------------------- helpers
    def sim_now(self):
        """The sim time now (builtin_interfaces/Time): ``sim_step_s`` per step taken."""
        return viz.sim_time(self.sim_steps, self._step_ns)

    def _warm_up(self) -> None:
        """Once, right after start: a reset and a step of a scratch world (this world's
        random generator is left alone) and one rendered frame."""
        self.destroy_timer(self._warm_timer)
        start = time.monotonic()
        try:
            scratch = BatchedWorld(num_worlds=1, config=self.config, auto_reset=False, seed=0)
            scratch.set_task(0, Task((Target(),), "warm-up"))
            scratch.step(np.zeros((1, self.num_agents), dtype=np.int64))
            if self.render_pub is not None:
                _render(scratch, int(self.params["render_tile"]))
            if self.markers_pub is not None:
                viz.scene_markers(scratch)
        except ConfigError:  # a world with no objects: nothing to warm up with
            return
        self.get_logger().debug(f"kernels ready in {time.monotonic() - start:.2f} s")

    def _guard(self, fn: Callable) -> Callable:
        return rc.guarded(fn, self._report)

    def _report(self, key: str, message: str) -> None:
        """Bad input: a rate-limited log line and the status's ``error``."""
        self.error = message
        self.error_count += 1
        self._status_dirty = True
        self.rlog.warn(key, message)

    @property
    def stamp(self) -> rc.Stamp:
        return rc.Stamp(max(self.episode, 0), int(self.world.steps[0]))

    # ---------------------------------------------------------------- readings
    def _decode_reading(self, raw: bytes, topic: str) -> Reading | None:
        try:
            return Reading.from_json(deserialize_message(raw, String).data)
        except Exception as e:  # not a String, not JSON, not a reading
            self._report(
                topic,
                f"malformed message on {topic} ({len(raw)} bytes) ignored: "
                f"{type(e).__name__}: {rc.clip_text(str(e), 120)}",
            )
            return None

    def _on_reading_raw(self, raw: bytes) -> None:
        self._wake()
        reading = self._decode_reading(raw, READING.name)
        if reading is None:
            return
        if reading.refused:
            self._on_refusal(reading)
            return
        if self._await_id is not None:
            if reading.id != self._await_id:
                return  # e.g. the latched reading of a fleet this sim replaces
            self._await_id = None
        current = self._pending[1] if self._pending is not None else self.reading
        if current is not None and reading.id == current.id:
            return  # the same instruction again (e.g. a restarted language node): no reset
        try:
            task = reading.task()
            self.world.check_task(task)  # fits this world: balls/boxes present
        except (ValueError, TypeError) as e:
            self._report("reading", f"cannot play {rc.clip_text(reading.instruction)}: {e}")
            return
        # Apply at the next service tick: a flood of readings costs one reset per tick.
        self._pending = (task, reading)

    def _on_refused_raw(self, raw: bytes) -> None:
        self._wake()
        reading = self._decode_reading(raw, REFUSED.name)
        if reading is not None:
            self._on_refusal(reading)

    def _on_refusal(self, reading: Reading) -> None:
        if reading.id == self._await_id:
            self._await_id = None
            self._report("instruction", f"the instruction parameter was refused: {reading.refusal}")
        self.refusal = {
            "id": reading.id,
            "instruction": reading.instruction,
            "reason": reading.refusal or "refused",
        }
        self._status_dirty = True
        self.rlog.info(
            "refused",
            f"instruction {rc.clip_text(reading.instruction, 60)} was "
            f"refused ({reading.refusal}); the task stays as it was",
        )

    def _on_reset(self, request, response):
        self._wake()
        if self.task is None:
            response.success = False
            response.message = "no task yet: publish an instruction first"
            return response
        self._start_episode()
        response.success = True
        response.message = f"episode {self.episode} started: {self.reading.words}"
        return response

    def _on_stop(self, request, response):
        """Stop the fleet: the episode under way ends (not as a success) and the sim waits;
        the next new instruction, or ``reset``, starts it again."""
        self._wake()
        if self.state != rc.RUNNING:
            response.success, response.message = False, f"nothing to stop ({self.state})"
            return response
        self._end_episode(False, stopped=True)
        response.success = True
        response.message = f"episode {self.episode} stopped after {self.world.steps[0]} steps"
        return response

    def _apply_reading(self, task: Task, reading: Reading) -> None:
        old = self.task
        self.task, self.reading, self.instruction = task, reading, reading.instruction
        self.error = None
        keep = self.on_instruction == "keep" and self.state == rc.RUNNING and old is not None
        if keep:
            left = self.world.retask(0, task)
            self.collected = 0
            if left:
                self.get_logger().info(f"task now {reading.words} (world kept)")
                self._status_dirty = True
                return
            self.get_logger().info("no object matches the new task; starting a new episode")
        self.world.set_task(0, task, reset=False)
        self.get_logger().info(f"instruction {rc.clip_text(reading.instruction)}: {reading.words}")
        self._start_episode()

    # ---------------------------------------------------------------- episodes
    def _start_episode(self) -> None:
        if self.state == rc.RUNNING:  # answers to this observation may still be in flight
            self._previous_stamp = self.stamp
        else:
            self._answered_time = time.monotonic()  # a stall counts from here
        self.world.reset_worlds(np.array([0]))
        self.episode += 1
        self.collected = 0
        self.pickups = 0
        self.state = rc.RUNNING
        self._publish_observations()
        self._status_dirty = True
        self._publish_map()
        self._markers_dirty = True
        self._publish_markers_if_due(at_once=True)
        if self.render_pub is not None and self.params["render_hz"] == 0:
            self._publish_render()

    def _step(self) -> None:
        actions = np.array([[0 if a is None else a for a in self._actions]], dtype=np.int64)
        answered = all(a is not None for a in self._actions)
        self._actions = [None] * self.num_agents
        _, _, terminated, truncated, info = self.world.step(actions)
        self._step_time = time.monotonic()
        self.sim_steps += 1
        if answered:
            self._answered_time = self._step_time
        self._publish_clock()
        self._markers_dirty = True
        self._publish_markers_if_due()
        picked = info["picked"][0]
        self.collected += int((picked == 1).sum())
        self.pickups += int((picked != 0).sum())
        if self.render_pub is not None and self.params["render_hz"] == 0:
            self._publish_render()
        if terminated[0] or truncated[0]:
            self._end_episode(bool(terminated[0]))
        else:
            self._publish_observations()
            self._status_dirty = True
        self._publish_status_if_due()

    def _end_episode(self, success: bool, stopped: bool = False) -> None:
        self.episodes_done += 1
        self.last_episode = {
            "episode": self.episode,
            "instruction": self.instruction,
            "steps": int(self.world.steps[0]),
            "collected": self.collected,
            "pickups": self.pickups,
            "success": success,
        }
        self.recent_episodes.append(self.last_episode)
        self.get_logger().info(
            f"episode {self.episode} "
            f"{'succeeded' if success else 'was stopped' if stopped else 'timed out'} after "
            f"{self.last_episode['steps']} steps, {self.collected} collected"
        )
        if self.params["auto_reset"] and not stopped:
            self._publish_status_now(rc.DONE, success)
            self._start_episode()
        else:
            self.state = rc.DONE
            self._status_dirty = True

    # ---------------------------------------------------------------- actions
    def _action_cb(self, agent: int) -> Callable[..., None]:
        def callback(raw: bytes) -> None:
            self._wake()
            try:
                self._on_action(agent, raw)
            except Exception as e:  # keep spinning whatever arrives
                self._report(
                    f"action{agent}", f"agent {agent}: action ignored: {type(e).__name__}: {e}"
                )

        def filtered(raw: bytes, info) -> None:
            self._wake()
            try:
                if self._admit(agent, raw, info):
                    self._on_action(agent, raw)
            except Exception as e:
                self._report(
                    f"action{agent}", f"agent {agent}: action ignored: {type(e).__name__}: {e}"
                )

        return callback if self.sources is None else filtered

    # A GID cached as the allowed node's costs one dict lookup per action. An unknown one
    # (the graph has not named the publisher's node yet, e.g. a policy that just started)
    # refreshes that topic's publishers from the graph, at most every 50 ms, and the action
    # waits (in order) up to UNATTRIBUTED_WAIT for it; then it is refused.
    def _admit(self, agent: int, raw: bytes, info) -> bool:
        gid = gid_of(info)
        if gid is None:
            self._refuse(
                agent,
                "a publisher this executor cannot name (no publisher GID; "
                "run the sim as `python -m findshape_ros.sim_node`)",
            )
            return False
        if any(p[3] == gid for p in self._unattributed):  # keep its actions in order
            self._unattributed.append((time.monotonic(), agent, raw, gid))
            return False
        source = self.sources.lookup(self.action_topics[agent], gid)
        if source is None:
            if len(self._unattributed) >= UNATTRIBUTED_MAX:
                self._refuse(agent, "a publisher the ROS graph does not name")
            else:
                self._unattributed.append((time.monotonic(), agent, raw, gid))
            return False
        if not source.allowed:
            self._refuse(agent, source.node)
            return False
        return True

    def _serve_unattributed(self, now: float) -> None:
        waiting: deque[tuple[float, int, bytes, bytes]] = deque()
        held: set[bytes] = set()
        while self._unattributed:
            item = self._unattributed.popleft()
            t, agent, raw, gid = item
            source = None if gid in held else self.sources.lookup(self.action_topics[agent], gid)
            if source is None:
                if now - t < UNATTRIBUTED_WAIT:
                    waiting.append(item)
                    held.add(gid)
                else:
                    self._refuse(agent, "a publisher the ROS graph does not name")
            elif source.allowed:
                try:
                    self._on_action(agent, raw)
                except Exception as e:
                    self._report(
                        f"action{agent}", f"agent {agent}: action ignored: {type(e).__name__}: {e}"
                    )
            else:
                self._refuse(agent, source.node)
        self._unattributed = waiting

    def _refuse(self, agent: int, who: str) -> None:
        """An action from a node that accept_actions_from does not name: it moves nothing;
        a log line at most once per second names the publisher, and status.error."""
        self.actions_refused += 1
        message = (
            f"agent {agent}: action from {who} refused; this sim takes actions only "
            f"from {self.sources.describe()} (accept_actions_from)"
        )
        self.error = message
        self.error_count += 1
        self._status_dirty = True
        self.refused_log.warn("refused", message)

    def _on_action(self, agent: int, raw: bytes) -> None:
        try:
            text = cdr_string(raw)
            if text is None:  # not the plain form: rclpy's reader decides
                text = deserialize_message(raw, String).data
        except Exception:
            self._report(
                f"action{agent}",
                f"agent {agent}: malformed action message "
                f"({len(raw)} bytes) is not a std_msgs/String; ignored",
            )
            return
        try:
            code, stamp = rc.parse_action(text)
        except rc.ActionMessageError as e:
            self._report(f"action{agent}", f"agent {agent}: {e}")
            return
        if self.state != rc.RUNNING:
            self.rlog.info(
                f"idle{agent}",
                f"agent {agent}: action {rc.clip_text(text, 30)} "
                f"ignored: no episode running ({self.state})",
            )
            return
        current = self.stamp
        if stamp is not None:
            stale = (
                stamp.episode != current.episode if self.step_mode == "rate" else stamp != current
            )
            if stale and stamp == self._previous_stamp:
                # the answer to the last observation before a reset (the reset service, a new
                # instruction): it crossed the new episode's first observation; expected
                self.late_actions += 1
                self.rlog.info(
                    f"late{agent}",
                    f"agent {agent}: answer {rc.clip_text(text, 30)}"
                    f" to the observation before the reset ignored",
                )
                return
            if stale:
                when = "stale" if stamp < current else "future"
                self._report(
                    f"stale{agent}",
                    f"agent {agent}: {when} action "
                    f"{rc.clip_text(text, 30)} ignored; current observation is "
                    f"{current}",
                )
                return
        self._actions[agent] = code
        if self.step_mode == "lockstep" and all(a is not None for a in self._actions):
            self._step_when_due()

    def _step_when_due(self) -> None:
        """Every action is in: step now, or, under ``max_step_hz``, when the step is due (a
        timer set to that moment: the 10 ms service tick made 50 steps/s 34)."""
        cap = self.params["max_step_hz"]
        wait = 0.0 if cap <= 0 else 1.0 / cap - (time.monotonic() - self._step_time)
        if wait <= 0:
            self._step()
        else:
            self._cap_timer.timer_period_ns = max(1, int(wait * 1e9))
            self._cap_timer.reset()

    def _capped_step(self) -> None:
        self._cap_timer.cancel()
        if (
            self.state == rc.RUNNING
            and self.step_mode == "lockstep"
            and all(a is not None for a in self._actions)
        ):
            self._step_when_due()

    def _rate_step(self) -> None:
        if self.state == rc.RUNNING:
            self._step()

    # ---------------------------------------------------------------- timers
    def _service(self) -> None:
        if self._unattributed:
            self._serve_unattributed(time.monotonic())
        if self._pending is not None:
            task, reading = self._pending
            self._pending = None
            self._apply_reading(task, reading)
        if self._initial_instruction and self.instruction_pub.get_subscription_count():
            self.instruction_pub.publish(String(data=self._initial_instruction))
            self._initial_instruction = ""
        now = time.monotonic()
        if self.state == rc.RUNNING and self.step_mode == "lockstep":
            if all(a is not None for a in self._actions):
                if self._cap_timer.is_canceled():  # else it steps when due
                    self._step_when_due()
            else:
                timeout = self.params["action_timeout"]
                if timeout > 0 and now - self._obs_time >= timeout:
                    missing = [i for i, a in enumerate(self._actions) if a is None]
                    self.rlog.info(
                        "timeout",
                        f"no action from agents {missing} for "
                        f"{self.stamp} within {timeout:g} s; they stay still",
                    )
                    self.timeout_steps += 1
                    self._step()
                else:
                    period = self.params["republish_period"]
                    if period > 0 and now - self._republish_time >= period:
                        self._publish_observations(only_missing=True)
        self._publish_status_if_due()
        if not self._has_work():
            self._service_timer.cancel()

    def _has_work(self) -> bool:
        return bool(
            self.state == rc.RUNNING
            or self._pending is not None
            or self._unattributed
            or self._initial_instruction
            or self._status_dirty
            or self._status_key() != self._status_sent
        )

    def _wake(self) -> None:
        """Something arrived: serve it within 10 ms (see the service timer)."""
        if self._service_timer.is_canceled():
            self._service_timer.reset()

    def _heartbeat(self) -> None:
        if time.monotonic() - self._status_time >= STATUS_PERIOD:
            self._publish_status()

    # ---------------------------------------------------------------- publishing
    def _publish_observations(self, only_missing: bool = False) -> None:
        stamp = self.stamp
        obs = self.world.obs[0]
        held = {agent for _, agent, _, _ in self._unattributed} if only_missing else ()
        for i, pub in enumerate(self.obs_pubs):
            if only_missing and (self._actions[i] is not None or i in held):
                continue  # answered, or its answer waits for the graph to name the sender
            pub.publish(obs_cdr(obs[i], stamp))
        now = time.monotonic()
        self._republish_time = now
        if not only_missing:
            self._obs_time = now

    def _status_dict(self, state: str | None = None, success: bool | None = None) -> dict:
        state = state or self.state
        task = self.task
        messages = {
            rc.WAITING: "waiting for instruction",
            rc.RUNNING: self.reading.words if self.reading else "",
            rc.DONE: "episode over; waiting for instruction",
        }
        if state == rc.DONE and self.last_episode is not None:
            success = self.last_episode["success"]
        return rc.make_status(
            state=state,
            message=messages[state],
            instruction=self.instruction,
            instruction_id=self.reading.id if self.reading else "",
            reading=self.reading.words if self.reading else "",
            kinds=[list(k) for k in self.reading.kinds] if self.reading else [],
            task=[t.to_json() for t in task.targets] if task else [],
            task_text=task.describe() if task else "",
            refusal=self.refusal,
            episode=max(self.episode, 0),
            step=int(self.world.steps[0]),
            max_steps=self.config.max_steps,
            targets_left=int(self.world.remaining[0]) if task else 0,
            collected=self.collected,
            pickups=self.pickups,
            success=success,
            last_episode=self.last_episode,
            recent_episodes=list(self.recent_episodes),
            episodes_done=self.episodes_done,
            run_id=self.run_id,
            num_agents=self.num_agents,
            step_mode=self.step_mode,
            error=self.error,
            error_count=self.error_count,
        )

    def _status_key(self, state: str | None = None) -> tuple:
        """What a status is published for at once when it changes."""
        refused = self.refusal["id"] if self.refusal else None
        return (state or self.state, self.episode, self.episodes_done, self.instruction, refused)

    def _publish_status_if_due(self) -> None:
        changed = self._status_key() != self._status_sent
        due = self._status_dirty and time.monotonic() - self._status_time >= STATUS_PERIOD
        if changed or due:
            self._publish_status()

    def _publish_status(self) -> None:
        self._send_status(self._status_dict())
        self._status_dirty = False

    def _publish_status_now(self, state: str, success: bool) -> None:
        """A status in another state (the episode that just ended), published at once."""
        self._send_status(self._status_dict(state, success), state)

    def _send_status(self, status: dict, state: str | None = None) -> None:
        self.status_pub.publish(rc.status_to_msg(status))
        self._status_time = time.monotonic()
        self._status_sent = self._status_key(state)

    def _publish_render(self) -> None:
        if self.render_pub is None or self.render_pub.get_subscription_count() == 0:
            return
        if self.state == rc.WAITING:
            return
        rgb = _render(
            self.world,
            int(self.params["render_tile"]),
            kinds=self._kinds(),
            instruction=self.instruction,
            reading=self.reading.words if self.reading else "",
            episode=max(self.episode, 0),
        )
        self.render_pub.publish(rc.rgb_to_image(rgb, FRAME_ID, self.sim_now()))

    def _kinds(self) -> list[list[str]]:
        return [list(k) for k in self.reading.kinds] if self.reading else []

    def _publish_clock(self) -> None:
        if self.clock_pub is not None:
            from rosgraph_msgs.msg import Clock

            self.clock_pub.publish(Clock(clock=self.sim_now()))

    def _publish_map(self) -> None:
        if self.map_pub is not None:
            self.map_pub.publish(viz.occupancy_grid(self.world, 0, self.sim_now()))

    def _publish_markers(self) -> None:
        """The whole scene now."""
        self._markers_dirty = False
        if self.state == rc.WAITING:
            return
        self._markers_time = time.monotonic()
        caption = (
            f"{self.reading.words if self.reading else ''}   episode "
            f"{max(self.episode, 0)}, step {int(self.world.steps[0])}"
        )
        self.markers_pub.publish(
            viz.scene_markers(self.world, 0, self._kinds(), self.sim_now(), caption)
        )

    def _publish_markers_if_due(self, at_once: bool = False) -> None:
        """The scene, if someone listens and markers_hz allows (``at_once``: an episode
        start). With no one listening it is built later (``_markers_dirty``): the markers
        timer publishes it within 1 / markers_hz of a viewer or recorder matching."""
        if self.markers_pub is None or not self.markers_pub.get_subscription_count():
            return
        if at_once or time.monotonic() - self._markers_time >= 1.0 / self.params["markers_hz"]:
            self._publish_markers()

    def _markers_timer(self) -> None:
        """The last state after a burst of steps faster than markers_hz, or for a viewer
        that just matched."""
        if self._markers_dirty:
            self._publish_markers_if_due()

    # ---------------------------------------------------------------- diagnostics
    def _health(self) -> tuple[int, str, dict]:
        now = time.monotonic()
        rate = self._steps_rate(self.sim_steps, now)
        running = self.state == rc.RUNNING
        timeout = float(self.params["action_timeout"])
        stall = now - self._answered_time if running else 0.0
        limit = timeout if timeout > 0 else 5.0
        values = {
            "state": self.state,
            "episode": max(self.episode, 0),
            "step": int(self.world.steps[0]),
            "steps/s": rate,
            "sim time (s)": self.sim_steps * self._step_ns / 1e9,
            "stall (s)": stall,
            "since last step (s)": now - self._step_time if running and self._step_time else 0.0,
            "timeout steps": self.timeout_steps,
            "action_timeout (s)": timeout,
            "errors": self.error_count,
            "last error": self.error or "",
            "actions refused": self.actions_refused,
            "reading": self.reading.words if self.reading else "",
        }
        if not running:
            return (
                OK,
                (
                    "waiting for instruction"
                    if self.state == rc.WAITING
                    else "episode over; waiting for instruction"
                ),
                values,
            )
        if stall > 10 * limit and stall > 30.0:
            return (
                ERROR,
                (
                    f"stalled {stall:.0f} s: no step with every agent's action "
                    "(is the policy running?)"
                ),
                values,
            )
        if stall > limit:
            return (
                WARN,
                (
                    f"stalled: {stall:.1f} s without a step every agent answered "
                    f"(action_timeout {timeout:g} s), {rate:.1f} steps/s"
                ),
                values,
            )
        return OK, f"running {rate:.0f} steps/s: {values['reading']}", values

    def status(self) -> dict:
        """The status the node would publish now (for tests and tools)."""
        return json.loads(json.dumps(self._status_dict(), default=str))


def main(args=None) -> int:
    # GidExecutor: rclpy's single-threaded executor, with the publisher's GID for the
    # action subscriptions when accept_actions_from is set
    return run_node(SimNode, args, executor=GidExecutor)


if __name__ == "__main__":
    init_node_process(main)
