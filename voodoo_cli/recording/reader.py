"""Streaming MCAP reading: the files of a session, what each holds, and its messages in order.

A session here is one MCAP file or a rosbag2 folder (``metadata.yaml`` listing split files, read
in order as one session); other storages go through :mod:`voodoo_cli.recording.bags`, which
also decides which reader a session path takes. Files may be chunked or not, indexed or not, compressed with zstd or lz4
or not at all, and cut short by a recorder that was killed. Reading goes record by record
(``mcap.stream_reader.StreamReader``), so memory holds one chunk at a time whatever the length
of the recording. What a file holds comes from its summary section where it has one (fast) and
from a scan of its records otherwise.
"""

from __future__ import annotations

import json
import re
import struct
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Iterable, Iterator

import yaml
from mcap.exceptions import McapError
from mcap.reader import SeekingReader
from mcap.records import Channel, Chunk, Message, Metadata, Schema
from mcap.stream_reader import StreamReader, breakup_chunk

from voodoo_cli.errors import VoodooError
from voodoo_cli.recording.messages import Decoder, make_decoder

MAGIC = b"\x89MCAP0\r\n"
_COMPRESSIONS = ("", "zstd", "lz4")


class _Cut(Exception):
    """The file ended inside a record: everything before ``offset`` is whole."""

    def __init__(self, offset: int) -> None:
        super().__init__(offset)
        self.offset = offset


class _WholeReads:
    """A file whose ``read(n)`` gives exactly ``n`` bytes or raises :class:`_Cut`.

    ``StreamReader`` accepts short reads at the end of a file silently (a cut message would
    come out with a short payload); this turns every cut into one clear event. ``record_start``
    is the offset of the record being read, which is where a cut file is whole up to.
    """

    def __init__(self, file: IO[bytes]) -> None:
        self._file = file
        self.offset = 0
        self.record_start = 0

    def read(self, n: int) -> bytes:
        data = self._file.read(n)
        if len(data) < n:
            raise _Cut(self.record_start)
        self.offset += n
        return data


@dataclass
class TopicChannel:
    """One channel of one file."""

    topic: str
    type: str  #: schema name, e.g. ``sensor_msgs/msg/Image``
    message_encoding: str
    schema: Schema | None


@dataclass
class FileContents:
    """What one MCAP file holds. Times are MCAP ``log_time`` in nanoseconds."""

    path: Path
    size: int
    indexed: bool  #: read from the summary section (else from a scan)
    chunked: bool
    compressions: set[str]  #: chunk compressions seen ("" = uncompressed)
    channels: dict[int, TopicChannel]
    counts: dict[int, int]  #: messages by channel id
    start_ns: int | None
    end_ns: int | None
    metadata: list[tuple[str, dict[str, str]]]
    cut_at: int | None = None  #: byte offset up to which a cut file is whole; None if whole
    #: "mcap", or what rosbags reads (voodoo_cli.recording.bags): "sqlite3", "compressed mcap", "ros1"
    storage: str = "mcap"

    @property
    def truncated(self) -> bool:
        return self.cut_at is not None


def session_files(path: Path) -> list[Path]:
    """The MCAP files of a session, in reading order: the file itself, or a bag folder's splits.

    A folder's ``metadata.yaml`` lists them (``relative_file_paths``); without one, its
    ``*.mcap`` files are taken in the order of their split number (``name_N.mcap``).
    """
    path = Path(path)
    if not path.exists():
        raise VoodooError(f"session not found: {path}")
    if path.is_file():
        return [path]
    metadata = path / "metadata.yaml"
    if metadata.is_file():
        try:
            info = yaml.safe_load(metadata.read_text())["rosbag2_bagfile_information"]
            names = [str(n) for n in info["relative_file_paths"]]
        except (yaml.YAMLError, KeyError, TypeError) as exc:
            raise VoodooError(f"{metadata} is not a rosbag2 metadata file ({exc})") from None
        files = [path / name for name in names]
        missing = [f.name for f in files if not f.is_file()]
        if missing:
            raise VoodooError(f"{metadata} lists files that are not in {path}: {', '.join(missing)}")
    else:

        def split_number(p: Path) -> tuple[int, str]:
            m = re.search(r"_(\d+)$", p.stem)
            return (int(m.group(1)) if m else -1, p.name)

        files = sorted(path.glob("*.mcap"), key=split_number)
    if not files:
        raise VoodooError(f"{path} is a folder without MCAP files or a rosbag2 metadata.yaml")
    return files


def _check_magic(path: Path, file: IO[bytes]) -> None:
    head = file.read(len(MAGIC))
    if head != MAGIC:
        raise VoodooError(f"{path} is not an MCAP file (it does not start with the MCAP magic)")


def _records(path: Path, file: IO[bytes], on_cut: list[int]) -> Iterator:
    """The records of an open MCAP file after its magic, chunks broken up; stops at a cut.

    A cut appends the offset up to which the file is whole to ``on_cut``.
    """
    whole = _WholeReads(file)
    whole.offset = whole.record_start = len(MAGIC)
    records = StreamReader(whole, skip_magic=True, emit_chunks=True).records
    try:
        while True:
            try:
                whole.record_start = whole.offset
                record = next(records)
            except StopIteration:
                return
            if isinstance(record, Chunk):
                if record.compression not in _COMPRESSIONS:
                    raise VoodooError(
                        f"{path} has a chunk compressed with {record.compression!r} at byte "
                        f"{whole.record_start}; voodoo reads {', '.join(c or 'none' for c in _COMPRESSIONS)}"
                    )
                try:
                    # The CRC catches damage that still decompresses (or was never compressed).
                    inner = breakup_chunk(record, validate_crc=True)
                except Exception as exc:  # decompressors raise their own error types
                    raise VoodooError(
                        f"{path} is damaged: the chunk at byte {whole.record_start} cannot be "
                        f"read ({type(exc).__name__}: {exc})"
                    ) from None
                yield record
                yield from inner
            else:
                yield record
    except _Cut as cut:
        on_cut.append(cut.offset)
    except (McapError, ValueError, struct.error) as exc:
        raise VoodooError(f"{path} is damaged near byte {whole.offset}: {exc}") from None


def _from_summary(path: Path, file: IO[bytes], size: int) -> FileContents | None:
    """What the summary section says, or None where there is no usable one."""
    file.seek(size - len(MAGIC))
    if file.read(len(MAGIC)) != MAGIC:
        return None
    try:
        file.seek(0)
        reader = SeekingReader(file)
        summary = reader.get_summary()
        if summary is None or summary.statistics is None:
            return None
        stats = summary.statistics
        if stats.metadata_count > len(summary.metadata_indexes):
            return None
        if stats.channel_count > len(summary.channels):
            return None
        metadata = [(m.name, dict(m.metadata)) for m in reader.iter_metadata()]
    except (McapError, ValueError, struct.error, EOFError, OSError):
        return None
    channels = {
        cid: TopicChannel(
            ch.topic,
            summary.schemas[ch.schema_id].name if ch.schema_id in summary.schemas else "",
            ch.message_encoding,
            summary.schemas.get(ch.schema_id),
        )
        for cid, ch in summary.channels.items()
    }
    has_messages = stats.message_count > 0
    return FileContents(
        path=path,
        size=size,
        indexed=True,
        chunked=stats.chunk_count > 0,
        compressions={c.compression for c in summary.chunk_indexes},
        channels=channels,
        counts={cid: stats.channel_message_counts.get(cid, 0) for cid in channels},
        start_ns=stats.message_start_time if has_messages else None,
        end_ns=stats.message_end_time if has_messages else None,
        metadata=metadata,
    )


def _by_scan(path: Path, file: IO[bytes], size: int) -> FileContents:
    file.seek(len(MAGIC))
    schemas: dict[int, Schema] = {}
    channels: dict[int, TopicChannel] = {}
    counts: dict[int, int] = {}
    metadata: list[tuple[str, dict[str, str]]] = []
    compressions: set[str] = set()
    chunked = False
    start = end = None
    cut: list[int] = []
    for record in _records(path, file, cut):
        if isinstance(record, Message):
            counts[record.channel_id] = counts.get(record.channel_id, 0) + 1
            t = record.log_time
            start = t if start is None or t < start else start
            end = t if end is None or t > end else end
        elif isinstance(record, Chunk):
            chunked = True
            compressions.add(record.compression)
        elif isinstance(record, Schema):
            schemas[record.id] = record
        elif isinstance(record, Channel):
            schema = schemas.get(record.schema_id)
            channels[record.id] = TopicChannel(
                record.topic, schema.name if schema else "", record.message_encoding, schema
            )
        elif isinstance(record, Metadata):
            metadata.append((record.name, dict(record.metadata)))
    return FileContents(
        path=path,
        size=size,
        indexed=False,
        chunked=chunked,
        compressions=compressions,
        channels=channels,
        counts={cid: counts.get(cid, 0) for cid in channels},
        start_ns=start,
        end_ns=end,
        metadata=metadata,
        cut_at=cut[0] if cut else None,
    )


def file_contents(path: Path) -> FileContents:
    """What one MCAP file holds, from its summary where usable, else by a scan."""
    with open(path, "rb") as file:
        _check_magic(path, file)
        size = path.stat().st_size
        return _from_summary(path, file, size) or _by_scan(path, file, size)


@dataclass
class RawMessage:
    """One message of a wanted topic, decoded by the schema of its own file."""

    topic: str
    type: str
    log_time_ns: int
    message: object


@dataclass
class _FileDecoders:
    schemas: dict[int, Schema] = field(default_factory=dict)
    wanted: dict[int, tuple[str, str, Decoder]] = field(default_factory=dict)  #: by channel id


def read_messages(files: Iterable[Path], topics: Iterable[str]) -> Iterator[RawMessage]:
    """The messages of ``topics`` in file order across ``files``, decoded; stops at a cut.

    Messages of other topics are skipped undecoded. A cut file ends its stream quietly: the
    session says once that it was cut (see :class:`voodoo_cli.recording.session.Session`).
    """
    wanted_topics = set(topics)
    for path in files:
        state = _FileDecoders()
        with open(path, "rb") as file:
            _check_magic(path, file)
            for record in _records(path, file, []):
                if isinstance(record, Message):
                    entry = state.wanted.get(record.channel_id)
                    if entry is not None:
                        topic, type_name, decode = entry
                        yield RawMessage(topic, type_name, record.log_time, _decode(decode, record, topic))
                elif isinstance(record, Schema):
                    state.schemas[record.id] = record
                elif isinstance(record, Channel) and record.topic in wanted_topics:
                    schema = state.schemas.get(record.schema_id)
                    if schema is None:
                        raise VoodooError(f"{path}: topic {record.topic} has no schema to decode it by")
                    if record.message_encoding not in ("cdr", "json"):
                        raise VoodooError(
                            f"{path}: topic {record.topic} is encoded as {record.message_encoding!r}; "
                            "voodoo reads cdr and json"
                        )
                    decode = (_json_decode if record.message_encoding == "json"
                              else make_decoder(schema.name, schema.encoding, schema.data.decode()))
                    state.wanted[record.id] = (record.topic, schema.name, decode)


class McapStorage:
    """The MCAP files of a session, read by this module."""

    def __init__(self, files: list[Path]) -> None:
        self.files = files
        self.contents = [file_contents(f) for f in files]

    def messages(self, topics: Iterable[str]) -> Iterator[RawMessage]:
        return read_messages(self.files, topics)

    def messages_unordered(self, topics: Iterable[str]) -> Iterator[RawMessage]:
        """The messages of ``topics``, file by file in chunk order rather than record order:
        through the index of each whole indexed file (about twice as fast for a topic that
        is small beside the images, chunk CRCs still checked), streamed from the others."""
        wanted = set(topics)
        for path, contents in zip(self.files, self.contents):
            if not contents.indexed or contents.truncated:
                yield from read_messages([path], wanted)
                continue
            try:
                with open(path, "rb") as file:
                    reader = SeekingReader(file, validate_crcs=True)
                    for schema, channel, record in reader.iter_messages(topics=wanted, log_time_order=False):
                        if schema is None:
                            raise VoodooError(f"{path}: topic {channel.topic} has no schema to decode it by")
                        decode = (_json_decode if channel.message_encoding == "json"
                                  else make_decoder(schema.name, schema.encoding, schema.data.decode()))
                        yield RawMessage(channel.topic, schema.name, record.log_time, _decode(decode, record, channel.topic))
            except (McapError, ValueError, struct.error, EOFError) as exc:
                raise VoodooError(f"{path} is damaged: {exc}") from None


def _json_decode(data: bytes) -> object:
    """A JSON message (external inputs): the decoded object."""
    return json.loads(data)


def _decode(decode: Decoder, record: Message, topic: str) -> object:
    try:
        return decode(record.data)
    except Exception as exc:  # the CDR reader raises plain exceptions on short or bad data
        raise VoodooError(
            f"a message on {topic} (log time {record.log_time} ns) cannot be decoded: {exc}"
        ) from None
