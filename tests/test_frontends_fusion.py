"""Fusion before the tracker: error-model weights, stereo checked against ToF, rays against the
3D data, and the floor found in the data used by the loop's floor cut."""

from __future__ import annotations

import dataclasses

import numpy as np
from test_frontends_scenes import camera_model, look_at

from voodoo_cli.frontends.config import FrontendConfig, StereoConfig, TofConfig
from voodoo_cli.frontends.fusion import stereo_measurements, supported_rays, tof_in_rectified
from voodoo_cli.frontends.sensor_model import point_weights, stereo_sigma, tof_sigma
from voodoo_cli.frontends.stereo import StereoView
from voodoo_cli.frontends.tof import TofView
from voodoo_cli.recording.frames import DepthImage, Transform
from voodoo_cli.tracker.measurements import LineRelations

TOF_CAMERA = camera_model("tof", 160, 124, 150.0)
TOF_POSE = look_at((0.0, 0.0, 1.3), (0.0, 3.0, 1.3))  # looks along +y: depth z = world y


def test_error_models_and_weights():
    tof, stereo = TofConfig(), StereoConfig()
    # ToF: hypot(1 cm, 0.5 % of z): 1.41 cm at 2 m (weight 1), 2.24 cm at 4 m (weight 0.4)
    assert np.isclose(tof_sigma(2.0, tof), np.sqrt(2) * 0.01)
    assert np.isclose(point_weights(tof_sigma(4.0, tof), tof), 0.4)
    assert np.isclose(point_weights(tof_sigma(2.0, tof), tof), 1.0)
    # stereo: z^2 * 0.2 px / (f B) grows with the square: at 3 m, f 300, B 0.09: 6.67 cm
    assert np.isclose(stereo_sigma(3.0, 300.0, 0.09, stereo), np.hypot(0.01, 9 * 0.2 / 27))
    # matched at half size, a disparity is known to half the full-size pixels: twice the noise
    half = dataclasses.replace(stereo, match_scale=0.5)
    assert np.isclose(stereo_sigma(3.0, 300.0, 0.09, half), np.hypot(0.01, 9 * 0.4 / 27))
    far = point_weights(stereo_sigma(np.array([1.0, 2.0, 4.0]), 300.0, 0.09, stereo), tof)
    assert far[0] > far[1] > 8 * far[2]


def wall_view(depth=3.0):
    """A ToF image of a wall ``depth`` m ahead, no return in its left quarter."""
    image = np.full((124, 160), depth, dtype=np.float32)
    image[:, :40] = np.nan
    valid = np.isfinite(image)
    return TofView(DepthImage(0.0, "tof", image, TOF_CAMERA), TOF_POSE, valid, None)


class _Camera:
    """The two camera attributes stereo_measurements reads (rectified focal, baseline)."""

    def __init__(self, f, baseline):
        self.p = np.array([[f, 0, 80.0, -f * baseline], [0, f, 62.0, 0], [0, 0, 1, 0]])
        self.k = self.p[:, :3]

    @property
    def baseline(self):
        return -self.p[0, 3] / self.p[0, 0]


def test_stereo_points_contradicting_the_tof_surface_are_dropped():
    config = FrontendConfig()
    config = dataclasses.replace(config, stereo=dataclasses.replace(config.stereo, tof_fill_only=False))
    # stereo points straight ahead (world y = depth) at x = 0.2 (seen by ToF) and x = -1.5 (in
    # the ToF's no-return quarter): on the wall, 40 cm in front, 40 cm behind
    ys = np.array([3.0, 2.6, 3.4, 3.0, 2.6])
    xs = np.array([0.2, 0.2, 0.2, -1.5, -1.5])
    points = np.column_stack([xs, ys, np.full(5, 1.3)])
    depth = np.full((124, 160), np.nan)
    depth.ravel()[:5] = ys  # the rectified camera is the ToF's: depth z = world y

    def view_of(points):
        return StereoView(np.zeros((124, 160, 3), np.uint8), np.zeros((124, 160)), depth, points, np.arange(5))

    view = view_of(points)
    left = right = _Camera(300.0, 0.09)
    free, body = stereo_measurements(view, TOF_POSE, left, right, wall_view(), None, config)
    # tolerance at 3 m: 3 * hypot(6.7 cm, 1.8 cm) = 21 cm: 40 cm off contradicts; no ToF: no verdict
    assert body is None
    kept = {tuple(np.round(p, 2)) for p in free.points}
    assert kept == {(0.2, 3.0, 1.3), (-1.5, 3.0, 1.3), (-1.5, 2.6, 1.3)}
    sigma = stereo_sigma(free.points[:, 1], 300.0, 0.09, config.stereo)
    assert np.allclose(free.weights, point_weights(sigma, config.tof))
    # a more accurate stereo head (10x the baseline) has a tighter tolerance: 10 cm off is out
    points[1, 1] = depth.ravel()[1] = 2.9
    wide = _Camera(300.0, 0.9)
    free, _ = stereo_measurements(view_of(points), TOF_POSE, wide, wide, wall_view(), None, config)
    assert not np.any(np.isclose(free.points[:, 1], 2.9) & np.isclose(free.points[:, 0], 0.2))
    # by default stereo only fills in where the ToF has no return: its no-return quarter
    free, _ = stereo_measurements(view_of(points), TOF_POSE, left, right, wall_view(), None, FrontendConfig())
    assert {tuple(np.round(p, 2)) for p in free.points} == {(-1.5, 3.0, 1.3), (-1.5, 2.6, 1.3)}
    # nor next to a return: one ToF pixel into the no-return quarter is the edge filter's gap
    edge = np.array([[(38.6 - 79.5) * 3.0 / 150.0, 3.0, 1.3]])
    edge_view = StereoView(np.zeros((124, 160, 3), np.uint8), np.zeros((124, 160)), depth, edge, np.arange(1))
    free, _ = stereo_measurements(edge_view, TOF_POSE, left, right, wall_view(), None, FrontendConfig())
    assert len(free.points) == 0
    uncovered = FrontendConfig()
    uncovered = dataclasses.replace(uncovered, stereo=dataclasses.replace(uncovered.stereo, tof_cover_px=0))
    free, _ = stereo_measurements(edge_view, TOF_POSE, left, right, wall_view(), None, uncovered)
    assert len(free.points) == 1
    # without a ToF image there is nothing to fill: every stereo point stays
    free, _ = stereo_measurements(view_of(points), TOF_POSE, left, right, None, None, FrontendConfig())
    assert len(free.points) == 5


def test_a_ray_pulling_its_model_point_into_free_space_weighs_less():
    config = FrontendConfig()
    origin = np.array([0.0, 0.0, 1.3])
    direction = np.array([0.1, 1.0, 0.0]) / np.linalg.norm([0.1, 1.0, 0.0])
    lines = LineRelations.make(["sellion", "l_metacarpal_phalanx_3"], [origin, origin],
                               [direction, direction], [30.0, 20.0])
    # the face on the ray at the wall (3 m): supported; the hand model 1 m in front of it: the
    # ray would pull it along free space the ToF saw through, 1 m from the data
    on_wall = origin + direction * 3.0 / direction[1]
    previous = {"sellion": on_wall + [0.0, 0.0, 0.02], "l_metacarpal_phalanx_3": on_wall - direction * 1.0}
    out = supported_rays(lines, previous, wall_view(), np.full(2, np.nan), np.array([0, 1.0, 0]), config)
    assert np.isclose(out.weights[0], 30.0)
    assert np.isclose(out.weights[1], 20.0 * (0.3 / 1.0) ** 2, rtol=0.02)
    # without ToF the blob's stereo depth is the data: the face blob at 2 m, 1 m before the model
    out = supported_rays(lines, previous, None, np.array([2.0, np.nan]), np.array([0, 1.0, 0]), config)
    assert np.isclose(out.weights[0], 30.0 * (0.3 / 1.0) ** 2, rtol=0.03) and out.weights[1] == 20.0
    # no last posture: nothing to pull, weights stay
    assert supported_rays(lines, None, wall_view(), np.full(2, np.nan), np.array([0, 1.0, 0]), config) is lines


def test_the_loop_cuts_the_floor_found_in_the_data():
    from voodoo_cli.config import Config
    from voodoo_cli.tracker.joints import Bands
    from voodoo_cli.tracker.loop import FrameInput, fit_frame
    from voodoo_cli.tracker.measurements import FreePoints, Measurements
    from voodoo_cli.tracker.model import BodyModel

    config = Config()
    model = BodyModel.from_config(config.model)
    rot, trans = model.standing_poses(np.array([0.0, 2.5]), -np.pi / 2)
    # points on the lower legs' surface between 12 and 18 cm above z = 0
    shin = [model.index["l_lower_leg"], model.index["r_lower_leg"]]
    rng = np.random.default_rng(0)
    local = np.column_stack([0.05 * np.cos(a := rng.uniform(0, 2 * np.pi, 200)), 0.05 * np.sin(a),
                             rng.uniform(0.0, 0.47, 200)])
    points = np.concatenate([local @ rot[i].T + trans[i] for i in shin])
    points = points[(points[:, 2] > 0.12) & (points[:, 2] < 0.18)]
    assert len(points) > 20

    def leg_points(floor):
        m = Measurements(free=[FreePoints.make(points)], floor=floor)
        result = fit_frame(model, Bands.of(model), rot, trans, FrameInput.gather(m, model), config.tracker)
        return result.n_points[shin].sum()

    assert leg_points(None) > 20  # above the fixed cut of 10 cm over z = 0
    assert leg_points((np.array([0.0, 0.0, 1.0]), 0.1)) == 0  # a floor at 10 cm: cut below 20 cm
    tilted = np.array([0.0, np.sin(0.05), np.cos(0.05)])
    assert leg_points((tilted, -1.0)) > 20  # a floor far below: nothing cut


def test_the_fixture_tof_camera_looks_along_y():
    # the tests above rely on it: depth z of the ToF camera is world y
    p = TOF_POSE.inverse().apply(np.array([[0.3, 2.5, 1.1]]))
    assert np.isclose(p[0, 2], 2.5)


def test_the_projection_kernel_agrees_with_opencv_on_a_distorted_camera():
    from voodoo_cli.frontends.fusion import _camera_args, _project
    from voodoo_cli.frontends.tof import camera_points_to_pixels

    camera = camera_model("tof", 160, 124, 150.0, d=[-0.25, 0.08, 0.001, -0.002, -0.01])
    pose = look_at((0.2, -0.1, 1.3), (0.0, 3.0, 1.0))
    view = TofView(DepthImage(0.0, "tof", np.ones((124, 160), np.float32), camera), pose,
                   np.ones((124, 160), bool), None)
    rng = np.random.default_rng(2)
    cam = np.column_stack([rng.uniform(-1.5, 1.5, (500, 2)), rng.uniform(0.8, 5.0, 500)])
    cam[:, :2] *= cam[:, 2:] * 0.5
    world = pose.apply(cam)
    depth, index = _project(world, *_camera_args(view))
    pixels = camera_points_to_pixels(cam, camera)
    u, v = np.floor(pixels[:, 0] + 0.5), np.floor(pixels[:, 1] + 0.5)
    inside = (u >= 0) & (u < 160) & (v >= 0) & (v < 124)
    assert 100 < inside.sum() < 500
    assert np.allclose(depth, cam[:, 2])
    assert np.array_equal(index[inside], (v * 160 + u)[inside].astype(int)) and np.all(index[~inside] == -1)


def test_the_tof_surface_drawn_into_the_rectified_image_keeps_the_nearest_and_the_background():
    # the rectified camera sits where the ToF camera is, at twice its focal length and size
    tof = wall_view(3.0)
    tof.image.depth[60:64, 100:104] = 2.0  # a box 1 m in front of the wall
    foreground = np.zeros(tof.valid.shape, dtype=bool)
    foreground[60:64, 100:104] = True  # the box moved during the session: not background
    view = TofView(tof.image, TOF_POSE, np.isfinite(tof.image.depth), foreground)
    k_rect = np.array([[300.0, 0, 159.0], [0, 300.0, 123.0], [0, 0, 1]])
    seen = tof_in_rectified(view, TOF_POSE.inverse(), k_rect, (248, 320))
    # a ToF pixel (u, v) is rectified pixel (2u, 2v) and its neighbour: depth and label carried
    assert np.isclose(seen.depth[2 * 30, 2 * 60], 3.0) and np.isclose(seen.depth[2 * 30 + 1, 2 * 60 + 1], 3.0)
    assert np.isclose(seen.depth[2 * 61, 2 * 101], 2.0) and not seen.background[2 * 61, 2 * 101]
    assert seen.background[2 * 30, 2 * 60]
    # the ToF's no-return quarter stays unknown, neither depth nor background
    assert np.all(np.isnan(seen.depth[:, :70])) and not seen.background[:, :70].any()
    # where the nearer box and the wall behind it fall on one pixel, the box is what is seen
    shifted = Transform(TOF_POSE.rotation, TOF_POSE.translation + TOF_POSE.rotation @ [0.05, 0, 0])
    seen = tof_in_rectified(view, shifted.inverse(), k_rect, (248, 320))
    box = np.isclose(seen.depth, 2.0)
    assert box.sum() >= 4 * 4 * 4 and not seen.background[box].any()
    # without a session background nothing is background
    plain = tof_in_rectified(tof, TOF_POSE.inverse(), k_rect, (248, 320))
    assert not plain.background.any() and np.isclose(plain.depth[2 * 61, 2 * 101], 2.0)
