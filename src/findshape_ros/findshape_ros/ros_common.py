"""What every FindShape Fleet node agrees on: topic names, QoS, message layouts, helpers.

Topics are relative names, so one suite lives under whatever namespace the node is started
in (the entry script uses ``/fleet``)::

    topic                  type                        from -> to              QoS (function)
    instruction            std_msgs/String             user -> language        instruction_qos
    reading                std_msgs/String (JSON)      language -> sim, policy reading_qos
    refused                std_msgs/String (JSON)      language -> sim, user   refused_qos
    gating                 std_msgs/Float32MultiArray  language -> policy      gating_qos
    agent_<i>/observation  std_msgs/UInt8MultiArray    sim -> policy           observation_qos
    agent_<i>/action       std_msgs/String             policy -> sim           action_qos
    status                 std_msgs/String (JSON)      sim -> user             status_qos
    render                 sensor_msgs/Image (rgb8)    sim -> viewers          render_qos
    map                    nav_msgs/OccupancyGrid      sim -> viewers          map_qos
    markers                visualization_msgs/MarkerArray  sim -> viewers      markers_qos
    /clock                 rosgraph_msgs/Clock         sim -> use_sim_time     clock_qos
    /diagnostics           diagnostic_msgs/DiagnosticArray  every node -> monitors
                                                                           diagnostics_qos

``/clock`` and ``/diagnostics`` are absolute names (what ``use_sim_time`` and the
diagnostic tools read), the same for every namespace. ``map``, ``markers`` and ``render``
are in frame ``map`` (``findshape_ros.viz``).

Observation: a ``UInt8MultiArray`` whose layout has four dims, outermost first::

    dim[0]  label "stamp/<episode>/<step>"  size 1    stride V*V*C
    dim[1]  label "row"                     size V    stride V*C
    dim[2]  label "col"                     size V    stride C
    dim[3]  label "channel"                 size C    stride 1

``data_offset`` is 0 and ``data`` is the (V, V, C) window, C-order. The size-1 leading dim
changes nothing about the data (a generic reader sees shape (1, V, V, C)); its label says
which episode and step the observation belongs to, so an action can name the observation it
answers. Channels are ``constants.CHANNEL_NAMES``.

Action: a ``String`` holding an action name (``still left right forward pickup``), optionally
followed by ``@<episode>/<step>`` naming the observation it answers: ``"forward@3/17"``.
A bare name (what a person types with ``ros2 topic pub``) applies to the current step.
The integer codes ``0``..``4`` are accepted as well.

Gating: a ``Float32MultiArray`` with labelled dims (by default ``target``, ``feature``), and
optionally the same kind of size-1 leading dim, labelled ``stamp/<instruction id>``, naming
the instruction it was computed from (``instruction_id(text)``).

Status: a ``String`` holding one JSON object; see ``STATUS_FIELDS`` and ``make_status``.
"""

from __future__ import annotations

import array
import json
import re
import signal
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from findshape_sim.constants import ACTION_CODES, ACTION_NAMES, CHANNEL_NAMES, NUM_ACTIONS
from findshape_sim.tasks import instruction_id

# ----------------------------------------------------------------------------- topics
INSTRUCTION_TOPIC = "instruction"
READING_TOPIC = "reading"
REFUSED_TOPIC = "refused"
GATING_TOPIC = "gating"
STATUS_TOPIC = "status"
RENDER_TOPIC = "render"
MAP_TOPIC = "map"
MARKERS_TOPIC = "markers"
CLOCK_TOPIC = "/clock"  # absolute: use_sim_time listens there, whatever the namespace
DIAGNOSTICS_TOPIC = "/diagnostics"  # absolute: what the diagnostic tools read
FRAME_ID = "map"  # the one frame of map, markers and render (findshape_ros.viz)
DEFAULT_NAMESPACE = "/fleet"

# The longest instruction the nodes look at (the grammar's own limit); longer ones are refused
# with a status error before any parsing.
MAX_INSTRUCTION_CHARS = 500


def observation_topic(agent: int) -> str:
    return f"agent_{int(agent)}/observation"


def action_topic(agent: int) -> str:
    return f"agent_{int(agent)}/action"


def suite_topics(num_agents: int) -> list[str]:
    """Every relative topic of a suite with ``num_agents`` agents."""
    topics = [INSTRUCTION_TOPIC, GATING_TOPIC, STATUS_TOPIC, RENDER_TOPIC, MAP_TOPIC, MARKERS_TOPIC]
    for i in range(num_agents):
        topics += [observation_topic(i), action_topic(i)]
    return topics


def qualify(namespace: str, topic: str) -> str:
    """``qualify("/fleet", "status") -> "/fleet/status"``; an empty namespace gives ``/status``."""
    ns = "/" + namespace.strip("/") if namespace.strip("/") else ""
    return f"{ns}/{topic}"


# ----------------------------------------------------------------------------- QoS
def _qos(reliable: bool, transient_local: bool, depth: int):
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=depth,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=(
            DurabilityPolicy.TRANSIENT_LOCAL if transient_local else DurabilityPolicy.VOLATILE
        ),
    )


def instruction_qos():
    """Reliable, volatile, depth 10: what ``ros2 topic pub`` offers by default."""
    return _qos(True, False, 10)


def reading_qos():
    """Reliable, transient_local, depth 1: the current task's reading (never a refusal), so a
    node (re)started later catches up without anyone repeating the instruction."""
    return _qos(True, True, 1)


def refused_qos():
    """Reliable, volatile, depth 10: every refused instruction, as it happens."""
    return _qos(True, False, 10)


def gating_qos():
    """Reliable, transient_local, depth 1: a policy started late still gets the current gate."""
    return _qos(True, True, 1)


def observation_qos():
    """Reliable, volatile, depth 100. Volatile so a policy (re)started mid-episode is not fed
    stale steps; in lockstep the sim re-publishes the current observation to agents that
    have not answered (``republish_period``), so a late joiner gets it within a second.
    Depth 100 so a slow reader (a recorder on a loaded machine) loses nothing while the sim
    steps on: with depth 10 a recorder starved of CPU lost observations (the writer's history
    overwrote samples it had not acknowledged yet)."""
    return _qos(True, False, 100)


def action_qos():
    """Reliable, volatile, depth 100 (as observations: a slow recorder must lose nothing)."""
    return _qos(True, False, 100)


def status_qos():
    """Reliable, transient_local, depth 1 for the publisher (late subscribers see the last
    status). Subscribe with ``status_sub_qos()`` to keep a few in the queue."""
    return _qos(True, True, 1)


def status_sub_qos(depth: int = 20):
    """Reliable, transient_local, keep last ``depth`` (20): a few statuses queue up."""
    return _qos(True, True, depth)


def render_qos():
    """The sensor-data profile: best effort, volatile, depth 5."""
    from rclpy.qos import qos_profile_sensor_data

    return qos_profile_sensor_data


def map_qos():
    """Reliable, transient_local, depth 1 (what map servers offer): a viewer that starts
    later gets the current episode's walls at once."""
    return _qos(True, True, 1)


def markers_qos():
    """Reliable, transient_local, depth 1: each MarkerArray is the whole scene (it starts
    with a DELETEALL), so a late viewer gets the current one at once."""
    return _qos(True, True, 1)


def clock_qos():
    """Reliable, volatile, depth 10: matches rclpy's and rclcpp's /clock subscriptions (best
    effort, depth 1) and reliable ones such as a recorder's."""
    return _qos(True, False, 10)


def diagnostics_qos():
    """Reliable, volatile, depth 10: what diagnostic_updater offers."""
    return _qos(True, False, 10)


# ----------------------------------------------------------------------------- multiarrays
STAMP_PREFIX = "stamp/"
OBS_LABELS = ("row", "col", "channel")
GATING_LABELS = ("target", "feature")


class LayoutError(ValueError):
    """A multiarray whose layout does not describe its data; the message says how."""


def _np_view(data, dtype) -> np.ndarray:
    """The values of a message's array field (array.array, bytes, list or ndarray)."""
    if isinstance(data, array.array) and np.dtype(dtype).itemsize == data.itemsize:
        return np.frombuffer(data, dtype=dtype) if len(data) else np.zeros(0, dtype)
    return np.asarray(data, dtype=dtype)


def to_multiarray(arr: np.ndarray, labels: Sequence[str], msg_type, stamp: str | None = None):
    """Pack ``arr`` into a new ``msg_type`` (a std_msgs ``*MultiArray``) with labelled dims.

    ``stamp`` (no slashes needed) adds a leading size-1 dim labelled ``stamp/<stamp>``."""
    from std_msgs.msg import MultiArrayDimension

    arr = np.ascontiguousarray(arr)
    if len(labels) != arr.ndim:
        raise LayoutError(f"{len(labels)} labels {tuple(labels)} for a {arr.ndim}-d array")
    shape = list(arr.shape)
    names = list(labels)
    if stamp is not None:
        shape.insert(0, 1)
        names.insert(0, STAMP_PREFIX + str(stamp))
    msg = msg_type()
    stride = int(np.prod(shape)) if shape else 1
    dims = []
    for name, size in zip(names, shape, strict=True):
        dims.append(MultiArrayDimension(label=name, size=int(size), stride=int(stride)))
        stride = stride // size if size else 0
    msg.layout.dim = dims
    msg.layout.data_offset = 0
    msg.data = _as_array(arr)
    return msg


_TYPECODES = {
    "uint8": "B",
    "int8": "b",
    "uint16": "H",
    "int16": "h",
    "uint32": "I",
    "int32": "i",
    "uint64": "Q",
    "int64": "q",
    "float32": "f",
    "float64": "d",
}


def _as_array(arr: np.ndarray) -> array.array:
    """A flat ``array.array`` of ``arr``: what rclpy stores, built from bytes in microseconds
    (assigning an ndarray to a message field converts it element by element)."""
    code = _TYPECODES.get(arr.dtype.name)
    if code is None:
        raise LayoutError(f"no multiarray element type for dtype {arr.dtype}")
    out = array.array(code)
    out.frombytes(np.ascontiguousarray(arr).tobytes())
    return out


def from_multiarray(
    msg, dtype, expected_labels: Sequence[str] | None = None, max_elements: int = 1 << 24
) -> tuple[np.ndarray, tuple[str, ...], str | None]:
    """Unpack a ``*MultiArray``: (array, labels without the stamp dim, stamp or None).

    Raises ``LayoutError`` when the layout and the data disagree, or the labels are not
    ``expected_labels``."""
    dims = list(msg.layout.dim)
    stamp = None
    if dims and dims[0].label.startswith(STAMP_PREFIX):
        if dims[0].size != 1:
            raise LayoutError(f"stamp dim {dims[0].label!r} has size {dims[0].size}, expected 1")
        stamp = dims[0].label[len(STAMP_PREFIX) :]
        dims = dims[1:]
    labels = tuple(d.label for d in dims)
    shape = tuple(int(d.size) for d in dims)
    if expected_labels is not None and labels != tuple(expected_labels):
        raise LayoutError(f"layout labels {labels}, expected {tuple(expected_labels)}")
    count = int(np.prod(shape)) if shape else 0
    if count > max_elements:
        raise LayoutError(f"layout {shape} holds {count} elements, more than {max_elements}")
    offset = int(msg.layout.data_offset)
    data = _np_view(msg.data, dtype)
    if data.size < offset + count:
        raise LayoutError(
            f"layout {dict(zip(labels, shape, strict=True))} with data_offset {offset} needs "
            f"{offset + count} values, the message has {data.size}"
        )
    return data[offset : offset + count].reshape(shape), labels, stamp


@dataclass(frozen=True, order=True)
class Stamp:
    """Which observation of a sim's life: episode number (from 0) and step within it."""

    episode: int
    step: int

    def __str__(self) -> str:
        return f"{self.episode}/{self.step}"

    @classmethod
    def parse(cls, text: str) -> Stamp:
        m = re.fullmatch(r"\s*(\d{1,12})/(\d{1,12})\s*", text)
        if not m:
            raise ValueError(f"stamp {text[:40]!r} is not '<episode>/<step>' (e.g. '3/17')")
        return cls(int(m.group(1)), int(m.group(2)))


def obs_to_msg(obs: np.ndarray, stamp: Stamp | None = None):
    """One agent's (V, V, C) uint8 window -> ``UInt8MultiArray`` (layout in the module doc)."""
    from std_msgs.msg import UInt8MultiArray

    obs = np.asarray(obs)
    if obs.ndim != 3 or obs.dtype != np.uint8:
        raise LayoutError(f"an observation is a (V, V, C) uint8 array, got {obs.shape} {obs.dtype}")
    return to_multiarray(obs, OBS_LABELS, UInt8MultiArray, None if stamp is None else str(stamp))


def msg_to_obs(msg) -> tuple[np.ndarray, Stamp | None]:
    """``UInt8MultiArray`` -> ((V, V, C) uint8 array, Stamp or None). Raises LayoutError."""
    arr, _, stamp = from_multiarray(msg, np.uint8, OBS_LABELS)
    try:
        return arr, None if stamp is None else Stamp.parse(stamp)
    except ValueError as e:
        raise LayoutError(str(e)) from None


def gating_to_msg(
    gate: np.ndarray,
    labels: Sequence[str] = GATING_LABELS,
    instruction: str | None = None,
    stamp: str | None = None,
):
    """A float gate -> ``Float32MultiArray``, stamped with ``stamp`` (an instruction id) or
    the id of ``instruction``."""
    from std_msgs.msg import Float32MultiArray

    gate = np.asarray(gate, dtype=np.float32)
    if gate.ndim == 1 and tuple(labels) == GATING_LABELS:
        labels = ("feature",)
    if stamp is None and instruction is not None:
        stamp = instruction_id(instruction)
    return to_multiarray(gate, labels, Float32MultiArray, stamp)


def msg_to_gating(msg) -> tuple[np.ndarray, tuple[str, ...], str | None]:
    """``Float32MultiArray`` -> (float32 array, labels, instruction id or None)."""
    return from_multiarray(msg, np.float32)


# ----------------------------------------------------------------------------- images
def rgb_to_image(rgb: np.ndarray, frame_id: str = FRAME_ID, stamp=None):
    """(H, W, 3) uint8 -> ``sensor_msgs/Image`` rgb8. ``stamp`` a builtin_interfaces Time."""
    from sensor_msgs.msg import Image

    rgb = np.ascontiguousarray(rgb, dtype=np.uint8)
    if rgb.ndim != 3 or rgb.shape[2] != 3:
        raise LayoutError(f"an rgb8 image is (H, W, 3), got {rgb.shape}")
    msg = Image()
    if stamp is not None:
        msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    msg.height, msg.width = int(rgb.shape[0]), int(rgb.shape[1])
    msg.encoding = "rgb8"
    msg.is_bigendian = 0
    msg.step = int(rgb.shape[1] * 3)
    msg.data = _as_array(rgb)
    return msg


def image_to_rgb(msg) -> np.ndarray:
    """``sensor_msgs/Image`` rgb8 (rclpy or rosbags message) -> (H, W, 3) uint8."""
    if msg.encoding != "rgb8":
        raise LayoutError(f"image encoding {msg.encoding!r}, expected 'rgb8'")
    data = _np_view(msg.data, np.uint8)
    rows = data[: msg.height * msg.step].reshape(msg.height, msg.step)
    return rows[:, : msg.width * 3].reshape(msg.height, msg.width, 3).copy()


# ----------------------------------------------------------------------------- actions
class ActionMessageError(ValueError):
    """An action string that names no action; the message lists the accepted ones."""


ACCEPTED_ACTIONS = ", ".join(ACTION_NAMES)


def action_name(code: int) -> str:
    if not 0 <= int(code) < NUM_ACTIONS:
        raise ActionMessageError(f"action code {code} out of range 0..{NUM_ACTIONS - 1}")
    return ACTION_NAMES[int(code)]


def action_code(name: str) -> int:
    key = str(name).strip().lower()
    if key in ACTION_CODES:
        return ACTION_CODES[key]
    if key.isdigit() and int(key) < NUM_ACTIONS:
        return int(key)
    shown = key if len(key) <= 40 else key[:40] + "..."
    raise ActionMessageError(f"unknown action {shown!r}; accepted: {ACCEPTED_ACTIONS} (or 0..4)")


def format_action(action: int | str, stamp: Stamp | None = None) -> str:
    """``format_action(3, Stamp(2, 17)) -> "forward@2/17"``."""
    name = action_name(action) if isinstance(action, (int, np.integer)) else action
    action_code(name)  # validate
    return name if stamp is None else f"{name}@{stamp}"


def parse_action(text: str) -> tuple[int, Stamp | None]:
    """``"forward@2/17" -> (3, Stamp(2, 17))``; ``"left" -> (1, None)``. Raises
    ActionMessageError naming what was wrong."""
    if len(text) > 200:
        raise ActionMessageError(
            f"action message of {len(text)} characters; accepted: "
            f"{ACCEPTED_ACTIONS}, optionally '@<episode>/<step>'"
        )
    name, sep, rest = text.partition("@")
    code = action_code(name)
    if not sep:
        return code, None
    try:
        return code, Stamp.parse(rest)
    except ValueError as e:
        raise ActionMessageError(str(e)) from None


# ----------------------------------------------------------------------------- torch
def set_torch_threads(threads: int) -> None:
    """One intra-op thread by default: on a shared machine torch's pool of spinning threads
    makes a sub-millisecond forward pass cost tens of milliseconds."""
    import contextlib

    import torch

    torch.set_num_threads(int(threads))
    # RuntimeError: already set, or parallel work already ran in this process
    with contextlib.suppress(RuntimeError):
        torch.set_num_interop_threads(int(threads))


# ----------------------------------------------------------------------------- status
WAITING = "waiting"  # no instruction yet
RUNNING = "running"  # an episode is under way
DONE = "done"  # the last episode ended and the sim waits (auto_reset off)

STATUS_FIELDS = {
    "state": "waiting | running | done",
    "message": "a human-readable line, e.g. 'waiting for instruction'",
    "instruction": "the instruction being served ('' before the first one)",
    "instruction_id": "the id of its reading ('' before the first one)",
    "reading": "what is being done, in words: 'collecting: blue balls, red boxes'",
    "kinds": "[[colour, shape], ...] every kind of object the task asks for",
    "task": "[{'color': ..., 'shape': ...}] the task's targets ('na' = any)",
    "task_text": "the targets in plain English",
    "refusal": "{id, instruction, reason} of the last refused instruction, or null",
    "episode": "episode number since the sim started, from 0",
    "step": "steps taken in this episode",
    "max_steps": "the episode's step limit",
    "targets_left": "target objects still on the grid",
    "collected": "target objects picked up this episode",
    "pickups": "objects of any kind picked up this episode",
    "success": "true once every target is collected, false on time-out, null while running",
    "last_episode": "{episode, instruction, steps, collected, success} of the last finished "
    "episode, or null",
    "recent_episodes": "the last few (up to 8) finished episodes, oldest first, same form",
    "episodes_done": "episodes finished since the sim started",
    "run_id": "random hex id of this sim process (changes when the sim restarts)",
    "num_agents": "fleet size",
    "step_mode": "lockstep | rate",
    "error": "the last bad input, in words, or null",
    "error_count": "bad inputs seen since the sim started",
    "time": "wall-clock seconds (time.time()) when published",
}


def make_status(**fields: Any) -> dict:
    """A status dict with every field of STATUS_FIELDS (missing ones are None)."""
    unknown = set(fields) - set(STATUS_FIELDS)
    if unknown:
        raise KeyError(f"unknown status fields {sorted(unknown)}")
    out = dict.fromkeys(STATUS_FIELDS)
    out.update(fields)
    if out["time"] is None:
        out["time"] = time.time()
    return out


def status_to_msg(status: dict):
    from std_msgs.msg import String

    return String(data=json.dumps(status, separators=(",", ":"), default=str))


def msg_to_status(msg) -> dict:
    return json.loads(msg.data)


class StatusError(ValueError):
    """A status message that is not what ``make_status`` makes; the message says how."""


_NUMBER = (int, float)
# The type of each status field (None: the field may be null). Fields not listed here are
# only required to be present.
_STATUS_TYPES: dict[str, tuple[type, ...]] = {
    "state": (str,),
    "message": (str,),
    "instruction": (str,),
    "instruction_id": (str,),
    "reading": (str, type(None)),
    "kinds": (list, type(None)),
    "refusal": (dict, type(None)),
    "task": (list,),
    "task_text": (str,),
    "episode": (int,),
    "step": (int,),
    "max_steps": (int,),
    "targets_left": (int,),
    "collected": (int,),
    "pickups": (int,),
    "success": (bool, type(None)),
    "last_episode": (dict, type(None)),
    "recent_episodes": (list,),
    "episodes_done": (int,),
    "run_id": (str,),
    "num_agents": (int,),
    "step_mode": (str,),
    "error": (str, type(None)),
    "error_count": (int,),
    "time": _NUMBER,
}
_EPISODE_TYPES: dict[str, tuple[type, ...]] = {
    "episode": (int,),
    "instruction": (str,),
    "steps": (int,),
    "collected": (int,),
    "success": (bool,),
}


def _type_error(where: str, value: Any, types: tuple[type, ...]) -> str | None:
    ok = isinstance(value, types) and not (
        isinstance(value, bool) and bool not in types
    )  # JSON true is no number
    if ok:
        return None
    names = " or ".join("null" if t is type(None) else t.__name__ for t in types)
    return f"{where} is {type(value).__name__} {clip_text(value, 40)}, expected {names}"


def _check_episode(where: str, ep: Any) -> None:
    if not isinstance(ep, dict):
        raise StatusError(
            f"{where} is {type(ep).__name__} {clip_text(ep, 40)}, expected an "
            "object {episode, instruction, steps, collected, success}"
        )
    for key, types in _EPISODE_TYPES.items():
        if key not in ep:
            raise StatusError(f"{where} has no {key!r}")
        problem = _type_error(f"{where}.{key}", ep[key], types)
        if problem:
            raise StatusError(problem)


def parse_status(data: str | bytes) -> dict:
    """The status dict in a status message's text, checked: a JSON object with every field of
    ``STATUS_FIELDS``, each of its documented type (episodes included). Raises
    ``StatusError`` naming the first problem, so a reader can drop the message and carry on.
    """
    try:
        status = json.loads(data)
    except (ValueError, TypeError) as e:  # JSONDecodeError, undecodable bytes
        raise StatusError(f"not JSON: {e}") from None
    if not isinstance(status, dict):
        raise StatusError(
            f"a JSON {type(status).__name__} {clip_text(status, 40)}, expected an object"
        )
    missing = [k for k in STATUS_FIELDS if k not in status]
    if missing:
        raise StatusError(f"fields missing: {', '.join(missing)}")
    for key, types in _STATUS_TYPES.items():
        problem = _type_error(key, status[key], types)
        if problem:
            raise StatusError(problem)
    if status["last_episode"] is not None:
        _check_episode("last_episode", status["last_episode"])
    for i, ep in enumerate(status["recent_episodes"]):
        _check_episode(f"recent_episodes[{i}]", ep)
    return status


# ----------------------------------------------------------------------------- logging
def guarded(fn: Callable, report: Callable[[str, str], None]) -> Callable:
    """A callback that hands its exceptions to ``report(key, message)`` (a rate-limited log
    line and a status error) instead of ending the executor's spin."""

    def wrapped(*args):
        try:
            fn(*args)
        except Exception as e:  # keep the node alive; say what broke
            report(
                "internal",
                f"internal error in {getattr(fn, '__name__', fn)}: {type(e).__name__}: {e}",
            )

    wrapped.__name__ = getattr(fn, "__name__", "callback")
    return wrapped


class RateLimitedLog:
    """Log at most one line per ``key`` every ``period`` seconds; says how many were dropped.

    self.rlog = RateLimitedLog(self.get_logger(), period=2.0)
    self.rlog.warn("instruction", f"cannot parse {text!r}: ...")
    """

    def __init__(self, logger, period: float = 2.0, clock: Callable[[], float] = time.monotonic):
        self.logger = logger
        self.period = float(period)
        self.clock = clock
        self._last: dict[str, float] = {}
        self._dropped: dict[str, int] = {}

    def _emit(self, level: str, key: str, message: str) -> bool:
        now = self.clock()
        last = self._last.get(key)
        if last is not None and now - last < self.period:
            self._dropped[key] = self._dropped.get(key, 0) + 1
            return False
        dropped = self._dropped.pop(key, 0)
        if dropped:
            message += f" ({dropped} similar in the last {now - last:.1f} s not shown)"
        self._last[key] = now
        # rclpy keeps one severity per call site, so each level has its own call.
        if level == "info":
            self.logger.info(message)
        elif level == "warning":
            self.logger.warning(message)
        else:
            self.logger.error(message)
        return True

    def info(self, key: str, message: str) -> bool:
        return self._emit("info", key, message)

    def warn(self, key: str, message: str) -> bool:
        return self._emit("warning", key, message)

    def error(self, key: str, message: str) -> bool:
        return self._emit("error", key, message)


def clip_text(text: str, limit: int = 80) -> str:
    """``repr`` of text cut to ``limit`` characters, for log lines about bad input."""
    text = str(text)
    if len(text) <= limit:
        return repr(text)
    return repr(text[:limit]) + f"... ({len(text)} characters)"


# ----------------------------------------------------------------------------- parameters
class ParameterError(ValueError):
    """A parameter refused at start-up; the message names it and what it accepts."""


_CHOICES_PREFIX = "one of: "


def int_param(desc: str, lo: int, hi: int, read_only: bool = True):
    """An integer in ``lo..hi``."""
    from rcl_interfaces.msg import IntegerRange, ParameterDescriptor, ParameterType

    return ParameterDescriptor(
        type=ParameterType.PARAMETER_INTEGER,
        description=desc,
        read_only=read_only,
        integer_range=[IntegerRange(from_value=int(lo), to_value=int(hi), step=1)],
    )


def float_param(desc: str, lo: float, hi: float, read_only: bool = False):
    """A double in ``lo..hi``. Declared through ``TypedParameters`` an integer
    (``-p rate_hz:=20``, ``ros2 param set ... 5``) is converted; declared plainly rclpy
    refuses it."""
    from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor, ParameterType

    return ParameterDescriptor(
        type=ParameterType.PARAMETER_DOUBLE,
        description=f"{desc} [{lo:g} .. {hi:g}]",
        read_only=read_only,
        floating_point_range=[
            FloatingPointRange(from_value=float(lo), to_value=float(hi), step=0.0)
        ],
    )


def str_param(desc: str, read_only: bool = True, choices: Sequence[str] | None = None):
    """A string; with ``choices``, one of them (kept in ``additional_constraints``)."""
    from rcl_interfaces.msg import ParameterDescriptor, ParameterType

    extra = f" ({_CHOICES_PREFIX}{', '.join(choices)})" if choices else ""
    return ParameterDescriptor(
        type=ParameterType.PARAMETER_STRING,
        description=desc + extra,
        read_only=read_only,
        additional_constraints=_CHOICES_PREFIX + ", ".join(choices) if choices else "",
    )


def bool_param(desc: str, read_only: bool = True):
    from rcl_interfaces.msg import ParameterDescriptor, ParameterType

    return ParameterDescriptor(
        type=ParameterType.PARAMETER_BOOL, description=desc, read_only=read_only
    )


def _expected(ptype: int, descriptor) -> str:
    """What a parameter accepts, in words: 'a double in 0..1000 (an integer is converted)'."""
    from rcl_interfaces.msg import ParameterType as T

    if ptype == T.PARAMETER_DOUBLE:
        r = descriptor.floating_point_range
        span = f" in {r[0].from_value:g}..{r[0].to_value:g}" if r else ""
        return f"a double{span} (an integer is converted)"
    if ptype == T.PARAMETER_INTEGER:
        r = descriptor.integer_range
        return "an integer" + (f" in {r[0].from_value}..{r[0].to_value}" if r else "")
    if ptype == T.PARAMETER_STRING:
        c = descriptor.additional_constraints
        return "a string" + (f", {c}" if c.startswith(_CHOICES_PREFIX) else "")
    if ptype == T.PARAMETER_BOOL:
        return "a bool (true or false)"
    return f"parameter type {ptype}"


_TYPE_NAMES = {0: "no value", 1: "a bool", 2: "an integer", 3: "a double", 4: "a string"}


class TypedParameters:
    """Declares a node's parameters and holds every value to its descriptor: its type (an
    integer for a double is converted to a double, anything else refused), its range, its
    choices. At start-up a refused value raises ``ParameterError`` (one line, exit 2); later
    (``ros2 param set``) the set fails with a ``SetParametersResult`` whose reason names the
    accepted type and range, and the node's value stays as it was.

        self.params = rc.TypedParameters(self)
        self.params.declare("max_step_hz", 0.0, rc.float_param("steps/s cap", 0, 1000))
        self.params.on_change = self._on_param  # (name, value) after each accepted set

    Why: rclpy refuses an integer for a statically typed double (``-p rate_hz:=20``), and for
    a dynamically typed one checks neither the type nor, for an integer, the range: the sim's
    doubles were dynamic and took ``5000`` (an integer) and ``'fast'`` raw. Here a double is
    declared dynamically typed so that an integer reaches ``_check``, and the declared type is
    remembered and enforced on every set.
    """

    def __init__(self, node, on_change: Callable[[str, Any], None] | None = None) -> None:
        self.node = node
        self.on_change = on_change
        self._declared: dict[str, tuple[int, Any]] = {}  # name -> (type, descriptor)
        self._refusal: str | None = None
        node.add_on_set_parameters_callback(self._check)
        node.add_post_set_parameters_callback(self._changed)

    def declare(self, name: str, default: Any, descriptor) -> Any:
        """Declare ``name`` (command-line overrides apply) and return its checked value."""
        from rcl_interfaces.msg import ParameterType
        from rclpy.exceptions import ParameterException

        ptype = descriptor.type
        if ptype == ParameterType.PARAMETER_DOUBLE:
            descriptor.dynamic_typing = True  # let an integer through to _check (converted)
        self._declared[name] = (ptype, descriptor)
        self._refusal = None
        try:
            self.node.declare_parameter(name, default, descriptor)
        except ParameterException as e:  # refused by rclpy's own checks, or by _check
            descriptor.type = ptype
            raise ParameterError(
                self._refusal or f"{name} refused ({e}); it takes {_expected(ptype, descriptor)}"
            ) from None
        return self.node.get_parameter(name).value

    def __getitem__(self, name: str) -> Any:
        return self.node.get_parameter(name).value

    def writable(self) -> list[str]:
        """The declared parameters that may be set while the node runs."""
        return [n for n, (_, d) in self._declared.items() if not d.read_only]

    def _problem(self, param, ptype: int, descriptor) -> str | None:
        from rcl_interfaces.msg import ParameterType as T

        value, got = param.value, param.type_.value
        want = _expected(ptype, descriptor)
        if got == T.PARAMETER_NOT_SET:
            return f"{param.name} cannot be unset; it takes {want}"
        numeric = ptype == T.PARAMETER_DOUBLE and got == T.PARAMETER_INTEGER
        if got != ptype and not numeric:
            shown = clip_text(value, 40) if got == T.PARAMETER_STRING else value
            return f"{param.name}={shown} refused: {_TYPE_NAMES.get(got, got)}; it takes {want}"
        if ptype == T.PARAMETER_DOUBLE and descriptor.floating_point_range:
            r = descriptor.floating_point_range[0]
            lo, hi = min(r.from_value, r.to_value), max(r.from_value, r.to_value)
            if not lo <= float(value) <= hi:  # NaN fails too
                return f"{param.name}={value} out of range: it takes {want}"
        if ptype == T.PARAMETER_INTEGER and descriptor.integer_range:
            r = descriptor.integer_range[0]
            if not min(r.from_value, r.to_value) <= value <= max(r.from_value, r.to_value):
                return f"{param.name}={value} out of range: it takes {want}"
        c = descriptor.additional_constraints
        if ptype == T.PARAMETER_STRING and c.startswith(_CHOICES_PREFIX):
            choices = [x.strip() for x in c[len(_CHOICES_PREFIX) :].split(",")]
            if value not in choices:
                return f"{param.name}={value!r}: accepted {', '.join(choices)}"
        return None

    def _check(self, params: list):
        from rcl_interfaces.msg import ParameterType as T
        from rcl_interfaces.msg import SetParametersResult
        from rclpy.parameter import Parameter

        for i, param in enumerate(params):
            declared = self._declared.get(param.name)
            if declared is None:
                continue
            ptype, descriptor = declared
            # rclpy writes the value's type into a dynamically typed descriptor before calling
            # us; put the declared one back (what `ros2 param describe` shows).
            descriptor.type = ptype
            problem = self._problem(param, ptype, descriptor)
            if problem:
                self._refusal = problem
                return SetParametersResult(successful=False, reason=problem)
            if ptype == T.PARAMETER_DOUBLE and param.type_.value == T.PARAMETER_INTEGER:
                # rclpy stores the very objects of this list
                params[i] = Parameter(param.name, Parameter.Type.DOUBLE, float(param.value))
        return SetParametersResult(successful=True)

    def _changed(self, params: list) -> None:
        if self.on_change is None:
            return
        for param in params:
            if param.name in self._declared:
                self.on_change(param.name, param.value)


# ----------------------------------------------------------------------------- processes
def make_executor():
    """rclpy's events executor where it exists (several times less overhead per message than
    the single-threaded one: a Python recorder keeps up with a fast sim), else that one.
    Drive it with ``spin_once`` and your own signal handling: on Jazzy it does not stop
    ``spin()`` when rclpy's signal handler shuts the context down (``run_node`` therefore
    uses the single-threaded executor)."""
    try:
        from rclpy.experimental import EventsExecutor

        return EventsExecutor()
    except ImportError:
        from rclpy.executors import SingleThreadedExecutor

        return SingleThreadedExecutor()


class _Stop:
    """Where this process is with SIGINT/SIGTERM (see ``install_stop_signals``)."""

    spinning = False  # inside spin_until_stopped
    signal: str | None = None  # the first signal, once one arrived


def _on_stop_signal(signum, frame) -> None:
    _Stop.signal = _Stop.signal or signal.Signals(signum).name
    if not _Stop.spinning:  # loading or cleaning up: stop right there, exit 0
        raise KeyboardInterrupt


def install_stop_signals() -> None:
    """SIGINT and SIGTERM for a node process; call in the main thread before ``rclpy.init``
    and init rclpy with ``SignalHandlerOptions.NO``.

    Outside ``spin_until_stopped`` a signal raises KeyboardInterrupt (exit 0). Inside, it only
    ends the spin loop, within one ``spin_once``, so the node is destroyed and rclpy shut
    down in order. rclpy's own handlers shut the context down first and then let Python
    raise KeyboardInterrupt wherever the main thread was: inside a callback, where the events
    executor logged it as an empty ``[FATAL] Exception in 'subscriptions' callback:`` with a
    stack, and the callback went on against a dead context."""
    import threading

    if threading.current_thread() is not threading.main_thread():
        return
    _Stop.signal = None
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, _on_stop_signal)


def spin_until_stopped(executor, timeout_sec: float = 0.1) -> str | None:
    """``executor.spin_once`` until SIGINT/SIGTERM (``install_stop_signals``) or rclpy is
    shut down; returns the signal's name, or None."""
    import rclpy

    _Stop.spinning = True
    try:
        while _Stop.signal is None and rclpy.ok():
            executor.spin_once(timeout_sec=timeout_sec)
    finally:
        _Stop.spinning = False
    return _Stop.signal


def run_node(make_node: Callable[[], Any], args: Sequence[str] | None = None, executor=None) -> int:
    """Init rclpy, build the node, spin until Ctrl-C / SIGTERM / shutdown, clean up.

    Returns 0 on a signal or a normal end (no traceback, no log line). ``executor``: an
    executor, or an executor class to build after ``rclpy.init``. ``make_node`` is called
    after ``rclpy.init``; if the node has a ``close()`` method it is called before the node
    is destroyed (e.g. to close a bag). Use as::

        def main(args=None):
            return run_node(SimNode, args)
    """
    import rclpy
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions

    install_stop_signals()  # ours, not rclpy's: see there
    rclpy.init(
        args=list(sys.argv if args is None else args),
        signal_handler_options=SignalHandlerOptions.NO,
    )
    node = None
    code = 0
    try:
        node = make_node()
        if isinstance(executor, type):
            executor = executor()
        exe = executor or SingleThreadedExecutor()
        exe.add_node(node)
        spin_until_stopped(exe)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception as e:  # a config error at start-up: one line, not a traceback
        from rclpy.exceptions import NameValidationException, ParameterException

        if not isinstance(e, (ValueError, ParameterException, NameValidationException)):
            raise
        print(f"error: {e}", file=sys.stderr)
        code = 2
    finally:
        if node is not None:
            close = getattr(node, "close", None)
            if callable(close):
                try:
                    close()
                except Exception as e:  # never mask the exit with a close error
                    print(f"warning: close failed: {e}", file=sys.stderr)
            node.destroy_node()
        if rclpy.ok():
            rclpy.try_shutdown()
    return code


def init_node_process(main: Callable[[], int | None]) -> None:
    """``if __name__ == "__main__": init_node_process(main)``: run ``main`` and exit with its
    code; Ctrl-C or SIGTERM exit 0, whenever they arrive (``install_stop_signals``)."""
    install_stop_signals()
    try:
        code = main()
    except KeyboardInterrupt:
        code = 0
    sys.exit(int(code or 0))


def node_args(argv: Sequence[str] | None = None) -> list[str]:
    """The arguments after ``--ros-args`` handling is removed (for a node's own argparse)."""
    from rclpy.utilities import remove_ros_args

    return remove_ros_args(list(sys.argv if argv is None else argv))[1:]


__all__ = [
    "ACCEPTED_ACTIONS",
    "ACTION_NAMES",
    "CHANNEL_NAMES",
    "CLOCK_TOPIC",
    "DEFAULT_NAMESPACE",
    "DIAGNOSTICS_TOPIC",
    "DONE",
    "FRAME_ID",
    "GATING_LABELS",
    "GATING_TOPIC",
    "INSTRUCTION_TOPIC",
    "MAP_TOPIC",
    "MARKERS_TOPIC",
    "MAX_INSTRUCTION_CHARS",
    "OBS_LABELS",
    "READING_TOPIC",
    "REFUSED_TOPIC",
    "RENDER_TOPIC",
    "RUNNING",
    "STATUS_FIELDS",
    "STATUS_TOPIC",
    "WAITING",
    "ActionMessageError",
    "LayoutError",
    "ParameterError",
    "RateLimitedLog",
    "Stamp",
    "StatusError",
    "TypedParameters",
    "action_code",
    "action_name",
    "action_qos",
    "action_topic",
    "bool_param",
    "clip_text",
    "clock_qos",
    "diagnostics_qos",
    "float_param",
    "format_action",
    "from_multiarray",
    "gating_qos",
    "gating_to_msg",
    "guarded",
    "image_to_rgb",
    "init_node_process",
    "install_stop_signals",
    "instruction_id",
    "instruction_qos",
    "int_param",
    "make_executor",
    "make_status",
    "map_qos",
    "markers_qos",
    "msg_to_gating",
    "msg_to_obs",
    "msg_to_status",
    "node_args",
    "obs_to_msg",
    "observation_qos",
    "observation_topic",
    "parse_action",
    "parse_status",
    "qualify",
    "reading_qos",
    "refused_qos",
    "render_qos",
    "rgb_to_image",
    "run_node",
    "set_torch_threads",
    "spin_until_stopped",
    "status_qos",
    "status_sub_qos",
    "status_to_msg",
    "str_param",
    "suite_topics",
    "to_multiarray",
]
