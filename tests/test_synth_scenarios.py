"""The hand-made test scenes: each written to a session file and read back, with its known answer
checked in the depth image (back-projected through camera_info and /tf_static)."""

import numpy as np
import pytest

from voodoo_cli.errors import VoodooError
from voodoo_cli.recording.session import Session
from voodoo_cli.synth.scenarios import CABINET_SIZE_M, SCENARIOS, scenario, scenario_times, write_scenario


def world_points(frame) -> np.ndarray:
    """(N, 3) world points of a frame's valid depth pixels."""
    camera = frame.depth.camera
    depth = frame.depth.depth
    v, u = np.nonzero(np.isfinite(depth))
    z = depth[v, u].astype(np.float64)
    k = camera.k
    cam = np.stack([(u - k[0, 2]) / k[0, 0] * z, (v - k[1, 2]) / k[1, 1] * z, z], axis=1)
    return frame.world_from_camera[camera.frame_id].apply(cam)


def image_uv(frame, point: np.ndarray) -> np.ndarray:
    camera = frame.depth.camera
    cam = frame.world_from_camera[camera.frame_id].inverse().apply(np.asarray(point)[None])[0]
    return np.array([camera.k[0, 0] * cam[0] / cam[2] + camera.k[0, 2], camera.k[1, 1] * cam[1] / cam[2] + camera.k[1, 2]])


def frames_of(name, tmp_path, frames):
    path = write_scenario(name, tmp_path / f"{name}.mcap", frames=frames)
    session = Session.open(path)
    return session, list(session.frames())


def test_scenarios_are_named_and_unknown_ones_are_errors():
    assert set(SCENARIOS) == {"wall_split", "head_out_of_view", "upper_body_1m2", "arms_raised_start",
                              "walk_in_from_side", "nobody", "cabinet_beside"}
    assert scenario("wall_split") == scenario("wall_split")
    assert len(scenario_times("walk_in_from_side", 5)) == 5
    with pytest.raises(VoodooError, match="dance"):
        scenario("dance")


def test_wall_shows_left_and_right_of_the_person(tmp_path):
    session, frames = frames_of("wall_split", tmp_path, 2)
    assert session.sequence["scenario"] == "wall_split" and session.sequence["room"] == "bare"
    pelvis = frames[0].ground_truth["humanoid_root"]
    assert pelvis[:2] == pytest.approx([3.0, 0.0], abs=0.05)
    p = world_points(frames[0])
    band = p[(p[:, 2] > 0.6) & (p[:, 2] < 1.3)]
    person = band[np.abs(band[:, 0] - 3.0) < 0.4]
    assert len(person) > 100 and np.abs(person[:, 1]).max() < 0.5
    wall = band[np.abs(band[:, 0] - 4.0) < 0.1]
    assert (wall[:, 1] > 0.6).sum() > 100 and (wall[:, 1] < -0.6).sum() > 100
    assert len(band) - len(person) - len(wall) < 0.02 * len(band)  # nothing else at that height


def test_head_above_the_depth_image(tmp_path):
    session, frames = frames_of("head_out_of_view", tmp_path, 2)
    assert session.sequence["head_out_of_view"] == "true"
    for f in frames:
        assert image_uv(f, f.ground_truth["skullbase"])[1] < 0
        assert image_uv(f, f.ground_truth["vc7"])[1] > 0
        top = f.depth.depth[0]
        assert np.sum(top < 2.2) >= 10  # the body runs out of the top of the image, 1.9 m away


def test_upper_body_only_at_1m2(tmp_path):
    session, frames = frames_of("upper_body_1m2", tmp_path, 2)
    meta = session.sequence
    assert meta["upper_body_only"] == "true" and meta["camera_model"] == "kinect_320x240"
    f = frames[0]
    assert f.depth.depth.shape == (240, 320)
    assert f.ground_truth["humanoid_root"][0] == pytest.approx(1.2, abs=0.05)
    assert image_uv(f, f.ground_truth["humanoid_root"])[1] > 239
    u, v = image_uv(f, f.ground_truth["skull_vertex"])
    assert 0 <= u < 320 and 0 <= v < 240
    assert np.sum(f.depth.depth[-1] < 1.4) >= 40  # the torso runs out of the bottom


def test_arms_are_raised_from_the_first_frame(tmp_path):
    session, frames = frames_of("arms_raised_start", tmp_path, 3)
    assert session.sequence["start_pose"] == "arms_up"
    for f in frames:
        top = f.ground_truth["skull_vertex"][2]
        assert f.ground_truth["l_wrist"][2] > top + 0.2 and f.ground_truth["r_wrist"][2] > top + 0.2
    p = world_points(frames[0])
    above = p[(np.abs(p[:, 0] - 3.2) < 0.4) & (p[:, 2] > frames[0].ground_truth["skull_vertex"][2] + 0.15)]
    assert (above[:, 1] > 0.1).sum() > 10 and (above[:, 1] < -0.1).sum() > 10  # both arms are seen


def test_walk_in_from_outside_the_view(tmp_path):
    session, frames = frames_of("walk_in_from_side", tmp_path, 24)
    assert session.sequence["enters_from_side"] == "true"
    width = frames[0].depth.camera.width
    first, last = frames[0], frames[-1]
    u0 = image_uv(first, first.ground_truth["humanoid_root"])[0]
    u1 = image_uv(last, last.ground_truth["humanoid_root"])[0]
    assert u0 < 0 or u0 > width - 1
    assert 0 <= u1 <= width - 1
    near = lambda f: np.sum(np.linalg.norm(world_points(f)[:, :2] - f.ground_truth["humanoid_root"][:2], axis=1) < 0.4)
    assert near(first) == 0 and near(last) > 100


def test_nobody_in_the_room(tmp_path):
    session, frames = frames_of("nobody", tmp_path, 2)
    meta = session.sequence
    assert meta["subject"] == "none" and "nobody_in_view" in meta["categories"]
    assert all(f.ground_truth is None for f in frames) and len(frames) == 2
    assert np.isfinite(frames[0].depth.depth).mean() > 0.8  # the room is there


def test_cabinet_beside_the_person(tmp_path):
    session, frames = frames_of("cabinet_beside", tmp_path, 2)
    plan = scenario("cabinet_beside")
    (centre, size, _), = plan.boxes
    assert tuple(size) == CABINET_SIZE_M and session.sequence["extra_boxes"] == "1"
    p = world_points(frames[0])
    front = p[(np.abs(p[:, 0] - (centre[0] - size[0] / 2)) < 0.05) & (np.abs(p[:, 1] - centre[1]) < size[1] / 2 - 0.05)]
    assert len(front) > 200 and front[:, 2].max() == pytest.approx(size[2], abs=0.06)
    person = p[(np.abs(p[:, 0] - 3.3) < 0.4) & (np.abs(p[:, 1]) < 0.35) & (p[:, 2] > 0.3)]
    assert len(person) > 200
    assert frames[0].ground_truth["humanoid_root"][1] == pytest.approx(0.0, abs=0.05)
