"""The Tracker API: initialisation, Posture, model changes between frames, lost limbs."""

import dataclasses

import numpy as np
import pytest
from test_tracker_scene import (CAMERA, background, clutter, ellipsoid_body, joint_errors, posed,
                                tof_cloud, true_points)

from voodoo_cli.config import Config
from voodoo_cli.errors import VoodooError
from voodoo_cli.recording.frames import Transform
from voodoo_cli.skeleton import JOINT_NAMES
from voodoo_cli.tracker.config import JointConfig
from voodoo_cli.tracker.initialise import candidate_clusters, find_start
from voodoo_cli.tracker.joints import Bands
from voodoo_cli.tracker.loop import KINDS
from voodoo_cli.tracker.measurements import BodyPoints, FreePoints, Measurements
from voodoo_cli.tracker.model import BodyModel, Limb, make_joint
from voodoo_cli.tracker.tracker import Tracker


def cloud_of(model, rot, trans, seed=0, extra=None):
    mesh = ellipsoid_body(model, rot, trans) + background()
    if extra is not None:
        mesh += extra
    return tof_cloud(mesh, np.random.default_rng(seed), outliers=0.02)


def frame(cloud, stamp=0.0):
    return Measurements(stamp=stamp, free=[FreePoints.make(cloud, source="tof")],
                        viewpoints={"tof": CAMERA})


def test_nothing_is_output_before_a_person_is_found():
    tracker = Tracker(Config())
    posture = tracker.step(frame(tof_cloud(background(), np.random.default_rng(0)), 1.5))
    assert posture.stamp == 1.5 and not posture.initialised
    assert posture.joints == {} and posture.limb_poses == {}
    assert tracker.step(Measurements()).initialised is False


def test_automatic_initialisation_finds_place_height_and_facing():
    """4 m away the feet and the top of the head are in view: the scale comes from the extent."""
    person = BodyModel.from_config(Config().model).scaled(1.1)
    yaw = float(np.arctan2(-4.0, -0.3))  # facing the robot at the origin
    rot, trans = person.standing_poses((0.3, 4.0), yaw)
    cloud = cloud_of(person, rot, trans)
    start = find_start(frame(cloud), Config().tracker, BodyModel.from_config(Config().model))
    assert start is not None and start.score > 0.8
    assert start.model.scale == pytest.approx(1.1, abs=0.05)
    assert np.linalg.norm(start.translation[0, :2] - [0.3, 4.0]) < 0.1
    facing = start.rotation[0][:, 0]
    assert abs(np.arctan2(facing[1], facing[0]) - yaw) < np.radians(10)

    tracker = Tracker(Config())
    posture = tracker.step(frame(cloud))
    # the test body is ellipsoids inscribed in the limbs' frustums: rays pass its tapered ends
    # where the model claims body, so even the exact pose scores about 0.71; it must stay
    # above the loss check's bound (the joints are checked against the truth below)
    assert posture.initialised and posture.score > Config().tracker.loss_min_score
    for k in range(1, 4):
        posture = tracker.step(frame(cloud_of(person, rot, trans, seed=k), k / 15))
    errors = joint_errors(posture, true_points(person, rot, trans))
    assert np.mean(list(errors.values())) < 0.06


def test_the_person_is_told_from_walls_floor_furniture_and_a_cabinet():
    import open3d as o3d
    model = BodyModel.from_config(Config().model)
    rot, trans = model.standing_poses((-0.45, 3.0), -np.pi / 2)
    # a cabinet of a person's size, nearer than the person and so with more points
    cabinet = o3d.geometry.TriangleMesh.create_box(0.7, 0.4, 1.8).translate((0.1, 2.0, 0.0))
    cloud = cloud_of(model, rot, trans, extra=clutter() + cabinet)
    clusters = [c for c, _ in candidate_clusters(cloud, np.ones(len(cloud)), Config().tracker,
                                                 remove_planes=True)]
    assert len(clusters) >= 2 and np.median(clusters[0][:, 0]) > 0.1  # the cabinet is larger
    start = find_start(frame(cloud), Config().tracker, model)
    assert np.linalg.norm(start.translation[0, :2] - [-0.45, 3.0]) < 0.1
    # the room without them: nobody (without a background model a person-sized box alone
    # is not rejected from one frame, see test_tracker_start)
    empty_room = tof_cloud(background() + clutter(), np.random.default_rng(0))
    assert find_start(frame(empty_room), Config().tracker, model) is None


def test_posture_carries_every_joint_point_pose_fit_and_correspondence():
    config = Config()
    config.tracker.initialisation = "config"
    config.tracker.start_position = (0.0, 3.0)
    tracker = Tracker(config)
    rot, trans = tracker.model.standing_poses((0.0, 3.0), config.tracker.start_yaw)
    posture = tracker.step(frame(cloud_of(tracker.model, rot, trans), 0.25))
    assert posture.stamp == 0.25 and posture.iterations >= 1
    assert tuple(posture.joints) == JOINT_NAMES
    assert set(posture.points) == set(tracker.model.point_locations)
    assert set(posture.limb_poses) == set(posture.fits) == set(tracker.model.names)
    assert all(isinstance(t, Transform) for t in posture.limb_poses.values())
    c = posture.correspondences
    assert c.data.shape == c.model.shape and len(c.limb) == len(c.kind) == len(c.data)
    assert set(c.kind) <= set(KINDS) and {"free", "band"} <= set(c.kind)
    # a joint on two limbs is the mean of both limbs' points
    i, j = tracker.model.index["l_upper_arm"], tracker.model.index["l_lower_arm"]
    up = tracker.model.limbs[i].points["l_elbow"]
    expected = 0.5 * (posture.limb_poses["l_upper_arm"].apply(up)
                      + posture.limb_poses["l_lower_arm"].translation)
    np.testing.assert_allclose(posture.joints["l_elbow"], expected, atol=1e-12)
    assert all(f.n_points > 10 and f.residual < 0.03 and not f.lost for f in posture.fits.values())


def tracked(bends=None, **settings):
    config = Config()
    config.tracker.initialisation = "config"
    config.tracker.start_position = (0.0, 3.0)
    for k, v in settings.items():
        setattr(config.tracker, k, v)
    tracker = Tracker(config)
    return tracker, config


def test_scale_and_limbs_change_between_frames():
    tracker, config = tracked()
    yaw = config.tracker.start_yaw
    person = tracker.model
    rot, trans = person.standing_poses((0.0, 3.0), yaw)
    for k in range(3):
        tracker.step(frame(cloud_of(person, rot, trans, seed=k)))
    # a new global scale: limbs keep their orientation, the torso its place
    tracker.model = tracker.model.scaled(1.05)
    posture = tracker.step(frame(cloud_of(person, rot, trans, seed=5)))
    assert tracker.model.scale == 1.05 and posture.iterations >= 1
    assert np.max(Bands.of(tracker.model).gaps(tracker.rotation, tracker.translation)) < 0.03
    # a held object: a box in the left hand becomes a limb of its own
    model = tracker.model
    hand = model.limbs[model.index["l_lower_arm"]]
    box = Limb("held_box", "l_lower_arm", (0.12, 0.12), (0.12, 0.12), 0.25,
               Transform(np.eye(3), np.array([0.0, 0.0, hand.length])),
               {"l_metacarpal_phalanx_3": np.zeros(3)})
    tracker.model = model.with_limb(box, make_joint(
        JointConfig("l_metacarpal_phalanx_3", "l_lower_arm", "held_box"), hand, box))
    b = tracker.model.index["held_box"]
    box_mesh = _box_mesh(tracker.rotation[b], tracker.translation[b], 0.12, 0.25)
    for k in range(3):
        posture = tracker.step(frame(cloud_of(person, rot, trans, seed=10 + k, extra=box_mesh)))
    assert posture.fits["held_box"].n_points > 10
    assert "held_box" in posture.limb_poses
    # and removed again, with the arm
    tracker.model = tracker.model.without_limb("l_upper_arm")
    posture = tracker.step(frame(cloud_of(person, rot, trans, seed=20)))
    assert "l_elbow" not in posture.joints and "held_box" not in posture.limb_poses
    # the shoulder stays: the torso carries it too
    assert set(JOINT_NAMES) - set(posture.joints) == {"l_elbow", "l_wrist"}


def _box_mesh(rot, trans, half, length):
    import open3d as o3d
    box = o3d.geometry.TriangleMesh.create_box(2 * half, 2 * half, length)
    box.translate((-half, -half, 0.0))
    box.rotate(rot, center=(0.0, 0.0, 0.0))
    return box.translate(trans)


def test_a_limb_without_data_is_lost_then_found_again():
    tracker, config = tracked(lost_frames=4)
    person = tracker.model
    rot, trans = person.standing_poses((0.0, 3.0), config.tracker.start_yaw)
    left = rot[0][:, 1]  # the person's left in world
    lost_seen = []
    for k in range(12):
        cloud = cloud_of(person, rot, trans, seed=k)
        if 2 <= k < 8:  # the left arm disappears (held behind something)
            cloud = cloud[(cloud - trans[0]) @ left < 0.15]
        posture = tracker.step(frame(cloud, k / 15))
        lost_seen.append(posture.fits["l_lower_arm"].lost)
    assert lost_seen[:5] == [False] * 5 and lost_seen[6] and not lost_seen[-1]
    assert not posture.fits["r_lower_arm"].lost
    errors = joint_errors(posture, true_points(person, rot, trans))
    assert errors["l_wrist"] < 0.06


@pytest.mark.parametrize("key, value, message", [
    ("overlap", "nearest", "overlap"),
    ("initialisation", "magic", "initialisation"),
    ("sampling_factor", 0.0, "sampling_factor"),
    ("min_points_per_limb", 500, "min_points_per_limb"),
    ("init_retry_frames", 0, "init_retry_frames"),
    ("init_facings_deg", (), "init_facings_deg"),
    ("backward_max_frames", -1, "backward_max_frames"),
])
def test_bad_tracker_settings_are_one_clear_error(key, value, message):
    config = Config()
    config.tracker = dataclasses.replace(config.tracker, **{key: value})
    with pytest.raises(VoodooError, match=message):
        Tracker(config)


def test_prediction_follows_a_steady_motion_closer():
    """A person sliding sideways 5 cm per frame: constant-velocity prediction lags less."""
    errors = []
    for prediction in (0.0, 1.0):
        tracker, config = tracked(prediction=prediction)
        person = tracker.model
        for k in range(8):
            rot, trans = person.standing_poses((0.05 * k, 3.0), config.tracker.start_yaw)
            posture = tracker.step(frame(cloud_of(person, rot, trans, seed=k), k / 15))
        truth = true_points(person, rot, trans)
        errors.append(np.mean(list(joint_errors(posture, truth).values())))
    print("mean joint error without and with prediction:", errors)
    assert errors[1] < 0.05 and errors[0] > 2 * errors[1]


def test_2d_input_alone_starts_the_model_with_its_face_on_the_face_ray():
    """Without any 3D point the tracker starts from the face ray, and the fit keeps the face on it."""
    from voodoo_cli.tracker.measurements import FACE_POINT, LineRelations

    camera = np.array([0.0, 0.0, 1.4])
    face = np.array([2.6, 0.3, 1.60])  # a face 2.6 m in front, a little to the left, at 1.6 m
    direction = (face - camera) / np.linalg.norm(face - camera)
    tracker = Tracker(Config())
    m = Measurements(stamp=0.0, line_relations=[LineRelations.make([FACE_POINT], [camera], [direction], 30.0)])
    posture = tracker.step(m)
    assert posture.initialised
    to_face = posture.points[FACE_POINT] - camera
    off_ray = np.linalg.norm(to_face - (to_face @ direction) * direction)
    assert off_ray < 0.01
    # standing upright, facing the camera: the head above the root, the face between root and camera
    assert posture.joints["skull_vertex"][2] > posture.joints["humanoid_root"][2] + 0.5
    root_xy = posture.joints["humanoid_root"][:2]
    assert np.linalg.norm(posture.points[FACE_POINT][:2]) < np.linalg.norm(root_xy)


def test_without_any_measurement_the_tracker_waits():
    assert not Tracker(Config()).step(Measurements(stamp=0.0)).initialised


@pytest.mark.parametrize("carry", [True, False])
def test_a_limb_without_data_starts_carried_by_its_turning_parent(carry):
    """The body turned by 0.2 rad in the last frame; the left arm had no data (it stayed where
    it was in world). Carried, the arm starts at its last joint angle on the torso, which the
    prediction turns on by another 0.1 rad; not carried, it starts where it was."""
    config = Config()
    config.tracker = dataclasses.replace(config.tracker, prediction=0.5, carry_unheld=carry,
                                         initialisation="config")
    tracker = Tracker(config)
    model = tracker.model
    yaw = config.tracker.start_yaw
    before = model.standing_poses((0.0, 2.0), yaw)
    now_rot, now_trans = (a.copy() for a in model.standing_poses((0.0, 2.0), yaw + 0.2))
    arm = [model.index["l_upper_arm"], model.index["l_lower_arm"]]
    now_rot[arm], now_trans[arm] = before[0][arm], before[1][arm]
    tracker._previous = before
    tracker.rotation, tracker.translation = now_rot, now_trans
    tracker._bad_frames[arm] = 1
    rot, trans = tracker._predicted()
    turned = model.standing_poses((0.0, 2.0), yaw + 0.3)
    assert np.allclose(rot[0], turned[0][0]) and np.allclose(trans[0], turned[1][0])
    for i in arm:
        p = model.parent_index[i]
        rel_now = now_rot[p].T @ now_rot[i]
        if carry:
            assert np.allclose(rot[p].T @ rot[i], rel_now)
            assert np.allclose(rot[p].T @ (trans[i] - trans[p]),
                               now_rot[p].T @ (now_trans[i] - now_trans[p]))
        else:
            assert np.allclose(rot[i], now_rot[i]) and np.allclose(trans[i], now_trans[i])


@pytest.mark.parametrize("free_share, lost_found, recovers",
                         [(0.6, False, True), (1.0, True, True), (1.0, False, False)])
def test_an_arm_left_in_free_space_is_lost_and_put_back(free_share, lost_found, recovers):
    # the arm is raised sideways and tracked, then dropped faster than the closest points
    # reach: the model arm stays up, held by the shoulder's points, where the sensor sees the
    # wall through it; judged by free space it is lost, re-seated and finds the arm below.
    # Not judged by free space, its forearm, without data, is lost all the same, and the lost
    # chain is found again on the arm's data (limb_recovery_lost); with neither it stays up
    config = Config()
    config.tracker.initialisation = "config"
    config.tracker.start_position = (0.0, 3.0)
    config.tracker.start_yaw = -np.pi / 2
    config.tracker.lost_frames = 3
    config.tracker.limb_free_share = free_share
    config.tracker.limb_recovery_lost = lost_found
    tracker = Tracker(config)
    model = tracker.model
    rng = np.random.default_rng(3)
    for k in range(1, 31):
        raise_by = min(1.0, k / 8) if k <= 12 else 0.0
        rot, trans = posed(model, (0.0, 3.0), -np.pi / 2, {"l_upper_arm": (1.5 * raise_by, 0.0, 0.0)})
        cloud = tof_cloud(ellipsoid_body(model, rot, trans) + background(), rng, outliers=0.02)
        posture = tracker.step(Measurements(stamp=k / 15, free=[FreePoints.make(cloud, source="tof")],
                                            viewpoints={"tof": CAMERA}))
        if k == 12:
            raised = joint_errors(posture, true_points(model, rot, trans))["l_wrist"]
    assert raised < 0.08  # the raised arm was followed
    error = joint_errors(posture, true_points(model, rot, trans))["l_wrist"]
    assert (error < 0.08) if recovers else (error > 0.3), error


def test_with_a_tof_the_start_looks_for_the_person_in_its_points():
    # the ToF sees a person at 3.2 m; where its view ends, stereo alone fills in a nearer
    # person-sized body (stereo clutter can look like one), which as the nearer passing
    # candidate would win: with a ToF the start is on the ToF's person; with stereo the only
    # 3D sensor, stereo points are searched
    model = BodyModel.from_config(Config().model)
    yaw = float(np.arctan2(-3.0, 0.0))
    rot, trans = model.standing_poses((-0.5, 3.2), yaw)
    rot_b, trans_b = model.standing_poses((0.6, 2.4), yaw)
    tof = cloud_of(model, rot, trans)
    tof = tof[tof[:, 0] < 0.1]  # the ToF's view ends between them
    stereo = cloud_of(model, rot_b, trans_b, seed=4)
    stereo = stereo[stereo[:, 0] >= 0.1]

    def measured(clouds):
        """Each (points, weight, source, distance of its person) as free points, and those in
        front of the wall behind the person as points on the body."""
        return Measurements(
            stamp=0.0, viewpoints={source: CAMERA for _, _, source, _ in clouds},
            free=[FreePoints.make(p, w, source=source) for p, w, source, _ in clouds],
            body=[BodyPoints.make(p[p[:, 1] < y + 0.4], w, source=source) for p, w, source, y in clouds])

    both = measured([(tof, 1.0, "tof", 3.2), (stereo, 0.5, "stereo", 2.4)])
    start = find_start(both, Config().tracker, model)
    assert start is not None and np.linalg.norm(start.translation[0, :2] - [-0.5, 3.2]) < 0.15
    anywhere = Config().tracker
    anywhere.init_tof_only = False
    start = find_start(both, anywhere, model)
    assert start is not None and np.linalg.norm(start.translation[0, :2] - [0.6, 2.4]) < 0.15
    alone = measured([(stereo, 0.5, "stereo", 2.4)])
    start = find_start(alone, Config().tracker, model)
    assert start is not None and np.linalg.norm(start.translation[0, :2] - [0.6, 2.4]) < 0.15
