"""Who sent an action: the publisher's GID of each message, and the sim's allow-list.

Jazzy's rclpy hands a subscription callback a message info without the publisher's GID
(only timestamps and sequence numbers), although rcl's ``rmw_message_info_t`` carries it.
``GidExecutor`` is a ``SingleThreadedExecutor`` that takes the subscriptions marked with
``want_publisher_gid(sub)`` through ``rcl_take_serialized_message`` (ctypes, into the
process's own librcl) and calls their callback as ``callback(raw_bytes, info)``, with
``info["publisher_gid"]`` the 16 GID bytes. Every other subscription is taken as rclpy does.
Where rclpy's own message info has a ``publisher_gid`` (later releases), that is used as it is.

``ActionSources`` maps such a GID to the node that owns the publisher, from
``node.get_publishers_info_by_topic`` (its ``endpoint_gid`` is the same GUID), and says
whether that node is allowed. Known GIDs are cached for good (a GID names one publisher for
its lifetime); an unknown one refreshes the topic's entries from the graph, at most every
``refresh_period`` seconds per topic.

Node names are not authenticated: without DDS-Security any participant can call itself
``policy``. The filter keeps hand-typed or stray actions out; it is no defence against an
attacker on the domain (docs/ros.md, "Security").
"""

from __future__ import annotations

import ctypes
import re
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass

from rclpy.exceptions import InvalidHandle
from rclpy.executors import SingleThreadedExecutor, await_or_execute

GID_SIZE = 16  # RMW_GID_STORAGE_SIZE on Jazzy
_RCL_RET_OK = 0
_RCL_RET_SUBSCRIPTION_TAKE_FAILED = 401
_WANTS_GID = "_findshape_wants_publisher_gid"
ANYONE = ("", "any", "*")
_NODE_NAME = re.compile(r"(/[A-Za-z_][A-Za-z0-9_]*)*/?[A-Za-z_][A-Za-z0-9_]*")


# ----------------------------------------------------------------------------- rcl, by ctypes
class _Allocator(ctypes.Structure):
    _fields_ = [
        ("allocate", ctypes.c_void_p),
        ("deallocate", ctypes.c_void_p),
        ("reallocate", ctypes.c_void_p),
        ("zero_allocate", ctypes.c_void_p),
        ("state", ctypes.c_void_p),
    ]


class _Uint8Array(ctypes.Structure):  # rcutils_uint8_array_t == rcl_serialized_message_t
    _fields_ = [
        ("buffer", ctypes.POINTER(ctypes.c_uint8)),
        ("buffer_length", ctypes.c_size_t),
        ("buffer_capacity", ctypes.c_size_t),
        ("allocator", _Allocator),
    ]


class _Gid(ctypes.Structure):
    _fields_ = [("implementation_identifier", ctypes.c_char_p), ("data", ctypes.c_uint8 * GID_SIZE)]


class _MessageInfo(ctypes.Structure):  # rmw_message_info_t
    _fields_ = [
        ("source_timestamp", ctypes.c_int64),
        ("received_timestamp", ctypes.c_int64),
        ("publication_sequence_number", ctypes.c_uint64),
        ("reception_sequence_number", ctypes.c_uint64),
        ("publisher_gid", _Gid),
        ("from_intra_process", ctypes.c_bool),
    ]


class _Rcl:
    """librcl and librcutils as this process already loaded them (rclpy links them)."""

    def __init__(self) -> None:
        self.rcl = ctypes.CDLL(_loaded_library("librcl.so"))
        self.rcutils = ctypes.CDLL(_loaded_library("librcutils.so"))
        self.rcutils.rcutils_get_default_allocator.restype = _Allocator
        self.rcutils.rcutils_get_default_allocator.argtypes = []
        self.rcutils.rcutils_uint8_array_init.argtypes = [
            ctypes.POINTER(_Uint8Array),
            ctypes.c_size_t,
            ctypes.POINTER(_Allocator),
        ]
        self.rcutils.rcutils_uint8_array_init.restype = ctypes.c_int
        self.rcl.rcl_take_serialized_message.argtypes = [
            ctypes.c_void_p,
            ctypes.POINTER(_Uint8Array),
            ctypes.POINTER(_MessageInfo),
            ctypes.c_void_p,
        ]
        self.rcl.rcl_take_serialized_message.restype = ctypes.c_int

    def new_buffer(self, capacity: int = 256) -> _Uint8Array:
        buf = _Uint8Array()
        alloc = self.rcutils.rcutils_get_default_allocator()
        if (
            self.rcutils.rcutils_uint8_array_init(ctypes.byref(buf), capacity, ctypes.byref(alloc))
            != _RCL_RET_OK
        ):
            raise MemoryError("rcutils_uint8_array_init failed")
        return buf


def _loaded_library(name: str) -> str:
    """The path of ``name`` (e.g. ``librcl.so``) mapped into this process, else ``name``."""
    try:
        with open("/proc/self/maps") as f:
            for line in f:
                path = line.rsplit(None, 1)[-1]
                if path.rsplit("/", 1)[-1] == name:
                    return path
    except OSError:
        pass
    return name


_rcl: _Rcl | None = None


def _lib() -> _Rcl:
    global _rcl
    if _rcl is None:
        _rcl = _Rcl()
    return _rcl


class _Taker:
    """One subscription's take: its buffer and message info, allocated once (rcl resizes
    the buffer as needed) and the call's arguments bound: 17-30 us a message against
    rclpy's own take's 11-16 us (a loaded 2-core machine)."""

    __slots__ = ("args", "buf", "gid_at", "info", "take")

    def __init__(self, sub) -> None:
        lib = _lib()
        self.buf = lib.new_buffer()
        self.info = _MessageInfo()
        self.take = lib.rcl.rcl_take_serialized_message
        self.args = (sub.handle.pointer, ctypes.byref(self.buf), ctypes.byref(self.info), None)
        self.gid_at = (
            ctypes.addressof(self.info) + _MessageInfo.publisher_gid.offset + _Gid.data.offset
        )


def take_with_gid(sub) -> tuple[bytes, dict] | None:
    """Take one message of ``sub`` (an rclpy Subscription) as CDR bytes, with a message
    info of ``publisher_gid`` (16 bytes) and the sequence numbers; None when there was
    none to take. Call it inside ``with sub.handle:``."""
    taker = getattr(sub, "_findshape_taker", None)
    if taker is None:
        taker = sub._findshape_taker = _Taker(sub)  # kept for the subscription's life
    ret = taker.take(*taker.args)
    if ret != _RCL_RET_OK:
        if ret == _RCL_RET_SUBSCRIPTION_TAKE_FAILED:
            return None
        raise RuntimeError(f"rcl_take_serialized_message failed ({ret}) on {sub.topic_name}")
    buf, info = taker.buf, taker.info
    return ctypes.string_at(buf.buffer, buf.buffer_length), {
        "publisher_gid": ctypes.string_at(taker.gid_at, GID_SIZE),
        "publication_sequence_number": info.publication_sequence_number,
        "reception_sequence_number": info.reception_sequence_number,
    }


def want_publisher_gid(sub) -> None:
    """Mark a raw subscription whose callback takes ``(raw, info)``: under ``GidExecutor``
    its ``info`` has ``publisher_gid``."""
    if not sub.raw:
        raise ValueError("want_publisher_gid: only for subscriptions made with raw=True")
    setattr(sub, _WANTS_GID, True)


class GidExecutor(SingleThreadedExecutor):
    """rclpy's single-threaded executor; marked subscriptions get the publisher's GID."""

    def _take_subscription(self, sub):
        if not getattr(sub, _WANTS_GID, False):
            return super()._take_subscription(sub)
        try:
            with sub.handle:
                taken = take_with_gid(sub)
        except InvalidHandle:  # destroyed meanwhile: nothing to do, as in rclpy
            return None
        if taken is None:
            return None

        async def _execute():
            await await_or_execute(sub.callback, *taken)

        return _execute


def gid_of(info) -> bytes | None:
    """The publisher GID in a message info (ours, or a later rclpy's), as bytes."""
    if not isinstance(info, dict):
        return None
    gid = info.get("publisher_gid")
    if gid is None:
        return None
    if isinstance(gid, dict):  # a later rclpy may give {"implementation_identifier", "data"}
        gid = gid.get("data")
    try:
        return bytes(gid)[:GID_SIZE]
    except (TypeError, ValueError):
        return None


# ----------------------------------------------------------------------------- the allow-list
def parse_allowed(spec: str) -> tuple[str, ...] | None:
    """``accept_actions_from``: '' / 'any' / '*' -> None (anyone); else node names,
    comma-separated, relative (``policy``: in the sim's namespace) or absolute
    (``/fleet/policy``)."""
    spec = spec.strip()
    if spec.lower() in ANYONE:
        return None
    names = tuple(n.strip() for n in spec.split(",") if n.strip())
    for n in names:
        if n.lower() in ANYONE:
            return None
        if not _NODE_NAME.fullmatch(n):
            raise ValueError(
                f"accept_actions_from: {n!r} is no node name (e.g. policy, "
                "/fleet/policy; '' or 'any' for anyone)"
            )
    return names


def _qualified(namespace: str, name: str) -> str:
    return f"{namespace.rstrip('/')}/{name}" if namespace else f"/{name}"


@dataclass(frozen=True)
class Source:
    node: str  # fully qualified node name, e.g. /fleet/policy
    allowed: bool


class ActionSources:
    """Which node published a message, and whether the sim takes actions from it."""

    UNKNOWN_NODE = "_NODE_NAME_UNKNOWN_"

    def __init__(
        self,
        node,
        allowed: Iterable[str],
        refresh_period: float = 0.05,
        clock: Callable[[], float] = time.monotonic,
        max_known: int = 10_000,
    ) -> None:
        self.node = node
        ns = node.get_namespace()
        self.allowed = frozenset(n if n.startswith("/") else _qualified(ns, n) for n in allowed)
        self.refresh_period = float(refresh_period)
        self.clock = clock
        self.max_known = max_known
        self.known: dict[bytes, Source] = {}
        self._refreshed: dict[str, float] = {}
        self.refreshes = 0

    def describe(self) -> str:
        return ", ".join(sorted(self.allowed))

    def lookup(self, topic: str, gid: bytes) -> Source | None:
        """The source of ``gid`` on ``topic`` (fully qualified), or None while the graph does
        not name its node yet."""
        source = self.known.get(gid)
        if source is None and self._may_refresh(topic):
            self.refresh(topic)
            source = self.known.get(gid)
        return source

    def _may_refresh(self, topic: str) -> bool:
        now = self.clock()
        last = self._refreshed.get(topic)
        if last is not None and now - last < self.refresh_period:
            return False
        self._refreshed[topic] = now
        return True

    def refresh(self, topic: str) -> None:
        self.refreshes += 1
        if len(self.known) > self.max_known:  # GIDs of long-gone publishers; start over
            self.known.clear()
        for info in self.node.get_publishers_info_by_topic(topic):
            if info.node_name == self.UNKNOWN_NODE or not info.node_name:
                continue  # a participant whose node info has not arrived (or no ROS node)
            gid = bytes(info.endpoint_gid)[:GID_SIZE]
            name = _qualified(info.node_namespace, info.node_name)
            self.known[gid] = Source(name, name in self.allowed)
