"""The two messages of every step, as serialized little-endian CDR bytes (what Fast DDS
sends), written and read without rclpy's message objects.

An observation through ``obs_to_msg`` and rclpy's serializer costs ~75 us (a Python object
per dim); read with ``deserialize_message`` and ``from_multiarray`` ~0.2 ms. Both happen
once per agent per step, on each side. Here they cost a few microseconds. Each function
takes or gives exactly the layout ``ros_common`` documents; a reader returns None for
anything else, which then goes the generic way (that way also words the errors).
"""

from __future__ import annotations

import re
import struct

import numpy as np

from . import ros_common as rc

_CDR_LE = b"\x00\x01\x00\x00"  # encapsulation: CDR, little-endian
_U32 = struct.Struct("<I")
_U32X2 = struct.Struct("<II")
_OBS_LABELS = tuple(label.encode() for label in rc.OBS_LABELS)
_STAMP = re.compile(rb"stamp/(\d{1,12})/(\d{1,12})")


def _padding(pos: int) -> int:
    """Bytes from ``pos`` to the next u32's place (alignment counts from the payload, after
    the 4-byte encapsulation header)."""
    return (4 - pos) % 4


def obs_cdr(obs: np.ndarray, stamp: rc.Stamp) -> bytes:
    """``obs_to_msg(obs, stamp)`` serialized: rclpy reads it back as that message (its
    alignment padding is zeros, where Fast CDR leaves whatever was there)."""
    v, w, c = obs.shape
    out = bytearray(_CDR_LE)
    out += _U32.pack(4)
    n = v * w * c  # a dim's stride is the size of it and all inside it (ROS's rule)
    dims = ((f"{rc.STAMP_PREFIX}{stamp}".encode(), 1, n), (_OBS_LABELS[0], v, n),
            (_OBS_LABELS[1], w, w * c), (_OBS_LABELS[2], c, c))  # fmt: skip
    for label, size, stride in dims:
        out += _U32.pack(len(label) + 1)
        out += label
        out += b"\x00"
        out += bytes(_padding(len(out)))
        out += _U32X2.pack(size, stride)
    out += _U32X2.pack(0, n)  # data_offset, then the data's length
    out += np.ascontiguousarray(obs, dtype=np.uint8).tobytes()
    return bytes(out)


def parse_observation_cdr(raw: bytes, shape: tuple[int, int, int]):
    """(obs (V, V, C) uint8 read-only view, Stamp) from a serialized UInt8MultiArray with the
    layout ``obs_to_msg`` writes for ``shape``; None for anything else."""
    try:
        if raw[:4] != _CDR_LE or _U32.unpack_from(raw, 4)[0] != 4:
            return None
        pos, labels, sizes = 8, [], []
        for _ in range(4):
            n = _U32.unpack_from(raw, pos)[0]
            pos += 4
            if not 0 < n <= 64:
                return None
            labels.append(raw[pos : pos + n - 1])
            pos += n
            pos += _padding(pos)
            sizes.append(_U32X2.unpack_from(raw, pos)[0])
            pos += 8
        offset, count = _U32X2.unpack_from(raw, pos)
        pos += 8
        need = shape[0] * shape[1] * shape[2]
        if (
            tuple(labels[1:]) != _OBS_LABELS
            or sizes[0] != 1
            or tuple(sizes[1:]) != shape
            or offset != 0
            or count < need
            or pos + need > len(raw)
        ):
            return None
        m = _STAMP.fullmatch(labels[0])
        if m is None:
            return None
        obs = np.frombuffer(raw, np.uint8, need, pos).reshape(shape)
        return obs, rc.Stamp(int(m.group(1)), int(m.group(2)))
    except struct.error:
        return None


def string_cdr(text: str) -> bytes:
    """A serialized std_msgs/String."""
    data = text.encode()
    return _CDR_LE + _U32.pack(len(data) + 1) + data + b"\x00"


def cdr_string(raw: bytes) -> str | None:
    """The text of a serialized std_msgs/String in little-endian CDR; None for anything else
    (big-endian, a length that does not fit, no terminating NUL, not UTF-8)."""
    if raw[:4] != _CDR_LE or len(raw) < 9:
        return None
    n = _U32.unpack_from(raw, 4)[0]
    if n < 1 or 8 + n > len(raw) or raw[7 + n] != 0:
        return None
    try:
        return raw[8 : 7 + n].decode()
    except UnicodeDecodeError:
        return None
