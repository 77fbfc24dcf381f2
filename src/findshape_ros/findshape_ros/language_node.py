"""The language node: the one place where instruction text is read.

    python -m findshape_ros.language_node --ros-args -r __ns:=/fleet

Subscribes ``instruction`` (std_msgs/String, what ``ros2 topic pub`` sends). For each new
instruction the reader (``findshape_language.reader``) returns a reading, and the node
publishes:

- an accepted reading on ``reading`` (std_msgs/String, JSON of ``Reading.to_dict``; reliable,
  transient_local, depth 1: a sim or policy (re)started later catches up) and its table gate
  on ``gating`` (std_msgs/Float32MultiArray, dims ``stamp/<reading id>`` x ``shape`` (2) x
  ``color`` (4); same QoS). The sim scores the reading's task; the policy acts on the gate.
- a refusal on ``refused`` (std_msgs/String, the same JSON with ``refused: true`` and a
  ``reason``; reliable, volatile, depth 10). A refusal changes nothing else: the current
  reading and gate stay on their topics.

The same instruction again (same id) is not re-published: repeating ``ros2 topic pub`` at
1 Hz does not restart anything. Instructions are coalesced: the subscription keeps only the
newest text and a worker thread reads whatever is newest when it is free, so a flood costs
one reading at a time and the node ends up serving the last instruction. Bad input (not
UTF-8, empty, too long, other languages, nonsense) is a refusal with a reason, and the node
serves the next instruction.

Every second it publishes its health on ``/diagnostics`` (``findshape_ros.diagnostics``):
instructions received, readings served and refused, the age of the current reading; WARN
for 10 s after a refusal, ERROR if its reader thread died.
"""

from __future__ import annotations

if __name__ == "__main__":  # a signal while the imports below load: exit 0, quietly
    from findshape_ros.runner import exit_quietly_while_loading

    exit_quietly_while_loading()

import threading
import time

from rclpy.node import Node
from rclpy.serialization import deserialize_message
from std_msgs.msg import String

from . import ros_common as rc
from .diagnostics import ERROR, OK, WARN, Diagnostics
from .params import TypedParameters, float_param, int_param, str_param
from .runner import init_node_process, run_node
from .topics import GATING, INSTRUCTION, READING, REFUSED, STATUS, publisher, subscription

# Statuses kept while the reader loads (the sim sends at most 10/s while it steps, 1/s while
# it waits): enough to find a dead sim's instruction after a restarted one's heartbeats.
CATCH_UP_DEPTH = 200


class LanguageNode(Node):
    """Serves ``reading``/``gating``/``refused`` for each instruction (see the module doc)."""

    def __init__(self, **kwargs) -> None:
        super().__init__("language", **kwargs)
        self.params = TypedParameters(self)
        p = self.params.declare
        p("reader", "", str_param("reader folder ('' = the shipped reader)"))
        p(
            "encoder",
            "",
            str_param(
                "text encoder override ('' = the reader's own; a Hugging Face name or a local path)"
            ),
        )
        p(
            "cache_size",
            1024,
            int_param("distinct instructions whose readings are kept", 1, 1_000_000),
        )
        p(
            "max_chars",
            rc.MAX_INSTRUCTION_CHARS,
            int_param("longer instructions are refused before reading", 1, 100_000),
        )
        p("threads", 1, int_param("torch threads (1 suits a shared machine)", 1, 256))
        p(
            "log_period",
            2.0,
            float_param(
                "seconds between repeated log lines about bad input", 0.0, 3600.0, read_only=True
            ),
        )
        g = self.params
        self.max_chars = int(g["max_chars"])
        self.rlog = rc.RateLimitedLog(self.get_logger(), g["log_period"])

        self.current = None  # the last accepted Reading
        self._lock = threading.Lock()
        self._pending: str | None = None
        self._pending_from_status = False  # _pending is the sim's instruction (catch-up)
        self._wake = threading.Event()
        self._busy = False
        # A restarted language node catches up from the sim's status. Subscribed before the
        # reader loads (10-40 s on a loaded machine), with a deep queue: DDS keeps the
        # statuses that arrive meanwhile, so a sim that dies and restarts during the load
        # (and so forgets its task) gets its predecessor's instruction back from here.
        subscription(self, STATUS, self._on_status_raw, depth=CATCH_UP_DEPTH, raw=True)

        from findshape_language.reader import load_reader

        try:
            self.reader = load_reader(g["reader"] or None, g["encoder"] or None,
                                      threads=g["threads"])  # fmt: skip
        except (OSError, RuntimeError) as e:
            raise ValueError(str(e)) from None
        self.reader.cache_size = int(g["cache_size"])
        self.reader.read("collect the red boxes")  # warm up torch and the encoder

        # counters (tests and tools read them)
        self.received = 0
        self.served = 0
        self.refused = 0
        self.served_at: float | None = None  # monotonic time of the last reading served
        self.refused_at: float | None = None  # ... and of the last refusal

        self.reading_pub = publisher(self, READING)
        self.refused_pub = publisher(self, REFUSED)
        self.gating_pub = publisher(self, GATING)
        # raw: a message that does not decode must not raise inside the executor
        subscription(self, INSTRUCTION, self._on_instruction_raw, raw=True)
        # a timer wakes the executor's wait set, so a signal is noticed at once
        self.create_timer(0.2, lambda: None)
        self._stop = threading.Event()
        self._worker = threading.Thread(target=self._work, name="language-reader", daemon=True)
        self._worker.start()
        self.diagnostics = Diagnostics(self, self._health)
        self.get_logger().info(
            f"language ready: reader {self.reader.config_dict()['encoder']['name_or_path']}, "
            f"readings on {self.resolve_topic_name(READING.name)}"
        )

    # ---------------------------------------------------------------- input
    def _on_instruction_raw(self, raw: bytes) -> None:
        try:
            text = deserialize_message(raw, String).data
        except Exception:  # not UTF-8, or not a String at all
            text = "\ufffd"  # read as what it is: not text
        with self._lock:
            self.received += 1
            self._pending = text
            self._pending_from_status = False
            self._wake.set()

    def _on_status_raw(self, raw: bytes) -> None:
        """Until this node has served a reading, the sim's current instruction (if any) is
        read again and published, so a restarted language node restores the latched
        reading and gate that died with its predecessor. Of the statuses queued while the
        reader loaded, the newest that names an instruction wins (a restarted sim's
        "waiting" ones name none); an instruction on ``instruction`` wins over all of them."""
        if self.current is not None or self._busy:
            return  # served, or reading (the next status comes within a second)
        try:
            status = rc.msg_to_status(deserialize_message(raw, String))
            text = status.get("instruction") if isinstance(status, dict) else None
        except Exception:
            return  # the sim's status is the sim's business; nothing to catch up from
        if isinstance(text, str) and text:
            with self._lock:
                if self._pending is None or self._pending_from_status:
                    self._pending = text
                    self._pending_from_status = True
                    self._wake.set()

    def _work(self) -> None:
        while not self._stop.is_set():
            if not self._wake.wait(0.2):
                continue
            with self._lock:
                text, self._pending = self._pending, None
                self._wake.clear()
                self._busy = text is not None
            if text is None:
                continue
            try:
                self.serve(text)
            except Exception as e:  # keep serving whatever comes next
                self.rlog.error(
                    "internal",
                    f"internal error reading {rc.clip_text(text, 40)}: {type(e).__name__}: {e}",
                )
            finally:
                with self._lock:
                    self._busy = False

    # ---------------------------------------------------------------- serving
    def serve(self, text: str):
        """Read ``text`` and publish the reading (or the refusal); returns the Reading."""
        from findshape_sim.reading import Reading

        if len(text) > self.max_chars:
            reading = Reading(
                text[: self.max_chars],
                refusal=f"the instruction has "
                f"{len(text)} characters; at most {self.max_chars} are read",
            )
        else:
            reading = self.reader.read(text)
        if reading.refused:
            self.refused += 1
            self.refused_at = time.monotonic()
            self.refused_pub.publish(String(data=reading.to_json()))
            self.rlog.warn("refused", f"refused {rc.clip_text(text, 60)}: {reading.refusal}")
            return reading
        if self.current is not None and reading.id == self.current.id:
            self.rlog.info(
                "repeat",
                f"{rc.clip_text(text, 40)} is the current instruction; "
                "nothing to do (the sim's reset service starts it over)",
            )
            return reading
        self.current = reading
        self.reading_pub.publish(String(data=reading.to_json()))
        self.gating_pub.publish(rc.gating_to_msg(reading.table(), rc.TABLE_LABELS,
                                                 stamp=reading.id))  # fmt: skip
        self.served += 1
        self.served_at = time.monotonic()
        self.get_logger().info(f"{rc.clip_text(text, 60)} -> {reading.words}")
        return reading

    def _health(self) -> tuple[int, str, dict]:
        """/diagnostics: (level, message, key figures)."""
        now = time.monotonic()
        current = self.current
        values = {
            "instructions received": self.received,
            "readings served": self.served,
            "refused": self.refused,
            "last reading age (s)": None if self.served_at is None else now - self.served_at,
            "reading": current.words if current is not None else "",
            "reading id": current.id if current is not None else "",
            "reading now": self._busy,
        }
        if not self._worker.is_alive():
            return ERROR, "the reader thread is not running: instructions are not read", values
        if (
            self.refused_at is not None
            and now - self.refused_at < 10.0
            and (self.served_at is None or self.refused_at > self.served_at)
        ):
            return (
                WARN,
                (
                    f"the last instruction was refused ({self.refused} refused in all); "
                    "the current reading stays"
                ),
                values,
            )
        if current is None:
            return OK, "waiting for an instruction", values
        return OK, current.words, values

    def wait_idle(self, timeout: float = 10.0) -> bool:
        """True once no instruction is waiting to be read (for tests)."""
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            with self._lock:
                if self._pending is None and not self._busy:
                    return True
            time.sleep(0.01)
        return False

    def close(self) -> None:
        self._stop.set()
        self._wake.set()
        self._worker.join(timeout=5.0)


def main(args=None) -> int:
    return run_node(LanguageNode, args)


if __name__ == "__main__":
    init_node_process(main)
