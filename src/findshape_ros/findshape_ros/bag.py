"""Record a suite's topics to a rosbag2 bag without the ``ros2`` CLI, through ``rosbags``.

The bag is what ``ros2 bag record -s mcap`` writes on Jazzy: a folder with ``<name>.mcap``
and ``metadata.yaml`` (rosbag2 metadata version 9), one connection per topic carrying the
QoS its publishers offered. Messages are stored as received (CDR), stamped with the receive
time, in zstd-compressed MCAP chunks (``--no-compress``: plain).

    python -m findshape_ros.bag record out/bag --namespace /fleet     # until Ctrl-C
    python -m findshape_ros.bag info out/bag
    python -m findshape_ros.bag repair out/bag out/bag_fixed          # after a SIGKILL

In a program: add ``BagRecorder(path, topics)`` to an executor and call ``close()`` at the end.
A recorder closed by Ctrl-C or SIGTERM leaves a complete bag. A SIGKILL leaves the
``.mcap`` without its index and no ``metadata.yaml``: at most the last ``flush_period``
seconds of messages are lost, and ``repair`` rebuilds a readable bag from the rest.
"""

from __future__ import annotations

import argparse
import re
import time
from collections import Counter
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

from .runner import init_node_process, node_args, run_node
from .topics import DEFAULT_NAMESPACE, Qos, message_class, recorded

INFINITE_NS = 2**63 - 1
DEPTH = 1000  # the recorder's queue: as deep as the deepest writer, so nothing is dropped


def suite_topic_types(num_agents: int, depth: int = DEPTH) -> dict[str, tuple[str, QoSProfile]]:
    """Topic -> (type, the QoS to record it with) for a suite of ``num_agents``: the recorded
    topics of ``findshape_ros.topics``, each with its reliability and durability and a deep
    queue. The suite's topics are relative (resolved in the recorder's namespace);
    ``/clock`` and ``/diagnostics`` are absolute (every sim's clock and every node's
    diagnostics in the domain), so a bag opens in a viewer as a scene with its time and
    health."""
    return {name: (t.type, t.profile(depth)) for name, t in recorded(num_agents)}


def to_rosbags_qos(profile: QoSProfile):
    """An rclpy QoS profile (e.g. a publisher's offered one) as a ``rosbags`` Qos."""
    from rosbags.interfaces import (
        Qos,
        QosDurability,
        QosHistory,
        QosLiveliness,
        QosReliability,
        QosTime,
    )

    def dur(d) -> QosTime:
        ns = min(int(d.nanoseconds), INFINITE_NS)
        return QosTime(ns // 10**9, ns % 10**9)

    def enum(cls, value, default):
        try:
            return cls(int(value))
        except ValueError:
            return default

    return Qos(
        history=enum(QosHistory, profile.history, QosHistory.UNKNOWN),
        depth=int(profile.depth),
        reliability=enum(QosReliability, profile.reliability, QosReliability.UNKNOWN),
        durability=enum(QosDurability, profile.durability, QosDurability.UNKNOWN),
        deadline=dur(profile.deadline),
        lifespan=dur(profile.lifespan),
        liveliness=enum(QosLiveliness, profile.liveliness, QosLiveliness.UNKNOWN),
        liveliness_lease_duration=dur(profile.liveliness_lease_duration),
        avoid_ros_namespace_conventions=bool(profile.avoid_ros_namespace_conventions),
    )


def compatible_qos(offered: Iterable[QoSProfile], depth: int = DEPTH) -> QoSProfile:
    """A subscription QoS every offered profile can serve (what ``ros2 bag record`` picks)."""
    offered = list(offered)
    reliable = bool(offered) and all(p.reliability == ReliabilityPolicy.RELIABLE for p in offered)
    latched = bool(offered) and all(
        p.durability == DurabilityPolicy.TRANSIENT_LOCAL for p in offered
    )
    return Qos(reliable, latched, depth).profile()


class BagRecorder(Node):
    """Subscribes (raw) to the given topics, and with ``discover`` to every other topic under
    its namespace, and writes what arrives to a new bag at ``path``."""

    def __init__(
        self,
        path: str | Path,
        topics: Mapping[str, tuple[str, QoSProfile]] | None = None,
        discover: bool = True,
        flush_period: float = 1.0,
        compress: bool = True,
        node_name: str = "recorder",
        **kwargs: Any,
    ) -> None:
        super().__init__(node_name, **kwargs)
        from rosbags.rosbag2 import CompressionFormat, CompressionMode, StoragePlugin, Writer
        from rosbags.typesys import Stores, get_typestore

        self.path = Path(path)
        self.typestore = get_typestore(Stores.ROS2_JAZZY)
        self.writer = Writer(self.path, version=9, storage_plugin=StoragePlugin.MCAP)
        if compress:  # zstd MCAP chunks, like rosbag2's "zstd_fast": 35 MB of frames -> 0.4 MB
            self.writer.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
        self.writer.open()
        self.counts: Counter[str] = Counter()
        self._connections: dict[str, Any] = {}
        self._types: dict[str, str] = {}
        self._default_qos: dict[str, QoSProfile] = {}
        self._subs: dict[str, Any] = {}
        self._closed = False
        self._skipped: set[str] = set()
        for rel, (msgtype, qos) in (topics or {}).items():
            self._subscribe(self.resolve_topic_name(rel), msgtype, qos)
        if discover:
            self._discover()
            self.create_timer(0.5, self._discover)
        if flush_period > 0:
            self.create_timer(flush_period, self.flush)
        self._announced: set[str] = set()
        self._announce_timer = self.create_timer(0.1, self._announce)

    # ------------------------------------------------------------------ topics
    def _subscribe(self, topic: str, msgtype: str, qos: QoSProfile) -> None:
        if topic in self._subs or topic in self._skipped:
            return
        try:
            cls = message_class(msgtype)
            teach_types(self.typestore, msgtype)
        except (ImportError, AttributeError, ValueError, TypeError):
            self._skipped.add(topic)
            self.get_logger().warning(f"not recording {topic}: cannot import {msgtype}")
            return
        self._types[topic] = msgtype
        self._default_qos[topic] = qos
        self._subs[topic] = self.create_subscription(
            cls, topic, lambda raw, t=topic: self._on_message(t, raw), qos, raw=True
        )

    def _discover(self) -> None:
        ns = self.get_namespace().rstrip("/") + "/"
        for topic, types in self.get_topic_names_and_types():
            if topic in self._subs or not topic.startswith(ns) or len(types) != 1:
                continue
            if topic.endswith(("/rosout", "/parameter_events")) or "/_" in topic:
                continue  # hidden ones (an action's "_action/feedback") too, as ros2 bag does
            offered = [i.qos_profile for i in self.get_publishers_info_by_topic(topic)]
            if offered:
                self._subscribe(topic, types[0], compatible_qos(offered))

    def _announce(self) -> None:
        """Log each topic once its first publisher is matched: from then on nothing it
        publishes is missed."""
        for topic, sub in self._subs.items():
            if topic not in self._announced and sub.get_publisher_count() > 0:
                self._announced.add(topic)
                self.get_logger().info(
                    f"recording {topic} ({self._types[topic]}) from "
                    f"{sub.get_publisher_count()} publisher(s)"
                )

    def matched(self, topic: str) -> bool:
        """Whether the subscription to ``topic`` (fully qualified) has a matched publisher."""
        sub = self._subs.get(topic)
        return sub is not None and sub.get_publisher_count() > 0

    def recorded_topics(self) -> list[str]:
        return sorted(self._subs)

    def subscription(self, topic: str):
        return self._subs.get(topic)

    # ------------------------------------------------------------------ writing
    def _connection(self, topic: str):
        conn = self._connections.get(topic)
        if conn is None:
            offered = [i.qos_profile for i in self.get_publishers_info_by_topic(topic)]
            if not offered:  # the graph has not caught up yet: record what we asked for
                offered = [self._default_qos[topic]]
            conn = self.writer.add_connection(
                topic,
                self._types[topic],
                typestore=self.typestore,
                offered_qos_profiles=[to_rosbags_qos(q) for q in offered],
            )
            self._connections[topic] = conn
        return conn

    def _on_message(self, topic: str, raw: bytes) -> None:
        if self._closed:
            return
        self.writer.write(self._connection(topic), time.time_ns(), raw)
        self.counts[topic] += 1

    def flush(self) -> None:
        """Put the messages so far on disk (a finished MCAP chunk), so a SIGKILL loses at most
        what arrived since."""
        storage = self.writer.storage
        if self._closed or storage is None:
            return
        chunk = getattr(storage, "chunk", None)
        if chunk is not None and chunk.bio.tell() and hasattr(storage, "close_chunk"):
            storage.close_chunk()
        bio = getattr(storage, "bio", None)
        if bio is not None:
            bio.flush()

    def close(self) -> None:
        """Finish the bag (index, summary, metadata.yaml). Safe to call twice."""
        if self._closed:
            return
        self._closed = True
        for sub in self._subs.values():
            self.destroy_subscription(sub)
        self._subs.clear()
        self.writer.close()


# ---------------------------------------------------------------------- types
_MSG_NAMES = {"boolean": "bool", "octet": "byte", "float": "float32", "double": "float64"}


def teach_types(typestore: Any, msgtype: str) -> None:
    """Register ``msgtype`` and the types it holds with a rosbags typestore, from the
    message's rclpy class: the typestores rosbags ships know only ROS's own interfaces, not
    ``findshape_interfaces`` (FleetStatus). Raises ImportError, AttributeError or ValueError
    when the class cannot be imported."""
    from rosbags.typesys import get_types_from_msg

    found: dict[str, Any] = {}
    todo = [msgtype]
    while todo:
        name = todo.pop()
        if name in found or name in typestore.fielddefs:
            continue
        cls = message_class(name)
        lines = []
        for field, slot in zip(cls.get_fields_and_field_types(), cls.SLOT_TYPES, strict=True):
            text, nested = _msg_type(slot)
            lines.append(f"{text} {field}")
            todo += nested
        found.update(get_types_from_msg("\n".join(lines), name))
    typestore.register(found)


def _msg_type(slot: Any) -> tuple[str, list[str]]:
    """A rosidl_parser type -> (its .msg spelling, the message types it names)."""
    from rosidl_parser import definition as d

    if isinstance(slot, d.Array):
        inner, nested = _msg_type(slot.value_type)
        return f"{inner}[{slot.size}]", nested
    if isinstance(slot, d.BoundedSequence):
        inner, nested = _msg_type(slot.value_type)
        return f"{inner}[<={slot.maximum_size}]", nested
    if isinstance(slot, d.UnboundedSequence):
        inner, nested = _msg_type(slot.value_type)
        return f"{inner}[]", nested
    if isinstance(slot, d.NamespacedType):
        name = "/".join([*slot.namespaces, slot.name])
        return name, [name]
    if isinstance(slot, d.BoundedString):
        return f"string<={slot.maximum_size}", []
    if isinstance(slot, d.AbstractString):
        return "string", []
    return _MSG_NAMES.get(slot.typename, slot.typename), []


# ---------------------------------------------------------------------- reading
def read_bag(path: str | Path, topics: Iterable[str] | None = None):
    """Yield (topic, timestamp_ns, message) from a bag, messages deserialized by rosbags."""
    from rosbags.rosbag2 import Reader
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    typestore = get_typestore(Stores.ROS2_JAZZY)
    wanted = None if topics is None else set(topics)
    with Reader(path) as reader:
        conns = [c for c in reader.connections if wanted is None or c.topic in wanted]
        for c in conns:  # types the typestore lacks are described in the bag itself
            if c.msgtype not in typestore.fielddefs and c.msgdef.data:
                typestore.register(get_types_from_msg(c.msgdef.data, c.msgtype))
        for conn, ts, raw in reader.messages(connections=conns):
            yield conn.topic, ts, typestore.deserialize_cdr(raw, conn.msgtype)


def bag_info(path: str | Path) -> dict:
    """{topic: {"type", "count", "offered_qos"}} plus "_duration_s" from metadata.yaml."""
    from rosbags.rosbag2 import Reader

    with Reader(path) as reader:
        out: dict[str, Any] = {}
        for c in reader.connections:
            out[c.topic] = {
                "type": c.msgtype,
                "count": c.msgcount,
                "offered_qos": [
                    {
                        "reliability": q.reliability.name.lower(),
                        "durability": q.durability.name.lower(),
                    }
                    for q in c.ext.offered_qos_profiles
                ],
            }
        out["_duration_s"] = reader.duration / 1e9
        meta = (Path(path) / "metadata.yaml").read_text()
        found = re.search(r"^\s*version:\s*(\d+)", meta, re.M)
        out["_version"] = int(found.group(1)) if found else None
    return out


def repair(src: str | Path, dst: str | Path) -> dict[str, int]:
    """Rebuild a readable bag at ``dst`` from the ``.mcap`` a killed recorder left in ``src``
    (no index, no metadata.yaml). Returns messages recovered per topic."""
    from mcap.exceptions import McapError
    from mcap.records import Channel, Message, Schema
    from mcap.stream_reader import StreamReader
    from rosbags.rosbag2 import CompressionFormat, CompressionMode, StoragePlugin, Writer
    from rosbags.rosbag2.metadata import parse_qos
    from rosbags.typesys import Stores, get_typestore

    src = Path(src)
    files = sorted(src.glob("*.mcap")) if src.is_dir() else [src]
    if not files:
        raise FileNotFoundError(f"no .mcap file in {src}")
    typestore = get_typestore(Stores.ROS2_JAZZY)
    writer = Writer(Path(dst), version=9, storage_plugin=StoragePlugin.MCAP)
    writer.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
    writer.open()
    schemas: dict[int, Schema] = {}
    channels: dict[int, Any] = {}
    counts: Counter[str] = Counter()
    try:
        for file in files:
            with open(file, "rb") as f:
                try:
                    for record in StreamReader(f, skip_magic=False, emit_chunks=False).records:
                        if isinstance(record, Schema):
                            schemas[record.id] = record
                        elif isinstance(record, Channel):
                            schema = schemas.get(record.schema_id)
                            if schema is None:
                                continue
                            qos_text = record.metadata.get("offered_qos_profiles", "")
                            try:
                                qos = parse_qos(qos_text) if qos_text else []
                            except Exception:
                                qos = []
                            channels[record.id] = (
                                record.topic,
                                writer.add_connection(
                                    record.topic,
                                    schema.name,
                                    typestore=typestore,
                                    offered_qos_profiles=qos,
                                ),
                            )
                        elif isinstance(record, Message) and record.channel_id in channels:
                            topic, conn = channels[record.channel_id]
                            writer.write(conn, record.log_time, record.data)
                            counts[topic] += 1
                except (McapError, EOFError, ValueError, OSError):
                    pass  # the truncated tail: keep what came before
    finally:
        writer.close()
    return dict(counts)


# ---------------------------------------------------------------------- CLI
def _record_main(args: argparse.Namespace) -> int:
    def make() -> BagRecorder:
        topics = suite_topic_types(args.num_agents) if args.num_agents else None
        node = BagRecorder(
            args.path, topics, compress=not args.no_compress, namespace=args.namespace
        )
        node.get_logger().info(f"recording {args.namespace}/* to {args.path} (Ctrl-C to stop)")
        return node

    return run_node(make)  # rclpy reads --ros-args from sys.argv


def main(argv: list[str] | None = None) -> int:
    own = node_args() if argv is None else list(argv)
    parser = argparse.ArgumentParser(
        prog="python -m findshape_ros.bag",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    sub = parser.add_subparsers(dest="cmd", required=True)
    rec = sub.add_parser("record", help="record a suite's topics until Ctrl-C / SIGTERM")
    rec.add_argument("path", help="bag folder to create (must not exist)")
    rec.add_argument("--namespace", default=DEFAULT_NAMESPACE)
    rec.add_argument(
        "--num-agents",
        type=int,
        default=0,
        help="subscribe to the suite's topics for N agents at once (0: only "
        "discover topics as they appear)",
    )
    rec.add_argument(
        "--no-compress",
        action="store_true",
        help="store MCAP chunks uncompressed (default: zstd chunks)",
    )
    info = sub.add_parser("info", help="topics, counts and QoS of a bag")
    info.add_argument("path")
    fix = sub.add_parser("repair", help="rebuild a bag from a killed recorder's .mcap")
    fix.add_argument("src")
    fix.add_argument("dst")
    args = parser.parse_args(own)
    if args.cmd == "record":
        if Path(args.path).exists():
            parser.error(f"{args.path} exists already; a bag is always a new folder")
        return _record_main(args)
    if args.cmd == "info":
        meta = bag_info(args.path)
        print(
            f"{args.path}: rosbag2 version {meta.pop('_version')}, {meta.pop('_duration_s'):.2f} s"
        )
        for topic, t in sorted(meta.items()):
            qos = ", ".join(f"{q['reliability']}/{q['durability']}" for q in t["offered_qos"])
            print(f"  {topic:32s} {t['type']:32s} {t['count']:7d}  offered: {qos}")
        return 0
    counts = repair(args.src, args.dst)
    print(f"recovered {sum(counts.values())} messages into {args.dst}:")
    for topic, n in sorted(counts.items()):
        print(f"  {topic:32s} {n:7d}")
    return 0


if __name__ == "__main__":
    init_node_process(main, exit_grace_s=None)  # the bag must be closed whole
