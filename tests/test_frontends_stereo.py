"""Stereo front-end: Q from the projection matrices, rectification of raw pairs, points vs truth."""

import cv2
import numpy as np
import pytest
from test_frontends_scenes import Plane, Sphere, render, stereo_rig

from voodoo_cli.errors import VoodooError
from voodoo_cli.frontends.config import StereoConfig
from voodoo_cli.frontends.stereo import (
    DisparityMatcher,
    StereoView,
    _kept_disparities,
    _kept_points,
    _range_disparities,
    _reproject,
    disparity_to_points,
    needs_rectification,
    rectify,
    reprojection_matrix,
    stereo_view,
    world_from_rectified,
)
from voodoo_cli.recording.frames import ColorImage


def _rotation(rx, ry, rz):
    return cv2.Rodrigues(np.array([rx, ry, rz], dtype=np.float64))[0]


def test_q_inverts_the_projection_of_both_cameras():
    left, right, _, _ = stereo_rig(baseline=0.12)
    rng = np.random.default_rng(0)
    points = np.column_stack([rng.uniform(-1, 1, 50), rng.uniform(-1, 1, 50), rng.uniform(0.6, 6, 50)])
    homogeneous = np.column_stack([points, np.ones(50)])
    pl = homogeneous @ left.p.T
    pr = homogeneous @ right.p.T
    ul, vl = pl[:, 0] / pl[:, 2], pl[:, 1] / pl[:, 2]
    ur = pr[:, 0] / pr[:, 2]
    back = np.column_stack([ul, vl, ul - ur, np.ones(50)]) @ reprojection_matrix(left, right).T
    assert np.allclose(back[:, :3] / back[:, 3:], points, atol=1e-9)


def test_q_agrees_with_opencv_reprojection():
    left, right, _, _ = stereo_rig()
    q = reprojection_matrix(left, right)
    disparity = np.full((240, 320), 12.5, dtype=np.float32)
    ours = disparity_to_points(disparity, q, StereoConfig())
    theirs = cv2.reprojectImageTo3D(disparity, q.astype(np.float32))
    assert np.allclose(ours, theirs, rtol=1e-5)


def _random_disparities(seed: int):
    """A slightly rotated rig's left camera and pose, its reprojection matrix, and a 240 x 320
    float32 disparity image drawn from ``seed``: values from -2 to 70 px (some beyond either end
    of the depth range), a fifth of them NaN. (left, pose_l, q, disparity)."""
    left, right, pose_l, _ = stereo_rig(r_left=_rotation(0.01, -0.02, 0.005))
    q = reprojection_matrix(left, right)
    rng = np.random.default_rng(seed)
    disparity = rng.uniform(-2.0, 70.0, size=(240, 320)).astype(np.float32)
    disparity[rng.random(disparity.shape) < 0.2] = np.nan
    return left, pose_l, q, disparity


def test_view_points_are_the_reprojected_image_moved_into_world():
    # the flat points of the kept pixels equal the (H, W, 3) reprojection with NaN, moved by the pose
    left, pose_l, q, disparity = _random_disparities(3)
    config = StereoConfig()
    image = disparity_to_points(disparity, q, config)
    kept = np.isfinite(image[..., 2])
    assert kept.any() and not kept.all()
    z = image[..., 2][kept]
    assert z.min() >= config.min_range_m and z.max() <= config.max_range_m
    # the range test on disparities drops exactly the depths outside the range
    with np.errstate(invalid="ignore", divide="ignore"):
        brute = cv2.reprojectImageTo3D(disparity, q)[..., 2]
    brute_kept = np.isfinite(disparity) & (brute >= config.min_range_m) & (brute <= config.max_range_m)
    assert np.array_equal(kept, brute_kept)
    index = _kept_disparities(disparity, q, config)
    pose = world_from_rectified(left, pose_l)
    points, depth = _reproject(disparity, index, q, np.column_stack([pose.rotation, pose.translation]))
    assert np.array_equal(index, np.flatnonzero(kept))
    assert np.allclose(depth, z, rtol=1e-12)
    assert np.allclose(points, pose.apply(image[kept]), atol=1e-9)
    view = StereoView(np.zeros((240, 320, 3), np.uint8), disparity, image[..., 2], points, index)
    assert np.array_equal(view.points_world[kept], points) and np.isnan(view.points_world[~kept]).all()
    mask = np.zeros((240, 320), dtype=bool)
    mask[50:120, 40:200] = True
    assert np.array_equal(view.points_in(mask), view.points_world[mask & kept])
    assert np.array_equal(view.points_at(np.flatnonzero(mask)), view.points_in(mask))
    assert view.points_at(np.array([disparity.size - 1, disparity.size + 5])).shape[1] == 3


def test_the_one_pass_kernel_gives_the_numpy_reprojection_to_the_bit():
    left, pose_l, q, disparity = _random_disparities(5)
    config = StereoConfig()
    d_near, d_far = _range_disparities(q, config)
    # values on the range's ends, and one float32 step either side of them
    ends = np.array([d_near, d_far], dtype=np.float32)
    disparity[0, :6] = np.concatenate([ends, np.nextafter(ends, np.inf), np.nextafter(ends, -np.inf)])
    pose = world_from_rectified(left, pose_l)
    to_world = np.column_stack([pose.rotation, pose.translation])
    index, points, z, depth = _kept_points(disparity, d_far, d_near, q, to_world[:, :3] @ q[:3], to_world)
    reference_index = _kept_disparities(disparity, q, config)
    reference_points, reference_z = _reproject(disparity, reference_index, q, to_world)
    assert 0 < len(index) < disparity.size
    assert np.array_equal(index, reference_index)
    assert np.array_equal(points, reference_points) and np.array_equal(z, reference_z)
    reference_depth = np.full(disparity.size, np.nan)
    reference_depth[reference_index] = reference_z
    assert np.array_equal(depth, reference_depth.reshape(disparity.shape), equal_nan=True)


def test_a_right_camera_without_baseline_is_one_clear_error():
    left, right, _, _ = stereo_rig()
    with pytest.raises(VoodooError, match="baseline"):
        reprojection_matrix(left, left)


def test_bad_matcher_settings_are_named():
    with pytest.raises(VoodooError, match="num_disparities"):
        DisparityMatcher(StereoConfig(num_disparities=40))
    with pytest.raises(VoodooError, match="mode"):
        DisparityMatcher(StereoConfig(mode="fast"))


WALL_NORMAL = np.array([0.5, -1.0, 0.0]) / np.sqrt(1.25)  # slanted: its disparity varies


def _scene():
    return [
        Plane((0, 4.0, 0), tuple(WALL_NORMAL), (90, 110, 150)),
        Plane((0, 0, 0), (0, 0, 1), (120, 120, 110)),
        Sphere((0.1, 2.2, 1.2), 0.3, (200, 140, 110)),
    ]


def _stereo_errors(match_scale: float = 1.0, **rig):
    """Stereo point errors: (N,) distances to the scene in metres and as disparity pixels.

    Also the fraction of pixels with a point and the view. A depth error e at depth z is a
    disparity error of f b e / z^2: the matcher's accuracy is a fraction of a pixel, so that is
    the scale-free figure to bound.
    """
    left, right, pose_l, pose_r = stereo_rig(**rig)
    _, rgb_l, _ = render(_scene(), left, pose_l, noise=2.0, seed=1)
    _, rgb_r, _ = render(_scene(), right, pose_r, noise=2.0, seed=2)
    view = stereo_view(
        ColorImage(0.0, "stereo_left", rgb_l, left),
        ColorImage(0.0, "stereo_right", rgb_r, right),
        pose_l,
        DisparityMatcher(StereoConfig(match_scale=match_scale)),
    )
    points = view.points
    to_wall = np.abs((points - [0, 4.0, 0]) @ WALL_NORMAL)
    to_floor = np.abs(points[:, 2])
    to_ball = np.abs(np.linalg.norm(points - [0.1, 2.2, 1.2], axis=1) - 0.3)
    metres = np.minimum(np.minimum(to_wall, to_floor), to_ball)
    z = (points - pose_l.translation) @ pose_l.rotation[:, 2]
    pixels = left.p[0, 0] * 0.09 * metres / z**2
    found = len(points) / (320 * 240)
    return {"m": metres, "px": pixels, "ball_m": to_ball[to_ball < 0.1], "found": found}, view


def _assert_accurate(errors, found=0.6):
    assert errors["found"] > found
    assert np.median(errors["px"]) < 0.2 and np.quantile(errors["px"], 0.9) < 0.4
    # the ball at ~1.9 m stands where a person would: a few centimetres at most
    assert len(errors["ball_m"]) > 2000 and np.median(errors["ball_m"]) < 0.015


def test_stereo_points_of_a_rectified_pair_lie_on_the_scene():
    errors, view = _stereo_errors()
    _assert_accurate(errors)
    assert view.left_rgb.shape == (240, 320, 3)


def test_raw_pair_with_distortion_and_rotation_is_rectified_first():
    r_left = _rotation(0.01, -0.02, 0.005)
    r_right = _rotation(-0.008, 0.015, -0.004)
    d = [-0.12, 0.03, 0.0005, -0.0005, 0.0]
    left, _, _, _ = stereo_rig(d=d, r_left=r_left, r_right=r_right)
    assert needs_rectification(left)
    errors, _ = _stereo_errors(d=d, r_left=r_left, r_right=r_right)
    _assert_accurate(errors, found=0.55)


def test_rectify_leaves_a_rectified_image_alone():
    left, _, _, _ = stereo_rig()
    rgb = np.zeros((240, 320, 3), dtype=np.uint8)
    assert rectify(ColorImage(0.0, "stereo_left", rgb, left)) is rgb


def test_featureless_pair_gives_no_false_points():
    left, right, pose_l, _ = stereo_rig()
    flat = np.full((240, 320, 3), 128, dtype=np.uint8)
    view = stereo_view(
        ColorImage(0.0, "stereo_left", flat, left),
        ColorImage(0.0, "stereo_right", flat, right),
        pose_l,
        DisparityMatcher(StereoConfig()),
    )
    # a uniform image has no unique match anywhere; whatever survives must still be in range
    points = view.points
    z = (points - pose_l.translation) @ pose_l.rotation[:, 2]
    assert len(points) < 0.05 * 320 * 240
    assert np.all((z >= 0.5 - 1e-9) & (z <= 7.5 + 1e-9))


def test_points_come_out_in_world_through_the_left_pose():
    # the same scene seen by a head moved and turned gives points on the same world surfaces
    errors, _ = _stereo_errors(position=(0.5, 0.2, 1.5), target=(0.0, 3.0, 1.0))
    _assert_accurate(errors)


def test_a_pair_matched_at_half_size_gives_a_point_per_two_by_two_pixels_on_the_scene():
    errors, view = _stereo_errors(match_scale=0.5)
    # a quarter of the points; a disparity step of the matched image is two pixels of the full
    # one, so the error bound in full-size pixels doubles
    assert 0.6 / 4 < errors["found"] <= 0.25
    assert np.median(errors["px"]) < 0.4 and np.quantile(errors["px"], 0.9) < 0.8
    assert len(errors["ball_m"]) > 2000 / 4 and np.median(errors["ball_m"]) < 0.03
    # full-size images aligned with the left image; each point's index a pixel of its depth
    assert view.disparity.shape == view.depth.shape == (240, 320)
    assert np.all(np.diff(view.index) > 0)
    assert np.all(np.isfinite(view.depth.ravel()[view.index]))
    # every full-size pixel of a kept matched pixel has its depth: four per point
    assert np.isfinite(view.depth).sum() == 4 * len(view.points)


def test_matcher_at_half_size_searches_half_the_disparities():
    matcher = DisparityMatcher(StereoConfig(num_disparities=64, min_disparity=2, match_scale=0.5))
    assert (matcher.num_disparities, matcher.min_disparity) == (32, 1)
    assert matcher.matched_shape((240, 320)) == (120, 160)
    with pytest.raises(VoodooError, match="match_scale"):
        DisparityMatcher(StereoConfig(match_scale=0.0))
