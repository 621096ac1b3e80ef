"""The session background: the room per depth pixel, the person in front of it, the floor.

Scenes are ray-cast (test_frontends_scenes): a back wall, a floor, a person-sized cabinet, and a
person (a box and a head) walking across or standing still; ToF noise as the ToF error model
states it (1 sigma = 0.5 % of the depth).
"""

from __future__ import annotations

import numpy as np
import pytest
from test_frontends_scenes import BODY, Box, Plane, Sphere, camera_model, look_at, render

from voodoo_cli.config import Config
from voodoo_cli.frontends.background import (
    background_depth,
    build_background,
    session_background,
    tof_view,
)
from voodoo_cli.frontends.config import FrontendConfig
from voodoo_cli.frontends.inputs import FrontEnds, parse_inputs
from voodoo_cli.recording.frames import DepthImage, Frame, Transform

CABINET = 5
CAMERA = camera_model("tof", 160, 124, 150.0)
POSE = look_at((0.0, 0.0, 1.4), (0.0, 4.0, 0.9))


def room(floor=None):
    return [
        Plane((0, 5.0, 0), (0, -1, 0), (90, 110, 150)),
        floor or Plane((0, 0, 0), (0, 0, 1), (120, 120, 110)),
        Box((1.0, 3.2, 0.0), (1.6, 3.8, 1.8), (150, 120, 90), CABINET),  # person-sized, beside them
    ]


def person(x, arm_z=None):
    """A person at ``x`` facing the camera; ``arm_z`` the bottom of an arm on their left side."""
    parts = [Box((x - 0.2, 2.8, 0.0), (x + 0.2, 3.05, 1.5), (60, 80, 60), BODY),
             Sphere((x, 2.92, 1.62), 0.11, (60, 80, 60), BODY)]
    if arm_z is not None:  # beside the torso, 1 cm behind its front: one surface with it
        parts.append(Box((x + 0.2, 2.81, arm_z), (x + 0.28, 3.0, arm_z + 0.6), (60, 80, 60), BODY))
    return parts


def noisy(depth, seed):
    rng = np.random.default_rng(seed)
    return (depth + rng.normal(0.0, 1.0, depth.shape) * 0.005 * depth).astype(np.float32)


def frames_of(scenes, pose=POSE, poses=None):
    """(image, pose) pairs and the person masks of the rendered scenes."""
    out, masks = [], []
    for i, scene in enumerate(scenes):
        p = poses[i] if poses is not None else pose
        depth, _, labels = render(scene, CAMERA, p)
        out.append((DepthImage(0.1 * i, "tof", noisy(depth, i), CAMERA), p))
        masks.append(labels == BODY)
    return out, masks


def walking(n=24):
    return [room() + person(x) for x in np.linspace(-1.2, 0.6, n)]


def precision_recall(found, truth, valid):
    truth = truth & valid
    tp = (found & truth).sum()
    return tp / max(found.sum(), 1), tp / max(truth.sum(), 1)


def test_background_recovers_wall_floor_and_cabinet_within_noise():
    frames, _ = frames_of(walking())
    model = build_background(frames, len(frames), FrontendConfig())
    assert model.static and model.frames == len(frames)
    true, _, labels = render(room(), CAMERA, POSE)
    known = np.isfinite(model.depth) & np.isfinite(true)
    assert known.mean() > 0.98
    within = np.abs(model.depth - true) <= 3 * 0.005 * true
    assert within[known].mean() > 0.99
    cabinet = known & (labels == CABINET)
    assert cabinet.sum() > 500 and within[cabinet].mean() > 0.99


def test_the_person_in_front_is_body_points_and_the_cabinet_is_not():
    config = FrontendConfig()
    frames, masks = frames_of(walking())
    model = build_background(frames, len(frames), config)
    for (image, pose), mask in list(zip(frames, masks))[::5]:
        view = tof_view(image, pose, config, model)
        precision, recall = precision_recall(view.foreground, mask, view.valid)
        assert precision > 0.9 and recall > 0.9, (precision, recall)
    _, _, labels = render(room(), CAMERA, POSE)
    assert not view.foreground[labels == CABINET].any()


def test_frontends_split_the_tof_cloud_into_body_and_free_points():
    config = FrontendConfig()
    frames, masks = frames_of(walking())
    model = build_background(frames, len(frames), config)
    image, pose = frames[10]
    frame = Frame(index=10, stamp=1.0, depth=image, world_from_camera={"tof": pose})
    m = FrontEnds(config, parse_inputs("tof"), model).measure(frame)
    (body,), (free,) = m.body, m.free
    n_valid = tof_view(image, pose, config, model).valid.sum()
    assert len(body.points) + len(free.points) == n_valid
    assert abs(len(body.points) - masks[10].sum()) < 0.1 * masks[10].sum()
    # the person stands 2.8 - 3.05 m away; the body points lie there, the cabinet's at 3.2 m do not
    assert np.all((body.points[:, 1] > 2.75) & (body.points[:, 1] < 3.1))
    assert m.floor is not None and abs(m.floor[1]) < 0.01
    # without the background (or for stereo-only inputs) everything stays free points
    assert not FrontEnds(config, parse_inputs("tof")).measure(frame).body
    assert FrontEnds(config, parse_inputs("stereo"), model).background is None


def test_a_person_standing_still_is_found_by_the_arm_they_move():
    # The torso never leaves its pixels, so per pixel it is background; the arm that moves is
    # foreground, and the torso is one surface with it.
    config = FrontendConfig()
    scenes = [room() + person(0.0, arm_z) for arm_z in 0.6 + 0.5 * np.sin(np.linspace(0, 6, 24))]
    frames, masks = frames_of(scenes)
    model = build_background(frames, len(frames), config)
    for (image, pose), mask in list(zip(frames, masks))[::6]:
        view = tof_view(image, pose, config, model)
        precision, recall = precision_recall(view.foreground, mask, view.valid)
        assert precision > 0.9 and recall > 0.8, (precision, recall)


def test_a_person_who_never_moves_is_background():
    # The documented limit: nothing in the session tells a still person from a cabinet.
    config = FrontendConfig()
    frames, masks = frames_of([room() + person(0.0)] * 12)
    model = build_background(frames, len(frames), config)
    view = tof_view(*frames[5], config, model)
    assert view.foreground.sum() < 0.01 * masks[5].sum()


def test_the_background_ignores_noise_beyond_the_surface():
    # Far outliers seen once or twice (multipath) are not the farthest surface seen often enough
    rng = np.random.default_rng(1)
    stack = (3.0 + rng.normal(0, 0.015, (40, 6, 8))).astype(np.float32)
    stack[3, 2, 2], stack[17, 2, 2] = 6.0, 5.2
    stack[:30, 4, 4] = 1.5  # a person stood here three quarters of the time: the wall is behind
    depth, noise = background_depth(stack, Config().frontends.tof, Config().frontends.background)
    assert np.allclose(depth, 3.0, atol=0.02)
    assert np.all(noise >= 0.015 * 0.7) and np.all(noise < 0.03)


def test_a_moving_sensor_gives_no_background_and_no_body_points():
    config = FrontendConfig()
    poses = [look_at((0.05 * i, 0.0, 1.4), (0.05 * i, 4.0, 0.9)) for i in range(8)]
    frames, _ = frames_of([room() + person(0.0)] * 8, poses=poses)
    model = build_background(frames, len(frames), config)
    assert not model.static and model.depth is None and "moving" in model.describe()
    image, pose = frames[3]
    frame = Frame(index=3, stamp=0.3, depth=image, world_from_camera={"tof": pose})
    m = FrontEnds(config, parse_inputs("tof"), model).measure(frame)
    assert not m.body and len(m.free[0].points) > 10000
    assert model.floor is not None  # the floor still comes from the first frame


@pytest.mark.parametrize("height, tilt_deg", [(0.0, 0.0), (0.06, 3.0), (-0.04, 8.0)])
def test_the_floor_is_found_at_its_height_and_tilt(height, tilt_deg):
    tilt = np.radians(tilt_deg)
    normal = np.array([0.0, np.sin(tilt), np.cos(tilt)])
    floor = Plane((0, 0, height), tuple(normal), (120, 120, 110))
    frames, _ = frames_of([room(floor) + person(x) for x in np.linspace(-1.2, 0.6, 12)])
    model = build_background(frames, len(frames), FrontendConfig())
    found = model.floor
    assert np.degrees(np.arccos(found.normal @ normal)) < 0.5
    assert abs(found.offset - height * normal[2]) < 0.01
    assert abs(float(found.height(np.array([[0.0, 3.0, height - 3.0 * np.tan(tilt)]]))[0])) < 0.01


def write_session(path, frames, moving=False):
    from voodoo_cli.recording.config import RecordingConfig
    from voodoo_cli.recording.writer import SessionWriter
    from voodoo_cli.synth.render import millimetres_from_depth

    config = RecordingConfig()
    with SessionWriter(path, config) as writer:
        writer.write_static_transforms(0.0, {"tof": frames[0][1]})
        for i, (image, pose) in enumerate(frames):
            stamp = 0.05 * (i + 1)
            if moving:
                writer.write_static_transforms(stamp, {"tof": pose})
            writer.write_camera_info(config.depth_info_topic, stamp, CAMERA)
            writer.write_image(config.depth_topic, stamp, "tof", millimetres_from_depth(image.depth), "16UC1")


def test_the_session_pre_pass_and_voodoo_info_see_a_static_sensor(tmp_path):
    from voodoo_cli.pipeline import track_steps
    from voodoo_cli.recording.info import describe_session
    from voodoo_cli.recording.session import Session

    frames, masks = frames_of(walking(16))
    write_session(tmp_path / "static.mcap", frames)
    config = Config()
    model = session_background(tmp_path / "static.mcap", config.recording, config.frontends)
    assert model.static and model.frames == 16 and model.floor is not None
    assert "sensor: static" in describe_session(tmp_path / "static.mcap", config.recording)
    steps = list(track_steps(Session.open(tmp_path / "static.mcap"), config, parse_inputs("tof")))
    body = [sum(len(b.points) for b in s.measurements.body) for s in steps]
    assert len(steps) == 16 and np.all(np.abs(np.array(body) - [m.sum() for m in masks])
                                       < 0.15 * np.array([m.sum() for m in masks]))
    assert all(s.measurements.floor is not None for s in steps)


def test_voodoo_info_says_when_the_sensor_moves(tmp_path):
    from voodoo_cli.recording.info import describe_session

    poses = [look_at((0.05 * i, 0.0, 1.4), (0.05 * i, 4.0, 0.9)) for i in range(6)]
    frames, _ = frames_of([room()] * 6, poses=poses)
    write_session(tmp_path / "moving.mcap", frames, moving=True)
    config = Config()
    text = describe_session(tmp_path / "moving.mcap", config.recording)
    (line,) = [x for x in text.splitlines() if x.startswith("sensor:")]
    assert "moving" in line and "tof" in line
    model = session_background(tmp_path / "moving.mcap", config.recording, config.frontends)
    assert not model.static and model.depth is None


def test_same_pose_tolerances():
    from voodoo_cli.frontends.background import same_pose
    from voodoo_cli.frontends.config import BackgroundConfig

    a = Transform(np.eye(3), np.zeros(3))
    turn = 0.004
    rotation = np.array([[np.cos(turn), -np.sin(turn), 0], [np.sin(turn), np.cos(turn), 0], [0, 0, 1]])
    assert same_pose(a, Transform(rotation, np.array([0.009, 0, 0])), BackgroundConfig())
    assert not same_pose(a, Transform(np.eye(3), np.array([0.011, 0, 0])), BackgroundConfig())
    assert not same_pose(a, Transform(rotation @ rotation, np.zeros(3)), BackgroundConfig())


def test_the_compiled_grow_candidates_are_the_numpy_reference_to_the_bit():
    """``grow_candidates`` (one compiled pass) gives the pixels of the numpy functions it
    replaced (the depth breaks, the heights above the floor, its background), with and
    without a floor, on frames of a tilted floor and at other break tolerances too."""
    from dataclasses import replace

    from voodoo_cli.frontends.background import (foreground_mask, grow_candidates,
                                                 grow_candidates_reference)
    from voodoo_cli.frontends.tof import valid_depth_mask

    config = FrontendConfig()
    tilted = Plane((0, 0, 0.05), (0.03, -0.02, 1.0), (120, 120, 110))
    scenes = [room(tilted) + person(0.0, arm_z) for arm_z in 0.6 + 0.5 * np.sin(np.linspace(0, 6, 12))]
    frames, _ = frames_of(scenes)
    model = build_background(frames, len(frames), config)
    assert model.floor is not None
    for tof in (config.tof, replace(config.tof, edge_min_m=0.004, edge_relative=0.03)):
        for image, pose in frames[::3]:
            valid = valid_depth_mask(image.depth, config.tof)
            seeds = foreground_mask(image.depth, valid, model.depth, model.noise, config.background)
            for background in (model, replace(model, floor=None, on_floor=None)):
                got = grow_candidates(image, pose, valid, seeds, background, tof, config.background)
                expected = grow_candidates_reference(image, pose, valid, seeds, background, tof,
                                                     config.background)
                assert 0 < expected.sum() < valid.sum()
                np.testing.assert_array_equal(got, expected)
