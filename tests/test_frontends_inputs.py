"""Input selection (--inputs) and the FrontEnds pipeline, external keypoints and markers."""

import dataclasses

import numpy as np
import pytest
from test_frontends_scenes import make_frame, person_points, room

from voodoo_cli.errors import VoodooError
from voodoo_cli.frontends.config import ExternalConfig, FrontendConfig
from voodoo_cli.frontends.external import keypoint_relations, marker_relations, parse_external
from voodoo_cli.frontends.inputs import SOURCES, FrontEnds, parse_inputs
from voodoo_cli.frontends.tof import camera_points_to_pixels
from voodoo_cli.recording.frames import Frame, Transform
from voodoo_cli.tracker.measurements import FACE_POINT


@pytest.mark.parametrize(
    "text, sources, name",
    [
        ("3d", {"tof", "stereo"}, "3d"),
        ("2d", {"skin2d"}, "2d"),
        ("fused", set(SOURCES), "fused"),
        ("tof", {"tof"}, "tof"),
        (" Skin2D , tof ", {"tof", "skin2d"}, "tof+skin2d"),
        ("3d,skin2d,skin3d,external", set(SOURCES), "fused"),
        ("skin2d,skin2d", {"skin2d"}, "2d"),
    ],
)
def test_parse_inputs(text, sources, name):
    selection = parse_inputs(text)
    assert selection.sources == frozenset(sources) and selection.name == name
    assert all((s in selection) == (s in sources) for s in SOURCES)


@pytest.mark.parametrize("text", ["3d", "tof+skin2d", "stereo,skin3d,external", "fused"])
def test_a_selections_name_parses_back_to_it(text):
    selection = parse_inputs(text)
    assert parse_inputs(selection.name) == selection


@pytest.mark.parametrize("text", ["lidar", "tof,sonar", "", " , "])
def test_bad_inputs_name_the_valid_choices(text):
    with pytest.raises(VoodooError) as error:
        parse_inputs(text)
    message = str(error.value)
    assert "3d, 2d, fused" in message and "tof, stereo, skin2d, skin3d, external" in message
    assert "\n" not in message


def _kinds(m):
    return {
        "free": sorted(f.source for f in m.free),
        "limb": sorted({lp.limb for lp in m.limb}),
        "lines": sorted(lr.source for lr in m.line_relations),
        "points": sorted(pr.source for pr in m.point_relations),
    }


def test_each_selection_yields_exactly_its_sources():
    frame, _ = make_frame(room())
    previous = person_points()
    config = FrontendConfig()
    only_3d = _kinds(FrontEnds(config, parse_inputs("3d")).measure(frame, previous))
    assert only_3d == {"free": ["stereo", "tof"], "limb": [], "lines": [], "points": []}
    only_2d = _kinds(FrontEnds(config, parse_inputs("2d")).measure(frame, previous))
    assert only_2d == {"free": [], "limb": [], "lines": ["skin2d"], "points": []}
    fused = _kinds(FrontEnds(config, parse_inputs("fused")).measure(frame, previous))
    assert fused == {"free": ["stereo", "tof"], "limb": ["head", "l_lower_arm", "r_lower_arm"],
                     "lines": ["skin2d"], "points": []}


def test_tof_and_stereo_clouds_agree_where_both_see_the_person():
    frame, truth = make_frame(room())
    both = FrontendConfig()
    both = dataclasses.replace(both, stereo=dataclasses.replace(both.stereo, tof_fill_only=False))
    m = FrontEnds(both, parse_inputs("3d")).measure(frame)
    clouds = {f.source: f for f in m.free}
    # inverse-variance weights, 1.0 for a ToF point at 2 m (sigma = hypot(1 cm, 0.5 % of z))
    def depth(points, frame_id):
        pose = frame.world_from_camera[frame_id]
        return (points - pose.translation) @ pose.rotation[:, 2]

    tof_z = depth(clouds["tof"].points, "tof")
    assert np.allclose(clouds["tof"].weights, 2e-4 / (1e-4 + (0.005 * tof_z) ** 2))
    # stereo (f 300 px, baseline 9 cm, 0.2 px): sigma = hypot(1 cm, z^2 0.2 / 27), below ToF's
    stereo_z = depth(clouds["stereo"].points, "stereo_left")
    assert np.allclose(clouds["stereo"].weights, 2e-4 / (1e-4 + (stereo_z**2 * 0.2 / 27.0) ** 2))
    assert np.median(clouds["stereo"].weights) < 0.5 * np.median(clouds["tof"].weights)
    from scipy.spatial import cKDTree

    tof = clouds["tof"].points
    near = clouds["stereo"].points[np.linalg.norm(clouds["stereo"].points - [0, 2.45, 1.3], axis=1) < 0.5]
    distance, _ = cKDTree(tof).query(near)
    # the person at 2.3 - 2.6 m: stereo lies within a few centimetres of the ToF surface
    assert len(near) > 1000 and np.median(distance) < 0.03 and np.quantile(distance, 0.9) < 0.08
    # by default the ToF is the measurement where both see: stereo fills in only beyond it
    m = FrontEnds(FrontendConfig(), parse_inputs("3d")).measure(frame)
    stereo = next(f.points for f in m.free if f.source == "stereo")
    assert np.sum(np.linalg.norm(stereo - [0, 2.45, 1.3], axis=1) < 0.5) < 0.05 * len(near)


def test_a_frame_without_sensors_gives_empty_measurements():
    m = FrontEnds(FrontendConfig(), parse_inputs("fused")).measure(Frame(index=3, stamp=1.5))
    assert m.stamp == 1.5 and not (m.free or m.limb or m.line_relations or m.point_relations)


def test_a_camera_without_its_tf_is_one_clear_error():
    frame, _ = make_frame(room(), stereo=False)
    del frame.world_from_camera["tof"]
    with pytest.raises(VoodooError, match="world -> 'tof'"):
        FrontEnds(FrontendConfig(), parse_inputs("tof")).measure(frame)


def test_stereo_missing_one_image_adds_no_stereo_points_but_keeps_skin():
    frame, _ = make_frame(room(), tof=False)
    frame.right = None
    m = FrontEnds(FrontendConfig(), parse_inputs("fused")).measure(frame, person_points())
    assert not m.free and not m.limb and len(m.line_relations) == 1


# --- external inputs -------------------------------------------------------------------------


def test_external_keypoints_become_rays_through_the_named_points():
    frame, _ = make_frame(room(), tof=False)
    cam, pose = frame.left.camera, frame.world_from_camera["stereo_left"]
    truth = {"left_wrist": np.array([0.3, 2.4, 1.0]), "r_elbow": np.array([-0.3, 2.5, 1.2])}
    pixels = camera_points_to_pixels(pose.inverse().apply(np.array(list(truth.values()))), cam)
    message = {"type": "keypoints_2d", "frame_id": "stereo_left",
               "keypoints": [{"name": n, "u": float(u), "v": float(v), "confidence": c}
                             for n, (u, v), c in zip(truth, pixels, (0.8, 0.5))]
               + [{"name": "left_eye", "u": 10.0, "v": 10.0}]}
    lines = keypoint_relations(parse_external(message), frame, ExternalConfig())
    assert lines.model_points == ("l_wrist", "r_elbow")  # COCO name mapped, the eye dropped
    for point, o, d in zip(truth.values(), lines.origins, lines.directions):
        assert np.linalg.norm(np.cross(point - o, d)) < 1e-6
    assert np.allclose(lines.weights, [8.0, 5.0])


def test_external_keypoints_with_distortion_and_own_intrinsics():
    k = np.array([[500.0, 0, 320], [0, 500, 240], [0, 0, 1]])
    d = np.array([-0.3, 0.1, 0.0, 0.0, 0.0])
    pose = Transform(np.eye(3), np.array([0.0, 0.0, 1.0]))
    frame = Frame(index=0, stamp=0.0, world_from_camera={"det": pose})
    point = np.array([0.8, -0.5, 3.0])
    import cv2

    (uv,), _ = cv2.projectPoints(point.reshape(1, 1, 3), np.zeros(3), np.zeros(3), k, d)
    camera = {"k": k.ravel().tolist(), "d": d.tolist()}
    message = {"type": "keypoints_2d", "frame_id": "det", "camera": camera,
               "names": ["sellion"], "uv": uv.tolist()}
    lines = keypoint_relations(parse_external(message), frame, ExternalConfig())
    assert lines.model_points == (FACE_POINT,)
    assert np.linalg.norm(np.cross(pose.apply(point) - lines.origins[0], lines.directions[0])) < 1e-6


def test_external_markers_in_a_camera_frame_come_out_in_world():
    frame, _ = make_frame(room(), tof=False)
    pose = frame.world_from_camera["stereo_left"]
    local = np.array([[0.1, 0.2, 2.0], [0.0, 0.0, 1.0]])
    message = {"type": "markers_3d", "frame_id": "stereo_left",
               "markers": [{"name": "l_wrist", "position": local[0].tolist(), "confidence": 0.5},
                           {"name": "skull_vertex", "position": local[1].tolist(), "confidence": 0.05}]}
    points = marker_relations(parse_external(message), frame, ExternalConfig())
    assert points.model_points == ("l_wrist",)  # the second is below min_confidence
    assert np.allclose(points.points[0], pose.apply(local[0])) and np.allclose(points.weights, [15.0])


def test_external_messages_ride_on_the_frame_through_the_pipeline():
    frame, _ = make_frame(room(), tof=False, stereo=False)
    frame.external = [{"type": "markers_3d", "frame_id": "world", "names": ["vc7", "l_knee"],
                       "positions": [[0, 2.5, 1.45], [0.1, 2.5, 0.5]]}]
    m = FrontEnds(FrontendConfig(), parse_inputs("fused")).measure(frame)
    (points,) = m.point_relations
    assert points.model_points == ("vc7", "l_knee") and np.allclose(points.points[1], [0.1, 2.5, 0.5])
    assert not FrontEnds(FrontendConfig(), parse_inputs("3d")).measure(frame).point_relations


@pytest.mark.parametrize(
    "message, words",
    [
        ({"type": "imu", "frame_id": "world"}, "keypoints_2d, markers_3d"),
        ({"type": "markers_3d", "markers": []}, "frame_id"),
        ({"type": "markers_3d", "frame_id": "world", "markers": [{"name": "vc7"}]}, "lacks"),
        ({"type": "markers_3d", "frame_id": "world", "names": ["vc7"], "positions": [[0, 1]]}, "3 per entry"),
        ({"type": "keypoints_2d", "frame_id": "c", "names": ["vc7", "l_hip"], "uv": [[1, 2]]}, "differ"),
        ({"type": "keypoints_2d", "frame_id": "c", "names": ["vc7"], "uv": [["a", 2]]}, "numbers"),
        ({"type": "markers_3d", "frame_id": "world"}, "'markers'"),
        ("not a mapping", "mapping"),
    ],
)
def test_bad_external_messages_are_one_clear_error(message, words):
    with pytest.raises(VoodooError, match=words):
        parse_external(message)


def test_external_input_in_an_unknown_frame_is_one_clear_error():
    frame = Frame(index=0, stamp=0.0)
    marker = {"type": "markers_3d", "frame_id": "mocap", "names": ["vc7"], "positions": [[0, 0, 1]]}
    item = parse_external(marker)
    with pytest.raises(VoodooError, match="world -> mocap"):
        marker_relations(item, frame, ExternalConfig())
    item = parse_external({"type": "keypoints_2d", "frame_id": "cam9", "names": ["vc7"], "uv": [[1, 1]]})
    with pytest.raises(VoodooError, match="cam9"):
        keypoint_relations(item, frame, ExternalConfig())
