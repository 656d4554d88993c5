"""A fast reader of ``sensor_msgs/msg/JointState`` in ROS 2's CDR encoding.

cyclonedds' Python deserializer takes ~50-250 us per JointState (pure Python, per field);
at 1 kHz, on two topics, that alone is a large share of a core. This reads the same bytes
with ``struct`` in a few microseconds, and keeps the last name list
when its bytes repeat (a driver sends the same names every time).

The encoding (XCDR1, plain CDR, what rmw_cyclonedds and rmw_fastrtps put on the wire for
this type): a 4-byte encapsulation header (0x0000 big endian, 0x0001 little endian), then,
aligned from the end of the header: ``int32 sec, uint32 nanosec``; ``frame_id`` as uint32
length (NUL included) and bytes; ``name`` as uint32 count, then per string: align 4,
uint32 length, bytes; ``position``, ``velocity``, ``effort`` each as align 4, uint32 count,
then, when count > 0, align 8 and count float64. Anything else (another encapsulation, a
truncated message) returns None, and the caller falls back to cyclonedds' deserializer.
tests/test_live_cli.py checks it against cyclonedds' and rosbags' serializers.
"""

from __future__ import annotations

import functools
import struct

__all__ = ["FastJointState", "JointStateReader", "JointStateWriter"]


class _Stamp:
    __slots__ = ("nanosec", "sec")

    def __init__(self, sec: int, nanosec: int):
        self.sec, self.nanosec = sec, nanosec


class _Header:
    __slots__ = ("frame_id", "stamp")

    def __init__(self, stamp: _Stamp, frame_id: str):
        self.stamp, self.frame_id = stamp, frame_id


class FastJointState:
    """A JointState as the log reader's pairing reads it: ``header.stamp.sec`` /
    ``.nanosec``, ``name``, ``position`` / ``velocity`` / ``effort`` (tuples of floats)."""

    __slots__ = ("effort", "header", "name", "position", "sample_info", "velocity")

    def __init__(self, header, name, position, velocity, effort):
        self.header, self.name = header, name
        self.position, self.velocity, self.effort = position, velocity, effort
        self.sample_info = None


@functools.lru_cache(maxsize=64)
def _doubles(order: str, count: int) -> struct.Struct:
    return struct.Struct(f"{order}{count}d")


class JointStateReader:
    """Reads CDR JointState bytes; remembers the last name list (bytes and tuple)."""

    def __init__(self):
        self._names_raw = b""
        self._names: tuple[str, ...] = ()

    def read(self, data: bytes) -> FastJointState | None:
        """The message, or None when the bytes are not plain CDR of a JointState."""
        try:
            return self._read(memoryview(data))
        except (struct.error, ValueError, IndexError, UnicodeDecodeError):
            return None

    def _read(self, buf: memoryview) -> FastJointState | None:
        if len(buf) < 4 or buf[0] != 0 or buf[1] not in (0, 1):
            return None
        little = buf[1] == 1
        e = "<" if little else ">"
        u32 = struct.Struct(e + "I")
        p = buf[4:]
        sec, nanosec = struct.unpack_from(e + "iI", p, 0)
        n = u32.unpack_from(p, 8)[0]
        frame_id = bytes(p[12:12 + n - 1]).decode() if n else ""
        off = 12 + n
        off += -off % 4
        start, known = off, len(self._names_raw)
        if known and p[start:start + known] == self._names_raw:
            off += known  # the same names as the last message (the usual case)
        else:
            count = u32.unpack_from(p, off)[0]
            off += 4
            names = []
            for _ in range(count):
                off += -off % 4
                ln = u32.unpack_from(p, off)[0]
                names.append(bytes(p[off + 4:off + 4 + ln - 1]).decode())
                off += 4 + ln
            self._names_raw, self._names = bytes(p[start:off]), tuple(names)
        arrays = []
        for _ in range(3):
            off += -off % 4
            count = u32.unpack_from(p, off)[0]
            off += 4
            if count:
                off += -off % 8
            arrays.append(_doubles(e, count).unpack_from(p, off) if count else ())
            off += 8 * count
        return FastJointState(_Header(_Stamp(sec, nanosec), frame_id), self._names, *arrays)


def _string(s: str, off: int) -> tuple[bytes, int]:
    """A CDR string at payload offset ``off`` (aligned to 4 first): (bytes, new offset)."""
    raw = s.encode() + b"\0"
    pad = -off % 4
    out = b"\0" * pad + struct.pack("<I", len(raw)) + raw
    return out, off + len(out)


class JointStateWriter:
    """Writes JointState as little-endian plain CDR (the bytes cyclonedds' serializer
    makes, padded to 4 as its writer pads them), ~10x faster; the frame id and name block
    are made once per distinct (frame id, names)."""

    def __init__(self):
        self._key: tuple | None = None
        self._prefix = b""  # frame id and names, from payload offset 8
        self._end = 0  # payload offset after them

    def encode(self, sec: int, nanosec: int, frame_id: str, names, position=(), velocity=(),
               effort=()) -> bytes:
        key = (frame_id, tuple(names))
        if key != self._key:
            parts, off = [], 8
            b, off = _string(frame_id, off)
            parts.append(b)
            pad = -off % 4
            parts.append(b"\0" * pad + struct.pack("<I", len(key[1])))
            off += pad + 4
            for n in key[1]:
                b, off = _string(n, off)
                parts.append(b)
            self._key, self._prefix, self._end = key, b"".join(parts), off
        out = [b"\x00\x01\x00\x00", struct.pack("<iI", sec, nanosec), self._prefix]
        off = self._end
        for values in (position, velocity, effort):
            count = len(values)
            pad = -off % 4
            out.append(b"\0" * pad + struct.pack("<I", count))
            off += pad + 4
            if count:
                pad = -off % 8
                out.append(b"\0" * pad + _doubles("<", count).pack(*values))
                off += pad + 8 * count
        data = b"".join(out)
        return data + b"\0" * (-len(data) % 4)
