"""voodoo render, geometry: projection to known pixels, near-plane clipping, panel scaling, the
frustum silhouette against a ray-cast mask and an analytic disc, painter's order."""

import cv2
import numpy as np
import pytest

from voodoo_cli.recording.frames import CameraModel, Transform
from voodoo_cli.render import draw
from voodoo_cli.render.projection import (
    NEAR,
    clip_to_near,
    look_at,
    pinhole_camera,
    project,
    project_camera,
    project_segments,
    scaled_camera,
)
from voodoo_cli.render.scene import PlacedLimbs, floor_grid, frustum_faces, line_relations, view_pose
from voodoo_cli.render.views import _paint_faces, draw_limbs, limb_silhouettes
from voodoo_cli.synth.cameras import Camera, pinhole
from voodoo_cli.tracker.measurements import LineRelations, Measurements
from voodoo_cli.tracker.model import rotation_from_vector


def _camera(width=80, height=60, f=70.0, d=(0.0, 0.0, 0.0, 0.0, 0.0)) -> CameraModel:
    k = np.array([[f, 0.0, 39.5], [0.0, f * 1.02, 29.5], [0.0, 0.0, 1.0]])
    return CameraModel("cam", width, height, k, np.array(d, dtype=float), np.eye(3), np.hstack([k, np.zeros((3, 1))]))


def _pose() -> Transform:
    return Transform(rotation_from_vector([0.2, -0.3, 0.1]), np.array([0.5, -0.2, 1.3]))


def _limbs(names, shapes, rotations, translations, lost=None) -> PlacedLimbs:
    n = len(names)
    return PlacedLimbs(tuple(names), np.array(shapes, dtype=float), np.array(rotations, dtype=float),
                       np.array(translations, dtype=float), np.zeros(n, bool) if lost is None else np.array(lost))


def test_known_point_lands_on_known_pixel():
    camera, pose = _camera(), _pose()
    cam_point = np.array([0.1, -0.05, 2.0])
    world = pose.apply(cam_point)
    uv, valid = project(world[None], camera, pose)
    assert valid[0]
    np.testing.assert_allclose(uv[0], [70 * 0.05 + 39.5, 70 * 1.02 * -0.025 + 29.5], atol=1e-9)


def test_points_behind_the_near_plane_are_invalid():
    uv, valid = project_camera(np.array([[0, 0, 1.0], [0, 0, NEAR / 2], [0.1, 0, -1.0]]), _camera())
    assert valid.tolist() == [True, False, False]
    assert np.all(np.isnan(uv[1:]))


def test_distortion_matches_plumb_bob_formula():
    d = (-0.2, 0.05, 0.001, -0.002, 0.01)
    camera = _camera(d=d)
    rng = np.random.default_rng(1)
    points = np.column_stack([rng.uniform(-0.4, 0.4, (50, 2)), rng.uniform(1.0, 3.0, 50)])
    uv, valid = project_camera(points, camera)
    assert valid.all()
    x, y = points[:, 0] / points[:, 2], points[:, 1] / points[:, 2]
    k1, k2, p1, p2, k3 = d
    r2 = x * x + y * y
    radial = 1 + k1 * r2 + k2 * r2 ** 2 + k3 * r2 ** 3
    xd = x * radial + 2 * p1 * x * y + p2 * (r2 + 2 * x * x)
    yd = y * radial + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y
    k = camera.k
    np.testing.assert_allclose(uv, np.column_stack([k[0, 0] * xd + k[0, 2], k[1, 1] * yd + k[1, 2]]), atol=1e-7)


def test_projection_agrees_with_the_generators_cameras():
    model = pinhole("left", 320, 240, 58.0)
    pose = look_at(np.array([0.0, 0.0, 1.4]), np.array([3.0, 0.5, 1.0]))
    points = np.array([[3.0, 0.5, 1.0], [2.5, -0.4, 0.2], [4.0, 1.0, 1.8]])
    theirs, _ = Camera(model, pose).project(points)
    ours, valid = project(points, model, pose)
    assert valid.all()
    np.testing.assert_allclose(ours, theirs, atol=1e-9)
    np.testing.assert_allclose(ours[0], [159.5, 119.5], atol=1e-9)  # the look-at point is the centre


def test_scaled_camera_maps_pixel_centres():
    camera, pose = _camera(), _pose()
    points = pose.apply(np.array([[0.1, 0.2, 2.0], [-0.3, 0.1, 1.5]]))
    uv, _ = project(points, camera, pose)
    scaled = scaled_camera(camera, (2.5, 3.0), (7.0, 4.0), 300, 200)
    uv2, _ = project(points, scaled, pose)
    np.testing.assert_allclose(uv2, (uv + 0.5) * [2.5, 3.0] - 0.5 + [7.0, 4.0], atol=1e-9)
    # the image's own corner pixel centres go where cv2.resize puts them
    image = np.zeros((60, 80), np.float32)
    image[0, 0] = image[59, 79] = 1.0
    big = cv2.resize(image, (200, 150), interpolation=cv2.INTER_LINEAR)
    assert big[0, 0] > 0.5 and big[149, 199] > 0.5


def test_clip_to_near_cuts_on_the_plane_and_keeps_the_line():
    a = np.array([[0.2, 0.1, -1.0], [0.0, 0.0, 2.0], [0, 0, -1.0]])
    b = np.array([[0.2, 0.5, 3.0], [1.0, 0.0, 3.0], [0, 0, -0.5]])
    a2, b2, keep = clip_to_near(a, b, 0.1)
    assert keep.tolist() == [True, True, False]
    assert a2[0, 2] == pytest.approx(0.1)
    t = (a2[0, 1:] - a[0, 1:]) / (b[0, 1:] - a[0, 1:])
    assert t[0] == pytest.approx(t[1])  # the cut end lies on the segment
    assert a2[0, 0] == a[0, 0]
    np.testing.assert_array_equal(a2[1], a[1])
    np.testing.assert_array_equal(b2[1], b[1])


def test_project_segments_drops_segments_behind_the_camera():
    camera = _camera()
    pose = Transform(np.eye(3), np.zeros(3))
    a, b = project_segments(np.array([[0, 0, 1.0], [0, 0, -2.0]]), np.array([[0, 0.1, 1.0], [0.1, 0, -1.0]]), camera, pose)
    assert len(a) == len(b) == 1


def _raycast_mask(camera: CameraModel, pose: Transform, limbs: PlacedLimbs, depth_range) -> np.ndarray:
    """Brute force: a pixel is covered where its centre ray passes inside a frustum."""
    v, u = np.mgrid[0:camera.height, 0:camera.width]
    k = camera.k
    rays = np.stack([(u - k[0, 2]) / k[0, 0], (v - k[1, 2]) / k[1, 1], np.ones(u.shape)], -1).reshape(-1, 3)
    t = np.linspace(*depth_range, 150)
    points = pose.apply((rays[:, None, :] * t[None, :, None]).reshape(-1, 3))
    covered = np.zeros(len(points), bool)
    for i in range(len(limbs)):
        a0, b0, a1, b1, length = limbs.shapes[i]
        local = (points - limbs.translation[i]) @ limbs.rotation[i]
        s = local[:, 2] / length
        a, b = a0 + s * (a1 - a0), b0 + s * (b1 - b0)
        covered |= (s >= 0) & (s <= 1) & ((local[:, 0] / a) ** 2 + (local[:, 1] / b) ** 2 <= 1)
    return covered.reshape(len(rays), len(t)).any(axis=1).reshape(camera.height, camera.width)


def _silhouette(camera, pose, limbs) -> np.ndarray:
    """Pixels whose centre lies inside one of the silhouette polygons (half-plane tests)."""
    v, u = np.mgrid[0:camera.height, 0:camera.width]
    centres = np.stack([u, v], -1).reshape(-1, 2).astype(float)
    covered = np.zeros(len(centres), bool)
    for hull in limb_silhouettes(limbs, camera, pose, 48)[0]:
        if hull is None:
            continue
        edge = np.roll(hull, -1, axis=0) - hull
        rel = centres[:, None, :] - hull[None, :, :]
        cross = edge[None, :, 0] * rel[..., 1] - edge[None, :, 1] * rel[..., 0]
        covered |= np.all(cross >= 0, axis=1) | np.all(cross <= 0, axis=1)
    return covered.reshape(camera.height, camera.width)


def test_frustum_silhouette_covers_the_ray_cast_image():
    camera = CameraModel("cam", 120, 90, np.array([[190.0, 0, 59.5], [0, 190.0, 44.5], [0, 0, 1]]), np.zeros(5),
                         np.eye(3), np.zeros((3, 4)))
    pose = Transform(np.eye(3), np.zeros(3))
    # an oblique, tapered, elliptic limb 2 m away and a second one crossing it
    limbs = _limbs(["l_upper_arm", "torso"],
                   [(0.08, 0.05, 0.05, 0.07, 0.5), (0.10, 0.15, 0.11, 0.17, 0.55)],
                   [rotation_from_vector([0.9, 0.6, 0.2]), rotation_from_vector([-0.4, 0.3, 0.0])],
                   [[-0.25, -0.1, 2.0], [0.2, -0.2, 2.3]])
    truth = _raycast_mask(camera, pose, limbs, (1.5, 3.0))
    ours = _silhouette(camera, pose, limbs)
    assert truth.sum() > 800
    iou = (truth & ours).sum() / (truth | ours).sum()
    assert iou > 0.95
    # every disagreement lies on the silhouette's edge (within a pixel of the true boundary)
    edge = cv2.dilate(truth.astype(np.uint8), np.ones((3, 3))) != cv2.erode(truth.astype(np.uint8), np.ones((3, 3)))
    assert not np.any((truth != ours) & ~edge)


def test_limb_seen_end_on_is_a_disc():
    camera = CameraModel("cam", 101, 101, np.array([[80.0, 0, 50.0], [0, 80.0, 50.0], [0, 0, 1]]), np.zeros(5),
                         np.eye(3), np.zeros((3, 4)))
    pose = Transform(np.eye(3), np.zeros(3))
    # a cylinder of radius 0.1 along the optical axis from 1.0 m to 1.5 m: the near cap bounds it
    limbs = _limbs(["head"], [(0.1, 0.1, 0.1, 0.1, 0.5)], [np.eye(3)], [[0.0, 0.0, 1.0]])
    ours = _silhouette(camera, pose, limbs)
    radius = 80.0 * 0.1 / 1.0
    v, u = np.mgrid[0:101, 0:101]
    r = np.hypot(u - 50.0, v - 50.0)
    assert ours[r < radius - 1].all()
    assert not ours[r > radius + 1].any()
    assert ours.sum() == pytest.approx(np.pi * radius ** 2, rel=0.05)


def test_limb_reaching_behind_the_camera_is_left_out():
    camera = _camera()
    pose = Transform(np.eye(3), np.zeros(3))
    limbs = _limbs(["head"], [(0.1, 0.1, 0.1, 0.1, 2.0)], [np.eye(3)], [[0.0, 0.0, -1.0]])
    assert not _silhouette(camera, pose, limbs).any()


def test_faces_have_outward_normals():
    limbs = _limbs(["torso"], [(0.10, 0.15, 0.11, 0.17, 0.55)], [rotation_from_vector([0.3, 0.2, 0.1])], [[1, 2, 3.0]])
    faces = frustum_faces(limbs, 16)
    centre = limbs.translation[0] + limbs.rotation[0][:, 2] * 0.275
    for polys, normals in ((faces.sides, faces.side_normal), (faces.caps, faces.cap_normal)):
        out = np.einsum("ij,ij->i", polys.mean(axis=1) - centre, normals)
        assert np.all(out > 0)
        np.testing.assert_allclose(np.linalg.norm(normals, axis=1), 1.0)


@pytest.mark.parametrize("order", [(0, 1), (1, 0)])
def test_painter_draws_the_nearer_limb_on_top(order):
    camera = pinhole_camera(120, 90, 60.0)
    eye = np.array([0.0, 0.0, 0.0])
    pose = look_at(eye, np.array([0.0, 0.0, 5.0]))
    # a thin blue limb 2 m away in front of a thick red one 4 m away, both through the centre
    across = rotation_from_vector([0.0, np.pi / 2, 0.0])  # limb z along world x
    names = ["l_upper_arm", "r_upper_arm"]
    translations = [[-0.4, 0.0, 2.0], [-0.8, 0.0, 4.0]]
    shapes = [(0.1, 0.1, 0.1, 0.1, 0.8), (0.6, 0.6, 0.6, 0.6, 1.6)]
    limbs = _limbs([names[i] for i in order], [shapes[i] for i in order], [across, across],
                   [translations[i] for i in order])
    panel = np.zeros((90, 120, 3), np.uint8)
    _paint_faces(panel, limbs, camera, pose, eye, 24)
    centre = panel[45, 60].astype(int)
    assert centre[2] > centre[0] + 50  # blue (the person's left) wins
    assert int(panel[45, 60 + 10, 0]) > int(panel[45, 60 + 10, 2]) + 50  # the far red limb shows beyond the blue one


def test_line_relations_use_the_point_on_the_ray_nearest_the_model_point():
    class P:
        points = {"sellion": np.array([2.0, 0.3, 1.6])}
        correspondences = None

    rel = LineRelations.make(["sellion", "nowhere"], [[0, 0, 1.4], [0, 0, 1.4]], [[1, 0, 0], [1, 0.1, 0]])
    on_ray, model = line_relations(P(), Measurements(line_relations=[rel]))
    np.testing.assert_allclose(on_ray, [[2.0, 0.0, 1.4]])
    np.testing.assert_allclose(model, [[2.0, 0.3, 1.6]])


def test_floor_grid_lies_on_the_floor_at_multiples_of_the_spacing():
    a, b = floor_grid(np.array([1.23, -0.4]), 1.0, 0.5)
    assert np.all(a[:, 2] == 0) and np.all(b[:, 2] == 0)
    ends = np.concatenate([a[:, :2], b[:, :2]])
    np.testing.assert_allclose(np.round(ends / 0.5) * 0.5, ends, atol=1e-12)
    assert len(a) == 4 + 4  # x in 0.5..2.0 and y in -1.0..0.5


def test_view_pose_keeps_distance_and_elevation():
    target = np.array([3.0, 1.0, 1.0])
    eye = view_pose(target, np.zeros(3), 40.0, 20.0, 3.8)
    assert np.linalg.norm(eye - target) == pytest.approx(3.8)
    assert np.degrees(np.arcsin((eye[2] - target[2]) / 3.8)) == pytest.approx(20.0)
    towards_robot = -target[:2] / np.linalg.norm(target[:2])
    side = (eye - target)[:2] / np.linalg.norm((eye - target)[:2])
    assert np.degrees(np.arccos(side @ towards_robot)) == pytest.approx(40.0)


def test_dots_are_drawn_whole_and_clipped_at_the_border():
    image = np.zeros((10, 10, 3), np.uint8)
    draw.draw_dots(image, np.array([[5.0, 5.0], [0.0, 0.0], [np.nan, 1.0]]), (255, 0, 0), 1)
    assert (image[..., 0] > 0).sum() == 9 + 4
    assert image[5, 5, 0] == 255 and image[4, 5, 0] == 255 and image[6, 6, 0] == 255


def test_limbs_are_filled_in_their_colour_and_lost_limbs_grey():
    camera = CameraModel("cam", 101, 101, np.array([[80.0, 0, 50.0], [0, 80.0, 50.0], [0, 0, 1]]), np.zeros(5),
                         np.eye(3), np.zeros((3, 4)))
    pose = Transform(np.eye(3), np.zeros(3))
    across = rotation_from_vector([0.0, np.pi / 2, 0.0])  # limb z along x: seen side on
    for lost, colour in ((False, draw.limb_colour("l_lower_arm")), (True, draw.LOST_COLOUR)):
        limbs = _limbs(["l_lower_arm"], [(0.1, 0.1, 0.1, 0.1, 0.6)], [across], [[-0.3, 0.0, 2.0]], [lost])
        panel = draw_limbs(np.zeros((101, 101, 3), np.uint8), limbs, camera, pose, 24, 1.0)
        np.testing.assert_array_equal(panel[50, 50], colour)
        assert not panel[10, 50].any()  # above the limb: 2 m away a 0.1 m radius is 4 px
