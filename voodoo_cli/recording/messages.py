"""The ROS 2 messages of a session: their definitions, CDR coding and conversion to our types.

CDR coding goes through the ``rosbags`` type system (public API: ``get_types_from_msg``,
``Typestore.deserialize_cdr`` / ``serialize_cdr``). Reading is driven by the schema text of each
file (concatenated ``.msg`` definitions as rosbag2 stores them, dependencies after lines of
``=`` and a ``MSG: pkg/Type`` header), so a recorder's own variant of a message (for example a
ROS 1 style ``CameraInfo`` spelling ``D K R P``) decodes by its own definition; the getters below
accept both spellings. A schema that leaves out a dependency, or a storage that keeps no
definitions at all (sqlite3 bags before Iron), falls back on the standard definitions of
:data:`TYPESTORE`.

Writing uses the standard definitions of :data:`TYPESTORE`; the schema texts embedded in the
files voodoo writes are generated from them (:func:`schema_text`).
"""

from __future__ import annotations

from functools import lru_cache
from typing import Any, Callable

import numpy as np
from rosbags.interfaces import Nodetype
from rosbags.typesys import Stores, TypesysError, get_types_from_idl, get_types_from_msg, get_typestore
from scipy.spatial.transform import Rotation

from voodoo_cli.errors import VoodooError
from voodoo_cli.recording.frames import CameraModel, Transform

IMAGE = "sensor_msgs/msg/Image"
CAMERA_INFO = "sensor_msgs/msg/CameraInfo"
TF_MESSAGE = "tf2_msgs/msg/TFMessage"

#: The standard message definitions voodoo writes. Humble's: the oldest maintained LTS, and the
#: types voodoo writes are the same in every later distribution.
TYPESTORE = get_typestore(Stores.ROS2_HUMBLE)

Decoder = Callable[[bytes], Any]
Encoder = Callable[[Any], bytes]


def schema_text(type_name: str) -> str:
    """The ``ros2msg`` schema text of a standard type, as rosbag2 embeds it in its files."""
    return TYPESTORE.generate_msgdef(type_name, ros_version=2)[0]


@lru_cache(maxsize=1)
def _ros1_typestore():
    """ROS 1 definitions for the types a ROS 1 bag leaves undefined (it rarely does); loaded
    on first use, which only a ROS 1 bag makes."""
    return get_typestore(Stores.ROS1_NOETIC)


_IDL_SECTION = "=" * 80 + "\nIDL: "


def _types_of(type_name: str, text: str, idl: bool):
    """The definitions in a schema text: ``.msg`` (``ros2msg``) or IDL sections (``ros2idl``:
    each after a line of ``=`` and ``IDL: pkg/msg/Type``, or one bare IDL text)."""
    if not idl:
        return get_types_from_msg(text, type_name)
    if not text.startswith(_IDL_SECTION):
        return get_types_from_idl(text)
    types = {}
    for section in text.split("=" * 80 + "\n")[1:]:
        types.update(get_types_from_idl(section.split("\n", 1)[1]))
    return types


def _store_of(type_name: str, text: str, standard, idl: bool = False):
    """A type store that compiles ``type_name`` by its definition ``text`` (empty: the
    ``standard`` store's own), adding any dependency the text leaves out from ``standard`` (a
    recorder may take some as known)."""
    if not text.strip():
        if type_name not in standard.fielddefs:
            raise VoodooError(f"type {type_name} comes without a definition and is not a standard type")
        return standard
    store = get_typestore(Stores.EMPTY)
    try:
        store.register(_types_of(type_name, text, idl))
    except (TypesysError, ValueError, IndexError) as exc:  # the parsers' errors on bad definitions
        raise VoodooError(f"cannot parse the schema of {type_name}: {exc}") from None
    if type_name not in store.fielddefs:
        raise VoodooError(f"the schema text of {type_name} does not define it")
    for _ in range(64):  # more missing dependencies than any message has: give up
        try:
            store.get_msgdef(type_name)
            return store
        except KeyError as missing:
            name = missing.args[0]
            if name not in standard.fielddefs:
                raise VoodooError(f"the schema of {type_name} uses {name}, which it does not define") from None
            store.register({name: standard.fielddefs[name]})
    raise VoodooError(f"the schema of {type_name} cannot be completed")


@lru_cache(maxsize=64)
def _decoder_of(type_name: str, text: str, idl: bool) -> Decoder:
    store = _store_of(type_name, text, TYPESTORE, idl)
    return lambda data: store.deserialize_cdr(data, type_name)


def make_decoder(type_name: str, encoding: str, text: str) -> Decoder:
    """The CDR decoder of a type by its ``ros2msg`` or ``ros2idl`` definition ``text`` (empty:
    the standard definition); VoodooError where the definition cannot be read."""
    if encoding not in ("ros2msg", "ros2idl"):
        raise VoodooError(f"type {type_name} has schema encoding {encoding!r}; voodoo reads ros2msg and ros2idl")
    return _decoder_of(type_name, text, encoding == "ros2idl")


@lru_cache(maxsize=64)
def make_ros1_decoder(type_name: str, text: str) -> Decoder:
    """The decoder of a ROS 1 message (ROS 1 serialisation) by its ``.msg`` definition ``text``
    as a ROS 1 bag stores it; ``type_name`` in the ROS 2 spelling ``pkg/msg/Type``."""
    store = _store_of(type_name, text, _ros1_typestore())
    return lambda data: store.deserialize_ros1(data, type_name)


def _converter(type_name: str) -> Callable[[Any], Any]:
    """dict (nested dicts, lists, arrays) -> the message object of a standard type."""
    cls = TYPESTORE.types[type_name]
    fields = []
    for name, (kind, detail) in TYPESTORE.fielddefs[type_name][1]:
        if kind == Nodetype.NAME:  # a nested message
            fields.append((name, _converter(detail)))
        elif kind in (Nodetype.ARRAY, Nodetype.SEQUENCE):
            (inner_kind, inner), _ = detail
            if inner_kind == Nodetype.NAME:
                convert = _converter(inner)
                fields.append((name, lambda v, c=convert: [c(x) for x in v]))
            elif inner[0] == "string":
                fields.append((name, list))
            else:
                dtype = np.dtype(_NUMPY.get(inner[0], inner[0]))
                fields.append((name, lambda v, d=dtype: np.frombuffer(v, d) if isinstance(v, bytes)
                               else np.asarray(v, dtype=d)))
        else:
            fields.append((name, None))

    def convert(value: dict[str, Any]) -> Any:
        return cls(**{name: (value[name] if f is None else f(value[name])) for name, f in fields})

    return convert


_NUMPY = {"byte": "uint8", "char": "uint8", "bool": "bool", "octet": "uint8"}


def make_encoder(type_name: str) -> Encoder:
    """The CDR encoder of a standard message type: a dict of its fields -> bytes."""
    convert = _converter(type_name)
    return lambda message: bytes(TYPESTORE.serialize_cdr(convert(message), type_name))


#: rmw QoS policy values as rosbag2 stores them (``rmw_qos_*_policy_e``).
_RELIABLE, _TRANSIENT_LOCAL, _VOLATILE = 1, 1, 2
_HISTORY_UNKNOWN, _LIVELINESS_AUTOMATIC = 3, 1


def offered_qos_profiles(transient_local: bool) -> str:
    """The ``offered_qos_profiles`` channel metadata rosbag2 writes for one reliable publisher:
    durability transient-local for a latched topic such as ``/tf_static`` (a replay then gives
    it to late subscribers), else volatile. YAML with numeric policies, the form every
    rosbag2 release since Foxy reads."""
    durability = _TRANSIENT_LOCAL if transient_local else _VOLATILE
    return (
        f"- history: {_HISTORY_UNKNOWN}\n  depth: 0\n  reliability: {_RELIABLE}\n"
        f"  durability: {durability}\n  deadline:\n    sec: 0\n    nsec: 0\n"
        f"  lifespan:\n    sec: 0\n    nsec: 0\n  liveliness: {_LIVELINESS_AUTOMATIC}\n"
        "  liveliness_lease_duration:\n    sec: 0\n    nsec: 0\n"
        "  avoid_ros_namespace_conventions: false"
    )


def field(message: Any, *names: str) -> Any:
    """The first of ``names`` that ``message`` has (ROS 2 lower-case before ROS 1 upper-case)."""
    for name in names:
        if hasattr(message, name):
            return getattr(message, name)
    raise VoodooError(f"message of type {type(message).__name__} has no field {names[0]}")


def to_stamp_ns(stamp: float | int) -> int:
    """A stamp in whole nanoseconds (the resolution of ``builtin_interfaces/Time``): an integer
    is taken as nanoseconds already, a float as seconds (rounded; float seconds cannot hold
    every nanosecond of an epoch stamp)."""
    if isinstance(stamp, (int, np.integer)):
        return int(stamp)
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
    stamped = message.transforms
    if not stamped:
        return []
    q = np.array([[t.transform.rotation.x, t.transform.rotation.y, t.transform.rotation.z,
                   t.transform.rotation.w] for t in stamped], dtype=np.float64)
    unset = ~np.any(q, axis=1)
    # An all-zero quaternion is a recorder's unset rotation: read it as identity.
    q[unset] = (0.0, 0.0, 0.0, 1.0)
    rotations = Rotation.from_quat(q).as_matrix()
    _, translations = translations_of(message)
    return [(t.header.frame_id, t.child_frame_id, Transform(r, p))
            for t, r, p in zip(stamped, rotations, translations)]


def translations_of(message: Any) -> tuple[list[str], np.ndarray]:
    """A decoded ``TFMessage``'s child frame ids and translations (N, 3) metres, without the
    rotations (what ground truth needs, and cheap)."""
    stamped = message.transforms
    xyz = np.array([(t.transform.translation.x, t.transform.translation.y, t.transform.translation.z)
                    for t in stamped], dtype=np.float64).reshape(-1, 3)
    return [t.child_frame_id for t in stamped], xyz
