"""Bags in the storages the MCAP reader does not read, through ``rosbags``: rosbag2 bags in
sqlite3 storage (the default of ROS 2 before Iron) or compressed by rosbag2, and ROS 1 bags.

They give the same :class:`~voodoo_cli.recording.reader.FileContents` and
:class:`~voodoo_cli.recording.reader.RawMessage` stream as MCAP files, so frames are assembled
the same way. Messages are decoded by the definitions the bag stores (ROS 1 bags always store
them; sqlite3 bags from Iron on), else by the standard ROS 2 definitions. ROS 1 type names
(``sensor_msgs/Image``) come in their ROS 2 spelling (``sensor_msgs/msg/Image``), as rosbags
names them; a ROS 1 ``Header`` keeps its ``seq``, which nothing here reads.

MCAP files stay with the MCAP reader: it streams a chunk at a time, reads files cut short by a
killed recorder, checks chunk CRCs and reads unindexed files, where rosbags needs whole files.
"""

from __future__ import annotations

from pathlib import Path
from typing import Iterable, Iterator

import yaml
from rosbags.interfaces import MessageDefinitionFormat
from rosbags.rosbag1 import Reader as Ros1Reader
from rosbags.rosbag1 import ReaderError as Ros1Error
from rosbags.rosbag2 import Reader as Ros2Reader
from rosbags.rosbag2 import ReaderError as Ros2Error

from voodoo_cli.errors import VoodooError
from voodoo_cli.recording.messages import make_decoder, make_ros1_decoder
from voodoo_cli.recording.reader import MAGIC, FileContents, McapStorage, RawMessage, TopicChannel, session_files

ROS1_MAGIC = b"#ROSBAG V2.0\n"
SQLITE_MAGIC = b"SQLite format 3\x00"
#: What helps where a storage cannot be read.
CONVERT_ROS2 = "ros2 bag convert -i BAG -o out.yaml (out.yaml: output_bags: [{uri: converted, storage_id: mcap}])"
CONVERT_ROS1 = "rosbags-convert --src BAG.bag --dst converted"

_BAG_ERRORS = (Ros1Error, Ros2Error, OSError, KeyError, ValueError)


class BagStorage:
    """A rosbag2 folder (``metadata.yaml`` and its sqlite3 or compressed files) or a ROS 1
    ``.bag`` file, opened for reading through rosbags."""

    def __init__(self, path: Path, storage: str) -> None:
        self.path = Path(path)
        self.storage = storage  #: "sqlite3", "mcap" (rosbag2-compressed) or "ros1"
        self.ros1 = storage == "ros1"
        try:
            with self._reader() as reader:
                self._connections = list(reader.connections)
                count = sum(c.msgcount for c in self._connections)
                start, end = (reader.start_time, reader.end_time) if count else (None, None)
                compression = "" if self.ros1 else (reader.compression_format or "")
        except _BAG_ERRORS as exc:
            raise self._unreadable(exc) from None
        files = [self.path] if self.path.is_file() else sorted(p for p in self.path.iterdir() if p.name != "metadata.yaml")
        self.files = files
        self.contents = [FileContents(
            path=self.path,
            size=sum(f.stat().st_size for f in files),
            indexed=True,
            chunked=False,
            compressions={compression},
            channels={c.id: TopicChannel(c.topic, c.msgtype, "ros1" if self.ros1 else "cdr", None)
                      for c in self._connections},
            counts={c.id: c.msgcount for c in self._connections},
            start_ns=start,
            end_ns=end,
            metadata=[],
            # MCAP that rosbags reads is a bag rosbag2 compressed (file or message mode)
            storage="compressed mcap" if storage == "mcap" else storage,
        )]

    def _reader(self):
        return Ros1Reader(self.path) if self.ros1 else Ros2Reader(self.path)

    def _unreadable(self, exc: Exception) -> VoodooError:
        helps = CONVERT_ROS1 if self.ros1 else CONVERT_ROS2
        kind = "ROS 1 bag" if self.ros1 else f"rosbag2 bag ({self.storage} storage)"
        return VoodooError(f"{self.path} is a {kind} that cannot be read ({exc}); converting it to MCAP "
                           f"may help: {helps}")

    def messages(self, topics: Iterable[str]) -> Iterator[RawMessage]:
        """The messages of ``topics`` in the bag's time order, decoded."""
        topics = set(topics)
        wanted = [c for c in self._connections if c.topic in topics]
        if not wanted:
            return
        decoders = {}
        for c in wanted:
            text = "" if c.msgdef.format == MessageDefinitionFormat.NONE else c.msgdef.data
            idl = c.msgdef.format == MessageDefinitionFormat.IDL
            decoders[c.id] = (make_ros1_decoder(c.msgtype, text) if self.ros1
                              else make_decoder(c.msgtype, "ros2idl" if idl else "ros2msg", text))
        try:
            with self._reader() as reader:
                for connection, timestamp, data in reader.messages(connections=wanted):
                    try:
                        message = decoders[connection.id](data)
                    except Exception as exc:  # the deserialisers raise several kinds on bad data
                        raise VoodooError(f"a message on {connection.topic} (log time {timestamp} ns) "
                                          f"cannot be decoded: {exc}") from None
                    yield RawMessage(connection.topic, connection.msgtype, timestamp, message)
        except _BAG_ERRORS as exc:
            raise self._unreadable(exc) from None


    messages_unordered = messages


def sniff(path: Path) -> str | None:
    """``"ros1"`` or ``"sqlite3"`` by a file's first bytes, None for anything else."""
    with open(path, "rb") as f:
        head = f.read(max(len(ROS1_MAGIC), len(SQLITE_MAGIC)))
    if head.startswith(ROS1_MAGIC):
        return "ros1"
    if head.startswith(SQLITE_MAGIC):
        return "sqlite3"
    return None


def _bag_information(folder: Path) -> dict:
    try:
        return yaml.safe_load((folder / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    except (yaml.YAMLError, KeyError, TypeError, OSError) as exc:
        raise VoodooError(f"{folder / 'metadata.yaml'} is not a rosbag2 metadata file ({exc})") from None


def _without_metadata(path: Path) -> VoodooError:
    return VoodooError(
        f"{path} is a rosbag2 sqlite3 file without the metadata.yaml of its bag folder: give voodoo "
        f"the bag folder, or write the metadata with: ros2 bag reindex FOLDER -s sqlite3"
    )


def open_storage(path: Path) -> McapStorage | BagStorage:
    """The storage of a session path: MCAP files (a file, or a rosbag2 folder of uncompressed
    MCAP splits) for the MCAP reader, other rosbag2 folders and ROS 1 bags for rosbags.

    VoodooError, naming the storage and a conversion that helps, for what neither reads.
    """
    path = Path(path)
    if not path.exists():
        raise VoodooError(f"session not found: {path}")
    if path.is_file():
        kind = sniff(path)
        if kind == "ros1":
            return BagStorage(path, "ros1")
        if kind == "sqlite3":
            if (path.parent / "metadata.yaml").is_file():
                return BagStorage(path.parent, "sqlite3")
            raise _without_metadata(path)
        with open(path, "rb") as f:
            if f.read(len(MAGIC)) != MAGIC:
                raise VoodooError(f"{path} is not an MCAP file, a rosbag2 bag or a ROS 1 bag "
                                  "(it starts with none of their magic bytes)")
        return McapStorage([path])
    if (path / "metadata.yaml").is_file():
        info = _bag_information(path)
        names = [str(n) for n in (info.get("relative_file_paths") or [])]
        # without a storage identifier, the files' suffix tells
        storage = str(info.get("storage_identifier") or
                      ("sqlite3" if any(n.endswith(".db3") for n in names) else "mcap"))
        compressed = str(info.get("compression_mode", "") or "").lower() not in ("", "none")
        if storage == "mcap" and not compressed:
            return McapStorage(session_files(path))
        if storage in ("mcap", "sqlite3"):
            return BagStorage(path, storage)
        raise VoodooError(f"{path} is a rosbag2 bag in {storage!r} storage, which voodoo does not read "
                          f"(it reads mcap and sqlite3); convert it: {CONVERT_ROS2}")
    if not any(path.glob("*.mcap")) and any(path.glob("*.db3")):
        raise _without_metadata(next(path.glob("*.db3")))
    return McapStorage(session_files(path))
