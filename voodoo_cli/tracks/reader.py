"""Reading tracks back: tracks.mcap or tracks.csv as a :class:`~voodoo_cli.evaluation.scoring.Track`.

Both files written by :class:`~voodoo_cli.tracks.writer.TrackWriter` give the same stamps and
joints to the bit. From tracks.mcap the limb poses can be read as well (for the BVH export).
TF frame names lose the prefix the ``voodoo.tracks`` metadata record names (``voodoo/l_elbow``
is ``l_elbow``); a track without that record (an older one) is read by its names as they are.
A tracks.csv of an older voodoo (without the ``stamp_ns`` column) reads as well.
"""

from __future__ import annotations

import csv
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from mcap.exceptions import McapError
from mcap.reader import make_reader

from voodoo_cli.errors import VoodooError
from voodoo_cli.evaluation.scoring import Track
from voodoo_cli.recording.messages import make_decoder, transforms
from voodoo_cli.skeleton import JOINT_INDEX, JOINT_NAMES
from voodoo_cli.tracks.writer import (
    CSV_COLUMNS,
    JOINTS_TOPIC,
    LIMBS_TOPIC,
    TRACKS_CSV,
    TRACKS_MCAP,
    TRACKS_METADATA,
)

#: The columns of a tracks.csv written before ``stamp_ns`` was added.
_OLD_CSV_COLUMNS = tuple(c for c in CSV_COLUMNS if c != "stamp_ns")


@dataclass
class TrackPoses:
    """Joints and limb poses of a tracks.mcap, frame by frame.

    ``stamps`` (F,) s; ``joints`` (F, 16, 3) m in world, JOINT_NAMES order, NaN where not
    output; ``limb_rotations`` {limb: (F, 3, 3)} and ``limb_translations`` {limb: (F, 3)}
    world <- limb, NaN in frames without that limb's pose; ``stamps_ns`` (F,) int64 the exact
    stamps (None where only float seconds were known).
    """

    stamps: np.ndarray
    joints: np.ndarray
    limb_rotations: dict[str, np.ndarray]
    limb_translations: dict[str, np.ndarray]
    stamps_ns: np.ndarray | None = None


def track_file(path: Path) -> Path:
    """``path`` itself, or for an output folder of ``voodoo track`` its tracks.mcap (else its
    tracks.csv)."""
    path = Path(path)
    if path.is_dir():
        for name in (TRACKS_MCAP, TRACKS_CSV):
            if (path / name).is_file():
                return path / name
        raise VoodooError(f"folder {path} holds neither {TRACKS_MCAP} nor {TRACKS_CSV}")
    return path


def read_track(path: Path) -> Track:
    """The stamps and joints of a tracks.mcap or tracks.csv (chosen by the file's suffix), or
    of the track in an output folder."""
    path = track_file(path)
    if path.suffix.lower() == ".csv":
        return _read_csv(path)
    poses = read_track_poses(path)
    return Track(stamps=poses.stamps, joints=poses.joints)


def read_track_poses(path: Path) -> TrackPoses:
    """Everything of a tracks.mcap that describes the posture (joints and limb poses)."""
    path = track_file(path)
    if not path.is_file():
        raise VoodooError(f"track file not found: {path}")
    joint_frames: dict[int, dict[str, np.ndarray]] = {}
    limb_frames: dict[int, dict[str, tuple[np.ndarray, np.ndarray]]] = {}
    try:
        with open(path, "rb") as f:
            reader = make_reader(f)
            prefix = next((m.metadata.get("frame_prefix", "") for m in reader.iter_metadata()
                           if m.name == TRACKS_METADATA), "")
            f.seek(0)
            reader = make_reader(f)
            for schema, channel, message in reader.iter_messages(topics=[JOINTS_TOPIC, LIMBS_TOPIC]):
                if schema is None:
                    raise VoodooError(f"{path}: topic {channel.topic} has no schema to decode it by")
                decode = make_decoder(schema.name, schema.encoding, schema.data.decode())
                try:
                    decoded = decode(message.data)
                except Exception as exc:  # the CDR reader raises several kinds on bad data
                    raise VoodooError(f"{path}: a message on {channel.topic} cannot be decoded: {exc}") from None
                # log_time is the frame's stamp, also for a frame in which nothing was output.
                entries = {_unprefixed(child, prefix): t for _, child, t in transforms(decoded)}
                if channel.topic == JOINTS_TOPIC:
                    joint_frames[message.log_time] = {k: t.translation for k, t in entries.items()}
                else:
                    limb_frames[message.log_time] = {
                        k: (t.rotation, t.translation) for k, t in entries.items()
                    }
            summary = reader.get_summary() if not joint_frames else None
    except (McapError, ValueError, EOFError, OSError) as exc:
        raise VoodooError(f"{path} is not a readable tracks.mcap: {exc}") from None
    has_joints_channel = summary is not None and any(
        c.topic == JOINTS_TOPIC for c in summary.channels.values()
    )
    if not joint_frames and not has_joints_channel:
        raise VoodooError(f"{path} holds no {JOINTS_TOPIC} messages: not a voodoo track")
    stamps_ns = sorted(joint_frames)
    joints = np.full((len(stamps_ns), len(JOINT_NAMES), 3), np.nan)
    limb_names = sorted({name for frame in limb_frames.values() for name in frame})
    rotations = {name: np.full((len(stamps_ns), 3, 3), np.nan) for name in limb_names}
    translations = {name: np.full((len(stamps_ns), 3), np.nan) for name in limb_names}
    for f, ns in enumerate(stamps_ns):
        for name, p in joint_frames[ns].items():
            if name in JOINT_INDEX:
                joints[f, JOINT_INDEX[name]] = p
        for name, (r, t) in limb_frames.get(ns, {}).items():
            rotations[name][f] = r
            translations[name][f] = t
    stamps = np.array([ns / 1e9 for ns in stamps_ns], dtype=np.float64)
    return TrackPoses(stamps, joints, rotations, translations, np.array(stamps_ns, dtype=np.int64))


def _unprefixed(name: str, prefix: str) -> str:
    return name[len(prefix):] if prefix and name.startswith(prefix) else name


def _read_csv(path: Path) -> Track:
    if not path.is_file():
        raise VoodooError(f"track file not found: {path}")
    frames: dict[int, float] = {}
    rows: list[tuple[int, int, tuple[float, float, float]]] = []
    with open(path, newline="") as f:
        reader = csv.reader(f)
        header = next(reader, None)
        header = None if header is None else tuple(h.strip() for h in header)
        if header not in (CSV_COLUMNS, _OLD_CSV_COLUMNS):
            raise VoodooError(f"{path} is not a tracks.csv: the header must be {','.join(CSV_COLUMNS)}")
        exact = header == CSV_COLUMNS
        for line_no, row in enumerate(reader, start=2):
            if not row:
                continue
            try:
                if exact:
                    frame, _, stamp_ns, joint, x, y, z = row
                    stamp = int(stamp_ns) / 1e9  # the same float the writer put in ``stamp``
                else:
                    frame, stamp, joint, x, y, z = row
                    stamp = float(stamp)
                frame_i = int(frame)
                frames.setdefault(frame_i, stamp)
                xyz = tuple(float(v) if v.strip() else np.nan for v in (x, y, z))
            except ValueError:
                raise VoodooError(
                    f"{path} line {line_no}: expected {','.join(header)}, got {','.join(row)}"
                ) from None
            if joint in JOINT_INDEX:
                rows.append((frame_i, JOINT_INDEX[joint], xyz))
    order = sorted(frames)
    position = {frame: i for i, frame in enumerate(order)}
    joints = np.full((len(order), len(JOINT_NAMES), 3), np.nan)
    if rows:
        f_idx = np.array([position[r[0]] for r in rows])
        j_idx = np.array([r[1] for r in rows])
        joints[f_idx, j_idx] = np.array([r[2] for r in rows], dtype=np.float64)
    return Track(stamps=np.array([frames[f] for f in order], dtype=np.float64), joints=joints)
