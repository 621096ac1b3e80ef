"""ToF front-end: depth to points is exact, ranges and flying pixels are dropped, world pose applied."""

import numpy as np
import pytest
from test_frontends_scenes import Plane, Sphere, camera_model, look_at, render

from voodoo_cli.frontends.config import TofConfig
from voodoo_cli.frontends.tof import (
    camera_points_to_pixels,
    depth_to_camera_points,
    flying_pixels,
    tof_points,
    undistort_pixels,
    valid_depth_mask,
    valid_depth_mask_reference,
    world_points,
)
from voodoo_cli.frontends.tof import _world_points
from voodoo_cli.recording.frames import DepthImage, Transform

DISTORTION = np.array([-0.25, 0.08, 0.0015, -0.001, -0.01])


@pytest.mark.parametrize("d", [np.zeros(5), DISTORTION])
def test_depth_to_points_and_back_to_pixels_is_exact(d):
    cam = camera_model("tof", d=d)
    rng = np.random.default_rng(1)
    depth = rng.uniform(0.6, 7.0, size=(cam.height, cam.width)).astype(np.float32)
    mask = np.ones(depth.shape, dtype=bool)
    points = depth_to_camera_points(depth, cam, mask)
    v, u = np.mgrid[0 : cam.height, 0 : cam.width]
    pixels = camera_points_to_pixels(points, cam)
    assert np.abs(pixels - np.column_stack([u.ravel(), v.ravel()])).max() < 1e-6
    assert np.allclose(points[:, 2], depth.ravel())


def test_undistortion_bends_corner_rays_as_the_lens_does():
    cam = camera_model("tof", d=DISTORTION)
    corner = np.array([[0.0, 0.0]])
    straight = undistort_pixels(corner, cam.k, np.zeros(5))
    bent = undistort_pixels(corner, cam.k, cam.d)
    # barrel distortion (k1 < 0) pulls the corner inwards: its true ray lies further out
    assert np.linalg.norm(bent) > np.linalg.norm(straight) * 1.05


def test_range_limits_drop_near_and_far_returns():
    config = TofConfig()
    depth = np.full((20, 20), 3.0, dtype=np.float32)
    depth[:5] = 0.3
    depth[-5:] = 8.0
    depth[8, 8] = np.nan
    depth[9, 9] = 0.0
    mask = valid_depth_mask(depth, config)
    assert not mask[:5].any() and not mask[-5:].any()
    assert not mask[8, 8] and not mask[9, 9]
    assert mask[7:13, 12:].all()


def test_flying_pixels_between_surfaces_go_and_real_edges_stay():
    config = TofConfig()
    depth = np.full((40, 40), 4.0, dtype=np.float32)  # wall
    depth[10:30, 10:20] = 1.5  # a box in front, sharp edges
    depth[10:30, 20] = 2.7  # a column of mixed pixels at its right edge: on neither surface
    depth[10:30, 21] = 3.4
    flying = flying_pixels(depth, config)
    assert flying[11:29, 20].all() and flying[11:29, 21].all()
    assert not flying[10:30, 10:20].any()  # every box pixel, its corners and edges too
    assert not flying[:, 25:].any() and not flying[:8].any()


def test_flying_pixels_keep_a_steeply_slanted_surface():
    config = TofConfig()
    # a floor seen at a grazing angle: depth grows 1.5 % per row (a floor 3 m away seen from
    # 1.3 m height at f = 150 px), a smooth surface
    rows = 2.0 * 1.015 ** np.arange(60)
    depth = np.repeat(rows[:, None], 30, axis=1).astype(np.float32)
    assert not flying_pixels(depth, config).any()


def test_tof_points_lie_on_the_rendered_surfaces_in_world():
    cam = camera_model("tof", d=DISTORTION)
    pose = look_at((0.3, -0.2, 1.4), (0.0, 3.0, 1.0))
    wall = Plane((0, 4.0, 0), (0, -1, 0), (100, 100, 100))
    ball = Sphere((0.0, 2.5, 1.1), 0.3, (200, 50, 50))
    depth, _, _ = render([wall, ball], cam, pose)
    free = tof_points(DepthImage(0.0, "tof", depth, cam), pose, TofConfig(weight=0.7))
    on_wall = np.abs(free.points[:, 1] - 4.0)
    on_ball = np.abs(np.linalg.norm(free.points - [0.0, 2.5, 1.1], axis=1) - 0.3)
    assert np.minimum(on_wall, on_ball).max() < 1e-4
    assert (on_ball < 1e-4).sum() > 300 and free.source == "tof"
    # inverse-variance weights, 0.7 at 2 m: sigma = hypot(1 cm, 0.5 % of the depth z)
    z = (free.points - pose.translation) @ pose.rotation[:, 2]
    assert np.allclose(free.weights, 0.7 * 2e-4 / (1e-4 + (0.005 * z) ** 2))


def test_identity_pose_keeps_camera_coordinates():
    cam = camera_model("tof")
    depth = np.full((cam.height, cam.width), 2.0, dtype=np.float32)
    free = tof_points(DepthImage(0.0, "tof", depth, cam), Transform(np.eye(3), np.zeros(3)), TofConfig())
    centre = free.points[np.argmin(np.linalg.norm(free.points[:, :2], axis=1))]
    assert np.allclose(centre, [0, 0, 2.0], atol=0.01)
    assert len(free.points) == cam.width * cam.height


def test_no_return_at_all_gives_no_points():
    cam = camera_model("tof")
    depth = np.full((cam.height, cam.width), np.nan, dtype=np.float32)
    free = tof_points(DepthImage(0.0, "tof", depth, cam), Transform(np.eye(3), np.zeros(3)), TofConfig())
    assert free.points.shape == (0, 3) and free.weights.shape == (0,)


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_the_valid_mask_kernel_is_the_numpy_reference_to_the_bit(dtype):
    # surfaces with steps near the tolerance, no returns (NaN, 0), the range's ends, any settings
    rng = np.random.default_rng(4)
    for trial in range(6):
        config = TofConfig(edge_relative=rng.uniform(0.005, 0.05), edge_min_m=rng.uniform(0.005, 0.05),
                           min_surface_neighbours=int(rng.integers(1, 8)))
        depth = 2.0 + np.cumsum(rng.choice([0.0, 0.01, -0.02, 0.04, 0.3], (30, 40)), axis=0)
        depth = np.clip(depth + rng.normal(0.0, 0.01, depth.shape), 0.2, 9.0).astype(dtype)
        depth[rng.random(depth.shape) < 0.08] = np.nan
        depth[rng.random(depth.shape) < 0.05] = 0.0
        depth[0, :3] = [config.min_range_m, config.max_range_m, np.nextafter(dtype(config.max_range_m), dtype(9))]
        expected = valid_depth_mask_reference(depth, config)
        assert expected.any() and not expected.all()
        np.testing.assert_array_equal(valid_depth_mask(depth, config), expected)


@pytest.mark.parametrize("d", [np.zeros(5), DISTORTION])
def test_the_world_points_kernel_is_the_numpy_reference_to_the_bit(d):
    cam = camera_model("tof", d=d)
    rng = np.random.default_rng(8)
    depth = rng.uniform(0.6, 7.0, size=(cam.height, cam.width)).astype(np.float32)
    image = DepthImage(0, "tof", depth, cam)
    pose = look_at(np.array([0.3, -2.0, 1.4]), np.array([0.0, 0.0, 1.0]))
    mask = rng.random(depth.shape) < 0.6
    points, z = world_points(image, pose, mask)
    expected_points, expected_z = _world_points(image, pose, mask)
    assert len(z) == mask.sum() > 0
    assert np.array_equal(points, expected_points) and np.array_equal(z, expected_z)


def test_the_tof_points_split_into_free_and_body_points_to_the_bit():
    """``tof_measurements``: the free points are those of the valid background pixels and the
    body points those of the foreground, each in row-major order, with the numbers (points,
    weights) of the numpy reference of a pass over each part."""
    from voodoo_cli.frontends.sensor_model import point_weights, tof_sigma
    from voodoo_cli.frontends.tof import TofView, tof_measurements

    cam = camera_model("tof", d=DISTORTION)
    rng = np.random.default_rng(9)
    depth = rng.uniform(0.6, 7.0, size=(cam.height, cam.width)).astype(np.float32)
    image = DepthImage(0, "tof", depth, cam)
    pose = look_at(np.array([0.3, -2.0, 1.4]), np.array([0.0, 0.0, 1.0]))
    config = TofConfig(weight=0.7)
    valid = rng.random(depth.shape) < 0.8
    foreground = valid & (rng.random(depth.shape) < 0.3)
    free, body = tof_measurements(TofView(image, pose, valid, foreground), config)
    for part, mask in ((free, valid & ~foreground), (body, foreground)):
        points, z = _world_points(image, pose, mask)
        assert len(points) == mask.sum() > 0 and part.source == "tof"
        assert np.array_equal(part.points, points)
        assert np.array_equal(part.weights, point_weights(tof_sigma(z, config), config))
    alone, none = tof_measurements(TofView(image, pose, valid, None), config)
    assert none is None and np.array_equal(alone.points, _world_points(image, pose, valid)[0])
