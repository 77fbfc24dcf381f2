"""The language node: instruction text -> the policy's gate, computed once per instruction.

    python -m findshape_language.language_node --ros-args -r __ns:=/fleet \\
        -p checkpoint:=default

Subscribes ``instruction`` (std_msgs/String) and publishes ``gating`` (std_msgs/
Float32MultiArray, reliable + transient_local, depth 1: a policy node started later still
gets the current gate). The gate comes from the checkpoint's own gating weights and text
encoder (``PolicyBundle.gater()``), so it is exactly what the policy was trained with.

Gating message layout, outermost dim first::

    dim[0]  label "stamp/<instruction id>"  size 1      (ros_common.instruction_id(text))
    dim[1:] labels condition_labels(...)    the checkpoint's condition_shape
            gated_attention: ("feature",) (K,)   paper: ("row", "col", "channel") (V, V, C*A)
            concat: ("embedding",) (E,)          blind: ("feature",) (0,)

The stamp names the instruction the gate was computed from, with the same id the sim puts
in its status (``instruction_id``), so the policy node can tell a new gate from a repeat
and which gate belongs to the instruction the sim is running.

Instructions are coalesced: the subscription only keeps the newest text and a worker
thread encodes whatever is newest when it is free, so a flood (1,000 messages/s) costs one
encoder run at a time and the node ends up serving the last instruction. Text the node or
the encoder refuses (empty, over ``max_chars``, over the encoder's token limit, not UTF-8:
bytes that rclpy decoded to U+FFFD) gets a rate-limited log line and nothing is published,
so the last good gate stays the one on the topic. Unknown words, emoji and other scripts are
encoded (the tokenizer maps them to [UNK]); whether the sim can use an instruction is the
sim's business, and the policy node follows the sim status's instruction id.
"""

from __future__ import annotations

import contextlib
import math
import threading
import time
from collections.abc import Sequence

import numpy as np
from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    ParameterType,
)
from rclpy.node import Node
from rclpy.serialization import deserialize_message
from std_msgs.msg import Float32MultiArray, String

from findshape_sim import ros_common as rc


# ----------------------------------------------------------------------------- shared helpers
def condition_labels(variant: str, shape: Sequence[int]) -> tuple[str, ...]:
    """Dim labels of a gating message for a checkpoint's variant and condition shape."""
    if len(shape) == 3:
        return ("row", "col", "channel")
    if len(shape) == 1:
        return ("embedding",) if variant == "concat" else ("feature",)
    if len(shape) == 2:
        return ("shape", "color")
    return tuple(f"dim{i}" for i in range(len(shape)))


def int_param(desc: str, lo: int, hi: int, read_only: bool = True) -> ParameterDescriptor:
    return ParameterDescriptor(
        type=ParameterType.PARAMETER_INTEGER, description=desc, read_only=read_only,
        integer_range=[IntegerRange(from_value=lo, to_value=hi, step=1)],
    )


def float_param(desc: str, lo: float, hi: float, read_only: bool = False) -> ParameterDescriptor:
    return ParameterDescriptor(
        type=ParameterType.PARAMETER_DOUBLE, description=desc, read_only=read_only,
        floating_point_range=[FloatingPointRange(from_value=lo, to_value=hi, step=0.0)],
    )


def str_param(desc: str) -> ParameterDescriptor:
    return ParameterDescriptor(type=ParameterType.PARAMETER_STRING, description=desc,
                               read_only=True)


def bool_param(desc: str) -> ParameterDescriptor:
    return ParameterDescriptor(type=ParameterType.PARAMETER_BOOL, description=desc,
                               read_only=True)


def set_torch_threads(threads: int) -> None:
    """One intra-op thread by default: on a shared machine torch's pool of spinning threads
    makes a sub-millisecond forward pass cost tens of milliseconds."""
    import torch

    torch.set_num_threads(int(threads))
    # RuntimeError: already set, or parallel work already ran in this process
    with contextlib.suppress(RuntimeError):
        torch.set_num_interop_threads(int(threads))


def load_bundle(checkpoint: str):
    """``PolicyBundle.load`` with a start-up error (``ValueError``: one line, exit 2) when the
    shipped checkpoint is missing."""
    from findshape_policy.checkpoint import DEFAULT_DIR, CheckpointError
    from findshape_policy.runtime import PolicyBundle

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


# ----------------------------------------------------------------------------- the node
class LanguageNode(Node):
    """Serves ``gating`` for each instruction on ``instruction`` (see the module doc)."""

    def __init__(self, **kwargs) -> None:
        super().__init__("language", **kwargs)
        p = self.declare_parameter
        p("checkpoint", "default", str_param("policy checkpoint folder whose gating weights "
                                             "and encoder are served, or 'default'"))
        p("encoder", "", str_param("text encoder override ('' = the checkpoint's own; "
                                   "'default', 'tiny-random-bert-<seed>', a path or HF name)"))
        p("cache_size", 1024, int_param("distinct instructions whose gates are kept",
                                        1, 1_000_000))
        p("max_chars", rc.MAX_INSTRUCTION_CHARS,
          int_param("longer instructions are refused before encoding", 1, 1_000_000))
        p("threads", 1, int_param("torch threads (1 suits a shared machine)", 1, 256))
        p("log_period", 2.0, float_param("seconds between repeated log lines about bad input",
                                         0.0, 3600.0))
        g = self._param
        set_torch_threads(g("threads"))
        self.max_chars = int(g("max_chars"))
        self.rlog = rc.RateLimitedLog(self.get_logger(), g("log_period"))

        from findshape_language.text import EncoderNotFoundError
        from findshape_policy.agent import make_encoder
        from findshape_policy.runtime import InstructionConditioner

        self.bundle = load_bundle(g("checkpoint"))
        spec = g("encoder") or self.bundle.checkpoint.encoder
        try:
            encoder = make_encoder(spec, self.bundle.checkpoint.encoder_features)
        except EncoderNotFoundError as e:
            raise ValueError(str(e)) from None
        if self.bundle.config.variant != "blind" and encoder.dim != self.bundle.config.text_dim:
            raise ValueError(f"encoder {spec!r} has width {encoder.dim}; checkpoint "
                             f"{self.bundle.checkpoint.path} expects {self.bundle.config.text_dim}")
        self.gater = InstructionConditioner(self.bundle, encoder, cache_size=g("cache_size"))
        self.shape = tuple(self.bundle.condition_shape)
        self.labels = condition_labels(self.bundle.config.variant, self.shape)
        self.gater.condition("collect the red boxes")  # warm up torch and the encoder

        # counters (tests and tools read them)
        self.received = 0
        self.served = 0
        self.refused = 0
        self.last_instruction: str | None = None
        self.last_id: str | None = None

        self.pub = self.create_publisher(Float32MultiArray, rc.GATING_TOPIC, rc.gating_qos())
        # raw: a message that does not decode must not raise inside the executor
        self.create_subscription(String, rc.INSTRUCTION_TOPIC, self._on_instruction_raw,
                                 rc.instruction_qos(), raw=True)
        self._lock = threading.Lock()
        self._pending: str | None = None
        self._busy = False
        self._wake = threading.Event()
        self._stop = threading.Event()
        self._worker = threading.Thread(target=self._work, name="language-encoder", daemon=True)
        self._worker.start()
        self.get_logger().info(
            f"language ready: checkpoint {self.bundle.checkpoint.path} "
            f"({self.bundle.config.variant}), encoder {encoder.name_or_path}, gate "
            f"{dict(zip(self.labels, self.shape, strict=True))} on "
            f"{self.resolve_topic_name(rc.GATING_TOPIC)}"
        )

    def _param(self, name: str):
        return self.get_parameter(name).value

    # ---------------------------------------------------------------- input
    def _on_instruction_raw(self, raw: bytes) -> None:
        try:
            text = deserialize_message(raw, String).data
        except Exception:  # not UTF-8, or not a String at all
            self.refused += 1
            self.rlog.warn("instruction", f"malformed instruction message ({len(raw)} bytes) "
                           "is not a UTF-8 std_msgs/String; ignored")
            return
        with self._lock:
            self.received += 1
            self._pending = text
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
                self.rlog.error("internal", f"internal error serving "
                                f"{rc.clip_text(text, 40)}: {type(e).__name__}: {e}")
            finally:
                with self._lock:
                    self._busy = False

    # ---------------------------------------------------------------- serving
    def serve(self, text: str) -> bool:
        """Compute and publish the gate of ``text``; False (and a log line) if refused."""
        from findshape_language.text import InstructionTextError, normalize_instruction

        if len(text) > self.max_chars:
            return self._refuse(f"instruction of {len(text)} characters refused (at most "
                                f"{self.max_chars}): {rc.clip_text(text, 40)}")
        if "\ufffd" in text:  # what rclpy makes of bytes that are not UTF-8
            return self._refuse(f"instruction {rc.clip_text(text, 40)} is not valid UTF-8 "
                                "(it holds U+FFFD replacement characters)")
        try:
            normalize_instruction(text)
            gate = self.gater.condition(text)
        except (InstructionTextError, ValueError) as e:
            return self._refuse(f"cannot encode instruction {rc.clip_text(text, 60)}: {e}")
        gate = np.asarray(gate, dtype=np.float32)
        if gate.shape != self.shape or not np.isfinite(gate).all():
            return self._refuse(f"the gate of {rc.clip_text(text, 40)} is not finite or "
                                f"has shape {gate.shape} (expected {self.shape}); not served")
        msg = rc.gating_to_msg(gate, self.labels, instruction=text)
        self.pub.publish(msg)
        self.served += 1
        self.last_instruction, self.last_id = text, rc.instruction_id(text)
        self.rlog.info("served", f"gate {self.last_id} for {rc.clip_text(text, 60)} "
                       f"(mean {float(gate.mean()) if gate.size else math.nan:.3f})")
        return True

    def _refuse(self, message: str) -> bool:
        self.refused += 1
        self.rlog.warn("instruction", message + "; the last good gate stays published")
        return False

    def wait_idle(self, timeout: float = 10.0) -> bool:
        """True once no instruction is waiting to be encoded (for tests)."""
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
    return rc.run_node(LanguageNode, args)


if __name__ == "__main__":
    rc.init_node_process(main)
