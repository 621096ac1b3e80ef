"""The wide set: deterministic plans, every category present, complete metadata, partial views
and second persons that are really there in the rendered images."""

import dataclasses

import numpy as np
import pytest
from typer.testing import CliRunner

from voodoo_cli.cli import app
from voodoo_cli.errors import VoodooError
from voodoo_cli.recording.session import Session
from voodoo_cli.skeleton import JOINT_INDEX, JOINT_NAMES
from voodoo_cli.synth.config import SynthConfig, WideSetConfig
from voodoo_cli.synth.generate import dataset_jobs, generate_planned, planned_frames, prepare_planned
from voodoo_cli.synth.plan import SecondPerson, realise_plan
from voodoo_cli.synth.room import box_footprint_distance, clear_of, room_boxes
from voodoo_cli.synth.scenarios import scenario
from voodoo_cli.synth.wide import deal, stereo_rate, wide_plans

CONFIG = SynthConfig()
J = JOINT_INDEX


@pytest.fixture(scope="module")
def plans():
    return wide_plans(CONFIG)


@pytest.fixture(scope="module")
def realised(plans):
    return [realise_plan(p, p.sensor_config(CONFIG)) for p in plans]


def pixels(joints: np.ndarray, camera) -> tuple[np.ndarray, np.ndarray]:
    """Pixel (u, v) (..., 2) and depth (...) of world joints (..., 3) in a ToF camera, computed
    from its camera_info-style matrices (not the generator's projection)."""
    cam = camera.world_from_camera.inverse().apply(joints.reshape(-1, 3))
    k = camera.model.k
    uv = np.stack([k[0, 0] * cam[:, 0] / cam[:, 2] + k[0, 2], k[1, 1] * cam[:, 1] / cam[:, 2] + k[1, 2]], axis=1)
    return uv.reshape(joints.shape[:-1] + (2,)), cam[:, 2].reshape(joints.shape[:-1])


def test_plans_are_deterministic_and_a_shorter_set_is_a_prefix(plans):
    again = wide_plans(CONFIG)
    assert again == plans
    short = wide_plans(dataclasses.replace(CONFIG, wide=dataclasses.replace(CONFIG.wide, sequences=7)))
    assert short == plans[:7]
    other = wide_plans(dataclasses.replace(CONFIG, seed=1))
    assert other != plans
    assert len({p.name for p in plans}) == len(plans) == CONFIG.wide.sequences


def test_a_planned_sequence_renders_the_same_bytes_twice():
    plan = wide_plans(dataclasses.replace(CONFIG, wide=dataclasses.replace(CONFIG.wide, sequences=3)))[2]
    assert plan.tof_width <= 176
    times = [0.5, 1.0]
    first = [r.frame.depth.depth.tobytes() + r.frame.left.rgb.tobytes() for r in planned_frames(plan, times_s=times)]
    again = [r.frame.depth.depth.tobytes() + r.frame.left.rgb.tobytes() for r in planned_frames(plan, times_s=times)]
    assert first == again


def test_deal_gives_every_option_once_per_round():
    cards = deal(["a", "b", "c"], 7, np.random.default_rng(0))
    assert sorted(cards[:3]) == sorted(cards[3:6]) == ["a", "b", "c"] and len(cards) == 7


def test_every_category_is_in_the_set(plans, realised):
    cats = {c for r in realised for c in r.metadata["categories"].split(",") if c}
    assert {"head_out_of_view", "legs_out_of_view", "upper_body_only", "enters_from_side", "second_person",
            "walk_toward", "walk_from_side", "start_arms_up", "start_arms_sideways", "room_bare",
            "room_one_box"} <= cats
    assert {p.room for p in plans} == {"bare", "one_box", "cluttered"}
    assert {p.camera for p in plans} == {c.name for c in CONFIG.wide.cameras}
    assert {(p.tof_width, p.tof_height) for p in plans} >= {(160, 120), (176, 144), (320, 240), (640, 480)}
    rates = {p.tof_rate_hz for p in plans}
    assert min(rates) == 15.0 and max(rates) == 30.0
    heights = [p.head_height_m for p in plans]
    pitches = [p.head_pitch_deg for p in plans]
    assert 0.8 <= min(heights) < 1.0 and 1.6 < max(heights) <= 1.8
    assert 0.0 <= min(pitches) < 5.0 and 20.0 < max(pitches) <= 25.0
    start = [r.motions[0].joints[0, 0, 0] for r in realised]
    assert min(start) < 1.3 and max(start) > 4.3
    upper = [p for p, r in zip(plans, realised) if r.metadata["upper_body_only"] == "true"]
    assert upper and all(p.distance_m <= CONFIG.wide.close_range_m[1] for p in upper if p.view == "upper_body")
    # Standing movements meet the view they were planned for.
    met = {"full": lambda f: f["head_out_of_view"] == f["legs_out_of_view"] == "false",
           "head_out": lambda f: f["head_out_of_view"] == "true",
           "legs_out": lambda f: f["legs_out_of_view"] == "true" and f["upper_body_only"] == "false",
           "upper_body": lambda f: f["upper_body_only"] == "true"}
    standing = [(p, r) for p, r in zip(plans, realised) if p.walk_path == "none"]
    assert sum(met[p.view](r.metadata) for p, r in standing) >= 0.9 * len(standing)


def test_stereo_runs_at_a_whole_fraction_of_the_tof_rate_up_to_the_maximum(plans):
    assert stereo_rate(30.0, 15.0) == 15.0 and stereo_rate(25.0, 15.0) == 12.5 and stereo_rate(15.0, 15.0) == 15.0
    for p in plans:
        ratio = p.tof_rate_hz / p.stereo_rate_hz
        assert abs(ratio - round(ratio)) < 1e-9 and p.stereo_rate_hz <= CONFIG.wide.stereo_max_rate_hz


def test_flagged_views_are_out_of_view_in_the_ground_truth(plans, realised):
    """Project every frame's ground-truth joints into the ToF camera: a flag holds in at least
    half of the frames, and a full view has everyone's joints in the image."""
    checked = {"head": 0, "legs": 0, "upper": 0}
    for p, r in zip(plans, realised):
        uv, z = pixels(r.motions[0].joints, p.head(CONFIG).tof)
        h, w = p.tof_height, p.tof_width
        above, below = uv[..., 1] < 0, uv[..., 1] > h - 1
        inside = (z > 0) & (uv[..., 0] >= 0) & (uv[..., 0] <= w - 1) & ~above & ~below
        if r.metadata["head_out_of_view"] == "true":
            checked["head"] += 1
            assert np.mean(above[:, J["skullbase"]] & above[:, J["skull_vertex"]]) >= 0.5, p.name
        else:
            assert np.mean(above[:, J["skullbase"]]) < 0.5, p.name
        if r.metadata["legs_out_of_view"] == "true":
            checked["legs"] += 1
            assert np.mean(below[:, J["l_knee"]] & below[:, J["r_knee"]] & below[:, J["l_ankle"]]) >= 0.5, p.name
        if r.metadata["upper_body_only"] == "true":
            checked["upper"] += 1
            assert np.mean(below[:, J["humanoid_root"]] & inside[:, J["skull_vertex"]]) >= 0.5, p.name
        if p.view == "full" and r.metadata["head_out_of_view"] == r.metadata["legs_out_of_view"] == "false":
            assert inside.all(axis=1).mean() >= 0.85, p.name
    assert min(checked.values()) >= 2


def test_head_out_of_view_is_cut_by_the_top_of_the_depth_image():
    rendered = list(planned_frames(scenario("head_out_of_view"), times_s=[0.0, 0.6]))
    for r in rendered:
        person = r.tof_labels > 0
        assert person[0].sum() >= 10  # the body runs out of the image at the top
        camera = r.frame.depth.camera
        cam = r.frame.world_from_camera[camera.frame_id].inverse().apply(
            np.array([r.frame.ground_truth["skullbase"], r.frame.ground_truth["skull_vertex"]]))
        assert np.all(camera.k[1, 1] * cam[:, 1] / cam[:, 2] + camera.k[1, 2] < 0)


def test_a_second_person_walks_across_behind_the_first():
    plan = dataclasses.replace(scenario("wall_split"), back_wall_m=None, name="second", duration_s=6.0,
                               second_person=SecondPerson(subject_index=1, distance_m=4.6, start_s=0.0,
                                                          speed_m_s=1.2, side=1.0))
    seq = prepare_planned(plan, CONFIG)
    (body, other), = seq.others
    uv, z = pixels(other.joints[:, J["humanoid_root"]], seq.head.tof)
    first_uv, first_z = pixels(seq.motion.joints[:, J["humanoid_root"]], seq.head.tof)
    # A frame where the second person's pelvis is in view, well beside the first person.
    ok = (uv[:, 0] > 3) & (uv[:, 0] < plan.tof_width - 4) & (np.abs(uv[:, 0] - first_uv[:, 0]) > 30)
    assert ok.any() and uv[0, 0] < 0 and uv[-1, 0] > plan.tof_width - 1  # from outside to outside
    k = int(np.flatnonzero(ok)[0])
    r = next(planned_frames(plan, times_s=[k / plan.tof_rate_hz]))
    u, v = np.round(uv[k]).astype(int)
    depth = r.frame.depth.depth
    patch = depth[v - 2:v + 3, u - 2:u + 3]
    assert np.nanmedian(patch) == pytest.approx(z[k], abs=0.25)
    assert np.nanmedian(patch) > first_z[k] + 1.0
    assert (r.tof_labels[v - 2:v + 3, u - 2:u + 3] > 0).all()
    # Without the second person that pixel sees the wall behind.
    alone = dataclasses.replace(plan, second_person=None)
    r0 = next(planned_frames(alone, times_s=[k / plan.tof_rate_hz]))
    assert np.nanmedian(r0.frame.depth.depth[v - 2:v + 3, u - 2:u + 3]) > np.nanmedian(patch) + 0.5
    assert set(r.frame.ground_truth) == set(JOINT_NAMES)  # ground truth is the first person's
    np.testing.assert_allclose(r.frame.ground_truth["humanoid_root"], seq.motion.joints[k, 0], atol=1e-9)


def test_kinect_640x480_camera_info_matches_the_image(tmp_path):
    plan = dataclasses.replace(scenario("upper_body_1m2"), camera="kinect_640x480", tof_width=640,
                               tof_height=480, name="kinect")
    path = generate_planned(tmp_path / "kinect.mcap", plan, CONFIG, frames=1)
    session = Session.open(path)
    frame = next(iter(session.frames()))
    camera = frame.depth.camera
    assert frame.depth.depth.shape == (480, 640) and (camera.width, camera.height) == (640, 480)
    fx = camera.k[0, 0]
    assert np.degrees(2 * np.arctan(320 / fx)) == pytest.approx(57.0, abs=0.01)
    assert camera.k[1, 1] == pytest.approx(fx) and (camera.k[0, 2], camera.k[1, 2]) == (319.5, 239.5)
    # A joint on the front of the body projects (through camera_info and /tf_static) onto a
    # pixel whose depth is the body's surface just in front of it.
    cam = frame.world_from_camera[camera.frame_id].inverse().apply(frame.ground_truth["vc7"][None])[0]
    u, v = (int(round(camera.k[0, 0] * cam[0] / cam[2] + camera.k[0, 2])),
            int(round(camera.k[1, 1] * cam[1] / cam[2] + camera.k[1, 2])))
    assert 0 <= u < 640 and 0 <= v < 480
    surface = np.nanmedian(frame.depth.depth[v - 3:v + 4, u - 3:u + 4])
    assert 0.0 < cam[2] - surface < 0.25
    meta = session.sequence
    assert (meta["camera_model"], meta["tof_width"], meta["tof_height"]) == ("kinect_640x480", "640", "480")


def test_metadata_records_every_draw_as_strings(tmp_path, plans, realised):
    i = next(k for k, p in enumerate(plans) if p.second_person is not None and p.tof_width <= 176)
    plan = plans[i]
    path = generate_planned(tmp_path / "w.mcap", plan, CONFIG, frames=2)
    meta = Session.open(path).sequence
    assert all(isinstance(v, str) for v in meta.values())
    keys = {"movement", "subject", "seed", "set", "set_index", "walk_path", "camera_model", "tof_width",
            "tof_height", "tof_rate_hz", "stereo_rate_hz", "head_height_m", "head_pitch_deg", "distance_m",
            "yaw_deg", "room", "view", "start_pose", "second_person", "second_person_subject",
            "head_out_of_view", "legs_out_of_view", "upper_body_only", "enters_from_side", "in_view_fraction",
            "categories", "motion_source"}
    assert keys <= set(meta)
    assert meta["set"] == "wide" and meta["set_index"] == str(i) and meta["second_person"] == "true"
    assert meta["camera_model"] == plan.camera and float(meta["head_height_m"]) == pytest.approx(plan.head_height_m, abs=1e-3)
    assert float(meta["head_pitch_deg"]) == pytest.approx(plan.head_pitch_deg, abs=0.05)
    assert float(meta["tof_rate_hz"]) == plan.tof_rate_hz and meta["room"] == plan.room
    assert meta["subject"] == f"subject{plan.subject_index:02d}" and meta["start_pose"] == plan.start_pose
    assert {k: meta[k] for k in realised[i].metadata} == realised[i].metadata
    frames = list(Session.open(path).frames())
    assert len(frames) == 2 and frames[0].depth.depth.shape == (plan.tof_height, plan.tof_width)
    pitch = np.degrees(np.arcsin(-frames[0].world_from_camera[frames[0].depth.camera.frame_id].rotation[2, 2]))
    assert pitch == pytest.approx(plan.head_pitch_deg, abs=1e-6)


def test_walks_go_towards_the_robot_and_in_from_the_side(plans, realised):
    toward = [r for p, r in zip(plans, realised) if p.walk_path == "toward"]
    side = [(p, r) for p, r in zip(plans, realised) if p.walk_path == "from_side"]
    assert toward and side
    for r in toward:
        x = r.motions[0].joints[:, J["humanoid_root"], 0]
        assert x[0] - x[-1] > 1.5 and x.min() >= 1.0 - 1e-6
        assert np.all(r.motions[0].orientations[:, 0, 0, 0] < -0.8)  # the torso faces the robot
    for p, r in side:
        assert r.metadata["enters_from_side"] == "true"
        assert abs(r.motions[0].joints[-1, 0, 1]) < abs(r.motions[0].joints[0, 0, 1]) - 1.0


def test_start_poses_hold_the_arms_up_or_out(plans, realised):
    poses = {"arms_up": 0, "arms_sideways": 0}
    for p, r in zip(plans, realised):
        j = r.motions[0].joints[0]
        if p.start_pose == "arms_up":
            poses["arms_up"] += 1
            assert j[J["l_wrist"], 2] > j[J["skull_vertex"], 2] and j[J["r_wrist"], 2] > j[J["skull_vertex"], 2]
        elif p.start_pose == "arms_sideways":
            poses["arms_sideways"] += 1
            span = np.linalg.norm(j[J["l_wrist"], :2] - j[J["r_wrist"], :2])
            assert span > 1.5 * np.linalg.norm(j[J["l_shoulder"], :2] - j[J["r_shoulder"], :2]) + 0.6
            assert abs(j[J["l_wrist"], 2] - j[J["l_shoulder"], 2]) < 0.25
    assert min(poses.values()) >= 3


def test_rooms_bare_one_box_and_nobody_walks_through_furniture(plans, realised):
    _, bare = room_boxes(3, "bare")
    _, one = room_boxes(3, "one_box")
    assert len(bare) == 1 and len(bare[0]) == 5 and len(one) == 2 and len(one[1]) == 1
    _, cluttered = room_boxes(3, "cluttered")
    table = cluttered[3]
    on_table = np.asarray(table[0][0][:2])[None]
    kept = clear_of(cluttered, on_table, 0.35)
    assert table not in kept and len(kept) == len(cluttered) - 1
    for r in realised:
        if not r.motions:
            continue
        floor = np.concatenate([m.joints[:, [J["humanoid_root"], J["l_ankle"], J["r_ankle"]], :2].reshape(-1, 2)
                                for m in r.motions])
        materials, groups = room_boxes(r.plan.room_seed, r.plan.room, back_min_m=floor[:, 0].max() + 0.8,
                                       half_width_min_m=np.abs(floor[:, 1]).max() + 0.6)
        back_wall = groups[0][2]  # floor, ceiling, back wall, side walls
        assert back_wall[0][0] > floor[:, 0].max() + 0.5
        for group in clear_of(groups, floor, 0.35)[1:]:
            assert all(box_footprint_distance(b, floor).min() > 0.35 for b in group)
    with pytest.raises(VoodooError, match="kitchen"):
        room_boxes(0, "kitchen")


def test_bad_wide_settings_are_one_line_errors():
    with pytest.raises(VoodooError, match="dance"):
        wide_plans(SynthConfig(wide=WideSetConfig(movements=["dance"])))
    with pytest.raises(VoodooError, match="at least one"):
        wide_plans(SynthConfig(wide=WideSetConfig(sequences=0)))
    with pytest.raises(VoodooError, match="sequence set"):
        dataset_jobs("out", SynthConfig(sequence_set="narrow"))


def test_cli_writes_the_wide_set(tmp_path):
    runner = CliRunner()
    result = runner.invoke(app, ["synth", str(tmp_path / "wide"), "--set", "wide", "--sequences", "1",
                                 "--duration", "0.2", "--workers", "1"])
    assert result.exit_code == 0, result.output
    written = sorted((tmp_path / "wide").glob("*.mcap"))
    assert [p.name for p in written] == [f"{wide_plans(CONFIG)[0].name}.mcap"]
    meta = Session.open(written[0]).sequence
    assert meta["set"] == "wide" and meta["duration_s"] == "0.2"
    result = runner.invoke(app, ["synth", str(tmp_path / "x"), "--set", "narrow"])
    assert result.exit_code != 0 and "narrow" in result.output and "Traceback" not in result.output


def test_the_wide_set_runs_in_worker_processes(tmp_path):
    from voodoo_cli.synth.generate import generate_dataset

    config = dataclasses.replace(CONFIG, sequence_set="wide",
                                 wide=dataclasses.replace(CONFIG.wide, sequences=2, duration_s=0.1))
    done = []
    paths = generate_dataset(tmp_path, config, workers=2, on_done=done.append)
    assert [p.name for p in paths] == [f"{p.name}.mcap" for p in wide_plans(config)] and sorted(done) == sorted(paths)
    assert [Session.open(p).sequence["set_index"] for p in paths] == ["0", "1"]


def test_nothing_in_the_room_stands_between_the_camera_and_the_person(plans, realised):
    from voodoo_cli.synth.render import Scene

    for p, r in zip(plans, realised):
        origin = p.head(CONFIG).tof.world_from_camera.translation
        targets = r.motions[0].joints[::10][:, [J["humanoid_root"], J["vc7"]]].reshape(-1, 3)
        hits = Scene(r.static).cast(origin, (targets - origin).astype(np.float32))
        assert np.all(hits.t > 0.999), p.name  # t along the ray: 1 is the joint itself
