"""The ROS 2 messages of a session: their schema texts, CDR coding and conversion to our types.

Schema texts are concatenated ``.msg`` definitions as rosbag2 stores them (dependent definitions
after lines of ``=`` and a ``MSG: pkg/Type`` header). Decoding is driven by the schema text of
each file (``mcap_ros2``), so a recorder's own variant of a message (for example a ROS 1 style
``CameraInfo`` spelling ``D K R P``) decodes by its own definition; the getters below accept both
spellings.
"""

from __future__ import annotations

import re
from typing import Any, Callable

import numpy as np
from mcap.records import Schema
from mcap_ros2._dynamic import generate_dynamic, serialize_dynamic
from scipy.spatial.transform import Rotation

from voodoo_cli.errors import VoodooError
from voodoo_cli.recording.frames import CameraModel, Transform

IMAGE = "sensor_msgs/msg/Image"
CAMERA_INFO = "sensor_msgs/msg/CameraInfo"
TF_MESSAGE = "tf2_msgs/msg/TFMessage"

_SEPARATOR = "=" * 80

_TIME = """int32 sec
uint32 nanosec
"""

_HEADER = """builtin_interfaces/Time stamp
string frame_id
"""


def _concatenate(main: str, *dependencies: tuple[str, str]) -> str:
    parts = [main]
    for name, text in dependencies:
        parts.append(f"{_SEPARATOR}\nMSG: {name}\n{text}")
    return "\n".join(parts)


SCHEMA_TEXTS: dict[str, str] = {
    IMAGE: _concatenate(
        """std_msgs/Header header
uint32 height
uint32 width
string encoding
uint8 is_bigendian
uint32 step
uint8[] data
""",
        ("std_msgs/Header", _HEADER),
        ("builtin_interfaces/Time", _TIME),
    ),
    CAMERA_INFO: _concatenate(
        """std_msgs/Header header
uint32 height
uint32 width
string distortion_model
float64[] d
float64[9] k
float64[9] r
float64[12] p
uint32 binning_x
uint32 binning_y
RegionOfInterest roi
""",
        ("std_msgs/Header", _HEADER),
        ("builtin_interfaces/Time", _TIME),
        (
            "sensor_msgs/RegionOfInterest",
            "uint32 x_offset\nuint32 y_offset\nuint32 height\nuint32 width\nbool do_rectify\n",
        ),
    ),
    TF_MESSAGE: _concatenate(
        "geometry_msgs/TransformStamped[] transforms\n",
        (
            "geometry_msgs/TransformStamped",
            "std_msgs/Header header\nstring child_frame_id\nTransform transform\n",
        ),
        ("std_msgs/Header", _HEADER),
        ("builtin_interfaces/Time", _TIME),
        ("geometry_msgs/Transform", "Vector3 translation\nQuaternion rotation\n"),
        ("geometry_msgs/Vector3", "float64 x\nfloat64 y\nfloat64 z\n"),
        ("geometry_msgs/Quaternion", "float64 x\nfloat64 y\nfloat64 z\nfloat64 w\n"),
    ),
}

Decoder = Callable[[bytes], Any]
Encoder = Callable[[Any], bytes]


_FIELD = re.compile(r"^(\s*[A-Za-z][\w/]*(?:\[[^\]]*\]|<=\d+)?\s+)([A-Z]\w*)(\s*(?:#.*)?|\s+[^=\s].*)$")


def _lower_case_field_names(text: str) -> str:
    """The schema text with ROS 1 style upper-case field names (``D K R P``) in lower case.

    The ROS 2 parser rejects such names; CDR is positional, so renaming keeps the layout.
    Constants (``uint8 DEBUG=10``) keep their upper-case names.
    """
    return "\n".join(_FIELD.sub(lambda m: m.group(1) + m.group(2).lower() + m.group(3), line)
                     for line in text.split("\n"))


def make_decoder(schema: Schema) -> Decoder:
    """The CDR decoder of one ``ros2msg`` schema; VoodooError where the schema cannot be read."""
    if schema.encoding != "ros2msg":
        raise VoodooError(
            f"type {schema.name} has schema encoding {schema.encoding!r}; voodoo reads ros2msg"
        )
    try:
        decoders = generate_dynamic(schema.name, _lower_case_field_names(schema.data.decode()))
    except Exception as exc:  # the schema parser raises plain exceptions of several kinds
        raise VoodooError(f"cannot parse the schema of {schema.name}: {exc}") from None
    if schema.name not in decoders:
        raise VoodooError(f"the schema text of {schema.name} does not define it")
    return decoders[schema.name]


def make_encoder(type_name: str) -> Encoder:
    """The CDR encoder of one of our message types from :data:`SCHEMA_TEXTS`."""
    return serialize_dynamic(type_name, SCHEMA_TEXTS[type_name])[type_name]


def field(message: Any, *names: str) -> Any:
    """The first of ``names`` that ``message`` has (ROS 2 lower-case before ROS 1 upper-case)."""
    for name in names:
        if hasattr(message, name):
            return getattr(message, name)
    raise VoodooError(f"message of type {type(message).__name__} has no field {names[0]}")


def to_stamp_ns(stamp: float) -> int:
    """Seconds to whole nanoseconds (the resolution of ``builtin_interfaces/Time``)."""
    return int(round(stamp * 1e9))


def stamp_dict(stamp_ns: int) -> dict[str, int]:
    sec, nanosec = divmod(stamp_ns, 1_000_000_000)
    return {"sec": sec, "nanosec": nanosec}


def header_stamp_ns(message: Any) -> int:
    """``header.stamp`` of a decoded message in nanoseconds.

    Reads ``sec``/``nanosec``, or the ROS 1 spelling ``secs``/``nsecs``."""
    stamp = message.header.stamp
    return int(field(stamp, "sec", "secs")) * 1_000_000_000 + int(field(stamp, "nanosec", "nsecs"))


def header_dict(stamp_ns: int, frame_id: str) -> dict[str, Any]:
    return {"stamp": stamp_dict(stamp_ns), "frame_id": frame_id}


# --- CameraInfo -------------------------------------------------------------------------------


def camera_info_dict(stamp_ns: int, camera: CameraModel) -> dict[str, Any]:
    return {
        "header": header_dict(stamp_ns, camera.frame_id),
        "height": camera.height,
        "width": camera.width,
        "distortion_model": camera.distortion_model,
        "d": [float(v) for v in np.asarray(camera.d, dtype=np.float64).ravel()],
        "k": [float(v) for v in np.asarray(camera.k, dtype=np.float64).ravel()],
        "r": [float(v) for v in np.asarray(camera.r, dtype=np.float64).ravel()],
        "p": [float(v) for v in np.asarray(camera.p, dtype=np.float64).ravel()],
        "binning_x": 0,
        "binning_y": 0,
        "roi": {"x_offset": 0, "y_offset": 0, "height": 0, "width": 0, "do_rectify": False},
    }


def camera_model(message: Any, topic: str) -> CameraModel:
    """A decoded ``CameraInfo`` (ROS 2 ``d k r p`` or ROS 1 ``D K R P``) as a CameraModel."""
    k = np.asarray(field(message, "k", "K"), dtype=np.float64)
    r = np.asarray(field(message, "r", "R"), dtype=np.float64)
    p = np.asarray(field(message, "p", "P"), dtype=np.float64)
    if k.size != 9 or r.size != 9 or p.size != 12:
        raise VoodooError(f"camera info on {topic} has k/r/p of sizes {k.size}/{r.size}/{p.size}, not 9/9/12")
    if not np.any(k):
        raise VoodooError(f"camera info on {topic} is not calibrated (k is all zero)")
    if not np.any(r):
        r = np.eye(3).ravel()  # an unset rectification means none
    if not np.any(p):
        # A camera without a rectified projection projects through its own intrinsics.
        p = np.hstack([k.reshape(3, 3), np.zeros((3, 1))]).ravel()
    return CameraModel(
        frame_id=message.header.frame_id,
        width=int(message.width),
        height=int(message.height),
        k=k.reshape(3, 3),
        d=np.asarray(field(message, "d", "D"), dtype=np.float64),
        r=r.reshape(3, 3),
        p=p.reshape(3, 4),
        distortion_model=message.distortion_model or "plumb_bob",
    )


# --- TFMessage --------------------------------------------------------------------------------


def transform_stamped_dict(stamp_ns: int, parent: str, child: str, transform: Transform) -> dict[str, Any]:
    x, y, z, w = Rotation.from_matrix(np.asarray(transform.rotation, dtype=np.float64)).as_quat()
    tx, ty, tz = (float(v) for v in np.asarray(transform.translation, dtype=np.float64))
    return {
        "header": header_dict(stamp_ns, parent),
        "child_frame_id": child,
        "transform": {
            "translation": {"x": tx, "y": ty, "z": tz},
            "rotation": {"x": float(x), "y": float(y), "z": float(z), "w": float(w)},
        },
    }


def transforms(message: Any) -> list[tuple[str, str, Transform]]:
    """A decoded ``TFMessage`` as (parent, child, parent <- child) triples."""
    out = []
    for stamped in message.transforms:
        t = stamped.transform
        q = np.array([t.rotation.x, t.rotation.y, t.rotation.z, t.rotation.w], dtype=np.float64)
        # An all-zero quaternion is a recorder's unset rotation: read it as identity.
        rotation = Rotation.from_quat(q).as_matrix() if np.any(q) else np.eye(3)
        translation = np.array([t.translation.x, t.translation.y, t.translation.z], dtype=np.float64)
        out.append((stamped.header.frame_id, stamped.child_frame_id, Transform(rotation, translation)))
    return out
