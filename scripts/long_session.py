"""A long session from a short one, for memory measurements: the recording played forwards,
backwards, forwards ... (so the motion stays continuous), ``--copies`` times in all.

Run: ``.venv/bin/python scripts/long_session.py IN.mcap OUT.mcap --copies 10``. Every CDR
message whose type starts with a ``std_msgs/Header`` (images, camera info) gets its stamp
and log time moved; ``/tf_static`` is written once; other channels (ground truth as
``tf2_msgs/TFMessage``, JSON) are left out, since the tracker does not need them. The
session's metadata is copied. Writing the same input with ``--copies 1`` gives the short
session to compare with under the same rules.
"""

from __future__ import annotations

import argparse
import struct
from pathlib import Path

from mcap.reader import make_reader
from mcap.writer import Writer

HEADER_FIRST = ("sensor_msgs/msg/Image", "sensor_msgs/msg/CameraInfo",
                "sensor_msgs/msg/CompressedImage")


def restamped(data: bytes, stamp_ns: int) -> bytes:
    """A CDR message that starts with a Header (after the 4-byte encapsulation) at a new stamp."""
    sec, nanosec = divmod(stamp_ns, 1_000_000_000)
    little = data[1] == 1  # CDR_LE encapsulation
    return data[:4] + struct.pack("<iI" if little else ">iI", sec, nanosec) + data[12:]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("source", type=Path)
    parser.add_argument("target", type=Path)
    parser.add_argument("--copies", type=int, default=10)
    args = parser.parse_args()

    with open(args.source, "rb") as stream:
        reader = make_reader(stream)
        summary = reader.get_summary()
        metadata = list(reader.iter_metadata())
        messages = [(channel.id, message.log_time, message.data) for _, channel, message
                    in reader.iter_messages(log_time_order=True)]
    channels, schemas = summary.channels, summary.schemas
    kept = {cid for cid, ch in channels.items()
            if schemas[ch.schema_id].name in HEADER_FIRST or ch.topic == "/tf_static"}
    start = min(t for _, t, _ in messages)
    period = max(t for _, t, _ in messages) - start
    frame = min(b - a for a, b in zip(sorted({t for _, t, _ in messages}),
                                      sorted({t for _, t, _ in messages})[1:]))
    span = period + frame  # one copy; the next starts a frame period after the last

    with open(args.target, "wb") as stream:
        writer = Writer(stream)
        writer.start(profile="ros2", library="voodoo scripts/long_session.py")
        schema_ids = {sid: writer.register_schema(s.name, s.encoding, s.data)
                      for sid, s in schemas.items()}
        channel_ids = {cid: writer.register_channel(ch.topic, ch.message_encoding,
                                                    schema_ids[ch.schema_id], ch.metadata)
                       for cid, ch in channels.items() if cid in kept}
        for record in metadata:
            writer.add_metadata(record.name, record.metadata)
        static_written = set()
        for copy in range(args.copies):
            order = messages if copy % 2 == 0 else messages[::-1]
            for cid, log_time, data in order:
                if cid not in kept:
                    continue
                if channels[cid].topic == "/tf_static":
                    if cid not in static_written:
                        writer.add_message(channel_ids[cid], log_time, data, log_time)
                        static_written.add(cid)
                    continue
                offset = log_time - start if copy % 2 == 0 else period - (log_time - start)
                stamp = start + copy * span + offset
                writer.add_message(channel_ids[cid], stamp, restamped(data, stamp), stamp)
        writer.finish()
    print(f"wrote {args.target}: {args.copies} x {span / 1e9:.2f} s")


if __name__ == "__main__":
    main()
