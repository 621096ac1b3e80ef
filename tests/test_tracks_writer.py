"""tracks.mcap and tracks.csv: a ROS 2 bag that libraries we did not write open, exact stamps,
prefixed frames, read-back, whole-or-nothing files."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.highlevel import AnyReader
from rosbags.interfaces import QosDurability, QosReliability
from scipy.spatial.transform import Rotation

from tracks_postures import SHAPES, make_postures
from voodoo_cli.errors import VoodooError
from voodoo_cli.recording.messages import TYPESTORE
from voodoo_cli.skeleton import JOINT_INDEX, JOINT_NAMES
from voodoo_cli.tracks import cdr, scene
from voodoo_cli.tracker.model import frustum_mesh
from voodoo_cli.tracks.config import TracksConfig
from voodoo_cli.tracks.reader import read_track, read_track_poses
from voodoo_cli.tracks.writer import (
    CSV_COLUMNS,
    FIT_TOPIC,
    JOINTS_TOPIC,
    LIMBS_TOPIC,
    SCENE_TOPIC,
    TOPIC_TYPES,
    TrackWriter,
)

LOST = {3: ("l_lower_arm", "l_wrist"), 4: ("l_wrist",), 7: tuple(JOINT_NAMES)}
#: Epoch stamps (ns) that float seconds cannot hold: 1.7e9 s has a float spacing of 238 ns.
STAMPS_NS = [1_700_000_000_250_000_000 + k * 33_333_333 + 77 for k in range(10)]


def _write(out: Path, postures, max_lines=50, stamps_ns=None, **config) -> None:
    with TrackWriter(out, SHAPES, TracksConfig(max_lines=max_lines, **config)) as writer:
        writer.add_metadata("voodoo.sequence", {"movement": "walk", "subject": "s01"})
        for k, posture in enumerate(postures):
            writer.write(posture, stamp_ns=None if stamps_ns is None else stamps_ns[k])


@pytest.fixture(scope="module")
def written(tmp_path_factory):
    out = tmp_path_factory.mktemp("tracks")
    postures = make_postures(n=10, lost=LOST)
    _write(out, postures, stamps_ns=STAMPS_NS)
    return out, postures


def _rosbags_messages(path: Path) -> dict[str, list[tuple[int, object]]]:
    """Every message of a bag as rosbags reads it: {topic: [(log time ns, message)]}."""
    out: dict[str, list[tuple[int, object]]] = {}
    with AnyReader([path]) as reader:
        for connection, timestamp, raw in reader.messages():
            out.setdefault(connection.topic, []).append((timestamp, reader.deserialize(raw, connection.msgtype)))
    return out


def test_tracks_mcap_is_a_ros2_bag_that_rosbags_opens(written):
    out, postures = written
    assert sorted(p.name for p in out.iterdir()) == ["tracks.csv", "tracks.mcap"]
    (out / "ordinary").touch()  # the outputs get the permissions of any file the user makes
    try:
        assert (out / "tracks.mcap").stat().st_mode == (out / "ordinary").stat().st_mode
        assert (out / "tracks.csv").stat().st_mode == (out / "ordinary").stat().st_mode
    finally:
        (out / "ordinary").unlink()
    with open(out / "tracks.mcap", "rb") as f:
        reader = make_reader(f)
        assert reader.get_header().profile == "ros2"
        summary = reader.get_summary()
        metadata = {m.name: m.metadata for m in reader.iter_metadata()}
    for channel in summary.channels.values():  # the ros2 profile: cdr with ros2msg schemas only
        schema = summary.schemas[channel.schema_id]
        assert (channel.message_encoding, schema.encoding, schema.name) == ("cdr", "ros2msg", TOPIC_TYPES[channel.topic])
    assert metadata["voodoo.sequence"] == {"movement": "walk", "subject": "s01"}
    assert metadata["voodoo.tracks"] == {"frame_prefix": "voodoo/", "parent_frame": "world"}
    with AnyReader([out / "tracks.mcap"]) as reader:
        assert {c.topic: c.msgtype for c in reader.connections} == TOPIC_TYPES
        for c in reader.connections:
            (qos,) = c.ext.offered_qos_profiles
            assert (qos.reliability, qos.durability) == (QosReliability.RELIABLE, QosDurability.VOLATILE)
    messages = _rosbags_messages(out / "tracks.mcap")
    for topic in TOPIC_TYPES:  # one message per topic and frame, log time = the exact stamp
        assert [t for t, _ in messages[topic]] == STAMPS_NS


def test_mcap_ros2_decodes_every_channel_without_a_topic_filter(written):
    out, postures = written
    with open(out / "tracks.mcap", "rb") as f:
        decoded = list(make_reader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages())
    assert len(decoded) == len(TOPIC_TYPES) * len(postures)
    scenes = [d for _, c, _, d in decoded if c.topic == SCENE_TOPIC]
    assert [m.ns for m in scenes[0].markers[:2]] == ["", "limbs"]


def test_tf_messages_hold_prefixed_joints_and_limb_poses_at_exact_stamps(written):
    out, postures = written
    messages = _rosbags_messages(out / "tracks.mcap")
    for posture, stamp_ns, (_, jm), (_, lm) in zip(postures, STAMPS_NS, messages[JOINTS_TOPIC], messages[LIMBS_TOPIC]):
        assert [t.child_frame_id for t in jm.transforms] == [f"voodoo/{n}" for n in JOINT_NAMES if n in posture.joints]
        for t in jm.transforms:
            assert t.header.frame_id == "world"
            assert t.header.stamp.sec * 10**9 + t.header.stamp.nanosec == stamp_ns
            xyz = [t.transform.translation.x, t.transform.translation.y, t.transform.translation.z]
            assert xyz == list(posture.joints[t.child_frame_id.removeprefix("voodoo/")])
        assert {t.child_frame_id for t in lm.transforms} == {f"voodoo/{n}" for n in posture.limb_poses}
        for t in lm.transforms:
            pose = posture.limb_poses[t.child_frame_id.removeprefix("voodoo/")]
            q = t.transform.rotation
            np.testing.assert_allclose(Rotation.from_quat([q.x, q.y, q.z, q.w]).as_matrix(), pose.rotation, atol=1e-12)
            assert [t.transform.translation.x, t.transform.translation.y, t.transform.translation.z] == list(pose.translation)


def test_scene_markers_draw_limbs_bones_and_the_lines_asked_for(written):
    out, postures = written
    messages = _rosbags_messages(out / "tracks.mcap")
    for posture, stamp_ns, (_, array) in zip(postures, STAMPS_NS, messages[SCENE_TOPIC]):
        first, *markers = array.markers
        assert first.action == cdr.DELETEALL  # nothing of an earlier frame stays behind
        for m in array.markers:
            assert m.header.frame_id == "world"
            assert m.header.stamp.sec * 10**9 + m.header.stamp.nanosec == stamp_ns
        limbs = {m.id: m for m in markers if m.ns == scene.LIMBS_NS}
        names = list(SHAPES)
        assert {names[i] for i in limbs} == set(posture.limb_poses)
        for i, m in limbs.items():
            assert m.type == cdr.TRIANGLE_LIST and len(m.points) % 3 == 0
            pose = posture.limb_poses[names[i]]
            local = np.array([[p.x, p.y, p.z] for p in m.points])
            o, p = m.pose.orientation, m.pose.position
            world = local @ Rotation.from_quat([o.x, o.y, o.z, o.w]).as_matrix().T + [p.x, p.y, p.z]
            np.testing.assert_allclose(world, pose.apply(local), atol=1e-12)
            lost = posture.fits[names[i]].lost
            assert (m.color.r, m.color.g, m.color.b) == pytest.approx(scene.LOST_COLOR[:3] if lost else scene.LIMB_COLOR[:3])
        lines = [m for m in markers if m.ns.startswith(scene.CORRESPONDENCES_NS)]
        assert all(m.type == cdr.LINE_LIST and len(m.points) % 2 == 0 for m in lines)
        assert sum(len(m.points) for m in lines) <= 2 * 50
        # one list per kind; the rare kinds survive the subsampling whole
        count = {m.ns.split("/")[1]: len(m.points) // 2 for m in lines}
        assert count["band"] == 6 and count["point"] == 2 and count["line"] == 1 and len(count) == 4


def test_correspondence_lines_only_where_asked(tmp_path):
    postures = make_postures(n=2)
    _write(tmp_path, postures, max_lines=0)
    scenes = _rosbags_messages(tmp_path / "tracks.mcap")[SCENE_TOPIC]
    assert all(not m.ns.startswith(scene.CORRESPONDENCES_NS) for _, a in scenes for m in a.markers)
    assert {m.ns for _, a in scenes for m in a.markers} == {"", scene.LIMBS_NS, scene.SKELETON_NS}


def test_fit_status_is_a_diagnostic_array_per_limb(written):
    out, postures = written
    messages = _rosbags_messages(out / "tracks.mcap")
    for posture, (_, diagnostics) in zip(postures, messages[FIT_TOPIC]):
        frame, *limbs = diagnostics.status
        values = {kv.key: kv.value for kv in frame.values}
        assert values["iterations"] == str(posture.iterations)
        assert values["converged"] == str(posture.converged).lower()
        assert values["lost"] == ",".join(n for n, f in posture.fits.items() if f.lost)
        assert [s.name for s in limbs] == [f"voodoo fit: {n}" for n in posture.fits]
        for status, (name, fit) in zip(limbs, posture.fits.items()):
            values = {kv.key: kv.value for kv in status.values}
            assert int(values["points"]) == fit.n_points and values["lost"] == str(fit.lost).lower()
            assert float(values["residual"]) == fit.residual or (values["residual"] == "nan" and not np.isfinite(fit.residual))
            assert status.level == (2 if fit.lost else 0)


def test_scene_tf_and_fit_bytes_are_what_rosbags_serialises(written):
    out, _ = written
    with open(out / "tracks.mcap", "rb") as f:
        summary_reader = make_reader(f)
        for schema, channel, message in summary_reader.iter_messages(
                topics=[SCENE_TOPIC, JOINTS_TOPIC, LIMBS_TOPIC, FIT_TOPIC]):
            decoded = TYPESTORE.deserialize_cdr(message.data, schema.name)
            assert bytes(TYPESTORE.serialize_cdr(decoded, schema.name)) == message.data


def test_csv_has_exact_stamps_and_equals_mcap(written):
    out, postures = written
    with open(out / "tracks.csv", newline="") as f:
        rows = list(csv.reader(f))
    assert tuple(rows[0]) == CSV_COLUMNS
    assert len(rows) == 1 + len(postures) * len(JOINT_NAMES)
    assert sorted({int(r[2]) for r in rows[1:]}) == STAMPS_NS  # exact joins with the input
    assert all(float(r[1]) == int(r[2]) / 1e9 for r in rows[1:])
    from_csv = read_track(out / "tracks.csv")
    from_mcap = read_track(out / "tracks.mcap")
    assert np.array_equal(from_csv.stamps, from_mcap.stamps)
    assert np.array_equal(from_csv.joints, from_mcap.joints, equal_nan=True)
    assert from_mcap.joints.shape == (len(postures), 16, 3)
    for f, posture in enumerate(postures):
        for name in JOINT_NAMES:
            got = from_mcap.joints[f, JOINT_INDEX[name]]
            if name in posture.joints:
                assert list(got) == list(posture.joints[name])
            else:
                assert np.all(np.isnan(got))
    assert np.all(np.isnan(from_csv.joints[7]))  # a frame with no joint keeps its row and stamp
    assert np.array_equal(read_track(out).joints, from_mcap.joints, equal_nan=True)  # the folder
    poses = read_track_poses(out / "tracks.mcap")
    assert poses.stamps_ns.tolist() == STAMPS_NS
    assert np.all(np.isnan(poses.limb_rotations["l_lower_arm"][3]))
    np.testing.assert_allclose(poses.limb_rotations["torso"][2], postures[2].limb_poses["torso"].rotation, atol=1e-12)


@pytest.mark.parametrize("prefix", ["", "person1/", "tracked_"])
def test_any_frame_prefix_reads_back(tmp_path, prefix):
    postures = make_postures(n=3)
    _write(tmp_path, postures, frame_prefix=prefix)
    joints = _rosbags_messages(tmp_path / "tracks.mcap")[JOINTS_TOPIC][0][1]
    assert joints.transforms[0].child_frame_id == prefix + "humanoid_root"
    poses = read_track_poses(tmp_path / "tracks.mcap")
    assert set(poses.limb_rotations) == set(postures[0].limb_poses)
    assert poses.joints[0, 0].tolist() == list(postures[0].joints["humanoid_root"])


def test_a_csv_of_an_older_voodoo_reads(tmp_path):
    (tmp_path / "old.csv").write_text("frame,stamp,joint,x,y,z\n0,1.5,l_wrist,1,2,3\n1,1.6,l_wrist,,,\n")
    track = read_track(tmp_path / "old.csv")
    assert track.stamps.tolist() == [1.5, 1.6]
    assert track.joints[0, JOINT_INDEX["l_wrist"]].tolist() == [1, 2, 3]


@pytest.mark.parametrize("error", [RuntimeError, KeyboardInterrupt])
def test_interrupted_run_leaves_no_track_files(tmp_path, error):
    postures = make_postures(n=3)
    with pytest.raises(error):
        with TrackWriter(tmp_path / "out", SHAPES) as writer:
            writer.write(postures[0])
            writer.write(postures[1])
            raise error("stopped")
    assert list((tmp_path / "out").iterdir()) == []


def test_failed_run_keeps_the_previous_complete_files(tmp_path):
    _write(tmp_path, make_postures(n=2))
    before = (tmp_path / "tracks.mcap").read_bytes(), (tmp_path / "tracks.csv").read_bytes()
    with pytest.raises(ValueError):
        with TrackWriter(tmp_path, SHAPES) as writer:
            writer.write(make_postures(n=1, seed=5)[0])
            raise ValueError
    assert ((tmp_path / "tracks.mcap").read_bytes(), (tmp_path / "tracks.csv").read_bytes()) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["tracks.csv", "tracks.mcap"]


def test_empty_run_reads_back_as_an_empty_track(tmp_path):
    _write(tmp_path, [])
    for name in ("tracks.mcap", "tracks.csv"):
        track = read_track(tmp_path / name)
        assert track.stamps.shape == (0,) and track.joints.shape == (0, 16, 3)


def test_reading_something_else_is_a_voodoo_error(tmp_path, written):
    out, _ = written
    data = (out / "tracks.mcap").read_bytes()
    for cut in (8, 40, len(data) // 2):
        (tmp_path / f"cut{cut}.mcap").write_bytes(data[:cut])
        with pytest.raises(VoodooError):
            read_track(tmp_path / f"cut{cut}.mcap")
    (tmp_path / "x.mcap").write_bytes(b"not an mcap file at all")
    (tmp_path / "x.csv").write_text("a,b,c\n1,2,3\n")
    (tmp_path / "y.csv").write_text(",".join(CSV_COLUMNS) + "\n0,1.0,l_wrist,1,2\n")
    (tmp_path / "empty_folder").mkdir()
    for name in ("x.mcap", "x.csv", "y.csv", "missing.mcap", "empty_folder"):
        with pytest.raises(VoodooError):
            read_track(tmp_path / name)


def test_frustum_mesh_lies_on_the_frustum_and_encloses_its_volume():
    a0, b0, a1, b1, length = 0.10, 0.15, 0.06, 0.09, 0.5  # proportional ends: exact volume
    n = 32
    vertices, triangles = frustum_mesh(a0, b0, a1, b1, length, segments=n)
    s = vertices[:-2, 2] / length
    a = a0 + s * (a1 - a0)
    b = b0 + s * (b1 - b0)
    np.testing.assert_allclose((vertices[:-2, 0] / a) ** 2 + (vertices[:-2, 1] / b) ** 2, 1.0)
    v0, v1, v2 = (vertices[triangles[:, i]] for i in range(3))
    volume = np.einsum("ij,ij->i", v0, np.cross(v1, v2)).sum() / 6.0  # > 0: wound outward
    exact = np.pi * length / 6 * (2 * a0 * b0 + a0 * b1 + a1 * b0 + 2 * a1 * b1)
    polygon = n / (2 * np.pi) * np.sin(2 * np.pi / n)  # inscribed polygon / ellipse area
    assert volume == pytest.approx(exact * polygon, rel=1e-12)
    # every edge is shared by exactly two triangles: the mesh is closed
    edges = np.sort(np.concatenate([triangles[:, [0, 1]], triangles[:, [1, 2]], triangles[:, [2, 0]]]), axis=1)
    _, counts = np.unique(edges, axis=0, return_counts=True)
    assert np.all(counts == 2)


def test_fair_subsample_keeps_rare_kinds_and_the_budget():
    kinds = np.array(["free"] * 1000 + ["band"] * 6 + ["point"] * 2 + ["body"] * 300 + ["line"])
    keep = scene.fair_subsample(kinds, 100)
    assert len(keep) == 100 and len(np.unique(keep)) == 100
    got = {k: int(np.sum(kinds[keep] == k)) for k in np.unique(kinds)}
    assert got["band"] == 6 and got["point"] == 2 and got["line"] == 1
    assert abs(got["free"] - got["body"]) <= 1 and got["free"] + got["body"] == 91
    assert np.array_equal(scene.fair_subsample(kinds[:10], 100), np.arange(10))


def test_the_trackers_own_postures_and_model_write_and_read_back(tmp_path):
    from voodoo_cli.tracker.config import BodyModelConfig
    from voodoo_cli.tracker.model import BodyModel, limb_shapes
    from voodoo_cli.tracker.tracker import LimbFit, Posture, PostureCorrespondences
    from voodoo_cli.recording.frames import Transform

    model = BodyModel.from_config(BodyModelConfig())
    shapes = limb_shapes(model)
    assert shapes["torso"] == (0.115, 0.15, 0.12, 0.17, 0.516)
    rot, trans = model.standing_poses((0.0, 2.0), 0.3)
    poses = {n: Transform(rot[i], trans[i]) for i, n in enumerate(model.names)}
    points = {name: np.mean([rot[i] @ p + trans[i] for i, p in where], axis=0) for name, where in model.point_locations.items()}
    m = 7
    posture = Posture(
        stamp=12.5,
        limb_poses=poses,
        joints={n: points[n] for n in JOINT_NAMES},
        points=points,
        fits={n: LimbFit(10, 0.01, False) for n in model.names},
        iterations=4,
        converged=True,
        correspondences=PostureCorrespondences(np.zeros((m, 3)), np.ones((m, 3)), np.zeros(m, int), np.array(["free"] * m)),
    )
    before_start = Posture(stamp=12.45)  # the tracker's empty posture before it found the person
    with TrackWriter(tmp_path, shapes) as writer:
        writer.write(before_start)
        writer.write(posture)
    track = read_track(tmp_path / "tracks.mcap")
    assert np.all(np.isnan(track.joints[0]))
    np.testing.assert_array_equal(track.joints[1], np.array([points[n] for n in JOINT_NAMES]))
    assert np.array_equal(read_track(tmp_path / "tracks.csv").joints, track.joints, equal_nan=True)
    # the scene mesh of each limb matches the model's own drawing of its frustum
    markers = _rosbags_messages(tmp_path / "tracks.mcap")[SCENE_TOPIC][1][1].markers
    mesh = next(m for m in markers if m.ns == scene.LIMBS_NS and m.id == list(shapes).index("l_lower_arm"))
    ours = np.unique(np.array([[p.x, p.y, p.z] for p in mesh.points]), axis=0)
    theirs, _ = model.limb_surface("l_lower_arm", n_around=TracksConfig().mesh_segments, n_rings=2)
    np.testing.assert_allclose(ours, np.unique(theirs, axis=0), atol=1e-15)


def test_nan_poses_and_correspondences_are_left_out(tmp_path):
    posture = make_postures(n=1)[0]
    pose = posture.limb_poses["head"]
    posture.limb_poses["head"] = type(pose)(np.full((3, 3), np.nan), pose.translation)
    posture.joints["skullbase"] = np.full(3, np.nan)
    posture.correspondences.data[0] = np.nan
    _write(tmp_path, [posture])
    poses = read_track_poses(tmp_path / "tracks.mcap")
    assert "head" not in poses.limb_rotations and "torso" in poses.limb_rotations
    assert np.all(np.isnan(poses.joints[0, JOINT_INDEX["skullbase"]]))
    markers = _rosbags_messages(tmp_path / "tracks.mcap")[SCENE_TOPIC][0][1].markers
    limbs = {list(SHAPES)[m.id] for m in markers if m.ns == scene.LIMBS_NS}
    assert "head" not in limbs and "torso" in limbs


def test_an_output_folder_that_is_a_file_is_a_voodoo_error(tmp_path):
    (tmp_path / "out").write_text("")
    with pytest.raises(VoodooError):
        with TrackWriter(tmp_path / "out", SHAPES):
            pass


def test_the_scenes_limb_mesh_is_the_frustum_meshs_to_the_bit():
    """``scene.limb_mesh`` builds the packed triangle corners from a template per segment
    count: the bytes of ``frustum_mesh``'s vertices at its triangles, for any shape."""
    from voodoo_cli.tracks import scene
    from voodoo_cli.tracks.cdr import pack_points

    rng = np.random.default_rng(3)
    for segments in (3, 12, 24):
        for _ in range(20):
            shape = tuple(float(v) for v in rng.uniform(0.01, 0.6, 5))
            vertices, triangles = frustum_mesh(*shape, segments=segments)
            packed, count = scene.limb_mesh(shape, segments)
            assert count == triangles.size
            assert packed == pack_points(vertices[triangles.reshape(-1)])


def test_quaternions_kernel_gives_scipys_bits_and_hands_it_the_rest():
    rotations = Rotation.random(20000, random_state=4).as_matrix()
    # every branch of Shepperd's choice: the trace and each diagonal entry largest
    axes = np.array([np.diag(d) for d in ([1, 1, 1], [1, -1, -1], [-1, 1, -1], [-1, -1, 1])], float)
    # off by more than scipy's 1e-12: it orthogonalises them first, and so must the writer
    skewed = rotations[:50] + np.random.default_rng(5).normal(0.0, 1e-8, (50, 3, 3))
    for matrices in (rotations, axes, skewed, np.concatenate([skewed[:3], rotations[:3]])):
        expected = Rotation.from_matrix(matrices).as_quat()
        expected = np.where(expected[:, 3:] < 0, -expected, expected)
        got = scene.quaternions(matrices)
        assert np.array_equal(got, expected)
        assert np.array_equal(got, scene.quaternions_reference(matrices))
    assert np.all(scene.quaternions(rotations)[:, 3] >= 0)
    assert scene.quaternions(np.zeros((0, 3, 3))).shape == (0, 4)
    with pytest.raises(ValueError):  # a reflection is no rotation, as scipy says
        scene.quaternions(np.diag([1.0, 1.0, -1.0])[None])
