"""The collect node: the fleet as a ROS 2 action, and its status as a typed message.

    python -m findshape_ros.collect_node --ros-args -r __ns:=/fleet
    ros2 action send_goal /fleet/collect findshape_interfaces/action/Collect \\
        "{instruction: 'collect the red boxes'}" --feedback

Serves ``collect`` (``findshape_interfaces/action/Collect``) and publishes ``status_typed``
(``findshape_interfaces/msg/FleetStatus``: the sim's JSON ``status``, typed, so that
``ros2 topic echo status_typed --field reading.words`` works). It reads no instruction text
itself: the language node stays the one reader. For a goal it

1. publishes the goal's instruction on ``instruction`` (std_msgs/String, as an operator
   would), unless the sim already serves that instruction: then the language node would
   not read it again (a repeated instruction changes nothing), so the node calls the sim's
   ``reset`` service instead and the goal gets a fresh episode of it;
2. waits for the language node's answer, matched by id (``tasks.instruction_id`` of the text
   as the reader normalises it): a refusal on ``refused`` ends the goal (reason
   ``refused``, with the reader's reason), a reading on ``reading`` goes on;
3. follows the sim's ``status`` through the episode that plays the reading, sending feedback
   (what was understood, step, targets left, collected, pickups) as the status changes, at
   most ``feedback_hz`` times a second plus at every pickup;
4. returns the episode's result: ``done`` (succeeded: every target collected) or ``timed
   out`` (the step limit passed; aborted), with collected, pickups, precision and steps.

A new goal preempts the one under way (its result: reason ``preempted``, aborted); so does an
instruction published by someone else. Cancelling a goal stops the fleet (the sim's ``stop``
service; reason ``cancelled``). If the sim restarts mid-goal, the goal follows the episode
the new sim plays for the same reading. Goals that hear nothing for too long end as
``timed out`` with the reason in ``message`` (parameters ``reading_timeout``,
``start_timeout``, ``status_timeout``).
"""

from __future__ import annotations

if __name__ == "__main__":  # a signal while the imports below load: exit 0, quietly
    from findshape_ros.runner import exit_quietly_while_loading

    exit_quietly_while_loading()

import contextlib
import re
import threading
import time
from dataclasses import dataclass, field

from action_msgs.msg import GoalStatus
from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup, ReentrantCallbackGroup
from rclpy.executors import MultiThreadedExecutor
from rclpy.node import Node
from rclpy.serialization import deserialize_message
from std_msgs.msg import String
from std_srvs.srv import Trigger

from findshape_interfaces.action import Collect
from findshape_interfaces.msg import Episode, FleetStatus, Kind
from findshape_interfaces.msg import Reading as ReadingMsg
from findshape_language.text import InstructionTextError, normalize_instruction
from findshape_sim.reading import Reading
from findshape_sim.tasks import instruction_id

from . import ros_common as rc
from . import topics
from .diagnostics import OK, WARN, Diagnostics
from .params import TypedParameters, float_param
from .runner import init_node_process, run_node

_UINT32 = 2**32 - 1
_INT32 = 2**31 - 1

R = Collect.Result
DONE, REFUSED, TIMED_OUT = R.REASON_DONE, R.REASON_REFUSED, R.REASON_TIMED_OUT
PREEMPTED, CANCELLED = R.REASON_PREEMPTED, R.REASON_CANCELLED


# ----------------------------------------------------------------------------- ids
def candidate_ids(text: str, max_chars: int = rc.MAX_INSTRUCTION_CHARS) -> frozenset[str]:
    """The ids the language node may give ``text``'s reading: ``instruction_id`` of the text
    as it came, cut to the longest text it reads (a refusal of bad text), or as the reader
    normalises it (``findshape_language.text.normalize_instruction``, the one normalisation).
    Matching an id is not reading: the node never decides what the text means."""
    forms = {text, text[:max_chars]}
    with contextlib.suppress(InstructionTextError):  # else refused under the text as it came
        forms.add(normalize_instruction(text))
    return frozenset(instruction_id(f) for f in forms)


# ----------------------------------------------------------------------------- typed status
def _uint(value, top: int = _UINT32) -> int:
    try:
        return min(max(int(value), 0), top)
    except (TypeError, ValueError, OverflowError):
        return 0


def _int32(value, default: int = 0) -> int:
    try:
        return min(max(int(value), -_INT32 - 1), _INT32)
    except (TypeError, ValueError, OverflowError):
        return default


def _text(value) -> str:
    return "" if value is None else str(value)


def kinds_to_msgs(kinds) -> list[Kind]:
    out = []
    for k in kinds or ():
        if isinstance(k, (list, tuple)) and len(k) == 2:
            out.append(Kind(color=_text(k[0]), shape=_text(k[1])))
    return out


def reading_msg(reading: Reading | None) -> ReadingMsg:
    if reading is None:
        return ReadingMsg()
    return ReadingMsg(
        id=reading.id,
        instruction=reading.instruction,
        words=reading.words,
        kinds=kinds_to_msgs(reading.kinds),
        refused=reading.refused,
        reason=reading.refusal,
    )


def episode_msg(ep) -> Episode:
    if not isinstance(ep, dict):
        return Episode(episode=-1)
    return Episode(
        episode=_int32(ep.get("episode"), -1),
        instruction=_text(ep.get("instruction")),
        steps=_uint(ep.get("steps")),
        collected=_uint(ep.get("collected")),
        pickups=_uint(ep.get("pickups")),
        success=ep.get("success") is True,
    )


def status_to_typed(status: dict) -> FleetStatus:
    """The sim's JSON status (``ros_common.STATUS_FIELDS``) as a ``FleetStatus``; a field of
    the wrong type becomes its zero value, never an exception."""
    if not isinstance(status, dict):
        raise ValueError(f"a status is a JSON object, got {type(status).__name__}")
    msg = FleetStatus()
    t = status.get("time")
    if isinstance(t, (int, float)) and not isinstance(t, bool) and 0 <= t < 2**31:
        msg.stamp.sec = int(t)
        msg.stamp.nanosec = min(int((t - int(t)) * 1e9), 999_999_999)
    msg.run_id = _text(status.get("run_id"))
    msg.state = _text(status.get("state"))
    msg.message = _text(status.get("message"))
    msg.step_mode = _text(status.get("step_mode"))
    msg.num_agents = _uint(status.get("num_agents"))
    words = _text(status.get("reading"))
    msg.reading = ReadingMsg(
        id=_text(status.get("instruction_id")),
        instruction=_text(status.get("instruction")),
        words=words,
        kinds=kinds_to_msgs(status.get("kinds")),
    )
    msg.task_text = _text(status.get("task_text"))
    refusal = status.get("refusal")
    if isinstance(refusal, dict):
        reason = _text(refusal.get("reason"))
        msg.refusal = ReadingMsg(
            id=_text(refusal.get("id")),
            instruction=_text(refusal.get("instruction")),
            words=f"refused: {reason}",
            refused=True,
            reason=reason,
        )
    msg.episode = _int32(status.get("episode"))
    msg.step = _uint(status.get("step"))
    msg.max_steps = _uint(status.get("max_steps"))
    msg.targets_left = _uint(status.get("targets_left"))
    msg.collected = _uint(status.get("collected"))
    msg.pickups = _uint(status.get("pickups"))
    msg.success = status.get("success") is True
    msg.episodes_done = _uint(status.get("episodes_done"))
    msg.last_episode = episode_msg(status.get("last_episode"))
    recent = status.get("recent_episodes")
    msg.recent_episodes = (
        [episode_msg(e) for e in recent if isinstance(e, dict)]
        if (isinstance(recent, list))
        else []
    )
    msg.error = _text(status.get("error"))
    msg.error_count = _uint(status.get("error_count"))
    return msg


# ----------------------------------------------------------------------------- goals
class _End(Exception):  # noqa: N818 - control flow: the goal ends with this reason
    def __init__(self, reason: str, message: str) -> None:
        super().__init__(message)
        self.reason, self.message = reason, message


@dataclass
class _Goal:
    handle: object
    text: str
    ids: frozenset[str]
    preempted: threading.Event = field(default_factory=threading.Event)
    done: threading.Event = field(default_factory=threading.Event)
    published: bool = False
    reading: Reading | None = None
    refusal: str = ""
    run_id: str | None = None
    episode: int | None = None  # the sim's episode that plays this goal
    snapshot: dict | None = None  # the last status of that episode
    preempted_by: str = ""
    seq: int = 0  # answers (readings, refusals) numbered above this came after the goal


def _parameters() -> dict:
    """name -> (default, descriptor); all but log_period can be set while the node runs (each
    is read where it is used)."""
    f = float_param
    return {
        "reading_timeout": (60.0, f("seconds a goal waits for the language node's reading or "
                                    "refusal", 0.1, 3600.0)),
        "start_timeout": (30.0, f("seconds a goal waits, after the reading, for the sim to start "
                                  "its episode", 0.1, 3600.0)),
        "status_timeout": (30.0, f("a goal is given up when the sim's status is silent this many "
                                   "seconds", 0.1, 3600.0)),
        "service_timeout": (10.0, f("seconds to wait for the sim's reset and stop services",
                                    0.1, 600.0)),
        "feedback_hz": (10.0, f("feedback messages per second at most (plus one at every "
                                "pickup)", 0.1, 1000.0)),
        "republish_period": (2.0, f("while waiting for the reading, publish the instruction "
                                    "again every this many seconds (a repeat changes nothing; "
                                    "it covers a language node that was not listening yet)",
                                    0.1, 600.0)),
        "log_period": (2.0, f("seconds between repeated log lines about bad input", 0.0,
                              3600.0, read_only=True)),
    }  # fmt: skip


class CollectNode(Node):
    """Serves the ``collect`` action and ``status_typed`` (see the module doc)."""

    def __init__(self, **kwargs) -> None:
        super().__init__("collect", **kwargs)
        self.params = TypedParameters(self)
        for name, (default, descriptor) in _parameters().items():
            self.params.declare(name, default, descriptor)
        self.rlog = rc.RateLimitedLog(self.get_logger(), self.params["log_period"])

        self._cv = threading.Condition()
        self._status: dict | None = None
        self._status_time = 0.0  # monotonic, when the last status came
        self._status_seq = 0
        self._answers: list[tuple[int, Reading]] = []  # (seq, reading or refusal), recent
        self._answer_seq = 0
        self._latched: Reading | None = None  # the last accepted reading (``reading``)
        self._goal: _Goal | None = None
        self._closing = False
        self.goals_done = 0
        self.bad_inputs = 0  # malformed statuses and readings skipped
        self._started = time.monotonic()

        group = ReentrantCallbackGroup()  # goals, cancels, service responses: in parallel
        inputs = MutuallyExclusiveCallbackGroup()  # status, readings: one at a time, in order
        self.instruction_pub = topics.publisher(self, topics.INSTRUCTION)
        self.typed_pub = topics.publisher(self, topics.STATUS_TYPED)
        # raw: a malformed message must not raise inside the executor
        for topic, callback, depth in (
            (topics.STATUS, self._on_status_raw, topics.STATUS_QUEUE),
            (topics.READING, self._on_reading_raw, None),
            (topics.REFUSED, self._on_reading_raw, None),
        ):
            topics.subscription(self, topic, callback, depth=depth, raw=True, callback_group=inputs)
        self.reset_client = self.create_client(Trigger, topics.RESET_SERVICE, callback_group=group)
        self.stop_client = self.create_client(Trigger, topics.STOP_SERVICE, callback_group=group)
        self.server = ActionServer(
            self,
            Collect,
            topics.COLLECT_ACTION,
            self._execute,
            callback_group=group,
            goal_callback=lambda goal: GoalResponse.ACCEPT,
            handle_accepted_callback=self._on_accepted,
            cancel_callback=lambda goal_handle: CancelResponse.ACCEPT,
        )
        self.create_timer(0.2, lambda: None)  # wakes the wait set: a signal is seen at once
        self.diagnostics = Diagnostics(self, self._health)
        self.get_logger().info(
            f"collect ready: action {self.resolve_topic_name(topics.COLLECT_ACTION)}, typed "
            f"status on {self.resolve_topic_name(topics.STATUS_TYPED.name)}"
        )

    def _health(self) -> tuple[int, str, dict]:
        """/diagnostics: OK serving (or under way with a goal), WARN while the sim's status
        is silent longer than ``status_timeout``."""
        with self._cv:
            goal, seen = self._goal, self._status_time
        now = time.monotonic()
        age = now - (seen or self._started)
        values = {"goal": goal.text if goal else "", "goals done": self.goals_done,
                  "status age s": round(age, 1) if seen else None,
                  "bad inputs": self.bad_inputs}  # fmt: skip
        if age > self.params["status_timeout"]:
            what = "no status from the sim" if not seen else f"no status for {age:.0f} s"
            return WARN, f"{what}; goals cannot be carried out", values
        return OK, "carrying out a goal" if goal else "ready for goals", values

    # ---------------------------------------------------------------- input
    def _on_status_raw(self, raw: bytes) -> None:
        try:
            status = rc.msg_to_status(deserialize_message(raw, String))
            typed = status_to_typed(status)
        except Exception as e:  # not a String, not JSON, not an object
            self.bad_inputs += 1
            self.rlog.warn(
                "status",
                f"malformed status ({len(raw)} bytes) ignored: "
                f"{type(e).__name__}: {rc.clip_text(str(e), 120)}",
            )
            return
        with self._cv:
            self._status = status
            self._status_time = time.monotonic()
            self._status_seq += 1
            self._cv.notify_all()
        self.typed_pub.publish(typed)

    def _on_reading_raw(self, raw: bytes) -> None:
        try:
            reading = Reading.from_json(deserialize_message(raw, String).data)
        except Exception as e:
            self.bad_inputs += 1
            self.rlog.warn(
                "reading",
                f"malformed reading ({len(raw)} bytes) ignored: "
                f"{type(e).__name__}: {rc.clip_text(str(e), 120)}",
            )
            return
        with self._cv:
            self._answer_seq += 1
            self._answers = [*self._answers[-31:], (self._answer_seq, reading)]
            if not reading.refused:
                self._latched = reading
            self._cv.notify_all()

    # ---------------------------------------------------------------- goals
    def _on_accepted(self, goal_handle) -> None:
        text = goal_handle.request.instruction
        goal = _Goal(goal_handle, text, candidate_ids(text))
        with self._cv:
            goal.seq = self._answer_seq
            old, self._goal = self._goal, goal
            if old is not None:
                old.preempted_by = text
                old.preempted.set()
            self._cv.notify_all()
        if old is not None:  # its result says so before the new instruction goes out
            old.done.wait(2.0)
        goal_handle.execute()

    def _execute(self, goal_handle):
        with self._cv:
            goal = (
                self._goal
                if (self._goal is not None and self._goal.handle is goal_handle)
                else None
            )
        if goal is None:  # preempted before it ran
            goal = _Goal(goal_handle, goal_handle.request.instruction, frozenset())
            goal.preempted.set()
        try:
            try:
                result = self._carry_out(goal)
            except _End as end:
                result = self._result(goal, end.reason, end.message)
            self._finish(goal, result)
            return result
        finally:
            goal.done.set()
            with self._cv:
                if self._goal is goal:
                    self._goal = None
            self.goals_done += 1

    def _finish(self, goal: _Goal, result) -> None:
        handle = goal.handle
        try:
            if result.reason == CANCELLED and handle.status == GoalStatus.STATUS_CANCELING:
                handle.canceled()
            elif result.reason == DONE:
                handle.succeed()
            else:
                handle.abort()
        except Exception as e:  # the context may be going away (Ctrl-C)
            self.rlog.info("finish", f"goal result not sent: {type(e).__name__}: {e}")
        line = f"goal {rc.clip_text(goal.text, 60)}: {result.reason}: {result.message}"
        # rclpy keeps one severity per call site, so each level has its own call
        if result.reason in (DONE, CANCELLED, PREEMPTED):
            self.get_logger().info(line)
        else:
            self.get_logger().warning(line)

    def _check(self, goal: _Goal) -> None:
        """Raise _End if the goal must stop now (shutdown, cancel, preemption)."""
        if self._closing:
            raise _End(CANCELLED, "the collect node is shutting down")
        if goal.handle.is_cancel_requested:
            raise _End(CANCELLED, self._stop_fleet(goal))
        if goal.preempted.is_set():
            by = f" by {rc.clip_text(goal.preempted_by, 60)}" if goal.preempted_by else ""
            raise _End(PREEMPTED, f"preempted{by}")

    def _wait(self, goal: _Goal, predicate, timeout: float, on_timeout: _End | None):
        """Wait (checking the goal every 0.1 s) until ``predicate()`` (called with the lock
        held) returns something truthy; return it, or raise ``on_timeout``."""
        end = time.monotonic() + timeout
        while True:
            self._check(goal)
            with self._cv:
                value = predicate()
                if value:
                    return value
                left = end - time.monotonic()
                if left <= 0:
                    if on_timeout is None:
                        return value
                    raise on_timeout
                self._cv.wait(min(0.1, left))

    def _call(self, client, what: str) -> Trigger.Response | None:
        """Call a sim Trigger service; None if it is not there or does not answer."""
        timeout = self.params["service_timeout"]
        end = time.monotonic() + timeout
        while not client.wait_for_service(timeout_sec=0.1):  # short waits: Ctrl-C is seen
            if self._closing or time.monotonic() >= end:
                return None
        future = client.call_async(Trigger.Request())
        end = time.monotonic() + timeout
        while not future.done() and time.monotonic() < end and not self._closing:
            time.sleep(0.01)
        if not future.done():
            future.cancel()
            return None
        return future.result()

    def _stop_fleet(self, goal: _Goal) -> str:
        """Cancel: stop the episode playing the goal (the sim's ``stop``). An instruction
        already published is waited for (a few seconds) so that it does not start after."""
        if goal.published and goal.episode is None and not goal.refusal:
            end = time.monotonic() + min(5.0, self.params["start_timeout"])
            with self._cv:
                while time.monotonic() < end and not self._closing:
                    if self._refusal_of(goal) or self._episode_start(goal):
                        break
                    self._cv.wait(0.1)
        response = self._call(self.stop_client, "stop")
        if response is None:
            return "cancelled; the sim's stop service did not answer"
        if response.success:  # the stopped episode's record, for the result
            self._wait_record(goal, 2.0)
        return f"cancelled; the sim: {response.message}"

    # ---------------------------------------------------------------- matching
    def _refusal_of(self, goal: _Goal) -> Reading | None:
        for seq, r in reversed(self._answers):
            if seq > goal.seq and r.refused and r.id in goal.ids:
                return r
        return None

    def _reading_of(self, goal: _Goal) -> Reading | None:
        for seq, r in reversed(self._answers):
            if seq > goal.seq and not r.refused and r.id in goal.ids:
                return r
        return None

    def _episode_start(self, goal: _Goal) -> dict | None:
        s = self._status
        if (
            isinstance(s, dict)
            and s.get("instruction_id") in goal.ids
            and s.get("state") == rc.RUNNING
            and (goal.episode is None or s.get("episode") == goal.episode)
        ):
            return s
        return None

    def _record(self, goal: _Goal) -> dict | None:
        """The finished episode's entry in the status, once the sim lists it."""
        s = self._status
        if not isinstance(s, dict) or goal.episode is None or s.get("run_id") != goal.run_id:
            return None
        entries = list(s.get("recent_episodes") or [])
        entries.append(s.get("last_episode"))
        for ep in entries:
            if isinstance(ep, dict) and ep.get("episode") == goal.episode:
                return ep
        return None

    def _wait_record(self, goal: _Goal, timeout: float) -> None:
        end = time.monotonic() + timeout
        with self._cv:
            while time.monotonic() < end:
                rec = self._record(goal)
                if rec is not None:
                    goal.snapshot = {**(goal.snapshot or {}), **rec}
                    return
                self._cv.wait(0.1)

    # ---------------------------------------------------------------- the goal
    def _carry_out(self, goal: _Goal):
        self.get_logger().info(f"goal {rc.clip_text(goal.text, 60)}")
        silent = self.params["status_timeout"]
        status = self._wait(
            goal,
            lambda: self._status,
            silent,
            _End(
                TIMED_OUT,
                f"no status from the sim "
                f"({self.resolve_topic_name(topics.STATUS.name)}) within "
                f"{silent:g} s; is it running?",
            ),
        )
        if status.get("instruction_id") in goal.ids:
            self._restart(goal)  # the same instruction: the language node would not answer
        else:
            self._ask(goal)
        return self._follow(goal)

    def _restart(self, goal: _Goal) -> None:
        """The sim serves this instruction already: a fresh episode of it (``reset``)."""
        with self._cv:
            goal.reading = (
                self._latched
                if (self._latched is not None and self._latched.id in goal.ids)
                else None
            )
            goal.run_id = (self._status or {}).get("run_id")
        response = self._call(self.reset_client, "reset")
        if response is None:
            raise _End(
                TIMED_OUT,
                "the sim's reset service did not answer within "
                f"{self.params['service_timeout']:g} s",
            )
        if not response.success:
            raise _End(TIMED_OUT, f"the sim's reset refused: {response.message}")
        m = re.match(r"episode (\d+) started", response.message)
        if m:
            goal.episode = int(m.group(1))
        self.get_logger().info(f"the sim serves it already: {response.message}")

    def _ask(self, goal: _Goal) -> None:
        """Publish the instruction; wait for the language node's reading or refusal."""
        wait = self.params["reading_timeout"]
        end = time.monotonic() + wait
        while True:
            with self._cv:
                latched = self._latched
            if latched is not None and latched.id in goal.ids and not goal.published:
                # the language node's current reading, which the sim does not play (it could
                # not: see its status error); asking again would bring no answer
                goal.reading = latched
                return
            self.instruction_pub.publish(String(data=goal.text))
            goal.published = True
            answer = self._wait(
                goal,
                lambda: self._refusal_of(goal) or self._reading_of(goal),
                min(self.params["republish_period"], end - time.monotonic()),
                None,
            )
            if answer:
                break
            if time.monotonic() >= end:
                raise _End(
                    TIMED_OUT,
                    f"no reading or refusal of this instruction from the "
                    f"language node within {wait:g} s; is it running?",
                )
        if answer.refused:
            goal.refusal = answer.refusal
            raise _End(REFUSED, answer.refusal)
        goal.reading = answer

    def _follow(self, goal: _Goal):
        """Follow the episode that plays the goal to its end; feedback on the way."""
        reading = goal.reading
        start_wait = self.params["start_timeout"]
        cannot = f"cannot play {rc.clip_text(reading.instruction)}" if reading else None

        def started():
            s = self._episode_start(goal)
            if s is not None:
                return s
            err = (self._status or {}).get("error") or ""
            if cannot and isinstance(err, str) and err.startswith(cannot):
                return {"cannot": err}
            return None

        s = self._wait(
            goal,
            started,
            start_wait,
            _End(TIMED_OUT, f"the sim did not start an episode of it within {start_wait:g} s"),
        )
        if "cannot" in s:
            goal.refusal = s["cannot"]
            raise _End(REFUSED, f"the sim refused it: {s['cannot']}")
        goal.episode, goal.run_id = s.get("episode"), s.get("run_id")
        if reading is None:
            goal.reading = reading = Reading(
                _text(s.get("instruction")), kinds=tuple(tuple(k) for k in s.get("kinds") or ())
            )
        self.get_logger().info(f"episode {goal.episode}: {reading.words}")
        last_sent, last_key, last_step, seen = 0.0, None, None, -1
        while True:
            self._check(goal)
            with self._cv:
                if self._status_seq == seen:
                    self._cv.wait(0.1)
                seen = self._status_seq
                s, age = self._status, time.monotonic() - self._status_time
                record = self._record(goal)
            if record is not None:
                goal.snapshot = {**(goal.snapshot or {}), **record}
                if record.get("success"):
                    return self._result(goal, DONE, f"episode {goal.episode} succeeded")
                steps, limit = record.get("steps", 0), (goal.snapshot or {}).get("max_steps")
                if limit is not None and steps < limit:
                    raise _End(
                        CANCELLED,
                        f"episode {goal.episode} was stopped (the sim's "
                        f"stop service) after {steps} steps",
                    )
                return self._result(
                    goal, TIMED_OUT, f"episode {goal.episode} timed out after {steps} steps"
                )
            if age > self.params["status_timeout"]:
                raise _End(TIMED_OUT, f"no status from the sim for {age:.0f} s")
            if s.get("run_id") != goal.run_id:  # the sim restarted: follow its new episode
                with self._cv:
                    goal.episode = None
                    fresh = self._episode_start(goal)
                if fresh is not None:
                    goal.episode, goal.run_id = fresh.get("episode"), fresh.get("run_id")
                    self.get_logger().info(
                        f"the sim restarted; following its episode {goal.episode}"
                    )
                continue
            if s.get("instruction_id") not in goal.ids:
                raise _End(
                    PREEMPTED,
                    f"preempted: the sim now serves {rc.clip_text(s.get('instruction'), 60)}",
                )
            if s.get("episode") != goal.episode:
                if isinstance(s.get("episode"), int) and s["episode"] > goal.episode:
                    goal.episode = s["episode"]  # started over (the sim's reset): follow it
                    self.get_logger().info(
                        f"the episode was started over: following episode {goal.episode}"
                    )
                continue
            goal.snapshot = s
            key = (s.get("collected"), s.get("pickups"), s.get("targets_left"))
            now = time.monotonic()
            fresh = key != last_key or s.get("step") != last_step  # not a heartbeat repeat
            due = key != last_key or now - last_sent >= 1.0 / self.params["feedback_hz"]
            if fresh and due:
                goal.handle.publish_feedback(
                    Collect.Feedback(
                        words=reading.words,
                        episode=_int32(goal.episode),
                        step=_uint(s.get("step")),
                        max_steps=_uint(s.get("max_steps")),
                        targets_left=_uint(s.get("targets_left")),
                        collected=_uint(s.get("collected")),
                        pickups=_uint(s.get("pickups")),
                    )
                )
                last_sent, last_key, last_step = now, key, s.get("step")

    def _result(self, goal: _Goal, reason: str, message: str):
        snap = goal.snapshot or {}
        collected, pickups = _uint(snap.get("collected")), _uint(snap.get("pickups"))
        return Collect.Result(
            reason=reason,
            success=reason == DONE,
            collected=collected,
            pickups=pickups,
            precision=collected / pickups if pickups else 0.0,
            steps=_uint(snap.get("steps", snap.get("step"))),
            episode=_int32(goal.episode, -1) if goal.episode is not None else -1,
            words=goal.reading.words if goal.reading is not None else "",
            refusal=goal.refusal,
            message=message,
        )

    # ---------------------------------------------------------------- ending
    def close(self) -> None:
        """Ctrl-C: goals under way end (reason cancelled; the fleet is left as it is)."""
        self._closing = True
        with self._cv:
            goal = self._goal
            self._cv.notify_all()
        if goal is not None:  # within the process's exit grace (runner.EXIT_GRACE_S)
            goal.done.wait(0.8)


class _Executor(MultiThreadedExecutor):
    """Threads enough for a goal that waits, the next goal, a cancel and the subscriptions."""

    def __init__(self) -> None:
        super().__init__(num_threads=8)


def main(args=None) -> int:
    return run_node(CollectNode, args, executor=_Executor)


if __name__ == "__main__":
    init_node_process(main)
