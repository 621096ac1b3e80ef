"""tracks.mcap and tracks.csv: layout, Foxglove schema, read-back, whole-or-nothing files."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from scipy.spatial.transform import Rotation

from tracks_postures import KINDS, SHAPES, make_postures
from voodoo_cli.errors import VoodooError
from voodoo_cli.skeleton import JOINT_INDEX, JOINT_NAMES
from voodoo_cli.tracks import foxglove
from voodoo_cli.tracks.reader import read_track, read_track_poses
from voodoo_cli.tracks.writer import (
    CSV_COLUMNS,
    FIT_SCHEMA,
    FIT_TOPIC,
    JOINTS_TOPIC,
    LIMBS_TOPIC,
    SCENE_TOPIC,
    TrackWriter,
)

LOST = {3: ("l_lower_arm", "l_wrist"), 4: ("l_wrist",), 7: tuple(JOINT_NAMES)}


def _write(out: Path, postures, max_lines=50) -> None:
    with TrackWriter(out, SHAPES, max_lines=max_lines) as writer:
        writer.add_metadata("voodoo.sequence", {"movement": "walk", "subject": "s01"})
        for posture in postures:
            writer.write(posture)


@pytest.fixture(scope="module")
def written(tmp_path_factory):
    out = tmp_path_factory.mktemp("tracks")
    postures = make_postures(n=10, lost=LOST)
    _write(out, postures)
    return out, postures


def _messages(path: Path):
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        header = reader.get_header()
        summary = reader.get_summary()
        out = []
        for schema, channel, message in reader.iter_messages():
            out.append((schema, channel, message))
        decoded = list(reader.iter_decoded_messages(topics=[JOINTS_TOPIC, LIMBS_TOPIC]))
    return header, summary, out, decoded


def test_mcap_layout_topics_and_schemas(written):
    out, postures = written
    assert sorted(p.name for p in out.iterdir()) == ["tracks.csv", "tracks.mcap"]
    (out / "ordinary").touch()  # the outputs get the permissions of any file the user makes
    try:
        assert (out / "tracks.mcap").stat().st_mode == (out / "ordinary").stat().st_mode
        assert (out / "tracks.csv").stat().st_mode == (out / "ordinary").stat().st_mode
    finally:
        (out / "ordinary").unlink()
    header, summary, messages, _ = _messages(out / "tracks.mcap")
    assert header.profile == "ros2"
    by_topic = {c.topic: c for c in summary.channels.values()}
    assert set(by_topic) == {JOINTS_TOPIC, LIMBS_TOPIC, SCENE_TOPIC, FIT_TOPIC}
    expect = {
        JOINTS_TOPIC: ("cdr", "tf2_msgs/msg/TFMessage", "ros2msg"),
        LIMBS_TOPIC: ("cdr", "tf2_msgs/msg/TFMessage", "ros2msg"),
        SCENE_TOPIC: ("json", "foxglove.SceneUpdate", "jsonschema"),
        FIT_TOPIC: ("json", "voodoo.FitStatus", "jsonschema"),
    }
    for topic, (encoding, schema_name, schema_encoding) in expect.items():
        schema = summary.schemas[by_topic[topic].schema_id]
        assert (by_topic[topic].message_encoding, schema.name, schema.encoding) == (encoding, schema_name, schema_encoding)
    # One message per topic and frame, log_time = the frame's stamp.
    for topic in expect:
        times = [m.log_time for _, c, m in messages if c.topic == topic]
        assert times == [round(p.stamp * 1e9) for p in postures]
    scene_schema = summary.schemas[by_topic[SCENE_TOPIC].schema_id]
    assert json.loads(scene_schema.data) == foxglove.scene_update_schema()
    with open(out / "tracks.mcap", "rb") as f:
        metadata = {m.name: m.metadata for m in make_reader(f).iter_metadata()}
    assert metadata == {"voodoo.sequence": {"movement": "walk", "subject": "s01"}}


def test_tf_messages_hold_joints_and_limb_poses(written):
    out, postures = written
    _, _, _, decoded = _messages(out / "tracks.mcap")
    joints_msgs = [d for _, c, m, d in decoded if c.topic == JOINTS_TOPIC]
    limbs_msgs = [d for _, c, m, d in decoded if c.topic == LIMBS_TOPIC]
    assert len(joints_msgs) == len(limbs_msgs) == len(postures)
    for posture, jm, lm in zip(postures, joints_msgs, limbs_msgs):
        stamp_ns = round(posture.stamp * 1e9)
        assert [t.child_frame_id for t in jm.transforms] == [n for n in JOINT_NAMES if n in posture.joints]
        for t in jm.transforms:
            assert t.header.frame_id == "world"
            assert t.header.stamp.sec * 10**9 + t.header.stamp.nanosec == stamp_ns
            xyz = [t.transform.translation.x, t.transform.translation.y, t.transform.translation.z]
            assert xyz == list(posture.joints[t.child_frame_id])
        assert {t.child_frame_id for t in lm.transforms} == set(posture.limb_poses)
        for t in lm.transforms:
            pose = posture.limb_poses[t.child_frame_id]
            q = t.transform.rotation
            np.testing.assert_allclose(Rotation.from_quat([q.x, q.y, q.z, q.w]).as_matrix(), pose.rotation, atol=1e-12)
            assert [t.transform.translation.x, t.transform.translation.y, t.transform.translation.z] == list(pose.translation)


def test_scene_and_fit_messages_validate_against_their_schemas(written):
    jsonschema = pytest.importorskip("jsonschema")
    out, postures = written
    _, summary, messages, _ = _messages(out / "tracks.mcap")
    scene_schema = json.loads(next(s for s in summary.schemas.values() if s.name == "foxglove.SceneUpdate").data)
    fit_schema = json.loads(next(s for s in summary.schemas.values() if s.name == "voodoo.FitStatus").data)
    assert fit_schema == FIT_SCHEMA
    scenes = [json.loads(m.data) for _, c, m in messages if c.topic == SCENE_TOPIC]
    fits = [json.loads(m.data) for _, c, m in messages if c.topic == FIT_TOPIC]
    for posture, scene, fit in zip(postures, scenes, fits):
        jsonschema.validate(scene, scene_schema)
        jsonschema.validate(fit, fit_schema)
        sec, nsec = divmod(round(posture.stamp * 1e9), 10**9)
        entities = {e["id"]: e for e in scene["entities"]}
        assert {f"limb/{n}" for n in posture.limb_poses} <= set(entities)
        for e in scene["entities"]:
            assert e["frame_id"] == "world" and e["timestamp"] == {"sec": sec, "nsec": nsec}
        lines = entities["correspondences"]["lines"]
        assert all(line["type"] == foxglove.LINE_LIST and len(line["points"]) % 2 == 0 for line in lines)
        assert sum(len(line["points"]) for line in lines) <= 2 * 50
        # one list per kind in its colour; the rare kinds survive the subsampling whole
        by_color = {(c["r"], c["g"], c["b"], c["a"]): len(line["points"]) // 2 for line in lines for c in [line["color"]]}
        assert by_color[foxglove.KIND_COLORS["band"]] == 6
        assert by_color[foxglove.KIND_COLORS["point"]] == 2 and by_color[foxglove.KIND_COLORS["line"]] == 1
        assert len(lines) == 4  # free, band, point, line
        # the mesh is the limb's frustum placed by its pose
        torso = entities["limb/torso"]["triangles"][0]
        pose = posture.limb_poses["torso"]
        local = np.array([[p["x"], p["y"], p["z"]] for p in torso["points"]])
        q = torso["pose"]["orientation"]
        world = local @ Rotation.from_quat([q["x"], q["y"], q["z"], q["w"]]).as_matrix().T + list(torso["pose"]["position"].values())
        np.testing.assert_allclose(world, pose.apply(local), atol=1e-12)
        assert max(torso["indices"]) < len(torso["points"]) and len(torso["indices"]) % 3 == 0
        assert fit["iterations"] == posture.iterations and fit["converged"] == posture.converged
        for entry in fit["limbs"]:
            f = posture.fits[entry["limb"]]
            assert entry["n_points"] == f.n_points and entry["lost"] == f.lost
            assert (entry["residual"] is None) == (not np.isfinite(f.residual))
        assert fit["lost"] == [n for n, f in posture.fits.items() if f.lost]


def test_csv_equals_mcap_and_read_back(written):
    out, postures = written
    with open(out / "tracks.csv", newline="") as f:
        rows = list(csv.reader(f))
    assert tuple(rows[0]) == CSV_COLUMNS
    assert len(rows) == 1 + len(postures) * len(JOINT_NAMES)
    from_csv = read_track(out / "tracks.csv")
    from_mcap = read_track(out / "tracks.mcap")
    assert np.array_equal(from_csv.stamps, from_mcap.stamps)
    assert np.array_equal(from_csv.joints, from_mcap.joints, equal_nan=True)
    assert from_mcap.joints.shape == (len(postures), 16, 3)
    for f, posture in enumerate(postures):
        assert from_mcap.stamps[f] == pytest.approx(posture.stamp, abs=1e-6)
        for name in JOINT_NAMES:
            got = from_mcap.joints[f, JOINT_INDEX[name]]
            if name in posture.joints:
                assert list(got) == list(posture.joints[name])
            else:
                assert np.all(np.isnan(got))
    assert np.all(np.isnan(from_csv.joints[7]))  # a frame with no joint keeps its row and stamp
    assert np.array_equal(read_track(out).joints, from_mcap.joints, equal_nan=True)  # the folder
    poses = read_track_poses(out / "tracks.mcap")
    assert np.all(np.isnan(poses.limb_rotations["l_lower_arm"][3]))
    np.testing.assert_allclose(poses.limb_rotations["torso"][2], postures[2].limb_poses["torso"].rotation, atol=1e-12)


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
    vertices, triangles = foxglove.frustum_mesh(a0, b0, a1, b1, length, segments=n)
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
    keep = foxglove.fair_subsample(kinds, 100)
    assert len(keep) == 100 and len(np.unique(keep)) == 100
    got = {k: int(np.sum(kinds[keep] == k)) for k in np.unique(kinds)}
    assert got["band"] == 6 and got["point"] == 2 and got["line"] == 1
    assert abs(got["free"] - got["body"]) <= 1 and got["free"] + got["body"] == 91
    assert np.array_equal(foxglove.fair_subsample(kinds[:10], 100), np.arange(10))


def test_scene_update_schema_has_the_official_fields():
    schema = foxglove.scene_update_schema()
    assert schema["title"] == "foxglove.SceneUpdate"
    entity = schema["properties"]["entities"]["items"]
    assert list(entity["properties"]) == [
        "timestamp", "frame_id", "id", "lifetime", "frame_locked", "metadata",
        "arrows", "cubes", "spheres", "cylinders", "lines", "triangles", "texts", "models",
    ]
    line = entity["properties"]["lines"]["items"]
    assert list(line["properties"]) == ["type", "pose", "thickness", "scale_invariant", "points", "color", "colors", "indices"]
    assert [v["const"] for v in line["properties"]["type"]["oneOf"]] == [0, 1, 2]
    triangles = entity["properties"]["triangles"]["items"]
    assert list(triangles["properties"]) == ["pose", "points", "color", "colors", "indices"]
    assert triangles["title"] == "foxglove.TriangleListPrimitive"
    deletion = schema["properties"]["deletions"]["items"]
    assert list(deletion["properties"]) == ["timestamp", "type", "id"]
    assert set(KINDS) <= set(foxglove.KIND_COLORS)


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
    _, summary, messages, _ = _messages(tmp_path / "tracks.mcap")
    scene = [json.loads(msg.data) for _, c, msg in messages if c.topic == SCENE_TOPIC][1]
    mesh = next(e for e in scene["entities"] if e["id"] == "limb/l_lower_arm")["triangles"][0]
    ours = np.array([[p["x"], p["y"], p["z"]] for p in mesh["points"]])
    theirs, _ = model.limb_surface("l_lower_arm", n_around=24, n_rings=2)
    np.testing.assert_allclose(ours, theirs, atol=0.5 * 10.0 ** -foxglove.DRAW_DECIMALS)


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
    _, _, messages, _ = _messages(tmp_path / "tracks.mcap")
    scene = next(json.loads(m.data) for _, c, m in messages if c.topic == SCENE_TOPIC)
    assert "limb/head" not in {e["id"] for e in scene["entities"]}


def test_an_output_folder_that_is_a_file_is_a_voodoo_error(tmp_path):
    (tmp_path / "out").write_text("")
    with pytest.raises(VoodooError):
        with TrackWriter(tmp_path / "out", SHAPES):
            pass
