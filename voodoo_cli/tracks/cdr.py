"""CDR (little endian, as ROS 2 writes it) of the messages tracks.mcap carries every frame.

The writer's hot path: a ``visualization_msgs/msg/MarkerArray`` of ten limb meshes holds about
1500 points a frame, which a generic serialiser builds as 1500 message objects. Here the mesh of
a limb is packed once (its points are constant in the limb frame) and a frame only adds poses,
colours and stamps. The layout follows the standard definitions of
:data:`voodoo_cli.recording.messages.TYPESTORE`; the tests check it byte for byte against
rosbags' own serialiser.

Alignment is relative to the start of the payload after the 4-byte encapsulation header: a
primitive of size n starts at a multiple of n; a sequence is a uint32 count and its elements.
"""

from __future__ import annotations

import struct
from functools import lru_cache
from typing import Iterable

import numpy as np

#: Encapsulation header of little-endian plain CDR.
CDR_LE = b"\x00\x01\x00\x00"

_U32 = struct.Struct("<I")
_I32 = struct.Struct("<i")
_TIME = struct.Struct("<iI")
_F64X3 = struct.Struct("<3d")
_F64X7 = struct.Struct("<7d")
_F32X4 = struct.Struct("<4f")

#: visualization_msgs/msg/Marker type and action values.
LINE_LIST, TRIANGLE_LIST = 5, 11
ADD, DELETEALL = 0, 3

_IDENTITY_POSE = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0)


class CdrBuffer:
    """A CDR payload being written (without its encapsulation header)."""

    def __init__(self) -> None:
        self.data = bytearray()

    def align(self, n: int) -> None:
        self.data += b"\x00" * (-len(self.data) % n)

    def u32(self, value: int) -> None:
        self.align(4)
        self.data += _U32.pack(value)

    def i32(self, value: int) -> None:
        self.align(4)
        self.data += _I32.pack(value)

    def u8(self, value: int) -> None:
        self.data.append(value)

    def time(self, stamp_ns: int) -> None:
        """builtin_interfaces/Time (int32 sec, uint32 nanosec) of integer nanoseconds."""
        self.align(4)
        self.data += _TIME.pack(*divmod(int(stamp_ns), 1_000_000_000))

    def string(self, text: str) -> None:
        self.data += b"\x00" * (-len(self.data) % 4)
        self.data += _string(text)

    def header(self, stamp_ns: int, frame_id: str) -> None:
        """std_msgs/Header."""
        self.time(stamp_ns)
        self.string(frame_id)

    def f64s(self, packer: struct.Struct, values: Iterable[float]) -> None:
        self.align(8)
        self.data += packer.pack(*values)

    def points(self, packed: bytes, count: int) -> None:
        """A geometry_msgs/Point[] of ``count`` points already packed as float64 x y z."""
        self.u32(count)
        if count:
            self.align(8)
            self.data += packed

    def message(self) -> bytes:
        return CDR_LE + bytes(self.data)


@lru_cache(maxsize=1024)
def _string(text: str) -> bytes:
    """A CDR string after its alignment: uint32 length with the NUL, the UTF-8 bytes, NUL
    (cached: frame names, keys and namespaces repeat every frame)."""
    raw = text.encode()
    return _U32.pack(len(raw) + 1) + raw + b"\x00"


def pack_points(points: np.ndarray) -> bytes:
    """(N, 3) metres as the float64 x y z run of a Point[] (little endian)."""
    return np.ascontiguousarray(points, dtype="<f8").tobytes()


def tf_message(stamp_ns: int, parent: str, children: list[str], quaternions: np.ndarray,
               translations: np.ndarray) -> bytes:
    """tf2_msgs/msg/TFMessage: one TransformStamped per child, quaternions (N, 4) x y z w,
    translations (N, 3) metres. (Written without :class:`CdrBuffer`'s calls per field: two
    such messages a frame took about as long as the rest of the writer.)"""
    q = np.asarray(quaternions, dtype=np.float64).reshape(-1, 4)
    t = np.asarray(translations, dtype=np.float64).reshape(-1, 3)
    values = np.concatenate([t, q], axis=1).astype("<f8").tobytes()  # 7 float64 a child
    header = _TIME.pack(*divmod(int(stamp_ns), 1_000_000_000)) + _string(parent)
    data = bytearray(_U32.pack(len(children)))
    for k, child in enumerate(children):
        data += b"\x00" * (-len(data) % 4)
        data += header
        data += b"\x00" * (-len(data) % 4)
        data += _string(child)
        data += b"\x00" * (-len(data) % 8)
        data += values[56 * k:56 * k + 56]
    return CDR_LE + bytes(data)


def _marker_tail() -> bytes:
    """What follows a marker's points, the same in every marker voodoo writes: no per-point
    colours, texture, text or mesh. It starts 4-aligned (after float64 points or a bare
    count) and holds only 4-aligned and single-byte fields, so it packs once."""
    tail = CdrBuffer()
    tail.u32(0)  # colors
    tail.string("")  # texture_resource
    tail.header(0, "")  # texture: sensor_msgs/CompressedImage, empty
    tail.string("")
    tail.u32(0)
    tail.u32(0)  # uv_coordinates
    tail.string("")  # text
    tail.string("")  # mesh_resource
    tail.string("")  # mesh_file: filename, data
    tail.u32(0)
    tail.u8(0)  # mesh_use_embedded_materials
    return bytes(tail.data)


_MARKER_TAIL = _marker_tail()
_MARKER_KIND = struct.Struct("<iii")
_LIFETIME_LOCKED = struct.Struct("<iIB")  # lifetime 0 (until replaced), not frame locked


def _marker(out: CdrBuffer, stamp_ns: int, frame_id: str, ns: str, marker_id: int, kind: int,
            action: int, pose: tuple, scale: tuple, rgba: tuple, points: bytes, count: int) -> None:
    """One visualization_msgs/msg/Marker."""
    out.header(stamp_ns, frame_id)
    out.string(ns)
    out.align(4)
    out.data += _MARKER_KIND.pack(marker_id, kind, action)
    out.align(8)
    out.data += _F64X7.pack(*pose)
    out.data += _F64X3.pack(*scale)  # 8-aligned after seven float64
    out.data += _F32X4.pack(*rgba)  # 4-aligned after float64
    out.data += _LIFETIME_LOCKED.pack(0, 0, 0)
    out.points(points, count)
    out.data += _MARKER_TAIL


class Marker:
    """What one marker of a frame shows: ``pose`` (x y z, qx qy qz qw) of its points' frame in
    ``world``, ``scale`` (a line list's x is its width, metres), ``rgba`` 0..1 and its points
    packed by :func:`pack_points`."""

    __slots__ = ("ns", "marker_id", "kind", "pose", "scale", "rgba", "points", "count")

    def __init__(self, ns: str, marker_id: int, kind: int, points: bytes, count: int, rgba,
                 pose=_IDENTITY_POSE, scale=(1.0, 1.0, 1.0)) -> None:
        self.ns, self.marker_id, self.kind = ns, marker_id, kind
        self.points, self.count = points, count
        self.rgba = tuple(float(c) for c in rgba)
        self.pose = tuple(float(v) for v in pose)
        self.scale = tuple(float(v) for v in scale)


def marker_array(stamp_ns: int, frame_id: str, markers: list[Marker]) -> bytes:
    """visualization_msgs/msg/MarkerArray: a DELETEALL marker (so nothing of an earlier frame
    stays behind), then ``markers`` added, all stamped ``stamp_ns`` in ``frame_id``."""
    out = CdrBuffer()
    out.u32(len(markers) + 1)
    _marker(out, stamp_ns, frame_id, "", 0, 0, DELETEALL, _IDENTITY_POSE, (1.0, 1.0, 1.0),
            (0.0, 0.0, 0.0, 0.0), b"", 0)
    for m in markers:
        _marker(out, stamp_ns, frame_id, m.ns, m.marker_id, m.kind, ADD, m.pose, m.scale, m.rgba,
                m.points, m.count)
    return out.message()


def diagnostic_array(stamp_ns: int, statuses: list[tuple[int, str, str, str, list[tuple[str, str]]]]) -> bytes:
    """diagnostic_msgs/msg/DiagnosticArray, header frame "": statuses as (level, name, message,
    hardware_id, [(key, value)]). (Written without :class:`CdrBuffer`'s calls per field, as
    :func:`tf_message`.)"""
    data = bytearray(_TIME.pack(*divmod(int(stamp_ns), 1_000_000_000)))
    data += _string("")
    data += b"\x00" * (-len(data) % 4)
    data += _U32.pack(len(statuses))
    for level, name, message, hardware_id, values in statuses:
        data.append(level)
        for text in (name, message, hardware_id):
            data += b"\x00" * (-len(data) % 4)
            data += _string(text)
        data += b"\x00" * (-len(data) % 4)
        data += _U32.pack(len(values))
        for key, value in values:
            data += b"\x00" * (-len(data) % 4)
            data += _string(key)
            data += b"\x00" * (-len(data) % 4)
            data += _string(value)
    return CDR_LE + bytes(data)
