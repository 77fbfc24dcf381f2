"""What every FindShape Fleet node agrees on besides the topics (``findshape_ros.topics``):
message layouts, the status, actions, logging.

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

``map``, ``markers`` and ``render`` are in frame ``map`` (``findshape_ros.viz``).
"""

from __future__ import annotations

import array
import json
import re
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from findshape_language.text import MAX_CHARS as MAX_INSTRUCTION_CHARS
from findshape_sim.constants import ACTION_CODES, ACTION_NAMES, CHANNEL_NAMES, NUM_ACTIONS
from findshape_sim.tasks import instruction_id

from .topics import FRAME_ID

# ----------------------------------------------------------------------------- multiarrays
STAMP_PREFIX = "stamp/"
OBS_LABELS = ("row", "col", "channel")
GATING_LABELS = ("target", "feature")
TABLE_LABELS = ("shape", "color")  # the table gate (a reading's 2 x 4 kinds table)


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


__all__ = [
    "ACCEPTED_ACTIONS",
    "ACTION_NAMES",
    "CHANNEL_NAMES",
    "DONE",
    "GATING_LABELS",
    "MAX_INSTRUCTION_CHARS",
    "OBS_LABELS",
    "RUNNING",
    "STAMP_PREFIX",
    "STATUS_FIELDS",
    "TABLE_LABELS",
    "WAITING",
    "ActionMessageError",
    "LayoutError",
    "RateLimitedLog",
    "Stamp",
    "StatusError",
    "action_code",
    "action_name",
    "clip_text",
    "format_action",
    "from_multiarray",
    "gating_to_msg",
    "guarded",
    "image_to_rgb",
    "instruction_id",
    "make_status",
    "msg_to_gating",
    "msg_to_obs",
    "msg_to_status",
    "obs_to_msg",
    "parse_action",
    "parse_status",
    "rgb_to_image",
    "status_to_msg",
    "to_multiarray",
]
