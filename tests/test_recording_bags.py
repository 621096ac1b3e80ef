"""Bags as ROS users have them, written by rosbags' own writers (not by voodoo): rosbag2 in MCAP
and in sqlite3 storage, ROS 1 bags. Each gives the same frames to the nanosecond; storages that
cannot be read say which and what converts them. The files voodoo writes open in rosbags."""

from __future__ import annotations

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.highlevel import AnyReader
from rosbags.interfaces import QosDurability
from rosbags.rosbag1 import Writer as Ros1Writer
from rosbags.rosbag2 import CompressionFormat, CompressionMode, StoragePlugin
from rosbags.rosbag2 import Writer as Ros2Writer
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from scipy.spatial.transform import Rotation

from recording_sessions import write_session
from voodoo_cli.errors import VoodooError
from voodoo_cli.recording.info import describe_session
from voodoo_cli.recording.config import RecordingConfig
from voodoo_cli.recording.session import Session
from voodoo_cli.skeleton import JOINT_NAMES

ROS2 = get_typestore(Stores.ROS2_HUMBLE)
ROS1 = get_typestore(Stores.ROS1_NOETIC)
# Noetic's store lacks tf2_msgs: its ROS 1 definition
ROS1.register(get_types_from_msg("geometry_msgs/TransformStamped[] transforms", "tf2_msgs/msg/TFMessage"))
W, H = 16, 12
#: Epoch stamps at odd nanoseconds (float seconds would round them), 20 frames/s.
STAMPS = [1_700_000_000_000_000_000 + k * 50_000_000 + 1_234_567 + k for k in range(6)]
K = np.array([[20.0, 0.0, 7.5], [0.0, 20.5, 5.75], [0.0, 0.0, 1.0]])
CAMERA_POSE = (np.array([0.5, -1.0, 1.2]), Rotation.from_euler("xyz", [-1.6, 0.1, 0.3]))
ROOT = np.array([2.0, 0.25, 0.9])


def _depth_mm(k: int) -> np.ndarray:
    mm = (1500 + 37 * np.arange(W * H).reshape(H, W) + 11 * k).astype(np.uint16)
    mm[0, :2] = 0
    return mm


def _messages(store, ros1: bool):
    """(topic, type, stamp ns, message) of a small ToF session with ground truth, built from the
    store's own message classes."""
    T = store.types

    def time(ns: int):
        sec, nsec = divmod(ns, 10**9)
        return T["builtin_interfaces/msg/Time"](sec=sec, nanosec=nsec)

    def header(ns: int, frame: str):
        kwargs = {"seq": 0} if ros1 else {}
        return T["std_msgs/msg/Header"](**kwargs, stamp=time(ns), frame_id=frame)

    def tf(ns: int, children: dict[str, tuple[np.ndarray, np.ndarray]]):
        stamped = [
            T["geometry_msgs/msg/TransformStamped"](
                header=header(ns, "world"),
                child_frame_id=child,
                transform=T["geometry_msgs/msg/Transform"](
                    translation=T["geometry_msgs/msg/Vector3"](x=float(p[0]), y=float(p[1]), z=float(p[2])),
                    rotation=T["geometry_msgs/msg/Quaternion"](x=float(q[0]), y=float(q[1]), z=float(q[2]), w=float(q[3])),
                ),
            )
            for child, (p, q) in children.items()
        ]
        return T["tf2_msgs/msg/TFMessage"](transforms=stamped)

    def camera_info(ns: int):
        roi = T["sensor_msgs/msg/RegionOfInterest"](x_offset=0, y_offset=0, height=0, width=0, do_rectify=False)
        p = np.hstack([K, np.zeros((3, 1))]).ravel()
        arrays = {"d": np.zeros(5), "k": K.ravel(), "r": np.eye(3).ravel(), "p": p}
        if ros1:
            arrays = {name.upper(): value for name, value in arrays.items()}
        return T["sensor_msgs/msg/CameraInfo"](header=header(ns, "tof"), height=H, width=W, distortion_model="plumb_bob",
                                                **arrays, binning_x=0, binning_y=0, roi=roi)

    def image(ns: int, k: int):
        data = np.frombuffer(_depth_mm(k).astype("<u2").tobytes(), np.uint8)
        return T["sensor_msgs/msg/Image"](header=header(ns, "tof"), height=H, width=W, encoding="16UC1",
                                           is_bigendian=0, step=2 * W, data=data)

    position, rotation = CAMERA_POSE
    yield "/tf_static", "tf2_msgs/msg/TFMessage", STAMPS[0], tf(STAMPS[0], {"tof": (position, rotation.as_quat())})
    for k, ns in enumerate(STAMPS):
        yield "/tof/camera_info", "sensor_msgs/msg/CameraInfo", ns, camera_info(ns)
        yield "/tof/depth", "sensor_msgs/msg/Image", ns, image(ns, k)
        joints = {name: (ROOT + [0.01 * k, 0.001 * j, 0.0], np.array([0.0, 0.0, 0.0, 1.0]))
                  for j, name in enumerate(JOINT_NAMES)}
        yield "/ground_truth/tf", "tf2_msgs/msg/TFMessage", ns + 3, tf(ns + 3, joints)


def _fill(writer, store, ros1: bool) -> None:
    """The session of :func:`_messages` into an open rosbags writer."""
    with writer:
        connections = {}
        for topic, msgtype, ns, message in _messages(store, ros1=ros1):
            if topic not in connections:
                connections[topic] = writer.add_connection(topic, msgtype, typestore=store)
            data = store.serialize_ros1(message, msgtype) if ros1 else store.serialize_cdr(message, msgtype)
            writer.write(connections[topic], ns, data)


def write_ros2_bag(path, storage: StoragePlugin, version: int = 8, compression: CompressionMode | None = None) -> None:
    writer = Ros2Writer(path, version=version, storage_plugin=storage)
    if compression is not None:
        writer.set_compression(compression, CompressionFormat.ZSTD)
    _fill(writer, ROS2, ros1=False)


def write_ros1_bag(path, compression=None) -> None:
    writer = Ros1Writer(path)
    if compression is not None:
        writer.set_compression(compression)
    _fill(writer, ROS1, ros1=True)


def _frames(path):
    session = Session.open(path)
    frames = list(session.frames())
    return session, frames


def _check_frames(session, frames):
    assert [f.stamp_ns for f in frames] == STAMPS
    camera = session.cameras["tof"]
    assert np.array_equal(camera.k, K) and (camera.width, camera.height) == (W, H)
    pose = session.static_transforms["tof"]
    np.testing.assert_allclose(pose.rotation, CAMERA_POSE[1].as_matrix(), atol=1e-12)
    assert pose.translation.tolist() == CAMERA_POSE[0].tolist()
    for k, frame in enumerate(frames):
        mm = _depth_mm(k)
        assert np.array_equal(np.isnan(frame.depth.depth), mm == 0)
        assert np.array_equal(frame.depth.depth[mm > 0], (mm[mm > 0] / 1000.0).astype(np.float32))
        assert frame.ground_truth["l_wrist"].tolist() == (ROOT + [0.01 * k, 0.001 * JOINT_NAMES.index("l_wrist"), 0]).tolist()
    stamps, joints = session.ground_truth_arrays()
    assert stamps.tolist() == [ns + 3 for ns in STAMPS] and joints.shape == (len(STAMPS), 16, 3)


@pytest.fixture(scope="module")
def bags(tmp_path_factory):
    root = tmp_path_factory.mktemp("bags")
    write_ros2_bag(root / "mcap_bag", StoragePlugin.MCAP)
    write_ros2_bag(root / "sqlite_bag", StoragePlugin.SQLITE3)
    write_ros2_bag(root / "sqlite_bag_v9", StoragePlugin.SQLITE3, version=9)
    write_ros2_bag(root / "mcap_bag_zstd_files", StoragePlugin.MCAP, compression=CompressionMode.FILE)
    write_ros2_bag(root / "sqlite_bag_zstd_messages", StoragePlugin.SQLITE3, compression=CompressionMode.MESSAGE)
    write_ros1_bag(root / "session.bag")
    write_ros1_bag(root / "lz4.bag", Ros1Writer.CompressionFormat.LZ4)
    write_ros1_bag(root / "bz2.bag", Ros1Writer.CompressionFormat.BZ2)
    return root


@pytest.mark.parametrize("name", ["mcap_bag", "sqlite_bag", "sqlite_bag_v9", "mcap_bag_zstd_files",
                                  "sqlite_bag_zstd_messages", "session.bag", "lz4.bag", "bz2.bag"])
def test_bags_written_by_rosbags_give_the_same_frames(bags, name):
    session, frames = _frames(bags / name)
    _check_frames(session, frames)
    reference = _frames(bags / "mcap_bag")[1]
    for a, b in zip(frames, reference):
        assert a.stamp == b.stamp and np.array_equal(a.depth.depth, b.depth.depth, equal_nan=True)
        assert {k: v.tolist() for k, v in a.ground_truth.items()} == {k: v.tolist() for k, v in b.ground_truth.items()}


def test_a_db3_file_of_a_bag_folder_opens_its_bag(bags):
    (db3,) = (bags / "sqlite_bag").glob("*.db3")
    _check_frames(*_frames(db3))


def test_sqlite3_bag_without_metadata_names_what_helps(bags, tmp_path):
    (db3,) = (bags / "sqlite_bag").glob("*.db3")
    alone = tmp_path / "alone.db3"
    alone.write_bytes(db3.read_bytes())
    with pytest.raises(VoodooError, match=r"sqlite3 file without the metadata.yaml.*ros2 bag reindex"):
        Session.open(alone)
    folder = tmp_path / "folder"
    folder.mkdir()
    (folder / "x.db3").write_bytes(db3.read_bytes())
    with pytest.raises(VoodooError, match="ros2 bag reindex"):
        Session.open(folder)


def test_unknown_storages_are_named_with_a_conversion(bags, tmp_path):
    folder = tmp_path / "other"
    folder.mkdir()
    metadata = (bags / "sqlite_bag" / "metadata.yaml").read_text().replace("storage_identifier: sqlite3", "storage_identifier: hdf5")
    (folder / "metadata.yaml").write_text(metadata)
    with pytest.raises(VoodooError, match=r"'hdf5' storage.*ros2 bag convert"):
        Session.open(folder)
    (tmp_path / "x.bin").write_bytes(b"neither mcap nor a bag")
    with pytest.raises(VoodooError, match="not an MCAP file, a rosbag2 bag or a ROS 1 bag"):
        Session.open(tmp_path / "x.bin")
    broken = tmp_path / "broken.bag"
    broken.write_bytes((bags / "session.bag").read_bytes()[:200])
    with pytest.raises(VoodooError, match=r"ROS 1 bag that cannot be read.*rosbags-convert"):
        Session.open(broken)


def test_info_summarises_a_bag_in_a_few_lines(bags):
    text = describe_session(bags / "sqlite_bag", RecordingConfig())
    assert "storage: rosbag2 sqlite3" in text
    assert "rosbag2 bag: storage sqlite3, " in text and "/tof/depth 6" in text
    assert "ToF depth -> free 3D points" in text
    assert "storage: ROS 1 bag" in describe_session(bags / "session.bag", RecordingConfig())
    text = describe_session(bags / "mcap_bag_zstd_files", RecordingConfig())
    assert "storage: rosbag2 compressed MCAP (read by rosbags)" in text and "compressed file zstd" in text
    # rosbags' MCAP storage keeps the bag metadata in a "rosbag2" record, as rosbag2 does
    (mcap,) = (bags / "mcap_bag").glob("*.mcap")
    text = describe_session(mcap, RecordingConfig())
    (line,) = [line for line in text.splitlines() if line.startswith("  rosbag2: ")]
    assert line == ("  rosbag2: storage mcap, ROS rosbags, duration 0.25 s, 19 msgs "
                    "(/tf_static 1, /tof/camera_info 6, /tof/depth 6, /ground_truth/tf 6)")
    assert "serialized_metadata" not in text and len(text.splitlines()) < 30


def test_a_session_voodoo_synth_writes_opens_in_rosbags(tmp_path):
    from voodoo_cli.synth.config import SynthConfig
    from voodoo_cli.synth.generate import generate_session

    path = generate_session(tmp_path / "wave.mcap", "wave", 0, config=SynthConfig(duration_s=0.3))
    session = Session.open(path)
    with AnyReader([path]) as reader:
        assert {c.topic: c.msgtype for c in reader.connections} == {t.name: t.type for t in session.topics}
        durability = {c.topic: c.ext.offered_qos_profiles[0].durability for c in reader.connections}
        stamps = [reader.deserialize(raw, c.msgtype).header.stamp for c, _, raw in reader.messages()
                  if c.topic == "/tof/depth"]
    assert durability["/tf_static"] == QosDurability.TRANSIENT_LOCAL
    assert durability["/tof/depth"] == QosDurability.VOLATILE
    assert [s.sec * 10**9 + s.nanosec for s in stamps] == [f.stamp_ns for f in session.frames()]


def test_sessions_voodoo_writes_open_in_rosbags_with_their_qos(tmp_path):
    path = tmp_path / "s.mcap"
    written = write_session(path)
    with AnyReader([path]) as reader:
        durability = {c.topic: c.ext.offered_qos_profiles[0].durability for c in reader.connections}
        count = 0
        for connection, timestamp, raw in reader.messages():
            message = reader.deserialize(raw, connection.msgtype)
            count += 1
            if connection.topic == "/ground_truth/tf":
                assert {t.child_frame_id for t in message.transforms} <= set(JOINT_NAMES)
    assert durability.pop("/tf_static") == QosDurability.TRANSIENT_LOCAL
    assert set(durability.values()) == {QosDurability.VOLATILE}
    session = Session.open(path)
    assert count == sum(t.count for t in session.topics)
    assert count > len(written.ground_truth) > 0
    with open(path, "rb") as f:  # and mcap_ros2's public decoder, over every channel
        decoded = list(make_reader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages())
    assert len(decoded) == count


@pytest.mark.parametrize("name", ["sqlite_bag", "session.bag"])
def test_track_keeps_the_input_stamps_to_the_nanosecond(bags, tmp_path, name):
    """recording -> frames -> tracker -> tracks.mcap and tracks.csv: the output stamps are the
    input header stamps, exactly (float seconds would move 40 % of these by up to 256 ns)."""
    import csv

    from voodoo_cli.config import load_config
    from voodoo_cli.frontends.inputs import parse_inputs
    from voodoo_cli.pipeline import track_session
    from voodoo_cli.tracks.reader import read_track_poses

    summary = track_session(bags / name, load_config(None), tmp_path, parse_inputs("tof"))
    assert summary.frames == len(STAMPS)
    assert read_track_poses(tmp_path / "tracks.mcap").stamps_ns.tolist() == STAMPS
    with open(tmp_path / "tracks.csv", newline="") as f:
        assert sorted({int(row["stamp_ns"]) for row in csv.DictReader(f)}) == STAMPS
    assert any(round(float(ns) / 1e9 * 1e9) != ns for ns in STAMPS)  # the float path would not keep them


@pytest.mark.parametrize("name, topic, field", [("talker", "/rosout", "msg"), ("talker", "/topic", "data"),
                                                ("wbag", "CCC", "data")])
def test_real_rosbag2_messages_decode_as_mcap_ros2_decodes_them(name, topic, field):
    """Bags recorded by rosbag2 itself: voodoo's reader gives the messages mcap_ros2 gives
    (rosbags 0.11 reads no message of the talker bag, whose MCAP the Go writer made)."""
    from voodoo_cli.paths import shared_data_dir
    from voodoo_cli.recording.reader import read_messages

    root = shared_data_dir()
    if root is None or not (root / "rosbag2" / name).exists():
        pytest.skip("the shared rosbag2 data (../shared/data/rosbag2) is not on this machine")
    files = Session.open(root / "rosbag2" / name).files
    ours = sorted((m.log_time_ns, getattr(m.message, field)) for m in read_messages(files, [topic]))
    theirs = []
    for path in files:
        with open(path, "rb") as f:
            reader = make_reader(f, decoder_factories=[DecoderFactory()])
            theirs += [(m.log_time, getattr(d, field)) for _, _, m, d in reader.iter_decoded_messages(topics=[topic])]
    assert ours == sorted(theirs) and len(ours) >= 10
