"""The renderer: person at the right depth, ToF noise and flying pixels, clothing colours, and the
per-frame shortcut (only the body's rectangle is re-cast) against casting everything."""

import dataclasses

import cv2
import numpy as np
import pytest

from voodoo_cli.motion.motion import forward_kinematics, rot_z
from voodoo_cli.motion.subjects import make_subjects
from voodoo_cli.skeleton import JOINT_INDEX, JOINT_NAMES
from voodoo_cli.synth.body import SHIRT, TROUSERS, build_body
from voodoo_cli.synth.cameras import sensor_head
from voodoo_cli.synth.config import SensorHeadConfig, SynthConfig
from voodoo_cli.synth.render import REFERENCE_REFLECTIVITY, Renderer, Scene
from voodoo_cli.synth.room import _mesh, build_room
from voodoo_cli.synth.surface import Material, SurfaceMesh, merge

SUBJECTS = make_subjects(10, seed=0)


def neutral_pose(subject, distance=2.8, lateral=0.0, yaw=np.pi):
    """Standing straight, facing the robot, ``distance`` m in front of it: joints, orientations."""
    orient = np.repeat(rot_z(yaw)[None], 16, axis=0)
    joints = forward_kinematics(np.zeros((1, 3)), orient[None], subject.bone_lengths())[0]
    joints[:, 2] += subject.ankle_height_m - joints[JOINT_INDEX["l_ankle"], 2]
    joints[:, :2] += [distance, lateral]
    return joints, orient


def rngs(k=0):
    return [np.random.default_rng([k, c]) for c in range(3)]


def empty_mesh():
    return SurfaceMesh(np.zeros((0, 3), np.float32), np.zeros((0, 3), np.float32),
                       np.zeros((0, 2), np.float32), np.zeros((0, 3), np.uint32),
                       np.zeros(0, np.int32), np.zeros(0, np.uint8), ())


def flat_scene(boxes, reflectivity=REFERENCE_REFLECTIVITY):
    grey = Material("grey", (0.5, 0.5, 0.5), (0.5, 0.5, 0.5), "plain", grain=0.0,
                    ir_reflectivity=reflectivity)
    return _mesh([(np.asarray(c, float), np.asarray(s, float), 0.0, 0) for c, s in boxes], (grey,))


def level_config(**tof):
    """Sensor head looking straight ahead (so a wall at x = d is frontal, z-depth d)."""
    cfg = SynthConfig(head=SensorHeadConfig(pitch_deg=0.0, tof_offset_m=(0.0, 0.0, 0.0)))
    cfg.tof = dataclasses.replace(cfg.tof, **tof)
    return cfg


@pytest.fixture(scope="module")
def standing():
    cfg = SynthConfig()
    head = sensor_head(cfg.head, cfg.tof, cfg.stereo)
    subject = SUBJECTS[4]
    body = build_body(subject)
    joints, orient = neutral_pose(subject)
    renderer = Renderer(build_room(5), head, cfg)
    rendered = renderer.render(body.pose(joints, orient), rngs(), index=0, stamp=0.0, ground_truth=None)
    return cfg, head, body, joints, renderer, rendered


def test_joints_project_onto_the_person_in_front_of_them_by_less_than_the_body_radius(standing):
    cfg, head, body, joints, _, rendered = standing
    uv, z = head.tof.project(joints)
    px = np.round(uv).astype(int)
    true = rendered.tof_true_depth[px[:, 1], px[:, 0]]
    measured = rendered.frame.depth.depth[px[:, 1], px[:, 0]]
    labels = rendered.tof_labels[px[:, 1], px[:, 0]]
    noise = 3 * cfg.tof.noise_at_2m_m * 2.0  # 3 sigma of dark clothing at 3 m, generously
    assert np.all(labels > 0), dict(zip(JOINT_NAMES, labels))
    in_front = z - true
    assert np.all(in_front > 0), dict(zip(JOINT_NAMES, in_front))
    # Rays meet limbs obliquely (the head looks down at them), which lengthens the way through
    # the radius a little.
    allowed = 1.1 * body.joint_radius
    assert np.all(in_front < allowed), dict(zip(JOINT_NAMES, in_front - allowed))
    seen = np.isfinite(measured)
    assert seen.sum() >= 14
    assert np.all(np.abs(measured - true)[seen] < noise)


def test_left_image_shows_skin_at_the_face_and_hands(standing):
    *_, rendered = standing
    labels = rendered.left_labels
    assert {1, 2, 3, 4} <= set(np.unique(labels).tolist())
    # The person's left hand is on the image's right: the robot looks at the person's front.
    cols = {code: np.nonzero(labels == code)[1].mean() for code in (3, 4)}
    assert cols[3] > cols[4]


def test_sensor_noise_is_about_1cm_at_2m_and_grows_with_range():
    stds = {}
    for distance in (2.0, 4.0):
        cfg = level_config(dropout_rate=0.0)
        head = sensor_head(cfg.head, cfg.tof, cfg.stereo)
        wall = flat_scene([((distance + 0.05, 0.0, 1.4), (0.1, 20.0, 20.0))])
        renderer = Renderer(wall, head, cfg)
        errors = []
        for k in range(4):
            r = renderer.render(empty_mesh(), rngs(k), index=0, stamp=0.0, ground_truth=None, stereo=False)
            centre = (slice(52, 72), slice(70, 90))  # near the optical axis: frontal, r ~ z
            errors.append((r.frame.depth.depth - r.tof_true_depth)[centre].ravel())
        assert np.allclose(r.tof_true_depth, distance, atol=1e-4)
        stds[distance] = float(np.std(np.concatenate(errors)))
    assert stds[2.0] == pytest.approx(0.01, rel=0.12)
    assert stds[4.0] / stds[2.0] == pytest.approx(2.0, rel=0.15)


def edge_scene():
    """A board at 2 m covering the left half of the view in front of a wall at 4 m."""
    return flat_scene([((4.05, 0.0, 1.4), (0.1, 20.0, 20.0)), ((2.01, 5.0, 1.4), (0.02, 10.0, 10.0))])


@pytest.mark.parametrize("subsamples", [3, 1])
def test_flying_pixels_appear_at_depth_edges_only(subsamples):
    cfg = level_config(noise_at_2m_m=0.0, dropout_rate=0.0, edge_subsamples=subsamples)
    head = sensor_head(cfg.head, cfg.tof, cfg.stereo)
    r = Renderer(edge_scene(), head, cfg).render(empty_mesh(), rngs(), index=0, stamp=0.0,
                                                 ground_truth=None, stereo=False)
    depth, true = r.frame.depth.depth, r.tof_true_depth
    assert np.all(np.isfinite(depth))
    board = np.isclose(true, 2.0, atol=1e-3)
    near_edge = cv2.dilate(board.astype(np.uint8), np.ones((3, 3), np.uint8)) != cv2.erode(
        board.astype(np.uint8), np.ones((3, 3), np.uint8))
    flying = (depth > 2.05) & (depth < 3.95)
    # Flat areas: exactly the true depth, up to the millimetre quantisation.
    assert np.all(np.abs(depth - true)[~near_edge] <= 0.0006)
    assert not flying[~near_edge].any()
    if subsamples > 1:
        # The edge is a vertical line; the pixels it crosses mix board and wall.
        assert flying[near_edge].sum() >= 0.5 * head.tof.model.height
    else:
        assert not flying.any()


def test_clothing_pixels_are_not_skin_coloured_while_face_and_hands_are():
    cfg = SynthConfig()
    head = sensor_head(cfg.head, cfg.tof, cfg.stereo)
    renderer = Renderer(build_room(2), head, cfg)
    origin, directions = head.left.rays()
    for index in range(0, 10, 3):
        subject = SUBJECTS[index]
        template = build_body(subject)
        body = template.pose(*neutral_pose(subject, distance=2.4))
        image = renderer.render(body, rngs(index), index=0, stamp=0.0, ground_truth=None).frame.left.rgb
        hits = Scene(body).cast(origin, directions.reshape(-1, 3))
        material = np.where(hits.hit, template.material[np.maximum(hits.triangle, 0)], -1).reshape(image.shape[:2])
        ycrcb = cv2.cvtColor(image, cv2.COLOR_RGB2YCrCb).astype(int)
        # Chai and Ngan's skin region in YCrCb, a common skin-colour rule.
        skin = (ycrcb[..., 1] >= 133) & (ycrcb[..., 1] <= 173) & (ycrcb[..., 2] >= 77) & (ycrcb[..., 2] <= 127)
        labels = renderer.render(body, rngs(index), index=0, stamp=0.0, ground_truth=None).left_labels
        clothing = np.isin(material, [SHIRT, TROUSERS]) & (labels == 1)
        bare = np.isin(labels, [2, 3, 4])
        inner = cv2.erode(clothing.astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool)
        assert inner.sum() > 500
        assert skin[inner].mean() < 0.02, subject
        assert skin[cv2.erode(bare.astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool)].mean() > 0.5, subject


def test_rendering_only_the_body_rectangle_equals_casting_everything(standing):
    cfg, head, body, joints, renderer, rendered = standing
    mesh = body.pose(joints, np.repeat(rot_z(np.pi)[None], 16, axis=0))
    brute = Renderer(merge([renderer.static.mesh, mesh]), head, cfg).render(
        empty_mesh(), rngs(), index=0, stamp=0.0, ground_truth=None)
    np.testing.assert_array_equal(rendered.frame.depth.depth, brute.frame.depth.depth)
    np.testing.assert_array_equal(rendered.frame.left.rgb, brute.frame.left.rgb)
    np.testing.assert_array_equal(rendered.frame.right.rgb, brute.frame.right.rgb)
    np.testing.assert_array_equal(rendered.tof_labels, brute.tof_labels)
    np.testing.assert_array_equal(rendered.left_labels, brute.left_labels)


def test_dropouts_at_random_and_outside_the_range():
    cfg = level_config(dropout_rate=0.05)
    head = sensor_head(cfg.head, cfg.tof, cfg.stereo)
    lost = {}
    for distance in (0.4, 2.0, 8.0):
        wall = flat_scene([((distance + 0.05, 0.0, 1.4), (0.1, 40.0, 40.0))])
        r = Renderer(wall, head, cfg).render(empty_mesh(), rngs(), index=0, stamp=0.0,
                                             ground_truth=None, stereo=False)
        lost[distance] = float(np.mean(np.isnan(r.frame.depth.depth)))
    assert lost[2.0] == pytest.approx(0.05, abs=0.01)
    assert lost[0.4] == 1.0 and lost[8.0] == 1.0


def test_dark_surfaces_at_grazing_angles_give_no_return():
    cfg = SynthConfig()
    cfg.tof = dataclasses.replace(cfg.tof, dropout_rate=0.0)
    head = sensor_head(cfg.head, cfg.tof, cfg.stereo)
    # A dark floor seen from the head: the part 5 m away (within the range) is hit at a grazing
    # angle and returns too little light; the part below the robot returns enough.
    floor = flat_scene([((5.0, 0.0, -0.05), (10.0, 20.0, 0.1))], reflectivity=0.1)
    r = Renderer(floor, head, cfg).render(empty_mesh(), rngs(), index=0, stamp=0.0,
                                          ground_truth=None, stereo=False)
    near_rows, far_rows = slice(114, 124), slice(80, 84)
    assert np.nanmax(r.tof_true_depth[near_rows]) < 3.0
    assert 4.0 < np.nanmin(r.tof_true_depth[far_rows]) and np.nanmax(r.tof_true_depth[far_rows]) < 6.0
    lost = np.isnan(r.frame.depth.depth)
    assert lost[near_rows].mean() < 0.05 and lost[far_rows].mean() > 0.95


def test_stereo_pair_is_rectified_with_the_disparity_of_its_baseline():
    cfg = level_config()
    head = sensor_head(cfg.head, cfg.tof, cfg.stereo)
    plaster = Material("plaster", (0.7, 0.7, 0.65), (0.3, 0.3, 0.3), "blotches", scale_m=0.05, grain=0.2)
    wall = _mesh([(np.array([2.55, 0.0, 1.4]), np.array([0.1, 20.0, 20.0]), 0.0, 0)], (plaster,))
    r = Renderer(wall, head, cfg).render(empty_mesh(), rngs(), index=0, stamp=0.0, ground_truth=None)
    left = cv2.cvtColor(r.frame.left.rgb, cv2.COLOR_RGB2GRAY)
    right = r.frame.right.rgb[:, :, 0]
    matcher = cv2.StereoSGBM_create(minDisparity=0, numDisparities=32, blockSize=7)
    disparity = matcher.compute(left, right).astype(np.float32) / 16.0
    expected = head.left.model.p[0, 0] * cfg.stereo.baseline_m / 2.5
    centre = disparity[80:160, 100:220]
    assert np.median(centre[centre > 0]) == pytest.approx(expected, abs=0.25)
