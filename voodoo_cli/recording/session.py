"""A recorded session: which topic plays which role, its cameras, and its frames by stamp.

Roles are ``depth`` (ToF), ``left`` and ``right`` (stereo colour), their camera infos, the camera
poses (``tf_static``) and the ground truth. A topic named in the settings must exist; a topic left
at its default that is absent is replaced by the single topic of the right kind, where there is
exactly one (a depth or colour image by its encoding, a camera info by its image's frame id, a
``*tf_static`` transform topic, a transform topic whose children are joint names).

Frames follow ``recording-format.md``: the image stream of the highest rate drives them, and a
message of another stream joins a frame when its ``header.stamp`` lies within half a frame period.
"""

from __future__ import annotations

import dataclasses
from collections import deque
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterable, Iterator

import numpy as np

from voodoo_cli.errors import VoodooError, warn
from voodoo_cli.recording import images, messages
from voodoo_cli.recording.config import RecordingConfig
from voodoo_cli.recording.frames import CameraModel, ColorImage, DepthImage, Frame, Transform
from voodoo_cli.recording.bags import open_storage
from voodoo_cli.recording.reader import FileContents, RawMessage
from voodoo_cli.skeleton import JOINT_INDEX, JOINT_NAMES

IMAGE_ROLES = ("depth", "left", "right")
#: image role -> (config field of its topic, config field of its camera info, camera name)
_IMAGE_FIELDS = {
    "depth": ("depth_topic", "depth_info_topic", "tof"),
    "left": ("left_topic", "left_info_topic", "left"),
    "right": ("right_topic", "right_info_topic", "right"),
}
SEQUENCE_METADATA = "voodoo.sequence"
#: First messages per image topic whose stamps give the frame period.
_HEAD_STAMPS = 16
#: At most this many /tf_static messages are gathered when opening (later ones still apply).
_HEAD_STATIC = 64


@dataclass(frozen=True)
class TopicInfo:
    """One topic of the session: its type, message count and rate (Hz).

    The rate of an image topic is its sensor's: one over the median step of its first stamps;
    that of any other topic is its mean over the session, ``(count - 1) / duration``.
    """

    name: str
    type: str
    count: int
    rate: float


@dataclass(frozen=True)
class ImageFormat:
    """The first image of a topic: encoding, size (pixels) and camera frame id."""

    encoding: str
    width: int
    height: int
    frame_id: str


def _stamp_ns(message: Any, log_time_ns: int) -> int:
    """``header.stamp``, or the receive time where a recorder left the stamp unset (zero)."""
    stamp = messages.header_stamp_ns(message)
    return stamp if stamp else log_time_ns


def _tf_stamp_ns(message: Any, log_time_ns: int) -> int:
    stamp = messages.header_stamp_ns(message.transforms[0]) if message.transforms else 0
    return stamp if stamp else log_time_ns


def _json_stamp_ns(message: Any, log_time_ns: int) -> int:
    """A JSON message's ``stamp`` (seconds) where it carries one, else its log time."""
    stamp = message.get("stamp") if isinstance(message, dict) else None
    return messages.to_stamp_ns(float(stamp)) if isinstance(stamp, (int, float)) and stamp else log_time_ns


def world_poses(edges: dict[str, tuple[str, Transform]]) -> dict[str, Transform]:
    """``world <- frame`` for every frame that a chain of ``child -> (parent, parent <- child)``
    edges links to ``world``."""
    poses: dict[str, Transform] = {}

    def pose(frame: str, seen: frozenset[str]) -> Transform | None:
        if frame in poses:
            return poses[frame]
        parent, transform = edges[frame]
        if parent == "world":
            result = transform
        elif parent in edges and parent not in seen:
            above = pose(parent, seen | {frame})
            if above is None:
                return None
            result = Transform(above.rotation @ transform.rotation, above.apply(transform.translation))
        else:
            return None
        poses[frame] = result
        return result

    for frame in edges:
        pose(frame, frozenset({frame}))
    return poses


class Session:
    """A session opened for reading. Build with :meth:`open`."""

    path: Path
    files: list[Path]
    truncated: bool
    topics: list[TopicInfo]
    metadata: dict[str, dict[str, str]]
    sequence: dict[str, str]
    cameras: dict[str, CameraModel]
    static_transforms: dict[str, Transform]
    duration: float
    frame_period: float
    has_ground_truth: bool
    contents: list[FileContents]  #: what each file holds, in reading order
    roles: dict[str, str]  #: role -> topic, for the roles present
    camera_topics: dict[str, str]  #: camera name ("tof", "left", "right") -> camera info topic
    image_formats: dict[str, ImageFormat]  #: by image topic
    driver: str | None  #: the image role that drives the frames

    @classmethod
    def open(cls, path: Path, config: RecordingConfig | None = None) -> "Session":
        """Read what the session holds (summaries or a scan, then its first messages).

        Warns once where a file was cut; raises VoodooError for a missing path, a file that is not
        MCAP, or a topic named in the settings that the session does not have.
        """
        self = cls()
        self._config = config or RecordingConfig()
        self.path = Path(path)
        self._storage = open_storage(self.path)
        self.files = self._storage.files
        self.contents = self._storage.contents
        self.truncated = any(c.truncated for c in self.contents)
        for c in self.contents:
            if c.truncated:
                warn(
                    f"{c.path} was cut at byte {c.cut_at} of {c.size} (a recorder that was killed?): "
                    f"reading the {sum(c.counts.values())} messages before the cut"
                )
        self._gather_topics()
        self.metadata = {}
        for c in self.contents:
            for name, data in c.metadata:
                self.metadata.setdefault(name, {}).update(data)
        self.sequence = dict(self.metadata.get(SEQUENCE_METADATA, {}))
        self._read_head()
        self._rate_images()
        self._resolve_roles()
        self._gather_cameras()
        self.has_ground_truth = "ground_truth" in self.roles
        self.driver = max(
            (r for r in IMAGE_ROLES if r in self.roles),
            key=lambda r: (self._topic[self.roles[r]].rate, -IMAGE_ROLES.index(r)),
            default=None,
        )
        self.frame_period = self._period(self.roles[self.driver]) if self.driver else 0.0
        return self

    # --- opening --------------------------------------------------------------------------

    def _gather_topics(self) -> None:
        types: dict[str, str] = {}
        counts: dict[str, int] = {}
        for c in self.contents:
            for cid, channel in c.channels.items():
                types.setdefault(channel.topic, channel.type)
                counts[channel.topic] = counts.get(channel.topic, 0) + c.counts.get(cid, 0)
        starts = [c.start_ns for c in self.contents if c.start_ns is not None]
        ends = [c.end_ns for c in self.contents if c.end_ns is not None]
        span_ns = max(ends) - min(starts) if starts else 0
        self.duration = span_ns * 1e-9
        self.topics = [
            TopicInfo(name, types[name], n, (n - 1) / self.duration if self.duration and n > 1 else 0.0)
            for name, n in ((name, counts[name]) for name in types)
        ]
        self._topic = {t.name: t for t in self.topics}

    def _read_head(self) -> None:
        """First messages of every image, camera info and transform topic (for roles, cameras,
        camera poses and the frame period), stopping as soon as each has given what it must."""
        by_type: dict[str, list[str]] = {}
        for t in self.topics:
            if t.count:
                by_type.setdefault(t.type, []).append(t.name)
        image_topics = by_type.get(messages.IMAGE, [])
        static_names = [
            n for n in by_type.get(messages.TF_MESSAGE, [])
            if n == self._config.tf_static_topic or n.endswith("tf_static")
        ]
        need = {n: min(self._topic[n].count, _HEAD_STAMPS) for n in image_topics}
        firsts = by_type.get(messages.CAMERA_INFO, []) + by_type.get(messages.TF_MESSAGE, [])
        need.update({n: 1 for n in firsts})
        need.update({n: min(self._topic[n].count, _HEAD_STATIC) for n in static_names})
        self._head_stamps: dict[str, list[int]] = {n: [] for n in image_topics}
        self.image_formats = {}
        self._first: dict[str, Any] = {}
        self._static_edges: dict[str, dict[str, tuple[str, Transform]]] = {n: {} for n in static_names}
        remaining = {n: k for n, k in need.items() if k > 0}
        if not remaining:
            return
        for raw in self._storage.messages(remaining):
            if raw.topic not in remaining:
                continue
            msg = raw.message
            self._first.setdefault(raw.topic, msg)
            if raw.type == messages.IMAGE:
                self._head_stamps[raw.topic].append(_stamp_ns(msg, raw.log_time_ns))
                self.image_formats.setdefault(
                    raw.topic, ImageFormat(msg.encoding, int(msg.width), int(msg.height), msg.header.frame_id)
                )
            if raw.topic in self._static_edges:
                for parent, child, transform in messages.transforms(msg):
                    self._static_edges[raw.topic][child] = (parent, transform)
            remaining[raw.topic] -= 1
            if remaining[raw.topic] == 0:
                del remaining[raw.topic]
                if not remaining:
                    break

    def _rate_images(self) -> None:
        for topic in self._head_stamps:
            period = self._period(topic)
            if period > 0:
                self._topic[topic] = dataclasses.replace(self._topic[topic], rate=1.0 / period)
        self.topics = [self._topic[t.name] for t in self.topics]

    def _kind_matches(self, role: str, topic: str) -> bool:
        """Whether ``topic`` is of the kind a defaulted ``role`` may fall back to."""
        if role in IMAGE_ROLES:
            fmt = self.image_formats.get(topic)
            wanted = images.DEPTH_ENCODINGS if role == "depth" else images.COLOR_ENCODINGS
            return fmt is not None and fmt.encoding in wanted
        if role.endswith("_info"):
            image_topic = self.roles.get(role[: -len("_info")])
            first = self._first.get(topic)
            if image_topic is None or first is None:
                return False
            return first.header.frame_id == self.image_formats[image_topic].frame_id
        if role == "tf_static":
            return topic.endswith("tf_static")
        first = self._first.get(topic)  # ground truth: transforms whose children are joints
        children = {t.child_frame_id for t in first.transforms} if first is not None else set()
        return bool(children) and children <= set(JOINT_NAMES)

    def _resolve_roles(self) -> None:
        fields = {role: f for role, (f, _, _) in _IMAGE_FIELDS.items()}
        fields.update({f"{role}_info": f for role, (_, f, _) in _IMAGE_FIELDS.items()})
        fields.update({"tf_static": "tf_static_topic", "ground_truth": "ground_truth_topic"})
        wanted_type = {r: messages.IMAGE for r in IMAGE_ROLES}
        wanted_type.update({f"{r}_info": messages.CAMERA_INFO for r in IMAGE_ROLES})
        wanted_type.update({"tf_static": messages.TF_MESSAGE, "ground_truth": messages.TF_MESSAGE})
        defaults = RecordingConfig()
        self.roles = {}
        claimed = set()
        for role, name in fields.items():
            topic = getattr(self._config, name)
            if topic in self._topic:
                actual = self._topic[topic].type
                if actual != wanted_type[role]:
                    raise VoodooError(
                        f"topic {topic} (recording.{name}) is a {actual}, not a {wanted_type[role]}"
                    )
                if self._topic[topic].count:  # a topic without messages plays no role
                    self.roles[role] = topic
                claimed.add(topic)
            elif topic and topic != getattr(defaults, name):
                raise VoodooError(
                    f"topic {topic} (recording.{name}) is not in {self.path}; "
                    f"it has: {self.describe_topics()}"
                )
        for role, name in fields.items():  # defaults that are absent: the single topic of the kind
            if role in self.roles or not getattr(self._config, name):
                continue
            candidates = [
                t.name for t in self.topics
                if t.type == wanted_type[role] and t.count and t.name not in claimed
                and self._kind_matches(role, t.name)
            ]
            if len(candidates) == 1:
                self.roles[role] = candidates[0]
                claimed.add(candidates[0])
        external = self._config.external_topic  # JSON, any schema: taken by name only
        if external in self._topic:
            if self._topic[external].count:
                self.roles["external"] = external
        elif external and external != defaults.external_topic:
            raise VoodooError(
                f"topic {external} (recording.external_topic) is not in {self.path}; "
                f"it has: {self.describe_topics()}"
            )

    def _gather_cameras(self) -> None:
        self.cameras = {}
        self.camera_topics = {}
        for role, (_, _, camera) in _IMAGE_FIELDS.items():
            info_topic = self.roles.get(f"{role}_info")
            if info_topic is not None and info_topic in self._first:
                self.cameras[camera] = messages.camera_model(self._first[info_topic], info_topic)
                self.camera_topics[camera] = info_topic
        edges = self._static_edges.get(self.roles.get("tf_static", ""), {})
        self.static_transforms = world_poses(edges)

    def _period(self, topic: str) -> float:
        """The frame period (s): the median step between the first stamps of ``topic``."""
        stamps = np.asarray(self._head_stamps.get(topic, []), dtype=np.int64)
        steps = np.diff(np.sort(stamps))
        steps = steps[steps > 0]
        if len(steps):
            return float(np.median(steps)) * 1e-9
        count = self._topic[topic].count
        return self.duration / (count - 1) if count > 1 else 0.0

    # --- reading --------------------------------------------------------------------------

    def describe_topics(self) -> str:
        """All topics as ``name (type)``, for messages that must say what a session holds."""
        if not self.topics:
            return "no topics"
        return ", ".join(f"{t.name} ({t.type})" for t in self.topics)

    def _image_topics_or_fail(self) -> list[str]:
        present = [r for r in IMAGE_ROLES if r in self.roles]
        if not present:
            c = self._config
            raise VoodooError(
                f"{self.path} has no depth or stereo image topic to track (looked for "
                f"{c.depth_topic}, {c.left_topic}, {c.right_topic}); it has: {self.describe_topics()}"
            )
        for role in present:
            camera = _IMAGE_FIELDS[role][2]
            if camera not in self.cameras:
                looked = getattr(self._config, _IMAGE_FIELDS[role][1])
                raise VoodooError(
                    f"image topic {self.roles[role]} has no camera info (looked for {looked} and a "
                    f"camera info of frame {self.image_formats[self.roles[role]].frame_id}); "
                    f"it has: {self.describe_topics()}"
                )
        return present

    def _image(self, role: str, message: Any, stamp_ns: int) -> DepthImage | ColorImage:
        topic = self.roles[role]
        camera_name = _IMAGE_FIELDS[role][2]
        camera = self.cameras[camera_name]
        if (int(message.width), int(message.height)) != (camera.width, camera.height):
            raise VoodooError(
                f"camera info {self.camera_topics[camera_name]} is {camera.width}x{camera.height} but "
                f"the images on {topic} are {message.width}x{message.height}"
            )
        pixels = images.decode_pixels(message, topic)
        stamp = stamp_ns * 1e-9
        if role == "depth":
            metres = images.depth_metres(pixels, message.encoding, topic)
            return DepthImage(stamp, message.header.frame_id, metres, camera)
        return ColorImage(stamp, message.header.frame_id, images.rgb(pixels, message.encoding, topic), camera)

    def messages(self, topics: Iterable[str]) -> Iterator[RawMessage]:
        """The decoded messages of ``topics`` in file order, whatever the storage."""
        return self._storage.messages(topics)

    def frames(self, images: Iterable[str] | None = None, ground_truth: bool = True,
               external: bool = True) -> Iterator[Frame]:
        """The frames of the session in order, streaming (memory independent of its length).

        ``images``: the image roles (``depth``, ``left``, ``right``) the frames carry (None: all);
        the messages of the others are not read, except the driving stream's, whose stamps make
        the frames (its pixels are then not decoded). ``ground_truth`` / ``external`` False: the
        frames come without them (their messages are not read). The frames, their stamps and
        what joins them are the same whatever is left out.

        Raises VoodooError where there is no depth or stereo image topic (naming the topics the
        session has), an image topic without camera info, a calibration whose size differs from
        its images', or an unknown encoding. The first two are raised by this call itself, before
        any frame is read.
        """
        wanted = set(IMAGE_ROLES if images is None else images)
        extra = [r for r, keep in (("ground_truth", ground_truth), ("external", external)) if keep]
        return self._frames(self._image_topics_or_fail(), wanted, extra)

    def _frames(self, present: list[str], wanted: set[str], extra_roles: list[str]) -> Iterator[Frame]:
        driver = self.driver
        extra = [r for r in extra_roles if r in self.roles]
        others = [r for r in present if r != driver and r in wanted] + extra
        decode_driver = driver in wanted
        half_ns = int(round(self.frame_period * 1e9 / 2))
        limit = max(1, self._config.max_pending_frames)
        role_of = {self.roles[r]: r for r in [driver] + others}
        static_topic = self.roles.get("tf_static")
        static_edges: dict[str, tuple[str, Transform]] = dict(self._static_edges.get(static_topic or "", {}))
        poses = dict(self.static_transforms)
        pending: deque[tuple[int, Any]] = deque()
        queues: dict[str, deque[tuple[int, Any]]] = {r: deque() for r in others}
        latest: dict[str, int] = {}
        seen = {r: 0 for r in others}
        total = {r: self._topic[self.roles[r]].count for r in others}
        index = 0

        def ready(stamp: int) -> bool:
            # Each stream's stamps rise in file order: once one passes the window, or the stream
            # has given all its messages, nothing later can join this frame.
            return all(seen[r] >= total[r] or latest.get(r, stamp) > stamp + half_ns for r in others)

        def emit(stamp: int, message: Any) -> Frame:
            nonlocal index
            joined: dict[str, Any] = {}
            for role, queue in queues.items():
                while queue and queue[0][0] < stamp - half_ns:
                    queue.popleft()
                near = [(abs(s - stamp), s, m) for s, m in queue if abs(s - stamp) <= half_ns]
                if near:
                    _, s, m = min(near, key=lambda x: x[0])
                    joined[role] = (s, m)
            frame = Frame(index=index, stamp=stamp * 1e-9, world_from_camera=dict(poses), stamp_ns=stamp)
            if decode_driver:
                setattr(frame, driver, self._image(driver, message, stamp))
            for role, (s, m) in joined.items():
                if role == "ground_truth":
                    frame.ground_truth = m
                elif role == "external":
                    frame.external = [m]
                else:
                    setattr(frame, role, self._image(role, m, s))
            index += 1
            return frame

        topics = list(role_of) + ([static_topic] if static_topic else [])
        for raw in self._storage.messages(topics):
            if raw.topic == static_topic and raw.topic not in role_of:
                for parent, child, transform in messages.transforms(raw.message):
                    static_edges[child] = (parent, transform)
                poses = world_poses(static_edges)
                continue
            role = role_of[raw.topic]
            if role == "ground_truth":
                stamp = _tf_stamp_ns(raw.message, raw.log_time_ns)
                names, xyz = messages.translations_of(raw.message)
                item = (stamp, dict(zip(names, xyz)))
            elif role == "external":
                stamp = _json_stamp_ns(raw.message, raw.log_time_ns)
                item = (stamp, raw.message)
            else:
                stamp = _stamp_ns(raw.message, raw.log_time_ns)
                item = (stamp, raw.message)
            if role == driver:
                pending.append(item)
            else:
                queues[role].append(item)
                latest[role] = max(latest.get(role, stamp), stamp)
                seen[role] += 1
                if len(queues[role]) > limit:
                    queues[role].popleft()
            while pending and (ready(pending[0][0]) or len(pending) > limit):
                yield emit(*pending.popleft())
        while pending:
            yield emit(*pending.popleft())

    def ground_truth_arrays(self) -> tuple[np.ndarray, np.ndarray]:
        """The whole ground truth at once: stamps (G,) int64 nanoseconds and joint centres
        (G, 16, 3) metres in world in JOINT_NAMES order, NaN for a joint a message lacks.

        One pass over the session decoding only the ground-truth topic, translations only,
        through the file indexes where there are any; sorted by stamp.
        """
        if not self.has_ground_truth:
            return np.zeros(0, dtype=np.int64), np.zeros((0, len(JOINT_NAMES), 3))
        stamps: list[int] = []
        rows: list[np.ndarray] = []
        columns: dict[tuple[str, ...], tuple[np.ndarray, np.ndarray]] = {}
        for raw in self._storage.messages_unordered([self.roles["ground_truth"]]):
            names, xyz = messages.translations_of(raw.message)
            key = tuple(names)
            if key not in columns:  # the same joints in the same order, message after message
                keep = [i for i, n in enumerate(names) if n in JOINT_INDEX]
                columns[key] = (np.array(keep, dtype=np.int64), np.array([JOINT_INDEX[names[i]] for i in keep], dtype=np.int64))
            source, target = columns[key]
            row = np.full((len(JOINT_NAMES), 3), np.nan)
            row[target] = xyz[source]
            stamps.append(_tf_stamp_ns(raw.message, raw.log_time_ns))
            rows.append(row)
        order = np.argsort(np.array(stamps, dtype=np.int64), kind="stable")
        return np.array(stamps, dtype=np.int64)[order], np.array(rows).reshape(-1, len(JOINT_NAMES), 3)[order]

    def ground_truth(self) -> Iterator[tuple[float, dict[str, np.ndarray]]]:
        """``(stamp, {joint name: (3,) centre in world, metres})`` per ground-truth message."""
        stamps, joints = self.ground_truth_arrays()
        for stamp, row in zip(stamps, joints):
            yield int(stamp) * 1e-9, {n: row[j] for j, n in enumerate(JOINT_NAMES) if np.all(np.isfinite(row[j]))}
