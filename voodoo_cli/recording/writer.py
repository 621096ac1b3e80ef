"""Writing sessions in the layout of ``ros2 bag record -s mcap`` (``recording-format.md``).

Files are whole or absent: the writer fills a temporary file beside the target and renames it
only on a clean close. ``log_time`` (receive time) is written equal to ``header.stamp``. Every
channel carries rosbag2's ``offered_qos_profiles`` metadata: reliable, and transient-local for
the ``/tf_static`` topic (so ``ros2 bag play`` latches it), volatile for the others. A ``stamp``
is float seconds, or integer nanoseconds where it must be exact (not for external inputs,
whose JSON carries seconds).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
from mcap.writer import CompressionType, IndexType, Writer

from voodoo_cli import __version__
from voodoo_cli.atomic import TemporaryBeside, write_failed
from voodoo_cli.errors import VoodooError
from voodoo_cli.recording import images, messages
from voodoo_cli.recording.config import RecordingConfig
from voodoo_cli.recording.frames import CameraModel, Transform

#: Schema name of the JSON channel of external inputs.
EXTERNAL_SCHEMA = "voodoo.External"

_COMPRESSIONS = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4, "none": CompressionType.NONE}
_IDENTITY = np.eye(3)


class SessionWriter:
    """Writes one MCAP session file; use as a context manager."""

    def __init__(
        self,
        path: Path,
        config: RecordingConfig | None = None,
        *,
        compression: str = "zstd",  # "zstd" | "lz4" | "none"
        chunked: bool = True,
        indexed: bool = True,
    ) -> None:
        if compression not in _COMPRESSIONS:
            raise VoodooError(f"unknown compression {compression!r} (choose {', '.join(_COMPRESSIONS)})")
        self.path = Path(path)
        self.config = config or RecordingConfig()
        self._compression = _COMPRESSIONS[compression]
        self._chunked = chunked
        self._indexed = indexed
        self._temporary: TemporaryBeside | None = None
        self._file = None
        self._writer: Writer | None = None
        self._schemas: dict[str, int] = {}
        self._encoders: dict[str, messages.Encoder] = {}
        self._channels: dict[str, tuple[int, str]] = {}  #: topic -> (channel id, type)
        self._sequence: dict[str, int] = {}

    def __enter__(self) -> "SessionWriter":
        if not self.path.parent.is_dir():
            raise VoodooError(f"cannot write {self.path}: folder {self.path.parent} does not exist")
        self._temporary = TemporaryBeside(self.path)
        try:
            self._file = open(self._temporary.path, "wb")
        except OSError as exc:
            self._temporary.discard()
            raise write_failed(self.path, exc) from None
        self._writer = Writer(
            self._file,
            chunk_size=self.config.chunk_size_bytes,
            compression=self._compression,
            index_types=IndexType.ALL if self._indexed else IndexType.NONE,
            repeat_channels=self._indexed,
            repeat_schemas=self._indexed,
            use_chunking=self._chunked,
            use_statistics=self._indexed,
            use_summary_offsets=self._indexed,
        )
        self._writer.start(profile="ros2", library=f"voodoo {__version__}")
        return self

    def __exit__(self, *exc: Any) -> None:
        failed = exc[0] is not None
        try:
            if not failed:
                self._writer.finish()
        except BaseException:
            failed = True
            raise
        finally:
            self._file.close()
            if failed:
                self._temporary.discard()
        if not failed:
            self._temporary.commit()

    # --- records --------------------------------------------------------------------------

    def _write(self, topic: str, type_name: str, stamp_ns: int, message: dict[str, Any]) -> None:
        if self._writer is None:
            raise RuntimeError("SessionWriter used outside its with-block")
        if type_name not in self._schemas:
            self._schemas[type_name] = self._writer.register_schema(
                type_name, "ros2msg", messages.schema_text(type_name).encode()
            )
            self._encoders[type_name] = messages.make_encoder(type_name)
        if topic not in self._channels:
            latched = topic == self.config.tf_static_topic
            qos = {"offered_qos_profiles": messages.offered_qos_profiles(transient_local=latched)}
            channel = self._writer.register_channel(topic, "cdr", self._schemas[type_name], metadata=qos)
            self._channels[topic] = (channel, type_name)
        channel, existing = self._channels[topic]
        if existing != type_name:
            raise VoodooError(f"topic {topic} already carries {existing}, not {type_name}")
        sequence = self._sequence.get(topic, 0)
        self._sequence[topic] = sequence + 1
        self._writer.add_message(
            channel_id=channel,
            log_time=stamp_ns,
            data=self._encoders[type_name](message),
            publish_time=stamp_ns,
            sequence=sequence,
        )

    def write_external(self, stamp: float, message: dict[str, Any]) -> None:
        """One JSON message of external keypoints or markers (schema in
        ``voodoo_cli.frontends.external``) on ``external_topic``; its ``stamp`` is ``stamp``."""
        if self._writer is None:
            raise RuntimeError("SessionWriter used outside its with-block")
        topic = self.config.external_topic
        if topic not in self._channels:
            schema = self._writer.register_schema(EXTERNAL_SCHEMA, "jsonschema", b'{"type": "object"}')
            self._channels[topic] = (self._writer.register_channel(topic, "json", schema), EXTERNAL_SCHEMA)
        channel, _ = self._channels[topic]
        sequence = self._sequence.get(topic, 0)
        self._sequence[topic] = sequence + 1
        ns = messages.to_stamp_ns(stamp)
        data = json.dumps({**message, "stamp": stamp}).encode()
        self._writer.add_message(channel_id=channel, log_time=ns, data=data, publish_time=ns, sequence=sequence)

    def add_metadata(self, name: str, data: dict[str, str]) -> None:
        """An MCAP metadata record (write ``voodoo.sequence`` first, before the messages)."""
        bad = [k for k, v in data.items() if not isinstance(k, str) or not isinstance(v, str)]
        if bad:
            raise VoodooError(f"metadata {name}: values must be strings (key {bad[0]!r} is not)")
        self._writer.add_metadata(name, dict(data))

    def write_static_transforms(self, stamp: float | int, transforms: dict[str, Transform]) -> None:
        """/tf_static: parent "world", one TransformStamped per child frame id."""
        ns = messages.to_stamp_ns(stamp)
        stamped = [
            messages.transform_stamped_dict(ns, "world", child, transform)
            for child, transform in transforms.items()
        ]
        self._write(self.config.tf_static_topic, messages.TF_MESSAGE, ns, {"transforms": stamped})

    def write_camera_info(self, topic: str, stamp: float | int, camera: CameraModel) -> None:
        ns = messages.to_stamp_ns(stamp)
        self._write(topic, messages.CAMERA_INFO, ns, messages.camera_info_dict(ns, camera))

    def write_image(self, topic: str, stamp: float | int, frame_id: str, image: np.ndarray, encoding: str) -> None:
        """16UC1 (H,W) uint16 mm; 32FC1 (H,W) float32 m; rgb8/bgr8 (H,W,3) uint8; mono8 (H,W)."""
        ns = messages.to_stamp_ns(stamp)
        message = images.image_dict(messages.header_dict(ns, frame_id), image, encoding)
        self._write(topic, messages.IMAGE, ns, message)

    def write_ground_truth(self, stamp: float | int, joints: dict[str, np.ndarray]) -> None:
        """/ground_truth/tf: parent world, child = joint name, translation = centre, identity rotation."""
        ns = messages.to_stamp_ns(stamp)
        stamped = [
            messages.transform_stamped_dict(
                ns, "world", name, Transform(_IDENTITY, np.asarray(centre, dtype=np.float64))
            )
            for name, centre in joints.items()
        ]
        self._write(self.config.ground_truth_topic, messages.TF_MESSAGE, ns, {"transforms": stamped})
